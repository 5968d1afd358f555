"""Motion clips and retargeting (issue 20): readers (BVH as motion capture writes it, glTF, the
shipped library), the retargeting's invariants (round trip, scale, rest alignment, unmapped
bones, loops, planted feet) and its refusals."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forcerig.core.errors import InputError
from forcerig.motion.bvh import bvh_text, parse_bvh, read_bvh
from forcerig.motion.clip import rotation_part
from forcerig.motion.library import library_entries
from forcerig.motion.read import read_bone_map, read_clip, read_clips
from forcerig.motion.retarget import (FOOT_BAND, Target, _foot_locks, _two_bone, retarget,
                                      retarget_joints)

HERE = os.path.dirname(os.path.abspath(__file__))
CMU = os.path.join(HERE, "data", "cmu_like_walk.bvh")


def own_target(clip, scale=1.0):
    """The skeleton a clip was made on, as a target (optionally scaled)."""
    bind, _ = clip.rest_world()
    bind = bind.copy()
    bind[:, :3, 3] *= scale
    return Target(names=clip.names, parents=clip.parents, roles=clip.roles, bind=bind,
                  plan=clip.plan, source="own")


def world_turns(clip):
    """``(f, n, 3, 3)`` world rotation of each bone relative to the reference pose."""
    rest, _ = clip.rest_world()
    return rotation_part(clip.world()) @ np.swapaxes(rotation_part(rest), -1, -2)[None]


def angle_between(a, b):
    """Degrees between rotation matrices ``(..., 3, 3)``."""
    n = int(np.prod(a.shape[:-2]))
    return np.degrees((Rotation.from_matrix(a.reshape(n, 3, 3)).inv()
                       * Rotation.from_matrix(b.reshape(n, 3, 3))).magnitude())


def motion_turns(motion):
    return Rotation.from_quat(motion.rotations.reshape(-1, 4)).as_matrix().reshape(
        motion.rotations.shape[:2] + (3, 3))


# ---- the library ---------------------------------------------------------------------------

def test_library_lists_walk_run_idle_jump_wave_with_plans_and_licences():
    entries = library_entries()
    humanoid = {e.name for e in entries if e.plan == "humanoid"}
    assert {"walk", "run", "idle", "jump", "wave"} <= humanoid
    assert {"walk", "gallop"} <= {e.name for e in entries if e.plan == "quadruped"}
    for e in entries:
        assert os.path.isfile(e.file) and "CC0" in e.licence
    folder = os.path.dirname(entries[0].file)
    size = sum(os.path.getsize(os.path.join(folder, f)) for f in os.listdir(folder))
    assert size < 5 * 2 ** 20


@pytest.mark.parametrize("entry", library_entries(), ids=lambda e: f"{e.plan}-{e.name}")
def test_shipped_clip_round_trips_onto_its_own_skeleton(entry):
    clip = read_clip(entry.name, plan=entry.plan)
    assert clip.plan == entry.plan and "hips" in clip.roles
    motion = retarget(clip, own_target(clip), root_motion=False)
    bind, rest = clip.rest_world()
    got = motion_turns(motion) @ rotation_part(bind)[None]
    assert angle_between(got, rotation_part(clip.world())).max() < 0.1
    height = np.ptp(rest, axis=0).max()
    assert np.abs(motion.positions - clip.world()[..., :3, 3]).max() < 1e-4 * height


def test_a_shipped_name_picks_the_plan_asked_for():
    assert read_clip("walk").plan == "humanoid"
    assert read_clip("walk", plan="quadruped").plan == "quadruped"
    with pytest.raises(InputError, match="neither a clip file nor a shipped clip.*walk"):
        read_clip("moonwalk")


# ---- BVH -----------------------------------------------------------------------------------

def test_cmu_like_bvh_reads_as_it_comes():
    clip = read_bvh(CMU)
    assert clip.fps == 120.0 and clip.n_frames == 129
    with open(CMU, "rb") as handle:
        assert b"\r\n" in handle.read(200)
    clip = read_clip(CMU)
    roles = dict(zip(clip.names, clip.roles))
    assert clip.plan == "humanoid" and np.allclose(clip.up, [0, 1, 0])
    # hip offset joints at the pelvis centre get no role; the collar is the shoulder girdle,
    # CMU's "LeftShoulder" the upper arm; End Sites are bones of their own with no role
    assert roles["LHipJoint"] is None and roles["LeftUpLeg"] == "thigh.L"
    assert roles["LeftLeg"] == "shin.L" and roles["LeftFoot"] == "foot.L"
    assert roles["LeftCollar"] == "shoulder.L" and roles["LeftShoulder"] == "upper_arm.L"
    assert roles["LeftElbow"] == "forearm.L" and roles["RightWrist"] == "hand.R"
    assert roles["Head_end"] is None and clip.parents[clip.names.index("Head_end")] == \
        clip.names.index("Head")


def test_cmu_like_bvh_retargets_back_onto_the_skeleton_it_came_from():
    """The fixture is the shipped walk on a CMU skeleton (inches, 120 fps, ZXY): retargeted
    onto the walk's own skeleton its limbs point where the walk's do."""
    walk = read_clip("walk")
    cmu = read_clip(CMU)
    target = own_target(walk)
    motion = retarget(cmu, target, root_motion=False)
    reference = walk.resampled(120.0).world()[..., :3, 3]
    at = {r: k for k, r in enumerate(walk.roles) if r}
    for a, b in [("thigh.L", "shin.L"), ("shin.R", "foot.R"), ("upper_arm.L", "forearm.L"),
                 ("forearm.R", "hand.R")]:
        u = motion.positions[:, at[b]] - motion.positions[:, at[a]]
        v = reference[:, at[b]] - reference[:, at[a]]
        cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.01
    height = np.ptp(reference[0], axis=0).max()
    assert np.abs(motion.positions[:, at["hips"]] - reference[:, at["hips"]]).max() < 0.01 * height


@pytest.mark.parametrize("order, unit", [("ZXY", 1 / 0.0254), ("ZYX", 100.0), ("XYZ", 1.0),
                                         ("YZX", 1.0)])
def test_bvh_written_and_read_back_is_the_same_motion(order, unit):
    clip = read_clip("run")
    back = parse_bvh(bvh_text(clip, order=order, scale=unit), "run.bvh")
    names = [n for n in back.names if n in clip.names]
    ours = [clip.names.index(n) for n in names]
    theirs = [back.names.index(n) for n in names]
    height = np.ptp(clip.rest_world()[1], axis=0).max()
    positions = back.world()[..., :3, 3][:, theirs] / unit
    assert np.abs(positions - clip.world()[..., :3, 3][:, ours]).max() < 1e-5 * height
    assert angle_between(rotation_part(back.world())[:, theirs],
                         world_turns(clip)[:, ours]).max() < 1e-3
    assert "CHANNELS 3" in bvh_text(clip, order=order)   # joints that do not slide


def test_three_channel_root_and_several_roots():
    text = """HIERARCHY
ROOT a
{
  OFFSET 0 1 0
  CHANNELS 3 Yrotation Xrotation Zrotation
  JOINT b { OFFSET 0 1 0 CHANNELS 3 Zrotation Xrotation Yrotation End Site { OFFSET 0 1 0 } }
}
ROOT c
{
  OFFSET 2 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
}
MOTION
Frames: 2
Frame Time: 0.0416667
0 0 0  90 0 0  5 6 7 0 0 0
90 0 0  0 0 0  1 2 3 0 90 0
"""
    clip = parse_bvh(text, "two.bvh")
    assert clip.names == ("a", "b", "b_end", "c") and list(clip.parents) == [-1, 0, 1, -1]
    assert clip.fps == 24.0
    world = clip.world()
    # frame 0: b turned 90 degrees about z: its end site goes from +y to -x
    np.testing.assert_allclose(world[0, 2, :3, 3], [-1, 2, 0], atol=1e-12)
    # frame 1: a turned 90 degrees about y: b's offset (0, 1, 0) stays, the end too
    np.testing.assert_allclose(world[1, 2, :3, 3], [0, 3, 0], atol=1e-12)
    # position channels replace the offset
    np.testing.assert_allclose(world[0, 3, :3, 3], [5, 6, 7])
    np.testing.assert_allclose(world[1, 3, :3, 3], [1, 2, 3])


@pytest.mark.parametrize("text, message", [
    ("", "is not a BVH file"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\n", "no MOTION section"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n",
     "expected a number for a's OFFSET"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Wrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.1\n0\n", "unknown channel 'Wrotation'"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation Xrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.1\n0 0\n", "repeats a rotation axis"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\n"
     "Frames: 2\nFrame Time: 0.1\n0 0 0\n", "declares 2 frames of 3 channels"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0\n0\n", "Frame Time is 0"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.1\nabc\n", "not a number: 'abc'"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\n"
     "Frame Time: 0.1\nnan\n", "not finite"),
    ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nJOINT\nMOTION\n", "ends early"),
])
def test_malformed_bvh_is_refused_with_what_is_wrong(tmp_path, text, message):
    path = tmp_path / "bad.bvh"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as caught:
        read_clip(path)
    assert str(path) in str(caught.value)


def test_unreadable_clip_files_are_refused(tmp_path):
    with pytest.raises(InputError, match="no such clip file"):
        read_clip(tmp_path / "missing.bvh")
    (tmp_path / "clip.txt").write_text("x")
    with pytest.raises(InputError, match="not a clip forcerig reads"):
        read_clip(tmp_path / "clip.txt")
    (tmp_path / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00")
    with pytest.raises(InputError):
        read_clip(tmp_path / "broken.glb")
    with pytest.raises(InputError, match="needs Blender"):
        (tmp_path / "take.fbx").write_bytes(b"Kaydara FBX Binary  \x00")
        read_clip(tmp_path / "take.fbx")


# ---- retargeting ---------------------------------------------------------------------------

def test_a_scaled_skeleton_gets_the_same_rotations_and_scaled_positions():
    """Root travel is scaled by the hip-height ratio: on the clip's skeleton made twice as
    large, rotations are unchanged and every position doubles."""
    clip = read_clip("walk")
    small = retarget(clip, own_target(clip))
    large = retarget(clip, own_target(clip, 2.0))
    assert np.isclose(large.scale, 2.0)
    assert angle_between(motion_turns(large), motion_turns(small)).max() < 1e-6
    np.testing.assert_allclose(large.positions, 2.0 * small.positions, atol=1e-9)


def a_pose_target(clip, degrees=40.0):
    """The clip's skeleton with its arms lowered by ``degrees`` at rest (an A-pose)."""
    target = own_target(clip)
    positions = target.positions.copy()
    parents = np.asarray(target.parents)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        shoulder = target.roles.index(f"upper_arm.{side}")
        turn = Rotation.from_rotvec([0.0, 0.0, -sign * np.radians(degrees)])
        for j in range(len(positions)):
            k = j
            while k >= 0 and k != shoulder:
                k = int(parents[k])
            if k == shoulder and j != shoulder:
                positions[j] = positions[shoulder] + turn.apply(positions[j] - positions[shoulder])
    bind = np.repeat(np.eye(4)[None], len(positions), axis=0)
    bind[:, :3, 3] = positions
    return dataclasses.replace(target, bind=bind)


def test_rest_poses_are_aligned_t_against_a():
    """The walk's skeleton holds its arms out; a rig with its arms lowered 40 degrees at rest
    still moves its arms the way the clip's point, frame by frame."""
    clip = read_clip("walk")
    turned = a_pose_target(clip)
    motion = retarget(clip, turned)
    straight = retarget(clip, own_target(clip))
    at = {r: k for k, r in enumerate(clip.roles) if r}
    for a, b in [("upper_arm.L", "forearm.L"), ("forearm.R", "hand.R")]:
        u = motion.positions[:, at[b]] - motion.positions[:, at[a]]
        v = straight.positions[:, at[b]] - straight.positions[:, at[a]]
        cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-4
    # and the rest alignment turns the rig's lowered arm onto the clip's
    arm, elbow = at["upper_arm.L"], at["forearm.L"]
    lowered = turned.positions[elbow] - turned.positions[arm]
    level = clip.rest_world()[1][elbow] - clip.rest_world()[1][arm]
    offset = Rotation.from_quat(motion.offsets[arm])
    np.testing.assert_allclose(offset.apply(lowered / np.linalg.norm(lowered)),
                               level / np.linalg.norm(level), atol=1e-9)
    assert np.degrees(offset.magnitude()) > 20.0


def test_unmapped_bones_stay_at_rest_relative_to_their_parent():
    clip = read_clip("walk")
    target = own_target(clip)
    # a helper bone under the chest with a name no clip bone has and no role
    chest = target.roles.index("chest")
    bind = np.concatenate([target.bind, target.bind[chest][None]])
    bind[-1, :3, 3] += [0.0, 0.1, 0.05]
    helper = Target(names=target.names + ("prop_socket",),
                    parents=np.r_[target.parents, chest], roles=target.roles + (None,),
                    bind=bind, plan="humanoid")
    motion = retarget(clip, helper)
    local, translation = motion.local(helper.parents)
    assert np.degrees(Rotation.from_quat(local[:, -1]).magnitude()).max() < 1e-9
    np.testing.assert_allclose(translation[:, -1], np.broadcast_to([0.0, 0.1, 0.05],
                                                                   translation[:, -1].shape),
                               atol=1e-12)


def test_looping_clips_stay_looping():
    for name in ("walk", "run", "idle"):
        clip = read_clip(name)
        target = a_pose_target(clip, 20.0)
        motion = retarget(clip, target, root_motion=False)
        assert motion.loop
        # the seam (last frame to first) is no larger than the clip's own, and far below a
        # frame's step
        seam = angle_between(motion_turns(motion)[:1], motion_turns(motion)[-1:]).max()
        own = angle_between(world_turns(clip)[:1], world_turns(clip)[-1:]).max()
        step = angle_between(motion_turns(motion)[:1], motion_turns(motion)[1:2]).max()
        assert seam <= own + 1e-6 and seam < 0.01 * step
        height = np.ptp(target.positions, axis=0).max()
        assert np.abs(motion.positions[0] - motion.positions[-1]).max() < 1e-5 * height


def longer_legs(clip, factor=1.25):
    """The clip's skeleton with thighs and shins ``factor`` times longer (the body above
    raised to match)."""
    target = own_target(clip)
    positions = target.positions.copy()
    parents = np.asarray(target.parents)
    children = {j: [k for k in range(len(parents)) if parents[k] == j] for j in range(len(parents))}
    lift = np.zeros(3)
    for side in ("L", "R"):
        thigh, shin = target.roles.index(f"thigh.{side}"), target.roles.index(f"shin.{side}")
        foot = target.roles.index(f"foot.{side}")
        grow = [(thigh, shin), (shin, foot)]
        for a, b in grow:
            delta = (factor - 1.0) * (positions[b] - positions[a])
            stack = [b]
            while stack:
                j = stack.pop()
                positions[j] += delta
                stack.extend(children[j])
        lift = np.minimum(lift, positions[foot] - target.positions[foot])
    positions -= [0.0, lift[1], 0.0]
    bind = np.repeat(np.eye(4)[None], len(positions), axis=0)
    bind[:, :3, 3] = positions
    return dataclasses.replace(target, bind=bind)


def test_feet_in_contact_stay_planted_on_another_skeleton():
    clip = read_clip("walk")
    target = longer_legs(clip)
    motion = retarget(clip, target)
    height = np.ptp(target.positions, axis=0).max()
    assert motion.advance[-1, 2] > 0.2 * height          # an in-place walk now walks forward
    for k, foot in enumerate(motion.feet):
        held = motion.contact[1:, k] & motion.contact[:-1, k]
        assert held.sum() >= 5
        step = np.linalg.norm(np.diff(motion.positions[:, foot], axis=0), axis=1)[held]
        assert step.max() < 0.02 * height
    # planted, the feet in contact stand on the floor (their rest height) closer than the
    # clip's rotations alone put them
    loose = retarget(clip, target, feet=False)
    for k, foot in enumerate(motion.feet):
        down = motion.contact[:, k]
        rest = target.positions[foot, 1]
        planted = np.abs(motion.positions[down, foot, 1] - rest).mean()
        free = np.abs(loose.positions[down, foot, 1] - rest).mean()
        assert planted < 0.8 * free and planted < 0.005 * height


def long_pelvis(clip, raise_by=0.15):
    """The clip's skeleton with the hips and everything above the legs raised by ``raise_by``
    of its size, the legs as they were: a rig whose hip height (and so the hips' travel,
    scaled by it) outgrows its legs."""
    target = own_target(clip)
    parents = np.asarray(target.parents)
    legs, stack = set(), [target.roles.index(f"thigh.{s}") for s in "LR"]
    while stack:
        j = stack.pop()
        legs.add(j)
        stack.extend(np.flatnonzero(parents == j).tolist())
    upper, stack = [], [target.roles.index("hips")]
    while stack:
        j = stack.pop()
        if j not in legs:
            upper.append(j)
            stack.extend(np.flatnonzero(parents == j).tolist())
    bind = target.bind.copy()
    bind[upper, 1, 3] += raise_by * np.ptp(target.positions, axis=0).max()
    return dataclasses.replace(target, bind=bind)


def test_feet_in_contact_reach_the_floor_on_legs_short_for_the_hips_travel():
    """The hips' travel scaled by hip height asks more of the legs than they reach: the
    hips are lowered so that the feet in contact stand where the clip's do (without it the
    stretched legs lift them 3% of the height)."""
    clip = read_clip("walk")
    target = long_pelvis(clip)
    motion = retarget(clip, target)
    height = np.ptp(target.positions, axis=0).max()
    world, rest = clip.world()[..., :3, 3], clip.rest_world()[1]
    for k, foot in enumerate(motion.feet):
        down = motion.contact[:, k]
        assert down.sum() >= 5
        want = target.positions[foot, 1] + motion.scale * (world[:, foot, 1] - rest[foot, 1])
        got = motion.positions[:, foot, 1]
        # the hips come down to reach the floor, not to push a foot under it: where the clip's
        # heel dips below its rest height, the rig's foot is between the clip's and the floor
        floor = target.positions[foot, 1] - FOOT_BAND * np.ptp(target.positions[:, 1])
        above = down & (want >= floor)
        assert above.sum() >= 5
        assert np.abs(got[above] - want[above]).max() < 0.002 * height
        dips = down & ~above
        tolerance = 0.002 * height
        assert ((got[dips] >= want[dips] - tolerance) & (got[dips] <= floor + tolerance)).all()
    # the legs keep their lengths (the hips came down; no bone was stretched)
    for side in "LR":
        a, b = target.roles.index(f"thigh.{side}"), target.roles.index(f"shin.{side}")
        rest_length = np.linalg.norm(target.positions[b] - target.positions[a])
        length = np.linalg.norm(motion.positions[:, b] - motion.positions[:, a], axis=1)
        np.testing.assert_allclose(length, rest_length, rtol=1e-5)


def test_feet_in_contact_stay_up_on_legs_that_hardly_fold():
    """Knees moved to a fifth of the way up from the ankles: a leg folds no closer than its
    thigh less its shin, and the jump's crouch asks for closer. The hips come up instead of
    the planted feet being pushed through the floor (6% of the height without it)."""
    clip = read_clip("jump")
    target = own_target(clip)
    bind = target.bind.copy()
    for side in "LR":
        knee, foot = target.roles.index(f"shin.{side}"), target.roles.index(f"foot.{side}")
        bind[knee, :3, 3] = bind[foot, :3, 3] + 0.2 * (bind[knee, :3, 3] - bind[foot, :3, 3])
    target = dataclasses.replace(target, bind=bind)
    motion = retarget(clip, target)
    height = np.ptp(target.positions, axis=0).max()
    world, rest = clip.world()[..., :3, 3], clip.rest_world()[1]
    for k, foot in enumerate(motion.feet):
        down = motion.contact[:, k]
        assert down.sum() >= 10
        want = target.positions[foot, 1] + motion.scale * (world[:, foot, 1] - rest[foot, 1])
        assert np.abs(motion.positions[down, foot, 1] - want[down]).max() < 1e-4 * height
    hips = target.roles.index("hips")
    loose = retarget(clip, target, feet=False)
    # the crouch is made shallower, never deeper
    assert (motion.positions[:, hips, 1] >= loose.positions[:, hips, 1] - 1e-9 * height).all()
    assert (motion.positions[:, hips, 1] > loose.positions[:, hips, 1] + 0.01 * height).any()


def test_an_in_place_gallop_goes_forward_with_its_feet_held():
    """The shipped gallop is made in place (its hips surge back and forth within the stride
    but end where they began): retargeted, it travels forward, and the feet in contact move
    less than half as much as they slide under an in-place rig."""
    clip = read_clip("gallop", plan="quadruped")
    target = own_target(clip)
    height = np.ptp(target.positions, axis=0).max()
    moving, still = retarget(clip, target), retarget(clip, target, root_motion=False)
    hips = target.roles.index("hips")
    forward = (moving.positions[-1, hips] - moving.positions[0, hips]) @ [0.0, 0.0, 1.0]
    assert forward > 0.1 * height
    assert np.abs(still.positions[-1, hips] - still.positions[0, hips]).max() < 1e-6 * height

    def slide(motion):
        steps = []
        for k, foot in enumerate(motion.feet):
            held = motion.contact[1:, k] & motion.contact[:-1, k]
            steps.append(np.linalg.norm(np.diff(motion.positions[:, foot], axis=0), axis=1)[held])
        return np.concatenate(steps).max()

    assert slide(moving) < 0.5 * slide(still)


def test_foot_locks_hold_each_contact_in_one_place_over_the_ground():
    """A foot drifting forward through its contacts (a capture floor slipping): with its lock
    it stands still over the ground through each run of contact frames, at the run's middle
    frame's place, its height untouched; the lock fades out over the ramp around each run;
    a looping clip's run that wraps around the end is one run, unwrapped by the cycle's
    travel."""
    up = np.array([0.0, 1.0, 0.0])
    n = 21
    t = np.arange(n, dtype=float)
    planted = np.stack([0.01 * t, 0.001 * t, 0.02 * t], axis=1)[:, None, :]  # (f, 1, 3)
    contact = np.zeros((n, 1), dtype=bool)
    contact[4:9] = contact[14:17] = True
    held = planted + _foot_locks(planted, contact, up, ramp=2)
    for run in (np.arange(4, 9), np.arange(14, 17)):
        middle = run[len(run) // 2]
        np.testing.assert_allclose(held[run, 0][:, [0, 2]],
                                   np.repeat(planted[[middle], 0][:, [0, 2]], len(run), axis=0),
                                   atol=1e-12)
    np.testing.assert_allclose(held[:, 0, 1], planted[:, 0, 1], atol=1e-12)          # heights kept
    # fading: one frame after a run, two thirds of its last displacement; three frames, none
    last = held[8, 0] - planted[8, 0]
    np.testing.assert_allclose(held[9, 0] - planted[9, 0], last * (2 / 3), atol=1e-12)
    np.testing.assert_allclose(held[11, 0], planted[11, 0], atol=1e-12)
    # a loop: frames 18, 19 and 0, 1 in contact are one run (frame 20 is frame 0's pose, a
    # cycle's travel on): held in one place, the frames past the seam a cycle back
    contact = np.zeros((n, 1), dtype=bool)
    contact[18:] = contact[:2] = True
    shift = _foot_locks(planted, contact, up, ramp=1, loop=True)
    cycle = (planted[20, 0] - planted[0, 0])[[0, 2]]
    ground = (planted + shift)[:, 0][:, [0, 2]]
    for t in (18, 19):
        np.testing.assert_allclose(ground[t], ground[0] + cycle, atol=1e-12)
    np.testing.assert_allclose(ground[1], ground[0], atol=1e-12)
    np.testing.assert_allclose(shift[20], shift[0], atol=1e-12)


def test_two_bone_ik_reaches_the_goal_in_the_knee_plane():
    rng = np.random.default_rng(3)
    n = 50
    rest = np.array([[0.0, 1.0, 0.0], [0.0, 0.55, 0.05], [0.0, 0.1, 0.0]])
    rot = np.tile(Rotation.identity().as_quat(), (n, 3, 1))
    positions = np.repeat(rest[None], n, axis=0)
    goals = rest[2] + [0.0, 0.2, 0.0] + rng.normal(scale=0.05, size=(n, 3))
    _two_bone(rot, positions, np.arange(n), 0, 1, 2, goals, rest)
    hip = Rotation.from_quat(rot[:, 0])
    knee = rest[0] + hip.apply(rest[1] - rest[0])
    ankle = knee + Rotation.from_quat(rot[:, 1]).apply(rest[2] - rest[1])
    np.testing.assert_allclose(ankle, goals, atol=1e-9)
    # the knee bends the way it did (forward), not through the leg
    normal = np.cross(rest[2] - rest[0], rest[1] - rest[0])
    assert (np.einsum("fa,a->f", np.cross(goals - rest[0], knee - rest[0]), normal) > 0).all()


def test_a_clip_of_another_plan_is_refused_naming_both():
    human = read_clip("walk")
    gallop = read_clip("gallop")
    with pytest.raises(InputError, match="quadruped.*humanoid"):
        retarget(gallop, own_target(human))


def test_too_few_shared_roles_is_refused():
    clip = read_clip("walk")
    target = own_target(clip)
    bare = dataclasses.replace(target, roles=tuple(r if r in ("hips", "head") else None
                                                   for r in target.roles),
                               names=tuple(f"bone{k}" for k in range(len(target.names))))
    with pytest.raises(InputError, match="share 2 bone roles"):
        retarget(clip, bare)


def test_plain_array_api_and_local_transforms_agree_with_the_motion():
    clip = read_clip("idle")
    target = longer_legs(clip, 1.1)
    motion = retarget(clip, target)
    plain = retarget_joints(list(target.names), list(target.parents), list(target.roles),
                            target.positions, clip)
    np.testing.assert_allclose(plain.rotations, motion.rotations)
    np.testing.assert_allclose(plain.positions, motion.positions)
    local, translation = motion.local(target.parents)
    # forward kinematics of the local transforms gives back the world positions and turns
    world_r = np.empty_like(local)
    world_p = np.empty_like(translation)
    for j, p in enumerate(target.parents):
        if p < 0:
            world_r[:, j], world_p[:, j] = local[:, j], translation[:, j]
        else:
            up = Rotation.from_quat(world_r[:, p])
            world_r[:, j] = (up * Rotation.from_quat(local[:, j])).as_quat()
            world_p[:, j] = world_p[:, p] + up.apply(translation[:, j])
    np.testing.assert_allclose(world_p, motion.positions, atol=1e-9)
    assert angle_between(Rotation.from_quat(world_r.reshape(-1, 4)).as_matrix(),
                         motion_turns(motion).reshape(-1, 3, 3)).max() < 1e-6


def test_a_clip_as_a_clip_again_retargets_to_itself():
    clip = read_clip("jump")
    target = a_pose_target(clip, 30.0)
    motion = retarget(clip, target, root_motion=False)
    again = retarget(motion.as_clip(target), target, root_motion=False)
    np.testing.assert_allclose(again.positions, motion.positions, atol=1e-7)


# ---- bone maps -----------------------------------------------------------------------------

def test_a_bone_map_names_bones_no_convention_covers(tmp_path):
    clip = read_clip("walk")
    odd = {n: f"b{k:02d}" for k, n in enumerate(clip.names)}
    renamed = dataclasses.replace(clip, names=tuple(odd[n] for n in clip.names),
                                  roles=(None,) * clip.n_bones, plan=None)
    text = bvh_text(renamed, end_sites=False)
    path = tmp_path / "odd.bvh"
    path.write_text(text)
    assert all(r is None for r in read_clip(path).roles)
    wanted = {odd[n]: r for n, r in zip(clip.names, clip.roles) if r}
    # values may be roles, or the rig's bone names (which carry the roles)
    target = own_target(clip)
    half = dict(list(wanted.items())[: len(wanted) // 2])
    rest = {b: target.names[target.roles.index(r)] for b, r in wanted.items() if b not in half}
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({**half, **rest}))
    bone_map = read_bone_map(mapping, rig_names=target.names, rig_roles=target.roles)
    assert bone_map == wanted
    mapped = read_clip(path, bone_map=bone_map)
    assert mapped.plan == "humanoid"
    assert {b: r for b, r in zip(mapped.names, mapped.roles) if r} == wanted
    motion = retarget(mapped, target, root_motion=False)
    # the same file given the roles directly retargets the same
    given = dataclasses.replace(mapped, roles=tuple(wanted.get(b) for b in mapped.names))
    reference = retarget(given, target, root_motion=False)
    np.testing.assert_allclose(motion.positions, reference.positions, atol=1e-12)
    # and the limbs follow the clip's
    at = {r: k for k, r in enumerate(clip.roles) if r}
    walk = clip.world()[..., :3, 3]
    u = motion.positions[:, at["forearm.L"]] - motion.positions[:, at["upper_arm.L"]]
    v = walk[:, at["forearm.L"]] - walk[:, at["upper_arm.L"]]
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.01


@pytest.mark.parametrize("content, message", [
    ("[1, 2]", "must be a JSON object"),
    ("{", "not JSON"),
    ('{"a": "elbow_of_doom"}', "neither a role"),
    ('{"a": "hips", "b": "hips"}', "same role to two bones"),
])
def test_bad_bone_maps_are_refused(tmp_path, content, message):
    path = tmp_path / "map.json"
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        read_bone_map(path)


def test_a_bone_map_naming_missing_bones_is_refused(tmp_path):
    with pytest.raises(InputError, match="does not have: nope"):
        read_clip(CMU, bone_map={"nope": "hips"})


def test_a_gltf_file_gives_all_its_animations():
    entries = [e for e in library_entries() if e.plan == "humanoid"]
    clips = read_clips([entries[0].file])
    assert [c.name for c in clips] == [entries[0].animation]
    with pytest.raises(InputError, match="no animation named 'Nope'"):
        read_clip(entries[0].file + "#Nope")
