"""The options of the skeleton stages (paper §3.3), one set of defaults for every model.

Only what a user would turn is an option. The rules of ``method="forcerig"`` that earn their
place on the 62 artist-rigged models but need no knob are constants beside the code that
uses them (the thinning's :data:`forcerig.skeleton.thinning.END_ISOLATION`, the pruning's
:data:`forcerig.skeleton.pruning.SHEET_RATIO` and its neighbours,
:data:`forcerig.skeleton.loops.FOLD_LOOPS`, :data:`forcerig.skeleton.symmetry.MIRROR_IOU`,
:data:`forcerig.skeleton.hierarchy.MIN_PART_EXTENT`), each documented with what turning it
off does there; ``benchmarks/ablation.py`` measures every option and constant
(``benchmarks/quality/ablation.md``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core.defaults import DEFAULT_METHOD, DEFAULT_PLACEMENT, METHODS
from ..core.errors import OptionError


@dataclass(frozen=True)
class SkeletonOptions:
    """Options of the skeleton stages (paper §3.3), one set of defaults for every model.

    Lengths marked *voxels* are multiples of the grid's voxel size; lengths marked *unit* are
    fractions of the unit cube the model is scaled into (its longest side is 1). The measured
    effects are medians over the 62 artist-rigged models of ``../shared/data/rigged*`` with
    this one option turned off (``benchmarks/ablation.py``, ``benchmarks/quality/ablation.md``;
    the rules are not trained, so no fold is needed): CD-J2J, the joint ratio (joints over the
    artist's) and the stricter precision prec*; at the defaults 0.0470, 1.33 and 0.625.

    Attributes
    ----------
    method : {"forcerig", "paper"}
        ``forcerig`` runs the paper's steps with every fix of this project; ``paper`` runs the
        literal steps (rules 1 and 2 of the thinning, border points only, transitive
        grouping, no clean-up but ``min_joint_spacing``) and ignores the fields marked
        (forcerig), see :meth:`paper`. The plain pipeline under grouped cross-validation
        (``benchmarks/quality_report.py --cv``): CD-J2J 0.048 at a joint ratio 1.9.
    min_group_radius : float, default 1.5
        (forcerig) Voxels; the smallest grouping radius, so that candidates in parts thinner
        than a voxel or two still group. Off (0): CD-J2J 0.0475, ratio 1.35, prec* 0.619
        (34 models change, 19 of them for the worse). Refined parts (:mod:`forcerig.voxels.refine`)
        keep it in base voxels.
    spur_ratio : float, default 1.0
        (forcerig) A leaf chain is a spur, and removed, when its length plus the leaf's surface
        distance is less than ``spur_ratio`` times the body's extent at the branch joint it
        hangs from (:func:`spread_radius`, about 2.2 radii on a tube): it then ends inside or
        just outside the body there (:func:`remove_spurs`). Higher prunes more of the short
        limbs, 0 keeps every spur. Off: CD-J2J 0.0483, ratio 1.40, 18 models above twice the
        artist's joint count instead of 13; on the unrigged meshes nut gets 23 -> 68 joints,
        rocker_arm 19 -> 35.
    bend_tolerance : float, default 0.15
        (forcerig) A chain gets a joint at its farthest point from the straight bone when that
        distance exceeds ``bend_tolerance`` times the bone's length (and one voxel), repeated on
        the halves; also wherever the straight bone would leave the mesh. 0 disables both.
        Off: CD-J2J 0.0516, ratio 0.98, prec* 0.577.
    limb_root : float, default 1.0
        (forcerig) Each chain gets a joint where it leaves a branch joint, this many times the
        branch's surface distance along it: hips, shoulders, the base of a neck or tail
        (:func:`place_chain_joints`). 0 disables. Off: CD-J2J 0.0485, prec* 0.581.
    link_roots : bool, default False
        (forcerig) ``limb_root`` joints also on chains between two branch joints, such as a
        spine between the hips and the shoulders, at both ends. A limb leaves the body where
        it leaves the branch joint's ball, but a link of the torso leaves one hub only to enter
        the next: its joints are placed by the spacing and bend rules, as an animator spaces a
        spine. On: CD-J2J 0.0469, ratio 1.35, prec* 0.633, 14 models above twice the
        artist's count (41 change, 26 of them for the better on CD-J2J).
    constriction : float, default 0.3
        (forcerig) Chains get a joint at each narrowing of the body, where the surface
        distance dips by at least this fraction below the widest point on both sides (a wrist,
        an ankle, a neck; :func:`place_chain_joints`). 0 disables. Off: CD-J2J 0.0459,
        ratio 1.31, prec* 0.630.
    bone_length : float, default 0.2
        (forcerig) Unit; the bone length a long chain is cut to: a chain (between the joints
        the other rules placed) of length ``L`` is cut into ``round(L / bone_length)`` equal
        bones, so a spine or a tail gets joints at a regular spacing relative to its own
        length (a chain 1.4 times ``bone_length`` long keeps one bone rather than getting two
        short ones); a limb's last bone, lengthened to its tip by ``tip_ratio``, is cut to at
        most this length (:func:`extend_leaves`). Smaller gives more joints. 0 disables.
        Off: CD-J2J 0.0536, ratio 1.18, worst CD-J2J 0.103 -> 0.138 (quaternius_slime), 50
        of the 60 models it changes for the worse.
    tip_ratio : float, default 0.7
        (forcerig) Limb end joints move out along their bone while the surface distance stays
        above this fraction of theirs (:func:`extend_leaves`), so a limb's last joint reaches
        its cap instead of stopping a radius short; smaller goes further out. 0 disables.
        Off: CD-J2J 0.0496, CD-B2B 0.0306 -> 0.0295, ratio 1.22.
    min_joint_spacing : float, default 1.5
        Voxels; bones shorter than this are contracted into their lower-force joint
        (:func:`merge_close_joints`); joints are distinct voxel centres, so no two are closer
        than a voxel. Off: CD-J2J 0.0478, ratio 1.55, prec* 0.549, 20 models above twice the
        artist's count.
    mirror_limbs : bool, default False
        (forcerig) On a mirror-symmetric interior, a limb the clean-up kept on one side gets
        back its mirror image where that was pruned (:func:`mirror_limbs`): spot's second
        horn. Off by default: on, six models change and the medians go CD-J2J 0.0470 ->
        0.0476, ratio 1.33 -> 1.35, prec* 0.625 -> 0.615 (quaternius_manta_ray 0.068 ->
        0.051, kaykit_rogue_hooded 0.059 -> 0.069): artists often leave the restored twig
        unrigged on both sides.
    placement : str, default "rules"
        (forcerig) How joints are placed along the cleaned chains (:func:`place_joints`):
        ``rules`` (``limb_root``, ``constriction``, ``bend_tolerance`` and ``bone_length``,
        :func:`place_chain_joints`), ``even`` (a joint every four voxels along each chain, no
        learning), ``learned`` (the placement model shipped with forcerig, trained on 62
        artists' rigs: which leaf chains an artist rigs, how many joints each chain gets and
        where; :mod:`forcerig.skeleton.placement`), or the path of a placement file written by
        ``forcerig train``. Under grouped 5-fold cross-validation by source pack on the 62
        models (``benchmarks/quality_report.py --cv``), medians: rules CD-J2J 0.047, CD-B2B
        0.031, joint ratio 1.33 (13 models above 2), stricter precision / recall 0.62 / 0.51;
        learned 0.050, 0.032, 1.08 (5 above 2), 0.65 / 0.50; even 0.042, 0.030, 2.11 (34
        above 2), 0.60 / 0.54. The learned placement does not beat the rules on CD-J2J, so
        the rules stay the default.
    """

    method: str = DEFAULT_METHOD
    min_group_radius: float = 1.5
    spur_ratio: float = 1.0
    bend_tolerance: float = 0.15
    limb_root: float = 1.0
    link_roots: bool = False
    constriction: float = 0.3
    bone_length: float = 0.2
    tip_ratio: float = 0.7
    min_joint_spacing: float = 1.5
    mirror_limbs: bool = False
    placement: str = DEFAULT_PLACEMENT

    def __post_init__(self):
        for name in ("mirror_limbs", "link_roots"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise OptionError(f"{name} must be True or False, got {value!r}")
        if not isinstance(self.placement, str) or not self.placement:
            raise OptionError(f"placement must be rules, even, learned or the path of a "
                              f"placement file, got {self.placement!r}")
        if self.method not in METHODS:
            raise OptionError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        for name in ("min_group_radius", "spur_ratio", "tip_ratio", "limb_root",
                     "bend_tolerance", "min_joint_spacing", "constriction", "bone_length"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise OptionError(f"{name} must be a finite number >= 0, got {value!r}")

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
            self, min_group_radius=0.0, spur_ratio=0.0, bend_tolerance=0.0, limb_root=0.0,
            link_roots=False, constriction=0.0, bone_length=0.0, tip_ratio=0.0,
            mirror_limbs=False)
