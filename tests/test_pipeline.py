"""``forcerig.rig()``: the whole pipeline, its options, determinism, and untouched inputs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import forcerig
from forcerig.core.errors import OptionError
from forcerig.pipeline import RigOptions, make_options


@pytest.fixture(scope="module")
def capsule():
    # A long capsule along z: its skeleton is its axis.
    return trimesh.creation.capsule(height=3.0, radius=0.4, count=[24, 24])


@pytest.fixture(scope="module")
def capsule_rig(capsule):
    return forcerig.rig(capsule)


def test_capsule_skeleton_is_its_axis(capsule_rig):
    joints = capsule_rig.skeleton.positions
    assert capsule_rig.skeleton.n_joints >= 3
    # Every joint on the axis (within a voxel of the model's scale) and spread along it.
    voxel = capsule_rig.options.voxel_size / capsule_rig.model.scale
    assert np.abs(joints[:, :2]).max() < 1.5 * voxel
    assert np.ptp(joints[:, 2]) > 0.6 * 3.0


def test_weights_are_a_partition_of_unity(capsule_rig):
    weights = capsule_rig.binding.weights
    assert weights.shape[0] == len(capsule_rig.model.input_vertices)
    assert (weights >= 0).all()
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    assert capsule_rig.binding.joints.max() < capsule_rig.skeleton.n_joints


def test_parents_form_a_tree_rooted_at_zero(capsule_rig):
    parents = capsule_rig.skeleton.parents
    assert parents[0] == -1 and (parents[1:] >= 0).all()
    assert (parents[1:] < np.arange(1, len(parents))).all()


def test_same_input_gives_the_same_rig(capsule, capsule_rig):
    again = forcerig.rig(capsule)
    np.testing.assert_array_equal(again.skeleton.positions, capsule_rig.skeleton.positions)
    np.testing.assert_array_equal(again.skeleton.parents, capsule_rig.skeleton.parents)
    np.testing.assert_array_equal(again.binding.weights, capsule_rig.binding.weights)
    np.testing.assert_array_equal(again.binding.joints, capsule_rig.binding.joints)


def test_input_is_not_modified():
    mesh = trimesh.creation.capsule(height=2.0, radius=0.5, count=[12, 12])
    vertices, faces = mesh.vertices.copy(), mesh.faces.copy()
    arrays = (np.array(vertices), np.array(faces))
    forcerig.rig(arrays)
    np.testing.assert_array_equal(arrays[0], vertices)
    np.testing.assert_array_equal(arrays[1], faces)
    forcerig.rig(mesh)
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)


def test_results_are_in_the_input_frame(capsule):
    moved = capsule.copy()
    moved.apply_scale(10.0)
    moved.apply_translation([100.0, -50.0, 7.0])
    base = forcerig.rig(capsule)
    shifted = forcerig.rig(moved)
    np.testing.assert_allclose(shifted.skeleton.positions,
                               base.skeleton.positions * 10.0 + [100.0, -50.0, 7.0], atol=1e-6)
    np.testing.assert_allclose(shifted.skeleton.surface_distance,
                               base.skeleton.surface_distance * 10.0, rtol=1e-6)


def test_options_are_validated_with_names():
    with pytest.raises(OptionError, match="voxel_sise"):
        make_options(voxel_sise=0.1)
    assert make_options(voxel_size=0.02).voxel_size == 0.02
    assert make_options(RigOptions(n_rays=50), octree_level=5).n_rays == 50
