"""Stages 4-5: the repulsive force field F(p) = sum_i |r_i - p|^-2 s_i (paper §3.1)."""

import warnings

import numpy as np
import pytest
import trimesh
from scipy.stats import spearmanr

import forcerig
from forcerig.field.directions import DIRECTION_SETS, sphere_directions
from forcerig.core.errors import ForcerigError, InputError, OptionError
from forcerig.field.force import ForceField, cast_force_rays, force_field
from forcerig.io.model import load
from forcerig.field.rays import available_backends, build_scene
from forcerig.voxels.voxelize import ThinPartWarning


def ball(radius=1.0, center=(0.0, 0.0, 0.0), subdivisions=5):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return mesh


def exit_distance(points, directions, center, radius):
    """(k, n) distance from points inside a ball along each unit direction to its sphere."""
    d = points[:, None, :] - center
    b = np.einsum("knj,nj->kn", np.broadcast_to(d, (len(points), len(directions), 3)),
                  directions)
    c = (d * d).sum(axis=2) - radius**2
    return -b + np.sqrt(np.maximum(b * b - c, 0.0))


def inscribed_radius(mesh):
    """Distance from the centre of a convex icosphere to its nearest face plane."""
    return float(np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])).min())


@pytest.fixture(scope="module")
def sphere_field():
    mesh = ball(radius=2.0, subdivisions=5)
    return mesh, force_field(mesh, voxel_size=1 / 40)


# -- a sphere: analytic expectations -----------------------------------------------------------

def test_sphere_force_is_the_analytic_one_within_the_tessellation(sphere_field):
    mesh, field = sphere_field
    model = field.model
    center, radius = model.to_unit(np.zeros((1, 3)))[0], 2.0 * model.scale
    r_in = inscribed_radius(mesh) * model.scale
    p = field.grid.centers
    inner = np.linalg.norm(p - center, axis=1) < 0.9 * r_in
    assert inner.sum() > 5000
    p = p[inner]
    s, w = field.directions, field.weights
    # The icosphere lies between its inscribed sphere and the sphere through its vertices, so
    # along every ray r_in-sphere exit <= mesh hit <= R-sphere exit: 1/t^2 is bracketed.
    t_out = exit_distance(p, s, center, radius)
    t_in = exit_distance(p, s, center, r_in)
    expected = (w * t_out**-2) @ s
    slack = (w * (t_in**-2 - t_out**-2)).sum(axis=1) + 1e-5 * (w * t_in**-2).sum(axis=1)
    error = np.linalg.norm(field.vectors[inner] - expected, axis=1)
    assert (error <= slack).all()
    assert (slack < 1e-2 * (w * t_out**-2).sum(axis=1)).all()  # and the bracket is tight
    np.testing.assert_allclose(field.magnitude, np.linalg.norm(field.vectors, axis=1))
    shortest = field.shortest[inner]
    assert (shortest >= t_in.min(axis=1) * (1 - 1e-5)).all()
    assert (shortest <= t_out.min(axis=1) * (1 + 1e-5)).all()
    assert field.n_escaped == 0 and not field.escaped.any()


def test_sphere_centre_has_almost_no_force_and_radius_shortest():
    mesh = ball(radius=1.0, subdivisions=5)
    vertices, faces = mesh.vertices, mesh.faces
    s = forcerig.field.directions.sphere_directions(100)
    scene = build_scene(vertices, faces)
    vectors, magnitude, shortest, escaped = cast_force_rays(scene, np.zeros((1, 3)), s)
    r_in = inscribed_radius(mesh)
    # Every ray hits at t in [r_in, 1]: F = sum s_i / t_i^2 differs from sum s_i by at most
    # n (1/r_in^2 - 1), and |sum s_i| < 1e-3 n for the lattice (test_directions). Against the
    # n / R^2 = 100 that one side of the sphere alone would push with, that is < 0.2%.
    bound = np.linalg.norm(s.sum(axis=0)) + len(s) * (r_in**-2 - 1.0) + 1e-5 * len(s)
    assert magnitude[0] <= bound
    assert bound < 2e-3 * len(s)
    assert r_in * (1 - 1e-6) <= shortest[0] <= 1.0 + 1e-6
    assert escaped[0] == 0
    # Off centre by a tenth of the radius, the force is far larger (about 2 n e / 3 R^3).
    _, off, _, _ = cast_force_rays(scene, np.array([[0.1, 0.0, 0.0]]), s)
    assert off[0] > 10 * magnitude[0]


def test_magnitude_grows_towards_the_surface(sphere_field):
    _, field = sphere_field
    center = field.model.to_unit(np.zeros((1, 3)))[0]
    r = np.linalg.norm(field.grid.centers - center, axis=1)
    assert spearmanr(r, field.magnitude).statistic > 0.95
    radius = 2.0 * field.model.scale
    bins = np.digitize(r, np.linspace(0, radius, 9))
    means = [np.median(field.magnitude[bins == b]) for b in range(1, 9)]
    assert np.all(np.diff(means) > 0)


def test_minimum_force_line_of_a_long_capsule_is_its_axis():
    capsule = trimesh.creation.capsule(height=4.0, radius=0.5, count=[48, 48])
    h = 1 / 64
    field = force_field(capsule, voxel_size=h)
    model = field.model
    axis = model.to_unit(np.zeros((1, 3)))[0]  # the axis is x = y = 0 in input units
    magnitude = field.to_grid(field.magnitude, fill=np.inf)
    radius = 0.5 * model.scale
    top = model.to_unit(np.array([[0, 0, 2.0]]))[0, 2]
    bottom = model.to_unit(np.array([[0, 0, -2.0]]))[0, 2]
    checked = 0
    for k in range(field.grid.shape[2]):
        z = field.grid.origin[2] + (k + 0.5) * h
        if not (bottom + radius < z < top - radius):
            continue  # leave out the hemispherical caps and the region they shape
        i, j = np.unravel_index(np.argmin(magnitude[:, :, k]), magnitude.shape[:2])
        cx, cy = field.grid.origin[:2] + (np.array([i, j]) + 0.5) * h
        off = np.hypot(cx - axis[0], cy - axis[1])
        # The voxel centres nearest the axis are within h / sqrt(2) of it.
        assert off <= h / np.sqrt(2) + 1e-12, (k, off / h)
        checked += 1
    assert checked > 30


# -- exact geometry: a box --------------------------------------------------------------------

@pytest.mark.parametrize("directions", DIRECTION_SETS)
@pytest.mark.parametrize("backend", available_backends())
def test_box_force_is_exact(backend, directions):
    # Planes are tessellated exactly, so every hit distance is known in closed form.
    box = trimesh.creation.box(extents=(1.0, 0.7, 0.5))
    field = force_field(box, voxel_size=1 / 24, backend=backend, n_rays=60,
                        directions=directions)
    model = field.model
    lo, hi = model.vertices.min(axis=0), model.vertices.max(axis=0)
    p, s, w = field.grid.centers, field.directions, field.weights
    with np.errstate(divide="ignore"):
        to_plane = np.where(s[None] > 0, (hi - p[:, None]) / s[None],
                            np.where(s[None] < 0, (lo - p[:, None]) / s[None], np.inf))
    t = to_plane.min(axis=2)
    np.testing.assert_allclose(field.vectors, (w * t**-2) @ s, rtol=2e-5,
                               atol=2e-5 * (w * t**-2).sum(axis=1).max())
    np.testing.assert_allclose(field.shortest, t.min(axis=1), rtol=2e-6, atol=1e-6)
    assert field.backend == backend
    if directions == "fibonacci":
        assert len(s) == 60 and field.n_rays_cast == field.n_pairs == field.n_points * 60
    else:
        # 60 is nearer 26 (the unit steps) than 98. In a box every grid line is one run of
        # interior points, so each direction casts one ray per line: two per line and axis
        # pair for the six axis directions, which alone would cost n_points each.
        assert len(s) == 26 and field.n_pairs == field.n_points * 26
        assert field.n_rays_cast < field.n_pairs / 4


# -- lattice directions: one ray serves every point on it before its hit ----------------------

DATA = __import__("pathlib").Path(__file__).parent / "data"


def holed_ball():
    mesh = ball(subdivisions=4)
    keep = mesh.triangles_center[:, 2] < 0.6
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


@pytest.mark.parametrize("mesh", ["nut.ply", "ant.ply", "holed ball", "balls and rod"])
@pytest.mark.parametrize("backend", available_backends())
def test_lattice_sharing_gives_what_casting_every_ray_gives(mesh, backend):
    from forcerig.field.buried import maybe_buried_faces

    source = {"holed ball": holed_ball,
              "balls and rod": lambda: trimesh.util.concatenate(balls_and_rod())}.get(mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ThinPartWarning)
        field = force_field(source() if source else DATA / mesh, voxel_size=1 / 32,
                            backend=backend)
    model, grid = field.model, field.grid
    kept = np.flatnonzero(grid.skin_faces)
    scene = build_scene(model.vertices, model.faces[kept], backend=backend)
    maybe = maybe_buried_faces(model, grid)
    vectors, _, shortest, escaped = cast_force_rays(
        scene, grid.centers, field.directions, field.weights,
        maybe_buried=None if maybe is None else maybe[kept],
        solid=(model.vertices, model.faces, model.part))
    # A ray that grazes a hole's rim within float32 rounding may hit or miss it: one in tens
    # of thousands of points (measured: 1 of 30052 on the holed ball) differs by that ray.
    same = field.escaped == escaped
    assert np.abs(field.escaped - escaped).max() <= 1 and same.mean() > 0.9995
    # The shared distances are the cast ones up to float32 rounding of unit-cube lengths.
    np.testing.assert_allclose(field.shortest[same], shortest[same], rtol=0, atol=1e-6)
    # So are the terms, but for points a hair from the skin, where 1/t^2 magnifies that
    # rounding: off them, to a few float32 steps of the sum of the terms' sizes.
    off_skin = same & (shortest > grid.voxel_size / 10)
    assert off_skin.mean() > 0.5
    size = field.weights.sum() / shortest[off_skin] ** 2  # >= sum_i w_i / t_i^2
    error = np.linalg.norm(field.vectors[off_skin] - vectors[off_skin], axis=1)
    assert (error <= 1e-5 * size).all()
    assert field.n_rays_cast < field.n_pairs


def test_lattice_field_is_the_same_on_one_thread_and_many(monkeypatch):
    import forcerig.field.force

    fields = []
    for threads in (1, 2, 3):
        monkeypatch.setattr(forcerig.field.force, "THREADS", threads)
        fields.append(force_field(DATA / "nut.ply", voxel_size=1 / 40))
    for other in fields[1:]:
        for name in ("vectors", "shortest", "escaped"):
            assert getattr(other, name).tobytes() == getattr(fields[0], name).tobytes(), name
        assert other.n_rays_cast == fields[0].n_rays_cast


# -- holes and overlaps -------------------------------------------------------------------------

def test_rays_leaving_through_a_hole_escape_and_add_nothing():
    mesh = ball(subdivisions=4)
    cap = mesh.triangles_center[:, 2] >= 0.6
    holed = trimesh.Trimesh(mesh.vertices, mesh.faces[~cap], process=False)
    # Every ray cast (the lattice's shared rays give the same, as tested above).
    field = force_field(holed, voxel_size=1 / 32, directions="fibonacci")
    model = field.model
    p, s = field.grid.centers, field.directions
    # In the closed sphere (same coordinates), the rays that escape the holed one are exactly
    # those whose first hit is a cap face: the sphere is convex, so past the hole there is
    # nothing. The force differs by exactly their terms.
    closed = build_scene(model.to_unit(mesh.vertices), mesh.faces)
    origins = np.repeat(p, len(s), axis=0)
    t, face = closed.first_hit(origins, np.tile(s, (len(p), 1)))
    through_cap = cap[face].reshape(len(p), len(s))
    t = t.reshape(len(p), len(s))
    np.testing.assert_array_equal(field.escaped, through_cap.sum(axis=1))
    assert field.n_escaped == field.escaped.sum() > 1000
    closed_vectors, _, _, _ = cast_force_rays(closed, p, s, field.weights)
    missing = np.where(through_cap, field.weights * t**-2, 0.0) @ s
    np.testing.assert_allclose(field.vectors, closed_vectors - missing, rtol=1e-5,
                               atol=1e-6 * field.magnitude.max())
    hit = np.where(through_cap, np.inf, t)
    np.testing.assert_allclose(field.shortest, hit.min(axis=1), rtol=1e-6)


def test_rays_pass_through_buried_faces_of_overlapping_spheres():
    a_center, b_center = np.array([-0.5, 0, 0]), np.array([0.5, 0, 0])
    union = trimesh.util.concatenate([ball(center=a_center, subdivisions=4),
                                      ball(center=b_center, subdivisions=4)])
    field = force_field(union, voxel_size=1 / 40)
    model = field.model
    ca, cb = model.to_unit(np.stack([a_center, b_center]))
    radius, edge = model.scale, union.edges_unique_length.max() * model.scale
    p, s = field.grid.centers, field.directions
    in_a = np.linalg.norm(p - ca, axis=1) < radius - edge
    in_b = np.linalg.norm(p - cb, axis=1) < radius - edge
    lens = in_a & in_b
    assert lens.sum() > 500
    # From a point inside both balls, a ray leaves the union where it leaves the later of the
    # two: max of the two exit distances; the buried faces (inside the other ball) are skipped.
    t_union = np.maximum(exit_distance(p[lens], s, ca, radius),
                         exit_distance(p[lens], s, cb, radius))
    # Faces the seam cuts, and the ring of buried faces around them, are kept so that no ray
    # leaks through the seam: they lie within two edge lengths of it, hits on them are short
    # by at most that much.
    np.testing.assert_allclose(field.shortest[lens], t_union.min(axis=1), rtol=0,
                               atol=2 * edge)
    assert (field.shortest[lens] <= t_union.min(axis=1) + 1e-6).all()
    # Hitting the buried faces instead would give the distance to the nearer sphere wall.
    buried_hit = np.minimum(exit_distance(p[lens], s, ca, radius),
                            exit_distance(p[lens], s, cb, radius)).min(axis=1)
    middle = np.argmin(np.linalg.norm(p[lens] - (ca + cb) / 2, axis=1))
    assert t_union.min(axis=1)[middle] - buried_hit[middle] > 3 * edge
    assert field.n_escaped == 0


def convex_intervals(mesh, points, directions):
    """(r,), (r,): where rays ``points + t * directions`` are inside a convex mesh, exactly.

    The ray is inside every face's half-space ``n . x <= n . a`` between the largest entry and
    the smallest exit parameter (empty when the first exceeds the second).
    """
    normals = mesh.face_normals
    offsets = np.einsum("ij,ij->i", normals, mesh.triangles[:, 0])
    denom = directions @ normals.T
    num = offsets[None, :] - points @ normals.T
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = num / denom
    t_in = np.where(denom < 0, ratio, -np.inf).max(axis=1)
    t_out = np.where(denom > 0, ratio, np.inf).min(axis=1)
    t_out = np.where(((denom == 0) & (num < 0)).any(axis=1), -np.inf, t_out)
    return t_in, t_out


def union_exit(parts, points, directions):
    """(r,) distance from points inside a union of convex meshes to where each ray leaves it."""
    intervals = [convex_intervals(part, points, directions) for part in parts]
    t = np.zeros(len(points))
    for _ in parts:  # each step moves to the exit of a part the ray is in; a part once each
        for t_in, t_out in intervals:
            inside = (t_in <= t + 1e-12) & (t_out > t + 1e-12)
            t = np.where(inside, np.maximum(t, t_out), t)
    return t


def balls_and_rod():
    """Two balls joined by a hexagonal rod pushed into both: the rod's long side faces run
    from inside one ball to inside the other, straddling both balls' surfaces."""
    balls = [ball(radius=0.6, center=(x, 0.0, 0.0), subdivisions=2) for x in (-1.0, 1.0)]
    rod = trimesh.creation.cylinder(radius=0.2, height=1.6, sections=6)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    return balls + [rod]


def test_rays_leave_overlapping_parts_where_they_leave_the_solid_even_across_straddling_faces():
    parts = balls_and_rod()
    union = trimesh.util.concatenate(parts)
    field = force_field(union, voxel_size=1 / 40)
    model, s = field.model, field.directions
    # Exact reference: the union of three convex polytopes, ray by ray, in input coordinates.
    sample = np.arange(0, field.n_points, 7)
    p = model.to_input(field.grid.centers[sample])
    rays = np.repeat(p, len(s), axis=0), np.tile(s, (len(p), 1))
    t = union_exit(parts, *rays).reshape(len(p), len(s))
    np.testing.assert_allclose(model.length_to_input(field.shortest[sample]), t.min(axis=1),
                               rtol=0, atol=1e-5)
    # The force too: every ray ends where it leaves the solid, not on a buried face.
    # Lengths in the unit cube are input * scale.
    exact = (field.weights * t**-2) @ s / model.scale**2
    np.testing.assert_allclose(field.vectors[sample], exact, rtol=1e-4,
                               atol=1e-6 * field.magnitude.max())
    assert field.n_escaped == 0


def test_shortest_distance_in_balls_joined_by_a_rod_is_the_ball_and_rod_radius():
    parts = balls_and_rod()
    model = load(trimesh.util.concatenate(parts))
    s = sphere_directions(100)
    # Every face in the scene and every hit checked: the answer cannot depend on which faces
    # are marked as maybe buried.
    scene = build_scene(model.vertices, model.faces)
    points = model.to_unit(np.array([[-1.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0], [0.0, 0.1, 0]]))
    _, _, shortest, escaped = cast_force_rays(
        scene, points, s, maybe_buried=np.ones(len(model.faces), dtype=bool),
        solid=(model.vertices, model.faces, model.part))
    shortest = model.length_to_input(shortest)
    # At a ball's centre: the ball's radius, to its tessellation (the rod and its buried end
    # cap do not count).
    inscribed = inscribed_radius(parts[0])
    assert ((shortest[:2] >= inscribed - 1e-6) & (shortest[:2] <= 0.6 + 1e-6)).all()
    # In the rod between the balls: the rod's radius (a hexagon: between its apothem and 0.2).
    assert 0.2 * np.cos(np.pi / 6) - 1e-6 <= shortest[2] <= 0.2 + 1e-6
    # Exactly the convex-union exit, too.
    p = model.to_input(points)
    t = union_exit(parts, np.repeat(p, len(s), axis=0), np.tile(s, (len(p), 1)))
    np.testing.assert_allclose(shortest, t.reshape(len(p), len(s)).min(axis=1), rtol=0,
                               atol=1e-5)
    assert not escaped.any()


def test_following_rays_through_buried_faces_is_deterministic():
    union = trimesh.util.concatenate(balls_and_rod())
    a, b = (force_field(union, voxel_size=1 / 32) for _ in range(2))
    for name in ("vectors", "magnitude", "shortest", "escaped"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name

def test_windings_do_not_change_the_field():
    mesh = ball(subdivisions=3)
    rng = np.random.default_rng(0)
    faces = mesh.faces.copy()
    pick = rng.random(len(faces)) < 0.4
    faces[pick] = faces[pick][:, ::-1]
    reference = force_field(mesh, voxel_size=1 / 24)
    for other in ((mesh.vertices, mesh.faces[:, ::-1]), (mesh.vertices, faces)):
        field = force_field(other, voxel_size=1 / 24)
        np.testing.assert_array_equal(field.grid.interior, reference.grid.interior)
        np.testing.assert_allclose(field.vectors, reference.vectors, rtol=1e-5,
                                   atol=1e-6 * reference.magnitude.max())
        np.testing.assert_allclose(field.shortest, reference.shortest, rtol=1e-5)


# -- determinism, inputs, result ----------------------------------------------------------------

def test_deterministic_bit_for_bit():
    mesh = ball(subdivisions=3)
    a = force_field(mesh, voxel_size=1 / 32)
    b = force_field(mesh, voxel_size=1 / 32)
    for name in ("vectors", "magnitude", "shortest", "escaped", "directions"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.grid.centers.tobytes() == b.grid.centers.tobytes()


def test_inputs_are_not_modified_and_results_are_frozen():
    mesh = ball(subdivisions=3)
    vertices, faces = mesh.vertices.copy(), mesh.faces.copy()
    faces[::3] = faces[::3, ::-1]
    v0, f0 = vertices.copy(), faces.copy()
    field = force_field((vertices, faces), voxel_size=1 / 24)
    np.testing.assert_array_equal(vertices, v0)
    np.testing.assert_array_equal(faces, f0)
    tri = trimesh.Trimesh(vertices, faces, process=False)
    key = tri.__hash__()
    force_field(tri, voxel_size=1 / 24)
    assert tri.__hash__() == key
    np.testing.assert_array_equal(tri.faces, f0)
    assert isinstance(field, ForceField)
    for name in ("vectors", "magnitude", "shortest", "escaped", "directions", "weights"):
        assert not getattr(field, name).flags.writeable
    k = field.n_points
    assert field.vectors.shape == (k, 3) and field.magnitude.shape == (k,)
    assert field.shortest.shape == (k,) and field.escaped.shape == (k,)
    assert field.directions.shape == (98, 3) and field.weights.shape == (98,)
    grid = field.to_grid(field.magnitude)
    np.testing.assert_array_equal(grid[field.grid.interior], field.magnitude)
    assert np.isnan(grid[~field.grid.interior]).all()
    assert set(field.timings) >= {"load", "voxelize", "scene", "rays"}


# -- bad input ---------------------------------------------------------------------------------

def test_no_interior_asks_for_a_smaller_voxel_size(tmp_path):
    path = tmp_path / "rod.stl"
    trimesh.creation.cylinder(radius=0.004, height=1.0).export(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ThinPartWarning)
        with pytest.raises(InputError) as info:
            force_field(path, voxel_size=1 / 16)
    message = str(info.value)
    assert message.startswith(f"{path}: no voxel centre lies inside")
    assert "use a smaller voxel size" in message and "\n" not in message


def test_grid_too_big_and_bad_options(tmp_path):
    path = tmp_path / "ball.obj"
    ball(subdivisions=1).export(path)
    with pytest.raises(OptionError, match=rf"^{path}: voxel_size 0.0004 gives .*use voxel_size >="):
        force_field(path, voxel_size=0.0004)
    for options in ({"n_rays": 2}, {"n_rays": 10.5}, {"octree_level": 0}, {"backend": "gpu"}):
        with pytest.raises(OptionError):
            force_field(path, voxel_size=1 / 8, **options)
    with pytest.raises(ForcerigError, match="no such file"):
        force_field(tmp_path / "missing.obj")
