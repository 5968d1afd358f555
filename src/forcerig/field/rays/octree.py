"""The ``octree`` ray backend: the paper's octree over the triangles (Liu et al. 2003, §3.2).

The tree covers the bounding cube of the triangles. A node is split into its 8 children
until it holds at most two triangles or reaches depth ``level`` (the paper's *Octree-Level*).
A triangle is not split: it goes to every child it may touch, decided as in the paper by
projecting it onto the xy, yz and xz planes, testing which children's squares each projection
overlaps (a 2D separating-axis test) and merging the three results: a child gets the triangle
when all three of its projected squares do. This is conservative (a triangle can land in a
child it misses in 3D, never the reverse), so a first-hit search over the tree is exact.

The tree is stored in flat arrays: ``child[i]`` is the index of node ``i``'s first child (the
8 children are consecutive, child ``b`` holding the octant ``x = b & 1``, ``y = b >> 1 & 1``,
``z = b >> 2``), or -1 for a leaf; the triangles of leaf ``i`` are
``leaf_tris[leaf_start[i]:leaf_start[i + 1]]`` (CSR). A ray walks the tree front to back:
within a node the children it crosses follow from where it crosses the node's three mid-planes,
every triangle of a leaf is tested (Möller-Trumbore, front and back faces alike), and the walk
stops at the first node that begins beyond the best hit so far. Corners are stored in float32,
as Embree stores them, and rays are tested in float64.
"""

from __future__ import annotations

import numpy as np

from ...core.compiled import kernel, load_numba, on_jit
from ...core.defaults import OCTREE_LEVEL_RANGE
from ...core.errors import OptionError


def _numba_names():
    # start-up time: numba loads only when a kernel compiles (core.compiled)
    import numba

    return {"prange": numba.prange}


on_jit(globals(), _numba_names)  # the parallel kernels' loops, bound once numba is loaded

#: Widening of every node's squares in the assignment test, relative to the root's half-edge,
#: so that a triangle lying on a boundary between nodes (to rounding, or to the edge tolerance
#: of the ray test below) goes to both sides.
_ASSIGN_TOLERANCE = 1e-7

#: Barycentric tolerance of the triangle test: rays through a shared edge or vertex hit one of
#: its triangles instead of slipping through the crack between them.
_EDGE_TOLERANCE = 1e-9

#: Rays traced by one task of the parallel loop (each task allocates its own traversal stack).
_RAYS_PER_TASK = 2048


# --------------------------------------------------------------------------------------------
# Construction
# --------------------------------------------------------------------------------------------

@kernel(inline="always")
def _overlap_2d(ax, ay, bx, by, cx, cy, sx, sy, s):
    """2D separating-axis test: does triangle (a, b, c) overlap the square centre (sx, sy),
    half-edge s? Axes: the square's two and the triangle's three edge normals."""
    if max(ax, bx, cx) < sx - s or min(ax, bx, cx) > sx + s:
        return False
    if max(ay, by, cy) < sy - s or min(ay, by, cy) > sy + s:
        return False
    for e in range(3):
        if e == 0:
            px, py, qx, qy, rx, ry = ax, ay, bx, by, cx, cy
        elif e == 1:
            px, py, qx, qy, rx, ry = bx, by, cx, cy, ax, ay
        else:
            px, py, qx, qy, rx, ry = cx, cy, ax, ay, bx, by
        nx = py - qy
        ny = qx - px
        edge = nx * px + ny * py
        other = nx * rx + ny * ry
        lo = min(edge, other)
        hi = max(edge, other)
        centre = nx * sx + ny * sy
        radius = s * (abs(nx) + abs(ny))
        if hi < centre - radius or lo > centre + radius:
            return False
    return True


@kernel(parallel=True)
def _child_masks(tris, pair_tri, pair_centre, pair_half, tolerance):
    """Which children of its node each (node, triangle) pair goes to, by projection (§3.2).

    Parameters
    ----------
    tris : (m, 3, 3) float64
        Triangle corners.
    pair_tri : (p,) int64
        Triangle of each pair.
    pair_centre : (p, 3) float64
        Centre of the pair's node.
    pair_half : (p,) float64
        Half-edge of the pair's node.
    tolerance : float
        Absolute widening of the children's squares.

    Returns
    -------
    (p,) uint8
        Bit ``b`` set when child ``b`` gets the triangle.
    """
    p = pair_tri.shape[0]
    masks = np.zeros(p, dtype=np.uint8)
    for i in prange(p):
        t = pair_tri[i]
        h = 0.5 * pair_half[i]
        s = h + tolerance
        x0, y0, z0 = tris[t, 0, 0], tris[t, 0, 1], tris[t, 0, 2]
        x1, y1, z1 = tris[t, 1, 0], tris[t, 1, 1], tris[t, 1, 2]
        x2, y2, z2 = tris[t, 2, 0], tris[t, 2, 1], tris[t, 2, 2]
        cxs = (pair_centre[i, 0] - h, pair_centre[i, 0] + h)
        cys = (pair_centre[i, 1] - h, pair_centre[i, 1] + h)
        czs = (pair_centre[i, 2] - h, pair_centre[i, 2] + h)
        # Quadrant overlaps of the three projections: xy[bx, by], yz[by, bz], xz[bx, bz].
        xy = 0
        yz = 0
        xz = 0
        for u in range(2):
            for v in range(2):
                q = 1 << (2 * u + v)
                if _overlap_2d(x0, y0, x1, y1, x2, y2, cxs[u], cys[v], s):
                    xy |= q
                if _overlap_2d(y0, z0, y1, z1, y2, z2, cys[u], czs[v], s):
                    yz |= q
                if _overlap_2d(x0, z0, x1, z1, x2, z2, cxs[u], czs[v], s):
                    xz |= q
        m = 0
        for b in range(8):
            bx = b & 1
            by = (b >> 1) & 1
            bz = b >> 2
            if ((xy >> (2 * bx + by)) & 1) and ((yz >> (2 * by + bz)) & 1) \
                    and ((xz >> (2 * bx + bz)) & 1):
                m |= 1 << b
        masks[i] = m
    return masks


@kernel
def _split_pairs(pair_node, pair_tri, masks, node_rank, n_children):
    """The (child, triangle) pairs of the next level, grouped by child (stable counting sort).

    Parameters
    ----------
    pair_node : (p,) int64
        Frontier node of each pair.
    pair_tri : (p,) int64
    masks : (p,) uint8
        From :func:`_child_masks`; ignored for pairs of nodes that are not split.
    node_rank : (f,) int64
        Rank of each frontier node among the split ones, -1 if it becomes a leaf.
    n_children : int
        8 times the number of split nodes.

    Returns
    -------
    child_pair_start : (n_children + 1,) int64
    child_pair_tri : (q,) int64
    """
    counts = np.zeros(n_children + 1, dtype=np.int64)
    for i in range(pair_node.shape[0]):
        r = node_rank[pair_node[i]]
        if r < 0:
            continue
        m = masks[i]
        for b in range(8):
            if (m >> b) & 1:
                counts[8 * r + b + 1] += 1
    for c in range(n_children):
        counts[c + 1] += counts[c]
    out = np.empty(counts[n_children], dtype=np.int64)
    fill = counts[:-1].copy()
    for i in range(pair_node.shape[0]):
        r = node_rank[pair_node[i]]
        if r < 0:
            continue
        m = masks[i]
        for b in range(8):
            if (m >> b) & 1:
                c = 8 * r + b
                out[fill[c]] = pair_tri[i]
                fill[c] += 1
    return counts, out


# --------------------------------------------------------------------------------------------
# Traversal
# --------------------------------------------------------------------------------------------

@kernel(inline="always")
def _mid_plane(o, d, iv, c, t0, t1):
    """One axis of a node's entry test: whether a ray (origin coordinate ``o``, direction
    ``d``, ``iv = 1 / d``) entering the node at ``t0`` starts on the upper side of its
    mid-plane at ``c``, and the distance where it crosses that plane before leaving at ``t1``
    (inf when it does not)."""
    if d == 0.0:
        return o >= c, np.inf
    tm = (c - o) * iv
    upper = (tm <= t0) != (d < 0.0)
    if t0 < tm < t1:
        return upper, tm
    return upper, np.inf


@kernel(error_model="numpy")
def _trace_block(origins, directions, start, stop, nodes, leaf_tris, leaf_data, stack_node,
                 stack_t, out_t, out_f):
    """First hits of rays ``start:stop``, written to ``out_t`` and ``out_f``.

    One call per block of rays rather than per ray: numba counts references to every array
    argument on each call, and those atomic counts, shared by the threads, cost more than a
    short traversal. ``stack_node`` (s,) int64 and ``stack_t`` (s, 2) float64 are scratch
    space: the pending nodes and the stretch of the ray inside each, nearest last.
    """
    for r in range(start, stop):
        ox = np.float64(origins[r, 0])
        oy = np.float64(origins[r, 1])
        oz = np.float64(origins[r, 2])
        dx = np.float64(directions[r, 0])
        dy = np.float64(directions[r, 1])
        dz = np.float64(directions[r, 2])
        # The stretch of the ray inside the root cube; an axis the ray runs parallel to must
        # hold the origin.
        cx, cy, cz, h = nodes[0, 0], nodes[0, 1], nodes[0, 2], nodes[0, 3]
        t0 = 0.0
        t1 = np.inf
        origin = (ox, oy, oz)
        direction = (dx, dy, dz)
        centre = (cx, cy, cz)
        outside = False
        for axis in range(3):
            o, d, c = origin[axis], direction[axis], centre[axis]
            if d == 0.0:
                if abs(o - c) > h:
                    outside = True
                    break
            else:
                ta = (c - h - o) / d
                tb = (c + h - o) / d
                t0 = max(t0, min(ta, tb))
                t1 = min(t1, max(ta, tb))
        if outside or not t0 <= t1:
            out_t[r] = np.inf
            out_f[r] = -1
            continue
        ivx = 1.0 / dx if dx != 0.0 else 0.0
        ivy = 1.0 / dy if dy != 0.0 else 0.0
        ivz = 1.0 / dz if dz != 0.0 else 0.0
        low_tol = -_EDGE_TOLERANCE
        high_tol = 1.0 + _EDGE_TOLERANCE
        best = np.inf
        best_face = -1
        # The node being visited and the ray's stretch [t0, t1] inside it; farther nodes wait on
        # the stack, nearest on top. A node's nearest child is visited next without the stack.
        node = 0
        sp = 0
        while True:
            first = np.int64(nodes[node, 4])
            if first < 0:
                for j in range(np.int64(nodes[node, 6]), np.int64(nodes[node, 7])):
                    # Moller-Trumbore, both faces; leaf_data[j] holds the three corners. The
                    # barycentric and distance tests are made on the numerators scaled by the
                    # determinant's sign, so that only a hit pays for a division.
                    ax = np.float64(leaf_data[j, 0])
                    ay = np.float64(leaf_data[j, 1])
                    az = np.float64(leaf_data[j, 2])
                    e1x = leaf_data[j, 3] - ax
                    e1y = leaf_data[j, 4] - ay
                    e1z = leaf_data[j, 5] - az
                    e2x = leaf_data[j, 6] - ax
                    e2y = leaf_data[j, 7] - ay
                    e2z = leaf_data[j, 8] - az
                    px = dy * e2z - dz * e2y
                    py = dz * e2x - dx * e2z
                    pz = dx * e2y - dy * e2x
                    det = e1x * px + e1y * py + e1z * pz
                    sx = ox - ax
                    sy = oy - ay
                    sz = oz - az
                    un = sx * px + sy * py + sz * pz
                    qx = sy * e1z - sz * e1y
                    qy = sz * e1x - sx * e1z
                    qz = sx * e1y - sy * e1x
                    vn = dx * qx + dy * qy + dz * qz
                    tn = e2x * qx + e2y * qy + e2z * qz
                    if det < 0.0:
                        det = -det
                        un = -un
                        vn = -vn
                        tn = -tn
                    # One branch for the whole test; a zero determinant (ray in the triangle's
                    # plane, or a degenerate triangle) fails it.
                    if ((det > 0.0) & (un >= low_tol * det) & (vn >= low_tol * det)
                            & (un + vn <= high_tol * det) & (tn >= 0.0) & (tn <= best * det)):
                        t = tn / det
                        f = leaf_tris[j]
                        if t < best or (t == best and f < best_face):
                            best = t
                            best_face = f
                # Next off the stack. Nodes come off it in order of entry distance: once one
                # begins beyond the best hit, none left can hold a nearer one.
                if sp == 0:
                    break
                sp -= 1
                node = stack_node[sp]
                t0 = stack_t[sp, 0]
                t1 = stack_t[sp, 1]
                if t0 > best:
                    break
                continue
            full = np.int64(nodes[node, 5])
            cx = nodes[node, 0]
            cy = nodes[node, 1]
            cz = nodes[node, 2]
            # The octant the ray is in on entry, and the distances where it crosses the node's
            # three mid-planes (inf when it does not cross one inside the node).
            upper_x, mx = _mid_plane(ox, dx, ivx, cx, t0, t1)
            upper_y, my = _mid_plane(oy, dy, ivy, cy, t0, t1)
            upper_z, mz = _mid_plane(oz, dz, ivz, cz, t0, t1)
            octant = upper_x * 1 + upper_y * 2 + upper_z * 4
            # Order the crossings, e0 <= e1 <= e2, with a0, a1, a2 the octant bits they flip;
            # by ranks (ties to the lower axis) and min/max rather than by branches.
            rx = (my < mx) + (mz < mx)
            ry = (mx <= my) + (mz < my)
            rz = (mx <= mz) + (my <= mz)
            e0 = min(mx, my, mz)
            e2 = max(mx, my, mz)
            e1 = max(min(mx, my), min(max(mx, my), mz))
            a0 = (rx == 0) * 1 + (ry == 0) * 2 + (rz == 0) * 4
            a1 = (rx == 1) * 1 + (ry == 1) * 2 + (rz == 1) * 4
            a2 = (rx == 2) * 1 + (ry == 2) * 2 + (rz == 2) * 4
            # The children crossed, front to back: octant over [t0, e0], then flip a0 over
            # [e0, e1], ... The farther three are pushed farthest first, each written and kept
            # (sp advanced) only when the ray crosses it, it is not empty and it begins before
            # the best hit: fewer unpredictable branches than skipping. The nearest is next.
            b1 = octant ^ a0
            b2 = b1 ^ a1
            b3 = b2 ^ a2
            stack_node[sp] = first + b3
            stack_t[sp, 0] = e2
            stack_t[sp, 1] = t1
            sp += (e2 < np.inf) & (e2 <= best) & ((full >> b3) & 1 == 1)
            stack_node[sp] = first + b2
            stack_t[sp, 0] = e1
            stack_t[sp, 1] = min(e2, t1)
            sp += (e1 < np.inf) & (e1 <= best) & ((full >> b2) & 1 == 1)
            stack_node[sp] = first + b1
            stack_t[sp, 0] = e0
            stack_t[sp, 1] = min(e1, t1)
            sp += (e0 < np.inf) & (e0 <= best) & ((full >> b1) & 1 == 1)
            if (full >> octant) & 1:
                node = first + octant
                t1 = min(e0, t1)
                continue
            if sp == 0:
                break
            sp -= 1
            node = stack_node[sp]
            t0 = stack_t[sp, 0]
            t1 = stack_t[sp, 1]
            if t0 > best:
                break
        out_t[r] = best
        out_f[r] = best_face


@kernel(parallel=True, error_model="numpy")
def _cast(origins, directions, nodes, leaf_tris, leaf_data, max_stack, out_t, out_f):
    """First hits of many rays, in parallel over blocks of rays.

    Parameters
    ----------
    origins, directions : (k, 3) float64
    nodes : (N, 8) float64
        Per node, one cache line: centre (3), half-edge, first child (-1 for a leaf), bit mask
        of the children that are not empty, and the leaf's range in ``leaf_tris``.
    leaf_tris : (q,) int64
    leaf_data : (q, 9) float32
        Per entry of ``leaf_tris``: its triangle's three corners.
    max_stack : int
    out_t : (k,) float64
        Written: distance to the first hit, inf on a miss.
    out_f : (k,) int64
        Written: face of the first hit, -1 on a miss.
    """
    n = origins.shape[0]
    tasks = (n + _RAYS_PER_TASK - 1) // _RAYS_PER_TASK
    for task in prange(tasks):
        stack_node = np.empty(max_stack, dtype=np.int64)
        stack_t = np.empty((max_stack, 2), dtype=np.float64)
        stop = min(n, (task + 1) * _RAYS_PER_TASK)
        _trace_block(origins, directions, task * _RAYS_PER_TASK, stop, nodes, leaf_tris,
                     leaf_data, stack_node, stack_t, out_t, out_f)


# --------------------------------------------------------------------------------------------
# The scene
# --------------------------------------------------------------------------------------------

class OctreeScene:
    """First-hit ray queries against a triangle mesh through the paper's octree (§3.2).

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangles, as indices into ``vertices``.
    level : int
        Depth of the octree (the paper's *Octree-Level*), in
        :data:`forcerig.core.defaults.OCTREE_LEVEL_RANGE`: the root is depth 0 and
        no node deeper than ``level`` is made. Nodes holding at most two triangles are not
        split further.

    Raises
    ------
    OptionError
        ``level`` is not an integer in :data:`forcerig.core.defaults.OCTREE_LEVEL_RANGE`.

    Attributes
    ----------
    backend : str
        ``"octree"``.
    level : int
    root_centre : (3,) float64
        Centre of the root cube, the bounding cube of the triangles (slightly enlarged).
    root_half : float
        Half its edge.
    child : (N,) int64
        Index of each node's first child (the 8 are consecutive), -1 for a leaf.
    depth : (N,) int64
        Depth of each node; the root is node 0 at depth 0.
    cube : (N, 4) float64
        Centre and half-edge of each node's cube.
    occupied : (N,) uint8
        For an internal node, bit ``b`` set when child ``b`` is internal or holds a triangle
        (the traversal skips empty children); 0 for a leaf.
    leaf_start : (N + 1,) int64
        CSR offsets into ``leaf_tris`` (empty ranges for internal nodes).
    leaf_tris : (q,) int64
        Triangles of each leaf, leaf by leaf; a triangle appears in every leaf it may touch.

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003, §3.2 (the octree, triangles assigned by
       projection onto the xy, yz and xz planes, not split).
    """

    backend = "octree"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, level: int):
        low, high = OCTREE_LEVEL_RANGE
        if not isinstance(level, (int, np.integer)) or not low <= level <= high:
            raise OptionError(f"octree level must be an integer in [{low}, {high}], got {level!r}")
        level = int(level)
        vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
        self.level = level
        # (m, 3, 3) corners, rounded to float32 as Embree stores them; the tree is built on
        # the very corners that the ray test reads (a copy: the inputs stay untouched).
        tris = vertices[faces].astype(np.float32).astype(np.float64)
        if len(tris):
            lo = tris.reshape(-1, 3).min(axis=0)
            hi = tris.reshape(-1, 3).max(axis=0)
        else:
            lo = hi = np.zeros(3)
        self.root_centre = 0.5 * (lo + hi)
        extent = float((hi - lo).max())
        self.root_half = max(0.5 * extent * (1.0 + 1e-6), 1e-9)
        self._build(tris)
        # Corner and edges of each leaf entry's triangle, stored in leaf order so that a leaf's
        # triangles are read from consecutive memory.
        self._leaf_data = np.ascontiguousarray(
            tris[self.leaf_tris].reshape(-1, 9), dtype=np.float32)
        self._max_stack = 3 * level + 8
        # What the traversal reads of a node, in one 64-byte row (one cache line) per node.
        self._nodes = np.ascontiguousarray(np.concatenate([
            self.cube, self.child[:, None], self.occupied[:, None],
            self.leaf_start[:-1, None], self.leaf_start[1:, None]], axis=1), dtype=np.float64)

    def _build(self, tris: np.ndarray) -> None:
        """Split level by level; see the class docstring for the layout."""
        tolerance = _ASSIGN_TOLERANCE * self.root_half
        m = len(tris)
        # Frontier: the nodes made at the current depth, their triangles as CSR.
        front_centre = self.root_centre[None, :].copy()
        front_half = np.array([self.root_half])
        front_start = np.array([0, m], dtype=np.int64)
        front_tris = np.arange(m, dtype=np.int64)
        child_parts, depth_parts, start_counts, leaf_parts, cube_parts = [], [], [], [], []
        next_id = 1
        for depth in range(self.level + 1):
            f = len(front_half)
            counts = np.diff(front_start)
            split = counts > 2 if depth < self.level else np.zeros(f, dtype=bool)
            rank = np.cumsum(split) - 1
            node_rank = np.where(split, rank, -1).astype(np.int64)
            n_split = int(split.sum())
            child_parts.append(np.where(split, next_id + 8 * rank, -1).astype(np.int64))
            depth_parts.append(np.full(f, depth, dtype=np.int64))
            cube_parts.append(np.c_[front_centre, front_half])
            leaf_counts = np.where(split, 0, counts)
            start_counts.append(leaf_counts)
            pair_node = np.repeat(np.arange(f, dtype=np.int64), counts)
            leaf_parts.append(front_tris[~split[pair_node]])
            next_id += 8 * n_split
            if n_split == 0:
                break
            keep = split[pair_node]
            masks = np.zeros(len(pair_node), dtype=np.uint8)
            sel = np.flatnonzero(keep)
            masks[sel] = _child_masks(tris, front_tris[sel], front_centre[pair_node[sel]],
                                      front_half[pair_node[sel]], tolerance)
            front_start, front_tris = _split_pairs(pair_node, front_tris, masks, node_rank,
                                                   8 * n_split)
            parents = np.flatnonzero(split)
            h = 0.5 * front_half[parents]
            bits = np.arange(8)
            signs = np.stack([(bits & 1) > 0, (bits & 2) > 0, (bits & 4) > 0], axis=1) * 2.0 - 1
            front_centre = (front_centre[parents][:, None, :]
                            + signs[None, :, :] * h[:, None, None]).reshape(-1, 3)
            front_half = np.repeat(h, 8)
        self.child = np.concatenate(child_parts)
        self.depth = np.concatenate(depth_parts)
        self.cube = np.ascontiguousarray(np.concatenate(cube_parts))
        self.leaf_start = np.concatenate([[0], np.cumsum(np.concatenate(start_counts))]
                                         ).astype(np.int64)
        self.leaf_tris = np.concatenate(leaf_parts).astype(np.int64)
        # Bit b of occupied[i]: child b of internal node i is internal or holds a triangle.
        kids = self.child[self.child >= 0][:, None] + np.arange(8)
        full = (self.child[kids] >= 0) | (self.leaf_start[kids + 1] > self.leaf_start[kids])
        self.occupied = np.zeros(len(self.child), dtype=np.uint8)
        self.occupied[self.child >= 0] = (full * (1 << np.arange(8))).sum(axis=1)

    @property
    def n_nodes(self) -> int:
        """Number of nodes, internal and leaf."""
        return len(self.child)

    def _query(self, origins, directions):
        # One dtype for the kernels, so that numba compiles (and caches) one version of them.
        origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
        directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
        if origins.shape != directions.shape:
            raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ")
        n = len(origins)
        out_t = np.empty(n, dtype=np.float64)
        out_f = np.empty(n, dtype=np.int64)
        if n:
            # Blocks of rays go to threads one at a time rather than split evenly up front: on
            # a machine shared with other work one thread may run late, and rays differ in cost.
            numba = load_numba()  # a parallel kernel: never built ahead of time
            previous = numba.set_parallel_chunksize(1)
            try:
                _cast(origins, directions, self._nodes, self.leaf_tris, self._leaf_data,
                      self._max_stack, out_t, out_f)
            finally:
                numba.set_parallel_chunksize(previous)
        return out_t, out_f

    def distances(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along each ray to its first hit.

        Parameters
        ----------
        origins : (k, 3) float
        directions : (k, 3) float
            Unit vectors, so that distances are lengths.

        Returns
        -------
        (k,) float32
            Distance to the nearest triangle hit (either face), ``inf`` on a miss.
        """
        return self._query(origins, directions)[0].astype(np.float32)

    def first_hit(self, origins: np.ndarray, directions: np.ndarray):
        """Distance to and face of each ray's first hit.

        Parameters
        ----------
        origins : (k, 3) float
        directions : (k, 3) float
            Unit vectors, so that distances are lengths.

        Returns
        -------
        distances : (k,) float64
            ``inf`` on a miss.
        faces : (k,) int64
            Index into ``faces`` of the triangle hit, -1 on a miss.
        """
        return self._query(origins, directions)
