"""Stages 9-10 (paper §3.3): the graph of the thinned points, its branch points and curve ends,
the candidates' connections along it, and their grouping into the final joints."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..core.errors import InputError, OptionError
from ..geometry.topology import link_parts

#: The candidate groupings of :func:`group_candidates`: ``ball`` for ``method="forcerig"``,
#: ``transitive`` (the paper read literally, which chains the candidates along a limb or a
#: ring into one group) for ``method="paper"``.
GROUPINGS = ("ball", "transitive")


@dataclass(frozen=True, eq=False)
class ThinnedGraph:
    """The thinned points and their 26-adjacency.

    Attributes
    ----------
    voxels : (n, 3) int64
        Grid indices of the thinned points, in C order.
    positions : (n, 3) float64
        Unit-cube centres.
    shortest : (n,) float64
        Shortest distance to the surface (unit).
    force : (n,) float64
        Force magnitude.
    adjacency : (n, n) scipy.sparse.csr_matrix
        Symmetric; the Euclidean distance between 26-neighbours (unit).
    voxel_size : float
        The grid's voxel edge (unit).
    """

    voxels: np.ndarray
    positions: np.ndarray
    shortest: np.ndarray
    force: np.ndarray
    adjacency: csr_matrix
    voxel_size: float

    @property
    def degree(self) -> np.ndarray:
        return np.diff(self.adjacency.indptr)


def thinned_graph(field, thinned: np.ndarray) -> ThinnedGraph:
    """Collect the thinned points with their field values and 26-adjacency.

    Parameters
    ----------
    field : ForceField
    thinned : (nx, ny, nz) bool
        A subset of ``field.grid.interior``.

    Returns
    -------
    ThinnedGraph

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("based on the connectivity among the rest points").
    """
    grid = field.grid
    voxels = np.argwhere(thinned).astype(np.int64)
    lookup = grid.row_index
    rows = lookup[tuple(voxels.T)]
    if (rows < 0).any():
        raise InputError("thinned points must be interior voxels")
    return ThinnedGraph(
        voxels=voxels,
        positions=grid.centers[rows],
        shortest=np.asarray(field.shortest, dtype=np.float64)[rows],
        force=np.asarray(field.magnitude, dtype=np.float64)[rows],
        adjacency=voxel_adjacency(voxels, grid.voxel_size),
        voxel_size=float(grid.voxel_size),
    )


# The 27 steps to a voxel's neighbours (and itself), C order, and their lengths in voxels.
_OFFSETS = np.argwhere(np.ones((3, 3, 3), bool)) - 1


_OFFSET_LENGTHS = [float(np.linalg.norm(offset)) for offset in _OFFSETS]


def voxel_adjacency(voxels: np.ndarray, voxel_size: float) -> csr_matrix:
    """26-adjacency of a voxel set as a sparse matrix of centre distances.

    Parameters
    ----------
    voxels : (n, 3) int
    voxel_size : float

    Returns
    -------
    (n, n) csr_matrix of float64
    """
    voxels = np.asarray(voxels, dtype=np.int64)
    n = len(voxels)
    if n == 0:
        return csr_matrix((0, 0))
    lo = voxels.min(axis=0) - 1
    shape = voxels.max(axis=0) - lo + 2
    lookup = np.full(tuple(shape), -1, dtype=np.int64)
    local = voxels - lo
    lookup[tuple(local.T)] = np.arange(n)
    offsets = _OFFSETS
    step = np.array([voxel_size * length for length in _OFFSET_LENGTHS])
    # One pass in numba straight to the canonical CSR arrays (what coo_matrix.tocsr gives).
    indptr, indices, data = _adjacency_csr(lookup, local, offsets, step)
    index_dtype = np.int32 if max(n, len(indices)) < np.iinfo(np.int32).max else np.int64
    return csr_matrix((data, indices.astype(index_dtype), indptr.astype(index_dtype)),
                      shape=(n, n))


@numba.njit(cache=True)
def _adjacency_csr(lookup, local, offsets, step):
    """CSR arrays of the 26-adjacency, each row's columns sorted (they come out sorted when
    the voxels are in C order, as thinned points are)."""
    n = local.shape[0]
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(26 * n, dtype=np.int64)
    data = np.empty(26 * n)
    e = 0
    for v in range(n):
        for o in range(27):
            if offsets[o, 0] == 0 and offsets[o, 1] == 0 and offsets[o, 2] == 0:
                continue
            u = lookup[local[v, 0] + offsets[o, 0], local[v, 1] + offsets[o, 1],
                       local[v, 2] + offsets[o, 2]]
            if u >= 0:
                slot = e
                while slot > indptr[v] and indices[slot - 1] > u:
                    indices[slot] = indices[slot - 1]
                    data[slot] = data[slot - 1]
                    slot -= 1
                indices[slot] = u
                data[slot] = step[o]
                e += 1
        indptr[v + 1] = e
    return indptr, indices[:e].copy(), data[:e].copy()


def branch_points(graph: ThinnedGraph, *, merge_clusters: bool):
    """Thinned points with more than two thinned neighbours (paper §3.3, third paragraph).

    Parameters
    ----------
    graph : ThinnedGraph
    merge_clusters : bool
        One candidate per 26-connected clump of branch points, its lowest-force point (ties:
        first in C order). A junction of curves in a voxel set is often a clump of a few
        points with three or more neighbours each; one joint stands for it.

    Returns
    -------
    points : (b,) int64
        Indices into ``graph.voxels`` of the candidates, ascending.
    owner : (n,) int64
        For every thinned point, the candidate (an entry of ``points``) whose clump it is in,
        -1 for points outside any clump; without ``merge_clusters`` each branch point owns
        itself.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("we add the points that have more than two neighbor points
       to joints candidates").
    """
    branch = np.flatnonzero(graph.degree > 2)
    owner = np.full(len(graph.voxels), -1, dtype=np.int64)
    if not merge_clusters or len(branch) == 0:
        owner[branch] = branch
        return branch, owner
    # The links among the branch points alone.
    slot = np.full(len(graph.voxels), -1, dtype=np.int64)
    slot[branch] = np.arange(len(branch))
    rows, cols = adjacency_links(graph.adjacency)
    inside = (slot[rows] >= 0) & (slot[cols] >= 0)
    n_clusters, label = link_parts(len(branch), slot[rows[inside]], slot[cols[inside]])
    order = np.lexsort((branch, graph.force[branch]))
    chosen = np.full(n_clusters, -1, dtype=np.int64)
    for i in order:
        if chosen[label[i]] < 0:
            chosen[label[i]] = branch[i]
    owner[branch] = chosen[label]
    return np.sort(chosen), owner


def end_points(graph: ThinnedGraph) -> np.ndarray:
    """Thinned points with exactly one thinned neighbour: the ends of curves (limb tips).

    Parameters
    ----------
    graph : ThinnedGraph

    Returns
    -------
    (e,) int64
        Indices into ``graph.voxels``, ascending.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the fix for limbs that shrink; see the module docstring).
    """
    return np.flatnonzero(graph.degree == 1)


def connect_candidates(graph: ThinnedGraph, candidates: np.ndarray,
                       owner: np.ndarray | None = None) -> np.ndarray:
    """Join candidates that a path of thinned points links without passing another candidate.

    This is the paper's breadth-first search from every candidate that stops at the first
    candidates it meets, computed at once: the non-candidate thinned points fall into
    26-connected runs, and every two candidates next to the same run (or next to each other)
    are joined.

    Parameters
    ----------
    graph : ThinnedGraph
    candidates : (c,) int
        Indices into ``graph.voxels``.
    owner : (n,) int, optional
        For each thinned point, the candidate (a thinned-point index in ``candidates``) it
        stands for, or -1: a clump of branch points is one candidate and a barrier as a whole
        (see :func:`branch_points`). Each candidate always stands for itself.

    Returns
    -------
    (e, 2) int64
        Pairs of positions in ``candidates`` (lower first), sorted, without duplicates.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("a breadth-first search algorithm is applied to connect
       those candidates").
    """
    candidates = np.asarray(candidates, dtype=np.int64)
    n = len(graph.voxels)
    position = np.full(n, -1, dtype=np.int64)
    position[candidates] = np.arange(len(candidates))
    slot = np.full(n, -1, dtype=np.int64)
    if owner is not None:
        owned = np.flatnonzero(np.asarray(owner) >= 0)
        slot[owned] = position[np.asarray(owner)[owned]]
    slot[candidates] = np.arange(len(candidates))
    adjacency = graph.adjacency.tocoo()
    a, b = adjacency.row, adjacency.col
    pairs = []
    direct = (slot[a] >= 0) & (slot[b] >= 0)
    pairs.append(np.stack([slot[a[direct]], slot[b[direct]]], axis=1))
    free_index = np.flatnonzero(slot < 0)
    if len(free_index):
        run_of = _runs(graph.adjacency, slot < 0)
        touch = (run_of[a] >= 0) & (slot[b] >= 0)
        run_touch = np.unique(np.stack([run_of[a[touch]], slot[b[touch]]], axis=1), axis=0)
        # Candidates next to one run: split the (run, candidate) rows by run, join all pairs.
        if len(run_touch):
            starts = np.flatnonzero(np.r_[True, np.diff(run_touch[:, 0]) != 0])
            sizes = np.diff(np.r_[starts, len(run_touch)])
            # Most runs join two candidates: their pairs at once (the pairs are sorted below).
            two = starts[sizes == 2]
            pairs.append(np.stack([run_touch[two, 1], run_touch[two + 1, 1]], axis=1))
            for s, size in zip(starts[sizes > 2], sizes[sizes > 2]):
                members = run_touch[s:s + size, 1]
                i, j = np.triu_indices(len(members), 1)
                pairs.append(np.stack([members[i], members[j]], axis=1))
    pairs = np.sort(np.concatenate(pairs).reshape(-1, 2), axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs.astype(np.int64), axis=0)


def _runs(adjacency: csr_matrix, free: np.ndarray) -> np.ndarray:
    """The connected parts of the ``free`` points of a symmetric graph (the thinned points'
    adjacency), numbered 0, 1, ... by their lowest point; -1 elsewhere, ``(n,) int64``."""
    members = np.flatnonzero(free)
    run_of = np.full(len(free), -1, dtype=np.int64)
    if len(members):
        _, run_of[members] = connected_components(adjacency[members][:, members],
                                                  directed=False)
    return run_of


def group_candidates(positions: np.ndarray, shortest: np.ndarray, force: np.ndarray,
                     edges: np.ndarray, *, factor: float = 1.0,
                     min_radius: float, method: str = "ball") -> np.ndarray:
    """Group candidates by their shortest distance to the surface (paper §3.3).

    ``transitive`` is the paper read literally: candidates a and b are linked when
    ``|a - b| <= factor * max(shortest[a], shortest[b])`` (one lies within the other's distance
    to the surface), and groups are the connected parts of that relation, so a chain of
    candidates along a limb or a ring becomes one group.

    ``ball`` does not chain: candidates are taken in order of increasing force; each one not
    yet grouped starts a group and takes every ungrouped candidate that lies within its own
    radius ``max(factor * shortest, min_radius)`` and is reached from it along ``edges``
    through such candidates. A member never brings in candidates of its own, so a group is at
    most one ball of the body wide, and its first member has the lowest force of the group.

    Parameters
    ----------
    positions : (c, 3) float
    shortest : (c,) float
        Shortest distance to the surface.
    force : (c,) float
        Force magnitude; ties are broken by index.
    edges : (e, 2) int
        Connections between candidates (used by ``ball`` only).
    factor : float
        The paper's rule at 1.0, for both methods.
    min_radius : float
        Smallest ball radius (``ball`` only), same units as ``positions``.
    method : {"ball", "transitive"}

    Returns
    -------
    (c,) int64
        Group label of each candidate, numbered 0, 1, ... in order of the groups' lowest-force
        member.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("we use the previous recorded shortest distance to the
       surface of each candidate joint to group those candidate joints").
    """
    positions = np.asarray(positions, dtype=np.float64)
    shortest = np.asarray(shortest, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    c = len(positions)
    order = np.lexsort((np.arange(c), force))
    label = np.full(c, -1, dtype=np.int64)
    if c == 0:
        return label
    if method == "transitive":
        radius = factor * np.where(np.isfinite(shortest), shortest, 0.0)
        tree = cKDTree(positions)
        pairs = tree.query_pairs(r=float(radius.max()) if c else 0.0, output_type="ndarray")
        if len(pairs):
            gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
            pairs = pairs[gap <= np.maximum(radius[pairs[:, 0]], radius[pairs[:, 1]])]
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        _, part = link_parts(c, pairs[:, 0], pairs[:, 1])
        # Renumber by each group's lowest-force member.
        for i in order:
            if label[i] < 0:
                label[part == part[i]] = label.max() + 1
        return label
    if method != "ball":
        raise OptionError(f"grouping must be one of {', '.join(GROUPINGS)}, got {method!r}")
    neighbours = [[] for _ in range(c)]
    for a, b in np.asarray(edges, dtype=np.int64).reshape(-1, 2).tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    label = label.tolist()  # Python ints and floats in the loop; np.linalg.norm spelled out
    shortest = shortest.tolist()
    n_groups = 0
    for seed in order.tolist():
        if label[seed] >= 0:
            continue
        radius = max(factor * (shortest[seed] if math.isfinite(shortest[seed]) else 0.0),
                     min_radius)
        label[seed] = n_groups
        frontier = [seed]
        while frontier:
            nxt = []
            for a in frontier:
                for b in neighbours[a]:
                    if label[b] < 0:
                        gap = positions[b] - positions[seed]
                        if math.sqrt(gap.dot(gap)) <= radius:
                            label[b] = n_groups
                            nxt.append(b)
            frontier = nxt
        n_groups += 1
    return np.array(label, dtype=np.int64)


def merge_groups(label: np.ndarray, force: np.ndarray, edges: np.ndarray):
    """Merge the connections of each group and keep its lowest-force member (paper §3.3).

    Parameters
    ----------
    label : (c,) int
        Group of each candidate, from :func:`group_candidates`.
    force : (c,) float
    edges : (e, 2) int
        Connections between candidates.

    Returns
    -------
    joints : (g,) int64
        For each group, the candidate that becomes its joint (lowest force; ties by index).
    joint_edges : (f, 2) int64
        Connections between groups (lower first), sorted and without duplicates or self-loops.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("merge their connections. Then, in each group, we choose the
       one with minimal force value to be the final joint").
    """
    label = np.asarray(label, dtype=np.int64)
    force = np.asarray(force, dtype=np.float64)
    n_groups = int(label.max()) + 1 if len(label) else 0
    joints = np.full(n_groups, -1, dtype=np.int64)
    for i in np.lexsort((np.arange(len(label)), force)):
        if joints[label[i]] < 0:
            joints[label[i]] = i
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    grouped = np.sort(label[edges], axis=1)
    grouped = grouped[grouped[:, 0] != grouped[:, 1]]
    return joints, np.unique(grouped, axis=0)


def adjacency_links(adjacency: csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """The (row, column) pairs of a csr matrix's stored entries, int64, in its order."""
    rows = np.repeat(np.arange(adjacency.shape[0], dtype=np.int64), np.diff(adjacency.indptr))
    return rows, adjacency.indices.astype(np.int64)
