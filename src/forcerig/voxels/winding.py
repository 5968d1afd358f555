"""Generalised winding numbers: the one place forcerig calls libigl.

They live with the voxeliser, their first user: ``w > 1/2`` is stage 2's interior test
(:mod:`forcerig.voxels.voxelize`), and the later stages that ask whether a point is inside the
solid (the force field's buried faces, the skeleton's bones outside) ask the same test here.

A winding number is +1 inside a closed outward-oriented surface, 0 outside, k inside k
overlapping closed parts, and about 1/2 across a hole, so ``w > 1/2`` is an interior test that
holds on meshes with holes and overlapping parts (Jacobson, Kavan, Sorkine-Hornung 2013), where
the paper's one ray per voxel (§3.1) fails.
"""

from __future__ import annotations

from typing import Callable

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
    import igl  # start-up time: libigl loads at the first winding number asked for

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


def winding_tree(vertices: np.ndarray,
                 faces: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """``winding(queries)``: :func:`winding_numbers` of the surface ``(vertices, faces)`` at
    ``(k, 3)`` query points, bit for bit, from one tree built at the first call and kept by the
    function, for a caller that asks several times (building the tree costs far more than
    answering a few hundred points: ``benchmarks/RESULTS.md``).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        Read when the tree is built, at the first call (the tree holds its own copy).

    Returns
    -------
    callable
        ``(k, 3) float -> (k,) float64``.

    References
    ----------
    .. [1] Barill et al. 2018 (the tree is their fast winding number's hierarchy).
    """
    tree = []

    def winding(queries: np.ndarray) -> np.ndarray:
        import igl  # start-up time: libigl loads at the first winding number asked for

        queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
        if len(queries) == 0:
            return np.zeros(0)
        if not tree:
            tree.append(igl.FastWindingNumberBVH())
            tree[0].init(np.ascontiguousarray(vertices, dtype=np.float64),
                         np.ascontiguousarray(faces, dtype=np.int64))
        return np.asarray(tree[0].winding_number(queries), dtype=np.float64)

    return winding


def buried_faces(vertices: np.ndarray, faces: np.ndarray, offset: float) -> np.ndarray:
    """Faces with solid on both sides: surfaces of overlapping parts buried inside another part.

    A face of the outer skin has winding number about 0 on one side and 1 on the other; a face
    of an arm mesh pushed into a torso has at least 1 on both. Buried faces are not skin: rays
    of the force field pass through them (the issue of overlapping closed parts, paper §3.1).

    This is the exact test at every face centroid (two near-surface queries a face, costly on
    big meshes); :func:`forcerig.voxels.voxelize.voxelize` runs it only on faces that can be buried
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
