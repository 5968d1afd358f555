"""Stage 7: joint candidates, the local minima of the force magnitude (paper §3.3).

"For each point we compare its force magnitude with the 26 neighbors. We mark the local minimum
points as the skeleton joint candidates." Only interior points count as neighbours: a point on
the skin of the voxel model is compared with the interior points around it, not with the empty
space outside, where there is no force.

A strict minimum (lower than every interior neighbour) is a candidate. A *plateau* (a
26-connected set of points with exactly the same magnitude, such as the centre of a perfectly
symmetric shape sampled on a symmetric grid) is a minimum when every interior point next to it is
higher; it gives exactly one candidate, its first point in C order of the grid, so that the
result does not depend on anything but the field.
"""

from __future__ import annotations

import numba
import numpy as np

from ..core.errors import InputError

__all__ = ["force_minima", "joint_candidates"]


def force_minima(interior: np.ndarray, magnitude: np.ndarray) -> np.ndarray:
    """Voxels whose force magnitude is a local minimum among their 26 interior neighbours.

    Parameters
    ----------
    interior : (nx, ny, nz) bool
        Interior voxels.
    magnitude : (nx, ny, nz) float
        Force magnitude; only read where ``interior`` is True. NaN is not allowed there.

    Returns
    -------
    (c, 3) int64
        Grid indices of the candidates, in C order of the grid. A strict minimum gives itself;
        a plateau of equal magnitude whose interior neighbours are all higher gives its first
        voxel in C order, once.

    Raises
    ------
    InputError
        If the shapes differ or an interior magnitude is NaN.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3, first paragraph (26-neighbour local minima).
    """
    interior = np.asarray(interior, dtype=np.bool_)
    magnitude = np.asarray(magnitude, dtype=np.float64)
    if interior.ndim != 3 or interior.shape != magnitude.shape:
        raise InputError(
            f"interior {interior.shape} and magnitude {magnitude.shape} must be the same 3-D shape")
    if np.isnan(magnitude[interior]).any():
        raise InputError("the force magnitude is NaN at an interior voxel")
    # np.pad by slice assignment (the same arrays, for less).
    padded_inside = np.zeros(tuple(n + 2 for n in interior.shape), dtype=np.bool_)
    padded_inside[1:-1, 1:-1, 1:-1] = interior
    padded_force = np.full(padded_inside.shape, np.inf)
    padded_force[1:-1, 1:-1, 1:-1] = np.where(interior, magnitude, np.inf)
    flat = _minima(padded_inside, padded_force)
    index = np.stack(np.unravel_index(flat, padded_inside.shape), axis=1) - 1
    return index.astype(np.int64)


def joint_candidates(field) -> np.ndarray:
    """Indices of the force field's points that are joint candidates (paper §3.3).

    Parameters
    ----------
    field : ForceField

    Returns
    -------
    (c,) int64
        Indices into ``field.grid.voxels`` (and ``field.magnitude``), ascending.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3, first paragraph.
    """
    grid = field.grid
    minima = force_minima(grid.interior, field.to_grid(field.magnitude, fill=np.inf))
    return point_index(grid, minima)


def point_index(grid, voxels: np.ndarray) -> np.ndarray:
    """Map ``(c, 3)`` grid indices of interior voxels to their rows in ``grid.voxels``.

    Parameters
    ----------
    grid : Grid
    voxels : (c, 3) int

    Returns
    -------
    (c,) int64
    """
    rows = grid.row_index[tuple(np.asarray(voxels, dtype=np.int64).T)].astype(np.int64)
    if (rows < 0).any():
        raise InputError("a voxel given is not interior")
    return rows


@numba.njit(cache=True)
def neighbour_offsets(stride_x, stride_y):
    """``(26,) int64`` flat-index steps to the 26 neighbours of a voxel in a C-ordered grid
    whose x and y strides are ``stride_x`` and ``stride_y`` (z's is 1)."""
    offsets = np.empty(26, dtype=np.int64)
    n = 0
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                if dx != 0 or dy != 0 or dz != 0:
                    offsets[n] = dx * stride_x + dy * stride_y + dz
                    n += 1
    return offsets


@numba.njit(cache=True)
def _minima(inside, force):
    """Flat indices (into the padded grid) of strict minima and one voxel per minimal plateau."""
    nx, ny, nz = inside.shape
    sy = nz
    sx = ny * nz
    offsets = neighbour_offsets(sx, sy)
    inside_flat = inside.ravel()
    force_flat = force.ravel()
    total = inside_flat.size
    # 0: not yet seen; 1: has a lower neighbour; 2: lowest with an equal neighbour; 3: strict.
    state = np.zeros(total, dtype=np.uint8)
    for p in range(total):
        if not inside_flat[p]:
            continue
        f = force_flat[p]
        lower = False
        equal = False
        for o in offsets:
            q = p + o
            if inside_flat[q]:
                g = force_flat[q]
                if g < f:
                    lower = True
                    break
                if g == f:
                    equal = True
        state[p] = 1 if lower else (2 if equal else 3)

    result = np.empty(total, dtype=np.int64)
    n_result = 0
    visited = np.zeros(total, dtype=np.bool_)
    stack = np.empty(total, dtype=np.int64)
    for p in range(total):
        if state[p] == 3:
            result[n_result] = p
            n_result += 1
        elif state[p] == 2 and not visited[p]:
            # Flood the plateau of voxels with exactly this magnitude; it is a minimum when no
            # member has a lower neighbour. p is its first voxel in C order (the scan order).
            f = force_flat[p]
            visited[p] = True
            stack[0] = p
            top = 1
            is_minimum = True
            while top > 0:
                top -= 1
                q = stack[top]
                if state[q] == 1:
                    is_minimum = False
                for o in offsets:
                    r = q + o
                    if inside_flat[r] and not visited[r] and force_flat[r] == f:
                        visited[r] = True
                        stack[top] = r
                        top += 1
            if is_minimum:
                result[n_result] = p
                n_result += 1
    return result[:n_result]
