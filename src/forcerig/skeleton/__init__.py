"""Stages 6-10: the animation skeleton from the force field (paper §3.3).

The paper's steps, in its order (each a plain function here, usable on its own):

1. joint candidates: 26-neighbour minima of the force magnitude (:mod:`forcerig.candidates`);
2. the modified thinning in force order with its two rules (:mod:`forcerig.thinning`);
3. points of the thinned set with more than two neighbours join the candidates
   (:func:`branch_points`), and a breadth-first search along the thinned points connects the
   candidates (:func:`connect_candidates`);
4. candidates are grouped by their shortest distance to the surface, their connections merged,
   and the lowest-force candidate of each group is the final joint (:func:`group_candidates`,
   :func:`merge_groups`).

The paper stops there. An animator also needs a tree with a root, and joints where limbs end and
bend, so two stages follow: clean-up (:func:`chains_of`, :func:`select_loops`,
:func:`remove_spurs`, :func:`merge_junctions`, :func:`place_chain_joints`,
:func:`merge_close_joints`, :func:`extend_leaves`) and the hierarchy (:func:`build_hierarchy`).
``SkeletonOptions(method="paper")`` runs the literal steps instead.

One module a step: :mod:`.graph` (steps 3-4), :mod:`.chains`, :mod:`.loops`, :mod:`.pruning`,
:mod:`.joints` (placement along the chains), :mod:`.symmetry`, :mod:`.outside` (bones outside
the mesh) and :mod:`.hierarchy`; :mod:`.steps` runs them in order (:func:`skeletonize`). The
result and option types, :class:`Skeleton` and :class:`SkeletonOptions`, live in :mod:`.result`
and :mod:`.options`, which import no stage. Every name is importable from here.

What the literal method gets wrong, and what fixes it here (each an option):

* limbs shrink to one joint, since thinning never keeps a non-candidate end point:
  ``keep_ends`` keeps curve ends during thinning, ``end_candidates`` makes them candidates and
  ``tip_ratio`` moves the end joint out towards the tip;
* transitive grouping merges a whole ring or torso into one hub: ``grouping="ball"`` groups
  around the lowest-force candidate only, within its own surface distance, and never through
  another member, so a group cannot chain along a limb;
* thin parts leave sheets of points and hundreds of joints: ``keep_holes`` thins sheets to
  curves (simple points) instead of leaving them, ``thinning_keeps_minima=False`` stops every
  noise minimum of a sheet from holding a twig, ``end_isolation`` keeps only curve ends that
  stand alone (not the ragged rim of a sheet), ``merge_branch_clusters`` and
  ``junction_ratio`` make a clump of branch points one joint, ``simplify_chains`` drops the
  joints that mark only where a chain is thick, and the spur tests (``spur_ratio`` against
  :func:`spread_radius`, which sees a sheet's width, ``sheet_ratio``, ``min_limb_length``)
  prune twigs, so the joint count follows the articulation;
* joints sit where the shape is thick, not where it bends: ``bend_tolerance`` puts a joint at
  the sharpest bend of each chain (and wherever a bone would leave the mesh), ``limb_root``
  puts one where a limb leaves the body (hips, shoulders, neck; not along the torso's links
  unless ``link_roots``), ``constriction`` one at each
  narrowing (wrists, ankles), and ``max_bone_length`` spaces joints evenly along long chains
  such as a spine or a tail;
* a symmetric model should get a symmetric skeleton, but thinning breaks ties in grid order:
  ``symmetry`` finds a mirror plane of the interior (:func:`mirror_plane`) and moves
  mirror-paired joints to mirror positions (:func:`symmetrize_joints`);
* a bone must run inside the shape it animates: parts the voxels do not connect hang from a
  joint they reach through the mesh rather than from the nearest across air, a clump of
  joints merges into one whose bones stay inside (:func:`bones_outside` measures, by winding
  numbers, the fraction of each bone outside the mesh), and a skeleton that still has bones
  more than a quarter outside (parts modelled apart and floating, parts thinner than a voxel)
  comes with a :class:`BonesOutsideWarning` saying how many.
"""

from __future__ import annotations

from .result import Skeleton
from .options import SkeletonOptions, GROUPINGS
from .graph import (
    ThinnedGraph, thinned_graph, voxel_adjacency, branch_points, end_points, connect_candidates,
    group_candidates, merge_groups, link_parts, unique_rows,
)
from .chains import JointGraph, Chain, chains_of, arc_lengths, chain_degrees
from .pruning import remove_spurs, spread_radius, merge_junctions, prune_sheet_forks
from .loops import select_loops, euler_loops, fold_flat_loops, open_thin_loops
from .outside import bones_outside, surface_voxels, BonesOutsideWarning, OUTSIDE_FRACTION
from .joints import place_chain_joints, merge_close_joints, extend_leaves
from .hierarchy import build_hierarchy, drop_small_parts, join_refined
from .symmetry import mirror_plane, symmetrize_joints, mirror_limbs, grid_mirror_plane
from .steps import skeletonize, CleanedChains, clean_chains, place_joints, finish_skeleton
from ..thinning import label as label_parts  # noqa: F401  (tests label parts as the stages do)

__all__ = [
    "Skeleton",
    "SkeletonOptions",
    "JointGraph",
    "Chain",
    "ThinnedGraph",
    "thinned_graph",
    "voxel_adjacency",
    "skeletonize",
    "branch_points",
    "end_points",
    "connect_candidates",
    "group_candidates",
    "merge_groups",
    "chains_of",
    "remove_spurs",
    "select_loops",
    "place_chain_joints",
    "merge_close_joints",
    "build_hierarchy",
    "euler_loops",
    "spread_radius",
    "merge_junctions",
    "extend_leaves",
    "mirror_plane",
    "symmetrize_joints",
    "drop_small_parts",
    "CleanedChains",
    "clean_chains",
    "place_joints",
    "finish_skeleton",
    "join_refined",
    "mirror_limbs",
    "bones_outside",
    "surface_voxels",
    "BonesOutsideWarning",
    "OUTSIDE_FRACTION",
    "arc_lengths",
    "chain_degrees",
    "grid_mirror_plane",
    "prune_sheet_forks",
    "fold_flat_loops",
    "open_thin_loops",
    "link_parts",
    "unique_rows",
    "GROUPINGS",
]
