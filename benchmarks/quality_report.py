"""Regenerate the quality report: forcerig against the artists' rigs of the shared data.

    python benchmarks/quality_report.py              # defaults, then --method paper, compared
    python benchmarks/quality_report.py --no-paper   # defaults only
    python benchmarks/quality_report.py --models fox quaternius_cow -o out/q
    python benchmarks/quality_report.py --cv         # cross-validated, all 62 models
    python benchmarks/quality_report.py --body       # the body stage, leave one pack out, 93

``--body`` prints the body stage's quality against today's rules over all 93 artist-rigged
models, cross-validated by source pack, per body plan and overall (:mod:`body_quality`: body
plan accuracy, role accuracy, CD-J2J, CD-B2B, strict precision and recall, joint ratio, and
the issue's targets met or not).

``--cv`` prints (and writes to ``benchmarks/quality/crossval.md``) the quality of every joint
placement over the 62 artist-rigged models of ``../shared/data/rigged*``, per folder and
overall: today's rules (the default), even spacing, the learned placement under grouped k-fold
cross-validation by source pack (:mod:`crossval`), and the paper's pipeline; and draws the ten
worst models at the defaults into ``benchmarks/quality/crossval/``.

Writes into ``benchmarks/quality/``: ``report.md`` (one row per model, then mean and median,
then the targets of issue 5), ``report.json`` and one picture per model (ours in red, the
artist's in blue) at the library's defaults; the same for the paper's plain pipeline
(``--method paper``) in ``paper/``; and ``comparison.md``, the medians of both side by side.
One set of options for every model.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "rigged"))
DEFAULT_OUTPUT = os.path.join(HERE, "quality")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA,
                        help="folder of rigged models (default: %(default)s)")
    parser.add_argument("-o", "--output", default=DEFAULT_OUTPUT,
                        help="report folder (default: %(default)s)")
    parser.add_argument("--models", nargs="*", help="only these models")
    parser.add_argument("--method", help="skeleton method (default: the library's)")
    parser.add_argument("--binding", help="skin binding (default: the library's)")
    parser.add_argument("--voxel-size", type=float, help="Voxel-Size (default: the library's)")
    parser.add_argument("--tolerance-factor", type=float, default=1.0,
                        help="joint matching tolerance, times the local shape diameter "
                             "(default: 1)")
    parser.add_argument("--no-paper", action="store_true",
                        help="skip the paper's pipeline and the comparison")
    parser.add_argument("--no-pictures", action="store_true", help="skip the pictures")
    parser.add_argument("--cv", action="store_true",
                        help="the cross-validated report over all 62 rigged models instead")
    parser.add_argument("--folds", type=int, default=5, help="folds of --cv (default: 5)")
    parser.add_argument("--body", action="store_true",
                        help="the body stage against today's rules, leave one pack out "
                             "(benchmarks/body_quality.py)")
    parser.add_argument("--json", metavar="FILE", help="with --body: per-model figures")
    args = parser.parse_args(argv)
    if args.body:
        sys.path.insert(0, HERE)
        import body_quality

        return body_quality.main(["--json", args.json] if args.json else [])
    if args.cv:
        return crossvalidated_report(args.output, args.folds, pictures=not args.no_pictures)

    from forcerig.evaluate import evaluate_dataset, format_comparison, summary_text

    options = {k: v for k, v in (("method", args.method), ("binding", args.binding),
                                 ("voxel_size", args.voxel_size)) if v is not None}
    runs = [("forcerig", args.output, options)]
    if not args.no_paper:
        runs.append(("paper", os.path.join(args.output, "paper"), {**options, "method": "paper"}))
    reports = {}
    for label, folder, run_options in runs:
        clock = time.perf_counter()

        def progress(name, done, total, label=label, clock=clock):
            if done >= total:
                print(f"  {label:<9} {name:<24} {time.perf_counter() - clock:7.1f}s",
                      file=sys.stderr, flush=True)

        reports[label] = evaluate_dataset(args.data, folder, names=args.models,
                                          progress=progress, pictures=not args.no_pictures,
                                          tolerance_factor=args.tolerance_factor, **run_options)
        print(f"{label}:\n{summary_text(reports[label])}")
        print(f"wrote:     {os.path.join(folder, 'report.md')}")
    if len(reports) > 1:
        table = format_comparison(reports)
        path = os.path.join(args.output, "comparison.md")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write("# forcerig against the paper's plain pipeline\n\n"
                         f"Data: `{args.data}`. Medians over the models unless said; see "
                         "`report.md` and `paper/report.md` for every model.\n\n" + table)
        print(table)
        print(f"wrote:     {path}")
    return 0


#: (text, metric, statistic, test) of issue 13's targets; "count" counts models above 2.
CV_TARGETS = (
    ("median CD-J2J <= 0.035", "cd_j2j", "median", lambda v: v <= 0.035),
    ("median CD-B2B <= 0.024", "cd_b2b", "median", lambda v: v <= 0.024),
    ("median joint ratio in [0.8, 1.25]", "joint_ratio", "median", lambda v: 0.8 <= v <= 1.25),
    ("no model above twice the artist's joints", "joint_ratio", "count", lambda v: v == 0),
    ("no model above CD-J2J 0.08", "cd_j2j", "max", lambda v: v <= 0.08),
    ("median precision* >= 0.62", "strict_precision", "median", lambda v: v >= 0.62),
    ("median recall* >= 0.68", "strict_recall", "median", lambda v: v >= 0.68),
)


def crossvalidated_report(output: str, folds: int, pictures: bool = True) -> int:
    sys.path.insert(0, HERE)
    import crossval
    import numpy as np

    models, results, skeletons, entries = crossval.run(folds, return_skeletons=True)
    n_packs = len({m[2] for m in models})
    text = crossval.table(results, models)
    head = (f"{len(models)} models, {n_packs} source packs; learned: {folds}-fold grouped "
            f"cross-validation by source pack; medians (max CD-J2J, max joint ratio, models "
            f"above twice the artist's joints). prec/rec: within the local shape diameter; "
            f"prec*/rec*: within twice the artist joint's distance to the surface.")
    print(head)
    print(text)
    os.makedirs(output, exist_ok=True)
    lines = ["# Cross-validated quality of the joint placements", "",
             "`python benchmarks/quality_report.py --cv`", "", head, "", text, ""]
    lines += ["## Targets of issue 13 (cross-validated, all 62 models)", "",
              "| target | rules (default) | learned |", "|---|---:|---:|"]
    for text, key, statistic, test in CV_TARGETS:
        cells = []
        for label in ("rules", "learned"):
            values = [r[key] for r in results[label]]
            value = float(np.median(values)) if statistic == "median" else (
                float(np.max(values)) if statistic == "max" else int(sum(v > 2 for v in values)))
            cells.append(f"{value:.3f} {'met' if test(value) else '**not met**'}"
                         if not isinstance(value, int) else
                         f"{value} {'met' if test(value) else '**not met**'}")
        lines.append(f"| {text} | " + " | ".join(cells) + " |")
    lines.append("")
    worst = sorted(range(len(models)), key=lambda i: -results["rules"][i]["cd_j2j"])[:10]
    if pictures:
        from forcerig.render import render_rig

        folder = os.path.join(output, "crossval")
        os.makedirs(folder, exist_ok=True)
        lines += ["## The ten worst models at the defaults", "",
                  "Artist blue, today's rules (default) red, learned (cross-validated) green.", "",
                  "| model | folder | CD-J2J rules | CD-J2J learned | joints rules / learned / "
                  "artist |", "|---|---|---:|---:|---:|"]
        for i in worst:
            folder_name, name, _ = models[i]
            e = entries[i]
            render_rig(os.path.join(folder, f"{name}.png"), e["vertices"], e["faces"],
                       skeletons=[(e["reference"], "tab:blue", "artist"),
                                  (skeletons["rules"][i], "tab:red", "rules"),
                                  (skeletons["learned"][i], "tab:green", "learned")],
                       views=("front", "side"), title=name)
            r, l = results["rules"][i], results["learned"][i]
            lines.append(f"| [{name}](crossval/{name}.png) | {folder_name} | {r['cd_j2j']:.3f} | "
                         f"{l['cd_j2j']:.3f} | {r['n_joints']} / {l['n_joints']} / "
                         f"{r['n_joints_reference']} |")
    path = os.path.join(output, "crossval.md")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write("\n".join(lines) + "\n")
    print(f"wrote:     {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
