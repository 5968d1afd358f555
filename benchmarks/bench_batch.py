"""Batch rigging throughput: models per minute with 1 and 2 workers, against a bare loop.

Run (from the repository root):

    .venv/bin/python benchmarks/bench_batch.py [--limit N] [--jobs 1 2]

Rigs the 62 rigged models of ../shared/data/rigged*/ (their ``.bind.obj`` meshes) and the 19
meshes of ../shared/data/meshes (81 models) at default settings to .glb, three ways, each in a
fresh process so that every way pays its own start-up (imports, numba's cache) once:

- ``loop``: a bare ``for path in paths: export.write(forcerig.rig(path), out)`` in one process
  (models that raise ``ForcerigError`` are skipped, as a batch records them);
- ``batch, N workers``: ``forcerig.rig_many(paths, out, jobs=N)``, N worker processes, with the
  manifest, hashing, and a process per worker that a time limit could kill.

It prints, per way: seconds from process start to finish, models per minute, the overhead
against the loop (in all and per model), and the CPU seconds of the process and its workers
(steadier than the clock on a shared machine), plus the speed-up of 2 workers over 1. ``--limit N``
takes N models spread evenly over the 81; ``--repeat R`` runs the ways R times, interleaved,
and keeps each way's fastest (the machine is shared: the fastest is the least disturbed). The script says so and stops if the data is absent.
numba's cache is warmed first by one model.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data")


def models() -> list[str]:
    rigged = sorted(glob.glob(os.path.join(DATA, "rigged*", "*.bind.obj")))
    meshes = sorted(p for p in glob.glob(os.path.join(DATA, "meshes", "*"))
                    if p.lower().endswith((".obj", ".ply", ".stl", ".off", ".glb", ".gltf")))
    return rigged + meshes


def spread(paths: list[str], limit: int | None) -> list[str]:
    if not limit or limit >= len(paths):
        return paths
    step = len(paths) / limit
    return [paths[int(k * step)] for k in range(limit)]


# The ways, each run in a child process: `bench_batch.py --way WAY OUT PATHS.json`.

def way_loop(out: str, paths: list[str]) -> dict:
    import forcerig
    from forcerig import export

    done = failed = 0
    for k, path in enumerate(paths):
        try:
            rig = forcerig.rig(path)
        except forcerig.ForcerigError:
            failed += 1
            continue
        export.write(rig, os.path.join(out, f"{k:03d}_" + os.path.splitext(os.path.basename(path))[0] + ".glb"))
        done += 1
    return {"ok": done, "failed": failed}


def way_batch(out: str, paths: list[str], jobs: int) -> dict:
    import forcerig

    statuses = {}
    for result in forcerig.rig_many(paths, out, jobs=jobs, root=DATA):
        statuses[result.status] = statuses.get(result.status, 0) + 1
    return {"ok": statuses.get("ok", 0), "failed": len(paths) - statuses.get("ok", 0)}


def run_way(way: str, paths: list[str], jobs: int = 1) -> dict:
    with tempfile.TemporaryDirectory(prefix="forcerig-bench-batch-") as work:
        listing = os.path.join(work, "paths.json")
        with open(listing, "w") as handle:
            json.dump(paths, handle)
        out = os.path.join(work, "out")
        os.makedirs(out)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        clock = time.perf_counter()
        done = subprocess.run([sys.executable, os.path.abspath(__file__), "--way",
                               f"{way}:{jobs}", out, listing],
                              capture_output=True, text=True)
        seconds = time.perf_counter() - clock
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        # CPU of the child and every process it waited for (the workers): less disturbed by
        # other work on the machine than the wall clock.
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        if done.returncode != 0:
            sys.exit(f"bench_batch: the {way} run failed:\n{done.stderr[-3000:]}")
        counts = json.loads(done.stdout.strip().splitlines()[-1])
    return dict(counts, seconds=seconds, cpu=cpu)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=None, help="rig N models spread over the 81")
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeat", type=int, default=1,
                        help="run every way this many times, interleaved; keep the fastest")
    parser.add_argument("--way", help=argparse.SUPPRESS)
    parser.add_argument("child", nargs="*", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.way:
        out, listing = args.child
        with open(listing) as handle:
            paths = json.load(handle)
        way, jobs = args.way.split(":")
        counts = way_loop(out, paths) if way == "loop" else way_batch(out, paths, int(jobs))
        print(json.dumps(counts))
        return 0

    paths = models()
    if not paths:
        print(f"bench_batch: no models under {os.path.normpath(DATA)} (the shared data set); "
              "nothing to measure")
        return 0
    paths = spread(paths, args.limit)
    print(f"models: {len(paths)} ({sum('rigged' in p for p in paths)} rigged, "
          f"{sum(os.sep + 'meshes' + os.sep in p for p in paths)} meshes); cores: "
          f"{os.cpu_count()}; load average at start {os.getloadavg()[0]:.2f}")
    run_way("loop", paths[:1])  # warm numba's cache
    ways = [("loop (bare rig() + write)", "loop", 1)] + [
        (f"batch, {jobs} worker{'s' if jobs > 1 else ''}", "batch", jobs) for jobs in args.jobs]
    best = {}
    for repeat in range(args.repeat):
        for name, way, jobs in ways:
            row = run_way(way, paths, jobs)
            print(f"  run {repeat + 1}: {name}: {row['seconds']:.1f} s, CPU {row['cpu']:.1f} s",
                  flush=True)
            if name not in best or row["seconds"] < best[name]["seconds"]:
                best[name] = row
    rows = [(name, best[name]) for name, _, _ in ways]
    base = rows[0][1]["seconds"]
    print()
    base_cpu = rows[0][1]["cpu"]
    print("| way | models ok / failed | seconds | models per minute | overhead vs loop | "
          "per model | CPU seconds | CPU overhead |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, row in rows:
        loop = name.startswith("loop")
        extra = row["seconds"] - base
        overhead = "" if loop else f"{100 * extra / base:+.1f}%"
        per_model = "" if loop else f"{extra / len(paths):+.3f} s"
        cpu_overhead = "" if loop else f"{100 * (row['cpu'] - base_cpu) / base_cpu:+.1f}%"
        print(f"| {name} | {row['ok']} / {row['failed']} | {row['seconds']:.1f} | "
              f"{60 * len(paths) / row['seconds']:.1f} | {overhead} | {per_model} | "
              f"{row['cpu']:.1f} | {cpu_overhead} |")
    by_jobs = {jobs: row["seconds"] for (name, row), jobs in zip(rows[1:], args.jobs)}
    if 1 in by_jobs and 2 in by_jobs:
        print(f"\nspeed-up of 2 workers over 1: {by_jobs[1] / by_jobs[2]:.2f}x; "
              f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
