"""The skeleton stages in the paper's order (§3.3), stages 7-13 of :func:`forcerig.rig`:
:func:`joint_candidates`, :func:`thin_interior`, :func:`link_candidates`, :func:`group_joints`,
:func:`clean_up_chains`, :func:`place_joints` and :func:`finish_skeleton`, with
:func:`refined_skeletons` for the thin parts' finer grids; the pipeline runs them in order
(:func:`forcerig.pipeline.skeletonize`, :func:`forcerig.pipeline.clean_chains`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .candidates import force_minima
from ..core.defaults import KEEP_EVERY_END
from ..core.errors import InputError
from ..core.results import Skeleton
from .thinning import END_ISOLATION, thin
from .thinning import label as label_parts
from ..geometry.topology import link_parts
from ..voxels.winding import winding_tree
from .chains import JointGraph, chains_of
from .graph import (ThinnedGraph, adjacency_links, branch_points, connect_candidates, end_points,
                    group_candidates, merge_groups, thinned_graph)
from .hierarchy import MIN_PART_EXTENT, build_hierarchy, drop_small_parts, join_refined
from .joints import extend_leaves, merge_close_joints, place_chain_joints
from .loops import FOLD_LOOPS, fold_flat_loops
from ..core.options import SkeletonOptions
from .outside import bones_outside, surface_voxels, warn_bones_outside
from .placement import place_learned
from .pruning import (JUNCTION_RATIO, LIMB_PROTRUSION, MIN_LIMB_LENGTH, MIN_LIMB_THICKNESS,
                      SHEET_FORK_BALANCE, SHEET_FORK_RATIO, SHEET_RATIO, merge_junctions,
                      prune_sheet_forks, remove_spurs, spread_radius)
from .symmetry import MIRROR_IOU, grid_mirror_plane, mirror_limbs, symmetrize_joints

# The constants of the forcerig rules are read here at call time (benchmarks/ablation.py turns
# each off by setting this module's name).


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


@dataclass(frozen=True, eq=False)
class CleanedChains:
    """What the skeleton stages hold just before joints are placed along the chains.

    Attributes
    ----------
    graph : ThinnedGraph
    chains : list of Chain or None
        The cleaned chains (``method="forcerig"``); None for the paper's method.
    joint_graph : JointGraph
        The grouped joints of stage 10 (the paper's final joints).
    spread : (n,) float or None
        :func:`spread_radius` at every thinned point (``method="forcerig"``).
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


@dataclass(frozen=True, eq=False)
class ThinnedInterior:
    """Stage 8's result: the interior thinned to curves, as a graph, and its parts.

    Attributes
    ----------
    thinned : (nx, ny, nz) bool
        The voxels thinning kept.
    graph : ThinnedGraph
        Their 26-neighbour graph, with positions, force and surface distance per point.
    voxel_part : (n_interior,) int
        The 26-connected part of each interior voxel (1, 2, ...).
    part_sizes : (parts + 1,) int
        Voxels per part, 0 first.
    """

    thinned: np.ndarray
    graph: ThinnedGraph
    voxel_part: np.ndarray
    part_sizes: np.ndarray


@dataclass(frozen=True, eq=False)
class CandidateLinks:
    """Stage 9's result: the joint candidates among the thinned points and their links.

    Attributes
    ----------
    candidates : (c,) int64
        Rows of ``ThinnedInterior.graph``: force minima, branch points and (forcerig)
        curve ends, ascending.
    edges : (e, 2) int64
        Pairs of positions in ``candidates`` that a breadth-first search along the thinned
        points connects.
    """

    candidates: np.ndarray
    edges: np.ndarray


def _magnitude_grid(field) -> np.ndarray:
    """``(nx, ny, nz) float64``: the force magnitude per voxel, ``inf`` outside the interior."""
    return field.to_grid(np.asarray(field.magnitude, dtype=np.float64), fill=np.inf)


def joint_candidates(field) -> np.ndarray:
    """Stage 7: the joint candidates, the 26-neighbour minima of the force magnitude (paper
    §3.3, paragraph 1; :func:`forcerig.skeleton.candidates.force_minima`).

    Parameters
    ----------
    field : ForceField

    Returns
    -------
    (c, 3) int
        Grid indices of the candidate voxels.

    Raises
    ------
    InputError
        The field has no interior point or a single one (use a smaller voxel size).
    """
    _check_field(field)
    return force_minima(field.grid.interior, _magnitude_grid(field))


def thin_interior(field, minima: np.ndarray,
                  options: SkeletonOptions = SkeletonOptions()) -> ThinnedInterior:
    """Stage 8: the paper's modified thinning, from high force to low, under its two rules
    (rule 1 keeps the candidates for the paper's method) and the border rule, plus the
    forcerig hole and end rules (paper §3.3, paragraph 2; :func:`forcerig.skeleton.thinning.thin`).

    Parameters
    ----------
    field : ForceField
    minima : (c, 3) int
        The candidates of :func:`joint_candidates`.
    options : SkeletonOptions

    Returns
    -------
    ThinnedInterior

    Raises
    ------
    InputError
        No two interior voxels touch (the model is thinner than a voxel).
    """
    opts = options.effective()
    grid = field.grid
    magnitude = _magnitude_grid(field)

    # The forcerig rules of stages 8-10, each measured by turning it off on the 62 artist-rigged
    # models (benchmarks/ablation.py, before they stopped being options; medians at the
    # defaults CD-J2J 0.0470, 1.33 times the artist's joints, stricter precision 0.625):
    # without the hole rule 0.0491, 1.53, worst 0.103 -> 0.145; without the end rule 0.147
    # at 0.14 times (limbs thin away, seven models fail); without curve ends as candidates
    # (stage 9) 0.0506; one candidate per clump of branch points: without, 0.0460 but
    # precision 0.573 and worst 0.139. Minima kept by the thinning (rule 1) would turn a
    # thin sheet's every minimum into a twig.
    forcerig = opts.method == "forcerig"
    keep = np.zeros(grid.shape, dtype=bool)
    if not forcerig:
        keep[tuple(minima.T)] = True

    thinned = thin(grid.interior, magnitude, keep, keep_holes=forcerig, keep_ends=forcerig,
                   end_isolation=END_ISOLATION if forcerig else KEEP_EVERY_END)
    graph = thinned_graph(field, thinned)
    voxel_part, part_sizes = _interior_parts(field, graph)
    return ThinnedInterior(thinned=thinned, graph=graph, voxel_part=voxel_part,
                           part_sizes=part_sizes)


def link_candidates(field, thinned: ThinnedInterior, minima: np.ndarray,
                    options: SkeletonOptions = SkeletonOptions()) -> CandidateLinks:
    """Stage 9: points of the thinned set with more than two neighbours (and, forcerig, curve
    ends) join the candidates, and a breadth-first search along the
    thinned points connects them (paper §3.3, paragraph 3; :func:`branch_points`,
    :func:`connect_candidates`).

    Parameters
    ----------
    field : ForceField
    thinned : ThinnedInterior
    minima : (c, 3) int
        The candidates of :func:`joint_candidates`.
    options : SkeletonOptions

    Returns
    -------
    CandidateLinks
    """
    opts = options.effective()
    forcerig = opts.method == "forcerig"
    grid = field.grid
    graph = thinned.graph
    slot = np.full(grid.shape, -1, dtype=np.int64)
    slot[tuple(graph.voxels.T)] = np.arange(len(graph.voxels))
    branches, owner = branch_points(graph, merge_clusters=forcerig)
    candidate_set = [_minima_on(graph, slot, minima, field) if forcerig
                     else slot[tuple(minima.T)], branches]
    if forcerig:
        candidate_set.append(end_points(graph))
    candidates = np.unique(np.concatenate(candidate_set))
    # A force minimum inside a clump of branch points stands for itself, not for the clump.
    owner = owner.copy()
    owner[np.isin(owner, candidates, invert=True)] = -1
    candidate_edges = connect_candidates(graph, candidates, owner)
    return CandidateLinks(candidates=candidates, edges=candidate_edges)


def group_joints(field, thinned: ThinnedInterior, links: CandidateLinks,
                 options: SkeletonOptions = SkeletonOptions()) -> JointGraph:
    """Stage 10: the candidates grouped by their shortest distance to the surface, their
    connections merged, and the lowest-force candidate of each group kept as the joint: the
    paper's final joints (§3.3, paragraph 3; :func:`group_candidates`, :func:`merge_groups`).

    Parameters
    ----------
    field : ForceField
    thinned : ThinnedInterior
    links : CandidateLinks
    options : SkeletonOptions

    Returns
    -------
    JointGraph
        Joints as rows of ``thinned.graph``, ascending, and their edges.
    """
    opts = options.effective()
    forcerig = opts.method == "forcerig"
    h = field.grid.voxel_size
    graph = thinned.graph
    candidates, candidate_edges = links.candidates, links.edges
    label = group_candidates(graph.positions[candidates], graph.shortest[candidates],
                             graph.force[candidates], candidate_edges,
                             min_radius=opts.min_group_radius * h,
                             method="ball" if forcerig else "transitive")
    chosen, group_edges = merge_groups(label, graph.force[candidates], candidate_edges)
    joints = candidates[chosen]
    order = np.argsort(joints, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return JointGraph(joints=joints[order],
                      edges=np.sort(rank[group_edges], axis=1).reshape(-1, 2))


def clean_up_chains(field, thinned: ThinnedInterior, joint_graph: JointGraph,
                    options: SkeletonOptions = SkeletonOptions()) -> CleanedChains:
    """Stage 11 (forcerig; the paper's method skips it): the joint graph's chains cleaned up
    for animation. Chains through two-bone joints are joined (:func:`chains_of`), the twigs of sheets pruned to one
    chain (:func:`prune_sheet_forks`, before and after the next two), spurs and the twigs of
    parts thinner than :data:`MIN_LIMB_THICKNESS` removed (:func:`remove_spurs`), clumps of branch
    joints contracted (:func:`merge_junctions`), loops out and back beside themselves folded
    (:func:`fold_flat_loops`) and, on a mirror-symmetric interior, limbs mirrored
    (:func:`mirror_limbs`).

    Parameters
    ----------
    field : ForceField
    thinned : ThinnedInterior
    joint_graph : JointGraph
        The joints of :func:`group_joints`.
    options : SkeletonOptions

    Returns
    -------
    CleanedChains
        ``chains`` is None for the paper's method.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the graph it starts from).
    """
    opts = options.effective()
    grid = field.grid
    h = grid.voxel_size
    graph = thinned.graph
    forcerig = opts.method == "forcerig"
    # Chains through two-bone joints are joined: without that (measured as
    # above) 0.0450 at 1.69 times the artist's joints, precision 0.571. The body's extent is
    # its spread radius, which sees a sheet's width: by the surface distance instead (and so
    # without the sheet rules) 0.0483 at 1.40, 19 models above twice the artist's joints.
    if forcerig:
        chains = chains_of(graph, joint_graph, graph.force)
        spread = spread_radius(grid.interior, graph.voxels, h)
        sheet_forks = dict(balance=SHEET_FORK_BALANCE, min_lobe=MIN_LIMB_LENGTH,
                           min_thickness=MIN_LIMB_THICKNESS * h, interior=grid.interior)
        chains = prune_sheet_forks(graph, chains, spread, SHEET_FORK_RATIO, **sheet_forks)
        chains = remove_spurs(graph, chains, ratio=opts.spur_ratio,
                              min_length=MIN_LIMB_LENGTH, spread=spread,
                              sheet_ratio=SHEET_RATIO, protrusion=LIMB_PROTRUSION,
                              interior=np.ascontiguousarray(grid.interior),
                              min_thickness=MIN_LIMB_THICKNESS * h)
        chains = merge_junctions(graph, chains, ratio=JUNCTION_RATIO)
        chains = fold_flat_loops(graph, chains, FOLD_LOOPS)
        # Again, at the forks the contracted clumps hid.
        chains = prune_sheet_forks(graph, chains, spread, SHEET_FORK_RATIO, **sheet_forks)
        if opts.mirror_limbs and MIRROR_IOU > 0:
            plane = grid_mirror_plane(grid, min_iou=MIRROR_IOU)
            if plane is not None:
                chains = mirror_limbs(graph, chains, grid, *plane[:2])
    else:
        chains, spread = None, None
    return CleanedChains(graph=graph, chains=chains, joint_graph=joint_graph, spread=spread,
                         voxel_part=thinned.voxel_part, part_sizes=thinned.part_sizes)


def place_joints(field, stage: CleanedChains, options: SkeletonOptions = SkeletonOptions()
                 ) -> JointGraph:
    """Stage 12, the joint placement: joints along the cleaned chains, by
    the rules of :func:`place_chain_joints` (``placement="rules"``), by even spacing
    (``"even"``) or by a placement model trained on artists' rigs (``"learned"`` or a model
    file; :mod:`forcerig.skeleton.placement`). The paper's method keeps its grouped joints.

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
        return place_learned(field, stage, opts)
    return place_chain_joints(graph, chains, grid, bend_tolerance=opts.bend_tolerance,
                              limb_root=opts.limb_root,
                              constriction=opts.constriction, bone_length=opts.bone_length,
                              link_roots=opts.link_roots)


def finish_skeleton(field, stage: CleanedChains, joint_graph: JointGraph,
                    options: SkeletonOptions = SkeletonOptions(), *, skeletonize) -> Skeleton:
    """Stage 13, after the joint placement: close joints merged, limb ends extended,
    symmetry, small parts dropped, the refined parts' curves joined, and the hierarchy.

    Parameters
    ----------
    field : ForceField
    stage : CleanedChains
    joint_graph : JointGraph
    options : SkeletonOptions
    skeletonize : callable
        ``skeletonize(field, options) -> Skeleton``, the pipeline's skeleton stages
        (:func:`forcerig.pipeline.skeletonize`), passed in: they skeletonise the thin parts'
        finer grids (:func:`refined_skeletons`).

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
        rows, edges = extend_leaves(field, rows, edges, ratio=opts.tip_ratio,
                                    max_bone_length=opts.bone_length)
    if opts.method == "forcerig" and MIRROR_IOU > 0:
        plane = grid_mirror_plane(grid, min_iou=MIRROR_IOU)
        if plane is not None:
            rows = symmetrize_joints(field, rows, *plane)

    # The hierarchy.
    size = part_sizes[voxel_part[rows]].astype(np.float64)
    if opts.method == "forcerig" and MIN_PART_EXTENT > 1:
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
        rows, edges = drop_small_parts(rows, edges, extent, size, MIN_PART_EXTENT)
        size = part_sizes[voxel_part[rows]].astype(np.float64)
    positions = grid.centers[rows]
    joint_shortest = shortest[rows]
    joint_force = np.asarray(field.magnitude, dtype=np.float64)[rows]
    joint_part = voxel_part[rows]
    if getattr(field, "refined", ()):
        # Curves of the finer local grids (paper §5) join the body's here.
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
            refined_skeletons(field, options, skeletonize), opts.min_joint_spacing * h,
            part=joint_part)
    order, parents, final_edges = build_hierarchy(positions, joint_shortest, edges, size,
                                                  outside=outside(positions)
                                                  if opts.method == "forcerig" else None)
    warn_bones_outside(parents, outside(positions[order]), model.source, joint_part[order])
    names = ("root",) + tuple(f"joint_{i:02d}" for i in range(1, len(order)))
    return Skeleton(
        positions=model.to_input(positions[order]),
        parents=parents,
        names=names,
        surface_distance=model.length_to_input(joint_shortest[order]),
        force=joint_force[order],
        edges=final_edges.astype(np.int64),
    )


def refined_skeletons(field, options: SkeletonOptions, skeletonize) -> list:
    """The skeleton of each fine component of ``field`` (paper §5), as pieces for
    :func:`forcerig.skeleton.join_refined` (the ``refined`` of :func:`finish_skeleton`).

    Each component is skeletonised on its own grid by the same stages and options as the
    base grid (``skeletonize``, the pipeline's :func:`forcerig.pipeline.skeletonize`, passed
    in): candidates, thinning, grouping, clean-up and joint placement, in fine voxels; only
    the joint spacing and the smallest grouping radius stay in base voxels.

    Parameters
    ----------
    field : ForceField
    options : SkeletonOptions
    skeletonize : callable
        ``skeletonize(field, options) -> Skeleton``.

    Returns
    -------
    list of (positions (k, 3), shortest (k,), force (k,), edges (f, 2), contact (c, 3))
        Unit-cube positions and lengths.
    """
    model = field.model
    pieces = []
    for refined in getattr(field, "refined", ()):
        # Joints are spaced and grouped as far apart as on the base grid (those two options
        # are in voxels): a finer grid resolves a thin part, it does not ask for more joints.
        local = dataclasses.replace(
            options, min_joint_spacing=options.min_joint_spacing * refined.factor,
            min_group_radius=options.min_group_radius * refined.factor)
        try:
            skeleton = skeletonize(refined.field, local)
        except InputError:
            continue  # too few voxels touch for a skeleton
        pieces.append((model.to_unit(skeleton.positions),
                       np.asarray(skeleton.surface_distance) * model.scale,
                       np.asarray(skeleton.force), np.asarray(skeleton.edges),
                       np.asarray(refined.contact)))
    return pieces
