"""Cross-validated quality of the body stage against today's rules, per plan and overall."""

from __future__ import annotations

import numpy as np

from forcerig.body.roles import CORE_ROLES

TOLERANCE = 0.05


def role_accuracy(skeleton, entry: dict, roles, plan: str):
    """(hits, total, swapped) over the artist's core-role joints: ours of the same role within
    ``TOLERANCE`` of the longest bbox side; swapped: ours of the mirror role is the nearer."""
    from forcerig.body.roles import mirror_role
    from forcerig.evaluate.metrics import bbox_scale

    if plan not in CORE_ROLES or skeleton.roles is None:
        return 0, 0, 0
    scale = bbox_scale(entry["vertices"])
    ours = {r: p for r, p in zip(skeleton.roles, np.asarray(skeleton.positions)) if r}
    pos = np.asarray(entry["reference"].positions)
    hits = total = swapped = 0
    for role, p in zip(roles, pos):
        if role not in CORE_ROLES[plan]:
            continue
        total += 1
        if role in ours and np.linalg.norm(ours[role] - p) <= TOLERANCE * scale:
            hits += 1
        m = mirror_role(role)
        if m != role and m in ours and role in ours and \
                np.linalg.norm(ours[m] - p) < np.linalg.norm(ours[role] - p) and \
                np.linalg.norm(ours[m] - p) <= TOLERANCE * scale:
            swapped += 1
    return hits, total, swapped


def measure(skeleton, entry: dict) -> dict:
    from forcerig.evaluate import evaluate_skeleton, joint_precision_recall, surface_tolerance

    ref = entry["reference"]
    row = evaluate_skeleton(skeleton, ref, (entry["vertices"], entry["faces"]),
                            tolerance=entry["diameter"])
    p, r = joint_precision_recall(np.asarray(skeleton.positions), np.asarray(ref.positions),
                                  surface_tolerance(ref))
    row["strict_precision"], row["strict_recall"] = p, r
    return row


def crossvalidate(models, entries, prepared, folds: int = 5) -> dict:
    """``{"rules": [...], "body": [...]}``: per model the metrics, the body stage's skeleton
    placed with tables fitted on the other folds' packs only."""
    from sklearn.model_selection import GroupKFold

    from forcerig.body.placing import place_by_anatomy
    import train_body

    results = {"rules": [None] * len(models), "body": [None] * len(models)}
    groups = [m[2] for m in models]
    for train, test in GroupKFold(n_splits=folds).split(np.zeros(len(models)), groups=groups):
        tables = train_body.fit(prepared, train)
        for i in test:
            e, item = entries[i], prepared[i]
            rules = e["skeleton"]
            row = measure(rules, e)
            results["rules"][i] = row
            if "interior" in item:
                placed = place_by_anatomy(e["field"].model, rules, item["body"], tables=tables,
                                          field=e["field"], interior=item["interior"])
            else:
                placed = rules
            row = measure(placed, e)
            row["roles"] = role_accuracy(placed, e, item["roles"], item["plan"])
            row["skeleton"] = placed
            results["body"][i] = row
    return results


KEYS = (("cd_j2j", "CD-J2J", ".3f"), ("cd_b2b", "CD-B2B", ".3f"),
        ("joint_ratio", "ratio", ".2f"), ("strict_precision", "prec*", ".2f"),
        ("strict_recall", "rec*", ".2f"))


def table(models, results) -> str:
    plans = sorted({m[3] for m in models})
    lines = ["| plan | models | placement | role acc | swaps | " + " | ".join(k[1] for k in KEYS)
             + " |", "|---|---:|---|---:|---:|" + "---:|" * len(KEYS)]
    for scope in plans + ["all"]:
        idx = [i for i, m in enumerate(models) if scope in ("all", m[3])]
        for label in ("rules", "body"):
            rows = [results[label][i] for i in idx]
            cells = [format(float(np.median([r[k] for r in rows])), f) for k, _, f in KEYS]
            acc = swaps = "—"
            if label == "body":
                h = sum(r["roles"][0] for r in rows)
                t = sum(r["roles"][1] for r in rows)
                acc = f"{h / t:.0%} ({h}/{t})" if t else "—"
                swaps = str(sum(r["roles"][2] for r in rows))
            lines.append(f"| {scope} | {len(idx)} | {label} | {acc} | {swaps} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)
