"""The rules of the ablation on the 19 classic unrigged meshes of ``../shared/data/meshes``.

    python benchmarks/ablation_meshes.py NAME=VALUE ...   # e.g. spur_ratio=0 FOLD_LOOPS=0
    python benchmarks/ablation_meshes.py --picture spot.obj LIMB_PROTRUSION=0
        # also draws spot's skeletons, defaults and changed, into
        # benchmarks/quality/ablation_spot_limb_protrusion.png

Each mesh's force field is computed once at ``forcerig.rig``'s defaults; then the skeleton is built at the defaults and with each given option
changed (one at a time: a lower-case name is an option of ``SkeletonOptions``, an upper-case
one a constant of the rules, set on :mod:`forcerig.skeleton.steps` as
``benchmarks/ablation.py`` does), and every mesh whose skeleton changes is listed with its joint count,
loops (edges minus joints plus parts) and the bones-outside warning, defaults -> changed.
There is no artist's rig to score against, so this says what a rule does, not whether it helps.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
MESHES = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "meshes"))


def field_of(name: str):
    """The force field of one mesh at the rig defaults."""
    from forcerig.field.force import force_field
    from forcerig.io.model import load
    from forcerig.pipeline import make_options

    o = make_options()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        field = force_field(load(os.path.join(MESHES, name)), voxel_size=o.voxel_size,
                            octree_level=o.octree_level, n_rays=o.n_rays,
                            directions=o.directions, backend=o.backend,
                            max_refinement=o.max_refinement)
    return field


def describe(field, options, constant=None) -> tuple:
    """``(skeleton, joints, loops, outside warning or "")``, with ``constant`` (a name and a
    value) set on :mod:`forcerig.skeleton.steps` meanwhile."""
    from forcerig.skeleton import skeletonize, steps

    saved = None
    if constant is not None:
        saved = (constant[0], getattr(steps, constant[0]))
        setattr(steps, *constant)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            skeleton = skeletonize(field, options)
    finally:
        if saved is not None:
            setattr(steps, *saved)
    outside = [str(w.message).split(": ", 1)[-1].split(" run outside")[0]
               for w in caught if "outside" in str(w.message)]
    n = skeleton.n_joints
    loops = len(skeleton.edges) - n + 1
    return skeleton, n, loops, (outside[0] if outside else "")


def parse(text: str):
    name, value = text.split("=", 1)
    for kind in (int, float):
        try:
            return name, kind(value)
        except ValueError:
            pass
    return name, {"True": True, "False": False}.get(value, value)


def picture(mesh: str, field, option: str, value, ref, changed) -> str:
    """Both skeletons over the mesh, into ``benchmarks/quality/ablation_MESH_OPTION.png``."""
    from forcerig.render import render_rig

    stem = os.path.splitext(mesh)[0]
    path = os.path.join(HERE, "quality", f"ablation_{stem}_{option.lower()}.png")
    model = field.model
    # Y-up OBJs, Z-up PLY and OFF scans (checked on spot.obj and airplane.ply).
    up = "y" if mesh.endswith(".obj") else "z"
    render_rig(path, np.asarray(model.input_vertices), np.asarray(model.input_faces),
               [(ref, "tab:blue", f"defaults ({ref.n_joints} joints)"),
                (changed, "tab:red", f"{option}={value} ({changed.n_joints} joints)")],
               up=up, title=f"{mesh}: {option}={value}")
    return path


def main(argv=None) -> int:
    from forcerig.skeleton import SkeletonOptions

    args = list(argv if argv is not None else sys.argv[1:])
    drawn = None
    if args[:1] == ["--picture"]:
        drawn, args = args[1], args[2:]
    changes = [parse(a) for a in args]
    if not os.path.isdir(MESHES):
        print(f"no meshes at {MESHES}", file=sys.stderr)
        return 1
    names = [drawn] if drawn else sorted(os.listdir(MESHES))
    base = SkeletonOptions()
    found = {c: [] for c in changes}
    for name in names:
        field = field_of(name)
        ref, n, loops, out = describe(field, base)
        print(f"{name}: {n} joints, {loops} loops{', outside ' + out if out else ''}",
              file=sys.stderr, flush=True)
        for option, value in changes:
            if option.isupper():
                s, m, l2, o2 = describe(field, base, (option, value))
            else:
                s, m, l2, o2 = describe(field, dataclasses.replace(base, **{option: value}))
            if (s.positions.shape != ref.positions.shape
                    or not np.array_equal(s.positions, ref.positions)
                    or not np.array_equal(s.parents, ref.parents)):
                found[(option, value)].append(
                    f"{name} {n}->{m} joints, {loops}->{l2} loops"
                    + (f", outside {out or 0}->{o2 or 0}" if out or o2 else ""))
            if drawn:
                print(picture(name, field, option, value, ref, s), file=sys.stderr)
    for (option, value), rows in found.items():
        print(f"{option}={value}: " + ("; ".join(rows) if rows else "no mesh changes"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
