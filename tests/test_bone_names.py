"""Bones named by a standard, and a rig that says what it is: names from roles in every
convention (read back into the same roles), unique and mirrored; chain names for generic rigs
(nothing else changes); bone axes along the bones with mirrored rolls in the .glb's rest
(Khronos validator, Blender poses it as we do); names, roles and the body in the JSON, the .glb
and RigNet text; T and A poses recognised; the summary line; role accuracy for eval.

The humanoid rig is the bundled character rigged by today's pipeline, with roles assigned here
from its chains (a stand-in for the anatomy stage, which is not on main yet)."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import forcerig
from forcerig.body.frames import bone_frames, describe_body, rest_pose_of
from forcerig.body.names import (CONVENTIONS, chain_names, is_chain_name, joint_chains,
                                 name_bones, name_for, naming_for, naming_of, role_of,
                                 roles_of)
from forcerig.body.roles import (CORE_ROLES, humanoid_structure, limbless_structure,
                                 mirror_role, multilegged_structure, quadruped_structure,
                                 side_of, winged_structure)
from forcerig.cli import main
from forcerig.cli.commands import axis_label, body_line
from forcerig.core.errors import OptionError
from forcerig.core.results import Body, Skeleton
from forcerig.evaluate import evaluate_roles, role_accuracy
from forcerig.export import write
from forcerig.export.gltf import parse_glb, read_accessor, read_glb, write_glb
from forcerig.export.rignet import read_rignet
from forcerig.export.skeleton_json import read_skeleton_json

STRUCTURES = {
    "humanoid": [r for r, _ in humanoid_structure(fingers=True)] + ["jaw"],
    "quadruped": [r for r, _ in quadruped_structure(n_spine=3, n_neck=2, n_tail=4, jaw=True,
                                                    ears=True)],
    "winged": [r for r, _ in winged_structure(n_spine=3, n_neck=2, n_tail=3)],
    "multilegged": [r for r, _ in multilegged_structure(n_pairs=4, n_body=3)],
    "limbless": [r for r, _ in limbless_structure(n_body=8, fins=3)],
}
STRUCTURE_FUNCTIONS = {
    "humanoid": lambda: humanoid_structure(fingers=True),
    "quadruped": lambda: quadruped_structure(n_spine=3, n_neck=2, n_tail=4, jaw=True, ears=True),
    "winged": lambda: winged_structure(n_spine=3, n_neck=2, n_tail=3),
    "multilegged": lambda: multilegged_structure(n_pairs=4, n_body=3),
    "limbless": lambda: limbless_structure(n_body=8, fins=3),
}
UP, FRONT = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
LEFT = np.cross(UP, FRONT)                                 # +X: the character's left


# ---------------------------------------------------------------------------------------------
# Conventions


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("plan", sorted(STRUCTURES))
def test_every_role_round_trips_through_every_convention(plan, convention):
    for role in STRUCTURES[plan]:
        name = name_for(role, convention)
        assert role_of(name, plan) == role, (role, name)


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("plan", sorted(STRUCTURES))
def test_names_are_unique_and_mirrored(plan, convention):
    roles = STRUCTURES[plan]
    names = [name_for(r, convention) for r in roles]
    assert len(set(names)) == len(names)
    for role, name in zip(roles, names):
        assert name and not any(c.isspace() for c in name)          # RigNet text takes it
        if side_of(role) == "L":
            twin = name_for(mirror_role(role), convention)
            # The right twin is the left name with its side word or letter swapped.
            swapped = (name.replace("Left", "Right").replace("left", "right")
                       .replace("_l", "_r").replace(".L", ".R"))
            assert twin == swapped, (name, twin)


@pytest.mark.parametrize("convention", CONVENTIONS)
@pytest.mark.parametrize("plan", sorted(STRUCTURES))
def test_whole_skeletons_named_in_a_convention_read_back_into_their_roles(plan, convention):
    structure = STRUCTURE_FUNCTIONS[plan]()
    roles = [r for r, _ in structure]
    index = {r: k for k, r in enumerate(roles)}
    parents = [index[p] if p is not None else -1 for _, p in structure]
    # Positions: each joint below and beside its parent by its side, so heights order chains.
    rng = np.random.default_rng(7)
    positions = np.zeros((len(roles), 3))
    for k, (role, parent) in enumerate(structure):
        if parent is not None:
            sign = {"L": 1.0, "R": -1.0, None: 0.0}[side_of(role)]
            positions[k] = positions[index[parent]] + (0.1 * sign, -0.1, 0.0) \
                + rng.uniform(-0.01, 0.01, 3) * (sign != 0)
    names = [name_for(r, convention) for r in roles]
    assert roles_of(names, parents, positions, plan) == tuple(roles)


def test_the_tables_name_what_their_tools_expect():
    expect = {
        "mixamo": ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder",
                   "LeftArm", "LeftForeArm", "LeftHand", "LeftUpLeg", "LeftLeg", "LeftFoot",
                   "LeftToeBase", "LeftHandIndex1"],
        "unity": ["Hips", "Spine", "Chest", "UpperChest", "Neck", "Head", "LeftShoulder",
                  "LeftUpperArm", "LeftLowerArm", "LeftHand", "LeftUpperLeg", "LeftLowerLeg",
                  "LeftFoot", "LeftToes", "LeftIndexProximal"],
        "vrm": ["hips", "spine", "chest", "upperChest", "neck", "head", "leftShoulder",
                "leftUpperArm", "leftLowerArm", "leftHand", "leftUpperLeg", "leftLowerLeg",
                "leftFoot", "leftToes", "leftIndexProximal"],
        "ue": ["pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head", "clavicle_l",
               "upperarm_l", "lowerarm_l", "hand_l", "thigh_l", "calf_l", "foot_l", "ball_l",
               "index_01_l"],
        "blender": ["DEF-spine", "DEF-spine.001", "DEF-spine.002", "DEF-spine.003",
                    "DEF-spine.004", "DEF-spine.006", "DEF-shoulder.L", "DEF-upper_arm.L",
                    "DEF-forearm.L", "DEF-hand.L", "DEF-thigh.L", "DEF-shin.L", "DEF-foot.L",
                    "DEF-toe.L", "DEF-f_index.01.L"],
    }
    roles = ["hips", "spine", "chest", "upper_chest", "neck", "head", "shoulder.L",
             "upper_arm.L", "forearm.L", "hand.L", "thigh.L", "shin.L", "foot.L", "toe.L",
             "index1.L"]
    for convention, names in expect.items():
        assert [name_for(r, convention) for r in roles] == names
    assert name_for("thumb1.R", "vrm") == "rightThumbMetacarpal"
    assert name_for("little3.R", "mixamo") == "RightHandPinky3"
    # The package's scheme, for the other plans and the roles a convention lacks.
    assert [name_for(r, "forcerig") for r in ("front_upper_leg.L", "tail1", "wing2.R",
                                              "leg3_2.L", "back_foot.R", "spine2", "ear.L")] \
        == ["FrontUpperLeg.L", "Tail_01", "Wing_02.R", "Leg3_02.L", "BackFoot.R", "Spine_02",
            "Ear.L"]
    assert name_for("tail2", "mixamo") == "Tail_02" and name_for("jaw", "mixamo") == "Jaw"
    assert naming_for("humanoid") == "mixamo" and naming_for("quadruped") == "forcerig"
    assert naming_for("humanoid", "ue") == "ue" and naming_for("generic", "ue") == "generic"
    with pytest.raises(ValueError, match="naming convention"):
        name_for("hips", "maya")


def test_rigify_neck_and_head_are_read():
    assert role_of("DEF-spine.004") == "neck" and role_of("DEF-spine.006") == "head"
    assert role_of("DEF-spine.005") is None                      # Rigify's second neck bone
    assert role_of("Chest") == "chest" and role_of("upperChest") == "upper_chest"


# ---------------------------------------------------------------------------------------------
# Generic rigs: chains and sides


def _skeleton(positions, parents, roles=None):
    positions = np.asarray(positions, dtype=np.float64)
    n = len(positions)
    parents = np.asarray(parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.sort(np.stack([parents[child], child], axis=1), axis=1).reshape(-1, 2)
    return Skeleton(positions=positions, parents=parents,
                    names=("root",) + tuple(f"joint_{k:02d}" for k in range(1, n)),
                    surface_distance=np.zeros(n), force=np.zeros(n), edges=edges, roles=roles)


def test_chain_names_follow_chains_and_sides():
    # A trunk up from the root; two mirrored arms from its top; a tail straight back.
    positions = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0.5, 2, 0), (-0.5, 2, 0), (1, 2, 0),
                 (-1, 2, 0), (0, 0, -1)]
    parents = [-1, 0, 1, 2, 2, 3, 4, 0]
    named = name_bones(_skeleton(positions, parents))
    assert named.names == ("Spine_01", "Spine_02", "Spine_03", "Limb1_01.L", "Limb1_01.R",
                           "Limb1_02.L", "Limb1_02.R", "Limb2_01")
    assert all(is_chain_name(n) for n in named.names)
    assert joint_chains(parents) == [[0, 1, 2, 3, 5], [4, 6], [7]]      # no central preference
    # Facing -X instead: the arms are now in front and behind, central (the trunk goes on
    # into one), and the tail is on the right; the sides follow the body's axes.
    body = Body("generic", 1.0, UP, np.array([-1.0, 0.0, 0.0]))
    names = chain_names(_skeleton(positions, parents), body)
    assert (names[3], names[4], names[7]) == ("Spine_04", "Limb1_01", "Limb2_01.R")


def test_generic_naming_changes_only_names():
    skeleton = _skeleton([(0, 0, 0), (0, 1, 0), (1, 1, 0)], [-1, 0, 1])
    named = name_bones(skeleton, None)
    for field in ("positions", "parents", "surface_distance", "force", "edges"):
        assert getattr(named, field) is getattr(skeleton, field)
    assert named.roles is None and not any(re.match(r"joint_\d+", n) for n in named.names)


def test_roles_name_bones_and_role_less_joints_get_extra_chain_names():
    positions = [(0, 0, 0), (0, 1, 0), (0.5, 1, 0), (-0.5, 1, 0), (0.6, 1, 0)]
    skeleton = _skeleton(positions, [-1, 0, 1, 1, 2],
                         roles=("hips", "spine", "upper_arm.L", "upper_arm.R", None))
    body = Body("humanoid", 1.0, UP, FRONT)
    assert name_bones(skeleton, body).names == ("Hips", "Spine", "LeftArm", "RightArm",
                                                "Extra1_02.L")
    assert name_bones(skeleton, body, "ue").names[:4] == ("pelvis", "spine_01", "upperarm_l",
                                                         "upperarm_r")
    assert naming_of(skeleton, body) == "mixamo" and naming_of(skeleton, body, "vrm") == "vrm"
    assert naming_of(dataclasses.replace(skeleton, roles=(None,) * 5), body) == "generic"
    # The same role twice (a stage's mistake) still gives unique names.
    twice = dataclasses.replace(skeleton, roles=("hips", "spine", "spine", None, None))
    names = name_bones(twice, body).names
    assert len(set(names)) == len(names) and names[2] == "Spine_2"


# ---------------------------------------------------------------------------------------------
# Bone axes and rest poses


def _mirror(points):
    points = np.array(points, dtype=np.float64)
    points[..., 0] *= -1
    return points


def test_bone_frames_point_along_bones_and_mirror_between_sides():
    rng = np.random.default_rng(3)
    # A trunk and a random three-joint arm per side, the right arm the left one mirrored.
    arm = np.cumsum(rng.uniform(0.2, 1.0, (3, 3)) * (1, 0.5, 0.5), axis=0) + (0.1, 2, 0)
    positions = np.vstack([[(0, 0, 0), (0, 2, 0)], arm, _mirror(arm), [(0, 3, 0)]])
    parents = [-1, 0, 1, 2, 3, 1, 5, 6, 1]
    roles = (None, None, "a1.L", "a2.L", "a3.L", "a1.R", "a2.R", "a3.R", None)
    frames = bone_frames(positions, parents, UP, FRONT, roles)
    for frame in frames:                                       # right-handed rotations
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
        assert np.linalg.det(frame) == pytest.approx(1.0)
    for joint, child in ((2, 3), (3, 4), (5, 6), (6, 7), (0, 1)):
        bone = positions[child] - positions[joint]
        np.testing.assert_allclose(frames[joint][:, 1], bone / np.linalg.norm(bone), atol=1e-12)
    np.testing.assert_allclose(frames[4][:, 1], frames[3][:, 1], atol=1e-12)   # a leaf goes on
    mirror = np.diag([-1.0, 1.0, 1.0])
    for left, right in ((2, 5), (3, 6), (4, 7)):
        # Y and Z are mirrored, X is the mirrored X negated: symmetric rolls.
        np.testing.assert_allclose(frames[right], mirror @ frames[left] @ mirror, atol=1e-12)
        assert frames[left][:, 2] @ FRONT > 0                  # +Z toward the front
    # The chest aims at its central child (the neck), not at the arms.
    np.testing.assert_allclose(frames[1][:, 1], UP, atol=1e-12)


def _arms(angle_degrees, *, forward=0.0):
    """A stick humanoid whose upper arms point sideways and ``angle_degrees`` down."""
    a = np.radians(angle_degrees)
    direction = np.array([np.cos(a) * np.cos(np.radians(forward)), -np.sin(a),
                          np.cos(a) * np.sin(np.radians(forward))])
    shoulder = np.array([0.2, 1.5, 0.0])
    positions = [(0, 1, 0), (0, 1.5, 0), shoulder, shoulder + 0.3 * direction,
                 _mirror(shoulder), _mirror(shoulder + 0.3 * direction)]
    return _skeleton(positions, [-1, 0, 1, 2, 1, 4],
                     roles=("hips", "upper_chest", "upper_arm.L", "forearm.L", "upper_arm.R",
                            "forearm.R"))


@pytest.mark.parametrize("angle, forward, pose", [
    (0, 0, "T"), (15, 0, "T"), (-10, 0, "T"), (45, 0, "A"), (35, 10, "A"), (60, 0, "A"),
    (85, 0, "other"), (0, 70, "other"), (-40, 0, "other")])
def test_rest_pose_t_a_or_other(angle, forward, pose):
    body = Body("humanoid", 1.0, UP, FRONT)
    assert rest_pose_of(_arms(angle, forward=forward), body) == pose
    # The same figure lying along +Z, facing -Y: the pose is read against its own up.
    turn = Rotation.from_euler("x", 90, degrees=True)
    lying = _arms(angle, forward=forward)
    # (a copy: scipy's apply refuses a read-only buffer, and a skeleton's arrays are read-only)
    lying = dataclasses.replace(lying, positions=turn.apply(np.array(lying.positions)))
    assert rest_pose_of(lying, Body("humanoid", 1.0, turn.apply(UP), turn.apply(FRONT))) == pose
    assert rest_pose_of(_arms(angle), Body("quadruped", 1.0, UP, FRONT)) == "other"
    assert describe_body(body, _arms(angle, forward=forward), "unity").rest_pose == pose
    assert describe_body(None, _arms(0), "unity") is None


# ---------------------------------------------------------------------------------------------
# The bundled character as a humanoid


@pytest.fixture(scope="module")
def generic_rig():
    return forcerig.rig(forcerig.data.MALE_CASUAL, body="generic")


def _assign_roles(skeleton):
    """Roles for the bundled character from its chains: trunk hips, spine, neck, head; arms
    from the trunk's second joint; legs from the root, knee and ankle by height."""
    names = skeleton.names
    heights = skeleton.positions[:, 1]
    roles = [None] * skeleton.n_joints
    trunk = [names.index(f"Spine_{k:02d}") for k in range(1, 7)]
    for joint, role in zip(trunk, ("hips", "spine", "neck", None, "head", None)):
        roles[joint] = role
    for side in "LR":
        arm = sorted((j for j, n in enumerate(names) if n.startswith("Limb2_")
                      and n.endswith(side)), key=lambda j: names[j])
        for joint, role in zip(arm, ("shoulder", "upper_arm", "forearm", "hand")):
            roles[joint] = f"{role}.{side}"
        leg = sorted((j for j, n in enumerate(names) if n.startswith("Limb1_")
                      and n.endswith(side)), key=lambda j: names[j])
        roles[leg[0]] = f"thigh.{side}"
        roles[leg[-1]] = f"toe.{side}"
        roles[min(leg[1:-1], key=lambda j: abs(heights[j] - 1.34))] = f"shin.{side}"
        roles[min(leg[1:-1], key=lambda j: abs(heights[j] - 0.12))] = f"foot.{side}"
    return tuple(roles)


@pytest.fixture(scope="module")
def humanoid_rig(generic_rig):
    roles = _assign_roles(generic_rig.skeleton)
    body = Body("humanoid", 0.96, UP, FRONT)
    skeleton = name_bones(dataclasses.replace(generic_rig.skeleton, roles=roles), body)
    return dataclasses.replace(generic_rig, skeleton=skeleton,
                               body=describe_body(body, skeleton, naming_for("humanoid")))


def test_the_pipeline_names_a_generic_rig_by_chains_and_keeps_the_rest(generic_rig):
    from forcerig.binding.skinning import bind
    from forcerig.pipeline import skeletonize
    from forcerig.voxels.refine import binding_grid

    skeleton = generic_rig.skeleton
    assert all(is_chain_name(n) for n in skeleton.names) and skeleton.roles is None
    assert len(set(skeleton.names)) == skeleton.n_joints
    assert sum(n.endswith(".L") for n in skeleton.names) > 5
    assert sum(n.endswith(".L") for n in skeleton.names) >= sum(n.endswith(".R")
                                                                for n in skeleton.names) - 1
    # Today's pipeline, bit for bit, but for the names.
    field = generic_rig.field
    bare = skeletonize(field, generic_rig.options.skeleton)
    assert bare.names[0] == "root"
    np.testing.assert_array_equal(bare.positions, skeleton.positions)
    np.testing.assert_array_equal(bare.parents, skeleton.parents)
    binding = bind(field.model, bare, method=generic_rig.options.binding,
                   grid=binding_grid(field.grid, field.refined))
    np.testing.assert_array_equal(binding.joints, generic_rig.binding.joints)
    np.testing.assert_array_equal(binding.weights, generic_rig.binding.weights)


def test_the_humanoid_is_named_and_recognised(humanoid_rig):
    skeleton, body = humanoid_rig.skeleton, humanoid_rig.body
    named = dict(zip(skeleton.roles, skeleton.names))
    assert named["hips"] == "Hips" and named["forearm.L"] == "LeftForeArm"
    assert named["shin.R"] == "RightLeg" and named["toe.L"] == "LeftToeBase"
    # Left is the character's own: +X for a figure facing +Z with +Y up.
    assert skeleton.positions[skeleton.names.index("LeftHand"), 0] > 0.5
    assert body.rest_pose == "T" and body.naming == "mixamo"
    assert body_line(body, skeleton) == (f"body:      humanoid (0.96), up +Y, facing +Z, "
                                         f"{skeleton.n_joints} bones (mixamo), T-pose")
    assert body_line(None, skeleton) == f"body:      generic, {skeleton.n_joints} bones (generic)"
    assert axis_label([0, 0, -1]) == "-Z" and axis_label([0.6, 0.8, 0]) == "(0.60, 0.80, 0.00)"


def test_outputs_carry_names_roles_and_body(humanoid_rig, tmp_path):
    skeleton = humanoid_rig.skeleton
    # Skeleton JSON.
    write(humanoid_rig, tmp_path / "rig.json")
    data = json.loads((tmp_path / "rig.json").read_text())
    assert data["names"] == list(skeleton.names)
    assert data["roles"] == list(skeleton.roles) and None in data["roles"]
    assert data["body_plan"] == "humanoid" and data["up"] == [0, 1, 0]
    assert data["front"] == [0, 0, 1]
    assert data["body"]["rest_pose"] == "T" and data["body"]["naming"] == "mixamo"
    assert read_skeleton_json(tmp_path / "rig.json").roles == skeleton.roles
    # glTF: node names, roles and body read back.
    write(humanoid_rig, tmp_path / "rig.glb")
    back = read_glb(tmp_path / "rig.glb")
    assert back.skeleton.names == skeleton.names and back.skeleton.roles == skeleton.roles
    assert back.body.plan == "humanoid" and back.body.rest_pose == "T"
    np.testing.assert_array_equal(back.body.front, FRONT)
    np.testing.assert_allclose(back.skeleton.positions, skeleton.positions, atol=1e-5)
    # RigNet text: the names, one per joint line.
    write(humanoid_rig, tmp_path / "rig.txt")
    text = (tmp_path / "rig.txt").read_text()
    assert "joints LeftForeArm " in text and "hier Hips Spine" in text
    assert read_rignet(tmp_path / "rig.txt")[0].names == skeleton.names
    # A generic rig writes null roles and body.
    generic = dataclasses.replace(humanoid_rig, body=None,
                                  skeleton=dataclasses.replace(skeleton, roles=None))
    write(generic, tmp_path / "generic.json")
    data = json.loads((tmp_path / "generic.json").read_text())
    assert data["roles"] is None and data["body_plan"] is None and data["up"] is None


def test_the_humanoid_glb_rest_is_its_bone_frames_and_validates(humanoid_rig, tmp_path):
    from test_export import assert_valid

    path = tmp_path / "humanoid.glb"
    write_glb(humanoid_rig, path)
    assert_valid([path])
    document, blob = parse_glb(path.read_bytes(), str(path))
    nodes = document["nodes"]
    skeleton = humanoid_rig.skeleton
    world = []
    for j, parent in enumerate(skeleton.parents):
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(nodes[j]["rotation"]).as_matrix()
        local[:3, 3] = nodes[j]["translation"]
        world.append((world[parent] if parent >= 0 else np.eye(4)) @ local)
    world = np.array(world)
    frames = bone_frames(skeleton.positions, skeleton.parents, UP, FRONT, skeleton.roles)
    np.testing.assert_allclose(world[:, :3, :3], frames, atol=1e-5)
    index = {n: k for k, n in enumerate(skeleton.names)}
    # The forearm's +Y points at the hand; its left and right frames are mirrored.
    bone = skeleton.positions[index["LeftHand"]] - skeleton.positions[index["LeftForeArm"]]
    np.testing.assert_allclose(world[index["LeftForeArm"], :3, 1], bone / np.linalg.norm(bone),
                               atol=1e-5)
    mirror = np.diag([-1.0, 1.0, 1.0])
    for left, right in (("LeftArm", "RightArm"), ("LeftForeArm", "RightForeArm")):
        expected = mirror @ world[index[left], :3, :3] @ mirror
        # Mirrored up to the skeleton's own asymmetry (its legs differ: not compared).
        assert np.degrees(Rotation.from_matrix(expected.T @ world[index[right], :3, :3])
                          .magnitude()) < 10
    ibm = read_accessor(document, blob, document["skins"][0]["inverseBindMatrices"])
    np.testing.assert_allclose(ibm.reshape(-1, 4, 4).transpose(0, 2, 1) @ world,
                               np.broadcast_to(np.eye(4), world.shape), atol=1e-5)


@pytest.mark.slow
def test_blender_poses_the_humanoid_as_we_do_and_sees_our_bone_axes(humanoid_rig, tmp_path):
    from test_blender import run_probe

    from forcerig.motion.posing import axis_angle_matrix, pose

    path = tmp_path / "humanoid.glb"
    write_glb(humanoid_rig, path)
    axis, degrees = (0.0, 0.0, 1.0), 40.0
    report = run_probe(path, "LeftForeArm", axis, degrees)
    skeleton = humanoid_rig.skeleton
    assert sorted(report["bones"]) == sorted(skeleton.names)
    from scipy.spatial import cKDTree

    rest = np.array(report["rest"])
    _, ours = cKDTree(humanoid_rig.model.input_vertices).query(rest)
    expected = pose(humanoid_rig, {"LeftForeArm": axis_angle_matrix(axis, degrees)})[ours]
    np.testing.assert_allclose(np.array(report["posed"]), expected, atol=1e-4)
    # Blender's bones lie along our +Y (its bones point down their own Y axis).
    frames = bone_frames(skeleton.positions, skeleton.parents, UP, FRONT, skeleton.roles)
    for name, axes in report["bone_axes"].items():
        np.testing.assert_allclose(np.array(axes)[:, 1], frames[skeleton.names.index(name)][:, 1],
                                   atol=1e-4)


# ---------------------------------------------------------------------------------------------
# Options, command line


def test_names_option_is_checked(tmp_path, capsys):
    assert forcerig.RigOptions(names="unity").names == "unity"
    with pytest.raises(OptionError, match="names must be one of"):
        forcerig.RigOptions(names="maya")
    with pytest.raises(SystemExit) as exit_info:
        main(["rig", "x.obj", "--names", "maya"])
    assert exit_info.value.code == 2
    assert "--names" in capsys.readouterr().err


def test_cli_rig_prints_the_body_line_and_names_bones(tmp_path, capsys, monkeypatch):
    import trimesh

    monkeypatch.chdir(tmp_path)
    trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16]).export("capsule.obj")
    assert main(["rig", "capsule.obj", "-o", "capsule.json", "--names", "ue",
                 "--body", "generic"]) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "capsule.json").read_text())
    line = next(line for line in out.splitlines() if line.startswith("body:"))
    assert line.startswith("body:      generic (1.00), up ")
    assert line.endswith(f", {len(data['names'])} bones (generic)")
    assert data["names"][0] == "Spine_01" and data["options"]["names"] == "ue"


# ---------------------------------------------------------------------------------------------
# Role accuracy


def test_role_accuracy_counts_hits_misses_and_swaps():
    core = CORE_ROLES["humanoid"]
    rng = np.random.default_rng(11)
    reference = rng.uniform(-1, 1, (len(core), 3))
    scale = 2.0                                             # tolerance 0.1
    ours = reference + rng.normal(size=reference.shape) * 1e-3
    result = role_accuracy(core, ours, core, reference, scale)
    assert result["role_accuracy"] == 1.0 and result["roles_scored"] == 14
    assert result["side_swaps"] == 0 and result["role_misses"] == []
    # Move the left hand 0.11 away: a miss; swap both feet: two swaps.
    moved = ours.copy()
    moved[core.index("hand.L")] += (0.11, 0, 0)
    swapped = list(core)
    swapped[core.index("foot.L")], swapped[core.index("foot.R")] = "foot.R", "foot.L"
    result = role_accuracy(swapped, moved, core, reference, scale)
    assert result["role_hits"] == 11 and result["role_accuracy"] == pytest.approx(11 / 14)
    assert result["side_swaps"] == 2
    assert result["role_misses"] == ["foot.L", "foot.R", "hand.L"]
    assert result["role_errors"]["hand.L"] == pytest.approx(
        np.linalg.norm(moved[core.index("hand.L")] - reference[core.index("hand.L")]) / scale)
    # Roles we lack are misses; an artist rig without roles scores nothing.
    assert role_accuracy([None] * 14, ours, core, reference, scale)["role_accuracy"] == 0.0
    assert role_accuracy(core, ours, [None] * 14, reference, scale)["role_accuracy"] is None


def test_evaluate_roles_reads_any_convention():
    structure = humanoid_structure()
    roles = [r for r, _ in structure]
    index = {r: k for k, r in enumerate(roles)}
    parents = [index[p] if p is not None else -1 for _, p in structure]
    positions = np.zeros((len(roles), 3))
    for k, (role, parent) in enumerate(structure):
        if parent is not None:
            sign = {"L": 1.0, "R": -1.0, None: 0.0}[side_of(role)]
            positions[k] = positions[index[parent]] + (0.1 * sign, -0.1 if sign else 0.1, 0)
    biped = {"hips": "Bip01 Pelvis", "head": "Bip01 Head", "forearm.L": "Bip01 L Forearm",
             "upper_arm.L": "Bip01 L UpperArm", "hand.L": "Bip01 L Hand",
             "thigh.L": "Bip01 L Thigh", "shin.L": "Bip01 L Calf", "foot.L": "Bip01 L Foot"}
    biped.update({mirror_role(r): n.replace(" L ", " R ") for r, n in list(biped.items())
                  if side_of(r)})
    short = {"upper_arm.L": "lshldr", "forearm.L": "lelbo", "hand.L": "lhand",
             "thigh.L": "lthigh", "shin.L": "lknee", "foot.L": "lfoot", "hips": "hips",
             "head": "head"}
    short.update({mirror_role(r): "r" + n[1:] for r, n in list(short.items()) if side_of(r)})
    for table in (biped, short):
        names = [table.get(r, f"Bone{k:03d}") for k, r in enumerate(roles)]
        reference = _skeleton(positions, parents)
        reference = dataclasses.replace(reference, names=tuple(names))
        ours = _skeleton(positions + 0.01, parents, roles=tuple(roles))
        result = evaluate_roles(ours, reference, 1.0, predicted_plan="humanoid")
        assert result["body_plan_reference"] == "humanoid"
        assert result["roles_scored"] == 14 and result["role_accuracy"] == 1.0, result
    # Our own generic rigs: no roles and plan generic, whatever their chain names say.
    generic = name_bones(_skeleton(positions, parents))
    result = evaluate_roles(generic, reference, 1.0)
    assert result["body_plan"] == "generic" and result["role_accuracy"] == 0.0
