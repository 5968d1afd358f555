"""The options of the skeleton stages (paper §3.3), one set of defaults for every model."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..defaults import DEFAULT_METHOD, DEFAULT_PLACEMENT, KEEP_EVERY_END, METHODS
from ..errors import OptionError


GROUPINGS = ("ball", "transitive")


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
        (:data:`forcerig.defaults.KEEP_EVERY_END`) keeps every end.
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
