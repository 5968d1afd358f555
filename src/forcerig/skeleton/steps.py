"""The skeleton stages in the paper's order (§3.3): :func:`skeletonize` and its three parts
:func:`clean_chains`, :func:`place_joints` and :func:`finish_skeleton`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..candidates import force_minima
from ..errors import InputError, OptionError
from ..model import read_only
from ..thinning import thin
from ..thinning import label as label_parts
from ..winding import winding_tree
from .chains import JointGraph, chains_of
from .graph import (ThinnedGraph, adjacency_links, branch_points, connect_candidates, end_points,
                    group_candidates, link_parts, merge_groups, thinned_graph)
from .hierarchy import build_hierarchy, drop_small_parts, join_refined
from .joints import extend_leaves, merge_close_joints, place_chain_joints
from .loops import euler_loops, fold_flat_loops, open_thin_loops, select_loops
from .options import SkeletonOptions
from .outside import bones_outside, surface_voxels, warn_bones_outside
from .pruning import merge_junctions, prune_sheet_forks, remove_spurs, spread_radius
from .result import Skeleton
from .symmetry import grid_mirror_plane, mirror_limbs, symmetrize_joints


def _check_field(field):
    """Refuse fields too small for a skeleton."""
    grid = field.grid
    hint = "use a smaller voxel size"
    if grid.n_interior == 0:
        raise InputError(f"the force field has no interior point at voxel size "
                         f"{grid.voxel_size:.4g}; {hint}", field.model.source)
    if grid.n_interior == 1:
        raise InputError(f"the force field has a single interior voxel at voxel size "
                         f"{grid.voxel_size:.4g}, too few for a skeleton; {hint}",
                         field.model.source)


def _minima_on(graph: ThinnedGraph, slot: np.ndarray, minima: np.ndarray, field) -> np.ndarray:
    """Thinned points standing for force minima that thinning did not keep: each minimum maps
    to its nearest thinned point when its own ball (its surface distance, at least a voxel)
    reaches that point, and is dropped otherwise."""
    if len(minima) == 0 or len(graph.voxels) == 0:
        return np.zeros(0, dtype=np.int64)
    grid = field.grid
    on = slot[tuple(minima.T)]
    centres = grid.centers_of(minima)
    distance, nearest = cKDTree(graph.positions).query(centres)
    lookup = grid.row_index
    reach = np.maximum(np.asarray(field.shortest)[lookup[tuple(minima.T)]], grid.voxel_size)
    mapped = np.where(on >= 0, on, np.where(distance <= reach, nearest, -1))
    return np.unique(mapped[mapped >= 0])


def _interior_parts(field, graph: ThinnedGraph) -> tuple[np.ndarray, np.ndarray]:
    """The 26-connected part of each interior voxel (1, 2, ...) and each part's size (0 first).

    Thinning removes only simple points, which never splits, joins or empties a part, so
    the thinned points tell whether the interior is one part; only when it is not is the grid
    labelled. Refuses an interior where no two voxels touch.
    """
    grid = field.grid
    n_graph_parts, _ = link_parts(len(graph.voxels), *adjacency_links(graph.adjacency))
    if n_graph_parts == 1:
        return np.ones(grid.n_interior, dtype=np.int32), np.array([0, grid.n_interior])
    label, n = label_parts(grid.interior, 26)
    voxel_part = label[tuple(grid.voxels.T)]
    sizes = np.bincount(voxel_part, minlength=n + 1)
    if sizes.max() < 2:
        raise InputError(f"no two interior voxels touch at voxel size {grid.voxel_size:.4g}: "
                         f"the model is thinner than a voxel everywhere; use a smaller voxel "
                         f"size", field.model.source)
    return voxel_part, sizes


def skeletonize(field, options: SkeletonOptions = SkeletonOptions()) -> Skeleton:
    """Build the animation skeleton from a force field (paper §3.3).

    Steps, in the paper's order:

    1. joint candidates: 26-neighbour minima of the force magnitude (§3.3, paragraph 1);
    2. modified thinning from high to low force with rules 1 (under
       ``thinning_keeps_minima``; otherwise the minima are moved onto the thinned points) and
       2, border points only, plus the hole and end rules (§3.3, paragraph 2);
    3. branch points (more than two neighbours) join the candidates, with curve ends under
       ``end_candidates``; candidates are connected along the thinned points (§3.3,
       paragraph 3);
    4. candidates are grouped by surface distance, connections merged, and the lowest-force
       candidate of each group is the joint (§3.3, paragraph 3);
    5. clean-up (forcerig): chains through two-bone joints are joined (:func:`chains_of`),
       loops through slivers opened under ``loop_min_thickness`` (:func:`open_thin_loops`)
       and cut down to the shape's own tunnels (:func:`select_loops`), spurs and the twigs
       of parts thinner than ``min_limb_thickness`` removed (:func:`remove_spurs`), clumps of branch joints contracted (:func:`merge_junctions`),
       the twigs of sheets pruned to one chain (:func:`prune_sheet_forks`, before and after
       these two), loops out and back beside themselves folded (:func:`fold_flat_loops`),
       joints placed at limb roots, narrowings, bends and regular spacing
       (:func:`place_chain_joints`);
       then, for both methods, joints closer than ``min_joint_spacing`` voxels merged
       (:func:`merge_close_joints`; forcerig: into a joint whose bones stay inside the mesh
       when one does) and every joint checked to lie in an interior voxel; and
       (forcerig) limb ends moved out towards the tips (:func:`extend_leaves`) and, on a
       mirror-symmetric interior, joints made mirror-symmetric (:func:`symmetrize_joints`);
    6. hierarchy: a root by :func:`build_hierarchy`'s rule, bones oriented away from it, loops
       kept in ``edges`` and opened in ``parents``; unconnected parts joined under one root,
       (forcerig) each by a link through the mesh where one of its ends has one.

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
        :data:`OUTSIDE_FRACTION` of their length (:func:`bones_outside`), with their count.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    if not isinstance(options, SkeletonOptions):
        raise OptionError(f"options must be a SkeletonOptions, got {type(options).__name__}")
    stage = clean_chains(field, options)
    return finish_skeleton(field, stage, place_joints(field, stage, options), options)


@dataclass(frozen=True, eq=False)
class CleanedChains:
    """What the skeleton stages hold just before joints are placed along the chains.

    Attributes
    ----------
    graph : ThinnedGraph
    chains : list of Chain or None
        The cleaned chains (``method="forcerig"``); None for the paper's method.
    joint_graph : JointGraph
        The grouped joints of step 4 (the paper's final joints).
    spread : (n,) float or None
        :func:`spread_radius` at every thinned point, when ``sheet_aware_spurs``.
    voxel_part : (n_interior,) int
        The 26-connected part of each interior voxel.
    part_sizes : (parts + 1,) int
        Voxels per part, 0 first.
    """

    graph: ThinnedGraph
    chains: list | None
    joint_graph: JointGraph
    spread: np.ndarray | None
    voxel_part: np.ndarray
    part_sizes: np.ndarray


def clean_chains(field, options: SkeletonOptions = SkeletonOptions()) -> CleanedChains:
    """Steps 1-5 of :func:`skeletonize` up to the joint placement: candidates, thinning,
    connection, grouping and (forcerig) the chain clean-up passes.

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
    _check_field(field)
    opts = options.effective()
    grid = field.grid
    h = grid.voxel_size
    magnitude = field.to_grid(np.asarray(field.magnitude, dtype=np.float64), fill=np.inf)

    # 1. Joint candidates.
    minima = force_minima(grid.interior, magnitude)
    keep = np.zeros(grid.shape, dtype=bool)
    if opts.thinning_keeps_minima:
        keep[tuple(minima.T)] = True

    # 2. Modified thinning.
    thinned = thin(grid.interior, magnitude, keep, border_only=opts.border_only,
                   keep_holes=opts.keep_holes, keep_ends=opts.keep_ends,
                   end_isolation=opts.end_isolation)
    graph = thinned_graph(field, thinned)
    voxel_part, part_sizes = _interior_parts(field, graph)

    # 3. Branch points (and curve ends) join the candidates; connect them.
    slot = np.full(grid.shape, -1, dtype=np.int64)
    slot[tuple(graph.voxels.T)] = np.arange(len(graph.voxels))
    branches, owner = branch_points(graph, merge_clusters=opts.merge_branch_clusters)
    candidate_set = [_minima_on(graph, slot, minima, field) if not opts.thinning_keeps_minima
                     else slot[tuple(minima.T)], branches]
    if opts.end_candidates:
        candidate_set.append(end_points(graph))
    candidates = np.unique(np.concatenate(candidate_set))
    # A force minimum inside a clump of branch points stands for itself, not for the clump.
    owner = owner.copy()
    owner[np.isin(owner, candidates, invert=True)] = -1
    candidate_edges = connect_candidates(graph, candidates, owner)

    # 4. Grouping and final joints.
    label = group_candidates(graph.positions[candidates], graph.shortest[candidates],
                             graph.force[candidates], candidate_edges,
                             factor=opts.group_factor, min_radius=opts.min_group_radius * h,
                             method=opts.grouping)
    chosen, group_edges = merge_groups(label, graph.force[candidates], candidate_edges)
    joints = candidates[chosen]
    order = np.argsort(joints, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    joint_graph = JointGraph(joints=joints[order],
                             edges=np.sort(rank[group_edges], axis=1).reshape(-1, 2))

    # 5. Clean-up.
    if opts.method == "forcerig":
        chains = chains_of(graph, joint_graph, graph.force, simplify=opts.simplify_chains)
        chains = open_thin_loops(graph, chains, opts.loop_min_thickness * h,
                                 join=opts.simplify_chains)
        if opts.remove_extra_loops:
            chains = select_loops(graph, chains, euler_loops(thinned),
                                  join=opts.simplify_chains)
        spread = spread_radius(grid.interior, graph.voxels, h) if opts.sheet_aware_spurs \
            else None
        sheet_forks = dict(balance=opts.sheet_fork_balance, min_lobe=opts.min_limb_length,
                           min_thickness=opts.min_limb_thickness * h, interior=grid.interior,
                           join=opts.simplify_chains)
        if spread is not None:
            chains = prune_sheet_forks(graph, chains, spread, opts.sheet_fork_ratio,
                                       **sheet_forks)
        chains = remove_spurs(graph, chains, ratio=opts.spur_ratio,
                              min_length=opts.min_limb_length, spread=spread,
                              sheet_ratio=opts.sheet_ratio, protrusion=opts.limb_protrusion,
                              interior=np.ascontiguousarray(grid.interior),
                              join=opts.simplify_chains,
                              min_thickness=opts.min_limb_thickness * h)
        chains = merge_junctions(graph, chains, ratio=opts.junction_ratio,
                                 join=opts.simplify_chains)
        chains = fold_flat_loops(graph, chains, opts.fold_loops)
        if spread is not None:  # again, at the forks the contracted clumps hid
            chains = prune_sheet_forks(graph, chains, spread, opts.sheet_fork_ratio,
                                       **sheet_forks)
        if opts.mirror_limbs and opts.symmetry > 0:
            plane = grid_mirror_plane(grid, min_iou=opts.symmetry)
            if plane is not None:
                chains = mirror_limbs(graph, chains, grid, *plane[:2])
    else:
        chains, spread = None, None
    return CleanedChains(graph=graph, chains=chains, joint_graph=joint_graph, spread=spread,
                         voxel_part=voxel_part, part_sizes=part_sizes)


def place_joints(field, stage: CleanedChains, options: SkeletonOptions = SkeletonOptions()
                 ) -> JointGraph:
    """The joint-placement step of :func:`skeletonize`: joints along the cleaned chains, by
    the rules of :func:`place_chain_joints` (``placement="rules"``), by even spacing
    (``"even"``) or by a placement model trained on artists' rigs (``"learned"`` or a model
    file; :mod:`forcerig.placement`). The paper's method keeps its grouped joints.

    Parameters
    ----------
    field : ForceField
    stage : CleanedChains
    options : SkeletonOptions

    Returns
    -------
    JointGraph

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    opts = options.effective()
    if opts.method != "forcerig":
        return stage.joint_graph
    grid = field.grid
    graph, chains = stage.graph, stage.chains
    if opts.placement != "rules":
        from ..placement import place_learned

        return place_learned(field, stage, opts)
    return place_chain_joints(graph, chains, grid, bend_tolerance=opts.bend_tolerance,
                              max_bone_length=opts.max_bone_length, limb_root=opts.limb_root,
                              constriction=opts.constriction, bone_length=opts.bone_length,
                              link_roots=opts.link_roots)


def finish_skeleton(field, stage: CleanedChains, joint_graph: JointGraph,
                    options: SkeletonOptions = SkeletonOptions()) -> Skeleton:
    """The steps of :func:`skeletonize` after the joint placement: close joints merged, limb
    ends extended, symmetry, small parts dropped, and the hierarchy.

    Parameters
    ----------
    field : ForceField
    stage : CleanedChains
    joint_graph : JointGraph
    options : SkeletonOptions

    Returns
    -------
    Skeleton

    References
    ----------
    .. [1] Liu et al. 2003, §3.3.
    """
    opts = options.effective()
    grid = field.grid
    h = grid.voxel_size
    graph, voxel_part, part_sizes = stage.graph, stage.voxel_part, stage.part_sizes
    model = field.model
    shortest = np.asarray(field.shortest, dtype=np.float64)

    surface: list = []
    # One winding-number tree for every bones-outside call of this skeleton, built at the
    # first (each call building its own cost a tree of the whole mesh every time); freed with
    # the skeleton stage, before the binding.
    winding = winding_tree(model.vertices, model.faces)

    def crossed():
        if not surface:
            surface.append(surface_voxels(model.vertices, model.faces, grid))
        return surface[0]

    def outside(centers):
        # Sampled every quarter voxel, as the bend test samples bones (_segment_samples).
        return lambda pairs: bones_outside(centers, pairs, model.vertices, model.faces,
                                           step=0.25 * h, grid=grid, shortest=shortest,
                                           surface=crossed, winding=winding)

    kept, edges = merge_close_joints(graph.positions[joint_graph.joints],
                                     graph.force[joint_graph.joints], joint_graph.edges,
                                     opts.min_joint_spacing * h,
                                     outside=outside(graph.positions[joint_graph.joints])
                                     if opts.method == "forcerig" else None)
    points = joint_graph.joints[kept]
    lookup = grid.row_index
    rows = lookup[tuple(graph.voxels[points].T)].astype(np.int64)
    if (rows < 0).any():
        raise AssertionError("a joint left the interior voxels")  # thinned points are interior
    if opts.method == "forcerig" and opts.tip_ratio > 0:
        # A limb's last bone, lengthened to the tip, is cut to at most bone_length: it ends
        # at a tip, and a hand or a foot needs its wrist or ankle before it.
        lengths = [v for v in (opts.bone_length, opts.max_bone_length) if v > 0]
        rows, edges = extend_leaves(field, rows, edges, ratio=opts.tip_ratio,
                                    max_bone_length=min(lengths) if lengths else 0.0)
    if opts.method == "forcerig" and opts.symmetry > 0:
        plane = grid_mirror_plane(grid, min_iou=opts.symmetry)
        if plane is not None:
            rows = symmetrize_joints(field, rows, *plane)

    # 6. Hierarchy.
    size = part_sizes[voxel_part[rows]].astype(np.float64)
    if opts.method == "forcerig" and opts.min_part_extent > 1:
        # The longest side of each joint's part, in voxels (its ndimage.find_objects box).
        # Joints of the largest part stay whatever it is, so it is measured, from the
        # interior voxels, only for the other parts' joints (usually none).
        joint_part = voxel_part[rows]
        extent = np.zeros(len(rows))
        smaller = np.unique(joint_part[size < size.max()]) if len(rows) else []
        if len(smaller):
            for p in smaller.tolist():
                members = grid.voxels[voxel_part == p]
                extent[joint_part == p] = (members.max(axis=0) - members.min(axis=0) + 1).max()
        rows, edges = drop_small_parts(rows, edges, extent, size, opts.min_part_extent)
        size = part_sizes[voxel_part[rows]].astype(np.float64)
    positions = grid.centers[rows]
    joint_shortest = shortest[rows]
    joint_force = np.asarray(field.magnitude, dtype=np.float64)[rows]
    joint_part = voxel_part[rows]
    if getattr(field, "refined", ()):
        # Curves of the finer local grids (paper §5) join the body's here.
        from ..refine import refined_skeletons

        # Joints of base crumbs (voxel centres a thin part holds here and there) give way to
        # the fine curves that cover them.
        replaced = np.concatenate([r.replaces for r in field.refined])
        if len(replaced):
            kept_joints = ~np.isin(rows, replaced)
            slot = np.cumsum(kept_joints) - 1
            edges = edges[kept_joints[edges].all(axis=1)]
            edges = slot[edges].reshape(-1, 2)
            positions, joint_shortest = positions[kept_joints], joint_shortest[kept_joints]
            joint_force, size = joint_force[kept_joints], size[kept_joints]
            joint_part = joint_part[kept_joints]
        positions, joint_shortest, joint_force, edges, size, joint_part = join_refined(
            positions, joint_shortest, joint_force, edges, size,
            refined_skeletons(field, options), opts.min_joint_spacing * h, part=joint_part)
    order, parents, final_edges = build_hierarchy(positions, joint_shortest, edges,
                                                  size, attach=opts.part_attachment,
                                                  outside=outside(positions)
                                                  if opts.method == "forcerig" else None)
    warn_bones_outside(parents, outside(positions[order]), model.source, joint_part[order])
    names = ("root",) + tuple(f"joint_{i:02d}" for i in range(1, len(order)))
    return Skeleton(
        positions=read_only(model.to_input(positions[order])),
        parents=read_only(parents),
        names=names,
        surface_distance=read_only(model.length_to_input(joint_shortest[order])),
        force=read_only(joint_force[order]),
        edges=read_only(final_edges.astype(np.int64)),
    )
