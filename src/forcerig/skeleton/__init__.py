"""Stages 7-13: the animation skeleton from the force field (paper §3.3).

The paper's steps, in its order (each a stage function of :mod:`.steps`, usable on its own):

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

One module a step: :mod:`.graph` (stages 9-10), :mod:`.chains`, :mod:`.loops`, :mod:`.pruning`,
:mod:`.joints` (placement along the chains), :mod:`.symmetry`, :mod:`.outside` (bones outside
the mesh) and :mod:`.hierarchy`; :mod:`.steps` holds the stage functions and runs them in order
(:func:`skeletonize`). The option type :class:`SkeletonOptions` lives in :mod:`.options` and the
result :class:`Skeleton` in :mod:`forcerig.core.results`, which import no stage. Every name is
importable from here, loaded on first use, so ``from forcerig.skeleton import Skeleton`` loads
no stage.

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

import importlib

#: Where each name lives: loaded on first use, so that importing the result or option
#: types (``from forcerig.skeleton import Skeleton``) loads no stage.
_HOMES = {
    "Skeleton": "result",
    "SkeletonOptions": "options",
    "GROUPINGS": "graph",
    "ThinnedGraph": "graph",
    "thinned_graph": "graph",
    "voxel_adjacency": "graph",
    "branch_points": "graph",
    "end_points": "graph",
    "connect_candidates": "graph",
    "group_candidates": "graph",
    "merge_groups": "graph",
    "link_parts": "graph",
    "JointGraph": "chains",
    "Chain": "chains",
    "chains_of": "chains",
    "arc_lengths": "chains",
    "chain_degrees": "chains",
    "remove_spurs": "pruning",
    "spread_radius": "pruning",
    "merge_junctions": "pruning",
    "prune_sheet_forks": "pruning",
    "euler_loops": "loops",
    "fold_flat_loops": "loops",
    "bones_outside": "outside",
    "surface_voxels": "outside",
    "BonesOutsideWarning": "outside",
    "OUTSIDE_FRACTION": "outside",
    "place_chain_joints": "joints",
    "merge_close_joints": "joints",
    "extend_leaves": "joints",
    "build_hierarchy": "hierarchy",
    "drop_small_parts": "hierarchy",
    "join_refined": "hierarchy",
    "mirror_plane": "symmetry",
    "symmetrize_joints": "symmetry",
    "mirror_limbs": "symmetry",
    "grid_mirror_plane": "symmetry",
    "skeletonize": "steps",
    "CleanedChains": "steps",
    "clean_chains": "steps",
    "joint_candidates": "steps",
    "thin_interior": "steps",
    "ThinnedInterior": "steps",
    "link_candidates": "steps",
    "CandidateLinks": "steps",
    "group_joints": "steps",
    "clean_up_chains": "steps",
    "place_joints": "steps",
    "finish_skeleton": "steps",
}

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
    "joint_candidates",
    "thin_interior",
    "ThinnedInterior",
    "link_candidates",
    "CandidateLinks",
    "group_joints",
    "clean_up_chains",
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
    "link_parts",
    "GROUPINGS",
]


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_HOMES))
