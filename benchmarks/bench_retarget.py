"""Speed of animating a rig (issue 20): a 10-second clip at 30 fps onto a 20,000-vertex rig.

    PYTHONPATH=src python benchmarks/bench_retarget.py [--model MESH] [--repeats N]

The rig is forcerig's own (``forcerig.rig(MODEL, body="humanoid")``, not timed) of
``../shared/data/rigged_named/quaternius_umm_adventurer.bind.obj`` (20,571 vertices, CC0),
or ``--model``; the clip is the shipped ``walk`` (33 frames at 30 fps, one cycle) looped to
300 frames. Warm timings (the first run, which loads and compiles, is left out), each the
fastest and the median of ``--repeats``:

* ``retarget``: :func:`forcerig.motion.retarget.retarget` alone (bones matched by role, rest
  alignment, rotations carried, root motion, feet planted);
* ``animate, in memory``: :func:`forcerig.export.animate.animated_glb`, everything
  ``forcerig animate`` does after reading its inputs: the rig's glTF (mesh, skin) made and
  parsed, the target read from it, the clip retargeted, its channels written as a named
  animation, the file packed;
* ``animate, to a file``: :func:`forcerig.animate` with an output path (the same plus the
  atomic write);
* ``glTF of the rig, no animation``: what writing the rig costs without any clip (the part of
  the two above that is not the animation's).

Target: the clip onto the rig, including writing the animation into the glTF, in at most
0.5 s warm (``animate, to a file``). Without the model (no ``../shared/data``) it says so and
exits 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "src"))

import numpy as np  # noqa: E402

MODEL = os.path.normpath(os.path.join(ROOT, "..", "shared", "data", "rigged_named",
                                      "quaternius_umm_adventurer.bind.obj"))
SECONDS, FPS = 10.0, 30.0


def looped(clip, n_frames):
    """``clip`` (a loop: last frame the first's pose) repeated to ``n_frames`` frames."""
    cycle = clip.n_frames - 1
    repeats = int(np.ceil(n_frames / cycle)) + 1

    def tile(a):
        return np.concatenate([a[:-1]] * repeats)[:n_frames]

    return dataclasses.replace(clip, name=f"{clip.name}_{n_frames}",
                               rotations=tile(clip.rotations),
                               translations=tile(clip.translations), scales=tile(clip.scales))


def timed(fn, repeats):
    fn()  # warm: imports, caches, first allocations
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=MODEL)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    if not os.path.isfile(args.model):
        print(f"no model at {args.model}: nothing to measure")
        return 0

    import forcerig
    from forcerig.export.animate import animated_glb
    from forcerig.export.gltf.animation import target_from_document
    from forcerig.export.gltf.writer import glb_bytes
    from forcerig.io.glb import parse_glb
    from forcerig.motion.read import read_clip
    from forcerig.motion.retarget import retarget

    start = time.perf_counter()
    rig = forcerig.rig(args.model, body="humanoid")
    rig_seconds = time.perf_counter() - start
    clip = looped(read_clip("walk", plan="humanoid"), int(SECONDS * FPS))
    body = rig.body
    document, blob = parse_glb(glb_bytes(rig, animation=False), "rig")
    target, _ = target_from_document(document, blob, "rig", roles=rig.skeleton.roles,
                                     plan=body.plan, up=body.up, front=body.front)
    n_vertices = len(rig.model.input_vertices)
    print(f"{os.path.basename(args.model)}: {n_vertices:,} vertices, "
          f"{rig.skeleton.n_joints} joints ({sum(r is not None for r in rig.skeleton.roles)} "
          f"with roles), rigged in {rig_seconds:.1f} s (not timed below)")
    print(f"clip: shipped walk looped to {clip.n_frames} frames at {clip.fps:g} fps "
          f"({clip.n_frames / clip.fps:g} s), {clip.n_bones} bones; {args.repeats} warm runs")

    with tempfile.TemporaryDirectory(prefix="bench-retarget-") as work:
        out = os.path.join(work, "animated.glb")
        rows = [
            ("retarget", lambda: retarget(clip, target)),
            ("animate, in memory", lambda: animated_glb(rig, [clip])),
            ("animate, to a file", lambda: forcerig.animate(rig, [clip], out)),
            ("glTF of the rig, no animation", lambda: glb_bytes(rig, animation=False)),
        ]
        results = {}
        for label, fn in rows:
            best, median = timed(fn, args.repeats)
            results[label] = best
            print(f"  {label:32s} {best:6.3f} s  (median {median:.3f})")
        size = os.path.getsize(out)
    data, motions = animated_glb(rig, [clip])
    print(f"  the file: {size / 1e6:.2f} MB, {motions[0].n_frames} frames of "
          f"{motions[0].rotations.shape[1]} joints")
    verdict = "met" if results["animate, to a file"] <= 0.5 else "NOT met"
    print(f"target: 10 s at 30 fps onto a 20,000-vertex rig, written into the glTF, "
          f"<= 0.5 s warm: {results['animate, to a file']:.3f} s, {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
