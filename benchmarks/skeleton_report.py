"""Skeleton quality against the artists' rigs in ../shared/data/rigged (paper §3.3 stage).

For every model: our joint count against the artist's deforming joints, and distances between
the joint sets divided by the mesh's bounding-box diagonal:

* ``a->o``: mean distance from each artist joint to our nearest joint (how well we cover theirs);
* ``o->a``: mean distance from each of our joints to the artist's nearest (how few extras we add);
* ``prec`` / ``rec``: joint precision and recall, a joint matching when it lies within the local
  shape diameter (twice the force field's shortest surface distance at the nearest interior
  voxel) of a joint of the other set;
* ``leaves``: our joints with a single bone (limb ends); ``artist leaves``: the artist's deforming
  joints with no deforming child; ``loops``: independent cycles of our skeleton's own graph;
  ``seconds``: force field plus skeleton.

Run ``python benchmarks/skeleton_report.py [--method paper] [--voxel-size 0.015625] [NAME ...]``.
It prints a Markdown table; use it to tune the defaults of ``SkeletonOptions`` for all models at
once, never per model.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
import warnings

import numpy as np
from scipy.spatial import cKDTree

import forcerig
from forcerig.core.options import SkeletonOptions
from forcerig.pipeline import skeletonize

RIGGED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "rigged")


def local_diameter(field, points: np.ndarray) -> np.ndarray:
    """Twice the shortest surface distance at the interior voxel nearest each input point."""
    model = field.model
    unit = model.to_unit(points)
    nearest = cKDTree(field.grid.centers).query(unit)[1]
    return 2.0 * model.length_to_input(np.asarray(field.shortest)[nearest])


def evaluate(name: str, directory: str, options: SkeletonOptions, voxel_size: float) -> dict:
    with open(os.path.join(directory, f"{name}.joints.json"), encoding="utf-8") as handle:
        reference = json.load(handle)
    deforming = np.asarray(reference["deforming"], dtype=bool)
    artist = np.asarray(reference["positions"], dtype=np.float64)[deforming]
    clock = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        field = forcerig.force_field(os.path.join(directory, f"{name}.bind.obj"),
                                     voxel_size=voxel_size)
    skeleton = skeletonize(field, options)
    seconds = time.perf_counter() - clock
    ours = skeleton.positions
    vertices = field.model.input_vertices
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    to_ours, _ = cKDTree(ours).query(artist)
    to_artist, _ = cKDTree(artist).query(ours)
    recall = float(np.mean(to_ours <= local_diameter(field, artist)))
    precision = float(np.mean(to_artist <= local_diameter(field, ours)))
    degree = np.bincount(skeleton.edges.ravel(), minlength=skeleton.n_joints)
    artist_parents = np.asarray(reference.get("deform_parents", reference["parents"]))
    kept = np.flatnonzero(deforming)
    has_child = np.isin(kept, artist_parents[kept])
    return {
        "name": name,
        "ours": skeleton.n_joints,
        "artist": int(deforming.sum()),
        "ratio": skeleton.n_joints / max(1, int(deforming.sum())),
        "a->o": float(to_ours.mean()) / diagonal,
        "o->a": float(to_artist.mean()) / diagonal,
        "prec": precision,
        "rec": recall,
        "leaves": int((degree == 1).sum()),
        "artist leaves": int((~has_child).sum()),
        "loops": int(len(skeleton.edges) - skeleton.n_joints + 1),
        "seconds": seconds,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="models to run (default: all)")
    parser.add_argument("--data", default=RIGGED, help="folder laid out like shared/data/rigged")
    parser.add_argument("--method", choices=("forcerig", "paper"), default="forcerig")
    parser.add_argument("--voxel-size", type=float, default=1.0 / 64.0)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a SkeletonOptions field (for tuning all models at once)")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.data):
        print(f"no data folder at {args.data}", file=sys.stderr)
        return 1
    overrides = {}
    for item in args.set:
        key, value = item.split("=", 1)
        overrides[key] = type(getattr(SkeletonOptions(), key))(
            value if not value.lower() in ("true", "false") else value.lower() == "true")
    options = SkeletonOptions(method=args.method, **overrides)
    names = args.names or sorted(os.path.basename(p)[:-len(".joints.json")]
                                 for p in glob.glob(os.path.join(args.data, "*.joints.json")))
    rows = [evaluate(name, args.data, options, args.voxel_size) for name in names]
    columns = ["name", "ours", "artist", "ratio", "a->o", "o->a", "prec", "rec", "leaves",
               "artist leaves", "loops", "seconds"]
    print(f"method={args.method} voxel_size={args.voxel_size:.4g} {overrides or ''}\n")
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for row in rows:
        print("| " + " | ".join(_fmt(row[c]) for c in columns) + " |")
    for label, reduce in (("mean", np.mean), ("median", np.median)):
        cells = [label] + [_fmt(float(reduce([r[c] for r in rows]))) for c in columns[1:]]
        print("| " + " | ".join(cells) + " |")
    return 0


def _fmt(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"


if __name__ == "__main__":
    sys.exit(main())
