"""Generalised winding numbers: the one place forcerig calls libigl.

A winding number is +1 inside a closed outward-oriented surface, 0 outside, k inside k
overlapping closed parts, and about 1/2 across a hole, so ``w > 1/2`` is an interior test that
holds on meshes with holes and overlapping parts (Jacobson, Kavan, Sorkine-Hornung 2013), where
the paper's one ray per voxel (§3.1) fails.
"""

from __future__ import annotations

import weakref

import numpy as np

# One fast-winding-number tree per model (Model compares by identity, and its arrays are
# read-only): building it costs about 70 ms at 100k triangles, querying a few hundred points
# well under a millisecond, and the skeleton stage asks two or three times per rig.
_TREES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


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


def model_winding_numbers(model, queries: np.ndarray) -> np.ndarray:
    """:func:`winding_numbers` of ``model``'s surface (unit frame) at ``queries``, from a tree
    built once per model and kept while the model lives; bit for bit what
    ``winding_numbers(model.vertices, model.faces, queries)`` gives.

    Parameters
    ----------
    model : Model
        Any object with read-only ``vertices`` ((n, 3) float) and ``faces`` ((m, 3) int),
        compared by identity.
    queries : (k, 3) float

    Returns
    -------
    (k,) float64

    References
    ----------
    .. [1] Barill et al. 2018 (the tree is their fast winding number's hierarchy).
    """
    import igl

    queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(queries) == 0:
        return np.zeros(0)
    tree = _TREES.get(model)
    if tree is None:
        tree = igl.FastWindingNumberBVH()
        tree.init(np.ascontiguousarray(model.vertices, dtype=np.float64),
                  np.ascontiguousarray(model.faces, dtype=np.int64))
        _TREES[model] = tree
    return np.asarray(tree.winding_number(queries), dtype=np.float64)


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
