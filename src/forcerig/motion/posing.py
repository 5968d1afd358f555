"""Posing a rig: forward kinematics over the joint hierarchy and linear blend skinning.

The paper (Liu et al. 2003, §3.4) binds each skin vertex *i* to nearby joints and moves it with

.. math:: T_i = \\sum_j w_j \\, t_j

where :math:`t_j` is the transformation of joint *j* and :math:`w_j` its weight. "Our method
doesn't transform the coordinates of skin vertices into the local coordinates of skeleton
joints": :math:`t_j` acts directly on the bind-pose (input) coordinates. Here :math:`t_j` is the
joint's *skinning transform*: the 4x4 matrix that carries a bind-pose point rigidly attached to
joint *j* to where it is in the posed skeleton. With a rotation :math:`R_k` about each joint's
own bind position :math:`p_k`, composed from the root down,

.. math:: t_j = t_{parent(j)} \\; \\mathrm{T}(p_j) \\, R_j \\, \\mathrm{T}(-p_j),

which is what glTF and Blender compute as ``world(j) @ inverse_bind(j)``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from ..core.errors import OptionError
from ..core.tree import parents_first

__all__ = ["axis_angle_matrices", "axis_angle_matrix", "forward_kinematics", "joint_transforms",
           "parse_rotation", "pose", "posed_joints", "skin"]

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _as_matrix(rotation, key) -> np.ndarray:
    """A (3, 3) float64 proper rotation from a matrix or a scipy Rotation."""
    if hasattr(rotation, "as_matrix") and not isinstance(rotation, np.ndarray):
        if getattr(rotation, "single", True) is False:
            raise OptionError(f"rotation for joint {key!r} holds several rotations; give one")
        matrix = np.asarray(rotation.as_matrix(), dtype=np.float64)
    else:
        try:
            matrix = np.array(rotation, dtype=np.float64)
        except (TypeError, ValueError):
            raise OptionError(
                f"rotation for joint {key!r} must be a 3x3 matrix or a scipy Rotation, "
                f"got {type(rotation).__name__}"
            ) from None
    if matrix.shape != (3, 3):
        raise OptionError(
            f"rotation for joint {key!r} must be a 3x3 matrix, got shape {matrix.shape}"
        )
    if not np.isfinite(matrix).all():
        raise OptionError(f"rotation for joint {key!r} has NaN or infinite entries")
    if (
        np.abs(matrix @ matrix.T - np.eye(3)).max() > 1e-6
        or abs(np.linalg.det(matrix) - 1.0) > 1e-6
    ):
        raise OptionError(
            f"matrix for joint {key!r} is not a rotation (it must be orthonormal with "
            "determinant +1)"
        )
    return matrix


def find_joint(skeleton, key) -> int:
    """The index of the joint ``key`` names: an index, a name or a number written as text;
    an :class:`~forcerig.core.errors.OptionError` when the skeleton has no such joint."""
    names = skeleton.names
    n = skeleton.n_joints
    if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
        index = int(key)
        if not 0 <= index < n:
            raise OptionError(f"no joint {index}: the skeleton has joints 0..{n - 1}")
        return index
    if isinstance(key, str):
        if key in names:
            return names.index(key)
        if key.isdigit() and int(key) < n:
            return int(key)
        shown = ", ".join(names[:12]) + (", ..." if n > 12 else "")
        raise OptionError(f"no joint named {key!r}; the joints are {shown}")
    raise OptionError(f"joint must be a name or an index, got {key!r}")


def _local_rotations(skeleton, rotations) -> np.ndarray:
    """``(j, 3, 3)`` rotation of each joint, identity where none is given."""
    local = np.broadcast_to(np.eye(3), (skeleton.n_joints, 3, 3)).copy()
    if rotations is None:
        return local
    if not isinstance(rotations, Mapping):
        raise OptionError(
            f"rotations must map joint names or indices to rotations, got "
            f"{type(rotations).__name__}"
        )
    seen: dict[int, object] = {}
    for key, rotation in rotations.items():
        index = find_joint(skeleton, key)
        if index in seen:
            raise OptionError(
                f"joint {skeleton.names[index]!r} is given twice (as {seen[index]!r} and {key!r})"
            )
        seen[index] = key
        local[index] = _as_matrix(rotation, key)
    return local


def joint_transforms(skeleton, rotations=None) -> np.ndarray:
    """Skinning transform of every joint: forward kinematics down the hierarchy (paper §3.4).

    Parameters
    ----------
    skeleton : Skeleton
        Joints with ``positions (j, 3)`` (bind pose, input coordinates) and ``parents (j,)``,
        parents before children.
    rotations : mapping of (str or int) to rotation, optional
        Joint name (or index) to a rotation about that joint's own bind-pose position: a
        ``(3, 3)`` rotation matrix or a ``scipy.spatial.transform.Rotation``. A joint's rotation
        turns its whole subtree, and composes with those of its ancestors. Missing joints keep
        their bind pose.

    Returns
    -------
    (j, 4, 4) float64
        ``t_j``: maps a bind-pose point carried by joint *j* to its posed position, in input
        coordinates (``t_j = t_parent @ T(p_j) @ R_j @ T(-p_j)``; all identity in the bind
        pose). The posed position of joint *j* is ``t_j @ [p_j, 1]``.

    Raises
    ------
    OptionError
        Unknown joint, a joint given twice, or a matrix that is not a rotation.
    """
    return forward_kinematics(skeleton.positions, skeleton.parents,
                              _local_rotations(skeleton, rotations))


def forward_kinematics(positions, parents, rotations) -> np.ndarray:
    """Skinning transforms of joints turned by local rotations (paper §3.4), as arrays.

    Joint *j* turns by ``R_j`` about its own bind position, carrying its descendants:
    ``t_j = t_parent @ T(p_j) @ R_j @ T(-p_j)``, a root's ``t_j = T(p_j) R_j T(-p_j)``.

    Parameters
    ----------
    positions : (j, 3) float
        Bind-pose joint positions.
    parents : (j,) int
        Parent of each joint, -1 for roots; any order, several roots allowed.
    rotations : (j, 3, 3) float
        Local rotation of each joint.

    Returns
    -------
    (j, 4, 4) float64
        As :func:`joint_transforms`: the posed position of joint *j* is ``t_j @ [p_j, 1]``, its
        global rotation ``t_j[:3, :3]``.

    Raises
    ------
    ValueError
        The parents hold a cycle.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    local_rot = np.asarray(rotations, dtype=np.float64)
    n = len(parents)
    order, _ = parents_first(parents)
    if len(order) != n:
        raise ValueError("the parents array has a cycle")
    local = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    local[:, :3, :3] = local_rot
    # T(p) R T(-p) = [R, p - R p]
    local[:, :3, 3] = positions - np.einsum("jab,jb->ja", local_rot, positions)
    world = np.empty_like(local)
    # Parents before children (an order that already has them so is kept); the loop is over
    # joints (tens), never vertices.
    for j in order:
        parent = int(parents[j])
        world[j] = local[j] if parent < 0 else world[parent] @ local[j]
    return world


def posed_joints(skeleton, rotations=None) -> np.ndarray:
    """``(j, 3) float64`` joint positions after :func:`joint_transforms`."""
    transforms = joint_transforms(skeleton, rotations)
    positions = np.asarray(skeleton.positions, dtype=np.float64)
    return np.einsum("jab,jb->ja", transforms[:, :3, :3], positions) + transforms[:, :3, 3]


def skin(vertices, binding, transforms) -> np.ndarray:
    """Linear blend skinning, ``v_i' = (sum_j w_ij t_j) v_i`` (paper §3.4, :math:`T_i`).

    Parameters
    ----------
    vertices : (n, 3) array_like
        Bind-pose vertices (input coordinates). Not modified.
    binding : Binding
        ``joints (n, S)`` int and ``weights (n, S)`` float, rows summing to 1.
    transforms : (j, 4, 4) array_like
        Skinning transform of each joint, as from :func:`joint_transforms`.

    Returns
    -------
    (n, 3) float64
        The deformed vertices.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    joints = np.asarray(binding.joints)
    weights = np.asarray(binding.weights, dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if joints.shape != weights.shape or joints.ndim != 2 or len(joints) != len(vertices):
        raise ValueError(
            f"binding of shape {joints.shape}/{weights.shape} does not fit {len(vertices)} "
            "vertices"
        )
    if transforms.ndim != 3 or transforms.shape[1:] != (4, 4):
        raise ValueError(f"transforms must have shape (j, 4, 4), got {transforms.shape}")
    if len(joints) and joints.size and (joints.min() < 0 or joints.max() >= len(transforms)):
        raise ValueError(
            f"binding refers to joint {int(joints.max())} but there are {len(transforms)} joints"
        )
    # Blend the 3x4 matrices per vertex, T_i = sum_j w_j t_j, one slot at a time so memory
    # stays at (n, 3, 4) whatever S is. Blending t_j - I instead of t_j gives the same result
    # for weights summing to 1, and leaves vertices whose joints do not move bit-for-bit
    # unchanged (the bind pose exactly, whatever the rounding of the weights' sum).
    delta = transforms[:, :3, :].copy()
    delta[:, :, :3] -= np.eye(3)
    blended = np.zeros((len(vertices), 3, 4))
    for slot in range(joints.shape[1]):
        blended += weights[:, slot, None, None] * delta[joints[:, slot]]
    return vertices + np.einsum("nab,nb->na", blended[:, :, :3], vertices) + blended[:, :, 3]


def pose(rig, rotations=None) -> np.ndarray:
    """Deform a rig's mesh by rotating joints (paper §3.4).

    Parameters
    ----------
    rig : Rig
        The rig (its ``model.input_vertices`` are the bind pose).
    rotations : mapping of (str or int) to rotation, optional
        Joint name or index to a ``(3, 3)`` rotation matrix or ``scipy`` Rotation about the
        joint's bind-pose position, composed down the hierarchy (see :func:`joint_transforms`).

    Returns
    -------
    (n_in, 3) float64
        The input vertices, posed, in the input's order and coordinates. The rig is unchanged.

    Examples
    --------
    >>> bent = pose(rig, dict([parse_rotation("joint_01=x:30")]))  # doctest: +SKIP
    """
    transforms = joint_transforms(rig.skeleton, rotations)
    return skin(rig.model.input_vertices, rig.binding, transforms)


_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"


def axis_angle_matrix(axis, degrees: float) -> np.ndarray:
    """``(3, 3)`` rotation by ``degrees`` about ``axis`` (any non-zero 3-vector), right-handed."""
    axis = np.asarray(axis, dtype=np.float64)
    length = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
    if axis.shape != (3,) or not np.isfinite(length) or length == 0.0:
        raise OptionError(f"rotation axis must be a non-zero 3-vector, got {axis.tolist()}")
    return axis_angle_matrices(axis[None], [float(degrees)])[0]


def axis_angle_matrices(axes, degrees) -> np.ndarray:
    """Rotations by ``degrees[k]`` about ``axes[k]`` (Rodrigues' formula), right-handed.

    Parameters
    ----------
    axes : (k, 3) float
        Non-zero axes, of any length.
    degrees : (k,) float

    Returns
    -------
    (k, 3, 3) float64
    """
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    angles = np.radians(np.asarray(degrees, dtype=np.float64).reshape(-1))
    # Each axis's length as a dot product, as np.linalg.norm takes it of one vector.
    length = np.sqrt(np.matmul(axes[:, None, :], axes[:, :, None])[:, 0, 0])
    x, y, z = (axes / length[:, None]).T
    c, s = np.cos(angles), np.sin(angles)
    C = 1.0 - c
    return np.stack([
        np.stack([c + x * x * C, x * y * C - z * s, x * z * C + y * s], axis=1),
        np.stack([y * x * C + z * s, c + y * y * C, y * z * C - x * s], axis=1),
        np.stack([z * x * C - y * s, z * y * C + x * s, c + z * z * C], axis=1),
    ], axis=1)


def parse_rotation(text: str) -> tuple[str, np.ndarray]:
    """Parse ``JOINT=AXIS:DEGREES`` (the CLI's ``--rotate``).

    Parameters
    ----------
    text : str
        ``JOINT`` is a joint name (or index); ``AXIS`` is ``x``, ``y`` or ``z`` (optionally
        signed, ``-y``) or a vector ``ax,ay,az``; ``DEGREES`` a number, right-handed about the
        axis. Examples: ``joint_03=z:45``, ``root=0,1,1:-30``.

    Returns
    -------
    name : str
        The joint, as written (resolved against the skeleton by :func:`pose`).
    rotation : (3, 3) float64
        The rotation matrix.

    Raises
    ------
    OptionError
        The text is not of that form; the message quotes it.
    """
    original = text
    form = "expected JOINT=AXIS:DEGREES, e.g. joint_01=x:30 or joint_01=0,0,1:-45"
    if not isinstance(text, str):
        raise OptionError(f"bad rotation {original!r}: {form}")
    joint, eq, rest = text.strip().partition("=")
    joint = joint.strip()
    if not eq or not joint:
        raise OptionError(f"bad rotation {original!r}: {form}")
    axis_text, colon, degrees_text = rest.rpartition(":")
    axis_text, degrees_text = axis_text.strip(), degrees_text.strip()
    if not colon or not axis_text or not degrees_text:
        raise OptionError(f"bad rotation {original!r}: {form}")
    if not re.fullmatch(_NUMBER, degrees_text):
        raise OptionError(f"bad rotation {original!r}: degrees {degrees_text!r} is not a number")
    degrees = float(degrees_text)
    if not math.isfinite(degrees):
        raise OptionError(f"bad rotation {original!r}: degrees {degrees_text!r} is too large")
    lowered = axis_text.lower()
    sign = 1.0
    if lowered[:1] in "+-" and lowered[1:] in _AXES:
        sign = -1.0 if lowered[0] == "-" else 1.0
        lowered = lowered[1:]
    if lowered in _AXES:
        axis = sign * np.array(_AXES[lowered])
    else:
        parts = [p.strip() for p in axis_text.split(",")]
        if len(parts) != 3 or not all(re.fullmatch(_NUMBER, p) for p in parts):
            raise OptionError(
                f"bad rotation {original!r}: axis {axis_text!r} must be x, y, z or a vector "
                "like 1,0,0"
            )
        axis = np.array([float(p) for p in parts])
        if not np.any(axis):
            raise OptionError(f"bad rotation {original!r}: axis {axis_text!r} is zero")
    return joint, axis_angle_matrix(axis, degrees)
