"""Skin weights spread along the surface by heat diffusion (after Baran and Popović's bone heat).

Given weights ``W`` (each vertex's joints from the binding's distance and weighting), every
joint's weight becomes the steady temperature of the surface when each vertex is held in
contact with its given weights:

    (L + M H) X = M H W

over the merged vertices, with ``L`` the cotangent Laplacian (the ``(cot α + cot β) / 2``
weight of each edge; those that come out negative, where the two opposite angles sum to more
than 180°, count as 0, which keeps ``X`` a convex blend of ``W``'s rows), ``M`` the lumped
vertex areas (a third of the incident triangles' area) and ``H`` the contact ``c / d²``, ``d``
the vertex's distance to its nearest joint. ``c`` large keeps ``W``; smaller lets weights flow
further, and since ``H`` falls with the distance, further on thick parts (the torso) than on
thin ones (a finger), as artists' weights do. Heat flows only along the surface, so the left
leg takes from the right only what flows round through the hips, however close the legs.
With ``W`` 1 on the nearest joint this is Baran and Popović's bone heat, the weighting of
Blender's "automatic weights".

The system is symmetric positive definite and the same for every joint: all joints are solved
at once by conjugate gradients with a diagonal preconditioner, from ``X = W``, to a residual of
:data:`TOLERANCE` of the first (10-30 steps on the benchmark meshes).

References
----------
.. [1] Baran, Popović. Automatic Rigging and Animation of 3D Characters. SIGGRAPH 2007, §4
   (bone heat).
.. [2] Pinkall, Polthier. Computing Discrete Minimal Surfaces and Their Conjugates.
   Experimental Mathematics 2(1), 1993 (the cotangent Laplacian).
.. [3] Hestenes, Stiefel. Methods of Conjugate Gradients for Solving Linear Systems. Journal of
   Research of the NBS 49(6), 1952.
"""

from __future__ import annotations

import numba
import numpy as np

#: Conjugate gradients stop where the residual (over all joints) is at most this share of the
#: first one, from ``X = W``, or after MAX_STEPS.
TOLERANCE = 1e-2
MAX_STEPS = 500

#: Distances to the nearest joint below this (unit cube) count as this (a vertex on a bone).
MIN_CONTACT_DISTANCE = 1e-4


def cotangent_weights(vertices: np.ndarray, faces: np.ndarray):
    """The cotangent weights of a triangle mesh's edges and its lumped vertex areas.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (f, 3) int

    Returns
    -------
    weights : (n, n) scipy.sparse.csr_matrix
        ``(cot α + cot β) / 2`` for each edge, α and β the angles opposite it (one for a
        boundary edge); symmetric, no diagonal, sorted indices. The Laplacian is
        ``diag(weights.sum(1)) - weights``. Degenerate triangles add nothing.
    areas : (n,) float64
        A third of the area of the triangles around each vertex.
    """
    import scipy.sparse as sp

    n = len(vertices)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    e1 = v[f[:, 1]] - v[f[:, 0]]
    e2 = v[f[:, 2]] - v[f[:, 0]]
    double_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    fine = double_area > 1e-14
    f, e1, e2, double_area = f[fine], e1[fine], e2[fine], double_area[fine]
    e3 = e2 - e1
    # cot of the angle at a corner = (u . w) / |u x w|, u and w its two edges; |u x w| is twice
    # the area at every corner.
    cot0 = np.einsum("ij,ij->i", e1, e2) / double_area
    cot1 = -np.einsum("ij,ij->i", e1, e3) / double_area
    cot2 = np.einsum("ij,ij->i", e2, e3) / double_area
    rows = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 2], f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 2], f[:, 0], f[:, 1], f[:, 1], f[:, 2], f[:, 0]])
    half = 0.5 * np.concatenate([cot0, cot1, cot2, cot0, cot1, cot2])
    weights = sp.csr_matrix((half, (rows, cols)), shape=(n, n))
    weights.sum_duplicates()
    areas = np.bincount(f.ravel(), weights=np.repeat(double_area / 6.0, 3), minlength=n)
    return weights, areas


@numba.njit(cache=True)
def _apply(indptr, indices, data, diagonal, x, out, dot):
    """``out = (offdiag + diag(diagonal)) x`` for the rows of positive diagonal (others 0),
    and ``dot[c]`` the sum of ``x[:, c] * out[:, c]``."""
    n, m = x.shape
    dot[:] = 0.0
    for i in range(n):
        if diagonal[i] <= 0.0:
            for c in range(m):
                out[i, c] = 0.0
            continue
        for c in range(m):
            out[i, c] = diagonal[i] * x[i, c]
        for e in range(indptr[i], indptr[i + 1]):
            j = indices[e]
            w = data[e]
            for c in range(m):
                out[i, c] += w * x[j, c]
        for c in range(m):
            dot[c] += x[i, c] * out[i, c]


@numba.njit(cache=True)
def _conjugate_gradients(indptr, indices, data, diagonal, heat, given, tolerance, max_steps):
    """Conjugate gradients preconditioned with the diagonal, every column at once (three
    passes over the arrays a step), from ``X = given``, until the residual's norm over all
    columns is at most ``tolerance`` of the first one's, or ``max_steps``; returns ``X`` and
    the steps taken.

    The matrix is ``A = offdiag + diag(diagonal)``, ``offdiag`` in CSR (``indptr``,
    ``indices``, ``data``); the right-hand side ``heat * given``. Rows of zero diagonal are
    fixed at ``given``.
    """
    n, m = given.shape
    x = given.copy()
    r = np.empty((n, m))
    q = np.empty((n, m))
    rz = np.zeros(m)
    norm = np.zeros(m)
    pq = np.zeros(m)
    alpha = np.zeros(m)
    beta = np.zeros(m)
    _apply(indptr, indices, data, diagonal, x, q, pq)
    inverse = np.zeros(n)
    for i in range(n):
        if diagonal[i] > 0.0:
            inverse[i] = 1.0 / diagonal[i]
        for c in range(m):
            b = heat[i] * given[i, c] if diagonal[i] > 0.0 else 0.0
            r[i, c] = b - q[i, c]
            rz[c] += r[i, c] * r[i, c] * inverse[i]
            norm[c] += r[i, c] * r[i, c]
    p = np.empty((n, m))
    for i in range(n):
        for c in range(m):
            p[i, c] = r[i, c] * inverse[i]
    # Relative to the first residual: the right-hand side is mostly what ``given`` already
    # satisfies (the inside of each joint's region), the residual only where weights change.
    goal_total = tolerance * tolerance * norm.sum()
    steps = 0
    while steps < max_steps and norm.sum() > goal_total:
        steps += 1
        _apply(indptr, indices, data, diagonal, p, q, pq)
        for c in range(m):
            alpha[c] = rz[c] / pq[c] if pq[c] > 0.0 else 0.0
        norm[:] = 0.0
        rz_next = np.zeros(m)
        for i in range(n):
            for c in range(m):
                x[i, c] += alpha[c] * p[i, c]
                r[i, c] -= alpha[c] * q[i, c]
                rz_next[c] += r[i, c] * r[i, c] * inverse[i]
                norm[c] += r[i, c] * r[i, c]
        for c in range(m):
            beta[c] = rz_next[c] / rz[c] if rz[c] > 0.0 else 0.0
            rz[c] = rz_next[c]
        for i in range(n):
            for c in range(m):
                p[i, c] = r[i, c] * inverse[i] + beta[c] * p[i, c]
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
    edges, areas = cotangent_weights(vertices, faces)
    edges.data = np.maximum(edges.data, 0.0)
    d = np.maximum(np.asarray(distance, dtype=np.float64), MIN_CONTACT_DISTANCE)
    heat = areas * (contact / (d * d))
    used = weights > 0
    heated = np.unique(index[used])
    column = np.full(n_joints, -1, dtype=np.int64)
    column[heated] = np.arange(len(heated))
    rows = np.broadcast_to(np.arange(n)[:, None], index.shape)
    given = np.zeros((n, len(heated)))
    given[rows[used], column[index[used]]] = weights[used]
    diagonal = np.asarray(edges.sum(axis=1)).ravel() + heat
    solution, _ = _conjugate_gradients(edges.indptr.astype(np.int64),
                                       edges.indices.astype(np.int64), -edges.data, diagonal,
                                       heat, given, TOLERANCE, MAX_STEPS)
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
    # A vertex on no triangle of positive area keeps the weights it had.
    empty = w.sum(axis=1) <= 0
    if empty.any():
        s = min(width, index.shape[1])
        w[empty] = 0.0
        out_index[empty] = 0
        w[empty, :s] = weights[empty, :s]
        out_index[empty, :s] = index[empty, :s]
    w /= w.sum(axis=1, keepdims=True)
    out_index = np.where(w > 0, out_index, 0)
    return np.ascontiguousarray(out_index, dtype=np.int64), np.ascontiguousarray(w)
