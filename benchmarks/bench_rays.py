"""Ray-casting speed of the force field (paper §3.1) per backend, against raw Embree.

For each model: the force field is computed with the ``embree`` and the ``octree`` backends
(rays per second of its ray stage, which includes batching and the force reduction), and the
very same rays (every interior voxel centre times every direction, float32) are cast

* by one raw embreex call, ``scene.run(o, d, query='DISTANCE')`` (one thread: that is how
  embreex runs a call), the reference of the percentage columns;
* by raw embreex calls over chunks in a thread pool (all cores), for comparison;
* by the octree scene's own ``distances``.

After a warm-up that compiles the numba kernels, each of ``--repeat`` rounds times every
method once; rates are medians over the rounds and percentages medians of the ratios within a
round, so that a change in the machine's load (it may be shared) hits the methods alike. The
"/core" column compares rays per CPU-second of the octree's ``distances`` (all its threads)
with the raw call's, which load disturbs less than wall time. The last column checks that
the octree's distances agree with Embree's (float32 tolerance).

Run: ``python benchmarks/bench_rays.py [--repeat 3] [--models homer spot armadillo nut]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from forcerig import force_field
from forcerig.field.rays import DEFAULT_OCTREE_LEVEL, build_scene

MESHES = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "meshes"
MODELS = {"homer": "homer.obj", "spot": "spot.obj", "armadillo": "armadillo.obj",
          "nut": "nut.ply"}
CHUNK = 1 << 17


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel the timed runs use."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    for backend in ("embree", "octree"):
        force_field((sphere.vertices, sphere.faces), voxel_size=0.1, backend=backend)
    scene = build_scene(sphere.vertices, sphere.faces, backend="octree")
    for dtype in (np.float32, np.float64):
        scene.distances(np.zeros((4, 3), dtype), np.ones((4, 3), dtype) / np.sqrt(3))
        scene.first_hit(np.zeros((4, 3), dtype), np.ones((4, 3), dtype) / np.sqrt(3))


def raw_embree(vertices, faces):
    """An embreex scene over the triangles, committed (its first query builds the BVH)."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(vertices, dtype=np.float32),
                 np.ascontiguousarray(faces, dtype=np.int32))
    one = np.zeros((1, 3), dtype=np.float32)
    scene.run(one, one + 1, query="DISTANCE")
    return scene


def seconds(fn, cpu=None):
    """Wall time of one call, and its result; adds the process's CPU time to ``cpu``."""
    start, start_cpu = time.perf_counter(), time.process_time()
    out = fn()
    if cpu is not None:
        cpu.append(time.process_time() - start_cpu)
    return time.perf_counter() - start, out


def bench_model(path: Path, repeat: int) -> dict:
    """Rates (rays/s) per method on one model, medians over ``repeat`` rounds, and their
    ratios to one raw Embree call (``<method>_pct``), medians of the ratios within a round."""
    field = force_field(path, backend="embree")
    vertices = field.model.vertices
    skin = field.model.faces[field.grid.skin_faces]
    # Rates count point-direction pairs resolved: on the lattice the field casts fewer rays
    # than that (points on one grid line share them), so it can beat one raw call on all pairs.
    n_rays = field.n_pairs
    n = len(field.directions)
    origins = np.repeat(field.grid.centers.astype(np.float32), n, axis=0)
    directions = np.tile(field.directions.astype(np.float32), (field.n_points, 1))
    embree = raw_embree(vertices, skin)
    build, octree = seconds(lambda: build_scene(vertices, skin, backend="octree"))
    threads = os.cpu_count() or 1

    def threaded():
        with ThreadPoolExecutor(threads) as pool:
            return np.concatenate(list(pool.map(
                lambda s: embree.run(origins[s:s + CHUNK], directions[s:s + CHUNK],
                                     query="DISTANCE"),
                range(0, len(origins), CHUNK))))

    cpu = {"raw_embree": [], "octree": []}
    methods = {
        "raw_embree": lambda: seconds(lambda: embree.run(origins, directions, query="DISTANCE"),
                                      cpu["raw_embree"]),
        "raw_embree_threads": lambda: seconds(threaded),
        "ff_embree": lambda: (force_field(path, backend="embree").timings["rays"], None),
        "ff_octree": lambda: (force_field(path, backend="octree").timings["rays"], None),
        "octree": lambda: seconds(lambda: octree.distances(origins, directions), cpu["octree"]),
    }
    rates = {key: [] for key in methods}
    results = {}
    for _ in range(repeat):
        for key, run in methods.items():
            took, out = run()
            rates[key].append(n_rays / took)
            if out is not None:
                results[key] = out
    # The octree must find what Embree finds: a benchmark of wrong answers is worthless.
    d_raw = np.where(results["raw_embree"] > 1e30, np.inf, results["raw_embree"])
    d_oct = results["octree"]
    agree = np.isclose(d_oct, d_raw, rtol=1e-4, atol=1e-5) | (np.isinf(d_oct) & np.isinf(d_raw))
    ref = np.array(rates["raw_embree"])
    row = {
        "triangles": len(skin),
        "voxels": field.n_points,
        "rays": n_rays,
        "octree_nodes": octree.n_nodes,
        "octree_build": build,
        "agree": float(agree.mean()),
    }
    for key, values in rates.items():
        row[key] = float(np.median(values))
        row[key + "_pct"] = float(np.median(100 * np.array(values) / ref))
    # Rays per CPU-second, which a busy machine disturbs less than wall time: how the octree's
    # work compares with Embree's, core for core.
    row["octree_per_core_pct"] = float(np.median(100 * np.array(cpu["raw_embree"])
                                                 / np.array(cpu["octree"])))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    args = parser.parse_args(argv)
    if not MESHES.is_dir():
        print(f"skipped: {MESHES} is not here (the shared data set is not on this machine)")
        return 0
    print("warming up numba ...", flush=True)
    warm_up()
    print(f"{os.cpu_count()} cores, octree level {DEFAULT_OCTREE_LEVEL}, median of "
          f"{args.repeat} rounds; million point-direction pairs resolved a second (% of one "
          "raw embreex call); the field shares rays along grid lines, so it can pass 100%")
    head = (f"{'model':10s} {'tris':>7s} {'voxels':>7s} {'rays':>10s} | {'raw embree':>10s} "
            f"{'raw emb thr':>14s} | {'field embree':>14s} {'field octree':>14s} "
            f"{'raw octree':>14s} {'/core':>5s} | {'nodes':>7s} {'build s':>7s} {'agree':>7s}")
    print(head)
    print("-" * len(head))
    for name in args.models:
        path = MESHES / MODELS[name]
        if not path.exists():
            print(f"{name:10s} skipped: {path} is missing")
            continue
        r = bench_model(path, args.repeat)

        def cell(key):
            return f"{r[key] / 1e6:6.2f} ({r[key + '_pct']:4.0f}%)"

        print(f"{name:10s} {r['triangles']:7d} {r['voxels']:7d} {r['rays']:10d} | "
              f"{r['raw_embree'] / 1e6:10.2f} {cell('raw_embree_threads'):>14s} | "
              f"{cell('ff_embree'):>14s} {cell('ff_octree'):>14s} {cell('octree'):>14s} "
              f"{r['octree_per_core_pct']:4.0f}% | "
              f"{r['octree_nodes']:7d} {r['octree_build']:7.2f} {100 * r['agree']:6.2f}%",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
