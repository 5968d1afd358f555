"""What artists rig of a model's separate parts: for every connected part of the 62 shared rigged
models, its size (longest side of its box over the model's box diagonal) and whether an
artist's deforming joint lies inside it (its own winding number above 1/2, or within its box
for an open part) -- the measurement behind ``forcerig.voxels.refine.MIN_PART_SIZE``.

    python benchmarks/artist_parts.py

Prints, per size bin, how many parts there are and the share holding a joint; then how long
artists make the bones of thin parts (both ends within one base voxel of the surface: where the
base grid holds next to no interior, what refinement gives joints), in base voxels (1/64 of the
unit cube), against all bones -- how many joints a refined chain should get.
"""

from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more")
BINS = (0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.5, 10.0)


def main() -> int:
    from forcerig.io.model import load
    from forcerig.io.reference import list_references, read_reference
    from forcerig.voxels.winding import winding_numbers

    rows = []
    bones, thin_bones = [], []
    voxel = 1.0 / 64
    for folder in FOLDERS:
        directory = os.path.join(DATA, folder)
        if not os.path.isdir(directory):
            print(f"skipped: {directory} not found", file=sys.stderr)
            continue
        for name in list_references(directory):
            try:
                reference = read_reference(directory, name, allow_unweighted=True)
            except Exception as exc:  # a reference the reader refuses is left out, said so
                print(f"skipped {name}: {exc}", file=sys.stderr)
                continue
            model = load(reference.model_path)
            joints = model.to_unit(reference.skeleton.positions)
            depth = np.asarray(reference.skeleton.surface_distance) * model.scale
            for j, parent in enumerate(reference.skeleton.parents):
                if parent >= 0:
                    length = float(np.linalg.norm(joints[j] - joints[parent])) / voxel
                    bones.append(length)
                    if depth[j] < voxel and depth[parent] < voxel:
                        thin_bones.append(length)
            used = np.unique(model.faces)
            diagonal = float(np.linalg.norm(model.vertices[used].max(0)
                                            - model.vertices[used].min(0)))
            largest = int(np.bincount(model.part).argmax())
            for p in range(model.n_parts):
                if p == largest:
                    continue
                faces = model.faces[model.part == p]
                points = model.vertices[np.unique(faces)]
                lo, hi = points.min(0), points.max(0)
                size = float((hi - lo).max()) / diagonal
                inside_box = (joints >= lo).all(1) & (joints <= hi).all(1)
                has = False
                if inside_box.any():
                    w = winding_numbers(model.vertices, faces, joints[inside_box])
                    has = bool((np.abs(w) > 0.5).any())
                rows.append((folder, name, size, has, bool(inside_box.any())))
    sizes = np.array([r[2] for r in rows])
    has = np.array([r[3] for r in rows])
    boxed = np.array([r[4] for r in rows])
    models = {}
    for r in rows:
        models.setdefault(r[1], []).append(r)
    print(f"{len(rows)} parts other than the largest, in {len(models)} models")
    print("size (of diagonal)   parts  joint inside  joint in box  models")
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        sel = (sizes >= lo) & (sizes < hi)
        n_models = len({r[1] for r, s in zip(rows, sel) if s})
        if sel.any():
            print(f"[{lo:5.3f}, {hi:5.3f})   {sel.sum():6d}  {has[sel].mean():12.2f}  "
                  f"{boxed[sel].mean():12.2f}  {n_models:6d}")
    quantiles = (10, 25, 50, 75, 90)
    print(f"\nartists' bone lengths in base voxels, percentiles {quantiles}:")
    for label, values in (("all bones", bones), ("bones of thin parts", thin_bones)):
        if values:
            q = np.percentile(values, quantiles)
            print(f"   {label:<20} {len(values):5d}: " + " ".join(f"{v:6.2f}" for v in q))
    return 0


if __name__ == "__main__":
    sys.exit(main())
