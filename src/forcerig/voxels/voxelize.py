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

import warnings

import numpy as np
from scipy import ndimage

from ..core.compiled import kernel
from ..core.defaults import DEFAULT_MEMORY_LIMIT, DEFAULT_VOXEL_SIZE
from .memory import check_voxel_size, grid_shape
from ..core.results import Grid, Model
from .surface import closed_winding_numbers, mark_surface
from ..geometry.topology import closed_parts
from .winding import winding_numbers


class ThinPartWarning(UserWarning):
    """A part of the model holds no interior voxel at the chosen voxel size."""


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
        A loaded model (see :func:`forcerig.io.model.load`).
    voxel_size : float
        Voxel edge as a fraction of the unit cube, in (0, 1).
    memory_limit : int
        Memory budget in bytes (``RigOptions.memory_limit``); voxelising must fit in it,
        every cell counted as interior (:func:`check_voxel_size`). Default 2 GiB.
    warn : bool
        Warn of parts with no interior voxel (the force field, which refines them, warns of
        those still without one instead: :func:`forcerig.voxels.unrefined.warn_unrefined`).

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

    voxels = np.argwhere(interior).astype(np.int32)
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
        origin=origin,
        voxel_size=h,
        shape=shape,
        interior=interior,
        voxels=voxels,
        centers=centres_of(voxels, origin, h),
        skin_faces=skin,
        empty_parts=tuple(empty),
    )


def interior_closed(vertices, faces, origin, h, shape):
    """Interior (w > 1/2) and doubly covered (w > 3/2) voxels of a closed, consistently
    oriented surface, from crossing counts along the grid lines.

    There the winding number is an integer off the surface and equals the signed crossing
    count (:func:`closed_winding_numbers`), which costs a pass over the faces
    where the fast winding number would build a tree over them and sum over it per voxel. The
    few centres the count leaves unsure (on or within rounding of the surface) are evaluated
    with :func:`forcerig.voxels.winding.winding_numbers`, so that every voxel gets what
    :func:`interior_general` gives it.

    Returns
    -------
    interior, doubled : (nx, ny, nz) bool
    """
    w, unsure = closed_winding_numbers(vertices, faces, origin, h, shape)
    interior = w > 0
    doubled = w > 1
    if unsure.any():
        settle_by_winding(vertices, faces, origin, h, np.argwhere(unsure), interior, doubled)
    return interior, doubled


def settle_by_winding(vertices, faces, origin, h, idx, interior, doubled) -> np.ndarray:
    """Settle voxels the cheaper tests leave unsure by the generalized winding number at their
    centres (:func:`forcerig.voxels.winding.winding_numbers`): interior where it exceeds
    1/2, doubly covered where it exceeds 3/2 (§3.1; every voxeliser's last word).

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int
    origin : (3,) float64
    h : float
        The grid's lowest corner and voxel size.
    idx : (k, 3) int
        The voxels to settle.
    interior, doubled : (nx, ny, nz) bool
        Written at ``idx``: ``interior`` set to w > 1/2, ``doubled`` raised where w > 3/2.

    Returns
    -------
    (k,) float64
        The winding numbers, for callers that decide more from them.
    """
    w = winding_numbers(vertices, faces, origin + (idx + 0.5) * h)
    where = tuple(idx.T)
    interior[where] = w > 0.5
    doubled[where] |= w > 1.5
    return w


def interior_general(vertices, faces, origin, h, shape, *, local: bool = False):
    """Interior (w > 1/2) and doubly covered (w > 3/2) voxels of any surface (holes, open
    parts, inconsistent windings), by winding numbers in the surface band and the maximum
    principle on the free regions (see :func:`voxelize`).

    With ``local`` the grid covers only part of the model (a box refined by
    :mod:`forcerig.voxels.refine`): its outer layer is not known to be outside, so the winding number
    is evaluated there too, as part of every region's boundary.

    Returns
    -------
    interior, doubled : (nx, ny, nz) bool
    """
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
    interior = np.zeros(shape, dtype=np.bool_)
    # Where the solid is covered twice (w near 2): overlapping parts, or a part through itself.
    doubled = np.zeros(shape, dtype=np.bool_)
    # The boundary's interior is set again below, after the regions it bounds are filled.
    w = settle_by_winding(vertices, faces, origin, h,
                          np.concatenate([surface_idx, boundary_idx]), interior, doubled)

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
            where = tuple(idx.T)
            known[where] = settle_by_winding(vertices, faces, origin, h, idx, interior, doubled)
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
        behind_is_solid = closed_parts(faces, part, len(vertices), oriented=False)[part]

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


@kernel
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


def _part_box(model, p):
    """Lowest and highest corner ``(3,), (3,)`` of part ``p``'s vertices."""
    used = np.unique(model.faces[model.part == p])
    return model.vertices[used].min(axis=0), model.vertices[used].max(axis=0)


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
