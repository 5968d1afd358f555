"""A motion clip: a skeleton with its reference pose and per-frame local transforms.

Every reader (:mod:`.bvh`, :mod:`.gltf_clip`, :mod:`.fbx_clip`) returns a :class:`Clip`;
:func:`forcerig.motion.read.read_clip` picks the reader by the file's suffix, or the shipped
clip by name (:mod:`.library`). Rotations are :class:`scipy.spatial.transform.Rotation` quaternions in
scipy's ``xyzw`` order, as glTF stores them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..body.names import read_plan, roles_of
from ..core.errors import InputError

__all__ = ["Clip", "trs_matrices", "forward_kinematics", "rotation_part", "plan_of_roles",
           "quat_product", "euler_quats"]


@dataclass(frozen=True, eq=False)
class Clip:
    """One animation on the skeleton it was authored on.

    Attributes
    ----------
    name : str
        The animation's name (the glTF animation's, the file's stem for BVH).
    names : tuple of str
        Bone names, ``n`` of them, parents before children.
    parents : (n,) int64
        Parent bone, -1 for roots (a clip may hold several roots: IK helpers, armatures).
    rest_translations : (n, 3) float64
        Local translation of each bone in the reference pose (the BVH offsets; glTF's bind pose).
    rest_rotations : (n, 4) float64
        Local rotation (``xyzw``) of each bone in the reference pose.
    rest_scales : (n, 3) float64
        Local scale in the reference pose.
    rotations : (f, n, 4) float64
        Local rotation of every bone in every frame (``xyzw`` unit quaternions).
    translations : (f, n, 3) float64
        Local translation of every bone in every frame: the roots' translation is the root
        motion; other bones keep their offset unless the file keys them (Quaternius' IK feet).
    scales : (f, n, 3) float64
        Local scale of every bone in every frame (ones for BVH).
    fps : float
        Frames per second; frame ``k`` is at ``k / fps`` seconds.
    roles : tuple of (str or None)
        Role of each bone (:mod:`forcerig.body.roles`), None where unknown.
    plan : str or None
        The body plan the clip is for (``humanoid``, ``quadruped`` ...), None when unknown.
    source : str
        The file it came from.
    grounded : bool
        Whether the reference pose stands where the motion does (glTF's bind pose); a BVH
        file's ``OFFSET`` pose puts the root at its offset, usually the origin, while the
        frames put it at hip height: :meth:`read_roles` then moves the reference pose onto the
        motion's floor, under the first frame's root.
    up : (3,) float64 or None
        The clip's up axis where the file states it (Y for glTF), else None (found from the
        skeleton when retargeting).
    """

    name: str
    names: tuple
    parents: np.ndarray
    rest_translations: np.ndarray
    rest_rotations: np.ndarray
    rest_scales: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    scales: np.ndarray
    fps: float
    roles: tuple
    plan: str | None
    source: str
    up: np.ndarray | None = None
    grounded: bool = True

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def n_bones(self) -> int:
        return len(self.names)

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return (self.n_frames - 1) / self.fps if self.n_frames > 1 else 0.0

    def rest_world(self) -> tuple[np.ndarray, np.ndarray]:
        """World matrices of the reference pose: ``(n, 4, 4)`` float64, and the ``(n, 3)``
        positions."""
        local = trs_matrices(self.rest_translations[None], self.rest_rotations[None],
                             self.rest_scales[None])[0]
        world = forward_kinematics(self.parents, local[None])[0]
        return world, world[:, :3, 3].copy()

    def world(self) -> np.ndarray:
        """``(f, n, 4, 4)`` float64 world matrices of every bone in every frame."""
        local = trs_matrices(self.translations, self.rotations, self.scales)
        return forward_kinematics(self.parents, local)

    def with_roles(self, roles, plan=None) -> "Clip":
        """This clip with ``roles`` (one per bone) and ``plan``."""
        return dataclasses.replace(self, roles=tuple(roles), plan=plan if plan else self.plan)

    def resampled(self, fps: float) -> "Clip":
        """This clip at another frame rate, over the same time span: rotations by spherical
        interpolation (scipy's ``Slerp``), translations and scales linearly."""
        if self.n_frames < 2:
            return dataclasses.replace(self, fps=float(fps))
        times = np.arange(self.n_frames) / self.fps
        n_new = int(round(self.duration * fps)) + 1
        new = np.minimum(np.arange(n_new) / fps, times[-1])
        rotations = np.empty((n_new, self.n_bones, 4))
        for j in range(self.n_bones):
            rotations[:, j] = Slerp(times, Rotation.from_quat(self.rotations[:, j]))(new).as_quat()

        def linear(values):
            flat = values.reshape(self.n_frames, -1)
            out = np.stack([np.interp(new, times, flat[:, c]) for c in range(flat.shape[1])], 1)
            return out.reshape((n_new,) + values.shape[1:])

        return dataclasses.replace(self, rotations=rotations, translations=linear(self.translations),
                                   scales=linear(self.scales), fps=float(fps))

    def renamed(self, name: str) -> "Clip":
        """This clip under another name."""
        return dataclasses.replace(self, name=name)

    def read_roles(self, plan: str | None = None, bone_map: dict | None = None) -> "Clip":
        """This clip with roles read from its bone names (:func:`forcerig.body.names.roles_of`,
        in the reference pose) and its plan (``plan``, else :func:`~forcerig.body.names.
        read_plan`).

        Parameters
        ----------
        plan : str, optional
        bone_map : dict, optional
            ``{bone name: role}`` given by the user: these bones get these roles (and no other
            bone keeps a role the map gives).

        Raises
        ------
        InputError
            ``bone_map`` names a bone the clip does not have.
        """
        _, positions = self.rest_world()
        if bone_map:
            missing = sorted(set(bone_map) - set(self.names))
            if missing:
                raise InputError(f"the bone map names bones the clip does not have: "
                                 f"{', '.join(missing[:5])}", self.source)

        def mapped(roles):
            if not bone_map:
                return list(roles)
            given = set(bone_map.values())
            return [bone_map.get(bone, None if r in given else r)
                    for bone, r in zip(self.names, roles)]

        up = self.up
        first = None
        if up is None or not self.grounded:  # BVH: Y-up by the format, Z-up from Blender
            first = mapped(roles_of(self.names, self.parents, positions,
                                    plan if plan not in (None, "generic") else None))
        if up is None:
            up = _up_of(first, positions)
        clip = self if self.grounded else self._ground(up, first)
        if plan is None:
            plan = read_plan(self.names, self.parents, positions, up=up)
        roles = list(roles_of(self.names, self.parents, positions,
                              plan if plan != "generic" else None, up=up))
        roles = mapped(_skip_hip_offset_joints(roles, self.parents, positions))
        if bone_map and plan in (None, "generic"):
            plan = plan_of_roles(roles) or plan
        return dataclasses.replace(clip, roles=tuple(roles), plan=plan, up=up)

    def _ground(self, up, roles=None) -> "Clip":
        """The clip with its reference pose moved (root translations) so that it stands on
        the motion's floor and its roots under the first frame's (see ``grounded``): its
        lowest joint at the lowest any joint reaches in the motion."""
        up = np.asarray(up, dtype=np.float64)
        _, rest = self.rest_world()
        moving = self.world()[..., :3, 3]
        lift = float((moving @ up).min()) - float((rest @ up).min())
        rest_t = self.rest_translations.copy()
        for r in np.flatnonzero(np.asarray(self.parents) < 0):
            first = moving[0, r]
            start = first - up * float(first @ up)                   # under the first frame
            rest_t[r] = start + up * (float(rest[r] @ up) + lift)    # feet onto the floor
        return dataclasses.replace(self, rest_translations=rest_t, grounded=True)


def plan_of_roles(roles) -> str | None:
    """The body plan a set of roles belongs to (None when it says nothing)."""
    roles = {r for r in roles if r}
    if any(r.startswith(("front_", "back_")) for r in roles):
        return "quadruped"
    if any(r.startswith(("upper_arm", "forearm", "thigh")) for r in roles):
        return "humanoid"
    return None


def _skip_hip_offset_joints(roles, parents, positions):
    """CMU's legs start with a hip offset joint at the pelvis centre (``LHipJoint``, a bone of
    no length at the hips) before the thigh (``LeftUpLeg``): where the joint read as a thigh sits
    on its parent, the leg's roles move one joint down the chain (the offset joint gets none)."""
    roles = list(roles)
    parents = np.asarray(parents)
    size = float(np.ptp(positions, axis=0).max()) or 1.0
    children = [[] for _ in roles]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    for upper in ("thigh", "back_upper_leg"):
        for side in ("L", "R"):
            role = f"{upper}.{side}"
            if role not in roles:
                continue
            j = roles.index(role)
            p = int(parents[j])
            if p < 0 or np.linalg.norm(positions[j] - positions[p]) > 1e-4 * size:
                continue
            chain = [j]
            while len(children[chain[-1]]) == 1:
                chain.append(children[chain[-1]][0])
            if len(chain) < 3:
                continue
            shifted = [None] + [roles[k] for k in chain[:-1]]
            for k, r in zip(chain, shifted):
                roles[k] = r
    return roles


def _up_of(roles, positions: np.ndarray) -> np.ndarray:
    """The up axis of a skeleton whose file does not state it (BVH): the coordinate axis
    nearest to the direction from the feet (or lower legs) to the hips and head, read from
    the roles; where they are missing, the axis along which the skeleton is tallest."""
    top = [positions[k] for k, r in enumerate(roles) if r in ("hips", "head", "neck", "chest")]
    low = [positions[k] for k, r in enumerate(roles)
           if r and r.split(".")[0] in ("foot", "shin", "back_foot", "front_foot")]
    if top and low:
        direction = np.mean(top, axis=0) - np.mean(low, axis=0)
    else:
        extent = np.ptp(positions, axis=0)
        direction = np.eye(3)[int(np.argmax(extent))]
    axis = int(np.argmax(np.abs(direction)))
    up = np.zeros(3)
    up[axis] = 1.0 if direction[axis] >= 0 else -1.0
    return up


def quat_product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` quaternion products ``p q`` (the rotation ``q`` then ``p``), in scipy's
    ``xyzw`` order, broadcast: ``Rotation.from_quat(p) * Rotation.from_quat(q)`` as an array
    operation (scipy 1.17's ``Rotation.__mul__`` costs about 10 us a rotation; this, 0.05;
    ``benchmarks/bench_bvh.py``)."""
    p, q = np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def euler_quats(order: str, degrees: np.ndarray) -> np.ndarray:
    """``(f, 4)`` ``xyzw`` quaternions of intrinsic Euler angles ``(f, len(order))`` in
    degrees (``order`` such as ``ZXY``: turn about Z, then about the turned X, then Y), as
    ``Rotation.from_euler(order, degrees, degrees=True)`` gives them, built from scipy's
    single-axis rotations and :func:`quat_product` (scipy's ``from_euler`` takes 15 us a
    rotation here)."""
    degrees = np.asarray(degrees, dtype=np.float64)
    out = None
    for k, axis in enumerate(order.upper()):
        vector = np.zeros((len(degrees), 3))
        vector[:, "XYZ".index(axis)] = np.radians(degrees[:, k])
        turn = Rotation.from_rotvec(vector).as_quat()
        out = turn if out is None else quat_product(out, turn)
    return out


def trs_matrices(translations, rotations, scales) -> np.ndarray:
    """``(..., 4, 4)`` matrices ``T R S`` from ``(..., 3)`` translations, ``(..., 4)`` ``xyzw``
    rotations and ``(..., 3)`` scales."""
    translations = np.asarray(translations, dtype=np.float64)
    shape = translations.shape[:-1]
    out = np.zeros(shape + (4, 4))
    rot = Rotation.from_quat(np.asarray(rotations, dtype=np.float64).reshape(-1, 4)).as_matrix()
    out[..., :3, :3] = rot.reshape(shape + (3, 3)) * np.asarray(scales, np.float64)[..., None, :]
    out[..., :3, 3] = translations
    out[..., 3, 3] = 1.0
    return out


def forward_kinematics(parents, local: np.ndarray) -> np.ndarray:
    """World matrices ``(f, n, 4, 4)`` from local ones along ``parents`` (parents first)."""
    world = np.empty_like(local)
    for j, parent in enumerate(np.asarray(parents)):
        world[:, j] = local[:, j] if parent < 0 else world[:, parent] @ local[:, j]
    return world


def rotation_part(matrices: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations of ``(..., 4, 4)`` or ``(..., 3, 3)`` matrices holding a
    positive scale (each column divided by its length)."""
    linear = np.asarray(matrices)[..., :3, :3]
    return linear / np.linalg.norm(linear, axis=-2, keepdims=True)
