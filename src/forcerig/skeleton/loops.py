"""Loops of the skeleton (paper §3.3, Figure 5): the shape's own tunnel count, loops through
slivers and loops out and back beside themselves."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra, minimum_spanning_tree

from ..thinning import label as label_parts
from ..topology import link_parts
from .chains import Chain, arc_lengths, join_links
from .graph import ThinnedGraph
from .options import SkeletonOptions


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


def select_loops(graph: ThinnedGraph, chains: list, n_loops: int, *,
                 join: bool = SkeletonOptions.simplify_chains) -> list:
    """Cut the cycles of the chain graph down to the shape's own ``n_loops`` loops.

    Merging connections (and a clump of candidates at a junction) can close small cycles that
    the shape does not have. The chains of a shortest spanning forest are kept; of the others,
    the ``n_loops`` that close the longest cycles are kept and the rest removed.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    n_loops : int
        From :func:`euler_loops` of the thinned points.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the O-shaped skeleton of a donut, Figure 5).
    """
    nodes = sorted({c.start for c in chains} | {c.end for c in chains})
    index = {n: i for i, n in enumerate(nodes)}
    lengths = [c.length(graph) for c in chains]
    tree = _spanning_forest(chains, lengths, index)
    extra = [k for k, c in enumerate(chains) if len(c.path) >= 2 and k not in tree]
    if len(extra) <= n_loops:
        return list(chains)
    # Length of the cycle each extra chain closes: its own length plus the tree path.
    tree_edges = [(index[chains[k].start], index[chains[k].end], lengths[k])
                  for k in sorted(tree) if len(chains[k].path) > 1]
    m = len(nodes)
    if tree_edges:
        rows, cols, w = zip(*tree_edges)
        forest = coo_matrix((w, (rows, cols)), shape=(m, m)).tocsr()
    else:
        forest = csr_matrix((m, m))
    starts = sorted({index[chains[k].start] for k in extra})
    distance = dijkstra(forest, directed=False, indices=starts)
    row = {s: r for r, s in enumerate(starts)}
    cycle = {k: lengths[k] + distance[row[index[chains[k].start]], index[chains[k].end]]
             for k in extra}
    kept = sorted(extra, key=lambda k: (-cycle[k], k))[:n_loops]
    keep = set(tree) | set(kept)
    return join_links([c for k, c in enumerate(chains) if k in keep], join)


def _spanning_forest(chains: list, lengths: list, index: dict) -> set:
    """The chains of the spanning forest that Kruskal's method builds taking the chains by
    (length, position): a minimum spanning forest whose weights are those ranks, all distinct,
    so the forest is the only one. Chains of one point are always in it; a chain closing on
    its own joint never is, nor any but the first of two or more between the same joints."""
    order = sorted(range(len(chains)), key=lambda k: (lengths[k], k))
    tree = {k for k in order if len(chains[k].path) < 2}
    first = {}
    for rank, k in enumerate(order, start=1):
        a, b = index[chains[k].start], index[chains[k].end]
        if len(chains[k].path) >= 2 and a != b:
            first.setdefault((min(a, b), max(a, b)), (rank, k))
    if first:
        m = len(index)
        (rows, cols), (ranks, ks) = zip(*first.keys()), zip(*first.values())
        forest = minimum_spanning_tree(coo_matrix((ranks, (rows, cols)), shape=(m, m))).tocoo()
        by_rank = dict(zip(ranks, ks))
        tree.update(by_rank[int(r)] for r in forest.data)
    return tree


def _cycle_chains(chains: list) -> list:
    """Indices of the chains that lie on a cycle of the chain graph (that are not bridges)."""
    nodes = sorted({c.start for c in chains} | {c.end for c in chains})
    index = {n: i for i, n in enumerate(nodes)}
    links = [k for k, c in enumerate(chains) if len(c.path) >= 2]
    start = np.array([index[chains[k].start] for k in links], dtype=np.int64)
    end = np.array([index[chains[k].end] for k in links], dtype=np.int64)
    on_cycle = []
    for i, k in enumerate(links):
        if start[i] == end[i]:
            on_cycle.append(k)
            continue
        # Is chain k's far end reachable from its start without it?
        others = np.arange(len(links)) != i
        _, part = link_parts(len(nodes), start[others], end[others])
        if part[start[i]] == part[end[i]]:
            on_cycle.append(k)
    return on_cycle


def open_thin_loops(graph: ThinnedGraph, chains: list, min_thickness: float, *,
                    join: bool = SkeletonOptions.simplify_chains) -> list:
    """Open every loop of the chain graph that passes through a sliver, where it is thinnest.

    A genuine tunnel of the shape (a handle, a donut's hole) is surrounded by a solid ring
    several voxels thick all round. A false loop, the thinned image of a voxel tunnel where
    two parts touch (a hand resting on a thigh, a helmet's rim on a shoulder), closes
    through a sliver whose voxel centres lie within a voxel of the surface: there the
    loop's chain is cut, at the point of the lowest surface distance of any chain on a
    cycle, and this repeats while a cycle is that thin. Cutting there, rather than
    removing the chain that closes the shortest cycle (:func:`select_loops`), keeps both
    limbs that met at the contact, each ending at it; :func:`remove_spurs` then prunes what
    is left of the bridge.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    min_thickness : float
        Unit; a cycle is opened when a point of it (other than a chain's end joints) has a
        surface distance below this. 0 keeps every loop.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the skeleton conforms to the model's topology, Figure 5);
       the voxel grid of §3.1 adds tunnels the model does not have where parts touch.
    """
    chains = list(chains)
    limit = min_thickness
    if limit <= 0:
        return chains
    while True:
        best = None
        for k in _cycle_chains(chains):
            inner = chains[k].path[1:-1]
            if len(inner) == 0:
                continue
            i = int(np.argmin(graph.shortest[inner]))
            key = (float(graph.shortest[inner[i]]), k)
            if key[0] < limit and (best is None or key < best[0]):
                best = (key, k, i + 1)
        if best is None:
            return chains
        _, k, i = best
        path = chains[k].path
        # The sliver point itself goes; each side keeps its piece, ending next to it.
        pieces = [Chain(int(path[0]), int(path[i - 1]), path[:i]),
                  Chain(int(path[i + 1]), int(path[-1]), path[i + 1:])]
        pieces = [p for p in pieces if len(p.path) > 1]
        chains = join_links([c for j, c in enumerate(chains) if j != k] + pieces, join)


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
