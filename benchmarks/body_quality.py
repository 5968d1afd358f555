"""Quality of the body stage against today's rules, cross-validated by source pack.

    python benchmarks/quality_report.py --body         # the table, leave one pack out
    python benchmarks/body_quality.py --json out/quality.json   # the same, per-model figures

Every artist-rigged model of ``../shared/data`` (``rigged``, ``rigged_cc0``, ``rigged_more``,
``rigged_named``: :mod:`body_data`, its rigs up to the skeleton cached in the temporary folder)
is scored twice: with today's rules (the generic pipeline) and with the body stage
(:func:`forcerig.body.placing.place_by_anatomy`) placing joints with tables fitted on the rigs
of the *other source packs only* (leave one pack out; packs as ``benchmarks/crossval.py``
defines them). Nothing is tuned on the fold it is scored on: the stage's constants are fixed in
:mod:`forcerig.body.limbs` and :mod:`forcerig.body.anatomy`.

The body (plan, up, front) is orient's :func:`forcerig.body.orient.find_body` when that is
installed; otherwise the ground-truth plan of ``benchmarks/body_plans.json`` with the rigs'
own orientation (up +Y, the facing read off the artist's left and right joints), and the
body-plan accuracy column says ``n/a``.

Metrics (:func:`forcerig.evaluate.evaluate_skeleton`, only the artist's ``deforming`` joints):
CD-J2J, CD-B2B, joint ratio, *strict* precision and recall (tolerance
:func:`forcerig.evaluate.surface_tolerance`, as in ``crossval.py``), medians per plan and over
all models. *Role accuracy*: of the artist's joints of the 14 core roles
(:data:`forcerig.body.roles.CORE_ROLES`, read from their names by
:func:`forcerig.body.names.roles_of`), the share whose joint of the same role in our skeleton
lies within 0.05 of the mesh's longest bounding-box side; *swaps*: those whose joint of the
mirror role lies nearer and within that distance (left and right exchanged).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

#: Role accuracy tolerance, as a fraction of the longest bounding-box side (the issue's).
ROLE_TOLERANCE = 0.05

#: The issue's targets: per plan, (metric, bound, "<=" or ">=").
TARGETS = {
    "humanoid": (("role_accuracy", 0.90, ">="), ("cd_j2j", 0.030, "<="),
                 ("cd_b2b", 0.015, "<="), ("strict_precision", 0.70, ">="),
                 ("strict_recall", 0.70, ">="), ("joint_ratio", 0.8, ">="),
                 ("joint_ratio", 1.25, "<=")),
    "quadruped": (("role_accuracy", 0.85, ">="), ("cd_j2j", 0.035, "<=")),
    "all": (("cd_j2j", 0.035, "<="),),
}

KEYS = (("cd_j2j", "CD-J2J", ".4f"), ("cd_b2b", "CD-B2B", ".4f"),
        ("strict_precision", "prec*", ".2f"), ("strict_recall", "rec*", ".2f"),
        ("joint_ratio", "ratio", ".2f"))


def artist_roles(entry: dict, plan: str) -> tuple:
    """The artist's deforming joints' roles, read from their names in ``plan``."""
    from forcerig.body.names import roles_of

    ref = entry["reference"]
    return roles_of(entry["names"], ref.parents, ref.positions, plan)


def true_body(entry: dict, plan: str, roles):
    """The model's plan with its own orientation: up +Y (every shared rig's), front from the
    artist's sides (``front = cross(left, up)``, left from the mean of the right to the left
    joints)."""
    from forcerig.core.results import Body

    pos = np.asarray(entry["reference"].positions, dtype=np.float64)
    up = np.array([0.0, 1.0, 0.0])
    left = [p for r, p in zip(roles, pos) if r and r.endswith(".L")]
    right = [p for r, p in zip(roles, pos) if r and r.endswith(".R")]
    front = np.array([0.0, 0.0, 1.0])
    if left and right:
        side = np.mean(left, axis=0) - np.mean(right, axis=0)
        side[1] = 0.0
        if np.linalg.norm(side) > 0:
            side /= np.linalg.norm(side)
            front = np.cross(side, up)
    return Body(plan=plan, confidence=1.0, up=up, front=front)


def found_body(entry: dict):
    """:func:`forcerig.body.plan.find_body` on the cached rig."""
    from forcerig.body.plan import find_body

    field = entry["field"]
    return find_body(field.model, field, entry["skeleton"])


def prepare(models, entries, progress=True) -> list:
    """Per model: artist roles, the body, its interior and the training rows."""
    from forcerig.body.placing import PLACED_PLANS, body_interior, training_rows

    out = []
    clock = time.perf_counter()
    for k, ((folder, name, pack, plan), e) in enumerate(zip(models, entries)):
        found = found_body(e)
        roles = artist_roles(e, plan)
        truth = true_body(e, plan, roles)
        body = found if found is not None else truth
        item = {"roles": roles, "body": body, "plan": plan, "found_plan":
                None if found is None else found.plan}
        if body.plan in PLACED_PLANS:
            item["interior"] = body_interior(e["field"].model, e["field"], body)
        if plan in PLACED_PLANS:
            # Training rows use the true body: the tables learn where the artists put joints.
            interior = item["interior"] if body.plan == plan and found is None else \
                body_interior(e["field"].model, e["field"], truth)
            item["rows"] = training_rows(interior, plan, roles, e["reference"].positions)
        out.append(item)
        if progress:
            print(f"\r  prepare {k + 1}/{len(models)} {time.perf_counter() - clock:6.1f}s",
                  end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return out


def fit(prepared, indices) -> dict:
    """Tables fitted on the rigs ``indices``."""
    from forcerig.body.tables import fit_tables

    by_plan: dict = {}
    for i in indices:
        if "rows" in prepared[i]:
            by_plan.setdefault(prepared[i]["plan"], []).append(prepared[i]["rows"])
    return fit_tables(by_plan, meta={"rigs": len(indices)})


def role_accuracy(skeleton, entry: dict, roles, plan: str) -> tuple:
    """``(hits, total, swapped)`` over the artist's core-role joints (see the module text)."""
    from forcerig.body.roles import CORE_ROLES, mirror_role
    from forcerig.evaluate.metrics import bbox_scale

    if plan not in CORE_ROLES:
        return 0, 0, 0
    limit = ROLE_TOLERANCE * bbox_scale(entry["vertices"])
    ours = {}
    if skeleton.roles is not None:
        ours = {r: p for r, p in zip(skeleton.roles, np.asarray(skeleton.positions)) if r}
    hits = total = swapped = 0
    for role, p in zip(roles, np.asarray(entry["reference"].positions)):
        if role not in CORE_ROLES[plan]:
            continue
        total += 1
        own = np.linalg.norm(ours[role] - p) if role in ours else np.inf
        hits += own <= limit
        other = mirror_role(role)
        if other != role and other in ours:
            d = np.linalg.norm(ours[other] - p)
            swapped += d < own and d <= limit
    return hits, total, swapped


def measure(skeleton, entry: dict) -> dict:
    """The distances of :func:`forcerig.evaluate.evaluate_skeleton` and strict precision and
    recall."""
    from forcerig.evaluate import evaluate_skeleton, joint_precision_recall, surface_tolerance

    ref = entry["reference"]
    row = evaluate_skeleton(skeleton, ref, (entry["vertices"], entry["faces"]),
                            tolerance=entry["diameter"])
    p, r = joint_precision_recall(np.asarray(skeleton.positions), np.asarray(ref.positions),
                                  surface_tolerance(ref))
    row["strict_precision"], row["strict_recall"] = p, r
    return row


def placements(entry: dict, item: dict, tables: dict) -> dict:
    """The body stage's skeleton of one model in each joint mode
    (:data:`forcerig.body.tables.JOINT_MODES`), with ``tables``; ``{}`` for a body it does not
    place."""
    from forcerig.body.placing import (MERGE_GAP, PLACED_PLANS, place_by_anatomy,
                                       rules_with_roles, with_rules_joints)

    if item["body"].plan not in PLACED_PLANS:
        return {}
    rules = entry["skeleton"]
    placed = place_by_anatomy(entry["field"].model, entry["field"], rules, item["body"],
                              tables=tables, interior=item["interior"], mode="anatomy")
    return {"anatomy": placed, "rules": rules_with_roles(placed, rules),
            "both": with_rules_joints(placed, rules, MERGE_GAP * item["interior"].size)}


def j2j(skeleton, entry: dict) -> float:
    """CD-J2J against the artist's deforming joints (as :func:`measure` gives it)."""
    from forcerig.evaluate.metrics import bbox_scale, cd_j2j

    return cd_j2j(np.asarray(skeleton.positions), np.asarray(entry["reference"].positions),
                  scale=bbox_scale(entry["vertices"]))


def inner_scores(models, entries, prepared, packs, progress=True) -> dict:
    """For every pair of source packs, the CD-J2J of each of their models in each joint mode
    with tables fitted on the *other* packs (neither of the two): ``{(pack_a, pack_b): {model:
    {mode: cd}}}``, pairs sorted. What the joint modes are chosen on for a held-out pack, so
    that neither the tables nor the choice ever saw it."""
    out = {}
    clock = time.perf_counter()
    pairs = [(a, b) for k, a in enumerate(packs) for b in packs[k + 1:]]
    for n, (a, b) in enumerate(pairs):
        inside = [i for i, m in enumerate(models) if m[2] in (a, b)]
        tables = fit(prepared, [i for i, m in enumerate(models) if m[2] not in (a, b)])
        cell = {}
        for i in inside:
            cell[i] = {mode: j2j(sk, entries[i]) for mode, sk in
                       placements(entries[i], prepared[i], tables).items()}
        out[(a, b)] = cell
        if progress:
            print(f"\r  inner folds {n + 1}/{len(pairs)} {time.perf_counter() - clock:6.1f}s",
                  end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return out


def chosen_joints(models, prepared, inner, held_out: str) -> dict:
    """The joint mode per found plan for the pack ``held_out``: the lowest median CD-J2J over
    the other packs' models, each scored with tables fitted without its pack and
    ``held_out`` (:func:`inner_scores`)."""
    from forcerig.body.tables import choose_joints

    scores: dict = {}
    for i, m in enumerate(models):
        if m[2] == held_out:
            continue
        cell = inner[tuple(sorted((held_out, m[2])))].get(i, {})
        if cell:
            scores.setdefault(prepared[i]["body"].plan, []).append(cell)
    return choose_joints(scores)


def held_out_joints(models, entries, prepared) -> dict:
    """The joint modes chosen on every model (:func:`forcerig.body.tables.choose_joints`),
    each scored with tables fitted on the other packs: what the shipped tables carry."""
    from forcerig.body.tables import choose_joints

    scores: dict = {}
    for pack in sorted({m[2] for m in models}):
        tables = fit(prepared, [i for i, m in enumerate(models) if m[2] != pack])
        for i in [i for i, m in enumerate(models) if m[2] == pack]:
            cell = {mode: j2j(sk, entries[i]) for mode, sk in
                    placements(entries[i], prepared[i], tables).items()}
            if cell:
                scores.setdefault(prepared[i]["body"].plan, []).append(cell)
    return choose_joints(scores)


def crossvalidate(models, entries, prepared, progress=True) -> dict:
    """Per model, the rules' and the body stage's metrics; the body stage's tables fitted on
    the other packs' rigs only and its joint mode per plan chosen on them only (leave one pack
    out, the choice nested: :func:`chosen_joints`). ``modes`` holds each model's CD-J2J in
    every joint mode with its held-out tables, ``chosen`` each pack's choice."""
    from forcerig.body.tables import JOINT_MODES

    out = {"rules": [None] * len(models), "body": [None] * len(models),
           "modes": [None] * len(models), "chosen": {}}
    packs = sorted({m[2] for m in models})
    inner = inner_scores(models, entries, prepared, packs, progress=progress)
    for pack in packs:
        test = [i for i, m in enumerate(models) if m[2] == pack]
        tables = fit(prepared, [i for i, m in enumerate(models) if m[2] != pack])
        chosen = chosen_joints(models, prepared, inner, pack)
        out["chosen"][pack] = chosen
        for i in test:
            e, item = entries[i], prepared[i]
            rules = e["skeleton"]
            out["rules"][i] = measure(rules, e)
            made = placements(e, item, tables)
            out["modes"][i] = {mode: j2j(sk, e) for mode, sk in made.items()}
            mode = chosen.get(item["body"].plan, chosen.get("*", JOINT_MODES[0]))
            placed = made.get(mode, rules)
            row = measure(placed, e)
            row["roles"] = role_accuracy(placed, e, item["roles"], item["plan"])
            row["mode"] = mode if made else None
            out["body"][i] = row
    return out


def mode_table(models, results) -> str:
    """Median CD-J2J per true plan of each fixed joint mode (held-out tables), beside the
    rules and the learned choice."""
    from forcerig.body.tables import JOINT_MODES

    lines = ["| plan | models | rules | " + " | ".join(JOINT_MODES) + " | chosen (modes used) |",
             "|---|---:|---:|" + "---:|" * len(JOINT_MODES) + "---|"]
    for scope in sorted({m[3] for m in models}) + ["all"]:
        idx = [i for i, m in enumerate(models) if scope in ("all", m[3])]
        cells = [f"{np.median([results['rules'][i]['cd_j2j'] for i in idx]):.4f}"]
        for mode in JOINT_MODES:
            values = [results["modes"][i].get(mode, results["rules"][i]["cd_j2j"])
                      for i in idx]
            cells.append(f"{np.median(values):.4f}")
        used: dict = {}
        for i in idx:
            used[results["body"][i]["mode"] or "rules (not placed)"] = \
                used.get(results["body"][i]["mode"] or "rules (not placed)", 0) + 1
        chosen = f"{np.median([results['body'][i]['cd_j2j'] for i in idx]):.4f} (" + \
            ", ".join(f"{k} {v}" for k, v in sorted(used.items())) + ")"
        lines.append(f"| {scope} | {len(idx)} | " + " | ".join(cells) + f" | {chosen} |")
    return "\n".join(lines)


def summary(models, prepared, results) -> dict:
    """Per plan and ``all``: per placement the medians, role accuracy and plan accuracy."""
    plans = sorted({m[3] for m in models})
    out = {}
    for scope in plans + ["all"]:
        idx = [i for i, m in enumerate(models) if scope in ("all", m[3])]
        found = [prepared[i]["found_plan"] for i in idx]
        plan_acc = None if any(f is None for f in found) else \
            float(np.mean([f == models[i][3] for f, i in zip(found, idx)]))
        cell = {"models": len(idx), "plan_accuracy": plan_acc}
        for label in ("rules", "body"):
            rows = [results[label][i] for i in idx]
            stats = {k: float(np.median([r[k] for r in rows])) for k, _, _ in KEYS}
            if label == "body":
                h = sum(int(r["roles"][0]) for r in rows)
                t = sum(int(r["roles"][1]) for r in rows)
                stats["role_hits"], stats["role_total"] = h, t
                stats["role_accuracy"] = h / t if t else None
                stats["swaps"] = sum(int(r["roles"][2]) for r in rows)
            cell[label] = stats
        out[scope] = cell
    return out


def table(summary_: dict) -> str:
    lines = ["| plan | models | plan acc | placement | role acc | swaps | "
             + " | ".join(k[1] for k in KEYS) + " |",
             "|---|---:|---:|---|---:|---:|" + "---:|" * len(KEYS)]
    for scope, cell in summary_.items():
        plan_acc = "n/a" if cell["plan_accuracy"] is None else f"{cell['plan_accuracy']:.0%}"
        for label in ("rules", "body"):
            s = cell[label]
            acc = swaps = "—"
            if label == "body" and s.get("role_total"):
                acc = f"{s['role_accuracy']:.1%} ({s['role_hits']}/{s['role_total']})"
                swaps = str(s["swaps"])
            cells = [format(s[k], f) for k, _, f in KEYS]
            lines.append(f"| {scope} | {cell['models']} | {plan_acc} | {label} | {acc} | "
                         f"{swaps} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def targets(summary_: dict) -> list:
    """One line per target: met or not, with the figure; and no plan worse than the rules on
    CD-J2J."""
    lines = []
    for scope, checks in TARGETS.items():
        if scope not in summary_:
            continue
        body = summary_[scope]["body"]
        for key, bound, how in checks:
            value = body.get(key)
            ok = value is not None and (value >= bound if how == ">=" else value <= bound)
            shown = "n/a" if value is None else f"{value:.4f}"
            lines.append(f"{scope:<10} {key:<17} {how} {bound:<6} {shown:>8}  "
                         f"{'met' if ok else 'NOT met'}")
    for scope, cell in summary_.items():
        if scope == "all":
            continue
        worse = cell["body"]["cd_j2j"] > cell["rules"]["cd_j2j"]
        lines.append(f"{scope:<10} CD-J2J vs rules    {cell['body']['cd_j2j']:.4f} vs "
                     f"{cell['rules']['cd_j2j']:.4f}  {'WORSE' if worse else 'not worse'}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", metavar="FILE", help="also write per-model figures")
    args = parser.parse_args(argv)
    import body_data

    if not os.path.isdir(body_data.DATA) or not os.path.exists(body_data.PLANS):
        print("quality_report: ../shared/data or benchmarks/body_plans.json missing; skipped")
        return 0
    models = body_data.model_list()
    entries = body_data.entries(models)
    prepared = prepare(models, entries)
    clock = time.perf_counter()
    results = crossvalidate(models, entries, prepared)
    s = summary(models, prepared, results)
    print(f"{len(models)} models, {len({m[2] for m in models})} source packs, leave one pack "
          f"out ({time.perf_counter() - clock:.1f} s)\n")
    print(table(s))
    print()
    print("\n".join(targets(s)))
    print("\nCD-J2J per joint mode (median, held-out tables; 'chosen': the mode learned per "
          "found plan on the other packs):\n")
    print(mode_table(models, results))
    final = {}
    for chosen in results["chosen"].values():
        for plan, mode in chosen.items():
            final.setdefault(plan, {}).setdefault(mode, 0)
            final[plan][mode] += 1
    print("\nmodes chosen over the packs: " + "; ".join(
        f"{plan}: " + ", ".join(f"{m} {n}" for m, n in sorted(v.items()))
        for plan, v in sorted(final.items())))
    if args.json:
        rows = []
        for i, m in enumerate(models):
            row = {"folder": m[0], "name": m[1], "pack": m[2], "plan": m[3]}
            for label in ("rules", "body"):
                row[label] = {k: float(results[label][i][k]) for k, _, _ in KEYS}
            row["roles"] = [int(v) for v in results["body"][i]["roles"]]
            row["mode"] = results["body"][i]["mode"]
            row["modes"] = results["modes"][i]
            row["found_plan"] = prepared[i]["found_plan"]
            rows.append(row)
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"summary": s, "models": rows}, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
