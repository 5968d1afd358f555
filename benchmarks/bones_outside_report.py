"""How many bones leave the mesh: rig every model of some folders, measure each bone.

    python benchmarks/bones_outside_report.py                 # the shared rigged data and meshes
    python benchmarks/bones_outside_report.py tests/data/ant.ply ../shared/data/meshes

For every mesh (``NAME.bind.obj`` of a folder of artist rigs, or any mesh file of a folder or
given by path) prints the bones, how many run outside the mesh for more than a quarter of
their length (:func:`forcerig.skeleton.bones_outside`, winding numbers of the input mesh at
every 1/256 of its bounding box's longest side, no voxel shortcut; each part oriented
outward as the loader orients it), the worst fraction and
the seconds :func:`forcerig.rig` took; then the totals. One set of options (the defaults).
"""

from __future__ import annotations

import os
import sys
import time
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
DEFAULT = [os.path.join(SHARED, name) for name in ("rigged", "rigged_cc0", "rigged_more",
                                                    "meshes")]
MESH_SUFFIXES = (".obj", ".ply", ".off", ".stl", ".glb", ".gltf")


def meshes_of(path: str) -> list:
    if os.path.isfile(path):
        return [path]
    names = sorted(os.listdir(path))
    rigged = [n for n in names if n.endswith(".bind.obj")]
    chosen = rigged or [n for n in names if n.lower().endswith(MESH_SUFFIXES)]
    return [os.path.join(path, n) for n in chosen]


def main(argv=None) -> int:
    import numpy as np

    import forcerig
    from forcerig.io.model import load
    from forcerig.skeleton import OUTSIDE_FRACTION, bones_outside

    paths = (argv if argv is not None else sys.argv[1:]) or DEFAULT
    total_bones = total_out = models_out = 0
    print(f"{'model':<36} {'bones':>5} {'>25%':>4} {'worst':>5} {'s':>6}")
    for folder in paths:
        if not os.path.exists(folder):
            print(f"skipped (missing): {os.path.relpath(folder)}")
            continue
        for path in meshes_of(folder):
            model = load(path)
            clock = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                skeleton = forcerig.rig(model).skeleton
            seconds = time.perf_counter() - clock
            # The loader's faces, each part oriented outward (winding numbers +1 inside), over
            # its vertices taken back to the input's frame, where the joints are.
            vertices = model.to_input(np.asarray(model.vertices, dtype=np.float64))
            step = float((vertices.max(axis=0) - vertices.min(axis=0)).max()) / 256
            fraction = bones_outside(skeleton.positions, skeleton.bones, vertices,
                                     model.faces, step=step)
            out = int((fraction > OUTSIDE_FRACTION).sum())
            worst = float(fraction.max()) if len(fraction) else 0.0
            total_bones += len(fraction)
            total_out += out
            models_out += out > 0
            name = os.path.basename(path).replace(".bind.obj", "")
            print(f"{name:<36} {len(fraction):5d} {out:4d} {worst:5.2f} {seconds:6.2f}",
                  flush=True)
    print(f"total: {total_out} of {total_bones} bones more than {OUTSIDE_FRACTION:.0%} outside, "
          f"in {models_out} models")
    return 0


if __name__ == "__main__":
    sys.exit(main())
