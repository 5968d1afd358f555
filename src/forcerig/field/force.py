"""Stages 4-6: the ray scene and the repulsive force field over the model's interior (paper §3.1,
§3.2), refined where the grid misses thin parts (§5).

:func:`voxelize_interior` (stage 2), :func:`ray_scene` (4), :func:`cast_rays` (5) and
:func:`refine_thin_parts` (6) are the stages the pipeline calls one by one
(:func:`forcerig.pipeline.field_with`; :func:`forcerig.force_field` runs stages 1-6 at once). Rays whose first hit may be on a face buried inside the
solid are followed on by :mod:`forcerig.field.buried`.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .buried import (BURIED_RAYS_PER_PASS, Solid, buried_check, follow_buried,
                     maybe_buried_faces)
from ..core.compiled import kernel
from ..core.defaults import (DEFAULT_BACKEND, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                             DEFAULT_OCTREE_LEVEL, DEFAULT_VOXEL_SIZE, ray_threads)
from ..core.errors import InputError
from ..core.options import check_max_refinement
from ..voxels.memory import check_memory
from .rays import build_scene
from ..core.results import ForceField, Grid
from ..core.timing import StageClock
from ..voxels.refine import refine_field
from ..voxels.unrefined import warn_unrefined
from ..voxels.voxelize import voxelize

#: Rays cast per batch: the per-batch arrays (origins, distances, inverse squares) stay near
#: the caches, which measured 5-10% faster than 2**21-ray batches, while a batch still spans
#: many of the Embree backend's thread chunks.
RAYS_PER_BATCH = 1 << 19

#: Point-direction pairs resolved together on the lattice (:func:`cast_lattice_force_rays`):
#: a block of that many float64 distances (32 MB) is the most it holds at once.
PAIRS_PER_BLOCK = 1 << 22

#: Threads for the lattice's bookkeeping kernels (compiled without the GIL), as many as the
#: Embree backend casts with.
THREADS = ray_threads()

#: Below this many items a kernel runs on one thread: a pool costs more than it saves.
ITEMS_PER_THREAD = 1 << 14


def voxelize_interior(model, voxel_size: float = DEFAULT_VOXEL_SIZE,
                      memory_limit=DEFAULT_MEMORY_LIMIT, *, warn: bool = True) -> Grid:
    """Stage 2: voxelise ``model`` and find its interior voxel centres (paper §3.1), refusing
    a grid with no interior and a run that would not fit in ``memory_limit``.

    Parameters
    ----------
    model : Model
    voxel_size : float
        The paper's *Voxel-Size*, a fraction of the unit cube.
    memory_limit : int
        Bytes (``RigOptions.memory_limit``). Checked before voxelising
        (:func:`forcerig.voxels.voxelize.voxelize`) and again, with the interior's real size,
        for the stages after it (the binding's with an assumed joint count;
        :func:`forcerig.rig` checks it again with the real one).
    warn : bool
        Warn of parts thinner than a voxel (when no refinement will give them joints).

    Returns
    -------
    Grid

    Raises
    ------
    InputError
        No voxel centre lies inside the mesh at this voxel size.
    OptionError
        The run would not fit in ``memory_limit``.
    """
    grid = voxelize(model, voxel_size, memory_limit, warn=warn)
    if grid.n_interior == 0:
        raise InputError(
            f"no voxel centre lies inside the mesh at voxel size {voxel_size:.4g}: the model is "
            "thinner than a voxel everywhere, or not closed; use a smaller voxel size",
            model.source,
        )
    check_memory(model, voxel_size, memory_limit, interior=grid.n_interior)
    return grid


@dataclass(frozen=True, eq=False)
class RayScene:
    """Stage 4: what the rays are cast against (paper §3.2).

    Attributes
    ----------
    scene : ray scene from :func:`forcerig.field.rays.build_scene`
        Over every face of the model but those certainly buried inside the solid
        (``Grid.skin_faces``).
    faces : (f,) int64
        The model's face of each face of ``scene``.
    maybe_buried : (f,) bool or None
        Per face of ``scene``: a hit on it may be inside the solid and is followed on
        (:func:`forcerig.field.buried.maybe_buried_faces`); None when no face may be buried.
    solid : Solid or tuple
        The whole model to follow such rays through: a :class:`~forcerig.field.buried.Solid`
        when a face may be buried, else ``(vertices, faces, part)``.
    """

    scene: object
    faces: np.ndarray
    maybe_buried: np.ndarray | None
    solid: object

    @property
    def backend(self) -> str:
        return self.scene.backend


def ray_scene(model, grid: Grid, *, backend: str = DEFAULT_BACKEND,
              octree_level: int = DEFAULT_OCTREE_LEVEL) -> RayScene:
    """Stage 4: the ray scene (the octree of paper §3.2 at *Octree-Level*, or Embree) over
    every face but those certainly buried, and the faces whose hits must be followed on.

    Parameters
    ----------
    model : Model
    grid : Grid
        Its ``skin_faces`` say which faces are certainly buried.
    backend : {"auto", "embree", "octree"}
    octree_level : int
        The paper's *Octree-Level* (used by the ``octree`` backend).

    Returns
    -------
    RayScene
    """
    kept = np.flatnonzero(grid.skin_faces)
    scene = build_scene(model.vertices, model.faces[kept], backend=backend,
                        octree_level=octree_level)
    maybe = maybe_buried_faces(model, grid)
    solid = (model.vertices, model.faces, model.part)
    if maybe is not None and maybe.any():
        # Made once for the base grid and every fine one (each cast would make it).
        solid = Solid(*solid, scene.backend)
    return RayScene(scene=scene, faces=kept, maybe_buried=None if maybe is None else maybe[kept],
                    solid=solid)


def cast_rays(model, grid: Grid, rays, scene: RayScene, *, progress=None) -> ForceField:
    """Stage 5: shoot the rays from every interior point of ``grid`` and sum the repulsive
    force (paper §3.1).

    Parameters
    ----------
    model : Model
    grid : Grid
        The interior points are ``grid.centers`` (the base grid, or a fine local one).
    rays : tuple
        ``(directions (n, 3), weights (n,), steps (n, 3) or None)`` from
        :func:`forcerig.field.directions.ray_directions`: with lattice steps the hits are shared
        along the grid lines (:func:`cast_lattice_force_rays`), else every point casts every
        direction (:func:`cast_force_rays`).
    scene : RayScene
    progress : callable, optional
        ``progress("rays", done, total)`` while the rays are cast.

    Returns
    -------
    ForceField
        With empty ``timings`` and ``refined``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1: F(p) = sum_i |r_i - p|^-2 s_i over the rays' skin hits.
    """
    units, weights, steps = rays
    buried = {"maybe_buried": scene.maybe_buried, "solid": scene.solid}
    if steps is None:
        vectors, magnitude, shortest, escaped = cast_force_rays(
            scene.scene, grid.centers, units, weights, progress=progress, **buried)
        rays_cast = len(grid.centers) * len(units)
    else:
        vectors, magnitude, shortest, escaped, rays_cast = cast_lattice_force_rays(
            scene.scene, grid, steps, weights, progress=progress, **buried)
    return ForceField(model=model, grid=grid, directions=units, weights=weights,
                      vectors=vectors, magnitude=magnitude, shortest=shortest,
                      escaped=escaped, backend=scene.backend, rays_cast=int(rays_cast))


def refine_thin_parts(field: ForceField, scene: RayScene, rays,
                      max_refinement: int = DEFAULT_MAX_REFINEMENT, *,
                      clock: StageClock | None = None) -> ForceField:
    """Stage 6: where the grid misses thin parts (a finger, a separate leg thinner than a
    voxel), voxelise them again up to ``max_refinement`` times finer and compute their force
    in local grids with the same rays, scene and formula (:func:`forcerig.voxels.refine.refine_field`,
    the paper's multi-resolution future work, §5), and warn of the parts still left without
    joints of their own.

    Parameters
    ----------
    field : ForceField
        The base field (:func:`cast_rays`).
    scene : RayScene
    rays : tuple
        As for :func:`cast_rays`.
    max_refinement : int
        1 (off: ``field`` is returned as it is), 2, 4, 8 or 16.
    clock : StageClock, optional
        Times the fine grids' casts as ``rays`` (the refinement's own time excludes them).

    Returns
    -------
    ForceField
        ``field`` with ``refined`` set.

    References
    ----------
    .. [1] Liu et al. 2003, §5 (multi-resolution voxelisation).
    """
    if check_max_refinement(max_refinement) == 1:
        return field
    model, grid = field.model, field.grid
    clock = clock or StageClock()

    def local_field(on: Grid) -> ForceField:
        # The same rays, scene and formula as the base field: forces in the same units. The
        # fine grids' rays count as rays, not as refinement.
        with clock("rays", report=False):
            return cast_rays(model, on, rays, scene)

    refined = refine_field(model, grid, local_field, max_refinement=max_refinement)
    warn_unrefined(model, grid, refined, grid.voxel_size)
    return dataclasses.replace(field, refined=refined)


def cast_force_rays(scene, points: np.ndarray, directions: np.ndarray,
                    weights: np.ndarray | None = None, progress=None, *,
                    maybe_buried: np.ndarray | None = None, solid=None):
    """Shoot every direction from every point and accumulate the repulsive force (§3.1).

    A ray's hit is where it leaves the solid. Where closed parts overlap, the scene also holds
    faces that may be buried inside the solid (``maybe_buried``); a ray whose first hit is on
    one of them is held back and then walked over every face of ``solid``, crossing by
    crossing, until the winding number just past a crossing is 1/2 or less (it has left the
    solid), it escapes, or :data:`~forcerig.field.buried.BURIED_MAX_ROUNDS` crossings have passed
    (:func:`forcerig.field.buried.follow_buried`). Held rays are walked together, up to
    :data:`~forcerig.field.buried.BURIED_RAYS_PER_PASS` at a time, never one Python call per ray.
    With no face that may be buried (a single closed part) the cast is exactly the plain one,
    with no extra work.

    Parameters
    ----------
    scene : ray scene from :func:`forcerig.field.rays.build_scene`
    points : (k, 3) float
    directions : (n, 3) float
        Unit vectors s_i.
    weights : (n,) float, optional
        w_i (default: all 1).
    maybe_buried : (f,) bool, optional
        Per face of ``scene``: hits on it must be checked (see
        :func:`forcerig.field.buried.maybe_buried_faces`). Needs ``solid``.
    solid : tuple, optional
        The whole model, ``(vertices (v, 3), faces (m, 3))`` or ``(vertices, faces, part)``
        with ``part (m,) int`` the closed part of each face (default: one part); its winding
        number tells inside from outside.

    Returns
    -------
    vectors : (k, 3) float64
    magnitude : (k,) float64
    shortest : (k,) float64
    escaped : (k,) int32

    References
    ----------
    .. [1] Liu et al. 2003, §3.1: F(p) = sum_i |r_i - p|^-2 s_i over the rays' skin hits.
    """
    k, n = len(points), len(directions)
    weights = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    vectors = np.zeros((k, 3))
    shortest = np.full(k, np.inf)
    escaped = np.zeros(k, dtype=np.int32)
    maybe, solid = buried_check(scene, maybe_buried, solid)
    check = maybe is not None
    if check:
        held_ids: list[np.ndarray] = []
        n_held = 0
    per_batch = max(1, RAYS_PER_BATCH // n)
    dirs32 = np.ascontiguousarray(directions, dtype=np.float32)
    dirs64 = np.ascontiguousarray(directions, dtype=np.float64)
    weighted = dirs64 * weights[:, None]
    points32 = np.ascontiguousarray(points, dtype=np.float32)
    # The directions of a whole batch, made once: every batch casts the same (m * n, 3) block.
    block = np.tile(dirs32, (min(per_batch, k), 1))
    for start in range(0, k, per_batch):
        stop = min(k, start + per_batch)
        m = stop - start
        origins = np.repeat(points32[start:stop], n, axis=0)
        if not check:
            t = scene.distances(origins, block[:m * n]).reshape(m, n)
        else:
            # Rays that first hit a face that may be buried are held back (no term, not
            # escaped) and followed on together later.
            t64, face = scene.first_hit(origins, block[:m * n])
            t = t64.astype(np.float32)
            hold = np.flatnonzero(maybe[face])
            held_ids.append(hold + start * n)
            n_held += len(hold)
            t[hold] = np.inf
            t = t.reshape(m, n)
            escaped[start:stop] -= np.bincount(hold // n, minlength=m).astype(np.int32)
        shortest[start:stop] = t.min(axis=1)
        escaped[start:stop] += n - np.count_nonzero(t < np.inf, axis=1)
        # |r_i - p|^-2 in place: a miss (inf) gives 0, as it must; a zero distance would give
        # inf and is set to 0 (no direction to push along).
        inverse_square = t.astype(np.float64)
        np.multiply(inverse_square, inverse_square, out=inverse_square)
        with np.errstate(divide="ignore"):
            np.divide(1.0, inverse_square, out=inverse_square)
        if shortest[start:stop].min() == 0.0:
            inverse_square[t == 0.0] = 0.0
        vectors[start:stop] = inverse_square @ weighted
        if check and (n_held >= BURIED_RAYS_PER_PASS or stop == k):
            ids = np.concatenate(held_ids)
            held_ids, n_held = [], 0
            t_exit = follow_buried(solid, points32, ids // n, dirs64[ids % n])
            _add_rays(vectors, shortest, escaped, ids // n, weighted[ids % n], t_exit)
        if progress is not None:
            progress("rays", stop, k)
    magnitude = np.linalg.norm(vectors, axis=1)
    return vectors, magnitude, shortest, escaped


def cast_lattice_force_rays(scene, grid: Grid, steps: np.ndarray, weights: np.ndarray,
                            progress=None, *, maybe_buried: np.ndarray | None = None,
                            solid=None):
    """The force of §3.1 along lattice directions, each hit shared along its grid line.

    The interior points lie on a grid and every direction is a primitive integer step ``d``
    of it (:func:`forcerig.field.directions.lattice_steps`), so the points ``p, p + d, p + 2d, ...``
    lie on one ray from ``p``. If that ray leaves the solid at distance ``t``, every point of
    it at ``j |d| h < t`` leaves it at exactly ``t - j |d| h``: nothing lies between. One ray is
    cast from the first interior point of each run of interior points along each direction's
    grid lines; the points its hit covers take their distances from it, and the first point
    of the run beyond the hit (the line left the solid and came back between two points)
    casts the next ray, round after round. Every point gets the first hit along every
    direction, as if it had cast all its rays (up to float32 rounding of the distances);
    at the default 98 directions a 64-cell grid casts 4-8 times fewer rays.

    Parameters
    ----------
    scene : ray scene from :func:`forcerig.field.rays.build_scene`
    grid : Grid
        The interior points are ``grid.centers``.
    steps : (n, 3) int
        Primitive integer steps: the directions are ``s_i = steps_i / |steps_i|``.
    weights : (n,) float
        w_i.
    progress, maybe_buried, solid
        As for :func:`cast_force_rays`.

    Returns
    -------
    vectors : (k, 3) float64
    magnitude : (k,) float64
    shortest : (k,) float64
    escaped : (k,) int32
    rays_cast : int
        Rays cast (rays followed through buried faces count once).

    References
    ----------
    .. [1] Liu et al. 2003, §3.1: F(p) = sum_i |r_i - p|^-2 s_i over the rays' skin hits.
    """
    steps = np.ascontiguousarray(steps, dtype=np.int64)
    lengths = np.linalg.norm(steps, axis=1)
    units = steps / lengths[:, None]
    weighted = units * np.asarray(weights, dtype=np.float64)[:, None]
    lengths = lengths * grid.voxel_size
    voxels = np.ascontiguousarray(grid.voxels, dtype=np.int64)
    k, n = len(voxels), len(steps)
    # int32: a grid is capped at 2**31 - 1 cells (memory.MAX_GRID_CELLS).
    index = np.full(grid.shape, -1, dtype=np.int32)
    index[tuple(voxels.T)] = np.arange(k, dtype=np.int32)
    points32 = np.ascontiguousarray(grid.centers, dtype=np.float32)
    units32 = units.astype(np.float32)
    cast = _ExitCaster(scene, points32, maybe_buried, solid)
    vectors = np.zeros((k, 3))
    shortest = np.full(k, np.inf)
    escaped = np.zeros(k, dtype=np.int32)
    per_block = max(1, min(n, PAIRS_PER_BLOCK // max(k, 1)))
    for first in range(0, n, per_block):
        block = slice(first, min(n, first + per_block))
        t = np.empty((block.stop - block.start, k))
        block_steps, block_lengths = steps[block], lengths[block]
        # Each kernel's pieces write disjoint entries, and their outputs are joined in order,
        # so the result is the one-thread result.
        starts = _in_pieces(len(block_steps), k, lambda a, b: _run_starts(
            index, voxels, block_steps[a:b], a))
        point = np.concatenate([p for p, _ in starts])
        direction = np.concatenate([d for _, d in starts])
        while len(point):
            hit = cast(point, units[block][direction], units32[block][direction])
            shared = _in_pieces(len(point), 1, lambda a, b: _share_along_lines(
                index, voxels, block_steps, block_lengths, point[a:b], direction[a:b],
                hit[a:b], t))
            point = np.concatenate([p for p, _ in shared])
            direction = np.concatenate([d for _, d in shared])
        weighted_block = weighted[block]
        _in_pieces(k, len(t), lambda a, b: _accumulate(
            t[:, a:b], weighted_block, vectors[a:b], shortest[a:b], escaped[a:b]))
        if progress is not None:
            progress("rays", k * block.stop // n, k)
    magnitude = np.linalg.norm(vectors, axis=1)
    return vectors, magnitude, shortest, escaped, cast.rays_cast


class _ExitCaster:
    """Casts rays from interior points to where they leave the solid (paper §3.1).

    A ray whose first hit is on a face that may be buried is walked on through the solid
    (:func:`forcerig.field.buried.follow_buried`); with no such face it is the plain first hit.
    """

    def __init__(self, scene, points32, maybe_buried, solid):
        self.scene, self.points32 = scene, points32
        self.rays_cast = 0
        self.maybe, self.solid = buried_check(scene, maybe_buried, solid)

    def __call__(self, point, direction, direction32):
        """Exit distance ``(r,) float64`` (``inf``: escaped) of each ray ``(point, direction)``."""
        r = len(point)
        self.rays_cast += r
        t = np.empty(r)
        held = []
        for start in range(0, r, RAYS_PER_BATCH):
            stop = min(r, start + RAYS_PER_BATCH)
            origins = self.points32[point[start:stop]]
            if self.maybe is None:
                t[start:stop] = self.scene.distances(origins, direction32[start:stop])
            else:
                t[start:stop], face = self.scene.first_hit(origins, direction32[start:stop])
                held.append(start + np.flatnonzero(self.maybe[face]))
        if held:
            ids = np.concatenate(held)
            if len(ids):
                t[ids] = follow_buried(self.solid, self.points32, point[ids], direction[ids])
        return t


def _in_pieces(n: int, cost: int, work) -> list:
    """``[work(a, b), ...]`` over ``[0, n)`` cut into :data:`THREADS` contiguous pieces run
    together, in order; one piece when ``n * cost`` is under :data:`ITEMS_PER_THREAD` per
    thread."""
    pieces = THREADS if n * cost >= THREADS * ITEMS_PER_THREAD else 1
    bounds = np.linspace(0, n, min(pieces, max(n, 1)) + 1).astype(np.int64)
    if len(bounds) <= 2:
        return [work(0, n)]
    with ThreadPoolExecutor(len(bounds) - 1) as pool:
        return list(pool.map(work, bounds[:-1], bounds[1:]))


@kernel(nogil=True)
def _accumulate(t, weighted, vectors, shortest, escaped):
    """Add the terms ``w_j |r_j - p|^-2 s_j`` of distances ``t (n, k)`` to the sums, in place.

    A miss (``inf``) adds nothing but an escape; a zero distance has no direction to push
    along and adds nothing.
    """
    n, k = t.shape
    for j in range(n):
        wx, wy, wz = weighted[j, 0], weighted[j, 1], weighted[j, 2]
        for p in range(k):
            h = t[j, p]
            if h < shortest[p]:
                shortest[p] = h
            if h == np.inf:
                escaped[p] += 1
            elif h > 0.0:
                f = 1.0 / (h * h)
                vectors[p, 0] += f * wx
                vectors[p, 1] += f * wy
                vectors[p, 2] += f * wz


@kernel(nogil=True)
def _run_starts(index, voxels, steps, first):
    """The interior points whose predecessor ``p - d`` along a step is not interior.

    Returns ``(point, direction)`` int64 arrays, direction by direction (so that the rays of
    one direction are cast together, as Embree likes), points in grid order within each;
    directions are numbered from ``first``.
    """
    nx, ny, nz = index.shape
    k, n = len(voxels), len(steps)
    count = 0
    starts = np.zeros((n, k), dtype=np.bool_)
    for j in range(n):
        for p in range(k):
            x = voxels[p, 0] - steps[j, 0]
            y = voxels[p, 1] - steps[j, 1]
            z = voxels[p, 2] - steps[j, 2]
            if not (0 <= x < nx and 0 <= y < ny and 0 <= z < nz) or index[x, y, z] < 0:
                starts[j, p] = True
                count += 1
    point = np.empty(count, dtype=np.int64)
    direction = np.empty(count, dtype=np.int64)
    at = 0
    for j in range(n):
        for p in range(k):
            if starts[j, p]:
                point[at] = p
                direction[at] = first + j
                at += 1
    return point, direction


@kernel(nogil=True)
def _share_along_lines(index, voxels, steps, lengths, point, direction, hit, t):
    """Give each cast ray's hit to the interior points on it before the hit (paper §3.1).

    ``t[j, p]`` is set for the ray's own point and the points ``p + m d_j`` at
    ``m * lengths[j] < hit``; the first interior point at or past the hit is returned to
    cast next, as ``(point, direction)`` arrays.
    """
    nx, ny, nz = index.shape
    next_point = np.empty(len(point), dtype=np.int64)
    next_direction = np.empty(len(point), dtype=np.int64)
    count = 0
    for r in range(len(point)):
        p, j, h = point[r], direction[r], hit[r]
        t[j, p] = h
        x, y, z = voxels[p, 0], voxels[p, 1], voxels[p, 2]
        m = 0
        while True:
            m += 1
            x += steps[j, 0]
            y += steps[j, 1]
            z += steps[j, 2]
            if not (0 <= x < nx and 0 <= y < ny and 0 <= z < nz):
                break
            q = index[x, y, z]
            if q < 0:
                break
            along = m * lengths[j]
            if along < h:
                t[j, q] = h - along
            else:
                next_point[count] = q
                next_direction[count] = j
                count += 1
                break
    return next_point[:count], next_direction[:count]


def _add_rays(vectors, shortest, escaped, point, direction, t):
    """Add the terms of rays ``(point, direction, t)`` to the per-point sums of §3.1, in place
    (``direction`` already multiplied by the ray's weight)."""
    k = len(vectors)
    hit = t < np.inf
    escaped += np.bincount(point[~hit], minlength=k).astype(np.int32)
    point, direction, t = point[hit], direction[hit], t[hit]
    np.minimum.at(shortest, point, t)
    with np.errstate(divide="ignore"):
        inverse_square = 1.0 / (t * t)
    inverse_square[t == 0.0] = 0.0
    for axis in range(3):
        vectors[:, axis] += np.bincount(point, weights=inverse_square * direction[:, axis],
                                        minlength=k)
