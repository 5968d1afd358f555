"""Bone axes and rest poses: what a retargeter needs besides the names.

Bone axes
---------
Every joint gets one local frame, the same convention on every rig (:func:`bone_frames`):

* **+Y along the bone**, from the joint toward its child: the one child, or where a joint has
  several, the child that continues its chain (a central joint's central child: the hips'
  spine, the upper chest's neck; a limb joint's child of its own side) and, where several
  continue it (a hand's fingers, a generic branch), the mean of those children. A leaf
  continues its parent's bone; a skeleton of one joint points up.
* **+Z toward the model's front** (``Body.front``) made perpendicular to +Y, or, on bones
  within 27 degrees of the front or back axis (feet, toes, a quadruped's spine), toward
  ``Body.up`` made perpendicular to +Y.
* **+X = Y x Z**, completing a right-handed frame.

Since +Y and +Z are built from directions that mirroring across the body's plane of symmetry
keeps (front, up) or mirrors (the bone), a right bone's +Y and +Z are the mirror images of its
left twin's, and its +X the mirrored +X negated: the rolls are mirrored between the sides, as
Blender's "symmetric" rolls and the Unreal mannequin have them. A rig without a body takes
+Y up and +Z front (glTF's axes).

Rest pose
---------
:func:`rest_pose_of` reads a humanoid's arms: ``T`` when both upper arms point sideways
within 20 degrees of horizontal, ``A`` when both point sideways and 20 to 65 degrees down,
``other`` otherwise (and for every other plan).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .roles import side_of

__all__ = ["BONE_AXES", "bone_frames", "rest_pose_of", "describe_body", "T_POSE_DEGREES", "A_POSE_DEGREES"]

#: The convention, in the words the written files state it in.
BONE_AXES = "+Y along the bone toward its child, +Z toward the front, rolls mirrored"
#: Largest angle between a T-posed upper arm and the horizontal.
T_POSE_DEGREES = 20.0
#: Largest angle below the horizontal of an A-posed upper arm.
A_POSE_DEGREES = 65.0
# Bones closer than this to the front axis take their roll from ``up`` (cos 27 degrees).
_FRONT_PARALLEL = 0.89


def _unit(v):
    return v / np.linalg.norm(v)


def _axes(up, front):
    up = _unit(np.asarray(up, dtype=np.float64).reshape(3))
    front = np.asarray(front, dtype=np.float64).reshape(3)
    front = _unit(front - (front @ up) * up)
    return up, front


def _aim_targets(positions, parents, roles):
    """Per joint, the point its +Y aims at (None for a leaf)."""
    n = len(parents)
    children: list[list[int]] = [[] for _ in range(n)]
    for child, parent in enumerate(parents):
        if parent >= 0:
            children[int(parent)].append(child)
    targets = []
    for j in range(n):
        kids = children[j]
        if not kids:
            targets.append(None)
            continue
        if roles is not None and len(kids) > 1:
            own = side_of(roles[j])
            same = [c for c in kids if side_of(roles[c]) == own]
            kids = same or kids
        targets.append(positions[kids].mean(axis=0))
    return targets


def bone_frames(positions, parents, up=(0.0, 1.0, 0.0), front=(0.0, 0.0, 1.0),
                roles=None) -> np.ndarray:
    """Each joint's rest frame in the skeleton's frame (module docstring).

    Parameters
    ----------
    positions : (j, 3) float
    parents : (j,) int
        Parents before children, -1 for the root.
    up, front : (3,) float
        The body's up and front (``front`` is made perpendicular to ``up``).
    roles : sequence of (str or None), (j,), optional
        Roles pick the child a branching joint aims at.

    Returns
    -------
    (j, 3, 3) float64
        Rotation matrices whose columns are each joint's +X, +Y, +Z.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    up, front = _axes(up, front)
    n = len(parents)
    targets = _aim_targets(positions, parents, roles)
    y_axes = np.zeros((n, 3))
    for j in range(n):
        parent = int(parents[j])
        if targets[j] is not None:
            direction = targets[j] - positions[j]
        elif parent >= 0:
            direction = positions[j] - positions[parent]   # a leaf continues its bone
        else:
            direction = up
        if np.linalg.norm(direction) < 1e-12:
            direction = y_axes[parent] if parent >= 0 else up
        y_axes[j] = _unit(direction)
    frames = np.zeros((n, 3, 3))
    for j in range(n):
        y = y_axes[j]
        reference = front if abs(y @ front) < _FRONT_PARALLEL else up
        z = reference - (reference @ y) * y
        if np.linalg.norm(z) < 1e-9:               # a bone along up while up is the reference
            z = front - (front @ y) * y
        z = _unit(z)
        x = np.cross(y, z)
        frames[j] = np.stack([x, y, z], axis=1)
    return frames


def rest_pose_of(skeleton, body) -> str:
    """``T``, ``A`` or ``other``: a humanoid's rest pose read from its upper arms' directions
    against ``body.up`` (module docstring); ``other`` for any other plan or without arms."""
    if body is None or body.plan != "humanoid" or skeleton.roles is None:
        return "other"
    up, front = _axes(body.up, body.front)
    left = np.cross(up, front)
    roles = list(skeleton.roles)
    positions = np.asarray(skeleton.positions, dtype=np.float64)
    poses = []
    for side, outward in (("L", left), ("R", -left)):
        start = f"upper_arm.{side}"
        end = next((r for r in (f"forearm.{side}", f"hand.{side}") if r in roles), None)
        if start not in roles or end is None:
            return "other"
        arm = _unit(positions[roles.index(end)] - positions[roles.index(start)])
        elevation = np.degrees(np.arcsin(np.clip(arm @ up, -1.0, 1.0)))
        horizontal = arm - (arm @ up) * up
        sideways = horizontal @ outward / max(np.linalg.norm(horizontal), 1e-12)
        if sideways < np.cos(np.radians(30.0)):
            poses.append("other")
        elif abs(elevation) <= T_POSE_DEGREES:
            poses.append("T")
        elif -A_POSE_DEGREES <= elevation < -T_POSE_DEGREES:
            poses.append("A")
        else:
            poses.append("other")
    return poses[0] if poses[0] == poses[1] else "other"


def describe_body(body, skeleton, naming: str):
    """``body`` with its ``rest_pose`` (:func:`rest_pose_of`) and ``naming`` (the convention
    the bones were named in) filled in; None stays None."""
    if body is None:
        return None
    return dataclasses.replace(body, rest_pose=rest_pose_of(skeleton, body), naming=naming)
