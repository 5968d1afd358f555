"""Multi-resolution voxelisation: finer local grids where the base grid misses the model
(the multi-resolution voxelisation of the paper's future work, §5).

At one *Voxel-Size* (§3.1) a part thinner than about a voxel holds no interior voxel centre:
it gets no force field, no thinned curve and no joints. Here the surface the base grid misses
is found (:func:`find_thin_regions`): skin vertices farther than :data:`UNCOVERED_VOXELS` base
voxels from every interior voxel centre, grouped by the mesh's edges, one region per group
(merged where their boxes meet). Each region's box is voxelised again, 2, 4, 8 times finer, as
far as needed for its surface to lie within :data:`UNCOVERED_VOXELS` fine voxels of the fine
interior, up to ``max_refinement`` (:func:`refine_field`). The fine interior voxels that the
base interior does not already cover (farther than :data:`COVERED_VOXELS` base voxels from its
centres) are split into 26-connected components; each gets a force field of its own, cast
with the same rays against the same scene and summed by the same formula, so its forces are in
the same (unit-cube) units as the base field's. The skeleton stage thins each component and
places its joints exactly as it does on the base grid, and joins each fine skeleton to the
base skeleton where the component touches the covered interior (a separate part: where it lies
nearest to the body), see :func:`forcerig.skeleton.skeletonize`.
"""

from __future__ import annotations

import dataclasses
import weakref
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..core.compiled import kernel
from ..core.defaults import DEFAULT_MAX_REFINEMENT, MIN_LIMB_LENGTH, MIN_PART_EXTENT
from ..core.options import check_max_refinement
from ..core.results import ReadOnlyArrays, read_only
from .voxelize import (Grid, centres_of,
                       closed_and_consistent, interior_closed, interior_general)

__all__ = ["ThinRegion", "RefinedField", "find_thin_regions", "refine_field",
           "uncovered_vertices", "binding_grid",
           "DEFAULT_MAX_REFINEMENT"]

#: A skin vertex farther than this many voxels from every interior voxel centre is not
#: covered by the grid. On a part the grid resolves the surface lies within about a voxel of
#: the nearest interior centre (at most half a voxel diagonal past the outermost centre, plus
#: the surface's curvature within a voxel); 2.5 leaves a margin for sharp edges.
UNCOVERED_VOXELS = 2.5

#: A fine interior voxel centre within this many base voxels of a base interior centre is
#: covered by the base grid (the base skeleton already runs through there). The band of
#: solid between the outermost base centres and the surface is at most about a voxel thick
#: where the base grid resolves the shape, so 1.5 covers it and no sliver of it is thinned.
COVERED_VOXELS = 1.5

#: A region of uncovered vertices is refined only when one of them lies this many base voxels
#: farther than :data:`UNCOVERED_VOXELS` from every interior centre: a cone's tip runs a voxel
#: or two past the last interior centre (a horn, an ear) and needs no curve of its own.
MIN_REGION_VOXELS = 2.0

#: Padding of a region's box, in base voxels, so the fine grid reaches into the covered
#: interior where the region attaches.
REGION_PADDING = 2.0

#: Interior pieces spanning fewer voxels than this along every axis get no curve of the base
#: skeleton (:data:`forcerig.core.defaults.MIN_PART_EXTENT`) and cover nothing.
MIN_COVERING_EXTENT = MIN_PART_EXTENT

#: Fewest fine voxels a component needs to get a skeleton of its own.
MIN_COMPONENT_VOXELS = 8

#: Shortest component (its box's longest side, unit cube) that gets a skeleton: the
#: skeleton's own shortest limb (:data:`forcerig.core.defaults.MIN_LIMB_LENGTH`); a shorter
#: bit (a horn's tip, an ear's rim) would add joints no artist puts there.
MIN_COMPONENT_LENGTH = MIN_LIMB_LENGTH

#: A component whose contact with the covered interior spans more than this share of its
#: own length lies along the body (armour plates, a flap of clothing, a sheet glued to a
#: side), not out from it as a limb does through its cross-section: it gets no skeleton.
MAX_CONTACT_SHARE = 0.5

#: Most cells of one region's fine grid. Voxelising costs about 20 bytes a cell, the force
#: field about 80 bytes and 98 directions an interior voxel; 2**21 cells keep a region under
#: about 50 MB (a tenth of the peak of a 268k-triangle rig). A region needing more is refined
#: as far as the cap allows.
MAX_REGION_CELLS = 2**21

#: Most fine cells voxelised for one model, all levels and regions together, as a multiple
#: of the base grid's cells (and at least :data:`MAX_REGION_CELLS`): refinement costs at most
#: a few times the base voxelisation. Regions are refined largest first until it is spent.
MAX_REFINED_SHARE = 8

#: Separate parts smaller than this share of the model's box diagonal (their box's longest
#: side) are not refined: artists leave such parts (buttons, eyes, buckles) without joints
#: (benchmarks/artist_parts.py on the shared rigged models: none of the 11 parts under 1% holds
#: an artist's joint, a third of those of 1-5% do).
MIN_PART_SIZE = 0.01

#: Most regions refined in one model, largest first (each costs a voxelisation and a few
#: thousand rays at least): a model with hundreds of thin loose parts (a tree's leaves) keeps
#: its budget.
MAX_REGIONS = 64


@dataclass(frozen=True, eq=False)
class ThinRegion(ReadOnlyArrays):
    """Skin the base grid misses: a group of uncovered vertices (see :func:`find_thin_regions`).

    Attributes
    ----------
    points : (r, 3) float64
        The region's uncovered skin points (vertices, and points along the edges every
        voxel), unit cube.
    low, high : (3,) float64
        The region's box in the unit cube, padded by :data:`REGION_PADDING` base voxels.
    parts : tuple of int
        The model's parts the region's vertices belong to.
    """

    points: np.ndarray
    low: np.ndarray
    high: np.ndarray
    parts: tuple


@dataclass(frozen=True, eq=False)
class RefinedField(ReadOnlyArrays):
    """The force field of one fine component (paper §3.1 on a finer local grid, §5).

    Attributes
    ----------
    field : ForceField
        Over a local grid of voxel size ``base voxel size / factor``; its interior is the
        component's voxels only. Forces are in the unit cube's units, as the base field's.
    factor : int
        How many times finer than the base grid.
    contact : (c, 3) float64
        Unit-cube centres of the component's voxels next to the covered interior (where the
        component attaches to the body); empty for a part lying apart.
    replaces : (r,) int64
        Base interior points (rows of the base grid's voxels) in crumbs of the base interior
        (see :func:`covering_interior`) within the component's box: the component supersedes
        their joints.
    """

    field: object
    factor: int
    contact: np.ndarray
    replaces: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))


def _offsets(radius: int) -> np.ndarray:
    """Integer offsets within ``radius`` voxels, nearest first (ties in C order)."""
    r = np.arange(-radius, radius + 1)
    grid = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    length = (grid * grid).sum(axis=1)
    order = np.argsort(length, kind="stable")
    return np.ascontiguousarray(grid[order], dtype=np.int64)


def _grow(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` dilated by a cube of ``2 radius + 1`` voxels (outside the array is False):
    ``ndimage.binary_dilation`` with that cube, as three running maxima along the axes
    (a quarter of its time)."""
    out = np.ascontiguousarray(mask, dtype=np.bool_).view(np.uint8)
    for axis in range(3):
        out = ndimage.maximum_filter1d(out, 2 * radius + 1, axis=axis, mode="constant", cval=0)
    return out.view(np.bool_)


def _core(mask: np.ndarray) -> np.ndarray:
    """The voxels of ``mask`` whose six face neighbours are in it too (outside the array is
    not): ``ndimage.binary_erosion`` by the 6-neighbour cross, by slicing (a sixth of its
    time)."""
    mask = np.asarray(mask, dtype=np.bool_)
    out = mask.copy()
    for axis in range(3):
        low, high = [slice(None)] * 3, [slice(None)] * 3
        low[axis], high[axis] = slice(0, -1), slice(1, None)
        out[tuple(high)] &= mask[tuple(low)]
        out[tuple(low)] &= mask[tuple(high)]
        edge = [slice(None)] * 3
        edge[axis] = 0
        out[tuple(edge)] = False
        edge[axis] = -1
        out[tuple(edge)] = False
    return out


@kernel
def _uncovered(points, origin, h, interior, offsets, limit):
    """``(n,) bool``: points farther than ``limit`` from every interior voxel centre."""
    nx, ny, nz = interior.shape
    limit2 = limit * limit
    out = np.ones(len(points), dtype=np.bool_)
    for p in range(len(points)):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        ci = int(np.floor((px - origin[0]) / h))
        cj = int(np.floor((py - origin[1]) / h))
        ck = int(np.floor((pz - origin[2]) / h))
        for o in range(len(offsets)):
            i = ci + offsets[o, 0]
            j = cj + offsets[o, 1]
            k = ck + offsets[o, 2]
            if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and interior[i, j, k]:
                dx = origin[0] + (i + 0.5) * h - px
                dy = origin[1] + (j + 0.5) * h - py
                dz = origin[2] + (k + 0.5) * h - pz
                if dx * dx + dy * dy + dz * dz <= limit2:
                    out[p] = False
                    break
    return out


def uncovered_vertices(points: np.ndarray, origin: np.ndarray, h: float,
                       interior: np.ndarray, voxels: float = UNCOVERED_VOXELS) -> np.ndarray:
    """Which points lie farther than ``voxels`` voxels from every interior voxel centre.

    Parameters
    ----------
    points : (n, 3) float
        Unit-cube points.
    origin : (3,) float
        The grid's lowest corner.
    h : float
        Voxel edge.
    interior : (nx, ny, nz) bool
    voxels : float

    Returns
    -------
    (n,) bool
    """
    offsets = _offsets(int(np.ceil(voxels)) + 1)
    return _uncovered(np.ascontiguousarray(points, dtype=np.float64),
                      np.ascontiguousarray(origin, dtype=np.float64), float(h),
                      np.ascontiguousarray(interior), offsets, float(voxels) * h)


def find_thin_regions(model, grid: Grid, coverage: np.ndarray | None = None) -> list:
    """The skin the base grid misses, in regions to voxelise again (paper §5).

    Skin points (the vertices of faces the grid keeps as skin, and points along their edges
    every voxel) farther than :data:`UNCOVERED_VOXELS` voxels from every covering voxel
    centre (:func:`covering_interior`) are grouped along the edges; a group reaching
    :data:`MIN_REGION_VOXELS` voxels farther still, and leaving the covered skin through a
    seam no longer than :data:`MAX_CONTACT_SHARE` of its own length (a limb leaves the body
    through its cross-section; a sheet lying along the body, along its whole edge), is a
    region, its box padded by
    :data:`REGION_PADDING` voxels; regions whose boxes meet are merged (so two close fingers
    are voxelised once). A separate part holding no interior voxel is one region (or several);
    so is the thin protrusion of a part, where the surface runs on past the interior.

    Parameters
    ----------
    model : Model
    grid : Grid
        The base grid.
    coverage : (nx, ny, nz) bool, optional
        :func:`covering_interior` of the grid, if already made.

    Returns
    -------
    list of ThinRegion
        Largest box first, at most :data:`MAX_REGIONS`.
    """
    h = grid.voxel_size
    faces = model.faces[np.asarray(grid.skin_faces, dtype=np.bool_)]
    nodes, node_part, long_edges, count = _skin_samples(model.vertices, faces, model.faces,
                                                        model.part, h)
    if coverage is None:
        coverage = covering_interior(grid)
    far = np.zeros(len(nodes), dtype=np.bool_)
    live = np.flatnonzero(node_part >= 0)
    far[live] = uncovered_vertices(nodes[live], grid.origin, h, coverage)
    if not far.any():
        return []
    links = _links(model.vertices, faces, long_edges, count, far, h)
    # Groups of far points along the links between far points.
    index = np.flatnonzero(far)
    slot = np.full(len(nodes), -1, dtype=np.int64)
    slot[index] = np.arange(len(index))
    both = links[far[links].all(axis=1)]
    adjacency = coo_matrix((np.ones(len(both)), (slot[both[:, 0]], slot[both[:, 1]])),
                           shape=(len(index), len(index)))
    n_groups, label = connected_components(adjacency, directed=False)
    # Each group's covered neighbours bound it on the body's side.
    one = links[far[links[:, 0]] != far[links[:, 1]]]
    one = np.where(far[one[:, :1]], one, one[:, ::-1])  # (far, covered)
    ring_group = label[slot[one[:, 0]]]
    ring_node = one[:, 1]
    reach = distance_to_cover(nodes[index], grid, coverage)
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n_groups + 1))
    ring_order = np.argsort(ring_group, kind="stable")
    ring_bounds = np.searchsorted(ring_group[ring_order], np.arange(n_groups + 1))
    boxes = []
    for g in range(n_groups):
        mine = order[bounds[g]:bounds[g + 1]]
        if reach[mine].max() < (UNCOVERED_VOXELS + MIN_REGION_VOXELS) * h:
            continue
        members = index[mine]
        ring = ring_node[ring_order[ring_bounds[g]:ring_bounds[g + 1]]]
        points = nodes[np.concatenate([members, ring])]
        low, high = points.min(axis=0), points.max(axis=0)
        if len(ring) and np.ptp(nodes[ring], axis=0).max() > \
                MAX_CONTACT_SHARE * (high - low).max():
            continue  # leaves the body along a long seam: lies along it (see refine_field)
        boxes.append([low - REGION_PADDING * h, high + REGION_PADDING * h, [members]])
    # Merge regions whose padded boxes meet, until none do.
    merged = True
    while merged and len(boxes) > 1:
        merged = False
        out = []
        for box in boxes:
            for other in out:
                if (box[0] <= other[1]).all() and (box[1] >= other[0]).all():
                    other[0] = np.minimum(other[0], box[0])
                    other[1] = np.maximum(other[1], box[1])
                    other[2].extend(box[2])
                    merged = True
                    break
            else:
                out.append(box)
        boxes = out
    size = part_sizes(model)
    regions = []
    for low, high, members in boxes:
        members = np.sort(np.concatenate(members))
        parts = tuple(int(p) for p in np.unique(node_part[members]))
        if parts and all(size[p] < MIN_PART_SIZE for p in parts):
            continue  # buttons and eyes: artists give them no joints
        regions.append(ThinRegion(points=nodes[members], low=low, high=high, parts=parts))
    regions.sort(key=lambda r: (-float(np.prod(r.high - r.low)), tuple(r.low)))
    return regions[:MAX_REGIONS]


def _skin_samples(vertices, skin_faces, faces, part, h):
    """Points of the skin to test for cover: the vertices of the skin faces and points every
    voxel or less along their edges longer than a voxel (a low-poly limb has vertices at its
    ends only).

    Returns
    -------
    nodes : (v + s, 3) float64
        The model's merged vertices, then the edge samples.
    node_part : (v + s,) int64
        Each node's part; -1 for vertices no skin face uses.
    long_edges : (e, 2) int64
        The edges sampled, in the order of their samples.
    count : (e,) int64
        Samples on each of them.
    """
    n = len(vertices)
    vertex_part = np.full(n, -1, dtype=np.int64)
    vertex_part[faces.ravel()] = np.repeat(part, 3)
    on_skin = np.zeros(n, dtype=np.bool_)
    on_skin[skin_faces.ravel()] = True
    vertex_part[~on_skin] = -1
    edges = _long_edges(np.ascontiguousarray(vertices, dtype=np.float64),
                        np.ascontiguousarray(skin_faces, dtype=np.int64), float(h))
    if len(edges):
        low, high = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
        keys = np.unique(low * n + high)  # each edge once (np.unique(axis=0) costs more)
        edges = np.stack([keys // n, keys % n], axis=1)
    length = np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1)
    count = np.maximum(np.ceil(length / h).astype(np.int64) - 1, 0)
    edge_of = np.repeat(np.arange(len(edges)), count)
    first = np.repeat(np.cumsum(count) - count, count)
    t = (np.arange(len(edge_of)) - first + 1) / (count[edge_of] + 1)
    a, b = edges[edge_of, 0], edges[edge_of, 1]
    samples = vertices[a] + t[:, None] * (vertices[b] - vertices[a])
    nodes = np.concatenate([vertices, samples])
    node_part = np.concatenate([vertex_part, vertex_part[a]])
    return nodes, node_part, edges.astype(np.int64), count


@kernel
def _long_edges(vertices, faces, h):
    """``(e, 2) int64``: the face edges longer than ``h`` (each once per face using it)."""
    limit = h * h
    out = np.empty((3 * faces.shape[0], 2), dtype=np.int64)
    count = 0
    for f in range(faces.shape[0]):
        for e in range(3):
            a = faces[f, e]
            b = faces[f, (e + 1) % 3]
            dx = vertices[b, 0] - vertices[a, 0]
            dy = vertices[b, 1] - vertices[a, 1]
            dz = vertices[b, 2] - vertices[a, 2]
            if dx * dx + dy * dy + dz * dz > limit:
                out[count, 0] = a
                out[count, 1] = b
                count += 1
    return out[:count]


def _links(vertices, skin_faces, long_edges, count, far, h):
    """Links between consecutive nodes along the skin's edges that touch a far node: edges
    of at most a voxel vertex to vertex, longer ones through their samples."""
    n = len(vertices)
    edges = skin_faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    edges = edges[far[edges].any(axis=1)]
    short = edges[np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1) <= h]
    total = int(count.sum())
    edge_of = np.repeat(np.arange(len(long_edges)), count)
    k = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    ids = n + np.arange(total)
    a, b = long_edges[edge_of, 0], long_edges[edge_of, 1]
    starts = np.stack([a[k == 0], ids[k == 0]], axis=1)
    last = k == count[edge_of] - 1
    ends = np.stack([ids[last], b[last]], axis=1)
    inner = np.stack([ids[:-1], ids[1:]], axis=1)[edge_of[:-1] == edge_of[1:]] \
        if total > 1 else np.zeros((0, 2), dtype=np.int64)
    links = np.concatenate([short, starts, ends, inner]).astype(np.int64)
    return links[far[links].any(axis=1)]


def distance_to_cover(points, grid: Grid, coverage) -> np.ndarray:
    """``(k,) float64``: each point's distance to the nearest covering voxel centre."""
    if not coverage.any():
        return np.full(len(points), np.inf)
    return cKDTree(grid.centers_of(np.argwhere(coverage))).query(points)[0]


def covering_interior(grid: Grid) -> np.ndarray:
    """``(nx, ny, nz) bool``: the interior voxels that stand for the model at the base size.

    A 26-connected piece of the interior other than the largest that has no core voxel (one
    whose six neighbours are all interior: the piece is at most about two voxels thick), or
    that spans fewer than :data:`MIN_COVERING_EXTENT` voxels along every axis, is a crumb of
    a part thinner than the grid resolves (voxel centres it holds here and there along a thin
    leg): it covers nothing, and the fine grids that cover it supersede its joints.
    """
    cached = _COVERAGE.get(grid)
    if cached is not None:
        return cached
    interior = np.asarray(grid.interior)
    labels, n = ndimage.label(interior, structure=np.ones((3, 3, 3), bool))
    coverage = interior
    if n > 1:
        sizes = np.bincount(labels.ravel(), minlength=n + 1)
        sizes[0] = 0
        core = _core(interior)
        has_core = np.zeros(n + 1, dtype=np.bool_)
        has_core[np.unique(labels[core])] = True
        boxes = ndimage.find_objects(labels)
        crumb = [i + 1 for i, box in enumerate(boxes)
                 if i + 1 != int(sizes.argmax()) and (
                     not has_core[i + 1]
                     or max(b.stop - b.start for b in box) < MIN_COVERING_EXTENT)]
        if crumb:
            coverage = interior & ~np.isin(labels, crumb)
    coverage = read_only(coverage)
    _COVERAGE[grid] = coverage
    return coverage


#: :func:`covering_interior` of the grids alive (refine_field and the warning both ask).
_COVERAGE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _local_interior(model, closed: bool, origin, h, shape):
    """Interior (w > 1/2) of the voxel centres of a local grid (as :func:`voxelize` decides)."""
    if closed:
        interior, _ = interior_closed(model.vertices, model.faces, origin, h, shape)
        return interior
    # An open or inconsistent surface: the band and maximum principle of voxelize, with the
    # box's outer layer evaluated rather than taken to be outside.
    interior, _ = interior_general(model.vertices, model.faces, origin, h, shape, local=True)
    return interior


def _covered(centres, grid: Grid, coverage) -> np.ndarray:
    """``(k,) bool``: centres within :data:`COVERED_VOXELS` base voxels of a base interior
    centre."""
    return ~uncovered_vertices(centres, grid.origin, grid.voxel_size, coverage,
                               COVERED_VOXELS)


def _fine_grid(region: ThinRegion, h: float, factor: int):
    """Origin and shape of a region's grid at ``h / factor``, aligned with the base grid's
    voxel corners."""
    fine = h / factor
    low = np.floor(region.low / h) * h
    shape = tuple(int(n) for n in np.maximum(np.ceil((region.high - low) / fine), 1))
    return low, fine, shape


def refine_field(model, grid: Grid, cast, *, max_refinement: int = DEFAULT_MAX_REFINEMENT,
                 regions=None) -> tuple:
    """Force fields on finer local grids where the base grid misses the model (paper §5).

    For each region of :func:`find_thin_regions`, the box is voxelised at ``h / 2``, ``h / 4``,
    ... up to ``h / max_refinement``, stopping at the first level at which the region's
    vertices all lie within :data:`UNCOVERED_VOXELS` fine voxels of the fine interior (a few
    interior voxels across the thin part) or the region's grid would exceed
    :data:`MAX_REGION_CELLS`. The fine interior voxels not covered by the base interior
    (:data:`COVERED_VOXELS`) are cut into 26-connected components; each component of at
    least :data:`MIN_COMPONENT_VOXELS` voxels that reaches within two fine voxels of the
    region's vertices gets a force field, cast by ``cast``.

    Parameters
    ----------
    model : Model
    grid : Grid
        The base grid.
    cast : callable
        ``cast(local_grid) -> ForceField`` (the same rays, scene and formula as the base
        field; see :func:`forcerig.field.force.force_field`).
    max_refinement : int
        The finest level, as a factor of the base voxel size (1: no refinement).
    regions : list of ThinRegion, optional
        Default :func:`find_thin_regions`.

    Returns
    -------
    tuple of RefinedField
        In the order of the regions, components in grid order within each.

    References
    ----------
    .. [1] Liu et al. 2003, §5 (multi-resolution voxelisation), §3.1 (the force field).
    """
    max_refinement = check_max_refinement(max_refinement)
    if max_refinement == 1:
        return ()
    coverage = covering_interior(grid)
    if regions is None:
        regions = find_thin_regions(model, grid, coverage)
    if not regions:
        return ()
    h = grid.voxel_size
    closed = closed_and_consistent(model.faces, len(model.vertices))
    crumbs = np.flatnonzero(~coverage[tuple(grid.voxels.T)])
    crumb_centres = grid.centers[crumbs]
    out = []
    budget = max(MAX_REFINED_SHARE * int(np.prod(grid.shape, dtype=np.int64)),
                 MAX_REGION_CELLS)
    for region in regions:
        points = region.points
        factor = 1
        best = None
        while factor < max_refinement:
            factor *= 2
            origin, fine, shape = _fine_grid(region, h, factor)
            cells = int(np.prod(shape, dtype=np.int64))
            if cells > min(MAX_REGION_CELLS, budget):
                break
            budget -= cells
            level = _level(model, grid, coverage, closed, points, origin, fine, shape)
            best = (factor, origin, fine, shape, level)
            if level["resolved"]:
                break
        if best is None:
            continue
        factor, origin, fine, shape, level = best
        labels, sizes, reaches = level["labels"], level["sizes"], level["reaches"]
        free = level["free"]  # the free voxels, in grid order
        free_label = labels[tuple(free.T)]
        touching = _next_to(level["covered"], free)  # next to the covered interior
        boxes = ndimage.find_objects(labels)
        for c in range(1, len(sizes)):
            if sizes[c] < MIN_COMPONENT_VOXELS or not reaches[c]:
                continue
            length = max(b.stop - b.start for b in boxes[c - 1])
            if length * fine < MIN_COMPONENT_LENGTH:
                continue  # shorter than a limb the skeleton keeps (a horn's tip, an ear)
            mine = free_label == c
            members = free[mine]
            contact_voxels = members[touching[mine]]
            if len(contact_voxels) and np.ptp(contact_voxels, axis=0).max() + 1 > \
                    MAX_CONTACT_SHARE * length:
                continue  # lies along the body (a plate, a flap of clothing): no limb
            local = _component_grid(grid, origin, fine, members)
            contact = centres_of(contact_voxels, origin, fine)
            low = local.origin - h
            high = local.origin + np.asarray(local.shape) * fine + h
            replaces = crumbs[((crumb_centres >= low) & (crumb_centres <= high)).all(axis=1)]
            out.append(RefinedField(field=cast(local), factor=factor,
                                    contact=contact, replaces=replaces))
    return tuple(out)


def _level(model, grid: Grid, coverage, closed: bool, points, origin, fine, shape) -> dict:
    """One level of a region's refinement: its fine interior cut into the components the base
    interior does not cover, and whether the level resolves the region: every region point
    within :data:`UNCOVERED_VOXELS` fine voxels of the fine interior, nine tenths of the free
    voxels near the region in components of :data:`MIN_COMPONENT_VOXELS` voxels or more (not
    in crumbs of voxel centres that lie on the surface), and each of those a few voxels
    across (a core voxel, see :func:`covering_interior`)."""
    interior = _local_interior(model, closed, origin, fine, shape)
    voxels = np.argwhere(interior).astype(np.int32)
    centres = centres_of(voxels, origin, fine)
    covered = _covered(centres, grid, coverage)
    free_voxels = voxels[~covered].astype(np.int64)
    free = np.zeros(shape, dtype=np.bool_)
    free[tuple(free_voxels.T)] = True
    cells = np.floor((points - origin) / fine).astype(np.int64)
    cells = cells[((cells >= 0) & (cells < np.asarray(shape))).all(axis=1)]
    cube = np.ones((3, 3, 3), bool)
    labels, n = ndimage.label(free, structure=cube)
    sizes = np.bincount(labels[tuple(free_voxels.T)], minlength=n + 1)
    sizes[0] = 0
    # The components with a voxel within three fine voxels (a 7-voxel cube) of the region.
    reaches = _labels_near(labels, np.unique(cells, axis=0), NEAR_REGION_VOXELS, n)
    covered_mask = np.zeros(shape, dtype=np.bool_)
    covered_mask[tuple(voxels[covered].T)] = True
    near_sizes = sizes[reaches]
    big = near_sizes[near_sizes >= MIN_COMPONENT_VOXELS].sum()
    # A few voxels across: every large component reaching the region has a core voxel (its
    # six neighbours in it too), as the base interior's pieces must to cover anything.
    core = _core(free)
    has_core = np.zeros(n + 1, dtype=np.bool_)
    has_core[np.unique(labels[core])] = True
    cored = bool(has_core[reaches & (sizes >= MIN_COMPONENT_VOXELS)].all())
    resolved = (big > 0 and big >= 0.9 * near_sizes.sum() and cored
                and not uncovered_vertices(points, origin, fine, interior).any())
    return {"labels": labels, "sizes": sizes, "reaches": reaches, "resolved": bool(resolved),
            "covered": covered_mask, "free": free_voxels}


#: A fine component reaches a region when one of its voxels lies within this many fine voxels
#: (along each axis) of a voxel holding one of the region's points.
NEAR_REGION_VOXELS = 3


@kernel
def _labels_near(labels, cells, radius, n):
    """``(n + 1,) bool``: the labels (not 0) found within ``radius`` voxels along each axis of
    the ``cells`` (k, 3): what ``np.unique(labels[dilation of the cells by a cube of
    2 radius + 1])`` gives, without dilating the whole grid."""
    nx, ny, nz = labels.shape
    out = np.zeros(n + 1, dtype=np.bool_)
    for c in range(cells.shape[0]):
        i0, j0, k0 = cells[c, 0], cells[c, 1], cells[c, 2]
        for i in range(max(i0 - radius, 0), min(i0 + radius + 1, nx)):
            for j in range(max(j0 - radius, 0), min(j0 + radius + 1, ny)):
                for k in range(max(k0 - radius, 0), min(k0 + radius + 1, nz)):
                    out[labels[i, j, k]] = True
    out[0] = False
    return out


@kernel
def _next_to(mask, cells):
    """``(k,) bool``: cells (k, 3) with a voxel of ``mask`` among their 26 neighbours or
    themselves: ``ndimage.binary_dilation(mask, 3x3x3 cube)`` at those cells only."""
    nx, ny, nz = mask.shape
    out = np.zeros(cells.shape[0], dtype=np.bool_)
    for c in range(cells.shape[0]):
        i0, j0, k0 = cells[c, 0], cells[c, 1], cells[c, 2]
        found = False
        for i in range(max(i0 - 1, 0), min(i0 + 2, nx)):
            for j in range(max(j0 - 1, 0), min(j0 + 2, ny)):
                for k in range(max(k0 - 1, 0), min(k0 + 2, nz)):
                    if mask[i, j, k]:
                        found = True
        out[c] = found
    return out


def _component_grid(grid: Grid, origin, fine, idx) -> Grid:
    """A grid over one component's box (plus a voxel), its interior the component's voxels
    ``idx`` (k, 3), in grid order."""
    idx = np.asarray(idx, dtype=np.int64)
    lo = idx.min(axis=0) - 1
    hi = idx.max(axis=0) + 2
    shape = tuple(int(v) for v in hi - lo)
    interior = np.zeros(shape, dtype=np.bool_)
    interior[tuple((idx - lo).T)] = True
    local_origin = origin + lo * fine
    voxels = np.argwhere(interior).astype(np.int32)
    return Grid(origin=np.asarray(local_origin, dtype=np.float64), voxel_size=fine,
                shape=shape, interior=interior, voxels=voxels,
                centers=centres_of(voxels, local_origin, fine),
                skin_faces=grid.skin_faces, empty_parts=())


def binding_grid(grid: Grid, refined) -> Grid:
    """The base grid with every base voxel holding a fine interior voxel centre of ``refined``
    marked interior: the grid the skin binding's volume distance walks (paper §3.4 on the
    multi-resolution grid of §5).

    The binding measures distances through the interior of one grid. A thin part the base
    grid misses has no base interior voxel, so its vertices would reach the joints of its fine
    curve only through the body (a finger's vertices, through the palm: bound to the palm's
    or a neighbouring finger's joints). The base voxels its fine voxels fall in carry the path
    along the part instead.

    Parameters
    ----------
    grid : Grid
        The base grid.
    refined : sequence of RefinedField

    Returns
    -------
    Grid
        ``grid`` itself when ``refined`` is empty (the binding is then bit for bit the base
        grid's); else a copy with the added voxels (its interior is the binding's, not the
        force field's).
    """
    if not len(refined):
        return grid
    interior = np.array(grid.interior)
    shape = np.asarray(grid.shape)
    for piece in refined:
        cells = np.floor((piece.field.grid.centers - grid.origin) / grid.voxel_size)
        cells = cells.astype(np.int64)
        cells = cells[((cells >= 0) & (cells < shape)).all(axis=1)]
        interior[tuple(cells.T)] = True
    voxels = np.argwhere(interior).astype(np.int32)
    return dataclasses.replace(grid, interior=interior, voxels=voxels,
                               centers=centres_of(voxels, grid.origin, grid.voxel_size))


def part_sizes(model) -> np.ndarray:
    """``(n_parts,) float64``: each part's longest box side over the model's box diagonal."""
    used = np.unique(model.faces)
    diagonal = float(np.linalg.norm(model.vertices[used].max(0) - model.vertices[used].min(0)))
    lo = np.full((model.n_parts, 3), np.inf)
    hi = np.full((model.n_parts, 3), -np.inf)
    corners = model.vertices[model.faces]
    np.minimum.at(lo, model.part, corners.min(axis=1))
    np.maximum.at(hi, model.part, corners.max(axis=1))
    return (hi - lo).max(axis=1) / max(diagonal, 1e-300)
