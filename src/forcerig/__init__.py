"""forcerig: animation skeletons and skinned rigs from triangle meshes.

Implements Liu, Wu, Ma, Liang and Ouhyoung, *Automatic Animation Skeleton Construction Using
Repulsive Force Field* (Pacific Graphics 2003), and goes beyond it where real meshes need it.

The public API::

    rig(mesh, **options) -> Rig                 the whole pipeline, stages 1-14
    load(mesh) -> Model                         stage 1 (§3)
    force_field(mesh, ...) -> ForceField        stages 1-6 (§3.1-3.2, §5)
    skeletonize(field, options) -> Skeleton     stages 7-13 (§3.3)
    bind(model, skeleton, ...) -> Binding       stage 14 (§3.4)
    pose(rig, rotations) -> vertices            forward kinematics + skinning (§3.4)
    export.write(rig, path)                     .glb, skeleton .json, RigNet .txt, .fbx
    rig_many(paths, out_dir, ...) -> BatchRun   many models in parallel, with a manifest

Each stage is a function of its own (see :func:`forcerig.rig` for the list); the result types
live in :mod:`forcerig.core.results`, which imports no stage. Submodules are imported on first use,
so ``import forcerig`` (and the command line's start-up) stays fast.
"""

from __future__ import annotations

import importlib

from .core.errors import (ForcerigError, InputError, MissingDependencyError, OptionError,
                          OutputError, UnusableRigError)

__version__ = "0.1.0"

_LAZY = {
    "load": ("io.model", "load"),
    "Model": ("core.results", "Model"),
    "force_field": ("field.force", "force_field"),
    "ForceField": ("core.results", "ForceField"),
    "voxelize": ("voxels.voxelize", "voxelize"),
    "Grid": ("core.results", "Grid"),
    "skeletonize": ("skeleton", "skeletonize"),
    "Skeleton": ("core.results", "Skeleton"),
    "SkeletonOptions": ("skeleton", "SkeletonOptions"),
    "bind": ("binding.skinning", "bind"),
    "Binding": ("core.results", "Binding"),
    "pose": ("motion.posing", "pose"),
    "rig": ("pipeline", "rig"),
    "Rig": ("core.results", "Rig"),
    "RigOptions": ("core.options", "RigOptions"),
    "make_options": ("core.options", "make_options"),
    "rig_many": ("batch", "rig_many"),
}

_SUBMODULES = {"core", "io", "geometry", "voxels", "field", "skeleton", "body", "binding", "motion",
               "export", "pipeline", "cli", "batch", "viewer", "render", "evaluate", "data"}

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
