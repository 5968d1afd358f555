"""Reading bone names into roles (forcerig.body.names)."""

import numpy as np
import pytest

from forcerig.body.names import read_plan, role_of, roles_of


@pytest.mark.parametrize("name, role", [
    # Mixamo (with and without the namespace)
    ("mixamorig:LeftForeArm", "forearm.L"), ("mixamorig:Hips", "hips"),
    ("LeftUpLeg", "thigh.L"), ("RightLeg", "shin.R"), ("LeftToeBase", "toe.L"),
    ("LeftShoulder", "shoulder.L"), ("LeftArm", "upper_arm.L"), ("LeftHandIndex1", "index1.L"),
    ("RightHandThumb3", "thumb3.R"), ("Spine", "spine"), ("Spine1", "chest"),
    ("Spine2", "upper_chest"), ("HeadTop_End", None), ("LeftToe_End", None),
    # Unity HumanBodyBones
    ("LeftLowerArm", "forearm.L"), ("UpperChest", "spine"), ("LeftToes", "toe.L"),
    ("LeftUpperLeg", "thigh.L"), ("RightLowerLeg", "shin.R"), ("LeftIndexProximal", "index1.L"),
    ("LeftThumbProximal", "thumb1.L"), ("LeftLittleDistal", "little3.L"),
    # VRM 1.0 (thumb proximal is the second thumb joint)
    ("leftUpperArm", "upper_arm.L"), ("rightHand", "hand.R"), ("leftThumbMetacarpal", "thumb1.L"),
    ("leftThumbProximal", "thumb2.L"), ("leftRingIntermediate", "ring2.L"),
    # Unreal
    ("upperarm_l", "upper_arm.L"), ("calf_r", "shin.R"), ("ball_l", "toe.L"),
    ("spine_01", "spine"), ("spine_03", "upper_chest"), ("pelvis", "hips"),
    ("clavicle_l", "shoulder.L"), ("neck_01", "neck"), ("index_02_r", "index2.R"),
    ("index_04_leaf_l", None),
    # Blender / Rigify
    ("DEF-upper_arm.L", "upper_arm.L"), ("DEF-forearm.L", "forearm.L"),
    ("DEF-thigh.R", "thigh.R"), ("DEF-spine.003", "upper_chest"), ("DEF-spine", "hips"),
    ("DEF-f_index.02.L", "index2.L"), ("DEF-thumb.01.R", "thumb1.R"),
    # Quaternius, KayKit, Biped, short names, the glTF fox
    ("UpperArm.L", "upper_arm.L"), ("LowerLeg.R", "shin.R"), ("Foot.L", "foot.L"),
    ("upperarm.l", "upper_arm.L"), ("lowerarm.l", "forearm.L"), ("wrist.l", "hand.L"),
    ("upperleg.l", "thigh.L"), ("Bip01 L Forearm", "forearm.L"), ("Bip01 Pelvis", "hips"),
    ("Bip01 R Thigh", "thigh.R"), ("Bip01 L Finger11", "index2.L"), ("Bip01 L Finger0", "thumb1.L"),
    ("lelbo", "forearm.L"), ("rknee", "shin.R"), ("lshldr", "upper_arm.L"), ("lhip", "thigh.L"),
    ("rwrist", "hand.R"), ("b_LeftForeArm_010", "forearm.L"), ("l-thigh", "thigh.L"),
    ("r-forearm", "forearm.R"), ("L.UpperLeg", "thigh.L"),
    # Helpers and meaningless names
    ("PoleTarget.L", None), ("IK-foot.l", None), ("handslot.r", None), ("Bone.012", None),
    ("Joint17", None), ("node3", None), ("root", None), ("kneeIK.l", None),
    ("webxr-thumb-tip", None),
])
def test_role_of_humanoid_names(name, role):
    assert role_of(name) == role


@pytest.mark.parametrize("name, plan, role", [
    ("FrontUpLeg.L", None, "front_upper_leg.L"), ("BackLowerLeg.R", None, "back_lower_leg.R"),
    ("Front_Leg_Upper_L", None, "front_upper_leg.L"), ("Tail3", None, "tail3"),
    ("Wing2.L", None, "wing2.L"), ("LeftForeArm", "quadruped", "front_lower_leg.L"),
    ("LeftUpLeg", "quadruped", "back_upper_leg.L"), ("LeftArm", "winged", "wing1.L"),
    ("Front_Leg_Upper_L", "humanoid", "upper_arm.L"), ("Spine1", "quadruped", "spine1"),
    ("Neck2", "quadruped", "neck2"), ("TopLeg2.R", "multilegged", "leg1_2.R"),
    ("MidLeg3.L", "multilegged", "leg2_3.L"), ("LeftForeArm", "generic", None),
])
def test_role_of_depends_on_the_plan(name, plan, role):
    assert role_of(name, plan) == role


def test_role_of_refuses_an_unknown_plan():
    with pytest.raises(ValueError, match="unknown body plan"):
        role_of("Hips", "robot")


def _chain(spec):
    """(names, parents, positions) from rows (name, parent name or None, (x, y, z))."""
    names = [row[0] for row in spec]
    index = {n: i for i, n in enumerate(names)}
    parents = [-1 if row[1] is None else index[row[1]] for row in spec]
    positions = np.array([row[2] for row in spec], dtype=float)
    return names, parents, positions


def test_cmu_shoulder_below_a_collar_is_the_upper_arm():
    names, parents, positions = _chain([
        ("Hips", None, (0, 1, 0)), ("Spine", "Hips", (0, 1.2, 0)),
        ("LeftCollar", "Spine", (0.05, 1.4, 0)), ("LeftShoulder", "LeftCollar", (0.2, 1.4, 0)),
        ("LeftElbow", "LeftShoulder", (0.5, 1.4, 0)), ("LeftWrist", "LeftElbow", (0.75, 1.4, 0)),
    ])
    assert roles_of(names, parents, positions) == (
        "hips", "spine", "shoulder.L", "upper_arm.L", "forearm.L", "hand.L")


def test_mixamo_shoulder_is_the_clavicle():
    names, parents, positions = _chain([
        ("Hips", None, (0, 1, 0)), ("LeftShoulder", "Hips", (0.05, 1.4, 0)),
        ("LeftArm", "LeftShoulder", (0.2, 1.4, 0)), ("LeftForeArm", "LeftArm", (0.5, 1.4, 0)),
        ("LeftHand", "LeftForeArm", (0.75, 1.4, 0)),
    ])
    assert roles_of(names, parents, positions) == (
        "hips", "shoulder.L", "upper_arm.L", "forearm.L", "hand.L")


def test_quadruped_hind_leg_reads_by_order_from_the_hip():
    # Quaternius 2021 animals: BackShoulder (pelvis side), BackLeg (hip), BackUpperLeg (stifle),
    # BackLowerLeg (hock), and the foot as a separate IK root (FFB).
    names, parents, positions = _chain([
        ("Back", None, (0, 1.0, 0)),
        ("BackShoulder.L", "Back", (0.1, 1.0, 0)), ("BackLeg.L", "BackShoulder.L", (0.2, 1.0, 0)),
        ("BackUpperLeg.L", "BackLeg.L", (0.2, 0.7, 0.1)),
        ("BackLowerLeg.L", "BackUpperLeg.L", (0.2, 0.4, -0.1)),
        ("FFB.L", None, (0.2, 0.0, 0)),
        ("Torso", "Back", (0, 1.0, 1)), ("FrontShoulder.L", "Torso", (0.1, 0.9, 1)),
        ("FrontUpperLeg.L", "FrontShoulder.L", (0.2, 0.9, 1)),
        ("FrontLowerLeg.L", "FrontUpperLeg.L", (0.2, 0.45, 1)), ("FF.L", None, (0.2, 0.0, 1)),
        ("Head", "Torso", (0, 1.3, 1.5)),
    ])
    assert roles_of(names, parents, positions) == (
        "hips", None, "back_upper_leg.L", "back_lower_leg.L", "back_foot.L", "back_toe.L",
        "spine1", "shoulder.L", "front_upper_leg.L", "front_lower_leg.L", "front_foot.L",
        "head")
    assert read_plan(names, parents, positions) == "quadruped"


def test_an_ambiguous_girdle_is_found_by_the_first_drop():
    # Older Quaternius animals: FrontLeg.R (girdle, across) then FrontUpLeg.R (hip, down).
    names, parents, positions = _chain([
        ("Body", None, (0, 1, 0)), ("Hips", "Body", (0, 1.1, -0.5)),
        ("BackLeg.R", "Body", (-0.1, 1, -0.5)), ("BackUpLeg.R", "BackLeg.R", (-0.3, 1, -0.5)),
        ("BackLowLeg.R", "BackUpLeg.R", (-0.3, 0.5, -0.6)), ("BackFoot.R", None, (-0.3, 0, -0.6)),
        ("FrontLeg.R", "Body", (-0.1, 1, 0.5)), ("FrontUpLeg.R", "FrontLeg.R", (-0.3, 1, 0.5)),
        ("FrontLowLeg.R", "FrontUpLeg.R", (-0.3, 0.5, 0.5)), ("FrontFoot.R", None, (-0.3, 0, 0.5)),
    ])
    assert roles_of(names, parents, positions) == (
        None, "hips", None, "back_upper_leg.R", "back_lower_leg.R", "back_foot.R",
        "shoulder.R", "front_upper_leg.R", "front_lower_leg.R", "front_foot.R")


def test_front_limbs_far_above_the_ground_are_arms():
    names, parents, positions = _chain([
        ("Hips", None, (0, 1, 0)),
        ("Back_Leg_Upper_L", "Hips", (0.2, 1, 0)), ("Back_Leg_Lower_L", "Back_Leg_Upper_L", (0.2, 0.5, 0.1)),
        ("Back_Leg_Ankle_L", "Back_Leg_Lower_L", (0.2, 0.05, 0)),
        ("Spine_1", "Hips", (0, 1.3, 0.2)),
        ("Front_Leg_Upper_L", "Spine_1", (0.2, 1.4, 0.3)),
        ("Front_Leg_Lower_L", "Front_Leg_Upper_L", (0.4, 1.4, 0.3)),
        ("Hand_L", "Front_Leg_Lower_L", (0.6, 1.4, 0.3)),
    ])
    assert read_plan(names, parents, positions) == "humanoid"
    assert roles_of(names, parents, positions) == (
        "hips", "thigh.L", "shin.L", "foot.L", "spine", "upper_arm.L", "forearm.L", "hand.L")
    # Given the plan, the same limbs are front legs.
    assert roles_of(names, parents, positions, "quadruped")[5:] == (
        "front_upper_leg.L", "front_lower_leg.L", "front_foot.L")


def test_spine_chains_and_duplicates():
    # Quaternius 2022: Root > Body > Hips > Abdomen > Torso > Chest; KayKit's wrist > hand.
    names, parents, positions = _chain([
        ("Body", None, (0, 1.05, 0)), ("Hips", "Body", (0, 1, 0)),
        ("Abdomen", "Hips", (0, 1.1, 0)), ("Torso", "Abdomen", (0, 1.2, 0)),
        ("Chest", "Torso", (0, 1.3, 0)), ("Neck", "Chest", (0, 1.5, 0)),
        ("Head", "Neck", (0, 1.6, 0)),
        ("upperarm.l", "Chest", (0.2, 1.4, 0)), ("lowerarm.l", "upperarm.l", (0.5, 1.4, 0)),
        ("wrist.l", "lowerarm.l", (0.7, 1.4, 0)), ("hand.l", "wrist.l", (0.75, 1.4, 0)),
    ])
    assert roles_of(names, parents, positions) == (
        None, "hips", "spine", "chest", "upper_chest", "neck", "head",
        "upper_arm.L", "forearm.L", "hand.L", None)


def test_four_joint_fingers_start_at_the_metacarpal():
    names, parents, positions = _chain([
        ("Wrist.L", None, (0, 0, 0)), ("Index1.L", "Wrist.L", (0.1, 0, 0)),
        ("Index2.L", "Index1.L", (0.2, 0, 0)), ("Index3.L", "Index2.L", (0.3, 0, 0)),
        ("Index4.L", "Index3.L", (0.4, 0, 0)),
    ])
    assert roles_of(names, parents, positions, "humanoid") == (
        "hand.L", None, "index1.L", "index2.L", "index3.L")


def test_tail_and_ear_chains_number_from_the_root():
    names, parents, positions = _chain([
        ("Hips", None, (0, 1, 0)), ("Tail_Base", "Hips", (0, 1, -0.2)),
        ("Tail_Mid", "Tail_Base", (0, 1, -0.4)), ("Tail_Mid.001", "Tail_Mid", (0, 1, -0.6)),
        ("Head", "Hips", (0, 1.2, 1)), ("Ear1.L", "Head", (0.1, 1.3, 1)),
        ("Ear2.L", "Ear1.L", (0.1, 1.4, 1)),
    ])
    assert roles_of(names, parents, positions, "quadruped") == (
        "hips", "tail1", "tail2", "tail3", "head", "ear.L", None)


def test_limbless_and_multilegged_bodies():
    names, parents, positions = _chain([
        ("Root", None, (0, 0, 0)), ("Spine1", "Root", (0, 0, -1)), ("Tail", "Spine1", (0, 0, -2)),
        ("Face", "Root", (0, 0, 1)), ("TopFlipper.L", "Root", (0.5, 0, 0)),
        ("BottomFlipper.L", "Root", (0.5, -0.2, 0)),
    ])
    assert read_plan(names, parents, positions) == "limbless"
    assert roles_of(names, parents, positions) == (
        "body1", "body2", "body3", "head", "fin1.L", "fin2.L")
    names, parents, positions = _chain([
        ("Thorax", None, (0, 1, 0)), ("Head", "Thorax", (0, 1, 1)),
        ("TopLeg1.R", "Thorax", (-0.1, 1, 0.5)), ("TopLeg2.R", "TopLeg1.R", (-0.3, 0.8, 0.5)),
        ("MidLeg1.R", "Thorax", (-0.1, 1, 0)), ("BottomLeg1.R", "Thorax", (-0.1, 1, -0.5)),
    ])
    assert read_plan(names, parents, positions) == "multilegged"
    assert roles_of(names, parents, positions) == (
        "body1", "head", "leg1_1.R", "leg1_2.R", "leg2_1.R", "leg3_1.R")


def test_unreadable_names_and_non_deforming_joints_give_no_role():
    names, parents, positions = _chain([
        ("Bone", None, (0, 0, 0)), ("Bone.001", "Bone", (0, 1, 0)),
    ])
    assert read_plan(names, parents, positions) == "generic"
    assert roles_of(names, parents, positions) == (None, None)
    names, parents, positions = _chain([
        ("Hips", None, (0, 1, 0)), ("Head", "Hips", (0, 2, 0)),
    ])
    assert roles_of(names, parents, positions, "humanoid", deforming=[True, False]) == (
        "hips", None)


def test_roles_of_checks_its_arrays():
    with pytest.raises(ValueError, match="2 names but 1 parents"):
        roles_of(["Hips", "Head"], [-1], [[0, 0, 0], [0, 1, 0]])
