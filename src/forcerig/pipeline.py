"""The whole pipeline, in the paper's order: ``rig(mesh) -> Rig``, each stage called by name
(the module is named ``pipeline`` so that ``forcerig.rig`` stays the function).

The order of the stages is written here and nowhere else: :func:`field_with` runs stages 1-6,
:func:`clean_chains` stages 7-11, :func:`skeletonize` stages 7-13 (and, passed down, the
skeletons of the thin parts' finer grids), :func:`know_body` stages 14-16 (issue 19: the body
plan, its joints placed by anatomy, the bones named), :func:`bind_with` stage 17; :func:`rig`
runs all five. The batch runner, the evaluation and the placement training call these, not the stages.

``Rig`` lives with the other result types in :mod:`forcerig.core.results`, ``RigOptions`` and
``make_options`` in :mod:`forcerig.core.options`; both are importable from here too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .binding.skinning import bind
from .body.frames import describe_body
from .body.names import name_bones, naming_of
from .body.placing import place_by_anatomy
from .body.plan import find_body
from .core.defaults import (DEFAULT_BACKEND, DEFAULT_DIRECTIONS, DEFAULT_MAX_REFINEMENT,
                            DEFAULT_MEMORY_LIMIT, DEFAULT_N_RAYS, DEFAULT_OCTREE_LEVEL,
                            DEFAULT_VOXEL_SIZE, MIN_USABLE_JOINTS)
from .core.errors import ForcerigError, InputError, OptionError, UnusableRigError
from .core.options import RigOptions, SkeletonOptions, make_options
from .core.results import Binding, Body, ForceField, Rig, Skeleton
from .core.timing import StageClock
from .field.directions import ray_directions
from .field.force import cast_rays, ray_scene, refine_thin_parts, voxelize_interior
from .io.model import load
from .skeleton.steps import (CleanedChains, clean_up_chains, finish_skeleton, group_joints,
                             joint_candidates, link_candidates, place_joints, thin_interior)
from .voxels.memory import check_memory
from .voxels.refine import binding_grid

__all__ = ["Rig", "RigOptions", "make_options", "rig", "force_field", "field_with", "skeletonize",
           "clean_chains", "know_body", "bind_with", "skeleton_with", "is_usable", "check_usable",
           "suggest_voxel_size"]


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
    14. know the body: up, front and body plan (:func:`forcerig.body.plan.find_body`; options
        ``body``, ``up``, ``front``);
    15. place the plan's joints by anatomy (:func:`forcerig.body.placing.place_by_anatomy`);
    16. name the bones from their roles in the chosen convention, or by chain and side
        without roles (:func:`forcerig.body.names.name_bones`);
    17. bind the skin vertices to the joints (§3.4; :func:`forcerig.binding.skinning.bind`).

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, trimesh.Scene, (vertices, faces) or Model
    options : RigOptions, optional
        All options at once; keywords override single fields.
    progress : callable, optional
        ``progress(stage, done, total)`` is called as stages advance: ``load``, ``voxelize``,
        ``scene``, ``rays``, ``skeleton`` (stages 7-13), ``body`` (14-16), ``bind``.
    allow_single_joint : bool
        Return a rig whose skeleton has a single joint (nothing to pose) instead of raising
        :class:`~forcerig.core.errors.UnusableRigError`.
    **overrides
        Any field of :class:`RigOptions` or :class:`SkeletonOptions`, e.g. ``voxel_size=0.01``.

    Returns
    -------
    Rig
        Its ``timings`` hold the seconds of ``load``, ``voxelize``, ``scene``, ``rays``,
        ``refine`` (when ``max_refinement`` > 1), ``skeleton``, ``body`` and ``bind``; its
        ``body`` the plan, confidence, up and front.

    Raises
    ------
    OptionError
        An option out of range (before any work); a ``body`` plan forced on a mesh whose
        skeleton cannot carry it ("3 limbs found, a humanoid has 4").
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
    field = field_with(mesh, options, progress, clock=clock)                      # 1-6
    with clock("skeleton"):
        skeleton = skeletonize(field, options.skeleton)                           # 7-13
    skeleton, body = know_body(field, skeleton, options, clock=clock)             # 14-16
    binding = bind_with(field.model, skeleton, options, field, clock=clock)       # 17
    result = Rig(model=field.model, skeleton=skeleton, binding=binding, options=options,
                 field=field, timings=clock.timings, body=body)
    if not allow_single_joint:
        check_usable(result, progress=progress, flag="allow_single_joint=True")
    return result


def field_with(mesh, options: RigOptions, progress=None, *,
               clock: StageClock | None = None) -> ForceField:
    """Stages 1-6 of :func:`rig` (paper §3.1-3.2, §5) with the field options of ``options``.

    1. :func:`forcerig.io.model.load`: load and normalise the mesh into the unit cube (§3);
    2. :func:`forcerig.field.force.voxelize_interior`: voxelise it and find the interior voxel
       centres (§3.1);
    3. :func:`forcerig.field.directions.ray_directions`: about ``n_rays`` directions over the
       sphere, each weighted by its share of it (§3.1);
    4. :func:`forcerig.field.force.ray_scene`: the ray scene (the octree of §3.2, or Embree)
       and the faces whose hits must be followed on;
    5. :func:`forcerig.field.force.cast_rays`: the repulsive force at every interior point
       (§3.1);
    6. :func:`forcerig.field.force.refine_thin_parts`: where the grid misses thin parts, their
       force on finer local grids (§5).

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, (vertices, faces) or Model
    options : RigOptions
    progress : callable, optional
        ``progress(stage, done, total)`` as ``load``, ``voxelize``, ``scene`` and ``rays``
        start and end (and while the rays are cast).
    clock : StageClock, optional
        Times the stages (default a fresh one reporting to ``progress``).

    Returns
    -------
    ForceField
        Its ``timings`` hold the seconds of ``load``, ``voxelize``, ``scene``, ``rays`` and
        ``refine`` (when ``max_refinement`` > 1).
    """
    clock = clock or StageClock(progress)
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
    return dataclasses.replace(field, timings=dict(clock.timings))


def force_field(mesh, *, voxel_size: float = DEFAULT_VOXEL_SIZE,
                octree_level: int = DEFAULT_OCTREE_LEVEL, n_rays: int = DEFAULT_N_RAYS,
                directions: str = DEFAULT_DIRECTIONS, backend: str = DEFAULT_BACKEND,
                max_refinement: int = DEFAULT_MAX_REFINEMENT, progress=None,
                memory_limit=DEFAULT_MEMORY_LIMIT) -> ForceField:
    """Compute the repulsive force field inside a mesh (paper §3.1-3.2): :func:`field_with`
    with these options, checked as :class:`RigOptions` checks them.

    Stages 1-6 of :func:`forcerig.rig`, each a function of its own:

    1. :func:`forcerig.io.model.load`: load and normalise the mesh into the unit cube (§3);
    2. :func:`forcerig.field.force.voxelize_interior`: voxelise it at ``voxel_size`` and find the interior voxel
       centres (§3.1);
    3. :func:`forcerig.field.directions.ray_directions`: spread about ``n_rays`` directions over
       the sphere (§3.1, ref. [1]), each weighted by its share of the sphere;
    4. :func:`forcerig.field.force.ray_scene`: build the ray scene over every face but those certainly buried
       inside the solid (the octree of §3.2, or Embree), and mark the faces that may be
       buried (where parts overlap; none on a single closed part);
    5. :func:`forcerig.field.force.cast_rays`: from every interior point shoot the rays and sum
       ``w_i |r_i - p|^-2 s_i`` over the hits where they leave the solid, recording the
       shortest hit distance (§3.1): a ray whose first hit is on a face that may be buried is
       followed on through the solid. Along lattice directions a ray's hit also serves the
       interior points that lie on it before the hit, which then cast no ray of their own;
    6. :func:`forcerig.field.force.refine_thin_parts`: where the grid misses thin parts, their force on finer
       local grids (§5).

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, (vertices, faces) or Model
    voxel_size : float
        The paper's *Voxel-Size*, a fraction of the unit cube.
    octree_level : int
        The paper's *Octree-Level* (used by the ``octree`` backend).
    n_rays : int
        About how many ray directions per interior point (the paper's "about 100").
    directions : {"lattice", "fibonacci"}
        The direction set (:func:`forcerig.field.directions.ray_directions`): ``lattice``, integer
        steps of the voxel grid (98 for ``n_rays=100``; several times fewer rays cast, see
        :func:`forcerig.field.force.cast_lattice_force_rays`), or ``fibonacci``, exactly ``n_rays`` directions of
        equal area, every point casting all of them.
    backend : {"auto", "embree", "octree"}
    max_refinement : int
        Where the grid misses thin parts (a finger, a separate leg thinner than a voxel),
        voxelise them again up to this many times finer and compute their force in local
        grids with the same rays (:func:`forcerig.voxels.refine.refine_field`, paper §5): 1, 2, 4,
        8 or 16; 1 turns it off.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` as the stages ``load``, ``voxelize``,
        ``scene`` and ``rays`` start and end (and while the rays are cast); the refinement is
        timed as ``refine`` in ``timings``, not reported.
    memory_limit : int or str
        Memory budget in bytes, or a size such as ``"4GiB"`` (default 2 GiB). The estimated
        peak of the run (:func:`forcerig.voxels.memory.estimate_memory`) is checked against it
        before voxelising and again, with the interior's real size, before the rays.

    Returns
    -------
    ForceField

    Raises
    ------
    InputError
        The mesh cannot be read or has no interior at this voxel size.
    OptionError
        An option is out of range, or the run would not fit in ``memory_limit``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 (force field), §3.2 (octree).
    """
    options = RigOptions(voxel_size=voxel_size, octree_level=octree_level, n_rays=n_rays,
                         directions=directions, backend=backend,
                         max_refinement=max_refinement, memory_limit=memory_limit)
    return field_with(mesh, options, progress)


def skeletonize(field, options: SkeletonOptions = SkeletonOptions()) -> Skeleton:
    """Build the animation skeleton from a force field (paper §3.3): stages 7-13 of
    :func:`forcerig.rig`, in the paper's order, each a function of its own.

    7. :func:`~forcerig.skeleton.steps.joint_candidates`: 26-neighbour minima of the force magnitude (§3.3,
       paragraph 1);
    8. :func:`~forcerig.skeleton.steps.thin_interior`: modified thinning from high to low force with rules 1 (paper;
       forcerig moves the minima onto the thinned points instead) and 2, border points only,
       plus (forcerig) the hole and end rules (§3.3, paragraph 2);
    9. :func:`~forcerig.skeleton.steps.link_candidates`: branch points (more than two neighbours) join the candidates,
       with (forcerig) curve ends; candidates are connected along the thinned
       points (§3.3, paragraph 3);
    10. :func:`~forcerig.skeleton.steps.group_joints`: candidates are grouped by surface distance, connections merged,
        and the lowest-force candidate of each group is the joint (§3.3, paragraph 3);
    11. :func:`~forcerig.skeleton.steps.clean_up_chains` (forcerig): chains joined, spurs,
        sheet twigs and the twigs of too thin parts removed, clumps of branch joints
        contracted, flat loops folded, limbs mirrored;
    12. :func:`~forcerig.skeleton.steps.place_joints` (forcerig): joints placed along the chains, at limb roots,
        narrowings, bends and regular spacing (:func:`place_chain_joints`), or by a learned
        placement;
    13. :func:`~forcerig.skeleton.steps.finish_skeleton`: for both methods, joints closer than ``min_joint_spacing``
        voxels merged (:func:`merge_close_joints`; forcerig: into a joint whose bones stay
        inside the mesh when one does) and every joint checked to lie in an interior voxel;
        (forcerig) limb ends moved out towards the tips (:func:`extend_leaves`) and, on a
        mirror-symmetric interior, joints made mirror-symmetric (:func:`symmetrize_joints`);
        then the hierarchy: a root by :func:`build_hierarchy`'s rule, bones oriented away
        from it, loops kept in ``edges`` and opened in ``parents``; unconnected parts joined
        under one root, (forcerig) each by a link through the mesh where one of its ends has
        one.

    Parameters
    ----------
    field : ForceField
    options : SkeletonOptions

    Returns
    -------
    Skeleton
        In the input's coordinates, with names ``root``, ``joint_01``, ...

    Raises
    ------
    InputError
        The field has no interior point, a single one, or no two that touch (the model is
        thinner than a voxel): the message says to use a smaller voxel size.

    Warns
    -----
    BonesOutsideWarning
        When bones of the result run outside the mesh for more than
        :data:`~forcerig.skeleton.outside.OUTSIDE_FRACTION` of their length (:func:`~forcerig.skeleton.outside.bones_outside`), with their count.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    if not isinstance(options, SkeletonOptions):
        raise OptionError(f"options must be a SkeletonOptions, got {type(options).__name__}")
    chains = clean_chains(field, options)                                          # 7-11
    placed = place_joints(field, chains, options)                                  # 12
    # The thin parts' finer grids (§5) are skeletonised by these same stages.
    return finish_skeleton(field, chains, placed, options, skeletonize=skeletonize)  # 13


def clean_chains(field, options: SkeletonOptions = SkeletonOptions()) -> CleanedChains:
    """Stages 7-11 of :func:`forcerig.rig` at once, up to the joint placement: candidates
    (:func:`~forcerig.skeleton.steps.joint_candidates`), thinning (:func:`~forcerig.skeleton.steps.thin_interior`), connection
    (:func:`~forcerig.skeleton.steps.link_candidates`), grouping (:func:`~forcerig.skeleton.steps.group_joints`) and (forcerig) the chain
    clean-up passes (:func:`~forcerig.skeleton.steps.clean_up_chains`).

    Parameters
    ----------
    field : ForceField
    options : SkeletonOptions

    Returns
    -------
    CleanedChains

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    minima = joint_candidates(field)                                               # 7
    thinned = thin_interior(field, minima, options)                                # 8
    links = link_candidates(field, thinned, minima, options)                       # 9
    joints = group_joints(field, thinned, links, options)                          # 10
    return clean_up_chains(field, thinned, joints, options)                        # 11


def know_body(field: ForceField, skeleton: Skeleton, options: RigOptions, *,
              clock: StageClock | None = None) -> tuple[Skeleton, Body]:
    """Stages 14-16 of :func:`rig` (issue 19): know the body being rigged.

    14. :func:`forcerig.body.plan.find_body`: the model's up and front and its body plan
        (``humanoid``, ``quadruped``, ``winged``, ``multilegged``, ``limbless`` or
        ``generic``) with a confidence; ``options.body``, ``up`` and ``front`` override;
    15. :func:`forcerig.body.placing.place_by_anatomy`: the plan's joints placed where
        anatomy puts them (a ``generic`` body keeps the curve skeleton, bit for bit);
    16. :func:`forcerig.body.names.name_bones`: each bone named from its role in the
        convention ``options.names``, or by chain and side when it has no role.

    Parameters
    ----------
    field : ForceField
        Of the model, as :func:`field_with` gives it.
    skeleton : Skeleton
        The curve skeleton of :func:`skeletonize`.
    options : RigOptions
    clock : StageClock, optional
        Times the three stages together as ``body``.

    Returns
    -------
    skeleton : Skeleton
        Placed and named, with ``roles``.
    body : Body
        Plan, confidence, up, front, rest pose and naming.

    Raises
    ------
    OptionError
        A plan forced by ``options.body`` that the skeleton cannot carry.
    """
    clock = clock or StageClock()
    model = field.model
    with clock("body"):
        body = find_body(model, field, skeleton, plan=options.body,                # 14
                         up=options.up, front=options.front)
        skeleton = place_by_anatomy(model, field, skeleton, body,                  # 15
                                    tables=options.body_tables)
        skeleton = name_bones(skeleton, body, options.names)                       # 16
        body = describe_body(body, skeleton, naming_of(skeleton, body, options.names))
    return skeleton, body


def bind_with(model, skeleton: Skeleton, options: RigOptions, field: ForceField | None = None,
              *, clock: StageClock | None = None) -> Binding:
    """Stage 17 of :func:`rig` (paper §3.4): bind ``model``'s skin to ``skeleton`` with the
    binding options of ``options``, as :func:`rig` does.

    With the model's ``field``, the binding walks its grid, on which the thin parts refined on
    finer grids (§5) carry their paths (:func:`forcerig.voxels.refine.binding_grid`), once the
    memory its tables need for these joints is checked; without it, a grid at
    ``options.voxel_size`` is made for it.

    Parameters
    ----------
    model : Model
    skeleton : Skeleton
        Ours, or any other of the same mesh (an artist's, for the evaluation).
    options : RigOptions
    field : ForceField, optional
        The force field of ``model``.
    clock : StageClock, optional
        Times the binding as ``bind``.

    Returns
    -------
    Binding
    """
    clock = clock or StageClock()
    kwargs = {"method": options.binding, "joints_per_vertex": options.joints_per_vertex}
    if field is None:
        kwargs["voxel_size"] = options.voxel_size
    else:
        kwargs["grid"] = walked = binding_grid(field.grid, field.refined)
        # The binding's tables grow with the joints, known now.
        check_memory(model, walked.voxel_size, options.memory_limit,
                     interior=walked.n_interior, joints=skeleton.n_joints,
                     refined_interior=sum(piece.field.grid.n_interior
                                          for piece in field.refined))
    with clock("bind"):
        return bind(model, skeleton, **kwargs)


def skeleton_with(mesh, options: RigOptions, progress=None) -> Rig:
    """Stages 1-16 of :func:`rig`: the force field (:func:`field_with`), the skeleton
    (:func:`skeletonize`) and the body (:func:`know_body`: placed and named as :func:`rig`
    places and names them), timed and reported as :func:`rig` does, with no binding and no
    usability check (see :func:`check_usable`).

    Returns
    -------
    Rig
        With ``binding`` None; ``timings`` as :func:`rig`'s, without ``bind``.
    """
    clock = StageClock(progress)
    field = field_with(mesh, options, progress, clock=clock)                      # 1-6
    with clock("skeleton"):
        skeleton = skeletonize(field, options.skeleton)                           # 7-13
    skeleton, body = know_body(field, skeleton, options, clock=clock)             # 14-16
    return Rig(model=field.model, skeleton=skeleton, binding=None, options=options,
               field=field, timings=dict(clock.timings), body=body)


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
    skeleton = result.skeleton
    if is_usable(skeleton):
        return
    field = result.field
    voxel_size = result.options.voxel_size
    suggested, tried, solidity = (None, (), None)
    if field is not None:
        solidity = limbless_at_any_size(field)
        if solidity is None:
            suggested, tried = suggest_voxel_size(field.model, result.options, progress=progress)
    joints = f"{skeleton.n_joints} joint" + ("s" if skeleton.n_joints != 1 else "")
    head = (f"not a usable rig: the skeleton has {joints} and no bone at voxel size "
            f"{voxel_size:.6g}")
    measured = ", ".join(f"{size:.6g}: {joints}" for size, joints in tried)
    if solidity is not None:
        step = (f"the shape is convex (its volume is {100 * solidity:.0f}% of its convex "
                "hull's), with no parts or limbs to bend at any voxel size")
    elif suggested is not None:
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


#: A body whose volume is at least this share of its convex hull's is one convex lump: there
#: is no limb for a finer grid to find (a limb is a part the hull bridges over).
CONVEX_SOLIDITY = 0.9

#: ... once its thickest part lies this many voxels deep: its inside is resolved, so a finer
#: grid only draws the same lump in more voxels.
RESOLVED_DEPTH = 6.0


def limbless_at_any_size(field: ForceField) -> float | None:
    """The model's solidity (volume over convex hull volume) when its force field shows a
    convex lump whose inside the grid resolves, where no finer voxel size can give a one-joint
    skeleton a bone; None when a finer size may (a shape with hollows between parts, or one
    only a few voxels thick).

    This spares a refusal the ladder of :func:`suggest_voxel_size`, each step of which costs
    eight times the run before it, where it cannot help.
    """
    # Imported here, on the refusal path only: scipy.spatial would add to every command's
    # start (forcerig.cli imports this module), so start-up time.
    from scipy import ndimage
    from scipy.spatial import ConvexHull, QhullError

    model, grid = field.model, field.grid
    faces = np.asarray(model.faces)
    vertices = np.asarray(model.vertices)[np.unique(faces)]
    a, b, c = (np.asarray(model.vertices)[faces[:, k]] for k in range(3))
    volume = abs(float(np.einsum("ij,ij->", a, np.cross(b, c)))) / 6.0
    try:
        hull = ConvexHull(vertices).volume
    except (QhullError, ValueError):
        return None  # flat or degenerate: let the ladder measure
    if not hull > 0 or volume / hull < CONVEX_SOLIDITY:
        return None
    depth = ndimage.distance_transform_edt(np.pad(np.asarray(grid.interior), 1)).max()
    if depth < RESOLVED_DEPTH:
        return None
    return min(volume / hull, 1.0)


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
