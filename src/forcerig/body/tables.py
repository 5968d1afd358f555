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


def fit_tables(rows_by_plan: dict, meta: dict | None = None) -> dict:
    """The tables from training rows.

    Parameters
    ----------
    rows_by_plan : dict of str to list of dict
        Per plan, one :func:`forcerig.body.anatomy.role_rows` result per training rig.
    meta : dict, optional
        Stored as is (what the tables were trained on).

    Returns
    -------
    dict
        ``{"format", "meta", "plans": {plan: {role: {"u", "offset", "place", "n"}}}}``; ``u``
        and ``offset`` are None for a role never found on its limb.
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
    return {"format": FORMAT, "meta": meta or {}, "plans": plans}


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
