"""Skin binding (forcerig.binding.skinning.bind), paper §3.4 and the volume / bone variants."""

import numpy as np
import pytest
import trimesh

import forcerig
from forcerig.core.errors import InputError, OptionError
from forcerig.skeleton import Skeleton
from forcerig.binding.skinning import ALIASES, BINDINGS, DEFAULT_BINDING, Binding, bind
from forcerig.voxels.voxelize import voxelize


def skeleton(positions, parents):
    positions = np.asarray(positions, dtype=float)
    n = len(positions)
    return Skeleton(
        positions=positions,
        parents=np.asarray(parents, dtype=np.int64),
        names=tuple(f"j{i}" for i in range(n)),
        surface_distance=np.zeros(n),
        force=np.zeros(n),
        edges=np.zeros((0, 2), dtype=np.int64),
    )


def box(lo, hi, size=0.25):
    """A box from corner lo to hi, its faces split into triangles of edge <= size."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    mesh = trimesh.creation.box(extents=hi - lo)
    mesh.apply_translation((lo + hi) / 2)
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=size)
    return trimesh.Trimesh(v, f, process=True)


def random_case(rng):
    """A random ellipsoid and a random tree of joints inside its box."""
    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.apply_scale(rng.uniform(0.5, 2.0, size=3))
    n = int(rng.integers(1, 12))
    positions = rng.uniform(-0.6, 0.6, size=(n, 3)) * mesh.extents / 2
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, n)])
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    return model, skeleton(positions, parents)


@pytest.fixture(scope="module")
def random_cases():
    rng = np.random.default_rng(0)
    cases = []
    for _ in range(4):
        model, sk = random_case(rng)
        cases.append((model, sk, voxelize(model, 1 / 24)))
    return cases


def test_weights_nonnegative_and_sum_to_one(random_cases):
    for model, sk, grid in random_cases:
        for method in BINDINGS:
            for s in (1, 2, 4):
                b = bind(model, sk, method=method, joints_per_vertex=s, grid=grid)
                assert isinstance(b, Binding) and b.method == method
                width = 1 if method.startswith("rigid") else min(s, sk.n_joints)
                assert b.joints.shape == b.weights.shape == (len(model.input_vertices), width)
                assert b.joints.dtype == np.int64 and b.weights.dtype == np.float64
                assert (b.weights >= 0).all(), method
                np.testing.assert_allclose(b.weights.sum(axis=1), 1.0, atol=1e-12)
                assert ((b.joints >= 0) & (b.joints < sk.n_joints)).all()
                # Slots are distinct joints (unused ones hold joint 0 with weight 0).
                used = b.weights > 0
                for row_j, row_u in zip(b.joints, used):
                    assert len(set(row_j[row_u])) == row_u.sum()
                np.testing.assert_allclose(b.dense(sk.n_joints).sum(axis=1), 1.0, atol=1e-12)


def test_smooth_with_one_joint_per_vertex_is_rigid(random_cases):
    for model, sk, grid in random_cases:
        for distance in ("euclidean", "volume"):
            for target in ("joints", "bones"):
                rigid = bind(model, sk, method=f"rigid-{distance}-{target}", grid=grid)
                for weighting in ("smooth", "shepard"):
                    one = bind(model, sk, method=f"{weighting}-{distance}-{target}",
                               joints_per_vertex=1, grid=grid)
                    np.testing.assert_array_equal(one.joints, rigid.joints)
                    np.testing.assert_array_equal(one.weights, rigid.weights)
        np.testing.assert_array_equal(
            bind(model, sk, method="smooth", joints_per_vertex=1).joints,
            bind(model, sk, method="rigid").joints,
        )


def test_rigid_is_the_nearest_joint(random_cases):
    for model, sk, _ in random_cases:
        b = bind(model, sk, method="rigid")
        d = np.linalg.norm(model.input_vertices[:, None] - sk.positions[None], axis=2)
        np.testing.assert_array_equal(b.joints[:, 0], d.argmin(axis=1))
        np.testing.assert_array_equal(b.weights, 1.0)


def three_joint_case(offsets):
    """A tetrahedron with vertex 0 at the origin and three joints at ``offsets`` from it."""
    vertices = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return forcerig.load((vertices, faces)), skeleton(offsets, [-1, 0, 0])


def test_paper_formula_by_hand():
    # Distances 1, 2, 3 from vertex 0: D = 6, S = 3, w_j = (D - d_j) / ((S - 1) D).
    model, sk = three_joint_case([[1, 0, 0], [0, 2, 0], [0, 0, -3]])
    b = bind(model, sk, method="smooth", joints_per_vertex=3)
    np.testing.assert_array_equal(b.joints[0], [0, 1, 2])
    np.testing.assert_allclose(b.weights[0], [5 / 12, 4 / 12, 3 / 12], rtol=1e-12)
    # S = 2: the two nearest, D = 3: w = 2/3, 1/3.
    b = bind(model, sk, method="smooth", joints_per_vertex=2)
    np.testing.assert_array_equal(b.joints[0], [0, 1])
    np.testing.assert_allclose(b.weights[0], [2 / 3, 1 / 3], rtol=1e-12)
    # Shepard, p = 2: 1, 1/4, 1/9, normalised (the weighting alone, without the diffusion).
    b = bind(model, sk, method="shepard-euclidean-joints", joints_per_vertex=3, power=2,
             diffusion=None)
    expected = np.array([1, 1 / 4, 1 / 9])
    np.testing.assert_allclose(b.weights[0], expected / expected.sum(), rtol=1e-12)


def test_vertex_exactly_on_a_joint():
    # d = 0, 2, 3: D = 5, w = 5/10, 3/10, 2/10 (the formula holds; nothing divides by zero).
    model, sk = three_joint_case([[0, 0, 0], [0, 2, 0], [0, 0, -3]])
    b = bind(model, sk, method="smooth", joints_per_vertex=3)
    np.testing.assert_allclose(b.weights[0], [0.5, 0.3, 0.2], rtol=1e-12)
    b = bind(model, sk, method="shepard-euclidean-joints", joints_per_vertex=3)
    np.testing.assert_allclose(b.weights[0], [1, 0, 0])
    # Every joint on the vertex: D = 0, equal weights.
    model, sk = three_joint_case([[0, 0, 0], [0, 0, 0], [0, 0, 0]])
    b = bind(model, sk, method="smooth", joints_per_vertex=3)
    np.testing.assert_allclose(b.weights[0], [1 / 3, 1 / 3, 1 / 3], rtol=1e-12)
    b = bind(model, sk, method="shepard-euclidean-joints", joints_per_vertex=3)
    np.testing.assert_allclose(b.weights[0], [1 / 3, 1 / 3, 1 / 3], rtol=1e-12)
    assert np.isfinite(b.weights).all()


@pytest.fixture(scope="module")
def u_shape():
    """Two legs joined by a bridge at the top: a thick left leg (x 0..3) whose joints are at its
    centre, and a thin right leg (x 3.3..4) 0.3 away, whose joints are closer to the left leg's
    inner side than the left leg's own joints are. ``inner_left``: the left leg's inner side, low down."""
    parts = [box([0, 0, 0], [3, 3.75, 1]), box([3.3, 0, 0], [4, 3.75, 1]),
             box([0, 3.5, 0], [4, 4, 1])]
    mesh = trimesh.util.concatenate(parts)
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    sk = skeleton(
        [[2.0, 3.75, 0.5], [1.5, 3.5, 0.5], [1.5, 0.3, 0.5], [3.65, 3.5, 0.5], [3.65, 0.3, 0.5]],
        [-1, 0, 1, 0, 3],
    )
    v = model.input_vertices
    inner_left = np.flatnonzero((np.abs(v[:, 0] - 3.0) < 1e-9) & (v[:, 1] < 1.5))
    return model, sk, voxelize(model, 1 / 64), inner_left


def test_volume_binding_keeps_each_leg_to_its_joints(u_shape):
    model, sk, grid, inner_left = u_shape
    assert len(inner_left) > 10
    right = {3, 4}  # the left leg may bind to its own joints 1, 2 and to the root 0 above
    straight = bind(model, sk, method="rigid-euclidean-joints", rigid_parts=None)
    wrong = np.isin(straight.joints[inner_left, 0], list(right))
    assert wrong.mean() > 0.5  # the straight line jumps the gap
    for target in ("joints", "bones"):
        inside = bind(model, sk, method=f"rigid-volume-{target}", grid=grid, rigid_parts=None)
        assert not np.isin(inside.joints[inner_left, 0], list(right)).any(), target
        smooth = bind(model, sk, method=f"shepard-volume-{target}", grid=grid, rigid_parts=None)
        on_right = smooth.dense(sk.n_joints)[inner_left][:, sorted(right)].sum(axis=1)
        assert on_right.max() < 0.01, target
        smooth_straight = bind(model, sk, method=f"shepard-euclidean-{target}", rigid_parts=None)
        on_right = smooth_straight.dense(sk.n_joints)[inner_left][:, sorted(right)].sum(axis=1)
        assert on_right.mean() > 0.3, target
        paper = bind(model, sk, method=f"smooth-volume-{target}", grid=grid, rigid_parts=None)
        on_right = paper.dense(sk.n_joints)[inner_left][:, sorted(right)].sum(axis=1)
        straight_paper = bind(model, sk, method=f"smooth-euclidean-{target}", rigid_parts=None)
        on_right_straight = straight_paper.dense(sk.n_joints)[inner_left][:, sorted(right)].sum(axis=1)
        assert on_right.mean() < 0.5 * on_right_straight.mean(), target
    # The grid is made at voxel_size when not given.
    made = bind(model, sk, method="rigid-volume-joints", voxel_size=1 / 64)
    np.testing.assert_array_equal(made.joints, bind(model, sk, method="rigid-volume-joints", grid=grid).joints)


@pytest.fixture(scope="module")
def arm():
    """A bar along x from 0 to 5 with a chain of joints at x = 0, 2, 4 (4 is a leaf)."""
    mesh = box([0, -0.25, -0.25], [5, 0.25, 0.25], size=0.2)
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    sk = skeleton([[0, 0, 0], [2, 0, 0], [4, 0, 0]], [-1, 0, 1])
    return model, sk, voxelize(model, 1 / 64)


def test_bone_targets_weight_the_bone_head(arm):
    model, sk, grid = arm
    x = model.input_vertices[:, 0]
    first = (x > 0.3) & (x < 1.7)  # along the middle of bone 0 -> 1
    second = (x > 2.3) & (x < 3.7)  # along bone 1 -> 2
    beyond = x > 4.2  # past the leaf: the leaf's frame carries it
    for distance in ("euclidean", "volume"):
        b = bind(model, sk, method=f"rigid-{distance}-bones", grid=grid)
        assert (b.joints[first, 0] == 0).all(), distance
        assert (b.joints[second, 0] == 1).all(), distance
        assert (b.joints[beyond, 0] == 2).all(), distance
        w = bind(model, sk, method=f"shepard-{distance}-bones", grid=grid).dense(3)
        assert (w[first, 0] > 0.9).all() and (w[second, 1] > 0.9).all(), distance
        assert (w[beyond, 2] > 0.5).all(), distance
        # Measured to joints instead, the half of a bone nearer its end goes to the end joint.
        j = bind(model, sk, method=f"rigid-{distance}-joints", grid=grid)
        assert (j.joints[first & (x > 1.2), 0] == 1).all(), distance


def test_forest_and_separate_part_without_joints():
    # Two bars far apart; joints only in the first, as two roots.
    a = box([0, 0, 0], [2, 0.5, 0.5])
    b = box([0, 3, 0], [2, 3.5, 0.5])
    mesh = trimesh.util.concatenate([a, b])
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    sk = skeleton([[0.5, 0.25, 0.25], [1.5, 0.25, 0.25]], [-1, -1])
    grid = voxelize(model, 1 / 64)
    other = model.input_vertices[:, 1] > 2.9
    for method in ("rigid-volume-joints", "shepard-volume-bones", "smooth-volume-joints"):
        vol = bind(model, sk, method=method, grid=grid, rigid_parts=None)
        straight = bind(model, sk, method=method.replace("volume", "euclidean"), rigid_parts=None)
        # The second bar reaches no joint through the volume: it falls back to straight lines.
        np.testing.assert_array_equal(vol.joints[other], straight.joints[other])
        np.testing.assert_allclose(vol.weights[other], straight.weights[other])
        np.testing.assert_allclose(vol.weights.sum(axis=1), 1.0)


def test_rigid_parts():
    # A bar with joints at x = 0, 2, 4 and a small separate box (a "plate") over the joint at
    # x = 2, half on each bone: skinned on its own it bends there; as a rigid part it does not.
    bar = box([0, -0.25, -0.25], [5, 0.25, 0.25], size=0.2)
    plate = box([1.6, 0.3, -0.2], [2.6, 0.5, 0.2], size=0.1)
    mesh = trimesh.util.concatenate([bar, plate])
    model = forcerig.load((np.array(mesh.vertices), np.array(mesh.faces)))
    sk = skeleton([[0, 0, 0], [2, 0, 0], [4, 0, 0]], [-1, 0, 1])
    on_plate = model.input_vertices[:, 1] > 0.29
    free = bind(model, sk, method="shepard-euclidean-bones", rigid_parts=None).dense(3)
    assert free[on_plate, 0].max() > 0.9 and free[on_plate, 1].max() > 0.9  # it bends
    rigid = bind(model, sk, method="shepard-euclidean-bones", rigid_parts=0.5).dense(3)
    # The plate's weight is mostly on joint 1 (0.6 of its length lies past x = 2): all on it.
    np.testing.assert_array_equal(rigid[on_plate, 1], 1.0)
    # The bar, the largest part, is never made rigid, and keeps its own weights.
    np.testing.assert_array_equal(rigid[~on_plate], free[~on_plate])
    # A share the plate does not reach leaves it skinned.
    strict = bind(model, sk, method="shepard-euclidean-bones", rigid_parts=0.95).dense(3)
    np.testing.assert_array_equal(strict, free)
    # "auto": on for forcerig's bindings, off for the paper's (named rigid and smooth).
    np.testing.assert_array_equal(bind(model, sk, method="shepard-euclidean-bones").dense(3), rigid)
    for paper in ("rigid", "smooth"):
        np.testing.assert_array_equal(
            bind(model, sk, method=paper).weights,
            bind(model, sk, method=paper, rigid_parts=None).weights,
        )
    forced = bind(model, sk, method="smooth", rigid_parts=0.01).dense(3)
    assert not np.array_equal(forced, bind(model, sk, method="smooth").dense(3))
    # One part only: nothing changes.
    single = forcerig.load((np.array(bar.vertices), np.array(bar.faces)))
    np.testing.assert_array_equal(
        bind(single, sk, method="shepard-euclidean-bones", rigid_parts=0.01).weights,
        bind(single, sk, method="shepard-euclidean-bones", rigid_parts=None).weights,
    )


def test_input_order_and_duplicates():
    mesh = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.array(mesh.vertices), np.array(mesh.faces)
    # Split every face's corners (a flat-shaded export): 3 vertices per face.
    v_split, f_split = v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    model = forcerig.load((v_split, f_split))
    sk = skeleton([[0, 0, 0.5], [0, 0, -0.5], [0.5, 0, 0]], [-1, 0, 0])
    b = bind(model, sk)
    assert len(b.joints) == len(v_split)
    key = np.unique(v_split.round(9), axis=0, return_inverse=True)[1].ravel()
    for group in np.unique(key)[:50]:
        rows = np.flatnonzero(key == group)
        assert (b.joints[rows] == b.joints[rows[0]]).all()
        assert (b.weights[rows] == b.weights[rows[0]]).all()


def test_inputs_not_modified_and_deterministic(random_cases, u_shape):
    model, sk, grid, _ = u_shape
    for m, s, g in [(model, sk, grid)] + random_cases[:2]:
        before = [a.copy() for a in (s.positions, s.parents, m.input_vertices, m.vertices, g.interior)]
        for method, diffusion in ((DEFAULT_BINDING, "auto"), ("smooth", "auto"),
                                  ("rigid-volume-joints", "auto"), ("rigid-volume-bones", 1.0)):
            one = bind(m, s, method=method, grid=g, diffusion=diffusion)
            two = bind(m, s, method=method, grid=g, diffusion=diffusion)
            np.testing.assert_array_equal(one.joints, two.joints)
            np.testing.assert_array_equal(one.weights, two.weights)
        after = (s.positions, s.parents, m.input_vertices, m.vertices, g.interior)
        for x, y in zip(before, after):
            np.testing.assert_array_equal(x, y)


def test_single_joint():
    model, _ = three_joint_case([[1, 0, 0], [0, 2, 0], [0, 0, -3]])
    for method in BINDINGS:
        b = bind(model, skeleton([[1, 1, 1]], [-1]), method=method, voxel_size=1 / 16)
        assert b.joints.shape == (4, 1)
        np.testing.assert_array_equal(b.joints, 0)
        np.testing.assert_array_equal(b.weights, 1.0)


def test_default_and_names():
    assert DEFAULT_BINDING in BINDINGS
    assert set(ALIASES) <= set(BINDINGS)
    model, sk = three_joint_case([[1, 0, 0], [0, 2, 0], [0, 0, -3]])
    assert bind(model, sk, voxel_size=1 / 16).method == DEFAULT_BINDING


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"method": "soft"}, "unknown binding 'soft'"),
        ({"method": "smooth-volume"}, "unknown binding 'smooth-volume'"),
        ({"joints_per_vertex": 0}, "joints_per_vertex must be a positive integer, got 0"),
        ({"joints_per_vertex": 2.5}, "got 2.5"),
        ({"power": -1.0}, "power must be a positive number, got -1.0"),
        ({"power": float("nan")}, "got nan"),
        ({"rigid_parts": 1.5}, "rigid_parts must be None, 'auto' or a share in \\(0, 1\\], got 1.5"),
        ({"rigid_parts": 0}, "got 0"),
        ({"rigid_parts": "yes"}, "got 'yes'"),
        ({"diffusion": 0.0}, "diffusion must be None, 'auto' or a positive number, got 0.0"),
        ({"diffusion": float("inf")}, "got inf"),
        ({"diffusion": True}, "got True"),
        ({"method": "rigid-volume-joints", "voxel_size": 2.0}, "voxel_size must be in"),
    ],
)
def test_bad_options(kwargs, message):
    model, sk = three_joint_case([[1, 0, 0], [0, 2, 0], [0, 0, -3]])
    with pytest.raises(OptionError, match=message):
        bind(model, sk, **kwargs)


def test_grid_and_other_voxel_size(u_shape):
    model, sk, grid, _ = u_shape
    with pytest.raises(OptionError, match="differs from the grid"):
        bind(model, sk, method="rigid-volume-joints", grid=grid, voxel_size=1 / 32)


def test_bad_skeletons():
    model, _ = three_joint_case([[1, 0, 0], [0, 2, 0], [0, 0, -3]])
    with pytest.raises(InputError, match="shape"):
        bind(model, skeleton(np.zeros((0, 3)), []))
    with pytest.raises(InputError, match="cycle"):
        bind(model, skeleton([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [-1, 2, 1]))
    with pytest.raises(InputError, match="NaN"):
        bind(model, skeleton([[0, 0, np.nan]], [-1]))
    with pytest.raises(InputError, match="parent 5"):
        bind(model, skeleton([[0, 0, 0], [1, 0, 0]], [-1, 5]))


# -- kernels against the references they replace -------------------------------------------------

def _grid_and_points(seed=0):
    from forcerig.io.model import load

    model = load(trimesh.creation.torus(major_radius=1.0, minor_radius=0.35))
    grid = voxelize(model, 1 / 24)
    rng = np.random.default_rng(seed)
    points = rng.random((4000, 3))  # many far from the interior: left to the tree
    # Points on voxel faces and edges tie between centres; the surface's own vertices.
    on_faces = grid.origin + np.round(rng.random((500, 3)) * 48) / 2 * grid.voxel_size
    return model, grid, np.concatenate([points, on_faces, model.vertices])


def test_nearest_centres_are_the_trees_to_the_bit():
    from scipy.spatial import cKDTree

    from forcerig.binding.bone_distance import _nearest_by_shells, _nearest_centres

    model, grid, points = _grid_and_points()
    node_of = np.full(grid.shape, -1, dtype=np.int64)
    node_of[tuple(grid.voxels.T)] = np.arange(grid.n_interior)
    tree = cKDTree(grid.centers)
    gap, voxel = _nearest_centres(points, grid, node_of, lambda: tree)
    ref_gap, ref_voxel = tree.query(points)
    np.testing.assert_array_equal(gap, ref_gap)
    np.testing.assert_array_equal(voxel, ref_voxel)
    # The shells decide most points themselves and leave ties and far points to the tree.
    _, own = _nearest_by_shells(points, grid.origin, grid.voxel_size, node_of, grid.centers, 3)
    assert (own[-len(model.vertices):] >= 0).mean() > 0.9
    assert (own < 0).any()


def test_owner_distances_of_chosen_joints_match_the_full_table():
    from forcerig.binding.bone_distance import _owner_distances, _owner_distances_of

    rng = np.random.default_rng(0)
    points = rng.random((300, 3))
    a = rng.random((25, 3))
    b = np.where(rng.random((25, 1)) < 0.3, a, a + 0.2 * rng.random((25, 3)))  # some points
    owner = rng.integers(0, 10, 25)
    owner[:10] = np.arange(10)  # every joint owns a segment
    index = rng.integers(0, 10, (300, 5))
    full = _owner_distances(points, a, b, owner, 10)
    np.testing.assert_array_equal(_owner_distances_of(points, a, b, owner, 10, index),
                                  np.take_along_axis(full, index, axis=1))
    # and the full table is the least rooted distance over each joint's segments.
    ref = np.full((300, 10), np.inf)
    for t in range(25):
        ab = b[t] - a[t]
        length2 = ab @ ab
        u = ((points - a[t]) @ ab) / length2 if length2 > 0 else np.zeros(300)
        closest = np.where((u <= 0)[:, None], a[t], np.where((u >= 1)[:, None], b[t],
                                                              a[t] + u[:, None] * ab))
        ref[:, owner[t]] = np.minimum(ref[:, owner[t]],
                                      np.linalg.norm(points - closest, axis=1))
    np.testing.assert_allclose(full, ref, rtol=1e-12, atol=1e-15)


def test_volume_search_is_the_same_with_either_table_width():
    from forcerig.binding.bone_distance import _k_nearest_sources, _tentative_dtype, _tentative_table

    _, grid, _ = _grid_and_points()
    n = grid.n_interior
    node_of = np.full(grid.shape, -1, dtype=np.int64)
    node_of[tuple(grid.voxels.T)] = np.arange(n)
    rng = np.random.default_rng(0)
    seed_node = rng.integers(0, n, 40)
    seed_source = rng.integers(0, 6, 40)
    seed_units = rng.integers(0, 64, 40)
    table = _tentative_table(6, n, seed_units)
    assert table.dtype == np.int32 and table.shape == (6, n)
    wide = np.full((6, n), np.iinfo(np.int64).max)
    args = (node_of, grid.voxels.astype(np.int64), seed_node, seed_source, seed_units, 6, 3)
    for got, ref in zip(_k_nearest_sources(*args, table), _k_nearest_sources(*args, wide)):
        np.testing.assert_array_equal(got, ref)
    assert _tentative_dtype(2**25, seed_units) == np.int64  # 2**25 steps of 111 units


def test_rerank_is_lexsort_row_by_row():
    from forcerig.binding.bone_distance import _rerank

    rng = np.random.default_rng(0)
    dist = np.round(rng.random((2000, 5)) * 4) / 4  # many ties
    dist[rng.random((2000, 5)) < 0.1] = np.inf
    key = rng.integers(0, 4, (2000, 5))  # ties on the key too: then position decides
    index = rng.integers(-1, 9, (2000, 5))
    order = np.lexsort((key, dist))
    got_index, got_dist = _rerank(index, dist, key, 3)
    np.testing.assert_array_equal(got_index, np.take_along_axis(index, order, axis=1)[:, :3])
    np.testing.assert_array_equal(got_dist, np.take_along_axis(dist, order, axis=1)[:, :3])


def _k_nearest_sources_reference(node_of, voxels, seed_node, seed_source, seed_units, k):
    """The volume search in plain Python, as first written (each bucket a list, first in,
    first out). Returns the kernel's two arrays and the most entries any bucket held."""
    from forcerig.binding.bone_distance import _STEP_UNITS

    n = len(voxels)
    shape = node_of.shape
    steps = [(di, dj, dk, int(_STEP_UNITS[di * di + dj * dj + dk * dk]))
             for di in (-1, 0, 1) for dj in (-1, 0, 1) for dk in (-1, 0, 1)
             if (di, dj, dk) != (0, 0, 0)]
    best = {}
    for v, s, length in zip(seed_node.tolist(), seed_source.tolist(), seed_units.tolist()):
        best[s, v] = min(best.get((s, v), length), length)
    buckets = {}
    for v, s, length in zip(seed_node.tolist(), seed_source.tolist(), seed_units.tolist()):
        if best[s, v] == length and (s, v, length) not in buckets.setdefault(length, []):
            buckets[length].append((s, v, length))
    near_src = np.full((n, k), -1, dtype=np.int64)
    near_len = np.full((n, k), -1, dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    settled = set()
    most = 0
    d = 0
    while any(buckets.values()) and (count < k).any():
        entries = buckets.pop(d, [])
        most = max(most, len(entries))
        for s, v, length in entries:
            if (s, v) in settled or best[s, v] != length or count[v] >= k:
                continue
            near_src[v, count[v]] = s
            near_len[v, count[v]] = d
            count[v] += 1
            settled.add((s, v))
            i, j, l = voxels[v]
            for di, dj, dk, step in steps:
                ii, jj, ll = i + di, j + dj, l + dk
                if not (0 <= ii < shape[0] and 0 <= jj < shape[1] and 0 <= ll < shape[2]):
                    continue
                u = int(node_of[ii, jj, ll])
                if u < 0 or count[u] >= k or (s, u) in settled:
                    continue
                if d + step < best.get((s, u), np.inf):
                    best[s, u] = d + step
                    buckets.setdefault(d + step, []).append((s, u, d + step))
            if (count >= k).all():
                break
        d += 1
    return near_src, near_len, most


def test_volume_search_matches_a_plain_reference_through_bucket_regrowth():
    from forcerig.binding.bone_distance import _k_nearest_sources, _tentative_table

    rng = np.random.default_rng(0)
    inside = rng.random((16, 15, 14)) < 0.85
    voxels = np.argwhere(inside).astype(np.int64)
    n = len(voxels)
    node_of = np.full(inside.shape, -1, dtype=np.int64)
    node_of[tuple(voxels.T)] = np.arange(n)
    seed_node = rng.integers(0, n, 80)
    seed_source = rng.integers(0, 12, 80)
    seed_units = rng.integers(0, 100, 80)
    ref_src, ref_len, most = _k_nearest_sources_reference(
        node_of, voxels, seed_node, seed_source, seed_units, 4)
    assert most > 64  # some bucket outgrew the kernel's first capacity: it was regrown
    got_src, got_len = _k_nearest_sources(node_of, voxels, seed_node, seed_source, seed_units,
                                          12, 4, _tentative_table(12, n, seed_units))
    np.testing.assert_array_equal(got_src, ref_src)
    np.testing.assert_array_equal(got_len, ref_len)
