"""The hierarchy (paper §3.3, final joints and their connections): a root, bones oriented away
from it, parts the voxels do not connect joined under it."""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from ..geometry.topology import link_parts
from .outside import OUTSIDE_FRACTION

#: Voxels; joints of a part the voxels do not connect to the rest are dropped when the part
#: spans fewer voxels than this along every grid axis (:func:`drop_small_parts`). Off (1), on
#: the 62 artist-rigged models (``benchmarks/ablation.py``): six models change, four for the
#: worse (quaternius_fish2 CD-J2J 0.073 -> 0.078, dwarf 0.058 -> 0.060), medians unchanged;
#: on the unrigged meshes the octopus gets two more joints and one more bone outside the mesh.
MIN_PART_EXTENT = 3


def _attach_parts(positions: np.ndarray, part: np.ndarray, main: int, outside=None,
                  degree=None) -> list:
    """Links (pairs of joints) that join every part of the joint graph to the main part.

    Parts join one at a time (Prim's order): the link taken is the best between a waiting
    part and the parts joined, by ``(leaves, outside length, gap)``, where a link *leaves* the
    mesh when ``outside`` says more than :data:`OUTSIDE_FRACTION` of it is outside. Without
    ``outside`` every link is taken to stay inside, so the nearest pair joins (ties: the lower
    joint index). With it, the links from each end of a part (``degree`` at most 1) to its
    :data:`_LINK_CANDIDATES` nearest joints in other parts are candidates too, besides each
    part's nearest pair, so a part hangs from a joint it reaches through the mesh (a detached
    leg from the hip it overlaps) rather than from a nearer one across air (the other
    antenna's tip); hanging from an end, or from its joint nearest the parts joined, its chain
    does not fork where it hangs. Links are measured only when they could win: at each step
    the waiting parts' nearest pairs, then the links no farther than the nearest of them
    known to stay inside.
    """
    n_parts = int(part.max()) + 1
    joined = [main]
    waiting = [p for p in range(n_parts) if p != main]
    links = []
    measured: dict = {}

    def measure(pairs):
        pairs = [q for q in pairs if q not in measured]
        if not pairs or outside is None:
            return
        array = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        fractions = np.asarray(outside(array), dtype=np.float64)
        lengths = np.linalg.norm(positions[array[:, 0]] - positions[array[:, 1]], axis=1)
        for q, f, length in zip(pairs, fractions.tolist(), lengths.tolist()):
            leaves = f > OUTSIDE_FRACTION
            measured[q] = (leaves, round(f * length, 12) if leaves else 0.0)

    candidates: list = []   # (gap, end of its part, joint of another part)
    if outside is not None:
        for p in range(n_parts):
            # Only a part's ends may hang it (see above): their links are the candidates.
            mine = np.flatnonzero((part == p) & (degree <= 1))
            others = np.flatnonzero(part != p)
            if not len(mine):
                continue
            k = min(_LINK_CANDIDATES, len(others))
            gaps, near = cKDTree(positions[others]).query(positions[mine], k=k)
            near = others[np.asarray(near).reshape(len(mine), k)]
            gaps = np.asarray(gaps).reshape(len(mine), k)
            for a, row, grow in zip(mine.tolist(), near.tolist(), gaps.tolist()):
                candidates.extend((round(float(g), 12), a, b) for b, g in zip(row, grow))
        candidates = sorted(set(candidates))
    while waiting:
        in_joined = np.isin(part, joined)
        tree = cKDTree(positions[in_joined])
        anchor_of = np.flatnonzero(in_joined)
        nearest = {}
        for p in waiting:
            others = np.flatnonzero(part == p)
            gap, near = tree.query(positions[others])
            k = int(np.lexsort((others, np.round(gap, 12)))[0])
            nearest[p] = (int(others[k]), int(anchor_of[near[k]]), round(float(gap[k]), 12))
        waiting_set = set(waiting)
        options = [(p, a, b, gap) for p, (a, b, gap) in nearest.items()]
        options += [(int(part[a]), a, b, gap) for gap, a, b in candidates
                    if int(part[a]) in waiting_set and in_joined[b]]
        options.sort(key=lambda o: o[3])
        if outside is not None:
            # A link is measured only when it could win: the nearest pairs first, then the
            # links no farther than the nearest known to stay inside.
            measure([_pair((p,) + nearest[p]) for p in waiting])
            inside = [o[3] for o in options if not measured.get(_pair(o), (True,))[0]]
            bound = inside[0] if inside else math.inf
            measure(list(dict.fromkeys(_pair(o) for o in options
                                       if _pair(o) not in measured and o[3] <= bound)))
        best = None
        for p, part_root, anchor, gap in options:
            leaves, out = measured.get(_pair((p, part_root, anchor, gap)), (False, 0.0))
            key = (leaves, out, gap, part_root, anchor)
            if best is None or key < best[0]:
                best = (key, p, part_root, anchor)
        _, p, part_root, anchor = best
        links.append((min(anchor, part_root), max(anchor, part_root)))
        joined.append(p)
        waiting.remove(p)
    return links


#: How many nearest joints of other parts each end of a part may link to
#: (:func:`_attach_parts`).
_LINK_CANDIDATES = 8


def _pair(option) -> tuple:
    """The joint pair of an :func:`_attach_parts` option ``(part, part_root, anchor, gap)``,
    lower first."""
    return (min(option[1], option[2]), max(option[1], option[2]))


def build_hierarchy(positions: np.ndarray, shortest: np.ndarray, edges: np.ndarray,
                    part_size: np.ndarray, outside=None):
    """Root, parents and order of the joints (a tree over the joint graph).

    Root rule: the skeleton's root is the centre of the joint graph's part with the largest
    ``part_size`` (the joint whose farthest joint, measured along the bones, is nearest; ties:
    larger surface distance, then lower index), which on a body is on the spine between the
    limbs. When the graph has several parts (a model of parts the voxels do not connect, such
    as legs modelled apart from the body), the parts are joined one at a time, nearest first,
    to the parts already joined (starting from the main one): each gets its own root, its
    joint nearest to them (so a detached leg hangs from its top, not its middle), and that
    root becomes a child of the nearest joined joint (so the beads of an antenna make one
    chain, and a hat hangs from the head). Those links are added to the edges; the model has
    one skeleton under one root joint. (Hanging every part from the skeleton's root instead,
    a former option, changed ten of the 62 artist-rigged models, none for the better, CD-B2B
    0.0306 -> 0.0309, and left more bones outside the mesh on the ant and the beast;
    ``benchmarks/quality/ablation.md``.) Given
    ``outside``, a link that stays in the mesh is preferred to a nearer one that leaves it
    (more than :data:`OUTSIDE_FRACTION` outside), and of links that all leave it the one
    with the least length outside is taken (:func:`_attach_parts`).

    Loop rule: the tree is the breadth-first tree from the root (neighbours in index order),
    so each loop is opened at the bone where the two breadth-first fronts around the loop
    meet, its bone farthest from the root; the bone stays in ``edges``.

    Parameters
    ----------
    positions : (j, 3) float
    shortest : (j,) float
    edges : (e, 2) int
    part_size : (j,) float
        Size (interior voxels) of the voxel part each joint lies in.
    outside : callable, optional
        ``outside(pairs) -> (k,) float``: the fraction of each segment between the joints of
        ``pairs`` ((k, 2) int) outside the mesh (:func:`bones_outside`). None: links join the
        nearest joints.

    Returns
    -------
    order : (j,) int64
        Joint indices in the new order (root first, parents before children).
    parents : (j,) int64
        Parent of each joint in the new order, -1 for the root.
    edges : (f, 2) int64
        All edges (bones, loop-closing bones, links between parts) in the new order, lower
        first, sorted.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("a hierarchical relationship among the joints").
    """
    positions = np.asarray(positions, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    j = len(positions)
    lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    graph = coo_matrix((np.maximum(lengths, 1e-12), (edges[:, 0], edges[:, 1])),
                       shape=(j, j)).tocsr()
    n_parts, part = link_parts(j, edges[:, 0], edges[:, 1])
    distance = dijkstra(graph, directed=False)
    sizes = [float(part_size[np.flatnonzero(part == p)].max()) for p in range(n_parts)]
    main = max(range(n_parts), key=lambda p: (sizes[p], -p))
    members = np.flatnonzero(part == main)
    eccentricity = distance[np.ix_(members, members)].max(axis=1)
    best = np.lexsort((members, -np.nan_to_num(shortest[members], posinf=0.0),
                       np.round(eccentricity, 12)))[0]
    root = int(members[best])
    degree = np.bincount(edges.ravel(), minlength=j)
    links = _attach_parts(positions, part, main, outside, degree) \
        if n_parts > 1 else []
    all_edges = np.unique(np.sort(np.concatenate(
        [edges, np.array(links, dtype=np.int64).reshape(-1, 2)]), axis=1), axis=0)
    neighbours = [[] for _ in range(j)]
    for a, b in all_edges.tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    order = [root]
    parent_old = {root: -1}
    head = 0
    while head < len(order):
        a = order[head]
        head += 1
        for b in sorted(neighbours[a]):
            if b not in parent_old:
                parent_old[b] = a
                order.append(b)
    new = np.empty(j, dtype=np.int64)
    new[np.array(order)] = np.arange(j)
    new_of = new.tolist()
    parents = np.array([new_of[parent_old[o]] if parent_old[o] >= 0 else -1 for o in order],
                       dtype=np.int64)
    renumbered = np.sort(new[all_edges], axis=1) if len(all_edges) else all_edges
    renumbered = renumbered[np.lexsort((renumbered[:, 1], renumbered[:, 0]))] \
        if len(renumbered) else renumbered
    return np.array(order, dtype=np.int64), parents, renumbered.reshape(-1, 2)


def join_refined(positions: np.ndarray, shortest: np.ndarray, force: np.ndarray,
                 edges: np.ndarray, part_size: np.ndarray, pieces, merge_distance: float, *,
                 part: np.ndarray):
    """Join the skeletons of finer local grids to the body's (paper §5).

    Each piece is the skeleton of one component of a finer grid (:mod:`forcerig.voxels.refine`):
    where the component touches the interior the base grid covers, its joint nearest to that
    contact is linked to the body's joint nearest to it, or, when those two lie within
    ``merge_distance``, replaced by it; a piece lying apart (a separate part) is left for
    :func:`build_hierarchy` to hang from its nearest joint.

    Parameters
    ----------
    positions : (j, 3) float
        The body's joints, unit cube.
    shortest, force : (j,) float
    edges : (e, 2) int
    part_size : (j,) float
        Size of each joint's voxel part; the pieces' joints get 0, so the body keeps the root.
    pieces : sequence of (positions (k, 3), shortest (k,), force (k,), edges (f, 2),
        contact (c, 3))
    merge_distance : float
        Unit cube.
    part : (j,) int
        Each body joint's voxel part; piece ``i``'s joints get the label ``-1 - i``, since the
        base grid's voxels do not connect them to anything.

    Returns
    -------
    positions, shortest, force, edges, part_size, part
        Over the body's joints followed by the pieces' (those merged left out).

    References
    ----------
    .. [1] Liu et al. 2003, §5 (multi-resolution voxelisation); the joining is this project's.
    """
    n_base = len(positions)
    all_positions = [np.asarray(positions, dtype=np.float64).reshape(-1, 3)]
    all_shortest, all_force = [np.asarray(shortest)], [np.asarray(force)]
    all_edges = [np.asarray(edges, dtype=np.int64).reshape(-1, 2)]
    sizes = [np.asarray(part_size, dtype=np.float64)]
    labels = [np.asarray(part, dtype=np.int64)]
    keep = [np.ones(n_base, dtype=bool)]
    base_tree = cKDTree(all_positions[0]) if n_base else None
    offset = n_base
    for index, (piece_positions, piece_shortest, piece_force, piece_edges, contact) in \
            enumerate(pieces):
        k = len(piece_positions)
        if k == 0:
            continue
        piece_edges = np.asarray(piece_edges, dtype=np.int64).reshape(-1, 2) + offset
        piece_keep = np.ones(k, dtype=bool)
        if len(contact) and base_tree is not None:
            gap = cKDTree(contact).query(piece_positions)[0]
            local = int(np.lexsort((np.arange(k), np.round(gap, 12)))[0])
            distance, anchor = base_tree.query(piece_positions[local])
            if distance <= merge_distance:
                piece_edges[piece_edges == offset + local] = int(anchor)
                piece_keep[local] = False
            else:
                piece_edges = np.concatenate([piece_edges, [[int(anchor), offset + local]]])
        all_positions.append(np.asarray(piece_positions, dtype=np.float64))
        all_shortest.append(np.asarray(piece_shortest, dtype=np.float64))
        all_force.append(np.asarray(piece_force, dtype=np.float64))
        all_edges.append(piece_edges)
        sizes.append(np.zeros(k))
        labels.append(np.full(k, -1 - index, dtype=np.int64))
        keep.append(piece_keep)
        offset += k
    keep = np.concatenate(keep)
    slot = np.full(len(keep), -1, dtype=np.int64)
    slot[keep] = np.arange(int(keep.sum()))
    edges = slot[np.concatenate(all_edges)]
    edges = np.unique(np.sort(edges[edges[:, 0] != edges[:, 1]], axis=1), axis=0) \
        if len(edges) else edges.reshape(-1, 2)
    return (np.concatenate(all_positions)[keep], np.concatenate(all_shortest)[keep],
            np.concatenate(all_force)[keep], edges.reshape(-1, 2),
            np.concatenate(sizes)[keep], np.concatenate(labels)[keep])


def drop_small_parts(rows: np.ndarray, edges: np.ndarray, part_extent: np.ndarray,
                     part_size: np.ndarray, min_extent: int):
    """Remove the joints of voxel parts too small to articulate.

    A part of the interior that the voxels do not connect to the rest and that spans fewer
    than ``min_extent`` voxels along every grid axis (a stray voxel at a horn's tip, a rivet)
    would get a joint of its own, hung from the nearest joint of the body by a bone that
    crosses empty space; like a part with no interior voxel at all, it is left to the binding
    (its vertices go to the nearest joints). A thin but long part (a spider's leg modelled
    apart) spans many voxels and keeps its joints; so do the joints of the largest part.

    Parameters
    ----------
    rows : (j,) int
        Joints as indices into the field's points.
    edges : (e, 2) int
        Bones, as pairs of positions in ``rows``.
    part_extent : (j,) float
        Voxels spanned by each joint's part along its longest grid axis.
    part_size : (j,) float
        Voxels in each joint's part.
    min_extent : int

    Returns
    -------
    rows : (k,) int64
    edges : (f, 2) int64
        Renumbered over the kept joints.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    rows = np.asarray(rows, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    part_extent = np.asarray(part_extent, dtype=np.float64)
    part_size = np.asarray(part_size, dtype=np.float64)
    if len(rows) == 0:
        return rows, edges
    keep = (part_extent >= min_extent) | (part_size == part_size.max())
    slot = np.full(len(rows), -1, dtype=np.int64)
    slot[keep] = np.arange(int(keep.sum()))
    edges = slot[edges]
    edges = edges[(edges >= 0).all(axis=1)]
    return rows[keep], edges.reshape(-1, 2)
