"""The whole pipeline, in the paper's order: ``rig(mesh) -> Rig`` (the module is named
``pipeline`` so that ``forcerig.rig`` stays the function; ``Rig`` and ``RigOptions`` live here)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .defaults import (BINDINGS, DEFAULT_BACKEND, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                       DEFAULT_METHOD, DEFAULT_VOXEL_SIZE, DIRECTION_SETS, MAX_REFINEMENTS,
                       METHODS, MIN_USABLE_JOINTS, N_RAYS_RANGE, OCTREE_LEVEL_RANGE, RAY_BACKENDS)
from .directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS
from .force import ForceField
from .model import Model
from .rays import DEFAULT_OCTREE_LEVEL
from .skeleton import Skeleton, SkeletonOptions
from .skinning import DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX, Binding
from .memory import check_memory, parse_memory_limit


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
        local grids (the paper's multi-resolution future work, §5; :mod:`forcerig.refine`):
        1 (off), 2, 4, 8 or 16. With ``method="paper"`` the default is 1.
    n_rays : int
        About how many ray directions per interior point (§3.1).
    directions : str
        The direction set: ``lattice`` (integer steps of the voxel grid, whose rays the points
        along one grid line share) or ``fibonacci`` (exactly ``n_rays``, every point casting
        all); see :func:`forcerig.directions.ray_directions`.
    backend : str
        Ray backend: ``auto``, ``embree`` or ``octree``.
    method : str
        ``forcerig`` (default: the paper plus the improvements) or ``paper`` (the plain pipeline).
    binding : str
        Skin binding (§3.4): ``rigid``, ``smooth`` (the paper's) or a variant named
        ``WEIGHTING-DISTANCE-TARGET`` (see :func:`forcerig.skinning.bind`). With
        ``method="paper"`` the default is the paper's ``smooth``.
    joints_per_vertex : int
        S, the number of joints each vertex is bound to (§3.4).
    skeleton : SkeletonOptions
        Options of the skeleton stages (§3.3).
    memory_limit : int or str
        Memory budget of the run in bytes, or a size such as ``"4GiB"`` (default 2 GiB): a
        voxel size whose estimated peak (:func:`forcerig.memory.estimate_memory`) exceeds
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
    from .errors import OptionError

    raise OptionError(f"{option} {problem}", option=option, problem=problem)


def _is_integer(value) -> bool:
    import numpy as np

    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_integer(option: str, value, low: int, high: int | None) -> None:
    if not _is_integer(value) or value < low or (high is not None and value > high):
        span = f"in [{low}, {high}]" if high is not None else f">= {low}"
        _refuse(option, f"must be an integer {span}, got {value!r}")


def _check_number(option: str, value, *, low: float, high: float, open_low: bool,
                  open_high: bool, meaning: str) -> None:
    import math

    import numpy as np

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


@dataclass(frozen=True, eq=False)
class Rig:
    """A skinned model: the mesh, its skeleton and the skin weights.

    Attributes
    ----------
    model : Model
        The input mesh (``input_vertices``/``input_faces`` in the input's frame and order).
    skeleton : Skeleton
        Joints in the input's coordinates.
    binding : Binding
        Weights per input vertex.
    options : RigOptions
        The options that made it.
    field : ForceField or None
        The force field it was built from (None for a rig read from a file).
    timings : dict of str to float
        Seconds per stage.
    """

    model: Model
    skeleton: Skeleton
    binding: Binding
    options: RigOptions = dataclasses.field(default_factory=RigOptions)
    field: ForceField | None = None
    timings: dict = dataclasses.field(default_factory=dict)


def make_options(options: RigOptions | None = None, **overrides) -> RigOptions:
    """Build :class:`RigOptions` from an optional base and keyword overrides.

    A keyword may name a field of :class:`RigOptions` or of :class:`SkeletonOptions`; anything
    else is an :class:`OptionError` listing the valid names.
    """
    from .errors import OptionError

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
        from .memory import parse_memory_limit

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
            rig_overrides.setdefault("binding", "smooth")
            rig_overrides.setdefault("max_refinement", 1)
    if skeleton_overrides:
        skeleton = dataclasses.replace(skeleton, **skeleton_overrides)
    return dataclasses.replace(options, skeleton=skeleton, **rig_overrides)


def field_with(mesh, options: RigOptions, progress=None) -> ForceField:
    """Stages 1-5 of :func:`rig` (paper §3.1-3.2) with the field options of ``options``: the
    one place those options are handed to :func:`forcerig.force.force_field`."""
    from .force import force_field

    return force_field(mesh, voxel_size=options.voxel_size, octree_level=options.octree_level,
                       n_rays=options.n_rays, directions=options.directions,
                       backend=options.backend, max_refinement=options.max_refinement,
                       progress=progress, memory_limit=options.memory_limit)


def rig(mesh, *, options: RigOptions | None = None, progress=None,
        allow_single_joint: bool = False, **overrides) -> Rig:
    """Rig a mesh: skeleton, skin weights, ready to pose and export.

    The stages, in the paper's order:

    1. load the mesh and normalise it into the unit cube (§3);
    2. voxelise it at *Voxel-Size* and find the interior voxel centres (§3.1);
    3. spread about 100 ray directions over the sphere, weighted by their share of it (§3.1);
    4. build the ray scene (the octree of §3.2 at *Octree-Level*, or Embree);
    5. cast the rays and sum the repulsive force at every interior point (§3.1);
    6. take the 26-neighbour force minima as joint candidates (§3.3);
    7. thin the interior from high force to low under the two rules (§3.3);
    8. add branch points and connect the candidates by breadth-first search (§3.3);
    9. group candidates by their distance to the surface and keep one joint a group (§3.3);
    10. root the joint graph into a hierarchy and clean it up for animation;
    11. bind the skin vertices to the joints (§3.4).

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, trimesh.Scene, (vertices, faces) or Model
    options : RigOptions, optional
        All options at once; keywords override single fields.
    progress : callable, optional
        ``progress(stage, done, total)`` is called as stages advance: ``load``, ``voxelize``,
        ``scene``, ``rays``, ``skeleton``, ``bind``.
    allow_single_joint : bool
        Return a rig whose skeleton has a single joint (nothing to pose) instead of raising
        :class:`~forcerig.errors.UnusableRigError`.
    **overrides
        Any field of :class:`RigOptions` or :class:`SkeletonOptions`, e.g. ``voxel_size=0.01``.

    Returns
    -------
    Rig

    Raises
    ------
    OptionError
        An option out of range (before any work).
    InputError
        The mesh cannot be read or has no interior at this voxel size.
    UnusableRigError
        The skeleton has fewer than two joints (see :func:`check_usable`); the error carries
        the rig and the voxel size measured to give a usable one.

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003.
    """
    import time

    from .refine import binding_grid
    from .skeleton import skeletonize
    from .skinning import bind

    options = make_options(options, **overrides)
    report = progress or (lambda stage, done, total: None)

    field = field_with(mesh, options, progress)
    timings = dict(field.timings)
    report("skeleton", 0, 1)
    clock = time.perf_counter()
    skeleton = skeletonize(field, options.skeleton)
    timings["skeleton"] = time.perf_counter() - clock
    report("skeleton", 1, 1)

    # Thin parts refined on finer grids (§5) carry the binding's paths along them.
    grid = binding_grid(field.grid, field.refined)
    # The binding's tables grow with the joints, known now.
    check_memory(field.model, grid.voxel_size, options.memory_limit,
                 interior=grid.n_interior, joints=skeleton.n_joints)
    report("bind", 0, 1)
    clock = time.perf_counter()
    binding = bind(field.model, skeleton, method=options.binding,
                   joints_per_vertex=options.joints_per_vertex, grid=grid)
    timings["bind"] = time.perf_counter() - clock
    report("bind", 1, 1)
    result = Rig(model=field.model, skeleton=skeleton, binding=binding, options=options,
                 field=field, timings=timings)
    if not allow_single_joint:
        check_usable(result, progress=progress, flag="allow_single_joint=True")
    return result


def is_usable(skeleton) -> bool:
    """Whether a skeleton can animate anything: at least :data:`MIN_USABLE_JOINTS` joints (a
    single joint has no bone to pose, and every vertex follows it rigidly)."""
    return skeleton.n_joints >= MIN_USABLE_JOINTS


def check_usable(result, *, progress=None, flag: str = "allow_single_joint=True",
                 voxel_flag: str = "voxel_size") -> None:
    """Raise :class:`~forcerig.errors.UnusableRigError` when a rig's skeleton is not usable.

    The error measures what would work: :func:`suggest_voxel_size` runs the force field and
    the skeleton again at finer voxel sizes and names the coarsest that gives a usable
    skeleton, or says that none in the budget does.

    Parameters
    ----------
    result : Rig
        A rig made by :func:`rig` (``result.field`` is needed for the search; a skeleton alone
        can be wrapped as ``Rig(model, skeleton, None, options, field)``).
    progress : callable, optional
        Told about the search as stage ``finer voxels``.
    flag, voxel_flag : str
        How the message names the opt-out and the voxel size (the command line gives its flags).

    Raises
    ------
    UnusableRigError
    """
    from .errors import UnusableRigError

    skeleton = result.skeleton
    if is_usable(skeleton):
        return
    field = result.field
    voxel_size = result.options.voxel_size
    suggested, tried = (None, ())
    if field is not None:
        suggested, tried = suggest_voxel_size(field.model, result.options, progress=progress)
    joints = f"{skeleton.n_joints} joint" + ("s" if skeleton.n_joints != 1 else "")
    head = (f"not a usable rig: the skeleton has {joints} and no bone at voxel size "
            f"{voxel_size:.6g}")
    measured = ", ".join(f"{size:.6g}: {joints}" for size, joints in tried)
    if suggested is not None:
        step = (f"joints measured at finer voxel sizes: {measured}; rerun with {voxel_flag} "
                f"{suggested:.6g} (the coarsest usable one whose limb ends a finer size does "
                "not add to)")
    elif tried:
        step = (f"joints measured at finer voxel sizes: {measured}; none down to "
                f"{tried[-1][0]:.6g} gives a bone, so the shape may have no parts or limbs to "
                f"bend (a smaller {voxel_flag} costs about 8 times the time per halving)")
    else:
        step = f"try a smaller {voxel_flag}"
    raise UnusableRigError(f"{head}; {step}, or give {flag} to write it anyway",
                           getattr(result.model, "source", None), rig=result,
                           suggested_voxel_size=suggested, tried=tried)


def suggest_voxel_size(model, options: RigOptions | None = None, *,
                       progress=None) -> tuple[float | None, tuple]:
    """The coarsest voxel size, finer than ``options.voxel_size``, measured to give a usable
    skeleton of ``model``.

    The voxel size is halved, and the force field and skeleton built again (§3.1-3.3), until
    the skeleton is usable (:func:`is_usable`) and halving once more finds no more limb ends;
    the coarsest usable size seen is the answer when the ladder ends first. Bounded, so that
    the answer is the same on every machine: the ladder stops one halving below both the
    given voxel size and the default (:data:`~forcerig.defaults.DEFAULT_VOXEL_SIZE`), so it
    costs at most about nine times the run at the finer of the two; it stops earlier at the
    first size whose grid does not fit in memory (the voxel-size check refuses it).

    Parameters
    ----------
    model : Model or mesh
    options : RigOptions, optional
    progress : callable, optional
        ``progress("finer voxels", done, total)`` after each size tried.

    Returns
    -------
    suggested : float or None
        None if no size in the ladder gives a usable skeleton.
    tried : tuple of (float, int)
        Each voxel size tried and the number of joints its skeleton has, coarse to fine.
    """
    from .errors import ForcerigError, InputError
    from .skeleton import skeletonize

    options = options or RigOptions()
    finest = min(options.voxel_size, DEFAULT_VOXEL_SIZE) / 2
    ladder = []
    size = options.voxel_size / 2
    while size >= finest * (1 - 1e-9):
        ladder.append(size)
        size /= 2
    report = progress or (lambda stage, done, total: None)
    tried, leaves, usable = [], [], []
    for k, size in enumerate(ladder):
        try:
            field = field_with(model, dataclasses.replace(options, voxel_size=size))
            skeleton = skeletonize(field, options.skeleton)
        except InputError:
            report("finer voxels", k + 1, len(ladder))
            continue  # no interior yet at this size: finer ones may have one
        except ForcerigError:
            break  # the grid no longer fits in memory
        tried.append((size, skeleton.n_joints))
        leaves.append(sum(1 for kids in skeleton.children if not kids))
        report("finer voxels", k + 1, len(ladder))
        if is_usable(skeleton):
            usable.append(len(tried) - 1)
            # Two usable sizes in a row and the finer finds no more limb ends: the coarser
            # one already has every limb the model shows at these sizes.
            if len(usable) >= 2 and usable[-2] == usable[-1] - 1 and leaves[-2] >= leaves[-1]:
                report("finer voxels", len(ladder), len(ladder))
                return tried[-2][0], tuple(tried)
    report("finer voxels", len(ladder), len(ladder))
    if usable:
        return tried[usable[0]][0], tuple(tried)
    return None, tuple(tried)
