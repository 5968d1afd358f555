"""Posing: forward kinematics and linear blend skinning (paper §3.4), on hand-built rigs."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import forcerig
from forcerig.core.errors import OptionError
from forcerig.pipeline import Rig
from forcerig.motion.posing import (
    axis_angle_matrices,
    axis_angle_matrix,
    forward_kinematics,
    joint_transforms,
    parse_rotation,
    pose,
    posed_joints,
    skin,
)
from forcerig.skeleton import Skeleton
from forcerig.binding.skinning import Binding


@functools.lru_cache(maxsize=None)
def cylinder_model():
    """A closed cylinder along z from -1 to 1, radius 0.2, with rings of vertices along it.

    Cached: a Model is immutable (read-only arrays), so tests may share one.
    """
    mesh = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=12)
    mesh = mesh.subdivide_to_size(0.25)
    return forcerig.load(mesh, source="cylinder")


def _skeleton(positions, parents, names=None):
    positions = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    n = len(parents)
    names = names or ("root",) + tuple(f"joint_{k:02d}" for k in range(1, n))
    bones = np.stack([parents[1:], np.arange(1, n)], axis=1)
    return Skeleton(
        positions=positions,
        parents=parents,
        names=tuple(names),
        surface_distance=np.full(n, 0.2),
        force=np.linspace(1.0, 2.0, n),
        edges=np.sort(bones, axis=1),
    )


def _axis_weights(z, joint_z, slots=3):
    """Piecewise-linear weights between the two joints nearest along z (unused slots: 0, 0)."""
    order = np.argsort(joint_z, kind="stable")
    zs = np.asarray(joint_z)[order]
    t = np.clip(z, zs[0], zs[-1])
    lo = np.clip(np.searchsorted(zs, t, side="right") - 1, 0, len(zs) - 2)
    f = (t - zs[lo]) / (zs[lo + 1] - zs[lo])
    joints = np.zeros((len(z), slots), dtype=np.int64)
    weights = np.zeros((len(z), slots))
    joints[:, 0], weights[:, 0] = order[lo], 1.0 - f
    joints[:, 1], weights[:, 1] = order[lo + 1], f
    # A slot with zero weight holds joint 0, as Binding documents.
    joints[weights == 0] = 0
    return Binding(joints=joints, weights=weights, method="test-axis")


def chain_rig():
    """Cylinder with a 3-joint chain root (z=-1) -> joint_01 (z=0) -> joint_02 (z=1)."""
    model = cylinder_model()
    skeleton = _skeleton([[0, 0, -1.0], [0, 0, 0.0], [0, 0, 1.0]], [-1, 0, 1])
    binding = _axis_weights(model.input_vertices[:, 2], skeleton.positions[:, 2])
    return Rig(model=model, skeleton=skeleton, binding=binding)


def branch_rig():
    """Cylinder with a root in the middle and two chains, one down and one up (5 joints)."""
    model = cylinder_model()
    skeleton = _skeleton(
        [[0, 0, 0.0], [0, 0, -0.5], [0, 0, 0.5], [0, 0, -1.0], [0, 0, 1.0]],
        [-1, 0, 0, 1, 2],
        names=("root", "down_1", "up_1", "down_2", "up_2"),
    )
    binding = _axis_weights(model.input_vertices[:, 2], skeleton.positions[:, 2])
    return Rig(model=model, skeleton=skeleton, binding=binding)


@pytest.mark.parametrize("make", [chain_rig, branch_rig])
def test_weights_nonnegative_and_sum_to_one(make):
    rig = make()
    weights = rig.binding.weights
    assert weights.shape == rig.binding.joints.shape == (len(rig.model.input_vertices), 3)
    assert (weights >= 0).all()
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    dense = rig.binding.dense(rig.skeleton.n_joints)
    np.testing.assert_allclose(dense.sum(axis=1), 1.0, atol=1e-12)


def test_identity_gives_bind_pose_exactly():
    rig = chain_rig()
    bind = rig.model.input_vertices
    np.testing.assert_array_equal(pose(rig), bind)
    np.testing.assert_array_equal(pose(rig, {}), bind)
    identity = {"root": np.eye(3), 1: Rotation.identity(), "joint_02": np.eye(3)}
    np.testing.assert_array_equal(pose(rig, identity), bind)
    np.testing.assert_array_equal(joint_transforms(rig.skeleton, identity), np.tile(np.eye(4), (3, 1, 1)))


def test_rotating_the_root_moves_the_mesh_rigidly():
    rig = branch_rig()
    rotation = Rotation.from_rotvec([0.3, -0.7, 0.4])
    centre = rig.skeleton.positions[0]
    bind = rig.model.input_vertices
    posed = pose(rig, {"root": rotation})
    expected = (bind - centre) @ rotation.as_matrix().T + centre
    np.testing.assert_allclose(posed, expected, atol=1e-12)
    # All pairwise distances are kept (a rigid motion), and the mesh did move.
    sample = np.arange(0, len(bind), 7)
    d_bind = np.linalg.norm(bind[sample, None] - bind[None, sample], axis=-1)
    d_posed = np.linalg.norm(posed[sample, None] - posed[None, sample], axis=-1)
    np.testing.assert_allclose(d_posed, d_bind, atol=1e-12)
    assert np.abs(posed - bind).max() > 0.3
    # Every joint moves with the same rigid motion.
    transforms = joint_transforms(rig.skeleton, {"root": rotation})
    np.testing.assert_allclose(transforms, np.broadcast_to(transforms[0], transforms.shape), atol=1e-15)


@pytest.mark.parametrize("joint", ["up_1", "down_1", "up_2"])
def test_rotating_one_joint_moves_only_its_subtree(joint):
    rig = branch_rig()
    skeleton = rig.skeleton
    j = skeleton.names.index(joint)
    subtree = {j}
    for child in range(skeleton.n_joints):  # parents come before children
        if skeleton.parents[child] in subtree:
            subtree.add(child)
    dense = rig.binding.dense(skeleton.n_joints)
    influenced = dense[:, sorted(subtree)].sum(axis=1) > 0
    assert influenced.any() and (~influenced).any()

    rotation = axis_angle_matrix([1.0, 0.0, 0.0], 40.0)
    bind = rig.model.input_vertices
    posed = pose(rig, {joint: rotation})
    moved = np.linalg.norm(posed - bind, axis=1)
    # Vertices with no weight on the joint or its descendants stay exactly where they were.
    np.testing.assert_array_equal(posed[~influenced], bind[~influenced])
    # Those bound to it move, unless they sit on the rotation axis through the joint.
    offset = bind[influenced] - skeleton.positions[j]
    off_axis = np.linalg.norm(offset[:, 1:], axis=1) > 1e-9
    assert (moved[influenced][off_axis] > 1e-9).all()
    # A vertex bound fully to the subtree turns rigidly about the joint.
    full = np.isclose(dense[:, sorted(subtree)].sum(axis=1), 1.0)
    expected = (bind[full] - skeleton.positions[j]) @ rotation.T + skeleton.positions[j]
    np.testing.assert_allclose(posed[full], expected, atol=1e-12)


def test_rotations_compose_down_the_hierarchy():
    rig = chain_rig()
    p = rig.skeleton.positions
    r1 = axis_angle_matrix([1, 0, 0], 30.0)
    r2 = axis_angle_matrix([0, 1, 0], -50.0)
    transforms = joint_transforms(rig.skeleton, {"joint_01": r1, "joint_02": r2})
    point = np.array([0.1, 0.05, 0.9])  # carried by joint_02
    expected = r1 @ (r2 @ (point - p[2]) + p[2] - p[1]) + p[1]
    np.testing.assert_allclose(transforms[2, :3, :3] @ point + transforms[2, :3, 3], expected, atol=1e-14)
    joints = posed_joints(rig.skeleton, {"joint_01": axis_angle_matrix([1, 0, 0], 90.0)})
    np.testing.assert_allclose(joints[:2], p[:2], atol=1e-15)
    np.testing.assert_allclose(joints[2], [0.0, -1.0, 0.0], atol=1e-12)


def test_forward_kinematics_takes_joints_in_any_order_and_several_roots():
    # A chain along x listed child first, and a second root: turning joints 1 and 2 by 90
    # degrees about z each carries joint 2 to (0, 1, 0) and the tip, joint 0, to (-1, 1, 0),
    # turned by 180 degrees.
    positions = [[2, 0, 0], [0, 0, 0], [1, 0, 0], [5, 5, 5]]
    parents = [2, -1, 1, -1]
    quarter = axis_angle_matrix([0, 0, 1], 90.0)
    rotations = np.stack([np.eye(3), quarter, quarter, quarter])
    transforms = forward_kinematics(positions, parents, rotations)
    posed = np.einsum("jab,jb->ja", transforms[:, :3, :3], positions) + transforms[:, :3, 3]
    np.testing.assert_allclose(posed, [[-1, 1, 0], [0, 0, 0], [0, 1, 0], [5, 5, 5]], atol=1e-12)
    np.testing.assert_allclose(transforms[0, :3, :3], axis_angle_matrix([0, 0, 1], 180.0),
                               atol=1e-12)
    with pytest.raises(ValueError, match="cycle"):
        forward_kinematics(positions, [2, -1, 0, -1], rotations)


def test_axis_angle_matrices_turn_each_axis_by_its_angle():
    axes = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    r = axis_angle_matrices(axes, [90.0, 180.0, 120.0])
    np.testing.assert_allclose(r[0] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(r[1] @ [0, 1, 0], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(r[2] @ [1, 0, 0], [0, 1, 0], atol=1e-15)  # x -> y -> z -> x
    np.testing.assert_allclose(r[2] @ axes[2], axes[2], atol=1e-15)


def test_skin_blends_transforms_linearly():
    # T_i = sum_j w_j t_j (paper §3.4) on two hand-made transforms.
    vertices = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [-1.0, 0.5, 2.0]])
    t = np.tile(np.eye(4), (2, 1, 1))
    t[1, :3, :3] = axis_angle_matrix([0, 0, 1], 90.0)
    t[1, :3, 3] = [1.0, 0.0, 0.0]
    binding = Binding(
        joints=np.array([[0, 1], [1, 0], [1, 0]]),
        weights=np.array([[0.25, 0.75], [1.0, 0.0], [0.5, 0.5]]),
        method="test",
    )
    out = skin(vertices, binding, t)
    for i, v in enumerate(vertices):
        blend = sum(w * t[j] for j, w in zip(binding.joints[i], binding.weights[i]))
        np.testing.assert_allclose(out[i], (blend @ np.append(v, 1.0))[:3], atol=1e-15)


def test_inputs_are_not_modified():
    rig = chain_rig()
    bind = rig.model.input_vertices.copy()
    weights = rig.binding.weights.copy()
    rotation = axis_angle_matrix([0, 1, 0], 20.0)
    kept = rotation.copy()
    rotations = {"joint_01": rotation}
    pose(rig, rotations)
    np.testing.assert_array_equal(rig.model.input_vertices, bind)
    np.testing.assert_array_equal(rig.binding.weights, weights)
    np.testing.assert_array_equal(rotations["joint_01"], kept)
    assert list(rotations) == ["joint_01"]


def test_pose_rejects_bad_rotations():
    rig = chain_rig()
    with pytest.raises(OptionError, match="no joint named 'elbow'"):
        pose(rig, {"elbow": np.eye(3)})
    with pytest.raises(OptionError, match="no joint 7"):
        pose(rig, {7: np.eye(3)})
    with pytest.raises(OptionError, match="not a rotation"):
        pose(rig, {"root": 2 * np.eye(3)})
    with pytest.raises(OptionError, match="not a rotation"):
        pose(rig, {"root": np.diag([1.0, 1.0, -1.0])})
    with pytest.raises(OptionError, match="3x3"):
        pose(rig, {"root": np.eye(4)})
    with pytest.raises(OptionError, match="given twice"):
        pose(rig, {"root": np.eye(3), 0: np.eye(3)})


@pytest.mark.parametrize(
    "text, name, axis, degrees",
    [
        ("joint_01=x:30", "joint_01", [1, 0, 0], 30.0),
        ("root=-y:45.5", "root", [0, -1, 0], 45.5),
        ("up_2=Z:-90", "up_2", [0, 0, 1], -90.0),
        ("knee=0,1,1:1e1", "knee", [0, 1, 1], 10.0),
        (" hip = 1, 0, 0 : 15 ", "hip", [1, 0, 0], 15.0),
    ],
)
def test_parse_rotation(text, name, axis, degrees):
    got_name, matrix = parse_rotation(text)
    assert got_name == name
    expected = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis) / np.linalg.norm(axis))
    np.testing.assert_allclose(matrix, expected.as_matrix(), atol=1e-14)


@pytest.mark.parametrize(
    "text, reason",
    [
        ("joint_01", "JOINT=AXIS:DEGREES"),
        ("joint_01=x", "JOINT=AXIS:DEGREES"),
        ("=x:30", "JOINT=AXIS:DEGREES"),
        ("joint_01=w:30", "axis 'w'"),
        ("joint_01=1,0:30", "axis '1,0'"),
        ("joint_01=0,0,0:30", "is zero"),
        ("joint_01=x:thirty", "not a number"),
        ("joint_01=x:1e999", "too large"),
    ],
)
def test_parse_rotation_errors_quote_the_text(text, reason):
    with pytest.raises(OptionError) as caught:
        parse_rotation(text)
    message = str(caught.value)
    assert repr(text) in message and reason in message
    assert "\n" not in message


def test_parsed_rotation_poses_the_rig():
    rig = chain_rig()
    name, matrix = parse_rotation("joint_01=x:90")
    posed = pose(rig, {name: matrix})
    top = np.isclose(rig.model.input_vertices[:, 2], 1.0)
    assert top.any()
    # The top cap (bound to joint_02) swings from z = 1 down to y = -1 about joint_01.
    np.testing.assert_allclose(posed[top, 1], -1.0, atol=1e-12)
    np.testing.assert_allclose(posed[top, 2], rig.model.input_vertices[top, 1], atol=1e-12)


def test_skin_of_a_large_mesh_moved_rigidly_by_every_joint_is_that_motion():
    # 200k vertices with S = 4 (its speed: benchmarks/bench_pose.py, 0.05 s).
    rng = np.random.default_rng(0)
    n, j = 200_000, 30
    vertices = rng.normal(size=(n, 3))
    weights = rng.random((n, 4))
    weights /= weights.sum(axis=1, keepdims=True)
    binding = Binding(rng.integers(0, j, (n, 4)), weights, "random")
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    motion = np.eye(4)
    motion[:3, :3], motion[:3, 3] = q * np.sign(np.linalg.det(q)), rng.normal(size=3)
    out = skin(vertices, binding, np.tile(motion, (j, 1, 1)))
    np.testing.assert_allclose(out, vertices @ motion[:3, :3].T + motion[:3, 3], atol=1e-12)
