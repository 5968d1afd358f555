"""Peak memory of a run against the estimate the memory check uses (forcerig.voxels.memory).

Each (model, voxel size) is rigged in a fresh process (the memory check turned off), which
reports its peak resident memory (``VmHWM``, the high-water mark of its own memory; Linux's
``ru_maxrss`` would also keep the parent's size at the fork) after voxelising and at the end,
with the grid, the interior and the joints, and the estimates made there (they count what that
process holds: numba's JIT or the kernels built ahead of time, trimesh). An estimate must be an
upper bound of the peak it bounds: every row prints ``ok`` or ``UNDER``, and the script exits 1
on any ``UNDER``.

    PYTHONPATH=src python benchmarks/bench_memory.py            # voxel sizes: ~6 minutes
    PYTHONPATH=src python benchmarks/bench_memory.py --quick    # about 1 minute
    PYTHONPATH=src python benchmarks/bench_memory.py --meshes   # 12 meshes, 1k-2M: ~5-20 min
    ... --meshes --stages --save rows.json   # the peak after each stage; every row's figures

Run it on an installed build (``pip install -e .``: kernels ahead of time) and with
``FORCERIG_JIT=1`` for the two kinds of run; the peaks differ by numba's share.

Models: the 12-triangle unit cube and a 3x1x1 bar (solid: nearly every cell interior; the
cube gets one joint, so no volume binding, the bar several), and ``homer`` and ``spot`` from
../shared/data/meshes when present.

``--meshes`` rigs twelve meshes of 1k to 2M triangles at the default options (what a user
runs): ten of ../shared/data/meshes and two made from them by subdivision (each face split in
four at its edges' midpoints, in a child process of its own) (igea x4, 1.07M; ogre x16, 1.98M).
Beside each peak it puts the estimate the check makes before any work ("before": every cell
interior for voxelising, the interior the volume gives, 32 joints assumed, the refinement's
budget for a thin model) and the one the pipeline makes before the binding (the real interior
and joints, and the interior of the thin parts refined on finer grids, which the first cannot
know); each must bound the peak (``UNDER`` otherwise) and stay within 1.3 times it (``HIGH``
otherwise). ``--stages`` prints, after each stage, the peak so far and the resident memory.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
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
    """The process's peak resident memory, bytes: ``VmHWM`` on Linux (the high-water mark of
    this program's own memory), else ``ru_maxrss``, which on Linux also keeps the parent's
    resident size at the fork (a parent holding a subdivided mesh would count)."""
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024  # kB
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def _resident() -> int:
    """The process's resident memory now, bytes (Linux)."""
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


#: The pipeline's stages that ``--stages`` follows: (module, function, name shown).
STAGES = [("forcerig.pipeline", "voxelize_interior", "voxelize"),
          ("forcerig.pipeline", "ray_scene", "scene"),
          ("forcerig.pipeline", "cast_rays", "rays"),
          ("forcerig.field.force", "refine_field", "refine"),
          ("forcerig.pipeline", "skeletonize", "skeleton"),
          ("forcerig.pipeline", "know_body", "body"),
          ("forcerig.pipeline", "bind", "bind")]


def _record_stages(stages: list):
    """Wrap the pipeline's stage functions so that each appends ``(name, peak, resident)``
    to ``stages`` when it returns; returns the function that unwraps them."""
    import importlib

    saved = []
    for module_name, attribute, shown in STAGES:
        module = importlib.import_module(module_name)
        function = getattr(module, attribute)

        def wrapped(*args, _function=function, _shown=shown, **kwargs):
            value = _function(*args, **kwargs)
            stages.append((_shown, _peak(), _resident()))
            return value

        saved.append((module, attribute, function))
        setattr(module, attribute, wrapped)

    def restore():
        for module, attribute, function in saved:
            setattr(module, attribute, function)

    return restore


def child(path: str, voxel_size: float) -> None:
    import numpy as np

    from forcerig.io.model import load
    from forcerig.pipeline import rig
    from forcerig.voxels.memory import ASSUMED_JOINTS, _shape_of, estimate_memory
    from forcerig.voxels.voxelize import voxelize

    unlimited = 1 << 50
    model = load(path)
    grid = voxelize(model, voxel_size, memory_limit=unlimited)
    after_voxelize = _peak()
    cells, interior = int(np.prod(grid.shape)), grid.n_interior
    del grid
    result = rig(model, voxel_size=voxel_size, memory_limit=unlimited, allow_single_joint=True)
    joints = result.skeleton.n_joints
    # The estimates, here: they count what this process holds (its kernels, trimesh).
    _, _, overlapping = _shape_of(model)
    sizes = {"faces": len(model.faces), "vertices": len(model.input_vertices),
             "parts": model.n_parts, "overlapping": overlapping}
    print(json.dumps({"cells": cells, "interior": interior, "joints": joints,
                      "vox_estimate": estimate_memory(cells, None, 1, **sizes),
                      "estimate": estimate_memory(cells, interior, joints, **sizes),
                      "assumed": estimate_memory(cells, interior, ASSUMED_JOINTS, **sizes),
                      "voxelize_peak": after_voxelize, "peak": _peak()}))


def child_defaults(path: str) -> None:
    """Rig ``path`` at the default options (the memory check off); print what the estimates
    need and the peak."""
    from forcerig.core.compiled import ahead_of_time
    from forcerig.core.defaults import DEFAULT_VOXEL_SIZE
    from forcerig.voxels.memory import ASSUMED_JOINTS, _needed
    from forcerig.io.model import load
    from forcerig.pipeline import rig
    from forcerig.voxels.refine import binding_grid

    unlimited = 1 << 50
    stages = [("imports", _peak(), _resident())]
    model = load(path)
    stages.append(("load", _peak(), _resident()))
    libraries = sorted(name for name in ("numba", "trimesh") if name in sys.modules)
    before = _needed(model, DEFAULT_VOXEL_SIZE, None, ASSUMED_JOINTS)[2]
    restore = _record_stages(stages)
    try:
        result = rig(model, memory_limit=unlimited, allow_single_joint=True)
    finally:
        restore()
    walked = binding_grid(result.field.grid, result.field.refined)
    import numpy as np

    cells = float(np.prod(walked.shape))
    # What the pipeline's check before the binding computes (pipeline.bind_with).
    at_bind = _needed(model, walked.voxel_size, walked.n_interior, result.skeleton.n_joints,
                      refined_interior=sum(int(p.field.grid.n_interior)
                                           for p in result.field.refined))[2]
    refined = [piece.field.grid for piece in result.field.refined]
    print(json.dumps({"faces": len(model.faces), "vertices": len(model.input_vertices),
                      "cells": cells, "interior": int(walked.n_interior),
                      "base_interior": int(result.field.grid.n_interior),
                      "refined_cells": sum(float(np.prod(g.shape)) for g in refined),
                      "refined_interior": sum(int(g.n_interior) for g in refined),
                      "joints": result.skeleton.n_joints, "before": before,
                      "at_bind": at_bind, "peak": _peak(), "stages": stages,
                      "ahead_of_time": ahead_of_time(), "parts": int(model.n_parts),
                      "libraries_after_load": libraries}))


#: The meshes of ``--meshes``: name, file in ../shared/data/meshes, loop subdivisions.
MESH_PLAN = [("knight", "decimated_knight.off", 0), ("airplane", "airplane.ply", 0),
             ("spot", "spot.obj", 0), ("homer", "homer.obj", 0),
             ("rocker_arm", "rocker_arm.obj", 0), ("beast", "beast.obj", 0),
             ("armadillo", "armadillo.obj", 0), ("horse", "horse.ply", 0),
             ("ogre", "ogre.obj", 0), ("igea", "igea_268k.ply", 0),
             ("igea x4", "igea_268k.ply", 1), ("ogre x16", "ogre.obj", 2)]


def _subdivided(source: str, times: int, folder: str) -> str:
    import numpy as np
    import trimesh

    from forcerig.io.model import load

    model = load(source)
    vertices, faces = np.asarray(model.input_vertices), np.asarray(model.faces)
    for _ in range(times):
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)  # each face in four
    path = os.path.join(folder, f"{os.path.splitext(os.path.basename(source))[0]}_x{4**times}.obj")
    with open(path, "w") as handle:
        handle.write("".join("v %.9g %.9g %.9g\n" % tuple(v) for v in vertices))
        handle.write("".join("f %d %d %d\n" % tuple(f + 1) for f in faces))
    return path


def meshes(only=None, stages=False, save=None) -> int:
    folder = tempfile.mkdtemp(prefix="bench_memory_")
    rows = []
    mib = 2.0 ** 20
    print(f"{'mesh':11} {'faces':>8} {'vertices':>8} {'cells':>9} {'interior':>9} {'joints':>6} "
          f"{'before':>7} {'at bind':>7} {'peak':>7}  (MiB)  before/peak  at-bind/peak")
    bad = 0
    for name, file, times in MESH_PLAN:
        if only and name not in only:
            continue
        source = os.path.join(MESHES, file)
        if not os.path.exists(source):
            print(f"{name:11} skipped: {source} not found")
            continue
        path = source
        if times:  # in a child of its own: this process stays small (see _peak)
            path = subprocess.run([sys.executable, __file__, "--subdivide", source, str(times),
                                   folder], capture_output=True, text=True,
                                  check=True).stdout.strip().splitlines()[-1]
        run = subprocess.run([sys.executable, __file__, "--child-defaults", path],
                             capture_output=True, text=True)
        if run.returncode:
            print(f"{name:11} failed: {run.stderr.strip()[-300:]}")
            bad += 1
            continue
        m = json.loads(run.stdout.strip().splitlines()[-1])
        ratios = (m["before"] / m["peak"], m["at_bind"] / m["peak"])
        verdict = ("UNDER" if min(ratios) < 1 else "HIGH" if max(ratios) > 1.3 else "ok")
        bad += verdict != "ok"
        print(f"{name:11} {m['faces']:8d} {m['vertices']:8d} {m['cells']:9.0f} {m['interior']:9d} "
              f"{m['joints']:6d} {m['before'] / mib:7.0f} {m['at_bind'] / mib:7.0f} "
              f"{m['peak'] / mib:7.0f}  {verdict:5} {ratios[0]:5.2f} {ratios[1]:5.2f}",
              flush=True)
        if stages:  # the peak so far / resident after each stage, MiB
            print("    " + " ".join(f"{stage} {peak / mib:.0f}/{now / mib:.0f}"
                                    for stage, peak, now in m["stages"]), flush=True)
        rows.append(dict(m, name=name))
    shutil.rmtree(folder, ignore_errors=True)
    if save:
        with open(save, "w") as handle:
            json.dump(rows, handle, indent=1)
    print("every estimate bounds its peak within 1.3x" if not bad else f"{bad} row(s) off")
    return 1 if bad else 0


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
    parser.add_argument("--meshes", action="store_true",
                        help="twelve meshes of 1k-2M triangles at the default options")
    parser.add_argument("--only", nargs="+", metavar="MESH",
                        help="with --meshes: these of the twelve only")
    parser.add_argument("--stages", action="store_true",
                        help="with --meshes: the peak so far and the resident memory after "
                             "each stage of the pipeline")
    parser.add_argument("--save", metavar="JSON",
                        help="with --meshes: write every row's measurements to this file")
    parser.add_argument("--child", nargs=2, metavar=("MODEL", "VOXEL_SIZE"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--child-defaults", metavar="MODEL", help=argparse.SUPPRESS)
    parser.add_argument("--subdivide", nargs=3, metavar=("MODEL", "TIMES", "FOLDER"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], float(args.child[1]))
        return 0
    if args.subdivide:
        print(_subdivided(args.subdivide[0], int(args.subdivide[1]), args.subdivide[2]))
        return 0
    if args.child_defaults:
        child_defaults(args.child_defaults)
        return 0
    if args.meshes:
        return meshes(args.only, args.stages, args.save)

    from forcerig.voxels.memory import ASSUMED_JOINTS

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
            vox_estimate, estimate, assumed = m["vox_estimate"], m["estimate"], m["assumed"]
            ok = vox_estimate >= m["voxelize_peak"] and estimate >= m["peak"]
            under += not ok
            mib = 2.0 ** 20
            print(f"{name:6} {voxel_size:8.5f} {m['cells']:9d} {m['interior']:9d} "
                  f"{m['joints']:6d} {vox_estimate / mib:8.0f} {m['voxelize_peak'] / mib:8.0f} "
                  f"{estimate / mib:8.0f} {assumed / mib:8.0f} {m['peak'] / mib:8.0f}  "
                  f"{'ok' if ok else 'UNDER'} (est/peak {estimate / m['peak']:.2f})",
                  flush=True)
    shutil.rmtree(folder, ignore_errors=True)
    print("every estimate bounds its peak" if not under else f"{under} estimate(s) UNDER")
    return 1 if under else 0


if __name__ == "__main__":
    sys.exit(main())
