"""Multi-resolution voxelisation (paper §5, ``forcerig.voxels.refine``): thin parts the base grid
misses get curves and joints from finer local grids."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

import forcerig
from forcerig.core.errors import OptionError
from forcerig.voxels.refine import check_max_refinement, uncovered_vertices
from forcerig.voxels.voxelize import DEFAULT_VOXEL_SIZE, ThinPartWarning

H = DEFAULT_VOXEL_SIZE


def _box(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    box = trimesh.creation.box(extents=hi - lo)
    box.apply_translation((lo + hi) / 2)
    return box


def _rod(a, b, side):
    """A closed square rod of the given side from ``a`` to ``b``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    z = (b - a) / np.linalg.norm(b - a)
    x = np.cross(z, [0.3, 0.5, 0.8])
    x /= np.linalg.norm(x)
    transform = np.eye(4)
    transform[:3, 0], transform[:3, 1], transform[:3, 2] = x, np.cross(z, x), z
    transform[:3, 3] = (a + b) / 2
    return trimesh.creation.box(extents=[side, side, np.linalg.norm(b - a)], transform=transform)


def _rig(mesh, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = forcerig.rig((mesh.vertices, mesh.faces), **options)
    return result, [w for w in caught if issubclass(w.category, ThinPartWarning)]


def _leaves(skeleton):
    degree = np.bincount(skeleton.edges.ravel(), minlength=skeleton.n_joints)
    return np.flatnonzero(degree == 1)


@pytest.fixture(scope="module")
def hand():
    # The model spans exactly the unit cube's longest side (y from 0 to 1), so a base voxel is
    # H long in the model's own units; each finger is half a voxel thick.
    thickness = 0.5 * H
    palm = _box([0.0, 0.0, 0.0], [0.5, 0.45, 0.12])
    xs = (0.05, 0.15, 0.25, 0.35, 0.45)
    fingers = [_box([x - thickness / 2, 0.40, 0.06 - thickness / 2],
                    [x + thickness / 2, 1.0, 0.06 + thickness / 2]) for x in xs]
    tips = np.array([[x, 1.0, 0.06] for x in xs])
    return trimesh.util.concatenate([palm] + fingers), tips


def test_hand_with_fingers_half_a_voxel_thick_gets_five_finger_chains(hand):
    mesh, tips = hand
    before, _ = _rig(mesh, max_refinement=1, allow_single_joint=True)  # the palm alone
    # The base grid holds no voxel in a finger: nothing reaches a tip.
    assert np.linalg.norm(before.skeleton.positions[:, None] - tips, axis=2).min() > 0.3
    result, caught = _rig(mesh)
    skeleton = result.skeleton
    assert not caught  # every finger got a curve
    assert len(result.field.refined) == 5
    leaves = _leaves(skeleton)
    gap = np.linalg.norm(skeleton.positions[leaves][:, None] - tips[None], axis=2)
    # One leaf joint near each finger tip (within two base voxels), a different one each.
    nearest = gap.argmin(axis=0)
    assert (gap.min(axis=0) < 2 * H).all()
    assert len(set(nearest.tolist())) == 5
    # Each finger's chain runs from its tip into the palm: the tip's path to the root passes
    # a joint in the palm, and every joint off the palm lies on a finger.
    for leaf in leaves[nearest]:
        joint, path = int(leaf), []
        while joint >= 0:
            path.append(joint)
            joint = int(skeleton.parents[joint])
        assert (skeleton.positions[path, 1] < 0.45).any()
    off_palm = skeleton.positions[:, 1] > 0.45 + H
    x = skeleton.positions[off_palm, 0]
    assert (np.abs(x[:, None] - np.array([0.05, 0.15, 0.25, 0.35, 0.45])).min(axis=1)
            < H).all()


def test_finger_vertices_are_bound_to_their_own_fingers_joints(hand):
    mesh, tips = hand
    # Vertices every 0.02 along the fingers, so that the binding of a finger's length is seen.
    vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, 0.02)
    result, _ = _rig(trimesh.Trimesh(vertices, faces, process=False))
    skeleton, binding = result.skeleton, result.binding
    xs = tips[:, 0]

    def finger_of(points, start):
        beyond = points[:, 1] > start
        return np.where(beyond, np.abs(points[:, None, 0] - xs).argmin(axis=1), -1)

    joint_finger = finger_of(skeleton.positions, 0.45 + H)  # past the palm's edge
    assert (np.bincount(joint_finger[joint_finger >= 0], minlength=5) > 0).all()
    # Vertices past the fingers' first joints (the knuckles, within a voxel of the palm's
    # edge), where the finger bends.
    vertex_finger = finger_of(vertices, 0.45 + 3 * H)
    on_finger = np.flatnonzero(vertex_finger >= 0)
    assert len(on_finger) > 100
    rows = binding.joints[on_finger]
    own = joint_finger[rows] == vertex_finger[on_finger, None]
    top = binding.weights[on_finger].argmax(axis=1)
    # The heaviest joint of every finger vertex is on its own finger, and so is most weight.
    assert own[np.arange(len(on_finger)), top].all()
    assert ((own * binding.weights[on_finger]).sum(axis=1) > 0.5).all()


def test_spider_with_legs_a_voxel_thick_gets_eight_legs():
    body = _box([0.36, 0.36, 0.25], [0.64, 0.64, 0.40])
    legs, tips = [], []
    for y in (0.39, 0.46, 0.54, 0.61):
        for side in (-1, 1):
            a = [0.5 + side * 0.1, y, 0.32]
            b = [0.5 + side * 0.5, y + 0.25 * (y - 0.5), 0.0]
            legs.append(_rod(a, b, 0.7 * H))  # a voxel thick across its diagonal
            tips.append(b)
    tips = np.array(tips)
    mesh = trimesh.util.concatenate([body] + legs)
    before, _ = _rig(mesh, max_refinement=1)
    miss = np.linalg.norm(before.skeleton.positions[:, None] - tips, axis=2).min(axis=0)
    assert (miss > 4 * H).sum() >= 2  # the base grid loses some legs' ends
    result, _ = _rig(mesh)
    skeleton = result.skeleton
    leaves = _leaves(skeleton)
    gap = np.linalg.norm(skeleton.positions[leaves][:, None] - tips[None], axis=2)
    assert (gap.min(axis=0) < 2 * H).all()
    assert len(set(gap.argmin(axis=0).tolist())) == 8
    assert len(result.field.refined) >= 1


def test_model_resolved_at_the_base_size_rigs_bit_for_bit_as_before():
    # Two capsules (a body and a detached arm), each many voxels thick.
    body = trimesh.creation.capsule(height=0.6, radius=0.15, count=[16, 16])
    arm = trimesh.creation.capsule(height=0.4, radius=0.06, count=[12, 12])
    arm.apply_translation([0.35, 0.0, 0.1])
    mesh = trimesh.util.concatenate([body, arm])
    old, _ = _rig(mesh, max_refinement=1)
    new, caught = _rig(mesh)
    assert new.field.refined == ()
    assert not caught
    for a, b in ((old.skeleton.positions, new.skeleton.positions),
                 (old.skeleton.parents, new.skeleton.parents),
                 (old.skeleton.edges, new.skeleton.edges),
                 (old.skeleton.surface_distance, new.skeleton.surface_distance),
                 (old.skeleton.force, new.skeleton.force),
                 (old.binding.joints, new.binding.joints),
                 (old.binding.weights, new.binding.weights),
                 (old.field.magnitude, new.field.magnitude)):
        assert np.array_equal(a, b)


def test_small_separate_parts_are_named_by_size_and_position_in_the_warning():
    body = trimesh.creation.capsule(height=0.6, radius=0.15, count=[16, 16])
    # A button a tenth of a voxel thick and 0.5% of the model across, off the body.
    button = _box([0.2, 0.0, 0.0], [0.2 + 0.004, 0.004, 0.0015])
    result, caught = _rig(trimesh.util.concatenate([body, button]))
    assert result.field.refined == ()
    assert len(caught) == 1
    message = str(caught[0].message)
    assert "1 small part" in message and "moves with the nearest joint" in message
    assert "(0.202, 0.002, 0.00075)" in message


def test_uncovered_vertices_is_the_distance_test():
    rng = np.random.default_rng(0)
    interior = rng.random((6, 7, 8)) < 0.05
    origin = np.array([0.1, -0.2, 0.3])
    h = 0.05
    points = origin + rng.random((200, 3)) * np.array([6, 7, 8]) * h
    centres = origin + (np.argwhere(interior) + 0.5) * h
    distance = np.linalg.norm(points[:, None] - centres[None], axis=2).min(axis=1)
    expected = distance > 2.5 * h
    assert np.array_equal(uncovered_vertices(points, origin, h, interior), expected)


@pytest.mark.parametrize("value", [0, 3, 32, 2.0, True, "8"])
def test_max_refinement_must_be_a_power_of_two_up_to_16(value):
    with pytest.raises(OptionError, match="max_refinement"):
        check_max_refinement(value)


def test_the_paper_method_keeps_one_voxel_size_unless_asked():
    from forcerig.pipeline import make_options

    assert make_options().max_refinement == 8
    assert make_options(method="paper").max_refinement == 1
    assert make_options(method="paper", max_refinement=4).max_refinement == 4


def test_morphology_helpers_are_ndimages_dilation_and_erosion():
    from scipy import ndimage

    from forcerig.voxels.refine import _core, _grow, _labels_near

    rng = np.random.default_rng(0)
    for shape in [(1, 4, 5), (2, 2, 2), (9, 7, 11)]:
        for share in (0.05, 0.4, 0.9):
            mask = rng.random(shape) < share
            for radius in (1, 2, 3):
                cube = np.ones((2 * radius + 1,) * 3, dtype=bool)
                assert np.array_equal(_grow(mask, radius), ndimage.binary_dilation(mask, cube))
            cross = ndimage.generate_binary_structure(3, 1)
            assert np.array_equal(_core(mask), ndimage.binary_erosion(mask, cross))
            labels, n = ndimage.label(mask, structure=np.ones((3, 3, 3), bool))
            cells = np.argwhere(rng.random(shape) < 0.05)
            near = np.zeros(shape, dtype=bool)
            near[tuple(cells.T)] = True
            expected = np.zeros(n + 1, dtype=bool)
            expected[np.unique(labels[_grow(near, 3) & mask])] = True
            expected[0] = False
            assert np.array_equal(_labels_near(labels, cells.astype(np.int64), 3, n), expected)
