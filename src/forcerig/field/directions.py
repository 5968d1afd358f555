"""Stage 3: about a hundred ray directions spread over the sphere, and their weights (paper §3.1,
ref. [1])."""

from __future__ import annotations

import numpy as np

from ..core.defaults import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS, DIRECTION_SETS
from ..core.errors import OptionError


def sphere_directions(n: int = DEFAULT_N_RAYS) -> np.ndarray:
    """Unit vectors on a spherical Fibonacci lattice: evenly spread and deterministic.

    Point ``i`` sits at height ``z = 1 - (2 i + 1) / n`` and turns by the golden angle from
    point ``i - 1``, so every direction stands for the same area of the sphere.

    Parameters
    ----------
    n : int
        Number of directions, at least 1.

    Returns
    -------
    (n, 3) float64
        Unit vectors.

    Raises
    ------
    OptionError
        ``n`` is not a positive integer.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 and its ref. [1] (Topics on Sphere Distributions).
    .. [2] Gonzalez. Measurement of areas on a sphere using Fibonacci and latitude-longitude
       lattices. Mathematical Geosciences 42, 2010.
    """
    n = _checked_count(n)
    i = np.arange(n, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / n
    radius = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    golden_angle = np.pi * (3.0 - np.sqrt(5.0))
    phi = golden_angle * i
    out = np.stack([radius * np.cos(phi), radius * np.sin(phi), z], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def lattice_steps(n: int = DEFAULT_N_RAYS) -> np.ndarray:
    """About ``n`` integer directions: every primitive vector of ``{-M..M}^3``.

    A primitive vector (components with no common divisor) is the smallest voxel step along
    its line, so a ray from one voxel centre along it passes through other voxel centres
    every ``|step|`` voxels, and they all see the same first hit beyond them. ``M`` is the
    one whose count is nearest ``n``: 26 directions at ``M = 1``, 98 at 2 (the default's
    "about 100"), 290 at 3. The set is mapped onto itself by every symmetry of the cube
    (axis swaps and mirrors), so a model symmetric about a grid plane gets a symmetric field.

    Parameters
    ----------
    n : int
        The number of directions wanted, at least 1.

    Returns
    -------
    (m, 3) int64
        The steps, in lexicographic order; ``m`` is the count nearest ``n``.

    Raises
    ------
    OptionError
        ``n`` is not a positive integer.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1: about 100 evenly spread rays from every interior point.
    """
    n = _checked_count(n)
    best = None
    for m in range(1, 64):
        steps = _primitive_steps(m)
        if best is not None and abs(len(steps) - n) >= abs(len(best) - n):
            break
        best = steps
    return best.copy()


def solid_angle_weights(directions: np.ndarray) -> np.ndarray:
    """Each direction's share of the sphere, as a weight of mean 1 (paper §3.1).

    The force sums over about 100 directions what is an integral over the sphere; where the
    directions are not evenly spread (the lattice's are 0.6-1.6 of the mean spacing apart),
    a ray stands for its spherical Voronoi cell. Directions that a symmetry of the set maps
    onto each other (those with the same sorted absolute components) get their cells' mean,
    so symmetric directions weigh exactly the same.

    Parameters
    ----------
    directions : (m, 3) float
        Distinct unit vectors (at least 4, not all on one great circle).

    Returns
    -------
    (m,) float64
        Weights summing to ``m``.

    References
    ----------
    .. [1] Caroli et al. Robust and efficient Delaunay triangulations of points on or close to
       a sphere. SEA 2010 (the spherical Voronoi diagram of ``scipy.spatial``).
    """
    from scipy.spatial import SphericalVoronoi

    directions = np.asarray(directions, dtype=np.float64)
    areas = SphericalVoronoi(directions).calculate_areas()
    _, shape, count = np.unique(np.sort(np.round(np.abs(directions), 12), axis=1), axis=0,
                                return_inverse=True, return_counts=True)
    shape = shape.ravel()
    areas = np.bincount(shape, weights=areas)[shape] / count[shape]
    return areas * (len(directions) / areas.sum())


def ray_directions(kind: str = DEFAULT_DIRECTIONS, n: int = DEFAULT_N_RAYS):
    """The force's ray directions and their weights (paper §3.1).

    Parameters
    ----------
    kind : {"lattice", "fibonacci"}
        ``lattice`` (:func:`lattice_steps`, weighted by :func:`solid_angle_weights`) or
        ``fibonacci`` (:func:`sphere_directions`, every weight 1: exactly ``n`` rays of equal
        area).
    n : int
        About how many directions.

    Returns
    -------
    directions : (m, 3) float64
        Unit vectors s_i.
    weights : (m,) float64
        w_i, mean 1.
    steps : (m, 3) int64 or None
        The lattice steps the directions point along (``lattice`` only).

    Raises
    ------
    OptionError
        An unknown ``kind`` or a bad ``n``.
    """
    if kind == "fibonacci":
        directions = sphere_directions(n)
        return directions, np.ones(len(directions)), None
    if kind == "lattice":
        steps = lattice_steps(n)
        directions = steps / np.linalg.norm(steps, axis=1, keepdims=True)
        return directions, solid_angle_weights(directions), steps
    raise OptionError(f"directions must be one of {', '.join(DIRECTION_SETS)}, got {kind!r}")


def _checked_count(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise OptionError(f"the number of ray directions must be a positive integer, got {n!r}")
    return int(n)


def _primitive_steps(m: int) -> np.ndarray:
    """Every vector of ``{-m..m}^3`` whose components have greatest common divisor 1."""
    axis = np.arange(-m, m + 1)
    steps = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    return steps[np.gcd.reduce(np.abs(steps), axis=1) == 1].astype(np.int64)
