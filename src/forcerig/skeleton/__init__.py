"""Stages 7-13: the animation skeleton from the force field (paper §3.3).

The paper's steps, in its order (each a stage function of :mod:`.steps`, usable on its own;
:func:`forcerig.pipeline.skeletonize` runs them all):

7. joint candidates: 26-neighbour minima of the force magnitude (:func:`joint_candidates`,
   :mod:`forcerig.skeleton.candidates`);
8. the modified thinning in force order with its two rules (:func:`thin_interior`,
   :mod:`forcerig.skeleton.thinning`);
9. points of the thinned set with more than two neighbours join the candidates
   (:func:`branch_points`), and a breadth-first search along the thinned points connects the
   candidates (:func:`link_candidates`, :func:`connect_candidates`);
10. candidates are grouped by their shortest distance to the surface, their connections
    merged, and the lowest-force candidate of each group is the final joint
    (:func:`group_joints`, :func:`group_candidates`, :func:`merge_groups`).

The paper stops there. An animator also needs a tree with a root, and joints where limbs end and
bend, so three stages follow: clean-up of the chains (:func:`clean_up_chains`: :func:`chains_of`,
:func:`prune_sheet_forks`, :func:`remove_spurs`, :func:`merge_junctions`), joint placement along them
(:func:`place_joints`: :func:`place_chain_joints`) and the finish with the hierarchy
(:func:`finish_skeleton`: :func:`merge_close_joints`, :func:`extend_leaves`,
:func:`build_hierarchy`). ``SkeletonOptions(method="paper")`` runs the literal steps instead.

One module a step: :mod:`.candidates` (stage 7), :mod:`.thinning` (8), :mod:`.graph` (stages
9-10), :mod:`.chains`, :mod:`.loops`, :mod:`.pruning`, :mod:`.joints` (placement along the
chains), :mod:`.placement` (the learned placement), :mod:`.symmetry`, :mod:`.outside` (bones
outside the mesh) and :mod:`.hierarchy`; :mod:`.steps` holds the stage functions, which the
pipeline runs in order (:func:`forcerig.pipeline.skeletonize`). The option type
:class:`SkeletonOptions` lives in :mod:`forcerig.core.options` and the result
:class:`Skeleton` in :mod:`forcerig.core.results`, which import no stage.

What the literal method gets wrong, and what fixes it here (``method="forcerig"``; a rule a
user would turn is an option of :class:`SkeletonOptions`, the others are constants beside the
code that uses them, each measured in ``benchmarks/quality/ablation.md``):

* limbs shrink to one joint, since thinning never keeps a non-candidate end point: the
  thinning keeps curve ends, they become candidates, and ``tip_ratio`` moves the end joint
  out towards the tip;
* transitive grouping merges a whole ring or torso into one hub: the ball grouping groups
  around the lowest-force candidate only, within its own surface distance (at least
  ``min_group_radius``), and never through another member, so a group cannot chain along a
  limb;
* thin parts leave sheets of points and hundreds of joints: the thinning keeps simple points
  only (so sheets thin to curves), does not keep every noise minimum of a sheet, and keeps
  only curve ends that stand alone (:data:`forcerig.skeleton.thinning.END_ISOLATION`, not the ragged
  rim of a sheet); a clump of branch points is one candidate and one joint
  (:data:`.pruning.JUNCTION_RATIO`); chains drop the joints that mark only where they are
  thick; and the spur tests (``spur_ratio`` against :func:`spread_radius`, which sees a
  sheet's width, and the sheet, length, thickness and protrusion constants of
  :mod:`.pruning`) prune twigs, so the joint count follows the articulation;
* joints sit where the shape is thick, not where it bends: ``bend_tolerance`` puts a joint at
  the sharpest bend of each chain (and wherever a bone would leave the mesh), ``limb_root``
  puts one where a limb leaves the body (hips, shoulders, neck; not along the torso's links
  unless ``link_roots``), ``constriction`` one at each narrowing (wrists, ankles), and
  ``bone_length`` spaces joints evenly along long chains such as a spine or a tail;
* a symmetric model should get a symmetric skeleton, but thinning breaks ties in grid order:
  a mirror plane of the interior (:func:`mirror_plane`, :data:`.symmetry.MIRROR_IOU`) moves
  mirror-paired joints to mirror positions (:func:`symmetrize_joints`);
* a bone must run inside the shape it animates: parts the voxels do not connect hang from a
  joint they reach through the mesh rather than from the nearest across air, a clump of
  joints merges into one whose bones stay inside (:func:`bones_outside` measures, by winding
  numbers, the fraction of each bone outside the mesh), and a skeleton that still has bones
  more than a quarter outside (parts modelled apart and floating, parts thinner than a voxel)
  comes with a :class:`BonesOutsideWarning` saying how many.
"""

from __future__ import annotations

from ..core.options import SkeletonOptions
from ..core.results import Skeleton
from .chains import Chain, JointGraph, arc_lengths, chain_degrees, chains_of
from .graph import (GROUPINGS, ThinnedGraph, branch_points, connect_candidates, end_points,
                    group_candidates, link_parts, merge_groups, thinned_graph, voxel_adjacency)
from .hierarchy import build_hierarchy, drop_small_parts, join_refined
from .joints import extend_leaves, merge_close_joints, place_chain_joints
from .loops import euler_loops, fold_flat_loops
from .outside import BonesOutsideWarning, OUTSIDE_FRACTION, bones_outside, surface_voxels
from .pruning import merge_junctions, prune_sheet_forks, remove_spurs, spread_radius
from .steps import (CandidateLinks, CleanedChains, ThinnedInterior, clean_up_chains,
                    finish_skeleton, group_joints, joint_candidates, link_candidates,
                    place_joints, refined_skeletons, thin_interior)
from .symmetry import grid_mirror_plane, mirror_limbs, mirror_plane, symmetrize_joints

__all__ = [
    "BonesOutsideWarning",
    "CandidateLinks",
    "Chain",
    "CleanedChains",
    "GROUPINGS",
    "JointGraph",
    "OUTSIDE_FRACTION",
    "Skeleton",
    "SkeletonOptions",
    "ThinnedGraph",
    "ThinnedInterior",
    "arc_lengths",
    "bones_outside",
    "branch_points",
    "build_hierarchy",
    "chain_degrees",
    "chains_of",
    "clean_up_chains",
    "connect_candidates",
    "drop_small_parts",
    "end_points",
    "euler_loops",
    "extend_leaves",
    "finish_skeleton",
    "fold_flat_loops",
    "grid_mirror_plane",
    "group_candidates",
    "group_joints",
    "join_refined",
    "joint_candidates",
    "link_candidates",
    "link_parts",
    "merge_close_joints",
    "merge_groups",
    "merge_junctions",
    "mirror_limbs",
    "mirror_plane",
    "place_chain_joints",
    "place_joints",
    "refined_skeletons",
    "prune_sheet_forks",
    "remove_spurs",
    "spread_radius",
    "surface_voxels",
    "symmetrize_joints",
    "thin_interior",
    "thinned_graph",
    "voxel_adjacency",
]
