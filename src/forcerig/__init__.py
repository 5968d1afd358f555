"""forcerig: animation skeletons and skinned rigs from triangle meshes.

Implements Liu, Wu, Ma, Liang and Ouhyoung, *Automatic Animation Skeleton Construction Using
Repulsive Force Field* (Pacific Graphics 2003), and goes beyond it where real meshes need it.

The public API::

    rig(mesh, **options) -> Rig                 the whole pipeline
    load(mesh) -> Model                         stage 1 (§3)
    force_field(mesh, ...) -> ForceField        stages 1-5 (§3.1-3.2)
    skeletonize(field, options) -> Skeleton     stages 6-10 (§3.3)
    bind(model, skeleton, ...) -> Binding       stage 11 (§3.4)
    pose(rig, rotations) -> vertices            forward kinematics + skinning (§3.4)
    export.write(rig, path)                     .glb, skeleton .json, RigNet .txt, .fbx
    rig_many(paths, out_dir, ...) -> BatchRun   many models in parallel, with a manifest

Submodules are imported on first use, so ``import forcerig`` (and the command line's start-up)
stays fast.
"""

from __future__ import annotations

import importlib

from .errors import (ForcerigError, InputError, MissingDependencyError, OptionError, OutputError,
                     UnusableRigError)

__version__ = "0.1.0"

_LAZY = {
    "load": ("model", "load"),
    "Model": ("model", "Model"),
    "force_field": ("force", "force_field"),
    "ForceField": ("force", "ForceField"),
    "voxelize": ("voxelize", "voxelize"),
    "Grid": ("voxelize", "Grid"),
    "skeletonize": ("skeleton", "skeletonize"),
    "Skeleton": ("skeleton", "Skeleton"),
    "SkeletonOptions": ("skeleton", "SkeletonOptions"),
    "bind": ("skinning", "bind"),
    "Binding": ("skinning", "Binding"),
    "pose": ("posing", "pose"),
    "rig": ("pipeline", "rig"),
    "Rig": ("pipeline", "Rig"),
    "RigOptions": ("pipeline", "RigOptions"),
    "make_options": ("pipeline", "make_options"),
    "rig_many": ("batch", "rig_many"),
}

_SUBMODULES = {"batch", "export", "evaluate", "render", "rays", "posing", "skinning", "skeleton",
               "thinning", "candidates", "voxelize", "force", "model", "directions", "reference"}

__all__ = sorted(
    ["ForcerigError", "InputError", "MissingDependencyError", "OptionError", "OutputError",
     "UnusableRigError", "__version__"]
    + list(_LAZY)
)


def __getattr__(name: str):
    if name in _LAZY:
        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(f".{module}", __name__), attribute)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'forcerig' has no attribute {name!r}")


def __dir__():
    return __all__
