"""Joints where the anatomy puts them: each role of a body plan placed on its limb.

For each body plan, the limbs (:mod:`forcerig.body.limbs` finds their ends and medial paths)
carry roles: a humanoid's torso runs from where the legs meet (the crotch) to the top of the
head and carries ``hips``, ``spine``, ``chest``, ``upper_chest``, ``neck`` and ``head``; each
arm runs from where the two arms' paths meet (the upper chest) to the hand's end and carries
``shoulder``, ``upper_arm``, ``forearm`` and ``hand``; each leg runs from the crotch to the
foot's end and carries ``thigh``, ``shin``, ``foot`` and ``toe``. A role sits at the fraction
of its limb's length and at the offset from that point (in the body frame, as a fraction of
the body's size) that the artists' rigs put it at (:mod:`forcerig.body.tables`: the medians
over the training rigs). So joints leave the medial curve where the anatomy does: the hip
joints sit beside the crotch, not on it, the shoulder at the root of the arm. A limb not found
(a skeleton whose hand is fused to the body) places its roles where the training rigs put them
in the body's box. Mirrored roles are then made exact mirror images about the body's mirror
plane, central roles lie on it, and every joint is kept inside the body.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .limbs import Interior, assign_ends, between, limb_ends, meeting, polyline_at, project, \
    smooth
from .roles import (SIDES, humanoid_structure, limbless_structure, mirror_role,
                    multilegged_structure, quadruped_structure, side_of, winged_structure)

#: Tail joints a quadruped or winged body gets when a tail is found.
N_TAIL = 3

#: Body joints of a limbless body.
N_LIMBLESS = 6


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


def limb_paths(interior: Interior, plan: str) -> dict:
    """Each limb's medial path for a body plan: limb name to ``(k, 3)`` body-frame points,
    from the limb's root (where it meets its mirror limb, or the body) to its end.

    Returns
    -------
    dict of str to ndarray
        Only the limbs found.
    """
    ends = limb_ends(interior)
    found = assign_ends(interior, ends, plan)
    frame = interior.frame
    out: dict = {}

    def voxel(key):
        return found[key].voxel if key in found else None

    def path(a, b):
        return smooth(frame[between(interior, a, b)])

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
                out[f"{limb}.{s}"] = path(root, tip)

    if plan in ("humanoid", "winged"):
        crotch = pair_root("foot")
        sided("leg", "foot", crotch)
        head = voxel("head")
        if crotch is not None and head is not None:
            out["torso"] = path(crotch, head)
        if plan == "humanoid":
            sided("arm", "hand", pair_root("hand"))
        else:
            sided("wing", "wing", pair_root("wing"))
        if voxel("tail") is not None and crotch is not None:
            out["tail"] = path(crotch, voxel("tail"))
    elif plan == "quadruped":
        front, back = pair_root("front_foot"), pair_root("back_foot")
        sided("front_leg", "front_foot", front)
        sided("back_leg", "back_foot", back)
        head = voxel("head")
        if back is not None and head is not None:
            out["torso"] = path(back, head)
        if voxel("tail") is not None and back is not None:
            out["tail"] = path(back, voxel("tail"))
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
            out["torso"] = path(start, head)
    elif plan == "limbless":
        if voxel("head") is not None and voxel("tail") is not None:
            out["torso"] = path(voxel("head"), voxel("tail"))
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
    dict of str to (t or None, (3,) offset or None, (3,) box place)
        Keyed by role; sided roles under their left-side name (``forearm.L`` holds both
        sides, each as rows of a list).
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
            t, near = project(paths[limb], q)
            row = (t, _outward((q - near) / size, side), place)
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
        sided roles) to ``{"t", "offset", "place"}``.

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
        path = paths.get(limb)
        for role in names:
            side = side_of(role)
            key = role if side != "R" else mirror_role(role)
            entry = table.get(key) or _prior(plan, key, names.index(role), len(names))
            if path is not None and entry.get("t") is not None:
                base = polyline_at(path, entry["t"])
                placed[role] = base + _outward(entry["offset"], side) * size
            else:
                placed[role] = _outward(entry["place"], side) * size
    if interior.symmetric:
        for role in list(placed):
            side = side_of(role)
            if side == "L" and mirror_role(role) in placed:
                a, b = placed[role], placed[mirror_role(role)].copy()
                b[0] = -b[0]
                mean = 0.5 * (a + b)
                placed[role] = mean
                placed[mirror_role(role)] = mean * np.array([-1.0, 1.0, 1.0])
            elif side is None:
                placed[role][0] = 0.0
    if "tail" not in paths:
        placed = {r: p for r, p in placed.items() if not r.startswith("tail")}
    order = structure(plan, set(placed), pairs=pairs)
    order = [(r, p) for r, p in order if r in placed]
    index = {r: k for k, (r, _) in enumerate(order)}
    roles = tuple(r for r, _ in order)
    parents = np.array([index.get(p, -1) if p is not None else -1 for _, p in order],
                       dtype=np.int64)
    parents[1:][parents[1:] < 0] = 0
    positions = np.array([placed[r] for r in roles], dtype=np.float64)
    positions = _inside(interior, positions)
    return roles, parents, interior.to_input(positions)


def _prior(plan, key, k, n):
    """A role no training rig had: evenly along its limb, on the path."""
    return {"t": (k + 1) / (n + 1) if n > 1 else 0.5, "offset": [0.0, 0.0, 0.0],
            "place": [0.0, 0.5, 0.0]}


def _inside(interior: Interior, frame_points: np.ndarray) -> np.ndarray:
    """Points outside the interior voxels moved to the nearest voxel centre (points within
    half a voxel of a centre stay)."""
    tree = cKDTree(interior.frame)
    gap, nearest = tree.query(frame_points)
    spacing = float(np.min(tree.query(interior.frame[:2], k=2)[0][:, 1])) if \
        len(interior.frame) > 1 else 0.0
    out = frame_points.copy()
    far = gap > 0.75 * spacing
    out[far] = interior.frame[nearest[far]]
    return out
