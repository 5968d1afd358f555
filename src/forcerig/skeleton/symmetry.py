"""Symmetry: the mirror plane of a voxel set, mirror-symmetric joints, and limbs restored from
their mirror image."""

from __future__ import annotations

import numpy as np
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from ..core.compiled import kernel
from .chains import Chain, arc_lengths, chain_degrees
from .graph import ThinnedGraph

#: The least intersection over union of the interior voxels and their mirror image for a
#: mirror plane (:func:`mirror_plane`), at which the skeleton makes its joints mirror-symmetric
#: (:func:`symmetrize_joints`) and ``mirror_limbs`` restores limbs; the placement's features use
#: the same plane. Thinning breaks ties in grid order, so the two halves of a symmetric body
#: come out slightly different without it. Off, on the 62 artist-rigged models
#: (``benchmarks/ablation.py``): 35 models change by a few thousandths of CD-J2J either way
#: (15 better, 20 worse), the medians do not; what it buys is symmetry itself, the mirrored
#: joints an animator expects on a symmetric character.
MIRROR_IOU = 0.9


def mirror_plane(interior: np.ndarray, *, min_iou: float = MIRROR_IOU,
                 search: int = 8):
    """The grid-axis mirror plane of a voxel set, when it has one.

    For each axis, planes normal to it at multiples of half a voxel (so that the reflection
    ``i -> m - i`` maps voxels onto voxels) within ``search`` half-voxels of the voxels' centre
    of mass (a tail curled to one side moves the centre of mass off the body's plane); the
    set's symmetry about a plane is the intersection over union of the set and its reflection.
    The plane of highest IoU is returned when that is at least ``min_iou``.

    Parameters
    ----------
    interior : (nx, ny, nz) bool
    min_iou : float
        In [0, 1].
    search : int
        Half-voxels either side of the centre of mass.

    Returns
    -------
    (axis, m, iou) or None
        Voxel index ``i`` along ``axis`` reflects to ``m - i``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; the symmetry rule is this project's (an animator expects
       a symmetric model to get a symmetric skeleton).
    """
    interior = np.asarray(interior, dtype=bool)
    total = int(np.count_nonzero(interior))
    if total == 0:
        return None
    best = None
    # A sparse set (a slender model in its box) is counted voxel by voxel, a dense one slice
    # by slice; the counts are the same.
    voxels = np.argwhere(interior) if 10 * total < interior.size else None
    for axis in range(3):
        a = np.moveaxis(interior, axis, 0)
        n = a.shape[0]
        # Voxels per slice (exact counts either way).
        profile = np.bincount(voxels[:, axis], minlength=n) if voxels is not None \
            else a.reshape(n, -1).sum(axis=1)
        centre = int(np.round(2.0 * (profile @ np.arange(n)) / total))
        planes = np.arange(centre - search, centre + search + 1)
        if voxels is not None:
            overlaps = _mirror_overlaps(interior, voxels, axis, planes).tolist()
        for p, m in enumerate(planes.tolist()):
            # Voxel i meets its mirror m - i; both in the grid for max(0, m - n + 1) <= i
            # <= min(n - 1, m).
            lo, hi = max(0, m - n + 1), min(n - 1, m)
            if hi < lo:
                continue
            if voxels is not None:
                both = overlaps[p]
            else:
                both = int(np.count_nonzero(a[lo:hi + 1] & a[m - lo:m - hi - 1 if m - hi > 0
                                                           else None:-1]))
            iou = both / (2 * total - both)
            if best is None or iou > best[2]:
                best = (axis, m, iou)
    return best if best[2] >= min_iou else None


def mirror_limbs(graph: ThinnedGraph, chains: list, grid, axis: int, m: int, *,
                 reach: float = 3.0) -> list:
    """Give a limb kept on one side of a mirror plane its mirror image where the clean-up
    pruned it (a cow's second horn, an ear).

    The clean-up passes decide each twig on its own, and thinning breaks ties in grid order,
    so on a symmetric body one of two mirrored horns can fall below a spur test the other
    passes. For every leaf joint off the plane (``i -> m - i`` along ``axis``), when no point
    of the chains lies within ``reach`` voxels of its reflection but a thinned point does,
    the thinned path from that point to the nearest point of the chains becomes a new leaf
    chain, when its length is within half and twice the kept limb's (along its chain from
    the leaf to the point nearest the reflection of the new limb's attachment); a chain it
    meets in its middle is split there.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    grid : Grid
    axis, m : int
        From :func:`mirror_plane`.
    reach : float
        Voxels.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    h = float(grid.voxel_size)
    plane = float(grid.origin[axis]) + (0.5 * m + 0.5) * h
    positions = graph.positions
    chains = list(chains)
    for _ in range(len(chains)):  # each round adds at most one limb
        degree = chain_degrees(chains)
        on_chains = np.unique(np.concatenate([np.asarray(c.path) for c in chains]))
        tree = cKDTree(positions[on_chains])
        added = False
        for chain in sorted(chains, key=lambda c: (int(c.start), int(c.end))):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            for leaf in (int(chain.path[0]), int(chain.path[-1])):
                if degree.get(leaf, 0) != 1 or abs(positions[leaf, axis] - plane) < reach * h:
                    continue
                mirrored = positions[leaf].copy()
                mirrored[axis] = 2.0 * plane - mirrored[axis]
                if tree.query(mirrored)[0] <= reach * h:
                    continue
                gap, start = cKDTree(positions).query(mirrored)
                if gap > reach * h:
                    continue
                distance, predecessor = dijkstra(graph.adjacency, directed=False,
                                                 indices=int(start), return_predecessors=True)
                reached = distance[on_chains]
                if not np.isfinite(reached).any():
                    continue
                target = int(on_chains[int(np.argmin(reached))])
                length = float(distance[target])
                # The kept limb's own length: along its chain from the leaf to the point
                # nearest the reflection of where the new limb attaches.
                path = np.asarray(chain.path) if leaf == int(chain.path[-1]) \
                    else np.asarray(chain.path)[::-1]
                anchor = positions[target].copy()
                anchor[axis] = 2.0 * plane - anchor[axis]
                k = int(np.argmin(np.linalg.norm(positions[path] - anchor, axis=1)))
                own = float(arc_lengths(positions, path[k:])[-1]) if k < len(path) - 1 else 0.0
                if not 0.5 * own <= length <= 2.0 * own:
                    continue
                path = [target]
                while path[-1] != int(start):
                    path.append(int(predecessor[path[-1]]))
                chains = _split_at(chains, target)
                chains.append(Chain(target, int(start), np.array(path, dtype=np.int64)))
                added = True
                break
            if added:
                break
        if not added:
            break
    return chains


def _split_at(chains: list, node: int) -> list:
    """Split the chain that passes through ``node`` in its middle into two chains there."""
    out = []
    for chain in chains:
        path = np.asarray(chain.path)
        inner = np.flatnonzero(path[1:-1] == node) + 1 if len(path) > 2 else []
        if len(inner) == 0:
            out.append(chain)
            continue
        k = int(inner[0])
        out.append(Chain(int(path[0]), node, path[:k + 1].copy()))
        out.append(Chain(node, int(path[-1]), path[k:].copy()))
    return out


def grid_mirror_plane(grid, *, min_iou: float = MIRROR_IOU):
    """:func:`mirror_plane` of a grid's interior, computed once per grid (the placement's
    features and the symmetry rule both ask for it).

    Returns
    -------
    (axis, m, iou) or None
    """
    known = grid.__dict__.get("_mirror_plane")
    if known is None:
        known = mirror_plane(grid.interior, min_iou=0.0)
        object.__setattr__(grid, "_mirror_plane", known)  # a cache, not a field
    return known if known is not None and known[2] >= min_iou else None


@kernel
def _mirror_overlaps(interior, voxels, axis, planes):
    """For each plane ``m``, the voxels whose mirror ``i -> m - i`` along ``axis`` is in the
    grid and interior too (:func:`mirror_plane`'s overlap of the set and its reflection)."""
    n = interior.shape[axis]
    out = np.zeros(planes.shape[0], dtype=np.int64)
    for v in range(voxels.shape[0]):
        i, j, k = voxels[v, 0], voxels[v, 1], voxels[v, 2]
        for p in range(planes.shape[0]):
            if axis == 0:
                mirror = planes[p] - i
                if 0 <= mirror < n and interior[mirror, j, k]:
                    out[p] += 1
            elif axis == 1:
                mirror = planes[p] - j
                if 0 <= mirror < n and interior[i, mirror, k]:
                    out[p] += 1
            else:
                mirror = planes[p] - k
                if 0 <= mirror < n and interior[i, j, mirror]:
                    out[p] += 1
    return out


def symmetrize_joints(field, rows: np.ndarray, axis: int, m: int, iou: float = 1.0):
    """Move mirror-paired joints to mirror positions about the plane ``i -> m - i``.

    Two joints pair when each is the other's nearest joint to its reflection, within the
    larger of two voxels and its surface distance. A pair moves to ``(a + R b) / 2`` and its
    reflection (rounded to voxels); a joint paired with itself (on the plane) moves onto the
    plane when ``m`` is even. A move is made only when the new voxels are interior and free.

    Parameters
    ----------
    field : ForceField
    rows : (j,) int
        Joints as indices into the field's points.
    axis, m : int
        From :func:`mirror_plane`.
    iou : float
        Unused (the third value :func:`mirror_plane` returns).

    Returns
    -------
    (j,) int64
        The joints, in the same order.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    grid = field.grid
    rows = np.array(rows, dtype=np.int64)
    if len(rows) == 0:
        return rows
    lookup = grid.row_index
    voxels = np.asarray(grid.voxels, dtype=np.int64)[rows]
    mirrored = voxels.copy()
    mirrored[:, axis] = m - mirrored[:, axis]
    reach = np.maximum(2.0, np.asarray(field.shortest, dtype=np.float64)[rows]
                       / grid.voxel_size)
    gap, partner = cKDTree(voxels).query(mirrored)
    taken = set(rows.tolist())

    def free(index):
        if (index < 0).any() or (index >= np.array(grid.shape)).any():
            return -1
        row = int(lookup[tuple(index)])
        return row

    for a in range(len(rows)):
        b = int(partner[a])
        if gap[a] > reach[a] or partner[b] != a or gap[b] > reach[b] or b < a:
            continue
        if a == b:
            if m % 2:
                continue
            target = voxels[a].copy()
            target[axis] = m // 2
            row = free(target)
            if row >= 0 and (row == rows[a] or row not in taken):
                taken.discard(int(rows[a]))
                rows[a] = row
                taken.add(row)
            continue
        target = np.floor(0.5 * (voxels[a] + mirrored[b]) + 0.5).astype(np.int64)
        other = target.copy()
        other[axis] = m - other[axis]
        ra, rb = free(target), free(other)
        if ra < 0 or rb < 0 or ra == rb:
            continue
        if (ra != rows[a] and ra in taken) or (rb != rows[b] and rb in taken):
            continue
        taken.discard(int(rows[a]))
        taken.discard(int(rows[b]))
        rows[a], rows[b] = ra, rb
        taken.update((ra, rb))
    return rows
