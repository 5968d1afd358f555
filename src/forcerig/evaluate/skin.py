"""Skinning metrics: the L1 distance between weight vectors, precision and recall of the joints
influencing each vertex, and the deformation error of linear blend skinning in random poses."""

from __future__ import annotations

import numpy as np

from ..motion.posing import axis_angle_matrices, forward_kinematics, skin
from .metrics import DEFAULT_MAX_ANGLE, DEFAULT_N_POSES, INFLUENCE_THRESHOLD, scaled


def normalize_weights(weights: np.ndarray) -> np.ndarray:
    """Rows scaled to sum to 1 (rows summing to 0 stay 0); negative weights clipped to 0.

    Parameters
    ----------
    weights : (n, j) float

    Returns
    -------
    (n, j) float64
        A new array.
    """
    w = np.clip(np.asarray(weights, dtype=np.float64), 0.0, None)
    total = w.sum(axis=1, keepdims=True)
    return np.divide(w, total, out=np.zeros_like(w), where=total > 0)


def _check_weights(predicted, reference):
    p = normalize_weights(predicted)
    r = normalize_weights(reference)
    if p.shape != r.shape:
        raise ValueError(f"weights must have the same shape, got {p.shape} and {r.shape}")
    weighted = r.sum(axis=1) > 0
    return p, r, weighted


def skin_l1(predicted: np.ndarray, reference: np.ndarray) -> float:
    """Mean L1 distance between predicted and reference weight vectors.

    ``mean_v sum_j |w_pred[v, j] - w_ref[v, j]|`` over the vertices the reference weights at
    all, after normalising each row to sum to 1. In [0, 2]: 0 for equal weights, 2 for disjoint
    influences.

    Parameters
    ----------
    predicted : (n, j) float
        Weights over the *reference's* joints (our binding run on the reference skeleton).
    reference : (n, j) float

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6 (L1-norm of skinning weight differences).
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    p, r, weighted = _check_weights(predicted, reference)
    if not weighted.any():
        raise ValueError("the reference weights no vertex")
    return float(np.abs(p - r)[weighted].sum(axis=1).mean())


def influence_precision_recall(predicted: np.ndarray, reference: np.ndarray, *,
                               threshold: float = INFLUENCE_THRESHOLD) -> tuple[float, float]:
    """Precision and recall of the joints that influence each vertex.

    After normalising rows to sum to 1, joint ``j`` influences vertex ``v`` when its weight is
    above ``threshold``. Per vertex, precision is ``|P & R| / |P|`` and recall ``|P & R| / |R|``
    (``P``, ``R`` the predicted and reference influences); both are averaged over the vertices
    the reference weights (precision over those where ``P`` is not empty).

    Parameters
    ----------
    predicted : (n, j) float
        Weights over the reference's joints.
    reference : (n, j) float
    threshold : float
        :data:`INFLUENCE_THRESHOLD` (0.01) by default.

    Returns
    -------
    precision, recall : float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6 (precision and recall of bone influences).
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    p, r, weighted = _check_weights(predicted, reference)
    pi = p[weighted] > threshold
    ri = r[weighted] > threshold
    both = (pi & ri).sum(axis=1)
    n_p = pi.sum(axis=1)
    n_r = ri.sum(axis=1)
    has_p = n_p > 0
    precision = float((both[has_p] / n_p[has_p]).mean()) if has_p.any() else 0.0
    has_r = n_r > 0
    recall = float((both[has_r] / n_r[has_r]).mean()) if has_r.any() else 0.0
    return precision, recall


def random_rotations(n_joints: int, *, max_angle: float = DEFAULT_MAX_ANGLE,
                     rng: np.random.Generator | int | None = 0) -> np.ndarray:
    """Random local rotations: axis uniform on the sphere, angle uniform in [0, max_angle].

    Parameters
    ----------
    n_joints : int
    max_angle : float
        Degrees.
    rng : numpy Generator or int seed

    Returns
    -------
    (n_joints, 3, 3) float64
        Rotation matrices.
    """
    rng = np.random.default_rng(rng)
    axes = rng.normal(size=(n_joints, 3))
    axes[np.linalg.norm(axes, axis=1) == 0] = (0.0, 0.0, 1.0)
    return axis_angle_matrices(axes, rng.uniform(0.0, max_angle, size=n_joints))


def depth_order(parents: np.ndarray) -> np.ndarray:
    """Joint indices ordered so that every parent comes before its children."""
    n = len(parents)
    depth = np.full(n, -1, dtype=np.int64)
    for j in range(n):
        chain, k = [], j
        while k >= 0 and depth[k] < 0:
            chain.append(k)
            k = int(parents[k])
            if len(chain) > n:
                raise ValueError("the parents array has a cycle")
        base = -1 if k < 0 else depth[k]
        for offset, c in enumerate(reversed(chain)):
            depth[c] = base + 1 + offset
    return np.argsort(depth, kind="stable")


def deformation_error(vertices: np.ndarray, positions: np.ndarray, parents: np.ndarray,
                      predicted: np.ndarray, reference: np.ndarray, *,
                      rotations: np.ndarray | None = None, n_poses: int = DEFAULT_N_POSES,
                      max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0,
                      scale: float | None = None) -> tuple[float, float]:
    """Deformation error of predicted weights against reference weights.

    The reference skeleton is posed ``n_poses`` times, each joint turned by a random rotation
    (:func:`random_rotations`, seeded, up to ``max_angle`` degrees), and the mesh deformed by
    linear blend skinning (:func:`forcerig.motion.posing.skin`) once with each set of weights. The
    error is the distance between the two deformed positions of each vertex: its mean over
    poses and vertices, and its maximum.

    Parameters
    ----------
    vertices : (n, 3) float
        Bind-pose mesh vertices.
    positions : (j, 3) float
        Bind-pose reference joint positions.
    parents : (j,) int
        Reference joint parents, -1 for roots.
    predicted, reference : (n, j) float
        Weights over the reference's joints.
    rotations : (p, j, 3, 3) or (j, 3, 3) float, optional
        Local rotations of the poses; replaces the random poses.
    n_poses : int
    max_angle : float
        Degrees.
    seed : int
    scale : float, optional
        Divide by this (:func:`bbox_scale` of the mesh).

    Returns
    -------
    mean, max : float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6 (deformation error under random poses).
    .. [2] Magnenat-Thalmann, Laperrière, Thalmann. Joint-dependent local deformations for hand
       animation and object grasping. Graphics Interface 1988 (linear blend skinning).
    """
    p, r, _ = _check_weights(predicted, reference)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if p.shape[1] != len(positions):
        raise ValueError(f"weights have {p.shape[1]} joints, the skeleton {len(positions)}")
    if rotations is None:
        rng = np.random.default_rng(seed)
        poses = [random_rotations(len(positions), max_angle=max_angle, rng=rng)
                 for _ in range(n_poses)]
    else:
        rotations = np.asarray(rotations, dtype=np.float64)
        poses = [rotations] if rotations.ndim == 3 else list(rotations)
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    ours, theirs = _sparse(p), _sparse(r)
    total, count, worst = 0.0, 0, 0.0
    for local in poses:
        transforms = forward_kinematics(positions, parents, local)
        a = skin(vertices, ours, transforms)
        b = skin(vertices, theirs, transforms)
        d = np.linalg.norm(a - b, axis=1)
        total += float(d.sum())
        count += len(d)
        worst = max(worst, float(d.max()) if len(d) else 0.0)
    return scaled(total / max(count, 1), scale), scaled(worst, scale)


def _sparse(weights: np.ndarray):
    """A :class:`~forcerig.binding.skinning.Binding` of ``(n, j)`` weights: each row's weighted joints in
    increasing order, as many slots as the most weighted row needs (unused: joint 0, weight 0)."""
    from ..core.results import Binding

    slots = max(1, int((weights > 0).sum(axis=1).max(initial=0)))
    joints = np.argsort(weights <= 0, axis=1, kind="stable")[:, :slots]
    return Binding(joints.astype(np.int64), np.take_along_axis(weights, joints, axis=1), "dense")
