"""The whole pipeline, in the paper's order: ``rig(mesh) -> Rig`` (the module is named
``pipeline`` so that ``forcerig.rig`` stays the function; ``Rig`` and ``RigOptions`` live here)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .defaults import DEFAULT_MAX_REFINEMENT
from .directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS
from .force import ForceField
from .model import Model
from .rays import DEFAULT_OCTREE_LEVEL
from .skeleton import Skeleton, SkeletonOptions
from .skinning import DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX, Binding
from .voxelize import DEFAULT_VOXEL_SIZE


#: ``forcerig``: the paper's pipeline with the fixes real meshes need; ``paper``: the literal one.
METHODS = ("forcerig", "paper")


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
    """

    voxel_size: float = DEFAULT_VOXEL_SIZE
    octree_level: int = DEFAULT_OCTREE_LEVEL
    max_refinement: int = DEFAULT_MAX_REFINEMENT
    n_rays: int = DEFAULT_N_RAYS
    directions: str = DEFAULT_DIRECTIONS
    backend: str = "auto"
    method: str = "forcerig"
    binding: str = DEFAULT_BINDING
    joints_per_vertex: int = DEFAULT_JOINTS_PER_VERTEX
    skeleton: SkeletonOptions = dataclasses.field(default_factory=SkeletonOptions)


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
    skeleton_overrides = {k: v for k, v in overrides.items() if k in skeleton_fields}
    rig_overrides = {k: v for k, v in overrides.items() if k in rig_fields}
    skeleton = options.skeleton
    if "method" in rig_overrides:
        method = rig_overrides["method"]
        if method not in METHODS:
            raise OptionError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        skeleton_overrides.setdefault("method", method)
        if method == "paper":
            # The paper's binding: S nearest joints by straight-line distance (§3.4), and its
            # one fixed voxel size (the refinement is its future work, §5).
            rig_overrides.setdefault("binding", "smooth")
            rig_overrides.setdefault("max_refinement", 1)
    if skeleton_overrides:
        skeleton = dataclasses.replace(skeleton, **skeleton_overrides)
    return dataclasses.replace(options, skeleton=skeleton, **rig_overrides)


def rig(mesh, *, options: RigOptions | None = None, progress=None, **overrides) -> Rig:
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
        ``progress(stage, done, total)`` is called as stages advance.
    **overrides
        Any field of :class:`RigOptions` or :class:`SkeletonOptions`, e.g. ``voxel_size=0.01``.

    Returns
    -------
    Rig

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003.
    """
    import time

    from .force import force_field
    from .skeleton import skeletonize
    from .skinning import bind

    options = make_options(options, **overrides)
    report = progress or (lambda stage, done, total: None)

    field = force_field(mesh, voxel_size=options.voxel_size, octree_level=options.octree_level,
                        n_rays=options.n_rays, directions=options.directions,
                        backend=options.backend, max_refinement=options.max_refinement,
                        progress=progress)
    timings = dict(field.timings)
    report("skeleton", 0, 1)
    clock = time.perf_counter()
    skeleton = skeletonize(field, options.skeleton)
    timings["skeleton"] = time.perf_counter() - clock
    report("skeleton", 1, 1)

    report("bind", 0, 1)
    clock = time.perf_counter()
    binding = bind(field.model, skeleton, method=options.binding,
                   joints_per_vertex=options.joints_per_vertex, grid=field.grid)
    timings["bind"] = time.perf_counter() - clock
    report("bind", 1, 1)
    return Rig(model=field.model, skeleton=skeleton, binding=binding, options=options,
               field=field, timings=timings)
