"""Skeleton construction (paper §3.3): connection, grouping, clean-up, hierarchy, bad input."""

from __future__ import annotations

import dataclasses
import json
import os
import warnings

import numpy as np
import pytest
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import forcerig
from forcerig.core.errors import InputError, OptionError
from forcerig.core.options import SkeletonOptions
from forcerig.pipeline import skeletonize
from forcerig.skeleton import steps as skeleton_steps
from forcerig.skeleton import (
                               build_hierarchy,
                               euler_loops,
                               group_candidates,
                               drop_small_parts,
                               merge_close_joints,
                               mirror_plane,
                               spread_radius,
                               )
from forcerig.voxels.winding import winding_numbers

VOXEL = 1 / 40
HERE = os.path.dirname(__file__)
SHARED = os.path.join(HERE, "..", "..", "shared", "data")


# -- helpers -----------------------------------------------------------------------------------


def skeleton_of(mesh, voxel_size=VOXEL, **options):
    field = forcerig.force_field(mesh, voxel_size=voxel_size)
    return field, skeletonize(field, SkeletonOptions(**options))


def degree(skeleton):
    return np.bincount(skeleton.edges.ravel(), minlength=skeleton.n_joints)


def n_loops(skeleton):
    n = skeleton.n_joints
    graph = coo_matrix((np.ones(len(skeleton.edges)), tuple(skeleton.edges.T)), shape=(n, n))
    parts = connected_components(graph, directed=False)[0]
    return len(skeleton.edges) - n + parts


def limbs(skeleton):
    """Chains from the root to a leaf: joints without children (the root only when alone)."""
    children = skeleton.children
    return [i for i in range(skeleton.n_joints) if not children[i] and i != 0]


def voxel_in_input(field):
    return field.grid.voxel_size / field.model.scale


def assert_valid_tree(skeleton):
    parents = skeleton.parents
    assert parents[0] == -1 and (parents[1:] >= 0).all()
    assert (parents[1:] < np.arange(1, skeleton.n_joints)).all()   # parents before children
    assert skeleton.names[0] == "root"
    assert list(skeleton.names[1:]) == [f"joint_{i:02d}" for i in range(1, skeleton.n_joints)]
    # Every bone is an edge of the skeleton's own graph.
    edges = {tuple(e) for e in skeleton.edges.tolist()}
    assert all((min(p, c), max(p, c)) in edges for p, c in skeleton.bones.tolist())
    assert (skeleton.edges[:, 0] < skeleton.edges[:, 1]).all()


def assert_inside(mesh, points):
    w = winding_numbers(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64),
                        np.asarray(points, float))
    assert (w > 0.5).all(), f"{(w <= 0.5).sum()} joints outside the mesh"


def star(n_arms, length=1.0, radius=0.1):
    """n capsules from the origin in the xy plane, evenly spread (they overlap at the centre)."""
    parts = []
    for k in range(n_arms):
        angle = 2 * np.pi * k / n_arms
        arm = trimesh.creation.capsule(height=length / 2, radius=radius, count=[16, 16])
        arm.apply_translation([0, 0, length / 4])
        arm.apply_transform(trimesh.transformations.rotation_matrix(
            np.pi / 2, [-np.sin(angle), np.cos(angle), 0]))
        parts.append(arm)
    return trimesh.util.concatenate(parts)


# -- shapes ------------------------------------------------------------------------------------

CAPSULE_HALF, CAPSULE_RADIUS = 0.6, 0.15


@pytest.fixture(scope="module")
def capsule():
    mesh = trimesh.creation.capsule(height=2 * CAPSULE_HALF, radius=CAPSULE_RADIUS)
    return (mesh,) + skeleton_of(mesh)


@pytest.fixture(scope="module")
def torus():
    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    return (mesh,) + skeleton_of(mesh)


def test_capsule_gives_a_chain_along_its_axis(capsule):
    mesh, field, skeleton = capsule
    h = voxel_in_input(field)
    assert skeleton.n_joints >= 3
    assert (degree(skeleton) <= 2).all() and (degree(skeleton) == 1).sum() == 2
    assert n_loops(skeleton) == 0
    assert np.abs(skeleton.positions[:, :2]).max() <= 1.5 * h + 1e-9   # on the axis
    assert_inside(mesh, skeleton.positions)
    # Its ends are in the caps (which span +-0.6 to +-0.75).
    z = skeleton.positions[:, 2]
    assert CAPSULE_HALF - h <= z.max() < CAPSULE_HALF + CAPSULE_RADIUS
    assert -CAPSULE_HALF - CAPSULE_RADIUS < z.min() <= -CAPSULE_HALF + h
    assert_valid_tree(skeleton)


def test_limbs_survive_where_the_literal_method_shrinks_them(capsule):
    # What the literal method gets wrong (1): with no kept ends, a capsule thins back to its
    # few force minima (at this coarse grid a flat middle and two shallow dips a half-length
    # from it), and no joint reaches the caps.
    mesh, field, skeleton = capsule
    paper = skeletonize(field, SkeletonOptions(method="paper"))
    h = voxel_in_input(field)
    assert paper.n_joints <= 3
    assert np.abs(paper.positions[:, 2]).max() < CAPSULE_HALF - 2 * h
    z, paper_z = skeleton.positions[:, 2], paper.positions[:, 2]
    assert z.max() - z.min() > 2 * CAPSULE_HALF
    assert z.max() - z.min() > paper_z.max() - paper_z.min() + 2 * CAPSULE_RADIUS


def test_long_chain_gets_joints_at_regular_spacing(capsule):
    # What the literal method gets wrong (4, a spine of one long bone): joints along a long
    # straight chain at an even spacing: round(L / bone_length) bones, each under 1.5 times
    # bone_length.
    mesh, field, skeleton = capsule
    order = np.argsort(skeleton.positions[:, 2])
    gaps = np.diff(skeleton.positions[order, 2])
    longest = 1.5 * SkeletonOptions().bone_length / field.model.scale
    h = voxel_in_input(field)
    assert (gaps <= longest + h).all()
    assert gaps.max() - gaps.min() <= 2 * h


def test_torus_gives_exactly_one_loop_through_its_core(torus):
    mesh, field, skeleton = torus
    h = voxel_in_input(field)
    assert n_loops(skeleton) == 1
    assert skeleton.n_joints >= 3
    radius = np.linalg.norm(skeleton.positions[:, :2], axis=1)
    assert np.abs(radius - 1.0).max() <= 1.5 * h and np.abs(skeleton.positions[:, 2]).max() <= h
    # The hierarchy is a tree: the loop is kept in edges and opened in parents.
    assert len(skeleton.edges) == skeleton.n_joints
    assert len(skeleton.bones) == skeleton.n_joints - 1
    assert_valid_tree(skeleton)
    assert_inside(mesh, skeleton.positions)


@pytest.mark.parametrize("mesh", [trimesh.creation.box((1.0, 0.6, 0.4)),
                                  trimesh.creation.icosphere(subdivisions=3)],
                         ids=["box", "sphere"])
def test_solids_give_no_loop(mesh):
    field, skeleton = skeleton_of(mesh)
    assert n_loops(skeleton) == 0
    assert_valid_tree(skeleton)
    assert_inside(mesh, skeleton.positions)


@pytest.mark.parametrize("n_arms", [3, 4, 5, 6])
def test_star_gives_one_branch_joint_and_one_chain_per_arm(n_arms):
    mesh = star(n_arms)
    field, skeleton = skeleton_of(mesh)
    branch = np.flatnonzero(degree(skeleton) > 2)
    assert len(branch) == 1
    assert np.linalg.norm(skeleton.positions[branch[0]]) < 0.1       # the arms' radius
    assert n_loops(skeleton) == 0
    ends = limbs(skeleton)
    assert len(ends) == n_arms
    angles = np.arctan2(skeleton.positions[ends, 1], skeleton.positions[ends, 0])
    expected = 2 * np.pi * np.arange(n_arms) / n_arms
    gap = np.abs(np.angle(np.exp(1j * (angles[:, None] - expected[None, :]))))
    assert (gap.min(axis=0) < 0.15).all() and (gap.min(axis=1) < 0.15).all()  # a leaf per arm
    assert_inside(mesh, skeleton.positions)
    assert_valid_tree(skeleton)


def test_two_separate_spheres_give_one_skeleton_with_a_joint_in_each():
    left = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    right = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    right.apply_translation([2.0, 0, 0])
    mesh = trimesh.util.concatenate([left, right])
    field, skeleton = skeleton_of(mesh)
    assert_valid_tree(skeleton)
    assert (skeleton.parents == -1).sum() == 1
    distance_left = np.linalg.norm(skeleton.positions, axis=1)
    distance_right = np.linalg.norm(skeleton.positions - [2.0, 0, 0], axis=1)
    assert (distance_left < 0.5).any() and (distance_right < 0.3).any()
    # The larger sphere holds the root; the other part hangs from it.
    assert distance_left[0] < 0.5
    assert_inside(mesh, skeleton.positions)


def test_same_input_gives_the_same_skeleton(torus):
    mesh, field, skeleton = torus
    again = skeletonize(forcerig.force_field(mesh, voxel_size=VOXEL))
    for name in ("positions", "parents", "surface_distance", "force", "edges"):
        assert np.array_equal(getattr(skeleton, name), getattr(again, name)), name
    assert skeleton.names == again.names


def test_joints_are_in_the_input_frame_with_field_values():
    mesh = trimesh.creation.capsule(height=2.0, radius=0.3)
    mesh.apply_scale(10.0)
    mesh.apply_translation([100.0, -50.0, 3.0])
    field, skeleton = skeleton_of(mesh)
    assert_inside(mesh, skeleton.positions)
    unit = field.model.to_unit(skeleton.positions)
    rows = [int(np.argmin(np.linalg.norm(field.grid.centers - p, axis=1))) for p in unit]
    assert np.allclose(skeleton.force, field.magnitude[rows])
    assert np.allclose(skeleton.surface_distance, field.model.length_to_input(field.shortest[rows]))


# -- what the literal method gets wrong --------------------------------------------------------


def test_ball_grouping_does_not_chain_along_a_limb():
    # Twenty candidates half a radius apart along a limb of radius 1: the literal, transitive
    # grouping makes them one group; the ball grouping keeps each group inside one ball.
    positions = np.stack([0.5 * np.arange(20), np.zeros(20), np.zeros(20)], axis=1)
    shortest = np.ones(20)
    force = np.abs(np.arange(20) - 9.5)          # lowest in the middle
    edges = np.stack([np.arange(19), np.arange(1, 20)], axis=1)
    transitive = group_candidates(positions, shortest, force, edges, method="transitive",
                                  min_radius=0.0)
    assert len(set(transitive)) == 1
    ball = group_candidates(positions, shortest, force, edges, method="ball", min_radius=0.0)
    assert len(set(ball)) == 7
    for g in set(ball):
        members = np.flatnonzero(ball == g)
        seed = members[np.argmin(force[members])]
        assert np.linalg.norm(positions[members] - positions[seed], axis=1).max() <= 1.0


def test_ball_grouping_only_follows_connections():
    # Two candidates within a ball but not connected (two fingers side by side) stay apart.
    positions = np.array([[0.0, 0, 0], [0.5, 0, 0], [0.0, 0.6, 0]])
    groups = group_candidates(positions, np.ones(3), np.array([0.0, 1.0, 2.0]),
                              np.array([[0, 1]]), method="ball", min_radius=0.0)
    assert groups.tolist() == [0, 0, 1]


def test_torus_is_not_one_hub(torus):
    # With transitive grouping the whole ring of candidates could collapse into one joint; the
    # default keeps a ring of joints, each joint with exactly two bones.
    mesh, field, skeleton = torus
    assert (degree(skeleton) == 2).all()


def test_thin_sheet_gives_few_joints():
    # What the literal method gets wrong (3): a thin oblique plate (a wing) thins to a sheet
    # of candidates. The default keeps to its outline's few limbs.
    plate = trimesh.creation.box((1.0, 0.6, 0.04))
    plate.apply_transform(trimesh.transformations.euler_matrix(0.5, 0.4, 0.3))
    field, skeleton = skeleton_of(plate, voxel_size=1 / 64)
    paper = skeletonize(field, SkeletonOptions(method="paper"))
    assert paper.n_joints > 200                 # the literal method: a sheet of joints
    assert skeleton.n_joints <= 30 and 5 * skeleton.n_joints < paper.n_joints
    assert n_loops(skeleton) == 0
    assert_inside(plate, skeleton.positions)


def test_bend_gets_a_joint_and_bones_stay_inside():
    # What the literal method gets wrong (4): an elbow. Two capsules meeting at a right angle.
    upper = trimesh.creation.capsule(height=1.0, radius=0.12, count=[24, 24])
    upper.apply_translation([0, 0, 0.5])                         # from (0,0,0) to (0,0,1)
    lower = trimesh.creation.capsule(height=1.0, radius=0.12, count=[24, 24])
    lower.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    lower.apply_translation([0.5, 0, 0])                         # from (0,0,0) to (1,0,0)
    mesh = trimesh.util.concatenate([upper, lower])
    field, skeleton = skeleton_of(mesh)
    assert np.linalg.norm(skeleton.positions, axis=1).min() < 2 * 0.12
    for a, b in skeleton.bones:
        t = np.linspace(0, 1, 20)[:, None]
        assert_inside(mesh, skeleton.positions[a] + t * (skeleton.positions[b] - skeleton.positions[a]))
    # Without the bend rule and spacing, the two chains' ends are joined by one straight bone
    # that cuts the corner.
    plain = skeletonize(field, SkeletonOptions(bend_tolerance=0.0, bone_length=0.0))
    assert np.linalg.norm(plain.positions, axis=1).min() > np.linalg.norm(
        skeleton.positions, axis=1).min()


def test_narrowing_gets_a_joint():
    # A wrist between two wide parts: a solid of revolution whose radius dips from about 0.27
    # to 0.1 at z = 0 (one closed surface, so no buried faces disturb the field).
    z = np.linspace(-0.75, 0.75, 61)
    radius = np.sqrt(np.clip(1 - (z / 0.75) ** 2, 0, 1)) * (0.32 - 0.22 * np.exp(-(z / 0.12) ** 2))
    mesh = trimesh.creation.revolve(np.stack([radius, z], axis=1), sections=32)
    field = forcerig.force_field(mesh, voxel_size=VOXEL)
    h = voxel_in_input(field)
    plain = dict(bone_length=0.0, bend_tolerance=0.0)
    with_narrowing = skeletonize(field, SkeletonOptions(**plain))
    assert np.abs(with_narrowing.positions[:, 2]).min() <= 1.5 * h
    without = skeletonize(field, SkeletonOptions(constriction=0.0, **plain))
    assert np.abs(without.positions[:, 2]).min() > 0.3


def letter_h(half=0.5, radius=0.1):
    """An H: a bar along x from -half to half between two uprights along y at x = +-half."""
    bar = trimesh.creation.capsule(height=2 * half, radius=radius, count=[16, 16])
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    parts = [bar]
    for x in (-half, half):
        upright = trimesh.creation.capsule(height=2 * half, radius=radius, count=[16, 16])
        upright.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        upright.apply_translation([x, 0, 0])
        parts.append(upright)
    return trimesh.util.concatenate(parts)


def test_limb_roots_on_limbs_only_unless_link_roots(monkeypatch):
    # An H: four limbs leave two branch joints, which the bar links. Each limb gets its root
    # joint a branch radius out; the bar gets none unless link_roots, then one at each end.
    mesh = letter_h()
    field = forcerig.force_field(mesh, voxel_size=VOXEL)
    plain = dict(bend_tolerance=0.0, constriction=0.0, bone_length=0.0, tip_ratio=0.0)
    monkeypatch.setattr(skeleton_steps, "MIRROR_IOU", 0.0)
    h = voxel_in_input(field)

    def on_bar(skeleton):
        p = skeleton.positions
        return np.flatnonzero((np.abs(p[:, 1]) < 0.05) & (np.abs(p[:, 0]) < 0.5 - 0.05))

    limbs_only = skeletonize(field, SkeletonOptions(**plain))
    assert (degree(limbs_only) >= 3).sum() == 2 and (degree(limbs_only) == 1).sum() == 4
    assert len(on_bar(limbs_only)) == 0
    assert limbs_only.n_joints == 2 + 4 + 4
    both = skeletonize(field, SkeletonOptions(link_roots=True, **plain))
    bar = on_bar(both)
    assert len(bar) == 2 and both.n_joints == limbs_only.n_joints + 2
    # One at each end, a branch radius (0.1) in from the branch joint at that end.
    branches = np.flatnonzero(degree(both) >= 3)
    for x in both.positions[bar, 0]:
        nearest = branches[np.argmin(np.abs(both.positions[branches, 0] - x))]
        assert abs(abs(both.positions[nearest, 0] - x) - 0.1) <= h
    assert np.sign(both.positions[bar, 0]).sum() == 0


def test_tiny_spur_is_removed():
    body = trimesh.creation.capsule(height=1.2, radius=0.15)
    bump = trimesh.creation.icosphere(subdivisions=2, radius=0.06)
    bump.apply_translation([0.15, 0, 0])
    mesh = trimesh.util.concatenate([body, bump])
    field, skeleton = skeleton_of(mesh)
    # One chain, no twig towards the bump (whatever the root, the graph has two ends).
    assert (degree(skeleton) <= 2).all() and (degree(skeleton) == 1).sum() == 2


def test_no_two_joints_closer_than_a_voxel():
    for mesh in (star(5), trimesh.creation.torus(1.0, 0.3)):
        field, skeleton = skeleton_of(mesh)
        h = voxel_in_input(field)
        gaps = np.linalg.norm(skeleton.positions[:, None] - skeleton.positions[None], axis=2)
        np.fill_diagonal(gaps, np.inf)
        assert gaps.min() >= h - 1e-9
        bones = skeleton.positions[skeleton.edges[:, 0]] - skeleton.positions[skeleton.edges[:, 1]]
        assert np.linalg.norm(bones, axis=1).min() >= SkeletonOptions().min_joint_spacing * h - 1e-9


def test_merge_close_joints_contracts_short_bones_only():
    positions = np.array([[0.0, 0, 0], [0.5, 0, 0], [3.0, 0, 0], [3.2, 0, 0], [0.0, 0.4, 0]])
    keep, edges = merge_close_joints(positions, np.array([2.0, 1.0, 5.0, 4.0, 0.5]),
                                     np.array([[0, 1], [1, 2], [2, 3]]), 1.0)
    # 0-1 and 2-3 are short bones; joint 4 is close to 0 but not linked, so it stays.
    assert keep.tolist() == [1, 3, 4] and edges.tolist() == [[0, 1]]


# -- building blocks ---------------------------------------------------------------------------


def test_euler_loops_counts_tunnels():
    point = np.zeros((3, 3, 3), bool)
    point[1, 1, 1] = True
    assert euler_loops(point) == 0
    ring = np.zeros((5, 5, 3), bool)
    ring[1:4, 1:4, 1] = True
    ring[2, 2, 1] = False
    assert euler_loops(ring) == 1
    shell = np.ones((3, 3, 3), bool)
    shell[1, 1, 1] = False                         # a cavity, not a tunnel
    assert euler_loops(shell) == 0
    two = np.zeros((10, 5, 3), bool)
    two[:5], two[5:] = ring, ring
    assert euler_loops(two) == 2


def test_spread_radius_sees_a_sheets_width():
    # Exits are counted at the first outside voxel centre, half a voxel past the surface.
    sheet = np.zeros((40, 40, 5), bool)
    sheet[1:39, 1:39, 1:4] = True                 # 38 x 38 voxels, half-thickness 1.5(+0.5)
    tube = np.zeros((40, 7, 7), bool)
    tube[1:39, 1:6, 1:6] = True                   # a 5 x 5 bar, radius 2.5(+0.5)
    ball = np.zeros((41, 41, 41), bool)
    index = np.indices(ball.shape)
    ball[((index - 20) ** 2).sum(axis=0) <= 15 ** 2] = True
    assert spread_radius(sheet, [[20, 20, 2]], 1.0)[0] >= 6 * 2.0          # many thicknesses
    assert spread_radius(tube, [[20, 3, 3]], 1.0)[0] <= 3 * 2.5             # about 2.2 radii
    assert 15 <= spread_radius(ball, [[20, 20, 20]], 1.0)[0] <= 16.5       # its radius


def test_hierarchy_roots_at_the_graph_centre_and_opens_loops_far_from_it():
    path = np.stack([np.arange(5.0), np.zeros(5), np.zeros(5)], axis=1)
    order, parents, edges = build_hierarchy(path, np.ones(5), np.array([[0, 1], [1, 2], [2, 3], [3, 4]]),
                                            np.ones(5))
    assert order[0] == 2 and parents[0] == -1
    # A square ring rooted at joint 0: the bone opened is the one opposite, between the two
    # fronts (joints 1-2 or 2-3 after renumbering), and it stays in edges.
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    ring = np.array([[0, 1], [1, 2], [2, 3], [0, 3]])
    order, parents, edges = build_hierarchy(square, np.array([2.0, 1, 1, 1]), ring, np.ones(4))
    assert order[0] == 0 and len(edges) == 4 and (parents >= 0).sum() == 3
    opened = {tuple(e) for e in edges.tolist()} - {tuple(sorted((p, c))) for c, p in
                                                      enumerate(parents) if p >= 0}
    assert len(opened) == 1 and 0 not in next(iter(opened))


# -- options and bad input ---------------------------------------------------------------------


def test_options_are_checked_and_the_paper_preset_is_literal():
    with pytest.raises(OptionError):
        SkeletonOptions(method="magic")
    with pytest.raises(OptionError):
        SkeletonOptions(placement="")
    with pytest.raises(OptionError):
        SkeletonOptions(link_roots=1)
    with pytest.raises(OptionError):
        SkeletonOptions(spur_ratio=-1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        SkeletonOptions().method = "paper"
    paper = SkeletonOptions.paper()
    assert paper.method == "paper" and paper.min_group_radius == 0 and paper.spur_ratio == 0
    assert paper.bend_tolerance == paper.limb_root == paper.bone_length == paper.tip_ratio == 0
    assert paper.min_joint_spacing == SkeletonOptions().min_joint_spacing
    with pytest.raises(OptionError):
        SkeletonOptions(bone_length=-1.0)


def _one_voxel_field():
    # A cube at voxel size 0.9 holds exactly one voxel centre.
    return forcerig.force_field(trimesh.creation.box((1, 1, 1)), voxel_size=0.9)


def test_single_interior_voxel_is_refused():
    field = _one_voxel_field()
    assert field.grid.n_interior == 1
    with pytest.raises(InputError, match="smaller voxel size"):
        skeletonize(field)


def test_no_interior_point_is_refused():
    field = _one_voxel_field()
    grid = dataclasses.replace(field.grid, interior=np.zeros_like(field.grid.interior),
                               voxels=np.zeros((0, 3), np.int32), centers=np.zeros((0, 3)))
    empty = dataclasses.replace(field, grid=grid, vectors=np.zeros((0, 3)), magnitude=np.zeros(0),
                                shortest=np.zeros(0), escaped=np.zeros(0, np.int32))
    with pytest.raises(InputError, match="smaller voxel size"):
        skeletonize(empty)


def test_model_thinner_than_a_voxel_is_refused():
    # A plate a tenth of a voxel thick: no voxel centre is inside.
    with pytest.raises(InputError, match="smaller voxel size"), warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the voxeliser's own warning about the thin part
        skeletonize(forcerig.force_field(trimesh.creation.box((1, 1, 0.002)), voxel_size=1 / 50))
    # Interior voxels that never touch each other: the field of a model thinner than a voxel.
    field = forcerig.force_field(trimesh.creation.box((1, 1, 1)), voxel_size=1 / 6)
    interior = np.zeros_like(field.grid.interior)
    interior[2, 2, 2] = interior[4, 4, 4] = True
    voxels = np.argwhere(interior).astype(np.int32)
    grid = dataclasses.replace(field.grid, interior=interior, voxels=voxels,
                               centers=field.grid.centers_of(voxels))
    sparse = dataclasses.replace(field, grid=grid, vectors=np.zeros((2, 3)),
                                 magnitude=np.ones(2), shortest=np.ones(2),
                                 escaped=np.zeros(2, np.int32))
    with pytest.raises(InputError, match="smaller voxel size"):
        skeletonize(sparse)


# -- real models -------------------------------------------------------------------------------


def _artist_limbs(joints_json):
    with open(joints_json, encoding="utf-8") as handle:
        reference = json.load(handle)
    deforming = np.asarray(reference["deforming"], bool)
    parents = np.asarray(reference["deform_parents"])
    kept = np.flatnonzero(deforming)
    return int((~np.isin(kept, parents[kept])).sum())


@pytest.mark.parametrize("name, expected", [
    ("quaternius_wolf", 6),   # CC0, Quaternius: four legs, a tail and a head
    ("rigged_figure", 5),     # CC-BY 4.0, Cesium: two arms, two legs and a head
])
def test_small_rigged_models_have_the_artists_limbs(name, expected):
    field, skeleton = skeleton_of(os.path.join(HERE, "data", f"{name}.bind.obj"),
                                  voxel_size=1 / 64)
    assert _artist_limbs(os.path.join(HERE, "data", f"{name}.joints.json")) == expected
    assert len(limbs(skeleton)) == expected
    assert_valid_tree(skeleton)


def _feet(skeleton, axis=1, fraction=0.25):
    """Limb ends in the lowest ``fraction`` of the skeleton's height (along ``axis``)."""
    ends = limbs(skeleton)
    height = skeleton.positions[:, axis]
    low = height.min() + fraction * (height.max() - height.min())
    return [e for e in ends if height[e] <= low]


def test_ant_has_one_chain_per_leg():
    # tests/data/ant.ply (pyvista example data, MIT): six legs, modelled as separate parts.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        field, skeleton = skeleton_of(os.path.join(HERE, "data", "ant.ply"), voxel_size=1 / 64)
    assert len(_feet(skeleton)) == 6
    assert_valid_tree(skeleton)


needs_shared = pytest.mark.skipif(not os.path.isdir(SHARED), reason="no ../shared/data")


@needs_shared
def test_octopus_has_eight_arms():
    field, skeleton = skeleton_of(os.path.join(SHARED, "meshes", "octopus_low.obj"), voxel_size=1 / 64)
    assert len(limbs(skeleton)) == 8


@needs_shared
def test_spider_has_one_chain_per_leg():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        field, skeleton = skeleton_of(os.path.join(SHARED, "meshes", "spider_assimp.obj"),
                                      voxel_size=1 / 64)
    assert len(_feet(skeleton)) == 8


@needs_shared
def test_every_shared_rigged_model_gives_a_valid_skeleton():
    directory = os.path.join(SHARED, "rigged")
    names = sorted(n[:-len(".bind.obj")] for n in os.listdir(directory) if n.endswith(".bind.obj"))
    assert names
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = os.path.join(directory, f"{name}.bind.obj")
            field, skeleton = skeleton_of(mesh, voxel_size=1 / 64)
        assert skeleton.n_joints >= 2, name
        assert_valid_tree(skeleton)
        points = field.model.to_unit(skeleton.positions)
        inside = field.grid.interior[tuple(field.grid.voxel_of(points).T)]
        for refined in field.refined:  # joints of thin parts lie in their finer grids
            grid = refined.field.grid
            index = np.floor((points - grid.origin) / grid.voxel_size).astype(np.int64)
            within = ((index >= 0) & (index < np.asarray(grid.shape))).all(axis=1)
            inside[within] |= grid.interior[tuple(index[within].T)]
        assert inside.all(), name


# -- symmetry ----------------------------------------------------------------------------------


def test_mirror_plane_finds_the_plane_of_a_symmetric_set_and_none_otherwise():
    block = np.zeros((20, 12, 10), dtype=bool)
    block[3:14, 2:6, 1:9] = True             # x from 3 to 13: mirror i -> 16 - i
    block[3:5, 6:11, 1:9] = True             # a leg at one x end (not mirror-symmetric in x)
    block[12:14, 6:11, 1:9] = True           # and one at the other: symmetric again
    axis, m, iou = mirror_plane(block, min_iou=0.9)
    assert (axis, m) in {(0, 16), (2, 10)} and iou == 1.0
    lopsided = block.copy()
    lopsided[12:14, 6:11, 1:9] = False       # an L: no plane reaches IoU 0.9
    lopsided[3:14, 2:6, 1:5] = False
    assert mirror_plane(lopsided, min_iou=0.9) is None
    assert mirror_plane(np.zeros((4, 4, 4), dtype=bool)) is None


def test_symmetric_shape_gives_a_mirror_symmetric_skeleton():
    # A table-like shape mirror-symmetric in x: a bar along x with a leg down at each end
    # and one up from the middle. Thinning breaks ties in grid order, so without the symmetry
    # rule the two halves need not match voxel for voxel; with it, every joint's mirror image
    # (about the plane mirror_plane finds) is a joint too.
    bar = trimesh.creation.capsule(height=1.0, radius=0.12)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    parts = [bar]
    for x, up in ((-0.5, -1), (0.5, -1), (0.0, 1)):
        leg = trimesh.creation.capsule(height=0.6, radius=0.1)
        leg.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        leg.apply_translation([x, up * 0.3, 0])
        parts.append(leg)
    mesh = trimesh.util.concatenate(parts)
    field, skeleton = skeleton_of(mesh)
    grid = field.grid
    plane = mirror_plane(grid.interior)
    assert plane is not None
    axis, m, _ = plane
    voxels = grid.voxel_of(field.model.to_unit(skeleton.positions))
    mirrored = voxels.copy()
    mirrored[:, axis] = m - mirrored[:, axis]
    assert {tuple(v) for v in voxels.tolist()} == {tuple(v) for v in mirrored.tolist()}
    # The skeleton's graph is symmetric too: each bone's mirror image is a bone.
    slot = {tuple(v): i for i, v in enumerate(voxels.tolist())}
    mirror_of = np.array([slot[tuple(v)] for v in mirrored.tolist()])
    bones = {tuple(sorted(e)) for e in skeleton.edges.tolist()}
    assert {tuple(sorted((mirror_of[a], mirror_of[b]))) for a, b in bones} == bones
    assert_inside(mesh, skeleton.positions)
    assert_valid_tree(skeleton)


def test_bone_length_cuts_a_chain_into_the_nearest_whole_number_of_bones(capsule,
                                                                          monkeypatch):
    # A straight chain of length L gets round(L / bone_length) equal bones: 2 at L / 2.3,
    # 3 at L / 2.7.
    mesh, field, _ = capsule
    monkeypatch.setattr(skeleton_steps, "MIRROR_IOU", 0.0)
    plain = dict(bend_tolerance=0.0, constriction=0.0, tip_ratio=0.0)
    one = skeletonize(field, SkeletonOptions(bone_length=0.0, **plain))
    assert one.n_joints == 2
    length = np.linalg.norm(np.diff(one.positions, axis=0)) * field.model.scale   # unit
    h = voxel_in_input(field)
    for pieces, target in ((2, length / 2.3), (3, length / 2.7)):
        skeleton = skeletonize(field, SkeletonOptions(bone_length=target, **plain))
        assert len(skeleton.bones) == pieces
        gaps = np.diff(np.sort(skeleton.positions[:, 2]))
        assert np.abs(gaps - length / field.model.scale / pieces).max() <= 1.5 * h


def test_drop_small_parts_removes_the_joints_of_tiny_parts_only():
    rows = np.array([10, 11, 12, 13, 14])
    edges = np.array([[0, 1], [1, 2], [3, 4]])
    extent = np.array([40.0, 40.0, 40.0, 2.0, 2.0])
    size = np.array([500.0, 500.0, 500.0, 3.0, 3.0])
    kept, kept_edges = drop_small_parts(rows, edges, extent, size, 3)
    assert kept.tolist() == [10, 11, 12] and kept_edges.tolist() == [[0, 1], [1, 2]]
    # A thin part that spans enough voxels keeps its joints, whatever its voxel count.
    kept, _ = drop_small_parts(rows, edges, np.array([40.0, 40, 40, 9, 9]), size, 3)
    assert kept.tolist() == rows.tolist()
    # The largest part keeps its joints however small it is.
    kept, kept_edges = drop_small_parts(rows[3:], edges[2:] - 3, extent[3:], size[3:], 3)
    assert kept.tolist() == [13, 14] and kept_edges.tolist() == [[0, 1]]


def test_a_stray_voxel_part_gets_no_joint_of_its_own(monkeypatch):
    # A ball and, apart from it, a cube about 1.4 voxels a side: the cube is too small
    # to articulate, and its joint would hang from the ball by a bone through empty space.
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    speck = trimesh.creation.box((1.9 * VOXEL,) * 3)
    speck.apply_translation([0.8, 0, 0])
    mesh = trimesh.util.concatenate([ball, speck])
    field = forcerig.force_field(mesh, voxel_size=VOXEL)
    label, _ = ndimage.label(field.grid.interior, structure=np.ones((3, 3, 3)))
    part_sizes = np.bincount(label.ravel())[1:]
    assert len(part_sizes) == 2 and part_sizes.min() <= 4   # at most 2 x 2 x 1 voxels
    small = skeletonize(field, SkeletonOptions())
    monkeypatch.setattr(skeleton_steps, "MIN_PART_EXTENT", 1)
    every = skeletonize(field, SkeletonOptions())
    near_speck = lambda s: (np.linalg.norm(s.positions - [0.8, 0, 0], axis=1) < 0.1).sum()
    assert near_speck(every) >= 1 and near_speck(small) == 0
    assert small.n_joints == every.n_joints - near_speck(every)
    assert_valid_tree(small)
    assert_inside(mesh, small.positions)


def tee(stub, stub_radius=0.08, radius=0.15, half_length=0.6):
    """A capsule along x (radius 0.15) with a cylinder stub along +y from its middle, its end
    ``stub`` beyond the capsule's surface."""
    body = trimesh.creation.capsule(height=2 * half_length, radius=radius, count=[32, 32])
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    arm = trimesh.creation.cylinder(radius=stub_radius, height=radius + stub, sections=24)
    arm.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    arm.apply_translation((0, (radius + stub) / 2, 0))
    return trimesh.util.concatenate([body, arm])


@pytest.mark.parametrize("stub", [0.15, 0.2, 0.25])
def test_a_short_arm_off_a_long_body_is_a_limb(stub):
    # The arm hangs from a joint in the body whose spread (along the body) it does not reach
    # (at 0.2 the spread test alone cuts it: measured), but it reaches past the body's far
    # side: LIMB_PROTRUSION keeps it, at every length here.
    skeleton = skeletonize(forcerig.force_field(tee(stub)))
    leaves = [j for j, kids in enumerate(skeleton.children) if not kids]
    in_arm = [j for j in leaves if skeleton.positions[j, 1] > 0.15]
    assert len(in_arm) == 1
    x, y, z = skeleton.positions[in_arm[0]]
    assert abs(x) < 0.08 and abs(z) < 0.08 and y > 0.15 + stub / 2


def test_a_bump_is_not_a_limb():
    # A stub shorter than the body's radius stays a bump: no joint in it.
    skeleton = skeletonize(forcerig.force_field(tee(0.08)))
    leaves = [j for j, kids in enumerate(skeleton.children) if not kids]
    assert not [j for j in leaves if skeleton.positions[j, 1] > 0.15]


@needs_shared
def test_spot_keeps_four_legs():
    """A fat cartoon cow whose short legs meet a wide belly: the sheet rule must not eat them."""
    field = forcerig.force_field(os.path.join(SHARED, "meshes", "spot.obj"))
    skeleton = skeletonize(field)
    leaves = np.array([j for j, kids in enumerate(skeleton.children) if not kids])
    vertices = field.model.input_vertices
    height = np.ptp(vertices[:, 1])
    feet = leaves[skeleton.positions[leaves, 1] < vertices[:, 1].min() + 0.25 * height]
    assert len(feet) == 4


def tee_blade(thickness):
    """A capsule along z (radius 0.12) with a flat T-shaped plate ``thickness`` thick (along
    y) off its side: a stem 0.5 long along +x and a crossbar 0.8 long along z at its end."""
    body = trimesh.creation.capsule(height=1.0, radius=0.12)
    stem = trimesh.creation.box((0.5, thickness, 0.12))
    stem.apply_translation((0.35, 0, 0))
    bar = trimesh.creation.box((0.12, thickness, 0.8))
    bar.apply_translation((0.65, 0, 0))
    return trimesh.util.concatenate([body, stem, bar])


@pytest.mark.parametrize("thickness, blade_leaves", [(0.04, 1), (0.1, 2)])
def test_a_blade_too_thin_for_the_voxels_keeps_one_chain(thickness, blade_leaves, monkeypatch):
    # Scaled into the unit cube (by 0.8) at voxel 1/40, the plate is 1.3 voxels thick at 0.04
    # (surface distance under a voxel everywhere in it) and 3.2 at 0.1. The thin T's fork
    # lies in the plate, so MIN_LIMB_THICKNESS prunes one of its arms and the plate keeps
    # one chain from the body; the thick T is a fork (as a hand is) and keeps both arms.
    field = forcerig.force_field(tee_blade(thickness), voxel_size=VOXEL)

    def blade_leaves_of(skeleton):
        return sum(1 for j, kids in enumerate(skeleton.children)
                   if not kids and skeleton.positions[j, 0] > 0.5)

    skeleton = skeletonize(field)
    with monkeypatch.context() as patch:
        patch.setattr(skeleton_steps, "MIN_LIMB_THICKNESS", 0.0)
        assert blade_leaves_of(skeletonize(field)) == 2
    assert blade_leaves_of(skeleton) == blade_leaves
    assert_valid_tree(skeleton)


def test_segment_inside_samples_as_numpy_does():
    # The kernel behind _segment_inside against the numpy sampling it replaced.
    from forcerig.skeleton.joints import _samples_inside

    rng = np.random.default_rng(0)
    interior = rng.random((12, 10, 8)) < 0.8
    origin, h = np.array([0.1, -0.2, 0.05]), 0.07
    for _ in range(500):
        a = origin + rng.random(3) * np.array([12, 10, 8]) * h
        b = a + rng.normal(size=3) * 2 * h
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.25 * h))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        index = np.floor((a + t * (b - a) - origin) / h)
        index = np.clip(index, 0, np.asarray(interior.shape) - 1).astype(np.int64)
        assert _samples_inside(interior, origin, h, a, b, n) == interior[tuple(index.T)].all()


def test_mirror_overlaps_count_as_the_reflected_slices_do():
    from forcerig.skeleton.symmetry import _mirror_overlaps

    rng = np.random.default_rng(0)
    for _ in range(20):
        interior = rng.random(tuple(int(n) for n in rng.integers(2, 15, 3))) < 0.4
        voxels = np.argwhere(interior)
        for axis in range(3):
            a = np.moveaxis(interior, axis, 0)
            n = a.shape[0]
            planes = np.arange(-2, 2 * n + 2)
            got = _mirror_overlaps(interior, voxels, axis, planes)
            for m, both in zip(planes, got):
                lo, hi = max(0, m - n + 1), min(n - 1, m)
                if hi < lo:
                    assert both == 0
                    continue
                ref = np.count_nonzero(a[lo:hi + 1] & a[m - lo:m - hi - 1 if m - hi > 0
                                                       else None:-1])
                assert both == ref


def test_voxel_adjacency_is_the_coo_construction():
    from scipy.sparse import coo_matrix

    from forcerig.skeleton import voxel_adjacency

    rng = np.random.default_rng(0)
    for order in ("c", "shuffled"):
        voxels = np.argwhere(rng.random((9, 7, 8)) < 0.3)
        if order == "shuffled":
            voxels = voxels[rng.permutation(len(voxels))]
        got = voxel_adjacency(voxels, 0.1)
        lo = voxels.min(axis=0) - 1
        lookup = np.full(tuple(voxels.max(axis=0) - lo + 2), -1)
        lookup[tuple((voxels - lo).T)] = np.arange(len(voxels))
        rows, cols, weights = [], [], []
        for offset in np.argwhere(np.ones((3, 3, 3), bool)) - 1:
            if offset.any():
                other = lookup[tuple((voxels - lo + offset).T)]
                rows.append(np.flatnonzero(other >= 0))
                cols.append(other[other >= 0])
                weights.append(np.full(len(cols[-1]), 0.1 * float(np.linalg.norm(offset))))
        ref = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                         shape=got.shape).tocsr()
        for name in ("indptr", "indices", "data"):
            np.testing.assert_array_equal(getattr(got, name), getattr(ref, name))
            assert getattr(got, name).dtype == getattr(ref, name).dtype


def test_arc_lengths_are_numpys_to_the_bit():
    from forcerig.skeleton import arc_lengths

    rng = np.random.default_rng(0)
    positions = rng.random((2000, 3)) * rng.choice([1e-3, 1.0, 1e3], (2000, 1))
    for length in list(range(1, 30)) + [500]:
        path = rng.integers(0, 2000, length)
        reference = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(positions[path], axis=0),
                                                        axis=1))]
        np.testing.assert_array_equal(arc_lengths(positions, path), reference)


# ------------------------------------------------------------------------------------------
# The bend kernel of place_chain_joints, against a plain-Python version
# ------------------------------------------------------------------------------------------

def _python_bend_cuts(points, interior, origin, h, tolerance):
    """Ramer-Douglas-Peucker as a recursion over halves, the chord tested on samples."""
    def inside(a, b):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.25 * h))) + 1)
        samples = a + np.linspace(0, 1, n)[:, None] * (b - a)
        index = np.clip(np.floor((samples - origin) / h).astype(int), 0,
                        np.array(interior.shape) - 1)
        return bool(interior[tuple(index.T)].all())

    def cuts(lo, hi):
        if hi - lo < 2:
            return []
        a, b = points[lo], points[hi]
        chord = b - a
        length = np.linalg.norm(chord)
        p = points[lo + 1:hi] - a
        across = p - np.outer(p @ chord / length ** 2, chord) if length > 0 else p
        distance = np.linalg.norm(across, axis=1)
        k = int(np.argmax(distance))
        if distance[k] > max(tolerance * length, h) or not inside(a, b):
            k += lo + 1
            return cuts(lo, k) + [k] + cuts(k, hi)
        return []

    return cuts(0, len(points) - 1)


def test_bend_cuts_match_a_recursion_over_halves():
    from forcerig.skeleton.joints import _bend_cuts

    rng = np.random.default_rng(0)
    h = 0.1
    interior = np.ones((40, 40, 40), dtype=bool)
    interior[20:, 20:, :] = False  # a notch that straight bones must not cross
    origin = np.zeros(3)
    # An L with its corner at (1, 1, 1): one cut there.
    leg = np.linspace(0, 1, 11)
    ell = np.concatenate([np.c_[leg, np.ones(11), np.ones(11)][:-1],
                          np.c_[np.ones(11), 1 + leg, np.ones(11)]])
    assert _bend_cuts(ell, np.ones((40, 40, 40), bool), origin, h, 0.15).tolist() == [10]
    for _ in range(50):
        steps = rng.normal(size=(int(rng.integers(3, 80)), 3)) * 0.05
        points = 1.0 + np.cumsum(steps, axis=0)
        got = _bend_cuts(points, interior, origin, h, 0.15).tolist()
        assert got == sorted(_python_bend_cuts(points, interior, origin, h, 0.15))


def test_interior_parts_are_the_labelled_parts():
    from forcerig.skeleton import thinned_graph
    from forcerig.skeleton.thinning import label as label_parts
    from forcerig.skeleton.steps import _interior_parts
    from forcerig.skeleton.thinning import KEEP_EVERY_END, thin

    spheres = trimesh.util.concatenate([
        trimesh.creation.icosphere(subdivisions=2, radius=0.3).apply_translation([x, 0, 0])
        for x in (0.0, 0.8)])
    for mesh in (spheres, trimesh.creation.icosphere(subdivisions=2, radius=0.3)):
        field = forcerig.force_field((mesh.vertices, mesh.faces), voxel_size=VOXEL)
        grid = field.grid
        magnitude = field.to_grid(np.asarray(field.magnitude, dtype=np.float64), fill=np.inf)
        graph = thinned_graph(field, thin(grid.interior, magnitude,
                                          np.zeros(grid.shape, dtype=bool),
                                          end_isolation=KEEP_EVERY_END))
        voxel_part, sizes = _interior_parts(field, graph)
        label, n = label_parts(grid.interior, 26)
        assert np.array_equal(voxel_part, label[tuple(grid.voxels.T)])
        assert np.array_equal(sizes, np.r_[0, np.bincount(label[grid.interior])[1:]])




def fluked_tail(thickness, span=0.8, chord=0.25):
    """A capsule along z (radius 0.12, ends at z = +-0.62) ending at +z in a flat crossbar
    ``thickness`` thick (along y), ``span`` long along x and ``chord`` along z: a tail's
    two equal flukes."""
    body = trimesh.creation.capsule(height=1.0, radius=0.12)
    fin = trimesh.creation.box((span, thickness, chord))
    fin.apply_translation((0, 0, 0.57 + chord / 2))
    return trimesh.util.concatenate([body, fin])


@pytest.mark.parametrize("thickness", [0.02, 0.03])
def test_a_tail_ending_in_two_flat_lobes_ends_at_the_fork(thickness, monkeypatch):
    # The flukes (about a voxel thick once scaled into the unit cube) thin to two twigs of
    # equal length leaving the tail's end. Without the sheet-fork rule one is pruned and the
    # other joins the tail, which runs on into one lobe (an asymmetric chain out to
    # |x| ~ 0.34); with it the tail's chain ends at the fork, on its axis.
    field = forcerig.force_field(fluked_tail(thickness), voxel_size=VOXEL)
    skeleton = skeletonize(field)
    with monkeypatch.context() as patch:
        patch.setattr(skeleton_steps, "SHEET_FORK_RATIO", 0.0)
        before = skeletonize(field)
    assert (np.abs(before.positions[:, 0]) > 0.15).any()
    assert_valid_tree(skeleton)
    assert np.abs(skeleton.positions[:, :2]).max() < VOXEL       # one chain along the axis
    assert skeleton.positions[:, 2].max() > 0.6                  # to the tail's end


def test_sheet_forks_keep_the_longest_twig_of_a_sheet():
    # A stem along x (thick: not a sheet) into a fork at x = 10 inside a sheet, whose two
    # twigs (lengths 3 and 6 voxels) lie in the sheet: the shorter goes, and the stem and
    # the longer twig join into one chain; with the stem in a sheet too, still one chain.
    from scipy.sparse import csr_matrix

    from forcerig.skeleton import Chain, ThinnedGraph, prune_sheet_forks

    stem = [(x, 0, 0) for x in range(11)]
    long_twig = [(10 + i, i, 0) for i in range(1, 7)]
    short_twig = [(10 - i, i, 0) for i in range(1, 4)]
    voxels = np.array(stem + long_twig + short_twig)
    n = len(voxels)
    shortest = np.where(np.arange(n) < 10, 3.0, 0.5)             # sheet half a voxel thick
    graph = ThinnedGraph(voxels=voxels, positions=voxels.astype(float), shortest=shortest,
                         force=np.ones(n), adjacency=csr_matrix((n, n)), voxel_size=1.0)
    spread = np.where(np.arange(n) < 10, 6.0, 8.0)              # ratios 2 (tube), 8 (sheet)
    chains = [Chain(0, 10, np.arange(11)), Chain(10, 16, np.r_[10, 11:17]),
              Chain(10, 19, np.r_[10, 17:20])]
    off = dict(balance=0.0, min_lobe=0.0, min_thickness=0.0)
    kept = prune_sheet_forks(graph, chains, spread, 4.0, **off)
    assert len(kept) == 1 and {kept[0].start, kept[0].end} == {0, 16}
    assert prune_sheet_forks(graph, chains, spread, 0.0, **off) == chains    # 0 disables
    # Two about equal twigs off a stem out of sheets (flukes): the stem ends at the fork.
    equal = [chains[0], chains[1], Chain(10, 19, np.r_[10, 17:20])]
    equal_twigs = prune_sheet_forks(graph, equal, spread, 4.0, balance=0.4, min_lobe=0.0,
                                    min_thickness=0.0)
    assert len(equal_twigs) == 1 and {equal_twigs[0].start, equal_twigs[0].end} == {0, 10}


def test_a_flat_plate_off_a_body_keeps_its_one_chain(monkeypatch):
    # A plate 0.7 long (x) and 0.3 wide (z), 2 voxels thick, off a capsule's side: one sheet
    # chain, no fork, which the sheet-fork rule leaves alone (as long as without it).
    body = trimesh.creation.capsule(height=1.0, radius=0.12)
    plate = trimesh.creation.box((0.7, 0.05, 0.3))
    plate.apply_translation((0.45, 0, 0))
    field = forcerig.force_field(trimesh.util.concatenate([body, plate]), voxel_size=VOXEL)
    skeleton = skeletonize(field)
    monkeypatch.setattr(skeleton_steps, "SHEET_FORK_RATIO", 0.0)
    without = skeletonize(field)
    assert np.array_equal(skeleton.positions, without.positions)
    in_plate = skeleton.positions[:, 0] > 0.15
    assert in_plate.sum() >= 2 and skeleton.positions[in_plate, 0].max() > 0.6


def test_a_loop_out_and_back_beside_itself_is_folded_and_a_ring_is_kept():
    # A closed chain from joint 0 out along x to x = 8 and back one voxel beside itself
    # encloses no hole: it becomes the leaf chain from 0 to its farthest point. A square
    # ring 8 voxels across (its far side 8 voxels away) stays a loop.
    from scipy.sparse import csr_matrix

    from forcerig.skeleton import Chain, ThinnedGraph, fold_flat_loops

    def graph_of(voxels):
        n = len(voxels)
        return ThinnedGraph(voxels=np.array(voxels), positions=np.array(voxels, float),
                            shortest=np.ones(n), force=np.ones(n),
                            adjacency=csr_matrix((n, n)), voxel_size=1.0)

    out_and_back = [(x, 0, 0) for x in range(9)] + [(x, 1, 0) for x in range(8, 0, -1)]
    path = np.r_[np.arange(len(out_and_back)), 0]
    folded = fold_flat_loops(graph_of(out_and_back), [Chain(0, 0, path)], 1.8)
    assert len(folded) == 1 and folded[0].start == 0 and folded[0].end in (8, 9)
    assert fold_flat_loops(graph_of(out_and_back), [Chain(0, 0, path)], 0.0)[0].end == 0
    ring = ([(x, 0, 0) for x in range(8)] + [(8, y, 0) for y in range(8)]
            + [(x, 8, 0) for x in range(8, 0, -1)] + [(0, y, 0) for y in range(8, 0, -1)])
    loop = Chain(0, 0, np.r_[np.arange(len(ring)), 0])
    assert fold_flat_loops(graph_of(ring), [loop], 1.8) == [loop]
