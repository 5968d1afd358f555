"""Generalised winding numbers: the one place forcerig calls libigl.

A winding number is +1 inside a closed outward-oriented surface, 0 outside, k inside k
overlapping closed parts, and about 1/2 across a hole, so ``w > 1/2`` is an interior test that
holds on meshes with holes and overlapping parts (Jacobson, Kavan, Sorkine-Hornung 2013), where
the paper's one ray per voxel (§3.1) fails.
"""

from __future__ import annotations

import numba
import numpy as np


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Generalised winding number of the surface ``(vertices, faces)`` at each query point.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    queries : (k, 3) float

    Returns
    -------
    (k,) float64

    References
    ----------
    .. [1] Barill, Dickson, Schmidt, Levin, Jacobson. Fast Winding Numbers for Soups and Clouds.
       SIGGRAPH 2018.
    """
    import igl

    queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(queries) == 0:
        return np.zeros(0)
    return np.asarray(
        igl.fast_winding_number(
            np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64),
            queries,
        ),
        dtype=np.float64,
    )


def buried_faces(vertices: np.ndarray, faces: np.ndarray, offset: float) -> np.ndarray:
    """Faces with solid on both sides: surfaces of overlapping parts buried inside another part.

    A face of the outer skin has winding number about 0 on one side and 1 on the other; a face
    of an arm mesh pushed into a torso has at least 1 on both. Buried faces are not skin: rays
    of the force field pass through them (the issue of overlapping closed parts, paper §3.1).

    This is the exact test at every face centroid (two near-surface queries a face, costly on
    big meshes); :func:`forcerig.voxelize.voxelize` runs it only on faces that can be buried
    and keeps the faces along seams, and the tests use this function as the reference.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    offset : float
        How far either side of each face centroid to test, in the vertices' units.

    Returns
    -------
    (m,) bool
    """
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    centroid = (a + b + c) / 3.0
    both = np.concatenate([centroid + offset * normal, centroid - offset * normal])
    w = winding_numbers(vertices, faces, both)
    m = len(faces)
    return (np.minimum(w[:m], w[m:]) > 0.5) & (length[:, 0] > 0)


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
    :func:`forcerig.voxelize._closed_and_consistent`) the winding number is an integer: the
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
