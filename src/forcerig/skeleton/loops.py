"""Loops of the skeleton (paper §3.3, Figure 5): the shape's own tunnel count and loops out and
back beside themselves."""

from __future__ import annotations

import numpy as np

from .thinning import label as label_parts
from .chains import Chain, arc_lengths
from .graph import ThinnedGraph


def euler_loops(points: np.ndarray) -> int:
    """Number of independent loops (tunnels) of a voxel set, from its Euler characteristic.

    The voxels are closed unit cubes (26-connected, with 6-connected empty space); the first
    Betti number is ``b1 = b0 + b2 - chi`` with ``chi = V - E + F - C`` counted on the cube
    complex, ``b0`` its parts and ``b2`` its cavities.

    Parameters
    ----------
    points : (nx, ny, nz) bool

    Returns
    -------
    int

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 and Figure 5 (the skeleton conforms to the model's topology:
       one loop for a genus-1 model, two for genus 2).
    """
    points = np.asarray(points, dtype=bool)
    if not points.any():
        return 0
    where = np.argwhere(points)
    lo = where.min(axis=0)
    hi = where.max(axis=0) + 1
    x = np.pad(points[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], 1)
    where = where - (lo - 1)  # indices into x
    cubes = len(where)

    # A cell of the lattice of dimension 3 - len(axes) exists where a voxel touches it: at
    # a voxel, or a voxel shifted by 1 along some of `axes`. Counted as distinct keys over
    # the set's voxels, not over the whole box (a skeleton is a few hundred voxels).
    ny, nz = x.shape[1], x.shape[2]
    key = (where[:, 0] * ny + where[:, 1]) * nz + where[:, 2]
    step = (ny * nz, nz, 1)

    def cells(axes):
        seen = np.zeros(x.size, dtype=bool)
        keys = [key]
        for axis in axes:
            keys = keys + [k + step[axis] for k in keys]
        for k in keys:
            seen[k] = True
        return int(np.count_nonzero(seen))

    faces = cells((0,)) + cells((1,)) + cells((2,))
    edges = cells((0, 1)) + cells((0, 2)) + cells((1, 2))
    vertices = cells((0, 1, 2))
    chi = vertices - edges + faces - cubes
    _, b0 = label_parts(x, 26)
    return int(b0 + _cavities(x, where) - chi)


def _cavities(x: np.ndarray, voxels: np.ndarray) -> int:
    """Number of 6-connected parts of the empty voxels of ``x`` (False on its border) that do
    not reach the border: the 6-connected parts of ``x == 0`` less one, counted without
    labelling the whole (dense) empty space. ``voxels`` are the set's indices (``argwhere``).

    An empty voxel with no set voxel between it and the border along some grid axis is
    outside; the rest (usually none) are labelled, and a part of them is a cavity when none
    of its voxels is next to an outside one.
    """
    # Along each grid line, the first and last set voxel (n and -1 on a line without one).
    first, last = [], []
    for axis in range(3):
        across = [a for a in range(3) if a != axis]
        line = (voxels[:, across[0]], voxels[:, across[1]])
        lo = np.full([x.shape[a] for a in across], x.shape[axis], dtype=np.int64)
        hi = np.full_like(lo, -1)
        np.minimum.at(lo, line, voxels[:, axis])
        np.maximum.at(hi, line, voxels[:, axis])
        first.append(lo)
        last.append(hi)
    # The voxels strictly between the two along axis 0, then kept when they are empty and
    # between the two along axes 1 and 2 too.
    j, k = np.nonzero(last[0] - first[0] > 1)
    gaps = last[0][j, k] - first[0][j, k] - 1
    start = np.repeat(first[0][j, k] + 1 - np.cumsum(gaps) + gaps, gaps)
    i = start + np.arange(len(start))
    j, k = np.repeat(j, gaps), np.repeat(k, gaps)
    keep = ~x[i, j, k] & (first[1][i, k] < j) & (j < last[1][i, k]) \
        & (first[2][i, j] < k) & (k < last[2][i, j])
    if not keep.any():
        return 0
    unknown = np.zeros(x.shape, dtype=bool)
    unknown[i[keep], j[keep], k[keep]] = True
    outside = ~(x | unknown)
    labels, n = label_parts(unknown, 6)
    near = np.zeros(x.shape, dtype=bool)
    for axis in range(3):
        near[(slice(None),) * axis + (slice(1, None),)] |= \
            outside[(slice(None),) * axis + (slice(None, -1),)]
        near[(slice(None),) * axis + (slice(None, -1),)] |= \
            outside[(slice(None),) * axis + (slice(1, None),)]
    reached = np.unique(labels[near & unknown])
    return int(n - np.count_nonzero(reached))


#: Voxels; :func:`fold_flat_loops`' ``max_opening`` in the skeleton (1.8 reaches the 26
#: neighbours of a voxel). Off (0) on the 62 artist-rigged models (``benchmarks/ablation.py``):
#: six models change, four for the worse (robot_expressive, an eyebrow and a foot: CD-J2J
#: 0.076 -> 0.079, 1.31 -> 1.39 times the artist's joints; quaternius_pug 0.067 -> 0.071);
#: medians unchanged but the joint ratio, 1.33 -> 1.35; on the unrigged meshes the cow gets
#: two more joints.
FOLD_LOOPS = 1.8


def fold_flat_loops(graph: ThinnedGraph, chains: list, max_opening: float, *,
                    min_arc: float = 3.0) -> list:
    """Turn a loop that encloses no hole, a chain out and back along itself, into a leaf chain.

    Where a thin part touches the body through a sliver of voxels (an eyebrow on a robot's
    head, a foot's sole against its rim) the thinned curve can run out to the part and
    back beside itself, a voxel or two apart; merging junctions then makes it a closed
    chain from one joint to itself, which :func:`place_chain_joints` cuts at thirds as a
    ring. A loop around a tunnel of the shape runs around the hole, its far side at least
    the hole's width away. A closed chain of which at least half the points have another
    point of the chain within ``max_opening`` voxels in space but more than ``min_arc``
    voxels along it (cyclically) is folded: it becomes the leaf chain from its joint to its
    point farthest from it (the outgoing half), so the part keeps one chain out to its end.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    max_opening : float
        Voxels; 0 keeps every loop. 1.8 reaches the 26 neighbours of a voxel.
    min_arc : float
        Voxels; how far along the chain a point must be to count as its other side.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the skeleton conforms to the model's topology, Figure 5);
       the voxel grid of §3.1 adds tunnels the model does not have where parts touch.
    """
    h = graph.voxel_size
    if max_opening <= 0:
        return list(chains)
    out = []
    for chain in chains:
        path = chain.path
        if chain.start != chain.end or len(path) < 4:
            out.append(chain)
            continue
        points = graph.positions[path]
        arc = arc_lengths(graph.positions, path)
        length = arc[-1]
        along = np.abs(arc[:, None] - arc[None])
        along = np.minimum(along, length - along)
        gap = np.linalg.norm(points[:, None] - points[None], axis=2)
        beside = ((along > min_arc * h) & (gap <= max_opening * h)).any(axis=1)
        if 2 * np.count_nonzero(beside) < len(path):
            out.append(chain)
            continue
        k = int(np.argmax(np.linalg.norm(points - points[0], axis=1)))
        if k == 0:
            continue
        out.append(Chain(int(path[0]), int(path[k]), path[:k + 1]))
    return out
