"""The options of the whole pipeline, :class:`RigOptions` with the skeleton stages'
:class:`SkeletonOptions`, and :func:`make_options`, which builds them from keywords: every option
is made and checked here, one way (a bad value raises :class:`OptionError` naming the field).

This module imports no stage: every default comes from :mod:`forcerig.core.defaults`, so the result
types (:mod:`forcerig.core.results`) and the command line can use the options without loading the
numerical code.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
import re

import numpy as np

from .defaults import (BINDINGS, BODY_CHOICES, DEFAULT_AXIS, DEFAULT_BACKEND, DEFAULT_BODY,
                       DEFAULT_BINDING, DEFAULT_DIRECTIONS, DEFAULT_JOINTS_PER_VERTEX,
                       DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT, DEFAULT_METHOD,
                       DEFAULT_N_RAYS, DEFAULT_NAMING, DEFAULT_OCTREE_LEVEL, DEFAULT_PLACEMENT,
                       DEFAULT_VOXEL_SIZE, NAMINGS, SIGNED_AXES,
                       DIRECTION_SETS, MAX_REFINEMENTS, METHODS, N_RAYS_RANGE,
                       OCTREE_LEVEL_RANGE, PAPER_BINDING, RAY_BACKENDS)
from .errors import OptionError


def parse_memory_limit(value) -> int:
    """``memory_limit`` in bytes, from a number of bytes or a string such as ``"4GiB"``,
    ``"500MB"``, ``"8G"`` (K, M, G, T: powers of 1024 with or without ``i``; ``KB``, ``MB``...:
    powers of 1000).

    Raises
    ------
    OptionError
        For anything else, or a value that is not positive.
    """
    if isinstance(value, bool):
        value = None
    if isinstance(value, (int, float, np.integer, np.floating)) and np.isfinite(value) \
            and value > 0:
        return int(value)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*"
                             r"([kKmMgGtT]?)(i?)([bB]?)\s*", value)
        if match:
            number, prefix, binary, byte = match.groups()
            power = "kmgt".find(prefix.lower()) + 1 if prefix else 0
            base = 1000 if (byte and not binary and prefix) else 1024
            amount = float(number) * base ** power
            if amount >= 1:
                return int(amount)
    raise OptionError(f"memory_limit must be a number of bytes or a size such as '4GiB', "
                      f"'500MB', got {value!r}")


def parse_axis(value, option: str):
    """``None`` for ``auto`` (or None), else the unit vector, ``(3,) float64``, of a signed
    axis (``"+Y"``, ``"-z"``; ``"y"`` means ``+Y``) or of a non-zero 3-vector.

    Raises
    ------
    OptionError
        Naming ``option``, for anything else.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == DEFAULT_AXIS):
        return None
    if isinstance(value, str):
        text = value.strip().upper()
        if len(text) == 1:
            text = "+" + text
        if text in SIGNED_AXES:
            out = np.zeros(3)
            out["XYZ".index(text[1])] = 1.0 if text[0] == "+" else -1.0
            return out
    elif not isinstance(value, (bool, np.bool_)):
        try:
            v = np.asarray(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            v = np.zeros(0)
        if v.shape == (3,) and np.isfinite(v).all() and np.linalg.norm(v) > 0:
            return v / np.linalg.norm(v)
    problem = f"must be auto, one of {', '.join(SIGNED_AXES)} or a 3-vector, got {value!r}"
    raise OptionError(f"{option} {problem}", option=option, problem=problem)


@dataclass(frozen=True)
class SkeletonOptions:
    """Options of the skeleton stages (paper §3.3), one set of defaults for every model.

    Only what a user would turn is an option; the rules of ``method="forcerig"`` that need no
    knob are constants beside the code that uses them. Lengths marked *voxels* are multiples of
    the grid's voxel size; lengths marked *unit* are fractions of the unit cube the model is
    scaled into (its longest side is 1). What each option does to the 62 artist-rigged models
    when turned off (``benchmarks/ablation.py``) is in ``benchmarks/RESULTS.md``.

    Attributes
    ----------
    method : {"forcerig", "paper"}
        ``forcerig`` runs the paper's steps with every fix of this project; ``paper`` runs the
        literal steps (rules 1 and 2 of the thinning, border points only, transitive
        grouping, no clean-up but ``min_joint_spacing``) and ignores the fields marked
        (forcerig), see :meth:`paper`.
    min_group_radius : float, default 1.5
        (forcerig) Voxels; the smallest grouping radius, so that candidates in parts thinner
        than a voxel or two still group. Refined parts (:mod:`forcerig.voxels.refine`) keep it
        in base voxels.
    spur_ratio : float, default 1.0
        (forcerig) A leaf chain is a spur, and removed, when its length plus the leaf's surface
        distance is less than ``spur_ratio`` times the body's extent at the branch joint it
        hangs from (:func:`~forcerig.skeleton.pruning.spread_radius`, about 2.2 radii on a
        tube): it then ends inside or just outside the body there
        (:func:`~forcerig.skeleton.pruning.remove_spurs`). Higher prunes more of the short
        limbs, 0 keeps every spur.
    bend_tolerance : float, default 0.15
        (forcerig) A chain gets a joint at its farthest point from the straight bone when that
        distance exceeds ``bend_tolerance`` times the bone's length (and one voxel), repeated on
        the halves; also wherever the straight bone would leave the mesh. 0 disables both.
    limb_root : float, default 1.0
        (forcerig) Each chain gets a joint where it leaves a branch joint, this many times the
        branch's surface distance along it: hips, shoulders, the base of a neck or tail
        (:func:`~forcerig.skeleton.joints.place_chain_joints`). 0 disables.
    link_roots : bool, default False
        (forcerig) ``limb_root`` joints also on chains between two branch joints, such as a
        spine between the hips and the shoulders, at both ends. A limb leaves the body where
        it leaves the branch joint's ball, but a link of the torso leaves one hub only to enter
        the next: its joints are placed by the spacing and bend rules, as an animator spaces a
        spine.
    constriction : float, default 0.3
        (forcerig) Chains get a joint at each narrowing of the body, where the surface
        distance dips by at least this fraction below the widest point on both sides (a wrist,
        an ankle, a neck; :func:`~forcerig.skeleton.joints.place_chain_joints`). 0 disables.
    bone_length : float, default 0.2
        (forcerig) Unit; the bone length a long chain is cut to: a chain (between the joints
        the other rules placed) of length ``L`` is cut into ``round(L / bone_length)`` equal
        bones, so a spine or a tail gets joints at a regular spacing relative to its own
        length (a chain 1.4 times ``bone_length`` long keeps one bone rather than getting two
        short ones); a limb's last bone, lengthened to its tip by ``tip_ratio``, is cut to at
        most this length (:func:`~forcerig.skeleton.joints.extend_leaves`). Smaller gives more
        joints. 0 disables.
    tip_ratio : float, default 0.7
        (forcerig) Limb end joints move out along their bone while the surface distance stays
        above this fraction of theirs (:func:`~forcerig.skeleton.joints.extend_leaves`), so a
        limb's last joint reaches its cap instead of stopping a radius short; smaller goes
        further out. 0 disables.
    min_joint_spacing : float, default 1.5
        Voxels; bones shorter than this are contracted into their lower-force joint
        (:func:`~forcerig.skeleton.joints.merge_close_joints`); joints are distinct voxel
        centres, so no two are closer than a voxel.
    mirror_limbs : bool, default False
        (forcerig) On a mirror-symmetric interior, a limb the clean-up kept on one side gets
        back its mirror image where that was pruned
        (:func:`~forcerig.skeleton.symmetry.mirror_limbs`): spot's second horn. Off by
        default: artists often leave the restored twig unrigged on both sides.
    placement : str, default "rules"
        (forcerig) How joints are placed along the cleaned chains
        (:func:`~forcerig.skeleton.steps.place_joints`): ``rules`` (``limb_root``,
        ``constriction``, ``bend_tolerance`` and ``bone_length``,
        :func:`~forcerig.skeleton.joints.place_chain_joints`), ``even`` (a joint every four
        voxels along each chain, no learning), ``learned`` (the placement model shipped with
        forcerig, trained on 62 artists' rigs: which leaf chains an artist rigs, how many
        joints each chain gets and where; :mod:`forcerig.skeleton.placement`), or the path of
        a placement file written by ``forcerig train``. The learned placement does not beat
        the rules under cross-validation (``benchmarks/RESULTS.md``), so the rules stay the
        default.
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
        # Checked as RigOptions checks its fields: once, at construction, naming the field.
        for name in ("mirror_limbs", "link_roots"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                _refuse(name, f"must be True or False, got {value!r}")
        if not isinstance(self.placement, str) or not self.placement:
            _refuse("placement", f"must be rules, even, learned or the path of a placement "
                                 f"file, got {self.placement!r}")
        _check_choice("method", self.method, METHODS)
        for name in ("min_group_radius", "spur_ratio", "tip_ratio", "limb_root",
                     "bend_tolerance", "min_joint_spacing", "constriction", "bone_length"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                _refuse(name, f"must be a finite number >= 0, got {value!r}")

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


@dataclass(frozen=True)
class RigOptions:
    """Every option of the pipeline, with its default.

    Attributes
    ----------
    voxel_size : float
        The paper's *Voxel-Size* (§3.1), a fraction of the unit cube.
    octree_level : int
        The paper's *Octree-Level* (§3.2), used by the ``octree`` ray backend.
    max_refinement : int
        Where the grid misses thin parts, voxelise them again up to this many times finer in
        local grids (the paper's multi-resolution future work, §5; :mod:`forcerig.voxels.refine`):
        1 (off), 2, 4, 8 or 16. With ``method="paper"`` the default is 1.
    n_rays : int
        About how many ray directions per interior point (§3.1).
    directions : str
        The direction set: ``lattice`` (integer steps of the voxel grid, whose rays the points
        along one grid line share) or ``fibonacci`` (exactly ``n_rays``, every point casting
        all); see :func:`forcerig.field.directions.ray_directions`.
    backend : str
        Ray backend: ``auto``, ``embree`` or ``octree``.
    method : str
        ``forcerig`` (default: the paper plus the improvements) or ``paper`` (the plain pipeline).
    binding : str
        Skin binding (§3.4): ``rigid``, ``smooth`` (the paper's) or a variant named
        ``WEIGHTING-DISTANCE-TARGET`` (see :func:`forcerig.binding.skinning.bind`). With
        ``method="paper"`` the default is the paper's ``smooth``.
    joints_per_vertex : int
        S, the number of joints each vertex is bound to (§3.4).
    skeleton : SkeletonOptions
        Options of the skeleton stages (§3.3).
    memory_limit : int or str
        Memory budget of the run in bytes, or a size such as ``"4GiB"`` (default 2 GiB),
        parsed here once (:func:`parse_memory_limit`): the options hold it in bytes, an int,
        and hand that down to every check. A voxel size whose estimated peak
        (:func:`forcerig.voxels.memory.estimate_memory`) exceeds it is refused before the
        work, naming the smallest voxel size that fits.
    body : str
        The body plan (:func:`forcerig.body.plan.find_body`): ``auto`` (recognised; ``generic``,
        today's pipeline, when none fits) or one of ``humanoid``, ``quadruped``, ``winged``,
        ``multilegged``, ``limbless``, ``generic`` to force it.
    up, front : str or tuple of float
        The model's up and facing: ``auto`` (found from the shape and skeleton), a signed
        axis (``+Y``, ``-Z``...) or a 3-vector (kept as a tuple of floats).
    body_tables : str or None
        The body stage's learned proportions (:mod:`forcerig.body.tables`): None for the
        tables shipped with forcerig, or the path of a file written by
        ``forcerig train --body-tables`` from a studio's own rigs.
    names : str
        How bones are named (:func:`forcerig.body.names.name_bones`): ``auto`` (Mixamo's
        names for a humanoid, the package's scheme for the other plans, chains and sides for
        ``generic``), ``mixamo``, ``unity``, ``vrm``, ``ue``, ``blender`` or ``forcerig``.

    Raises
    ------
    OptionError
        At construction, for any field outside its range (the one the stage that uses it
        accepts), naming the field (``OptionError.option``) and what was received.
    """

    voxel_size: float = DEFAULT_VOXEL_SIZE
    octree_level: int = DEFAULT_OCTREE_LEVEL
    max_refinement: int = DEFAULT_MAX_REFINEMENT
    n_rays: int = DEFAULT_N_RAYS
    directions: str = DEFAULT_DIRECTIONS
    backend: str = DEFAULT_BACKEND
    method: str = DEFAULT_METHOD
    binding: str = DEFAULT_BINDING
    joints_per_vertex: int = DEFAULT_JOINTS_PER_VERTEX
    skeleton: SkeletonOptions = dataclasses.field(default_factory=SkeletonOptions)
    memory_limit: int = DEFAULT_MEMORY_LIMIT
    body: str = DEFAULT_BODY
    up: str | tuple = DEFAULT_AXIS
    front: str | tuple = DEFAULT_AXIS
    body_tables: str | None = None
    names: str = DEFAULT_NAMING

    def __post_init__(self):
        # Every option is checked here, once, before any work: a bad value found by the stage
        # that uses it would cost the user the stages before it.
        _check_number("voxel_size", self.voxel_size, low=0.0, high=1.0, open_low=True,
                      open_high=True, meaning="a fraction of the unit cube")
        _check_integer("octree_level", self.octree_level, *OCTREE_LEVEL_RANGE)
        _check_integer("n_rays", self.n_rays, *N_RAYS_RANGE)
        _check_choice("directions", self.directions, DIRECTION_SETS)
        _check_choice("backend", self.backend, RAY_BACKENDS)
        _check_choice("method", self.method, METHODS)
        _check_choice("binding", self.binding, BINDINGS)
        _check_integer("joints_per_vertex", self.joints_per_vertex, 1, None)
        _check_choice("names", self.names, NAMINGS)
        # Parsed once, here: every stage that checks memory is handed bytes.
        object.__setattr__(self, "memory_limit", parse_memory_limit(self.memory_limit))
        check_max_refinement(self.max_refinement)
        _check_choice("body", self.body, BODY_CHOICES)
        directions = {}
        for option in ("up", "front"):
            value = getattr(self, option)
            vector = parse_axis(value, option)
            directions[option] = vector
            if vector is not None and not isinstance(value, str):
                # A vector is kept as a tuple, so that the options stay hashable.
                object.__setattr__(self, option, tuple(float(x) for x in value))
        if directions["up"] is not None and directions["front"] is not None \
                and abs(float(directions["up"] @ directions["front"])) > 1e-6:
            _refuse("front", f"must be orthogonal to up, got up {self.up!r} and front "
                             f"{self.front!r}")
        if self.body_tables is not None and (not isinstance(self.body_tables, str)
                                             or not self.body_tables):
            _refuse("body_tables", f"must be None or the path of a body table file, got "
                                   f"{self.body_tables!r}")
        if not isinstance(self.skeleton, SkeletonOptions):
            _refuse("skeleton", f"must be a SkeletonOptions, got {type(self.skeleton).__name__}")


def check_max_refinement(value) -> int:
    """``max_refinement`` as an int, once it is one of the caps the refinement takes: 1 (off),
    2, 4, 8 or 16 (:data:`~forcerig.core.defaults.MAX_REFINEMENTS`)."""
    if not _is_integer(value) or value not in MAX_REFINEMENTS:
        _refuse("max_refinement", f"must be 1 (off), 2, 4, 8 or 16, got {value!r}")
    return int(value)


def _refuse(option: str, problem: str):
    raise OptionError(f"{option} {problem}", option=option, problem=problem)


def _is_integer(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _check_integer(option: str, value, low: int, high: int | None) -> None:
    if not _is_integer(value) or value < low or (high is not None and value > high):
        span = f"in [{low}, {high}]" if high is not None else f">= {low}"
        _refuse(option, f"must be an integer {span}, got {value!r}")


def _check_number(option: str, value, *, low: float, high: float, open_low: bool,
                  open_high: bool, meaning: str) -> None:
    number = (isinstance(value, (int, float, np.integer, np.floating))
              and not isinstance(value, (bool, np.bool_)))
    inside = number and math.isfinite(value) and (
        (value > low if open_low else value >= low) and (value < high if open_high else value <= high))
    if not inside:
        span = f"{'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
        _refuse(option, f"must be a number in {span} ({meaning}), got {value!r}")


def _check_choice(option: str, value, choices) -> None:
    if not isinstance(value, str) or value not in choices:
        _refuse(option, f"must be one of {', '.join(choices)}, got {value!r}")


def make_options(options: RigOptions | None = None, **overrides) -> RigOptions:
    """Build :class:`RigOptions` from an optional base and keyword overrides.

    A keyword may name a field of :class:`RigOptions` or of :class:`SkeletonOptions`; anything
    else is an :class:`OptionError` listing the valid names.
    """
    options = options or RigOptions()
    rig_fields = {f.name for f in dataclasses.fields(RigOptions)} - {"skeleton"}
    skeleton_fields = {f.name for f in dataclasses.fields(SkeletonOptions)}
    unknown = sorted(set(overrides) - rig_fields - skeleton_fields)
    if unknown:
        raise OptionError(
            f"unknown option {unknown[0]!r}; valid options are "
            f"{', '.join(sorted(rig_fields | skeleton_fields))}"
        )
    skeleton_overrides = {k: v for k, v in overrides.items() if k in skeleton_fields}
    rig_overrides = {k: v for k, v in overrides.items() if k in rig_fields}
    skeleton = options.skeleton
    if "method" in rig_overrides:
        method = rig_overrides["method"]
        _check_choice("method", method, METHODS)
        skeleton_overrides.setdefault("method", method)
        if method == "paper":
            # The paper's binding: S nearest joints by straight-line distance (§3.4), and its
            # one fixed voxel size (the refinement is its future work, §5).
            rig_overrides.setdefault("binding", PAPER_BINDING)
            rig_overrides.setdefault("max_refinement", 1)
    if skeleton_overrides:
        skeleton = dataclasses.replace(skeleton, **skeleton_overrides)
    return dataclasses.replace(options, skeleton=skeleton, **rig_overrides)
