"""Joints along the cleaned chains: limb roots, narrowings, bends and spacing; close joints
merged and limb ends moved out towards the tips."""

from __future__ import annotations

import math

import numba
import numpy as np

from ..geometry.topology import link_parts
from .chains import JointGraph, arc_lengths, chain_degrees
from .graph import ThinnedGraph
from .options import SkeletonOptions
from .outside import OUTSIDE_FRACTION


def _segment_inside(interior: np.ndarray, grid, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight segment a-b (unit) stays in interior voxels, sampled at h/4."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = _segment_samples(float(np.linalg.norm(b - a)), float(grid.voxel_size))
    return bool(_samples_inside(interior, grid.origin, float(grid.voxel_size), a, b, n))


def _segment_samples(length: float, h: float) -> int:
    """How many samples :func:`_segment_inside` takes on a segment of ``length``."""
    return max(2, math.ceil(length / (0.25 * h)) + 1)


@numba.njit(cache=True)
def _samples_inside(interior, origin, h, a, b, n):
    """Whether the n points ``a + t (b - a)``, ``t = np.linspace(0, 1, n)``, all lie in
    interior voxels (``Grid.voxel_of``), computed as numpy computes them, stopping at the
    first outside; one call instead of a handful of numpy calls per bone tested."""
    step = 1.0 / (n - 1)
    for i in range(n):
        t = 1.0 if i == n - 1 else i * step
        index = np.empty(3, dtype=np.int64)
        for c in range(3):
            k = np.floor((a[c] + t * (b[c] - a[c]) - origin[c]) / h)
            index[c] = int(min(max(k, 0.0), interior.shape[c] - 1))
        if not interior[index[0], index[1], index[2]]:
            return False
    return True


@numba.njit(cache=True)
def _bend_cuts(points, interior, origin, h, tolerance):
    """Where :func:`place_chain_joints` cuts a piece at its bends (step 4), ascending.

    Ramer-Douglas-Peucker on ``points`` (m, 3): a piece is cut at the point farthest from its
    chord when that point is more than ``tolerance`` times the chord's length and more than
    ``h`` from it, or when the chord leaves the ``interior`` (sampled as
    :func:`_samples_inside` does); then both halves are tested the same way. One call per
    piece, where a recursion in Python paid numpy's call overhead on every half; scalar
    loops only, which numba compiles in a fraction of the time numpy calls take."""
    n = points.shape[0]
    cut = np.zeros(n, dtype=np.bool_)
    ranges = np.empty((n, 2), dtype=np.int64)
    ranges[0, 0] = 0
    ranges[0, 1] = n - 1
    top = 1
    n_cuts = 0
    while top:
        top -= 1
        lo, hi = ranges[top, 0], ranges[top, 1]
        if hi - lo < 2:
            continue
        c0 = points[hi, 0] - points[lo, 0]
        c1 = points[hi, 1] - points[lo, 1]
        c2 = points[hi, 2] - points[lo, 2]
        length2 = c0 * c0 + c1 * c1 + c2 * c2
        length = np.sqrt(length2)
        # The point farthest from the chord's line (the first of equals; a NaN stops it).
        k, deviation = lo + 1, -1.0
        for i in range(lo + 1, hi):
            p0 = points[i, 0] - points[lo, 0]
            p1 = points[i, 1] - points[lo, 1]
            p2 = points[i, 2] - points[lo, 2]
            if length2 > 0:
                t = (p0 * c0 + p1 * c1 + p2 * c2) / length2
                p0, p1, p2 = p0 - t * c0, p1 - t * c1, p2 - t * c2
            distance = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            if np.isnan(distance):
                k, deviation = i, distance
                break
            if distance > deviation:
                k, deviation = i, distance
        bent = deviation > max(tolerance * length, h)
        if not bent:
            samples = max(2, int(np.ceil(length / (0.25 * h))) + 1)  # _segment_samples
            bent = not _samples_inside(interior, origin, h, points[lo], points[hi], samples)
        if bent:
            cut[k] = True
            n_cuts += 1
            ranges[top, 0], ranges[top, 1] = lo, k
            ranges[top + 1, 0], ranges[top + 1, 1] = k, hi
            top += 2
    cuts = np.empty(n_cuts, dtype=np.int64)
    n_cuts = 0
    for i in range(n):
        if cut[i]:
            cuts[n_cuts] = i
            n_cuts += 1
    return cuts


_MEAN3 = np.ones(3) / 3  # the running mean of three, for place_chain_joints' narrowings


def place_chain_joints(graph: ThinnedGraph, chains: list, grid, *,
                       bend_tolerance: float = SkeletonOptions.bend_tolerance,
                       limb_root: float = SkeletonOptions.limb_root,
                       constriction: float = SkeletonOptions.constriction,
                       bone_length: float = SkeletonOptions.bone_length,
                       link_roots: bool = SkeletonOptions.link_roots) -> JointGraph:
    """Put joints along every chain: its ends, its bends, and even spacing on long runs.

    For each chain (a path of thinned points between two joints):

    1. a closed loop gets two more joints at a third and two thirds of its length, and of
       two or more chains between the same two joints each gets one at its middle, so the
       skeleton keeps the loop with distinct bones;
    2. limb roots: where a chain leaves a branch joint, at ``limb_root`` times the branch's
       surface distance along it (the edge of the body's ball there), a joint (a hip, a
       shoulder, the base of the neck), when the chain is more than twice as long; only on
       chains that end in a leaf (limbs) unless ``link_roots``;
    3. narrowings: on each piece, the deepest dip of the surface distance (a wrist, an
       ankle, a neck), when it is at least ``constriction`` (a fraction) below the widest
       point on each side, two voxels or more from the ends; repeated on both halves;
    4. bends: on each piece, the point farthest from the straight bone becomes a joint when
       its distance is more than ``bend_tolerance`` times the bone's length and more than a
       voxel, or when the straight bone would leave the mesh; repeated on both halves
       (Ramer-Douglas-Peucker), so the sharpest bend gets a joint first;
    5. spacing: a piece of length ``L`` is cut into ``round(L / bone_length)`` equal
       lengths along its path.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    grid : Grid
        For the inside test of straight bones.
    bend_tolerance : float
        0 disables step 4.
    limb_root : float
        0 disables step 2.
    constriction : float
        0 disables step 3.
    bone_length : float
        Unit; the bone length step 5 aims at; 0 disables step 5.
    link_roots : bool
        Step 2 also on chains between two branch joints (links of the torso).

    Returns
    -------
    JointGraph

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (final joints and their connections); the bend and spacing
       joints are this project's, for an animator's elbows, knees and spine.
    """
    interior = grid.interior
    h = float(grid.voxel_size)
    origin = np.asarray(grid.origin, dtype=np.float64)
    positions = graph.positions
    pair_count: dict = {}
    for chain in chains:
        if len(chain.path) > 1 and chain.start != chain.end:
            key = (min(chain.start, chain.end), max(chain.start, chain.end))
            pair_count[key] = pair_count.get(key, 0) + 1

    def arc(path):
        return arc_lengths(positions, path)

    def cut_at_fractions(path, fractions, s=None):
        # s: arc(path), when the caller has it.
        if s is None:
            s = arc(path)
        targets = np.asarray(fractions, dtype=np.float64) * s[-1]
        nearest = np.abs(s[None, :] - targets[:, None]).argmin(axis=1)
        cuts = [c for c in sorted(set(nearest.tolist())) if 0 < c < len(path) - 1]
        bounds = [0] + cuts + [len(path) - 1]
        return [path[a:b + 1] for a, b in zip(bounds[:-1], bounds[1:])]

    def bends(path):
        if bend_tolerance <= 0 or len(path) < 3:
            return [path]
        cuts = _bend_cuts(positions[path], interior, origin, h, bend_tolerance)
        if len(cuts) == 0:
            return [path]
        bounds = [0] + cuts.tolist() + [len(path) - 1]
        return [path[lo:hi + 1] for lo, hi in zip(bounds[:-1], bounds[1:])]

    def narrowings(path):
        # The most pronounced narrowing of the piece (a wrist, an ankle, a neck): a dip of the
        # surface distance at least `constriction` below the widest point on each side of it,
        # two voxels or more from the piece's ends; then the same on both halves.
        if constriction <= 0 or len(path) < 5:
            return [path]
        r = np.convolve(graph.shortest[path], _MEAN3, mode="same")
        r[0], r[-1] = graph.shortest[path[0]], graph.shortest[path[-1]]
        s = arc(path)
        # The lower of the widest points on either side.
        wall = np.minimum(np.maximum.accumulate(r), np.maximum.accumulate(r[::-1])[::-1])
        depth = wall - r
        inner = (s >= 2 * h) & (s <= s[-1] - 2 * h)
        relative = np.where(inner, depth / np.maximum(wall, 1e-12), 0.0)
        k = int(np.argmax(relative))
        if relative[k] < constriction:
            return [path]
        # A narrowing as long as a forearm is a plateau of the profile: take its middle.
        near = relative >= 0.9 * relative[k]
        lo, hi = k, k
        while lo > 0 and near[lo - 1]:
            lo -= 1
        while hi < len(path) - 1 and near[hi + 1]:
            hi += 1
        k = int(np.argmin(np.abs(s - 0.5 * (s[lo] + s[hi]))))
        if not 0 < k < len(path) - 1:
            return [path]
        return narrowings(path[:k + 1]) + narrowings(path[k:])

    def spaced(path):
        if bone_length <= 0:
            return [path]
        s = arc(path)
        pieces = _bone_pieces(float(s[-1]), 0.0, bone_length)
        if pieces <= 1:
            return [path]
        return cut_at_fractions(path, [i / pieces for i in range(1, pieces)], s)

    degree = chain_degrees(chains)

    def limb_roots(path):
        # Where a chain leaves a branch joint's ball: a hip, a shoulder, the base of a neck.
        branching = [degree.get(int(path[0]), 0) >= 3, degree.get(int(path[-1]), 0) >= 3]
        if not any(branching) or (not link_roots and all(branching)):
            return [path]  # no branch joint, or a link of the torso (hips to shoulders)
        s = arc(path)
        cuts = []
        for end, along, branch in ((path[0], path, branching[0]),
                                   (path[-1], path[::-1], branching[1])):
            if branch:
                d = limb_root * graph.shortest[end]
                away = np.linalg.norm(positions[along] - positions[end], axis=1)
                out = np.flatnonzero(away >= d)
                if s[-1] > 2 * d and len(out):
                    k = int(out[0]) if along is path else len(path) - 1 - int(out[0])
                    cuts.append(s[k] / s[-1])
        return cut_at_fractions(path, cuts, s) if cuts else [path]

    joints: set = set()
    edges: set = set()
    for chain in chains:
        path = np.asarray(chain.path, dtype=np.int64)
        joints.add(int(path[0]))
        joints.add(int(path[-1]))
        if len(path) == 1:
            continue
        if chain.start == chain.end:
            pieces = cut_at_fractions(path, [1 / 3, 2 / 3])
        elif pair_count[(min(chain.start, chain.end), max(chain.start, chain.end))] > 1:
            pieces = cut_at_fractions(path, [0.5])
        else:
            pieces = [path]
        if limb_root > 0:
            pieces = [q for piece in pieces for q in limb_roots(piece)]
        pieces = [q for piece in pieces for q in narrowings(piece)]
        pieces = [q for piece in pieces for q in bends(piece)]
        pieces = [q for piece in pieces for q in spaced(piece)]
        for piece in pieces:
            a, b = int(piece[0]), int(piece[-1])
            joints.update((a, b))
            if a != b:
                edges.add((min(a, b), max(a, b)))
    joint_list = np.array(sorted(joints), dtype=np.int64)
    slot = {n: i for i, n in enumerate(joint_list)}
    edge_list = np.array(sorted((slot[a], slot[b]) for a, b in edges), dtype=np.int64)
    return JointGraph(joints=joint_list, edges=edge_list.reshape(-1, 2))


def merge_close_joints(positions: np.ndarray, force: np.ndarray, edges: np.ndarray,
                       min_distance: float, outside=None):
    """Contract every bone shorter than ``min_distance`` into its lower-force joint.

    Joints are distinct voxel centres, so no two are closer than a voxel; this also merges
    the ends of bones too short to bend anything. Only bones are contracted: two joints close
    in space but not linked (the roots of two neighbouring arms) stay apart, since merging
    them would join their limbs into a false junction.

    Parameters
    ----------
    positions : (j, 3) float
    force : (j,) float
    edges : (e, 2) int
    min_distance : float
        Same units as ``positions``; 0 merges nothing.
    outside : callable, optional
        ``outside(pairs) -> (k,) float``, the fraction of each segment outside the mesh
        (:func:`bones_outside`). Given, a group's joint is its lowest-force member whose bones
        to the other groups stay inside the mesh (no more than :data:`OUTSIDE_FRACTION`
        outside, or no more than the bone it replaces), when one does: in a part a voxel or
        two thick, the lowest-force joint of a clump can sit off the line its neighbours'
        bones run along, and moving their ends to it takes them out of the mesh.

    Returns
    -------
    keep : (k,) int64
        Indices of the joints kept, ascending.
    edges : (f, 2) int64
        The edges between kept joints, as positions in ``keep`` (lower first), deduplicated.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (merging connections of grouped joints).
    """
    positions = np.asarray(positions, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    j = len(positions)
    if j == 0:
        return np.zeros(0, np.int64), edges
    gap = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    pairs = edges[gap < min_distance]
    _, part = link_parts(j, pairs[:, 0], pairs[:, 1])
    representative = [-1] * (int(part.max()) + 1)
    part_of = part.tolist()
    for i in np.lexsort((np.arange(j), force)).tolist():
        if representative[part_of[i]] < 0:
            representative[part_of[i]] = i
    if outside is not None and len(pairs):
        representative = _inside_representatives(part, force, edges, representative, outside)
    representative = np.array(representative, dtype=np.int64)
    keep = np.sort(representative)
    slot = np.full(j, -1, dtype=np.int64)
    slot[keep] = np.arange(len(keep))
    mapped = np.sort(slot[representative[part[edges]]], axis=1) if len(edges) else edges
    mapped = mapped[mapped[:, 0] != mapped[:, 1]]
    return keep, np.unique(mapped, axis=0)


def _inside_representatives(part: np.ndarray, force: np.ndarray, edges: np.ndarray,
                            representative: list, outside) -> list:
    """:func:`merge_close_joints`' choice of each group's joint under ``outside``: the first
    member, in force order, none of whose bones to other groups (ends at those groups'
    lowest-force joints) leaves the mesh more than the bone it replaces; the lowest-force
    member when none does. One call of ``outside`` in all."""
    j = len(part)
    members: dict = {}
    for i in np.lexsort((np.arange(j), force)).tolist():
        members.setdefault(int(part[i]), []).append(i)
    size = np.bincount(part)
    across = edges[(part[edges[:, 0]] != part[edges[:, 1]])
                   & ((size[part[edges[:, 0]]] > 1) | (size[part[edges[:, 1]]] > 1))]
    if not len(across):
        return representative
    bones_of: dict = {}   # group -> [(other group, index of the bone it replaces in across)]
    for k, (a, b) in enumerate(across.tolist()):
        for mine, other in ((a, b), (b, a)):
            if len(members[int(part[mine])]) > 1:
                bones_of.setdefault(int(part[mine]), []).append((int(part[other]), k))
    if not bones_of:
        return representative
    trials = [(p, c, other, k) for p in sorted(bones_of) for c in members[p]
              for other, k in bones_of[p]]
    pairs = np.array([(c, representative[other]) for _, c, other, _ in trials], dtype=np.int64)
    # One call for the bones there are and the bones tried: each call of ``outside`` on a
    # large mesh costs a winding-number tree of its own.
    fractions = np.asarray(outside(np.concatenate([across, pairs])), dtype=np.float64).tolist()
    before, after = fractions[:len(across)], fractions[len(across):]
    trials = [(p, c, other, before[k]) for p, c, other, k in trials]
    fails = {(p, c) for (p, c, _, f), g in zip(trials, after) if g > max(OUTSIDE_FRACTION, f)}
    chosen = list(representative)
    for p in sorted(bones_of):
        for c in members[p]:
            if (p, c) not in fails:
                chosen[p] = c
                break
    return chosen


def extend_leaves(field, rows: np.ndarray, edges: np.ndarray, *,
                  ratio: float = SkeletonOptions.tip_ratio, max_bone_length: float):
    """Move each limb's end joint out towards the limb's tip.

    Thinning stops a curve about one limb radius short of the tip (the medial axis of a round
    cap ends at its centre, and a curve end is kept only once it stands alone), so the last
    joint of a finger or a tail sits well inside it. From each leaf joint, walk on along its
    bone's direction through interior voxels while the surface distance stays at least
    ``ratio`` times the leaf's own; the last voxel reached is the new leaf. A bone that grows
    longer than ``max_bone_length`` gets evenly spaced joints on it (it is straight and inside
    the mesh: its old part passed the bend test, its new part was walked voxel by voxel).

    Parameters
    ----------
    field : ForceField
    rows : (j,) int
        Joints as indices into the field's points.
    edges : (e, 2) int
        Bones, as pairs of positions in ``rows``.
    ratio : float
        In (0, 1]; smaller goes further out.
    max_bone_length : float
        Unit; 0 never splits.

    Returns
    -------
    rows : (k,) int64
        The joints with leaves moved (other joints unchanged, in the same places), followed by
        any joints added on lengthened bones.
    edges : (f, 2) int64
        The bones over ``rows``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (final joints); the extension is this project's, for limb ends.
    """
    grid = field.grid
    rows = np.array(rows, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    degree = np.bincount(edges.ravel(), minlength=len(rows))
    lookup = grid.row_index
    shortest = np.asarray(field.shortest, dtype=np.float64)
    taken = set(rows.tolist())
    h = grid.voxel_size
    centers = grid.centers
    degree = degree.tolist()
    edge_list = edges.tolist()
    for a, b in edge_list:
        for leaf, other in ((a, b), (b, a)):
            if degree[leaf] != 1:
                continue
            start = centers[rows[leaf]]
            direction = start - centers[rows[other]]
            norm = math.sqrt(direction.dot(direction))  # np.linalg.norm, to the bit
            if norm == 0:
                continue
            direction /= norm
            limit = shortest[rows[leaf]]
            best = rows[leaf]
            # Every step's voxel at once; the walk stops before the first one that fails.
            t = np.arange(0.5 * h, 2.0 * limit + h, 0.5 * h)
            walk = lookup[tuple(grid.voxel_of(start + t[:, None] * direction).T)]
            stop = (walk < 0) | (shortest[walk] < ratio * limit)
            reached = int(stop.argmax()) if stop.any() else len(walk)
            if reached:
                best = walk[reached - 1]
            if best not in taken:
                taken.discard(int(rows[leaf]))
                rows[leaf] = best
                taken.add(int(best))
    if max_bone_length <= 0:
        return rows, edges
    new_rows, new_edges = rows.tolist(), []
    # Bones well under max_bone_length stay one bone; only the others are measured exactly.
    vectors = centers[rows[edges[:, 1]]] - centers[rows[edges[:, 0]]]
    short = (np.sqrt((vectors * vectors).sum(axis=1)) < 0.9 * max_bone_length).tolist()
    for (a, b), is_short in zip(edge_list, short):
        if is_short:
            new_edges.append((a, b))
            continue
        pa, pb = centers[new_rows[a]], centers[new_rows[b]]
        bone = pb - pa
        pieces = _bone_pieces(math.sqrt(bone.dot(bone)), max_bone_length, 0.0)
        chain = [a]
        for i in range(1, pieces):
            index = tuple(grid.voxel_of((pa + (i / pieces) * bone)[None])[0])
            row = int(lookup[index])
            if row >= 0 and row not in taken:
                taken.add(row)
                new_rows.append(row)
                chain.append(len(new_rows) - 1)
        chain.append(b)
        new_edges.extend(zip(chain[:-1], chain[1:]))
    edges = np.sort(np.array(new_edges, dtype=np.int64).reshape(-1, 2), axis=1)
    return np.array(new_rows, dtype=np.int64), edges


def _bone_pieces(length: float, max_bone_length: float, bone_length: float) -> int:
    """How many equal bones a path of ``length`` is cut into: ``round(length / bone_length)``,
    or more to keep each at most ``max_bone_length`` (a zero turns either rule off)."""
    pieces = 1
    if max_bone_length > 0:
        pieces = math.ceil(length / max_bone_length - 1e-9)
    if bone_length > 0:
        pieces = max(pieces, math.floor(length / bone_length + 0.5))
    return pieces
