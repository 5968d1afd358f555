"""Speed of the force-ordered thinning (paper §3.3) on 128^3 grids.

Issue 3 asks that a 128^3 grid thin in well under a second. Three grids of 128^3 cells:

* ``ball``: a solid ball of radius 60 voxels (about 900k interior points), the most work;
* ``torus``: a torus of radii 40 and 18 voxels, a loop to keep;
* ``homer``: the shared ``homer.obj`` voxelised with 128 cells along its longest side and its
  real force field (skipped when ../shared/data is absent).

The synthetic grids use minus the distance to the surface as the "force" (higher near the
surface, as the repulsive force is), computed with scipy's Euclidean distance transform.
The first call compiles (or loads from numba's cache) and is not timed. Run:
``python benchmarks/bench_thinning.py``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
import warnings

import numpy as np
from scipy import ndimage

from forcerig.skeleton.candidates import force_minima
from forcerig.skeleton.thinning import KEEP_EVERY_END, thin

N = 128
SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data")


def synthetic(kind: str):
    index = np.indices((N, N, N)).astype(np.float64) - (N - 1) / 2
    if kind == "ball":
        interior = (index ** 2).sum(axis=0) <= 60.0 ** 2
    else:
        ring = np.sqrt(index[0] ** 2 + index[1] ** 2) - 40.0
        interior = ring ** 2 + index[2] ** 2 <= 18.0 ** 2
    magnitude = -ndimage.distance_transform_edt(interior)
    return interior, magnitude


def homer():
    import forcerig

    path = os.path.join(SHARED, "meshes", "homer.obj")
    if not os.path.exists(path):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        field = forcerig.force_field(path, voxel_size=1.0 / N)
    return field.grid.interior, field.to_grid(field.magnitude, fill=np.inf)


def bench(name: str, interior: np.ndarray, magnitude: np.ndarray, repeats: int = 3) -> None:
    keep = np.zeros(interior.shape, dtype=bool)
    keep[tuple(force_minima(interior, magnitude).T)] = True
    thin(interior, magnitude, keep, end_isolation=KEEP_EVERY_END)  # compile or load from the cache
    times, cpu = [], []
    for _ in range(repeats):
        clock, cpu_clock = time.perf_counter(), time.process_time()
        thinned = thin(interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
        times.append(time.perf_counter() - clock)
        cpu.append(time.process_time() - cpu_clock)
    print(f"| {name} | {interior.shape[0]}x{interior.shape[1]}x{interior.shape[2]} | "
          f"{int(interior.sum())} | {int(thinned.sum())} | {min(times):.3f} | "
          f"{statistics.median(times):.3f} | {min(cpu):.3f} |")


def main() -> int:
    # CPU seconds show the cost on a machine shared with other jobs, where wall time is longer.
    print("| grid | shape | interior points | thinned points | best s | median s | best CPU s |")
    print("|---|---|---|---|---|---|---|")
    for kind in ("ball", "torus"):
        bench(kind, *synthetic(kind))
    real = homer()
    if real is not None:
        bench("homer (1/128)", *real)
    return 0


if __name__ == "__main__":
    sys.exit(main())
