"""Stage 2: interior voxels by generalised winding numbers (paper §3.1, made robust)."""

import warnings

import igl
import numpy as np
import pytest
import trimesh

from forcerig.core.errors import ForcerigError, OptionError
from forcerig.io.model import load
from forcerig.core.defaults import DEFAULT_VOXEL_SIZE
from forcerig.voxels.memory import MAX_GRID_CELLS, check_voxel_size, grid_shape
from forcerig.voxels.surface import closed_winding_numbers, mark_surface
from forcerig.geometry.topology import used_bounds
from forcerig.voxels.voxelize import (ThinPartWarning, closed_and_consistent, interior_closed,
                                      interior_general, voxelize)
from forcerig.voxels.winding import buried_faces, winding_numbers


def ball(radius=1.0, center=(0.0, 0.0, 0.0), subdivisions=2):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return mesh


def blob(subdivisions=3):
    """A star-shaped, non-convex closed mesh: a sphere with seeded bumps."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(0)
    direction = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    bumps = sum(a * np.cos(direction @ k) for a, k in
                zip(rng.uniform(0.1, 0.25, 4), rng.normal(size=(4, 3)) * 3))
    return trimesh.Trimesh(direction * (1.0 + bumps)[:, None], mesh.faces, process=False)


def holed_ball(cut=0.8):
    """A unit sphere with the faces of its cap z > cut removed."""
    mesh = ball(subdivisions=4)
    keep = mesh.triangles_center[:, 2] < cut
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


def all_centres(grid):
    idx = np.indices(grid.shape).reshape(3, -1).T
    return grid.origin + (idx + 0.5) * grid.voxel_size


def inside_convex(vertices, faces, points):
    """Exact point-in-convex-polyhedron: inside every face plane (faces outward)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    offset = np.einsum("ij,ij->i", normal, a)
    return (points @ normal.T < offset).all(axis=1)


def quiet_voxelize(model, voxel_size):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return voxelize(model, voxel_size)


# -- interior against independent tests -------------------------------------------------------

@pytest.mark.parametrize("mesh", [ball(), trimesh.creation.box(extents=(1.0, 0.52, 0.26)),
                                  trimesh.creation.box(extents=(0.9, 1.3, 0.7))],
                         ids=["icosphere", "box", "box2"])
@pytest.mark.parametrize("voxel_size", [1 / 32, 1 / 45])
def test_convex_interior_is_exactly_the_inside_of_every_face_plane(mesh, voxel_size):
    model = load(mesh)
    grid = quiet_voxelize(model, voxel_size)
    centres = all_centres(grid)
    # No centre on the surface (where inside and outside are both right).
    gap = igl.point_mesh_squared_distance(centres, model.vertices, model.faces)[0]
    assert np.sqrt(gap.min()) > 1e-6
    expected = inside_convex(model.vertices, model.faces, centres)
    np.testing.assert_array_equal(grid.interior.ravel(), expected)
    assert grid.n_interior > 100


@pytest.mark.parametrize("mesh", [trimesh.creation.torus(major_radius=1.0, minor_radius=0.3),
                                  blob()], ids=["torus", "blob"])
def test_nonconvex_interior_matches_trimesh_contains(mesh):
    assert mesh.is_watertight
    model = load(mesh)
    grid = quiet_voxelize(model, 1 / 48)
    expected = mesh.contains(model.to_input(all_centres(grid)))
    np.testing.assert_array_equal(grid.interior.ravel(), expected)


def _two_balls():
    return trimesh.util.concatenate([ball(center=(-0.5, 0, 0)), ball(center=(0.5, 0, 0))])


def _bowl():
    mesh = ball(subdivisions=3)
    keep = mesh.triangles_center[:, 2] < 0.0
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


@pytest.mark.parametrize("mesh", [holed_ball(), _two_balls(), _bowl(), blob()],
                         ids=["holed", "overlapping", "bowl", "blob"])
def test_every_voxel_agrees_with_the_winding_number_at_its_centre(mesh):
    # The shortcut (surface band, maximum principle per region, recursive cuts through holes)
    # must give exactly what evaluating w > 1/2 at every voxel centre gives.
    model = load(mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ThinPartWarning)
        grid = voxelize(model, 1 / 72)
    w = winding_numbers(model.vertices, model.faces, all_centres(grid)).reshape(grid.shape)
    np.testing.assert_array_equal(grid.interior, w > 0.5)


def test_sphere_with_a_hole_is_the_ball_below_the_hole():
    mesh = holed_ball(cut=0.8)
    model = load(mesh)
    h = 1 / 64
    grid = quiet_voxelize(model, h)
    p = model.to_input(all_centres(grid))
    r = np.linalg.norm(p, axis=1)
    # The rim of the hole runs between these heights; w = 1/2 spans it.
    rim = np.unique(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
                    .edges[trimesh.grouping.group_rows(
                        np.sort(mesh.edges, axis=1), require_count=1)])
    z_lo, z_hi = mesh.vertices[rim, 2].min(), mesh.vertices[rim, 2].max()
    margin = h / model.scale
    inscribed = np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])).min()
    inside = grid.interior.ravel()
    below = (r < inscribed) & (p[:, 2] < z_lo - margin)
    above = p[:, 2] > z_hi + margin
    assert below.sum() > 1000 and (above & (r < 1)).sum() > 50
    assert inside[below].all()
    assert not inside[above].any()
    assert not inside[r > 1.0].any()
    # Without the hole the cap is interior: the hole costs just the cap.
    assert inside.sum() < quiet_voxelize(load(ball(subdivisions=4)), h).n_interior


def test_overlapping_spheres_give_the_union_and_bury_the_inner_faces():
    a, b = ball(center=(-0.5, 0, 0), subdivisions=3), ball(center=(0.5, 0, 0), subdivisions=3)
    model = load(trimesh.util.concatenate([a, b]))
    assert model.n_parts == 2
    grid = quiet_voxelize(model, 1 / 36)
    p = model.to_input(all_centres(grid))
    union = inside_convex(a.vertices, a.faces, p) | inside_convex(b.vertices, b.faces, p)
    np.testing.assert_array_equal(grid.interior.ravel(), union)
    # A face is buried where it lies inside the other sphere. Faces the seam cuts and the
    # ring of faces around them stay (no ray may leak through the seam): faces whose corners
    # are all more than two edges inside the other sphere are buried, faces with every
    # corner outside are skin.
    edge = a.edges_unique_length.max()
    corners = model.to_input(model.vertices[model.faces].reshape(-1, 3))
    other_center = np.where(np.repeat(model.part, 3)[:, None] == 0, (0.5, 0, 0), (-0.5, 0, 0))
    depth = (1.0 - np.linalg.norm(corners - other_center, axis=1)).reshape(-1, 3)
    deep, clear = (depth > 2 * edge).all(axis=1), (depth < 0).all(axis=1)
    assert deep.sum() > 100 and clear.sum() > 1000
    assert not grid.skin_faces[deep].any()
    assert grid.skin_faces[clear].all()
    # Buried faces are buried by the exact two-sided test over every face.
    exact = buried_faces(model.vertices, model.faces, offset=1e-3 * grid.voxel_size)
    assert exact[~grid.skin_faces].all()


def test_a_part_pushed_into_another_is_buried_however_thin_the_overlap():
    # A sphere sunk into a box by less than a voxel: its faces well inside the box are buried.
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    sunk = ball(radius=0.5, center=(0.0, 0.0, 1.5 - 0.06), subdivisions=4)
    model = load(trimesh.util.concatenate([box, sunk]))
    grid = quiet_voxelize(model, 1 / 32)
    assert 0.06 * model.scale < grid.voxel_size
    z = model.to_input(model.vertices[model.faces].reshape(-1, 3))[:, 2].reshape(-1, 3)
    is_sphere = model.part == 1
    buried = ~grid.skin_faces
    assert buried[is_sphere].sum() > 10
    assert (z[buried] < 1.0).all()  # only what is inside the box
    assert grid.skin_faces[~is_sphere].all()  # the box's top is cut by the seam: skin
    exact = buried_faces(model.vertices, model.faces, offset=1e-3 * grid.voxel_size)
    assert exact[buried].all()


def test_flipped_and_inconsistent_windings_give_the_same_interior():
    rng = np.random.default_rng(0)
    for mesh in (blob(), trimesh.creation.torus(major_radius=1.0, minor_radius=0.3),
                 _two_balls()):
        reference = quiet_voxelize(load(mesh), 1 / 32)
        flipped = quiet_voxelize(load((mesh.vertices, mesh.faces[:, ::-1])), 1 / 32)
        faces = mesh.faces.copy()
        pick = rng.random(len(faces)) < 0.4
        faces[pick] = faces[pick][:, ::-1]
        mixed = quiet_voxelize(load((mesh.vertices, faces)), 1 / 32)
        for other in (flipped, mixed):
            np.testing.assert_array_equal(other.interior, reference.interior)
            np.testing.assert_array_equal(other.skin_faces, reference.skin_faces)


# -- thin parts -----------------------------------------------------------------------------------

def test_a_part_thinner_than_a_voxel_warns_and_is_listed():
    plate = trimesh.creation.box(extents=(1.5, 1.5, 0.002))
    plate.apply_translation((2.0, 0.0, 0.0))
    model = load(trimesh.util.concatenate([ball(), plate]), source="ball+plate")
    with pytest.warns(ThinPartWarning, match=r"ball\+plate: 1 of 2 parts .*parts 1\)"):
        grid = voxelize(model, DEFAULT_VOXEL_SIZE)
    assert grid.empty_parts == (1,)
    assert grid.n_interior > 0
    # Fine enough, the plate holds voxels of its own and nothing warns.
    quiet_voxelize(load(trimesh.util.concatenate([ball(), trimesh.creation.box(
        extents=(1.5, 1.5, 0.4)).apply_translation((2.0, 0.0, 0.0))])), DEFAULT_VOXEL_SIZE)


def test_a_model_thinner_than_a_voxel_everywhere_warns():
    rod = trimesh.creation.cylinder(radius=0.004, height=1.0)
    with pytest.warns(ThinPartWarning, match="no voxel centre lies inside .*1 of 1 parts.*"
                                             "use a smaller voxel size"):
        grid = voxelize(load(rod), 1 / 16)
    assert grid.n_interior == 0 and grid.empty_parts == (0,)


# -- surface voxels ------------------------------------------------------------------------------

@pytest.mark.parametrize("voxel_size", [1 / 16, 1 / 64, 1 / 200])
def test_surface_voxels_are_exactly_those_the_triangles_touch(voxel_size):
    model = load(blob())
    origin, shape = grid_shape(model, voxel_size)
    marked = np.zeros(shape, dtype=bool)
    mark_surface(model.vertices, model.faces, origin, voxel_size, marked)
    # Every point of every triangle lies in a marked voxel...
    rng = np.random.default_rng(0)
    face = rng.integers(0, len(model.faces), 100_000)
    uv = rng.random((len(face), 2))
    uv[uv.sum(axis=1) > 1] = 1 - uv[uv.sum(axis=1) > 1]
    a, b, c = (model.vertices[model.faces[face, k]] for k in range(3))
    points = a + uv[:, :1] * (b - a) + uv[:, 1:] * (c - a)
    assert marked[tuple(np.floor((points - origin) / voxel_size).astype(int).T)].all()
    # ...and every marked voxel's cube meets the surface: its centre is within half a
    # diagonal of it.
    centres = origin + (np.argwhere(marked) + 0.5) * voxel_size
    distance = np.sqrt(igl.point_mesh_squared_distance(centres, model.vertices,
                                                       model.faces)[0])
    assert distance.max() <= np.sqrt(3) / 2 * voxel_size * (1 + 1e-6)


# -- grid ----------------------------------------------------------------------------------------

def test_grid_layout():
    model = load(blob())
    grid = quiet_voxelize(model, 1 / 40)
    assert grid.interior.shape == grid.shape and grid.interior.dtype == bool
    np.testing.assert_array_equal(grid.voxels, np.argwhere(grid.interior))
    np.testing.assert_allclose(grid.centers, grid.centers_of(grid.voxels), atol=0)
    np.testing.assert_array_equal(grid.voxel_of(grid.centers), grid.voxels)
    # One voxel of padding around the model: the outer layer is never interior.
    assert (model.vertices.min(axis=0) - grid.origin >= grid.voxel_size - 1e-12).all()
    top = grid.origin + np.asarray(grid.shape) * grid.voxel_size
    assert (top - model.vertices.max(axis=0) >= grid.voxel_size - 1e-12).all()
    assert not grid.interior[[0, -1]].any() and not grid.interior[:, [0, -1]].any()
    assert not grid.interior[:, :, [0, -1]].any()
    assert grid.skin_faces.shape == (len(model.faces),)


def test_deterministic():
    model = load(_two_balls())
    a, b = quiet_voxelize(model, 1 / 40), quiet_voxelize(model, 1 / 40)
    assert a.interior.tobytes() == b.interior.tobytes()
    assert a.skin_faces.tobytes() == b.skin_faces.tobytes()
    assert a.centers.tobytes() == b.centers.tobytes()


@pytest.mark.parametrize("bad", [0, 1, -0.1, 1.5, float("nan"), float("inf"), "0.1", None, True])
def test_bad_voxel_sizes_are_refused_naming_the_model(bad):
    model = load(ball(), source="ball.obj")
    with pytest.raises(OptionError, match=r"^ball\.obj: voxel_size must be"):
        voxelize(model, bad)


def test_grid_too_big_is_refused_with_a_size_that_fits():
    model = load(ball(), source="ball.obj")
    with pytest.raises(OptionError) as info:
        voxelize(model, 1 / 2000)
    message = str(info.value)
    assert isinstance(info.value, ForcerigError)
    assert message.startswith("ball.obj: voxel_size 0.0005 gives a 2002x2002x2002 grid")
    suggested = float(message.rsplit(">= ", 1)[1])
    check_voxel_size(model, suggested)  # fits
    _, shape = grid_shape(model, suggested)
    assert np.prod(shape) <= MAX_GRID_CELLS
    # and is the smallest that does, to the digits shown (within 0.5%).
    with pytest.raises(OptionError):
        check_voxel_size(model, suggested * 0.995)


HOMER = __import__("os").path.join(__import__("os").path.dirname(__file__), "..", "..", "shared", "data", "meshes", "homer.obj")


@pytest.mark.skipif(not __import__("os").path.exists(HOMER), reason="shared data not here")
def test_a_real_closed_model_matches_trimesh_contains():
    mesh = trimesh.load(HOMER, process=False)
    assert mesh.is_watertight
    model = load(HOMER)
    grid = quiet_voxelize(model, DEFAULT_VOXEL_SIZE)
    expected = mesh.contains(model.to_input(all_centres(grid)))
    np.testing.assert_array_equal(grid.interior.ravel(), expected)


# -- closed surfaces: crossing counts ------------------------------------------------------------

def _aligned_box(voxel_size):
    """A box with a smaller box inside (w = 2 there) whose corners are voxel centres: grid
    lines through it run along its edges and in its faces, and centres lie on its surface."""
    outer = trimesh.creation.box(extents=(1.0, 0.5, 0.25))
    outer.apply_translation((0.5, 0.5, 0.5))  # already the unit cube: load keeps it exact
    origin, _ = grid_shape(load(outer), voxel_size)
    corners = np.array([[4, 4, 3], [9, 8, 5]])
    low, high = origin + (corners + 0.5) * voxel_size
    inner = trimesh.creation.box(bounds=np.array([low, high]))
    both = trimesh.util.concatenate([outer, inner])
    return load((np.asarray(both.vertices), np.asarray(both.faces)))


def _reference_closed_and_consistent(faces, n_vertices):
    """The sort-based test :func:`closed_and_consistent` replaced."""
    f = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
              & (faces[:, 2] != faces[:, 0])]
    if not len(f):
        return False
    directed = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64)
    key = np.sort(directed[:, 0] * n_vertices + directed[:, 1])
    if (key[1:] == key[:-1]).any():
        return False
    reverse = np.sort(directed[:, 1] * n_vertices + directed[:, 0])
    return bool(np.array_equal(key, reverse))


def test_closed_and_consistent_matches_the_sorting_reference():
    rng = np.random.default_rng(0)
    closed = load(blob()).faces
    cases = {"closed": closed, "open": holed_ball().faces, "empty": closed[:0],
             "flipped": closed.copy(), "doubled": np.concatenate([closed, closed[:1]]),
             "degenerate": np.concatenate([closed, [[0, 0, 5]]]),
             "random": rng.integers(0, 30, (200, 3))}
    cases["flipped"][3] = cases["flipped"][3, ::-1]
    for name, faces in cases.items():
        n = int(faces.max()) + 1 if len(faces) else 1
        assert closed_and_consistent(faces, n) == _reference_closed_and_consistent(faces, n), name
    assert closed_and_consistent(closed, int(closed.max()) + 1)


def test_used_bounds_are_those_of_the_used_vertices():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(500, 3))
    faces = rng.integers(0, 400, (300, 3))  # vertices 400.. are unused
    used = np.unique(faces)
    lo, hi = used_bounds(vertices, faces)
    np.testing.assert_array_equal(lo, vertices[used].min(axis=0))
    np.testing.assert_array_equal(hi, vertices[used].max(axis=0))


def grid_centres(origin, voxel_size, shape):
    idx = np.indices(shape).reshape(3, -1).T
    return origin + (idx + 0.5) * voxel_size


@pytest.mark.parametrize("mesh, deepest", [(blob(), 1), (_two_balls(), 2),
                                           (trimesh.creation.torus(1.0, 0.3), 1)],
                         ids=["blob", "overlapping", "torus"])
@pytest.mark.parametrize("voxel_size", [1 / 24, 1 / 61])
def test_crossing_counts_are_the_winding_numbers_of_a_closed_surface(mesh, deepest, voxel_size):
    model = load(mesh)
    assert closed_and_consistent(model.faces, len(model.vertices))
    origin, shape = grid_shape(model, voxel_size)
    w, unsure = closed_winding_numbers(model.vertices, model.faces, origin, voxel_size, shape)
    reference = winding_numbers(model.vertices, model.faces,
                                grid_centres(origin, voxel_size, shape)).reshape(shape)
    assert not unsure.any()
    np.testing.assert_array_equal(w, np.round(reference))
    assert np.abs(reference - w).max() < 0.01
    assert w.min() == 0 and w.max() == deepest


@pytest.mark.parametrize("voxel_size", [1 / 16, 1 / 40])
def test_centres_on_the_surface_of_a_closed_surface_are_left_to_the_winding_number(voxel_size):
    model = _aligned_box(voxel_size)
    origin, shape = grid_shape(model, voxel_size)
    w, unsure = closed_winding_numbers(model.vertices, model.faces, origin, voxel_size, shape)
    centres = grid_centres(origin, voxel_size, shape)
    gap = np.sqrt(igl.point_mesh_squared_distance(centres, model.vertices, model.faces)[0])
    on_surface = (gap < 1e-12).reshape(shape)
    assert on_surface.any()
    # Unsure wherever the centre is on the surface; every other centre counted right.
    assert unsure[on_surface].all()
    reference = winding_numbers(model.vertices, model.faces, centres).reshape(shape)
    np.testing.assert_array_equal(w[~unsure], np.round(reference[~unsure]))


@pytest.mark.parametrize("make", [blob, _two_balls, lambda: trimesh.creation.torus(1.0, 0.3),
                                  lambda: _aligned_box(1 / 40)],
                         ids=["blob", "overlapping", "torus", "aligned-box"])
def test_closed_shortcut_equals_the_general_path(make):
    model = load(make())
    h = 1 / 40
    origin, shape = grid_shape(model, h)
    closed = interior_closed(model.vertices, model.faces, origin, h, shape)
    general = interior_general(model.vertices, model.faces, origin, h, shape)
    np.testing.assert_array_equal(closed[0], general[0])
    np.testing.assert_array_equal(closed[1], general[1])
