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
from .tables import JOINT_MODES, fit_tables, load_tables, plan_table

#: Plans the stage places; the others keep the curve skeleton.
PLACED_PLANS = ("humanoid", "quadruped", "winged", "multilegged", "limbless")

# How a plan's joints are made (:data:`forcerig.body.tables.JOINT_MODES`, the tables'
# ``joints``, chosen per plan by :func:`forcerig.body.tables.choose_joints`): ``anatomy``, the
# plan's structure placed by anatomy; ``rules``, the curve skeleton's joints as they are, each
# role given to the curve joint nearest where anatomy puts it; ``both``, the placed structure
# plus the curve skeleton's joints farther than :data:`MERGE_GAP` from all of its joints
# (ears, jaws, fins, extra tail joints the structure has no role for), unnamed.

#: ``both`` keeps the curve joints farther than this from every placed joint, as a fraction
#: of the body's size (the issue's role tolerance, 0.05 of the longest side; fixed, not fitted).
MERGE_GAP = 0.05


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
                     interior=None, mode=None) -> Skeleton:
    """Joints where the anatomy puts them, in the structure of the body's plan.

    Parameters
    ----------
    model : Model
    field : ForceField or None
        The rig's force field (its grid and refined thin parts); None voxelises the model.
    skeleton : Skeleton or None
        Today's curve skeleton (returned as is for a plan not in :data:`PLACED_PLANS`); None
        places the plan's structure alone (``anatomy``, whatever the mode).
    body : Body or None
        Plan and orientation (``up``, ``front`` in the input's frame); None or ``generic``
        returns ``skeleton`` unchanged.
    tables : dict or str, optional
        Learned tables (:func:`forcerig.body.tables.load_tables`) or the path of a table
        file; default the shipped ones.
    interior : Interior, optional
        Already computed by :func:`body_interior` (the training and the benchmarks reuse it).
    mode : str, optional
        One of :data:`JOINT_MODES`; default the tables' choice for the plan
        (:func:`joints_mode`).

    Returns
    -------
    Skeleton
        Positions in the input's coordinates, ``roles`` one per joint (None for a curve joint
        without one), ``names`` the roles (placeholders), ``edges`` the bones (lower index
        first). ``anatomy``: parents following the plan's structure (root first),
        ``surface_distance`` the depth of each joint's voxel, ``force`` NaN; ``rules``: the
        curve skeleton with roles (:func:`rules_with_roles`); ``both``: the placed structure
        and the curve joints beyond :data:`MERGE_GAP` (:func:`with_rules_joints`).
    """
    if body is None or body.plan not in PLACED_PLANS:
        return skeleton
    tables = load_tables(tables) if tables is None or isinstance(tables, str) else tables
    interior = interior if interior is not None else body_interior(model, field, body)
    roles, parents, positions = place_roles(interior, body.plan, plan_table(tables, body.plan))
    _, nearest = interior.tree.query(interior.to_frame(positions))
    depth = interior.depth[nearest]
    placed = _skeleton(positions, parents, roles, depth, np.full(len(roles), np.nan))
    mode = mode if mode is not None else joints_mode(tables, body.plan)
    if skeleton is None:
        return placed
    if mode == "rules":
        return rules_with_roles(placed, skeleton)
    if mode == "both":
        return with_rules_joints(placed, skeleton, MERGE_GAP * interior.size)
    return placed


def joints_mode(tables: dict, plan: str) -> str:
    """How ``plan``'s joints are made (:data:`JOINT_MODES`): the tables' ``joints`` entry for
    the plan, else their ``"*"`` entry (the choice over all rigs), else ``anatomy``."""
    joints = tables.get("joints", {})
    mode = joints.get(plan, joints.get("*", "anatomy"))
    return mode if mode in JOINT_MODES else "anatomy"


def _skeleton(positions, parents, roles, depth, force) -> Skeleton:
    parents = np.asarray(parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.sort(np.stack([parents[child], child], axis=1), axis=1).astype(np.int64)
    return Skeleton(positions=np.asarray(positions, dtype=np.float64), parents=parents,
                    names=tuple(r if r is not None else f"joint_{j:02d}"
                                for j, r in enumerate(roles)),
                    surface_distance=np.asarray(depth, dtype=np.float64),
                    force=np.asarray(force, dtype=np.float64),
                    edges=edges.reshape(-1, 2), roles=tuple(roles))


def rules_with_roles(placed: Skeleton, rules: Skeleton) -> Skeleton:
    """The curve skeleton ``rules`` as it is (positions, parents, depths, forces), each role
    of ``placed`` given to the curve joint nearest it: pairs taken nearest first, one role per
    joint (the roles left over have no joint).

    Parameters
    ----------
    placed : Skeleton
        The plan's structure placed by anatomy (:func:`place_by_anatomy`), with ``roles``.
    rules : Skeleton
        The curve skeleton.

    Returns
    -------
    Skeleton
        ``rules`` with ``roles`` (None for joints given none) and the roles as names.
    """
    ours = np.asarray(placed.positions, dtype=np.float64)
    theirs = np.asarray(rules.positions, dtype=np.float64)
    gap = np.linalg.norm(ours[:, None, :] - theirs[None, :, :], axis=2)
    order = np.argsort(gap, axis=None, kind="stable")
    roles: list = [None] * len(theirs)
    taken = np.zeros(len(ours), dtype=bool)
    for flat in order.tolist():
        i, j = divmod(flat, len(theirs))
        if taken[i] or roles[j] is not None:
            continue
        roles[j] = placed.roles[i]
        taken[i] = True
        if taken.all():
            break
    return _skeleton(theirs, rules.parents, roles, rules.surface_distance, rules.force)


def with_rules_joints(placed: Skeleton, rules: Skeleton, gap: float) -> Skeleton:
    """The placed structure plus the curve skeleton's joints farther than ``gap`` (input
    units) from all of its joints, without roles.

    A kept curve joint hangs from its curve parent when that is kept too, else from the placed
    joint nearest that parent (the nearest to the joint itself for the curve root), so the
    result is one tree rooted at the placed root.

    Parameters
    ----------
    placed : Skeleton
        The plan's structure placed by anatomy, root first.
    rules : Skeleton
        The curve skeleton.
    gap : float

    Returns
    -------
    Skeleton
        ``placed``'s joints first (unchanged), then the kept curve joints in their order.
    """
    ours = np.asarray(placed.positions, dtype=np.float64)
    theirs = np.asarray(rules.positions, dtype=np.float64)
    dist = np.linalg.norm(theirs[:, None, :] - ours[None, :, :], axis=2)
    nearest = np.argmin(dist, axis=1)
    keep = np.flatnonzero(dist.min(axis=1) > gap)
    if not len(keep):
        return placed
    index = np.full(len(theirs), -1, dtype=np.int64)
    index[keep] = len(ours) + np.arange(len(keep))
    curve_parents = np.asarray(rules.parents, dtype=np.int64)
    parents = []
    for j in keep.tolist():
        p = int(curve_parents[j])
        if p < 0:
            parents.append(int(nearest[j]))
        elif index[p] >= 0:
            parents.append(int(index[p]))
        else:
            parents.append(int(nearest[p]))
    return _skeleton(np.concatenate([ours, theirs[keep]]),
                     np.concatenate([np.asarray(placed.parents, dtype=np.int64), parents]),
                     tuple(placed.roles) + (None,) * len(keep),
                     np.concatenate([placed.surface_distance,
                                     np.asarray(rules.surface_distance)[keep]]),
                     np.concatenate([placed.force, np.asarray(rules.force)[keep]]))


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
