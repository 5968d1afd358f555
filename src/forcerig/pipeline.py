"""The whole pipeline, in the paper's order: ``rig(mesh) -> Rig``, each stage called by name
(the module is named ``pipeline`` so that ``forcerig.rig`` stays the function).

``Rig`` lives with the other result types in :mod:`forcerig.core.results`, ``RigOptions`` and
``make_options`` in :mod:`forcerig.core.options`; both are importable from here too.
"""

from __future__ import annotations

import dataclasses

from .core.defaults import DEFAULT_VOXEL_SIZE, MIN_USABLE_JOINTS
from .field.directions import ray_directions
from .field.force import (cast_rays, force_field, ray_scene, refine_thin_parts,
                          voxelize_interior)
from .core.memory import check_memory
from .io.model import load
from .core.options import RigOptions, make_options
from .voxels.refine import binding_grid
from .core.results import ForceField, Rig
from .skeleton.steps import (clean_up_chains, finish_skeleton, group_joints, joint_candidates,
                             link_candidates, place_joints, skeletonize, thin_interior)
from .binding.skinning import bind
from .core.timing import StageClock

__all__ = ["Rig", "RigOptions", "make_options", "rig", "field_with", "skeleton_with",
           "is_usable", "check_usable", "suggest_voxel_size"]


def rig(mesh, *, options: RigOptions | None = None, progress=None,
        allow_single_joint: bool = False, **overrides) -> Rig:
    """Rig a mesh: skeleton, skin weights, ready to pose and export.

    The stages, in the paper's order, each a function of its own:

    1. load the mesh and normalise it into the unit cube (§3; :func:`forcerig.io.model.load`);
    2. voxelise it at *Voxel-Size* and find the interior voxel centres (§3.1;
       :func:`forcerig.field.force.voxelize_interior`);
    3. spread about 100 ray directions over the sphere, weighted by their share of it (§3.1;
       :func:`forcerig.field.directions.ray_directions`);
    4. build the ray scene: the octree of §3.2 at *Octree-Level*, or Embree
       (:func:`forcerig.field.force.ray_scene`);
    5. cast the rays and sum the repulsive force at every interior point (§3.1;
       :func:`forcerig.field.force.cast_rays`);
    6. refine the thin parts: where the grid misses them, their force on finer local grids
       (the paper's multi-resolution future work, §5; :func:`forcerig.field.force.refine_thin_parts`);
    7. take the 26-neighbour force minima as joint candidates (§3.3;
       :func:`forcerig.skeleton.joint_candidates`);
    8. thin the interior from high force to low under the two rules (§3.3;
       :func:`forcerig.skeleton.thin_interior`);
    9. add branch points and connect the candidates by breadth-first search (§3.3;
       :func:`forcerig.skeleton.link_candidates`);
    10. group candidates by their distance to the surface and keep one joint a group (§3.3;
        :func:`forcerig.skeleton.group_joints`);
    11. clean up the joint graph's chains for animation: loops, spurs, sheets, junctions
        (:func:`forcerig.skeleton.clean_up_chains`);
    12. place joints along the chains: limb roots, narrowings, bends, spacing
        (:func:`forcerig.skeleton.place_joints`);
    13. merge close joints, extend limb ends, make it symmetric and root it into a hierarchy
        (:func:`forcerig.skeleton.finish_skeleton`);
    14. bind the skin vertices to the joints (§3.4; :func:`forcerig.binding.skinning.bind`).

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, trimesh.Scene, (vertices, faces) or Model
    options : RigOptions, optional
        All options at once; keywords override single fields.
    progress : callable, optional
        ``progress(stage, done, total)`` is called as stages advance: ``load``, ``voxelize``,
        ``scene``, ``rays``, ``skeleton`` (stages 7-13), ``bind``.
    allow_single_joint : bool
        Return a rig whose skeleton has a single joint (nothing to pose) instead of raising
        :class:`~forcerig.core.errors.UnusableRigError`.
    **overrides
        Any field of :class:`RigOptions` or :class:`SkeletonOptions`, e.g. ``voxel_size=0.01``.

    Returns
    -------
    Rig
        Its ``timings`` hold the seconds of ``load``, ``voxelize``, ``scene``, ``rays``,
        ``refine`` (when ``max_refinement`` > 1), ``skeleton`` and ``bind``.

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
    options = make_options(options, **overrides)
    clock = StageClock(progress)
    with clock("load"):
        model = load(mesh)                                                         # 1
    with clock("voxelize"):
        grid = voxelize_interior(model, options.voxel_size, options.memory_limit,  # 2
                                 warn=options.max_refinement == 1)
    rays = ray_directions(options.directions, options.n_rays)                      # 3
    with clock("scene"):
        scene = ray_scene(model, grid, backend=options.backend,                    # 4
                          octree_level=options.octree_level)
    with clock("rays", reports_progress=True):
        field = cast_rays(model, grid, rays, scene, progress=progress)             # 5
    if options.max_refinement > 1:
        with clock("refine", report=False):
            field = refine_thin_parts(field, scene, rays, options.max_refinement,  # 6
                                      clock=clock)
    field = dataclasses.replace(field, timings=dict(clock.timings))

    settings = options.skeleton
    with clock("skeleton"):
        minima = joint_candidates(field)                                           # 7
        thinned = thin_interior(field, minima, settings)                           # 8
        links = link_candidates(field, thinned, minima, settings)                  # 9
        joints = group_joints(field, thinned, links, settings)                     # 10
        chains = clean_up_chains(field, thinned, joints, settings)                 # 11
        placed = place_joints(field, chains, settings)                             # 12
        skeleton = finish_skeleton(field, chains, placed, settings)                # 13

    # Thin parts refined on finer grids (§5) carry the binding's paths along them.
    walked = binding_grid(field.grid, field.refined)
    # The binding's tables grow with the joints, known now.
    check_memory(model, walked.voxel_size, options.memory_limit, interior=walked.n_interior,
                 joints=skeleton.n_joints)
    with clock("bind"):
        binding = bind(model, skeleton, method=options.binding,                    # 14
                       joints_per_vertex=options.joints_per_vertex, grid=walked)
    result = Rig(model=model, skeleton=skeleton, binding=binding, options=options,
                 field=field, timings=clock.timings)
    if not allow_single_joint:
        check_usable(result, progress=progress, flag="allow_single_joint=True")
    return result


def field_with(mesh, options: RigOptions, progress=None) -> ForceField:
    """Stages 1-6 of :func:`rig` (paper §3.1-3.2, §5) with the field options of ``options``,
    by :func:`forcerig.field.force.force_field`: the one place those options are handed to it."""
    return force_field(mesh, voxel_size=options.voxel_size, octree_level=options.octree_level,
                       n_rays=options.n_rays, directions=options.directions,
                       backend=options.backend, max_refinement=options.max_refinement,
                       progress=progress, memory_limit=options.memory_limit)


def skeleton_with(mesh, options: RigOptions, progress=None) -> Rig:
    """Stages 1-13 of :func:`rig`: the force field (:func:`field_with`) and the skeleton
    (:func:`forcerig.skeleton.skeletonize`), timed and reported as :func:`rig` does, with no
    binding and no usability check (see :func:`check_usable`).

    Returns
    -------
    Rig
        With ``binding`` None; ``timings`` as :func:`rig`'s, without ``bind``.
    """
    field = field_with(mesh, options, progress)
    clock = StageClock(progress)
    with clock("skeleton"):
        skeleton = skeletonize(field, options.skeleton)
    return Rig(model=field.model, skeleton=skeleton, binding=None, options=options,
               field=field, timings=dict(field.timings, **clock.timings))


def is_usable(skeleton) -> bool:
    """Whether a skeleton can animate anything: at least :data:`MIN_USABLE_JOINTS` joints (a
    single joint has no bone to pose, and every vertex follows it rigidly)."""
    return skeleton.n_joints >= MIN_USABLE_JOINTS


def check_usable(result, *, progress=None, flag: str = "allow_single_joint=True",
                 voxel_flag: str = "voxel_size") -> None:
    """Raise :class:`~forcerig.core.errors.UnusableRigError` when a rig's skeleton is not usable.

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
    from .core.errors import UnusableRigError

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
    given voxel size and the default (:data:`~forcerig.core.defaults.DEFAULT_VOXEL_SIZE`), so it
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
    from .core.errors import ForcerigError, InputError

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
