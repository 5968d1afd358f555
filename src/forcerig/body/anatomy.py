"""Joints where the anatomy puts them: each role of a body plan placed on its limb.

For each body plan, the limbs (:mod:`forcerig.body.limbs` finds their ends and medial paths)
carry roles: a humanoid's torso runs from where the legs meet (the crotch) to the top of the
head and carries ``hips``, ``spine``, ``chest``, ``upper_chest``, ``neck`` and ``head``; each
arm runs from where the two arms' paths meet (the upper chest) to the hand's end and carries
``shoulder``, ``upper_arm``, ``forearm`` and ``hand``; each leg runs from the crotch to the
foot's end and carries ``thigh``, ``shin``, ``foot`` and ``toe`` (a quadruped's torso runs
from its back legs' root to the head, its legs and tail alike; :func:`limb_roles`).

Each limb path has landmarks (:class:`LimbPath`): a sided limb where it enters the body (its
depth jumps: the armpit, the groin) and, for a leg, the ankle (where the path turns to run
along the ground); a torso where the front limbs join it and the neck (its narrowest place
above them). A role sits at its *landmark coordinate* (:func:`to_knots`: which stretch between
landmarks, and how far along it) and at the offset from that path point (in the body frame,
as a fraction of the body's size) that the artists' rigs put it at (:mod:`forcerig.body.tables`:
medians over the training rigs), so a chibi's short legs and a tall figure's long ones both
get their knees between hip and ankle. The elbow and knee go to the limb's bend instead when
it has one (:data:`BEND_DEGREES`). Joints thus leave the medial curve where the anatomy does:
the hip joints sit beside the crotch, not on it. A limb not found places its roles where the
training rigs put them in the body's box. On a mirror-symmetric mesh the right limbs are the
mirror images of the left ones, mirrored roles exact mirror images about the plane, central
roles on it; every joint is kept inside the body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .limbs import Interior, assign_ends, between, limb_ends, meeting, polyline_at, project, \
    smooth
from .roles import (SIDES, humanoid_structure, limbless_structure, mirror_role,
                    multilegged_structure, quadruped_structure, side_of, winged_structure)

#: Tail joints a quadruped or winged body gets when a tail is found.
N_TAIL = 3

#: Body joints of a limbless body.
N_LIMBLESS = 6


#: The roles of a limb's middle joint (elbow, knee): placed at the limb's bend when it has one.
BEND_ROLES = ("forearm", "shin", "front_lower_leg", "back_lower_leg", "wing2", "leg1_2",
              "leg2_2", "leg3_2", "leg4_2")

#: A bend is a turn of the limb's medial path of at least this many degrees, measured between
#: chords of :data:`BEND_CHORD` of the limb's length on either side, within
#: :data:`BEND_WINDOW` (a fraction of the limb's length) of the learned proportion and inside
#: :data:`BEND_RANGE` of the limb past its entry into the body (its root's turn out of the
#: body and the hand's or foot's turn at its end are not elbows or knees).
BEND_DEGREES = 25.0
BEND_CHORD = 0.12
BEND_WINDOW = 0.2
BEND_RANGE = (0.25, 0.8)


def _bend(path: np.ndarray, t: float, knots=()):
    """The point of the sharpest turn of ``path`` within :data:`BEND_WINDOW` of fraction ``t``,
    when it turns by at least :data:`BEND_DEGREES`; else None. Only the stretch past the
    limb's entry into the body (its first landmark) counts, in :data:`BEND_RANGE` of it."""
    path = np.asarray(path, dtype=np.float64)
    if len(path) < 5:
        return None
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if total <= 0:
        return None
    chord = BEND_CHORD * total
    entry = knots[0] if len(knots) else 0.0
    frac = cum / total
    past = (frac - entry) / (1.0 - entry) if entry < 1.0 else np.zeros_like(frac)
    inner = np.flatnonzero((np.abs(frac - t) <= BEND_WINDOW) & (past >= BEND_RANGE[0])
                           & (past <= BEND_RANGE[1]))
    inner = inner[(inner > 0) & (inner < len(path) - 1)]
    if not len(inner):
        return None
    a = along(path, cum, cum[inner] - chord)
    b = along(path, cum, cum[inner] + chord)
    u, v = path[inner] - a, b - path[inner]
    nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    ok = (nu > 0) & (nv > 0)
    cos = np.einsum("ij,ij->i", u, v) / np.where(ok, nu * nv, 1.0)
    angle = np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)
    k = int(np.argmax(angle))
    best = path[inner[k]].copy() if angle[k] > np.radians(BEND_DEGREES) else None
    return best


def along(path: np.ndarray, cum: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Points of a polyline at arc lengths ``lengths`` (clipped to its length), ``cum`` its
    cumulative arc length."""
    s = np.clip(lengths, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2)
    seg = cum[k + 1] - cum[k]
    w = np.where(seg > 0, (s - cum[k]) / np.where(seg > 0, seg, 1.0), 0.0)
    return path[k] + w[:, None] * (path[k + 1] - path[k])


def _side_roles(names, side):
    return [f"{name}.{side}" for name in names]


def limb_roles(plan: str, *, pairs: int = 3) -> dict:
    """Limb name to its roles, for a body plan (sided limbs per side: ``arm.L`` ...)."""
    out: dict = {}
    if plan == "humanoid":
        out["torso"] = ["hips", "spine", "chest", "upper_chest", "neck", "head"]
        for s in SIDES:
            out[f"arm.{s}"] = _side_roles(("shoulder", "upper_arm", "forearm", "hand"), s)
            out[f"leg.{s}"] = _side_roles(("thigh", "shin", "foot", "toe"), s)
    elif plan == "quadruped":
        out["torso"] = ["hips", "spine1", "spine2", "neck1", "head"]
        out["tail"] = [f"tail{k}" for k in range(1, N_TAIL + 1)]
        for s in SIDES:
            out[f"front_leg.{s}"] = _side_roles(("shoulder", "front_upper_leg",
                                                 "front_lower_leg", "front_foot",
                                                 "front_toe"), s)
            out[f"back_leg.{s}"] = _side_roles(("back_upper_leg", "back_lower_leg",
                                                "back_foot", "back_toe"), s)
    elif plan == "winged":
        out["torso"] = ["hips", "spine1", "spine2", "neck1", "head"]
        out["tail"] = [f"tail{k}" for k in range(1, N_TAIL + 1)]
        for s in SIDES:
            out[f"leg.{s}"] = _side_roles(("thigh", "shin", "foot", "toe"), s)
            out[f"wing.{s}"] = _side_roles(("wing1", "wing2", "wing3", "wing4"), s)
    elif plan == "multilegged":
        out["torso"] = ["body2", "body1", "head"]
        for pair in range(1, pairs + 1):
            for s in SIDES:
                out[f"leg{pair}.{s}"] = [f"leg{pair}_{k}.{s}" for k in (1, 2, 3)]
    elif plan == "limbless":
        out["torso"] = ["head"] + [f"body{k}" for k in range(1, N_LIMBLESS + 1)]
    return out


def structure(plan: str, roles: set, *, pairs: int = 3) -> tuple:
    """The plan's structure (:mod:`forcerig.body.roles`) for the roles placed."""
    if plan == "humanoid":
        return humanoid_structure()
    if plan == "quadruped":
        return quadruped_structure(n_tail=N_TAIL if "tail1" in roles else 0)
    if plan == "winged":
        return winged_structure(n_tail=N_TAIL if "tail1" in roles else 0)
    if plan == "multilegged":
        return multilegged_structure(n_pairs=pairs)
    if plan == "limbless":
        return limbless_structure(n_body=N_LIMBLESS)
    raise ValueError(f"no structure for plan {plan!r}")


#: A limb enters the body where the depth along its path, from its end inward, first exceeds
#: this many times the median depth of its outer half (an arm at the armpit, a leg at the
#: groin).
ENTRY_RATIO = 1.8

#: The stretch of a limb (fractions of its length from the root) whose median depth is the
#: limb's own.
ENTRY_SPAN = (0.3, 0.8)

#: A limb's entry at no such point: this fraction of its length from the root.
ENTRY_DEFAULT = 0.3


@dataclass(frozen=True, eq=False)
class LimbPath:
    """A limb's smoothed medial path and its landmarks.

    Attributes
    ----------
    points : (k, 3) float64
        Body-frame points from the limb's root to its end.
    knots : tuple of float
        Increasing arc-length fractions in (0, 1) of the limb's landmarks: for a sided limb
        where it enters the body (:data:`ENTRY_RATIO`); for a torso where the front limbs
        join it and its narrowest place beyond (the neck). Roles are placed by their
        coordinate between landmarks (:func:`to_knots`), so a figure with short legs and a
        long torso keeps its hips at the pelvis.
    """

    points: np.ndarray
    knots: tuple


def to_knots(t: float, knots) -> float:
    """Arc-length fraction ``t`` as a landmark coordinate: ``j + s`` on the ``j``-th stretch
    between landmarks (0 the root, 1 the end), ``s`` in [0, 1]."""
    bounds = [0.0, *knots, 1.0]
    for j in range(len(bounds) - 1):
        if t <= bounds[j + 1] or j == len(bounds) - 2:
            width = bounds[j + 1] - bounds[j]
            return j + (float(t) - bounds[j]) / width if width > 0 else float(j)
    return float(len(bounds) - 1)


def from_knots(u: float, knots) -> float:
    """The inverse of :func:`to_knots`."""
    bounds = [0.0, *knots, 1.0]
    j = int(np.clip(np.floor(u), 0, len(bounds) - 2))
    return float(np.clip(bounds[j] + (u - j) * (bounds[j + 1] - bounds[j]), 0.0, 1.0))


def _fractions(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    return cum / cum[-1] if cum[-1] > 0 else np.linspace(0.0, 1.0, len(points))


def _entry(fractions: np.ndarray, depth: np.ndarray) -> float:
    """Where a limb enters the body (see :data:`ENTRY_RATIO`): scanned inward from
    :data:`ENTRY_SPAN`'s outer end, against the median depth over the span (so a big hand or
    foot at the end is not taken for the body)."""
    lo, hi = ENTRY_SPAN
    span = depth[(fractions >= lo) & (fractions <= hi)]
    if not len(span):
        return ENTRY_DEFAULT
    limit = ENTRY_RATIO * float(np.median(span))
    for i in range(len(depth) - 1, -1, -1):
        if fractions[i] <= hi and depth[i] > limit:
            return float(np.clip(fractions[i], 0.02, hi))
    return ENTRY_DEFAULT


#: The end of a limb proper (wrist, ankle) lies in this stretch past its entry into the body
#: (fractions of the stretch from the entry to the limb's end).
END_SPAN = (0.5, 0.95)


def _end_landmark(limb: str, points, fractions, depth, entry: float) -> float:
    """Where a leg proper ends and its foot begins, past its entry: the first point from which
    the path runs more along the ground than down (the ankle, where the foot turns forward),
    within :data:`END_SPAN` of the stretch from the entry to the end. Other limbs (arms,
    wings) have no such turn in a rest pose, and their narrowest place is not reliably the
    wrist (gloves, big hands): their second landmark is the middle of that span, which keeps
    their coordinates linear between the entry and the end."""
    lo = entry + END_SPAN[0] * (1.0 - entry)
    hi = entry + END_SPAN[1] * (1.0 - entry)
    span = np.flatnonzero((fractions >= lo) & (fractions <= hi))
    if not len(span):
        return 0.5 * (lo + hi)
    if "leg" in limb.split(".")[0]:
        step = np.diff(points, axis=0)
        for i in span:
            if i < len(step) and abs(step[i, 1]) < np.hypot(step[i, 0], step[i, 2]):
                return float(fractions[i])
        return float(fractions[span[-1]])
    return 0.5 * (lo + hi)


#: The neck lies in this first fraction of a torso's stretch from the front limbs to its end.
NECK_SPAN = 0.6


def _torso_knots(points, fractions, depth, join) -> tuple:
    """A torso's landmarks: where the front limbs join it (the point nearest ``join``, a
    body-frame point, or 0.6 without one) and its narrowest place in the first
    :data:`NECK_SPAN` of the stretch from there to the torso's end (the neck: beyond it the
    skull narrows to its top)."""
    if join is None:
        first = 0.6
    else:
        first = float(fractions[int(np.argmin(np.linalg.norm(points - join, axis=1)))])
    first = float(np.clip(first, 0.05, 0.9))
    beyond = np.flatnonzero((fractions > first)
                            & (fractions < first + NECK_SPAN * (1.0 - first)))
    neck = float(fractions[beyond[np.argmin(depth[beyond])]]) if len(beyond) else \
        0.5 * (first + 1.0)
    return (first, max(neck, first + 1e-6))


def limb_paths(interior: Interior, plan: str) -> dict:
    """Each limb's medial path for a body plan, from the limb's root (where it meets its
    mirror limb, or the body) to its end, with its landmarks.

    Returns
    -------
    dict of str to LimbPath
        Only the limbs found.
    """
    ends = limb_ends(interior)
    found = assign_ends(interior, ends, plan)
    frame = interior.frame
    voxel_paths: dict = {}

    def voxel(key):
        return found[key].voxel if key in found else None

    def path(limb, a, b):
        voxel_paths[limb] = between(interior, a, b)

    def pair_root(key):
        a, b = voxel(f"{key}.L"), voxel(f"{key}.R")
        if a is None and b is None:
            return None
        if a is None or b is None:
            return found[f"{key}.L" if a is not None else f"{key}.R"].joint
        return meeting(interior, a, b)

    def sided(limb, key, root):
        for s in SIDES:
            tip = voxel(f"{key}.{s}")
            if tip is not None and root is not None:
                path(f"{limb}.{s}", root, tip)

    join = None
    if plan in ("humanoid", "winged"):
        crotch = pair_root("foot")
        sided("leg", "foot", crotch)
        front = pair_root("hand" if plan == "humanoid" else "wing")
        sided("arm" if plan == "humanoid" else "wing", "hand" if plan == "humanoid" else "wing",
              front)
        join = front
        head = voxel("head")
        if crotch is not None and head is not None:
            path("torso", crotch, head)
        if voxel("tail") is not None and crotch is not None:
            path("tail", crotch, voxel("tail"))
    elif plan == "quadruped":
        front, back = pair_root("front_foot"), pair_root("back_foot")
        sided("front_leg", "front_foot", front)
        sided("back_leg", "back_foot", back)
        join = front
        head = voxel("head")
        if back is not None and head is not None:
            path("torso", back, head)
        if voxel("tail") is not None and back is not None:
            path("tail", back, voxel("tail"))
    elif plan == "multilegged":
        pair = 1
        while f"leg{pair}.L" in found:
            sided(f"leg{pair}", f"leg{pair}", pair_root(f"leg{pair}"))
            pair += 1
        head = voxel("head")
        if head is not None:
            tails = [e for e in ends if e.voxel != head]
            start = min(tails, key=lambda e: frame[e.voxel][2]).voxel if tails else \
                interior.core
            path("torso", start, head)
    elif plan == "limbless":
        if voxel("head") is not None and voxel("tail") is not None:
            path("torso", voxel("head"), voxel("tail"))
    out: dict = {}
    flip = np.array([-1.0, 1.0, 1.0])
    for limb, voxels in voxel_paths.items():
        if interior.symmetric and side_of(limb) == "R" and mirror_role(limb) in out:
            # A mirror-symmetric body: the right limb is the left one's mirror image (the
            # voxels, on a grid not centred on the plane, would pick other leaf voxels).
            left = out[mirror_role(limb)]
            out[limb] = LimbPath(points=left.points * flip, knots=left.knots)
            continue
        points = smooth(frame[voxels])
        fractions = _fractions(points)
        depth = interior.depth[voxels]
        if side_of(limb) is not None:
            entry = _entry(fractions, depth)
            knots = (entry, _end_landmark(limb, points, fractions, depth, entry))
        elif limb == "torso" and plan in ("humanoid", "winged", "quadruped"):
            knots = _torso_knots(points, fractions, depth,
                                 None if join is None else frame[join])
        else:
            knots = ()
        out[limb] = LimbPath(points=points, knots=knots)
    return out


def _outward(offset, side):
    """An offset with its left component pointing away from the mirror plane for ``side``
    (the tables store left-side offsets)."""
    offset = np.array(offset, dtype=np.float64)
    if side == "R":
        offset[0] = -offset[0]
    return offset


def role_rows(interior: Interior, paths: dict, plan: str, roles, positions) -> dict:
    """Training rows of one rig: for each role the artist's rig has and the limbs found, the
    fraction of its limb's path nearest the artist's joint, the offset from there, and the
    joint's place in the body's box.

    Parameters
    ----------
    interior : Interior
    paths : dict
        :func:`limb_paths` of the same body.
    plan : str
    roles : sequence of (str or None)
        The artist's joints' roles.
    positions : (j, 3) float
        The artist's joints, input coordinates.

    Returns
    -------
    dict of str to list of (u, offset, place)
        Keyed by role; sided roles under their left-side name (``forearm.L`` holds both
        sides, each a row of the list): ``u`` the landmark coordinate (:func:`to_knots`) of
        the path point nearest the artist's joint, ``offset`` (3,) the joint minus that point
        and ``place`` (3,) the joint, both in the body frame over the body's size with the
        left component pointing away from the mirror plane. ``u`` and ``offset`` are None
        when the limb was not found.
    """
    size = interior.size
    frame = interior.to_frame(np.asarray(positions, dtype=np.float64).reshape(-1, 3))
    where = {}
    for limb, limb_roles_ in limb_roles(plan, pairs=_pairs(paths)).items():
        for role in limb_roles_:
            where[role] = limb
    out: dict = {}
    for role, q in zip(roles, frame):
        if role is None or role not in where:
            continue
        side = side_of(role)
        key = role if side != "R" else mirror_role(role)
        place = _outward(q / size, side)
        limb = where[role]
        if limb in paths:
            t, near = project(paths[limb].points, q)
            row = (to_knots(t, paths[limb].knots), _outward((q - near) / size, side), place)
        else:
            row = (None, None, place)
        out.setdefault(key, []).append(row)
    return out


def _pairs(paths: dict) -> int:
    pairs = 0
    while f"leg{pairs + 1}.L" in paths or f"leg{pairs + 1}.R" in paths:
        pairs += 1
    return max(pairs, 3)


def place_roles(interior: Interior, plan: str, table: dict) -> tuple:
    """Every role of ``plan`` placed on the body.

    Parameters
    ----------
    interior : Interior
    plan : str
    table : dict
        The plan's table (:func:`forcerig.body.tables.plan_table`): role (left-side name for
        sided roles) to ``{"u", "offset", "place"}``.

    Returns
    -------
    roles : tuple of str
        In the plan's structure order.
    parents : (j,) int64
    positions : (j, 3) float64
        Input coordinates.
    """
    paths = limb_paths(interior, plan)
    pairs = _pairs(paths)
    size = interior.size
    placed: dict = {}
    for limb, names in limb_roles(plan, pairs=pairs).items():
        limb_path = paths.get(limb)
        for role in names:
            side = side_of(role)
            key = role if side != "R" else mirror_role(role)
            # A limbless body is one even tube: its chain spreads evenly along the medial
            # path (the tables' limbless rows, from eleven fish and snakes, placed it worse
            # than the rules did).
            entry = table.get(key) if plan != "limbless" else None
            if entry is None or (limb_path is not None and entry.get("u") is None):
                entry = _prior(names.index(role), len(names), limb_path)
            if limb_path is not None:
                path = limb_path.points
                t = from_knots(entry["u"], limb_path.knots)
                bend = _bend(path, t, limb_path.knots) if role.split(".")[0] in BEND_ROLES \
                    else None
                if bend is not None:
                    placed[role] = bend
                else:
                    placed[role] = polyline_at(path, t) + _outward(entry["offset"], side) * size
            else:
                placed[role] = _outward(entry["place"], side) * size
    if "tail" not in paths:
        placed = {r: p for r, p in placed.items() if not r.startswith("tail")}
    order = structure(plan, set(placed), pairs=pairs)
    order = [(r, p) for r, p in order if r in placed]
    index = {r: k for k, (r, _) in enumerate(order)}
    roles = tuple(r for r, _ in order)
    parents = np.array([index.get(p, -1) if p is not None else -1 for _, p in order],
                       dtype=np.int64)
    parents[1:][parents[1:] < 0] = 0
    positions = _inside(interior, np.array([placed[r] for r in roles], dtype=np.float64))
    if interior.symmetric:
        positions = _mirrored(interior, roles, positions)
    return roles, parents, interior.to_input(positions)


def _mirrored(interior: Interior, roles, positions: np.ndarray) -> np.ndarray:
    """Body-frame positions with each left/right pair the exact mirror image of their mean
    about the mirror plane (``x = 0``), and central roles on it (when that keeps them inside
    the body)."""
    out = positions.copy()
    index = {r: k for k, r in enumerate(roles)}
    flip = np.array([-1.0, 1.0, 1.0])
    for k, role in enumerate(roles):
        side = side_of(role)
        if side is None:
            central = out[k] * np.array([0.0, 1.0, 1.0])
            if _is_inside(interior, central):
                out[k] = central
        elif side == "L" and mirror_role(role) in index:
            j = index[mirror_role(role)]
            mean = _inside(interior, (0.5 * (out[k] + out[j] * flip))[None])[0]
            out[k] = mean
            out[j] = mean * flip
    return out


def _is_inside(interior: Interior, point: np.ndarray) -> bool:
    """Whether a body-frame point lies within reach of an interior voxel centre."""
    return bool((_inside(interior, point[None])[0] == point).all())


def _prior(k: int, n: int, limb_path) -> dict:
    """A role no training rig had: evenly along its limb, on the path."""
    t = (k + 1) / (n + 1) if n > 1 else 0.5
    u = to_knots(t, limb_path.knots) if limb_path is not None else None
    return {"u": u, "offset": [0.0, 0.0, 0.0], "place": [0.0, 0.5, 0.0]}


def _inside(interior: Interior, frame_points: np.ndarray) -> np.ndarray:
    """Points farther than 0.75 voxel from every interior voxel centre moved to the nearest
    centre (the others stay)."""
    gap, nearest = interior.tree.query(frame_points)
    out = np.array(frame_points, dtype=np.float64)
    far = gap > 0.75 * interior.spacing
    out[far] = interior.frame[nearest[far]]
    return out
