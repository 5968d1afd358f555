"""Orientation and body plan (issue 19 items 1-2): analytic shapes built from capsules, in
several orientations; forced plans; the options; ``--body generic`` is today's pipeline."""

from __future__ import annotations

import os
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import forcerig
from forcerig.binding.skinning import bind
from forcerig.body.plan import find_body
from forcerig.body.orient import find_orientation, limb_chains, nearest_axis, snap
from forcerig.body.plan import LimbCensus, check_plan, classify
from forcerig.cli import main
from forcerig.core.errors import OptionError
from forcerig.core.options import make_options, parse_axis
from forcerig.pipeline import field_with, skeleton_with, skeletonize
from forcerig.voxels.refine import binding_grid


def capsule(a, b, radius):
    """A capsule from point ``a`` to point ``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    length = float(np.linalg.norm(b - a))
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[12, 12])
    mesh.apply_translation([0.0, 0.0, length / 2])  # trimesh centres it on the origin
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], (b - a) / length))
    mesh.apply_translation(a)
    return mesh


def ball(centre, radius, subdivisions=2):
    return trimesh.creation.icosphere(subdivisions, radius).apply_translation(centre)


def humanoid():
    """Y up, facing +Z, in a T-pose: torso, head with a nose, legs with feet pointing
    forward, arms out to the sides."""
    parts = [capsule([0, .85, 0], [0, 1.35, 0], .15), ball([0, 1.58, 0], .12),
             ball([0, 1.58, .12], .03, 1)]
    for s in (1, -1):
        parts += [capsule([s * .1, .9, 0], [s * .1, .12, 0], .07),
                  capsule([s * .1, .06, -.03], [s * .1, .06, .2], .06),
                  capsule([s * .2, 1.3, 0], [s * .85, 1.3, 0], .05)]
    return trimesh.util.concatenate(parts)


def quadruped():
    """Y up, facing +Z: a trunk along Z, a raised neck and head in front, a thin tail
    behind, four legs with feet pointing forward."""
    parts = [capsule([0, .8, -.5], [0, .8, .5], .2), capsule([0, .9, .55], [0, 1.25, .8], .09),
             ball([0, 1.3, .9], .14), capsule([0, .85, -.65], [0, .7, -1.1], .03)]
    for s in (1, -1):
        for z in (.4, -.4):
            parts += [capsule([s * .13, .75, z], [s * .13, .1, z], .06),
                      capsule([s * .13, .05, z - .02], [s * .13, .05, z + .12], .05)]
    return trimesh.util.concatenate(parts)


def turned(mesh, rotation: Rotation):
    out = mesh.copy()
    matrix = np.eye(4)
    matrix[:3, :3] = rotation.as_matrix()
    out.apply_transform(matrix)
    return out


def body_of(mesh, **kwargs):
    """The model, its field and its curve skeleton (stages 1-13: what ``rig()`` gives
    find_body), and the body found."""
    options = make_options()
    field = field_with((mesh.vertices, mesh.faces), options)
    made = SimpleNamespace(model=field.model, field=field,
                           skeleton=skeletonize(field, options.skeleton))
    return made, find_body(made.model, made.field, made.skeleton, **kwargs)


# Rotations by multiples of 90 degrees: Y up facing +Z, Z up facing -Y, -Z up, facing +X,
# upside down, facing -Z.
QUARTER_TURNS = ["", "x90", "x-90", "y90", "z90", "y180"]


def _rotation(spec: str) -> Rotation:
    return Rotation.identity() if not spec else Rotation.from_euler(
        spec[0], float(spec[1:]), degrees=True)


@pytest.mark.parametrize("spec", QUARTER_TURNS)
def test_humanoid_up_front_and_plan_turn_with_the_input(spec):
    rotation = _rotation(spec)
    made, body = body_of(turned(humanoid(), rotation))
    expected_up = np.rint(rotation.apply([0.0, 1.0, 0.0]))
    expected_front = np.rint(rotation.apply([0.0, 0.0, 1.0]))
    assert body.plan == "humanoid"
    assert 0.0 < body.confidence <= 1.0
    np.testing.assert_array_equal(body.up, expected_up)
    np.testing.assert_array_equal(body.front, expected_front)


@pytest.mark.parametrize("spec", ["", "x-90", "z90", "y180"])
def test_quadruped_up_front_and_plan_turn_with_the_input(spec):
    rotation = _rotation(spec)
    made, body = body_of(turned(quadruped(), rotation))
    assert body.plan == "quadruped"
    np.testing.assert_array_equal(body.up, np.rint(rotation.apply([0.0, 1.0, 0.0])))
    np.testing.assert_array_equal(body.front, np.rint(rotation.apply([0.0, 0.0, 1.0])))


def test_orientation_off_the_grid_axes_is_a_vector_named_by_its_nearest_axis():
    rotation = Rotation.from_euler("y", 30, degrees=True)
    made, body = body_of(turned(humanoid(), rotation))
    expected = rotation.apply([0.0, 0.0, 1.0])
    np.testing.assert_array_equal(body.up, [0.0, 1.0, 0.0])
    angle = np.degrees(np.arccos(np.clip(body.front @ expected, -1, 1)))
    assert angle < 5.0
    assert abs(body.up @ body.front) < 1e-12
    found = find_orientation(made.model, made.field, made.skeleton)
    assert found.front_axis == nearest_axis(expected) == "+Z"
    np.testing.assert_allclose(found.mirror, np.cross(found.up, found.front), atol=1e-12)


def test_a_long_capsule_is_limbless_and_faces_along_its_length():
    mesh = capsule([-.8, 0, 0], [.8, 0, 0], .12)
    made, body = body_of(mesh)
    assert body.plan == "limbless"
    assert abs(abs(body.front[0]) - 1.0) < 1e-9
    assert abs(body.up @ body.front) < 1e-12


def test_up_given_is_kept_and_front_found_across_it():
    mesh = turned(humanoid(), _rotation("x90"))  # Z up, facing -Y
    made, body = body_of(mesh, up="+Z")
    np.testing.assert_array_equal(body.up, [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(body.front, [0.0, -1.0, 0.0])
    made, body = body_of(mesh, up="+X", front="-Z")
    np.testing.assert_array_equal(body.up, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(body.front, [0.0, 0.0, -1.0])


def test_a_forced_plan_the_skeleton_carries_is_kept_with_confidence_one():
    made, body = body_of(humanoid(), plan="quadruped")
    assert (body.plan, body.confidence) == ("quadruped", 1.0)


def test_a_forced_plan_the_skeleton_cannot_carry_names_what_was_found():
    with pytest.raises(OptionError) as caught:
        body_of(humanoid(), plan="multilegged")
    assert caught.value.option == "body"
    assert caught.value.problem == "multilegged: 4 limbs found, a multilegged body has 6"


def test_check_plan_counts_limbs_and_spine():
    census = LimbCensus(legs=2, long_limbs=1, left=1, right=0, wing_pairs=0, feet_spread=0.0,
                        height=1.0, length=0.3, width=0.5, chain_joints=2)
    assert check_plan("humanoid", census) == "3 limbs found, a humanoid has 4"
    assert check_plan("quadruped", census) == "3 limbs found, a quadruped has 4"
    assert check_plan("limbless", census) == ("the skeleton's longest chain has 2 joints, a "
                                               "limbless body needs 3")
    assert check_plan("generic", census) is None


def test_classify_reads_the_census_by_the_rules():
    base = dict(long_limbs=0, left=0, right=0, wing_pairs=0, feet_spread=0.0, height=1.0,
                length=0.4, width=0.5, chain_joints=9)
    assert classify(LimbCensus(legs=2, **base))[0] == "humanoid"
    assert classify(LimbCensus(legs=4, **base))[0] == "quadruped"
    assert classify(LimbCensus(legs=6, **base))[0] == "multilegged"
    assert classify(LimbCensus(legs=2, **{**base, "wing_pairs": 1}))[0] == "winged"
    assert classify(LimbCensus(legs=0, **{**base, "height": 0.2, "width": 0.2,
                                          "length": 1.0}))[0] == "limbless"
    assert classify(LimbCensus(legs=0, **base))[0] == "generic"


def test_limb_chains_run_from_the_branch_to_each_leaf():
    #      0 - 1 - 2 (branch) - 3 - 4 ; 2 - 5
    parents = np.array([-1, 0, 1, 2, 3, 2])
    chains = [c.tolist() for c in limb_chains(parents)]
    assert chains == [[2, 1, 0], [2, 3, 4], [2, 5]]
    assert [c.tolist() for c in limb_chains(np.array([-1, 0, 1]))] == [[2, 1, 0], [0, 1, 2]]


def test_axes_parse_and_snap():
    np.testing.assert_array_equal(parse_axis("-z", "up"), [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(parse_axis("y", "up"), [0.0, 1.0, 0.0])
    assert parse_axis("auto", "up") is None
    np.testing.assert_allclose(parse_axis((0, 3, 4), "front"), [0, 0.6, 0.8])
    for bad in ("+W", "", (0, 0, 0), (1, 2), True, "up"):
        with pytest.raises(OptionError, match="up must be auto"):
            parse_axis(bad, "up")
    np.testing.assert_array_equal(snap([0.05, 1.0, 0.0]), [0.0, 1.0, 0.0])
    assert snap([0.5, 1.0, 0.0])[0] > 0.4


def test_options_are_checked_before_any_work():
    with pytest.raises(OptionError, match="body must be one of auto, humanoid"):
        make_options(body="elf")
    with pytest.raises(OptionError, match="front must be orthogonal to up"):
        make_options(up="+Y", front="-Y")
    options = make_options(up=np.array([0, 1.0, 0]), front="+Z")
    assert options.up == (0.0, 1.0, 0.0)
    hash(options)
    with pytest.raises(OptionError, match="up must be auto"):
        forcerig.rig("no such file.obj", up="sideways")


def test_find_body_is_deterministic():
    mesh = quadruped()
    made, first = body_of(mesh)
    again = find_body(made.model, made.field, made.skeleton)
    assert (first.plan, first.confidence) == (again.plan, again.confidence)
    np.testing.assert_array_equal(first.up, again.up)
    np.testing.assert_array_equal(first.front, again.front)


def test_generic_rig_is_todays_pipeline_bit_for_bit():
    mesh = humanoid()
    source = (mesh.vertices, mesh.faces)
    rig = forcerig.rig(source, body="generic")
    assert rig.body is not None and rig.body.plan == "generic"
    assert rig.skeleton.roles is None
    # Today's pipeline: stages 1-13, then the binding, with no body stage between.
    made = skeleton_with(source, rig.options)
    today = bind(made.model, made.skeleton, method=rig.options.binding,
                 joints_per_vertex=rig.options.joints_per_vertex,
                 grid=binding_grid(rig.field.grid, rig.field.refined))
    assert rig.skeleton.positions.tobytes() == made.skeleton.positions.tobytes()
    assert rig.skeleton.parents.tobytes() == made.skeleton.parents.tobytes()
    # Only the names change: chains and sides (issue 19), never joint_NN.
    assert len(rig.skeleton.names) == len(made.skeleton.names)
    assert not any(name.startswith("joint_") for name in rig.skeleton.names)
    assert rig.binding.joints.tobytes() == today.joints.tobytes()
    assert rig.binding.weights.tobytes() == today.weights.tobytes()
    auto = forcerig.rig(source)
    assert auto.body.plan == "humanoid"
    assert "body" in auto.timings


def test_cli_body_humanoid_on_a_cube_exits_2_with_one_line_and_writes_nothing(tmp_path,
                                                                             capsys):
    cube = tmp_path / "cube.obj"
    trimesh.creation.box((1.0, 1.0, 1.0)).export(cube)
    out = tmp_path / "cube.glb"
    status = main(["rig", str(cube), "-o", str(out), "--body", "humanoid", "-q"])
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "--body humanoid: 0 limbs found, a humanoid has 4" in lines[0]
    assert "cube.obj" in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["cube.obj"]


def test_cli_bad_body_and_axis_flags_exit_2_before_work(tmp_path, capsys):
    cube = tmp_path / "cube.obj"
    trimesh.creation.box((1.0, 1.0, 1.0)).export(cube)
    for flags, words in ((["--body", "elf"], "--body must be one of"),
                         (["--up", "+W"], "--up must be auto"),
                         (["--up", "+Y", "--front", "+Y"], "--front must be orthogonal")):
        status = main(["rig", str(cube), "-o", str(tmp_path / "x.glb"), "-q"] + flags)
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1 and words in err[0], err
    assert sorted(os.listdir(tmp_path)) == ["cube.obj"]
