"""Joint placement learned from artists' rigs: which chains get joints, how many, and where.

The curve skeleton of the paper (§3.3: field, candidates, thinning, connection, grouping) and
forcerig's chain clean-up give the chains along which an animator's joints lie; snapping the
artists' joints onto them loses little (median CD-J2J 0.02 on the 62 rigged models of the
shared data). What the rules of :func:`forcerig.skeleton.place_chain_joints` get wrong is which
points of the chains become joints. Here that is learned from artists' rigs, in two decisions:

1. per chain (:func:`chain_features`: length and thickness relative to the body, taper,
   flatness, straightness, its ends' degrees, height, mirror partner): how many joints an
   artist puts on it; a leaf chain given none is not rigged at all (a fin, a hat's brim, a
   cape's corner), and mirror-partner chains get the mean of their two counts;
2. per point (:func:`point_features`: distances along the chain to its ends in voxels and in
   local radii, thickness, narrowing, bend, force): a score of how likely an artist's joint
   lies there; each chain's joints are its highest-scoring points, one at a time, each
   suppressing its neighbours along the chain (non-maximum suppression).

Both are gradient-boosted trees (scikit-learn's ``GradientBoostingRegressor`` and
``GradientBoostingRegressor`` twice, only at training time), exported to plain arrays in a JSON
file and evaluated here with numpy (:class:`Placement`), so rigging never needs scikit-learn
or pickle. ``forcerig train`` (:func:`train_placement`) fits them on any folder of artist rigs
laid out like the shared data; the model shipped in ``forcerig/data/placement.json`` is
rebuilt, bit for bit, by ``benchmarks/train_placement.py``.

Measured under grouped 5-fold cross-validation by source pack on the 62 rigged models
(``benchmarks/placement_variants.py``, medians): the learned counts are off by 1.2 joints a
chain on average, but the per-point scores place a chain's joints no better than even spacing
does (with the artists' counts, CD-J2J 0.0445 either way, against 0.0306 at the artists' own
positions; with the learned counts, 0.050 against 0.049, at a strict precision 0.02 higher).
Nor did an exact dynamic programme over the scores, an even-spacing prior, learned offsets
from even slots, the nearest training limbs' fractions or the rules' joints trimmed to the
count do better (CD-J2J 0.049-0.054 with the learned counts, at 1.00-1.06 times the artist's
joints; 0.048 with the counts scaled by 1.3, at 1.22; the rules 0.047 at 1.33). The shipped model scored on the models it was trained on gets 0.040:
what it learns of where joints go are the packs' conventions, which do not carry over to
unseen packs, so ``forcerig train`` on a studio's own rigs is where it pays.

References
----------
.. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using Repulsive
   Force Field. Pacific Graphics 2003, §3.3 (the curve skeleton the joints are placed on).
.. [2] Friedman. Greedy function approximation: a gradient boosting machine. Annals of
   Statistics 29(5), 2001.
"""

from __future__ import annotations

import functools
import json
import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError, MissingDependencyError
from ..data import PLACEMENT

__all__ = ["Placement", "ChainTable", "chain_table", "chain_features", "point_features",
           "place_learned", "place_even", "load_placement", "train_placement",
           "training_rows", "FORMAT", "EVEN_SPACING"]

#: The format tag of a placement file.
FORMAT = "forcerig-placement-1"

#: Voxels; the width of the bump each snapped artist joint puts on its chain's point targets.
LABEL_WIDTH = 1.5

#: An artist joint labels the chains when within this many times its surface distance of them.
SNAP_REACH = 3.0

#: Voxels between joints of the ``even`` placement.
EVEN_SPACING = 4.0

#: Hyper-parameters of the two tree ensembles (fixed a priori, not chosen on any score).
COUNT_TREES = dict(n_estimators=150, max_depth=3, learning_rate=0.05, subsample=1.0,
                   min_samples_leaf=3)
POINT_TREES = dict(n_estimators=150, max_depth=4, learning_rate=0.1, subsample=1.0,
                   min_samples_leaf=20)

SHIPPED = PLACEMENT


# --------------------------------------------------------------------------------------------
# Features


@dataclass(frozen=True, eq=False)
class ChainTable:
    """The chains of a cleaned skeleton, oriented, with their features.

    Attributes
    ----------
    paths : list of (m_c,) int64
        Each chain's thinned points, from its attachment end (a branch joint, or the thicker
        end of an isolated chain) to its other end.
    kinds : (c,) int64
        0 link (branch joint to branch joint), 1 limb (branch joint to a leaf), 2 isolated
        (leaf to leaf), 3 loop (a joint to itself), 4 a single point.
    chain : (c, fc) float64
        Per-chain features (:data:`CHAIN_FEATURES`).
    point : list of (m_c, fp) float64
        Per-point features of each chain (:data:`POINT_FEATURES`).
    arc : list of (m_c,) float64
        Arc length from the attachment end (unit).
    partner : (c,) int64
        The mirror partner of each chain, or -1.
    """

    paths: list
    kinds: np.ndarray
    chain: np.ndarray
    point: list
    arc: list
    partner: np.ndarray


CHAIN_FEATURES = (
    "length", "length_voxels", "length_over_body", "mean_radius", "max_radius", "min_radius",
    "start_radius", "end_radius", "taper", "leaf_ends", "is_loop", "start_degree",
    "end_degree", "straightness", "length_share", "length_rank", "n_chains", "flatness",
    "height", "lateral", "has_partner", "leaves_at_start", "length_over_longest",
    "turning", "symmetric_model", "depth", "rules_count", "even_count",
)

POINT_FEATURES = (
    "fraction", "from_start_voxels", "to_end_voxels", "from_start_radii", "to_end_radii",
    "radius", "radius_over_chain", "narrowing", "bend2", "bend4", "is_start", "is_end",
    "force", "flatness", "radius_slope", "to_end_fraction", "to_rule_voxels",
    "to_rule_radii", "is_rule",
)


def _bend(points: np.ndarray, w: int) -> np.ndarray:
    """Turning angle (radians, 0 straight) at every point between the points ``w`` before and
    after it along the path (clipped at the ends)."""
    n = len(points)
    idx = np.arange(n)
    a = points[np.clip(idx - w, 0, n - 1)] - points
    b = points[np.clip(idx + w, 0, n - 1)] - points
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    ok = (na > 0) & (nb > 0)
    cos = np.where(ok, (a * b).sum(axis=1) / np.where(ok, na * nb, 1.0), -1.0)
    return math.pi - np.arccos(np.clip(cos, -1.0, 1.0))


def chain_table(field, stage) -> ChainTable:
    """Orient the cleaned chains and compute their per-chain and per-point features.

    Parameters
    ----------
    field : ForceField
    stage : forcerig.skeleton.CleanedChains

    Returns
    -------
    ChainTable

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    from . import arc_lengths, chain_degrees, grid_mirror_plane

    graph = stage.graph
    grid = field.grid
    h = float(grid.voxel_size)
    chains = list(stage.chains or [])
    degree = chain_degrees(chains)
    shortest = graph.shortest
    positions = graph.positions
    spread = stage.spread
    everything = np.unique(np.concatenate([np.asarray(c.path) for c in chains])) \
        if chains else np.zeros(0, np.int64)
    body = float(shortest[everything].max()) if len(everything) else h
    force_scale = float(graph.force[everything].max()) if len(everything) else 1.0
    force_scale = force_scale if force_scale > 0 else 1.0
    lo = positions[everything].min(axis=0) if len(everything) else np.zeros(3)
    hi = positions[everything].max(axis=0) if len(everything) else np.ones(3)
    extent = np.maximum(hi - lo, h)
    plane = grid_mirror_plane(grid)  # at the default symmetry, as the shipped model learnt
    centre = 0.5 * (lo + hi)
    if plane is not None:
        axis, m, _ = plane
        centre[axis] = grid.origin[axis] + (0.5 * m + 0.5) * h

    paths, kinds, arcs = [], [], []
    for c in chains:
        path = np.asarray(c.path, dtype=np.int64)
        if len(path) == 1:
            kind = 4
        elif c.start == c.end:
            kind = 3
        else:
            d0, d1 = degree.get(int(path[0]), 0), degree.get(int(path[-1]), 0)
            if d0 == 1 and d1 == 1:
                kind = 2
                if shortest[path[-1]] > shortest[path[0]]:
                    path = path[::-1]
            elif d0 == 1 or d1 == 1:
                kind = 1
                if d0 == 1:
                    path = path[::-1]
            else:
                kind = 0
                # Links run from the joint nearer the body's centre.
                if (np.linalg.norm(positions[path[-1]] - centre)
                        < np.linalg.norm(positions[path[0]] - centre)):
                    path = path[::-1]
        paths.append(np.ascontiguousarray(path))
        kinds.append(kind)
        arcs.append(arc_lengths(positions, paths[-1]) if len(path) > 1 else np.zeros(1))
    lengths = np.array([a[-1] for a in arcs], dtype=np.float64)
    total = float(lengths.sum()) or 1.0
    longest = float(lengths.max()) if len(lengths) else 1.0
    longest = longest or 1.0

    # Mirror partners: chains whose reflected midpoints and lengths agree.
    mids = np.array([positions[p].mean(axis=0) for p in paths]) if paths else np.zeros((0, 3))
    partner = np.full(len(paths), -1, dtype=np.int64)
    if plane is not None and len(paths) > 1:
        axis = plane[0]
        reflected = mids.copy()
        reflected[:, axis] = 2 * centre[axis] - reflected[:, axis]
        for i in range(len(paths)):
            off = abs(mids[i, axis] - centre[axis])
            if off < 2 * h:
                continue  # on the plane: its own mirror
            gap = np.linalg.norm(mids - reflected[i], axis=1)
            gap[i] = np.inf
            j = int(np.argmin(gap))
            similar = abs(lengths[j] - lengths[i]) <= 0.25 * max(lengths[i], lengths[j]) + 2 * h
            if gap[j] <= max(3 * h, 0.25 * lengths[i]) and similar and kinds[i] == kinds[j]:
                partner[i] = j
        mutual = np.array([p >= 0 and partner[p] == i for i, p in enumerate(partner)])
        partner[~mutual] = -1

    # Depth of each chain's attachment from the body: hops from the thickest chain.
    depth = _chain_depths(paths, shortest)
    # Where today's rules put joints (place_chain_joints at its defaults): a prior the trees
    # may follow or not.
    from . import place_chain_joints

    ruled = np.zeros(len(positions), dtype=bool)
    if chains:
        ruled[place_chain_joints(graph, chains, grid).joints] = True

    rows, points = [], []
    rank = np.argsort(np.argsort(lengths, kind="stable"), kind="stable") / max(len(paths), 1)
    leaf_count: dict = {}
    for p, k in zip(paths, kinds):
        if k == 1:
            leaf_count[int(p[0])] = leaf_count.get(int(p[0]), 0) + 1
    for i, (path, kind, s) in enumerate(zip(paths, kinds, arcs)):
        r = shortest[path]
        L = float(s[-1])
        pts = positions[path]
        r0, r1 = float(r[0]), float(r[-1])
        flat = (spread[path] / np.maximum(r, h)) if spread is not None else np.zeros(len(path))
        mid = mids[i]
        lateral = (abs(mid[plane[0]] - centre[plane[0]]) / extent[plane[0]]) if plane is not None \
            else float(np.linalg.norm((mid - centre)[[0, 2]] / extent[[0, 2]]))
        straight = float(np.linalg.norm(pts[-1] - pts[0]) / L) if L > 0 else 1.0
        bend2 = _bend(pts, 2) if len(path) > 2 else np.zeros(len(path))
        rows.append([
            L, L / h, L / body, r.mean() / body, r.max() / body, r.min() / body,
            r0 / body, r1 / body, r1 / max(r0, 1e-12), float(kind in (1, 2)) + float(kind == 2),
            float(kind == 3), degree.get(int(path[0]), 0), degree.get(int(path[-1]), 0),
            straight, L / total, rank[i], len(paths), float(np.median(flat)),
            (mid[1] - lo[1]) / extent[1], lateral, float(partner[i] >= 0),
            leaf_count.get(int(path[0]), 0), L / longest, float(bend2.sum()) / math.pi,
            float(plane is not None), depth[i],
            float(ruled[path[1:-1]].sum()) if len(path) > 2 else 0.0, L / (EVEN_SPACING * h),
        ])
        # Per point.
        rmax = max(float(r.max()), 1e-12)
        left = np.maximum.accumulate(r)
        right = np.maximum.accumulate(r[::-1])[::-1]
        narrowing = r / np.maximum(np.minimum(left, right), 1e-12)
        n = len(path)
        idx = np.arange(n)
        slope = (r[np.clip(idx + 2, 0, n - 1)] - r[np.clip(idx - 2, 0, n - 1)]) / (4 * h)
        bend4 = _bend(pts, 4) if n > 2 else np.zeros(n)
        rule_at = s[ruled[path]]
        to_rule = (np.abs(s[:, None] - rule_at[None, :]).min(axis=1) if len(rule_at)
                   else np.full(n, 100 * h))
        to_rule = np.minimum(to_rule, 100 * h)
        points.append(np.column_stack([
            s / L if L > 0 else np.zeros(n), s / h, (L - s) / h, s / max(r0, h),
            (L - s) / np.maximum(r, h), r / body, r / rmax, narrowing, bend2, bend4,
            (idx == 0).astype(float), (idx == n - 1).astype(float),
            graph.force[path] / force_scale, flat, slope, (L - s) / L if L > 0 else np.zeros(n),
            to_rule / h, to_rule / np.maximum(r, h), ruled[path].astype(float),
        ]).astype(np.float64))
    chain = np.array(rows, dtype=np.float64).reshape(-1, len(CHAIN_FEATURES))
    return ChainTable(paths=paths, kinds=np.array(kinds, dtype=np.int64), chain=chain,
                      point=points, arc=arcs, partner=partner)


def _chain_depths(paths: list, shortest: np.ndarray) -> np.ndarray:
    """Hops from the chain holding the thickest point to each chain, through shared ends."""
    n = len(paths)
    if n == 0:
        return np.zeros(0)
    ends: dict = {}
    for i, p in enumerate(paths):
        for e in {int(p[0]), int(p[-1])}:
            ends.setdefault(e, []).append(i)
    start = int(np.argmax([shortest[p].max() for p in paths]))
    depth = np.full(n, -1.0)
    depth[start] = 0
    frontier = [start]
    while frontier:
        nxt = []
        for i in frontier:
            for e in {int(paths[i][0]), int(paths[i][-1])}:
                for j in ends[e]:
                    if depth[j] < 0:
                        depth[j] = depth[i] + 1
                        nxt.append(j)
        frontier = nxt
    depth[depth < 0] = n
    return depth


def chain_features(table: ChainTable) -> np.ndarray:
    """``(c, fc)`` per-chain features of :func:`chain_table` (:data:`CHAIN_FEATURES`)."""
    return table.chain


def point_features(table: ChainTable) -> np.ndarray:
    """``(total points, fc + fp)`` per-point features: each point's chain's features, then its
    own (:data:`POINT_FEATURES`), chains in order."""
    blocks = [np.hstack([np.repeat(table.chain[i:i + 1], len(p), axis=0), p])
              for i, p in enumerate(table.point)]
    return np.vstack(blocks) if blocks else np.zeros((0, len(CHAIN_FEATURES)
                                                     + len(POINT_FEATURES)))


# --------------------------------------------------------------------------------------------
# Tree ensembles as arrays


@dataclass(frozen=True, eq=False)
class _Forest:
    """A sum of regression trees: ``scale * sum(tree(x)) + offset``; sklearn's convention
    (``x <= threshold`` goes left, features compared as float32)."""

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    scale: float
    offset: float
    depth: int

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64).astype(np.float32).astype(np.float64)
        if len(x) == 0:
            return np.zeros(0)
        node = np.broadcast_to(self.roots, (len(x), len(self.roots))).copy()
        rows = np.arange(len(x))[:, None]
        for _ in range(self.depth):
            f = self.feature[node]
            inner = f >= 0
            go_left = x[rows, np.where(inner, f, 0)] <= self.threshold[node]
            node = np.where(inner, np.where(go_left, self.left[node], self.right[node]), node)
        return self.scale * self.value[node].sum(axis=1) + self.offset

    @classmethod
    def from_sklearn(cls, model, offset: float = 0.0) -> "_Forest":
        feature, threshold, left, right, value, roots = [], [], [], [], [], []
        base, depth = 0, 0
        for estimator in model.estimators_[:, 0]:
            t = estimator.tree_
            roots.append(base)
            feature.append(np.where(t.children_left >= 0, t.feature, -1))
            threshold.append(t.threshold)
            left.append(np.where(t.children_left >= 0, t.children_left + base, -1))
            right.append(np.where(t.children_right >= 0, t.children_right + base, -1))
            value.append(t.value[:, 0, 0])
            base += t.node_count
            depth = max(depth, int(t.max_depth))
        return cls(np.concatenate(feature).astype(np.int64),
                   np.concatenate(threshold).astype(np.float64),
                   np.concatenate(left).astype(np.int64), np.concatenate(right).astype(np.int64),
                   np.concatenate(value).astype(np.float64), np.array(roots, dtype=np.int64),
                   float(model.learning_rate), float(offset), depth)

    def to_dict(self) -> dict:
        return {"feature": self.feature.tolist(), "threshold": self.threshold.tolist(),
                "left": self.left.tolist(), "right": self.right.tolist(),
                "value": self.value.tolist(), "roots": self.roots.tolist(),
                "scale": self.scale, "offset": self.offset, "depth": self.depth}

    @classmethod
    def from_dict(cls, d: dict) -> "_Forest":
        return cls(np.array(d["feature"], dtype=np.int64),
                   np.array(d["threshold"], dtype=np.float64),
                   np.array(d["left"], dtype=np.int64), np.array(d["right"], dtype=np.int64),
                   np.array(d["value"], dtype=np.float64), np.array(d["roots"], dtype=np.int64),
                   float(d["scale"]), float(d["offset"]), int(d["depth"]))


@dataclass(frozen=True, eq=False)
class Placement:
    """A trained placement: the joint-count ensemble per chain and the joint-score ensemble
    per point (:mod:`forcerig.skeleton.placement`).

    Attributes
    ----------
    count : _Forest
        Chain features to the expected number of artist joints on the chain.
    score : _Forest
        Point features to how near an artist's joint lies (1 at one, falling off over 1.5 voxels).
    meta : dict
        What it was trained on (models, folders) and how.
    """

    count: "_Forest"
    score: "_Forest"
    meta: dict

    def to_json(self) -> str:
        """The placement file's text (deterministic: same model, same bytes)."""
        return json.dumps({"format": FORMAT, "meta": self.meta,
                           "chain_features": list(CHAIN_FEATURES),
                           "point_features": list(POINT_FEATURES),
                           "count": self.count.to_dict(), "score": self.score.to_dict()},
                          sort_keys=True, separators=(",", ":")) + "\n"

    def save(self, path) -> None:
        from ..io.atomic import atomic_write_text

        atomic_write_text(os.fspath(path), self.to_json())


def load_placement(path=None) -> Placement:
    """Read a placement file (default: the one shipped with forcerig); cached per path.

    Raises
    ------
    InputError
        The file cannot be read or is not a placement file of this format.
    """
    return _load(os.path.abspath(os.fspath(path)) if path is not None else SHIPPED)


@functools.lru_cache(maxsize=8)
def _load(path: str) -> Placement:
    try:
        with open(path, encoding="utf-8") as handle:
            d = json.load(handle)
    except OSError as exc:
        raise InputError(f"cannot read the placement file: {exc.strerror or exc}", path) from None
    except ValueError:
        raise InputError("not a placement file (not JSON)", path) from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError(f"not a placement file of format {FORMAT}", path)
    if (d.get("chain_features") != list(CHAIN_FEATURES)
            or d.get("point_features") != list(POINT_FEATURES)):
        raise InputError("the placement file was trained on other features; retrain it with "
                         "forcerig train", path)
    try:
        return Placement(_Forest.from_dict(d["count"]), _Forest.from_dict(d["score"]),
                         d.get("meta", {}))
    except (KeyError, TypeError, ValueError):
        raise InputError("the placement file is damaged", path) from None


# --------------------------------------------------------------------------------------------
# Placement


def _suppress(scores: np.ndarray, s: np.ndarray, eligible: np.ndarray, k: int,
              gap: float) -> list:
    """Up to ``k`` indices of the highest scores among ``eligible``, each at least ``gap``
    (arc length) from those taken before; ties by index."""
    order = np.lexsort((np.arange(len(scores)), -scores))
    taken: list = []
    for i in order.tolist():
        if len(taken) >= k:
            break
        if not eligible[i]:
            continue
        if all(abs(s[i] - s[j]) >= gap for j in taken):
            taken.append(i)
    return sorted(taken)


def _joint_graph(pieces: list):
    from . import JointGraph

    joints, edges = set(), set()
    for seq in pieces:
        joints.update(seq)
        for a, b in zip(seq[:-1], seq[1:]):
            if a != b:
                edges.add((min(a, b), max(a, b)))
    joint_list = np.array(sorted(joints), dtype=np.int64)
    slot = {n: i for i, n in enumerate(joint_list.tolist())}
    edge_list = np.array(sorted((slot[a], slot[b]) for a, b in edges), dtype=np.int64)
    return JointGraph(joints=joint_list, edges=edge_list.reshape(-1, 2))


def _length_voxels(chain_x: np.ndarray) -> np.ndarray:
    """Each chain's length in voxels, at least 1: the count model predicts joints per voxel,
    so that a chain longer than any seen in training still gets joints in proportion."""
    return np.maximum(chain_x[:, CHAIN_FEATURES.index("length_voxels")], 1.0)


def predict_counts(placement: Placement, table: ChainTable) -> np.ndarray:
    """Joints per chain (not counting its attachment joints), mirror partners averaged."""
    per_voxel = placement.count(table.chain)
    raw = np.maximum(per_voxel * _length_voxels(table.chain), 0.0)
    both = np.where(table.partner >= 0, 0.5 * (raw + raw[np.maximum(table.partner, 0)]), raw)
    return np.floor(both + 0.5).astype(np.int64)


def place_from_table(table: ChainTable, counts: np.ndarray, scores: list, h: float):
    """Joints along each chain of ``table``: ``counts[c]`` of chain c's highest ``scores``
    (non-maximum suppressed along the chain); branch joints always stay; a limb given none is
    left out.

    Returns
    -------
    JointGraph
    """
    pieces = []
    for c, path in enumerate(table.paths):
        kind = int(table.kinds[c])
        path_list = path.tolist()
        if kind == 4:
            pieces.append([path_list[0]])
            continue
        s = table.arc[c]
        n = len(path)
        k = int(counts[c])
        eligible = np.ones(n, dtype=bool)
        if kind in (0, 1, 3):  # an attachment joint stays; the points at it are not free
            eligible &= s >= 1.5 * h
        if kind in (0, 3):
            eligible &= s <= s[-1] - 1.5 * h
        if kind == 2:
            k = max(k, 2)
        if kind == 3:
            k = max(k, 2)
        if kind == 0 or kind == 3 or k > 0:
            gap = max(2.0 * h, 0.5 * s[-1] / (k + 1))
            taken = _suppress(scores[c], s, eligible, k, gap)
            seq = [path_list[i] for i in taken]
            if kind in (0, 1, 3):
                seq = [path_list[0]] + seq
            if kind in (0, 3):
                seq = seq + [path_list[-1]]
            if len(seq) == 1 and kind == 1:
                seq.append(path_list[-1])
            pieces.append(seq)
        else:
            pieces.append([path_list[0]])
    return _joint_graph(pieces)


def place_even(field, stage, spacing: float = EVEN_SPACING):
    """Joints every ``spacing`` voxels along each cleaned chain (ends kept), no learning: the
    baseline the learned placement is measured against.

    Returns
    -------
    JointGraph
    """
    from . import arc_lengths

    h = float(field.grid.voxel_size)
    pieces = []
    for c in stage.chains or []:
        path = np.asarray(c.path, dtype=np.int64)
        if len(path) == 1:
            pieces.append([int(path[0])])
            continue
        s = arc_lengths(stage.graph.positions, path)
        k = max(1, int(math.floor(s[-1] / (spacing * h) + 0.5)))
        targets = np.arange(1, k) / k * s[-1]
        idx = sorted(set(np.abs(s[None, :] - targets[:, None]).argmin(axis=1).tolist()))
        pieces.append([int(path[0])] + [int(path[i]) for i in idx if 0 < i < len(path) - 1]
                      + [int(path[-1])])
    return _joint_graph(pieces)


def place_learned(field, stage, options):
    """The joint-placement step for ``SkeletonOptions.placement`` other than ``rules``:
    ``even`` (:func:`place_even`), ``learned`` (the shipped model) or a placement file.

    Returns
    -------
    JointGraph
    """
    if options.placement == "even":
        return place_even(field, stage)
    placement = load_placement(None if options.placement == "learned" else options.placement)
    table = chain_table(field, stage)
    return place_with(placement, table, float(field.grid.voxel_size))


def place_with(placement: Placement, table: ChainTable, h: float):
    """Place joints on a :class:`ChainTable` with a trained :class:`Placement`."""
    counts = predict_counts(placement, table)
    features = point_features(table)
    flat = placement.score(features) if len(features) else np.zeros(0)
    bounds = np.cumsum([0] + [len(p) for p in table.paths])
    scores = [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return place_from_table(table, counts, scores, h)


# --------------------------------------------------------------------------------------------
# Training


def training_rows(field, stage, reference_positions: np.ndarray,
                  reference_surface: np.ndarray, table: ChainTable | None = None):
    """Features and labels of one model from its artist's deforming joints.

    Each artist joint is snapped to the nearest point of the cleaned chains when it lies
    within twice its own surface distance (or two voxels) of it; a joint snapped to a branch
    joint counts for no chain. A chain's count is the distinct points snapped onto it away
    from its attachment joints; a point is positive when a snapped point lies within 1.5
    voxels of it along its chain.

    Parameters
    ----------
    field : ForceField
    stage : CleanedChains
    reference_positions : (jr, 3) float
        The artist's deforming joints in the input's coordinates.
    reference_surface : (jr,) float
        Their shortest distances to the surface, input units.
    table : ChainTable, optional

    Returns
    -------
    chain_x : (c, fc) float64
    counts : (c,) float64
    point_x : (p, fc + fp) float64
    point_y : (p,) float64
    """
    table = table if table is not None else chain_table(field, stage)
    model = field.model
    h = float(field.grid.voxel_size)
    graph = stage.graph
    unit = model.to_unit(np.asarray(reference_positions, dtype=np.float64).reshape(-1, 3))
    reach = np.maximum(SNAP_REACH * np.asarray(reference_surface, dtype=np.float64)
                       * model.scale, 2.0 * h)
    counts = np.zeros(len(table.paths))
    labels = [np.zeros(len(p)) for p in table.paths]
    if table.paths:
        where = {}
        for c, path in enumerate(table.paths):
            for i, node in enumerate(path.tolist()):
                where.setdefault(node, []).append((c, i))
        nodes = np.array(sorted(where), dtype=np.int64)
        from scipy.spatial import cKDTree

        gap, near = cKDTree(graph.positions[nodes]).query(unit)
        snapped: dict = {}
        for g, n, r in zip(gap.tolist(), near.tolist(), reach.tolist()):
            if g > r:
                continue
            owners = where[int(nodes[n])]
            if len(owners) != 1:
                continue  # a branch joint, shared by its chains
            c, i = owners[0]
            snapped.setdefault(c, set()).add(i)
        for c, idx in snapped.items():
            s = table.arc[c]
            kind = int(table.kinds[c])
            free = [i for i in idx if not (kind in (0, 1, 3) and s[i] < 1.5 * h)
                    and not (kind in (0, 3) and s[i] > s[-1] - 1.5 * h)]
            counts[c] = len(free)
            near = np.abs(s[:, None] - s[sorted(idx)][None, :]).min(axis=1)
            labels[c] = np.exp(-0.5 * (near / (LABEL_WIDTH * h)) ** 2)
    return table.chain, counts, point_features(table), np.concatenate(labels) if labels \
        else np.zeros(0)


def fit_placement(chain_x, counts, point_x, point_y, meta: dict | None = None,
                  seed: int = 0) -> Placement:
    """Fit the two ensembles (scikit-learn, fixed seed) and export them to arrays.

    Raises
    ------
    MissingDependencyError
        scikit-learn is not installed (``pip install forcerig[train]``).
    """
    try:
        from sklearn.ensemble import GradientBoostingRegressor
    except ImportError:
        raise MissingDependencyError(
            "training a placement needs scikit-learn: pip install 'forcerig[train]'") from None
    chain_x = np.asarray(chain_x, dtype=np.float64)
    point_x = np.asarray(point_x, dtype=np.float64)
    point_y = np.asarray(point_y, dtype=np.float64)
    if len(chain_x) < 2 or not (point_y > 0.5).any():
        raise InputError("too few chains or joints to train a placement on", "training data")
    counter = GradientBoostingRegressor(random_state=seed, init="zero", **COUNT_TREES)
    voxels = _length_voxels(chain_x)
    counter.fit(chain_x, np.asarray(counts, dtype=np.float64) / voxels, sample_weight=voxels)
    scorer = GradientBoostingRegressor(random_state=seed, init="zero", **POINT_TREES)
    scorer.fit(point_x, point_y)
    import sklearn

    info = dict(meta or {})
    info.update({"library": f"scikit-learn {sklearn.__version__}", "seed": seed,
                 "count_trees": COUNT_TREES, "point_trees": POINT_TREES,
                 "n_chains": int(len(chain_x)), "n_points": int(len(point_x))})
    return Placement(_Forest.from_sklearn(counter), _Forest.from_sklearn(scorer), info)


def train_placement(directories, *, progress=None, seed: int = 0, options=None) -> Placement:
    """Train a placement on folders of artist rigs laid out like the shared data
    (``NAME.bind.obj`` and ``NAME.joints.json``; :mod:`forcerig.io.reference`).

    Every model is rigged up to its cleaned chains with ``options`` (default
    :class:`forcerig.pipeline.RigOptions`), and its artist's deforming joints label them
    (:func:`training_rows`).

    Parameters
    ----------
    directories : str or sequence of str
    progress : callable, optional
        ``progress(name, done, total)``.
    seed : int
    options : RigOptions, optional

    Returns
    -------
    Placement

    Raises
    ------
    InputError
        A folder holds no rigged model, or too few to learn from.
    MissingDependencyError
        scikit-learn is missing.
    """
    from ..field.force import force_field
    from ..io.model import load
    from ..pipeline import make_options
    from ..io.reference import list_references, read_reference
    from . import clean_chains
    from ..voxels.voxelize import ThinPartWarning

    if isinstance(directories, (str, os.PathLike)):
        directories = [directories]
    options = make_options(options)
    jobs = []
    for directory in directories:
        names = list_references(directory)
        if not names:
            raise InputError("no rigged model (NAME.bind.obj with NAME.joints.json) here",
                             os.fspath(directory))
        jobs += [(os.fspath(directory), n) for n in names]
    report = progress or (lambda name, done, total: None)
    cx, cy, px, py = [], [], [], []
    for done, (directory, name) in enumerate(jobs):
        report(name, done, len(jobs))
        reference = read_reference(directory, name, allow_unweighted=True)
        model = load(reference.model_path)
        with warnings.catch_warnings():
            # Parts too thin for a voxel only lack curves; they teach nothing either way.
            warnings.simplefilter("ignore", ThinPartWarning)
            # The base grid's chains only: the refinement's local grids are not needed.
            field = force_field(model, voxel_size=options.voxel_size,
                                octree_level=options.octree_level, n_rays=options.n_rays,
                                directions=options.directions, backend=options.backend,
                                max_refinement=1, memory_limit=options.memory_limit)
        stage = clean_chains(field, options.skeleton)
        a, b, c, d = training_rows(field, stage, reference.skeleton.positions,
                                   reference.skeleton.surface_distance)
        cx.append(a), cy.append(b), px.append(c), py.append(d)
    report("", len(jobs), len(jobs))
    meta = {"models": [n for _, n in jobs],
            "folders": sorted({os.path.basename(os.path.normpath(d)) for d, _ in jobs})}
    return fit_placement(np.vstack(cx), np.concatenate(cy), np.vstack(px), np.concatenate(py),
                         meta=meta, seed=seed)
