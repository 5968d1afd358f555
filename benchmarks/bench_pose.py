"""Posing speed: linear blend skinning (:func:`forcerig.motion.posing.skin`) of a large random mesh.

    PYTHONPATH=src python benchmarks/bench_pose.py [--vertices 200000] [--joints 30] [--runs 5]

Prints the median and fastest of ``--runs`` calls; a per-vertex Python loop would take tens of
seconds at 200k vertices, the vectorised skinning well under one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=200_000)
    parser.add_argument("--joints", type=int, default=30)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)

    from forcerig.motion.posing import skin
    from forcerig.core.results import Binding

    rng = np.random.default_rng(0)
    n, j = args.vertices, args.joints
    vertices = rng.normal(size=(n, 3))
    weights = rng.random((n, 4))
    weights /= weights.sum(axis=1, keepdims=True)
    binding = Binding(rng.integers(0, j, (n, 4)), weights, "random")
    transforms = np.tile(np.eye(4), (j, 1, 1))
    seconds = []
    for _ in range(args.runs):
        start = time.perf_counter()
        skin(vertices, binding, transforms)
        seconds.append(time.perf_counter() - start)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"skin: {n} vertices, {j} joints, 4 a vertex: median {statistics.median(seconds):.3f} s, "
          f"fastest {min(seconds):.3f} s of {args.runs} (load average {load:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
