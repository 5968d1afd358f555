"""Whole rigs against a reference: every skeleton and skinning metric of a rig at once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .metrics import (DEFAULT_MAX_ANGLE, DEFAULT_N_POSES, INFLUENCE_THRESHOLD, bbox_scale, cd_b2b,
                      cd_j2b, cd_j2j, joint_precision_recall, local_shape_diameter, match_joints,
                      pair_distances)
from .skin import deformation_error, influence_precision_recall, skin_l1


#: The metrics of :func:`evaluate_rig`, in report order, with their column headings.
METRICS = {
    "n_joints": "joints",
    "n_joints_reference": "artist joints",
    "joint_ratio": "joint ratio",
    "cd_j2j": "CD-J2J",
    "cd_j2b": "CD-J2B",
    "cd_b2b": "CD-B2B",
    "joint_precision": "precision",
    "joint_recall": "recall",
    "joint_iou": "IoU",
    "joint_precision_1to1": "precision 1:1",
    "joint_recall_1to1": "recall 1:1",
    "skin_l1": "skin L1",
    "skin_precision": "skin precision",
    "skin_recall": "skin recall",
    "deform_mean": "deform mean",
    "deform_max": "deform max",
}


@dataclass(frozen=True)
class _Mesh:
    vertices: np.ndarray
    faces: np.ndarray


def _as_mesh(mesh) -> _Mesh:
    """Vertices and faces (input coordinates and order) of a Model, path or (v, f) pair."""
    if mesh is None:
        raise ValueError("a mesh is needed")
    if hasattr(mesh, "input_vertices"):
        return _Mesh(np.asarray(mesh.input_vertices, dtype=np.float64),
                     np.asarray(mesh.input_faces, dtype=np.int64))
    if isinstance(mesh, tuple) and len(mesh) == 2:
        return _Mesh(np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64))
    from ..io.model import load

    return _as_mesh(load(mesh))


def _split_predicted(predicted):
    """(skeleton, binding or None) from a Rig, a (Skeleton, Binding) pair or a Skeleton."""
    if hasattr(predicted, "skeleton") and hasattr(predicted, "binding"):
        return predicted.skeleton, predicted.binding
    if isinstance(predicted, tuple):
        skeleton, binding = predicted
        return skeleton, binding
    if hasattr(predicted, "positions") and hasattr(predicted, "parents"):
        return predicted, None
    raise TypeError(f"cannot read a predicted rig from a {type(predicted).__name__}")


def _dense(weights, n_joints: int) -> np.ndarray:
    if hasattr(weights, "dense"):
        return weights.dense(n_joints)
    return np.asarray(weights, dtype=np.float64)


def evaluate_skeleton(predicted, reference, mesh, *, tolerance=None,
                      tolerance_factor: float = 1.0, scene=None) -> dict:
    """Skeleton metrics of a predicted skeleton against a reference skeleton of one mesh.

    Parameters
    ----------
    predicted, reference : Skeleton
        Anything with ``positions (j, 3)`` and ``bones (e, 2)`` in the mesh's coordinates.
    mesh : Model, path or (vertices (n, 3), faces (m, 3))
        The mesh both belong to: its bounding box normalises the distances and its surface
        gives the local shape diameters.
    tolerance : float or (jr,) float, optional
        Matching tolerance per reference joint in mesh units; by default the local shape
        diameter at each reference joint (:func:`local_shape_diameter`).
    tolerance_factor : float
        Multiplies the tolerance (0.5: within the local radius instead of the diameter).
    scene : optional
        A :func:`forcerig.field.rays.build_scene` scene of the mesh, to reuse.

    Returns
    -------
    dict
        ``n_joints``, ``n_joints_reference``, ``joint_ratio`` (ours / reference), ``cd_j2j``,
        ``cd_j2b``, ``cd_b2b`` (divided by the longest side of the mesh's bounding box),
        ``joint_precision``, ``joint_recall``, ``joint_iou``, and ``joint_precision_1to1``,
        ``joint_recall_1to1``: the pairs of the one-to-one matching over the predicted and the
        reference joint counts (surplus joints near a reference joint do not count there).

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    m = _as_mesh(mesh)
    scale = bbox_scale(m.vertices)
    pp, pb = np.asarray(predicted.positions, dtype=np.float64), np.asarray(predicted.bones)
    rp, rb = np.asarray(reference.positions, dtype=np.float64), np.asarray(reference.bones)
    if tolerance is None:
        tolerance = local_shape_diameter(rp, m.vertices, m.faces, scene=scene)
    tolerance = np.asarray(tolerance, dtype=np.float64) * float(tolerance_factor)
    precision, recall = joint_precision_recall(pp, rp, tolerance)
    matched = len(match_joints(pp, rp, tolerance))
    return {
        "n_joints": int(len(pp)),
        "n_joints_reference": int(len(rp)),
        "joint_ratio": float(len(pp) / len(rp)),
        "cd_j2j": cd_j2j(pp, rp, scale=scale),
        "cd_j2b": cd_j2b(pp, pb, rp, rb, scale=scale),
        "cd_b2b": cd_b2b(pp, pb, rp, rb, scale=scale),
        "joint_precision": precision,
        "joint_recall": recall,
        "joint_iou": float(matched / (len(pp) + len(rp) - matched)),
        "joint_precision_1to1": float(matched / len(pp)),
        "joint_recall_1to1": float(matched / len(rp)),
    }


def evaluate_skinning(predicted_weights, reference, mesh, *, n_poses: int = DEFAULT_N_POSES,
                      max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0,
                      threshold: float = INFLUENCE_THRESHOLD) -> dict:
    """Skinning metrics of weights bound to the reference skeleton against the reference's.

    Parameters
    ----------
    predicted_weights : (n, jr) float or Binding
        Our weights over the reference's joints (e.g. ``forcerig.bind(model, reference.skeleton)``).
    reference : Reference
        Anything with ``skeleton`` (``positions``, ``parents``) and ``weights (n, jr)``.
    mesh : Model, path or (vertices, faces)
        The bind-pose mesh, vertices in the order of the weight rows.
    n_poses, max_angle, seed
        Random poses for :func:`deformation_error`.
    threshold : float
        Influence threshold of :func:`influence_precision_recall`.

    Returns
    -------
    dict
        ``skin_l1``, ``skin_precision``, ``skin_recall``, ``deform_mean``, ``deform_max``
        (deformation distances divided by the longest side of the mesh's bounding box).

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    m = _as_mesh(mesh)
    skeleton = reference.skeleton
    reference_weights = np.asarray(reference.weights, dtype=np.float64)
    ours = _dense(predicted_weights, skeleton.n_joints if hasattr(skeleton, "n_joints")
                  else len(skeleton.positions))
    if ours.shape != reference_weights.shape:
        raise ValueError(f"our weights have shape {ours.shape}, the reference's "
                         f"{reference_weights.shape}")
    if len(m.vertices) != len(ours):
        raise ValueError(f"{len(ours)} weight rows for {len(m.vertices)} vertices")
    precision, recall = influence_precision_recall(ours, reference_weights, threshold=threshold)
    mean, worst = deformation_error(m.vertices, skeleton.positions, skeleton.parents, ours,
                                    reference_weights, n_poses=n_poses, max_angle=max_angle,
                                    seed=seed, scale=bbox_scale(m.vertices))
    return {
        "skin_l1": skin_l1(ours, reference_weights),
        "skin_precision": precision,
        "skin_recall": recall,
        "deform_mean": mean,
        "deform_max": worst,
    }


def skin_on_reference(skeleton, binding, reference):
    """``(n, jr)`` predicted weights over the reference's joints, when the predicted skeleton
    holds every reference joint (same position) and weights no other joint; else None."""
    if binding is None or len(binding.joints) != len(reference.weights):
        return None
    pp = np.asarray(skeleton.positions, dtype=np.float64)
    rp = np.asarray(reference.skeleton.positions, dtype=np.float64)
    d = pair_distances(pp, rp)
    if d.size == 0:
        return None
    atol = 1e-6 * max(1.0, float(np.abs(rp).max()))
    nearest = d.argmin(axis=0)
    if not (d[nearest, np.arange(len(rp))] <= atol).all() or len(set(nearest)) != len(rp):
        return None
    dense = binding.dense(len(pp))
    others = np.setdiff1d(np.arange(len(pp)), nearest)
    if len(others) and dense[:, others].max() > 0:
        return None
    return dense[:, nearest]


def _same_skeleton(a, b) -> bool:
    pa = np.asarray(a.positions, dtype=np.float64)
    pb = np.asarray(b.positions, dtype=np.float64)
    return (pa.shape == pb.shape and np.array_equal(np.asarray(a.parents), np.asarray(b.parents))
            and np.allclose(pa, pb, rtol=0.0, atol=1e-6 * max(1.0, float(np.abs(pb).max()))))


def evaluate_rig(predicted, reference, mesh=None, *, skin=None, tolerance=None,
                 tolerance_factor: float = 1.0, n_poses: int = DEFAULT_N_POSES,
                 max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0) -> dict:
    """All metrics of a predicted rig against a reference rig of the same mesh.

    Parameters
    ----------
    predicted : Rig, (Skeleton, Binding) or Skeleton
        Our rig, in the mesh's coordinates.
    reference : Reference
        The artist's rig (:func:`forcerig.io.reference.read_reference`, :func:`read_reference_glb`,
        :func:`read_reference_rignet`): ``skeleton`` and ``weights (n, jr)``.
    mesh : Model, path or (vertices, faces), optional
        The bind-pose mesh; by default the predicted rig's model, else ``reference.model_path``.
    skin : (n, jr) float or Binding, optional
        Our weights bound to the *reference* skeleton, for the skinning metrics. When not given
        and the predicted skeleton is the reference skeleton (a rig bound to the artist's
        skeleton), the predicted binding is used; otherwise the skinning metrics are left out.
    tolerance : float or (jr,) float, optional
        Joint matching tolerance; default the local shape diameter at each reference joint.
    tolerance_factor : float
        Multiplies the tolerance (see :func:`evaluate_skeleton`).
    n_poses, max_angle, seed
        Random poses of the deformation error.

    Returns
    -------
    dict
        The keys of :data:`METRICS` (the skinning ones only when weights over the reference
        skeleton are known); see :func:`evaluate_skeleton` and :func:`evaluate_skinning`.

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    skeleton, binding = _split_predicted(predicted)
    if mesh is None:
        mesh = getattr(predicted, "model", None)
        if mesh is None:
            mesh = getattr(reference, "model_path", None)
    m = _as_mesh(mesh)
    out = evaluate_skeleton(skeleton, reference.skeleton, (m.vertices, m.faces),
                            tolerance=tolerance, tolerance_factor=tolerance_factor)
    if skin is None and binding is not None and _same_skeleton(skeleton, reference.skeleton):
        skin = binding
    if skin is not None and getattr(reference, "weights", None) is not None:
        out.update(evaluate_skinning(skin, reference, (m.vertices, m.faces), n_poses=n_poses,
                                     max_angle=max_angle, seed=seed))
    return out
