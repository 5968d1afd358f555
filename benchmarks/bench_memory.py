"""Peak memory of a run against the estimate the memory check uses (forcerig.voxels.voxelize).

Each (model, voxel size) is rigged in a fresh process (the memory check turned off), which
reports its peak resident memory (``ru_maxrss``) after voxelising and at the end, with the grid,
the interior and the joints; the estimates are computed from those. An estimate must be an upper
bound of the peak it bounds: every row prints ``ok`` or ``UNDER``, and the script exits 1 on any
``UNDER``.

    PYTHONPATH=src python benchmarks/bench_memory.py            # about 6 minutes on 2 cores
    PYTHONPATH=src python benchmarks/bench_memory.py --quick    # about 1 minute

Models: the 12-triangle unit cube and a 3x1x1 bar (solid: nearly every cell interior; the
cube gets one joint, so no volume binding, the bar several), and ``homer`` and ``spot`` from
../shared/data/meshes when present.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
MESHES = os.path.join(HERE, "..", "..", "shared", "data", "meshes")

CUBE_VERTICES = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
                 (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
CUBE_FACES = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4),
              (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]

FULL = {"cube": [0.02, 0.01, 0.007, 0.005, 0.004],
        "bar": [0.006, 0.004],
        "homer": [1 / 64, 1 / 128, 0.005, 0.0035, 0.0025],
        "spot": [1 / 64, 1 / 128, 0.005, 0.0035]}
QUICK = {"cube": [0.01, 0.007], "bar": [0.006], "homer": [1 / 128, 0.005], "spot": [1 / 128]}


def _peak() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def child(path: str, voxel_size: float) -> None:
    import numpy as np

    from forcerig.io.model import load
    from forcerig.pipeline import rig
    from forcerig.voxels.voxelize import voxelize

    unlimited = 1 << 50
    model = load(path)
    grid = voxelize(model, voxel_size, memory_limit=unlimited)
    after_voxelize = _peak()
    cells, interior = int(np.prod(grid.shape)), grid.n_interior
    del grid
    result = rig(model, voxel_size=voxel_size, memory_limit=unlimited)
    print(json.dumps({"cells": cells, "interior": interior, "joints": result.skeleton.n_joints,
                      "faces": len(model.faces), "vertices": len(model.input_vertices),
                      "voxelize_peak": after_voxelize, "peak": _peak()}))


def _solid(folder: str, name: str, stretch) -> str:
    path = os.path.join(folder, name + ".obj")
    with open(path, "w") as handle:
        for corner in CUBE_VERTICES:
            handle.write("v %r %r %r\n" % tuple(float(c * s) for c, s in zip(corner, stretch)))
        for face in CUBE_FACES:
            handle.write("f %d %d %d\n" % tuple(i + 1 for i in face))
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer, smaller runs")
    parser.add_argument("--child", nargs=2, metavar=("MODEL", "VOXEL_SIZE"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], float(args.child[1]))
        return 0

    from forcerig.core.memory import ASSUMED_JOINTS, estimate_memory

    folder = tempfile.mkdtemp(prefix="bench_memory_")
    models = {"cube": _solid(folder, "cube", (1, 1, 1)), "bar": _solid(folder, "bar", (3, 1, 1)),
              "homer": os.path.join(MESHES, "homer.obj"),
              "spot": os.path.join(MESHES, "spot.obj")}
    plan = QUICK if args.quick else FULL
    print(f"{'model':6} {'voxel':>8} {'cells':>9} {'interior':>9} {'joints':>6} "
          f"{'vox est':>8} {'vox peak':>8} {'est':>8} {'est@' + str(ASSUMED_JOINTS):>8} "
          f"{'peak':>8}  (MiB)")
    under = 0
    for name, sizes in plan.items():
        if not os.path.exists(models[name]):
            print(f"{name:6} skipped: {models[name]} not found")
            continue
        for voxel_size in sizes:
            run = subprocess.run([sys.executable, __file__, "--child", models[name],
                                  repr(voxel_size)], capture_output=True, text=True)
            if run.returncode:
                print(f"{name:6} {voxel_size:8.5f} failed: {run.stderr.strip()[-300:]}")
                under += 1
                continue
            m = json.loads(run.stdout.strip().splitlines()[-1])
            sizes_of = (m["faces"], m["vertices"])
            vox_estimate = estimate_memory(m["cells"], None, 1, *sizes_of)
            estimate = estimate_memory(m["cells"], m["interior"], m["joints"], *sizes_of)
            assumed = estimate_memory(m["cells"], m["interior"], ASSUMED_JOINTS, *sizes_of)
            ok = vox_estimate >= m["voxelize_peak"] and estimate >= m["peak"]
            under += not ok
            mib = 2.0 ** 20
            print(f"{name:6} {voxel_size:8.5f} {m['cells']:9d} {m['interior']:9d} "
                  f"{m['joints']:6d} {vox_estimate / mib:8.0f} {m['voxelize_peak'] / mib:8.0f} "
                  f"{estimate / mib:8.0f} {assumed / mib:8.0f} {m['peak'] / mib:8.0f}  "
                  f"{'ok' if ok else 'UNDER'} (est/peak {estimate / m['peak']:.2f})",
                  flush=True)
    print("every estimate bounds its peak" if not under else f"{under} estimate(s) UNDER")
    return 1 if under else 0


if __name__ == "__main__":
    sys.exit(main())
