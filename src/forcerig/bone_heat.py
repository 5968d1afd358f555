"""Skin weights by heat diffusion along the surface (Baran and Popović's bone heat).

Each joint's weight is the steady temperature of the surface when the joint's bone is heated,
and every vertex is in contact with its nearest bone:

    (L + M H) w_j = M H p_j

over the merged vertices, with ``L`` the cotangent Laplacian of the mesh (symmetric, the
``(cot α + cot β) / 2`` weights of each edge), ``M`` the lumped vertex areas (a third of the
incident triangles' area), ``H`` the contact ``c / d²`` (``d`` the vertex's distance to its
nearest joint, by the binding's distance and target) and ``p_j`` 1 where joint ``j`` is that
nearest joint, 0 elsewhere. Multiplied by ``M``, the system is symmetric and the same for every
joint, so it is factorised once (SuperLU, :func:`scipy.sparse.linalg.splu`) and solved once
with a column per joint that is nearest to some vertex. The weights come out smooth along the
surface, about 1 in the middle of a limb segment, and blend over a length that grows with the
limb's thickness, as artists' weights do; a vertex of the left leg gets no weight from the right
leg however close in space, since heat only flows along the surface.

This is the weighting Blender's "automatic weights" uses, which is how many artists' rigs
start.

References
----------
.. [1] Baran, Popović. Automatic Rigging and Animation of 3D Characters. SIGGRAPH 2007, §4
   (bone heat).
.. [2] Pinkall, Polthier. Computing Discrete Minimal Surfaces and Their Conjugates.
   Experimental Mathematics 2(1), 1993 (the cotangent Laplacian).
"""

from __future__ import annotations

import numba
import numpy as np

#: Conjugate gradients stop at this residual, relative to the right-hand side's (per joint), or
#: after MAX_ITERATIONS.
TOLERANCE = 1e-2
MAX_ITERATIONS = 500

#: Weights below this are dropped (and the rest renormalised), so bindings stay sparse.
MIN_WEIGHT = 1e-6

#: Distances to the nearest joint below this (unit cube) count as this, so that a vertex on a
#: bone does not make the system singular-looking (its weight is then 1 on that bone anyway).
MIN_CONTACT_DISTANCE = 1e-4


def cotangent_laplacian(vertices: np.ndarray, faces: np.ndarray):
    """The cotangent Laplacian and lumped vertex areas of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int

    Returns
    -------
    laplacian : (n, n) scipy.sparse.csc_matrix
        ``L[i, j] = -(cot α_ij + cot β_ij) / 2`` off the diagonal, rows summing to 0; symmetric.
        Negative cotangents (obtuse angles) are kept, as in the discrete Laplace-Beltrami
        operator; degenerate triangles add nothing.
    areas : (n,) float64
        A third of the area of the triangles around each vertex.
    """
    import scipy.sparse as sp

    n = len(vertices)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    corner = v[f]  # (f, 3, 3)
    cot = np.zeros((len(f), 3))
    double_area = np.linalg.norm(np.cross(corner[:, 1] - corner[:, 0],
                                          corner[:, 2] - corner[:, 0]), axis=1)
    fine = double_area > 1e-14
    for k in range(3):
        # The angle at corner k faces the edge between the two other corners.
        e1 = corner[:, (k + 1) % 3] - corner[:, k]
        e2 = corner[:, (k + 2) % 3] - corner[:, k]
        cot[fine, k] = np.einsum("ij,ij->i", e1[fine], e2[fine]) / double_area[fine]
    rows = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])
    w = 0.5 * np.concatenate([cot[:, 0], cot[:, 1], cot[:, 2]])
    off = sp.coo_matrix((-w, (rows, cols)), shape=(n, n))
    off = off + off.T
    diagonal = -np.asarray(off.sum(axis=1)).ravel()
    laplacian = (off + sp.diags(diagonal)).tocsc()
    areas = np.bincount(f.ravel(), weights=np.repeat(double_area / 6.0, 3), minlength=n)
    return laplacian, areas


def _solve_screened(laplacian, heat, given):
    """``X`` with ``(L + diag(heat)) X = diag(heat) given`` (see :func:`_conjugate_gradients`).

    ``L`` is the cotangent Laplacian with its positive off-diagonal entries (the pairs whose
    opposite angles sum to more than 180°) set to 0, which keeps the system a symmetric
    M-matrix: positive definite wherever ``heat > 0``, and its solution a convex blend of
    ``given``'s rows (non-negative, rows summing to 1). Rows of zero diagonal (a vertex on no
    triangle) keep ``given``.
    """
    off = laplacian.tocsr(copy=True)
    off.setdiag(0.0)
    off.data = np.minimum(off.data, 0.0)
    off.eliminate_zeros()
    off.sort_indices()
    diagonal = -np.asarray(off.sum(axis=1)).ravel() + heat
    x, _ = _conjugate_gradients(off.indptr.astype(np.int64), off.indices.astype(np.int64),
                                off.data, diagonal, heat, np.ascontiguousarray(given),
                                TOLERANCE, MAX_ITERATIONS)
    return x


@numba.njit(cache=True)
def _conjugate_gradients(indptr, indices, data, diagonal, heat, given, tolerance, max_steps):
    """Conjugate gradients preconditioned with the diagonal, every column at once (one pass
    over the matrix a step), from ``X = given``, until each column's residual is at most
    ``tolerance`` of its right-hand side's, or ``max_steps``.

    The matrix is ``A = offdiag + diag(diagonal)``, ``offdiag`` in CSR (``indptr``,
    ``indices``, ``data``); the right-hand side ``heat * given``. Rows of zero diagonal are
    fixed at ``given``.
    """
    n, m = given.shape
    x = given.copy()
    r = np.zeros((n, m))
    z = np.zeros((n, m))
    p = np.zeros((n, m))
    q = np.zeros((n, m))
    goal = np.zeros(m)
    rz = np.zeros(m)
    for i in range(n):
        if diagonal[i] <= 0.0:
            continue
        for c in range(m):
            acc = diagonal[i] * x[i, c]
            for e in range(indptr[i], indptr[i + 1]):
                acc += data[e] * x[indices[e], c]
            b = heat[i] * given[i, c]
            goal[c] += b * b
            r[i, c] = b - acc
            z[i, c] = r[i, c] / diagonal[i]
            p[i, c] = z[i, c]
            rz[c] += r[i, c] * z[i, c]
    for c in range(m):
        goal[c] = tolerance * tolerance * max(goal[c], 1e-300)
    steps = 0
    for _ in range(max_steps):
        norm = np.zeros(m)
        for i in range(n):
            for c in range(m):
                norm[c] += r[i, c] * r[i, c]
        if (norm <= goal).all():
            break
        steps += 1
        pq = np.zeros(m)
        for i in range(n):
            if diagonal[i] <= 0.0:
                continue
            for c in range(m):
                acc = diagonal[i] * p[i, c]
                for e in range(indptr[i], indptr[i + 1]):
                    acc += data[e] * p[indices[e], c]
                q[i, c] = acc
                pq[c] += p[i, c] * acc
        alpha = np.zeros(m)
        for c in range(m):
            if pq[c] > 0.0:
                alpha[c] = rz[c] / pq[c]
        rz_next = np.zeros(m)
        for i in range(n):
            if diagonal[i] <= 0.0:
                continue
            for c in range(m):
                x[i, c] += alpha[c] * p[i, c]
                r[i, c] -= alpha[c] * q[i, c]
                z[i, c] = r[i, c] / diagonal[i]
                rz_next[c] += r[i, c] * z[i, c]
        beta = np.zeros(m)
        for c in range(m):
            if rz[c] > 0.0:
                beta[c] = rz_next[c] / rz[c]
            rz[c] = rz_next[c]
        for i in range(n):
            for c in range(m):
                p[i, c] = z[i, c] + beta[c] * p[i, c]
    return x, steps


def diffuse(vertices, faces, index, weights, distance, n_joints, k, contact):
    """Weights spread along the surface by heat diffusion, the k largest kept per vertex.

    Solves ``(L + M H) X = M H W`` for the dense weights ``W`` given by ``index`` and
    ``weights``, with ``H = contact / d²`` (see the module docstring); with ``W`` 1 on each
    vertex's nearest joint this is Baran and Popović's bone heat.

    Parameters
    ----------
    vertices : (n, 3) float
        Merged vertices (unit cube).
    faces : (f, 3) int
        Triangles over them.
    index, weights : (n, s) int, (n, s) float
        Each vertex's joints and weights (rows summing to 1), nearest joint first.
    distance : (n,) float
        Each vertex's distance to its nearest joint (finite).
    n_joints : int
    k : int
        Joints kept per vertex (the output's width).
    contact : float
        c of ``H = c / d²``, > 0: larger keeps the weights closer to ``W``.

    Returns
    -------
    index : (n, k) int64
        Joints, most weighted first (ties to the lower joint); unused slots 0.
    weights : (n, k) float64
        Non-negative, each row summing to 1. A vertex on no triangle of positive area keeps
        its weights.
    """
    n = len(vertices)
    laplacian, areas = cotangent_laplacian(vertices, faces)
    d = np.maximum(np.asarray(distance, dtype=np.float64), MIN_CONTACT_DISTANCE)
    heat = areas * (contact / (d * d))
    used = weights > 0
    heated = np.unique(index[used])
    column = np.full(n_joints, -1, dtype=np.int64)
    column[heated] = np.arange(len(heated))
    rows = np.broadcast_to(np.arange(n)[:, None], index.shape)
    given = np.zeros((n, len(heated)))
    given[rows[used], column[index[used]]] = weights[used]
    solution = _solve_screened(laplacian, heat, given)
    np.clip(solution, 0.0, None, out=solution)
    width = k
    k = min(k, len(heated))
    # The k largest of each row, largest first, ties to the lower joint (the columns follow
    # the joints' order).
    order = np.argsort(-solution, axis=1, kind="stable")[:, :k]
    w = np.take_along_axis(solution, order, axis=1)
    out_index = heated[order]
    if k < width:
        w = np.hstack([w, np.zeros((n, width - k))])
        out_index = np.hstack([out_index, np.zeros((n, width - k), dtype=out_index.dtype)])
    # Where no heat arrives (negative cotangents can make that happen on a bad mesh), the
    # vertex keeps the weights it had.
    empty = w.sum(axis=1) <= 0
    if empty.any():
        s = min(width, index.shape[1])
        w[empty] = 0.0
        out_index[empty] = 0
        w[empty, :s] = weights[empty, :s]
        out_index[empty, :s] = index[empty, :s]
    w /= w.sum(axis=1, keepdims=True)
    w[w < MIN_WEIGHT] = 0.0
    w /= w.sum(axis=1, keepdims=True)
    out_index = np.where(w > 0, out_index, 0)
    return np.ascontiguousarray(out_index, dtype=np.int64), np.ascontiguousarray(w)
