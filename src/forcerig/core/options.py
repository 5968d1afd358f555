"""The options of the whole pipeline, :class:`RigOptions`, and :func:`make_options`, which builds
them from keywords.

This module imports no stage: every default comes from :mod:`forcerig.core.defaults`, so the result
types (:mod:`forcerig.core.results`) and the command line can use the options without loading the
numerical code.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .defaults import (BINDINGS, DEFAULT_BACKEND, DEFAULT_BINDING, DEFAULT_DIRECTIONS,
                       DEFAULT_JOINTS_PER_VERTEX, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                       DEFAULT_METHOD, DEFAULT_N_RAYS, DEFAULT_OCTREE_LEVEL, DEFAULT_VOXEL_SIZE,
                       DIRECTION_SETS, MAX_REFINEMENTS, METHODS, N_RAYS_RANGE,
                       OCTREE_LEVEL_RANGE, PAPER_BINDING, RAY_BACKENDS)
from .errors import OptionError
from ..skeleton.options import SkeletonOptions


def parse_memory_limit(value) -> int:
    """``memory_limit`` in bytes, from a number of bytes or a string such as ``"4GiB"``,
    ``"500MB"``, ``"8G"`` (K, M, G, T: powers of 1024 with or without ``i``; ``KB``, ``MB``...:
    powers of 1000).

    Raises
    ------
    OptionError
        For anything else, or a value that is not positive.
    """
    import re

    if isinstance(value, bool):
        value = None
    if isinstance(value, (int, float, np.integer, np.floating)) and np.isfinite(value) \
            and value > 0:
        return int(value)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*"
                             r"([kKmMgGtT]?)(i?)([bB]?)\s*", value)
        if match:
            number, prefix, binary, byte = match.groups()
            power = "kmgt".find(prefix.lower()) + 1 if prefix else 0
            base = 1000 if (byte and not binary and prefix) else 1024
            amount = float(number) * base ** power
            if amount >= 1:
                return int(amount)
    raise OptionError(f"memory_limit must be a number of bytes or a size such as '4GiB', "
                      f"'500MB', got {value!r}")


@dataclass(frozen=True)
class RigOptions:
    """Every option of the pipeline, with its default.

    Attributes
    ----------
    voxel_size : float
        The paper's *Voxel-Size* (§3.1), a fraction of the unit cube.
    octree_level : int
        The paper's *Octree-Level* (§3.2), used by the ``octree`` ray backend.
    max_refinement : int
        Where the grid misses thin parts, voxelise them again up to this many times finer in
        local grids (the paper's multi-resolution future work, §5; :mod:`forcerig.voxels.refine`):
        1 (off), 2, 4, 8 or 16. With ``method="paper"`` the default is 1.
    n_rays : int
        About how many ray directions per interior point (§3.1).
    directions : str
        The direction set: ``lattice`` (integer steps of the voxel grid, whose rays the points
        along one grid line share) or ``fibonacci`` (exactly ``n_rays``, every point casting
        all); see :func:`forcerig.field.directions.ray_directions`.
    backend : str
        Ray backend: ``auto``, ``embree`` or ``octree``.
    method : str
        ``forcerig`` (default: the paper plus the improvements) or ``paper`` (the plain pipeline).
    binding : str
        Skin binding (§3.4): ``rigid``, ``smooth`` (the paper's) or a variant named
        ``WEIGHTING-DISTANCE-TARGET`` (see :func:`forcerig.binding.skinning.bind`). With
        ``method="paper"`` the default is the paper's ``smooth``.
    joints_per_vertex : int
        S, the number of joints each vertex is bound to (§3.4).
    skeleton : SkeletonOptions
        Options of the skeleton stages (§3.3).
    memory_limit : int or str
        Memory budget of the run in bytes, or a size such as ``"4GiB"`` (default 2 GiB): a
        voxel size whose estimated peak (:func:`forcerig.core.memory.estimate_memory`) exceeds
        it is refused before the work, naming the smallest voxel size that fits.

    Raises
    ------
    OptionError
        At construction, for any field outside its range (the one the stage that uses it
        accepts), naming the field (``OptionError.option``) and what was received.
    """

    voxel_size: float = DEFAULT_VOXEL_SIZE
    octree_level: int = DEFAULT_OCTREE_LEVEL
    max_refinement: int = DEFAULT_MAX_REFINEMENT
    n_rays: int = DEFAULT_N_RAYS
    directions: str = DEFAULT_DIRECTIONS
    backend: str = DEFAULT_BACKEND
    method: str = DEFAULT_METHOD
    binding: str = DEFAULT_BINDING
    joints_per_vertex: int = DEFAULT_JOINTS_PER_VERTEX
    skeleton: SkeletonOptions = dataclasses.field(default_factory=SkeletonOptions)
    memory_limit: int | str = DEFAULT_MEMORY_LIMIT

    def __post_init__(self):
        # Every option is checked here, once, before any work: a bad value found by the stage
        # that uses it would cost the user the stages before it.
        _check_number("voxel_size", self.voxel_size, low=0.0, high=1.0, open_low=True,
                      open_high=True, meaning="a fraction of the unit cube")
        _check_integer("octree_level", self.octree_level, *OCTREE_LEVEL_RANGE)
        _check_integer("n_rays", self.n_rays, *N_RAYS_RANGE)
        _check_choice("directions", self.directions, DIRECTION_SETS)
        _check_choice("backend", self.backend, RAY_BACKENDS)
        _check_choice("method", self.method, METHODS)
        _check_choice("binding", self.binding, BINDINGS)
        _check_integer("joints_per_vertex", self.joints_per_vertex, 1, None)
        parse_memory_limit(self.memory_limit)
        if not _is_integer(self.max_refinement) or self.max_refinement not in MAX_REFINEMENTS:
            _refuse("max_refinement", f"must be 1 (off), 2, 4, 8 or 16, got {self.max_refinement!r}")
        if not isinstance(self.skeleton, SkeletonOptions):
            _refuse("skeleton", f"must be a SkeletonOptions, got {type(self.skeleton).__name__}")


def _refuse(option: str, problem: str):
    raise OptionError(f"{option} {problem}", option=option, problem=problem)


def _is_integer(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_integer(option: str, value, low: int, high: int | None) -> None:
    if not _is_integer(value) or value < low or (high is not None and value > high):
        span = f"in [{low}, {high}]" if high is not None else f">= {low}"
        _refuse(option, f"must be an integer {span}, got {value!r}")


def _check_number(option: str, value, *, low: float, high: float, open_low: bool,
                  open_high: bool, meaning: str) -> None:
    number = (isinstance(value, (int, float, np.integer, np.floating))
              and not isinstance(value, (bool, np.bool_)))
    inside = number and math.isfinite(value) and (
        (value > low if open_low else value >= low) and (value < high if open_high else value <= high))
    if not inside:
        span = f"{'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
        _refuse(option, f"must be a number in {span} ({meaning}), got {value!r}")


def _check_choice(option: str, value, choices) -> None:
    if not isinstance(value, str) or value not in choices:
        _refuse(option, f"must be one of {', '.join(choices)}, got {value!r}")


def make_options(options: RigOptions | None = None, **overrides) -> RigOptions:
    """Build :class:`RigOptions` from an optional base and keyword overrides.

    A keyword may name a field of :class:`RigOptions` or of :class:`SkeletonOptions`; anything
    else is an :class:`OptionError` listing the valid names.
    """
    options = options or RigOptions()
    rig_fields = {f.name for f in dataclasses.fields(RigOptions)} - {"skeleton"}
    skeleton_fields = {f.name for f in dataclasses.fields(SkeletonOptions)}
    unknown = sorted(set(overrides) - rig_fields - skeleton_fields)
    if unknown:
        raise OptionError(
            f"unknown option {unknown[0]!r}; valid options are "
            f"{', '.join(sorted(rig_fields | skeleton_fields))}"
        )
    if "memory_limit" in overrides:
        overrides = dict(overrides, memory_limit=parse_memory_limit(overrides["memory_limit"]))
    skeleton_overrides = {k: v for k, v in overrides.items() if k in skeleton_fields}
    rig_overrides = {k: v for k, v in overrides.items() if k in rig_fields}
    skeleton = options.skeleton
    if "method" in rig_overrides:
        method = rig_overrides["method"]
        _check_choice("method", method, METHODS)
        skeleton_overrides.setdefault("method", method)
        if method == "paper":
            # The paper's binding: S nearest joints by straight-line distance (§3.4), and its
            # one fixed voxel size (the refinement is its future work, §5).
            rig_overrides.setdefault("binding", PAPER_BINDING)
            rig_overrides.setdefault("max_refinement", 1)
    if skeleton_overrides:
        skeleton = dataclasses.replace(skeleton, **skeleton_overrides)
    return dataclasses.replace(options, skeleton=skeleton, **rig_overrides)
