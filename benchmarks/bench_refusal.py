"""How long refusing takes (issue 22): the 12-triangle unit cube, whose skeleton has one joint
at every voxel size, refused by ``forcerig rig`` (a fresh process: start-up, load, the run, the
refusal) and by ``forcerig.rig`` in a warm process; with the peak memory of the command.

    PYTHONPATH=src python benchmarks/bench_refusal.py [--repeat 3]

The target: under 2 s for the command. On a shared machine the wall time says more about the
other processes than about forcerig: the CPU time (user + system, of both cores) is printed
beside it. Before, the refusal measured the run again at finer
voxel sizes (8-15 s, 620 MB); a convex lump the grid resolves is now refused without them
(:func:`forcerig.pipeline.limbless_at_any_size`).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

CUBE = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
        "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n"
        "f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    folder = tempfile.mkdtemp(prefix="bench_refusal_")
    path = os.path.join(folder, "cube.obj")
    with open(path, "w") as handle:
        handle.write(CUBE)
    out = os.path.join(folder, "cube.glb")
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cpu_before = 0.0
    for k in range(args.repeat):
        start = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "forcerig.cli", "rig", path, "-o", out, "-q"],
                             capture_output=True, text=True)
        wall = time.perf_counter() - start
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu, cpu_before = usage.ru_utime + usage.ru_stime - cpu_before, \
            usage.ru_utime + usage.ru_stime
        print(f"command  run {k + 1}: status {run.returncode}, {wall:.2f} s wall, {cpu:.2f} s "
              f"CPU (both cores), peak {usage.ru_maxrss / 1024:.0f} MB")
        if k == 0:
            print("  " + run.stderr.strip())
    import forcerig
    from forcerig.core.errors import UnusableRigError

    for k in range(args.repeat):
        start = time.perf_counter()
        try:
            forcerig.rig(path)
        except UnusableRigError as error:
            tried = error.tried
        print(f"API      run {k + 1}: {time.perf_counter() - start:.2f} s, finer sizes tried: "
              f"{len(tried)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
