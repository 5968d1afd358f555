"""Role accuracy: does our joint of each role stand where the artist's joint of that role does?

The issue "Know the body" scores the 14 core roles of a plan
(:data:`forcerig.body.roles.CORE_ROLES`: a humanoid's hips, head and per side upper arm,
forearm, hand, thigh, shin and foot; a quadruped's hips, head and per side the three joints of
each leg): the share of the artist's core joints for which our joint of the same role lies
within 0.05 of the longest side of the mesh's bounding box. The artist's roles are read from
its bone names in any common convention (:func:`forcerig.body.names.roles_of`: Mixamo, Unity,
VRM, Unreal, Rigify, Biped ``Bip01 L Forearm``, short ``lelbo`` ...); ours are the rig's own
(``Skeleton.roles``) or, for a rig from elsewhere, read from its names the same way.
"""

from __future__ import annotations

import numpy as np

from ..body.names import is_chain_name, read_plan, roles_of
from ..body.roles import CORE_ROLES, mirror_role, side_of

__all__ = ["ROLE_TOLERANCE", "role_accuracy", "evaluate_roles"]

#: A role is placed when our joint lies within this share of the mesh's longest bounding-box
#: side of the artist's (the issue's target).
ROLE_TOLERANCE = 0.05


def role_accuracy(predicted_roles, predicted_positions, reference_roles, reference_positions,
                  scale: float, *, plan: str = "humanoid",
                  tolerance: float = ROLE_TOLERANCE) -> dict:
    """How many of the artist's core joints our joint of the same role reaches.

    Parameters
    ----------
    predicted_roles : sequence of (str or None), (j,)
        Our role per joint.
    predicted_positions : (j, 3) float
        Our joints, in the frame of ``reference_positions``.
    reference_roles : sequence of (str or None), (jr,)
        The artist's role per joint (e.g. :func:`forcerig.body.names.roles_of`).
    reference_positions : (jr, 3) float
    scale : float
        The longest side of the mesh's bounding box (:func:`forcerig.evaluate.bbox_scale`).
    plan : str
        Whose core roles are scored (:data:`~forcerig.body.roles.CORE_ROLES`); a plan
        without core roles (winged, multilegged, limbless) scores every role the artist's rig
        has.
    tolerance : float
        Share of ``scale`` within which a joint counts as placed.

    Returns
    -------
    dict
        ``role_accuracy`` (hits / scored; None when nothing is scored), ``roles_scored`` (the
        artist's core joints), ``role_hits``, ``side_swaps`` (sided roles whose artist joint
        our joint of the *mirrored* role reaches while our joint of the role does not: left
        and right swapped), ``role_misses`` (the roles scored and not reached, sorted) and
        ``role_errors`` (role: our joint's distance / ``scale``, None where we have no such
        joint).
    """
    predicted_positions = np.asarray(predicted_positions, dtype=np.float64).reshape(-1, 3)
    reference_positions = np.asarray(reference_positions, dtype=np.float64).reshape(-1, 3)
    if len(predicted_roles) != len(predicted_positions):
        raise ValueError(f"{len(predicted_roles)} predicted roles for "
                         f"{len(predicted_positions)} joints")
    if len(reference_roles) != len(reference_positions):
        raise ValueError(f"{len(reference_roles)} reference roles for "
                         f"{len(reference_positions)} joints")
    if not scale > 0:
        raise ValueError(f"scale must be positive, got {scale!r}")
    ours = {r: i for i, r in enumerate(predicted_roles) if r is not None}
    theirs = {r: i for i, r in enumerate(reference_roles) if r is not None}
    scored_roles = CORE_ROLES.get(plan) or tuple(sorted(theirs))
    limit = tolerance * scale
    hits, swaps, misses, errors = 0, 0, [], {}
    scored = 0
    for role in scored_roles:
        if role not in theirs:
            continue
        scored += 1
        target = reference_positions[theirs[role]]
        distance = (float(np.linalg.norm(predicted_positions[ours[role]] - target))
                    if role in ours else None)
        errors[role] = None if distance is None else distance / scale
        if distance is not None and distance <= limit:
            hits += 1
            continue
        misses.append(role)
        mirrored = mirror_role(role)
        if side_of(role) is not None and mirrored in ours and np.linalg.norm(
                predicted_positions[ours[mirrored]] - target) <= limit:
            swaps += 1
    return {"role_accuracy": hits / scored if scored else None,
            "roles_scored": scored, "role_hits": hits, "side_swaps": swaps,
            "role_misses": sorted(misses), "role_errors": errors}


def evaluate_roles(skeleton, reference_skeleton, scale: float, *, plan: str | None = None,
                   predicted_plan: str | None = None, up=None,
                   tolerance: float = ROLE_TOLERANCE) -> dict:
    """Body plan and role accuracy of a predicted skeleton against an artist's.

    Parameters
    ----------
    skeleton : Skeleton
        Ours; its ``roles`` are used, or, when None, roles read from its names.
    reference_skeleton : Skeleton
        The artist's (deforming joints), roles read from its names.
    scale : float
        The longest side of the mesh's bounding box.
    plan : str, optional
        The artist's body plan; default read from its names (:func:`read_plan`).
    predicted_plan : str, optional
        Our plan (the rig's ``Body.plan``); default read from our names.
    up : (3,) float, optional
        Up of both skeletons (None: +Y), for reading names that need heights.
    tolerance : float

    Returns
    -------
    dict
        ``body_plan_reference``, ``body_plan`` (ours) and :func:`role_accuracy`'s keys.
    """
    names = [str(n) for n in reference_skeleton.names]
    plan = plan or read_plan(names, reference_skeleton.parents, reference_skeleton.positions,
                             up=up)
    reference_roles = roles_of(names, reference_skeleton.parents, reference_skeleton.positions,
                               plan, up=up)
    ours = [str(n) for n in skeleton.names]
    roles = skeleton.roles
    if roles is None and all(is_chain_name(n) for n in ours):
        # A rig of ours without roles (generic: Spine_02, Limb1_03.L): nothing to read.
        roles, predicted_plan = (None,) * len(ours), predicted_plan or "generic"
    if predicted_plan is None:
        predicted_plan = read_plan(ours, skeleton.parents, skeleton.positions, up=up)
    if roles is None:
        roles = roles_of(ours, skeleton.parents, skeleton.positions, plan, up=up)
    out = {"body_plan_reference": plan, "body_plan": predicted_plan}
    out.update(role_accuracy(roles, skeleton.positions, reference_roles,
                             reference_skeleton.positions, scale, plan=plan,
                             tolerance=tolerance))
    return out
