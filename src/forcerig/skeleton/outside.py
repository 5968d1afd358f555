"""How much of each bone runs outside the mesh, by winding numbers, and the warning when too
much does."""

from __future__ import annotations

import warnings

import numpy as np

from ..core.errors import OptionError
from ..voxels.winding import winding_numbers
from ..voxels.surface import mark_surface


class BonesOutsideWarning(UserWarning):
    """Some bones of a skeleton run outside the mesh for more than a quarter of their length."""


#: A bone is *outside* when more than this fraction of its length lies outside the mesh
#: (:func:`bones_outside`): the rule issue 11 states ("more than a quarter outside").
OUTSIDE_FRACTION = 0.25


def bones_outside(positions: np.ndarray, bones: np.ndarray, vertices: np.ndarray,
                  faces: np.ndarray, *, step: float, grid=None,
                  shortest: np.ndarray | None = None, surface=None,
                  winding=None) -> np.ndarray:
    """The fraction of each bone's straight segment that lies outside the mesh.

    Each segment is cut into ``ceil(length / step)`` equal pieces (at least one) and the
    middle of each piece is tested: it is inside when the generalised winding number of the
    surface there exceeds 1/2 (:func:`forcerig.voxels.winding.winding_numbers`, the voxeliser's own
    test), so a segment that runs through a part thinner than a voxel counts as inside, and
    one that crosses air between two limbs as outside. Without ``grid`` every middle is
    evaluated, and the result is exact up to ``step``. With ``grid`` and ``shortest``, a
    middle in an interior voxel no farther from the voxel's centre than the centre's
    shortest distance to the surface is inside (the ball around the centre is), and only the
    other middles are evaluated, in one call: bones deep inside cost no winding number. With
    ``surface`` too, a middle in a voxel no triangle meets takes its voxel's verdict (interior
    or not: the surface does not cross the voxel), so only middles in voxels the surface
    crosses are evaluated.

    Parameters
    ----------
    positions : (j, 3) float
        Joint positions, in the frame of ``vertices`` (and of ``grid``, when given: unit).
    bones : (b, 2) int
        Pairs of joint indices.
    vertices : (n, 3) float
    faces : (m, 3) int
    step : float
        Longest piece a segment is cut into, in the units of ``positions`` (a quarter voxel
        in the skeleton stage).
    grid : Grid, optional
        The voxel grid of the same model, in the same frame.
    shortest : (k,) float, optional
        With ``grid``: the shortest distance to the surface from each interior voxel's centre
        (``ForceField.shortest``); a lower bound is safe, an upper bound may count a point
        within it of the surface as inside.
    surface : (nx, ny, nz) bool or callable, optional
        With ``grid``: the voxels whose closed cube meets a triangle, or a function returning
        them, called only when a middle needs it (:func:`surface_voxels`).
    winding : callable, optional
        ``winding(points) -> (k,) float``, the winding numbers of this surface at ``points``
        ((k, 3) float), when the caller keeps one tree for several calls
        (:func:`forcerig.voxels.winding.winding_tree`); by default each call builds its own.

    Returns
    -------
    (b,) float64
        In [0, 1]; 0 for a bone of zero length whose joint is inside.

    References
    ----------
    .. [1] Jacobson, Kavan, Sorkine-Hornung. Robust Inside-Outside Segmentation using
       Generalized Winding Numbers. SIGGRAPH 2013.
    """
    if winding is None:
        def winding(queries):
            return winding_numbers(vertices, faces, queries)

    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    bones = np.asarray(bones, dtype=np.int64).reshape(-1, 2)
    if not step > 0:
        raise OptionError(f"step must be > 0, got {step!r}")
    if len(bones) == 0:
        return np.zeros(0)
    starts, ends = positions[bones[:, 0]], positions[bones[:, 1]]
    lengths = np.linalg.norm(ends - starts, axis=1)
    pieces = np.maximum(np.ceil(lengths / step), 1).astype(np.int64)
    owner = np.repeat(np.arange(len(bones)), pieces)
    first = np.cumsum(pieces) - pieces
    t = (np.arange(len(owner)) - first[owner] + 0.5) / pieces[owner]
    points = starts[owner] + t[:, None] * (ends - starts)[owner]
    outside = np.ones(len(points), dtype=bool)
    if grid is not None and shortest is not None:
        # voxel_of clips to the grid, whose border voxels are never interior.
        row = grid.row_index[tuple(grid.voxel_of(points).T)]
        inner = np.flatnonzero(row >= 0)
        offset = points[inner] - grid.centers[row[inner]]
        ball = np.sqrt((offset * offset).sum(axis=1)) <= np.asarray(shortest)[row[inner]]
        outside[inner[ball]] = False
        if surface is not None and outside.any():
            mask = surface() if callable(surface) else surface
            unsure = np.flatnonzero(outside)
            free = ~mask[tuple(grid.voxel_of(points[unsure]).T)]
            outside[unsure[free & (row[unsure] >= 0)]] = False   # an interior voxel, all in
            decided = np.zeros(len(points), dtype=bool)
            decided[unsure[free]] = True
            ask = np.flatnonzero(outside & ~decided)
            if len(ask):
                w = winding(points[ask])
                outside[ask[w > 0.5]] = False
            return np.bincount(owner, weights=outside, minlength=len(bones)) / pieces
    if outside.any():
        w = winding(points[outside])
        outside[np.flatnonzero(outside)[w > 0.5]] = False
    return np.bincount(owner, weights=outside, minlength=len(bones)) / pieces


def surface_voxels(vertices: np.ndarray, faces: np.ndarray, grid) -> np.ndarray:
    """``(nx, ny, nz) bool``: the voxels of ``grid`` whose closed cube meets a triangle of
    ``(vertices, faces)`` (unit), by the voxeliser's exact triangle-box test."""
    mask = np.zeros(tuple(grid.shape), dtype=bool)
    mark_surface(np.ascontiguousarray(vertices, dtype=np.float64),
                  np.ascontiguousarray(faces, dtype=np.int64),
                  np.asarray(grid.origin, dtype=np.float64), float(grid.voxel_size), mask)
    return mask


def warn_bones_outside(parents: np.ndarray, outside, source, part: np.ndarray) -> None:
    """Warn (:class:`BonesOutsideWarning`) when bones of the tree run outside the mesh for
    more than :data:`OUTSIDE_FRACTION` of their length, saying how many, and how many of
    those join parts the voxels do not connect (``part``, each joint's voxel part): the rig is
    still returned, but an animator should know that those bones cross air."""
    child = np.flatnonzero(parents >= 0)
    if len(child) == 0:
        return
    fractions = outside(np.stack([child, parents[child]], axis=1))
    leaving = fractions > OUTSIDE_FRACTION
    n = int(np.count_nonzero(leaving))
    if n:
        links = int(np.count_nonzero(leaving & (part[child] != part[parents[child]])))
        name = f"{source}: " if source else ""
        between = (f", {links} of them between parts the voxels do not connect (parts modelled "
                   f"apart, or joined only by something thinner than a voxel)") if links else ""
        warnings.warn(f"{name}{n} of {len(child)} bones run outside the mesh for more than "
                      f"{OUTSIDE_FRACTION:.0%} of their length (the worst "
                      f"{float(fractions.max()):.0%}){between}; a smaller voxel size may keep "
                      f"bones in thin parts inside", BonesOutsideWarning, stacklevel=3)
