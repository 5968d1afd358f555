"""Measure a rig against an artist's rig of the same mesh, the way the rigging literature does.

Skeleton metrics (RigNet [1]_, MagicArticulate [2]_): Chamfer distances between joints
(CD-J2J), from joints to bones (CD-J2B) and between bones (CD-B2B); precision and recall of
joints and the IoU of a one-to-one joint matching, a joint matching when it lies within the
local shape diameter at the reference joint; the joint counts. Skinning metrics, for weights
bound to the reference skeleton: the mean L1 distance between weight vectors, precision and
recall of the joints that influence each vertex, and the deformation error of linear blend
skinning under random poses of the reference skeleton.

Every distance can be divided by a ``scale``, the longest side of the mesh's bounding box
(:func:`bbox_scale`), as those papers report them. All functions are plain functions over arrays;
none modifies its inputs, and all are deterministic (random poses come from a seed).

References
----------
.. [1] Xu, Zhou, Kalogerakis, Landreth, Singh. RigNet: Neural Rigging for Articulated
   Characters. ACM Transactions on Graphics 39(4) (SIGGRAPH 2020), §6.
.. [2] Song, Zhang, et al. MagicArticulate: Make Your 3D Models Articulation-Ready. CVPR 2025,
   §5 (evaluation metrics, following [1]).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

#: A joint influences a vertex when its (row-normalised) weight is above this. Artist weights
#: here are stored as float16 (rows sum to 1 within 4e-4), and a joint with less than 1 % of a
#: vertex's weight moves it by less than 1 % of that joint's displacement: not an influence an
#: animator would see or paint.
INFLUENCE_THRESHOLD = 1e-2

#: Rays cast from a reference joint to measure the local shape diameter.
SHAPE_DIAMETER_RAYS = 64

#: Random poses of the reference skeleton for the deformation error.
DEFAULT_N_POSES = 10

#: Largest random rotation of each joint, in degrees, for the deformation error.
DEFAULT_MAX_ANGLE = 30.0

#: Points sampled along all bones of a skeleton for CD-B2B (per skeleton, spread by length).
DEFAULT_BONE_SAMPLES = 2000


# --------------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------------

def bbox_scale(vertices: np.ndarray) -> float:
    """Longest side of the axis-aligned bounding box of ``(n, 3)`` vertices.

    The normaliser of every distance metric here (RigNet [1]_ reports distances for meshes
    scaled into the unit cube).

    Parameters
    ----------
    vertices : (n, 3) float

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    return float((vertices.max(axis=0) - vertices.min(axis=0)).max())


def _divide(value: float, scale: float | None) -> float:
    return float(value) if scale is None else float(value) / float(scale)


def _segments(positions: np.ndarray, bones: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment end points ``(e, 3), (e, 3)``: the bones, then every joint on no bone (a lone
    root of a forest, or the joint of a one-joint skeleton) as a zero-length segment."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    bones = np.asarray(bones, dtype=np.int64).reshape(-1, 2)
    alone = np.setdiff1d(np.arange(len(positions)), bones.ravel())
    starts = np.concatenate([positions[bones[:, 0]], positions[alone]])
    ends = np.concatenate([positions[bones[:, 1]], positions[alone]])
    return starts, ends


def point_segment_distances(points: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                            chunk: int = 4096) -> np.ndarray:
    """Exact distance from each point to the nearest of a set of segments.

    Parameters
    ----------
    points : (k, 3) float
    starts, ends : (e, 3) float
        Segment end points; a zero-length segment is a point.
    chunk : int
        Points processed at once (bounds memory at ``chunk * e`` floats).

    Returns
    -------
    (k,) float64
        ``min_s |p - closest point of segment s|``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    if len(starts) == 0:
        raise ValueError("no segments to measure against")
    axis = ends - starts
    length2 = np.einsum("ij,ij->i", axis, axis)
    safe = np.where(length2 > 0, length2, 1.0)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk, None, :] - starts[None, :, :]          # (c, e, 3)
        t = np.clip(np.einsum("cej,ej->ce", p, axis) / safe, 0.0, 1.0)
        t = np.where(length2 > 0, t, 0.0)
        d = p - t[:, :, None] * axis[None, :, :]
        out[s:s + chunk] = np.sqrt(np.einsum("cej,cej->ce", d, d).min(axis=1))
    return out


def sample_bones(positions: np.ndarray, bones: np.ndarray,
                 n_samples: int = DEFAULT_BONE_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Points spread along a skeleton's bones by arc length, with the length each stands for.

    Every bone is cut into ``ceil(length / h)`` equal pieces, ``h = total length / n_samples``,
    and each piece is represented by its midpoint weighted by its length (the midpoint rule for
    integrals along the bones). Zero-length bones carry no weight; a skeleton whose bones all
    have zero length (or that has none) is represented by its joints with equal weights.

    Parameters
    ----------
    positions : (j, 3) float
    bones : (e, 2) int
        (parent, child) joint indices.
    n_samples : int
        About how many points in all.

    Returns
    -------
    points : (s, 3) float64
    weights : (s,) float64
        Non-negative, summing to 1.
    """
    starts, ends = _segments(positions, bones)
    lengths = np.linalg.norm(ends - starts, axis=1)
    total = float(lengths.sum())
    if total <= 0:
        points = np.asarray(positions, dtype=np.float64).reshape(-1, 3).copy()
        return points, np.full(len(points), 1.0 / len(points))
    h = total / max(1, int(n_samples))
    counts = np.where(lengths > 0, np.ceil(lengths / h - 1e-9).astype(np.int64), 0)
    counts = np.maximum(counts, (lengths > 0).astype(np.int64))
    bone = np.repeat(np.arange(len(lengths)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(len(bone)) - first
    t = (k + 0.5) / counts[bone]
    points = starts[bone] + t[:, None] * (ends[bone] - starts[bone])
    weights = lengths[bone] / counts[bone] / total
    return points, weights


# --------------------------------------------------------------------------------------------
# Skeleton distances
# --------------------------------------------------------------------------------------------

def _nearest_distances(a: np.ndarray, b: np.ndarray, chunk: int = 4096) -> np.ndarray:
    out = np.empty(len(a))
    for s in range(0, len(a), chunk):
        d = a[s:s + chunk, None, :] - b[None, :, :]
        out[s:s + chunk] = np.sqrt(np.einsum("cej,cej->ce", d, d).min(axis=1))
    return out


def cd_j2j(joints_a: np.ndarray, joints_b: np.ndarray, *, scale: float | None = None) -> float:
    """CD-J2J: the symmetric Chamfer distance between two joint sets.

    ``CD-J2J = ( mean_{a in A} min_{b in B} |a - b| + mean_{b in B} min_{a in A} |a - b| ) / 2``.

    Parameters
    ----------
    joints_a : (ja, 3) float
    joints_b : (jb, 3) float
    scale : float, optional
        Divide by this (the longest side of the mesh's bounding box, :func:`bbox_scale`).

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet: Neural Rigging for Articulated Characters. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    a = np.asarray(joints_a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(joints_b, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0 or len(b) == 0:
        raise ValueError("both joint sets must be non-empty")
    value = 0.5 * (_nearest_distances(a, b).mean() + _nearest_distances(b, a).mean())
    return _divide(value, scale)


def j2b_directed(joints_a: np.ndarray, positions_b: np.ndarray, bones_b: np.ndarray, *,
                 scale: float | None = None) -> float:
    """Mean distance from the joints of one skeleton to the bone segments of another.

    ``mean_{a in A} min_{s in bones(B)} dist(a, s)``, with exact point-to-segment distances.
    A joint of ``B`` on no bone (a lone root) counts as a zero-length segment.

    Parameters
    ----------
    joints_a : (ja, 3) float
    positions_b : (jb, 3) float
    bones_b : (eb, 2) int
        (parent, child) pairs into ``positions_b`` (:attr:`forcerig.skeleton.Skeleton.bones`).
    scale : float, optional
        Divide by this (:func:`bbox_scale` of the mesh).

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6 (CD-J2B).
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    a = np.asarray(joints_a, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0:
        raise ValueError("no joints")
    starts, ends = _segments(positions_b, bones_b)
    return _divide(point_segment_distances(a, starts, ends).mean(), scale)


def cd_j2b(positions_a: np.ndarray, bones_a: np.ndarray, positions_b: np.ndarray,
           bones_b: np.ndarray, *, scale: float | None = None) -> float:
    """CD-J2B: the symmetric Chamfer distance from joints to the other skeleton's bones.

    ``CD-J2B = ( j2b(joints A -> bones B) + j2b(joints B -> bones A) ) / 2``, see
    :func:`j2b_directed`.

    Parameters
    ----------
    positions_a : (ja, 3) float
    bones_a : (ea, 2) int
    positions_b : (jb, 3) float
    bones_b : (eb, 2) int
    scale : float, optional
        Divide by this (:func:`bbox_scale` of the mesh).

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    value = 0.5 * (j2b_directed(positions_a, positions_b, bones_b)
                   + j2b_directed(positions_b, positions_a, bones_a))
    return _divide(value, scale)


def cd_b2b(positions_a: np.ndarray, bones_a: np.ndarray, positions_b: np.ndarray,
           bones_b: np.ndarray, *, scale: float | None = None,
           n_samples: int = DEFAULT_BONE_SAMPLES) -> float:
    """CD-B2B: the symmetric Chamfer distance between two skeletons' bones.

    The directed term is the mean, over the bones of ``A`` by arc length, of the exact distance
    to the nearest bone segment of ``B``::

        b2b(A -> B) = (1 / L_A) * integral over bones(A) of dist(x, bones(B)) dx

    evaluated with the midpoint rule on about ``n_samples`` pieces (:func:`sample_bones`);
    ``CD-B2B = (b2b(A -> B) + b2b(B -> A)) / 2``. Two parallel bones of equal length at
    distance ``d`` give exactly ``d``.

    Parameters
    ----------
    positions_a : (ja, 3) float
    bones_a : (ea, 2) int
    positions_b : (jb, 3) float
    bones_b : (eb, 2) int
    scale : float, optional
        Divide by this (:func:`bbox_scale` of the mesh).
    n_samples : int
        Points along each skeleton's bones.

    Returns
    -------
    float

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6 (CD-B2B, there with bones sampled densely).
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    def directed(pa, ba, pb, bb):
        points, weights = sample_bones(pa, ba, n_samples)
        starts, ends = _segments(pb, bb)
        return float(np.dot(weights, point_segment_distances(points, starts, ends)))

    value = 0.5 * (directed(positions_a, bones_a, positions_b, bones_b)
                   + directed(positions_b, bones_b, positions_a, bones_a))
    return _divide(value, scale)


# --------------------------------------------------------------------------------------------
# Joint matching
# --------------------------------------------------------------------------------------------

def local_shape_diameter(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, *,
                         n_rays: int = SHAPE_DIAMETER_RAYS, scene=None) -> np.ndarray:
    """The local shape diameter at each point: twice the median distance to the surface.

    ``n_rays`` rays in evenly spread directions (a spherical Fibonacci lattice,
    :func:`forcerig.directions.sphere_directions`) are cast from the point; the diameter is
    twice the median of the first-hit distances of the rays that hit. At the centre of a ball of
    radius ``r`` this is ``2 r``; on the axis of a long tube of radius ``r`` (a limb) it is
    ``2 r / sin 60° ~ 2.31 r``, the limb's thickness and a sixth more (half the directions make
    an angle of less than 60 degrees with the axis). A point from which no ray hits anything
    (outside an open mesh) gets twice its distance to the nearest vertex.

    Parameters
    ----------
    points : (k, 3) float
        Where to measure (reference joints).
    vertices : (n, 3) float
    faces : (m, 3) int
    n_rays : int
    scene : optional
        A scene from :func:`forcerig.rays.build_scene` over the same mesh, to reuse.

    Returns
    -------
    (k,) float64
        In the units of ``vertices``.

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6: joints match within the local shape diameter
       at the reference joint.
    .. [2] Shapira, Shamir, Cohen-Or. Consistent mesh partitioning and skeletonisation using the
       shape diameter function. The Visual Computer 24, 2008.
    """
    from .directions import sphere_directions

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    vertices = np.asarray(vertices, dtype=np.float64)
    if scene is None:
        from .rays import build_scene

        scene = build_scene(vertices, np.asarray(faces, dtype=np.int64))
    directions = sphere_directions(n_rays)
    origins = np.repeat(points, len(directions), axis=0)
    rays = np.tile(directions, (len(points), 1))
    distances, _ = scene.first_hit(origins, rays)
    distances = np.asarray(distances, dtype=np.float64).reshape(len(points), len(directions))
    out = np.empty(len(points))
    for i, row in enumerate(distances):
        hits = row[np.isfinite(row)]
        if len(hits):
            out[i] = 2.0 * float(np.median(hits))
        else:
            out[i] = 2.0 * float(np.sqrt(((vertices - points[i]) ** 2).sum(axis=1).min()))
    return out


def _pair_distances(predicted: np.ndarray, reference: np.ndarray) -> np.ndarray:
    p = np.asarray(predicted, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(reference, dtype=np.float64).reshape(-1, 3)
    return np.linalg.norm(p[:, None, :] - r[None, :, :], axis=2)


def _tolerances(tolerance, n_reference: int) -> np.ndarray:
    tol = np.broadcast_to(np.asarray(tolerance, dtype=np.float64), (n_reference,))
    if np.any(tol < 0) or not np.all(np.isfinite(tol)):
        raise ValueError("tolerances must be finite and non-negative")
    return tol


def surface_tolerance(reference) -> np.ndarray:
    """The stricter joint-matching tolerance: twice each reference joint's shortest distance
    to the surface (the local thickness there, where :func:`local_shape_diameter` takes twice
    the median distance).

    Parameters
    ----------
    reference : Skeleton
        With ``surface_distance (jr,)`` in the mesh's units (a :class:`forcerig.reference.
        Reference`'s skeleton has it).

    Returns
    -------
    (jr,) float64
    """
    return 2.0 * np.asarray(reference.surface_distance, dtype=np.float64)


def joint_precision_recall(predicted: np.ndarray, reference: np.ndarray,
                           tolerance) -> tuple[float, float]:
    """Precision and recall of joints.

    A predicted joint ``p`` is correct when some reference joint ``r`` has
    ``|p - r| <= tolerance[r]``; precision is the fraction of predicted joints that are
    correct. A reference joint is found when some predicted joint lies within its tolerance;
    recall is the fraction found. Neither is one-to-one (see :func:`joint_iou` for that).

    Parameters
    ----------
    predicted : (jp, 3) float
    reference : (jr, 3) float
    tolerance : float or (jr,) float
        Per reference joint: its local shape diameter (:func:`local_shape_diameter`).

    Returns
    -------
    precision, recall : float
        In [0, 1]; 0 for an empty predicted or reference set.

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    d = _pair_distances(predicted, reference)
    if d.size == 0:
        return 0.0, 0.0
    within = d <= _tolerances(tolerance, d.shape[1])[None, :]
    return float(within.any(axis=1).mean()), float(within.any(axis=0).mean())


def match_joints(predicted: np.ndarray, reference: np.ndarray, tolerance) -> np.ndarray:
    """The one-to-one matching of predicted to reference joints used by :func:`joint_iou`.

    Among all one-to-one matchings whose pairs lie within the reference joint's tolerance, the
    one with the most pairs and, among those, the smallest total distance
    (``scipy.optimize.linear_sum_assignment`` on a cost of 1 per unmatched pair plus a distance
    term too small to trade a pair away).

    Parameters
    ----------
    predicted : (jp, 3) float
    reference : (jr, 3) float
    tolerance : float or (jr,) float

    Returns
    -------
    (k, 2) int64
        (predicted index, reference index) of each matched pair, by predicted index.
    """
    from scipy.optimize import linear_sum_assignment

    d = _pair_distances(predicted, reference)
    if d.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    within = d <= _tolerances(tolerance, d.shape[1])[None, :]
    if not within.any():
        return np.zeros((0, 2), dtype=np.int64)
    # 0 per matched pair + eps * normalised distance, 1 for a pair out of tolerance; the eps
    # terms of a whole matching sum to less than 1, so the number of pairs always wins.
    eps = 1.0 / (min(d.shape) + 1.0)
    top = float(d[within].max()) or 1.0
    cost = np.where(within, eps * d / top, 1.0)
    rows, cols = linear_sum_assignment(cost)
    keep = within[rows, cols]
    return np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64)


def joint_iou(predicted: np.ndarray, reference: np.ndarray, tolerance) -> float:
    """IoU of joints from a one-to-one matching.

    ``IoU = k / (jp + jr - k)``, ``k`` the pairs of :func:`match_joints` (each pair within the
    local shape diameter at its reference joint).

    Parameters
    ----------
    predicted : (jp, 3) float
    reference : (jr, 3) float
    tolerance : float or (jr,) float

    Returns
    -------
    float
        In [0, 1].

    References
    ----------
    .. [1] Xu et al. RigNet. SIGGRAPH 2020, §6.
    .. [2] Song et al. MagicArticulate. CVPR 2025, §5.
    """
    n_p = len(np.asarray(predicted).reshape(-1, 3))
    n_r = len(np.asarray(reference).reshape(-1, 3))
    if n_p + n_r == 0:
        return 1.0
    k = len(match_joints(predicted, reference, tolerance))
    return float(k / (n_p + n_r - k))


# --------------------------------------------------------------------------------------------
# Skinning
# --------------------------------------------------------------------------------------------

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


def _depth_order(parents: np.ndarray) -> np.ndarray:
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
    for j in _depth_order(parents):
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
    return _divide(total / max(count, 1), scale), _divide(worst, scale)


# --------------------------------------------------------------------------------------------
# Whole rigs
# --------------------------------------------------------------------------------------------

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


#: What each metric means, for people: (name shown, unit, meaning). Distances are divided by
#: the longest side of the mesh's bounding box, so they compare across models.
METRIC_WORDS = {
    "n_joints": ("joints", "", "joints of the predicted rig"),
    "n_joints_reference": ("reference joints", "", "deforming joints of the reference rig"),
    "joint_ratio": ("joint ratio", "", "predicted joints / reference joints (1 = as many)"),
    "cd_j2j": ("CD-J2J", "box", "joint to nearest joint, mean of both ways (lower is better)"),
    "cd_j2b": ("CD-J2B", "box", "joint to nearest bone of the other rig, both ways"),
    "cd_b2b": ("CD-B2B", "box", "bone to nearest bone, mean along the bones, both ways"),
    "joint_precision": ("joint precision", "share", "predicted joints near a reference joint"),
    "joint_recall": ("joint recall", "share", "reference joints near a predicted joint"),
    "joint_iou": ("joint IoU", "share", "matched pairs / all joints of both (one-to-one)"),
    "joint_precision_1to1": ("precision 1:1", "share",
                             "predicted joints in a one-to-one match"),
    "joint_recall_1to1": ("recall 1:1", "share", "reference joints in a one-to-one match"),
    "skin_l1": ("skin L1", "0-2", "mean L1 distance of the weights per vertex (0 = equal)"),
    "skin_precision": ("skin precision", "share",
                       "predicted influences that the reference has too"),
    "skin_recall": ("skin recall", "share", "reference influences that we have too"),
    "deform_mean": ("deform mean", "box", "mean vertex distance between the two rigs' poses"),
    "deform_max": ("deform max", "box", "largest vertex distance between the two rigs' poses"),
}

_UNITS = {"box": "x the longest side of the mesh's box", "share": "of 1 (higher is better)",
          "0-2": "in [0, 2]", "": ""}


def metric_lines(metrics: dict) -> list:
    """One line per metric, for a terminal: its name, value, unit and meaning.

    Parameters
    ----------
    metrics : dict
        As returned by :func:`evaluate_rig` or :func:`evaluate_files`.

    Returns
    -------
    list of str
        ``"CD-J2J            0.0123  x the longest side of the mesh's box: joint to ..."``;
        metrics without words keep their key.
    """
    lines = []
    for key, value in metrics.items():
        name, unit, meaning = METRIC_WORDS.get(key, (key, "", ""))
        shown = f"{value:.4f}" if isinstance(value, float) else str(value)
        words = "; ".join(w for w in (_UNITS.get(unit, unit), meaning) if w)
        lines.append(f"{name:<17} {shown:>8}" + (f"  {words}" if words else ""))
    return lines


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
    from .model import load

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
        A :func:`forcerig.rays.build_scene` scene of the mesh, to reuse.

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


def _skin_on_reference(skeleton, binding, reference):
    """``(n, jr)`` predicted weights over the reference's joints, when the predicted skeleton
    holds every reference joint (same position) and weights no other joint; else None."""
    if binding is None or len(binding.joints) != len(reference.weights):
        return None
    pp = np.asarray(skeleton.positions, dtype=np.float64)
    rp = np.asarray(reference.skeleton.positions, dtype=np.float64)
    d = _pair_distances(pp, rp)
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
        The artist's rig (:func:`forcerig.reference.read_reference`, :func:`read_reference_glb`,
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


# --------------------------------------------------------------------------------------------
# References from rig files
# --------------------------------------------------------------------------------------------

def reference_from_rig(rig, *, name: str | None = None, model_path: str | None = None):
    """A :class:`forcerig.reference.Reference` from a rig read from a file.

    As for the shared data, only the deforming joints count: those with a weight above zero
    on some vertex. Every other joint (helper roots, IK and pole targets) is dropped and its
    children re-linked to their nearest deforming ancestor; the weights are renormalised over
    the deforming joints.

    Parameters
    ----------
    rig : Rig
        E.g. from :func:`forcerig.export.gltf.read_glb` or a RigNet rig file.
    name : str, optional
        Default: the file name of ``rig.model.source`` without its suffix.
    model_path : str, optional
        Recorded as the reference's ``model_path``; default ``rig.model.source``. Evaluate
        against ``rig.model`` itself: a ``.glb``'s vertex order as read by
        :func:`forcerig.load` may differ from the skin's.

    Returns
    -------
    Reference
    """
    from .model import read_only
    from .reference import Reference
    from .skeleton import Skeleton

    skeleton = rig.skeleton
    n = skeleton.n_joints
    weights = rig.binding.dense(n)
    deforming = weights.max(axis=0) > 0
    if not deforming.any():
        raise ValueError("no joint carries any weight")
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    linked = parents.copy()
    for _ in range(n):
        climb = (linked >= 0) & ~deforming[np.maximum(linked, 0)]
        if not climb.any():
            break
        linked[climb] = parents[linked[climb]]
    keep = _depth_order(np.where(deforming, linked, -1))
    keep = keep[deforming[keep]]
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[keep] = np.arange(len(keep))
    new_parents = np.where(linked[keep] >= 0, new_index[np.maximum(linked[keep], 0)], -1)
    child = np.flatnonzero(new_parents >= 0)
    edges = np.sort(np.stack([new_parents[child], child], axis=1), axis=1).reshape(-1, 2)
    names = tuple(skeleton.names[i] for i in keep)
    w = normalize_weights(weights[:, keep])
    source = getattr(rig.model, "source", "") or ""
    reduced = Skeleton(
        positions=read_only(np.asarray(skeleton.positions, dtype=np.float64)[keep]),
        parents=read_only(new_parents.astype(np.int64)),
        names=names,
        surface_distance=read_only(np.asarray(skeleton.surface_distance, dtype=np.float64)[keep]),
        force=read_only(np.asarray(skeleton.force, dtype=np.float64)[keep]),
        edges=read_only(edges.astype(np.int64)),
    )
    return Reference(
        name=name or os.path.basename(source).split(".")[0],
        model_path=model_path or source,
        skeleton=reduced,
        weights=read_only(w),
        names=names,
        joint_index=read_only(keep.astype(np.int64)),
    )


def _default_mesh(path: str):
    """RigNet's layout: the mesh of ``NAME_rig.txt`` is ``NAME.obj`` beside it."""
    if path.endswith("_rig.txt"):
        candidate = path[: -len("_rig.txt")] + ".obj"
        if os.path.isfile(candidate):
            return candidate
    return None


def read_rig_file(path, *, mesh=None):
    """Read a rig from a file: a skinned ``.glb`` or RigNet rig text with its mesh.

    Parameters
    ----------
    path : str or os.PathLike
        ``.glb`` (:func:`forcerig.export.gltf.read_glb`) or RigNet ``.txt``
        (:func:`forcerig.export.rignet.read_rignet`).
    mesh : Model or path, optional
        The mesh of a RigNet file (which holds none), its ``skin`` lines indexing the mesh's
        vertices in file order; default ``NAME.obj`` beside ``NAME_rig.txt``.

    Returns
    -------
    Rig

    Raises
    ------
    InputError
        Unknown suffix, unreadable file, a RigNet file without a mesh, or skin lines that do not
        fit the mesh's vertices.
    """
    from .errors import InputError

    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".glb":
        from .export.gltf import read_glb

        return read_glb(path)
    if suffix == ".txt":
        from .export.rignet import read_rignet
        from .model import load
        from .pipeline import Rig

        mesh = mesh if mesh is not None else _default_mesh(path)
        if mesh is None:
            raise InputError("a RigNet rig file holds no mesh: give the mesh too", path)
        model = load(mesh)
        skeleton, binding = read_rignet(path)
        if len(binding.joints) != len(model.input_vertices):
            raise InputError(f"has skin weights for {len(binding.joints)} vertices but the mesh "
                             f"has {len(model.input_vertices)}", path)
        return Rig(model=model, skeleton=skeleton, binding=binding)
    raise InputError(f"cannot read a rig from a {suffix or 'suffix-less'} file; use .glb or "
                     "RigNet .txt", path)


def read_reference_file(path, *, mesh=None):
    """Read a reference rig: a shared-data triple, a skinned ``.glb`` or RigNet rig text.

    Parameters
    ----------
    path : str or os.PathLike
        ``NAME.joints.json`` (or ``NAME.bind.obj`` / ``NAME.skin.npz``) of a folder laid out
        like the shared rigged data, a skinned ``.glb`` (:func:`read_reference_glb`), or a
        RigNet ``.txt``.
    mesh : Model or path, optional
        The mesh of a RigNet rig file.

    Returns
    -------
    reference : Reference
        Deforming joints only (:func:`reference_from_rig`).
    model : Model
        The mesh, vertices in the order of ``reference.weights``' rows.
    """
    from .model import load
    from .reference import JOINTS_SUFFIX, MESH_SUFFIX, SKIN_SUFFIX, read_reference

    path = os.fspath(path)
    for suffix in (JOINTS_SUFFIX, MESH_SUFFIX, SKIN_SUFFIX):
        if path.endswith(suffix):
            reference = read_reference(os.path.dirname(path) or ".",
                                       os.path.basename(path)[: -len(suffix)])
            return reference, load(reference.model_path)
    if path.lower().endswith(".glb"):
        return read_reference_glb(path)
    rig = read_rig_file(path, mesh=mesh)
    return reference_from_rig(rig, model_path=path), rig.model


def evaluate_files(predicted_path, reference_path, *, mesh=None, **options) -> dict:
    """Compare a rig file with a reference rig file of the same mesh.

    Parameters
    ----------
    predicted_path : str
        Our rig: ``.glb``, RigNet ``.txt`` (its mesh: ``mesh``, or ``NAME.obj`` beside
        ``NAME_rig.txt``), or a skeleton ``.json`` (skeleton metrics only).
    reference_path : str
        The reference: a shared-data ``NAME.joints.json``, a ``.glb`` or RigNet ``.txt``.
    mesh : str or Model, optional
        The mesh both belong to; default the reference's.
    **options
        Passed to :func:`evaluate_rig` (``tolerance``, ``n_poses``, ``max_angle``, ``seed``).

    Returns
    -------
    dict
        :func:`evaluate_rig`'s metrics. The skinning metrics are there when the predicted rig
        is bound to the reference's own skeleton (e.g. made by ``forcerig bind --skeleton``).
    """
    from .model import load

    model = load(mesh) if mesh is not None else None
    reference, reference_model = read_reference_file(reference_path, mesh=model)
    model = model or reference_model
    if os.fspath(predicted_path).lower().endswith(".json"):
        from .export.skeleton_json import read_skeleton_json

        return evaluate_rig(read_skeleton_json(predicted_path), reference, model, **options)
    predicted = read_rig_file(predicted_path, mesh=model)
    skin = _skin_on_reference(predicted.skeleton, predicted.binding, reference)
    return evaluate_rig(predicted.skeleton, reference, model, skin=skin, **options)


# --------------------------------------------------------------------------------------------
# A whole data set
# --------------------------------------------------------------------------------------------

#: Quality goals on artists' rigs: (description, statistic, metric, test).
TARGETS = (
    ("median CD-J2J <= 0.035", "median", "cd_j2j", lambda v: v <= 0.035),
    ("median CD-B2B <= 0.018", "median", "cd_b2b", lambda v: v <= 0.018),
    ("no model CD-J2J above 0.08", "max", "cd_j2j", lambda v: v <= 0.08),
    ("median joint precision >= 0.6", "median", "joint_precision", lambda v: v >= 0.6),
    ("median joint recall >= 0.65", "median", "joint_recall", lambda v: v >= 0.65),
    ("median joint ratio in [0.7, 1.4]", "median", "joint_ratio", lambda v: 0.7 <= v <= 1.4),
    ("no model joint ratio above 2.5", "max", "joint_ratio", lambda v: v <= 2.5),
    ("median skin L1 <= 0.55", "median", "skin_l1", lambda v: v <= 0.55),
)

#: The paper's binding (§3.4): smooth weights from straight-line distances to the joints.
PAPER_BINDING = "smooth"


def _statistics(rows: dict) -> dict:
    good = [r for r in rows.values() if "error" not in r]
    keys = [k for k in list(METRICS) + ["skin_l1_paper", "seconds"]
            if good and all(k in r for r in good)]
    out = {}
    for name, fn in (("mean", np.mean), ("median", np.median), ("max", np.max)):
        out[name] = {k: float(fn([r[k] for r in good])) for k in keys}
    return out


def _targets(stats: dict, rows: dict) -> list:
    out = []
    for text, statistic, key, test in TARGETS:
        value = stats.get(statistic, {}).get(key)
        out.append({"target": text, "value": value,
                    "met": None if value is None else bool(test(value))})
    good = [r for r in rows.values() if "skin_l1" in r and "skin_l1_paper" in r]
    if good:
        better = sum(r["skin_l1"] < r["skin_l1_paper"] for r in good)
        out.append({"target": "skin L1 below the paper's binding on most models",
                    "value": f"{better} of {len(good)}", "met": better > len(good) / 2})
    return out


_COLUMNS = (
    ("n_joints", "joints", "d"), ("n_joints_reference", "artist", "d"),
    ("joint_ratio", "ratio", ".2f"), ("cd_j2j", "CD-J2J", ".4f"), ("cd_j2b", "CD-J2B", ".4f"),
    ("cd_b2b", "CD-B2B", ".4f"), ("joint_precision", "prec.", ".2f"),
    ("joint_recall", "recall", ".2f"), ("joint_iou", "IoU", ".2f"),
    ("joint_precision_1to1", "P 1:1", ".2f"), ("joint_recall_1to1", "R 1:1", ".2f"),
    ("skin_l1", "skin L1", ".3f"), ("skin_l1_paper", "L1 paper", ".3f"),
    ("skin_precision", "skin P", ".2f"), ("skin_recall", "skin R", ".2f"),
    ("deform_mean", "deform", ".4f"), ("deform_max", "deform max", ".4f"),
    ("seconds", "s", ".1f"),
)


def _cell(value, fmt):
    if value is None:
        return "–"
    if fmt == "d":
        return str(int(value)) if float(value).is_integer() else f"{value:.1f}"
    return format(value, fmt)


def _effective_line(options) -> str:
    if not options:
        return ""
    keys = ("method", "binding", "joints_per_vertex", "voxel_size", "n_rays", "directions",
            "backend")
    shown = ", ".join(f"`{k}={options[k]}`" for k in keys if k in options)
    return f" In effect: {shown}." if shown else ""


def format_report(report: dict) -> str:
    """The Markdown of a :func:`evaluate_dataset` report: a row per model, mean and median.

    Parameters
    ----------
    report : dict
        As returned by :func:`evaluate_dataset` (or read back from ``report.json``).

    Returns
    -------
    str
    """
    rows = report["models"]
    columns = [c for c in _COLUMNS if any(c[0] in r for r in rows.values())]
    lines = [
        "# forcerig against artists' rigs",
        "",
        f"Data: `{report['dataset']}` ({len(rows)} models). Options: "
        + (", ".join(f"`{k}={v}`" for k, v in report["options"].items()) or "defaults") + "."
        + _effective_line(report.get("rig_options")),
        "",
        "Distances are divided by the longest side of the mesh's bounding box. A joint matches "
        "within " + ("" if report.get("tolerance_factor", 1.0) == 1.0
                     else f"{report['tolerance_factor']:g} times ")
        + "the local shape diameter at the artist's joint (twice the median ray distance "
        f"to the surface over {SHAPE_DIAMETER_RAYS} directions); *prec.* and *recall* count "
        "every joint within it, *IoU* (and *P 1:1*, *R 1:1*) the pairs of a one-to-one "
        "matching. Skinning metrics bind our "
        "weights to the artist's skeleton; *L1 paper* is the paper's straight-line binding "
        f"(`{PAPER_BINDING}`) there; influences count above {INFLUENCE_THRESHOLD:g}; *deform* is "
        f"the mean (and max) vertex distance over {report.get('n_poses', DEFAULT_N_POSES)} "
        f"random poses (each joint up to {report.get('max_angle', DEFAULT_MAX_ANGLE):g} degrees, "
        "seeded) between linear blend skinning with our weights and with the artist's.",
        "",
        "| model | " + " | ".join(c[1] for c in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for name, row in rows.items():
        if "error" in row:
            lines.append(f"| {name} | failed: {row['error']} |" + " |" * (len(columns) - 1))
            continue
        lines.append(f"| {name} | " + " | ".join(_cell(row.get(k), f) for k, _, f in columns) + " |")
    for statistic in ("mean", "median"):
        values = report["statistics"].get(statistic, {})
        cells = [_cell(values.get(k), ".2f" if f == "d" else f) for k, _, f in columns]
        lines.append(f"| **{statistic}** | " + " | ".join(cells) + " |")
    lines += ["", "## Quality goals", "",
              "What forcerig aims for on artists' rigs (distances as above):", ""]
    for target in report.get("targets", []):
        value = target["value"]
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        mark = {True: "met", False: "**not met**", None: "not measured"}[target["met"]]
        lines.append(f"- {target['target']}: {shown} — {mark}")
    if any(r.get("picture") for r in rows.values()):
        lines += ["", "## Pictures", "",
                  "Ours in red, the artist's in blue, over the mesh from the front and the side.",
                  ""]
        lines += [f"- [{name}]({row['picture']})" for name, row in rows.items()
                  if row.get("picture")]
    return "\n".join(lines) + "\n"


def _as_given(directory: str) -> str:
    """The data folder as the report names it: relative to the current folder when inside it,
    so that a report never holds an absolute folder of the machine that made it."""
    if os.path.isabs(directory):
        relative = os.path.relpath(directory)
        if not relative.startswith(os.pardir):
            return relative
    return directory


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def _options_dict(options) -> dict:
    import dataclasses

    if dataclasses.is_dataclass(options):
        return json.loads(json.dumps(dataclasses.asdict(options), default=str))
    return {}


def evaluate_dataset(directory, output_dir, *, names=None, progress=None, rig_function=None,
                     pictures: bool = True, baseline_binding: str | None = PAPER_BINDING,
                     tolerance_factor: float = 1.0, n_poses: int = DEFAULT_N_POSES,
                     max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0,
                     **rig_options) -> dict:
    """Rig every model of a folder of artist rigs and measure each against its artist's rig.

    For every model ``NAME`` of ``directory`` (laid out like the shared rigged data, see
    :mod:`forcerig.reference`): the mesh ``NAME.bind.obj`` is rigged with
    ``forcerig.rig(mesh, **rig_options)``; its skeleton is compared with the artist's deforming
    joints (:func:`evaluate_skeleton`); the rig's binding method is run again on the artist's
    skeleton (:func:`forcerig.skinning.bind`) and compared with the artist's weights
    (:func:`evaluate_skinning`), as is the paper's binding (``baseline_binding``) for
    comparison. Writes to ``output_dir``:

    ``report.md``
        One row per model, then the mean and the median, and the quality goals.
    ``report.json``
        The same numbers, with the options.
    ``NAME.png``
        Our skeleton (red) and the artist's (blue) over the mesh from the front and the side.

    A model whose rigging fails is reported with its error and left out of the statistics.

    Parameters
    ----------
    directory : str or os.PathLike
    output_dir : str or os.PathLike
        Created if missing.
    names : sequence of str, optional
        Models to run; default all (:func:`forcerig.reference.list_references`).
    progress : callable, optional
        ``progress(name, done, total)``: ``(NAME, 0, 1)`` before a model, ``(NAME, 1, 1)`` after.
    rig_function : callable, optional
        ``rig_function(model, **rig_options) -> Rig``; default :func:`forcerig.rig`. Another
        rigger can be measured the same way.
    pictures : bool
        Write the pictures.
    baseline_binding : str or None
        Binding also run on the artist skeleton for the ``skin_l1_paper`` column.
    tolerance_factor : float
        Multiplies the joint matching tolerance (see :func:`evaluate_skeleton`).
    n_poses, max_angle, seed
        Random poses of the deformation error.
    **rig_options
        Options of :func:`forcerig.rig` (``voxel_size``, ``method``, ``binding``, ...).

    Returns
    -------
    dict
        What ``report.json`` holds: ``dataset``, ``options``, ``models`` (name to metrics,
        ``seconds`` of rigging, ``picture``; or ``error``), ``statistics`` (``mean``,
        ``median``, ``max``), ``targets``.
    """
    import time

    from .errors import ForcerigError
    from .model import load
    from .reference import list_references, read_reference
    from .skinning import bind

    if rig_function is None:
        import functools

        from .pipeline import rig

        # A one-joint rig is measured like any other (it scores what it is worth), not left
        # out of the statistics as a failure.
        rig_function = functools.partial(rig, allow_single_joint=True)
    directory = os.fspath(directory)
    output_dir = os.fspath(output_dir)
    os.makedirs(output_dir, exist_ok=True)
    names = list(names) if names is not None else list_references(directory)
    report_progress = progress or (lambda stage, done, total: None)
    rows: dict = {}
    effective = None
    for name in names:
        report_progress(name, 0, 1)
        try:
            reference = read_reference(directory, name)
            model = load(reference.model_path)
            clock = time.perf_counter()
            result = rig_function(model, **rig_options)
            seconds = time.perf_counter() - clock
            options = getattr(result, "options", None)
            if effective is None and options is not None:
                effective = _options_dict(options)
            field = getattr(result, "field", None)
            grid = getattr(field, "grid", None) if getattr(field, "model", None) is model else None
            kwargs = {}
            if options is not None:
                kwargs = {"method": options.binding, "joints_per_vertex": options.joints_per_vertex}
                if grid is None:
                    kwargs["voxel_size"] = options.voxel_size
            ours_on_artist = bind(model, reference.skeleton, grid=grid, **kwargs)
            mesh = (np.asarray(model.input_vertices), np.asarray(model.input_faces))
            row = evaluate_rig(result, reference, mesh, skin=ours_on_artist, n_poses=n_poses,
                               max_angle=max_angle, seed=seed, tolerance_factor=tolerance_factor)
            if baseline_binding:
                paper = bind(model, reference.skeleton, method=baseline_binding,
                             joints_per_vertex=kwargs.get("joints_per_vertex", 4))
                row["skin_l1_paper"] = skin_l1(paper.dense(reference.n_joints), reference.weights)
            row["seconds"] = seconds
            if pictures:
                from .render import render_rig

                picture = f"{name}.png"
                render_rig(os.path.join(output_dir, picture), *mesh,
                           skeletons=[(reference.skeleton, "tab:blue", "artist"),
                                      (result.skeleton, "tab:red", "forcerig")],
                           views=("front", "side"), title=name)
                row["picture"] = picture
        except (ForcerigError, ValueError, MemoryError) as exc:
            row = {"error": f"{type(exc).__name__}: {exc}"}
        rows[name] = row
        report_progress(name, 1, 1)

    statistics = _statistics(rows)
    report = {
        "dataset": _as_given(directory),
        "options": {k: v for k, v in sorted(rig_options.items())},
        "rig_options": effective,
        "tolerance_factor": tolerance_factor,
        "n_poses": n_poses,
        "max_angle": max_angle,
        "seed": seed,
        "models": rows,
        "statistics": statistics,
        "targets": _targets(statistics, rows),
    }
    from .export.atomic import atomic_write_text

    atomic_write_text(os.path.join(output_dir, "report.json"),
                      json.dumps(report, indent=1, default=_json_default) + "\n")
    atomic_write_text(os.path.join(output_dir, "report.md"), format_report(report))
    return report


def summary_text(report: dict) -> str:
    """A few lines for a terminal: medians and the quality goals met, from a dataset report."""
    median = report["statistics"].get("median", {})
    shown = ", ".join(f"{METRICS.get(k, k)} {median[k]:.3f}" for k in
                      ("cd_j2j", "cd_b2b", "joint_precision", "joint_recall", "joint_ratio",
                       "skin_l1") if k in median)
    met = [t for t in report["targets"] if t["met"] is not None]
    failed = [n for n, r in report["models"].items() if "error" in r]
    lines = [f"models:    {len(report['models'])}" + (f" ({len(failed)} failed: "
                                                      f"{', '.join(failed)})" if failed else ""),
             f"median:    {shown}",
             f"goals:     {sum(t['met'] for t in met)} of {len(met)} quality goals met "
             "(listed under 'Quality goals' in report.md)"]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Artists' skinned glTF binaries
# --------------------------------------------------------------------------------------------

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
               5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _glb_chunks(path: str):
    import struct

    from .errors import InputError

    with open(path, "rb") as handle:
        data = handle.read()
    if len(data) < 20 or data[:4] != b"glTF" or struct.unpack("<I", data[4:8])[0] != 2:
        raise InputError("not a glTF 2.0 binary (.glb) file", path)
    document, blob, offset = None, b"", 12
    while offset + 8 <= len(data):
        length, kind = struct.unpack("<II", data[offset:offset + 8])
        chunk = data[offset + 8:offset + 8 + length]
        if kind == 0x4E4F534A and document is None:
            document = json.loads(chunk.decode("utf-8"))
        elif kind == 0x004E4942 and not blob:
            blob = chunk
        offset += 8 + length
    if document is None:
        raise InputError("has no JSON chunk", path)
    return document, blob


def _accessor(document: dict, blob: bytes, index: int) -> np.ndarray:
    """An accessor as float64 ``(count, width)`` (normalised integers scaled to [0, 1])."""
    accessor = document["accessors"][index]
    if "sparse" in accessor:
        raise ValueError("sparse accessors are not supported")
    dtype = np.dtype(_COMPONENTS[accessor["componentType"]])
    width = _WIDTH[accessor["type"]]
    count = accessor["count"]
    view = document["bufferViews"][accessor["bufferView"]]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    stride = view.get("byteStride") or dtype.itemsize * width
    raw = np.frombuffer(blob, dtype=np.uint8, count=stride * (count - 1) + dtype.itemsize * width,
                        offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, dtype.itemsize * width),
                                           strides=(stride, 1))
    values = np.ascontiguousarray(rows).view(dtype).reshape(count, width).astype(np.float64)
    if accessor.get("normalized") and dtype.kind in "iu":
        values /= float(np.iinfo(dtype).max)
    return values


def _node_local(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    s = np.array(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    out = np.eye(4)
    out[:3, :3] = r * s[None, :]
    out[:3, 3] = t
    return out


def read_reference_glb(path, *, pose: str = "bind"):
    """An artist's rig from a skinned glTF binary, in its bind pose or the scene's rest pose.

    Unlike :func:`forcerig.export.gltf.read_glb` (made for our own files) this takes what
    artists' files hold: several skinned meshes, skins sharing joints, joints forming a forest,
    helper and IK joints, and mesh nodes turned into place (FBX conversions). Joints are
    parented to their nearest joint ancestor, and only joints carrying weight are kept
    (:func:`reference_from_rig`). Mesh and joints are put in the frame the scene is displayed
    in:

    ``bind``
        Each skinned mesh as it is bound, placed by its node: vertices ``M v`` and joints at
        the translation of ``M IBM_k^-1`` (``M`` the mesh node's global transform, ``IBM_k``
        the joint's inverse bind matrix; the first skin naming a joint places it).
    ``rest``
        The scene's rest pose: vertices deformed by linear blend skinning,
        ``sum_k w_k G_k IBM_k v`` (``G_k`` the joint's global transform), joints at the
        translation of ``G_k``. For files whose inverse bind matrices do not fit their
        skeleton.

    The two agree when the rest pose is the bind pose.

    Parameters
    ----------
    path : str or os.PathLike
    pose : {"bind", "rest"}

    Returns
    -------
    reference : Reference
    model : Model
        The rest-pose mesh, vertices in the order of ``reference.weights``' rows: every
        skinned primitive's, in node then primitive order.

    Raises
    ------
    InputError
        Not a glTF binary, no skinned mesh, or a malformed file.
    """
    from .errors import InputError
    from .model import load
    from .pipeline import Rig
    from .skeleton import Skeleton
    from .skinning import Binding

    source = os.fspath(path)
    if pose not in ("bind", "rest"):
        raise ValueError(f"pose must be 'bind' or 'rest', got {pose!r}")
    if not os.path.isfile(source):
        raise InputError("no such file", source)
    try:
        document, blob = _glb_chunks(source)
        nodes = document.get("nodes", [])
        parent_of = np.full(len(nodes), -1, dtype=np.int64)
        for i, node in enumerate(nodes):
            for child in node.get("children", []):
                parent_of[child] = i
        local = [_node_local(node) for node in nodes]
        world: list = [None] * len(nodes)

        def global_of(i):
            if world[i] is None:
                p = parent_of[i]
                world[i] = local[i] if p < 0 else global_of(p) @ local[i]
            return world[i]

        skinned = [i for i, n in enumerate(nodes) if "mesh" in n and "skin" in n]
        if not skinned:
            raise InputError("has no skinned mesh (no node with both a mesh and a skin)", source)
        joint_nodes: list[int] = []
        slot_of: dict[int, int] = {}
        for i in skinned:
            for j in document["skins"][nodes[i]["skin"]]["joints"]:
                if j not in slot_of:
                    slot_of[j] = len(joint_nodes)
                    joint_nodes.append(j)
        vertices, faces, rows, offset = [], [], [], 0
        placed: dict[int, np.ndarray] = {}
        for i in skinned:
            skin = document["skins"][nodes[i]["skin"]]
            n_skin = len(skin["joints"])
            if "inverseBindMatrices" in skin:
                ibm = _accessor(document, blob, skin["inverseBindMatrices"])
                ibm = ibm.reshape(n_skin, 4, 4).transpose(0, 2, 1)
            else:
                ibm = np.broadcast_to(np.eye(4), (n_skin, 4, 4))
            skinning = np.stack([global_of(j) for j in skin["joints"]]) @ ibm
            mesh_world = global_of(i)
            for j, matrix in zip(skin["joints"], ibm):
                placed.setdefault(slot_of[j], (mesh_world @ np.linalg.inv(matrix))[:3, 3])
            to_slot = np.array([slot_of[j] for j in skin["joints"]], dtype=np.int64)
            for primitive in document["meshes"][nodes[i]["mesh"]]["primitives"]:
                if primitive.get("mode", 4) != 4:
                    continue
                attributes = primitive["attributes"]
                position = _accessor(document, blob, attributes["POSITION"])
                index = (_accessor(document, blob, primitive["indices"]).astype(np.int64).ravel()
                         if "indices" in primitive else np.arange(len(position)))
                sets = []
                s = 0
                while f"JOINTS_{s}" in attributes:
                    sets.append((_accessor(document, blob, attributes[f"JOINTS_{s}"]),
                                 _accessor(document, blob, attributes[f"WEIGHTS_{s}"])))
                    s += 1
                if not sets:
                    continue
                joints = np.concatenate([j for j, _ in sets], axis=1).astype(np.int64)
                weights = np.concatenate([w for _, w in sets], axis=1)
                weights = np.where(weights > 0, weights, 0.0)
                dense = np.zeros((len(position), len(joint_nodes)))
                r = np.repeat(np.arange(len(position)), joints.shape[1])
                np.add.at(dense, (r, to_slot[joints.ravel()]), weights.ravel())
                homogeneous = np.concatenate([position, np.ones((len(position), 1))], axis=1)
                if pose == "rest":
                    total = weights.sum(axis=1, keepdims=True)
                    w = np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)
                    blend = np.einsum("vk,vkab->vab", w, skinning[joints])
                    vertices.append(np.einsum("vab,vb->va", blend, homogeneous)[:, :3])
                else:
                    vertices.append((homogeneous @ mesh_world.T)[:, :3])
                faces.append(index.reshape(-1, 3) + offset)
                rows.append(dense)
                offset += len(position)
        if not vertices:
            raise InputError("has no skinned triangles with JOINTS_0/WEIGHTS_0", source)
        if pose == "rest":
            positions = np.stack([global_of(j)[:3, 3] for j in joint_nodes])
        else:
            positions = np.stack([placed[k] for k in range(len(joint_nodes))])
        parents = np.full(len(joint_nodes), -1, dtype=np.int64)
        for k, j in enumerate(joint_nodes):
            p = parent_of[j]
            while p >= 0 and p not in slot_of:
                p = parent_of[p]
            if p >= 0:
                parents[k] = slot_of[int(p)]
        names = tuple(nodes[j].get("name") or f"joint_{k}" for k, j in enumerate(joint_nodes))
    except InputError:
        raise
    except (KeyError, IndexError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise InputError(f"malformed glTF ({type(exc).__name__}: {exc})", source) from None

    dense = np.concatenate(rows)
    n = len(joint_nodes)
    order = _depth_order(parents)
    new_index = np.empty(n, dtype=np.int64)
    new_index[order] = np.arange(n)
    parents = np.where(parents[order] >= 0, new_index[np.maximum(parents[order], 0)], -1)
    child = np.flatnonzero(parents >= 0)
    skeleton = Skeleton(positions=positions[order], parents=parents,
                        names=tuple(names[k] for k in order),
                        surface_distance=np.full(n, np.nan), force=np.full(n, np.nan),
                        edges=np.sort(np.stack([parents[child], child], axis=1), axis=1))
    model = load((np.concatenate(vertices), np.concatenate(faces)), source=source)
    dense = dense[:, order]
    binding = Binding(np.tile(np.arange(n), (len(dense), 1)), normalize_weights(dense), "gltf")
    rig = Rig(model=model, skeleton=skeleton, binding=binding)
    name = os.path.basename(source).rsplit(".", 1)[0]
    return reference_from_rig(rig, name=name, model_path=source), model


def format_comparison(reports: dict) -> str:
    """A Markdown table of the medians (and worst cases) of several dataset reports.

    Parameters
    ----------
    reports : dict of str to dict
        Label (e.g. ``"paper"``, ``"forcerig"``) to a :func:`evaluate_dataset` report.

    Returns
    -------
    str
        One row per metric, one column per report, then the targets each meets.
    """
    labels = list(reports)
    names = {**METRICS, "skin_l1_paper": "skin L1, paper's binding"}
    rows = [("median", k, names.get(k, k)) for k in
            ("cd_j2j", "cd_j2b", "cd_b2b", "joint_precision", "joint_recall", "joint_iou",
             "joint_precision_1to1", "joint_recall_1to1", "joint_ratio", "skin_l1",
             "skin_l1_paper", "skin_precision", "skin_recall", "deform_mean", "deform_max")]
    rows += [("max", "cd_j2j", "CD-J2J (worst model)"),
             ("max", "joint_ratio", "joint ratio (worst model)")]
    lines = ["| median over models | " + " | ".join(labels) + " |",
             "|---|" + "---:|" * len(labels)]
    for statistic, key, text in rows:
        cells = []
        for label in labels:
            value = reports[label]["statistics"].get(statistic, {}).get(key)
            cells.append("–" if value is None else f"{value:.4f}" if "cd_" in key
                         or "deform" in key else f"{value:.3f}")
        if any(c != "–" for c in cells):
            lines.append(f"| {text} | " + " | ".join(cells) + " |")
    met = []
    for label in labels:
        targets = [t for t in reports[label].get("targets", []) if t["met"] is not None]
        met.append(f"{sum(t['met'] for t in targets)} of {len(targets)}")
    lines.append("| targets met | " + " | ".join(met) + " |")
    return "\n".join(lines) + "\n"
