"""Stages 4-5: the ray scene and the repulsive force field over the model's interior (paper §3.1,
§3.2)."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numba
import numpy as np

from .defaults import (DEFAULT_BACKEND, DEFAULT_MAX_REFINEMENT, DEFAULT_MEMORY_LIMIT,
                       DEFAULT_VOXEL_SIZE, ray_threads)
from .directions import DEFAULT_DIRECTIONS, DEFAULT_N_RAYS, ray_directions
from .errors import InputError, OptionError
from .model import Model, load, read_only
from .rays import DEFAULT_OCTREE_LEVEL, build_scene
from .memory import check_memory
from .voxelize import Grid, voxelize
from .winding import winding_numbers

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


@dataclass(frozen=True, eq=False)
class ForceField:
    """The repulsive force at every interior voxel centre (paper §3.1).

    All lengths and forces here are in the unit cube the paper works in; use
    ``model.to_input`` and ``model.length_to_input`` for the input's coordinates.

    Attributes
    ----------
    model : Model
    grid : Grid
        The voxel grid; its ``voxels`` and ``centers`` give the k interior points, in order.
    directions : (n_rays, 3) float64
        The unit ray directions s_i.
    weights : (n_rays,) float64
        Each direction's weight w_i (its share of the sphere, mean 1; all 1 when the
        directions are evenly spread).
    vectors : (k, 3) float64
        F(p) = sum_i w_i |r_i - p|^-2 s_i over the rays that hit the skin.
    magnitude : (k,) float64
        |F(p)|.
    shortest : (k,) float64
        Shortest hit distance from p; ``inf`` if every ray escaped.
    escaped : (k,) int32
        Rays from p that left through a hole and contributed nothing.
    backend : str
        The ray backend used.
    rays_cast : int
        Rays actually cast: on the lattice, fewer than the point-direction pairs, since the
        points along one grid line share their hits.
    timings : dict of str to float
        Seconds spent per stage (``voxelize``, ``scene``, ``rays``, ``refine``); ``rays``
        includes the rays of the fine grids, ``refine`` the rest of the refinement.
    refined : tuple of RefinedField
        Force fields on finer local grids where the base grid misses thin parts
        (:func:`forcerig.refine.refine_field`, paper §5); empty when none is needed.
    """

    model: Model
    grid: Grid
    directions: np.ndarray
    weights: np.ndarray
    vectors: np.ndarray
    magnitude: np.ndarray
    shortest: np.ndarray
    escaped: np.ndarray
    backend: str
    rays_cast: int
    timings: dict = field(default_factory=dict)
    refined: tuple = ()

    @property
    def n_points(self) -> int:
        return len(self.magnitude)

    @property
    def n_pairs(self) -> int:
        """Point-direction pairs: the terms of the force's sums."""
        return int(self.n_points * len(self.directions))

    @property
    def n_rays_cast(self) -> int:
        return int(self.rays_cast)

    @property
    def n_escaped(self) -> int:
        return int(self.escaped.sum())

    def to_grid(self, values: np.ndarray, fill=np.nan) -> np.ndarray:
        """Scatter ``(k,)`` per-point values into an ``(nx, ny, nz)`` array."""
        out = np.full(self.grid.shape, fill, dtype=np.result_type(values, np.float64))
        out[tuple(self.grid.voxels.T)] = values
        return out


def force_field(mesh, *, voxel_size: float = DEFAULT_VOXEL_SIZE,
                octree_level: int = DEFAULT_OCTREE_LEVEL, n_rays: int = DEFAULT_N_RAYS,
                directions: str = DEFAULT_DIRECTIONS, backend: str = DEFAULT_BACKEND,
                max_refinement: int = DEFAULT_MAX_REFINEMENT, progress=None,
                memory_limit=DEFAULT_MEMORY_LIMIT) -> ForceField:
    """Compute the repulsive force field inside a mesh (paper §3.1-3.2).

    Steps:

    1. load and normalise the mesh into the unit cube (§3);
    2. voxelise it at ``voxel_size`` and find the interior voxel centres (§3.1);
    3. spread about ``n_rays`` directions over the sphere (§3.1, ref. [1]), each weighted by
       its share of the sphere;
    4. build the ray scene over every face but those certainly buried inside the solid (the
       octree of §3.2, or Embree), and mark the faces that may be buried (where parts
       overlap; none on a single closed part);
    5. from every interior point shoot the rays and sum ``w_i |r_i - p|^-2 s_i`` over the hits
       where they leave the solid, recording the shortest hit distance (§3.1): a ray whose
       first hit is on a face that may be buried is followed on through the solid. Along
       lattice directions a ray's hit also serves the interior points that lie on it before
       the hit, which then cast no ray of their own.

    Parameters
    ----------
    mesh : path, trimesh.Trimesh, (vertices, faces) or Model
    voxel_size : float
        The paper's *Voxel-Size*, a fraction of the unit cube.
    octree_level : int
        The paper's *Octree-Level* (used by the ``octree`` backend).
    n_rays : int
        About how many ray directions per interior point (the paper's "about 100").
    directions : {"lattice", "fibonacci"}
        The direction set (:func:`forcerig.directions.ray_directions`): ``lattice``, integer
        steps of the voxel grid (98 for ``n_rays=100``; several times fewer rays cast, see
        :func:`cast_lattice_force_rays`), or ``fibonacci``, exactly ``n_rays`` directions of
        equal area, every point casting all of them.
    backend : {"auto", "embree", "octree"}
    max_refinement : int
        Where the grid misses thin parts (a finger, a separate leg thinner than a voxel),
        voxelise them again up to this many times finer and compute their force in local
        grids with the same rays (:func:`forcerig.refine.refine_field`, paper §5): 1, 2, 4,
        8 or 16; 1 turns it off.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` as the stages ``load``, ``voxelize``,
        ``scene`` and ``rays`` start and end (and while the rays are cast).
    memory_limit : int or str
        Memory budget in bytes, or a size such as ``"4GiB"`` (default 2 GiB). The estimated
        peak of the run (:func:`forcerig.memory.estimate_memory`) is checked against it
        before voxelising and again, with the interior's real size, before the rays.

    Returns
    -------
    ForceField

    Raises
    ------
    InputError
        The mesh cannot be read or has no interior at this voxel size.
    OptionError
        An option is out of range, or the run would not fit in ``memory_limit``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 (force field), §3.2 (octree).
    """
    from .defaults import N_RAYS_RANGE, OCTREE_LEVEL_RANGE

    low, high = N_RAYS_RANGE
    if not isinstance(n_rays, (int, np.integer)) or not low <= n_rays <= high:
        problem = f"must be an integer in [{low}, {high}], got {n_rays!r}"
        raise OptionError(f"n_rays {problem}", option="n_rays", problem=problem)
    low, high = OCTREE_LEVEL_RANGE
    if not isinstance(octree_level, (int, np.integer)) or not low <= octree_level <= high:
        problem = f"must be an integer in [{low}, {high}], got {octree_level!r}"
        raise OptionError(f"octree_level {problem}", option="octree_level", problem=problem)
    timings: dict[str, float] = {}
    report = progress or (lambda stage, done, total: None)
    report("load", 0, 1)
    clock = time.perf_counter()
    model = load(mesh)
    timings["load"] = time.perf_counter() - clock
    report("load", 1, 1)

    from .refine import check_max_refinement, refine_field, warn_unrefined

    max_refinement = check_max_refinement(max_refinement)
    report("voxelize", 0, 1)
    clock = time.perf_counter()
    grid = voxelize(model, voxel_size, memory_limit, warn=max_refinement == 1)
    timings["voxelize"] = time.perf_counter() - clock
    report("voxelize", 1, 1)
    if grid.n_interior == 0:
        raise InputError(
            f"no voxel centre lies inside the mesh at voxel size {voxel_size:.4g}: the model is "
            "thinner than a voxel everywhere, or not closed; use a smaller voxel size",
            model.source,
        )
    # Now that the interior is known, the stages after voxelising are checked too (the
    # binding's with an assumed joint count; pipeline.rig checks it again with the real one).
    check_memory(model, voxel_size, memory_limit, interior=grid.n_interior)

    units, weights, steps = ray_directions(directions, n_rays)
    report("scene", 0, 1)
    clock = time.perf_counter()
    # The scene holds every face but those certainly buried (Grid.skin_faces); rays whose
    # first hit is on a face that may be buried are followed on until they leave the solid.
    kept = np.flatnonzero(grid.skin_faces)
    scene = build_scene(model.vertices, model.faces[kept], backend=backend,
                        octree_level=octree_level)
    maybe = _maybe_buried(model, grid)
    timings["scene"] = time.perf_counter() - clock
    report("scene", 1, 1)

    clock = time.perf_counter()
    buried = {"maybe_buried": None if maybe is None else maybe[kept],
              "solid": (model.vertices, model.faces, model.part)}
    if max_refinement > 1 and maybe is not None and maybe.any():
        # Made once for the base grid and every fine one (the casts would each make it).
        buried["solid"] = _Solid(*buried["solid"], scene.backend)

    def cast(on: Grid, report=None):
        if steps is None:
            vectors, magnitude, shortest, escaped = cast_force_rays(
                scene, on.centers, units, weights, progress=report, **buried)
            return vectors, magnitude, shortest, escaped, len(on.centers) * len(units)
        return cast_lattice_force_rays(scene, on, steps, weights, progress=report, **buried)

    vectors, magnitude, shortest, escaped, rays_cast = cast(grid, progress)
    timings["rays"] = time.perf_counter() - clock

    fine_rays = [0.0]  # seconds the fine grids' rays take: counted as rays, not refinement

    def local_field(on: Grid) -> ForceField:
        # The same rays, scene and formula as the base field: forces in the same units.
        started = time.perf_counter()
        v, m, s, e, r = cast(on)
        fine_rays[0] += time.perf_counter() - started
        return ForceField(model=model, grid=on, directions=read_only(units),
                          weights=read_only(weights), vectors=read_only(v), magnitude=read_only(m),
                          shortest=read_only(s), escaped=read_only(e), backend=scene.backend,
                          rays_cast=int(r))

    refined = ()
    if max_refinement > 1:
        clock = time.perf_counter()
        refined = refine_field(model, grid, local_field, max_refinement=max_refinement)
        timings["refine"] = time.perf_counter() - clock - fine_rays[0]
        timings["rays"] += fine_rays[0]
        warn_unrefined(model, grid, refined, voxel_size)
    return ForceField(
        model=model,
        grid=grid,
        directions=read_only(units),
        weights=read_only(weights),
        vectors=read_only(vectors),
        magnitude=read_only(magnitude),
        shortest=read_only(shortest),
        escaped=read_only(escaped),
        backend=scene.backend,
        rays_cast=int(rays_cast),
        timings=timings,
        refined=refined,
    )


def cast_force_rays(scene, points: np.ndarray, directions: np.ndarray,
                    weights: np.ndarray | None = None, progress=None, *,
                    maybe_buried: np.ndarray | None = None, solid=None):
    """Shoot every direction from every point and accumulate the repulsive force (§3.1).

    A ray's hit is where it leaves the solid. Where closed parts overlap, the scene also holds
    faces that may be buried inside the solid (``maybe_buried``); a ray whose first hit is on
    one of them is held back and then walked over every face of ``solid``, crossing by
    crossing, until the winding number just past a crossing is 1/2 or less (it has left the
    solid), it escapes, or :data:`BURIED_MAX_ROUNDS` crossings have passed
    (:func:`_follow_buried`). Held rays are walked together, up to
    :data:`BURIED_RAYS_PER_PASS` at a time, never one Python call per ray. With no face that
    may be buried (a single closed part) the cast is exactly the plain one, with no extra
    work.

    Parameters
    ----------
    scene : ray scene from :func:`forcerig.rays.build_scene`
    points : (k, 3) float
    directions : (n, 3) float
        Unit vectors s_i.
    weights : (n,) float, optional
        w_i (default: all 1).
    maybe_buried : (f,) bool, optional
        Per face of ``scene``: hits on it must be checked (see
        :func:`_maybe_buried`). Needs ``solid``.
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
    maybe, solid = _buried_check(scene, maybe_buried, solid)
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
            t_exit = _follow_buried(solid, points32, ids // n, dirs64[ids % n])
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
    of it (:func:`forcerig.directions.lattice_steps`), so the points ``p, p + d, p + 2d, ...``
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
    scene : ray scene from :func:`forcerig.rays.build_scene`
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


def _buried_check(scene, maybe_buried, solid):
    """``(maybe, solid)``: per face of the scene plus one False slot for a miss's face -1,
    whether a hit must be followed on, and the :class:`_Solid` to follow it through; ``(None,
    solid)`` when no face may be buried."""
    if maybe_buried is None or not np.any(maybe_buried):
        return None, solid
    if solid is None:
        raise ValueError("maybe_buried needs solid=(vertices, faces)")
    maybe = np.append(np.asarray(maybe_buried, dtype=np.bool_), False)
    if not isinstance(solid, _Solid):
        vertices, faces = solid[0], solid[1]
        part = solid[2] if len(solid) > 2 else np.zeros(len(faces), dtype=np.int64)
        solid = _Solid(vertices, faces, part, scene.backend)
    return maybe, solid


class _ExitCaster:
    """Casts rays from interior points to where they leave the solid (paper §3.1).

    A ray whose first hit is on a face that may be buried is walked on through the solid
    (:func:`_follow_buried`); with no such face it is the plain first hit.
    """

    def __init__(self, scene, points32, maybe_buried, solid):
        self.scene, self.points32 = scene, points32
        self.rays_cast = 0
        self.maybe, self.solid = _buried_check(scene, maybe_buried, solid)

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
                t[ids] = _follow_buried(self.solid, self.points32, point[ids], direction[ids])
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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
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


#: How far past a crossing a held ray's winding number is evaluated and the ray cast again
#: from, in unit-cube lengths: some 200 float32 steps of a unit-cube coordinate, so the new
#: ray cannot hit the face it starts on, and far thinner than any part a voxel grid resolves.
#: Distances are not shortened by it (each step is added back); two surfaces closer than this
#: along a ray are crossed as one (see :func:`_follow_buried`).
BURIED_STEP = 1e-5

#: Most crossings a held ray is walked over before its last crossing is taken as its hit.
BURIED_MAX_ROUNDS = 64

#: Held rays gathered before they are walked together: each round of a walk costs one
#: winding number evaluation over the open parts, whose set-up (a tree over those faces)
#: dominates small ones. About 80 bytes a held ray while walking: some 170 MB at most.
BURIED_RAYS_PER_PASS = 1 << 21


class _Solid:
    """The whole model, for following rays through buried faces (paper §3.1).

    Off the surface, the winding number of the model is the sum of that of its closed,
    consistently oriented parts (an integer, constant between crossings, changing by
    ``-sign(s . n)`` where a ray crosses one of their faces) and that of its open parts
    (evaluated where needed). Rays are walked over a scene of every face.
    """

    def __init__(self, vertices, faces, part, backend):
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.vertices, self.faces = vertices, faces
        self.scene = build_scene(vertices, faces, backend=backend)
        a, b, c = (vertices[faces[:, j]] for j in range(3))
        self.normals = np.cross(b - a, c - a)
        self.closed = _consistently_closed(faces, part, len(vertices))[part]
        self.closed_faces = faces[self.closed]
        self.open_faces = faces[~self.closed]
        if len(self.open_faces):
            corners = vertices[self.open_faces].reshape(-1, 3)
            self.open_lo, self.open_hi = corners.min(axis=0), corners.max(axis=0)

    def closed_winding(self, points):
        """Integer winding number of the closed parts at points off them, ``(q,) float64``."""
        if not len(self.closed_faces):
            return np.zeros(len(points))
        return np.rint(winding_numbers(self.vertices, self.closed_faces, points))

    def open_winding(self, points):
        """Winding number of the open parts, ``(q,) float64``.

        Outside the box of all open parts it is below 1/2 in magnitude (the parts lie in an
        open half-space seen from there, less than a hemisphere, unless a sheet folds over
        itself as seen from the point), so adding it cannot turn an integer count over 1/2
        or under it: it is left at 0 there, not evaluated.
        """
        w = np.zeros(len(points))
        if len(self.open_faces):
            near = np.flatnonzero(((points >= self.open_lo) & (points <= self.open_hi))
                                  .all(axis=1))
            if len(near):
                w[near] = winding_numbers(self.vertices, self.open_faces, points[near])
        return w


def _consistently_closed(faces, part, n_vertices):
    """``(n_parts,) bool``: every edge of the part is crossed once in each direction."""
    n_parts = int(part.max()) + 1 if len(part) else 0
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    owner = np.repeat(part.astype(np.int64), 3)
    forward = (owner * n_vertices + directed[:, 0]) * n_vertices + directed[:, 1]
    backward = (owner * n_vertices + directed[:, 1]) * n_vertices + directed[:, 0]
    keys, count = np.unique(forward, return_counts=True)
    at = np.searchsorted(keys, forward)
    once = count[at] == 1
    at_back = np.clip(np.searchsorted(keys, backward), 0, len(keys) - 1)
    paired = (keys[at_back] == backward) & (count[at_back] == 1)
    good = once & paired & (directed[:, 0] != directed[:, 1])
    closed = np.ones(n_parts, dtype=np.bool_)
    closed[np.unique(owner[~good])] = False
    return closed


def _follow_buried(solid, points, point, direction):
    """Distance along each held ray to where it leaves the solid (paper §3.1).

    Each ray is walked from its point over every face of the model, crossing by crossing:
    the winding number just past each crossing is the closed parts' count (their winding
    number at the point, then ``-sign(s . n)`` per crossing of one of their faces) plus the
    open parts' winding number there; the ray leaves the solid at the first crossing after
    which it is 1/2 or less. All live rays advance one crossing per round.

    Two faces closer together along a ray than :data:`BURIED_STEP` (parts whose surfaces
    touch) are crossed as one, which can leave the count wrong; two checks catch it. Out of
    the solid, the next closed face a ray crosses must take it in, so a ray whose count says
    it has left but whose next crossing leaves a closed part is asked the winding number
    there, and walked on if still inside. Past its last crossing a ray has closed-part
    winding number exactly 0, so a ray that escapes with a count other than 0 was
    miscounted: those few are walked again with the whole model's winding number evaluated
    past every crossing (:func:`_walk_exactly`). A count too high and then too low again
    (two such misses on one ray) is not caught.

    Parameters
    ----------
    solid : _Solid
    points : (k, 3) float32
    point : (h,) int64
        The point each held ray starts from.
    direction : (h, 3) float64
        Its unit direction.

    Returns
    -------
    (h,) float64
        Distance to where the ray leaves the solid; ``inf`` if it escapes.
    """
    starts, index = np.unique(point, return_inverse=True)
    origin = points[starts].astype(np.float64)
    count = solid.closed_winding(origin)[index]
    origin = origin[index]
    t = np.full(len(point), np.inf)
    along = np.zeros(len(point))  # where each ray's next cast starts
    live = np.arange(len(point))
    miscounted = []
    for _ in range(BURIED_MAX_ROUNDS):
        if not len(live):
            break
        d = direction[live]
        o = origin[live] + along[live, None] * d
        t_hit, face = solid.scene.first_hit(o, d)
        hit = face >= 0
        escaped = live[~hit]
        miscounted.append(escaped[count[escaped] != 0])
        live, d, o, t_hit, face = live[hit], d[hit], o[hit], t_hit[hit], face[hit]
        crossing = np.sign(np.einsum("ij,ij->i", d, solid.normals[face]))
        count[live] -= np.where(solid.closed[face], crossing, 0.0)
        beyond = o + (t_hit + BURIED_STEP)[:, None] * d
        w_open = solid.open_winding(beyond)
        out = count[live] + w_open <= 0.5
        suspect = np.flatnonzero(out)[_leaves_next(solid, beyond[out], d[out])]
        if len(suspect):
            # Out of the solid, the next closed face a ray crosses must take it in: one it
            # leaves through means a crossing was missed here. Ask the winding number.
            w = winding_numbers(solid.vertices, solid.faces, beyond[suspect])
            inside = w > 0.5
            count[live[suspect[inside]]] = np.rint(w[inside] - w_open[suspect[inside]])
            out[suspect[inside]] = False
        t[live[out]] = along[live[out]] + t_hit[out]
        live, t_hit = live[~out], t_hit[~out]
        along[live] += t_hit + BURIED_STEP
    # Rays still inside after the last round take their last crossing.
    t[live] = along[live] - BURIED_STEP
    miscounted = np.concatenate(miscounted)
    if len(miscounted):
        t[miscounted] = _walk_exactly(solid, origin[miscounted], direction[miscounted])
    return t


def _leaves_next(solid, origin, direction):
    """``(r,) bool``: the next face each ray hits is a closed part's, crossed outwards."""
    _, face = solid.scene.first_hit(origin, direction)
    hit = np.flatnonzero(face >= 0)
    leaves = np.zeros(len(origin), dtype=np.bool_)
    g = face[hit]
    leaves[hit] = solid.closed[g] & (np.einsum("ij,ij->i", direction[hit],
                                               solid.normals[g]) > 0)
    return leaves


def _walk_exactly(solid, origin, direction):
    """Distance along rays to where they leave the solid, by the winding number past every
    crossing (exact, slower: one near-surface winding evaluation a crossing).

    Parameters
    ----------
    solid : _Solid
    origin, direction : (r, 3) float64

    Returns
    -------
    (r,) float64
        ``inf`` for rays that escape.
    """
    t = np.full(len(origin), np.inf)
    along = np.zeros(len(origin))
    live = np.arange(len(origin))
    for _ in range(BURIED_MAX_ROUNDS):
        if not len(live):
            break
        d = direction[live]
        o = origin[live] + along[live, None] * d
        t_hit, face = solid.scene.first_hit(o, d)
        hit = face >= 0
        live, d, o, t_hit = live[hit], d[hit], o[hit], t_hit[hit]
        beyond = o + (t_hit + BURIED_STEP)[:, None] * d
        out = winding_numbers(solid.vertices, solid.faces, beyond) <= 0.5
        t[live[out]] = along[live[out]] + t_hit[out]
        live, t_hit = live[~out], t_hit[~out]
        along[live] += t_hit + BURIED_STEP
    t[live] = along[live] - BURIED_STEP
    return t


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


def _maybe_buried(model, grid):
    """Faces of the model whose hits must be followed on: they may be buried (paper §3.1).

    A face can be buried only inside another part, so only where its box meets another
    part's box; or, in a part passing through itself (one with buried faces of its own),
    anywhere. A single closed part
    with no buried face gives None at no cost. The test is on boxes, not sample points, so
    it misses no face that straddles a seam however the seam cuts it; following the extra
    rays on (cheap: a few casts each) is what it costs.

    Returns
    -------
    (m,) bool or None
        None when no face may be buried. Faces out of the scene (``~grid.skin_faces``) are
        False.
    """
    kept = np.asarray(grid.skin_faces, dtype=np.bool_)
    if model.n_parts <= 1:
        return None if kept.all() else kept.copy()
    vertices, faces, part = model.vertices, model.faces, model.part
    tri = vertices[faces]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    part_lo = np.full((model.n_parts, 3), np.inf)
    part_hi = np.full((model.n_parts, 3), -np.inf)
    np.minimum.at(part_lo, part, lo)
    np.maximum.at(part_hi, part, hi)
    # A part with buried faces of its own may pass through itself: all of it may be buried.
    self_buried = np.zeros(model.n_parts, dtype=np.bool_)
    self_buried[part[~kept]] = True
    maybe = self_buried[part]
    for p in range(model.n_parts):
        maybe |= (part != p) & (lo <= part_hi[p]).all(axis=1) & (hi >= part_lo[p]).all(axis=1)
    maybe &= kept
    return maybe if maybe.any() else None
