"""The ``embree`` backend calls Embree 4 directly; its answers must be bit for bit those of
embreex's own ``scene.run`` on the same triangles (the scene it replaces)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

embreex = pytest.importorskip("embreex")

from forcerig.field.rays.embree import CHUNK, EmbreeScene  # noqa: E402

DATA = Path(__file__).parent / "data"


def reference(vertices, faces, origins, directions):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices.astype(np.float32), faces.astype(np.int32))
    t = scene.run(origins, directions, query="DISTANCE")
    hit = scene.run(origins, directions, query="INTERSECT", output=1)
    return t, hit["tfar"], hit["primID"]


@pytest.mark.parametrize("grouped", [False, True])
@pytest.mark.parametrize("name", ["nut", "sphere"])
def test_same_answers_as_embreex(name, grouped):
    if name == "nut":
        mesh = trimesh.load(DATA / "nut.ply", force="mesh", process=False)
    else:
        mesh = trimesh.creation.icosphere(subdivisions=3)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    rng = np.random.default_rng(0)
    n = 3 * CHUNK + 17  # several thread chunks and a ragged end
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    origins = rng.uniform(lo, hi, size=(n, 3)).astype(np.float32)
    directions = rng.normal(size=(n, 3))
    directions = (directions / np.linalg.norm(directions, axis=1, keepdims=True)).astype(np.float32)
    t_ref, tfar_ref, prim_ref = reference(vertices, faces, origins, directions)
    scene = EmbreeScene(vertices, faces)
    scene._grouped = grouped  # rays traced grouped by direction (big scenes) or in order

    t = scene.distances(origins, directions)
    assert t.dtype == np.float32
    assert np.array_equal(t, np.where(t_ref > 1e30, np.float32(np.inf), t_ref))
    assert np.isinf(t).any() and np.isfinite(t).any()

    t64, face = scene.first_hit(origins, directions)
    miss = (prim_ref < 0) | (tfar_ref > 1e30)
    assert np.array_equal(face, np.where(miss, -1, prim_ref).astype(np.int64))
    assert np.array_equal(t64, np.where(miss, np.inf, tfar_ref.astype(np.float64)))


def test_empty_query():
    mesh = trimesh.creation.icosphere(subdivisions=1)
    scene = EmbreeScene(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    assert scene.distances(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
    t, f = scene.first_hit(np.zeros((0, 3)), np.zeros((0, 3)))
    assert t.shape == f.shape == (0,)
