"""A first run after a fresh install, a warm command-line run and ``import forcerig`` (issue 21).

Run:  .venv/bin/python benchmarks/bench_cold.py [--runs 5] [--model PATH] [--jit]

Each repetition makes an empty temporary folder and points every cache at it (numba's
``NUMBA_CACHE_DIR``, ``XDG_CACHE_HOME``; forcerig keeps no cache of its own), then times, each
in a fresh process:

1. the first ``forcerig rig homer.obj -o OUT.glb`` (nothing cached: what a new user waits for),
2. the same command again (a warm run: whatever the first left in the caches is used),
3. ``python -c "import forcerig"`` (the import itself, timed inside the process, and the
   whole process).

It prints, for each, the median and the range over the repetitions of the wall time and of the
process's CPU time (user + system; on a machine shared with other jobs the wall time is noisy
and the CPU time much less so), and the load average before and after. ``--jit`` runs
with ``FORCERIG_JIT=1``: the kernels compiled by numba's JIT, ignoring any ahead-of-time module
(the way forcerig ran before it had one). The model is ``../shared/data/meshes/homer.obj``;
the script says so and exits 0 where it is absent.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = os.path.join(HERE, "..", "..", "shared", "data", "meshes", "homer.obj")
SOURCE = os.path.normpath(os.path.join(HERE, "..", "src"))

IMPORT_PROBE = ("import time; clock = time.perf_counter(); import forcerig; "
                "print(time.perf_counter() - clock)")


def timed(command: list[str], env: dict) -> tuple[float, float, str]:
    """Wall and CPU seconds of ``command`` in a fresh process, and its standard output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - clock
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        sys.exit(f"bench_cold: {' '.join(command)} failed:\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def fresh_environment(folder: str, jit: bool) -> dict:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = os.path.join(folder, "numba")
    env["XDG_CACHE_HOME"] = os.path.join(folder, "cache")
    env["PYTHONPATH"] = SOURCE + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("FORCERIG_JIT", None)
    if jit:
        env["FORCERIG_JIT"] = "1"
    return env


def one_round(model: str, jit: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="forcerig-cold-") as folder:
        env = fresh_environment(folder, jit)
        rig = [sys.executable, "-m", "forcerig.cli", "rig", model, "-q",
               "-o", os.path.join(folder, "out.glb")]
        first = timed(rig, env)
        warm = timed(rig, env)
        whole_import = timed([sys.executable, "-c", IMPORT_PROBE], env)
        cached = sum(len(files) for _, _, files in os.walk(env["NUMBA_CACHE_DIR"]))
    return {"first": first[:2], "warm": warm[:2], "import process": whole_import[:2],
            "import": (float(whole_import[2]), None), "numba cache files": cached}


def summary(values: list[float]) -> str:
    return f"{statistics.median(values):6.2f} ({min(values):.2f}-{max(values):.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--model", default=MODEL)
    parser.add_argument("--jit", action="store_true",
                        help="FORCERIG_JIT=1: numba's JIT, no ahead-of-time kernels")
    args = parser.parse_args()
    if not os.path.exists(args.model):
        print(f"bench_cold: {args.model} not found (../shared/data absent): nothing to time")
        return
    load_before = os.getloadavg()[0]
    rounds = []
    for index in range(args.runs):
        rounds.append(one_round(args.model, args.jit))
        first, warm = rounds[-1]["first"], rounds[-1]["warm"]
        print(f"round {index + 1}: first {first[0]:.2f} s, warm {warm[0]:.2f} s, "
              f"import {rounds[-1]['import'][0]:.3f} s", flush=True)
    load_after = os.getloadavg()[0]
    mode = "numba JIT (FORCERIG_JIT=1)" if args.jit else "as installed"
    print(f"\nforcerig rig {os.path.basename(args.model)}, kernels {mode}, {args.runs} rounds, "
          f"fresh caches each; load average {load_before:.2f} before, {load_after:.2f} after")
    print("| what | wall s, median (range) | CPU s, median (range) |\n|---|---|---|")
    for name in ("first", "warm", "import process"):
        walls = [r[name][0] for r in rounds]
        cpus = [r[name][1] for r in rounds]
        print(f"| {name} run | {summary(walls)} | {summary(cpus)} |" if name != "import process"
              else f"| `python -c 'import forcerig'` | {summary(walls)} | {summary(cpus)} |")
    print(f"| `import forcerig` (inside the process) | {summary([r['import'][0] for r in rounds])}"
          " | |")
    print(f"numba cache files left by the two runs: "
          f"{statistics.median(r['numba cache files'] for r in rounds):.0f} (median)")


if __name__ == "__main__":
    main()
