"""What the bind stage costs, and what its hand-written stand-ins save.

    python benchmarks/bench_bind.py [--runs 7] [MODEL ...]

For each model of ``../shared/data/meshes`` (by default the 10k-20k-triangle benchmark meshes
and spot), rig once at the default options, then time, as the median CPU time of ``--runs``
runs (CPU time, since the machine is shared):

* ``rig``: the whole :func:`forcerig.rig`;
* ``bind``: :func:`forcerig.binding.skinning.bind` at the defaults, and without the diffusion along the
  surface (``diffusion=None``), the difference being what the diffusion costs;
* ``shells``: the nearest interior voxel centre of every vertex by
  ``bone_distance._nearest_centres`` (a search of the voxel shells around each vertex), against
  ``cKDTree(centres).query`` (the tree built and queried, as it would be in every bind), with
  both results checked equal;
* ``k smallest``: the stable ``np.argsort`` that picks the k nearest joints by straight-line
  distance, against a hand-written insertion of the k smallest (the stand-in it replaced).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "meshes")
MODELS = ("spot.obj", "homer.obj", "fertility.off", "cheburashka.obj", "rocker_arm.obj")


def cpu(function, runs: int) -> float:
    """Median CPU seconds of ``runs`` calls (after one warm-up call)."""
    function()
    times = []
    for _ in range(runs):
        clock = time.process_time()
        function()
        times.append(time.process_time() - clock)
    return float(np.median(times))


def insertion_k_smallest(dist, k):
    """The stand-in ``np.argsort`` replaced: the k smallest of each row by insertion."""
    import numba

    @numba.njit(cache=False)
    def kernel(dist, k):
        m, n = dist.shape
        index = np.full((m, k), -1, dtype=np.int64)
        value = np.full((m, k), np.inf)
        for i in range(m):
            for j in range(n):
                d = dist[i, j]
                if not d < value[i, k - 1]:
                    continue
                slot = k - 1
                while slot > 0 and d < value[i, slot - 1]:
                    value[i, slot] = value[i, slot - 1]
                    index[i, slot] = index[i, slot - 1]
                    slot -= 1
                value[i, slot] = d
                index[i, slot] = j
        return index, value

    return kernel


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", default=list(MODELS))
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args(argv)
    if not os.path.isdir(DATA):
        print(f"no meshes in {os.path.normpath(DATA)}: nothing to measure", file=sys.stderr)
        return 1
    from scipy.spatial import cKDTree

    import forcerig
    from forcerig.binding import bone_distance
    from forcerig.binding.skinning import _targets, bind

    print("| model | triangles | vertices | joints | rig | bind | bind, no diffusion | "
          "shells | cKDTree build + query | k smallest: argsort | insertion |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in args.models:
        path = os.path.join(DATA, name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = forcerig.rig(path, allow_single_joint=True)
            rig_s = cpu(lambda: forcerig.rig(path, allow_single_joint=True), max(args.runs // 2, 1))
        model, grid, skeleton = result.model, result.field.grid, result.skeleton
        bind_s = cpu(lambda: bind(model, skeleton, grid=grid), args.runs)
        plain_s = cpu(lambda: bind(model, skeleton, grid=grid, diffusion=None), args.runs)
        node_of = np.full(grid.shape, -1, dtype=np.int64)
        node_of[tuple(grid.voxels.T)] = np.arange(grid.n_interior)
        points = model.vertices

        def tree():
            return cKDTree(grid.centers)

        shells_s = cpu(lambda: bone_distance._nearest_centres(points, grid, node_of, tree),
                       args.runs)
        tree_s = cpu(lambda: tree().query(points), args.runs)
        gap, voxel = bone_distance._nearest_centres(points, grid, node_of, tree)
        tree_gap, tree_voxel = tree().query(points)
        if not (np.array_equal(gap, tree_gap) and np.array_equal(voxel, tree_voxel)):
            print(f"{name}: the shell search and the tree disagree", file=sys.stderr)
            return 1
        a, b, owner = _targets(model.to_unit(np.asarray(skeleton.positions)),
                               np.asarray(skeleton.parents), "bones")
        dist = bone_distance._owner_distances(points, a, b, owner, skeleton.n_joints)
        k = min(4, skeleton.n_joints)
        argsort_s = cpu(lambda: bone_distance._k_smallest(dist, k), args.runs)
        kernel = insertion_k_smallest(dist, k)
        insertion_s = cpu(lambda: kernel(dist, k), args.runs)
        ms = [1000 * t for t in (rig_s, bind_s, plain_s, shells_s, tree_s, argsort_s,
                                 insertion_s)]
        print(f"| {name} | {len(model.input_faces)} | {len(points)} | {skeleton.n_joints} | "
              + " | ".join(f"{t:.1f} ms" for t in ms) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
