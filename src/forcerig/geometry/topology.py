"""Mesh topology for stage 1: directed edge pairs, the parts glued along manifold edges, their
orientation outward, and the bounds of the vertices the faces use."""

from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..core.kernels import stable_order


@numba.njit(cache=True)
def used_bounds(vertices, faces):
    """Lowest and highest corner ``(3,), (3,)`` of the vertices the faces use."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for f in range(faces.shape[0]):
        for corner in range(3):
            v = faces[f, corner]
            for axis in range(3):
                x = vertices[v, axis]
                if x < lo[axis]:
                    lo[axis] = x
                if x > hi[axis]:
                    hi[axis] = x
    return lo, hi


def edge_pairs(faces: np.ndarray, n_vertices: int):
    """The pairs of faces on the edges (corners 0-1, 1-2, 2-0) that exactly two faces share,
    for :func:`face_parts` and :func:`_winding_consistent`.

    Returns
    -------
    first, second : (p,) int64
        The two faces of each such edge (the same face twice for a face that runs along one
        edge both ways), in no particular order.
    consistent : bool
        Whether every such edge is run along in opposite directions by its two faces.
    """
    return _edge_pairs_kernel(np.ascontiguousarray(faces, dtype=np.int64), int(n_vertices))


@numba.njit(cache=True)
def _edge_pairs_kernel(faces, n_vertices):
    """:func:`edge_pairs`, by bucketing the edges on their lower vertex (a counting sort)
    instead of sorting all edge keys."""
    m = faces.shape[0]
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(m):
        for c in range(3):
            p, q = faces[f, c], faces[f, (c + 1) % 3]
            if p != q:
                start[min(p, q) + 1] += 1
    for v in range(n_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    high = np.empty(start[n_vertices], dtype=np.int64)
    owner = np.empty(start[n_vertices], dtype=np.int64)
    forward = np.empty(start[n_vertices], dtype=np.bool_)
    for f in range(m):
        for c in range(3):
            p, q = faces[f, c], faces[f, (c + 1) % 3]
            if p != q:
                low = min(p, q)
                e = fill[low]
                high[e] = max(p, q)
                owner[e] = f
                forward[e] = p < q
                fill[low] += 1
    first = np.empty(start[n_vertices] // 2 + 1, dtype=np.int64)
    second = np.empty(start[n_vertices] // 2 + 1, dtype=np.int64)
    n_pairs = 0
    consistent = True
    scratch = np.empty(32, dtype=np.int64)
    for v in range(n_vertices):
        lo, hi = start[v], start[v + 1]
        # Group the bucket by the upper vertex (stable, so a pair keeps its face order): an
        # insertion sort for the few edges of a usual vertex, a merge sort for a fan's hub.
        if hi - lo > 32:
            order = stable_order(high[lo:hi]) + lo
        else:
            order = scratch[:hi - lo]
            for e in range(hi - lo):
                x = lo + e
                slot = e
                while slot > 0 and high[order[slot - 1]] > high[x]:
                    order[slot] = order[slot - 1]
                    slot -= 1
                order[slot] = x
        e = 0
        while e < len(order):
            end = e + 1
            while end < len(order) and high[order[end]] == high[order[e]]:
                end += 1
            if end - e == 2:
                a, b = order[e], order[e + 1]
                first[n_pairs] = owner[a]
                second[n_pairs] = owner[b]
                n_pairs += 1
                if forward[a] == forward[b]:
                    consistent = False
            e = end
    return first[:n_pairs], second[:n_pairs], consistent


def face_parts(faces: np.ndarray, n_vertices: int, edges=None) -> np.ndarray:
    """Label each face with its connected part, numbered by first face.

    Two faces are in one part when they are the only two faces on an edge (after duplicate
    vertices are merged), as in ``trimesh.Trimesh.split``: closed meshes that only touch at a
    vertex, meet along a non-manifold seam, or overlap without sharing edges (an arm mesh
    pushed into a torso) are separate parts.
    A degenerate face (two corners merged into one) that shares no edge with another face
    joins the part of a face it shares a vertex with, if any.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    edges : tuple, optional
        :func:`edge_pairs` of ``faces``, if already made.

    Returns
    -------
    (m,) int32
    """
    m = len(faces)
    # Edges shared by exactly two faces join them; a non-manifold edge (three or more faces,
    # e.g. separate meshes glued along a seam) joins nothing, as in trimesh.
    rows, cols, _ = edge_pairs(faces, n_vertices) if edges is None else edges
    # Faces with no shared edge hang on to a face sharing a vertex with them.
    shares = np.zeros(m, dtype=bool)
    shares[rows] = True
    shares[cols] = True
    degenerate = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                  | (faces[:, 2] == faces[:, 0]))
    lonely = np.flatnonzero(~shares & degenerate)
    if len(lonely):
        corner_face = np.full(n_vertices, -1, dtype=np.int64)
        has_edge = np.flatnonzero(shares)
        for k in range(3):
            corner_face[faces[has_edge, k]] = has_edge
        for k in range(3):
            other = corner_face[faces[lonely, k]]
            ok = other >= 0
            rows = np.concatenate([rows, lonely[ok]])
            cols = np.concatenate([cols, other[ok]])
    return link_parts(m, rows, cols)[1]


def link_parts(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[int, np.ndarray]:
    """The connected parts of the undirected graph of ``n`` nodes and links
    ``rows[i]``-``cols[i]``: their number and each node's label ``(n,) int32``, numbered by
    their lowest node (scipy's ``connected_components``)."""
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    count, label = connected_components(graph, directed=False)
    return int(count), label.astype(np.int32)


def orient_outward(vertices: np.ndarray, faces: np.ndarray, part: np.ndarray,
                   edges=None) -> np.ndarray:
    """Make each part's winding consistent and outward, so winding numbers are +1 inside.

    Real meshes come with flipped or inconsistent normals; the interior test (winding numbers)
    needs each closed part oriented outward.
    """
    if not _winding_consistent(faces, len(vertices), edges):
        import trimesh

        mesh = trimesh.Trimesh(vertices, faces.copy(), process=False, validate=False)
        trimesh.repair.fix_winding(mesh)
        faces = np.array(mesh.faces, dtype=np.int64)
    else:
        faces = faces.copy()
    # Signed volume per part, from the divergence theorem; flip parts that enclose negatively.
    a, bc = _corner_and_cross(vertices, faces)
    signed = np.einsum("ij,ij->i", a, bc) / 6.0
    volume = np.bincount(part, weights=signed, minlength=int(part.max()) + 1)
    flip = volume[part] < 0
    faces[flip] = faces[flip][:, ::-1]
    return faces


@numba.njit(cache=True)
def _corner_and_cross(vertices, faces):
    """``a`` and ``b x c`` ``(m, 3)`` of the faces' corners about the cube's centre, exactly as
    ``vertices[faces[:, k]] - 0.5`` and ``np.cross(b, c)`` compute them (each product rounded,
    then the difference), in one pass without the gathers' temporaries."""
    m = faces.shape[0]
    a = np.empty((m, 3))
    bc = np.empty((m, 3))
    for f in range(m):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        a[f, 0] = vertices[i, 0] - 0.5
        a[f, 1] = vertices[i, 1] - 0.5
        a[f, 2] = vertices[i, 2] - 0.5
        b0, b1, b2 = vertices[j, 0] - 0.5, vertices[j, 1] - 0.5, vertices[j, 2] - 0.5
        c0, c1, c2 = vertices[k, 0] - 0.5, vertices[k, 1] - 0.5, vertices[k, 2] - 0.5
        p = b1 * c2
        q = b2 * c1
        bc[f, 0] = p - q
        p = b2 * c0
        q = b0 * c2
        bc[f, 1] = p - q
        p = b0 * c1
        q = b1 * c0
        bc[f, 2] = p - q
    return a, bc


def _winding_consistent(faces: np.ndarray, n_vertices: int, edges=None) -> bool:
    """Whether every edge shared by exactly two faces is crossed by them in opposite directions.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    edges : tuple, optional
        :func:`edge_pairs` of ``faces``, if already made.
    """
    return bool((edge_pairs(faces, n_vertices) if edges is None else edges)[2])


def closed_parts(faces: np.ndarray, part: np.ndarray, n_vertices: int, *,
                 oriented: bool = True) -> np.ndarray:
    """Which parts are closed surfaces: every edge of the part shared by exactly two of its
    faces, and with ``oriented`` crossed by them once in each direction (then the part's
    winding number is an integer off it, and -1/+1 across each of its faces).

    Parameters
    ----------
    faces : (m, 3) int
    part : (m,) int
        The part of each face, numbered from 0.
    n_vertices : int
    oriented : bool
        Ask for consistent orientation too; a part with a face that runs along an edge from a
        vertex to itself (a degenerate face) is then not closed.

    Returns
    -------
    (n_parts,) bool
    """
    n_parts = int(part.max()) + 1 if len(part) else 0
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    owner = np.repeat(part.astype(np.int64), 3)
    if oriented:
        forward = (owner * n_vertices + directed[:, 0]) * n_vertices + directed[:, 1]
        backward = (owner * n_vertices + directed[:, 1]) * n_vertices + directed[:, 0]
        keys, count = np.unique(forward, return_counts=True)
        at = np.searchsorted(keys, forward)
        once = count[at] == 1
        at_back = np.clip(np.searchsorted(keys, backward), 0, len(keys) - 1)
        paired = (keys[at_back] == backward) & (count[at_back] == 1)
        bad = ~(once & paired & (directed[:, 0] != directed[:, 1]))
    else:
        edges = np.sort(directed, axis=1)
        key = (owner * n_vertices + edges[:, 0]) * n_vertices + edges[:, 1]
        _, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
        bad = count[inverse.ravel()] != 2
    closed = np.ones(n_parts, dtype=np.bool_)
    closed[np.unique(owner[bad])] = False
    return closed


def merge_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``(n, 3) int64``, numbered by first appearance.

    Returns
    -------
    first : (u,) int64
        Index of the first occurrence of each distinct row, increasing.
    inverse : (n,) int64
        For each row, the number of its distinct row.
    """
    return _merge_rows_kernel(np.ascontiguousarray(rows, dtype=np.int64))


@numba.njit(cache=True)
def _merge_rows_kernel(rows):
    """:func:`merge_rows` by open-addressing hashing, in one pass in input order."""
    n = rows.shape[0]
    size = 1
    while size < 2 * n:
        size *= 2
    table = np.full(size, -1, dtype=np.int64)  # a row index of each distinct row, or -1
    first = np.empty(n, dtype=np.int64)
    inverse = np.empty(n, dtype=np.int64)
    u = 0
    for i in range(n):
        x, y, z = rows[i, 0], rows[i, 1], rows[i, 2]
        h = (x * np.int64(-7046029254386353131)) ^ (y * np.int64(-4658895280553007687)) \
            ^ (z * np.int64(-8442209824131178207))
        h ^= h >> np.int64(29)
        slot = h & (size - 1)
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                first[u] = i
                inverse[i] = u
                u += 1
                break
            if rows[j, 0] == x and rows[j, 1] == y and rows[j, 2] == z:
                inverse[i] = inverse[j]
                break
            slot = (slot + 1) & (size - 1)
    return first[:u], inverse
