"""Skeleton metrics: Chamfer distances between joints and bones (CD-J2J, CD-J2B, CD-B2B),
joint precision and recall within the local shape diameter, and the IoU of a joint matching."""

from __future__ import annotations

import numpy as np

from ..core.defaults import PAPER_BINDING  # noqa: F401  (the skinning metrics' baseline)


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


def scaled(value: float, scale: float | None) -> float:
    """``value`` divided by ``scale`` (the mesh's longest box side), or as is without one."""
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
    return scaled(value, scale)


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
    return scaled(point_segment_distances(a, starts, ends).mean(), scale)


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
    return scaled(value, scale)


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
    return scaled(value, scale)


def local_shape_diameter(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, *,
                         n_rays: int = SHAPE_DIAMETER_RAYS, scene=None) -> np.ndarray:
    """The local shape diameter at each point: twice the median distance to the surface.

    ``n_rays`` rays in evenly spread directions (a spherical Fibonacci lattice,
    :func:`forcerig.field.directions.sphere_directions`) are cast from the point; the diameter is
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
        A scene from :func:`forcerig.field.rays.build_scene` over the same mesh, to reuse.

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
    from ..field.directions import sphere_directions

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    vertices = np.asarray(vertices, dtype=np.float64)
    if scene is None:
        from ..field.rays import build_scene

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


def pair_distances(predicted: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``(p, r)`` distances between every predicted and every reference joint."""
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
        With ``surface_distance (jr,)`` in the mesh's units (a :class:`forcerig.io.reference.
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
    d = pair_distances(predicted, reference)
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

    d = pair_distances(predicted, reference)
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
