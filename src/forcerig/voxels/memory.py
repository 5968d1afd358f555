"""What a voxel size costs: the grid's shape, the estimated peak memory of a run, the budget
(``memory_limit``) and the smallest voxel size that fits it, checked before the work."""

from __future__ import annotations

import sys

import numpy as np

from ..core.compiled import ahead_of_time
from ..core.defaults import DEFAULT_MEMORY_LIMIT, DEFAULT_N_RAYS, MAX_DIFFUSED_ENTRIES
from ..core.errors import OptionError
from ..core.results import Model
from ..geometry.topology import used_bounds


#: The most voxels a grid may have whatever the memory: interior voxels are numbered in int32.
MAX_GRID_CELLS = 2**31 - 1


# Terms of the peak-memory estimate, bytes: upper bounds of the peaks (high-water resident
# memory of a fresh process) that benchmarks/bench_memory.py measures, stage by stage
# (``--stages``), on twelve meshes of 1k to 2M triangles at the default options (``--meshes``)
# and on grids of 0.06M to 16M cells (the voxel sweep); figures in benchmarks/RESULTS.md.
# The interpreter with numpy, scipy, forcerig and its kernels built ahead of time holds the
# base; numba's JIT (its compiler and the cached kernels it loads) adds its own; so does
# trimesh once imported (every reader but the plain-OBJ scanner uses it).
_BASE_BYTES = 92e6
_JIT_BYTES = 118e6
_TRIMESH_BYTES = 35e6
#: What trimesh's readers keep beside the model, a face.
_TRIMESH_FACE_BYTES = 60.0

# Voxelising: 6 bytes a cell (masks) and 84 an interior voxel (labels, indices, centres, the
# crossing counts' work arrays).
_VOXELIZE_CELL, _VOXELIZE_INTERIOR = 6.0, 84.0

# The force field: 30 a cell and 160 an interior voxel (the grid's index, field vectors,
# magnitudes, shortest hits); the cast's block of point-direction pairs
# (field.force.PAIRS_PER_BLOCK, at most 2**22: their distances, ray starts and hits, and
# the Embree threads' buffers) adds a fixed part and 12 bytes a pair, the rays of an interior
# voxel being DEFAULT_N_RAYS directions.
_FIELD_CELL, _FIELD_INTERIOR = 30.0, 160.0
_RAYS_BYTES, _RAY_PAIR_BYTES, _RAY_PAIRS_MAX = 16e6, 12.0, float(2**22)

# A skeleton of more than one joint, beside the field: on fine grids its stages and the body
# stage after them (forcerig.body: plan, placement, names) peak at 800-1000 bytes an interior
# voxel (measured), 1100 counted; its test of bones running outside the mesh builds a
# winding-number tree over the surface (forcerig.geometry.winding.winding_tree), 200 bytes a
# face while it lasts. A single joint skips both.
_SKELETON_INTERIOR, _TREE_FACE_BYTES = 1100.0, 200.0

# Binding by volume distance keeps the field and grid and adds a node table (8 a cell), a
# 26-neighbour table (104 an interior voxel), the nearest-source lists (16 a candidate joint)
# and a tentative-length table (4 a joint): 256 + 16 c + 4 J an interior voxel.
_BIND_CELL, _BIND_INTERIOR, _BIND_PER_CANDIDATE, _BIND_PER_JOINT = 32.0, 256.0, 16.0, 4.0

# The weighting holds a (vertices x joints) table of distances and its k smallest: 8 bytes a
# vertex and joint (traced); the diffusion along the surface (forcerig.binding.bone_heat)
# several such arrays at once (the given weights, conjugate gradients' vectors, the sorted
# weights): 40 bytes a vertex and joint where it runs (MAX_DIFFUSED_ENTRIES).
_BIND_VERTEX_JOINT, _WEIGHT_VERTEX_JOINT = 40.0, 8.0

#: Bytes per fine interior voxel of the thin parts refined on finer grids (§5): each part's
#: fine voxelising and cast, one part after another, and the fields kept.
_REFINED_INTERIOR = 2500.0

#: Bytes per cell of the refinement's budget (refine.MAX_REFINED_SHARE times the base cells,
#: at least refine.MAX_REGION_CELLS), counted before the thin parts are known for a model
#: whose mean thickness (twice its volume over its area) is under :data:`_THIN_VOXELS`
#: voxels: most of such a model is thinner than the grid resolves, and its refinement spends
#: the budget (a model of thick parts refines a few small ones, if any).
_REFINED_BUDGET_CELL = 45.0
_THIN_VOXELS = 3.0
_REFINED_SHARE, _REGION_CELLS = 8, 2**21

#: Bytes per face and per vertex of the mesh: its arrays, the loader's while it reads, the
#: ray scene's tree (Embree's), the skin's tables.
_FACE_BYTES, _VERTEX_BYTES = 200.0, 200.0

#: Bytes per face of a model of several parts: the winding-number tree over the surface that
#: settles the voxels the crossing count leaves unsure, and the ray scene's second tree over
#: the faces that may be buried (field.buried.Solid); each while it is built.
_PARTS_FACE_BYTES = 380.0

#: Bytes per ray followed on through faces that may be buried inside another part
#: (field.buried.follow_buried, at most BURIED_RAYS_PER_PASS rays at a time); the rays held
#: are counted as the cast's pairs times the share of the faces that may be buried.
_BURIED_RAY_BYTES, _BURIED_RAYS_MAX = 80.0, float(2**21)


#: Joints assumed before the skeleton is made (most shared models get 15-40); the binding is
#: checked again with the real count before it starts.
ASSUMED_JOINTS = 32


#: Candidate joints per vertex in the volume binding (S = 4, plus one spare).
_CANDIDATES = 5


def loaded_libraries() -> tuple[bool, bool]:
    """``(jit, trimesh)``: whether this process runs numba's JIT (the kernels were not built
    ahead of time: :func:`forcerig.core.compiled.ahead_of_time`), and whether it holds trimesh
    (imported to read every format but plain OBJ)."""
    return not ahead_of_time(), "trimesh" in sys.modules


def estimate_memory(cells, interior=None, joints=ASSUMED_JOINTS, faces=0, vertices=0,
                    refined_interior=0, *, parts=1, overlapping=0, refine_budget=0.0,
                    jit=None, trimesh=None) -> float:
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
    refined_interior : float
        Interior voxels of the thin parts refined on finer grids, once refined (§5).
    parts : int
        Connected parts of the mesh.
    overlapping : int
        Faces whose box meets another part's (they may be buried: winding numbers and rays
        followed through them).
    refine_budget : float
        Fine cells the refinement is expected to spend, before the thin parts are known.
    jit, trimesh : bool, optional
        Whether numba's JIT runs the kernels, and trimesh read the mesh; default what this
        process does (:func:`loaded_libraries`).

    Returns
    -------
    float
        The largest of the estimated peaks of voxelising, of the force field and skeleton,
        and of the binding.
    """
    n = float(cells) if interior is None else float(interior)
    cells = float(cells)
    if jit is None or trimesh is None:
        loaded = loaded_libraries()
        jit = loaded[0] if jit is None else jit
        trimesh = loaded[1] if trimesh is None else trimesh
    mesh = _BASE_BYTES + _FACE_BYTES * faces + _VERTEX_BYTES * vertices
    if jit:
        mesh += _JIT_BYTES
    if trimesh:
        mesh += _TRIMESH_BYTES + _TRIMESH_FACE_BYTES * faces
    # Several parts: winding numbers while voxelising, a second tree while the scene is built.
    parted = mesh + (_PARTS_FACE_BYTES * faces if parts > 1 else 0.0)
    peaks = [parted + _VOXELIZE_CELL * cells + _VOXELIZE_INTERIOR * n]
    if interior is not None:
        candidates = min(joints, _CANDIDATES)
        refined = (_REFINED_INTERIOR * float(refined_interior)
                   + _REFINED_BUDGET_CELL * float(refine_budget))
        pairs = n * DEFAULT_N_RAYS
        rays = _RAYS_BYTES + _RAY_PAIR_BYTES * min(pairs, _RAY_PAIRS_MAX)
        if overlapping and faces:
            rays += _BURIED_RAY_BYTES * min(pairs, _BURIED_RAYS_MAX) * overlapping / faces
        field = _FIELD_CELL * cells + _FIELD_INTERIOR * n
        peaks.append(parted + field + rays + refined)
        if joints > 1:  # one joint takes every vertex whole: no bones to test, no tables
            peaks.append(mesh + field + _SKELETON_INTERIOR * n + _TREE_FACE_BYTES * faces)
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
                 refined_interior: int | None = None) -> None:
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
    refined_interior : int, optional
        Interior voxels of the refined thin parts, once refined (before, the refinement of
        a thin model is counted at its budget).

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


def _needed(model: Model, h: float, interior, joints, scaled_from=None,
            refined_interior=None):
    """``(counts, cells, bytes)``: the grid's counts per axis and cells at voxel size ``h``,
    and the estimated peak of the run (:func:`estimate_memory`).

    With ``interior`` None (not voxelised yet), voxelising is bounded counting every cell as
    interior, and the later stages are judged by the interior the model's volume gives (20%
    more, at most every cell), to refuse a hopeless size before any work; ``scaled_from``
    ``(h0, n0)`` instead scales an interior count measured at ``h0`` to ``h`` (it grows as the
    inverse cube of the voxel size; 10% more for the rounding of the boundary layer). With
    ``refined_interior`` None (the thin parts not refined yet), a model thinner on average
    than :data:`_THIN_VOXELS` voxels counts the refinement's whole budget.
    """
    _, counts = _grid_counts(model, h)
    with np.errstate(over="ignore"):
        cells = float(np.prod(counts))
    volume, area, overlapping = _shape_of(model)
    sizes = {"faces": len(model.faces), "vertices": len(model.input_vertices),
             "parts": model.n_parts, "overlapping": overlapping}
    budget = 0.0
    if refined_interior is None:
        refined_interior = 0
        if 2 * volume < _THIN_VOXELS * h * area:
            budget = max(_REFINED_SHARE * cells, _REGION_CELLS)
    if scaled_from is not None:
        h0, n0 = scaled_from
        interior = min(cells, 1.1 * n0 * (h0 / h) ** 3)
    needed = estimate_memory(cells, interior, joints, refined_interior=refined_interior,
                             refine_budget=budget, **sizes)
    if interior is None and cells <= MAX_GRID_CELLS:
        guess = min(cells, 1.2 * volume / h**3)
        needed = max(needed, estimate_memory(cells, guess, joints, refine_budget=budget,
                                             **sizes))
    return counts, cells, needed


def _fits(model, limit, h, interior_at, joints) -> bool:
    _, cells, needed = _needed(model, h, None, joints, scaled_from=interior_at)
    return cells <= MAX_GRID_CELLS and needed <= limit


_last_shape: list = [None, (0.0, 0.0, 0)]  # the model last measured, and its measures


def _shape_of(model: Model) -> tuple[float, float, int]:
    """``(volume, area, overlapping)``: the volume the model's surface encloses (unit-cube
    units, by the divergence theorem over its outward-oriented faces, at most the box's), the
    surface's area, and the faces whose box meets another part's (those that may be buried:
    :func:`forcerig.field.buried.maybe_buried_faces` before the grid drops any). Kept for the
    model last asked about (the search for a fitting voxel size asks a hundred times)."""
    if _last_shape[0] is model:
        return _last_shape[1]
    a, b, c = (model.vertices[model.faces[:, k]] for k in range(3))
    volume = abs(float(np.einsum("ij,ij->", a, np.cross(b, c)))) / 6.0
    area = 0.5 * float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    low, high = used_bounds(model.vertices, model.faces)
    overlapping = 0
    if model.n_parts > 1:
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        part = np.asarray(model.part)
        part_lo = np.full((model.n_parts, 3), np.inf)
        part_hi = np.full((model.n_parts, 3), -np.inf)
        np.minimum.at(part_lo, part, lo)
        np.maximum.at(part_hi, part, hi)
        meets = np.zeros(len(part), dtype=np.bool_)
        for p in range(model.n_parts):
            meets |= (part != p) & (lo <= part_hi[p]).all(axis=1) & (hi >= part_lo[p]).all(axis=1)
        overlapping = int(meets.sum())
    _last_shape[:] = [model, (min(volume, float(np.prod(high - low))), area, overlapping)]
    return _last_shape[1]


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
