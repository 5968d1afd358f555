"""The body stage's placement: a skeleton of the plan's structure, placed by anatomy.

:func:`place_by_anatomy` runs after the body plan and orientation are known (a
:class:`forcerig.core.results.Body`) and replaces the curve skeleton's joints by the plan's
roles (:mod:`forcerig.body.anatomy`); ``generic`` keeps the skeleton it is given, bit for bit.
Bone names are placeholders (the role itself, unique per skeleton) for the naming stage to
replace. :func:`training_rows` gives an artist rig's rows, from which
:func:`forcerig.evaluate.training.train_tables` learns the tables (:mod:`forcerig.body.tables`).
"""

from __future__ import annotations

import os

import numpy as np

from ..core.results import Body, Skeleton
from ..field.force import voxelize_interior
from ..voxels.refine import binding_grid
from .anatomy import limb_paths, place_roles, role_rows
from .limbs import interior_of
from .names import read_plan, roles_of
from .tables import fit_tables, load_tables, plan_table

#: Plans the stage places; the others keep the curve skeleton.
PLACED_PLANS = ("humanoid", "quadruped", "winged", "multilegged", "limbless")


def body_interior(model, field, body):
    """The body's interior voxels in its frame (:func:`forcerig.body.limbs.interior_of`), on
    the grid the binding walks (the field's base grid with its refined thin parts); with no
    field the model is voxelised at the default voxel size."""
    if field is None:
        grid = voxelize_interior(model, warn=False)
    else:
        grid = binding_grid(field.grid, field.refined)
    return interior_of(grid, model, body.up, body.front)


def place_by_anatomy(model, field, skeleton: Skeleton, body, *, tables=None,
                     interior=None) -> Skeleton:
    """Joints where the anatomy puts them, in the structure of the body's plan.

    Parameters
    ----------
    model : Model
    field : ForceField or None
        The rig's force field (its grid and refined thin parts); None voxelises the model.
    skeleton : Skeleton
        Today's curve skeleton (returned as is for a plan not in :data:`PLACED_PLANS`).
    body : Body or None
        Plan and orientation (``up``, ``front`` in the input's frame); None or ``generic``
        returns ``skeleton`` unchanged.
    tables : dict or str, optional
        Learned tables (:func:`forcerig.body.tables.load_tables`) or the path of a table
        file; default the shipped ones.
    interior : Interior, optional
        Already computed by :func:`body_interior` (the training and the benchmarks reuse it).

    Returns
    -------
    Skeleton
        Positions in the input's coordinates, parents following the plan's structure (root
        first), ``roles`` one per joint, ``names`` the roles (placeholders), ``edges`` the
        bones (lower index first), ``surface_distance`` the depth of each joint's voxel,
        ``force`` NaN.
    """
    if body is None or body.plan not in PLACED_PLANS:
        return skeleton
    tables = load_tables(tables) if tables is None or isinstance(tables, str) else tables
    interior = interior if interior is not None else body_interior(model, field, body)
    roles, parents, positions = place_roles(interior, body.plan, plan_table(tables, body.plan))
    _, nearest = interior.tree.query(interior.to_frame(positions))
    depth = interior.depth[nearest]
    child = np.flatnonzero(parents >= 0)
    edges = np.sort(np.stack([parents[child], child], axis=1), axis=1).astype(np.int64)
    return Skeleton(positions=positions, parents=parents,
                    names=tuple(roles), surface_distance=depth,
                    force=np.full(len(roles), np.nan),
                    edges=edges.reshape(-1, 2), roles=tuple(roles))


def training_rows(interior, plan: str, roles, positions) -> dict:
    """One rig's training rows (:func:`forcerig.body.anatomy.role_rows`) on its own limbs.

    Parameters
    ----------
    interior : Interior
        The rig's body (:func:`body_interior`).
    plan : str
    roles : sequence of (str or None), (j,)
        The artist's joints' roles (:func:`forcerig.body.names.roles_of`).
    positions : (j, 3) float
        The artist's joints, input coordinates.
    """
    return role_rows(interior, limb_paths(interior, plan), plan, roles, positions)


def rig_body(reference, plan: str, *, up=(0.0, 1.0, 0.0)) -> tuple:
    """An artist rig's roles and body: roles read from its names, the facing from its sides.

    Parameters
    ----------
    reference : Reference
        :func:`forcerig.io.reference.read_reference`.
    plan : str
    up : (3,) float
        The rig's up direction (every glTF rig's is +Y).

    Returns
    -------
    roles : tuple of (str or None)
    body : Body
        ``front = cross(left, up)``, ``left`` from the mean of the right-side joints to the
        mean of the left-side ones (+Z when the names give no sides).
    """
    skeleton = reference.skeleton
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    roles = roles_of(reference.names, skeleton.parents, skeleton.positions, plan, up=up)
    pos = np.asarray(skeleton.positions, dtype=np.float64)
    left = [p for r, p in zip(roles, pos) if r and r.endswith(".L")]
    right = [p for r, p in zip(roles, pos) if r and r.endswith(".R")]
    front = np.cross(up, np.cross(np.array([0.0, 0.0, 1.0]), up))
    if not np.linalg.norm(front):
        front = np.cross(up, np.array([1.0, 0.0, 0.0]))
    if left and right:
        side = np.mean(left, axis=0) - np.mean(right, axis=0)
        side -= up * (side @ up)
        if np.linalg.norm(side) > 0:
            front = np.cross(side / np.linalg.norm(side), up)
    front = front / np.linalg.norm(front)
    return roles, Body(plan=plan, confidence=1.0, up=up, front=front)
