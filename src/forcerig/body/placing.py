"""The body stage's placement: a skeleton of the plan's structure, placed by anatomy.

:func:`place_by_anatomy` runs after the body plan and orientation are known (a
:class:`forcerig.results.Body`) and replaces the curve skeleton's joints by the plan's roles
(:mod:`forcerig.body.anatomy`); ``generic`` keeps the skeleton it is given. Bone names are
placeholders (the role itself, unique per skeleton) for the naming stage to replace.
"""

from __future__ import annotations

import numpy as np

from ..results import Skeleton, read_only
from .anatomy import place_roles
from .limbs import interior_of
from .tables import load_tables, plan_table

#: Plans the stage places; the others keep the curve skeleton.
PLACED_PLANS = ("humanoid", "quadruped", "winged", "multilegged", "limbless")


def body_interior(model, body, field=None):
    """The body's interior voxels in its frame (:func:`forcerig.body.limbs.interior_of`), on
    the grid the binding walks (the field's base grid with its refined thin parts); a model
    without a field is voxelised at the default voxel size."""
    from ..refine import binding_grid
    from ..skeleton.symmetry import grid_mirror_plane

    if field is None:
        from ..force import voxelize_interior

        grid = voxelize_interior(model, warn=False)
        base = grid
    else:
        base = field.grid
        grid = binding_grid(field.grid, field.refined)
    return interior_of(grid, model, body.up, body.front, mirror=grid_mirror_plane(base))


def place_by_anatomy(model, skeleton: Skeleton, body, *, tables=None, field=None,
                     interior=None) -> Skeleton:
    """Joints where the anatomy puts them, in the structure of the body's plan.

    Parameters
    ----------
    model : Model
    skeleton : Skeleton
        Today's curve skeleton (returned as is for a plan not in :data:`PLACED_PLANS`).
    body : Body
        Plan and orientation (``up``, ``front`` in the input's frame).
    tables : dict, optional
        Learned tables (:func:`forcerig.body.tables.load_tables`); default the shipped ones.
    field : ForceField, optional
        The rig's force field (its grid and refined thin parts); without one the model is
        voxelised.
    interior : Interior, optional
        Already computed by :func:`body_interior` (the training reuses it).

    Returns
    -------
    Skeleton
        Positions in the input's coordinates, parents following the plan's structure (root
        first), ``roles`` one per joint, ``names`` the roles (placeholders), ``edges`` the
        bones, ``surface_distance`` the depth of each joint's voxel, ``force`` NaN.
    """
    if body is None or body.plan not in PLACED_PLANS:
        return skeleton
    tables = load_tables() if tables is None else tables
    interior = interior if interior is not None else body_interior(model, body, field)
    roles, parents, positions = place_roles(interior, body.plan, plan_table(tables, body.plan))
    from scipy.spatial import cKDTree

    _, nearest = cKDTree(interior.points).query(positions)
    depth = interior.depth[nearest]
    child = np.flatnonzero(parents >= 0)
    edges = np.sort(np.stack([parents[child], child], axis=1), axis=1).astype(np.int64)
    return Skeleton(positions=read_only(positions), parents=read_only(parents),
                    names=tuple(roles), surface_distance=read_only(depth),
                    force=read_only(np.full(len(roles), np.nan)),
                    edges=read_only(edges.reshape(-1, 2)), roles=tuple(roles))
