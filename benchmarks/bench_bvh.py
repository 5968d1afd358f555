"""BVH reading: forcerig's reader (:mod:`forcerig.motion.bvh`) against ``bvhio`` (PyPI), the
maintained BVH library, on motion-capture-sized files.

    PYTHONPATH=src python benchmarks/bench_bvh.py [--seconds 60] [--runs 3]

The file: ``tests/data/cmu_like_walk.bvh`` (CMU's layout: 30 joints with End Sites, ZXY
channels, inches, 120 fps) looped to ``--seconds``. Prints the time each reader takes to give
the per-joint, per-frame local rotations and translations a retargeting needs (bvhio:
``readAsBvh`` and its keyframes' glm quaternions turned into arrays), whether the two agree
(largest rotation difference, degrees; translation difference), and which of a few
real-world layouts each reads (several roots, a hierarchy written on one line, a 3-channel
root).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "src"))

from forcerig.motion.bvh import bvh_text, parse_bvh, read_bvh  # noqa: E402

FIXTURE = os.path.join(ROOT, "tests", "data", "cmu_like_walk.bvh")


def long_file(folder, seconds):
    clip = read_bvh(FIXTURE)
    cycle = clip.n_frames - 1
    n = int(seconds * clip.fps)
    take = np.arange(n) % cycle
    import dataclasses

    long = dataclasses.replace(clip, rotations=clip.rotations[take],
                               translations=clip.translations[take], scales=clip.scales[take])
    path = os.path.join(folder, "long.bvh")
    with open(path, "w", encoding="ascii") as handle:
        handle.write(bvh_text(long, order="ZXY", scale=1.0, end_sites=True))
    return path, n


def bvhio_arrays(path):
    """bvhio's reading, as arrays: joints in file order (End Sites are not joints there)."""
    import bvhio

    container = bvhio.readAsBvh(path)
    joints = [joint for joint, _, _ in container.Root.layout()]
    n_f = container.FrameCount
    rotations = np.empty((n_f, len(joints), 4))
    translations = np.empty((n_f, len(joints), 3))
    for j, joint in enumerate(joints):
        for f, pose in enumerate(joint.Keyframes):
            q = pose.Rotation
            rotations[f, j] = (q.x, q.y, q.z, q.w)
            p = pose.Position
            translations[f, j] = (p.x, p.y, p.z)
    return [joint.Name for joint in joints], rotations, translations


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    try:
        import bvhio  # noqa: F401
    except ImportError:
        print("bvhio is not installed (pip install bvhio): nothing to compare")
        return 0
    with tempfile.TemporaryDirectory() as folder:
        path, n = long_file(folder, args.seconds)
        size = os.path.getsize(path) / 2 ** 20
        ours, theirs = [], []
        for _ in range(args.runs):
            start = time.perf_counter()
            clip = read_bvh(path)
            ours.append(time.perf_counter() - start)
            start = time.perf_counter()
            names, rotations, translations = bvhio_arrays(path)
            theirs.append(time.perf_counter() - start)
        index = [clip.names.index(name) for name in names]
        diff = Rotation.from_quat(clip.rotations[:, index].reshape(-1, 4)).inv() * \
            Rotation.from_quat(rotations.reshape(-1, 4))
        degrees = float(np.degrees(diff.magnitude()).max())
        moved = float(np.abs(clip.translations[:, index] - translations).max())
        print(f"file: {n} frames at {clip.fps:g} fps, {len(names)} joints (+ End Sites), "
              f"{size:.1f} MB")
        print(f"  forcerig.motion.bvh: {min(ours):.3f} s")
        print(f"  bvhio {bvhio_version()}: {min(theirs):.3f} s ({min(theirs) / min(ours):.0f}x)")
        print(f"  agreement: rotations within {degrees:.2e} deg, translations within {moved:.2e}")

        layouts = {
            "two roots": "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation "
                         "Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nROOT b\n{\nOFFSET 1 0 0\n"
                         "CHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}"
                         "\n}\nMOTION\nFrames: 1\nFrame Time: 0.0083333\n0 0 0 0 0 0\n",
            "one-line blocks": "HIERARCHY\nROOT a\n{ OFFSET 0 0 0 CHANNELS 3 Zrotation "
                               "Xrotation Yrotation End Site { OFFSET 0 1 0 } }\nMOTION\n"
                               "Frames: 1\nFrame Time: 0.0083333\n0 0 0\n",
            "3-channel root": "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation "
                              "Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\n"
                              "Frames: 1\nFrame Time: 0.0083333\n10 0 0\n",
        }
        print("  layouts read (forcerig / bvhio):")
        for label, text in layouts.items():
            file = os.path.join(folder, "layout.bvh")
            with open(file, "w") as handle:
                handle.write(text)
            mine = _reads(lambda: parse_bvh(text, file))
            other = _reads(lambda: bvhio_arrays(file))
            print(f"    {label:16s} {mine:>5s} / {other}")
    return 0


def _reads(call):
    try:
        call()
        return "yes"
    except Exception as exc:  # what each reader does with the layout
        return f"no ({type(exc).__name__})"


def bvhio_version():
    from importlib.metadata import version

    return version("bvhio")


if __name__ == "__main__":
    raise SystemExit(main())
