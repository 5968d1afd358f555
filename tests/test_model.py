"""Stage 1: loading, merging and normalising a mesh (paper §3), and refusing bad input."""

import os

import numpy as np
import pytest
import trimesh

from forcerig.core.errors import ForcerigError, InputError
from forcerig.io.model import load


def sphere(radius=1.0, subdivisions=3, center=(0.0, 0.0, 0.0)):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return mesh


def signed_volume(vertices, faces):
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


# -- normalisation --------------------------------------------------------------------------

def test_box_fits_just_inside_the_unit_cube_and_maps_back():
    box = trimesh.creation.box(extents=(4.0, 2.0, 1.0))
    box.apply_translation((10.0, -3.0, 7.0))
    model = load(box)
    lo, hi = model.vertices.min(axis=0), model.vertices.max(axis=0)
    # Uniform scale, longest side exactly 1, centred at (1/2, 1/2, 1/2).
    np.testing.assert_allclose(hi - lo, [1.0, 0.5, 0.25], atol=1e-15)
    np.testing.assert_allclose((lo + hi) / 2, 0.5, atol=1e-15)
    assert model.scale == pytest.approx(0.25, rel=1e-15)
    np.testing.assert_allclose(model.to_input(model.vertices[model.merged_index]),
                               box.vertices, atol=1e-12)
    np.testing.assert_allclose(model.to_unit(box.vertices), model.vertices[model.merged_index],
                               atol=1e-15)
    assert model.length_to_input(0.5) == pytest.approx(2.0)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_every_format_loads_the_same_solid(tmp_path, suffix):
    mesh = sphere(radius=2.0, subdivisions=2, center=(1.0, 2.0, 3.0))
    path = tmp_path / f"ball{suffix}"
    mesh.export(path)
    model = load(path)
    assert model.source == str(path)
    assert len(model.faces) == len(mesh.faces)
    assert len(model.vertices) == len(mesh.vertices)  # STL repeats corners: merged back
    assert model.n_parts == 1
    np.testing.assert_allclose(model.to_input(model.vertices).min(axis=0),
                               mesh.vertices.min(axis=0), atol=1e-5)
    # Oriented outward: positive enclosed volume, equal to the mesh's in unit-cube units.
    assert signed_volume(model.vertices - 0.5, model.faces) == pytest.approx(
        mesh.volume * model.scale**3, rel=1e-5)


def test_polygons_in_arrays_are_triangulated():
    box = trimesh.creation.box()
    # Two triangles of each box side make one quad; rebuild quads from trimesh's pairs.
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                         [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
    quads = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4],
                      [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    model = load((vertices, quads))
    assert model.faces.shape == (12, 3)
    assert signed_volume(model.vertices - 0.5, model.faces) == pytest.approx(1.0)
    assert box.volume == pytest.approx(1.0)


# -- merging duplicates, parts ---------------------------------------------------------------

def test_merged_index_maps_duplicated_seam_vertices_back():
    ball = sphere(subdivisions=2)
    # Unmerged, as flat-shaded exports are: one vertex per triangle corner, in a shuffled order.
    rng = np.random.default_rng(0)
    corners = ball.vertices[ball.faces].reshape(-1, 3)
    order = rng.permutation(len(corners))
    vertices = corners[order]
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    faces = inverse.reshape(-1, 3)
    model = load((vertices, faces))
    assert len(model.input_vertices) == len(vertices)
    assert len(model.vertices) == len(ball.vertices)
    np.testing.assert_array_equal(model.input_vertices, vertices)
    np.testing.assert_array_equal(model.input_faces, faces)
    # Every input vertex maps to the merged vertex at its position, and merged faces are the
    # input faces through the map (up to the orientation fix, which keeps the vertex sets).
    np.testing.assert_allclose(model.to_input(model.vertices[model.merged_index]), vertices,
                               atol=1e-12)
    np.testing.assert_array_equal(np.sort(model.faces, axis=1),
                                  np.sort(model.merged_index[faces], axis=1))
    # Input vertices at one position share one merged vertex, distinct positions do not.
    _, by_position = np.unique(vertices, axis=0, return_inverse=True)
    assert len(np.unique(by_position.ravel())) == len(np.unique(model.merged_index))
    pairs = np.unique(np.stack([by_position.ravel(), model.merged_index], axis=1), axis=0)
    assert len(pairs) == len(model.vertices)
    assert model.n_parts == 1


def test_obj_with_uv_seams_keeps_file_vertex_order(tmp_path):
    # A cube whose sides each have their own UVs: the OBJ splits vertices at the seams.
    path = tmp_path / "cube.obj"
    corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
               (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    for q in quads:
        lines.append("f " + " ".join(f"{i + 1}/{k + 1}" for k, i in enumerate(q)))
    path.write_text("\n".join(lines) + "\n")
    model = load(path)
    # Outputs refer to the input's vertices: they are the file's `v` lines, in file order.
    np.testing.assert_array_equal(model.input_vertices, np.array(corners, dtype=float))
    assert model.uv is not None and len(model.uv) == len(model.input_vertices)
    assert len(model.vertices) == 8
    assert model.n_parts == 1
    np.testing.assert_allclose(model.to_input(model.vertices[model.merged_index]),
                               model.input_vertices, atol=1e-12)
    assert signed_volume(model.vertices - 0.5, model.faces) > 0


def test_scene_of_two_meshes_is_one_model_of_two_parts(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(sphere(radius=1.0), node_name="a", geom_name="a")
    moved = np.eye(4)
    moved[:3, 3] = (5.0, 0.0, 0.0)
    scene.add_geometry(sphere(radius=0.5), node_name="b", geom_name="b", transform=moved)
    for source in (scene, tmp_path / "two.glb"):
        if not isinstance(source, trimesh.Scene):
            scene.export(source)
        model = load(source)
        assert model.n_parts == 2
        counts = np.bincount(model.part)
        np.testing.assert_array_equal(counts, [len(scene.geometry["a"].faces)] * 2)
        # The node transform is applied: the model spans x in [-1, 5.5] in input units.
        span = model.to_input(model.vertices)
        assert span[:, 0].min() == pytest.approx(-1.0, abs=1e-5)
        assert span[:, 0].max() == pytest.approx(5.5, abs=1e-5)


def test_parts_touching_at_a_vertex_are_two_parts():
    a = sphere(radius=1.0, subdivisions=1)
    b = a.copy()
    # Put b's lowest vertex exactly on a's highest: the spheres touch at one point.
    top = a.vertices[np.argmax(a.vertices[:, 2])]
    b.apply_translation(top - b.vertices[np.argmin(b.vertices[:, 2])])
    mesh = trimesh.util.concatenate([a, b])
    model = load(mesh)
    assert len(model.vertices) == len(mesh.vertices) - 1  # the shared point merged
    assert model.n_parts == 2


def test_unused_vertices_do_not_change_the_box_or_the_parts():
    ball = sphere(subdivisions=2)
    vertices = np.vstack([[[100.0, 100.0, 100.0]], ball.vertices])
    faces = ball.faces + 1
    model = load((vertices, faces))
    reference = load(ball)
    assert model.n_parts == 1
    assert model.scale == pytest.approx(reference.scale)
    np.testing.assert_allclose(model.vertices[model.merged_index[1:]],
                               reference.vertices[reference.merged_index], atol=1e-15)


def test_flipped_and_inconsistent_windings_are_oriented_outward():
    ball = sphere(subdivisions=3)
    flipped = ball.faces[:, ::-1]
    rng = np.random.default_rng(0)
    mixed = ball.faces.copy()
    pick = rng.random(len(mixed)) < 0.3
    mixed[pick] = mixed[pick][:, ::-1]
    volume = signed_volume(load(ball).vertices - 0.5, load(ball).faces)
    assert volume > 0
    for faces in (flipped, mixed):
        model = load((ball.vertices, faces))
        oriented = trimesh.Trimesh(model.vertices, model.faces, process=False)
        assert oriented.is_winding_consistent
        assert signed_volume(model.vertices - 0.5, model.faces) == pytest.approx(volume)


# -- inputs are never modified -----------------------------------------------------------------

def test_arrays_and_meshes_passed_in_are_not_modified():
    ball = sphere(subdivisions=2)
    rng = np.random.default_rng(0)
    faces = ball.faces.copy()
    pick = rng.random(len(faces)) < 0.5
    faces[pick] = faces[pick][:, ::-1]
    vertices = ball.vertices.copy() * 3.0 + 1.0
    v0, f0 = vertices.copy(), faces.copy()
    model = load((vertices, faces))
    np.testing.assert_array_equal(vertices, v0)
    np.testing.assert_array_equal(faces, f0)
    # No aliasing: the model holds its own frozen copies.
    assert not np.shares_memory(model.input_vertices, vertices)
    assert not model.vertices.flags.writeable and not model.faces.flags.writeable

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    before = (mesh.vertices.copy(), mesh.faces.copy(), mesh.__hash__())
    model = load(mesh)
    assert model.visual is not mesh.visual  # a copy: the model's visual is its own
    assert mesh.__hash__() == before[2]
    np.testing.assert_array_equal(mesh.vertices, before[0])
    np.testing.assert_array_equal(mesh.faces, before[1])

    scene = trimesh.Scene()
    moved = np.eye(4)
    moved[:3, 3] = 4.0
    scene.add_geometry(mesh, geom_name="m", transform=moved)
    geometry = scene.geometry["m"]
    before = (geometry.vertices.copy(), geometry.faces.copy())
    load(scene)
    np.testing.assert_array_equal(scene.geometry["m"].vertices, before[0])
    np.testing.assert_array_equal(scene.geometry["m"].faces, before[1])
    np.testing.assert_array_equal(scene.graph[scene.graph.nodes_geometry[0]][0], moved)


def test_loading_is_deterministic():
    ball = sphere(subdivisions=3)
    a, b = load(ball), load(ball)
    for name in ("vertices", "faces", "part", "merged_index"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()


# -- bad input: one clear ForcerigError naming the file and the problem -------------------------

def _error(path_or_mesh, match):
    with pytest.raises(InputError, match=match) as info:
        load(path_or_mesh)
    assert isinstance(info.value, ForcerigError)
    assert "\n" not in str(info.value)
    if isinstance(path_or_mesh, (str, os.PathLike)):
        assert str(info.value).startswith(str(path_or_mesh) + ": ")
    return str(info.value)


def test_missing_file(tmp_path):
    _error(tmp_path / "nothing.obj", "no such file")


def test_directory(tmp_path):
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    _error(folder, "directory")


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "mesh.fbx"
    path.write_text("x")
    message = _error(path, "unsupported file type")
    assert ".obj" in message and ".glb" in message


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_empty_file(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    _error(path, "empty")


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_garbage_file(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    _error(path, "binary data|does not start with|not a binary glTF|header declares")


def test_obj_with_only_vertices_has_no_faces(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n")
    _error(path, "has no faces")


def test_arrays_with_no_faces():
    _error((np.eye(3), np.zeros((0, 3), dtype=int)), "has no faces")
    _error((np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), "no vertices")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_non_finite_coordinates(tmp_path, bad):
    path = tmp_path / f"{bad}.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv {bad} 0 1\n"
                    "f 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n")
    _error(path, "1 of 4 vertices have NaN or infinite")
    ball = sphere(subdivisions=1)
    vertices = ball.vertices.copy()
    vertices[5, 1] = float(bad)
    _error((vertices, ball.faces), "NaN or infinite")


def test_flat_mesh(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    _error(path, "flat .*along z")
    _error((np.ones((3, 3)), np.array([[0, 1, 2]])), "one point")


def test_bad_face_indices():
    ball = sphere(subdivisions=1)
    _error((ball.vertices, ball.faces + len(ball.vertices)), "refer to vertex")
    _error((ball.vertices, ball.faces - len(ball.vertices)), "negative")
    _error((ball.vertices, ball.faces[:, :2]), "triangles")


def test_pieces_glued_along_a_non_manifold_edge_are_two_parts():
    # Two closed tetrahedra sharing one edge: four faces meet on it, so it joins nothing.
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 0.3, 1],
                  [0.5, -1, 0], [0.5, -0.3, -1]], dtype=float)
    first = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    second = np.array([[0, 1, 4], [0, 5, 1], [1, 5, 4], [4, 5, 0]])
    model = load((v, np.vstack([first, second])))
    np.testing.assert_array_equal(model.part, [0] * 4 + [1] * 4)
    for p in (0, 1):
        assert signed_volume(model.vertices - 0.5, model.faces[model.part == p]) > 0


# -- the topology kernels against the sorting references they replaced ---------------------------

def _reference_edge_table(faces, n_vertices):
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    owner = np.repeat(np.arange(len(faces)), 3)
    proper = directed[:, 0] != directed[:, 1]
    directed, owner = directed[proper], owner[proper]
    low = np.minimum(directed[:, 0], directed[:, 1])
    high = np.maximum(directed[:, 0], directed[:, 1])
    order = np.argsort(low * np.int64(n_vertices) + high, kind="stable")
    key = (low * np.int64(n_vertices) + high)[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[starts, len(key)])
    pair = starts[count == 2]
    forward = (directed[:, 0] < directed[:, 1])[order]
    return owner[order][pair], owner[order][pair + 1], bool(
        (forward[pair] != forward[pair + 1]).all())


def _random_soups():
    rng = np.random.default_rng(0)
    closed = load(trimesh.creation.icosphere(subdivisions=2)).faces
    flipped = closed.copy()
    flipped[::7] = flipped[::7, ::-1]
    yield "closed", closed, int(closed.max()) + 1
    yield "flipped", flipped, int(closed.max()) + 1
    # Few vertices: non-manifold edges, degenerate faces, faces running an edge both ways.
    for n in (4, 12, 60):
        yield f"random{n}", rng.integers(0, n, (300, 3)), n
    fan = np.stack([np.zeros(200, int), np.arange(1, 201), np.arange(2, 202)], axis=1)
    yield "fan", fan, 202  # one vertex with many edges


def test_edge_pairs_match_the_sorted_edge_table():
    from forcerig.geometry.topology import edge_pairs

    for name, faces, n in _random_soups():
        first, second, consistent = edge_pairs(faces, n)
        ref_first, ref_second, ref_consistent = _reference_edge_table(faces, n)
        got = sorted(zip(first.tolist(), second.tolist()))
        assert got == sorted(zip(ref_first.tolist(), ref_second.tolist())), name
        assert consistent == ref_consistent, name


def test_merged_rows_are_numbered_by_first_appearance():
    from forcerig.geometry.topology import merge_rows

    rng = np.random.default_rng(0)
    for n, span in ((1, 3), (100, 2), (5000, 5), (5000, 2**40)):
        rows = rng.integers(-span, span, (n, 3))
        first, inverse = merge_rows(rows)
        _, ref_first, ref_inverse = np.unique(rows, axis=0, return_index=True,
                                              return_inverse=True)
        order = np.argsort(ref_first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        np.testing.assert_array_equal(first, np.sort(ref_first))
        np.testing.assert_array_equal(inverse, rank[ref_inverse.ravel()])


def test_corner_and_cross_round_exactly_as_numpy():
    from forcerig.geometry.topology import _corner_and_cross

    rng = np.random.default_rng(0)
    vertices = rng.random((1000, 3))
    faces = rng.integers(0, 1000, (5000, 3))
    a, b, c = (vertices[faces[:, k]] - 0.5 for k in range(3))
    got_a, got_cross = _corner_and_cross(vertices, faces)
    np.testing.assert_array_equal(got_a, a)
    # Bit for bit: a fused multiply-add would round differently and could flip a part whose
    # signed volume is about zero.
    np.testing.assert_array_equal(got_cross, np.cross(b, c))


def test_closed_parts_tell_closed_oriented_and_open_parts_apart():
    from forcerig.geometry.topology import closed_parts

    tetra = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    flipped = tetra.copy()
    flipped[0] = flipped[0, ::-1]
    # Part 0 closed and oriented, 1 closed with one face flipped, 2 open (a face missing).
    faces = np.concatenate([tetra, flipped + 4, tetra[:3] + 8])
    part = np.repeat([0, 1, 2], [4, 4, 3])
    np.testing.assert_array_equal(closed_parts(faces, part, 12), [True, False, False])
    np.testing.assert_array_equal(closed_parts(faces, part, 12, oriented=False),
                                  [True, True, False])
    # A degenerate face is no closed surface's, oriented.
    with_sliver = np.concatenate([tetra, [[0, 0, 1]]])
    assert not closed_parts(with_sliver, np.zeros(5, int), 4)[0]


def test_a_skeleton_is_made_with_read_only_arrays():
    """The result types a stage hands on freeze what they are made with (``ReadOnlyArrays``),
    whoever makes them: a reader's skeleton as much as the pipeline's."""
    from forcerig.core.results import Skeleton

    positions = np.arange(12.0).reshape(3, 4)[:, :3]  # not contiguous
    skeleton = Skeleton(positions=positions, parents=np.array([-1, 0, 1]),
                        names=("a", "b", "c"), surface_distance=np.zeros(3), force=np.zeros(3),
                        edges=np.array([[0, 1], [1, 2]]))
    for array in (skeleton.positions, skeleton.parents, skeleton.surface_distance,
                  skeleton.force, skeleton.edges):
        assert not array.flags.writeable and array.flags.c_contiguous
        with pytest.raises(ValueError):
            array[0] = 0
    np.testing.assert_array_equal(skeleton.positions, positions)
    assert positions.flags.writeable  # a copy was frozen, not the caller's strided view
