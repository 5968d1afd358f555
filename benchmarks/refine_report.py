"""Multi-resolution refinement on the 62 shared rigged models: joint recall and precision at the
stricter tolerance (twice the artist joint's distance to the surface,
``forcerig.evaluate.surface_tolerance``), parts left without a curve, and time, for each
``max_refinement`` given.

    python benchmarks/refine_report.py                 # 1 (off) and the default
    python benchmarks/refine_report.py --levels 1 2 4 8

Prints one line per model and level, then per level the medians, the number of parts larger
than 2% of the box diagonal left without a curve, and the median rig time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more")


def main(argv=None) -> int:
    from forcerig.defaults import DEFAULT_MAX_REFINEMENT

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=int, nargs="*", default=[1, DEFAULT_MAX_REFINEMENT])
    parser.add_argument("--models", nargs="*")
    parser.add_argument("--voxel-size", type=float, help="base Voxel-Size (default: the library's)")
    args = parser.parse_args(argv)

    import forcerig
    from forcerig.evaluate import joint_precision_recall, surface_tolerance
    from forcerig.model import load
    from forcerig.refine import part_sizes, parts_without_curve
    from forcerig.reference import list_references, read_reference

    results = {level: [] for level in args.levels}
    for folder in FOLDERS:
        directory = os.path.join(DATA, folder)
        if not os.path.isdir(directory):
            print(f"skipped: {directory} not found", file=sys.stderr)
            continue
        for name in list_references(directory):
            if args.models and name not in args.models:
                continue
            try:
                reference = read_reference(directory, name)
            except Exception as exc:  # said, and left out
                print(f"skipped {folder}/{name}: {exc}", file=sys.stderr)
                continue
            model = load(reference.model_path)
            tolerance = surface_tolerance(reference.skeleton)
            for level in args.levels:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    clock = time.perf_counter()
                    extra = {"voxel_size": args.voxel_size} if args.voxel_size else {}
                    result = forcerig.rig(model, max_refinement=level, **extra)
                    seconds = time.perf_counter() - clock
                precision, recall = joint_precision_recall(
                    result.skeleton.positions, reference.skeleton.positions, tolerance)
                missing = parts_without_curve(model, result.field.grid, result.field.refined)
                size = part_sizes(model)
                large = [p for p in missing if size[p] > 0.02]  # of the box diagonal
                row = dict(folder=folder, name=name, precision=precision, recall=recall,
                           joints=result.skeleton.n_joints, large_missing=len(large),
                           missing=len(missing), seconds=seconds,
                           refined=len(result.field.refined))
                results[level].append(row)
                print(f"{folder:<12} {name:<28} level {level:2d}: P {precision:.3f} "
                      f"R {recall:.3f} joints {row['joints']:3d} refined {row['refined']:3d} "
                      f"parts without curve {len(missing):3d} (>2%: {len(large):2d}) "
                      f"{seconds:6.2f}s", flush=True)
    print()
    for level, rows in results.items():
        if not rows:
            continue
        p = np.array([r["precision"] for r in rows])
        r = np.array([r["recall"] for r in rows])
        print(f"level {level:2d} ({len(rows)} models): median precision {np.median(p):.4f} "
              f"mean {p.mean():.4f}; median recall {np.median(r):.4f} mean {r.mean():.4f}; "
              f"parts >2% without a curve {sum(x['large_missing'] for x in rows)} in "
              f"{sum(x['large_missing'] > 0 for x in rows)} models; median seconds "
              f"{np.median([x['seconds'] for x in rows]):.3f}")
        for folder in FOLDERS:
            sel = [x for x in rows if x["folder"] == folder]
            if sel:
                print(f"   {folder:<12} {len(sel):2d} models: median P "
                      f"{np.median([x['precision'] for x in sel]):.4f} R "
                      f"{np.median([x['recall'] for x in sel]):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
