"""Rig every mesh of a folder with the Python API, one process, one line of report per model.

    python examples/batch_rig.py MESH_FOLDER OUT_FOLDER [--voxel-size 0.0156]

Bad files are reported and skipped; the others are written as skinned .glb files.
"""

from __future__ import annotations

import argparse
import os
import sys

import forcerig
from forcerig.io.model import SUPPORTED_SUFFIXES


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("meshes")
    parser.add_argument("output")
    parser.add_argument("--voxel-size", type=float, default=forcerig.RigOptions().voxel_size)
    args = parser.parse_args()
    os.makedirs(args.output, exist_ok=True)
    failed = 0
    for name in sorted(os.listdir(args.meshes)):
        if not name.lower().endswith(SUPPORTED_SUFFIXES):
            continue
        try:
            rig = forcerig.rig(os.path.join(args.meshes, name), voxel_size=args.voxel_size)
        except forcerig.ForcerigError as error:
            print(f"skipped  {error}", file=sys.stderr)
            failed += 1
            continue
        out = os.path.join(args.output, os.path.splitext(name)[0] + ".glb")
        forcerig.export.write(rig, out)
        seconds = sum(rig.timings.values())
        print(f"rigged   {name}: {rig.skeleton.n_joints} joints in {seconds:.2f} s -> {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
