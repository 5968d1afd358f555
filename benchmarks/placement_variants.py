"""Where joints go along the cleaned chains: placement variants under the same grouped CV.

    python benchmarks/placement_variants.py              # the tables, 4-8 minutes
    python benchmarks/placement_variants.py -o benchmarks/quality/placement_variants.md

Issue 13's joint quality. Every variant below places joints on the same cleaned chains of the
62 artist-rigged models (``out/cv_cache``, :mod:`crossval`) and goes through the same last steps
(:func:`forcerig.skeleton.finish_skeleton` at the default options), so only *which chain points
become joints* differs. Learned parts are trained under the grouped 5-fold split of
:func:`crossval.crossvalidate` (by source pack): a model is always scored by ensembles fitted on
the other folds' packs, and every hyper-parameter is fixed in this file, not chosen on a fold.

Rows:

* ``oracle: ...``: the artists' own joints snapped onto the chains (as
  :func:`forcerig.skeleton.placement.training_rows` labels them), for their counts and/or positions. They
  use the answer, so they are ceilings that say which part of the placement loses what, not
  placements;
* ``rules`` (the default) and ``learned`` (:mod:`forcerig.skeleton.placement` as shipped: learned counts,
  learned per-point scores, non-maximum suppression);
* ``learned counts + ...``: the learned per-chain counts with other ways of choosing the
  points: even arc-length spacing; an exact dynamic programme over the learned scores (with
  and without an even-spacing prior); learned offsets from even spacing (regression on the
  chain's features and its radius, narrowing and bend profile around each slot); the rules'
  joints trimmed or topped up to the count; even slots snapped to the nearest rules joint
  (a narrowing, bend or limb root); each limb at the mean fractions of the training limbs
  of the same count with the nearest radius profiles; and the counts scaled by 1.3;
* ``learned, in-sample``: the shipped model (trained on all 62) scored on the 62, to show the
  gap between fitting these packs and carrying over to unseen ones.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import crossval  # noqa: E402

#: Fixed a priori: the slot-offset regression (same family as forcerig.skeleton.placement's trees).
SLOT_TREES = dict(n_estimators=150, max_depth=3, learning_rate=0.05, min_samples_leaf=10)
#: Voxels around an even slot at which the profile features are read.
SLOT_OFFSETS = np.arange(-8.0, 9.0, 2.0)
#: Weight of the even-spacing prior in the dynamic programme (scores are in [0, 1]).
PRIOR_WEIGHT = 0.3
#: Width of that prior, as a fraction of the chain's length.
PRIOR_WIDTH = 0.15
#: How far (a fraction of the spacing) an even slot moves to a rules joint.
SNAP_WINDOW = 0.25
#: Training limbs whose artists' fractions a limb of the same count borrows (their mean).
NEIGHBOURS = 15
#: Points of the resampled radius profile that describe a limb for the neighbours.
PROFILE_POINTS = 16
#: The count scale of the last learned row.
COUNT_SCALE = 1.3


def free(table, c: int, h: float) -> np.ndarray:
    """Points of chain ``c`` a placement may choose (away from its attachment joints), as in
    :func:`forcerig.skeleton.placement.place_from_table`."""
    s = table.arc[c]
    kind = int(table.kinds[c])
    ok = np.ones(len(s), dtype=bool)
    if kind in (0, 1, 3):
        ok &= s >= 1.5 * h
    if kind in (0, 3):
        ok &= s <= s[-1] - 1.5 * h
    return ok


def joint_graph(table, chosen: list):
    """The joint graph of chosen free points per chain (indices along each path), with the
    attachment joints every placement keeps."""
    from forcerig.skeleton.placement import _joint_graph

    pieces = []
    for c, path in enumerate(table.paths):
        kind = int(table.kinds[c])
        nodes = path.tolist()
        if kind == 4:
            pieces.append([nodes[0]])
            continue
        seq = [nodes[i] for i in chosen[c]]
        if kind in (0, 1, 3):
            seq = [nodes[0]] + seq
        if kind in (0, 3):
            seq = seq + [nodes[-1]]
        pieces.append(seq)
    return _joint_graph(pieces)


def artist_points(entry: dict, table) -> list:
    """Per chain, the free points the artist's joints snap to (the labels of
    :func:`forcerig.skeleton.placement.training_rows`: within three surface distances or two voxels,
    not onto a branch joint)."""
    from scipy.spatial import cKDTree

    from forcerig.skeleton.placement import SNAP_REACH

    field, stage, ref = entry["field"], entry["stage"], entry["reference"]
    model, h = field.model, float(field.grid.voxel_size)
    unit = model.to_unit(np.asarray(ref.positions, dtype=np.float64).reshape(-1, 3))
    reach = np.maximum(SNAP_REACH * np.asarray(ref.surface_distance) * model.scale, 2.0 * h)
    where: dict = {}
    for c, path in enumerate(table.paths):
        for i, node in enumerate(path.tolist()):
            where.setdefault(node, []).append((c, i))
    out = [set() for _ in table.paths]
    nodes = np.array(sorted(where), dtype=np.int64)
    if len(nodes):
        gap, near = cKDTree(stage.graph.positions[nodes]).query(unit)
        for g, n, r in zip(gap.tolist(), near.tolist(), reach.tolist()):
            owners = where[int(nodes[n])]
            if g <= r and len(owners) == 1:
                out[owners[0][0]].add(owners[0][1])
    return [[i for i in sorted(o) if free(table, c, h)[i]] for c, o in enumerate(out)]


def even_fractions(kind: int, k: int) -> np.ndarray:
    """Even slots as fractions of a chain's length: inside a link or loop, ``i / (k + 1)``; on a
    limb, ``i / (k + 1/2)`` (the last half a spacing short of the tip, where half the artists'
    limbs end); an isolated chain from end to end."""
    if kind in (0, 3):
        return np.arange(1, k + 1) / (k + 1)
    if kind == 1:
        return np.arange(1, k + 1) / (k + 0.5)
    return np.arange(k) / max(k - 1, 1)


def nearest_free(s: np.ndarray, targets, ok: np.ndarray) -> list:
    idx = np.flatnonzero(ok)
    if not len(idx):
        return []
    return sorted({int(idx[np.abs(s[idx] - t).argmin()]) for t in targets})


def best_subset(values: np.ndarray, s: np.ndarray, ok: np.ndarray, gap: float) -> list:
    """The increasing points ``i_1 < ... < i_k`` among ``ok``, at least ``gap`` apart along
    ``s``, maximising ``sum_j values[j, i_j]`` (exact, by dynamic programming)."""
    idx = np.flatnonzero(ok)
    k = min(len(values), len(idx))
    if k == 0:
        return []
    neg = -np.inf
    best = np.full((k, len(s)), neg)
    back = np.full((k, len(s)), -1, dtype=np.int64)
    best[0, idx] = values[0, idx]
    for j in range(1, k):
        top, top_at, p = neg, -1, 0
        for i in idx.tolist():
            while p < len(idx) and s[idx[p]] <= s[i] - gap:
                q = int(idx[p])
                if best[j - 1, q] > top:
                    top, top_at = best[j - 1, q], q
                p += 1
            if top_at >= 0:
                best[j, i] = top + values[j, i]
                back[j, i] = top_at
    j = k - 1
    while j > 0 and not np.isfinite(best[j]).any():
        j -= 1
    i = int(np.argmax(best[j]))
    chosen = []
    while j >= 0 and i >= 0:
        chosen.append(i)
        i, j = int(back[j, i]), j - 1
    return sorted(chosen)


def slot_features(table, c: int, k: int, h: float) -> np.ndarray:
    """``(k, f)``: for each even slot of chain ``c``, the chain's features, the slot's rank,
    and the chain's radius, narrowing, bend and rules-joint profiles read around it."""
    from forcerig.skeleton.placement import POINT_FEATURES

    kind = int(table.kinds[c])
    s = table.arc[c] / h
    length = s[-1]
    point = table.point[c]
    profiles = [point[:, POINT_FEATURES.index(n)]
                for n in ("radius_over_chain", "narrowing", "bend4", "is_rule")]
    rows = []
    for j, f in enumerate(even_fractions(kind, k)):
        at = np.clip(f * length + SLOT_OFFSETS, 0, length)
        rows.append(np.concatenate([table.chain[c], [kind, k, j, k - 1 - j, f, length,
                                                     f * length, length - f * length],
                                    *[np.interp(at, s, p) for p in profiles]]))
    return np.array(rows)


def limb_profile(entry: dict, table, c: int) -> np.ndarray:
    """A limb's description for its neighbours: its radius profile resampled at
    :data:`PROFILE_POINTS` fractions (over its largest radius) and its log length over the
    body's thickness."""
    from forcerig.skeleton.placement import CHAIN_FEATURES

    s = table.arc[c]
    r = entry["stage"].graph.shortest[table.paths[c]]
    profile = np.interp(np.linspace(0, s[-1], PROFILE_POINTS), s, r) / max(r.max(), 1e-12)
    return np.concatenate([profile, [np.log(table.chain[c, CHAIN_FEATURES.index(
        "length_over_body")] + 1e-3)]])


class Neighbours:
    """The artists' joint fractions of training limbs, looked up by count and profile."""

    def __init__(self):
        self.by_count: dict = {}

    def add(self, count: int, profile: np.ndarray, fractions: np.ndarray) -> None:
        self.by_count.setdefault(count, []).append((profile, fractions))

    def fractions(self, count: int, profile: np.ndarray):
        known = self.by_count.get(count)
        if not known:
            return None
        gap = np.array([np.linalg.norm(p - profile) for p, _ in known])
        nearest = np.argsort(gap, kind="stable")[:NEIGHBOURS]
        return np.mean([known[j][1] for j in nearest], axis=0)


class Folds:
    """Per fold: the placement of :func:`forcerig.skeleton.placement.fit_placement` and the slot-offset
    regression, fitted on the other folds; each model's learned counts and point scores."""

    def __init__(self, models, entries, tables, artists, folds: int = 5, seed: int = 0):
        from sklearn.ensemble import GradientBoostingRegressor
        from sklearn.model_selection import GroupKFold

        from forcerig.skeleton.placement import (fit_placement, point_features, predict_counts,
                                                 training_rows)

        rows = [training_rows(e["field"], e["stage"], e["reference"].positions,
                              e["reference"].surface_distance, table=t)
                for e, t in zip(entries, tables)]
        h = [float(e["field"].grid.voxel_size) for e in entries]
        self.fold = np.zeros(len(entries), dtype=np.int64)
        self.counts, self.scores, self.slots = [None] * len(entries), [None] * len(entries), {}
        self.neighbours: dict = {}
        split = GroupKFold(n_splits=folds).split(np.zeros(len(entries)),
                                                 groups=[m[2] for m in models])
        for fold, (train, test) in enumerate(split):
            placement = fit_placement(np.vstack([rows[i][0] for i in train]),
                                      np.concatenate([rows[i][1] for i in train]),
                                      np.vstack([rows[i][2] for i in train]),
                                      np.concatenate([rows[i][3] for i in train]), seed=seed)
            x, y = [], []
            self.neighbours[fold] = Neighbours()
            for i in train:
                t = tables[i]
                for c, got in enumerate(artists[i]):
                    if got and int(t.kinds[c]) == 1:
                        self.neighbours[fold].add(len(got), limb_profile(entries[i], t, c),
                                                  t.arc[c][got] / t.arc[c][-1])
                    if got and int(t.kinds[c]) != 4:
                        s = t.arc[c] / h[i]
                        x.append(slot_features(t, c, len(got), h[i]))
                        y.append(s[got] - even_fractions(int(t.kinds[c]), len(got)) * s[-1])
            self.slots[fold] = GradientBoostingRegressor(random_state=seed, **SLOT_TREES).fit(
                np.vstack(x), np.concatenate(y))
            for i in test:
                t = tables[i]
                self.fold[i] = fold
                self.counts[i] = predict_counts(placement, t)
                flat = placement.score(point_features(t))
                bounds = np.cumsum([0] + [len(p) for p in t.paths])
                self.scores[i] = [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
            print(f"  fold {fold + 1}/{folds}", file=sys.stderr, flush=True)


def choose(table, counts, h: float, how: str, scores=None, slots=None, rules=None,
           neighbours=None, entry=None) -> list:
    """Per chain, ``counts[c]`` free points chosen ``how``: ``even``, ``nms`` (the shipped
    greedy suppression), ``dp``, ``dp+prior``, ``slots``, ``rules`` (trimmed by score / topped
    up), ``snap`` (even slots moved to a rules joint within :data:`SNAP_WINDOW` spacings),
    ``neighbours`` (a limb at its neighbours' mean fractions, other chains even)."""
    from forcerig.skeleton.placement import _suppress

    out = []
    for c in range(len(table.paths)):
        kind, k, s = int(table.kinds[c]), int(counts[c]), table.arc[c]
        ok = free(table, c, h)
        if kind == 4 or k <= 0:
            out.append([])
            continue
        length = s[-1]
        gap = max(2.0 * h, 0.5 * length / (k + 1))
        fractions = even_fractions(kind, k)
        if how == "even":
            out.append(nearest_free(s, fractions * length, ok))
        elif how == "nms":
            out.append(_suppress(scores[c], s, ok, k, gap))
        elif how in ("dp", "dp+prior"):
            weight = PRIOR_WEIGHT if how == "dp+prior" else 0.0
            values = np.array([scores[c] + weight * np.exp(
                -0.5 * ((s / length - f) / PRIOR_WIDTH) ** 2) for f in fractions])
            out.append(best_subset(values, s, ok, gap))
        elif how == "slots":
            offsets = slots.predict(slot_features(table, c, k, h)) * h
            out.append(nearest_free(s, fractions * length + offsets, ok))
        elif how == "rules":
            chosen = sorted(rules[c], key=lambda i: -scores[c][i])[:max(k, 1)]
            for i in np.lexsort((np.arange(len(s)), -scores[c])).tolist():
                if len(chosen) >= k:
                    break
                if ok[i] and all(abs(s[i] - s[j]) >= gap for j in chosen):
                    chosen.append(i)
            out.append(sorted(chosen))
        elif how == "neighbours":
            borrowed = (neighbours.fractions(k, limb_profile(entry, table, c)) if kind == 1
                        else None)
            out.append(nearest_free(s, (fractions if borrowed is None else borrowed) * length,
                                    ok))
        elif how == "snap":
            candidates = np.array(rules[c], dtype=np.int64)
            moved = set()
            for i in nearest_free(s, fractions * length, ok):
                if len(candidates):
                    d = np.abs(s[candidates] - s[i])
                    j = int(np.argmin(d))
                    i = int(candidates[j]) if d[j] <= SNAP_WINDOW * length / (k + 1) else i
                moved.add(i)
            out.append(sorted(moved))
        else:
            raise ValueError(how)
    return out


def rules_points(entry: dict, table, h: float) -> list:
    """Per chain, the free points today's rules make joints."""
    from forcerig.skeleton import place_chain_joints

    stage = entry["stage"]
    joints = set(place_chain_joints(stage.graph, stage.chains, entry["field"].grid)
                 .joints.tolist())
    return [[i for i, n in enumerate(p.tolist()) if n in joints and free(table, c, h)[i]]
            for c, p in enumerate(table.paths)]


def summarise(label: str, rows: list, models: list) -> str:
    def med(key, idx):
        return float(np.median([rows[i][key] for i in idx]))

    every = range(len(rows))
    cells = [f"{med('cd_j2j', every):.4f}", f"{med('cd_b2b', every):.4f}",
             f"{med('joint_ratio', every):.2f}", f"{med('strict_precision', every):.3f}",
             f"{med('strict_recall', every):.3f}", f"{max(r['cd_j2j'] for r in rows):.3f}",
             str(sum(r["joint_ratio"] > 2 for r in rows)),
             str(sum(r["cd_j2j"] > 0.08 for r in rows))]
    for folder in crossval.FOLDERS:
        idx = [i for i, m in enumerate(models) if m[0] == folder]
        cells.append(f"{med('cd_j2j', idx):.3f} ({med('joint_ratio', idx):.2f})")
    return f"| {label} | " + " | ".join(cells) + " |"


def run(data: str = crossval.DATA) -> str:
    """Every variant's medians over the 62 models, as a markdown table."""
    from forcerig.skeleton import SkeletonOptions, finish_skeleton

    warnings.simplefilter("ignore")  # the bones-outside warnings of 62 rigs, many times over
    models = crossval.model_list(data)
    entries = [crossval.cached(data, f, n) for f, n, _ in models]
    from forcerig.skeleton.placement import chain_table, place_from_table

    tables = [chain_table(e["field"], e["stage"]) for e in entries]
    h = [float(e["field"].grid.voxel_size) for e in entries]
    artists = [artist_points(e, t) for e, t in zip(entries, tables)]
    truth = [[len(a) for a in got] for got in artists]
    rules = [rules_points(e, t, hh) for e, t, hh in zip(entries, tables, h)]
    clock = time.perf_counter()
    folds = Folds(models, entries, tables, artists)
    print(f"  trained in {time.perf_counter() - clock:.0f}s", file=sys.stderr)
    options = SkeletonOptions()

    def placed(pick):
        return [crossval.measure(finish_skeleton(e["field"], e["stage"],
                                                 joint_graph(tables[i], pick(i)), options), e)
                for i, e in enumerate(entries)]

    def learned(i, how, scale=1.0):
        counts = folds.counts[i]
        if scale != 1.0:
            counts = np.where(counts > 0, np.floor(counts * scale + 0.5), 0).astype(np.int64)
        return choose(tables[i], counts, h[i], how, folds.scores[i],
                      folds.slots[folds.fold[i]], rules[i], folds.neighbours[folds.fold[i]],
                      entries[i])

    variants = [
        ("oracle: artists' counts + artists' positions", lambda i: artists[i]),
        ("oracle: artists' counts + even spacing",
         lambda i: choose(tables[i], truth[i], h[i], "even")),
        ("oracle: artists' counts + learned scores (nms)",
         lambda i: choose(tables[i], truth[i], h[i], "nms", folds.scores[i])),
        ("oracle: artists' counts + learned slot offsets",
         lambda i: choose(tables[i], truth[i], h[i], "slots",
                          slots=folds.slots[folds.fold[i]])),
        ("rules' chain joints through this harness (the base of the next two)",
         lambda i: rules[i]),
        ("oracle: artists' limbs (counts + positions), rules' links",
         lambda i: [artists[i][c] if int(tables[i].kinds[c]) == 1 else rules[i][c]
                    for c in range(len(tables[i].paths))]),
        ("oracle: rules, limbs the artist leaves unrigged dropped",
         lambda i: [[] if int(tables[i].kinds[c]) == 1 and not truth[i][c] else rules[i][c]
                    for c in range(len(tables[i].paths))]),
        ("learned (today: counts + scores, nms)", None),
        ("learned counts + even spacing", lambda i: learned(i, "even")),
        ("learned counts + DP over scores", lambda i: learned(i, "dp")),
        ("learned counts + DP over scores + even prior", lambda i: learned(i, "dp+prior")),
        ("learned counts + learned slot offsets", lambda i: learned(i, "slots")),
        ("learned counts + limbs at their 15 nearest training limbs' fractions",
         lambda i: learned(i, "neighbours")),
        ("learned counts + rules' joints trimmed/topped up", lambda i: learned(i, "rules")),
        ("learned counts + even snapped to rules' joints", lambda i: learned(i, "snap")),
        (f"learned counts x{COUNT_SCALE} + even spacing",
         lambda i: learned(i, "even", COUNT_SCALE)),
    ]
    lines = ["| placement | CD-J2J | CD-B2B | joints/artist's | prec* | rec* | max CD-J2J "
             "| > 2x | > 0.08 | " + " | ".join(f"{f} J2J (ratio)" for f in crossval.FOLDERS)
             + " |", "|---|" + "---:|" * (8 + len(crossval.FOLDERS))]
    lines.append(summarise("rules (default)", [crossval.measure(
        crossval.skeleton_with(e, "rules"), e) for e in entries], models))
    for label, pick in variants:
        if pick is None:  # the shipped placement's own selection, exactly
            rows = [crossval.measure(finish_skeleton(
                e["field"], e["stage"], place_from_table(tables[i], folds.counts[i],
                                                         folds.scores[i], h[i]), options), e)
                for i, e in enumerate(entries)]
        else:
            rows = placed(pick)
        lines.append(summarise(label, rows, models))
        print(f"  {label}", file=sys.stderr, flush=True)
    lines.append(summarise("learned, in-sample (shipped model, trained on all 62)", [
        crossval.measure(crossval.skeleton_with(e, "learned"), e) for e in entries], models))
    return "\n".join(lines)


def worst_models(data: str = crossval.DATA, count: int = 10) -> str:
    """The rules' worst models by CD-J2J and every model above twice the artist's joints:
    what the rules give, what the artists' own joints on the same chains give, how many limbs
    the artist leaves unrigged (and the rules' joints on them), and how many artist joints no
    chain reaches (farther than :func:`artist_points`' snap from every chain point)."""
    from scipy.spatial import cKDTree

    from forcerig.skeleton.placement import SNAP_REACH, chain_table
    from forcerig.skeleton import SkeletonOptions, finish_skeleton

    warnings.simplefilter("ignore")
    models = crossval.model_list(data)
    entries = [crossval.cached(data, f, n) for f, n, _ in models]
    rules = [crossval.measure(crossval.skeleton_with(e, "rules"), e) for e in entries]
    order = sorted(range(len(models)), key=lambda i: -rules[i]["cd_j2j"])
    chosen = order[:count] + [i for i in order[count:] if rules[i]["joint_ratio"] > 2]
    lines = ["| model | rules CD-J2J (ratio) | artists' joints on the chains CD-J2J (ratio) | "
             "limbs / unrigged by the artist / rules' joints on those | artist joints / "
             "reached by no chain |", "|---|---:|---:|---:|---:|"]
    for i in chosen:
        e = entries[i]
        table = chain_table(e["field"], e["stage"])
        h = float(e["field"].grid.voxel_size)
        got = artist_points(e, table)
        oracle = crossval.measure(finish_skeleton(e["field"], e["stage"], joint_graph(
            table, got), SkeletonOptions()), e)
        on_rules = rules_points(e, table, h)
        limbs = [c for c in range(len(table.paths)) if int(table.kinds[c]) == 1]
        unrigged = [c for c in limbs if not got[c]]
        model, ref = e["field"].model, e["reference"]
        unit = model.to_unit(np.asarray(ref.positions, dtype=np.float64).reshape(-1, 3))
        points = np.unique(np.concatenate(table.paths)) if table.paths else np.zeros(0, int)
        gap = cKDTree(e["stage"].graph.positions[points]).query(unit)[0]
        reach = np.maximum(SNAP_REACH * np.asarray(ref.surface_distance) * model.scale,
                           2.0 * h)
        lines.append(f"| {models[i][1]} | {rules[i]['cd_j2j']:.3f} ({rules[i]['joint_ratio']:.2f})"
                     f" | {oracle['cd_j2j']:.3f} ({oracle['joint_ratio']:.2f}) | {len(limbs)} / "
                     f"{len(unrigged)} / {sum(len(on_rules[c]) for c in unrigged)} | "
                     f"{len(unit)} / {int((gap > reach).sum())} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=crossval.DATA)
    parser.add_argument("-o", "--output", help="also write the table here")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.data):
        print(f"no data at {args.data}", file=sys.stderr)
        return 2
    text = ("Medians over the 62 rigged models; learned parts under grouped 5-fold "
            "cross-validation by source pack (`python benchmarks/placement_variants.py`).\n\n"
            + run(args.data) + "\n\nThe rules' ten worst models and every model above twice "
            "the artist's joints:\n\n" + worst_models(args.data) + "\n")
    print(text, end="")
    if args.output:
        with open(args.output, "w", encoding="utf-8") as handle:
            handle.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
