"""What the learned joint placement costs: loading the model, the placement step, a whole rig.

    python benchmarks/bench_placement.py [--runs 5]

For the 10k-20k-triangle meshes of ../shared/data/meshes: the median warm ``forcerig.rig()``
time with ``placement="rules"`` (the default) and ``"learned"``, and the median time of the
placement step alone (features, both tree ensembles, non-maximum suppression) against the
rules' step. The first load of the shipped model (reading and parsing its JSON) is timed once,
in this process, before anything else uses it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "meshes")
MODELS = ["homer.obj", "cheburashka.obj", "rocker_arm.obj"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    if not os.path.isdir(DATA):
        print(f"no meshes at {DATA}; nothing to measure")
        return 0
    import forcerig
    from forcerig.skeleton import placement as P
    from forcerig.skeleton import SkeletonOptions, clean_chains, place_joints

    clock = time.perf_counter()
    P.load_placement()
    print(f"load the shipped model ({os.path.getsize(P.SHIPPED) / 1e3:.0f} kB): "
          f"{1e3 * (time.perf_counter() - clock):.1f} ms (once per process)")
    print(f"{'model':<18} {'triangles':>9} {'rig rules':>10} {'rig learned':>12} "
          f"{'step rules':>11} {'step learned':>13}")
    for name in MODELS:
        path = os.path.join(DATA, name)
        if not os.path.exists(path):
            continue
        times = {}
        for placement in ("rules", "learned"):
            forcerig.rig(path, placement=placement, allow_single_joint=True)  # warm
            runs = []
            for _ in range(args.runs):
                clock = time.perf_counter()
                result = forcerig.rig(path, placement=placement, allow_single_joint=True)
                runs.append(time.perf_counter() - clock)
            times[placement] = statistics.median(runs)
        field = result.field
        stage = clean_chains(field)
        steps = {}
        for placement in ("rules", "learned"):
            options = SkeletonOptions(placement=placement)
            runs = []
            for _ in range(args.runs):
                clock = time.perf_counter()
                place_joints(field, stage, options)
                runs.append(time.perf_counter() - clock)
            steps[placement] = statistics.median(runs)
        print(f"{name:<18} {len(result.model.input_faces):>9} {times['rules']:>9.3f}s "
              f"{times['learned']:>11.3f}s {1e3 * steps['rules']:>9.1f}ms "
              f"{1e3 * steps['learned']:>11.1f}ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
