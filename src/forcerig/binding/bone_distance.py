"""Distances from the skin's vertices to the joints' targets, for binding (stage 11, paper §3.4).

:func:`euclidean_nearest` measures the straight line, as the paper does; :func:`volume_nearest`
the distance inside the model (the straight one where the straight line stays inside, else the
shortest path through the interior voxels, Dionne and de Lasa's geodesic voxel binding). Both
return each vertex's k nearest joints, nearest first, where a joint's distance is to the
nearest of its segments ``a[t]``-``b[t]`` (``owner[t]`` the joint; see
:func:`forcerig.binding.skinning.bind`'s Notes for the volume search).

References
----------
.. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using Repulsive
   Force Field. Pacific Graphics 2003, §3.4.
.. [2] Dijkstra. A note on two problems in connexion with graphs. Numerische Mathematik 1,
   1959 (shortest paths; here multi-source, keeping the k nearest sources of each node).
.. [3] Dial. Algorithm 360: Shortest-path forest with topological ordering. Communications
   of the ACM 12(11), 1969 (the bucket queue).
.. [4] Dionne, de Lasa. Geodesic Voxel Binding for Production Character Meshes. SCA 2013.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from ..core.errors import OptionError

#: Largest dense (interior voxels x joints) table of tentative distances the volume distance may
#: allocate, in bytes.
MAX_TABLE_BYTES = 2**30

#: The volume distance searches this many joints more than it keeps, then re-ranks them.
EXTRA_CANDIDATES = 1

#: A path through the volume no longer than ``(1 + VISIBLE_RATIO) * straight + VISIBLE_VOXELS *
#: voxel_size`` means the straight line stays inside (the 26-neighbour grid path is up to 8%
#: longer than the straight line, and vertices sit up to a voxel from the nearest interior
#: centre): the straight distance is used there, exact, and the path's length elsewhere.
VISIBLE_RATIO = 0.1
VISIBLE_VOXELS = 2.0


def euclidean_nearest(points, a, b, owner, n_joints, k):
    """The k nearest joints of each point by straight-line distance to their targets.

    Parameters
    ----------
    points : (m, 3) float
    a, b : (t, 3) float
        The targets' segments (degenerate for a joint's own position).
    owner : (t,) int
        The joint each segment belongs to, in ``[0, n_joints)``.
    n_joints : int
    k : int
        At most ``n_joints``.

    Returns
    -------
    index : (m, k) int64
        Nearest first, equal distances to the lower joint index; -1 where unreachable.
    dist : (m, k) float64
        The distance to the nearest segment of each (inf where unreachable).
    """
    return _k_smallest(_owner_distances(points, a, b, owner, n_joints), k)


@numba.njit(cache=True, inline="always")
def _segment_distance2(px, py, pz, a, b, t):
    """Squared distance from ``(px, py, pz)`` to segment ``a[t]``-``b[t]``; where the closest
    point is an end, to that end exactly."""
    ax, ay, az = a[t, 0], a[t, 1], a[t, 2]
    bx, by, bz = b[t, 0], b[t, 1], b[t, 2]
    ex, ey, ez = bx - ax, by - ay, bz - az
    length2 = ex * ex + ey * ey + ez * ez
    u = 0.0
    if length2 > 0.0:
        u = ((px - ax) * ex + (py - ay) * ey + (pz - az) * ez) / length2
    if u <= 0.0:
        dx, dy, dz = px - ax, py - ay, pz - az
    elif u >= 1.0:
        dx, dy, dz = px - bx, py - by, pz - bz
    else:
        dx, dy, dz = px - (ax + u * ex), py - (ay + u * ey), pz - (az + u * ez)
    return dx * dx + dy * dy + dz * dz


@numba.njit(cache=True)
def _owner_distances(points, a, b, owner, n_joints):
    """``(m, n_joints)``: from each point, the distance to the nearest segment of each joint.

    Where the closest point of a segment is an end, the distance is to that end exactly, so
    that it ties exactly with a target at the same point.
    """
    m = points.shape[0]
    out = np.full((m, n_joints), np.inf)
    # Point by point, so that each point's row of ``out`` stays in cache (the minimum over a
    # joint's segments does not depend on their order). The root is monotonic: the nearest
    # segment's squared distance, rooted once, is the least of the rooted distances, to the bit.
    for i in range(m):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for t in range(a.shape[0]):
            d = _segment_distance2(px, py, pz, a, b, t)
            if d < out[i, owner[t]]:
                out[i, owner[t]] = d
        for o in range(n_joints):
            out[i, o] = np.sqrt(out[i, o])
    return out


@numba.njit(cache=True)
def _owner_distances_of(points, a, b, owner, n_joints, index):
    """``(m, c)``: ``_owner_distances(...)[i, index[i, j]]``, computing only those entries."""
    # The segments of each joint, by a counting sort on the owner.
    start = np.zeros(n_joints + 1, dtype=np.int64)
    for t in range(owner.shape[0]):
        start[owner[t] + 1] += 1
    for o in range(n_joints):
        start[o + 1] += start[o]
    fill = start[:-1].copy()
    segments = np.empty(owner.shape[0], dtype=np.int64)
    for t in range(owner.shape[0]):
        segments[fill[owner[t]]] = t
        fill[owner[t]] += 1
    m, c = index.shape
    out = np.empty((m, c))
    for i in range(m):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for j in range(c):
            o = index[i, j]
            best = np.inf
            for e in range(start[o], start[o + 1]):
                d = _segment_distance2(px, py, pz, a, b, segments[e])
                if d < best:
                    best = d
            out[i, j] = np.sqrt(best)
    return out


def _k_smallest(dist, k):
    """Indices and values of the k smallest of each row, nearest first, ties to the lower index
    (a stable sort). Values that are inf get index -1.

    A stable ``np.argsort`` of the whole row: a hand-written insertion of the k smallest saved
    0.7 ms of a 0.124 s rig on homer (0.6%), and only for the straight-line distance, which is
    not the default (``benchmarks/RESULTS.md``).
    """
    index = np.argsort(dist, axis=1, kind="stable")[:, :k]
    value = np.take_along_axis(dist, index, axis=1)
    return np.where(np.isfinite(value), index, -1).astype(np.int64), value


def volume_nearest(points, a, b, owner, n_joints, k, grid):
    """The k nearest joints of each point by shortest path through the interior voxels.

    Parameters as :func:`euclidean_nearest`, and ``grid`` (a :class:`forcerig.voxels.voxelize.Grid`
    of the model, in the points' unit-cube coordinates). Points that reach no joint through
    the volume (a part holding none) get their straight-line nearest.

    Returns
    -------
    index : (m, k) int64
        Nearest first, equal distances to the lower joint index; 0 where fewer than k are
        reached (their distance inf).
    dist : (m, k) float64

    Raises
    ------
    OptionError
        The table of tentative lengths would exceed :data:`MAX_TABLE_BYTES`.
    """
    from scipy.spatial import cKDTree

    n_nodes = grid.n_interior
    if n_nodes == 0:
        return euclidean_nearest(points, a, b, owner, n_joints, k)
    if n_nodes * n_joints * 8 > MAX_TABLE_BYTES:
        raise OptionError(
            f"volume binding over {n_nodes} interior voxels and {n_joints} joints needs "
            f"{n_nodes * n_joints * 8 / 2**30:.1f} GiB; use a larger voxel_size"
        )
    h = grid.voxel_size
    node_of = np.full(grid.shape, -1, dtype=np.int64)
    node_of[tuple(grid.voxels.T)] = np.arange(n_nodes)
    centers = grid.centers
    trees = []

    def tree():
        # Built only when a query falls outside the few voxels around a point (rare).
        if not trees:
            trees.append(cKDTree(centers))
        return trees[0]

    seed_node, seed_source, seed_dist = _seeds(a, b, owner, n_joints, grid, node_of, centers, tree)
    candidates = min(n_joints, k + EXTRA_CANDIDATES)
    seed_units = np.round(seed_dist / h * UNITS_PER_VOXEL).astype(np.int64)
    near_src, near_units = _k_nearest_sources(
        node_of, grid.voxels.astype(np.int64), seed_node, seed_source, seed_units,
        n_joints, candidates, _tentative_table(n_joints, n_nodes, seed_units),
    )
    near_dist = np.where(near_src >= 0, near_units * (h / UNITS_PER_VOXEL), np.inf)

    gap, voxel = _nearest_centres(points, grid, node_of, tree)
    index = near_src[voxel]
    path = near_dist[voxel] + gap[:, None]
    # Where the path through the volume is about as short as the straight line, the straight
    # line stays inside: use its exact length; elsewhere the path's.
    straight = _owner_distances_of(points, a, b, owner, n_joints, np.maximum(index, 0))
    visible = path <= (1.0 + VISIBLE_RATIO) * straight + VISIBLE_VOXELS * h
    dist = np.where(index < 0, np.inf, np.where(visible, straight, path))
    key = np.where(index < 0, n_joints, index)
    # Re-rank by the new distance, ties to the lower (deeper) joint number.
    index, dist = _rerank(index, dist, key, k)
    lost = index[:, 0] < 0
    if lost.any():
        e_index, e_dist = euclidean_nearest(points[lost], a, b, owner, n_joints, k)
        index[lost] = e_index
        dist[lost] = e_dist
    index = np.where(index >= 0, index, 0)
    return index, dist


@numba.njit(cache=True)
def _rerank(index, dist, key, k):
    """The first ``k`` of each row of ``index`` and ``dist`` ``(m, c)`` reordered by ``dist``,
    then ``key``, then position: ``np.lexsort((key, dist))`` row by row (a stable insertion
    sort of the few candidates), without the sort's and gathers' temporaries."""
    m, c = index.shape
    out_index = np.empty((m, k), dtype=index.dtype)
    out_dist = np.empty((m, k))
    order = np.empty(c, dtype=np.int64)
    for i in range(m):
        for j in range(c):
            slot = j
            while slot > 0 and (dist[i, j] < dist[i, order[slot - 1]]
                                or (dist[i, j] == dist[i, order[slot - 1]]
                                    and key[i, j] < key[i, order[slot - 1]])):
                order[slot] = order[slot - 1]
                slot -= 1
            order[slot] = j
        for j in range(k):
            out_index[i, j] = index[i, order[j]]
            out_dist[i, j] = dist[i, order[j]]
    return out_index, out_dist


def _seeds(a, b, owner, n_joints, grid, node_of, centers, tree):
    """Interior voxels within one voxel of each joint's targets, at their distance to them
    (``tree()`` gives a ``cKDTree`` of ``centers``, for joints far from the interior).

    Seeding the whole one-voxel tube around a target, at exact straight distances (rather than
    only the voxels it passes through) keeps the volume distance close to the straight one near
    the targets, so that ties between a bone and the joint at its end stay ties.
    """
    h = grid.voxel_size
    length = np.linalg.norm(b - a, axis=1)
    n_samples = np.ceil(length / (0.5 * h)).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(a)), n_samples)
    first = np.repeat(np.cumsum(n_samples) - n_samples, n_samples)
    u = (np.arange(len(seg)) - first) / np.maximum(n_samples[seg] - 1, 1)
    samples = a[seg] + u[:, None] * (b[seg] - a[seg])
    around = np.array(
        [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], dtype=np.int64
    )
    vox = (grid.voxel_of(samples)[:, None, :] + around[None, :, :]).reshape(-1, 3)
    seg = np.repeat(seg, len(around))
    valid = ((vox >= 0) & (vox < np.asarray(grid.shape))).all(axis=1)
    vox, seg = vox[valid], seg[valid]
    node = node_of[vox[:, 0], vox[:, 1], vox[:, 2]]
    inside = node >= 0
    node, seg = node[inside], seg[inside]
    d = np.linalg.norm(centers[node] - _closest_on_segment(centers[node], a[seg], b[seg]), axis=1)
    near = d <= h
    node, seg, d = node[near], seg[near], d[near]
    src = owner[seg]
    # Joints none of whose targets come near the interior: seed their nearest interior voxel.
    reached = np.zeros(n_joints, dtype=bool)
    reached[src] = True
    missing = np.flatnonzero(~reached)
    if len(missing):
        lost = np.flatnonzero(np.isin(owner, missing))
        lost_seg = np.repeat(lost, 9)
        t = np.tile(np.linspace(0.0, 1.0, 9), len(lost))
        probe = a[lost_seg] + t[:, None] * (b[lost_seg] - a[lost_seg])
        gap, nearest = tree().query(probe)
        extra_node, extra_src, extra_d = [], [], []
        for j in missing:
            mine = np.flatnonzero(owner[lost_seg] == j)
            best = mine[np.argmin(gap[mine])]
            extra_node.append(nearest[best])
            extra_src.append(j)
            extra_d.append(gap[best])
        node = np.concatenate([node, np.array(extra_node, dtype=np.int64)])
        src = np.concatenate([src, np.array(extra_src, dtype=np.int64)])
        d = np.concatenate([d, np.array(extra_d, dtype=np.float64)])
    # One seed per (joint, voxel), at the least distance.
    key = src * len(centers) + node
    order = np.lexsort((d, key))
    key, d = key[order], d[order]
    keep = np.r_[True, key[1:] != key[:-1]]
    key, d = key[keep], d[keep]
    return key % len(centers), key // len(centers), d


def _nearest_centres(points, grid, node_of, tree):
    """``cKDTree(grid.centers).query(points)``, the same distances and indices, found by
    searching the voxels around each point (:func:`_nearest_by_shells`); points with a tie or
    no interior voxel near them are left to the tree.

    A stand-in that earns its place: building and querying the tree would cost 2.0-3.1% of a
    whole rig on the benchmark meshes (``benchmarks/bench_bind.py``, ``benchmarks/RESULTS.md``).
    """
    gap, voxel = _nearest_by_shells(np.ascontiguousarray(points, dtype=np.float64),
                                    grid.origin, float(grid.voxel_size), node_of, grid.centers,
                                    _NEAREST_SHELLS)
    rest = np.flatnonzero(voxel < 0)
    if len(rest):
        gap[rest], voxel[rest] = tree().query(points[rest])
    return gap, voxel


#: :func:`_nearest_by_shells` searches this many shells of voxels around a point before it
#: leaves the point to the tree (a vertex of a part holding no interior voxel).
_NEAREST_SHELLS = 3


@numba.njit(cache=True)
def _nearest_by_shells(points, origin, h, node_of, centers, max_shell):
    """Nearest interior voxel centre of each point, searching shells of voxels outwards.

    Distances are computed as ``cKDTree`` computes them (squared differences summed in axis
    order, then the root), so they are the same to the bit. A centre in shell ``r + 1`` or
    beyond lies at least ``(r + 1/2) h`` from a point in the middle voxel, so the search stops
    once the best squared distance is below that. Where two centres tie for nearest, or none
    is found within ``max_shell`` shells, the point gets index -1.
    """
    m = points.shape[0]
    nx, ny, nz = node_of.shape
    gap = np.empty(m)
    index = np.full(m, -1, dtype=np.int64)
    for p in range(m):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        ci = min(max(int(np.floor((x - origin[0]) / h)), 0), nx - 1)
        cj = min(max(int(np.floor((y - origin[1]) / h)), 0), ny - 1)
        ck = min(max(int(np.floor((z - origin[2]) / h)), 0), nz - 1)
        best = np.inf
        best_node = -1
        tie = False
        for r in range(max_shell + 1):
            for i in range(max(ci - r, 0), min(ci + r, nx - 1) + 1):
                for j in range(max(cj - r, 0), min(cj + r, ny - 1) + 1):
                    for k in range(max(ck - r, 0), min(ck + r, nz - 1) + 1):
                        if max(abs(i - ci), abs(j - cj), abs(k - ck)) != r:
                            continue
                        node = node_of[i, j, k]
                        if node < 0:
                            continue
                        dx = x - centers[node, 0]
                        dy = y - centers[node, 1]
                        dz = z - centers[node, 2]
                        d = dx * dx
                        d += dy * dy
                        d += dz * dz
                        if d < best:
                            best = d
                            best_node = node
                            tie = False
                        elif d == best:
                            tie = True
            bound = (r + 0.5) * h
            if best_node >= 0 and best < bound * bound * (1.0 - 1e-9):
                if not tie:
                    gap[p] = np.sqrt(best)
                    index[p] = best_node
                break
    return gap, index


def _closest_on_segment(p, a, b):
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.einsum("ij,ij->i", p - a, ab) / length2
    u = np.where(length2 > 0, np.clip(np.nan_to_num(u), 0.0, 1.0), 0.0)
    closest = a + u[:, None] * ab
    closest = np.where((u >= 1.0)[:, None], b, closest)
    return np.where((u <= 0.0)[:, None], a, closest)


#: The volume distance counts lengths in 1/UNITS_PER_VOXEL of a voxel (bucket-queue Dijkstra):
#: grid steps of 1, sqrt(2) and sqrt(3) voxels are then exact to 0.4%.
UNITS_PER_VOXEL = 64

#: A grid step's length in units, by its squared length in voxels (1, 2, 3), rounded as
#: ``np.round`` does; a table, so the search kernel compiles no rounding (seconds on a first
#: run).
_STEP_UNITS = np.round(UNITS_PER_VOXEL * np.sqrt(np.arange(4.0))).astype(np.int64)


def _tentative_table(n_sources, n_nodes, seed_units):
    """The table of tentative lengths for :func:`_k_nearest_sources`, of
    :func:`_tentative_dtype`, filled with its largest value."""
    dtype = _tentative_dtype(n_nodes, seed_units)
    return np.full((n_sources, n_nodes), np.iinfo(dtype).max, dtype=dtype)


def _tentative_dtype(n_nodes, seed_units):
    """int32 when every length fits (a shortest path visits each node once, each step at most
    a voxel's diagonal), as on every grid but the largest that fit in memory; else int64."""
    step = int(np.ceil(UNITS_PER_VOXEL * np.sqrt(3)))
    longest = int(seed_units.max(initial=0)) + n_nodes * step
    return np.int32 if longest < np.iinfo(np.int32).max - 2 else np.int64


@intrinsic
def _prefetch(typingctx, array, i, j):
    """Ask the CPU to fetch ``array[i, j]`` (``array[i]`` if 1-D; ``j`` then unused) into its
    caches, and go on without waiting.

    LLVM's ``llvm.prefetch`` (for a read, into every cache level): a hint only, which changes
    no value and cannot fault.
    """

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        inds = [context.cast(builder, args[1 + axis], signature.args[1 + axis], types.intp)
                for axis in range(aryty.ndim)]
        ptr = cgutils.get_item_pointer2(
            context, builder, data=ary.data, shape=cgutils.unpack_tuple(builder, ary.shape),
            strides=cgutils.unpack_tuple(builder, ary.strides), layout=aryty.layout,
            inds=inds, wraparound=False, boundscheck=False,
        )
        byte_ptr = ir.IntType(8).as_pointer()
        int32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [byte_ptr, int32, int32, int32])
        # Named by llvmlite for its pointer kind: llvm.prefetch.p0 (opaque) or .p0i8 (typed).
        fn = builder.module.declare_intrinsic("llvm.prefetch", [byte_ptr], fnty)
        builder.call(fn, [builder.bitcast(ptr, byte_ptr), int32(0), int32(3), int32(1)])
        return context.get_dummy_value()

    return types.void(array, i, j), codegen


#: How many entries of a bucket ahead of the one it settles the volume search asks for that
#: entry's node data (nut's search: 0.085 s without, 0.075 s with; 4 to 16 all do as well).
PREFETCH_AHEAD = 8


@numba.njit(cache=True)
def _queue(bucket, fill, cap, slot, key):
    """Append ``key`` to ring bucket ``slot``, doubling every bucket's capacity when full."""
    if fill[slot] == cap:
        grown = np.empty((bucket.shape[0], 2 * cap), dtype=np.int64)
        # Element by element: numba's 2-D slice assignment costs seconds to compile.
        for row in range(bucket.shape[0]):
            for column in range(cap):
                grown[row, column] = bucket[row, column]
        bucket = grown
        cap *= 2
    bucket[slot, fill[slot]] = key
    fill[slot] += 1
    return bucket, cap


@numba.njit(cache=True)
def _grown(bucket, cap):
    """``bucket`` ``(ring, cap)`` copied into one of twice the capacity."""
    grown = np.empty((bucket.shape[0], 2 * cap), dtype=np.int64)
    # Element by element: numba's 2-D slice assignment costs seconds to compile.
    for row in range(bucket.shape[0]):
        for column in range(cap):
            grown[row, column] = bucket[row, column]
    return grown


@numba.njit(cache=True)
def _k_nearest_sources(node_of, voxels, seed_node, seed_source, seed_units, n_sources, k,
                       best):
    """Dijkstra from all sources at once, settling each node for at most k sources.

    Lengths are integers (see :data:`UNITS_PER_VOXEL`), so the queue is a ring of buckets, one
    per length (Dial's algorithm): every push and pop is O(1). Entries of one bucket are taken
    first in, first out, which is deterministic.

    ``best`` ``(n_sources, n)``, filled with its dtype's largest value, holds the tentative
    lengths per source, source-major (a settled node's neighbours are close in memory); below
    -1: queued seed; -1: settled. int32 (see :func:`_tentative_table`) halves the memory the
    search walks through at random, which is what it spends its time on.

    Returns ``(n, k)`` source indices (-1 where fewer than k reach the node) and lengths in
    units (-1 there), nearest first.
    """
    n = voxels.shape[0]
    nx, ny, nz = node_of.shape
    near_src = np.full((n, k), -1, dtype=np.int64)
    near_len = np.full((n, k), -1, dtype=np.int64)
    count = np.zeros(n, dtype=np.int32)
    offsets = np.empty((26, 3), dtype=np.int64)
    steps = np.empty(26, dtype=np.int64)
    m = 0
    for di in range(-1, 2):
        for dj in range(-1, 2):
            for dk in range(-1, 2):
                if di == 0 and dj == 0 and dk == 0:
                    continue
                offsets[m, 0] = di
                offsets[m, 1] = dj
                offsets[m, 2] = dk
                steps[m] = _STEP_UNITS[di * di + dj * dj + dk * dk]
                m += 1
    neighbours = np.full((n, 26), -1, dtype=np.int32)
    for v in range(n):
        i = voxels[v, 0]
        j = voxels[v, 1]
        l = voxels[v, 2]
        for o in range(26):
            ii = i + offsets[o, 0]
            jj = j + offsets[o, 1]
            ll = l + offsets[o, 2]
            if 0 <= ii < nx and 0 <= jj < ny and 0 <= ll < nz:
                neighbours[v, o] = node_of[ii, jj, ll]
    longest_seed = 0
    for t in range(seed_node.shape[0]):
        longest_seed = max(longest_seed, seed_units[t])
    # Entries pending in the ring all lie within [current, current + ring), so each bucket
    # holds entries of a single length: only their (source, node) key is stored.
    ring = longest_seed + _STEP_UNITS[3] + 1
    cap = 64
    bucket = np.empty((ring, cap), dtype=np.int64)
    fill = np.zeros(ring, dtype=np.int64)
    pending = 0
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        if seed_units[t] < best[s, v]:
            best[s, v] = seed_units[t]
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        length = seed_units[t]
        if best[s, v] != length:
            continue
        best[s, v] = -2 - length  # queued once
        bucket, cap = _queue(bucket, fill, cap, length % ring, (s << 32) | v)
        pending += 1
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        if best[s, v] < -1:
            best[s, v] = -2 - best[s, v]
    current = 0
    here = 0  # current % ring, kept without a division
    full = 0
    e = 0  # the next entry of bucket ``here`` (kept across a regrowth)
    while pending > 0 and full < n:
        d = current
        size = fill[here]  # no push lands in this bucket while it is taken (steps < ring)
        # The buckets are grown here, between settles, never inside the settling loop: with
        # the array rebound in that loop, numba's code for the loop ran 2.5 times slower (nut,
        # 0.21 s against 0.085 s). A settle pushes at most 26 entries, all into the buckets
        # one step length ahead, so ``room`` more pushes are safe before the next check.
        room = cap - 26
        for length in range(1, 4):
            slot = here + _STEP_UNITS[length]
            if slot >= ring:
                slot -= ring
            room = min(room, cap - 26 - fill[slot])
        pushed = 0
        grow = False
        while e < size and full < n:
            if pushed > room:
                grow = True
                break
            if e + PREFETCH_AHEAD < size:
                # The node data of an entry soon to come (a handful of cache lines, anywhere
                # in memory), fetched while this one settles rather than when it is reached.
                ahead = bucket[here, e + PREFETCH_AHEAD]
                _prefetch(best, ahead >> 32, ahead & 0xFFFFFFFF)
                _prefetch(count, ahead & 0xFFFFFFFF, 0)
                _prefetch(neighbours, ahead & 0xFFFFFFFF, 0)
                _prefetch(neighbours, ahead & 0xFFFFFFFF, 25)
                _prefetch(near_src, ahead & 0xFFFFFFFF, 0)
                _prefetch(near_len, ahead & 0xFFFFFFFF, 0)
            key = bucket[here, e]
            e += 1
            s = key >> 32
            v = key & 0xFFFFFFFF
            if d != best[s, v] or count[v] >= k:
                continue
            near_src[v, count[v]] = s
            near_len[v, count[v]] = d
            count[v] += 1
            if count[v] == k:
                full += 1
            best[s, v] = -1  # settled
            for o in range(26):
                u = neighbours[v, o]
                if u < 0 or count[u] >= k:
                    continue
                nd = d + steps[o]
                if nd < best[s, u]:
                    best[s, u] = nd
                    slot = here + steps[o]
                    if slot >= ring:
                        slot -= ring
                    bucket[slot, fill[slot]] = (s << 32) | u
                    fill[slot] += 1
                    pushed += 1
        pending += pushed
        if grow:
            bucket = _grown(bucket, cap)
            cap *= 2
            continue  # the same bucket, from entry e on
        pending -= size
        fill[here] = 0
        e = 0
        current += 1
        here += 1
        if here == ring:
            here = 0
    return near_src, near_len
