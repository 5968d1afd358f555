"""Stage 8: the paper's modified thinning, ordered by force (paper §3.3).

"We remove points from the ones with higher force value toward the ones with lower force value
until there is no more points can be removed", and a point is never removed when

1. it is a joint candidate, or
2. after it is removed, its 26 neighbours would be divided into two or more parts.

Rule 2 checks *local* connectivity only, so a donut keeps an O-shaped loop. Three additions make
it work on voxel models, each a keyword of :func:`thin`:

``border_only``
    Rule 2 alone also lets a point deep inside a solid go (its full neighbourhood is one part)
    and so punches cavities and tunnels. Each pass removes only *border* points, those with a
    6-neighbour outside the remaining set when the pass starts, so thinning eats from the surface
    inward as the paper describes (a traditional thinning "removes undesired points from the
    surface toward inside").
``keep_holes``
    Rule 2 counts the parts of the remaining points only; a point of a one-voxel sheet has its
    eight sheet neighbours in one part and would be removed, opening a hole in the sheet and so a
    loop in the skeleton of a shape that has none. With ``keep_holes`` a point is also kept when
    the empty space around it would change (its empty 18-neighbours that touch it by a face must
    form exactly one 6-connected part): together with rule 2 this is the simple-point test of
    digital topology (26-connected points, 6-connected space), which never changes the number
    of parts, tunnels or cavities. Sheets then shrink from their rims to curves instead of
    staying as sheets of joint candidates.
``keep_ends``
    Without it the end of a limb, having one neighbour left, is always removable and every limb
    shrinks back to the nearest candidate (a capsule becomes one point). With it a point with
    exactly one remaining 26-neighbour is kept, so curves keep their full length.
``end_isolation``
    With ``keep_ends``, keep an end only when few other points remain within two voxels of it:
    a limb's curve sticking out alone is kept, a one-neighbour point on the ragged rim of a thin
    sheet is not.

Peeling from the surface inward reaches a limb's axis near its tip only once the tip has been
peeled back as far as the sides, so curves end about one limb radius short of the centre of a
round cap (:func:`forcerig.skeleton.extend_leaves` moves the end joint back out).
"""

from __future__ import annotations

import numba
import numpy as np

from .candidates import neighbour_offsets
from ..core.defaults import KEEP_EVERY_END
from ..core.errors import InputError
from ..core.kernels import stable_order

__all__ = ["thin", "neighbour_counts", "label", "KEEP_EVERY_END", "END_ISOLATION"]

#: The skeleton's ``end_isolation`` (``method="forcerig"``; the paper's thinning keeps every
#: end, :data:`KEEP_EVERY_END`): a curve end is kept only when at most this many other points
#: remain in the 5x5x5 box around it, so a thin sheet shrinks to its few long curves. At
#: :data:`KEEP_EVERY_END` instead, on the 62 artist-rigged models (``benchmarks/ablation.py``):
#: 53 models change, the median joint ratio goes 1.33 -> 1.48 times the artist's, 17 models
#: above twice instead of 13, the worst CD-J2J 0.103 -> 0.122 (kaykit_mage), stricter
#: precision 0.625 -> 0.610, for a median CD-J2J 0.0470 -> 0.0472; 17 of the 19 meshes of
#: ``../shared/data/meshes`` change (fertility 36 -> 50 joints, ogre 36 -> 49, homer 22 -> 31).
END_ISOLATION = 3


def _cube_tables():
    """Adjacency bit masks inside the 3x3x3 cube, positions numbered (dx+1)*9 + (dy+1)*3 + (dz+1):
    bit j of mask i is set when position j is a 26- (or, within the 18-neighbourhood,
    6-) neighbour of position i; the centre (13) is nobody's neighbour."""
    offsets = np.array([(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)])
    diff = np.abs(offsets[:, None, :] - offsets[None, :, :])
    chebyshev = diff.max(axis=2)
    manhattan = diff.sum(axis=2)
    adjacent26 = (chebyshev == 1)
    adjacent6 = (manhattan == 1)
    adjacent26[13, :] = adjacent26[:, 13] = False
    adjacent6[13, :] = adjacent6[:, 13] = False
    in18 = np.abs(offsets).sum(axis=1) <= 2
    adjacent6 &= in18[:, None] & in18[None, :]

    def masks(adjacent):
        return np.array([sum(1 << int(j) for j in np.flatnonzero(adjacent[i]))
                         for i in range(27)], dtype=np.int64)

    face = np.array([4, 10, 12, 14, 16, 22], dtype=np.int64)
    in18[13] = False
    n18 = int(sum(1 << int(j) for j in np.flatnonzero(in18)))
    return masks(adjacent26), masks(adjacent6), face, n18


_ADJ26, _ADJ6, _FACES, _N18_INT = _cube_tables()
#: Bit mask of the 18-neighbourhood (faces and edges) of the cube's centre, centre excluded.
_N18 = np.int64(_N18_INT)


def thin(interior: np.ndarray, magnitude: np.ndarray, keep: np.ndarray, *,
         border_only: bool = True, keep_holes: bool = True, keep_ends: bool = True,
         end_isolation: int) -> np.ndarray:
    """Thin the interior voxels in order of decreasing force (paper §3.3).

    Parameters
    ----------
    interior : (nx, ny, nz) bool
        The points to thin.
    magnitude : (nx, ny, nz) float
        Force magnitude; read where ``interior`` is True. Higher goes first; ties go in C order.
    keep : (nx, ny, nz) bool
        Points never removed (rule 1: the joint candidates).
    border_only : bool
        Remove only points with a 6-neighbour outside the set at the start of each pass.
    keep_holes : bool
        Also keep points whose removal would change the empty space around them (simple-point
        test), so no hole or loop appears.
    keep_ends : bool
        Keep points with exactly one remaining 26-neighbour (curve ends).
    end_isolation : int
        With ``keep_ends``, keep an end only when at most this many other points remain in
        the 5x5x5 box around it: the end of a curve that sticks out alone (a limb) is kept,
        while the many one-neighbour points on the ragged rim of a thin sheet, which still
        has its other points around them, are not and the sheet shrinks to its few long
        curves. :data:`forcerig.core.defaults.KEEP_EVERY_END` (the whole box, 124) keeps every
        end; the skeleton's value is :data:`END_ISOLATION`.

    Returns
    -------
    (nx, ny, nz) bool
        The remaining points: a subset of ``interior`` holding every ``keep`` voxel that is
        interior.

    Raises
    ------
    InputError
        If the shapes differ.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3, second paragraph (modified thinning, rules 1 and 2).
    """
    interior = np.asarray(interior, dtype=np.bool_)
    magnitude = np.asarray(magnitude, dtype=np.float64)
    keep = np.asarray(keep, dtype=np.bool_)
    if interior.ndim != 3 or interior.shape != magnitude.shape or interior.shape != keep.shape:
        raise InputError(
            f"interior {interior.shape}, magnitude {magnitude.shape} and keep {keep.shape} must "
            "be the same 3-D shape")
    # Two layers of padding: the end test looks two voxels out.
    # (Padding by slice assignment, and the points and their forces in C order of either
    # grid: the same arrays as np.pad and indexing the padded force, for less.)
    padded = _padded(interior, 2)
    present = padded.astype(np.uint8)
    protected = _padded(keep & interior, 2)
    flat = np.flatnonzero(padded)
    force = magnitude[interior]
    # Highest force first; a stable sort keeps C order among equal forces (determinism).
    order = flat[np.argsort(-force, kind="stable")]
    _thin(present, protected.ravel(), order, border_only, keep_holes, keep_ends,
          int(end_isolation), _FACES)
    return present[2:-2, 2:-2, 2:-2].astype(np.bool_)


def _padded(a: np.ndarray, width: int) -> np.ndarray:
    """``np.pad(a, width)`` (zeros all round) of a 3-D array."""
    out = np.zeros(tuple(n + 2 * width for n in a.shape), dtype=a.dtype)
    out[width:-width, width:-width, width:-width] = a
    return out


def neighbour_counts(points: np.ndarray) -> np.ndarray:
    """Number of 26-neighbours of each voxel of a set.

    Parameters
    ----------
    points : (nx, ny, nz) bool

    Returns
    -------
    (nx, ny, nz) int64
        The count at each voxel of ``points``; 0 elsewhere.
    """
    from scipy import ndimage

    points = np.asarray(points, dtype=np.bool_)
    kernel = np.ones((3, 3, 3), dtype=np.int64)
    kernel[1, 1, 1] = 0
    counts = ndimage.convolve(points.astype(np.int64), kernel, mode="constant", cval=0)
    return np.where(points, counts, 0)


@numba.njit(cache=True)
def _crowd(present, p, sx, sy):
    """Points other than p remaining in the 5x5x5 box around p."""
    count = 0
    for dx in range(-2, 3):
        for dy in range(-2, 3):
            for dz in range(-2, 3):
                count += present[p + dx * sx + dy * sy + dz]
    return count - present[p]


def _layer_masks():
    """Bit masks of the 3x3x3 cube's positions (numbered as in :func:`_cube_tables`) with
    offset -1 or +1 along z, y and x: what may not shift further that way."""
    index = np.arange(27)
    masks = []
    for coordinate in (index % 3, (index // 3) % 3, index // 9):
        for value in (0, 2):
            masks.append(int(sum(1 << int(i) for i in np.flatnonzero(coordinate == value))))
    return tuple(np.int64(m) for m in masks)


_Z_LOW, _Z_HIGH, _Y_LOW, _Y_HIGH, _X_LOW, _X_HIGH = _layer_masks()


@numba.njit(cache=True, inline="always")
def _spread(bits, step, low, high):
    """``bits`` and their neighbours one step along an axis (``step`` 1, 3 or 9 positions)."""
    return bits | ((bits & ~high) << step) | ((bits & ~low) >> step)


@numba.njit(cache=True)
def _grow26(seed, allowed):
    """Bits of ``allowed`` 26-connected to ``seed`` (bit masks of the 3x3x3 cube).

    The 26-neighbourhood is the product of one step along each axis, so each round dilates
    the frontier by bit shifts along z, y and x in turn instead of OR-ing a table row per bit.
    """
    seen = seed
    frontier = seed
    while frontier:
        grown = _spread(frontier, 1, _Z_LOW, _Z_HIGH)
        grown = _spread(grown, 3, _Y_LOW, _Y_HIGH)
        grown = _spread(grown, 9, _X_LOW, _X_HIGH)
        frontier = grown & allowed & ~seen
        seen |= frontier
    return seen


@numba.njit(cache=True)
def _grow6(seed, allowed):
    """Bits of ``allowed`` 6-connected to ``seed`` (one step along one axis at a time)."""
    seen = seed
    frontier = seed
    while frontier:
        grown = (_spread(frontier, 1, _Z_LOW, _Z_HIGH) | _spread(frontier, 3, _Y_LOW, _Y_HIGH)
                 | _spread(frontier, 9, _X_LOW, _X_HIGH))
        frontier = grown & allowed & ~seen
        seen |= frontier
    return seen


@numba.njit(cache=True)
def _removable(present, p, sx, sy, keep_holes, keep_ends, end_isolation, faces):
    """Rule 2 (and the hole and end rules) for the point at flat index p."""
    points = np.int64(0)
    n_points = 0
    i = 0
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                if i != 13 and present[p + dx * sx + dy * sy + dz]:
                    points |= np.int64(1) << i
                    n_points += 1
                i += 1
    if n_points == 0:
        return False  # an isolated point is a part of its own: removing it loses the part
    if keep_ends and n_points == 1:
        if end_isolation >= KEEP_EVERY_END or _crowd(present, p, sx, sy) <= end_isolation:
            return False
    # Rule 2: the remaining 26-neighbours must form exactly one 26-connected part.
    lowest = points & -points
    if _grow26(lowest, points) != points:
        return False
    if not keep_holes:
        return True
    # Empty space: the empty 18-neighbours 6-connected to a face neighbour must be one part.
    empty = ~points & _N18
    parts = 0
    seen = np.int64(0)
    for f in range(6):
        bit = np.int64(1) << faces[f]
        if (empty & bit) and not (seen & bit):
            parts += 1
            if parts > 1:
                return False
            seen |= _grow6(bit, empty)
    return parts == 1


@numba.njit(cache=True)
def _thin(present, protected, order, border_only, keep_holes, keep_ends, end_isolation, faces):
    """Passes over the points in force order until a pass removes nothing; edits ``present``.

    A pass tests, in force order, the border points (at its start) among the points whose
    26-neighbourhood changed in the previous pass (all points in the first pass): whether a
    point may go depends only on its 26-neighbours, and on its 5x5x5 box for the end rule,
    where removals can only turn "may go" into "kept", so a point kept once stays kept until a
    26-neighbour goes. This gives the same result as re-testing every point in every pass.
    """
    nx, ny, nz = present.shape
    sy = nz
    sx = ny * nz
    flat = present.ravel()
    total = flat.size
    rank = np.full(total, -1, dtype=np.int64)
    for i in range(len(order)):
        rank[order[i]] = i
    offsets = neighbour_offsets(sx, sy)
    current = np.empty(len(order), dtype=np.int64)
    n_current = 0
    for i in range(len(order)):
        if not protected[order[i]]:
            current[n_current] = order[i]
            n_current += 1
    tests = np.empty(len(order), dtype=np.int64)
    removed = np.empty(len(order), dtype=np.int64)
    listed = np.zeros(total, dtype=np.bool_)
    while n_current > 0:
        n_tests = 0
        for i in range(n_current):
            p = current[i]
            if not border_only or (flat[p - 1] == 0 or flat[p + 1] == 0 or flat[p - sy] == 0
                                   or flat[p + sy] == 0 or flat[p - sx] == 0
                                   or flat[p + sx] == 0):
                tests[n_tests] = p
                n_tests += 1
        n_removed = 0
        for i in range(n_tests):
            p = tests[i]
            if _removable(flat, p, sx, sy, keep_holes, keep_ends, end_isolation, faces):
                flat[p] = 0
                removed[n_removed] = p
                n_removed += 1
        if n_removed == 0:
            break
        n_current = 0
        for i in range(n_removed):
            p = removed[i]
            for o in offsets:
                q = p + o
                if flat[q] and not protected[q] and not listed[q]:
                    listed[q] = True
                    current[n_current] = q
                    n_current += 1
        keys = np.empty(n_current, dtype=np.int64)
        for i in range(n_current):
            listed[current[i]] = False
            keys[i] = rank[current[i]]
        # Ranks are distinct, so any sort gives np.argsort's order.
        by_rank = stable_order(keys)
        for i in range(n_current):
            tests[i] = current[by_rank[i]]
        for i in range(n_current):
            current[i] = tests[i]


def label(mask: np.ndarray, connectivity: int = 26) -> tuple[np.ndarray, int]:
    """Label the 26- or 6-connected parts of a voxel set (``scipy.ndimage.label``).

    Parts are numbered 1, 2, ... by their first voxel in C order.

    Parameters
    ----------
    mask : (nx, ny, nz) bool
    connectivity : {26, 6}

    Returns
    -------
    labels : (nx, ny, nz) int32
        0 outside the set.
    n : int
        Number of parts.
    """
    if connectivity not in (6, 26):
        raise ValueError(f"connectivity must be 6 or 26, got {connectivity!r}")
    from scipy import ndimage

    structure = ndimage.generate_binary_structure(3, 3 if connectivity == 26 else 1)
    labels, n = ndimage.label(np.asarray(mask, dtype=np.bool_), structure=structure)
    return labels, int(n)
