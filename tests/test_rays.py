"""Ray backends: first hits on known geometry, on every installed backend, and the paper's
octree (§3.2) against Embree on a real model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from forcerig.core.errors import OptionError
from forcerig.field.rays import DEFAULT_OCTREE_LEVEL, available_backends, build_scene

DATA = Path(__file__).parent / "data"
BACKENDS = available_backends()


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


@pytest.fixture(scope="module")
def nut():
    mesh = trimesh.load(DATA / "nut.ply", force="mesh", process=False)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def two_squares():
    """Two unit squares, each split into two triangles: faces 0, 1 at z = 0 and 2, 3 at z = 0.5."""
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)
    vertices = np.vstack([np.c_[corners, np.zeros(4)], np.c_[corners, np.full(4, 0.5)]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], dtype=np.int64)
    return vertices, faces


def triangle_barycentric(vertices, faces, face, points):
    """Barycentric coordinates (u, v, w) of points in the plane of each given face."""
    a, b, c = (vertices[faces[face, i]] for i in range(3))
    v0, v1, v2 = b - a, c - a, points - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return 1 - v - w, v, w


@pytest.mark.parametrize("backend", BACKENDS)
def test_sphere_from_centre_hits_at_radius(backend, sphere):
    vertices, faces = sphere
    scene = build_scene(vertices, faces, backend=backend)
    assert scene.backend == backend
    directions = unit(np.random.default_rng(0).normal(size=(2000, 3)))
    origins = np.zeros_like(directions)
    t, f = scene.first_hit(origins, directions)
    assert t.dtype == np.float64 and f.dtype == np.int64 and t.shape == f.shape == (2000,)
    # Every hit lies between the nearest face plane and the vertices (radius 1).
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                       vertices[faces[:, 2]] - vertices[faces[:, 0]])
    inner = np.min(np.abs(np.einsum("ij,ij->i", unit(normals), vertices[faces[:, 0]])))
    assert inner > 0.98
    assert np.all(t >= inner - 1e-6) and np.all(t <= 1 + 1e-6)
    # ... on the face reported.
    u, v, w = triangle_barycentric(vertices, faces, f, t[:, None] * directions)
    assert min(u.min(), v.min(), w.min()) > -1e-4
    d = scene.distances(origins, directions)
    assert d.dtype == np.float32 and d.shape == (2000,)
    np.testing.assert_allclose(d, t, rtol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_misses_are_inf_and_minus_one(backend, sphere):
    vertices, faces = sphere
    scene = build_scene(vertices, faces, backend=backend)
    origins = np.array([[3.0, 0, 0], [0, 0, 5], [2, 2, 2], [0.3, -4, 0.1], [1.5, 0, 0]])
    directions = unit([[1.0, 0, 0], [0, 1, 0], [1, 1, 1], [0, -1, 0], [0, 0, 1]])
    t, f = scene.first_hit(origins, directions)
    assert np.all(np.isinf(t)) and np.all(t > 0)
    assert np.all(f == -1)
    assert np.all(np.isinf(scene.distances(origins, directions)))
    # The same rays turned round hit the sphere from outside, at the near side.
    t, f = scene.first_hit(origins[:1], -directions[:1])
    assert 1.99 < t[0] < 2.02 and f[0] >= 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_face_ids_on_two_squares(backend):
    vertices, faces = two_squares()
    scene = build_scene(vertices, faces, backend=backend)
    origins = np.array([
        [0.75, 0.25, 1.0],   # down: upper square first, its lower-right triangle (2)
        [0.25, 0.75, 1.0],   # down: upper-left triangle (3)
        [0.75, 0.25, -1.0],  # up, through the back face of the lower square (0)
        [0.25, 0.75, -1.0],  # up: 1
        [0.25, 0.75, 0.25],  # between the squares, up: 3; down: 1
        [0.25, 0.75, 0.25],
        [2.0, 2.0, 1.0],     # beside the squares: miss
        [0.5, -1.0, 0.25],   # parallel to both planes: miss
    ])
    directions = np.array([[0, 0, -1.0], [0, 0, -1], [0, 0, 1], [0, 0, 1], [0, 0, 1],
                           [0, 0, -1], [0, 0, -1], [0, 1, 0]])
    t, f = scene.first_hit(origins, directions)
    np.testing.assert_array_equal(f, [2, 3, 0, 1, 3, 1, -1, -1])
    np.testing.assert_allclose(t[:6], [0.5, 0.5, 1.0, 1.0, 0.25, 0.25], rtol=1e-6)
    assert np.all(np.isinf(t[6:]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_query_and_inputs_untouched(backend, nut):
    vertices, faces = nut
    v0, f0 = vertices.copy(), faces.copy()
    scene = build_scene(vertices, faces, backend=backend)
    t, f = scene.first_hit(np.zeros((0, 3)), np.zeros((0, 3)))
    assert t.shape == f.shape == (0,)
    origins = np.repeat(vertices.mean(axis=0, keepdims=True), 50, axis=0)
    directions = unit(np.random.default_rng(0).normal(size=(50, 3)))
    o0, d0 = origins.copy(), directions.copy()
    first = scene.first_hit(origins, directions)
    again = scene.first_hit(origins, directions)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    for a, b in ((vertices, v0), (faces, f0), (origins, o0), (directions, d0)):
        np.testing.assert_array_equal(a, b)


def test_unknown_backend_is_an_option_error(sphere):
    with pytest.raises(OptionError, match="unknown ray backend"):
        build_scene(*sphere, backend="optix")


@pytest.mark.parametrize("level", [0, -3, 2.5])
def test_bad_octree_level_is_an_option_error(sphere, level):
    with pytest.raises(OptionError, match="octree level"):
        build_scene(*sphere, backend="octree", octree_level=level)


def test_octree_follows_the_paper(nut):
    """Depth at most Octree-Level, a node is split only when it holds more than two
    triangles, and every triangle is listed in every leaf that a point of it lies in."""
    vertices, faces = nut
    level = 5
    scene = build_scene(vertices, faces, backend="octree", octree_level=level)
    assert scene.level == level and scene.depth.max() <= level
    internal = scene.child >= 0
    assert internal[0] and np.all(scene.depth[scene.child[internal]] == scene.depth[internal] + 1)
    counts = np.diff(scene.leaf_start)
    assert np.all(counts[internal] == 0)
    leaves = ~internal
    # A leaf above the deepest level holds at most two triangles (it was not split).
    assert np.all(counts[leaves & (scene.depth < level)] <= 2)
    assert counts[leaves & (scene.depth == level)].max() > 2  # the level cap does bite here

    # Random points on every triangle: the leaf containing each lists that triangle.
    rng = np.random.default_rng(0)
    w = rng.dirichlet([1, 1, 1], size=(len(faces), 4))
    points = np.einsum("fkc,fcj->fkj", w, vertices[faces]).reshape(-1, 3)
    owner = np.repeat(np.arange(len(faces)), 4)
    node = np.zeros(len(points), dtype=np.int64)
    centre = np.repeat(scene.root_centre[None], len(points), axis=0)
    half = scene.root_half
    while True:
        inner = scene.child[node] >= 0
        if not inner.any():
            break
        above = points >= centre
        octant = above[:, 0] * 1 + above[:, 1] * 2 + above[:, 2] * 4
        node = np.where(inner, scene.child[node] + octant, node)
        half_next = half / 2
        centre = np.where(inner[:, None], centre + np.where(above, half_next, -half_next), centre)
        half = half_next
    for p in range(len(points)):
        listed = scene.leaf_tris[scene.leaf_start[node[p]]:scene.leaf_start[node[p] + 1]]
        assert owner[p] in listed


@pytest.mark.skipif("embree" not in BACKENDS, reason="embreex is not installed")
@pytest.mark.parametrize("level", [3, DEFAULT_OCTREE_LEVEL])
def test_octree_and_embree_agree_on_a_real_model(nut, level):
    vertices, faces = nut
    octree = build_scene(vertices, faces, backend="octree", octree_level=level)
    embree = build_scene(vertices, faces, backend="embree")
    rng = np.random.default_rng(0)
    n = 40000
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    # Rays from inside and around the model's box; float32 so that both see the same rays.
    origins = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), size=(n, 3))
    origins = origins.astype(np.float32)
    directions = unit(rng.normal(size=(n, 3))).astype(np.float32)
    t_oct, f_oct = octree.first_hit(origins, directions)
    t_emb, f_emb = embree.first_hit(origins, directions)
    hit = np.isfinite(t_emb)
    assert 0.2 < hit.mean() < 0.9  # a real mix of hits and misses
    np.testing.assert_array_equal(np.isfinite(t_oct), hit)
    scale = float((hi - lo).max())
    np.testing.assert_allclose(t_oct[hit], t_emb[hit], rtol=1e-5, atol=1e-5 * scale)
    np.testing.assert_array_equal(f_oct[~hit], -1)
    # Faces agree, except on a ray through an edge or vertex, where both triangles are hit.
    differ = np.flatnonzero(f_oct != f_emb)
    assert len(differ) <= 1e-3 * n
    points = origins[differ].astype(np.float64) + t_emb[differ, None] * directions[differ]
    for faces_hit in (f_oct[differ], f_emb[differ]):
        u, v, w = triangle_barycentric(vertices, faces, faces_hit, points)
        assert np.all(np.minimum(np.minimum(u, v), w) > -1e-3)
    np.testing.assert_array_equal(octree.distances(origins, directions),
                                  t_oct.astype(np.float32))
    d_emb = embree.distances(origins, directions)
    np.testing.assert_allclose(octree.distances(origins, directions)[hit], d_emb[hit],
                               rtol=1e-5, atol=1e-5 * scale)
