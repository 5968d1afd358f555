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

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from .candidates import force_minima
from .defaults import DEFAULT_METHOD, DEFAULT_PLACEMENT, METHODS
from .errors import InputError, OptionError
from .model import read_only
from .thinning import KEEP_EVERY_END, thin
from .thinning import label as label_parts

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
]

GROUPINGS = ("ball", "transitive")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """An animation skeleton: a tree of joints, in the input's coordinates.

    Attributes
    ----------
    positions : (j, 3) float64
        Joint positions in the input mesh's own coordinates.
    parents : (j,) int64
        Parent of each joint, -1 for the root (joint 0). Parents come before children.
    names : tuple of str
        Stable joint names: ``root``, ``joint_01``, ...
    surface_distance : (j,) float64
        Shortest distance from each joint to the surface (input units), from the force field.
    force : (j,) float64
        Repulsive force magnitude at each joint (unit-cube units, paper §3.1).
    edges : (e, 2) int64
        The skeleton's own graph, which may hold loops (a torus gives one); the hierarchy is a
        spanning tree of it. Each row is a pair of joint indices, lower first.
    """

    positions: np.ndarray
    parents: np.ndarray
    names: tuple
    surface_distance: np.ndarray
    force: np.ndarray
    edges: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.parents)

    @property
    def bones(self) -> np.ndarray:
        """``(j - 1, 2) int64``: (parent, child) for every joint but the root."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[child], child], axis=1).astype(np.int64)

    @property
    def children(self) -> list[list[int]]:
        kids: list[list[int]] = [[] for _ in range(self.n_joints)]
        for child, parent in enumerate(self.parents):
            if parent >= 0:
                kids[int(parent)].append(child)
        return kids


@dataclass(frozen=True)
class SkeletonOptions:
    """Options of the skeleton stages (paper §3.3), one set of defaults for every model.

    Lengths marked *voxels* are multiples of the grid's voxel size; lengths marked *unit* are
    fractions of the unit cube the model is scaled into (its longest side is 1).

    Attributes
    ----------
    method : {"forcerig", "paper"}
        ``forcerig`` runs the paper's steps with every fix below; ``paper`` runs the literal
        steps (rules 1 and 2, border points only, transitive grouping, no clean-up but
        ``min_joint_spacing``) and ignores the fields marked (forcerig), see :meth:`paper`.
    border_only : bool, default True
        Thinning removes only border points in each pass (:mod:`forcerig.thinning`).
    keep_holes : bool, default True
        (forcerig) Thinning keeps points whose removal would open a hole (simple-point test).
    keep_ends : bool, default True
        (forcerig) Thinning keeps curve ends, so limbs keep their length.
    thinning_keeps_minima : bool, default False
        (forcerig; True in the paper) Rule 1 of the thinning: force minima are never removed.
        In a thin sheet the field has a minimum every few voxels and rule 1 turns each into a
        twig of the skeleton; without it thinning keeps only curves, ends and topology, and
        each minimum is moved to the nearest thinned point (when its ball reaches it) to take
        part in the grouping as the paper's candidates do.
    end_isolation : int, default 3
        (forcerig) A curve end is kept only when at most this many other points remain within
        two voxels of it (:func:`forcerig.thinning.thin`); 124
        (:data:`forcerig.thinning.KEEP_EVERY_END`) keeps every end.
    end_candidates : bool, default True
        (forcerig) Curve ends of the thinned set become joint candidates (as branch points do).
    merge_branch_clusters : bool, default True
        (forcerig) 26-connected branch points form one candidate, their lowest-force point.
    grouping : {"ball", "transitive"}, default "ball"
        (forcerig; the paper's is ``transitive``) How candidates are grouped; see
        :func:`group_candidates`.
    group_factor : float, default 1.0
        Two candidates group when one lies within ``group_factor`` times the other's shortest
        distance to the surface (the paper's rule at 1.0).
    min_group_radius : float, default 1.5
        (forcerig) Voxels; the smallest grouping radius, so that candidates in parts thinner
        than a voxel or two still group.
    simplify_chains : bool, default True
        (forcerig) Joints with exactly two neighbours are dropped; joints along chains are then
        placed by ``bend_tolerance`` and ``max_bone_length``.
    spur_ratio : float, default 1.0
        (forcerig) A leaf chain is a spur, and removed, when its length plus the leaf's surface
        distance is less than ``spur_ratio`` times the body's extent at the branch joint it
        hangs from (:func:`spread_radius`, about 2.2 radii on a tube, or its surface distance
        without ``sheet_aware_spurs``): it then ends inside or just outside the body there
        (:func:`remove_spurs`). 0 keeps every spur.
    sheet_aware_spurs : bool, default True
        (forcerig) Measure the body at a branch joint by :func:`spread_radius` (a sheet's
        half-width) rather than by the surface distance (its half-thickness) in the spur test.
    sheet_ratio : float, default 6.0
        (forcerig, with ``sheet_aware_spurs``) A leaf chain whose leaf lies inside a sheet
        (its :func:`spread_radius` more than this many times its surface distance; a tube's end
        gives about 2-3) is a spur unless it reaches twice as far (:func:`remove_spurs`). 0
        disables. 8 leaves twigs in the bat's wings (59 joints where the artist used 23); 4
        prunes them (49) but also cuts three of the four legs of ``spot`` (a fat cartoon cow
        whose short legs join a wide belly) and an ear of ``cheburashka``; 6 keeps every leg of
        spot and every limb of the shared meshes while the bat gets 54.
    min_limb_length : float, default 0.06
        (forcerig) Unit; leaf chains shorter than this are removed too (shortest first), which
        prunes the twigs a thin sheet (a wing, an ear, a cape) thins into.
    limb_protrusion : float, default 1.4
        (forcerig) A leaf chain (its leaf not in a sheet) hanging from a thick branch joint
        (surface distance at least two voxels) is a limb, whatever ``spur_ratio`` says, when
        the leaf's distance from the joint plus its own surface distance exceeds this many
        times the body's extent from the joint the opposite way (:func:`remove_spurs`).
        Short legs under a long belly meet at a hub whose :func:`spread_radius` is the
        belly's length, which they do not reach, though they reach well past the belly's
        far side; a thinning spur on a blob or a box reaches about as far as the body does
        the other way (measured: at most 1.25 times on nut's corners, 1.53 on spot's hind
        legs). On the shared data it keeps spot's four legs and the trex's arms; 0 disables.
    min_limb_thickness : float, default 1.0
        (forcerig) Voxels; a leaf chain whose surface distance stays below this all along,
        its branch joint included, is removed (:func:`remove_spurs`): it is a twig of a part
        thinner than about two voxels that forks within itself (an axe's blade, a flat prop, a
        wing's membrane), where the voxels cannot tell a limb from the arbitrary curves
        thinning leaves in a sheet. A thin limb off a thick body (a finger, a small arm, a
        flipper) is kept, since its chain starts in the body. After each removal the fork
        joins its last two chains, so such a part keeps one chain from where it meets the
        thicker body. 0 disables. On the shared rigs (``benchmarks/quality_report.py``),
        against 0: worst CD-J2J dwarf 0.0841 -> 0.0578 (its axe's blade) and
        robot_expressive 0.0837 -> 0.0787 (an eyebrow), bat 0.0746 -> 0.0721; median CD-B2B
        0.0284 -> 0.0275, precision 0.866 -> 0.882, CD-J2J and recall unchanged. 1.5 also
        cuts the dwarf's fingers (0.0591); 0.8 keeps the bat's twigs.
    junction_ratio : float, default 1.5
        (forcerig) A chain between two branch joints shorter than this times their larger
        surface distance is contracted, so limbs that meet in a clump of branch points meet in
        one joint (:func:`merge_junctions`). 0 disables.
    sheet_fork_ratio : float, default 4.0
        (forcerig, with ``sheet_aware_spurs``) Where two or more leaf chains lying in a sheet
        (nine tenths of their points with a :func:`spread_radius` more than this many times
        their surface distance, or a voxel if less; or, in a part thinner than
        ``min_limb_thickness`` all along, half of them with voxels spreading in two
        dimensions) leave one branch joint in the sheet, only the longest is kept, repeated
        up the sheet's tree, so a wing or a fin keeps one chain along its long direction
        instead of twigs towards its rim (:func:`prune_sheet_forks`); run before
        :func:`remove_spurs` and again after :func:`merge_junctions`. A tube gives 2.2 to
        3.6 along its chain, a sheet ten half-thicknesses up to its half-width. 0 disables.
        On the shared rigs (``benchmarks/quality_report.py``), with ``sheet_fork_balance``,
        against 0: median CD-J2J 0.0403 -> 0.0398, CD-B2B, precision, recall, joint ratio
        and skin L1 unchanged; quaternius_bat 54 -> 49 joints (CD-J2J 0.0721 -> 0.0715: the
        twigs of its wings), quaternius_dolphin 23 -> 20 (0.0419 -> 0.0386: its flukes).
        Counting every point thinner than ``min_limb_thickness`` as in a sheet cut the thin
        legs of ``spider_assimp`` off its flat body.
    sheet_fork_balance : float, default 0.8
        (forcerig, with ``sheet_fork_ratio``) Where a chain not in a sheet (a tail) ends in a
        fork of sheet twigs only, the two longest within this ratio of each other's length
        (a whale's flukes, a fish's tail fin: two equal flat lobes, no long direction to
        follow), every twig is removed and the chain ends at the fork, instead of running on
        into one lobe. 0 disables.
    fold_loops : float, default 1.8
        (forcerig) Voxels; after :func:`merge_junctions`, a closed chain from a joint to
        itself that runs out and back beside itself (half its points within this distance
        of a point more than three voxels away along it) encloses no hole: the thinned image
        of a thin part touching the body through a sliver. It becomes the leaf chain out to
        its farthest point (:func:`fold_flat_loops`), not a ring cut at thirds. 0 disables.
        On the shared rigs (``benchmarks/quality_report.py``), against 0: robot_expressive
        (an eyebrow, a foot) 50 -> 47 joints, CD-J2J 0.0787 -> 0.0760 (the worst model),
        CD-B2B 0.0506 -> 0.0466; no other model changes (the dwarf's loop, a quarter of its
        points beside itself, stays).
    remove_extra_loops : bool, default True
        (forcerig) Keep only as many loops as the thinned shape has tunnels (its first Betti
        number, from its Euler characteristic); cycles made by merging connections are cut.
    loop_min_thickness : float, default 0.0
        (forcerig) Voxels; before ``remove_extra_loops``, every loop of the chain graph that
        passes through a point of surface distance below this is cut there, at its thinnest
        point (:func:`open_thin_loops`): a genuine tunnel (a handle, a torus) is ringed by a
        solid several voxels thick, a voxel tunnel where two parts touch closes through a
        sliver. 0 keeps every loop the shape's tunnel count allows. Off: on the shared rigs
        the dwarf's loops (beard on chest, shoulder pads on arms; slivers of 0.09-0.12
        voxels) carry joints the artist has there too, and once opened their pieces are
        pruned: against 0 (with the other defaults), 0.1 gives dwarf 0.0578 -> 0.0587,
        robot_expressive 0.0787 -> 0.0780, trex 0.0398 -> 0.0368, median CD-B2B 0.0275 ->
        0.0265; 0.5 or 1 gives dwarf 0.070-0.071 (0.103-0.107 without
        ``min_limb_thickness``).
    bend_tolerance : float, default 0.15
        (forcerig) A chain gets a joint at its farthest point from the straight bone when that
        distance exceeds ``bend_tolerance`` times the bone's length (and one voxel), repeated on
        the halves; also wherever the straight bone would leave the mesh. 0 disables both.
    limb_root : float, default 1.0
        (forcerig) Each chain gets a joint where it leaves a branch joint, this many times the
        branch's surface distance along it: hips, shoulders, the base of a neck or tail
        (:func:`place_chain_joints`). 0 disables.
    link_roots : bool, default False
        (forcerig) ``limb_root`` joints also on chains between two branch joints, such as a
        spine between the hips and the shoulders, at both ends. A limb leaves the body where
        it leaves the branch joint's ball, but a link of the torso leaves one hub only to enter
        the next: its joints are placed by the spacing and bend rules, as an animator spaces a
        spine, rather than one body radius from each hub (which gave a quadruped's spine four
        unevenly spaced joints between hips and shoulders where artists put one or two). On the
        shared rigs (``benchmarks/quality_report.py``), against ``True`` (the former rule):
        median CD-J2J 0.0412 -> 0.0403, joint ratio 1.28 -> 1.21 (bat 2.48 -> 2.43), CD-B2B
        0.0281 -> 0.0284, precision 0.873 -> 0.866, recall unchanged; the worst CD-J2J
        moves from robot_expressive 0.0825 to dwarf 0.0856 (0.0802 with ``True``).
    constriction : float, default 0.3
        (forcerig) Chains get a joint at each narrowing of the body, where the surface
        distance dips by at least this fraction below the widest point on both sides (a wrist,
        an ankle, a neck; :func:`place_chain_joints`). 0 disables.
    max_bone_length : float, default 0.3
        (forcerig) Unit; chains longer than this get evenly spaced joints along their path, so
        that no bone of a chain is longer. 0 disables.
    bone_length : float, default 0.2
        (forcerig) Unit; the bone length a long chain is cut to: a chain (between the joints
        the other rules placed) of length ``L`` is cut into ``round(L / bone_length)`` equal
        bones, or more when ``max_bone_length`` asks, so a spine or a tail gets joints at a
        regular spacing relative to its own length (a chain 1.4 times ``bone_length`` long
        keeps one bone rather than getting two short ones); a limb's last bone, lengthened to
        its tip by ``tip_ratio``, is cut to at most this length (:func:`extend_leaves`). 0
        leaves ``max_bone_length`` alone.
        On the shared rigs (``benchmarks/quality_report.py``), against cutting every chain
        longer than 0.2 (the former rule): median CD-J2J 0.0426 -> 0.0412, CD-B2B 0.0290 ->
        0.0287, joint ratio 1.32 -> 1.31, recall unchanged.
    tip_ratio : float, default 0.7
        (forcerig) Limb end joints move out along their bone while the surface distance stays
        above this fraction of theirs (:func:`extend_leaves`), so a limb's last joint reaches
        its cap instead of stopping a radius short. 0 disables. On the shared rigs
        (benchmarks/skeleton_report.py) 0.7 is about neutral (median artist-to-ours distance
        0.029 -> 0.027 of the diagonal, precision 0.637 -> 0.627, recall 0.591 both); 0.5
        went too far out (artists end most limbs at a wrist or an ankle).
    symmetry : float, default 0.9
        (forcerig) When the interior voxels are mirror-symmetric about a plane normal to a grid
        axis through their centre of mass (the fraction of voxels whose mirror image is an
        interior voxel too, intersection over union, at least this; :func:`mirror_plane`),
        mirror-paired joints are moved to mirror positions (each pair to the mean of one and
        the other's reflection) and joints on the plane onto it (:func:`symmetrize_joints`):
        thinning removes points in force order and breaks ties in grid order, so the two
        halves of a symmetric body come out slightly different. 0 disables.
    min_part_extent : int, default 3
        (forcerig) Voxels; joints in a part the voxels do not connect to the rest are dropped
        when the part spans fewer voxels than this along every grid axis (a stray voxel at a
        horn's tip), rather than hung from the body by a bone through empty space
        (:func:`drop_small_parts`); the largest part always keeps its joints. 1 keeps every
        part's joints.
    part_attachment : {"nearest", "root"}, default "nearest"
        Parts the voxels do not connect each get a root that hangs from the nearest joint of
        the parts joined before (``nearest``) or from the skeleton's root (``root``); see
        :func:`build_hierarchy`.
    min_joint_spacing : float, default 1.5
        Voxels; bones shorter than this are contracted into their lower-force joint
        (:func:`merge_close_joints`); joints are distinct voxel centres, so no two are closer
        than a voxel.
    mirror_limbs : bool, default False
        (forcerig, with ``symmetry``) On a mirror-symmetric interior, a limb the clean-up
        kept on one side gets back its mirror image where that was pruned
        (:func:`mirror_limbs`): spot's second horn. Off by default: on the 62 rigged models
        (``benchmarks/quality_report.py`` data, all placements at ``rules``) it changes six
        models and the medians go CD-J2J 0.0470 -> 0.0476, CD-B2B 0.0306 -> 0.0308, joint
        ratio 1.33 -> 1.35, stricter precision 0.625 -> 0.615 (quaternius_manta_ray 0.068 ->
        0.051, kaykit_rogue_hooded 0.059 -> 0.069): artists often leave the restored twig
        unrigged on both sides.
    placement : str, default "rules"
        (forcerig) How joints are placed along the cleaned chains (:func:`place_joints`):
        ``rules`` (``limb_root``, ``constriction``, ``bend_tolerance``, ``max_bone_length``
        and ``bone_length``, :func:`place_chain_joints`), ``even`` (a joint every four voxels
        along each chain, no learning), ``learned`` (the placement model shipped with
        forcerig, trained on 62 artists' rigs: which leaf chains an artist rigs, how many
        joints each chain gets and where; :mod:`forcerig.placement`), or the path of a
        placement file written by ``forcerig train``. Under grouped 5-fold cross-validation
        by source pack on the 62 models (``benchmarks/quality_report.py --cv``), medians:
        rules CD-J2J 0.047, CD-B2B 0.031, joint ratio 1.33 (13 models above 2), stricter
        precision / recall 0.62 / 0.51; learned 0.050, 0.032, 1.08 (5 above 2), 0.65 /
        0.50; even 0.042, 0.030, 2.11 (34 above 2), 0.60 / 0.54. The learned placement
        does not beat the rules on CD-J2J, so the rules stay the default.
    """

    method: str = DEFAULT_METHOD
    border_only: bool = True
    keep_holes: bool = True
    keep_ends: bool = True
    thinning_keeps_minima: bool = False
    end_isolation: int = 3
    end_candidates: bool = True
    merge_branch_clusters: bool = True
    grouping: str = "ball"
    group_factor: float = 1.0
    min_group_radius: float = 1.5
    simplify_chains: bool = True
    spur_ratio: float = 1.0
    sheet_aware_spurs: bool = True
    sheet_ratio: float = 6.0
    min_limb_length: float = 0.06
    limb_protrusion: float = 1.4
    min_limb_thickness: float = 1.0
    junction_ratio: float = 1.5
    sheet_fork_ratio: float = 4.0
    sheet_fork_balance: float = 0.8
    fold_loops: float = 1.8
    remove_extra_loops: bool = True
    loop_min_thickness: float = 0.0
    bend_tolerance: float = 0.15
    limb_root: float = 1.0
    link_roots: bool = False
    constriction: float = 0.3
    max_bone_length: float = 0.3
    bone_length: float = 0.2
    tip_ratio: float = 0.7
    symmetry: float = 0.9
    min_part_extent: int = 3
    part_attachment: str = "nearest"
    min_joint_spacing: float = 1.5
    mirror_limbs: bool = False
    placement: str = DEFAULT_PLACEMENT

    def __post_init__(self):
        if not isinstance(self.mirror_limbs, (bool, np.bool_)):
            raise OptionError(f"mirror_limbs must be True or False, got {self.mirror_limbs!r}")
        if not isinstance(self.placement, str) or not self.placement:
            raise OptionError(f"placement must be rules, even, learned or the path of a "
                              f"placement file, got {self.placement!r}")
        if self.method not in METHODS:
            raise OptionError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.part_attachment not in ("nearest", "root"):
            raise OptionError(f"part_attachment must be nearest or root, got "
                              f"{self.part_attachment!r}")
        if self.grouping not in GROUPINGS:
            raise OptionError(
                f"grouping must be one of {', '.join(GROUPINGS)}, got {self.grouping!r}")
        if not isinstance(self.min_part_extent, (int, np.integer)) or self.min_part_extent < 1:
            raise OptionError(f"min_part_extent must be an integer >= 1, got "
                              f"{self.min_part_extent!r}")
        if (not isinstance(self.end_isolation, (int, np.integer))
                or not 0 <= self.end_isolation <= KEEP_EVERY_END):
            raise OptionError(f"end_isolation must be an integer in [0, {KEEP_EVERY_END}], got "
                              f"{self.end_isolation!r}")
        for name in ("group_factor", "min_group_radius", "spur_ratio", "min_limb_length",
                     "limb_protrusion",
                     "junction_ratio", "tip_ratio", "sheet_ratio", "limb_root",
                     "bend_tolerance", "max_bone_length", "min_joint_spacing",
                     "constriction", "symmetry", "bone_length", "loop_min_thickness",
                     "min_limb_thickness", "sheet_fork_ratio",
                     "sheet_fork_balance", "fold_loops"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise OptionError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.group_factor <= 0:
            raise OptionError(f"group_factor must be > 0, got {self.group_factor!r}")

    @classmethod
    def paper(cls) -> "SkeletonOptions":
        """The literal steps of the paper (what ``method="paper"`` runs)."""
        return cls(method="paper").effective()

    def effective(self) -> "SkeletonOptions":
        """These options with the (forcerig) fields set to the paper's literal steps when
        ``method == "paper"``; unchanged otherwise."""
        if self.method != "paper":
            return self
        return dataclasses.replace(
            self, keep_holes=False, keep_ends=False, end_isolation=KEEP_EVERY_END,
            thinning_keeps_minima=True, end_candidates=False, merge_branch_clusters=False,
            grouping="transitive", min_group_radius=0.0, simplify_chains=False, spur_ratio=0.0,
            sheet_aware_spurs=False, sheet_ratio=0.0, min_limb_length=0.0, limb_protrusion=0.0,
            min_limb_thickness=0.0, remove_extra_loops=False, loop_min_thickness=0.0,
            junction_ratio=0.0, tip_ratio=0.0, bend_tolerance=0.0,
            sheet_fork_ratio=0.0, fold_loops=0.0,
            max_bone_length=0.0, limb_root=0.0, constriction=0.0, symmetry=0.0,
            bone_length=0.0, min_part_extent=1, mirror_limbs=False)


# --------------------------------------------------------------------------------------------
# Graph of the thinned points


@dataclass(frozen=True, eq=False)
class ThinnedGraph:
    """The thinned points and their 26-adjacency.

    Attributes
    ----------
    voxels : (n, 3) int64
        Grid indices of the thinned points, in C order.
    positions : (n, 3) float64
        Unit-cube centres.
    shortest : (n,) float64
        Shortest distance to the surface (unit).
    force : (n,) float64
        Force magnitude.
    adjacency : (n, n) scipy.sparse.csr_matrix
        Symmetric; the Euclidean distance between 26-neighbours (unit).
    voxel_size : float
        The grid's voxel edge (unit).
    """

    voxels: np.ndarray
    positions: np.ndarray
    shortest: np.ndarray
    force: np.ndarray
    adjacency: csr_matrix
    voxel_size: float

    @property
    def degree(self) -> np.ndarray:
        return np.diff(self.adjacency.indptr)


def thinned_graph(field, thinned: np.ndarray) -> ThinnedGraph:
    """Collect the thinned points with their field values and 26-adjacency.

    Parameters
    ----------
    field : ForceField
    thinned : (nx, ny, nz) bool
        A subset of ``field.grid.interior``.

    Returns
    -------
    ThinnedGraph

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("based on the connectivity among the rest points").
    """
    grid = field.grid
    voxels = _argwhere(thinned).astype(np.int64)
    lookup = grid.row_index
    rows = lookup[tuple(voxels.T)]
    if (rows < 0).any():
        raise InputError("thinned points must be interior voxels")
    return ThinnedGraph(
        voxels=voxels,
        positions=grid.centers[rows],
        shortest=np.asarray(field.shortest, dtype=np.float64)[rows],
        force=np.asarray(field.magnitude, dtype=np.float64)[rows],
        adjacency=voxel_adjacency(voxels, grid.voxel_size),
        voxel_size=float(grid.voxel_size),
    )


# The 27 steps to a voxel's neighbours (and itself), C order, and their lengths in voxels.
_OFFSETS = np.argwhere(np.ones((3, 3, 3), bool)) - 1
_OFFSET_LENGTHS = [float(np.linalg.norm(offset)) for offset in _OFFSETS]


def voxel_adjacency(voxels: np.ndarray, voxel_size: float) -> csr_matrix:
    """26-adjacency of a voxel set as a sparse matrix of centre distances.

    Parameters
    ----------
    voxels : (n, 3) int
    voxel_size : float

    Returns
    -------
    (n, n) csr_matrix of float64
    """
    voxels = np.asarray(voxels, dtype=np.int64)
    n = len(voxels)
    if n == 0:
        return csr_matrix((0, 0))
    lo = voxels.min(axis=0) - 1
    shape = voxels.max(axis=0) - lo + 2
    lookup = np.full(tuple(shape), -1, dtype=np.int64)
    local = voxels - lo
    lookup[tuple(local.T)] = np.arange(n)
    offsets = _OFFSETS
    step = np.array([voxel_size * length for length in _OFFSET_LENGTHS])
    # One pass in numba straight to the canonical CSR arrays (what coo_matrix.tocsr gives).
    indptr, indices, data = _adjacency_csr(lookup, local, offsets, step)
    index_dtype = np.int32 if max(n, len(indices)) < np.iinfo(np.int32).max else np.int64
    return csr_matrix((data, indices.astype(index_dtype), indptr.astype(index_dtype)),
                      shape=(n, n))


@numba.njit(cache=True)
def _adjacency_csr(lookup, local, offsets, step):
    """CSR arrays of the 26-adjacency, each row's columns sorted (they come out sorted when
    the voxels are in C order, as thinned points are)."""
    n = local.shape[0]
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(26 * n, dtype=np.int64)
    data = np.empty(26 * n)
    e = 0
    for v in range(n):
        for o in range(27):
            if offsets[o, 0] == 0 and offsets[o, 1] == 0 and offsets[o, 2] == 0:
                continue
            u = lookup[local[v, 0] + offsets[o, 0], local[v, 1] + offsets[o, 1],
                       local[v, 2] + offsets[o, 2]]
            if u >= 0:
                slot = e
                while slot > indptr[v] and indices[slot - 1] > u:
                    indices[slot] = indices[slot - 1]
                    data[slot] = data[slot - 1]
                    slot -= 1
                indices[slot] = u
                data[slot] = step[o]
                e += 1
        indptr[v + 1] = e
    return indptr, indices[:e].copy(), data[:e].copy()


# --------------------------------------------------------------------------------------------
# Step 3: branch points and connection


def branch_points(graph: ThinnedGraph, *, merge_clusters: bool):
    """Thinned points with more than two thinned neighbours (paper §3.3, third paragraph).

    Parameters
    ----------
    graph : ThinnedGraph
    merge_clusters : bool
        One candidate per 26-connected clump of branch points, its lowest-force point (ties:
        first in C order). A junction of curves in a voxel set is often a clump of a few
        points with three or more neighbours each; one joint stands for it.

    Returns
    -------
    points : (b,) int64
        Indices into ``graph.voxels`` of the candidates, ascending.
    owner : (n,) int64
        For every thinned point, the candidate (an entry of ``points``) whose clump it is in,
        -1 for points outside any clump; without ``merge_clusters`` each branch point owns
        itself.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("we add the points that have more than two neighbor points
       to joints candidates").
    """
    branch = np.flatnonzero(graph.degree > 2)
    owner = np.full(len(graph.voxels), -1, dtype=np.int64)
    if not merge_clusters or len(branch) == 0:
        owner[branch] = branch
        return branch, owner
    # The links among the branch points alone.
    slot = np.full(len(graph.voxels), -1, dtype=np.int64)
    slot[branch] = np.arange(len(branch))
    rows, cols = _links(graph.adjacency)
    inside = (slot[rows] >= 0) & (slot[cols] >= 0)
    n_clusters, label = _link_parts(len(branch), slot[rows[inside]], slot[cols[inside]])
    order = np.lexsort((branch, graph.force[branch]))
    chosen = np.full(n_clusters, -1, dtype=np.int64)
    for i in order:
        if chosen[label[i]] < 0:
            chosen[label[i]] = branch[i]
    owner[branch] = chosen[label]
    return np.sort(chosen), owner


def end_points(graph: ThinnedGraph) -> np.ndarray:
    """Thinned points with exactly one thinned neighbour: the ends of curves (limb tips).

    Parameters
    ----------
    graph : ThinnedGraph

    Returns
    -------
    (e,) int64
        Indices into ``graph.voxels``, ascending.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the fix for limbs that shrink; see the module docstring).
    """
    return np.flatnonzero(graph.degree == 1)


def connect_candidates(graph: ThinnedGraph, candidates: np.ndarray,
                       owner: np.ndarray | None = None) -> np.ndarray:
    """Join candidates that a path of thinned points links without passing another candidate.

    This is the paper's breadth-first search from every candidate that stops at the first
    candidates it meets, computed at once: the non-candidate thinned points fall into
    26-connected runs, and every two candidates next to the same run (or next to each other)
    are joined.

    Parameters
    ----------
    graph : ThinnedGraph
    candidates : (c,) int
        Indices into ``graph.voxels``.
    owner : (n,) int, optional
        For each thinned point, the candidate (a thinned-point index in ``candidates``) it
        stands for, or -1: a clump of branch points is one candidate and a barrier as a whole
        (see :func:`branch_points`). Each candidate always stands for itself.

    Returns
    -------
    (e, 2) int64
        Pairs of positions in ``candidates`` (lower first), sorted, without duplicates.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("a breadth-first search algorithm is applied to connect
       those candidates").
    """
    candidates = np.asarray(candidates, dtype=np.int64)
    n = len(graph.voxels)
    position = np.full(n, -1, dtype=np.int64)
    position[candidates] = np.arange(len(candidates))
    slot = np.full(n, -1, dtype=np.int64)
    if owner is not None:
        owned = np.flatnonzero(np.asarray(owner) >= 0)
        slot[owned] = position[np.asarray(owner)[owned]]
    slot[candidates] = np.arange(len(candidates))
    adjacency = graph.adjacency.tocoo()
    a, b = adjacency.row, adjacency.col
    pairs = []
    direct = (slot[a] >= 0) & (slot[b] >= 0)
    pairs.append(np.stack([slot[a[direct]], slot[b[direct]]], axis=1))
    free_index = np.flatnonzero(slot < 0)
    if len(free_index):
        run_of = np.array(_runs(graph.adjacency, slot < 0), dtype=np.int64)
        touch = (run_of[a] >= 0) & (slot[b] >= 0)
        run_touch = _unique_rows(np.stack([run_of[a[touch]], slot[b[touch]]], axis=1))
        # Candidates next to one run: split the (run, candidate) rows by run, join all pairs.
        if len(run_touch):
            starts = np.flatnonzero(np.r_[True, np.diff(run_touch[:, 0]) != 0])
            sizes = np.diff(np.r_[starts, len(run_touch)])
            # Most runs join two candidates: their pairs at once (the pairs are sorted below).
            two = starts[sizes == 2]
            pairs.append(np.stack([run_touch[two, 1], run_touch[two + 1, 1]], axis=1))
            for s, size in zip(starts[sizes > 2], sizes[sizes > 2]):
                members = run_touch[s:s + size, 1]
                i, j = np.triu_indices(len(members), 1)
                pairs.append(np.stack([members[i], members[j]], axis=1))
    pairs = np.sort(np.concatenate(pairs).reshape(-1, 2), axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return _unique_rows(pairs.astype(np.int64))


def _runs(adjacency: csr_matrix, free: np.ndarray) -> list:
    """The connected parts of the ``free`` points of a symmetric graph (the thinned points'
    adjacency), numbered 0, 1, ... by their lowest point (as ``connected_components`` numbers
    them on the free points' submatrix); -1 elsewhere. A few hundred points: a walk in Python
    beats slicing the matrix."""
    indptr, indices = adjacency.indptr.tolist(), adjacency.indices.tolist()
    free = free.tolist()
    run_of = [-1] * len(free)
    runs = 0
    for start, is_free in enumerate(free):
        if not is_free or run_of[start] >= 0:
            continue
        run_of[start] = runs
        stack = [start]
        while stack:
            a = stack.pop()
            for b in indices[indptr[a]:indptr[a + 1]]:
                if free[b] and run_of[b] < 0:
                    run_of[b] = runs
                    stack.append(b)
        runs += 1
    return run_of


# --------------------------------------------------------------------------------------------
# Step 4: grouping and final joints


def group_candidates(positions: np.ndarray, shortest: np.ndarray, force: np.ndarray,
                     edges: np.ndarray, *, factor: float = SkeletonOptions.group_factor,
                     min_radius: float, method: str = SkeletonOptions.grouping) -> np.ndarray:
    """Group candidates by their shortest distance to the surface (paper §3.3).

    ``transitive`` is the paper read literally: candidates a and b are linked when
    ``|a - b| <= factor * max(shortest[a], shortest[b])`` (one lies within the other's distance
    to the surface), and groups are the connected parts of that relation, so a chain of
    candidates along a limb or a ring becomes one group.

    ``ball`` does not chain: candidates are taken in order of increasing force; each one not
    yet grouped starts a group and takes every ungrouped candidate that lies within its own
    radius ``max(factor * shortest, min_radius)`` and is reached from it along ``edges``
    through such candidates. A member never brings in candidates of its own, so a group is at
    most one ball of the body wide, and its first member has the lowest force of the group.

    Parameters
    ----------
    positions : (c, 3) float
    shortest : (c,) float
        Shortest distance to the surface.
    force : (c,) float
        Force magnitude; ties are broken by index.
    edges : (e, 2) int
        Connections between candidates (used by ``ball`` only).
    factor : float
    min_radius : float
        Smallest ball radius (``ball`` only), same units as ``positions``.
    method : {"ball", "transitive"}

    Returns
    -------
    (c,) int64
        Group label of each candidate, numbered 0, 1, ... in order of the groups' lowest-force
        member.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("we use the previous recorded shortest distance to the
       surface of each candidate joint to group those candidate joints").
    """
    positions = np.asarray(positions, dtype=np.float64)
    shortest = np.asarray(shortest, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    c = len(positions)
    order = np.lexsort((np.arange(c), force))
    label = np.full(c, -1, dtype=np.int64)
    if c == 0:
        return label
    if method == "transitive":
        radius = factor * np.where(np.isfinite(shortest), shortest, 0.0)
        tree = cKDTree(positions)
        pairs = tree.query_pairs(r=float(radius.max()) if c else 0.0, output_type="ndarray")
        if len(pairs):
            gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
            pairs = pairs[gap <= np.maximum(radius[pairs[:, 0]], radius[pairs[:, 1]])]
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        _, part = _link_parts(c, pairs[:, 0], pairs[:, 1])
        # Renumber by each group's lowest-force member.
        for i in order:
            if label[i] < 0:
                label[part == part[i]] = label.max() + 1
        return label
    if method != "ball":
        raise OptionError(f"grouping must be one of {', '.join(GROUPINGS)}, got {method!r}")
    neighbours = [[] for _ in range(c)]
    for a, b in np.asarray(edges, dtype=np.int64).reshape(-1, 2).tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    label = label.tolist()  # Python ints and floats in the loop; np.linalg.norm spelled out
    shortest = shortest.tolist()
    n_groups = 0
    for seed in order.tolist():
        if label[seed] >= 0:
            continue
        radius = max(factor * (shortest[seed] if math.isfinite(shortest[seed]) else 0.0),
                     min_radius)
        label[seed] = n_groups
        frontier = [seed]
        while frontier:
            nxt = []
            for a in frontier:
                for b in neighbours[a]:
                    if label[b] < 0:
                        gap = positions[b] - positions[seed]
                        if math.sqrt(gap.dot(gap)) <= radius:
                            label[b] = n_groups
                            nxt.append(b)
            frontier = nxt
        n_groups += 1
    return np.array(label, dtype=np.int64)


def merge_groups(label: np.ndarray, force: np.ndarray, edges: np.ndarray):
    """Merge the connections of each group and keep its lowest-force member (paper §3.3).

    Parameters
    ----------
    label : (c,) int
        Group of each candidate, from :func:`group_candidates`.
    force : (c,) float
    edges : (e, 2) int
        Connections between candidates.

    Returns
    -------
    joints : (g,) int64
        For each group, the candidate that becomes its joint (lowest force; ties by index).
    joint_edges : (f, 2) int64
        Connections between groups (lower first), sorted and without duplicates or self-loops.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("merge their connections. Then, in each group, we choose the
       one with minimal force value to be the final joint").
    """
    label = np.asarray(label, dtype=np.int64)
    force = np.asarray(force, dtype=np.float64)
    n_groups = int(label.max()) + 1 if len(label) else 0
    joints = np.full(n_groups, -1, dtype=np.int64)
    for i in np.lexsort((np.arange(len(label)), force)):
        if joints[label[i]] < 0:
            joints[label[i]] = i
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    grouped = np.sort(label[edges], axis=1)
    grouped = grouped[grouped[:, 0] != grouped[:, 1]]
    return joints, _unique_rows(grouped)


# --------------------------------------------------------------------------------------------
# Step 5: clean-up on chains of thinned points


@dataclass(frozen=True, eq=False)
class Chain:
    """A run of thinned points between two joints that are not simple links of a chain.

    Attributes
    ----------
    start, end : int
        Thinned-point indices of the two end joints (equal for a closed loop).
    path : (m,) int64
        Thinned-point indices from ``start`` to ``end`` inclusive.
    """

    start: int
    end: int
    path: np.ndarray

    def length(self, graph: ThinnedGraph) -> float:
        """Length along the path; kept, since the clean-up passes ask again on every round."""
        known = self.__dict__.get("_length")
        if known is not None and known[0] is graph:
            return known[1]
        steps = np.diff(graph.positions[self.path], axis=0)
        value = float(np.linalg.norm(steps, axis=1).sum())
        object.__setattr__(self, "_length", (graph, value))  # a cache, not a field
        return value


@dataclass(frozen=True, eq=False)
class JointGraph:
    """Joints on the thinned points and the bones between them.

    Attributes
    ----------
    joints : (j,) int64
        Thinned-point indices of the joints, ascending.
    edges : (e, 2) int64
        Pairs of positions in ``joints`` (lower first).
    """

    joints: np.ndarray
    edges: np.ndarray


def _paths_between(graph: ThinnedGraph, joints: np.ndarray, edges: np.ndarray) -> list:
    """Shortest thinned path (thinned-point indices) for each joint edge; None where none."""
    if len(edges) == 0:
        return []
    sources = np.unique(edges[:, 0])
    _, predecessors = dijkstra(graph.adjacency, directed=False, indices=joints[sources],
                               return_predecessors=True)
    row_of = {int(s): r for r, s in enumerate(sources)}
    predecessors = predecessors.tolist()  # walked one step at a time: Python ints
    joints = np.asarray(joints).tolist()
    paths = []
    for a, b in np.asarray(edges).tolist():
        pred = predecessors[row_of[a]]
        node, target = joints[b], joints[a]
        path = [node]
        while node != target and node >= 0:
            node = pred[node]
            path.append(node)
        paths.append(np.array(path[::-1], dtype=np.int64) if node >= 0 else None)
    return paths


def chains_of(graph: ThinnedGraph, joint_graph: JointGraph, force: np.ndarray,
              *, simplify: bool = SkeletonOptions.simplify_chains) -> list:
    """Turn bones into chains along the thinned points, dropping chain-link joints.

    A joint with exactly two bones only marks where the shape is thick (a force minimum), not
    where it articulates; with ``simplify`` such joints are dropped and the bones through them
    joined into one chain, whose joints :func:`place_chain_joints` then puts at bends and at
    regular spacing. A closed ring of such joints keeps its lowest-force joint as both ends.

    Parameters
    ----------
    graph : ThinnedGraph
    joint_graph : JointGraph
    force : (n,) float
        Force at every thinned point (``graph.force``).
    simplify : bool

    Returns
    -------
    list of Chain
        In a deterministic order. Joints without any bone are chains of one point.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (connections of the final joints); see the module docstring.
    """
    joints = joint_graph.joints
    edges = joint_graph.edges
    paths = _paths_between(graph, joints, edges)
    j = len(joints)
    degree = np.bincount(edges.ravel(), minlength=j) if len(edges) else np.zeros(j, np.int64)
    degree = degree.tolist()  # the walks below go over Python ints
    edge_list = edges.tolist()
    incident = [[] for _ in range(j)]
    for e, (a, b) in enumerate(edge_list):
        incident[a].append(e)
        incident[b].append(e)

    def oriented(e, frm):
        a, b = edge_list[e]
        path = paths[e]
        if path is None:  # no thinned path (should not happen): a straight bone
            path = np.array([joints[a], joints[b]], dtype=np.int64)
        return (path, int(b)) if frm == a else (path[::-1], int(a))

    chains = []
    used = [False] * len(edges)
    anchors = [i for i in range(j) if not simplify or degree[i] != 2]
    for i in range(j):
        if degree[i] == 0:
            chains.append(Chain(int(joints[i]), int(joints[i]), np.array([joints[i]])))

    def walk(start, e):
        pieces = []
        node = start
        while True:
            used[e] = True
            path, other = oriented(e, node)
            pieces.append(path if not pieces else path[1:])
            node = other
            if node in anchor_set:
                break
            nxt = [f for f in incident[node] if not used[f]]
            if not nxt:
                break
            e = nxt[0]
        return Chain(int(joints[start]), int(joints[node]), np.concatenate(pieces))

    anchor_set = set(anchors)
    for i in anchors:
        for e in incident[i]:
            if not used[e]:
                chains.append(walk(i, e))
    # Closed rings of chain links: anchor each at its lowest-force joint.
    while not all(used):
        ring_edges = np.flatnonzero(~np.array(used, dtype=bool))
        ring_joints = np.unique(edges[ring_edges].ravel())
        start = int(ring_joints[np.lexsort((ring_joints, force[joints[ring_joints]]))[0]])
        anchor_set.add(start)
        for e in incident[start]:
            if not used[e]:
                chains.append(walk(start, e))
    return chains


def chain_degrees(chains: list) -> dict:
    """How many chains end at each joint (a closed chain counts twice at its joint)."""
    degree: dict = {}
    for chain in chains:
        if len(chain.path) == 1:
            degree.setdefault(chain.start, 0)
            continue
        degree[chain.start] = degree.get(chain.start, 0) + 1
        degree[chain.end] = degree.get(chain.end, 0) + 1
    return degree


def _join_links(chains: list, join: bool = True) -> list:
    """Join the two chains at every end point that has exactly two (after a removal)."""
    if not join:
        return chains
    changed = True
    while changed:
        changed = False
        degree = chain_degrees(chains)
        for node, d in sorted(degree.items()):
            if d != 2:
                continue
            at = [k for k, c in enumerate(chains) if len(c.path) > 1 and node in (c.start, c.end)]
            if len(at) != 2:
                continue  # a closed loop through node: it stays its own anchor
            first, second = chains[at[0]], chains[at[1]]
            p = first.path if first.end == node else first.path[::-1]
            q = second.path if second.start == node else second.path[::-1]
            start = first.start if first.end == node else first.end
            end = second.end if second.start == node else second.start
            joined = Chain(int(start), int(end), np.concatenate([p, q[1:]]))
            chains = [c for k, c in enumerate(chains) if k not in at] + [joined]
            changed = True
            break
    return chains


def spread_radius(interior: np.ndarray, voxels: np.ndarray, voxel_size: float,
                  quantile: float = 0.9, n_directions: int = 100) -> np.ndarray:
    """How far the shape extends around each point, measured so that a sheet counts its width.

    From each voxel, walk along ``n_directions`` evenly spread directions until leaving the
    interior, and return the ``quantile`` of the exit distances. A fraction q = 1 - quantile
    of the directions goes farther than this distance D: on a tube of radius r, the directions
    within asin(r/D) of its axis, so D = r / sqrt(2 q) (2.2 r at the default); on a sheet of
    half-thickness t, those within asin(t/D) of its plane, so D = t / q (ten half-thicknesses)
    up to its half-width; on a ball, its radius. The surface distance of the force field, in
    contrast, is a sheet's half-thickness, which makes every twig of a thinned wing look like
    a limb.

    Parameters
    ----------
    interior : (nx, ny, nz) bool
    voxels : (n, 3) int
        Interior voxels to measure from.
    voxel_size : float
    quantile : float
        In (0, 1).
    n_directions : int

    Returns
    -------
    (n,) float64
        Same units as ``voxel_size``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 (rays shot radially from interior points), §3.3 (grouping by
       distance to the surface); see the module docstring for why sheets need more.
    """
    from .directions import sphere_directions

    interior = np.ascontiguousarray(interior, dtype=np.bool_)
    voxels = np.ascontiguousarray(np.asarray(voxels, dtype=np.int64).reshape(-1, 3))
    exits = _exit_steps(interior, voxels, sphere_directions(n_directions))
    if len(voxels) == 0:
        return np.zeros(0)
    # np.quantile's linear method, whose index and weight these are, per row in one kernel.
    index = (n_directions - 1) * quantile
    lower = min(int(np.floor(index)), n_directions - 2)
    return _row_quantiles(exits, lower, index - lower) * voxel_size


@numba.njit(cache=True)
def _row_quantiles(values, lower, weight):
    """``np.quantile(values, q, axis=1)`` (linear method) given its ``lower`` index and
    ``weight``, from the ``n - lower`` largest values of each row kept in order, not a sort
    of the row."""
    rows, n = values.shape
    keep = n - lower
    top = np.empty(keep)  # the largest so far, descending
    out = np.empty(rows)
    for r in range(rows):
        size = 0
        for i in range(n):
            x = values[r, i]
            if size == keep and x <= top[keep - 1]:
                continue
            slot = size if size < keep else keep - 1
            while slot > 0 and top[slot - 1] < x:
                top[slot] = top[slot - 1]
                slot -= 1
            top[slot] = x
            size = min(size + 1, keep)
        a, b = top[keep - 1], top[keep - 2]  # sorted[lower], sorted[lower + 1]
        difference = b - a
        out[r] = a + difference * weight if weight < 0.5 else b - difference * (1 - weight)
    return out


@numba.njit(cache=True)
def _exit_steps(interior, voxels, directions):
    """Distance (in voxels, steps of half a voxel) from each voxel centre out of the interior."""
    nx, ny, nz = interior.shape
    out = np.empty((voxels.shape[0], directions.shape[0]))
    for i in range(voxels.shape[0]):
        for d in range(directions.shape[0]):
            t = 0.0
            while True:
                t += 0.5
                x = int(np.floor(voxels[i, 0] + 0.5 + t * directions[d, 0]))
                y = int(np.floor(voxels[i, 1] + 0.5 + t * directions[d, 1]))
                z = int(np.floor(voxels[i, 2] + 0.5 + t * directions[d, 2]))
                if x < 0 or y < 0 or z < 0 or x >= nx or y >= ny or z >= nz:
                    break
                if not interior[x, y, z]:
                    break
            out[i, d] = t
    return out


def merge_junctions(graph: ThinnedGraph, chains: list, *, ratio: float,
                    join: bool = SkeletonOptions.simplify_chains) -> list:
    """Contract short chains between two branch joints into one junction.

    Where several limbs meet, the thinned curves seldom meet in one voxel: five arms of a star
    meet in two or three branch points a few voxels apart. A chain between two branch joints
    (three or more chains each) shorter than ``ratio`` times the larger surface distance at
    its ends lies inside one ball of the body; it is contracted into its lower-force end, and
    the other chains at the removed end are extended along it. Shortest first, repeated.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    ratio : float
        0 contracts nothing.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (grouping candidates by surface distance and merging their
       connections, here applied to the branch joints).
    """
    chains = list(chains)
    if ratio <= 0:
        return chains
    while True:
        degree = chain_degrees(chains)
        short = []
        for k, chain in enumerate(chains):
            a, b = chain.start, chain.end
            if a == b or len(chain.path) < 2 or degree[a] < 3 or degree[b] < 3:
                continue
            length = chain.length(graph)
            if length < ratio * max(graph.shortest[a], graph.shortest[b]):
                short.append((length, k))
        if not short:
            return chains
        _, k = min(short)
        chain = chains[k]
        keep, drop = (chain.start, chain.end)
        path = chain.path
        if (graph.force[drop], drop) < (graph.force[keep], keep):
            keep, drop, path = drop, keep, path[::-1]
        merged = []
        for i, other in enumerate(chains):
            if i == k:
                continue
            p = other.path
            start, end = other.start, other.end
            if start == drop:
                p, start = np.concatenate([path, p[1:]]), keep
            if end == drop:
                p, end = np.concatenate([p, path[::-1][1:]]), keep
            merged.append(Chain(int(start), int(end), p))
        chains = _join_links(merged, join)


def remove_spurs(graph: ThinnedGraph, chains: list, *, ratio: float, min_length: float,
                 sheet_ratio: float, protrusion: float, min_thickness: float,
                 spread: np.ndarray | None = None, interior: np.ndarray | None = None,
                 join: bool = SkeletonOptions.simplify_chains) -> list:
    """Remove leaf chains too short to be limbs (spurs of thinning, twigs of thinned sheets).

    A leaf chain from a branch joint b to a leaf l is a spur when
    ``length + shortest[l] < ratio * spread[b]`` (the shape it stands for ends within about
    ``ratio`` times the body's own extent at b: a bump, not a limb) or when
    ``length < min_length``. When the leaf lies inside a sheet, ``spread[l] > sheet_ratio *
    max(shortest[l], voxel)``, the first test uses twice ``ratio``: a curve of a thinned sheet
    stops in the middle of the sheet, where the end rule of thinning let it go, not at a limb's
    tip, and must reach twice as far to count as a limb. A leaf out of sheets whose branch
    joint is thick (surface distance of two voxels or more) is a limb, whatever the first
    test says, when ``|l - b| + shortest[l] > protrusion * e``, with ``e`` how far the
    interior goes from ``b`` straight away from ``l``: a limb sticks out farther than the body
    reaches the other way, while a bump or a box's corner, on a body about as thick either
    side of its medial point, does not (where short legs meet under a long belly, the
    body's extent at their hub is the belly's length, which they do not reach, while they
    reach well past its far side). A leaf chain whose surface distance stays below
    ``min_thickness`` all along, branch joint included, is a twig of a part too thin for the
    voxels to tell a limb in (an axe's blade). Removal repeats, shortest spur first,
    and a branch joint left with two chains joins them into one, so a thin sheet's tree of
    short twigs is pruned down to its few long branches (a wing's tips), as an iterated length
    pruning does.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    ratio : float
        0 turns the radius test off.
    min_length : float
        Unit; 0 turns the length test off.
    spread : (n,) float, optional
        The body's extent at every thinned point (:func:`spread_radius`); the surface
        distance ``graph.shortest`` when not given.
    sheet_ratio : float
        0 (or no ``spread``) turns the sheet test off.
    protrusion : float
        0 (or no ``interior``) turns the protrusion test off.
    interior : (nx, ny, nz) bool, optional
        The grid's interior, which the protrusion test walks.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).
    min_thickness : float
        Unit; 0 turns the thickness test off.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (refining the initial skeleton, Figure 2c).
    """
    if ratio <= 0 and min_length <= 0 and min_thickness <= 0:
        return list(chains)
    chains = list(chains)
    extent = graph.shortest if spread is None else np.asarray(spread, dtype=np.float64)
    voxel = graph.voxel_size
    while True:
        degree = chain_degrees(chains)
        spurs = []
        for k, chain in enumerate(chains):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            ends = (chain.start, chain.end)
            for leaf, branch in (ends, ends[::-1]):
                if degree[leaf] == 1 and degree[branch] >= 3:
                    length = chain.length(graph)
                    reach = length + graph.shortest[leaf]
                    # A leaf at the skin (a thin foot) has almost no surface distance; a
                    # voxel is the least a sheet's half-thickness can be told from.
                    in_sheet = (spread is not None and sheet_ratio > 0 and extent[leaf]
                                > sheet_ratio * max(graph.shortest[leaf], voxel))
                    # A twig ending inside a sheet must reach twice as far to count as a limb.
                    threshold = (2.0 if in_sheet else 1.0) * ratio * extent[branch]
                    if (reach < threshold and not (
                            protrusion > 0 and interior is not None and not in_sheet
                            and _protrudes(graph, interior, leaf, branch, protrusion))) \
                            or length < min_length \
                            or _flat(graph, chain.path, min_thickness):
                        spurs.append((length, k))
        if not spurs:
            return chains
        _, k = min(spurs)
        chains = _join_links([c for i, c in enumerate(chains) if i != k], join)


def prune_sheet_forks(graph: ThinnedGraph, chains: list, spread: np.ndarray, ratio: float, *,
                      balance: float, min_lobe: float, min_thickness: float,
                      fraction: float = 0.9, interior: np.ndarray | None = None,
                      join: bool = SkeletonOptions.simplify_chains) -> list:
    """Keep one chain of a flat part: of the leaf chains in a sheet that fork from one joint,
    the longest.

    A part thinner than its width (a wing, a fin, a plate) thins to a surface, which the end
    rule of thinning cuts down to a tree of curves wandering in it: a long one along the part
    and twigs off it towards its rim, each ending where its curve became isolated rather
    than at a limb's tip. Each twig is as long as the sheet is wide, so :func:`remove_spurs`
    (which measures the body by its width, :func:`spread_radius`) keeps the longer ones. An
    animator puts one chain along such a part's long direction. A leaf chain lies in a sheet
    when at least ``fraction`` of its points do (their :func:`spread_radius` more than
    ``ratio`` times their surface distance, or a voxel if less; a tube gives 2.2 to 3.6, a
    sheet ten half-thicknesses up to its half-width); where two or more such chains leave
    one branch joint, all but the longest are removed, shortest first, and a branch joint
    left with two chains joins them, so the pruning climbs the sheet's tree (a chain joined
    through the sheet competes at the next fork) until one chain leaves each fork: the
    sheet's longest path from where it meets the body. A limb of tube-like section (a leg, a
    finger, a tail) never counts as a sheet, however flat its neighbours. Where a chain out of
    sheets ends in a fork of about equally long sheet twigs (``balance``), no twig is the
    part's long direction, and all go.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    spread : (n,) float
        :func:`spread_radius` at every thinned point.
    ratio : float
        0 turns the pruning off.
    fraction : float
        In (0, 1]; the share of a chain's points that must lie in a sheet.
    balance : float
        Where every chain at a fork but one is a sheet twig, that one is not in a sheet, and
        the two longest twigs are within this ratio of each other's length, all the twigs
        are removed at once: the part ends in two equal flat lobes (a tail's flukes), and the
        chain ends at the fork. 0 disables.
    min_lobe : float
        Unit; ``balance`` asks the two longest twigs to be at least this long (shorter twigs
        are left to :func:`remove_spurs`' length test).
    min_thickness : float
        Unit; a chain (or a branch joint) whose surface distance stays below this all along
        lies in a sheet too when at least half of its points have 15 or more interior voxels
        in the 5 x 5 x 5 block around them (a voxel sheet through the block holds 25, a voxel
        line 5 to 10): in a part a voxel or two thick the spread of the stair-stepped voxel
        sheet stays small. 0 (or no ``interior``): only the spread counts.
    interior : (nx, ny, nz) bool, optional
        The grid's interior, for ``min_thickness``.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (refining the initial skeleton); the thinning of §3.3 keeps
       a surface where the shape is thinner than wide, which the paper's rules do not turn
       into one curve.
    """
    chains = list(chains)
    if ratio <= 0 or len(chains) < 2:
        return chains
    flat = np.asarray(spread, dtype=np.float64) > ratio * np.maximum(graph.shortest,
                                                                     graph.voxel_size)
    planar: dict = {}

    def thin_sheet(points):
        # Thinner than min_thickness all along (where the spread of a stair-stepped voxel
        # sheet stays small), and at least half of the points with voxels spreading in two
        # dimensions around them (a tapered lobe, not a thin leg).
        if min_thickness <= 0 or interior is None \
                or graph.shortest[points].max() >= min_thickness:
            return False
        unknown = [int(p) for p in points if int(p) not in planar]
        if unknown:
            planar.update(zip(unknown, _planar(interior, graph.voxels[unknown]).tolist()))
        return 2 * sum(planar[int(p)] for p in points) >= len(points)

    def in_sheet(path):
        return np.count_nonzero(flat[path]) >= fraction * len(path) or thin_sheet(path)

    while True:
        degree = chain_degrees(chains)
        forks: dict = {}
        for k, chain in enumerate(chains):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            ends = (chain.start, chain.end)
            for leaf, branch in (ends, ends[::-1]):
                # Twigs fork within the sheet, not from a thicker body (thin legs).
                if degree[leaf] == 1 and degree[branch] >= 3 \
                        and (flat[branch] or thin_sheet([branch])) and in_sheet(chain.path):
                    forks.setdefault(branch, []).append((chain.length(graph), k))
        drop = None
        for branch, leaves in sorted(forks.items()):
            if len(leaves) < 2:
                continue
            leaves.sort()
            if balance > 0 and degree[branch] == len(leaves) + 1 \
                    and leaves[-2][0] >= max(balance * leaves[-1][0], min_lobe):
                twigs = {k for _, k in leaves}
                stem = [c for i, c in enumerate(chains) if i not in twigs
                        and branch in (c.start, c.end) and len(c.path) > 1]
                if stem and not in_sheet(stem[0].path):
                    drop = (0.0, sorted(twigs))
                    break
            if drop is None or leaves[0][0] < drop[0]:
                drop = (leaves[0][0], [leaves[0][1]])
        if drop is None:
            return chains
        gone = set(drop[1])
        chains = _join_links([c for i, c in enumerate(chains) if i not in gone], join)


_BLOCK = np.stack(np.meshgrid(*[np.arange(-2, 3)] * 3, indexing="ij"), -1).reshape(-1, 3)


def _planar(interior: np.ndarray, voxels: np.ndarray, min_count: int = 15) -> np.ndarray:
    """Whether the 5 x 5 x 5 block of voxels around each voxel holds at least ``min_count``
    interior voxels: a one-voxel sheet through it holds 25, a one-voxel line 5 to 10
    (:func:`prune_sheet_forks`)."""
    cells = np.asarray(voxels, dtype=np.int64).reshape(-1, 1, 3) + _BLOCK[None]
    inside = np.all((cells >= 0) & (cells < np.array(interior.shape)), axis=2)
    cells = np.where(inside[..., None], cells, 0)
    hits = interior[cells[..., 0], cells[..., 1], cells[..., 2]] & inside
    return np.count_nonzero(hits, axis=1) >= min_count


def _flat(graph: ThinnedGraph, path: np.ndarray, thickness: float) -> bool:
    """Whether every point of a chain, its ends included, has a surface distance below
    ``thickness`` (:func:`remove_spurs`)."""
    if thickness <= 0:
        return False
    return float(graph.shortest[path].max()) < thickness


def _protrudes(graph: ThinnedGraph, interior: np.ndarray, leaf: int, branch: int,
               factor: float) -> bool:
    """The leaf reaches more than ``factor`` times as far from a thick branch joint as the
    interior goes from it the opposite way (:func:`remove_spurs`)."""
    voxel = graph.voxel_size
    if graph.shortest[branch] < 2 * voxel:
        return False
    away = graph.positions[leaf] - graph.positions[branch]
    distance = float(np.linalg.norm(away))
    if distance == 0.0:
        return False
    back = _exit_steps(interior, graph.voxels[[branch]].astype(np.int64),
                       (-away / distance)[None])[0, 0] * voxel
    return distance + graph.shortest[leaf] > factor * back


def euler_loops(points: np.ndarray) -> int:
    """Number of independent loops (tunnels) of a voxel set, from its Euler characteristic.

    The voxels are closed unit cubes (26-connected, with 6-connected empty space); the first
    Betti number is ``b1 = b0 + b2 - chi`` with ``chi = V - E + F - C`` counted on the cube
    complex, ``b0`` its parts and ``b2`` its cavities.

    Parameters
    ----------
    points : (nx, ny, nz) bool

    Returns
    -------
    int

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 and Figure 5 (the skeleton conforms to the model's topology:
       one loop for a genus-1 model, two for genus 2).
    """
    points = np.asarray(points, dtype=bool)
    if not points.any():
        return 0
    where = _argwhere(points)
    lo = where.min(axis=0)
    hi = where.max(axis=0) + 1
    x = np.pad(points[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], 1)
    where = where - (lo - 1)  # indices into x
    cubes = len(where)

    # A cell of the lattice of dimension 3 - len(axes) exists where a voxel touches it: at
    # a voxel, or a voxel shifted by 1 along some of `axes`. Counted as distinct keys over
    # the set's voxels, not over the whole box (a skeleton is a few hundred voxels).
    ny, nz = x.shape[1], x.shape[2]
    key = (where[:, 0] * ny + where[:, 1]) * nz + where[:, 2]
    step = (ny * nz, nz, 1)

    def cells(axes):
        seen = np.zeros(x.size, dtype=bool)
        keys = [key]
        for axis in axes:
            keys = keys + [k + step[axis] for k in keys]
        for k in keys:
            seen[k] = True
        return int(np.count_nonzero(seen))

    faces = cells((0,)) + cells((1,)) + cells((2,))
    edges = cells((0, 1)) + cells((0, 2)) + cells((1, 2))
    vertices = cells((0, 1, 2))
    chi = vertices - edges + faces - cubes
    _, b0 = label_parts(x, 26)
    return int(b0 + _cavities(x, where) - chi)


def _cavities(x: np.ndarray, voxels: np.ndarray) -> int:
    """Number of 6-connected parts of the empty voxels of ``x`` (False on its border) that do
    not reach the border: the 6-connected parts of ``x == 0`` less one, counted without
    labelling the whole (dense) empty space. ``voxels`` are the set's indices (``argwhere``).

    An empty voxel with no set voxel between it and the border along some grid axis is
    outside; the rest (usually none) are labelled, and a part of them is a cavity when none
    of its voxels is next to an outside one.
    """
    # Along each grid line, the first and last set voxel (n and -1 on a line without one).
    first, last = [], []
    for axis in range(3):
        across = [a for a in range(3) if a != axis]
        line = (voxels[:, across[0]], voxels[:, across[1]])
        lo = np.full([x.shape[a] for a in across], x.shape[axis], dtype=np.int64)
        hi = np.full_like(lo, -1)
        np.minimum.at(lo, line, voxels[:, axis])
        np.maximum.at(hi, line, voxels[:, axis])
        first.append(lo)
        last.append(hi)
    # The voxels strictly between the two along axis 0, then kept when they are empty and
    # between the two along axes 1 and 2 too.
    j, k = np.nonzero(last[0] - first[0] > 1)
    gaps = last[0][j, k] - first[0][j, k] - 1
    start = np.repeat(first[0][j, k] + 1 - np.cumsum(gaps) + gaps, gaps)
    i = start + np.arange(len(start))
    j, k = np.repeat(j, gaps), np.repeat(k, gaps)
    keep = ~x[i, j, k] & (first[1][i, k] < j) & (j < last[1][i, k]) \
        & (first[2][i, j] < k) & (k < last[2][i, j])
    if not keep.any():
        return 0
    unknown = np.zeros(x.shape, dtype=bool)
    unknown[i[keep], j[keep], k[keep]] = True
    outside = ~(x | unknown)
    labels, n = label_parts(unknown, 6)
    near = np.zeros(x.shape, dtype=bool)
    for axis in range(3):
        near[(slice(None),) * axis + (slice(1, None),)] |= \
            outside[(slice(None),) * axis + (slice(None, -1),)]
        near[(slice(None),) * axis + (slice(None, -1),)] |= \
            outside[(slice(None),) * axis + (slice(1, None),)]
    reached = np.unique(labels[near & unknown])
    return int(n - np.count_nonzero(reached))


def select_loops(graph: ThinnedGraph, chains: list, n_loops: int, *,
                 join: bool = SkeletonOptions.simplify_chains) -> list:
    """Cut the cycles of the chain graph down to the shape's own ``n_loops`` loops.

    Merging connections (and a clump of candidates at a junction) can close small cycles that
    the shape does not have. The chains of a shortest spanning forest are kept; of the others,
    the ``n_loops`` that close the longest cycles are kept and the rest removed.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    n_loops : int
        From :func:`euler_loops` of the thinned points.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the O-shaped skeleton of a donut, Figure 5).
    """
    nodes = sorted({c.start for c in chains} | {c.end for c in chains})
    index = {n: i for i, n in enumerate(nodes)}
    parent = list(range(len(nodes)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    lengths = [c.length(graph) for c in chains]
    order = sorted(range(len(chains)), key=lambda k: (lengths[k], k))
    tree, extra = [], []
    for k in order:
        chain = chains[k]
        if len(chain.path) < 2:
            tree.append(k)
            continue
        a, b = find(index[chain.start]), find(index[chain.end])
        if a != b:
            parent[a] = b
            tree.append(k)
        else:
            extra.append(k)
    if len(extra) <= n_loops:
        return list(chains)
    # Length of the cycle each extra chain closes: its own length plus the tree path.
    tree_edges = [(index[chains[k].start], index[chains[k].end], lengths[k]) for k in tree
                  if len(chains[k].path) > 1]
    m = len(nodes)
    if tree_edges:
        rows, cols, w = zip(*tree_edges)
        forest = coo_matrix((w, (rows, cols)), shape=(m, m)).tocsr()
    else:
        forest = csr_matrix((m, m))
    starts = sorted({index[chains[k].start] for k in extra})
    distance = dijkstra(forest, directed=False, indices=starts)
    row = {s: r for r, s in enumerate(starts)}
    cycle = {k: lengths[k] + distance[row[index[chains[k].start]], index[chains[k].end]]
             for k in extra}
    kept = sorted(extra, key=lambda k: (-cycle[k], k))[:n_loops]
    keep = set(tree) | set(kept)
    return _join_links([c for k, c in enumerate(chains) if k in keep], join)


def _cycle_chains(chains: list) -> list:
    """Indices of the chains that lie on a cycle of the chain graph (that are not bridges)."""
    on_cycle = []
    for k, chain in enumerate(chains):
        if len(chain.path) < 2:
            continue
        if chain.start == chain.end:
            on_cycle.append(k)
            continue
        # Is chain k's far end reachable from its start without it?
        nodes = sorted({c.start for c in chains} | {c.end for c in chains})
        parent = {n: n for n in nodes}

        def find(n):
            while parent[n] != n:
                parent[n] = parent[parent[n]]
                n = parent[n]
            return n

        for i, other in enumerate(chains):
            if i != k and len(other.path) > 1:
                parent[find(other.start)] = find(other.end)
        if find(chain.start) == find(chain.end):
            on_cycle.append(k)
    return on_cycle


def open_thin_loops(graph: ThinnedGraph, chains: list, min_thickness: float, *,
                    join: bool = SkeletonOptions.simplify_chains) -> list:
    """Open every loop of the chain graph that passes through a sliver, where it is thinnest.

    A genuine tunnel of the shape (a handle, a donut's hole) is surrounded by a solid ring
    several voxels thick all round. A false loop, the thinned image of a voxel tunnel where
    two parts touch (a hand resting on a thigh, a helmet's rim on a shoulder), closes
    through a sliver whose voxel centres lie within a voxel of the surface: there the
    loop's chain is cut, at the point of the lowest surface distance of any chain on a
    cycle, and this repeats while a cycle is that thin. Cutting there, rather than
    removing the chain that closes the shortest cycle (:func:`select_loops`), keeps both
    limbs that met at the contact, each ending at it; :func:`remove_spurs` then prunes what
    is left of the bridge.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    min_thickness : float
        Unit; a cycle is opened when a point of it (other than a chain's end joints) has a
        surface distance below this. 0 keeps every loop.
    join : bool
        Join the two chains at a joint left with two (as ``simplify_chains`` does).

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the skeleton conforms to the model's topology, Figure 5);
       the voxel grid of §3.1 adds tunnels the model does not have where parts touch.
    """
    chains = list(chains)
    limit = min_thickness
    if limit <= 0:
        return chains
    while True:
        best = None
        for k in _cycle_chains(chains):
            inner = chains[k].path[1:-1]
            if len(inner) == 0:
                continue
            i = int(np.argmin(graph.shortest[inner]))
            key = (float(graph.shortest[inner[i]]), k)
            if key[0] < limit and (best is None or key < best[0]):
                best = (key, k, i + 1)
        if best is None:
            return chains
        _, k, i = best
        path = chains[k].path
        # The sliver point itself goes; each side keeps its piece, ending next to it.
        pieces = [Chain(int(path[0]), int(path[i - 1]), path[:i]),
                  Chain(int(path[i + 1]), int(path[-1]), path[i + 1:])]
        pieces = [p for p in pieces if len(p.path) > 1]
        chains = _join_links([c for j, c in enumerate(chains) if j != k] + pieces, join)


def fold_flat_loops(graph: ThinnedGraph, chains: list, max_opening: float, *,
                    min_arc: float = 3.0) -> list:
    """Turn a loop that encloses no hole, a chain out and back along itself, into a leaf chain.

    Where a thin part touches the body through a sliver of voxels (an eyebrow on a robot's
    head, a foot's sole against its rim) the thinned curve can run out to the part and
    back beside itself, a voxel or two apart; merging junctions then makes it a closed
    chain from one joint to itself, which :func:`place_chain_joints` cuts at thirds as a
    ring. A loop around a tunnel of the shape runs around the hole, its far side at least
    the hole's width away. A closed chain of which at least half the points have another
    point of the chain within ``max_opening`` voxels in space but more than ``min_arc``
    voxels along it (cyclically) is folded: it becomes the leaf chain from its joint to its
    point farthest from it (the outgoing half), so the part keeps one chain out to its end.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    max_opening : float
        Voxels; 0 keeps every loop. 1.8 reaches the 26 neighbours of a voxel.
    min_arc : float
        Voxels; how far along the chain a point must be to count as its other side.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (the skeleton conforms to the model's topology, Figure 5);
       the voxel grid of §3.1 adds tunnels the model does not have where parts touch.
    """
    h = graph.voxel_size
    if max_opening <= 0:
        return list(chains)
    out = []
    for chain in chains:
        path = chain.path
        if chain.start != chain.end or len(path) < 4:
            out.append(chain)
            continue
        points = graph.positions[path]
        arc = arc_lengths(graph.positions, path)
        length = arc[-1]
        along = np.abs(arc[:, None] - arc[None])
        along = np.minimum(along, length - along)
        gap = np.linalg.norm(points[:, None] - points[None], axis=2)
        beside = ((along > min_arc * h) & (gap <= max_opening * h)).any(axis=1)
        if 2 * np.count_nonzero(beside) < len(path):
            out.append(chain)
            continue
        k = int(np.argmax(np.linalg.norm(points - points[0], axis=1)))
        if k == 0:
            continue
        out.append(Chain(int(path[0]), int(path[k]), path[:k + 1]))
    return out


class BonesOutsideWarning(UserWarning):
    """Some bones of a skeleton run outside the mesh for more than a quarter of their length."""


#: A bone is *outside* when more than this fraction of its length lies outside the mesh
#: (:func:`bones_outside`): the rule issue 11 states ("more than a quarter outside").
OUTSIDE_FRACTION = 0.25


def bones_outside(positions: np.ndarray, bones: np.ndarray, vertices: np.ndarray,
                  faces: np.ndarray, *, step: float, grid=None,
                  shortest: np.ndarray | None = None, surface=None) -> np.ndarray:
    """The fraction of each bone's straight segment that lies outside the mesh.

    Each segment is cut into ``ceil(length / step)`` equal pieces (at least one) and the
    middle of each piece is tested: it is inside when the generalised winding number of the
    surface there exceeds 1/2 (:func:`forcerig.winding.winding_numbers`, the voxeliser's own
    test), so a segment that runs through a part thinner than a voxel counts as inside, and
    one that crosses air between two limbs as outside. Without ``grid`` every middle is
    evaluated, and the result is exact up to ``step``. With ``grid`` and ``shortest``, a
    middle in an interior voxel no farther from the voxel's centre than the centre's
    shortest distance to the surface is inside (the ball around the centre is), and only the
    other middles are evaluated, in one call: bones deep inside cost no winding number. With
    ``surface`` too, a middle in a voxel no triangle meets takes its voxel's verdict (interior
    or not: the surface does not cross the voxel), so only middles in voxels the surface
    crosses are evaluated.

    Parameters
    ----------
    positions : (j, 3) float
        Joint positions, in the frame of ``vertices`` (and of ``grid``, when given: unit).
    bones : (b, 2) int
        Pairs of joint indices.
    vertices : (n, 3) float
    faces : (m, 3) int
    step : float
        Longest piece a segment is cut into, in the units of ``positions`` (a quarter voxel
        in the skeleton stage).
    grid : Grid, optional
        The voxel grid of the same model, in the same frame.
    shortest : (k,) float, optional
        With ``grid``: the shortest distance to the surface from each interior voxel's centre
        (``ForceField.shortest``); a lower bound is safe, an upper bound may count a point
        within it of the surface as inside.
    surface : (nx, ny, nz) bool or callable, optional
        With ``grid``: the voxels whose closed cube meets a triangle, or a function returning
        them, called only when a middle needs it (:func:`surface_voxels`).

    Returns
    -------
    (b,) float64
        In [0, 1]; 0 for a bone of zero length whose joint is inside.

    References
    ----------
    .. [1] Jacobson, Kavan, Sorkine-Hornung. Robust Inside-Outside Segmentation using
       Generalized Winding Numbers. SIGGRAPH 2013.
    """
    from .winding import winding_numbers

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    bones = np.asarray(bones, dtype=np.int64).reshape(-1, 2)
    if not step > 0:
        raise OptionError(f"step must be > 0, got {step!r}")
    if len(bones) == 0:
        return np.zeros(0)
    starts, ends = positions[bones[:, 0]], positions[bones[:, 1]]
    lengths = np.linalg.norm(ends - starts, axis=1)
    pieces = np.maximum(np.ceil(lengths / step), 1).astype(np.int64)
    owner = np.repeat(np.arange(len(bones)), pieces)
    first = np.cumsum(pieces) - pieces
    t = (np.arange(len(owner)) - first[owner] + 0.5) / pieces[owner]
    points = starts[owner] + t[:, None] * (ends - starts)[owner]
    outside = np.ones(len(points), dtype=bool)
    if grid is not None and shortest is not None:
        # voxel_of clips to the grid, whose border voxels are never interior.
        row = grid.row_index[tuple(grid.voxel_of(points).T)]
        inner = np.flatnonzero(row >= 0)
        offset = points[inner] - grid.centers[row[inner]]
        ball = np.sqrt((offset * offset).sum(axis=1)) <= np.asarray(shortest)[row[inner]]
        outside[inner[ball]] = False
        if surface is not None and outside.any():
            mask = surface() if callable(surface) else surface
            unsure = np.flatnonzero(outside)
            free = ~mask[tuple(grid.voxel_of(points[unsure]).T)]
            outside[unsure[free & (row[unsure] >= 0)]] = False   # an interior voxel, all in
            decided = np.zeros(len(points), dtype=bool)
            decided[unsure[free]] = True
            ask = np.flatnonzero(outside & ~decided)
            if len(ask):
                w = winding_numbers(vertices, faces, points[ask])
                outside[ask[w > 0.5]] = False
            return np.bincount(owner, weights=outside, minlength=len(bones)) / pieces
    if outside.any():
        w = winding_numbers(vertices, faces, points[outside])
        outside[np.flatnonzero(outside)[w > 0.5]] = False
    return np.bincount(owner, weights=outside, minlength=len(bones)) / pieces


def surface_voxels(vertices: np.ndarray, faces: np.ndarray, grid) -> np.ndarray:
    """``(nx, ny, nz) bool``: the voxels of ``grid`` whose closed cube meets a triangle of
    ``(vertices, faces)`` (unit), by the voxeliser's exact triangle-box test."""
    from .voxelize import mark_surface

    mask = np.zeros(tuple(grid.shape), dtype=bool)
    mark_surface(np.ascontiguousarray(vertices, dtype=np.float64),
                  np.ascontiguousarray(faces, dtype=np.int64),
                  np.asarray(grid.origin, dtype=np.float64), float(grid.voxel_size), mask)
    return mask


def _segment_inside(interior: np.ndarray, grid, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight segment a-b (unit) stays in interior voxels, sampled at h/4."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = _segment_samples(float(np.linalg.norm(b - a)), float(grid.voxel_size))
    return bool(_samples_inside(interior, grid.origin, float(grid.voxel_size), a, b, n))


def _segment_samples(length: float, h: float) -> int:
    """How many samples :func:`_segment_inside` takes on a segment of ``length``."""
    return max(2, math.ceil(length / (0.25 * h)) + 1)


@numba.njit(cache=True)
def _samples_inside(interior, origin, h, a, b, n):
    """Whether the n points ``a + t (b - a)``, ``t = np.linspace(0, 1, n)``, all lie in
    interior voxels (``Grid.voxel_of``), computed as numpy computes them, stopping at the
    first outside; one call instead of a handful of numpy calls per bone tested."""
    step = 1.0 / (n - 1)
    for i in range(n):
        t = 1.0 if i == n - 1 else i * step
        index = np.empty(3, dtype=np.int64)
        for c in range(3):
            k = np.floor((a[c] + t * (b[c] - a[c]) - origin[c]) / h)
            index[c] = int(min(max(k, 0.0), interior.shape[c] - 1))
        if not interior[index[0], index[1], index[2]]:
            return False
    return True


@numba.njit(cache=True)
def _bend_cuts(points, interior, origin, h, tolerance):
    """Where :func:`place_chain_joints` cuts a piece at its bends (step 4), ascending.

    Ramer-Douglas-Peucker on ``points`` (m, 3): a piece is cut at the point farthest from its
    chord when that point is more than ``tolerance`` times the chord's length and more than
    ``h`` from it, or when the chord leaves the ``interior`` (sampled as
    :func:`_samples_inside` does); then both halves are tested the same way. One call per
    piece, where a recursion in Python paid numpy's call overhead on every half; scalar
    loops only, which numba compiles in a fraction of the time numpy calls take."""
    n = points.shape[0]
    cut = np.zeros(n, dtype=np.bool_)
    ranges = np.empty((n, 2), dtype=np.int64)
    ranges[0, 0] = 0
    ranges[0, 1] = n - 1
    top = 1
    n_cuts = 0
    while top:
        top -= 1
        lo, hi = ranges[top, 0], ranges[top, 1]
        if hi - lo < 2:
            continue
        c0 = points[hi, 0] - points[lo, 0]
        c1 = points[hi, 1] - points[lo, 1]
        c2 = points[hi, 2] - points[lo, 2]
        length2 = c0 * c0 + c1 * c1 + c2 * c2
        length = np.sqrt(length2)
        # The point farthest from the chord's line (the first of equals; a NaN stops it).
        k, deviation = lo + 1, -1.0
        for i in range(lo + 1, hi):
            p0 = points[i, 0] - points[lo, 0]
            p1 = points[i, 1] - points[lo, 1]
            p2 = points[i, 2] - points[lo, 2]
            if length2 > 0:
                t = (p0 * c0 + p1 * c1 + p2 * c2) / length2
                p0, p1, p2 = p0 - t * c0, p1 - t * c1, p2 - t * c2
            distance = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            if np.isnan(distance):
                k, deviation = i, distance
                break
            if distance > deviation:
                k, deviation = i, distance
        bent = deviation > max(tolerance * length, h)
        if not bent:
            samples = max(2, int(np.ceil(length / (0.25 * h))) + 1)  # _segment_samples
            bent = not _samples_inside(interior, origin, h, points[lo], points[hi], samples)
        if bent:
            cut[k] = True
            n_cuts += 1
            ranges[top, 0], ranges[top, 1] = lo, k
            ranges[top + 1, 0], ranges[top + 1, 1] = k, hi
            top += 2
    cuts = np.empty(n_cuts, dtype=np.int64)
    n_cuts = 0
    for i in range(n):
        if cut[i]:
            cuts[n_cuts] = i
            n_cuts += 1
    return cuts


_MEAN3 = np.ones(3) / 3  # the running mean of three, for place_chain_joints' narrowings


def place_chain_joints(graph: ThinnedGraph, chains: list, grid, *,
                       bend_tolerance: float = SkeletonOptions.bend_tolerance,
                       max_bone_length: float = SkeletonOptions.max_bone_length,
                       limb_root: float = SkeletonOptions.limb_root,
                       constriction: float = SkeletonOptions.constriction,
                       bone_length: float = SkeletonOptions.bone_length,
                       link_roots: bool = SkeletonOptions.link_roots) -> JointGraph:
    """Put joints along every chain: its ends, its bends, and even spacing on long runs.

    For each chain (a path of thinned points between two joints):

    1. a closed loop gets two more joints at a third and two thirds of its length, and of
       two or more chains between the same two joints each gets one at its middle, so the
       skeleton keeps the loop with distinct bones;
    2. limb roots: where a chain leaves a branch joint, at ``limb_root`` times the branch's
       surface distance along it (the edge of the body's ball there), a joint (a hip, a
       shoulder, the base of the neck), when the chain is more than twice as long; only on
       chains that end in a leaf (limbs) unless ``link_roots``;
    3. narrowings: on each piece, the deepest dip of the surface distance (a wrist, an
       ankle, a neck), when it is at least ``constriction`` (a fraction) below the widest
       point on each side, two voxels or more from the ends; repeated on both halves;
    4. bends: on each piece, the point farthest from the straight bone becomes a joint when
       its distance is more than ``bend_tolerance`` times the bone's length and more than a
       voxel, or when the straight bone would leave the mesh; repeated on both halves
       (Ramer-Douglas-Peucker), so the sharpest bend gets a joint first;
    5. spacing: a piece of length ``L`` is cut into ``round(L / bone_length)`` equal
       lengths along its path, or into more when needed to keep each under
       ``max_bone_length``.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    grid : Grid
        For the inside test of straight bones.
    bend_tolerance : float
        0 disables step 4.
    max_bone_length : float
        Unit; the longest bone step 5 leaves; 0: no limit.
    limb_root : float
        0 disables step 2.
    constriction : float
        0 disables step 3.
    bone_length : float
        Unit; the bone length step 5 aims at; 0: only ``max_bone_length`` counts.
    link_roots : bool
        Step 2 also on chains between two branch joints (links of the torso).

    Returns
    -------
    JointGraph

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (final joints and their connections); the bend and spacing
       joints are this project's, for an animator's elbows, knees and spine.
    """
    interior = grid.interior
    h = float(grid.voxel_size)
    origin = np.asarray(grid.origin, dtype=np.float64)
    positions = graph.positions
    pair_count: dict = {}
    for chain in chains:
        if len(chain.path) > 1 and chain.start != chain.end:
            key = (min(chain.start, chain.end), max(chain.start, chain.end))
            pair_count[key] = pair_count.get(key, 0) + 1

    def arc(path):
        return arc_lengths(positions, path)

    def cut_at_fractions(path, fractions, s=None):
        # s: arc(path), when the caller has it.
        if s is None:
            s = arc(path)
        targets = np.asarray(fractions, dtype=np.float64) * s[-1]
        nearest = np.abs(s[None, :] - targets[:, None]).argmin(axis=1)
        cuts = [c for c in sorted(set(nearest.tolist())) if 0 < c < len(path) - 1]
        bounds = [0] + cuts + [len(path) - 1]
        return [path[a:b + 1] for a, b in zip(bounds[:-1], bounds[1:])]

    def bends(path):
        if bend_tolerance <= 0 or len(path) < 3:
            return [path]
        cuts = _bend_cuts(positions[path], interior, origin, h, bend_tolerance)
        if len(cuts) == 0:
            return [path]
        bounds = [0] + cuts.tolist() + [len(path) - 1]
        return [path[lo:hi + 1] for lo, hi in zip(bounds[:-1], bounds[1:])]

    def narrowings(path):
        # The most pronounced narrowing of the piece (a wrist, an ankle, a neck): a dip of the
        # surface distance at least `constriction` below the widest point on each side of it,
        # two voxels or more from the piece's ends; then the same on both halves.
        if constriction <= 0 or len(path) < 5:
            return [path]
        r = np.convolve(graph.shortest[path], _MEAN3, mode="same")
        r[0], r[-1] = graph.shortest[path[0]], graph.shortest[path[-1]]
        s = arc(path)
        # The lower of the widest points on either side.
        wall = np.minimum(np.maximum.accumulate(r), np.maximum.accumulate(r[::-1])[::-1])
        depth = wall - r
        inner = (s >= 2 * h) & (s <= s[-1] - 2 * h)
        relative = np.where(inner, depth / np.maximum(wall, 1e-12), 0.0)
        k = int(np.argmax(relative))
        if relative[k] < constriction:
            return [path]
        # A narrowing as long as a forearm is a plateau of the profile: take its middle.
        near = relative >= 0.9 * relative[k]
        lo, hi = k, k
        while lo > 0 and near[lo - 1]:
            lo -= 1
        while hi < len(path) - 1 and near[hi + 1]:
            hi += 1
        k = int(np.argmin(np.abs(s - 0.5 * (s[lo] + s[hi]))))
        if not 0 < k < len(path) - 1:
            return [path]
        return narrowings(path[:k + 1]) + narrowings(path[k:])

    def spaced(path):
        if max_bone_length <= 0 and bone_length <= 0:
            return [path]
        s = arc(path)
        pieces = _bone_pieces(float(s[-1]), max_bone_length, bone_length)
        if pieces <= 1:
            return [path]
        return cut_at_fractions(path, [i / pieces for i in range(1, pieces)], s)

    degree = chain_degrees(chains)

    def limb_roots(path):
        # Where a chain leaves a branch joint's ball: a hip, a shoulder, the base of a neck.
        branching = [degree.get(int(path[0]), 0) >= 3, degree.get(int(path[-1]), 0) >= 3]
        if not any(branching) or (not link_roots and all(branching)):
            return [path]  # no branch joint, or a link of the torso (hips to shoulders)
        s = arc(path)
        cuts = []
        for end, along, branch in ((path[0], path, branching[0]),
                                   (path[-1], path[::-1], branching[1])):
            if branch:
                d = limb_root * graph.shortest[end]
                away = np.linalg.norm(positions[along] - positions[end], axis=1)
                out = np.flatnonzero(away >= d)
                if s[-1] > 2 * d and len(out):
                    k = int(out[0]) if along is path else len(path) - 1 - int(out[0])
                    cuts.append(s[k] / s[-1])
        return cut_at_fractions(path, cuts, s) if cuts else [path]

    joints: set = set()
    edges: set = set()
    for chain in chains:
        path = np.asarray(chain.path, dtype=np.int64)
        joints.add(int(path[0]))
        joints.add(int(path[-1]))
        if len(path) == 1:
            continue
        if chain.start == chain.end:
            pieces = cut_at_fractions(path, [1 / 3, 2 / 3])
        elif pair_count[(min(chain.start, chain.end), max(chain.start, chain.end))] > 1:
            pieces = cut_at_fractions(path, [0.5])
        else:
            pieces = [path]
        if limb_root > 0:
            pieces = [q for piece in pieces for q in limb_roots(piece)]
        pieces = [q for piece in pieces for q in narrowings(piece)]
        pieces = [q for piece in pieces for q in bends(piece)]
        pieces = [q for piece in pieces for q in spaced(piece)]
        for piece in pieces:
            a, b = int(piece[0]), int(piece[-1])
            joints.update((a, b))
            if a != b:
                edges.add((min(a, b), max(a, b)))
    joint_list = np.array(sorted(joints), dtype=np.int64)
    slot = {n: i for i, n in enumerate(joint_list)}
    edge_list = np.array(sorted((slot[a], slot[b]) for a, b in edges), dtype=np.int64)
    return JointGraph(joints=joint_list, edges=edge_list.reshape(-1, 2))


@numba.njit(cache=True)
def arc_lengths(positions, path):
    """Length along ``path`` (indices into ``positions``) up to each of its points, 0 first:
    ``np.r_[0, np.cumsum(np.linalg.norm(np.diff(positions[path], axis=0), axis=1))]`` to the
    bit (squares summed in axis order, running sum), without five numpy calls per piece."""
    s = np.empty(len(path))
    s[0] = 0.0
    for i in range(len(path) - 1):
        a, b = path[i], path[i + 1]
        dx = positions[b, 0] - positions[a, 0]
        dy = positions[b, 1] - positions[a, 1]
        dz = positions[b, 2] - positions[a, 2]
        s[i + 1] = s[i] + np.sqrt(dx * dx + dy * dy + dz * dz)
    return s


def merge_close_joints(positions: np.ndarray, force: np.ndarray, edges: np.ndarray,
                       min_distance: float, outside=None):
    """Contract every bone shorter than ``min_distance`` into its lower-force joint.

    Joints are distinct voxel centres, so no two are closer than a voxel; this also merges
    the ends of bones too short to bend anything. Only bones are contracted: two joints close
    in space but not linked (the roots of two neighbouring arms) stay apart, since merging
    them would join their limbs into a false junction.

    Parameters
    ----------
    positions : (j, 3) float
    force : (j,) float
    edges : (e, 2) int
    min_distance : float
        Same units as ``positions``; 0 merges nothing.
    outside : callable, optional
        ``outside(pairs) -> (k,) float``, the fraction of each segment outside the mesh
        (:func:`bones_outside`). Given, a group's joint is its lowest-force member whose bones
        to the other groups stay inside the mesh (no more than :data:`OUTSIDE_FRACTION`
        outside, or no more than the bone it replaces), when one does: in a part a voxel or
        two thick, the lowest-force joint of a clump can sit off the line its neighbours'
        bones run along, and moving their ends to it takes them out of the mesh.

    Returns
    -------
    keep : (k,) int64
        Indices of the joints kept, ascending.
    edges : (f, 2) int64
        The edges between kept joints, as positions in ``keep`` (lower first), deduplicated.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (merging connections of grouped joints).
    """
    positions = np.asarray(positions, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    j = len(positions)
    if j == 0:
        return np.zeros(0, np.int64), edges
    gap = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    pairs = edges[gap < min_distance]
    _, part = _link_parts(j, pairs[:, 0], pairs[:, 1])
    representative = [-1] * (int(part.max()) + 1)
    part_of = part.tolist()
    for i in np.lexsort((np.arange(j), force)).tolist():
        if representative[part_of[i]] < 0:
            representative[part_of[i]] = i
    if outside is not None and len(pairs):
        representative = _inside_representatives(part, force, edges, representative, outside)
    representative = np.array(representative, dtype=np.int64)
    keep = np.sort(representative)
    slot = np.full(j, -1, dtype=np.int64)
    slot[keep] = np.arange(len(keep))
    mapped = np.sort(slot[representative[part[edges]]], axis=1) if len(edges) else edges
    mapped = mapped[mapped[:, 0] != mapped[:, 1]]
    return keep, _unique_rows(mapped)


def _inside_representatives(part: np.ndarray, force: np.ndarray, edges: np.ndarray,
                            representative: list, outside) -> list:
    """:func:`merge_close_joints`' choice of each group's joint under ``outside``: the first
    member, in force order, none of whose bones to other groups (ends at those groups'
    lowest-force joints) leaves the mesh more than the bone it replaces; the lowest-force
    member when none does. Two calls of ``outside`` in all."""
    j = len(part)
    members: dict = {}
    for i in np.lexsort((np.arange(j), force)).tolist():
        members.setdefault(int(part[i]), []).append(i)
    size = np.bincount(part)
    across = edges[(part[edges[:, 0]] != part[edges[:, 1]])
                   & ((size[part[edges[:, 0]]] > 1) | (size[part[edges[:, 1]]] > 1))]
    if not len(across):
        return representative
    before = np.asarray(outside(across), dtype=np.float64)
    bones_of: dict = {}   # group -> [(other group, fraction of the bone it replaces)]
    for (a, b), f in zip(across.tolist(), before.tolist()):
        for mine, other in ((a, b), (b, a)):
            if len(members[int(part[mine])]) > 1:
                bones_of.setdefault(int(part[mine]), []).append((int(part[other]), f))
    if not bones_of:
        return representative
    trials = [(p, c, other, f) for p in sorted(bones_of) for c in members[p]
              for other, f in bones_of[p]]
    pairs = np.array([(c, representative[other]) for _, c, other, _ in trials], dtype=np.int64)
    after = np.asarray(outside(pairs), dtype=np.float64).tolist()
    fails = {(p, c) for (p, c, _, f), g in zip(trials, after) if g > max(OUTSIDE_FRACTION, f)}
    chosen = list(representative)
    for p in sorted(bones_of):
        for c in members[p]:
            if (p, c) not in fails:
                chosen[p] = c
                break
    return chosen


# --------------------------------------------------------------------------------------------
# Step 6: hierarchy


def _attach_parts(positions: np.ndarray, part: np.ndarray, main: int, root: int,
                  attach: str, outside=None, degree=None) -> list:
    """Links (pairs of joints) that join every part of the joint graph to the main part.

    Parts join one at a time (Prim's order): the link taken is the best between a waiting
    part and the parts joined, by ``(leaves, outside length, gap)``, where a link *leaves* the
    mesh when ``outside`` says more than :data:`OUTSIDE_FRACTION` of it is outside. Without
    ``outside`` every link is taken to stay inside, so the nearest pair joins (ties: the lower
    joint index). With it, the links from each end of a part (``degree`` at most 1) to its
    :data:`_LINK_CANDIDATES` nearest joints in other parts are candidates too, besides each
    part's nearest pair, so a part hangs from a joint it reaches through the mesh (a detached
    leg from the hip it overlaps) rather than from a nearer one across air (the other
    antenna's tip); hanging from an end, or from its joint nearest the parts joined, its chain
    does not fork where it hangs. Links are measured only when they could win: at each step
    the waiting parts' nearest pairs, then the links no farther than the nearest of them
    known to stay inside.
    """
    n_parts = int(part.max()) + 1
    joined = [main]
    waiting = [p for p in range(n_parts) if p != main]
    links = []
    measured: dict = {}

    def measure(pairs):
        pairs = [q for q in pairs if q not in measured]
        if not pairs or outside is None:
            return
        array = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        fractions = np.asarray(outside(array), dtype=np.float64)
        lengths = np.linalg.norm(positions[array[:, 0]] - positions[array[:, 1]], axis=1)
        for q, f, length in zip(pairs, fractions.tolist(), lengths.tolist()):
            leaves = f > OUTSIDE_FRACTION
            measured[q] = (leaves, round(f * length, 12) if leaves else 0.0)

    candidates: list = []   # (gap, end of its part, joint of another part)
    if outside is not None:
        for p in range(n_parts):
            # Only a part's ends may hang it (see above): their links are the candidates.
            mine = np.flatnonzero((part == p) & (degree <= 1))
            others = np.flatnonzero(part != p)
            if not len(mine):
                continue
            k = min(_LINK_CANDIDATES, len(others))
            gaps, near = cKDTree(positions[others]).query(positions[mine], k=k)
            near = others[np.asarray(near).reshape(len(mine), k)]
            gaps = np.asarray(gaps).reshape(len(mine), k)
            for a, row, grow in zip(mine.tolist(), near.tolist(), gaps.tolist()):
                candidates.extend((round(float(g), 12), a, b) for b, g in zip(row, grow))
        candidates = sorted(set(candidates))
    while waiting:
        in_joined = np.isin(part, joined)
        tree = cKDTree(positions[in_joined])
        anchor_of = np.flatnonzero(in_joined)
        nearest = {}
        for p in waiting:
            others = np.flatnonzero(part == p)
            gap, near = tree.query(positions[others])
            k = int(np.lexsort((others, np.round(gap, 12)))[0])
            nearest[p] = (int(others[k]), int(anchor_of[near[k]]), round(float(gap[k]), 12))
        waiting_set = set(waiting)
        options = [(p, a, b, gap) for p, (a, b, gap) in nearest.items()]
        options += [(int(part[a]), a, b, gap) for gap, a, b in candidates
                    if int(part[a]) in waiting_set and in_joined[b]]
        options.sort(key=lambda o: o[3])
        if outside is not None:
            # A link is measured only when it could win: the nearest pairs first, then the
            # links no farther than the nearest known to stay inside.
            measure([_pair((p,) + nearest[p]) for p in waiting])
            inside = [o[3] for o in options if not measured.get(_pair(o), (True,))[0]]
            bound = inside[0] if inside else math.inf
            measure(list(dict.fromkeys(_pair(o) for o in options
                                       if _pair(o) not in measured and o[3] <= bound)))
        best = None
        for p, part_root, anchor, gap in options:
            leaves, out = measured.get(_pair((p, part_root, anchor, gap)), (False, 0.0))
            key = (leaves, out, gap, part_root, anchor)
            if best is None or key < best[0]:
                best = (key, p, part_root, anchor)
        _, p, part_root, anchor = best
        parent = root if attach == "root" else anchor
        links.append((min(parent, part_root), max(parent, part_root)))
        joined.append(p)
        waiting.remove(p)
    return links


#: How many nearest joints of other parts each end of a part may link to
#: (:func:`_attach_parts`).
_LINK_CANDIDATES = 8


def _pair(option) -> tuple:
    """The joint pair of an :func:`_attach_parts` option ``(part, part_root, anchor, gap)``,
    lower first."""
    return (min(option[1], option[2]), max(option[1], option[2]))


def build_hierarchy(positions: np.ndarray, shortest: np.ndarray, edges: np.ndarray,
                    part_size: np.ndarray, attach: str = SkeletonOptions.part_attachment,
                    outside=None):
    """Root, parents and order of the joints (a tree over the joint graph).

    Root rule: the skeleton's root is the centre of the joint graph's part with the largest
    ``part_size`` (the joint whose farthest joint, measured along the bones, is nearest; ties:
    larger surface distance, then lower index), which on a body is on the spine between the
    limbs. When the graph has several parts (a model of parts the voxels do not connect, such
    as legs modelled apart from the body), the parts are joined one at a time, nearest first,
    to the parts already joined (starting from the main one): each gets its own root, its
    joint nearest to them (so a detached leg hangs from its top, not its middle), and that
    root becomes a child of the nearest joined joint (``attach="nearest"``, so the beads of an
    antenna make one chain) or of the skeleton's root (``attach="root"``). Those links are
    added to the edges; the model has one skeleton under one root joint either way. Given
    ``outside``, a link that stays in the mesh is preferred to a nearer one that leaves it
    (more than :data:`OUTSIDE_FRACTION` outside), and of links that all leave it the one
    with the least length outside is taken (:func:`_attach_parts`).

    Loop rule: the tree is the breadth-first tree from the root (neighbours in index order),
    so each loop is opened at the bone where the two breadth-first fronts around the loop
    meet, its bone farthest from the root; the bone stays in ``edges``.

    Parameters
    ----------
    positions : (j, 3) float
    shortest : (j,) float
    edges : (e, 2) int
    part_size : (j,) float
        Size (interior voxels) of the voxel part each joint lies in.
    attach : {"nearest", "root"}
        Where a part's root hangs from (see above).
    outside : callable, optional
        ``outside(pairs) -> (k,) float``: the fraction of each segment between the joints of
        ``pairs`` ((k, 2) int) outside the mesh (:func:`bones_outside`). None: links join the
        nearest joints.

    Returns
    -------
    order : (j,) int64
        Joint indices in the new order (root first, parents before children).
    parents : (j,) int64
        Parent of each joint in the new order, -1 for the root.
    edges : (f, 2) int64
        All edges (bones, loop-closing bones, links between parts) in the new order, lower
        first, sorted.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 ("a hierarchical relationship among the joints").
    """
    positions = np.asarray(positions, dtype=np.float64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    j = len(positions)
    lengths = np.linalg.norm(positions[edges[:, 0]] - positions[edges[:, 1]], axis=1)
    graph = coo_matrix((np.maximum(lengths, 1e-12), (edges[:, 0], edges[:, 1])),
                       shape=(j, j)).tocsr()
    n_parts, part = _link_parts(j, edges[:, 0], edges[:, 1])
    distance = dijkstra(graph, directed=False)
    sizes = [float(part_size[np.flatnonzero(part == p)].max()) for p in range(n_parts)]
    main = max(range(n_parts), key=lambda p: (sizes[p], -p))
    members = np.flatnonzero(part == main)
    eccentricity = distance[np.ix_(members, members)].max(axis=1)
    best = np.lexsort((members, -np.nan_to_num(shortest[members], posinf=0.0),
                       np.round(eccentricity, 12)))[0]
    root = int(members[best])
    degree = np.bincount(edges.ravel(), minlength=j)
    links = _attach_parts(positions, part, main, root, attach, outside, degree) \
        if n_parts > 1 else []
    all_edges = _unique_rows(np.sort(np.concatenate(
        [edges, np.array(links, dtype=np.int64).reshape(-1, 2)]), axis=1))
    neighbours = [[] for _ in range(j)]
    for a, b in all_edges.tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    order = [root]
    parent_old = {root: -1}
    head = 0
    while head < len(order):
        a = order[head]
        head += 1
        for b in sorted(neighbours[a]):
            if b not in parent_old:
                parent_old[b] = a
                order.append(b)
    new = np.empty(j, dtype=np.int64)
    new[np.array(order)] = np.arange(j)
    new_of = new.tolist()
    parents = np.array([new_of[parent_old[o]] if parent_old[o] >= 0 else -1 for o in order],
                       dtype=np.int64)
    renumbered = np.sort(new[all_edges], axis=1) if len(all_edges) else all_edges
    renumbered = renumbered[np.lexsort((renumbered[:, 1], renumbered[:, 0]))] \
        if len(renumbered) else renumbered
    return np.array(order, dtype=np.int64), parents, renumbered.reshape(-1, 2)


# --------------------------------------------------------------------------------------------
# The whole stage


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
    n_graph_parts, _ = _link_parts(len(graph.voxels), *_links(graph.adjacency))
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
        from .placement import place_learned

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

    def crossed():
        if not surface:
            surface.append(surface_voxels(model.vertices, model.faces, grid))
        return surface[0]

    def outside(centers):
        # Sampled every quarter voxel, as the bend test samples bones (_segment_samples).
        return lambda pairs: bones_outside(centers, pairs, model.vertices, model.faces,
                                           step=0.25 * h, grid=grid, shortest=shortest,
                                           surface=crossed)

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
        from .refine import refined_skeletons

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
    _warn_bones_outside(parents, outside(positions[order]), model.source, joint_part[order])
    names = ("root",) + tuple(f"joint_{i:02d}" for i in range(1, len(order)))
    return Skeleton(
        positions=read_only(model.to_input(positions[order])),
        parents=read_only(parents),
        names=names,
        surface_distance=read_only(model.length_to_input(joint_shortest[order])),
        force=read_only(joint_force[order]),
        edges=read_only(final_edges.astype(np.int64)),
    )


def join_refined(positions: np.ndarray, shortest: np.ndarray, force: np.ndarray,
                 edges: np.ndarray, part_size: np.ndarray, pieces, merge_distance: float, *,
                 part: np.ndarray):
    """Join the skeletons of finer local grids to the body's (paper §5).

    Each piece is the skeleton of one component of a finer grid (:mod:`forcerig.refine`):
    where the component touches the interior the base grid covers, its joint nearest to that
    contact is linked to the body's joint nearest to it, or, when those two lie within
    ``merge_distance``, replaced by it; a piece lying apart (a separate part) is left for
    :func:`build_hierarchy` to hang from its nearest joint.

    Parameters
    ----------
    positions : (j, 3) float
        The body's joints, unit cube.
    shortest, force : (j,) float
    edges : (e, 2) int
    part_size : (j,) float
        Size of each joint's voxel part; the pieces' joints get 0, so the body keeps the root.
    pieces : sequence of (positions (k, 3), shortest (k,), force (k,), edges (f, 2),
        contact (c, 3))
    merge_distance : float
        Unit cube.
    part : (j,) int
        Each body joint's voxel part; piece ``i``'s joints get the label ``-1 - i``, since the
        base grid's voxels do not connect them to anything.

    Returns
    -------
    positions, shortest, force, edges, part_size, part
        Over the body's joints followed by the pieces' (those merged left out).

    References
    ----------
    .. [1] Liu et al. 2003, §5 (multi-resolution voxelisation); the joining is this project's.
    """
    n_base = len(positions)
    all_positions = [np.asarray(positions, dtype=np.float64).reshape(-1, 3)]
    all_shortest, all_force = [np.asarray(shortest)], [np.asarray(force)]
    all_edges = [np.asarray(edges, dtype=np.int64).reshape(-1, 2)]
    sizes = [np.asarray(part_size, dtype=np.float64)]
    labels = [np.asarray(part, dtype=np.int64)]
    keep = [np.ones(n_base, dtype=bool)]
    base_tree = cKDTree(all_positions[0]) if n_base else None
    offset = n_base
    for index, (piece_positions, piece_shortest, piece_force, piece_edges, contact) in \
            enumerate(pieces):
        k = len(piece_positions)
        if k == 0:
            continue
        piece_edges = np.asarray(piece_edges, dtype=np.int64).reshape(-1, 2) + offset
        piece_keep = np.ones(k, dtype=bool)
        if len(contact) and base_tree is not None:
            gap = cKDTree(contact).query(piece_positions)[0]
            local = int(np.lexsort((np.arange(k), np.round(gap, 12)))[0])
            distance, anchor = base_tree.query(piece_positions[local])
            if distance <= merge_distance:
                piece_edges[piece_edges == offset + local] = int(anchor)
                piece_keep[local] = False
            else:
                piece_edges = np.concatenate([piece_edges, [[int(anchor), offset + local]]])
        all_positions.append(np.asarray(piece_positions, dtype=np.float64))
        all_shortest.append(np.asarray(piece_shortest, dtype=np.float64))
        all_force.append(np.asarray(piece_force, dtype=np.float64))
        all_edges.append(piece_edges)
        sizes.append(np.zeros(k))
        labels.append(np.full(k, -1 - index, dtype=np.int64))
        keep.append(piece_keep)
        offset += k
    keep = np.concatenate(keep)
    slot = np.full(len(keep), -1, dtype=np.int64)
    slot[keep] = np.arange(int(keep.sum()))
    edges = slot[np.concatenate(all_edges)]
    edges = _unique_rows(np.sort(edges[edges[:, 0] != edges[:, 1]], axis=1)) \
        if len(edges) else edges.reshape(-1, 2)
    return (np.concatenate(all_positions)[keep], np.concatenate(all_shortest)[keep],
            np.concatenate(all_force)[keep], edges.reshape(-1, 2),
            np.concatenate(sizes)[keep], np.concatenate(labels)[keep])


def _warn_bones_outside(parents: np.ndarray, outside, source, part: np.ndarray) -> None:
    """Warn (:class:`BonesOutsideWarning`) when bones of the tree run outside the mesh for
    more than :data:`OUTSIDE_FRACTION` of their length, saying how many, and how many of
    those join parts the voxels do not connect (``part``, each joint's voxel part): the rig is
    still returned, but an animator should know that those bones cross air."""
    child = np.flatnonzero(parents >= 0)
    if len(child) == 0:
        return
    fractions = outside(np.stack([child, parents[child]], axis=1))
    leaving = fractions > OUTSIDE_FRACTION
    n = int(np.count_nonzero(leaving))
    if n:
        links = int(np.count_nonzero(leaving & (part[child] != part[parents[child]])))
        name = f"{source}: " if source else ""
        between = (f", {links} of them between parts the voxels do not connect (parts modelled "
                   f"apart, or joined only by something thinner than a voxel)") if links else ""
        warnings.warn(f"{name}{n} of {len(child)} bones run outside the mesh for more than "
                      f"{OUTSIDE_FRACTION:.0%} of their length (the worst "
                      f"{float(fractions.max()):.0%}){between}; a smaller voxel size may keep "
                      f"bones in thin parts inside", BonesOutsideWarning, stacklevel=3)


def extend_leaves(field, rows: np.ndarray, edges: np.ndarray, *,
                  ratio: float = SkeletonOptions.tip_ratio, max_bone_length: float):
    """Move each limb's end joint out towards the limb's tip.

    Thinning stops a curve about one limb radius short of the tip (the medial axis of a round
    cap ends at its centre, and a curve end is kept only once it stands alone), so the last
    joint of a finger or a tail sits well inside it. From each leaf joint, walk on along its
    bone's direction through interior voxels while the surface distance stays at least
    ``ratio`` times the leaf's own; the last voxel reached is the new leaf. A bone that grows
    longer than ``max_bone_length`` gets evenly spaced joints on it (it is straight and inside
    the mesh: its old part passed the bend test, its new part was walked voxel by voxel).

    Parameters
    ----------
    field : ForceField
    rows : (j,) int
        Joints as indices into the field's points.
    edges : (e, 2) int
        Bones, as pairs of positions in ``rows``.
    ratio : float
        In (0, 1]; smaller goes further out.
    max_bone_length : float
        Unit; 0 never splits.

    Returns
    -------
    rows : (k,) int64
        The joints with leaves moved (other joints unchanged, in the same places), followed by
        any joints added on lengthened bones.
    edges : (f, 2) int64
        The bones over ``rows``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (final joints); the extension is this project's, for limb ends.
    """
    grid = field.grid
    rows = np.array(rows, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    degree = np.bincount(edges.ravel(), minlength=len(rows))
    lookup = grid.row_index
    shortest = np.asarray(field.shortest, dtype=np.float64)
    taken = set(rows.tolist())
    h = grid.voxel_size
    centers = grid.centers
    degree = degree.tolist()
    edge_list = edges.tolist()
    for a, b in edge_list:
        for leaf, other in ((a, b), (b, a)):
            if degree[leaf] != 1:
                continue
            start = centers[rows[leaf]]
            direction = start - centers[rows[other]]
            norm = math.sqrt(direction.dot(direction))  # np.linalg.norm, to the bit
            if norm == 0:
                continue
            direction /= norm
            limit = shortest[rows[leaf]]
            best = rows[leaf]
            # Every step's voxel at once; the walk stops before the first one that fails.
            t = np.arange(0.5 * h, 2.0 * limit + h, 0.5 * h)
            walk = lookup[tuple(grid.voxel_of(start + t[:, None] * direction).T)]
            stop = (walk < 0) | (shortest[walk] < ratio * limit)
            reached = int(stop.argmax()) if stop.any() else len(walk)
            if reached:
                best = walk[reached - 1]
            if best not in taken:
                taken.discard(int(rows[leaf]))
                rows[leaf] = best
                taken.add(int(best))
    if max_bone_length <= 0:
        return rows, edges
    new_rows, new_edges = rows.tolist(), []
    # Bones well under max_bone_length stay one bone; only the others are measured exactly.
    vectors = centers[rows[edges[:, 1]]] - centers[rows[edges[:, 0]]]
    short = (np.sqrt((vectors * vectors).sum(axis=1)) < 0.9 * max_bone_length).tolist()
    for (a, b), is_short in zip(edge_list, short):
        if is_short:
            new_edges.append((a, b))
            continue
        pa, pb = centers[new_rows[a]], centers[new_rows[b]]
        bone = pb - pa
        pieces = _bone_pieces(math.sqrt(bone.dot(bone)), max_bone_length, 0.0)
        chain = [a]
        for i in range(1, pieces):
            index = tuple(grid.voxel_of((pa + (i / pieces) * bone)[None])[0])
            row = int(lookup[index])
            if row >= 0 and row not in taken:
                taken.add(row)
                new_rows.append(row)
                chain.append(len(new_rows) - 1)
        chain.append(b)
        new_edges.extend(zip(chain[:-1], chain[1:]))
    edges = np.sort(np.array(new_edges, dtype=np.int64).reshape(-1, 2), axis=1)
    return np.array(new_rows, dtype=np.int64), edges


def mirror_plane(interior: np.ndarray, *, min_iou: float = SkeletonOptions.symmetry,
                 search: int = 8):
    """The grid-axis mirror plane of a voxel set, when it has one.

    For each axis, planes normal to it at multiples of half a voxel (so that the reflection
    ``i -> m - i`` maps voxels onto voxels) within ``search`` half-voxels of the voxels' centre
    of mass (a tail curled to one side moves the centre of mass off the body's plane); the
    set's symmetry about a plane is the intersection over union of the set and its reflection.
    The plane of highest IoU is returned when that is at least ``min_iou``.

    Parameters
    ----------
    interior : (nx, ny, nz) bool
    min_iou : float
        In [0, 1].
    search : int
        Half-voxels either side of the centre of mass.

    Returns
    -------
    (axis, m, iou) or None
        Voxel index ``i`` along ``axis`` reflects to ``m - i``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; the symmetry rule is this project's (an animator expects
       a symmetric model to get a symmetric skeleton).
    """
    interior = np.asarray(interior, dtype=bool)
    total = int(np.count_nonzero(interior))
    if total == 0:
        return None
    best = None
    # A sparse set (a slender model in its box) is counted voxel by voxel, a dense one slice
    # by slice; the counts are the same.
    voxels = _argwhere(interior) if 10 * total < interior.size else None
    for axis in range(3):
        a = np.moveaxis(interior, axis, 0)
        n = a.shape[0]
        # Voxels per slice (exact counts either way).
        profile = np.bincount(voxels[:, axis], minlength=n) if voxels is not None \
            else a.reshape(n, -1).sum(axis=1)
        centre = int(np.round(2.0 * (profile @ np.arange(n)) / total))
        planes = np.arange(centre - search, centre + search + 1)
        if voxels is not None:
            overlaps = _mirror_overlaps(interior, voxels, axis, planes).tolist()
        for p, m in enumerate(planes.tolist()):
            # Voxel i meets its mirror m - i; both in the grid for max(0, m - n + 1) <= i
            # <= min(n - 1, m).
            lo, hi = max(0, m - n + 1), min(n - 1, m)
            if hi < lo:
                continue
            if voxels is not None:
                both = overlaps[p]
            else:
                both = int(np.count_nonzero(a[lo:hi + 1] & a[m - lo:m - hi - 1 if m - hi > 0
                                                           else None:-1]))
            iou = both / (2 * total - both)
            if best is None or iou > best[2]:
                best = (axis, m, iou)
    return best if best[2] >= min_iou else None


def mirror_limbs(graph: ThinnedGraph, chains: list, grid, axis: int, m: int, *,
                 reach: float = 3.0) -> list:
    """Give a limb kept on one side of a mirror plane its mirror image where the clean-up
    pruned it (a cow's second horn, an ear).

    The clean-up passes decide each twig on its own, and thinning breaks ties in grid order,
    so on a symmetric body one of two mirrored horns can fall below a spur test the other
    passes. For every leaf joint off the plane (``i -> m - i`` along ``axis``), when no point
    of the chains lies within ``reach`` voxels of its reflection but a thinned point does,
    the thinned path from that point to the nearest point of the chains becomes a new leaf
    chain, when its length is within half and twice the kept limb's (along its chain from
    the leaf to the point nearest the reflection of the new limb's attachment); a chain it
    meets in its middle is split there.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    grid : Grid
    axis, m : int
        From :func:`mirror_plane`.
    reach : float
        Voxels.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    h = float(grid.voxel_size)
    plane = float(grid.origin[axis]) + (0.5 * m + 0.5) * h
    positions = graph.positions
    chains = list(chains)
    for _ in range(len(chains)):  # each round adds at most one limb
        degree = chain_degrees(chains)
        on_chains = np.unique(np.concatenate([np.asarray(c.path) for c in chains]))
        tree = cKDTree(positions[on_chains])
        added = False
        for chain in sorted(chains, key=lambda c: (int(c.start), int(c.end))):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            for leaf in (int(chain.path[0]), int(chain.path[-1])):
                if degree.get(leaf, 0) != 1 or abs(positions[leaf, axis] - plane) < reach * h:
                    continue
                mirrored = positions[leaf].copy()
                mirrored[axis] = 2.0 * plane - mirrored[axis]
                if tree.query(mirrored)[0] <= reach * h:
                    continue
                gap, start = cKDTree(positions).query(mirrored)
                if gap > reach * h:
                    continue
                distance, predecessor = dijkstra(graph.adjacency, directed=False,
                                                 indices=int(start), return_predecessors=True)
                reached = distance[on_chains]
                if not np.isfinite(reached).any():
                    continue
                target = int(on_chains[int(np.argmin(reached))])
                length = float(distance[target])
                # The kept limb's own length: along its chain from the leaf to the point
                # nearest the reflection of where the new limb attaches.
                path = np.asarray(chain.path) if leaf == int(chain.path[-1]) \
                    else np.asarray(chain.path)[::-1]
                anchor = positions[target].copy()
                anchor[axis] = 2.0 * plane - anchor[axis]
                k = int(np.argmin(np.linalg.norm(positions[path] - anchor, axis=1)))
                own = float(arc_lengths(positions, path[k:])[-1]) if k < len(path) - 1 else 0.0
                if not 0.5 * own <= length <= 2.0 * own:
                    continue
                path = [target]
                while path[-1] != int(start):
                    path.append(int(predecessor[path[-1]]))
                chains = _split_at(chains, target)
                chains.append(Chain(target, int(start), np.array(path, dtype=np.int64)))
                added = True
                break
            if added:
                break
        if not added:
            break
    return chains


def _split_at(chains: list, node: int) -> list:
    """Split the chain that passes through ``node`` in its middle into two chains there."""
    out = []
    for chain in chains:
        path = np.asarray(chain.path)
        inner = np.flatnonzero(path[1:-1] == node) + 1 if len(path) > 2 else []
        if len(inner) == 0:
            out.append(chain)
            continue
        k = int(inner[0])
        out.append(Chain(int(path[0]), node, path[:k + 1].copy()))
        out.append(Chain(node, int(path[-1]), path[k:].copy()))
    return out


def grid_mirror_plane(grid, *, min_iou: float = SkeletonOptions.symmetry):
    """:func:`mirror_plane` of a grid's interior, computed once per grid (the placement's
    features and the symmetry rule both ask for it).

    Returns
    -------
    (axis, m, iou) or None
    """
    known = grid.__dict__.get("_mirror_plane")
    if known is None:
        known = mirror_plane(grid.interior, min_iou=0.0)
        object.__setattr__(grid, "_mirror_plane", known)  # a cache, not a field
    return known if known is not None and known[2] >= min_iou else None


@numba.njit(cache=True)
def _mirror_overlaps(interior, voxels, axis, planes):
    """For each plane ``m``, the voxels whose mirror ``i -> m - i`` along ``axis`` is in the
    grid and interior too (:func:`mirror_plane`'s overlap of the set and its reflection)."""
    n = interior.shape[axis]
    out = np.zeros(planes.shape[0], dtype=np.int64)
    for v in range(voxels.shape[0]):
        i, j, k = voxels[v, 0], voxels[v, 1], voxels[v, 2]
        for p in range(planes.shape[0]):
            if axis == 0:
                mirror = planes[p] - i
                if 0 <= mirror < n and interior[mirror, j, k]:
                    out[p] += 1
            elif axis == 1:
                mirror = planes[p] - j
                if 0 <= mirror < n and interior[i, mirror, k]:
                    out[p] += 1
            else:
                mirror = planes[p] - k
                if 0 <= mirror < n and interior[i, j, mirror]:
                    out[p] += 1
    return out


def symmetrize_joints(field, rows: np.ndarray, axis: int, m: int, iou: float = 1.0):
    """Move mirror-paired joints to mirror positions about the plane ``i -> m - i``.

    Two joints pair when each is the other's nearest joint to its reflection, within the
    larger of two voxels and its surface distance. A pair moves to ``(a + R b) / 2`` and its
    reflection (rounded to voxels); a joint paired with itself (on the plane) moves onto the
    plane when ``m`` is even. A move is made only when the new voxels are interior and free.

    Parameters
    ----------
    field : ForceField
    rows : (j,) int
        Joints as indices into the field's points.
    axis, m : int
        From :func:`mirror_plane`.
    iou : float
        Unused (the third value :func:`mirror_plane` returns).

    Returns
    -------
    (j,) int64
        The joints, in the same order.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    grid = field.grid
    rows = np.array(rows, dtype=np.int64)
    if len(rows) == 0:
        return rows
    lookup = grid.row_index
    voxels = np.asarray(grid.voxels, dtype=np.int64)[rows]
    mirrored = voxels.copy()
    mirrored[:, axis] = m - mirrored[:, axis]
    reach = np.maximum(2.0, np.asarray(field.shortest, dtype=np.float64)[rows]
                       / grid.voxel_size)
    gap, partner = cKDTree(voxels).query(mirrored)
    taken = set(rows.tolist())

    def free(index):
        if (index < 0).any() or (index >= np.array(grid.shape)).any():
            return -1
        row = int(lookup[tuple(index)])
        return row

    for a in range(len(rows)):
        b = int(partner[a])
        if gap[a] > reach[a] or partner[b] != a or gap[b] > reach[b] or b < a:
            continue
        if a == b:
            if m % 2:
                continue
            target = voxels[a].copy()
            target[axis] = m // 2
            row = free(target)
            if row >= 0 and (row == rows[a] or row not in taken):
                taken.discard(int(rows[a]))
                rows[a] = row
                taken.add(row)
            continue
        target = np.floor(0.5 * (voxels[a] + mirrored[b]) + 0.5).astype(np.int64)
        other = target.copy()
        other[axis] = m - other[axis]
        ra, rb = free(target), free(other)
        if ra < 0 or rb < 0 or ra == rb:
            continue
        if (ra != rows[a] and ra in taken) or (rb != rows[b] and rb in taken):
            continue
        taken.discard(int(rows[a]))
        taken.discard(int(rows[b]))
        rows[a], rows[b] = ra, rb
        taken.update((ra, rb))
    return rows


def _bone_pieces(length: float, max_bone_length: float, bone_length: float) -> int:
    """How many equal bones a path of ``length`` is cut into: ``round(length / bone_length)``,
    or more to keep each at most ``max_bone_length`` (a zero turns either rule off)."""
    pieces = 1
    if max_bone_length > 0:
        pieces = math.ceil(length / max_bone_length - 1e-9)
    if bone_length > 0:
        pieces = max(pieces, math.floor(length / bone_length + 0.5))
    return pieces


def drop_small_parts(rows: np.ndarray, edges: np.ndarray, part_extent: np.ndarray,
                     part_size: np.ndarray, min_extent: int):
    """Remove the joints of voxel parts too small to articulate.

    A part of the interior that the voxels do not connect to the rest and that spans fewer
    than ``min_extent`` voxels along every grid axis (a stray voxel at a horn's tip, a rivet)
    would get a joint of its own, hung from the nearest joint of the body by a bone that
    crosses empty space; like a part with no interior voxel at all, it is left to the binding
    (its vertices go to the nearest joints). A thin but long part (a spider's leg modelled
    apart) spans many voxels and keeps its joints; so do the joints of the largest part.

    Parameters
    ----------
    rows : (j,) int
        Joints as indices into the field's points.
    edges : (e, 2) int
        Bones, as pairs of positions in ``rows``.
    part_extent : (j,) float
        Voxels spanned by each joint's part along its longest grid axis.
    part_size : (j,) float
        Voxels in each joint's part.
    min_extent : int

    Returns
    -------
    rows : (k,) int64
    edges : (f, 2) int64
        Renumbered over the kept joints.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3; this rule is this project's.
    """
    rows = np.asarray(rows, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    part_extent = np.asarray(part_extent, dtype=np.float64)
    part_size = np.asarray(part_size, dtype=np.float64)
    if len(rows) == 0:
        return rows, edges
    keep = (part_extent >= min_extent) | (part_size == part_size.max())
    slot = np.full(len(rows), -1, dtype=np.int64)
    slot[keep] = np.arange(int(keep.sum()))
    edges = slot[edges]
    edges = edges[(edges >= 0).all(axis=1)]
    return rows[keep], edges.reshape(-1, 2)


def _links(adjacency: csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """The (row, column) pairs of a csr matrix's stored entries, int64, in its order."""
    rows = np.repeat(np.arange(adjacency.shape[0], dtype=np.int64), np.diff(adjacency.indptr))
    return rows, adjacency.indices.astype(np.int64)


def _link_parts(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[int, np.ndarray]:
    """``connected_components`` of the undirected graph of ``n`` nodes and links
    ``rows[i]``-``cols[i]``: the same count and labels (numbered by lowest node), without
    scipy's checks and conversions, which cost more than the search on a skeleton's few
    hundred nodes."""
    from .model import link_components

    label = link_components(int(n), np.ascontiguousarray(rows, dtype=np.int64),
                        np.ascontiguousarray(cols, dtype=np.int64))
    return (int(label.max()) + 1 if n else 0), label


def _unique_rows(pairs: np.ndarray) -> np.ndarray:
    """``np.unique(pairs, axis=0)`` of ``(k, 2)`` non-negative integers, (k', 2): one key per
    row sorts and compares as the rows do (lexicographically), for a fraction of the time."""
    pairs = np.asarray(pairs).reshape(-1, 2)
    if len(pairs) == 0:
        return pairs
    width = int(pairs[:, 1].max()) + 1
    keys = np.unique(pairs[:, 0].astype(np.int64) * width + pairs[:, 1])
    return np.stack([keys // width, keys % width], axis=1).astype(pairs.dtype)


def _argwhere(mask: np.ndarray) -> np.ndarray:
    """``np.argwhere(mask)`` of a 3-D mask, the same array, from the flat indices (numpy's
    multi-dimensional nonzero costs about four times as much)."""
    flat = np.flatnonzero(mask)
    return np.stack(np.unravel_index(flat, mask.shape), axis=1)
