"""The surface in the grid: the voxels a triangle meets (exact box test) and the winding
numbers of a closed surface at voxel centres, by crossings along grid lines (paper §3.1)."""

from __future__ import annotations

import numba
import numpy as np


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
