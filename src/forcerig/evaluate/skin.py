"""Skinning metrics: the L1 distance between weight vectors, precision and recall of the joints
influencing each vertex, and the deformation error of linear blend skinning in random poses."""

from __future__ import annotations

import numpy as np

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


def _axis_angle_matrices(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    axes = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    x, y, z = axes.T
    c, s = np.cos(angles), np.sin(angles)
    t = 1.0 - c
    return np.stack([
        np.stack([c + x * x * t, x * y * t - z * s, x * z * t + y * s], axis=1),
        np.stack([y * x * t + z * s, c + y * y * t, y * z * t - x * s], axis=1),
        np.stack([z * x * t - y * s, z * y * t + x * s, c + z * z * t], axis=1),
    ], axis=1)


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
    angles = np.radians(rng.uniform(0.0, max_angle, size=n_joints))
    return _axis_angle_matrices(axes, angles)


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


def pose_skeleton(positions: np.ndarray, parents: np.ndarray,
                  rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics: posed joint positions and global rotations.

    Each joint's bind frame is a translation to its position (axes parallel to the model's).
    Joint ``j`` turns by its local rotation ``R_j`` about its own position, carrying its
    descendants: ``G_j = G_parent R_j`` and ``p'_j = p'_parent + G_parent (p_j - p_parent)``;
    a root keeps its position.

    Parameters
    ----------
    positions : (j, 3) float
        Bind-pose joint positions.
    parents : (j,) int
        Parent indices, -1 for roots (any order).
    rotations : (j, 3, 3) float
        Local rotations.

    Returns
    -------
    global_rotations : (j, 3, 3) float64
    posed_positions : (j, 3) float64
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    parents = np.asarray(parents, dtype=np.int64)
    rotations = np.asarray(rotations, dtype=np.float64)
    g = np.empty_like(rotations)
    posed = np.empty_like(positions)
    for j in depth_order(parents):
        p = parents[j]
        if p < 0:
            g[j] = rotations[j]
            posed[j] = positions[j]
        else:
            g[j] = g[p] @ rotations[j]
            posed[j] = posed[p] + g[p] @ (positions[j] - positions[p])
    return g, posed


def linear_blend_skinning(vertices: np.ndarray, weights: np.ndarray, positions: np.ndarray,
                          global_rotations: np.ndarray, posed_positions: np.ndarray) -> np.ndarray:
    """Deform vertices by linear blend skinning.

    ``v' = sum_j w[v, j] (p'_j + G_j (v - p_j))``, with rows of ``w`` normalised to sum to 1
    (a vertex without weight stays where it is).

    Parameters
    ----------
    vertices : (n, 3) float
    weights : (n, j) float
    positions : (j, 3) float
        Bind-pose joint positions.
    global_rotations : (j, 3, 3) float
    posed_positions : (j, 3) float
        From :func:`pose_skeleton`.

    Returns
    -------
    (n, 3) float64
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    raw = np.asarray(weights, dtype=np.float64)
    w = normalize_weights(raw)
    positions = np.asarray(positions, dtype=np.float64)
    # Per-joint affine map x -> G x + (p' - G p), blended by the weights.
    offset = posed_positions - np.einsum("jab,jb->ja", global_rotations, positions)
    blended_rotation = np.einsum("nj,jab->nab", w, global_rotations)
    blended_offset = w @ offset
    out = np.einsum("nab,nb->na", blended_rotation, v) + blended_offset
    unweighted = w.sum(axis=1) == 0
    out[unweighted] = v[unweighted]
    return out


def deformation_error(vertices: np.ndarray, positions: np.ndarray, parents: np.ndarray,
                      predicted: np.ndarray, reference: np.ndarray, *,
                      rotations: np.ndarray | None = None, n_poses: int = DEFAULT_N_POSES,
                      max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0,
                      scale: float | None = None) -> tuple[float, float]:
    """Deformation error of predicted weights against reference weights.

    The reference skeleton is posed ``n_poses`` times, each joint turned by a random rotation
    (:func:`random_rotations`, seeded, up to ``max_angle`` degrees), and the mesh deformed by
    linear blend skinning (:func:`linear_blend_skinning`) once with each set of weights. The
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
    total, count, worst = 0.0, 0, 0.0
    for local in poses:
        g, posed = pose_skeleton(positions, parents, local)
        a = linear_blend_skinning(vertices, p, positions, g, posed)
        b = linear_blend_skinning(vertices, r, positions, g, posed)
        d = np.linalg.norm(a - b, axis=1)
        total += float(d.sum())
        count += len(d)
        worst = max(worst, float(d.max()) if len(d) else 0.0)
    return scaled(total / max(count, 1), scale), scaled(worst, scale)
