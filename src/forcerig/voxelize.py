"""Stage 2: voxelise the model and decide which voxel centres are interior (paper §3.1).

The paper shoots one ray per voxel to tell inside from outside; that fails on real meshes with
holes, flipped normals or overlapping parts. Here a voxel centre is interior when the
generalised winding number of the surface there exceeds 1/2. Winding numbers are only evaluated
where they can change: in a band of voxels along the surface, and on the boundary of each
connected region of the rest. The winding number is harmonic off the surface, so by the maximum
principle a region whose boundary values are all above (or all below) 1/2 is inside (or outside)
throughout, and only regions that straddle 1/2 (those that reach through a hole) are evaluated
voxel by voxel. On a closed, consistently oriented surface (most real models) the winding number
is the signed count of surface crossings along a ray, so counting them along the grid lines
gives it at every voxel centre at once.
"""

from __future__ import annotations

import functools

import warnings
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from .defaults import DEFAULT_MEMORY_LIMIT, DEFAULT_VOXEL_SIZE
from .errors import OptionError
from .model import Model, read_only
from .topology import used_bounds
from .winding import winding_numbers

#: The most voxels a grid may have whatever the memory: interior voxels are numbered in int32.
MAX_GRID_CELLS = 2**31 - 1

# Terms of the peak-memory estimate, bytes. Upper bounds of the peaks benchmarks/bench_memory.py
# measures (ru_maxrss of a fresh process rigging the 12-triangle cube, a 3x1x1 bar, homer and spot
# at voxel sizes 1/50 to 1/400, 0.06M to 16M cells): the interpreter with numpy, scipy, numba's
# compiled kernels, trimesh and the ray scene take 250-350 MB before any voxel; voxelising adds
# 12 bytes a cell (masks, labels) and 36 an interior voxel (indices, centres); the force field and
# skeleton 24 a cell and 150 an interior voxel (field vectors, magnitudes, thinning order,
# candidate tables); binding by volume distance keeps the field and grid and adds a node table
# (8 a cell), a 26-neighbour table (104 an interior voxel), the nearest-source lists (16 a
# candidate joint) and a tentative-length table (4 a joint): 256 + 16 c + 4 J an interior voxel.
_BASE_BYTES = 400e6
_VOXELIZE_CELL, _VOXELIZE_INTERIOR = 12.0, 36.0
_FIELD_CELL, _FIELD_INTERIOR = 24.0, 150.0
_BIND_CELL, _BIND_INTERIOR, _BIND_PER_CANDIDATE, _BIND_PER_JOINT = 32.0, 256.0, 16.0, 4.0
#: Bytes per face and per vertex of the mesh (its arrays, trimesh's, the ray scene's, skin).
_FACE_BYTES, _VERTEX_BYTES = 800.0, 400.0
#: Joints assumed before the skeleton is made (most shared models get 15-40); the binding is
#: checked again with the real count before it starts.
ASSUMED_JOINTS = 32
#: Candidate joints per vertex in the volume binding (S = 4, plus one spare).
_CANDIDATES = 5


def estimate_memory(cells, interior=None, joints=ASSUMED_JOINTS, faces=0, vertices=0) -> float:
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
        peaks.append(mesh + _FIELD_CELL * cells + _FIELD_INTERIOR * n)
        if joints > 1:  # one joint takes every vertex whole: no distance tables
            peaks.append(mesh + _BIND_CELL * cells + n * (
                _BIND_INTERIOR + _BIND_PER_CANDIDATE * candidates + _BIND_PER_JOINT * joints))
    return max(peaks)


def parse_memory_limit(value) -> int:
    """``memory_limit`` in bytes, from a number of bytes or a string such as ``"4GiB"``,
    ``"500MB"``, ``"8G"`` (K, M, G, T: powers of 1024 with or without ``i``; ``KB``, ``MB``...:
    powers of 1000).

    Raises
    ------
    OptionError
        For anything else, or a value that is not positive.
    """
    import re

    if isinstance(value, bool):
        value = None
    if isinstance(value, (int, float, np.integer, np.floating)) and np.isfinite(value) \
            and value > 0:
        return int(value)
    if isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*"
                             r"([kKmMgGtT]?)(i?)([bB]?)\s*", value)
        if match:
            number, prefix, binary, byte = match.groups()
            power = "kmgt".find(prefix.lower()) + 1 if prefix else 0
            base = 1000 if (byte and not binary and prefix) else 1024
            amount = float(number) * base ** power
            if amount >= 1:
                return int(amount)
    raise OptionError(f"memory_limit must be a number of bytes or a size such as '4GiB', "
                      f"'500MB', got {value!r}")


def format_bytes(amount: float) -> str:
    """``amount`` bytes in GiB or MiB, as a person reads them."""
    if not np.isfinite(amount) or amount >= 2**60:
        return "an unbounded amount" if not np.isfinite(amount) else f"{amount / 2**60:.3g} EiB"
    if amount >= 2**30:
        return f"{amount / 2**30:.1f} GiB"
    return f"{amount / 2**20:.0f} MiB"


class ThinPartWarning(UserWarning):
    """A part of the model holds no interior voxel at the chosen voxel size."""


@dataclass(frozen=True, eq=False)
class Grid:
    """The voxel grid over a model and its interior voxels.

    Attributes
    ----------
    origin : (3,) float64
        Unit-cube position of the grid's lowest corner; voxel ``(i, j, k)`` has its centre at
        ``origin + (i + 0.5, j + 0.5, k + 0.5) * voxel_size``.
    voxel_size : float
        Edge of a voxel, as a fraction of the unit cube (the paper's *Voxel-Size*).
    shape : (3,) int
        Number of voxels along x, y, z.
    interior : (nx, ny, nz) bool
        True where the voxel centre is inside the model.
    voxels : (k, 3) int32
        Grid indices of the interior voxels, in C order of the grid.
    centers : (k, 3) float64
        Unit-cube centres of the interior voxels, in the order of ``voxels``.
    skin_faces : (m,) bool
        Faces on the outer skin; False for faces buried inside another part of the solid.
    empty_parts : tuple of int
        Parts of the model that hold no interior voxel at this voxel size.
    """

    origin: np.ndarray
    voxel_size: float
    shape: tuple
    interior: np.ndarray
    voxels: np.ndarray
    centers: np.ndarray
    skin_faces: np.ndarray
    empty_parts: tuple

    @property
    def n_interior(self) -> int:
        return len(self.voxels)

    @functools.cached_property
    def row_index(self) -> np.ndarray:
        """(nx, ny, nz) int32, read-only: each interior voxel's row in ``voxels``, -1 elsewhere.

        Made once per grid: the skeleton stage looks voxels up in it from five places.
        """
        index = np.full(self.shape, -1, dtype=np.int32)
        index[tuple(self.voxels.T)] = np.arange(self.n_interior, dtype=np.int32)
        index.flags.writeable = False
        return index

    def centers_of(self, voxels: np.ndarray) -> np.ndarray:
        """Unit-cube centres of ``(k, 3)`` integer voxel indices."""
        return self.origin + (np.asarray(voxels, dtype=np.float64) + 0.5) * self.voxel_size

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel index ``(k, 3)`` holding each unit-cube point (clipped to the grid)."""
        index = np.floor((np.asarray(points, dtype=np.float64) - self.origin) / self.voxel_size)
        return np.clip(index, 0, np.asarray(self.shape) - 1).astype(np.int64)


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


def voxelize(model: Model, voxel_size: float = DEFAULT_VOXEL_SIZE,
             memory_limit=DEFAULT_MEMORY_LIMIT, *, warn: bool = True) -> Grid:
    """Voxelise ``model`` and mark interior voxel centres (paper §3.1, *Voxel-Size*).

    A voxel centre is interior when the generalised winding number of the whole surface there
    exceeds 1/2. When the surface is closed and consistently oriented, w is an integer off it,
    the signed number of crossings along a ray: crossings are counted along the grid lines
    through the voxel centres (:func:`interior_closed`), and only centres on or within
    rounding of the surface are evaluated. Otherwise (:func:`interior_general`) winding
    numbers are evaluated at the centres of the voxels the surface touches and at the centres
    of the free voxels next to them; every other voxel takes the verdict of its connected
    region of free voxels by the maximum principle, and only regions whose boundary values
    straddle 1/2 (they reach through a hole) are cut into pieces decided one by one
    (:func:`_resolve_mixed`). Either way the result equals evaluating ``w > 1/2`` at every
    voxel centre (tested), at a fraction of the cost.

    Faces buried inside the solid (overlapping parts) are found too (``Grid.skin_faces``), and
    parts with no interior voxel of their own are listed (``Grid.empty_parts``) and warned of.

    Parameters
    ----------
    model : Model
        A loaded model (see :func:`forcerig.model.load`).
    voxel_size : float
        Voxel edge as a fraction of the unit cube, in (0, 1).
    memory_limit : int or str
        Memory budget in bytes (or a size such as ``"4GiB"``); voxelising must fit in it,
        every cell counted as interior (:func:`check_voxel_size`). Default 2 GiB.
    warn : bool
        Warn of parts with no interior voxel (the force field, which refines them, warns of
        those still without one instead: :func:`forcerig.refine.warn_unrefined`).

    Returns
    -------
    Grid

    Raises
    ------
    OptionError
        The voxel size is out of range, or voxelising at it would need more than
        ``memory_limit`` (the message gives the smallest voxel size that fits).

    Warns
    -----
    ThinPartWarning
        When a part of the model holds no interior voxel (it is thinner than a voxel).

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 (voxelisation); Barill et al. 2018 (fast winding numbers).
    """
    check_voxel_size(model, voxel_size, memory_limit)
    origin, shape = grid_shape(model, voxel_size)
    vertices = model.vertices
    faces = model.faces
    h = float(voxel_size)
    if closed_and_consistent(faces, len(vertices)):
        interior, doubled = interior_closed(vertices, faces, origin, h, shape)
    else:
        interior, doubled = interior_general(vertices, faces, origin, h, shape)

    voxels = argwhere32(interior)
    skin, empty = _skin_and_empty_parts(model, origin, h, doubled, voxels)
    if empty and not len(voxels):
        warnings.warn(
            f"{model.source}: no voxel centre lies inside the model at voxel size "
            f"{voxel_size:.4g} ({model.n_parts} of {model.n_parts} parts are thinner than a "
            "voxel); use a smaller voxel size",
            ThinPartWarning,
            stacklevel=2,
        )
    elif empty and warn:
        shown = ", ".join(str(p) for p in empty[:10]) + (" ..." if len(empty) > 10 else "")
        warnings.warn(
            f"{model.source}: {len(empty)} of {model.n_parts} parts hold no interior voxel at "
            f"voxel size {voxel_size:.4g} (parts {shown}); they get no joints of their own and "
            "are bound to the nearest joints. Use a smaller voxel size to give them joints.",
            ThinPartWarning,
            stacklevel=2,
        )
    return Grid(
        origin=read_only(origin),
        voxel_size=h,
        shape=shape,
        interior=read_only(interior),
        voxels=read_only(voxels),
        centers=read_only(centres_of(voxels, origin, h)),
        skin_faces=read_only(skin),
        empty_parts=tuple(empty),
    )


def interior_closed(vertices, faces, origin, h, shape):
    """Interior (w > 1/2) and doubly covered (w > 3/2) voxels of a closed, consistently
    oriented surface, from crossing counts along the grid lines.

    There the winding number is an integer off the surface and equals the signed crossing
    count (:func:`closed_winding_numbers`), which costs a pass over the faces
    where the fast winding number would build a tree over them and sum over it per voxel. The
    few centres the count leaves unsure (on or within rounding of the surface) are evaluated
    with :func:`forcerig.winding.winding_numbers`, so that every voxel gets what
    :func:`interior_general` gives it.

    Returns
    -------
    interior, doubled : (nx, ny, nz) bool
    """
    w, unsure = closed_winding_numbers(vertices, faces, origin, h, shape)
    interior = w > 0
    doubled = w > 1
    if unsure.any():
        idx = np.argwhere(unsure)
        value = winding_numbers(vertices, faces, origin + (idx + 0.5) * h)
        where = tuple(idx.T)
        interior[where] = value > 0.5
        doubled[where] = value > 1.5
    return interior, doubled


def interior_general(vertices, faces, origin, h, shape, *, local: bool = False):
    """Interior (w > 1/2) and doubly covered (w > 3/2) voxels of any surface (holes, open
    parts, inconsistent windings), by winding numbers in the surface band and the maximum
    principle on the free regions (see :func:`voxelize`).

    With ``local`` the grid covers only part of the model (a box refined by
    :mod:`forcerig.refine`): its outer layer is not known to be outside, so the winding number
    is evaluated there too, as part of every region's boundary.

    Returns
    -------
    interior, doubled : (nx, ny, nz) bool
    """

    def centres(idx):
        return origin + (idx + 0.5) * h

    # Voxels whose closed cube meets a triangle: the winding number may jump inside them.
    surface = np.zeros(shape, dtype=np.bool_)
    mark_surface(vertices, faces, origin, h, surface)

    # Free voxels (their cubes miss the surface) in 6-connected regions; the boundary of a
    # region is where it touches surface voxels (and infinity, where w = 0, for the outer one).
    free = ~surface
    labels, n_regions = ndimage.label(free)
    boundary = free & ndimage.binary_dilation(surface)
    if local:
        layer = np.zeros(shape, dtype=np.bool_)
        layer[_outer_layer(labels)] = True
        boundary |= free & layer
    surface_idx = np.argwhere(surface)
    boundary_idx = np.argwhere(boundary)
    w = winding_numbers(vertices, faces, centres(np.concatenate([surface_idx, boundary_idx])))
    interior = np.zeros(shape, dtype=np.bool_)
    interior[tuple(surface_idx.T)] = w[:len(surface_idx)] > 0.5
    # Where the solid is covered twice (w near 2): overlapping parts, or a part through itself.
    doubled = np.zeros(shape, dtype=np.bool_)
    doubled[tuple(surface_idx.T)] = w[:len(surface_idx)] > 1.5
    doubled[tuple(boundary_idx.T)] = w[len(surface_idx):] > 1.5

    if n_regions:
        w_boundary = w[len(surface_idx):]
        region = labels[tuple(boundary_idx.T)]
        lowest = np.full(n_regions + 1, np.inf)
        highest = np.full(n_regions + 1, -np.inf)
        np.minimum.at(lowest, region, w_boundary)
        np.maximum.at(highest, region, w_boundary)
        outer = np.unique(labels[_outer_layer(labels)]) if not local else np.zeros(0, int)
        outer = outer[outer > 0]
        lowest[outer] = np.minimum(lowest[outer], 0.0)
        highest[outer] = np.maximum(highest[outer], 0.0)
        inside_region = lowest > 0.5
        inside_region[0] = False
        interior |= inside_region[labels]
        interior[tuple(boundary_idx.T)] = w_boundary > 0.5
        doubled |= (lowest > 1.5)[labels] & (labels > 0)
        mixed = np.flatnonzero((lowest <= 0.5) & (highest > 0.5))
        mixed = mixed[mixed > 0]
        if len(mixed):
            mask = np.zeros(n_regions + 1, dtype=np.bool_)
            mask[mixed] = True
            undecided = mask[labels]
            del labels
            known = np.full(shape, np.nan, dtype=np.float32)
            known[tuple(boundary_idx.T)] = w_boundary
            undecided[tuple(boundary_idx.T)] = False
            _resolve_mixed(vertices, faces, origin, h, undecided, interior, doubled, known)
        else:
            del labels
    return interior, doubled


#: Mixed regions are split until their pieces are at most this many voxels a side, then the
#: pieces still straddling 1/2 are evaluated voxel by voxel.
_SMALLEST_BLOCK = 4

#: When no more than this many voxels are undecided, they are evaluated in one go.
_EVALUATE_ALL_BELOW = 1 << 16


def _resolve_mixed(vertices, faces, origin, h, mixed, interior, doubled, known) -> None:
    """Decide the voxels of ``mixed`` (free voxels of regions reaching through a hole).

    The maximum principle holds on any sub-region too. The undecided voxels are cut by
    one-voxel planes at multiples of a block size (and along the grid's outer layer), the
    winding number is evaluated on the cut, and each connected piece left is decided from the
    known values next to it; pieces whose neighbouring values straddle 1/2 are cut again at
    half the block size, down to :data:`_SMALLEST_BLOCK`, and what remains is evaluated voxel by
    voxel. Only the neighbourhood of the surface where w = 1/2 spans a hole costs much.

    Parameters
    ----------
    mixed : (nx, ny, nz) bool
        Free voxels not yet decided.
    interior, doubled : (nx, ny, nz) bool
        Written: interior (w > 1/2) and doubly covered (w > 3/2) voxels.
    known : (nx, ny, nz) float32
        Winding numbers already evaluated at free voxels, NaN elsewhere; updated.
    """
    shape = np.asarray(mixed.shape)
    undecided = mixed.copy()

    def evaluate(mask):
        idx = np.argwhere(mask)
        if len(idx):
            w = winding_numbers(vertices, faces, origin + (idx + 0.5) * h)
            where = tuple(idx.T)
            interior[where] = w > 0.5
            doubled[where] |= w > 1.5
            known[where] = w
            undecided[where] = False

    block = 1 << int(np.ceil(np.log2(max(shape.max(), 2))))
    first = True
    while undecided.any():
        block //= 2
        # Each winding-number call rebuilds its tree over all faces: once few voxels are left,
        # one more call for all of them costs less than another level of cuts.
        if block < _SMALLEST_BLOCK or np.count_nonzero(undecided) <= _EVALUATE_ALL_BELOW:
            evaluate(undecided)
            break
        cut = np.zeros(mixed.shape, dtype=np.bool_)
        for axis in range(3):
            index = [slice(None)] * 3
            index[axis] = np.arange(0, shape[axis], block)
            cut[tuple(index)] = True
            if first:
                index[axis] = [0, shape[axis] - 1]
                cut[tuple(index)] = True
        first = False
        evaluate(cut & undecided)
        if not undecided.any():
            break
        # Pieces of what is left, and the range of known values next to each.
        box = tuple(slice(max(lo - 1, 0), hi + 2) for lo, hi in zip(*_bounds(undecided)))
        sub = undecided[box]
        pieces, n_pieces = ndimage.label(sub)
        values = known[box]
        lowest = np.full(n_pieces + 1, np.inf)
        highest = np.full(n_pieces + 1, -np.inf)
        for axis in range(3):
            for step in (1, -1):
                here = [slice(None)] * 3
                there = [slice(None)] * 3
                here[axis] = slice(0, -1) if step == 1 else slice(1, None)
                there[axis] = slice(1, None) if step == 1 else slice(0, -1)
                label = pieces[tuple(here)]
                value = values[tuple(there)]
                ok = (label > 0) & ~np.isnan(value)
                np.minimum.at(lowest, label[ok], value[ok])
                np.maximum.at(highest, label[ok], value[ok])
        inside = lowest > 0.5
        decided = (highest <= 0.5) | inside
        decided[0] = False
        inside[0] = False
        interior[box] |= inside[pieces]
        doubled[box] |= (lowest > 1.5)[pieces] & (pieces > 0)
        undecided[box] &= ~decided[pieces]


def _bounds(mask):
    """Lowest and highest index ``(3,), (3,)`` of the True voxels of ``mask``."""
    lo, hi = [], []
    for axis in range(3):
        other = tuple(a for a in range(3) if a != axis)
        any_ = mask.any(axis=other)
        nz = np.flatnonzero(any_)
        lo.append(int(nz[0]))
        hi.append(int(nz[-1]))
    return lo, hi


def _skin_and_empty_parts(model, origin, h, doubled, voxels):
    """Which faces are outer skin, and which parts hold no interior voxel of their own.

    A face is buried (not skin) when the solid lies on both of its sides: the winding number
    of the whole surface just off both sides exceeds 1/2 (an arm mesh pushed into a torso, a
    part passing through itself). The test runs on the faces that can be buried: every face
    lying in the box of another part, and faces next to doubly covered voxels (w > 3/2). So
    where parts overlap the answer is exact; where a single part passes through itself, an
    overlap thinner than about a voxel (no voxel centre with w > 3/2) is not found. A part is empty when none of the interior voxel centres
    in its box has its own winding number above 1/2.

    Parameters
    ----------
    model : Model
    origin : (3,) float64
    h : float
    doubled : (nx, ny, nz) bool
        Voxels whose centre has winding number above 3/2.
    voxels : (k, 3) int
        Interior voxels.

    Returns
    -------
    skin : (m,) bool
    empty : list of int
    """
    vertices, faces, part = model.vertices, model.faces, model.part
    skin = np.ones(len(faces), dtype=np.bool_)
    n_parts = model.n_parts
    if doubled.any() or n_parts > 1:
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        normal = np.cross(b - a, c - a)
        length = np.linalg.norm(normal, axis=1)
        centroid = (a + b + c) / 3.0
        maybe = np.zeros(len(faces), dtype=np.bool_)
        if doubled.any():
            near = ndimage.binary_dilation(doubled, structure=np.ones((3, 3, 3), bool))
            cell = np.floor((centroid - origin) / h).astype(np.int64)
            cell = np.clip(cell, 0, np.asarray(doubled.shape) - 1)
            maybe |= near[tuple(cell.T)]
        # Faces of one part inside the box of another may be buried in it, however thin the
        # overlap (a shirt over a body): test them all.
        for p in range(n_parts):
            lo, hi = _part_box(model, p)
            maybe |= ((part != p) & (centroid >= lo).all(axis=1)
                      & (centroid <= hi).all(axis=1))
        candidates = np.flatnonzero(maybe & (length > 0))
        offset = 1e-3 * h
        # In a closed, outward-oriented part the solid is always behind a face (the part's own
        # winding number is 1 there), so only the front needs testing; open parts test both.
        behind_is_solid = _closed_parts(faces, part, len(vertices))[part]

        def solid_on_both_sides(which, points):
            unit = normal[which] / length[which, None]
            back = np.flatnonzero(~behind_is_solid[which])
            w = winding_numbers(vertices, faces, np.concatenate(
                [points + offset * unit, points[back] - offset * unit[back]]))
            front = w[:len(which)]
            front[back] = np.minimum(front[back], w[len(which):])
            return front > 0.5

        if len(candidates):
            buried = candidates[solid_on_both_sides(candidates, centroid[candidates])]
            skin[buried] = False
            # Keep the first ring of buried faces around the skin: where a part's surface
            # crosses another's, the faces the seam cuts are only partly buried, and a gap
            # there would let rays out of a closed solid. Hits on them are at most about an
            # edge length short.
            touches_skin = np.zeros(len(vertices), dtype=np.bool_)
            touches_skin[faces[skin]] = True
            skin[buried[touches_skin[faces[buried]].any(axis=1)]] = True

    empty: list[int] = []
    if n_parts <= 1:
        return skin, ([] if len(voxels) else [0])
    centers = centres_of(voxels, origin, h)
    for p in range(n_parts):
        own = faces[part == p]
        lo, hi = _part_box(model, p)
        inside_box = np.flatnonzero((centers >= lo).all(axis=1) & (centers <= hi).all(axis=1))
        # Most of a big part's box is inside it: try an even spread of a few voxels first.
        stride = max(1, len(inside_box) // 256)
        first = inside_box[::stride]
        if len(first) and (winding_numbers(vertices, own, centers[first]) > 0.5).any():
            continue
        rest = np.setdiff1d(inside_box, first, assume_unique=True)
        if not len(rest) or not (winding_numbers(vertices, own, centers[rest]) > 0.5).any():
            empty.append(p)
    return skin, empty


def closed_and_consistent(faces: np.ndarray, n_vertices: int) -> bool:
    """Whether every edge of the (non-degenerate) faces is crossed once in each direction.

    Then the surface is closed and consistently oriented, and its winding number is an
    integer everywhere off it.
    """
    return bool(_closed_and_consistent_kernel(np.ascontiguousarray(faces, dtype=np.int64),
                                              int(n_vertices)))


@numba.njit(cache=True)
def _closed_and_consistent_kernel(faces, n_vertices):
    """:func:`closed_and_consistent`: no directed edge twice and each one's reverse present.

    The directed edges are bucketed by their first vertex (a counting sort), so each test
    scans a vertex's few out-edges instead of sorting every edge's key.
    """
    m = faces.shape[0]
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    n_edges = 0
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        if a == b or b == c or c == a:
            continue
        start[a + 1] += 1
        start[b + 1] += 1
        start[c + 1] += 1
        n_edges += 3
    if n_edges == 0:
        return False
    for v in range(n_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    head = np.empty(n_edges, dtype=np.int64)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        if a == b or b == c or c == a:
            continue
        head[fill[a]] = b
        fill[a] += 1
        head[fill[b]] = c
        fill[b] += 1
        head[fill[c]] = a
        fill[c] += 1
    for a in range(n_vertices):
        for e in range(start[a], start[a + 1]):
            b = head[e]
            for e2 in range(e + 1, start[a + 1]):
                if head[e2] == b:
                    return False  # a -> b twice
            found = False
            for e2 in range(start[b], start[b + 1]):
                if head[e2] == a:
                    found = True
                    break
            if not found:
                return False  # a -> b without b -> a
    return True


def _closed_parts(faces: np.ndarray, part: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(n_parts,) bool``: whether every edge of a part is shared by exactly two of its faces."""
    n_parts = int(part.max()) + 1 if len(part) else 0
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(part.astype(np.int64), 3)
    key = (owner * n_vertices + edges[:, 0]) * n_vertices + edges[:, 1]
    _, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    open_edge = count[inverse.ravel()] != 2
    closed = np.ones(n_parts, dtype=np.bool_)
    closed[np.unique(owner[open_edge])] = False
    return closed


def _part_box(model, p):
    """Lowest and highest corner ``(3,), (3,)`` of part ``p``'s vertices."""
    used = np.unique(model.faces[model.part == p])
    return model.vertices[used].min(axis=0), model.vertices[used].max(axis=0)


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
                 interior: int | None = None, joints: int = ASSUMED_JOINTS) -> None:
    """Refuse a voxel size whose run would need more than ``memory_limit`` bytes at its peak
    (:func:`estimate_memory`), or a grid of more than :data:`MAX_GRID_CELLS` cells.

    Parameters
    ----------
    model : Model
    voxel_size : float
    memory_limit : int or str
        Bytes, or a size such as ``"4GiB"`` (:func:`parse_memory_limit`).
    interior : int, optional
        Interior voxels at ``voxel_size``, once voxelised (else every cell counts).
    joints : int
        Joints of the skeleton, once made.

    Raises
    ------
    OptionError
    """
    limit = parse_memory_limit(memory_limit)
    h = float(voxel_size)
    counts, cells, needed = _needed(model, h, interior, joints)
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


def _round_up_gib(amount: float) -> str:
    return f"{int(np.ceil(amount / 2**30))}GiB"


def _needed(model: Model, h: float, interior, joints, scaled_from=None):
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
    needed = estimate_memory(cells, interior, joints, *sizes)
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


def _outer_layer(labels: np.ndarray) -> tuple:
    mask = np.zeros(labels.shape, dtype=bool)
    mask[0, :, :] = mask[-1, :, :] = mask[:, 0, :] = mask[:, -1, :] = True
    mask[:, :, 0] = mask[:, :, -1] = True
    return np.nonzero(mask)


def centres_of(voxels: np.ndarray, origin: np.ndarray, h: float) -> np.ndarray:
    """``(k, 3) float64`` centres of ``(k, 3)`` voxel indices, without big temporaries."""
    out = voxels.astype(np.float64)
    out += 0.5
    out *= h
    out += origin
    return out


@numba.njit(cache=True)
def argwhere32(mask):
    """``np.argwhere(mask)`` for a 3-D mask, as ``(k, 3) int32`` without an int64 copy."""
    nx, ny, nz = mask.shape
    count = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if mask[i, j, k]:
                    count += 1
    out = np.empty((count, 3), dtype=np.int32)
    n = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if mask[i, j, k]:
                    out[n, 0] = i
                    out[n, 1] = j
                    out[n, 2] = k
                    n += 1
    return out


@numba.njit(cache=True, inline="always")
def _axis_separates(ax, ay, az, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z, half):
    p0 = ax * v0x + ay * v0y + az * v0z
    p1 = ax * v1x + ay * v1y + az * v1z
    p2 = ax * v2x + ay * v2y + az * v2z
    r = half * (abs(ax) + abs(ay) + abs(az))
    return min(p0, p1, p2) > r or max(p0, p1, p2) < -r


@numba.njit(cache=True)
def _tri_box(cx, cy, cz, half, a, b, c) -> bool:
    """Whether triangle ``abc`` meets the closed cube ``(cx, cy, cz) +- half`` (13-axis SAT).

    Akenine-Moller, Fast 3D triangle-box overlap testing, JGT 2001.
    """
    v0x, v0y, v0z = a[0] - cx, a[1] - cy, a[2] - cz
    v1x, v1y, v1z = b[0] - cx, b[1] - cy, b[2] - cz
    v2x, v2y, v2z = c[0] - cx, c[1] - cy, c[2] - cz
    if min(v0x, v1x, v2x) > half or max(v0x, v1x, v2x) < -half:
        return False
    if min(v0y, v1y, v2y) > half or max(v0y, v1y, v2y) < -half:
        return False
    if min(v0z, v1z, v2z) > half or max(v0z, v1z, v2z) < -half:
        return False
    for i in range(3):
        if i == 0:
            ex, ey, ez = v1x - v0x, v1y - v0y, v1z - v0z
        elif i == 1:
            ex, ey, ez = v2x - v1x, v2y - v1y, v2z - v1z
        else:
            ex, ey, ez = v0x - v2x, v0y - v2y, v0z - v2z
        # Axes unit_j x edge_i.
        if _axis_separates(0.0, -ez, ey, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z, half):
            return False
        if _axis_separates(ez, 0.0, -ex, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z, half):
            return False
        if _axis_separates(-ey, ex, 0.0, v0x, v0y, v0z, v1x, v1y, v1z, v2x, v2y, v2z, half):
            return False
    e0x, e0y, e0z = v1x - v0x, v1y - v0y, v1z - v0z
    e1x, e1y, e1z = v2x - v1x, v2y - v1y, v2z - v1z
    nx = e0y * e1z - e0z * e1y
    ny = e0z * e1x - e0x * e1z
    nz = e0x * e1y - e0y * e1x
    d = nx * v0x + ny * v0y + nz * v0z
    return abs(d) <= half * (abs(nx) + abs(ny) + abs(nz))


@numba.njit(cache=True)
def mark_surface(vertices, faces, origin, h, out):
    """Mark every voxel whose closed cube meets a triangle (conservatively, exact SAT test).

    Each triangle is walked column by column along its dominant normal axis, testing only the
    few voxels of each column that its plane passes through.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    origin : (3,) float64
        Lowest corner of the grid.
    h : float
        Voxel edge.
    out : (nx, ny, nz) bool
        Set to True where a triangle meets the voxel; never cleared.
    """
    shape = out.shape
    half = 0.5 * h * (1.0 + 1e-6)
    center = np.empty(3)
    n = np.empty(3)
    lo = np.empty(3, dtype=np.int64)
    hi = np.empty(3, dtype=np.int64)
    for f in range(faces.shape[0]):
        a = vertices[faces[f, 0]]
        b = vertices[faces[f, 1]]
        c = vertices[faces[f, 2]]
        for j in range(3):
            lo[j] = max(int(np.floor((min(a[j], b[j], c[j]) - origin[j]) / h - 1e-6)), 0)
            hi[j] = min(int(np.floor((max(a[j], b[j], c[j]) - origin[j]) / h + 1e-6)),
                        shape[j] - 1)
        n[0] = (b[1] - a[1]) * (c[2] - a[2]) - (b[2] - a[2]) * (c[1] - a[1])
        n[1] = (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2])
        n[2] = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        w = 0
        if abs(n[1]) > abs(n[w]):
            w = 1
        if abs(n[2]) > abs(n[w]):
            w = 2
        u = (w + 1) % 3
        v = (w + 2) % 3
        d = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
        for i in range(lo[u], hi[u] + 1):
            for j in range(lo[v], hi[v] + 1):
                if n[w] != 0.0:
                    # Range of the plane's w over the column's cell [u0, u1] x [v0, v1].
                    u0 = origin[u] + i * h
                    v0 = origin[v] + j * h
                    wmin = np.inf
                    wmax = -np.inf
                    for du in range(2):
                        for dv in range(2):
                            z = (d - n[u] * (u0 + du * h) - n[v] * (v0 + dv * h)) / n[w]
                            wmin = min(wmin, z)
                            wmax = max(wmax, z)
                    k0 = max(lo[w], int(np.floor((wmin - origin[w]) / h - 1e-6)))
                    k1 = min(hi[w], int(np.floor((wmax - origin[w]) / h + 1e-6)))
                else:
                    k0 = lo[w]
                    k1 = hi[w]
                for k in range(k0, k1 + 1):
                    center[u] = origin[u] + (i + 0.5) * h
                    center[v] = origin[v] + (j + 0.5) * h
                    center[w] = origin[w] + (k + 0.5) * h
                    if _tri_box(center[0], center[1], center[2], half, a, b, c):
                        if w == 0:
                            out[k, i, j] = True
                        elif w == 1:
                            out[j, k, i] = True
                        else:
                            out[i, j, k] = True


#: A line through voxel centres whose projection comes within this of a triangle's edge (the
#: 2-D cross product of the edge and the point, in unit-cube units squared) may be miscounted
#: by rounding: its crossings are not trusted. Rounding in the cross products of unit-cube
#: coordinates is below 1e-15.
_EDGE_TOLERANCE = 1e-12

#: A voxel centre within this distance of a triangle's plane, where the line through it
#: crosses the triangle, is taken to be on the surface, where the winding number is not an
#: integer: it is not decided by crossings.
_PLANE_TOLERANCE = 1e-9


def closed_winding_numbers(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray,
                           h: float, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Winding numbers of a closed, consistently oriented surface at every voxel centre.

    Off such a surface (every edge crossed once each way, see
    :func:`closed_and_consistent`) the winding number is an integer: the
    number of times a ray from the point crosses the surface from inside to outside minus the
    number of times it crosses back. Counting the crossings of the grid lines through the
    voxel centres (one line per column, along the third axis) gives it at every centre in
    time linear in the faces and voxels, where the fast winding number (Barill et al. 2018)
    builds a tree over the faces and sums over it per point. Centres the count cannot decide
    robustly (their line passes within rounding of an edge or a vertex, or they lie within
    rounding of a face) are reported as unsure; the voxel lines along the other two axes are
    counted for those, and the centres still unsure are left to the caller.

    Parameters
    ----------
    vertices : (n, 3) float64
        In the unit cube.
    faces : (m, 3) int64
        A closed surface, every edge crossed once in each direction.
    origin : (3,) float64
        Lowest corner of the grid; centre ``(i, j, k)`` is at ``origin + (i + 0.5, j + 0.5,
        k + 0.5) * h``.
    h : float
        Voxel edge.
    shape : tuple of 3 int

    Returns
    -------
    w : (nx, ny, nz) int32
        The winding number at every centre that is not unsure (0 at those that are).
    unsure : (nx, ny, nz) bool
        Centres to evaluate otherwise (on or within rounding of the surface).

    References
    ----------
    .. [1] Jacobson, Kavan, Sorkine-Hornung. Robust Inside-Outside Segmentation using
       Generalized Winding Numbers. SIGGRAPH 2013 (on a closed surface the generalised winding
       number is the signed crossing count).
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    origin = np.ascontiguousarray(origin, dtype=np.float64)
    w = np.zeros(shape, dtype=np.int32)
    unsure = np.zeros(shape, dtype=np.bool_)
    _count_crossings(vertices, faces, origin, float(h), 2, w, unsure)
    if unsure.any():
        # Each unsure centre lies on two other lines; either may decide it.
        for axis in (0, 1):
            if not unsure.any():
                break
            w_axis = np.zeros(shape, dtype=np.int32)
            unsure_axis = np.zeros(shape, dtype=np.bool_)
            _count_crossings(vertices, faces, origin, float(h), axis, w_axis, unsure_axis)
            settled = unsure & ~unsure_axis
            w[settled] = w_axis[settled]
            unsure &= unsure_axis
    w[unsure] = 0
    return w, unsure


@numba.njit(cache=True)
def _count_crossings(vertices, faces, origin, h, axis, w, unsure):
    """Signed crossing counts along the grid lines parallel to ``axis`` (see
    :func:`closed_winding_numbers`); ``w`` and ``unsure`` (zeros) are written.

    A ray from a centre towards ``-axis`` leaves the solid through a face whose (outward)
    normal has a negative ``axis`` component: such a crossing adds 1 to every centre past it
    along the line, a face facing the other way subtracts 1, so the running sum along the line
    is the winding number.
    """
    # (u, v) index the lines, t runs along them.
    u = (axis + 1) % 3
    v = (axis + 2) % 3
    nu, nv, nt = w.shape[u], w.shape[v], w.shape[axis]
    # delta[line, t]: change of the count from centre t - 1 to centre t; one spare slot past
    # the end takes crossings beyond the last centre.
    delta = np.zeros((nu, nv, nt + 1), dtype=np.int32)
    bad_line = np.zeros((nu, nv), dtype=np.bool_)
    near = np.zeros((nu, nv, nt), dtype=np.bool_)
    ou, ov, ot = origin[u], origin[v], origin[axis]
    for f in range(faces.shape[0]):
        a = vertices[faces[f, 0]]
        b = vertices[faces[f, 1]]
        c = vertices[faces[f, 2]]
        au, av, at = a[u], a[v], a[axis]
        bu, bv, bt = b[u], b[v], b[axis]
        cu, cv, ct = c[u], c[v], c[axis]
        # Lines whose centre (pu, pv) may lie in the triangle's projection, its edges included.
        lo_u = max(int(np.ceil((min(au, bu, cu) - ou) / h - 0.5 - 1e-6)), 0)
        hi_u = min(int(np.floor((max(au, bu, cu) - ou) / h - 0.5 + 1e-6)), nu - 1)
        lo_v = max(int(np.ceil((min(av, bv, cv) - ov) / h - 0.5 - 1e-6)), 0)
        hi_v = min(int(np.floor((max(av, bv, cv) - ov) / h - 0.5 + 1e-6)), nv - 1)
        if lo_u > hi_u or lo_v > hi_v:
            continue
        # Normal (a - b) x ... in 3-D: its length turns a distance along the line into one
        # from the plane.
        e1x, e1y, e1z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        e2x, e2y, e2z = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        n_len = np.sqrt(nx * nx + ny * ny + nz * nz)
        for i in range(lo_u, hi_u + 1):
            pu = ou + (i + 0.5) * h
            for j in range(lo_v, hi_v + 1):
                pv = ov + (j + 0.5) * h
                # Twice the signed areas of (b, c, p), (c, a, p), (a, b, p): the barycentric
                # weights of a, b and c times twice the projected area.
                wa = (bu - pu) * (cv - pv) - (bv - pv) * (cu - pu)
                wb = (cu - pu) * (av - pv) - (cv - pv) * (au - pu)
                wc = (au - pu) * (bv - pv) - (av - pv) * (bu - pu)
                tol = _EDGE_TOLERANCE
                if wa > tol and wb > tol and wc > tol:
                    sign = -1
                elif wa < -tol and wb < -tol and wc < -tol:
                    sign = 1
                else:
                    if ((wa >= -tol and wb >= -tol and wc >= -tol)
                            or (wa <= tol and wb <= tol and wc <= tol)):
                        bad_line[i, j] = True  # through or within rounding of an edge
                    continue
                # Counter-clockwise in (u, v) (positive weights) is a normal along +axis,
                # which the ray towards -axis enters through: -1 past it; clockwise +1.
                total = wa + wb + wc
                t = (wa * at + wb * bt + wc * ct) / total
                pos = (t - ot) / h - 0.5  # the crossing in units of centres along the line
                first = int(np.floor(pos)) + 1  # first centre past the crossing
                if first < 0:
                    first = 0
                if first > nt:
                    first = nt
                delta[i, j, first] += sign
                # The nearest centres on either side: on the surface?
                scale = abs(total) / n_len if n_len > 0.0 else 0.0
                for k in (first - 1, first):
                    if 0 <= k < nt:
                        if abs(ot + (k + 0.5) * h - t) * scale <= _PLANE_TOLERANCE:
                            near[i, j, k] = True
    for i in range(nu):
        for j in range(nv):
            count = 0
            for k in range(nt):
                count += delta[i, j, k]
                index_u, index_v, index_t = i, j, k
                if axis == 2:
                    w[index_u, index_v, index_t] = count
                    unsure[index_u, index_v, index_t] = near[i, j, k] or bad_line[i, j]
                elif axis == 0:
                    # u = 1, v = 2
                    w[index_t, index_u, index_v] = count
                    unsure[index_t, index_u, index_v] = near[i, j, k] or bad_line[i, j]
                else:
                    # u = 2, v = 0
                    w[index_v, index_t, index_u] = count
                    unsure[index_v, index_t, index_u] = near[i, j, k] or bad_line[i, j]
