"""The body stage's cost inside ``rig()`` (issue 19: a warm rig of homer.obj stays within 10%
of today's 0.12 s).

    python benchmarks/bench_body.py            # homer and the other speed models, 7 runs each
    python benchmarks/bench_body.py --runs 15 --models homer.obj

Each model is rigged once to warm up (numba's cache, first-touch allocations), then ``runs``
times; printed per model: the median total, the median ``body`` stage (``Rig.timings``, wall
clock) and its share of the total, the body stage's CPU time (``time.process_time`` around
:func:`forcerig.pipeline.know_body`: the stage runs on one thread, so on a machine other jobs
share this is its time without their preemption) and the plan found.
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
    import forcerig.pipeline as pipeline

    cpu: list = []
    know_body = pipeline.know_body

    def timed_know_body(*args, **kwargs):
        start = time.process_time()
        try:
            return know_body(*args, **kwargs)
        finally:
            cpu.append(time.process_time() - start)

    pipeline.know_body = timed_know_body
    print(f"load average at the start: {os.getloadavg()[0]:.1f}")
    print("| model | total s | body ms | body share | body CPU ms | plan | up | front |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.models:
        path = os.path.join(DATA, name)
        forcerig.rig(path, allow_single_joint=True)
        totals, bodies = [], []
        cpu.clear()
        for _ in range(args.runs):
            t0 = time.perf_counter()
            rig = forcerig.rig(path, allow_single_joint=True)
            totals.append(time.perf_counter() - t0)
            bodies.append(rig.timings["body"])
        total, body = float(np.median(totals)), float(np.median(bodies))
        body_cpu = float(np.median(cpu))
        b = rig.body
        from forcerig.body.orient import nearest_axis

        print(f"| {name} | {total:.3f} | {1000 * body:.1f} | {100 * body / total:.1f}% | "
              f"{1000 * body_cpu:.1f} | {b.plan} ({b.confidence:.2f}) | {nearest_axis(b.up)} | "
              f"{nearest_axis(b.front)} |")
        if name == "homer.obj":
            allowed = ALLOWED * HOMER_SECONDS
            print(f"  homer: body stage {1000 * body:.1f} ms wall ({100 * body / total:.1f}% of "
                  f"this rig), {1000 * body_cpu:.1f} ms CPU, against the {1000 * allowed:.0f} ms "
                  f"(10% of {HOMER_SECONDS} s) allowed: share "
                  f"{'met' if body <= ALLOWED * total else 'NOT met'}, CPU "
                  f"{'met' if body_cpu <= allowed else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
