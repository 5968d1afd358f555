"""Each rule of SkeletonOptions turned off in turn, measured on all 62 artist-rigged models.

    python benchmarks/ablation.py            # writes benchmarks/quality/ablation.md
    python benchmarks/ablation.py OPTION ... # only these rows (printed, not written)

The rules are not trained, so no fold is needed: each row is the defaults with one option (or
one constant of the rules, set on :mod:`forcerig.skeleton.steps`) set to the value that turns
its rule off, measured on every model of ``../shared/data/rigged*``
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

#: The value that turns each option's rule off.
OFF = {"min_group_radius": 0.0, "spur_ratio": 0.0, "bend_tolerance": 0.0, "limb_root": 0.0,
       "constriction": 0.0, "bone_length": 0.0, "tip_ratio": 0.0, "min_joint_spacing": 0.0}
#: Options whose rule is off by default, turned on (or to their other value).
ON = {"link_roots": True, "mirror_limbs": True}
#: The rules' constants (read by forcerig.skeleton.steps at call time) and the value that
#: turns each off.
CONSTANTS = {"END_ISOLATION": 124, "SHEET_RATIO": 0.0, "MIN_LIMB_LENGTH": 0.0,
             "LIMB_PROTRUSION": 0.0, "MIN_LIMB_THICKNESS": 0.0, "JUNCTION_RATIO": 0.0,
             "SHEET_FORK_RATIO": 0.0, "SHEET_FORK_BALANCE": 0.0, "FOLD_LOOPS": 0.0,
             "MIRROR_IOU": 0.0, "MIN_PART_EXTENT": 1}
#: Options and constants that act after the chain clean-up (only the placement and last
#: steps re-run).
AFTER_CLEAN_UP = {"bend_tolerance", "limb_root", "link_roots", "constriction", "bone_length",
                  "tip_ratio", "min_joint_spacing", "MIRROR_IOU",
                  "MIN_PART_EXTENT"}
#: The rules that are no longer options or constants but part of ``method="forcerig"`` (the
#: paper's method turns them off), as this script measured them at commit 68ed349, when each
#: was still an option: they cannot be turned off alone any more.
FOLDED = """Rules that are part of `method="forcerig"` (off in `method="paper"`), measured by this
script at commit 68ed349 while each was still an option (medians; defaults 0.0470, 1.33,
prec* 0.625): without the thinning's hole rule CD-J2J 0.0491 at 1.53 times the artist's joints,
worst 0.145; without its end rule 0.1469 at 0.14 (limbs thin away; seven models fail);
without curve ends as candidates 0.0506; with every branch point a candidate (no clumps)
0.0460 but prec* 0.573, worst 0.139; without joining chains through two-bone joints 0.0450 at
1.69, prec* 0.571, 20 models above twice; measuring the body by its surface distance instead
of its spread radius (and so without the sheet rules) 0.0483 at 1.40, 19 above twice.
Removed then as changing no rig of the 62 nor of the 19 meshes of `../shared/data/meshes`
(`benchmarks/ablation_meshes.py`): `remove_extra_loops` (the loop count cut to the shape's
tunnels), `max_bone_length` (implied by `bone_length` 0.2: round(L / 0.2) pieces are never
longer than 0.3), `border_only` and `group_factor` (the same in both methods). Removed as off
by default and not earning its place on: `loop_min_thickness` (at 0.1, 16 models change, CD-J2J
0.0471, CD-B2B 0.0312, prec* 0.616; the ogre of the meshes loses one of its four loops);
`part_attachment="root"` (every separate part hung from the skeleton's root rather than from
its nearest joint; measured by this script at commit ef632b1: ten models change, none for the
better, CD-B2B 0.0309, the other medians unchanged; on the meshes the ant gets 9 -> 13 bones
outside the mesh, the beast 0 -> 2)."""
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
    from forcerig.core.options import SkeletonOptions
    from forcerig.pipeline import clean_chains, skeletonize
    from forcerig.skeleton import finish_skeleton, place_joints
    from forcerig.skeleton import steps

    only = set(argv if argv is not None else sys.argv[1:])
    models = cv.model_list()
    entries = [cv.cached(cv.DATA, f, n) for f, n, _ in models]
    base = SkeletonOptions()
    defaults = [cv.skeleton_with(e, "rules", base) for e in entries]
    default_rows = [cv.measure(s, e) for s, e in zip(defaults, entries)]
    table = {"(defaults)": summary(default_rows)}
    failed, changed = {}, {}
    for name, value in list(OFF.items()) + list(ON.items()) + list(CONSTANTS.items()):
        if only and name not in only:
            continue
        clock = time.perf_counter()
        if name in CONSTANTS:
            options, saved = base, getattr(steps, name)
            setattr(steps, name, value)
        else:
            options, saved = dataclasses.replace(base, **{name: value}), None
        rows, moved = [], []
        for k, e in enumerate(entries):
            try:
                if name in AFTER_CLEAN_UP:
                    skeleton = cv.skeleton_with(e, "rules", options)
                else:
                    stage = clean_chains(e["field"], options)
                    skeleton = finish_skeleton(e["field"], stage,
                                               place_joints(e["field"], stage, options), options,
                                               skeletonize=skeletonize)
                rows.append(cv.measure(skeleton, e))
                if not same(skeleton, defaults[k]):
                    moved.append((models[k][1], default_rows[k], rows[-1]))
            except Exception as exc:  # a rule off may leave no skeleton at all: say so
                failed.setdefault(name, []).append(f"{type(exc).__name__}")
        if name in CONSTANTS:
            setattr(steps, name, saved)
        label = f"{name}={value}"
        table[label] = summary(rows) if rows else None
        changed[label] = moved
        print(f"{label}: {time.perf_counter() - clock:.0f}s, {len(moved)} models changed",
              file=sys.stderr)
    d = table["(defaults)"]
    lines = ["# Ablation: each rule off in turn, all 62 models", "",
             "`python benchmarks/ablation.py`. Medians over the 62 artist-rigged models "
             "(placement `rules`); Δ is the change of median CD-J2J against the defaults "
             "(negative: the rule costs accuracy). prec*/rec*: the stricter tolerance. "
             "Lower-case rows are options of `SkeletonOptions` (off, or the other value of "
             "one off by default), upper-case rows the rules' constants in "
             "`forcerig.skeleton` (turned off). changed: models whose skeleton differs from "
             "the defaults'; better / worse: of those, how many get a lower / higher CD-J2J "
             "with the rule off.", "",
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
    lines += ["", FOLDED.replace("\n", " ")]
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
