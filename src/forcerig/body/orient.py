"""Orientation: which way is up and which way the model faces, from the shape and its curve
skeleton (issue "Know the body", item 1), not from a file convention.

Animals, people and most made things are mirror-symmetric about a plane that holds both
their up and their facing, so the mirror plane is found first (:func:`mirror_normal`: surface
samples reflected across candidate planes, the plane whose image lies nearest the surface).
Up and front are then the plane's two axes (the coordinate axes in it when the plane is a
coordinate plane, otherwise the principal axes of the surface in it), told apart and signed by
what stands on the floor:

* the curve skeleton's limb ends (leaves) gather at the bottom (feet, paws) and not at the
  top (one head);
* the volume sits higher than the middle of the height (a body carried on thin legs), and the
  surface lower than the volume (legs, fins and tails are all surface);
* the front is where the body carries its volume ahead of its surface (a thin tail and tail
  fin behind, a head in front) and, for an upright body, where the toes point.

The result names the nearest signed axis as well (``"+Y"``); ``up`` and ``front`` may be given
to override either (the other is then found across it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OptionError

#: The six signed axes, by name.
AXES = {"+X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0), "+Y": (0.0, 1.0, 0.0),
        "-Y": (0.0, -1.0, 0.0), "+Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0)}
#: What ``up`` and ``front`` accept: ``auto`` or a signed axis.
AXIS_CHOICES = ("auto",) + tuple(AXES)

#: Surface samples of the orientation, and how many of them are reflected per candidate plane.
SAMPLES = 1500
MIRROR_QUERIES = 200
#: A mirror normal within this many degrees of a coordinate axis is taken to be that axis (files
#: are modelled along their axes).
SNAP_DEGREES = 8.0
#: The steps by which the best candidate normal is turned to refine it, in degrees.
REFINE_DEGREES = (6.0, 2.0)
#: A limb end counts as touching the floor (or the ceiling) within this fraction of the height,
#: and as off the mirror plane (a foot, not a head or tail) beyond this fraction of the width.
FLOOR_BAND = 0.12
OFF_PLANE = 0.08
#: Feet on the floor, more than on the ceiling, that make the floor.
MIN_FEET = 2
#: The soles: the lowest fraction of the height (the shins are 2-5 times as high).
SOLE_BAND = 0.04
#: A body whose height exceeds its depth this many times stands upright.
UPRIGHT = 1.3
#: Each front cue's typical size, for the confidence.
FRONT_SCALE = {"toes": 0.1, "lean": 0.03, "ahead": 0.02}


@dataclass(frozen=True, eq=False)
class Orientation:
    """Up and front of a model.

    Attributes
    ----------
    up : (3,) float64
        Unit vector, up in the input's frame.
    front : (3,) float64
        Unit vector orthogonal to ``up``: where the model faces. Its left is ``cross(up, front)``.
    up_axis, front_axis : str
        The signed axes nearest to ``up`` and ``front`` (``"+Y"``, ``"-Z"``, ...).
    side : (3,) float64
        The normal of the mirror plane (``cross(up, front)``, the model's left).
    symmetry : float
        How mirror-symmetric the surface is about that plane, in [0, 1] (1: exactly).
    confidence : float
        In [0, 1]: how clearly the cues picked up and front (1 when both were given).
    """

    up: np.ndarray
    front: np.ndarray
    up_axis: str
    front_axis: str
    side: np.ndarray
    symmetry: float
    confidence: float


def nearest_axis(vector) -> str:
    """The signed axis (``"+X"`` ... ``"-Z"``) nearest to a vector."""
    v = np.asarray(vector, dtype=np.float64).reshape(3)
    k = int(np.argmax(np.abs(v)))
    return ("+" if v[k] >= 0 else "-") + "XYZ"[k]


def parse_axis(value, option: str):
    """``None`` for ``auto``, else the unit vector of a signed axis name (``"+Y"``, ``"-z"``,
    ``"y"`` meaning ``+Y``).

    Raises
    ------
    OptionError
        Naming ``option``, for anything else.
    """
    if value is None or (isinstance(value, str) and value.strip().lower() == "auto"):
        return None
    if isinstance(value, str):
        text = value.strip().upper()
        if len(text) == 1:
            text = "+" + text
        if text in AXES:
            return np.array(AXES[text])
    raise OptionError(f"{option} must be auto or one of {', '.join(AXES)}, got {value!r}",
                      option=option, problem=f"must be auto or one of {', '.join(AXES)}, "
                                             f"got {value!r}")


def surface_samples(vertices, faces, count: int, rng) -> np.ndarray:
    """``(count, 3)`` points spread uniformly by area over the triangles (the vertices
    themselves when the mesh has no area).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    count : int
    rng : numpy.random.Generator
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    corners = vertices[np.asarray(faces, dtype=np.int64)]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                          axis=1)
    if not len(area) or not np.isfinite(area).all() or area.sum() <= 0:
        return vertices
    pick = rng.choice(len(area), size=count, p=area / area.sum())
    r = rng.random((count, 2))
    s = np.sqrt(r[:, 0])
    weights = np.stack([1.0 - s, s * (1.0 - r[:, 1]), s * r[:, 1]], axis=1)
    return np.einsum("nk,nkd->nd", weights, corners[pick])


def mirror_error(tree, points: np.ndarray, normal: np.ndarray, offset: float = 0.0) -> float:
    """Median distance from ``points`` reflected across the plane ``x . normal = offset`` to
    the nearest point of ``tree`` (a ``cKDTree`` of the same surface): the median, so that a
    prop held in one hand (an axe, a shield) does not move the plane."""
    normal = np.asarray(normal, dtype=np.float64)
    mirrored = points - 2.0 * np.outer(points @ normal - offset, normal)
    return float(np.median(tree.query(mirrored)[0]))


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _perpendicular_pair(n):
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = _unit(np.cross(n, a))
    return e1, np.cross(n, e1)


def mirror_normal(points: np.ndarray, candidates, *, within=None, queries: int = MIRROR_QUERIES
                  ) -> tuple[np.ndarray, float]:
    """The normal of the plane through the centroid about which ``points`` are most nearly
    mirror-symmetric.

    The candidate normals are scored on ``queries`` of the points, the best refined by turning
    it by 8, 4, 2 and 1 degrees (about the two axes across it, or only about ``within`` when
    the normal must stay orthogonal to that vector).

    Parameters
    ----------
    points : (k, 3) float
        Surface samples.
    candidates : (c, 3) float
        Normals to try first.
    within : (3,) float, optional
        Keep the normal orthogonal to this vector (a known up axis).

    Returns
    -------
    normal : (3,) float64
    error : float
        :func:`mirror_error` over all points, relative to the points' RMS radius.
    """
    from scipy.spatial import cKDTree

    centred = points - points.mean(axis=0)
    scale = float(np.sqrt((centred ** 2).sum(axis=1).mean())) or 1.0
    tree = cKDTree(centred)
    few = centred[:queries]
    cands = [_unit(c) for c in np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
             if np.linalg.norm(c) > 0]
    scores = [mirror_error(tree, few, c) for c in cands]
    best = cands[int(np.argmin(scores))]
    score = float(min(scores))
    for degrees in REFINE_DEGREES:
        t = np.radians(degrees)
        axes = [_unit(within)] if within is not None else list(_perpendicular_pair(best))
        for _ in range(2):
            improved = False
            for axis in axes:
                for sign in (1.0, -1.0):
                    # Rodrigues: turn ``best`` about ``axis`` by ``sign * t``.
                    k = axis
                    turned = (best * np.cos(t) + np.cross(k, best) * np.sin(sign * t)
                              + k * (k @ best) * (1 - np.cos(t)))
                    turned = _unit(turned)
                    s = mirror_error(tree, few, turned)
                    if s < score - 1e-12:
                        best, score, improved = turned, s, True
            if not improved:
                break
    return best, mirror_error(tree, centred, best) / scale


def _leaves(parents: np.ndarray) -> np.ndarray:
    parents = np.asarray(parents, dtype=np.int64)
    degree = np.zeros(len(parents), dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    np.add.at(degree, child, 1)
    np.add.at(degree, parents[child], 1)
    return np.flatnonzero(degree == 1)


def _feet(ends, points, u, side) -> tuple[int, int]:
    """Limb ends off the mirror plane (feet come in pairs beside it; a head or a tail lies on
    it) within :data:`FLOOR_BAND` of the bottom and of the top along ``u``."""
    if not len(ends):
        return 0, 0
    h = points @ u
    low, high = float(h.min()), float(h.max())
    he = (ends @ u - low) / max(high - low, 1e-12)
    w = points @ side
    centre, width = float(np.median(w)), max(float(w.max() - w.min()), 1e-12)
    off = np.abs(ends @ side - centre) > OFF_PLANE * width
    return int((off & (he < FLOOR_BAND)).sum()), int((off & (he > 1.0 - FLOOR_BAND)).sum())


def up_score(points, volume, u) -> tuple[float, dict]:
    """How well ``u`` fits as the up of a model with no feet to stand on: the volume above the
    middle of the height and above the surface (``mass`` and ``lift``, fractions of the height).

    Returns
    -------
    score : float
    features : dict
    """
    h = points @ u
    low, high = float(h.min()), float(h.max())
    extent = max(high - low, 1e-12)
    hv = float((volume @ u).mean())
    mass = (hv - 0.5 * (low + high)) / extent
    lift = (hv - float(h.mean())) / extent
    return mass + lift, {"mass": mass, "lift": lift}


def front_features(points, volume, up, f) -> dict:
    """Cues that ``f`` is the facing of a model whose up is ``up`` (each a fraction of the
    model's depth along ``f``, positive for ``f``):

    ``toes``
        the soles (the lowest :data:`SOLE_BAND` of the height) reach ahead of the shins
        above them;
    ``lean``
        the upper half of the surface lies ahead (a head and neck, against a thin tail);
    ``ahead``
        the volume lies ahead of the surface (a head in front, thin tail and fins behind).
    """
    d = points @ f
    extent = max(float(d.max() - d.min()), 1e-12)
    h = points @ up
    hl, hh = float(h.min()), float(h.max())
    t = (h - hl) / max(hh - hl, 1e-12)
    sole, shin = t < SOLE_BAND, (t > 2 * SOLE_BAND) & (t < 5 * SOLE_BAND)
    toes = (float(d[sole].mean()) - float(d[shin].mean())) / extent \
        if sole.any() and shin.any() else 0.0
    upper = t > 0.5
    lean = (float(d[upper].mean()) - float(d.mean())) / extent if upper.any() else 0.0
    ahead = (float((volume @ f).mean()) - float(d.mean())) / extent
    return {"toes": toes, "lean": lean, "ahead": ahead}


def orient_points(points, volume, ends, *, up=None, front=None) -> Orientation:
    """:func:`orient` on arrays (unit vectors in any frame with uniform scale).

    Parameters
    ----------
    points : (k, 3) float
        Surface samples (:func:`surface_samples`).
    volume : (v, 3) float
        Interior points; the surface samples when None.
    ends : (e, 3) float
        The skeleton's limb ends (its leaves).
    up, front : (3,) float, optional
        Given directions (unit vectors); the other is found.

    Returns
    -------
    Orientation
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    volume = points if volume is None or len(volume) == 0 else \
        np.asarray(volume, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    if up is not None and front is not None:
        up, front = _unit(up), _unit(front)
        if abs(up @ front) > 1e-6:
            raise OptionError("up and front must be different axes, got "
                              f"{nearest_axis(up)} for both", option="front",
                              problem=f"must differ from up, got {nearest_axis(front)}")
        return _result(up, front, 1.0, 1.0)
    centred = points - points.mean(axis=0)
    cov = centred.T @ centred / max(len(centred), 1)
    _, pca = np.linalg.eigh(cov)
    pca = pca.T[::-1]  # rows: principal axes, longest first
    if up is not None:
        up = _unit(up)
        e1, e2 = _perpendicular_pair(up)
        cands = [e1, e2, _unit(e1 + e2), _unit(e1 - e2)]
        cands += [a - (a @ up) * up for a in np.eye(3) if np.linalg.norm(a - (a @ up) * up) > 0.5]
        normal, error = mirror_normal(points, cands, within=up)
    elif front is not None:
        front = _unit(front)
        e1, e2 = _perpendicular_pair(front)
        cands = [e1, e2, _unit(e1 + e2), _unit(e1 - e2)]
        cands += [a - (a @ front) * front for a in np.eye(3)
                  if np.linalg.norm(a - (a @ front) * front) > 0.5]
        normal, error = mirror_normal(points, cands, within=front)
    else:
        cands = list(np.eye(3)) + list(pca)
        normal, error = mirror_normal(points, cands)
    normal = _snap(normal)
    symmetry = float(np.clip(1.0 - 10.0 * error, 0.0, 1.0))
    # The plane's two axes: coordinate axes when it is a coordinate plane, else the surface's
    # principal axes within it.
    in_plane = centred - np.outer(centred @ normal, normal)
    _, axes = np.linalg.eigh(in_plane.T @ in_plane)
    a1 = _snap(_unit(axes[:, 2] - (axes[:, 2] @ normal) * normal))
    a2 = _unit(np.cross(normal, a1))
    if up is not None:
        ups = [up]
    elif front is not None:
        ups = [s * _unit(np.cross(front, normal)) for s in (1.0, -1.0)]
    else:
        ups = [a1, -a1, a2, -a2]
    best_up, up_margin, legged = _pick_up(points, volume, ends, normal, ups, a1, a2)
    if front is not None:
        best_front, front_margin = front, 1.0
    else:
        f = _unit(np.cross(normal, best_up))
        cues = front_features(points, volume, best_up, f)
        h, d = points @ best_up, points @ f
        upright = float(h.max() - h.min()) > UPRIGHT * float(d.max() - d.min())
        # Standing upright, the toes tell; on four legs, the raised head; with no legs, the
        # thick head against the thin tail.
        key = "toes" if (legged and upright) else "lean" if legged else "ahead"
        value = cues[key]
        best_front = f if value >= 0 else -f
        front_margin = abs(value) / FRONT_SCALE[key]
    confidence = float(np.tanh(up_margin) * np.tanh(front_margin))
    return _result(best_up, best_front, confidence, symmetry)


def _pick_up(points, volume, ends, normal, ups, a1, a2):
    """The up among ``ups``: the end the limb ends stand on (:func:`_feet`), else for a model
    with no feet the shorter of the plane's axes (a fish, a snake lie along the longer),
    signed by :func:`up_score`.

    Returns
    -------
    up : (3,) float64
    margin : float
        How clearly it won, in about [0, 3].
    legged : bool
        Whether feet decided it.
    """
    feet = [_feet(ends, points, u, normal) for u in ups]
    evidence = [f[0] - f[1] for f in feet]
    best = int(np.argmax(evidence))
    if evidence[best] >= MIN_FEET:
        rest = sorted(evidence, reverse=True)
        margin = (rest[0] - rest[1]) / 2.0 if len(rest) > 1 else 1.0
        return ups[best], max(margin, 0.5), True
    if len(ups) == 4:
        e1, e2 = (float(np.ptp(points @ a)) for a in (a1, a2))
        axis = a2 if e2 < e1 else a1
        ups = [axis, -axis]
    scores = [up_score(points, volume, u)[0] for u in ups]
    k = int(np.argmax(scores))
    margin = abs(scores[0] - scores[1]) / 0.05 if len(scores) > 1 else 1.0
    return ups[k], margin, False


def _snap(v):
    v = _unit(v)
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) >= np.cos(np.radians(SNAP_DEGREES)):
        out = np.zeros(3)
        out[k] = np.sign(v[k])
        return out
    return v


def _result(up, front, confidence, symmetry) -> Orientation:
    up = _unit(up)
    front = _unit(front - (front @ up) * up)
    side = np.cross(up, front)
    for v in (up, front, side):
        v[np.abs(v) < 1e-12] = 0.0
        v.setflags(write=False)
    return Orientation(up=up, front=front, up_axis=nearest_axis(up),
                       front_axis=nearest_axis(front), side=side, symmetry=float(symmetry),
                       confidence=float(np.clip(confidence, 0.0, 1.0)))


def limb_ends(positions, parents) -> np.ndarray:
    """``(e, 3)``: the skeleton's leaves (joints with one neighbour), its limb ends."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    return positions[_leaves(parents)] if len(positions) > 1 else positions[:0]


def orient(model, skeleton, *, interior=None, up="auto", front="auto") -> Orientation:
    """Find a model's up and facing from its shape and curve skeleton.

    Parameters
    ----------
    model : Model
        The mesh (:func:`forcerig.model.load`).
    skeleton : Skeleton
        Its curve skeleton (stages 7-13), in the input's coordinates.
    interior : (v, 3) float, optional
        Interior points in the unit cube (the voxel centres of the force field's grid): the
        volume. The surface stands in for it when not given.
    up, front : str or (3,) float
        ``auto`` or a signed axis (``+X`` ... ``-Z``) or a vector: given, it is kept and the
        other is found across it.

    Returns
    -------
    Orientation
        In the input's frame (the unit cube only scales and shifts it). Deterministic: the
        surface is sampled with a fixed seed.
    """
    up_v = up if not isinstance(up, str) else parse_axis(up, "up")
    front_v = front if not isinstance(front, str) else parse_axis(front, "front")
    points = surface_samples(model.vertices, model.faces, SAMPLES, np.random.default_rng(0))
    ends = model.to_unit(limb_ends(skeleton.positions, skeleton.parents))
    return orient_points(points, interior, ends, up=up_v, front=front_v)
