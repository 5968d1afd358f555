"""Each rule of SkeletonOptions turned off in turn, measured on all 62 artist-rigged models.

    python benchmarks/ablation.py            # writes benchmarks/quality/ablation.md
    python benchmarks/ablation.py OPTION ... # only these rows

The rules are not trained, so no fold is needed: each row is the defaults with one option set
to the value that turns its rule off, measured on every model of ``../shared/data/rigged*``
(fields cached by :mod:`crossval`; clean-up options re-run the chain clean-up, placement options
only the placement). Medians; prec*/rec* at the stricter tolerance (twice the artist joint's
distance to the surface).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

#: The value that turns each rule off.
OFF = {"keep_holes": False, "keep_ends": False, "end_isolation": 124, "end_candidates": False,
       "merge_branch_clusters": False, "min_group_radius": 0.0, "simplify_chains": False,
       "spur_ratio": 0.0, "sheet_aware_spurs": False, "sheet_ratio": 0.0,
       "min_limb_length": 0.0, "limb_protrusion": 0.0, "min_limb_thickness": 0.0,
       "junction_ratio": 0.0, "sheet_fork_ratio": 0.0, "sheet_fork_balance": 0.0,
       "fold_loops": 0.0, "remove_extra_loops": False, "bend_tolerance": 0.0, "limb_root": 0.0,
       "constriction": 0.0, "max_bone_length": 0.0, "bone_length": 0.0, "tip_ratio": 0.0,
       "symmetry": 0.0, "min_part_extent": 1, "min_joint_spacing": 0.0}
#: Rules off by default, turned on (the value their docstring measures).
ON = {"loop_min_thickness": 0.1, "link_roots": True, "mirror_limbs": True}
#: Options that act after the chain clean-up (only the placement and last steps re-run).
AFTER_CLEAN_UP = {"bend_tolerance", "limb_root", "link_roots", "constriction", "max_bone_length",
                  "bone_length", "tip_ratio", "symmetry", "min_part_extent",
                  "min_joint_spacing"}
KEYS = ("cd_j2j", "cd_b2b", "joint_ratio", "joint_precision", "joint_recall",
        "strict_precision", "strict_recall")


def summary(rows):
    out = {k: float(np.median([r[k] for r in rows])) for k in KEYS}
    out["max_cd_j2j"] = float(max(r["cd_j2j"] for r in rows))
    out["over_2"] = int(sum(r["joint_ratio"] > 2 for r in rows))
    return out


def same(a, b) -> bool:
    """Whether two skeletons are the same rig (positions and parents)."""
    return (a.positions.shape == b.positions.shape and np.array_equal(a.parents, b.parents)
            and np.array_equal(a.positions, b.positions))


def main(argv=None) -> int:
    import crossval as cv
    from forcerig.skeleton import SkeletonOptions, clean_chains, finish_skeleton, place_joints

    only = set(argv if argv is not None else sys.argv[1:])
    models = cv.model_list()
    entries = [cv.cached(cv.DATA, f, n) for f, n, _ in models]
    base = SkeletonOptions()
    defaults = [cv.skeleton_with(e, "rules", base) for e in entries]
    default_rows = [cv.measure(s, e) for s, e in zip(defaults, entries)]
    table = {"(defaults)": summary(default_rows)}
    failed, changed = {}, {}
    for name, value in list(OFF.items()) + list(ON.items()):
        if only and name not in only:
            continue
        clock = time.perf_counter()
        options = dataclasses.replace(base, **{name: value})
        rows, moved = [], []
        for k, e in enumerate(entries):
            try:
                if name in AFTER_CLEAN_UP:
                    skeleton = cv.skeleton_with(e, "rules", options)
                else:
                    stage = clean_chains(e["field"], options)
                    skeleton = finish_skeleton(e["field"], stage,
                                               place_joints(e["field"], stage, options), options)
                rows.append(cv.measure(skeleton, e))
                if not same(skeleton, defaults[k]):
                    moved.append((models[k][1], default_rows[k], rows[-1]))
            except Exception as exc:  # a rule off may leave no skeleton at all: say so
                failed.setdefault(name, []).append(f"{type(exc).__name__}")
        label = f"{name}={value}"
        table[label] = summary(rows) if rows else None
        changed[label] = moved
        print(f"{label}: {time.perf_counter() - clock:.0f}s, {len(moved)} models changed",
              file=sys.stderr)
    d = table["(defaults)"]
    lines = ["# Ablation: each rule off in turn, all 62 models", "",
             "`python benchmarks/ablation.py`. Medians over the 62 artist-rigged models "
             "(placement `rules`); Δ is the change of median CD-J2J against the defaults "
             "(negative: the rule costs accuracy). prec*/rec*: the stricter tolerance.", "",
             "| option off | CD-J2J | Δ | CD-B2B | ratio | prec | rec | prec* | rec* | "
             "max CD-J2J | ratio > 2 | failed | changed | better / worse |",
             "|---|" + "---:|" * 13]
    for label, row in table.items():
        name = label.split("=")[0]
        fails = len(failed.get(name, []))
        moved = changed.get(label, [])
        # better / worse: models whose CD-J2J drops / rises with the rule off.
        better = sum(after["cd_j2j"] < before["cd_j2j"] for _, before, after in moved)
        worse = sum(after["cd_j2j"] > before["cd_j2j"] for _, before, after in moved)
        tail = f" | {len(moved)} | {better} / {worse} |" if label in changed else " | – | – |"
        if row is None:
            lines.append(f"| {label} | – | – | – | – | – | – | – | – | – | – | {fails}{tail}")
            continue
        lines.append(f"| {label} | {row['cd_j2j']:.4f} | {row['cd_j2j'] - d['cd_j2j']:+.4f} | "
                     f"{row['cd_b2b']:.4f} | {row['joint_ratio']:.2f} | "
                     f"{row['joint_precision']:.2f} | {row['joint_recall']:.2f} | "
                     f"{row['strict_precision']:.3f} | {row['strict_recall']:.3f} | "
                     f"{row['max_cd_j2j']:.3f} | {row['over_2']} | {fails}{tail}")
    lines += ["", "Models a rule changes (CD-J2J and joints / artist's, defaults -> rule off):", ""]
    for label, moved in changed.items():
        if moved:
            cells = ", ".join(f"{m} {b['cd_j2j']:.3f}->{a['cd_j2j']:.3f} "
                              f"({b['joint_ratio']:.2f}->{a['joint_ratio']:.2f})"
                              for m, b, a in moved)
            lines.append(f"- `{label}`: {cells}")
    if not only:
        with open(os.path.join(HERE, "quality", "ablation.md"), "w", encoding="utf-8") as handle:
            handle.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
