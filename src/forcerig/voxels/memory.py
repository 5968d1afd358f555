"""What a voxel size costs: the grid's shape, the estimated peak memory of a run, the budget
(``memory_limit``) and the smallest voxel size that fits it, checked before the work."""

from __future__ import annotations

import numpy as np

from ..core.defaults import DEFAULT_MEMORY_LIMIT, MAX_DIFFUSED_ENTRIES
from ..core.errors import OptionError
from ..core.results import Model
from ..geometry.topology import used_bounds


#: The most voxels a grid may have whatever the memory: interior voxels are numbered in int32.
MAX_GRID_CELLS = 2**31 - 1


# Terms of the peak-memory estimate, bytes. Upper bounds of the peaks benchmarks/bench_memory.py
# measures (ru_maxrss of a fresh process): the voxel sweep (the 12-triangle cube, a 3x1x1 bar,
# homer and spot at voxel sizes 1/50 to 1/400, 0.06M to 16M cells) for the grid terms, and
# twelve meshes of 1k to 2M triangles at the default options (``--meshes``) for the base and
# the mesh terms. The interpreter with numpy, scipy, numba's compiled kernels, trimesh and the
# ray scene take 210-250 MB before any voxel (the smallest runs peak at 246-305 MB);
# voxelising adds 12 bytes a cell (masks, labels) and 36 an interior voxel (indices, centres);
# the force field and skeleton 24 a cell and 150 an interior voxel (field vectors, magnitudes,
# thinning order, candidate tables), and the thin parts refined on finer grids (§5) about 2.5 kB
# a fine interior voxel (their rays, fields and skeletons, one part after another); binding by
# volume distance keeps the field and grid and adds a node table (8 a cell), a 26-neighbour
# table (104 an interior voxel), the nearest-source lists (16 a candidate joint) and a
# tentative-length table (4 a joint): 256 + 16 c + 4 J an interior voxel; the weighting holds
# a few (vertices x joints) arrays (distances, weights: 30 bytes a vertex and joint), the
# diffusion of the weights along the surface (forcerig.binding.bone_heat) about eight at once
# (the given weights, the four of conjugate gradients, the clipped solution, its order and the
# sorted weights): 64 bytes a vertex and joint, where it runs (defaults.MAX_DIFFUSED_ENTRIES).
# The mesh itself (its arrays, the loader's, the ray scene's BVH) costs up to 220 bytes a face
# and 220 a vertex (trimesh's PLY reader is the heaviest): the 1.07M-triangle OBJ adds 98 MB over
# its 269k-triangle PLY source.
_BASE_BYTES = 305e6


_VOXELIZE_CELL, _VOXELIZE_INTERIOR = 12.0, 36.0


_FIELD_CELL, _FIELD_INTERIOR = 24.0, 150.0


_BIND_CELL, _BIND_INTERIOR, _BIND_PER_CANDIDATE, _BIND_PER_JOINT = 32.0, 256.0, 16.0, 4.0


_BIND_VERTEX_JOINT, _WEIGHT_VERTEX_JOINT = 64.0, 30.0


#: Bytes per fine interior voxel of the thin parts refined on finer grids.
_REFINED_INTERIOR = 2500.0


#: Bytes per face and per vertex of the mesh (its arrays, the loader's, the ray scene's, skin).
_FACE_BYTES, _VERTEX_BYTES = 220.0, 220.0


#: Joints assumed before the skeleton is made (most shared models get 15-40); the binding is
#: checked again with the real count before it starts.
ASSUMED_JOINTS = 32


#: Candidate joints per vertex in the volume binding (S = 4, plus one spare).
_CANDIDATES = 5


def estimate_memory(cells, interior=None, joints=ASSUMED_JOINTS, faces=0, vertices=0,
                    refined_interior=0) -> float:
    """An upper bound of the peak resident memory, in bytes, of rigging at a grid.

    Parameters
    ----------
    cells : float
        Voxels in the grid (may be huge or infinite: the estimate is a float).
    interior : float, optional
        Interior voxels; when not known yet (before voxelising), every cell is counted as
        interior, which bounds voxelising; the later stages need the real count.
    joints : int
        Joints of the skeleton (:data:`ASSUMED_JOINTS` before it is made).
    faces, vertices : int
        Size of the mesh.
    refined_interior : int
        Interior voxels of the thin parts refined on finer grids, once refined (§5).

    Returns
    -------
    float
        The largest of the estimated peaks of voxelising, of the force field and skeleton,
        and of the binding.
    """
    n = float(cells) if interior is None else float(interior)
    cells = float(cells)
    mesh = _BASE_BYTES + _FACE_BYTES * faces + _VERTEX_BYTES * vertices
    peaks = [mesh + _VOXELIZE_CELL * cells + _VOXELIZE_INTERIOR * n]
    if interior is not None:
        candidates = min(joints, _CANDIDATES)
        refined = _REFINED_INTERIOR * float(refined_interior)
        peaks.append(mesh + _FIELD_CELL * cells + _FIELD_INTERIOR * n + refined)
        if joints > 1:  # one joint takes every vertex whole: no distance tables
            peaks.append(mesh + _BIND_CELL * cells + n * (
                _BIND_INTERIOR + _BIND_PER_CANDIDATE * candidates + _BIND_PER_JOINT * joints)
                + vertices * joints * (_BIND_VERTEX_JOINT if vertices * joints
                                       <= MAX_DIFFUSED_ENTRIES else _WEIGHT_VERTEX_JOINT))
    return max(peaks)


def format_bytes(amount: float) -> str:
    """``amount`` bytes in GiB or MiB, as a person reads them."""
    if not np.isfinite(amount) or amount >= 2**60:
        return "an unbounded amount" if not np.isfinite(amount) else f"{amount / 2**60:.3g} EiB"
    if amount >= 2**30:
        return f"{amount / 2**30:.1f} GiB"
    return f"{amount / 2**20:.0f} MiB"


def grid_shape(model: Model, voxel_size: float) -> tuple[np.ndarray, tuple]:
    """The origin and shape of the grid at ``voxel_size``: the model's box plus one voxel.

    The box is that of the vertices the faces use (unused vertices may lie anywhere).

    Returns
    -------
    origin : (3,) float64
    shape : tuple of 3 int
    """
    lo, counts = _grid_counts(model, voxel_size)
    return lo, tuple(int(n) for n in counts)


def _grid_counts(model: Model, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grid_shape` with the counts as floats, which stay finite-or-inf for any voxel
    size (an int conversion of the count at 5e-324 overflows; int64 products wrap)."""
    low, high = used_bounds(model.vertices, model.faces)
    lo = low - voxel_size
    hi = high + voxel_size
    with np.errstate(over="ignore"):
        counts = np.maximum(np.ceil((hi - lo) / voxel_size), 1)
    return lo, counts


def check_voxel_size(model: Model, voxel_size: float,
                     memory_limit=DEFAULT_MEMORY_LIMIT) -> None:
    """Refuse voxel sizes outside (0, 1), or whose voxelising would not fit in memory.

    Voxelising is bounded counting every cell as interior, the later stages by the interior
    the model's volume gives; :func:`check_memory` checks them again once it is known.

    Raises
    ------
    OptionError
        Naming the model, the grid the size would give, the memory it needs, the smallest
        voxel size that fits in ``memory_limit`` and how to raise the limit.
    """
    if isinstance(voxel_size, bool) or not (
            isinstance(voxel_size, (int, float, np.integer, np.floating))
            and np.isfinite(voxel_size)):
        raise OptionError(f"voxel_size must be a number in (0, 1), got {voxel_size!r}",
                          model.source)
    if not 0 < voxel_size < 1:
        raise OptionError(
            f"voxel_size must be in (0, 1) (a fraction of the unit cube), got {voxel_size!r}",
            model.source)
    check_memory(model, voxel_size, memory_limit)


def check_memory(model: Model, voxel_size: float, memory_limit=DEFAULT_MEMORY_LIMIT,
                 interior: int | None = None, joints: int = ASSUMED_JOINTS,
                 refined_interior: int = 0) -> None:
    """Refuse a voxel size whose run would need more than ``memory_limit`` bytes at its peak
    (:func:`estimate_memory`), or a grid of more than :data:`MAX_GRID_CELLS` cells.

    Parameters
    ----------
    model : Model
    voxel_size : float
    memory_limit : int
        Bytes, as :class:`~forcerig.core.options.RigOptions` holds it (it parses sizes such
        as ``"4GiB"``: :func:`~forcerig.core.options.parse_memory_limit`).
    interior : int, optional
        Interior voxels at ``voxel_size``, once voxelised (else every cell counts).
    joints : int
        Joints of the skeleton, once made.
    refined_interior : int
        Interior voxels of the refined thin parts, once refined.

    Raises
    ------
    OptionError
    """
    limit = _bytes(memory_limit)
    h = float(voxel_size)
    counts, cells, needed = _needed(model, h, interior, joints, refined_interior=refined_interior)
    if cells <= MAX_GRID_CELLS and needed <= limit:
        return
    shown = "x".join(f"{n:.0f}" if n < 1e12 else f"{n:.3g}" for n in counts)
    count = f"{cells / 1e6:.0f}M" if cells < 1e12 else f"{cells:.3g}"
    what = f" and {interior / 1e6:.3g}M interior voxels" if interior is not None else ""
    if cells > MAX_GRID_CELLS:
        reason = f"more than the {MAX_GRID_CELLS / 1e6:.0f}M cells a grid may hold"
    else:
        reason = f"which needs about {format_bytes(needed)}, more than the memory limit of " \
                 f"{format_bytes(limit)}"
    smallest = _smallest_fitting(model, limit, h, interior, joints)
    if smallest is None:
        least = _needed(model, 0.5, None, joints)[2]
        advice = (f"no voxel size fits in {format_bytes(limit)} for this mesh (it needs about "
                  f"{format_bytes(least)} at any voxel size); raise the limit with memory_limit, "
                  f"e.g. to {_round_up_gib(max(needed, least))}")
    else:
        advice = f"use voxel_size >= {smallest:.4g}"
        if cells <= MAX_GRID_CELLS:
            advice += (f", or raise the limit with memory_limit, e.g. to "
                       f"{_round_up_gib(needed)}")
    raise OptionError(f"voxel_size {h:.4g} gives a {shown} grid ({count} cells{what}), "
                      f"{reason}: {advice}", model.source)


def _bytes(memory_limit) -> int:
    """``memory_limit`` as a positive number of bytes, or an :class:`OptionError` saying so."""
    if isinstance(memory_limit, (int, np.integer)) and not isinstance(memory_limit, bool) \
            and memory_limit > 0:
        return int(memory_limit)
    raise OptionError(f"memory_limit must be a positive number of bytes here (RigOptions "
                      f"and make_options take sizes such as '4GiB'), got {memory_limit!r}")


def _round_up_gib(amount: float) -> str:
    return f"{int(np.ceil(amount / 2**30))}GiB"


def _needed(model: Model, h: float, interior, joints, scaled_from=None, refined_interior=0):
    """``(counts, cells, bytes)``: the grid's counts per axis and cells at voxel size ``h``,
    and the estimated peak of the run (:func:`estimate_memory`).

    With ``interior`` None (not voxelised yet), voxelising is bounded counting every cell as
    interior, and the later stages are judged by the interior the model's volume gives (20%
    more, at most every cell), to refuse a hopeless size before any work; ``scaled_from``
    ``(h0, n0)`` instead scales an interior count measured at ``h0`` to ``h`` (it grows as the
    inverse cube of the voxel size; 10% more for the rounding of the boundary layer).
    """
    _, counts = _grid_counts(model, h)
    with np.errstate(over="ignore"):
        cells = float(np.prod(counts))
    sizes = (len(model.faces), len(model.input_vertices))
    if scaled_from is not None:
        h0, n0 = scaled_from
        interior = min(cells, 1.1 * n0 * (h0 / h) ** 3)
    needed = estimate_memory(cells, interior, joints, *sizes, refined_interior)
    if interior is None and cells <= MAX_GRID_CELLS:
        guess = min(cells, 1.2 * _volume(model) / h**3)
        needed = max(needed, estimate_memory(cells, guess, joints, *sizes))
    return counts, cells, needed


def _fits(model, limit, h, interior_at, joints) -> bool:
    _, cells, needed = _needed(model, h, None, joints, scaled_from=interior_at)
    return cells <= MAX_GRID_CELLS and needed <= limit


def _volume(model: Model) -> float:
    """The volume the model's surface encloses (unit-cube units), by the divergence theorem
    over its outward-oriented faces; at most the box's."""
    a, b, c = (model.vertices[model.faces[:, k]] for k in range(3))
    volume = abs(float(np.einsum("ij,ij->", a, np.cross(b, c)))) / 6.0
    low, high = used_bounds(model.vertices, model.faces)
    return min(volume, float(np.prod(high - low)))


def _smallest_fitting(model: Model, limit: int, voxel_size: float, interior=None,
                      joints=ASSUMED_JOINTS):
    """The smallest voxel size (4 significant digits, rounded up) whose run fits in
    ``limit``, or None when not even a voxel size of 0.5 does."""
    interior_at = None if interior is None else (voxel_size, max(interior, 1))
    if not _fits(model, limit, 0.5, interior_at, joints):
        return None
    lo, hi = np.log(max(voxel_size, 1e-300)), np.log(0.5)  # lo does not fit, hi does
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if _fits(model, limit, float(np.exp(mid)), interior_at, joints):
            hi = mid
        else:
            lo = mid
    size = float(np.exp(hi))
    step = 10.0 ** (np.floor(np.log10(size)) - 3)
    shown = float(f"{np.ceil(size / step) * step:.4g}")
    while not _fits(model, limit, shown, interior_at, joints):
        shown = float(f"{shown + step:.4g}")
    return shown
