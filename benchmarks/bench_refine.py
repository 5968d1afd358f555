"""What the multi-resolution refinement costs on the shared benchmark meshes: rig() warm time
(median of --runs after a warm-up), its CPU time (all threads), the rays' and the refinement's
own seconds (the fine grids' rays count as rays) and peak RSS, refinement off
(max_refinement=1) and at the default, each model and level in a subprocess of its own (so its
peak memory is its own).

    python benchmarks/bench_refine.py [--runs 5] [--levels 1 8]

The meshes are read from ../shared/data/meshes; the script says so and stops if it is absent.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "meshes")
MODELS = ["spot.obj", "homer.obj", "fertility.off", "cheburashka.obj", "rocker_arm.obj",
          "igea_268k.ply", "spider_assimp.obj", "airplane.ply", "ant.ply", "octopus_low.obj"]


def one(path: str, runs: int, level: int) -> dict:
    import forcerig

    warnings.simplefilter("ignore")
    # igea_268k's rig is one joint at the default size: timed all the same.
    forcerig.rig(path, max_refinement=level, allow_single_joint=True)
    times, cpu, refine, rays = [], [], [], []
    for _ in range(runs):
        clock, process = time.perf_counter(), time.process_time()
        result = forcerig.rig(path, max_refinement=level, allow_single_joint=True)
        times.append(time.perf_counter() - clock)
        cpu.append(time.process_time() - process)
        refine.append(result.timings.get("refine", 0.0))
        rays.append(result.timings.get("rays", 0.0))
    return {"seconds": statistics.median(times), "cpu": statistics.median(cpu),
            "refine": statistics.median(refine), "rays": statistics.median(rays),
            "joints": result.skeleton.n_joints, "refined": len(result.field.refined),
            "triangles": len(result.model.faces),
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main(argv=None) -> int:
    from forcerig.core.defaults import DEFAULT_MAX_REFINEMENT

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--levels", type=int, nargs="*", default=[1, DEFAULT_MAX_REFINEMENT])
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--level", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.one, args.runs, args.level)))
        return 0
    if not os.path.isdir(DATA):
        print(f"skipped: {os.path.normpath(DATA)} not found")
        return 0
    print("| model | tris | " + " | ".join(f"L{l} s | L{l} CPU s | L{l} rays s | L{l} refine s | "
                                           f"L{l} joints | L{l} regions | L{l} peak MB"
                                           for l in args.levels) + " |")
    print("|" + "---|" * (2 + 7 * len(args.levels)))
    for name in MODELS:
        path = os.path.join(DATA, name)
        if not os.path.exists(path):
            continue
        cells = [name]
        for level in args.levels:
            out = subprocess.run([sys.executable, __file__, "--one", path, "--runs",
                                  str(args.runs), "--level", str(level)],
                                 capture_output=True, text=True)
            if out.returncode != 0:
                cells += ["failed"] * 7
                continue
            row = json.loads(out.stdout.strip().splitlines()[-1])
            if len(cells) == 1:
                cells.append(str(row["triangles"]))
            cells += [f"{row['seconds']:.3f}", f"{row['cpu']:.3f}", f"{row['rays']:.3f}",
                      f"{row['refine']:.3f}", str(row["joints"]), str(row["refined"]),
                      f"{row['peak_mb']:.0f}"]
        print("| " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
