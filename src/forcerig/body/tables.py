"""The learned proportions of the body stage: where artists put each role on its limb.

A table holds, per body plan and role (sided roles under their left-side name), the medians
over the training rigs of: ``u``, the landmark coordinate (:func:`forcerig.body.anatomy.to_knots`)
of the point of the role's limb path (root to end, :func:`forcerig.body.anatomy.limb_paths`)
nearest the artist's joint; ``offset``, the artist's
joint minus that path point, in the body frame (left, up, front; the left component pointing
away from the mirror plane) as a fraction of the body's size; and ``place``, the joint in the
body's box (the fallback for a limb not found). Medians, not means: one rig with a limb the
limb search got wrong moves a mean, not a median.

Shipped as ``forcerig/data/body.json`` (plain lists), rebuilt by ``benchmarks/train_body.py``
and by ``forcerig train --body-tables`` from a studio's own rigs.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..core.errors import InputError
from ..io.atomic import atomic_write_text

FORMAT = "forcerig-body-1"
SHIPPED = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data",
                       "body.json")


#: The joint modes a plan's ``joints`` entry may name, in the order ties go
#: (:data:`forcerig.body.placing.JOINT_MODES`).
JOINT_MODES = ("anatomy", "rules", "both")


#: A plan's joint mode is chosen on its own rigs when it has at least this many; else the
#: choice over all rigs (``"*"``) stands for it: a median regret of one or two rigs is no
#: evidence (a plan found on one rig of the training packs).
MIN_CHOICE_RIGS = 5


#: Plans whose joints are made one way whatever the scores: a humanoid is the standard
#: humanoid structure (Hips, three spine joints, Neck, Head, shoulders, arms, legs, toes), the
#: skeleton Mixamo, Unity's Humanoid avatar, VRM, Unreal's IK Retargeter and Rigify expect:
#: curve joints beside it would be bones those tools do not know.
FIXED_JOINTS = {"humanoid": "anatomy"}


def _least_regret(rigs) -> tuple:
    rows = np.array([[rig[m] for m in JOINT_MODES] for rig in rigs
                     if all(m in rig for m in JOINT_MODES)], dtype=np.float64)
    if not len(rows):
        return None, 0
    regret = np.median(rows - rows.min(axis=1, keepdims=True), axis=0)
    return JOINT_MODES[int(np.argmin(regret))], len(rows)


def choose_joints(scores: dict) -> dict:
    """Per plan, the joint mode with the lowest median *regret* over the rigs: a rig's regret
    in a mode is its score there (CD-J2J against the artist's rig) minus its best mode's.

    A paired comparison: two modes whose medians lie close (the placed structure and the
    structure with the curve's extra joints, on humanoids) are told apart rig by rig, not by
    two medians of different rigs that flip with which packs are left out. A plan with fewer
    than :data:`MIN_CHOICE_RIGS` rigs gets no entry of its own: the choice over all rigs,
    ``"*"``, stands for it. The plans of :data:`FIXED_JOINTS` keep their mode (their rigs still
    count in the choice over all rigs).

    Parameters
    ----------
    scores : dict of str to list of dict of str to float
        Per plan (the plan the body stage found on each rig), one ``{mode: score}`` per rig,
        each measured with tables not fitted on that rig's source; a rig lacking a mode is
        left out of the choice.

    Returns
    -------
    dict of str to str
        Plan (and ``"*"``) to mode; ties go to the mode first in :data:`JOINT_MODES`.
    """
    out = {}
    pooled = []
    for plan, rigs in sorted(scores.items()):
        pooled += list(rigs)
        if plan in FIXED_JOINTS:
            continue
        mode, n = _least_regret(rigs)
        if mode is not None and n >= MIN_CHOICE_RIGS:
            out[plan] = mode
    mode, _ = _least_regret(pooled)
    if mode is not None:
        out["*"] = mode
    return {**out, **FIXED_JOINTS}


def fit_tables(rows_by_plan: dict, meta: dict | None = None, joints: dict | None = None) -> dict:
    """The tables from training rows.

    Parameters
    ----------
    rows_by_plan : dict of str to list of dict
        Per plan, one :func:`forcerig.body.anatomy.role_rows` result per training rig.
    meta : dict, optional
        Stored as is (what the tables were trained on).
    joints : dict of str to str, optional
        Per plan, how its joints are made (:func:`choose_joints`); stored as ``joints`` when
        given (a plan without one is placed by anatomy).

    Returns
    -------
    dict
        ``{"format", "meta", "plans": {plan: {role: {"u", "offset", "place", "n"}}}}`` and
        ``joints`` when given; ``u`` and ``offset`` are None for a role never found on its
        limb.
    """
    plans: dict = {}
    for plan, rigs in sorted(rows_by_plan.items()):
        collected: dict = {}
        for rig in rigs:
            for role, rows in rig.items():
                collected.setdefault(role, []).extend(rows)
        table = {}
        for role in sorted(collected):
            rows = collected[role]
            on_limb = [r for r in rows if r[0] is not None]
            entry = {"n": len(rows),
                     "place": [round(float(v), 6) for v in
                               np.median(np.array([r[2] for r in rows]), axis=0)]}
            if on_limb:
                entry["u"] = round(float(np.median([r[0] for r in on_limb])), 6)
                entry["offset"] = [round(float(v), 6) for v in
                                   np.median(np.array([r[1] for r in on_limb]), axis=0)]
            else:
                entry["u"], entry["offset"] = None, None
            table[role] = entry
        plans[plan] = table
    out = {"format": FORMAT, "meta": meta or {}, "plans": plans}
    if joints:
        out["joints"] = {plan: str(mode) for plan, mode in sorted(joints.items())}
    return out


def save_tables(tables: dict, path) -> None:
    """Write ``tables`` as JSON (:func:`forcerig.io.atomic.atomic_write_text`: whole or not at
    all); :func:`load_tables` reads it back equal."""
    atomic_write_text(path, json.dumps(tables, indent=1, sort_keys=True) + "\n")
    _LOADED.pop(os.path.abspath(path), None)


_LOADED: dict = {}


def load_tables(path=None) -> dict:
    """The tables at ``path`` (default: the shipped ones), read once per path."""
    path = os.path.abspath(path or SHIPPED)
    if path not in _LOADED:
        try:
            with open(path, encoding="utf-8") as handle:
                data = json.load(handle)
        except (OSError, ValueError) as error:
            raise InputError(f"cannot read body tables: {error}", path) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise InputError(f"not a body table file (format {FORMAT!r} expected)", path)
        _LOADED[path] = data
    return _LOADED[path]


def plan_table(tables: dict, plan: str) -> dict:
    """The table of one plan (empty when the tables have none)."""
    return tables.get("plans", {}).get(plan, {})
