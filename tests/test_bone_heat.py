"""Weights diffused along the surface (forcerig.binding.bone_heat, the ``diffusion`` of bind)."""

import numpy as np
import pytest

import forcerig
from forcerig.binding.bone_heat import _conjugate_gradients, cotangent_weights, diffuse
from forcerig.motion.posing import skin
from forcerig.skeleton import Skeleton
from forcerig.binding.skinning import DEFAULT_BINDING, DEFAULT_DIFFUSION, bind
from forcerig.voxels.voxelize import voxelize


def skeleton(positions, parents):
    positions = np.asarray(positions, dtype=float)
    n = len(positions)
    return Skeleton(positions=positions, parents=np.asarray(parents, dtype=np.int64),
                    names=tuple(f"j{i}" for i in range(n)), surface_distance=np.zeros(n),
                    force=np.zeros(n), edges=np.zeros((0, 2), dtype=np.int64))


def tube(radius=0.2, length=2.0, rings=81, sections=32):
    """A closed cylinder along z from 0 to ``length``: ``rings`` evenly spaced rings of
    ``sections`` vertices, a centre vertex closing each end. Returns vertices, faces and each
    vertex's ring (-1, ``rings`` for the two centres)."""
    angle = 2 * np.pi * np.arange(sections) / sections
    z = np.linspace(0.0, length, rings)
    ring = np.repeat(np.arange(rings), sections)
    vertices = np.column_stack([radius * np.cos(np.tile(angle, rings)),
                                radius * np.sin(np.tile(angle, rings)), z[ring]])
    faces = []
    for r in range(rings - 1):
        for k in range(sections):
            a, b = r * sections + k, r * sections + (k + 1) % sections
            faces += [[a, b, b + sections], [a, b + sections, a + sections]]
    bottom, top = len(vertices), len(vertices) + 1
    top_ring = (rings - 1) * sections
    for k in range(sections):
        faces.append([bottom, (k + 1) % sections, k])
        faces.append([top, top_ring + k, top_ring + (k + 1) % sections])
    vertices = np.vstack([vertices, [0, 0, 0], [0, 0, length]])
    return vertices, np.array(faces), np.concatenate([ring, [-1, rings]])


@pytest.fixture(scope="module")
def two_bone_tube():
    vertices, faces, ring = tube()
    model = forcerig.load((vertices, faces))
    sk = skeleton([[0, 0, 0], [0, 0, 1], [0, 0, 2]], [-1, 0, 1])
    return model, sk, voxelize(model, 1 / 48), ring


def test_cylinder_with_two_bones_blends_smoothly_and_symmetrically(two_bone_tube):
    # Joint 0 carries the bone z 0..1, joint 1 the bone 1..2; joint 2 is the leaf at the top
    # end, whose bone goes on past it. The tube is symmetric about z = 1 and so are the
    # distances to the two bones, so the diffused weight of joint 0 is 1/2 at z = 1, w(1 - t)
    # + w(1 + t) = 1 along the tube, it falls monotonically, and it blends over a band about
    # the tube's diameter, not in a step.
    model, sk, grid, ring = two_bone_tube
    b = bind(model, sk, grid=grid)
    assert b.method == DEFAULT_BINDING
    dense = b.dense(3)
    side = (ring >= 0) & (ring <= 80)
    w0 = np.array([dense[side & (ring == r), 0].mean() for r in range(81)])
    spread = np.array([np.ptp(dense[side & (ring == r), 0]) for r in range(81)])
    z = np.linspace(0, 2, 81)
    assert spread.max() < 1e-6  # the same weight all round each ring
    assert abs(w0[40] - 0.5) < 0.02
    middle = (z >= 0.5) & (z <= 1.5)
    np.testing.assert_allclose(w0[middle] + w0[middle][::-1], 1.0, atol=0.02)
    assert (np.diff(w0[z <= 1.5]) <= 1e-9).all()
    assert w0[z <= 0.6].min() > 0.98 and w0[(z >= 1.4) & (z <= 1.5)].max() < 0.02
    # Smooth: no step between neighbouring rings (0.025 apart) above a tenth, and the band
    # from 0.9 to 0.1 is wider than without the diffusion.
    assert np.abs(np.diff(w0)).max() < 0.1
    plain = np.array([bind(model, sk, grid=grid, diffusion=None).dense(3)[side & (ring == r), 0]
                      .mean() for r in range(81)])
    band = ((w0 < 0.9) & (w0 > 0.1)).sum()
    assert band > ((plain < 0.9) & (plain > 0.1)).sum() and band >= 4


def test_a_rigid_motion_of_every_joint_moves_the_mesh_rigidly(two_bone_tube):
    model, sk, grid, _ = two_bone_tube
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation = q * np.sign(np.linalg.det(q))
    shift = rng.normal(size=3)
    for diffusion in (DEFAULT_DIFFUSION, 1.0, None):
        transforms = np.repeat(np.eye(4)[None], 3, axis=0)
        transforms[:, :3, :3], transforms[:, :3, 3] = rotation, shift
        posed = skin(model.input_vertices, bind(model, sk, grid=grid, diffusion=diffusion),
                     transforms)
        np.testing.assert_allclose(posed, model.input_vertices @ rotation.T + shift, atol=1e-12)


def test_bone_heat_and_any_width_sum_to_one_on_random_data():
    rng = np.random.default_rng(0)
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale(rng.uniform(0.5, 2.0, size=3))
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    grid = voxelize(model, 1 / 24)
    n = 9
    positions = rng.uniform(-0.5, 0.5, size=(n, 3)) * mesh.extents / 2
    sk = skeleton(positions, [-1] + [int(rng.integers(0, i)) for i in range(1, n)])
    for method in ("rigid-volume-bones", "shepard-euclidean-joints", "smooth-volume-bones"):
        for s in (1, 2, 4, 12):
            for diffusion in (0.5, 8.0):
                b = bind(model, sk, method=method, joints_per_vertex=s, diffusion=diffusion,
                         grid=grid)
                assert b.weights.shape == (len(model.input_vertices), min(s, n))
                assert (b.weights >= 0).all()
                np.testing.assert_allclose(b.weights.sum(axis=1), 1.0, atol=1e-12)
                used = b.weights > 0
                for row_j, row_u in zip(b.joints, used):
                    assert len(set(row_j[row_u])) == row_u.sum()
                np.testing.assert_array_equal(b.joints[~used], 0)


def test_cotangent_weights_reproduce_linear_functions_on_a_flat_mesh():
    # The cotangent Laplacian of a linear function is 0 at every interior vertex of a flat
    # mesh, whatever the triangles; the lumped areas add up to the mesh's area.
    rng = np.random.default_rng(0)
    g = np.linspace(0.0, 1.0, 7)
    x, y = np.meshgrid(g, g, indexing="ij")
    points = np.column_stack([x.ravel(), y.ravel()])
    inner = (points > 0).all(axis=1) & (points < 1).all(axis=1)
    points[inner] += rng.uniform(-0.04, 0.04, size=(inner.sum(), 2))
    faces = []
    for i in range(6):
        for j in range(6):
            a, b, c, d = i * 7 + j, (i + 1) * 7 + j, (i + 1) * 7 + j + 1, i * 7 + j + 1
            faces += [[a, b, c], [a, c, d]]
    vertices = np.column_stack([points, np.zeros(len(points))])
    weights, areas = cotangent_weights(vertices, np.array(faces))
    np.testing.assert_allclose((weights - weights.T).toarray(), 0.0, atol=1e-12)
    laplacian = np.diag(np.asarray(weights.sum(axis=1)).ravel()) - weights.toarray()
    for f in (vertices[:, 0], 2 * vertices[:, 1] - vertices[:, 0]):
        np.testing.assert_allclose((laplacian @ f)[inner], 0.0, atol=1e-12)
    assert areas.sum() == pytest.approx(1.0, rel=1e-12)


def test_conjugate_gradients_solve_the_screened_system():
    rng = np.random.default_rng(0)
    n = 30
    off = -rng.uniform(0.0, 1.0, size=(n, n)) * (rng.uniform(size=(n, n)) < 0.2)
    off = np.triu(off, 1)
    off = off + off.T
    heat = rng.uniform(0.1, 2.0, size=n)
    diagonal = -off.sum(axis=1) + heat
    given = rng.uniform(size=(n, 3))
    import scipy.sparse as sp

    csr = sp.csr_matrix(off)
    x, steps = _conjugate_gradients(csr.indptr.astype(np.int64), csr.indices.astype(np.int64),
                                    csr.data, diagonal, heat, given, 1e-12, 500)
    exact = np.linalg.solve(off + np.diag(diagonal), heat[:, None] * given)
    np.testing.assert_allclose(x, exact, atol=1e-9)
    assert 0 < steps <= n


def test_diffuse_keeps_convex_blends_and_loose_vertices():
    # Two triangles and a vertex on none: the loose vertex keeps its weights; the others end
    # as convex blends of the given rows.
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 5]], dtype=float)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    index = np.array([[0, 0], [0, 1], [1, 0], [1, 0], [2, 0]])
    weights = np.array([[1, 0], [0.5, 0.5], [1, 0], [1, 0], [1, 0]], dtype=float)
    out_index, out_weights = diffuse(vertices, faces, index, weights, np.full(5, 0.5), 3, 2, 1.0)
    assert out_index.shape == out_weights.shape == (5, 2)
    np.testing.assert_array_equal(out_index[4], [2, 0])
    np.testing.assert_array_equal(out_weights[4], [1, 0])
    np.testing.assert_allclose(out_weights.sum(axis=1), 1.0, atol=1e-12)
    assert (out_weights >= 0).all() and set(out_index[:4].ravel()) <= {0, 1}
    # Vertex 0 (all joint 0) takes some of joint 1 from its neighbours, but less than half.
    dense = np.zeros((5, 3))
    np.add.at(dense, (np.repeat(np.arange(5), 2), out_index.ravel()), out_weights.ravel())
    assert 0 < dense[0, 1] < 0.5 and 0 < dense[3, 0] < 0.5


def test_inputs_not_modified(two_bone_tube):
    model, sk, grid, _ = two_bone_tube
    before = [a.copy() for a in (sk.positions, sk.parents, model.vertices, model.faces,
                                 model.input_vertices, grid.interior)]
    bind(model, sk, grid=grid, diffusion=2.0)
    vertices, faces = model.vertices.copy(), model.faces.copy()
    index = np.zeros((len(vertices), 1), dtype=np.int64)
    weights = np.ones((len(vertices), 1))
    distance = np.full(len(vertices), 0.1)
    copies = [a.copy() for a in (index, weights, distance)]
    diffuse(vertices, faces, index, weights, distance, 3, 2, 4.0)
    for x, y in zip(copies, (index, weights, distance)):
        np.testing.assert_array_equal(x, y)
    after = (sk.positions, sk.parents, model.vertices, model.faces, model.input_vertices,
             grid.interior)
    for x, y in zip(before, after):
        np.testing.assert_array_equal(x, y)


def test_the_papers_bindings_and_rigid_are_not_diffused(two_bone_tube):
    model, sk, grid, _ = two_bone_tube
    for method in ("smooth", "rigid", "rigid-volume-bones"):
        auto = bind(model, sk, grid=grid, method=method)
        plain = bind(model, sk, grid=grid, method=method, diffusion=None)
        np.testing.assert_array_equal(auto.joints, plain.joints)
        np.testing.assert_array_equal(auto.weights, plain.weights)
    one = bind(model, sk, grid=grid, joints_per_vertex=1)
    np.testing.assert_array_equal(one.weights, 1.0)
    # Explicitly asked for, the rigid weighting diffused is bone heat: S joints, blended.
    heat = bind(model, sk, grid=grid, method="rigid-volume-bones", diffusion=1.0)
    assert heat.weights.shape[1] == 3 and ((heat.weights > 0).sum(axis=1) > 1).any()


def test_auto_diffusion_stops_at_the_size_cap_and_an_explicit_one_does_not(two_bone_tube,
                                                                              monkeypatch):
    model, sk, grid, _ = two_bone_tube
    diffused = bind(model, sk, grid=grid, diffusion=DEFAULT_DIFFUSION).dense(3)
    plain = bind(model, sk, grid=grid, diffusion=None).dense(3)
    assert np.abs(diffused - plain).max() > 0.05
    np.testing.assert_array_equal(bind(model, sk, grid=grid).dense(3), diffused)
    entries = len(model.vertices) * 3
    monkeypatch.setattr(forcerig.binding.skinning, "MAX_DIFFUSED_ENTRIES", entries - 1)
    np.testing.assert_array_equal(bind(model, sk, grid=grid).dense(3), plain)
    np.testing.assert_array_equal(
        bind(model, sk, grid=grid, diffusion=DEFAULT_DIFFUSION).dense(3), diffused)


def test_memory_counts_the_diffusion_only_where_it_runs():
    from forcerig.core.defaults import MAX_DIFFUSED_ENTRIES
    from forcerig.voxels.memory import estimate_memory

    joints = 256
    under = MAX_DIFFUSED_ENTRIES // joints
    # A grid and joints whose binding tables outgrow the skeleton's (the binding is the peak).
    small, large = (estimate_memory(2e6, interior=1e6, joints=joints, faces=2 * v, vertices=v)
                    for v in (under, under + 1))
    # One more vertex costs its mesh bytes; past the cap the diffusion's arrays go.
    assert large < small
