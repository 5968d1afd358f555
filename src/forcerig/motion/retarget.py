"""Retargeting a clip onto a rig: bones matched by role, rest poses aligned, rotations carried.

For a clip bone ``c`` and the rig joint ``j`` of the same role, with ``W`` world rotations,
``G`` the rotation taking the clip's frame (up, left, front) to the rig's, and ``O_j`` the
rest alignment (the rotation taking the rig joint's rest bone vectors onto the clip bone's,
found by :meth:`scipy.spatial.transform.Rotation.align_vectors`)::

    D_j(t) = G · W_c(t) · W_c(ref)^-1 · G^-1 · O_j

is the joint's world rotation relative to its bind pose. Unmapped joints turn with their
parent (their local rotation stays at rest). Joint positions follow from the rotations along
the rig's bones; the hips travel as the clip's hips do, scaled by the ratio of hip heights.
Feet: where the clip holds a foot still on the floor, the rig's leg is solved (two-bone IK,
in the plane of the knee) so that its foot stays where it landed and on the rig's floor; where
the leg is too short for that (the hips' travel scaled by hip heights rises higher than the
rig's stretched leg reaches), the hips are lowered first.

Rotations are :class:`scipy.spatial.transform.Rotation` throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..body.roles import LEG_CHAINS, humanoid_structure, quadruped_structure, side_of
from ..core.errors import InputError
from .clip import Clip, plan_of_roles, rotation_part

__all__ = ["Target", "Motion", "retarget", "retarget_joints", "plan_of_roles"]

#: A foot is in contact where it is this close to its lowest height (fraction of the height).
CONTACT_HEIGHT = 0.03
#: ... and rises or falls slower than this (heights per second).
CONTACT_RISE = 0.3
#: A clip is in place where its hips end less than this from where they began, over the
#: ground (fraction of the height).
IN_PLACE = 0.05
#: Feet may sink below the clip's (scaled) foot by this much (fraction of the height).
FOOT_BAND = 0.005
#: Roles whose rotation is carried as a turn from rest, without rest alignment.
FEET = ("foot", "toe", "front_foot", "front_toe", "back_foot", "back_toe")
#: Seconds over which a foot eases into and out of its planted place.
CONTACT_RAMP = 0.1
#: The farthest a leg stretches to reach a planted foot (fraction of thigh plus shin): the
#: two-bone solver's own limit; beyond it the pelvis is lowered.
REACH = 0.9999


@dataclass(frozen=True, eq=False)
class Target:
    """The rig side of retargeting: joints, their bind pose and roles.

    Attributes
    ----------
    names : tuple of str
    parents : (j,) int64
        Parents first, -1 for roots.
    roles : tuple of (str or None)
    bind : (j, 4, 4) float64
        World matrix of each joint in the bind pose (the inverse of its inverse bind matrix).
    plan : str or None
    up, front : (3,) float64 or None
        The rig's orientation where known (``Rig.body``); else found from the roles.
    source : str
    """

    names: tuple
    parents: np.ndarray
    roles: tuple
    bind: np.ndarray
    plan: str | None = None
    up: np.ndarray | None = None
    front: np.ndarray | None = None
    source: str = "rig"

    @property
    def positions(self) -> np.ndarray:
        return self.bind[:, :3, 3]


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip retargeted onto a rig.

    Attributes
    ----------
    name : str
    fps : float
    rotations : (f, j, 4) float64
        World rotation of every joint relative to its bind pose (``xyzw``).
    positions : (f, j, 3) float64
        World position of every joint.
    contact : (f, k) bool
        Whether each of the ``k`` feet (``feet``) is in contact, from the clip.
    feet : tuple of int
        The rig joints of the feet ``contact`` is about.
    mapped : tuple of (int, int)
        (rig joint, clip bone) pairs of the same role.
    offsets : (j, 4) float64
        Rest alignment ``O_j`` of each rig joint (``xyzw``).
    frame : (3, 3) float64
        ``G``, the rotation from the clip's world frame into the rig's.
    scale : float
        Rig hip height over clip hip height.
    loop : bool
        The clip's first and last frames hold the same pose.
    advance : (f, 3) float64
        The forward travel given to an in-place locomotion clip (zeros otherwise).
    """

    name: str
    fps: float
    rotations: np.ndarray
    positions: np.ndarray
    contact: np.ndarray
    feet: tuple
    mapped: tuple
    offsets: np.ndarray
    frame: np.ndarray
    scale: float
    loop: bool
    advance: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    def local(self, parents, bind_rotations=None) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's transform relative to its parent, frame by frame: what a bone of an
        armature is keyed with.

        Parameters
        ----------
        parents : (j,) int
            The rig's parents (-1 for roots).
        bind_rotations : (j, 4) float, optional
            World rotation (``xyzw``) of each joint in the bind pose; default identity, as
            forcerig's joints have (a bone whose rest frame is the world's).

        Returns
        -------
        rotations : (f, j, 4) float64
            Local rotation ``W_parent^-1 W_joint`` (``xyzw``), world rotations ``W`` being the
            motion's turn of the bind rotation; a root's is its world rotation.
        translations : (f, j, 3) float64
            Local translation: the joint's position in its parent's frame.
        """
        parents = np.asarray(parents, dtype=np.int64)
        n_f, n_j = self.rotations.shape[:2]
        turn = Rotation.from_quat(self.rotations.reshape(-1, 4))
        if bind_rotations is not None:
            turn = turn * Rotation.from_quat(np.tile(np.asarray(bind_rotations, float), (n_f, 1)))
        world = turn.as_quat().reshape(n_f, n_j, 4)
        rotations = world.copy()
        translations = self.positions.copy()
        inner = np.flatnonzero(parents >= 0)
        if len(inner):
            up = Rotation.from_quat(world[:, parents[inner]].reshape(-1, 4)).inv()
            rotations[:, inner] = (up * Rotation.from_quat(world[:, inner].reshape(-1, 4))
                                   ).as_quat().reshape(n_f, len(inner), 4)
            offset = (self.positions[:, inner] - self.positions[:, parents[inner]]).reshape(-1, 3)
            translations[:, inner] = up.apply(offset).reshape(n_f, len(inner), 3)
        return rotations, translations

    def as_clip(self, target: "Target") -> Clip:
        """This motion as a :class:`Clip` on the target's skeleton (its bind pose the clip's
        reference pose): to write it out (:func:`forcerig.motion.bvh.bvh_text`) or retarget it
        again."""
        bind_rot = Rotation.from_matrix(rotation_part(target.bind))
        rotations, translations = self.local(target.parents, bind_rot.as_quat())
        parents = np.asarray(target.parents)
        rest_r = bind_rot.as_quat()
        rest_t = target.positions.copy()
        inner = np.flatnonzero(parents >= 0)
        up = bind_rot[parents[inner]].inv()
        rest_r[inner] = (up * bind_rot[inner]).as_quat()
        rest_t[inner] = up.apply(target.positions[inner] - target.positions[parents[inner]])
        n = len(target.names)
        return Clip(name=self.name, names=tuple(target.names), parents=parents.copy(),
                    rest_translations=rest_t, rest_rotations=rest_r, rest_scales=np.ones((n, 3)),
                    rotations=rotations, translations=translations,
                    scales=np.ones(translations.shape), fps=self.fps, roles=tuple(target.roles),
                    plan=target.plan, source=target.source, up=target.up)

    def skinning(self, bind: np.ndarray) -> np.ndarray:
        """``(f, j, 3, 4)`` skinning transforms: vertex ``v`` bound to joint ``j`` goes to
        ``M[t, j] @ (v, 1)``, with ``bind`` the ``(j, 4, 4)`` bind matrices."""
        rot = Rotation.from_quat(self.rotations.reshape(-1, 4)).as_matrix().reshape(
            self.rotations.shape[:2] + (3, 3))
        out = np.empty(rot.shape[:2] + (3, 4))
        out[..., :3] = rot
        out[..., 3] = self.positions - np.einsum("fjab,jb->fja", rot, bind[:, :3, 3])
        return out


def _structure(plan):
    if plan == "quadruped":
        return dict(quadruped_structure(n_spine=6, n_neck=4, n_tail=10, jaw=True, ears=True))
    return dict(humanoid_structure(fingers=True))


def _frame(positions: dict, up=None, front=None) -> np.ndarray:
    """``(3, 3)`` columns left, up, front of a body, from its role positions (or given)."""
    pairs = [(positions[r], positions[r[:-1] + "R"]) for r in positions
             if r.endswith(".L") and r[:-1] + "R" in positions]
    left = np.mean([a - b for a, b in pairs], axis=0) if pairs else None
    if up is None:
        top = [positions[r] for r in ("hips", "spine", "chest", "head", "neck") if r in positions]
        feet = [positions[r] for r in positions if "foot" in r or "shin" in r or "lower_leg" in r]
        if not top or not feet:
            raise InputError("cannot tell which way is up: the hips/head or the feet have no "
                             "role", "rig")
        up = np.mean(top, axis=0) - np.mean(feet, axis=0)
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    if front is not None:
        front = np.asarray(front, dtype=np.float64)
        front = front - up * (front @ up)
        front /= np.linalg.norm(front)
        left = np.cross(up, front)
    else:
        if left is None:
            raise InputError("cannot tell left from right: no bone pair has .L/.R roles", "rig")
        left = left - up * (left @ up)
        left /= np.linalg.norm(left)
        front = np.cross(left, up)
    return _snap(np.stack([left, up, front], axis=1))


def _snap(frame, degrees=20.0):
    """``frame`` with its up and left columns snapped to the nearest coordinate axes where each
    is within ``degrees`` of one (most files are axis-aligned; a leaning head should not tilt
    the body's frame)."""
    out = frame.copy()
    for col in (1, 0):
        axis = np.zeros(3)
        k = int(np.argmax(np.abs(out[:, col])))
        axis[k] = np.sign(out[k, col])
        if np.degrees(np.arccos(np.clip(out[:, col] @ axis, -1, 1))) < degrees:
            out[:, col] = axis
    left = out[:, 0] - out[:, 1] * (out[:, 0] @ out[:, 1])
    if np.linalg.norm(left) < 1e-9:
        return frame
    left /= np.linalg.norm(left)
    return np.stack([left, out[:, 1], np.cross(left, out[:, 1])], axis=1)


def retarget(clip: Clip, target: Target, *, feet: bool = True, root_motion: bool = True,
             name: str | None = None) -> Motion:
    """Retarget ``clip`` onto ``target``.

    Parameters
    ----------
    clip : Clip
        With roles (at least the hips and some limbs).
    target : Target
        With roles.
    feet : bool
        Plant the feet the clip holds on the floor (two-bone IK); off, the legs carry the
        clip's rotations unchanged.
    root_motion : bool
        For a walk or run made in place (the clip's hips do not travel while its feet slide
        under them): move the rig forward so that the feet in contact stay where they land
        (``Motion.advance``); off, the rig walks in place as the clip does.
    name : str, optional
        The motion's name (default the clip's).

    Returns
    -------
    Motion

    Raises
    ------
    InputError
        The clip is for another body plan than the rig (naming both), or fewer than two roles
        are shared.
    """
    clip_plan = clip.plan if clip.plan not in (None, "generic") else plan_of_roles(clip.roles)
    rig_plan = (target.plan if target.plan not in (None, "generic")
                else plan_of_roles(target.roles))
    if clip_plan and rig_plan and clip_plan != rig_plan:
        raise InputError(f"is a clip for a {clip_plan} body and the rig {target.source} is a "
                         f"{rig_plan}: give it a {rig_plan}'s clip", clip.source)
    plan = rig_plan or clip_plan or "humanoid"
    clip_of = {r: k for k, r in enumerate(clip.roles) if r}
    rig_of = {r: k for k, r in enumerate(target.roles) if r}
    shared = [r for r in rig_of if r in clip_of]
    if "hips" not in shared or len(shared) < 3:
        raise InputError(f"clip {clip.name!r} and the rig share {len(shared)} bone roles "
                         f"({', '.join(shared) or 'none'}); retargeting needs the hips and at least "
                         "two more (give a --map)", clip.source)
    structure = _structure(plan)

    world = clip.world()                                     # (f, n, 4, 4)
    c_pos = world[..., :3, 3]
    c_rot = rotation_part(world)
    ref_world, ref_pos = clip.rest_world()
    ref_rot = rotation_part(ref_world)
    r_pos = target.positions
    r_bind_rot = rotation_part(target.bind)

    rig_frame = _frame({r: r_pos[k] for r, k in rig_of.items()}, target.up, target.front)
    clip_frame = _frame({r: ref_pos[k] for r, k in clip_of.items()}, clip.up)
    G = rig_frame @ clip_frame.T

    # Hip heights above the ankles (the feet both sides have; else each one's lowest joint):
    # the legs' length, which the root's travel scales by.
    up_rig, up_clip = rig_frame[:, 1], clip_frame[:, 1]
    ankles = [r for r in shared if r.split(".")[0] in ("foot", "back_foot")]
    rig_floor = (float(np.mean([r_pos[rig_of[r]] @ up_rig for r in ankles])) if ankles
                 else float(np.min(r_pos @ up_rig)))
    clip_floor = (float(np.mean([ref_pos[clip_of[r]] @ up_clip for r in ankles])) if ankles
                  else float(np.min(ref_pos @ up_clip)))
    rig_hip = float(r_pos[rig_of["hips"]] @ up_rig) - rig_floor
    clip_hip = float(ref_pos[clip_of["hips"]] @ up_clip) - clip_floor
    if not (rig_hip > 0 and clip_hip > 0):
        raise InputError("the hips are not above the feet in the rest pose", clip.source)
    scale = rig_hip / clip_hip
    clip_height = float(np.ptp(ref_pos @ up_clip)) or 1.0

    # Rest alignment per shared role: the rig's bone vectors onto the clip's.
    def child_roles(role):
        out = []
        for child, parent in structure.items():
            if parent != role:
                continue
            if child in rig_of and child in clip_of:
                out.append(child)
            else:
                out.extend(child_roles(child))
        return out

    n_j = len(target.names)
    offsets = [None] * n_j
    parents = np.asarray(target.parents)
    order = _parents_first(parents)
    mapped = {}
    for r in shared:
        mapped[rig_of[r]] = clip_of[r]
    # Bones no role names but that carry the same name on both sides (a clip made for this very
    # skeleton, Mixamo onto Mixamo): matched by name, so that nothing of such a clip is lost.
    clip_by_name = {n: c for c, n in enumerate(clip.names)}
    taken = set(mapped.values())
    by_name = {}
    for j, bone in enumerate(target.names):
        c = clip_by_name.get(bone)
        if j not in mapped and c is not None and c not in taken and clip.roles[c] is None:
            mapped[j] = by_name[j] = c
    rig_children = [[] for _ in range(n_j)]
    for j in range(n_j):
        if parents[j] >= 0:
            rig_children[parents[j]].append(j)
    leaves = []
    for j in order:
        if j not in mapped:
            continue
        if j in by_name:  # bone vectors to the tree children matched the same way
            kids = [k for k in rig_children[j] if k in mapped
                    and clip.parents[mapped[k]] == mapped[j]]
            rig_vec = np.array([r_pos[k] - r_pos[j] for k in kids]).reshape(-1, 3)
            clip_vec = np.array([ref_pos[mapped[k]] - ref_pos[mapped[j]] for k in kids])
        else:
            kids = child_roles(target.roles[j])
            rig_vec = np.array([r_pos[rig_of[k]] - r_pos[j] for k in kids]).reshape(-1, 3)
            clip_vec = np.array([ref_pos[clip_of[k]] - ref_pos[mapped[j]] for k in kids])
        clip_vec = clip_vec.reshape(-1, 3) @ G.T
        keep = (np.linalg.norm(rig_vec, axis=1) > 0) & (np.linalg.norm(clip_vec, axis=1) > 0)
        if not keep.any():
            leaves.append(j)
            continue
        weights = np.ones(int(keep.sum()))
        if len(weights) > 1 and j not in by_name:
            weights[0] = np.inf  # the chain's own child (spine, neck) exactly
        offsets[j] = _align(clip_vec[keep], rig_vec[keep], weights)
    # Feet and toes carry the clip's turn away from its rest, not its bones' directions: a
    # foot's rest direction is its build (a chibi's steep foot, a realistic flat one), not a
    # pose, and the rig's flat foot must stay flat where the clip's stays at rest.
    for role, j in rig_of.items():
        if j in mapped and role.split(".")[0] in FEET:
            offsets[j] = Rotation.identity()
            if j in leaves:
                leaves.remove(j)
    for j in leaves:  # no bone vector: turned as the nearest aligned ancestor role
        anc = (_mapped_ancestor(target.roles[j], structure, mapped, rig_of) if j not in by_name
               else next((a for a in _ancestor_list(parents, j) if a in mapped), None))
        offsets[j] = offsets[anc] if anc is not None and offsets[anc] is not None else None
    for j in order:  # unmapped joints, and leaves without an aligned ancestor: as the parent
        if offsets[j] is None:
            offsets[j] = offsets[parents[j]] if parents[j] >= 0 else Rotation.identity()

    # Per frame: world rotations relative to bind.
    n_f = clip.n_frames
    G_rot = Rotation.from_matrix(G)
    rot = np.empty((n_f, n_j, 4))
    for j in order:
        if j in mapped:
            c = mapped[j]
            delta = Rotation.from_matrix(np.einsum("fab,cb->fac", c_rot[:, c], ref_rot[c]))
            rot[:, j] = (G_rot * delta * G_rot.inv() * offsets[j]).as_quat()
        elif parents[j] >= 0:
            rot[:, j] = rot[:, parents[j]]
        else:
            rot[:, j] = Rotation.identity().as_quat()
    kin = _kinematic_parents(target, structure, rig_of, mapped)
    # Root motion: the hips go where the clip's go, scaled; so do the other mapped roots.
    hips_r = rig_of["hips"]
    clip_anc = _ancestors(clip.parents, clip_of["hips"])
    travel = {j: (c_pos[:, c] - ref_pos[c]) @ G.T * scale for j, c in mapped.items()
              if j == hips_r or kin[j] < 0}
    top = hips_r
    j = int(kin[hips_r])
    while j >= 0:
        if j in mapped and mapped[j] not in clip_anc:
            top = j
        j = int(kin[j])
    # Bones the clip moves by translation (Quaternius fingers, IK helpers): the same
    # displacement, scaled, where the rig joint hangs from the joint of the clip bone's parent.
    extra = {}
    for j, c in mapped.items():
        pc, pj = int(clip.parents[c]), int(kin[j])
        if pc < 0 or pj < 0 or mapped.get(pj) != pc or j == hips_r:
            continue
        turned = np.einsum("fab,b->fa", np.einsum("fab,cb->fac", c_rot[:, pc], ref_rot[pc]),
                           ref_pos[c] - ref_pos[pc])
        moved = c_pos[:, c] - c_pos[:, pc] - turned
        if np.abs(moved).max() > 1e-9 * clip_height:
            extra[j] = moved @ G.T * scale

    # Feet: contact from the clip (a foot near its lowest, not rising or falling).
    legs = [chain for chain in LEG_CHAINS.get(plan, ())
            if chain[2] in rig_of and chain[2] in clip_of]
    # the legs IK can solve: thigh, shin and a foot hanging from its shin, on the rig
    solvable = [k for k, chain in enumerate(legs) if all(r in rig_of for r in chain[:3])
                and kin[rig_of[chain[2]]] == rig_of[chain[1]]
                and kin[rig_of[chain[1]]] == rig_of[chain[0]]]
    # A looping clip (last frame the pose of the first) is treated as a cycle: its feet's speeds
    # and contacts wrap around, so the retargeted first and last frames are the same again.
    loop = bool(n_f > 2 and _same_pose(clip, 0, n_f - 1))
    contact = np.zeros((n_f, len(legs)), dtype=bool)
    for k, chain in enumerate(legs):
        h = c_pos[:, clip_of[chain[2]]] @ up_clip
        rise = np.zeros(n_f)
        if n_f > 1:
            step = np.abs(np.diff(h)) * clip.fps
            before = np.r_[step[-1] if loop else step[0], step]
            after = np.r_[step, step[0] if loop else step[-1]]
            rise = np.minimum(before, after)
        contact[:, k] = (h - h.min() < CONTACT_HEIGHT * clip_height) & (
            rise < CONTACT_RISE * clip_height)
        if loop:
            contact[-1, k] = contact[0, k]
    ramp = max(1, int(round(CONTACT_RAMP * clip.fps)))
    weight = np.stack([_contact_weight(contact[:, k], ramp, loop) for k in range(len(legs))],
                      axis=1) if legs else np.zeros((n_f, 0))
    # Where the clip's feet are, in the rig's frame and scale, from the rig feet's rest places.
    planted = np.stack([r_pos[rig_of[c[2]]] + scale * (c_pos[:, clip_of[c[2]]]
                        - ref_pos[clip_of[c[2]]]) @ G.T for c in legs], axis=1) if legs else None
    advance = np.zeros((n_f, 3))
    if root_motion and legs and _in_place(c_pos[:, clip_of["hips"]], up_clip, clip_height):
        advance = _travel_from_feet(planted, contact, up_rig)
        if not _steady(advance, IN_PLACE * float(np.ptp(r_pos @ up_rig))):
            advance = np.zeros((n_f, 3))  # feet shuffling on the spot (a jump, an idle)
        planted = planted + advance[:, None]
        for j in travel:
            travel[j] = travel[j] + advance
    if root_motion and legs:
        # each contact held in one place over the ground (the clip's feet, with the travel,
        # still drift: a gallop's feet do not move together, capture floors slip)
        planted = planted + _foot_locks(planted, contact, up_rig, ramp, loop)
    place = _Placer(r_pos, kin, order, hips_r, top, travel, extra, up_rig)
    positions = place(rot)
    if feet and solvable:
        band = FOOT_BAND * float(np.ptp(r_pos @ up_rig))
        rot, positions = _plant_feet(rot, positions, r_pos, [legs[k] for k in solvable], rig_of,
                                     planted[:, solvable], weight[:, solvable], up_rig, place,
                                     band)
    return Motion(name=name or clip.name, fps=clip.fps, rotations=rot, positions=positions,
                  contact=contact, feet=tuple(rig_of[c[2]] for c in legs),
                  mapped=tuple(sorted(mapped.items())),
                  offsets=np.array([o.as_quat() for o in offsets]), frame=G, scale=scale,
                  loop=loop, advance=advance)


def _in_place(hips, up, height):
    """Whether the clip's hips end where they began (over the ground): an in-place walk or
    run, made for engines that move the character themselves. The net displacement, not the
    range: a gallop's hips surge back and forth within the stride and come back."""
    ground = hips - np.outer(hips @ up, up)
    return bool(np.linalg.norm(ground[-1] - ground[0]) < IN_PLACE * height)


def _steady(advance, least):
    """Whether ``advance`` is a journey: at least ``least`` from start to end, and going
    forward (the steps back along the way add up to at most 20% of the distance covered).
    Steps to the side do not count against it: a gallop's feet sweep in and out."""
    net_vector = advance[-1] - advance[0]
    net = float(np.linalg.norm(net_vector))
    if net < least or net == 0.0:
        return False
    along = np.diff(advance, axis=0) @ (net_vector / net)
    return float(np.maximum(-along, 0.0).sum()) <= 0.2 * net


def _travel_from_feet(planted, contact, up):
    """``(f, 3)`` forward travel that holds the feet in contact still: frame to frame, minus
    the mean motion over the ground of the feet in contact at both frames; where no foot is
    down (a run's flight), the speed of the nearest frames that have one."""
    n_f = len(planted)
    if n_f < 2:
        return np.zeros((n_f, 3))
    step = np.diff(planted, axis=0)                               # (f-1, k, 3)
    step = step - np.einsum("fk,a->fka", step @ up, up)           # over the ground only
    w = (contact[1:] & contact[:-1]).astype(np.float64)            # (f-1, k)
    total = w.sum(axis=1)
    velocity = np.zeros((n_f - 1, 3))
    have = total > 1e-9
    if not have.any():
        return np.zeros((n_f, 3))
    velocity[have] = -np.einsum("fk,fka->fa", w[have], step[have]) / total[have, None]
    frames = np.arange(n_f - 1)
    for a in range(3):
        velocity[~have, a] = np.interp(frames[~have], frames[have], velocity[have, a])
    return np.vstack([np.zeros((1, 3)), np.cumsum(velocity, axis=0)])


def retarget_joints(names, parents, roles, rest_positions, clip: Clip, *, plan=None, up=None,
                    front=None, feet: bool = True, bind_rotations=None) -> Motion:
    """Retarget ``clip`` onto a skeleton given as plain arrays (what an add-on or a game engine
    holds): :func:`retarget` on a :class:`Target` made of them.

    Parameters
    ----------
    names : sequence of str, (j,)
    parents : (j,) int
        Parents first, -1 for roots.
    roles : sequence of (str or None), (j,)
        Roles of :mod:`forcerig.body.roles` (e.g. from
        :func:`forcerig.body.names.roles_of`).
    rest_positions : (j, 3) float
        Joint positions in the rest (bind) pose, in the rig's world frame.
    clip : Clip
        With roles (:func:`forcerig.motion.read.read_clip` reads them).
    plan : str, optional
        The rig's body plan (default: read from the roles).
    up, front : (3,) float, optional
        The rig's up and facing directions (default: found from the roles).
    feet : bool
        Plant the feet (two-bone IK where the clip's feet are in contact).
    bind_rotations : (j, 4) float, optional
        World rotations (``xyzw``) of the joints at rest (identity when omitted).

    Returns
    -------
    Motion
        Per frame world rotations relative to rest and positions; ``motion.local(parents,
        bind_rotations)`` gives the local rotations and translations to key.
    """
    rest_positions = np.asarray(rest_positions, dtype=np.float64).reshape(-1, 3)
    bind = np.repeat(np.eye(4)[None], len(rest_positions), axis=0)
    if bind_rotations is not None:
        bind[:, :3, :3] = Rotation.from_quat(np.asarray(bind_rotations, float)).as_matrix()
    bind[:, :3, 3] = rest_positions
    target = Target(names=tuple(str(n) for n in names),
                    parents=np.asarray(parents, dtype=np.int64), roles=tuple(roles), bind=bind,
                    plan=plan, up=None if up is None else np.asarray(up, float),
                    front=None if front is None else np.asarray(front, float))
    return retarget(clip, target, feet=feet)


def _ancestor_list(parents, j):
    """The ancestors of ``j``, nearest first."""
    out = []
    j = int(parents[j])
    while j >= 0:
        out.append(j)
        j = int(parents[j])
    return out


def _ancestors(parents, j):
    out = set()
    while j >= 0:
        out.add(int(j))
        j = int(parents[j])
    return out


def _subtree(kin, top):
    inside = np.zeros(len(kin), dtype=bool)
    for j in range(len(kin)):
        k = j
        while k >= 0 and k != top:
            k = int(kin[k])
        inside[j] = k == top
    return inside


class _Placer:
    """Joint positions of rotations: along the bones from the rest pose, then the subtree of
    ``top`` (the hips, or the hips' highest mapped ancestor below the clip's hips) moved so
    that the hips reach their ``travel``, every other mapped root moved by its own, and the
    joints neither moves (unmatched roots: a ``Root`` bone at the feet, props) carried over
    the ground with the hips, so that the whole character goes where it walks."""

    def __init__(self, rest, kin, order, hips, top, travel, extra, up):
        self.rest, self.kin, self.order, self.hips = rest, kin, order, hips
        self.extra = extra
        self.travel = travel
        moved = _subtree(kin, top)
        self.moved = np.flatnonzero(moved)
        self.others = []
        for j, t in travel.items():
            if j != hips and kin[j] < 0:
                inside = _subtree(kin, j) & ~moved
                self.others.append((np.flatnonzero(inside), t))
                moved |= inside
        self.left = np.flatnonzero(~moved)
        ground = travel[hips] - np.outer(travel[hips] @ up, up)
        self.ground = ground

    def __call__(self, rot, drop=None):
        """Joint positions ``(f, j, 3)`` of world rotations ``rot`` ``(f, j, 4)``; ``drop``
        ``(f, 3)``, where given, moves the hips' subtree by that much more (the pelvis lowered
        so that planted feet are within the legs' reach)."""
        out = _positions(rot, self.rest, self.kin, self.order, self.extra)
        for joints, t in self.others:
            out[:, joints] += t[:, None, :]
        shift = self.rest[self.hips] + self.travel[self.hips] - out[:, self.hips]
        if drop is not None:
            shift = shift + drop
        out[:, self.moved] += shift[:, None, :]
        out[:, self.left] += self.ground[:, None, :]
        return out


def _parents_first(parents):
    order, seen = [], set()
    parents = np.asarray(parents)
    def visit(j):
        if j in seen:
            return
        if parents[j] >= 0:
            visit(int(parents[j]))
        seen.add(j)
        order.append(j)
    for j in range(len(parents)):
        visit(j)
    return order


def _mapped_ancestor(role, structure, mapped, rig_of):
    parent = structure.get(role)
    while parent is not None:
        if parent in rig_of and rig_of[parent] in mapped:
            return rig_of[parent]
        parent = structure.get(parent)
    return None


def _kinematic_parents(target, structure, rig_of, mapped):
    """Each joint's parent for positions: its tree parent, except a joint whose role's parent
    lies on another branch of the rig's tree and whose tree parent the clip does not drive
    (Quaternius' feet under ``Root``, their IK roots unmatched: they follow the shin)."""
    parents = np.asarray(target.parents)
    out = parents.copy()

    def ancestors(j):
        seen = set()
        while j >= 0:
            seen.add(j)
            j = int(parents[j])
        return seen

    for role, j in rig_of.items():
        if parents[j] >= 0 and int(parents[j]) in mapped:
            continue
        parent = structure.get(role)
        while parent is not None and parent not in rig_of:
            parent = structure.get(parent)
        if parent is None:
            continue
        q = rig_of[parent]
        if q in ancestors(j) or j in ancestors(q):
            continue
        out[j] = q
    return out


def _positions(rot, rest, kin, order, extra=None):
    """World positions ``(f, j, 3)`` of the joints rotated by ``rot`` along ``kin`` parents,
    plus each joint's ``extra`` ``(f, 3)`` displacement where given."""
    extra = extra or {}
    n_f, n_j = rot.shape[:2]
    out = np.empty((n_f, n_j, 3))
    done = set()

    def place(j):
        if j in done:
            return
        p = int(kin[j])
        if p < 0:
            out[:, j] = rest[j]
        else:
            place(p)
            out[:, j] = out[:, p] + Rotation.from_quat(rot[:, p]).apply(rest[j] - rest[p])
            if j in extra:
                out[:, j] += extra[j]
        done.add(j)

    for j in order:
        place(j)
    return out


def _align(onto, vectors, weights):
    """The rotation turning ``vectors`` ``(k, 3)`` onto ``onto`` best (Kabsch, scipy's
    ``align_vectors``); where they all lie on one line (one bone, or children in a row) the
    turn about that line is not determined: the smallest rotation of the first pair then."""
    unit = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
    if len(unit) == 1 or np.linalg.norm(np.cross(unit[0], unit[1:]), axis=1).max() < 1e-6:
        return _turn_between(vectors[:1], onto[:1])[0] if len(unit) else Rotation.identity()
    return Rotation.align_vectors(onto, vectors, weights=weights)[0]


def _foot_locks(planted, contact, up, ramp, loop=False):
    """``(f, k, 3)`` displacements over the ground that hold each foot's contact in one place:
    through a run of contact frames, from the planted place to the place at the run's middle
    frame; around it, the run's first and last displacements fading to zero over ``ramp``
    frames (as the IK's weight does). For a looping clip the runs wrap around (the frames past
    the seam a cycle's travel on), and the last frame (the first's pose) gets the first's
    displacement; a foot down through the whole cycle is left as it is."""
    n_f, n_k = contact.shape
    out = np.zeros((n_f, n_k, 3))
    loop = bool(loop and n_f > 2)
    n = n_f - 1 if loop else n_f
    ground = planted - np.einsum("fk,a->fka", planted @ up, up)
    for k in range(n_k):
        c = contact[:n, k]
        if not c.any() or (loop and c.all()):
            continue  # never down, or down throughout a cycle (no place to hold)
        # a looping clip's frames after the seam are a cycle's travel on: a run that wraps
        # around the end is unwrapped by it
        cycle = ground[n_f - 1, k] - ground[0, k] if loop else np.zeros(3)
        start = int(np.flatnonzero(~c)[0]) if loop else 0  # no run wraps past here
        runs, current = [], []
        for step in range(n):
            t = (step + start) % n
            if c[t]:
                current.append((t, step + start >= n))
            elif current:
                runs.append(current)
                current = []
        if current:
            runs.append(current)
        shift = np.zeros((n, 3))
        held = np.zeros(n, dtype=bool)
        for run in runs:
            frames = np.array([t for t, _ in run])
            unwrapped = ground[frames, k] + np.outer([w for _, w in run], cycle)
            shift[frames] = unwrapped[len(run) // 2] - unwrapped
            held[frames] = True
        # the frames around each run: its edge's displacement, fading over the ramp
        frames = np.flatnonzero(held)
        t = np.arange(n)
        if loop:
            gap = np.abs(t[:, None] - frames[None, :])
            gap = np.minimum(gap, n - gap)
        else:
            gap = np.abs(t[:, None] - frames[None, :])
        nearest = frames[np.argmin(gap, axis=1)]
        fade = np.clip(1.0 - gap.min(axis=1) / (ramp + 1.0), 0.0, 1.0)
        out[:n, k] = np.where(held[:, None], shift, shift[nearest] * fade[:, None])
    if n < n_f:
        out[n:] = out[:1]
    return out


def _contact_weight(contact, ramp, loop=False):
    """``(f,)`` weight of a foot's planted place: 1 in contact, falling linearly to 0 over
    ``ramp`` frames on either side, so that the foot eases into and out of its plant; for a
    looping clip the ramps wrap around (its last frame is its first)."""
    if loop:
        cycle = contact[:-1]
        tiled = _contact_weight(np.concatenate([cycle, cycle, cycle]), ramp)
        middle = tiled[len(cycle):2 * len(cycle)]
        return np.r_[middle, middle[:1]]
    frames = np.flatnonzero(contact)
    if not len(frames):
        return np.zeros(len(contact))
    t = np.arange(len(contact))
    at = np.clip(np.searchsorted(frames, t), 1, len(frames)) - 1
    nearest = np.minimum(np.abs(t - frames[at]),
                         np.abs(t - frames[np.minimum(at + 1, len(frames) - 1)]))
    return np.clip(1.0 - nearest / (ramp + 1.0), 0.0, 1.0)


def _plant_feet(rot, positions, rest, legs, rig_of, planted, weight, up, place, band):
    """Two-bone IK on the legs (all frames of a leg at once): each foot goes to its ``planted``
    place ``(f, k, 3)`` (the clip's foot, scaled into the rig) by ``weight`` ``(f, k)``: in
    contact the rig's foot stands and stays where the clip's does; and no foot goes lower
    than the clip's, by more than ``band``. Where a goal lies beyond its leg's reach, the hips
    are first lowered (along ``up``, all frames' drops at once) by the least that brings every
    goal within reach; where one is closer than the leg folds, raised by the least that lets
    it stand. Frames whose foot is within a millionth of the rig's size of its goal
    are left as they are (a clip on its own skeleton is unchanged)."""
    rot = rot.copy()
    size = float(np.ptp(rest, axis=0).max()) or 1.0
    chains = [tuple(rig_of[r] for r in chain[:3]) for chain in legs]

    def goals_of(positions):
        out = []
        for k, (hip, knee, ankle) in enumerate(chains):
            foot = positions[:, ankle]
            goal = foot + weight[:, k, None] * (planted[:, k] - foot)
            depth = planted[:, k] @ up - band - goal @ up
            goal[depth > 0] += np.outer(depth[depth > 0], up)
            out.append(goal)
        return out

    goals = goals_of(positions)
    # The pelvis lowered where a goal lies beyond its leg's reach (a rig whose legs are short
    # for its hips' travel, scaled from the clip's): a stretched leg would lift its foot.
    # A leg reaches at least as far as it already does (a foot at its goal asks for nothing);
    # the hips come down for a foot to reach the floor, never to push it through (a goal below
    # the foot's rest height, less the band, asks only for the rest height: a quadruped's hock
    # sinks in the clip's walk far below where the rig's stands).
    # Likewise a leg folds no closer than the difference of its bones' lengths (a knee placed
    # near the ankle hardly folds): where a planted goal is closer, the hips come up by the
    # least that lets the foot stay (a crouch made shallower, not a foot pushed into the floor).
    drop = np.zeros(len(positions))
    lift = np.zeros(len(positions))
    for k, ((hip, knee, ankle), goal) in enumerate(zip(chains, goals)):
        la = np.linalg.norm(rest[knee] - rest[hip])
        lb = np.linalg.norm(rest[ankle] - rest[knee])
        now = np.linalg.norm(positions[:, ankle] - positions[:, hip], axis=1)
        reach = np.maximum(REACH * (la + lb), now)
        low = rest[ankle] @ up - band - goal @ up
        floor_goal = goal + np.outer(np.maximum(low, 0.0), up)
        drop = np.maximum(drop, _drop_to_reach(positions[:, hip] - floor_goal, up, reach))
        fold = np.minimum(abs(la - lb) / REACH, now)
        planted_now = weight[:, k] >= 1.0  # only for a foot in contact: a swinging foot may
        lift = np.maximum(lift, np.where(   # fold short of its goal
            planted_now, _lift_to_fold(positions[:, hip] - goal, up, fold), 0.0))
    lift[drop > 0] = 0.0  # a leg out of reach wins: the feet that can, stand
    lowered = None
    if max(drop.max(), lift.max()) > 1e-6 * size:
        lowered = np.outer(lift - drop, up)
        positions = place(rot, lowered)
        goals = goals_of(positions)  # a swinging foot lowered with the hips: not into the floor
    for k, (hip, knee, ankle) in enumerate(chains):
        foot = positions[:, ankle]
        change = np.flatnonzero(np.linalg.norm(goals[k] - foot, axis=1) > 1e-6 * size)
        if len(change):
            _two_bone(rot, positions, change, hip, knee, ankle, goals[k][change], rest)
    return rot, place(rot, lowered)


def _lift_to_fold(v, up, fold):
    """``(f,)`` least distance ``l >= 0`` to move a hip up along ``up`` so that the goal ``v``
    ``(f, 3)`` (hip minus goal) away is at least ``fold`` (``(f,)`` or a number) from it: the
    larger root of ``|v + l up| = fold`` where the goal is closer than ``fold``, else 0."""
    along = v @ up
    near = fold * fold - np.einsum("fa,fa->f", v, v)
    l = -along + np.sqrt(np.maximum(along * along + near, 0.0))
    return np.where(near > 0, np.maximum(l, 0.0), 0.0)


def _drop_to_reach(v, up, reach):
    """``(f,)`` least distance ``d >= 0`` to move a hip down along ``up`` so that the goal
    ``v`` ``(f, 3)`` (hip minus goal) away is within ``reach`` (``(f,)`` or a number): the smaller root of
    ``|v - d up| = reach``; where the goal is farther than ``reach`` sideways, the drop that
    brings it nearest (``v . up``)."""
    along = v @ up
    far = np.einsum("fa,fa->f", v, v) - reach * reach
    disc = along * along - far
    d = np.where(disc >= 0, along - np.sqrt(np.maximum(disc, 0.0)), along)
    return np.where(far > 0, np.maximum(d, 0.0), 0.0)


def _turn_between(u, v):
    """``Rotation`` of each ``(k, 3)`` vector ``u`` onto ``v`` about their common normal (the
    smallest turn; a half turn about any normal where they are opposite)."""
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    axis = np.cross(u, v)
    sine = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sine, np.einsum("ka,ka->k", u, v))
    flat = sine < 1e-12
    if flat.any():  # parallel or opposite: any axis normal to u
        other = np.where(np.abs(u[flat, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        axis[flat] = np.cross(u[flat], other)
        sine[flat] = np.linalg.norm(axis[flat], axis=1)
    return Rotation.from_rotvec(axis / sine[:, None] * angle[:, None])


def _two_bone(rot, positions, frames, hip, knee, ankle, goals, rest):
    """Rotate the thigh and shin of ``frames`` (in place) so the ankle reaches ``goals``
    ``(k, 3)``, keeping the knee's bend plane; the foot's world rotation is kept."""
    a, b, c = positions[frames, hip], positions[frames, knee], positions[frames, ankle]
    la, lb = np.linalg.norm(rest[knee] - rest[hip]), np.linalg.norm(rest[ankle] - rest[knee])
    normal = np.cross(c - a, b - a)  # turning a->c about it by a positive angle moves it to b
    size = np.linalg.norm(normal, axis=1)
    bent = size > 1e-9 * (la + lb) ** 2   # a straight leg has no bend plane: left as it is
    if not bent.any():
        return
    frames, a, b, c, goals = frames[bent], a[bent], b[bent], c[bent], goals[bent]
    normal = normal[bent] / size[bent, None]
    to_goal = goals - a
    distance = np.maximum(np.linalg.norm(to_goal, axis=1), 1e-12)
    reach = np.clip(distance, abs(la - lb) + 1e-9, (la + lb) * REACH)
    # the angle at the hip between hip->goal and hip->knee (law of cosines)
    cos_hip = np.clip((la ** 2 + reach ** 2 - lb ** 2) / (2 * la * reach), -1, 1)
    direction = to_goal / distance[:, None]
    # the bend axis, square to the hip-goal line (a goal off the leg's plane tilts the plane)
    normal = normal - direction * np.einsum("ka,ka->k", normal, direction)[:, None]
    normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-12)[:, None]
    knee_dir = Rotation.from_rotvec(normal * np.arccos(cos_hip)[:, None]).apply(direction)
    new_b = a + knee_dir * la
    shin = goals - new_b
    new_c = new_b + shin / np.maximum(np.linalg.norm(shin, axis=1), 1e-12)[:, None] * lb
    turn_hip = _turn_between(b - a, new_b - a)
    turn_knee = _turn_between(turn_hip.apply(c - b), new_c - new_b)
    rot[frames, hip] = (turn_hip * Rotation.from_quat(rot[frames, hip])).as_quat()
    rot[frames, knee] = (turn_knee * turn_hip * Rotation.from_quat(rot[frames, knee])).as_quat()


def _same_pose(clip, a, b, tolerance_degrees=1.0):
    ra = Rotation.from_quat(clip.rotations[a])
    rb = Rotation.from_quat(clip.rotations[b])
    return bool(np.degrees((ra.inv() * rb).magnitude()).max() < tolerance_degrees)
