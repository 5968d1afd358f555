"""End-to-end speed of forcerig on the shared meshes (issue: a 10k-triangle model in 0.5 s).

Run:  .venv/bin/python benchmarks/bench_speed.py [--runs 5] [--part all|models|scaling|cli]

Part 1 runs ``forcerig.rig()`` at default settings several times per model in one process
(a subprocess per model, so that its peak memory is its own) and prints triangles, interior
voxels, rays, joints, the median warm time of every stage, the total, and peak RSS.
Part 2 prints how time grows: one model at grids of 32, 64, 128 and 256 cells, and one model
decimated or subdivided to about 1k, 10k, 100k and 1M triangles.
Part 3 times the whole command-line process, start-up included, with numba's cache warm and cold.
The models are read from ../shared/data/meshes; the script says so and stops if it is absent.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "meshes")
MODELS = ["nut.ply", "octopus_low.obj", "spot.obj", "homer.obj", "fertility.off",
          "cheburashka.obj", "rocker_arm.obj", "horse.ply", "armadillo.obj", "igea_268k.ply"]
SCALING_MODEL = "homer.obj"
TRIANGLE_MODEL = "armadillo.obj"


def measure_one(source, runs: int, **options) -> dict:
    """Rig ``source`` ``runs`` times (plus one warm-up) and return medians and sizes."""
    import forcerig

    # warm-up: numba cache load, first-touch allocations; one-joint rigs (igea) are timed too
    forcerig.rig(source, allow_single_joint=True, **options)
    per_run = []
    cpu = []
    for _ in range(runs):
        clock, cpu_clock = time.perf_counter(), time.process_time()
        result = forcerig.rig(source, allow_single_joint=True, **options)
        total = time.perf_counter() - clock
        cpu.append(time.process_time() - cpu_clock)
        per_run.append(dict(result.timings, total=total))
    stages = {name: statistics.median(run[name] for run in per_run) for name in per_run[0]}
    field = result.field
    return {
        "triangles": int(len(result.model.faces)),
        "interior": int(field.grid.n_interior),
        "grid": list(field.grid.shape),
        "rays": int(field.n_rays_cast),
        "joints": int(result.skeleton.n_joints),
        "stages": stages,
        "cpu": statistics.median(cpu),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def in_subprocess(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr else "failed")
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_table(rows: list[tuple[str, dict]]) -> None:
    stage_names = []
    for _, row in rows:
        for name in row["stages"]:
            if name not in stage_names and name != "total":
                stage_names.append(name)
    header = (["model", "tris", "interior", "rays", "joints"] + stage_names
              + ["total s", "CPU s", "Mrays/s", "peak MB"])
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name, row in rows:
        cells = [name, str(row["triangles"]), str(row["interior"]), str(row["rays"]),
                 str(row["joints"])]
        cells += [f"{row['stages'].get(s, 0.0):.3f}" for s in stage_names]
        cells += [f"{row['stages']['total']:.3f}", f"{row['cpu']:.3f}",
                  f"{row['rays'] / max(row['stages'].get('rays', 0.0), 1e-9) / 1e6:.2f}",
                  f"{row['peak_rss_mb']:.0f}"]
        print("| " + " | ".join(cells) + " |")


def part_models(runs: int) -> None:
    print(f"\n## Part 1: rig() at default settings, median of {runs} warm runs\n")
    print("Stage columns and `total s` are wall seconds; `CPU s` is the process's CPU time (all "
          "threads) for the whole rig(), which a busy machine disturbs less; `Mrays/s` is the "
          "ray stage's rate.\n")
    rows = []
    for name in MODELS:
        path = os.path.join(DATA, name)
        if os.path.exists(path):
            rows.append((name, in_subprocess(["--one", path, "--runs", str(runs)])))
    print_table(rows)
    print_largest_shares(rows)


def print_largest_shares(rows: list[tuple[str, dict]]) -> None:
    """The issue's rule: no stage but the rays over a quarter of the total, on every model."""
    shares = sorted(((stage, seconds / row["stages"]["total"], name, seconds,
                      row["stages"]["total"])
                     for name, row in rows for stage, seconds in row["stages"].items()
                     if stage not in ("rays", "total")), key=lambda item: -item[1])
    if not shares:
        return
    over = [item for item in shares if item[1] > 0.25]
    listed = ", ".join(f"{name} {stage} {share:.1%} ({seconds:.3f} of {total:.3f} s)"
                       for stage, share, name, seconds, total in shares[:4])
    over_text = ", ".join(f"{name} {stage}" for stage, _, name, _, _ in over) or "none"
    print(f"\nLargest shares of a stage other than the rays: {listed}. "
          f"Over a quarter: {over_text}.")


def part_scaling(runs: int) -> None:
    print(f"\n## Part 2a: {SCALING_MODEL} at grids of 32 to 256 cells\n")
    rows = []
    for cells in (32, 64, 128, 256):
        row = in_subprocess(["--one", os.path.join(DATA, SCALING_MODEL), "--runs",
                             str(max(1, runs if cells <= 128 else 1)), "--voxel-size",
                             repr(1.0 / cells)])
        rows.append((f"{cells} cells", row))
    print_table(rows)

    print(f"\n## Part 2b: {TRIANGLE_MODEL} at about 1k, 10k, 100k and 1M triangles\n")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for target, path in triangle_series(os.path.join(DATA, TRIANGLE_MODEL), tmp):
            rows.append((f"~{target}", in_subprocess(["--one", path, "--runs", str(runs)])))
    print_table(rows)


def triangle_series(path: str, folder: str):
    """The model decimated (libigl) or subdivided (trimesh) to about 1k ... 1M triangles."""
    import igl
    import numpy as np
    import trimesh

    mesh = trimesh.load(path, process=True)
    for target in (1_000, 10_000, 100_000, 1_000_000):
        current = mesh
        if target < len(mesh.faces):
            result = igl.decimate(np.asarray(mesh.vertices, dtype=np.float64),
                                  np.asarray(mesh.faces, dtype=np.int64), target)
            # libigl 2.6 returns (U, G, J, I); older releases led with a success flag.
            if len(result) == 5:
                result = result[1:]
            current = trimesh.Trimesh(result[0], result[1], process=False)
        while len(current.faces) * 2 < target:
            current = current.subdivide()
        out = os.path.join(folder, f"tris_{target}.ply")
        current.export(out)
        yield f"{len(current.faces)}", out


def timed(command: list[str], env=None) -> tuple[float, float, str]:
    """Wall seconds, CPU seconds (user + system of the child) and stderr of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    out = subprocess.run(command, check=True, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - clock
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stderr


def part_cli() -> None:
    print("\n## Part 3: the whole `forcerig rig MODEL -o OUT.glb` process\n")
    exe = os.path.join(os.path.dirname(sys.executable), "forcerig")
    model = os.path.join(DATA, "homer.obj")
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "homer.glb")
        # Cold: an empty numba cache, as on the first run ever; not quiet, so that the notice
        # that it compiles once can be checked.
        cold_env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba-cold"))
        cold, cold_cpu, cold_err = timed([exe, "rig", model, "-o", out], env=cold_env)
        notice = "compiling" in cold_err and "once" in cold_err
        # Warm: the package's own cache, filled by an untimed run first (another change to
        # a module since the last run would otherwise make the first timed run compile).
        timed([exe, "rig", model, "-o", out, "-q"])
        warm = [timed([exe, "rig", model, "-o", out, "-q"]) for _ in range(5)]
        start_up = [timed([sys.executable, "-c", "import forcerig.cli"]) for _ in range(3)]
        help_run = [timed([exe, "rig", "--help"]) for _ in range(3)]
    load = os.getloadavg()[0]
    print("| homer.obj | wall s | CPU s |\n|---|---|---|")
    print(f"| cold numba cache (first run ever) | {cold:.2f} | {cold_cpu:.2f} |")
    print(f"| warm cache, median of 5 | {statistics.median(w for w, _, _ in warm):.2f} | "
          f"{statistics.median(c for _, c, _ in warm):.2f} |")
    print(f"| warm cache, fastest of 5 | {min(w for w, _, _ in warm):.2f} | "
          f"{min(c for _, c, _ in warm):.2f} |")
    print(f"| `python -c 'import forcerig.cli'`, median of 3 | "
          f"{statistics.median(w for w, _, _ in start_up):.2f} | "
          f"{statistics.median(c for _, c, _ in start_up):.2f} |")
    print(f"| `forcerig rig --help`, median of 3 | "
          f"{statistics.median(w for w, _, _ in help_run):.2f} | "
          f"{statistics.median(c for _, c, _ in help_run):.2f} |")
    print(f"\nFirst run printed the compiling-once notice: {'yes' if notice else 'NO'}"
          f"{(' (' + cold_err.strip().splitlines()[0] + ')') if notice else ''}. "
          f"Load average after part 3: {load:.2f}.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--part", choices=("all", "models", "scaling", "cli"), default="all")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--voxel-size", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        options = {} if args.voxel_size is None else {"voxel_size": args.voxel_size}
        print(json.dumps(measure_one(args.one, args.runs, **options)))
        return
    if not os.path.isdir(DATA):
        print(f"shared data not found at {DATA}; nothing to benchmark")
        return
    print(f"forcerig speed benchmark, {os.cpu_count()} cores, python {sys.version.split()[0]}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
          f"{' / '.join(f'{x:.2f}' for x in os.getloadavg())} (1 / 5 / 15 min) at the start")
    if args.part in ("all", "models"):
        part_models(args.runs)
    if args.part in ("all", "scaling"):
        part_scaling(args.runs)
    if args.part in ("all", "cli"):
        part_cli()
    print(f"\nLoad average at the end: {' / '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
