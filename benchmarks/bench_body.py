"""The body stage's cost inside ``rig()`` (issue 19: a warm rig of homer.obj stays within 10%
of today's 0.12 s).

    python benchmarks/bench_body.py            # homer and the other speed models, 7 runs each
    python benchmarks/bench_body.py --runs 15 --models homer.obj

Each model is rigged once to warm up (numba's cache, first-touch allocations), then ``runs``
times; printed per model: the median total, the median ``body`` stage (``Rig.timings``) and its
share of the total, and the plan found.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "meshes"))
sys.path.insert(0, os.path.join(HERE, "..", "src"))

MODELS = ["homer.obj", "spot.obj", "fertility.off", "cheburashka.obj", "rocker_arm.obj",
          "horse.ply", "armadillo.obj", "octopus_low.obj", "nut.ply"]
#: Today's warm rig of homer.obj (benchmarks/RESULTS.md) and the share the issue allows.
HOMER_SECONDS = 0.12
ALLOWED = 0.10


def main(argv=None) -> int:
    import warnings

    import forcerig

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--models", nargs="*", default=MODELS)
    args = parser.parse_args(argv)
    if not os.path.isdir(DATA):
        print(f"skipped: no data at {DATA}")
        return 0
    warnings.simplefilter("ignore")
    print(f"load average at the start: {os.getloadavg()[0]:.1f}")
    print("| model | total s | body ms | body share | plan | up | front |")
    print("|---|---|---|---|---|---|---|")
    for name in args.models:
        path = os.path.join(DATA, name)
        forcerig.rig(path, allow_single_joint=True)
        totals, bodies = [], []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            rig = forcerig.rig(path, allow_single_joint=True)
            totals.append(time.perf_counter() - t0)
            bodies.append(rig.timings["body"])
        total, body = float(np.median(totals)), float(np.median(bodies))
        b = rig.body
        from forcerig.body.orient import nearest_axis

        print(f"| {name} | {total:.3f} | {1000 * body:.1f} | {100 * body / total:.1f}% | "
              f"{b.plan} ({b.confidence:.2f}) | {nearest_axis(b.up)} | {nearest_axis(b.front)} |")
        if name == "homer.obj":
            print(f"  homer: body stage {1000 * body:.1f} ms against the "
                  f"{1000 * ALLOWED * HOMER_SECONDS:.0f} ms (10% of {HOMER_SECONDS} s) allowed: "
                  f"{'met' if body <= ALLOWED * HOMER_SECONDS else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
