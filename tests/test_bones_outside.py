"""Bones that leave the mesh (issue 11): the measure, links between parts, the warning."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
import trimesh
from scipy import ndimage

import forcerig
from forcerig.core.options import SkeletonOptions
from forcerig.pipeline import skeletonize
from forcerig.skeleton import (
                               OUTSIDE_FRACTION,
                               BonesOutsideWarning,
                               bones_outside,
                               build_hierarchy,
                               merge_close_joints,
                               surface_voxels,
                               )

HERE = os.path.dirname(__file__)


def _box():
    mesh = trimesh.creation.box(extents=[2.0, 2.0, 2.0])   # [-1, 1]^3
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def test_the_measure_is_exact_on_a_box():
    vertices, faces = _box()
    positions = np.array([[-0.5, 0, 0], [0.5, 0, 0],     # inside
                          [0.0, 0.3, 0], [2.0, 0.3, 0],  # half out
                          [2.0, 0, 0], [3.0, 0, 0],      # all out
                          [0.2, 0.2, 0.2]])              # a bone of zero length, inside
    bones = np.array([[0, 1], [2, 3], [4, 5], [6, 6], [3, 2]])
    fraction = bones_outside(positions, bones, vertices, faces, step=0.1)
    np.testing.assert_array_equal(fraction, [0.0, 0.5, 1.0, 0.0, 0.5])
    assert bones_outside(positions, np.zeros((0, 2), int), vertices, faces, step=0.1).shape == (0,)


def test_the_voxel_shortcut_gives_the_same_fractions_on_a_box():
    vertices, faces = _box()
    field = forcerig.force_field((vertices, faces), voxel_size=1 / 20)
    model, grid = field.model, field.grid
    ends = model.to_unit(np.array([[-0.5, 0, 0], [0.5, 0, 0], [0.0, 0.3, 0], [2.0, 0.3, 0],
                                   [0.1, -0.95, 0.1], [0.1, 0.95, 0.1]]))
    bones = np.array([[0, 1], [2, 3], [4, 5]])
    step = 0.1 * model.scale
    exact = bones_outside(ends, bones, model.vertices, model.faces, step=step)
    quick = bones_outside(ends, bones, model.vertices, model.faces, step=step, grid=grid,
                          shortest=field.shortest)
    surface = surface_voxels(model.vertices, model.faces, grid)
    quicker = bones_outside(ends, bones, model.vertices, model.faces, step=step, grid=grid,
                            shortest=field.shortest, surface=lambda: surface)
    np.testing.assert_array_equal(exact, [0.0, 0.5, 0.0])
    np.testing.assert_array_equal(quick, exact)
    np.testing.assert_array_equal(quicker, exact)
    # The surface voxels hold every corner of the box, and not its centre.
    assert surface[tuple(grid.voxel_of(model.vertices).T)].all()
    assert not surface[tuple(grid.voxel_of(model.to_unit(np.zeros((1, 3)))).T)].any()


def test_a_part_hangs_from_a_joint_it_reaches_through_the_mesh():
    # Two parts: A = joints 0-1, B = joints 2-3. The nearest pair (1, 2) is 0.1 apart across
    # air; (0, 3) is 0.5 apart through the mesh.
    positions = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.1, 0, 0], [0.0, 0.5, 0]])
    edges = np.array([[0, 1], [2, 3]])
    size = np.array([10.0, 10, 1, 1])

    def air_between_1_and_2(pairs):
        return np.array([1.0 if set(p) == {1, 2} else 0.0 for p in pairs.tolist()])

    _, _, plain = build_hierarchy(positions, np.ones(4), edges, size)
    order, _, chosen = build_hierarchy(positions, np.ones(4), edges, size,
                                       outside=air_between_1_and_2)
    old = {tuple(sorted(order[e])) for e in chosen.tolist()}   # back to the input's indices
    assert {(0, 1), (2, 3), (0, 3)} == old
    assert len(plain) == 3
    # When every link leaves the mesh, the one with the least length outside joins.
    _, _, everywhere = build_hierarchy(positions, np.ones(4), edges, size,
                                       outside=lambda pairs: np.ones(len(pairs)))
    np.testing.assert_array_equal(everywhere, plain)


def test_a_clump_merges_into_a_joint_whose_bones_stay_inside():
    # 0 - {1, 2} - 3: joints 1 and 2 are closer than min_distance; 1 has the lower force but
    # the bone 1-3 would cross air, the bones 2-0 and 2-3 do not.
    positions = np.array([[0.0, 0, 0], [1.0, 0.5, 0], [1.0, 0.1, 0], [2.0, 0, 0]])
    force = np.array([1.0, 0.1, 0.2, 1.0])
    edges = np.array([[0, 1], [1, 2], [2, 3]])

    def air_from_1_to_3(pairs):
        return np.array([1.0 if set(p) == {1, 3} else 0.0 for p in pairs.tolist()])

    keep, merged = merge_close_joints(positions, force, edges, 0.6)
    np.testing.assert_array_equal(keep, [0, 1, 3])                      # lowest force
    keep, merged = merge_close_joints(positions, force, edges, 0.6, outside=air_from_1_to_3)
    np.testing.assert_array_equal(keep, [0, 2, 3])
    np.testing.assert_array_equal(merged, [[0, 1], [1, 2]])
    # Where the bones left the mesh already, none is worse: the lowest-force joint stays.
    keep, _ = merge_close_joints(positions, force, edges, 0.6,
                                 outside=lambda pairs: np.ones(len(pairs)))
    np.testing.assert_array_equal(keep, [0, 1, 3])


def horseshoe(gap_degrees=20.0, major=1.0, minor=0.2, rings=120, sides=24):
    """A closed tube along a circular arc with a wedge of ``gap_degrees`` cut out around +x:
    two arms whose capped ends face each other across air."""
    half = np.radians(gap_degrees) / 2
    theta = np.linspace(half, 2 * np.pi - half, rings)
    phi = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    radius = major + minor * np.cos(p)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t), minor * np.sin(p)], axis=-1)
    vertices = np.concatenate([ring.reshape(-1, 3),
                               [[major * np.cos(theta[0]), major * np.sin(theta[0]), 0]],
                               [[major * np.cos(theta[-1]), major * np.sin(theta[-1]), 0]]])
    faces = []
    index = np.arange(rings * sides).reshape(rings, sides)
    for i in range(rings - 1):
        for j in range(sides):
            a, b = index[i, j], index[i, (j + 1) % sides]
            c, d = index[i + 1, j], index[i + 1, (j + 1) % sides]
            faces += [[a, c, b], [b, c, d]]
    start, end = rings * sides, rings * sides + 1
    for j in range(sides):
        faces.append([start, index[0, j], index[0, (j + 1) % sides]])
        faces.append([end, index[-1, (j + 1) % sides], index[-1, j]])
    return vertices, np.array(faces, dtype=np.int64)


def test_a_horseshoe_gets_no_bone_across_its_gap():
    vertices, faces = horseshoe()
    field = forcerig.force_field((vertices, faces), voxel_size=1 / 40)
    with warnings.catch_warnings():
        warnings.simplefilter("error", BonesOutsideWarning)
        skeleton = skeletonize(field, SkeletonOptions())
    positions, bones = skeleton.positions, skeleton.bones
    fraction = bones_outside(positions, bones, vertices, faces, step=0.01)
    assert (fraction <= 1 - 0.75).all(), fraction.max()
    # No point of any bone lies in the wedge of air between the two ends.
    t = np.linspace(0, 1, 101)[:, None, None]
    samples = (positions[bones[:, 0]] + t * (positions[bones[:, 1]] - positions[bones[:, 0]]))
    angle = np.degrees(np.abs(np.arctan2(samples[..., 1], samples[..., 0])))
    assert angle.min() > 10.0 - 1e-9
    assert skeleton.n_joints >= 5


def test_bones_leaving_the_mesh_are_warned_of_and_counted():
    # tests/data/ant.ply: legs and antennae modelled as separate parts, floating a voxel or
    # three from the body (and thinner than a voxel at 1/64), so some links cross air.
    path = os.path.join(HERE, "data", "ant.ply")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        field = forcerig.force_field(path, voxel_size=1 / 64)
        skeleton = skeletonize(field, SkeletonOptions())
    said = [w for w in caught if issubclass(w.category, BonesOutsideWarning)]
    model, grid = field.model, field.grid
    fraction = bones_outside(model.to_unit(skeleton.positions), skeleton.bones, model.vertices,
                             model.faces, step=grid.voxel_size / 4, grid=grid,
                             shortest=field.shortest)
    leaving = fraction > OUTSIDE_FRACTION
    label, _ = ndimage.label(grid.interior, structure=np.ones((3, 3, 3)))
    part = label[tuple(grid.voxel_of(model.to_unit(skeleton.positions)).T)]
    between = leaving & (part[skeleton.bones[:, 0]] != part[skeleton.bones[:, 1]])
    assert leaving.sum() > between.sum() > 0 and len(said) == 1
    message = str(said[0].message)
    assert f" {leaving.sum()} of {len(skeleton.bones)} bones run outside the mesh" in message
    assert f", {between.sum()} of them between parts the voxels do not connect" in message


def test_a_kept_winding_tree_gives_the_winding_numbers_to_the_bit():
    # The skeleton stage asks one tree for all its bones-outside calls, not one per call.
    from forcerig.voxels.winding import winding_numbers, winding_tree

    mesh = trimesh.creation.capsule(height=1.0, radius=0.3, count=[12, 12])
    vertices, faces = np.array(mesh.vertices), np.array(mesh.faces)
    winding = winding_tree(vertices, faces)
    rng = np.random.default_rng(0)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    for n in (1, 40, 500):   # the first call builds the tree, the others reuse it
        queries = lo + rng.random((n, 3)) * (hi - lo)   # in and out of the capsule
        expected = winding_numbers(vertices, faces, queries)
        assert np.array_equal(winding(queries), expected)
    assert 0 < (expected > 0.5).sum() < len(expected)
    assert winding(np.zeros((0, 3))).shape == (0,)
