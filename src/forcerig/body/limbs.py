"""Limbs of a body: the interior's medial paths, its limb ends, and which limb is which.

The body stage does not read the limbs off the cleaned curve skeleton (a skeleton that missed a
limb end, as chibi and blocky bodies often do, has nothing to place that limb on). It works on
the interior voxels themselves (the grid the skin binding walks, with the thin parts the
refinement found, :func:`forcerig.refine.binding_grid`):

1. a graph of the interior voxels, 26-neighbours, each step costing its length over the local
   depth (distance to the surface), so that cheapest paths run along the medial axis;
   disconnected pieces (parts modelled apart) are bridged at their closest voxels;
2. cheapest paths from a *core* voxel deep in the body near its centre of mass (one
   shortest-path tree, Dijkstra's search as :func:`scipy.sparse.csgraph.dijkstra` makes it);
3. *limb ends*: the tree's far ends, kept when the branch that leads to them (from where it
   leaves a longer branch) is long enough to be a limb;
4. for a body plan and an orientation (up, front), which end is which limb
   (:func:`assign_ends`), and each limb's medial path from where it meets its mirror limb (the
   branch point of the two paths) to its end (:func:`limb_paths`).
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from ..core.compiled import kernel

#: A limb end is kept when the branch leading to it is at least this long, as a fraction of the
#: body's size (the longest side of its box in the body frame).
MIN_BRANCH = 0.06

#: Vertices whose mirror images test the mirror symmetry, and the median gap (a fraction of the
#: body's size) up to which the mesh counts as mirror symmetric.
MIRROR_SAMPLES = 2000
MIRROR_TOLERANCE = 0.01

_OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                     if (i, j, k) > (0, 0, 0)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class Interior:
    """The interior voxels of a body in the body frame, and their cheapest-path tree.

    Attributes
    ----------
    points : (n, 3) float64
        Voxel centres in the input's coordinates.
    frame : (n, 3) float64
        The same in the body frame: ``x`` along the character's left, ``y`` up, ``z`` front,
        measured from the mirror plane (``x = 0``), the lowest voxel (``y = 0``) and the
        centre of the box along the front.
    depth : (n,) float64
        Distance to the outside, input units.
    size : float
        Longest side of the voxels' box in the body frame (input units).
    core : int
        The tree's root.
    predecessor : (n,) int64
        Each voxel's parent in the tree (-9999 at the root, as scipy gives).
    arclength : (n,) float64
        Length of the tree path from the core (input units).
    axes : (3, 3) float64
        Rows: left, up, front (unit vectors of the input's frame).
    origin : (3,) float64
        The frame's origin in input coordinates.
    symmetric : bool
        Whether the mesh is mirror symmetric about ``x = 0`` (:func:`mirror_plane_of`).
    spacing : float
        The voxel size, input units.
    """

    points: np.ndarray
    frame: np.ndarray
    depth: np.ndarray
    size: float
    core: int
    predecessor: np.ndarray
    arclength: np.ndarray
    axes: np.ndarray
    origin: np.ndarray
    symmetric: bool
    spacing: float

    @property
    def tree(self) -> cKDTree:
        """A k-d tree of :attr:`frame`, built once."""
        known = self.__dict__.get("_tree")
        if known is None:
            known = cKDTree(self.frame, balanced_tree=False, compact_nodes=False)
            object.__setattr__(self, "_tree", known)  # a cache, not a field
        return known

    def to_input(self, frame_points: np.ndarray) -> np.ndarray:
        """``(k, 3)`` body-frame points to input coordinates."""
        return self.origin + np.asarray(frame_points, dtype=np.float64) @ self.axes

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """``(k, 3)`` input points to body-frame coordinates."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.axes.T

    def path(self, end: int) -> np.ndarray:
        """Voxel indices of the tree path from ``end`` to the core, ``end`` first."""
        out = [int(end)]
        pred = self.predecessor
        while pred[out[-1]] >= 0:
            out.append(int(pred[out[-1]]))
        return np.asarray(out, dtype=np.int64)


def body_axes(up, front) -> np.ndarray:
    """``(3, 3)``: rows left, up, front (unit, orthogonal); left is ``cross(up, front)``, the
    character's own left."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    front = np.asarray(front, dtype=np.float64)
    front = front - up * (front @ up)
    front = front / np.linalg.norm(front)
    return np.stack([np.cross(up, front), up, front])


def mirror_plane_of(vertices, left) -> tuple[float, bool]:
    """The body's mirror plane normal to ``left``: its offset along ``left`` (the middle of the
    vertices' extent) and whether the mesh is mirror symmetric about it (the mirror images of
    up to :data:`MIRROR_SAMPLES` vertices lie, in the median, within :data:`MIRROR_TOLERANCE`
    of the body's size from a vertex)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    x = vertices @ left
    plane = 0.5 * (float(x.min()) + float(x.max()))
    size = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
    step = max(1, len(vertices) // MIRROR_SAMPLES)
    sample = vertices[::step]
    mirrored = sample - 2.0 * ((sample @ left) - plane)[:, None] * left[None, :]
    limit = MIRROR_TOLERANCE * size
    if not size > 0:
        return plane, False
    # Gaps beyond twice the tolerance come back infinite: the median of the gaps (the mean
    # of the two middle ones for an even count) is within the tolerance just as often.
    gap = _nearest_within(vertices, mirrored, 2.0 * limit)
    return plane, bool(np.median(gap) <= limit)


@kernel
def _nearest_within(points, queries, radius):
    """The distance from each query to its nearest point when that is at most ``radius``,
    else infinity: the points bucketed in cubes of side ``radius``, each query against the
    27 cubes around its own (a nearer point than ``radius`` lies in one of them)."""
    n = points.shape[0]
    lo = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for a in range(3):
        low = points[0, a]
        high = points[0, a]
        for i in range(n):
            low = min(low, points[i, a])
            high = max(high, points[i, a])
        lo[a] = low
        dims[a] = int((high - low) / radius) + 1
    cell = np.empty(n, dtype=np.int64)
    count = np.zeros(dims[0] * dims[1] * dims[2] + 1, dtype=np.int64)
    for i in range(n):
        c0 = min(int((points[i, 0] - lo[0]) / radius), dims[0] - 1)
        c1 = min(int((points[i, 1] - lo[1]) / radius), dims[1] - 1)
        c2 = min(int((points[i, 2] - lo[2]) / radius), dims[2] - 1)
        cell[i] = (c0 * dims[1] + c1) * dims[2] + c2
        count[cell[i] + 1] += 1
    for k in range(len(count) - 1):
        count[k + 1] += count[k]
    order = np.empty(n, dtype=np.int64)
    fill = count[:-1].copy()
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    out = np.full(queries.shape[0], np.inf)
    for q in range(queries.shape[0]):
        best = np.inf
        base = np.empty(3, dtype=np.int64)
        for a in range(3):
            base[a] = int(np.floor((queries[q, a] - lo[a]) / radius))
        for d0 in range(-1, 2):
            c0 = base[0] + d0
            if c0 < 0 or c0 >= dims[0]:
                continue
            for d1 in range(-1, 2):
                c1 = base[1] + d1
                if c1 < 0 or c1 >= dims[1]:
                    continue
                for d2 in range(-1, 2):
                    c2 = base[2] + d2
                    if c2 < 0 or c2 >= dims[2]:
                        continue
                    k = (c0 * dims[1] + c1) * dims[2] + c2
                    for j in range(count[k], count[k + 1]):
                        i = order[j]
                        e0 = queries[q, 0] - points[i, 0]
                        e1 = queries[q, 1] - points[i, 1]
                        e2 = queries[q, 2] - points[i, 2]
                        dd = e0 * e0 + e1 * e1 + e2 * e2
                        if dd < best:
                            best = dd
        gap = np.sqrt(best)
        if gap <= radius:
            out[q] = gap
    return out


def interior_of(grid, model, up, front) -> Interior:
    """The interior voxels of ``grid`` in the body frame and their cheapest-path tree.

    Parameters
    ----------
    grid : Grid
        Unit-cube voxel grid (the binding grid, with refined thin parts marked).
    model : Model
        For the unit-cube to input mapping, and its vertices for the mirror plane
        (:func:`mirror_plane_of`).
    up, front : (3,) float
        The body's up and facing directions, in the input's frame.

    Returns
    -------
    Interior
    """
    axes = body_axes(up, front)
    voxels = np.asarray(grid.voxels, dtype=np.int64)
    points = model.to_input(grid.centers)
    h = float(model.length_to_input(grid.voxel_size))
    # The interior's box, one voxel of outside around it: depths, pieces and neighbours.
    lo = voxels.min(axis=0)
    cells = voxels - lo + 1
    box = np.zeros(tuple(cells.max(axis=0) + 2), dtype=bool)
    box[tuple(cells.T)] = True
    # The exact Euclidean distance transform (ndimage.distance_transform_edt's, bit for bit:
    # the square root of the same integer), without its feature transform.
    depth = np.sqrt(_squared_edt(box)[tuple(cells.T)].astype(np.float64)) * h
    plane_x, symmetric = mirror_plane_of(model.input_vertices, axes[0])
    local = points @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    origin_local = np.array([plane_x, lo[1], 0.5 * (lo[2] + hi[2])])
    origin = origin_local @ axes
    frame = local - origin_local
    size = float((hi - lo).max()) + h

    n = len(voxels)
    lookup = np.full(box.shape, -1, dtype=np.int64)
    lookup[tuple(cells.T)] = np.arange(n)
    lengths = h * np.linalg.norm(_OFFSETS, axis=1)
    indptr, indices, costs, forward = _graph_csr(lookup, cells, _OFFSETS, lengths, depth)

    centre = points.mean(axis=0)
    deep = np.flatnonzero(depth >= 0.5 * depth.max())
    core = int(deep[np.argmin(np.linalg.norm(points[deep] - centre, axis=1))])
    predecessor = _cheapest_tree(indptr, indices, costs, core)
    if (predecessor < 0).sum() > 1:
        # Pieces modelled apart: bridged, and the tree grown again.
        pieces, count = ndimage.label(box, structure=np.ones((3, 3, 3), dtype=bool))
        rows = np.repeat(np.arange(n), forward)
        first = np.repeat(indptr[:-1], forward)
        slot = first + np.arange(len(rows)) - np.repeat(np.cumsum(forward) - forward, forward)
        rows, cols, costs = _bridge(points, rows, indices[slot], costs[slot],
                                    pieces[tuple(cells.T)] - 1, count, h)
        graph = coo_matrix((costs, (rows, cols)), shape=(n, n)).tocsr()
        back = graph.T.tocsr()
        indptr, indices, costs = _both_ways(
            graph.indptr.astype(np.int64), graph.indices.astype(np.int64), graph.data,
            back.indptr.astype(np.int64), back.indices.astype(np.int64), back.data)
        predecessor = _cheapest_tree(indptr, indices, costs, core)
    arclength = _arclength(points, predecessor, core)
    return Interior(points=points, frame=frame, depth=depth, size=size, core=core,
                    predecessor=predecessor, arclength=arclength, axes=axes, origin=origin,
                    symmetric=symmetric, spacing=h)


@kernel
def _squared_edt(box):
    """Squared Euclidean distance of every cell of the 3D boolean array ``box`` to the nearest
    False cell (in cells; ``2**40`` where there is none), exact in integers: the nearest False
    cell along the last axis (contiguous), then the lower envelope of parabolas along the
    second and the first (Felzenszwalb and Huttenlocher 2012; any order of the axes gives the
    same integers)."""
    nx, ny, nz = box.shape
    far = 1 << 40
    out = np.empty((nx, ny, nz), dtype=np.int64)
    for i in range(nx):
        for j in range(ny):
            last = -1
            for k in range(nz):
                if not box[i, j, k]:
                    last = k
                out[i, j, k] = k - last if last >= 0 else far
            last = -1
            for k in range(nz - 1, -1, -1):
                if not box[i, j, k]:
                    last = k
                d = out[i, j, k]
                if last >= 0 and last - k < d:
                    d = last - k
                out[i, j, k] = d * d if d < far else far
    longest = max(nx, ny, nz)
    f = np.empty(longest, dtype=np.int64)
    v = np.empty(longest, dtype=np.int64)
    z = np.empty(longest + 1, dtype=np.float64)
    for axis in (1, 0):
        n = ny if axis == 1 else nx
        lines_a = nx if axis == 1 else ny
        for a in range(lines_a):
            for b in range(nz):
                for q in range(n):
                    f[q] = out[a, q, b] if axis == 1 else out[q, a, b]
                k = 0
                v[0] = 0
                z[0] = -np.inf
                z[1] = np.inf
                for q in range(1, n):
                    if f[q] >= far:
                        continue
                    if f[v[0]] >= far:
                        v[0] = q
                        continue
                    s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
                    while s <= z[k]:
                        k -= 1
                        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
                    k += 1
                    v[k] = q
                    z[k] = s
                    z[k + 1] = np.inf
                k = 0
                for q in range(n):
                    while z[k + 1] < q:
                        k += 1
                    if f[v[k]] >= far:
                        d = far
                    else:
                        d = (q - v[k]) * (q - v[k]) + f[v[k]]
                    if axis == 1:
                        out[a, q, b] = d
                    else:
                        out[q, a, b] = d
    return out


@kernel
def _graph_csr(lookup, cells, offsets, lengths, depth):
    """The interior's graph as CSR arrays, each edge in both directions, costing ``length /
    mean depth``: each voxel's row lists its neighbours at the 13 forward ``offsets``, then
    those at the 13 backward ones, each part by ascending index (the order in which
    ``dijkstra(..., directed=False)`` scans the forward graph's row and then its transpose's,
    so a directed search on these rows takes the same steps). ``forward``: how many of each
    row's entries are forward edges."""
    n = cells.shape[0]
    m = offsets.shape[0]
    indptr = np.zeros(n + 1, dtype=np.int64)
    forward = np.zeros(n, dtype=np.int64)
    indices = np.empty(2 * m * n, dtype=np.int64)
    data = np.empty(2 * m * n, dtype=np.float64)
    e = 0
    for r in range(n):
        for sign in (1, -1):
            start = e
            for step in range(m):
                # Backward offsets last to first: their neighbours come ascending too.
                o = step if sign == 1 else m - 1 - step
                c = lookup[cells[r, 0] + sign * offsets[o, 0], cells[r, 1] + sign * offsets[o, 1],
                           cells[r, 2] + sign * offsets[o, 2]]
                if c >= 0:
                    # The forward edge's cost, its two ends in the same order both ways.
                    if sign == 1:
                        cost = lengths[o] / (0.5 * (depth[r] + depth[c]))
                    else:
                        cost = lengths[o] / (0.5 * (depth[c] + depth[r]))
                    slot = e
                    while slot > start and indices[slot - 1] > c:
                        indices[slot] = indices[slot - 1]
                        data[slot] = data[slot - 1]
                        slot -= 1
                    indices[slot] = c
                    data[slot] = cost
                    e += 1
            if sign == 1:
                forward[r] = e - start
        indptr[r + 1] = e
    return indptr, indices[:e].copy(), data[:e].copy(), forward


@kernel
def _both_ways(indptr, indices, data, back_indptr, back_indices, back_data):
    """CSR rows of a graph searched both ways: each row's entries of the graph, then those of
    its transpose (``back_*``), in the order ``dijkstra(..., directed=False)`` scans them."""
    n = len(indptr) - 1
    out_ptr = np.zeros(n + 1, dtype=np.int64)
    out_idx = np.empty(len(indices) + len(back_indices), dtype=np.int64)
    out_dat = np.empty(len(indices) + len(back_indices), dtype=np.float64)
    e = 0
    for v in range(n):
        for k in range(indptr[v], indptr[v + 1]):
            out_idx[e] = indices[k]
            out_dat[e] = data[k]
            e += 1
        for k in range(back_indptr[v], back_indptr[v + 1]):
            out_idx[e] = back_indices[k]
            out_dat[e] = back_data[k]
            e += 1
        out_ptr[v + 1] = e
    return out_ptr, out_idx, out_dat


@kernel
def _cheapest_tree(indptr, indices, data, source):
    """Each node's predecessor on its cheapest path from ``source`` (-9999 at the source and
    where none reaches), Dijkstra's search over CSR rows (scanned in their order).

    The heap holds each reached, unsettled node once, keyed by (cost so far, node), the larger
    node first on equal costs: the order in which ``scipy.sparse.csgraph.dijkstra`` settles
    nodes, so the tree is its tree, tie for tie (checked against it in
    ``tests/test_body_limbs.py``)."""
    n = len(indptr) - 1
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, dtype=np.int64)
    done = np.zeros(n, dtype=np.bool_)
    heap = np.empty(n, dtype=np.int64)          # nodes
    key = np.empty(n, dtype=np.float64)         # their costs, beside them
    where = np.full(n, -1, dtype=np.int64)      # each node's slot in the heap
    dist[source] = 0.0
    heap[0] = source
    key[0] = 0.0
    where[source] = 0
    size = 1
    while size > 0:
        v = heap[0]
        d = key[0]
        where[v] = -1
        done[v] = True
        size -= 1
        if size > 0:
            # The last node sifted down from the root.
            u = heap[size]
            du = key[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and (key[c + 1] < key[c] or (key[c + 1] == key[c]
                                                               and heap[c + 1] > heap[c])):
                    c += 1
                if key[c] < du or (key[c] == du and heap[c] > u):
                    heap[i] = heap[c]
                    key[i] = key[c]
                    where[heap[i]] = i
                    i = c
                else:
                    break
            heap[i] = u
            key[i] = du
            where[u] = i
        for e in range(indptr[v], indptr[v + 1]):
            w = indices[e]
            if done[w]:
                continue
            nd = d + data[e]
            if nd < dist[w]:
                dist[w] = nd
                pred[w] = v
                i = where[w]
                if i < 0:
                    i = size
                    size += 1
                # Sifted up from its slot (a new node from the end).
                while i > 0:
                    p = (i - 1) // 2
                    if nd < key[p] or (nd == key[p] and w > heap[p]):
                        heap[i] = heap[p]
                        key[i] = key[p]
                        where[heap[i]] = i
                        i = p
                    else:
                        break
                heap[i] = w
                key[i] = nd
                where[w] = i
    return pred


def _bridge(points, rows, cols, costs, label, count, h):
    """Edges joining the graph's pieces (``label``, ``count`` of them, 26-connected): each
    piece to the rest at its closest voxel pair, costed as a step through one voxel's depth
    per voxel of gap."""
    sizes = np.bincount(label, minlength=count)
    main = int(np.argmax(sizes))
    joined = label == main
    extra_r, extra_c, extra_w = [], [], []
    order = np.argsort(-sizes, kind="stable")
    for piece in order:
        if piece == main:
            continue
        inside = np.flatnonzero(label == piece)
        rest = np.flatnonzero(joined)
        gap, nearest = cKDTree(points[rest]).query(points[inside])
        k = int(np.argmin(gap))
        extra_r.append(int(inside[k]))
        extra_c.append(int(rest[nearest[k]]))
        extra_w.append(float(gap[k]) / h)
        joined[inside] = True
    return (np.concatenate([rows, extra_r]), np.concatenate([cols, extra_c]),
            np.concatenate([costs, extra_w]))


def _arclength(points, predecessor, core):
    """Euclidean length of each voxel's tree path from the core."""
    n = len(points)
    out = np.full(n, np.nan)
    out[core] = 0.0
    parent = predecessor.copy()
    parent[core] = core
    reached = parent >= 0
    step = np.zeros(n)
    step[reached] = np.linalg.norm(points[reached] - points[parent[reached]], axis=1)
    # Resolve by pointer jumping: length to the root = own step + parent's length.
    total = step.copy()
    anc = np.where(reached, parent, core)
    for _ in range(64):
        done = anc == core
        if done.all():
            break
        total = np.where(done, total, total + total[anc])
        anc = np.where(done, anc, anc[anc])
    out = np.where(reached, total, np.inf)
    out[core] = 0.0
    return out


class End(NamedTuple):
    """A limb end: its voxel, where its branch leaves a longer one, and the branch's length
    (a named tuple: a body has a thousand of them, made in a loop)."""

    voxel: int
    joint: int
    length: float


def limb_ends(interior: Interior, min_branch: float = MIN_BRANCH) -> list:
    """The tree's far ends whose branches are at least ``min_branch`` of the body's size,
    longest path first.

    The tree is cut into branches by its longest paths: every voxel passes on, towards the
    core, the farthest leaf below it; where two meet, the nearer leaf's branch ends there
    (its ``joint``) and the farther one's goes on. So every leaf is weighed, however many
    small ones (the folds of a shoe) lie farther out.

    Returns
    -------
    Ends
        A sequence of :class:`End`.
    """
    arc = interior.arclength
    order = np.flatnonzero(np.isfinite(arc))
    order = order[np.argsort(-arc[order], kind="stable")]
    leaf, joint = _branches(order, interior.predecessor, arc)
    length = arc[leaf] - arc[joint]
    keep = np.flatnonzero(length >= min_branch * interior.size)
    keep = keep[np.lexsort((leaf[keep], -arc[leaf[keep]]))]
    return Ends(voxel=leaf[keep], joint=joint[keep], length=length[keep])


class Ends(Sequence):
    """Limb ends as arrays (a body has a thousand of them), a read-only sequence of
    :class:`End` made one at a time when asked for.

    Attributes
    ----------
    voxel, joint : (e,) int64
    length : (e,) float64
    """

    def __init__(self, voxel, joint, length):
        self.voxel, self.joint, self.length = voxel, joint, length

    def __len__(self) -> int:
        return len(self.voxel)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        return End(int(self.voxel[k]), int(self.joint[k]), float(self.length[k]))


@kernel
def _branches(order, predecessor, arc):
    """The tree's branches (see :func:`limb_ends`): ``(leaf, joint)`` arrays, one per leaf, in
    the order they end. ``order``: the reached voxels, farthest first."""
    best = np.full(len(arc), -1, dtype=np.int64)
    leaf = np.empty(len(order), dtype=np.int64)
    joint = np.empty(len(order), dtype=np.int64)
    e = 0
    for v in order:
        if best[v] < 0:
            best[v] = v
        p = predecessor[v]
        if p < 0:
            leaf[e] = best[v]
            joint[e] = v
            e += 1
            continue
        if best[p] < 0:
            best[p] = best[v]
        elif arc[best[v]] > arc[best[p]]:
            leaf[e] = best[p]
            joint[e] = p
            e += 1
            best[p] = best[v]
        else:
            leaf[e] = best[v]
            joint[e] = p
            e += 1
    return leaf[:e].copy(), joint[:e].copy()


#: Two limbs' paths meet where one comes within this many voxels of the other or of the mirror
#: plane.
MEET_GAP = 1.5


def meeting(interior: Interior, a: int, b: int) -> int:
    """Where the tree paths of the mirror limbs ending at ``a`` and ``b`` meet: the first voxel
    of ``a``'s path to the core within :data:`MEET_GAP` voxels of ``b``'s path or of the
    mirror plane (the crotch of two legs, the chest between two arms), not the voxel where
    the tree joins them (paths through a wide body run side by side to the core)."""
    path_a, path_b = interior.path(a), interior.path(b)
    gap = MEET_GAP * interior.spacing
    near, _ = cKDTree(interior.frame[path_b]).query(interior.frame[path_a])
    close = (near <= gap) | (np.abs(interior.frame[path_a, 0]) <= gap)
    hit = np.flatnonzero(close)
    return int(path_a[hit[0]]) if len(hit) else interior.core


def between(interior: Interior, start: int, end: int) -> np.ndarray:
    """Voxel indices of the tree path from ``start`` to ``end``, in order."""
    pa = interior.path(start).tolist()
    pb = interior.path(end).tolist()
    index_a = {v: k for k, v in enumerate(pa)}
    for k, v in enumerate(pb):
        if v in index_a:
            return np.asarray(pa[:index_a[v] + 1] + pb[:k][::-1], dtype=np.int64)
    return np.asarray(pa + pb[::-1], dtype=np.int64)


#: The top of the head is the highest interior voxel within this fraction of the body's size
#: of the mirror plane.
HEAD_BAND = 0.1


def top_of_head(interior: Interior) -> End:
    """The highest interior voxel near the mirror plane (within :data:`HEAD_BAND`), as an end:
    the head's end whether or not the tree has a long branch into it (a big head holds the
    tree's core)."""
    frame = interior.frame
    near = np.flatnonzero(np.abs(frame[:, 0]) <= HEAD_BAND * interior.size)
    if not len(near):
        near = np.arange(len(frame))
    voxel = int(near[np.argmax(frame[near, 1])])
    return End(voxel=voxel, joint=interior.core, length=float(interior.arclength[voxel]))


#: Leg pairs of a many-legged body, at most (a spider's four).
MAX_LEG_PAIRS = 4


def assign_ends(interior: Interior, ends: list, plan: str) -> dict:
    """Which limb end is which, for a body plan.

    Humanoid: ``foot.L/R`` the toe (the frontmost of the ends within two voxels of the lowest) of the low ends on each side, ``head`` the
    top of the head (:func:`top_of_head`), ``hand.L/R`` the end farthest from the mirror
    plane of the rest on each side above the feet. Quadruped: on each side the toe (the frontmost of the ends within two voxels of the lowest) of the ends off the plane in the front half of the
    body's box the ``front_foot``, of those in the back half the ``back_foot``, ``head`` the
    frontmost of the rest, ``tail`` the hindmost central one. Winged: ``foot`` as a
    humanoid's, ``wing`` the longest of the rest per side, then head and tail as a
    quadruped's. Multilegged: ``leg{k}`` the longest low side branches (up to
    :data:`MAX_LEG_PAIRS` per side) paired front to back.
    Limbless: ``head`` and ``tail``, the two ends of the longest path along the front axis.

    Returns
    -------
    dict of str to End
        Keys such as ``foot.L``, ``hand.R``, ``head``, ``tail``, ``front_foot.L``; a limb not
        found has no key.
    """
    frame = interior.frame
    size = interior.size
    out: dict = {}
    n = len(ends)
    if not isinstance(ends, Ends):
        ends = Ends(np.array([e.voxel for e in ends], dtype=np.int64),
                    np.array([e.joint for e in ends], dtype=np.int64),
                    np.array([e.length for e in ends], dtype=np.float64))
    tips = frame[ends.voxel] if n else np.zeros((0, 3))
    x, y, z = tips[:, 0], tips[:, 1], tips[:, 2]
    lengths = ends.length
    central = 0.04 * size
    side = np.where(x > central, 1, np.where(x < -central, -1, 0))
    free = np.ones(n, dtype=bool)
    sign = {"L": 1, "R": -1}

    # Candidates are the free ends where a mask holds, in ascending order; a choice by the
    # largest (smallest) key takes the first such end, as max() (min()) over the list would.
    def cands(mask):
        return np.flatnonzero(free & mask)

    def first_max(c, key):
        return int(c[int(np.argmax(key[c]))])

    def first_min(c, key):
        return int(c[int(np.argmin(key[c]))])

    def take(key, k):
        out[key] = ends[k]
        free[k] = False

    def toe(c):
        """Of limb ends at a foot, the toe: the frontmost of those within two voxels of the
        lowest (a shoe's or a paw's folds make ends of their own); ties the first."""
        near = c[y[c] <= float(y[c].min()) + 2.0 * interior.spacing]
        return first_max(near, z)

    if plan in ("humanoid", "winged"):
        low = 0.35 * frame[:, 1].max()
        feet = []
        for s in ("L", "R"):
            c = cands((side == sign[s]) & (y < low))
            if len(c):
                k = toe(c)
                take(f"foot.{s}", k)
                feet.append(k)
        if plan == "humanoid":
            out["head"] = top_of_head(interior)
            feet_y = max([float(y[k]) for k in feet] or [0.0])
            for s in ("L", "R"):
                c = cands((side == sign[s]) & (y > feet_y + 0.1 * size))
                if len(c):
                    take(f"hand.{s}", first_max(c, np.abs(x)))
            return out
        for s in ("L", "R"):
            c = cands(side == sign[s])
            if len(c):
                take(f"wing.{s}", first_max(c, lengths))
    if plan == "quadruped":
        low = 0.4 * frame[:, 1].max()
        for s in ("L", "R"):
            c = cands((side == sign[s]) & (y < low))
            # The lowest end of a side in the front half of the body and in the back half
            # (of its box along the front): its feet (not two tips of one hoof or paw).
            fore, hind = c[z[c] >= 0.0], c[z[c] < 0.0]
            if len(fore) and len(hind):
                front, back = toe(fore), toe(hind)
                take(f"front_foot.{s}", front)
                take(f"back_foot.{s}", back)
    if plan in ("quadruped", "winged"):
        c = cands(np.abs(x) < 0.15 * size)
        if len(c):
            take("head", first_max(c, z + 0.5 * y))
        c = cands((np.abs(x) < 0.15 * size) & (z < 0))
        if len(c):
            take("tail", first_min(c, z))
        return out
    if plan == "multilegged":
        low = 0.5 * frame[:, 1].max()
        # The longest low branches of a side are its legs (at most MAX_LEG_PAIRS), front first.
        per_side = {}
        for s in "LR":
            c = cands((side == sign[s]) & (y < low))
            legs = c[np.lexsort((c, -lengths[c]))][:MAX_LEG_PAIRS]
            per_side[s] = legs[np.lexsort((legs, -z[legs]))].tolist()
        pairs = min(len(per_side["L"]), len(per_side["R"]))
        for s in "LR":
            for pair, k in enumerate(per_side[s][:pairs]):
                take(f"leg{pair + 1}.{s}", k)
        c = cands(np.abs(x) < 0.15 * size)
        if len(c):
            take("head", first_max(c, z))
        return out
    if plan == "limbless" and n:
        take("head", first_max(cands(np.ones(n, dtype=bool)), z))
        c = cands(np.ones(n, dtype=bool))
        if len(c):
            take("tail", first_min(c, z))
    return out


def polyline_at(points: np.ndarray, t: float) -> np.ndarray:
    """The point at arc-length fraction ``t`` (clipped to [0, 1]) of a ``(k, 3)`` polyline."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 1:
        return points[0].copy()
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0:
        return points[0].copy()
    s = float(np.clip(t, 0.0, 1.0)) * cum[-1]
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    u = (s - cum[k]) / seg[k] if seg[k] > 0 else 0.0
    return points[k] + u * (points[k + 1] - points[k])


def project(points: np.ndarray, q: np.ndarray) -> tuple[float, np.ndarray]:
    """Arc-length fraction of the polyline point nearest ``q``, and that point."""
    points = np.asarray(points, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if len(points) == 1:
        return 0.0, points[0].copy()
    a, b = points[:-1], points[1:]
    d = b - a
    seg2 = np.einsum("ij,ij->i", d, d)
    u = np.clip(np.einsum("ij,ij->i", q - a, d) / np.where(seg2 > 0, seg2, 1.0), 0.0, 1.0)
    near = a + u[:, None] * d
    k = int(np.argmin(np.linalg.norm(near - q, axis=1)))
    seg = np.sqrt(seg2)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    return (float((cum[k] + u[k] * seg[k]) / total) if total > 0 else 0.0), near[k]


def smooth(points: np.ndarray, passes: int = 2) -> np.ndarray:
    """A voxel path's ``(k, 3)`` points with each interior point averaged with its neighbours
    ``passes`` times (ends kept): a staircase of voxel centres to a curve."""
    out = np.asarray(points, dtype=np.float64).copy()
    for _ in range(passes):
        if len(out) < 3:
            break
        out[1:-1] = 0.25 * out[:-2] + 0.5 * out[1:-1] + 0.25 * out[2:]
    return out
