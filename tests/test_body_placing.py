"""The body stage's anatomy placement on capsule figures of known proportions, and its tables."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from forcerig.body.placing import place_by_anatomy, training_rows, body_interior
from forcerig.body.roles import humanoid_structure, quadruped_structure, mirror_role, side_of
from forcerig.body.tables import fit_tables, load_tables, save_tables, plan_table, SHIPPED
from forcerig.core.errors import InputError
from forcerig.core.results import Body
from forcerig.voxels.winding import winding_numbers
from forcerig.io.model import load

UP_Y = np.array([0.0, 1.0, 0.0])
FRONT_Z = np.array([0.0, 0.0, 1.0])


def capsule(a, b, radius):
    """A closed capsule mesh around the segment ``a``-``b``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    mesh = trimesh.creation.capsule(height=float(np.linalg.norm(b - a)), radius=radius,
                                    count=[16, 16])
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1.0], (b - a)))
    mesh.apply_translation(0.5 * (a + b))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def figure(central, left):
    """One mesh of the capsules ``central`` and ``left`` and the exact mirror images of
    ``left`` about ``x = 0`` (faces turned to keep them outward)."""
    pieces = [capsule(*c) for c in central]
    for c in left:
        v, f = capsule(*c)
        pieces.append((v, f))
        pieces.append((v * np.array([-1.0, 1.0, 1.0]), f[:, ::-1]))
    vertices, faces, offset = [], [], 0
    for v, f in pieces:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.vstack(vertices), np.vstack(faces)


# A capsule humanoid (Y-up, facing +Z; its left is +X): the artist's joints of the left side
# at the capsules' ends, where anatomy puts them. Elbows and knees bent.
HUMAN_JOINTS = {
    "hips": (0.0, 0.95, 0.0), "spine": (0.0, 1.1, 0.0), "chest": (0.0, 1.25, 0.0),
    "upper_chest": (0.0, 1.4, 0.0), "neck": (0.0, 1.58, 0.0), "head": (0.0, 1.7, 0.0),
    "shoulder.L": (0.08, 1.45, 0.0), "upper_arm.L": (0.17, 1.45, 0.0),
    "forearm.L": (0.45, 1.45, 0.0), "hand.L": (0.65, 1.25, 0.0),
    "thigh.L": (0.1, 0.92, 0.0), "shin.L": (0.1, 0.5, 0.0), "foot.L": (0.1, 0.12, -0.25),
    "toe.L": (0.1, 0.05, -0.05),
}
HUMAN_CENTRAL = [((0.0, 0.9, 0.0), (0.0, 1.5, 0.0), 0.16), ((0.0, 1.6, 0.0), (0.0, 1.8, 0.0), 0.11)]
HUMAN_LEFT = [((0.1, 0.95, 0.0), (0.1, 0.5, 0.0), 0.07),
              ((0.1, 0.5, 0.0), (0.1, 0.12, -0.25), 0.055),
              ((0.1, 0.08, -0.25), (0.1, 0.05, 0.0), 0.045),
              ((0.12, 1.45, 0.0), (0.45, 1.45, 0.0), 0.05),
              ((0.45, 1.45, 0.0), (0.65, 1.25, 0.0), 0.04),
              ((0.65, 1.25, 0.0), (0.72, 1.18, 0.0), 0.035)]


def human_joints():
    """The artist's joints of both sides: roles and ``(j, 3)`` positions."""
    roles, positions = [], []
    for role, p in HUMAN_JOINTS.items():
        roles.append(role)
        positions.append(p)
        if side_of(role) == "L":
            roles.append(mirror_role(role))
            positions.append((-p[0], p[1], p[2]))
    return roles, np.array(positions, dtype=np.float64)


def transform(points, scale, rotation, shift):
    return (np.asarray(points) * scale) @ rotation.T + shift


@pytest.fixture(scope="module")
def human():
    vertices, faces = figure(HUMAN_CENTRAL, HUMAN_LEFT)
    model = load((vertices, faces))
    body = Body(plan="humanoid", confidence=1.0, up=UP_Y, front=FRONT_Z)
    return model, body


@pytest.fixture(scope="module")
def human_tables(human):
    """Tables learned from the capsule humanoid's own joints."""
    model, body = human
    roles, positions = human_joints()
    rows = training_rows(body_interior(model, None, body), "humanoid", roles, positions)
    return fit_tables({"humanoid": [rows]})


def placed_by_role(skeleton):
    return dict(zip(skeleton.roles, np.asarray(skeleton.positions)))


def test_generic_and_no_body_keep_the_skeleton(human):
    model, _ = human
    marker = object()
    generic = Body(plan="generic", confidence=1.0, up=UP_Y, front=FRONT_Z)
    assert place_by_anatomy(model, None, marker, generic) is marker
    assert place_by_anatomy(model, None, marker, None) is marker


def test_learned_proportions_land_hips_knees_elbows_at_the_analytic_places(human_tables):
    """Tables learned on one capsule humanoid place the joints of the same figure scaled by
    2.5, turned Z-up facing -Y and moved, at its analytic places (within a voxel and a half)."""
    vertices, faces = figure(HUMAN_CENTRAL, HUMAN_LEFT)
    # Z-up, facing -Y: x stays the left, y -> z (up), z -> -y (front).
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    shift = np.array([3.0, -1.0, 0.5])
    moved = load((transform(vertices, 2.5, rotation, shift), faces))
    body = Body(plan="humanoid", confidence=1.0, up=np.array([0.0, 0.0, 1.0]),
                front=np.array([0.0, -1.0, 0.0]))
    skeleton = place_by_anatomy(moved, None, None, body, tables=human_tables)
    placed = placed_by_role(skeleton)
    voxel = body_interior(moved, None, body).spacing
    roles, positions = human_joints()
    expected = dict(zip(roles, transform(positions, 2.5, rotation, shift)))
    for role in ("hips", "thigh.L", "thigh.R", "shin.L", "shin.R", "forearm.L", "forearm.R",
                 "upper_arm.L", "hand.L", "foot.R", "head"):
        gap = np.linalg.norm(placed[role] - expected[role])
        assert gap <= 1.5 * voxel, (role, gap, voxel)


def test_knees_and_elbows_at_the_bend_without_a_learned_offset(human):
    """With no table (every role evenly along its limb), the bent knees and elbows still land
    at the bends: the capsules' junctions."""
    model, body = human
    skeleton = place_by_anatomy(model, None, None, body, tables={"plans": {}})
    placed = placed_by_role(skeleton)
    voxel = body_interior(model, None, body).spacing
    for role in ("shin.L", "shin.R", "forearm.L", "forearm.R"):
        key = role if side_of(role) == "L" else mirror_role(role)
        want = np.array(HUMAN_JOINTS[key]) * (np.array([1, 1, 1]) if key == role else
                                             np.array([-1, 1, 1]))
        assert np.linalg.norm(placed[role] - want) <= 2.0 * voxel, role


def test_mirror_symmetric_mesh_gets_mirrored_joints(human, human_tables):
    model, body = human
    skeleton = place_by_anatomy(model, None, None, body, tables=human_tables)
    placed = placed_by_role(skeleton)
    flip = np.array([-1.0, 1.0, 1.0])
    sided = [r for r in skeleton.roles if side_of(r) == "L"]
    assert len(sided) == 8
    for role in sided:
        np.testing.assert_allclose(placed[role] * flip, placed[mirror_role(role)], rtol=0,
                                   atol=1e-9)
    for role in skeleton.roles:
        if side_of(role) is None:
            assert abs(placed[role][0]) <= 1e-9


def test_structure_roles_unique_parents_and_inside(human, human_tables):
    model, body = human
    skeleton = place_by_anatomy(model, None, None, body, tables=human_tables)
    structure = dict(humanoid_structure())
    assert len(set(skeleton.roles)) == len(skeleton.roles) == len(structure)
    assert skeleton.roles[0] == "hips" and skeleton.parents[0] == -1
    for k, role in enumerate(skeleton.roles[1:], 1):
        assert skeleton.roles[skeleton.parents[k]] == structure[role]
        assert skeleton.parents[k] < k
    assert skeleton.names == skeleton.roles
    w = winding_numbers(model.input_vertices, model.input_faces, skeleton.positions)
    assert (w > 0.5).all()
    assert skeleton.bones.shape == (len(structure) - 1, 2)


def test_placement_is_deterministic(human, human_tables):
    model, body = human
    a = place_by_anatomy(model, None, None, body, tables=human_tables)
    again = load((model.input_vertices.copy(), model.input_faces.copy()))
    b = place_by_anatomy(again, None, None, body, tables=json.loads(json.dumps(human_tables)))
    assert a.roles == b.roles
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.parents, b.parents)


QUAD_CENTRAL = [((0.0, 0.6, -0.4), (0.0, 0.6, 0.4), 0.15), ((0.0, 0.7, 0.45), (0.0, 0.85, 0.6), 0.08),
                ((0.0, 0.88, 0.62), (0.0, 0.88, 0.78), 0.08), ((0.0, 0.6, -0.5), (0.0, 0.5, -0.85), 0.03)]
QUAD_LEFT = [((0.1, 0.55, 0.35), (0.1, 0.3, 0.38), 0.05), ((0.1, 0.3, 0.38), (0.1, 0.05, 0.36), 0.04),
             ((0.1, 0.55, -0.35), (0.1, 0.3, -0.42), 0.055), ((0.1, 0.3, -0.42), (0.1, 0.05, -0.36), 0.04)]


def test_capsule_quadruped_roles_unique_mirrored_and_inside():
    vertices, faces = figure(QUAD_CENTRAL, QUAD_LEFT)
    model = load((vertices, faces))
    body = Body(plan="quadruped", confidence=1.0, up=UP_Y, front=FRONT_Z)
    skeleton = place_by_anatomy(model, None, None, body, tables={"plans": {}})
    assert len(set(skeleton.roles)) == len(skeleton.roles)
    structure = dict(quadruped_structure(n_tail=3))
    assert set(skeleton.roles) == set(structure)
    placed = placed_by_role(skeleton)
    flip = np.array([-1.0, 1.0, 1.0])
    for role in skeleton.roles:
        if side_of(role) == "L":
            np.testing.assert_allclose(placed[role] * flip, placed[mirror_role(role)], atol=1e-9)
    # The front feet are the front legs' ends, the back feet the back legs'.
    assert placed["front_foot.L"][2] > 0.2 and placed["back_foot.L"][2] < -0.2
    assert placed["head"][2] > 0.5 and placed["tail3"][2] < -0.6
    w = winding_numbers(model.input_vertices, model.input_faces, skeleton.positions)
    assert (w > 0.5).all()


def test_tables_round_trip(tmp_path, human_tables):
    path = tmp_path / "body.json"
    save_tables(human_tables, path)
    back = load_tables(path)
    assert back == json.loads(json.dumps(human_tables))
    assert plan_table(back, "humanoid") == plan_table(human_tables, "humanoid")
    assert plan_table(back, "winged") == {}
    save_tables(fit_tables({}), path)      # a second save is read afresh
    assert load_tables(path)["plans"] == {}
    assert not list(tmp_path.glob("*.tmp*"))


def test_tables_refuse_other_files(tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(InputError, match="not a body table file"):
        load_tables(path)
    path.write_text("{")
    with pytest.raises(InputError, match="cannot read body tables"):
        load_tables(tmp_path / "other.json")


def test_shipped_tables_have_the_placed_plans():
    tables = load_tables(SHIPPED)
    for plan in ("humanoid", "quadruped"):
        table = plan_table(tables, plan)
        assert {"hips", "head", "thigh.L" if plan == "humanoid" else "back_upper_leg.L"} \
            <= set(table)
        for entry in table.values():
            assert entry["n"] >= 1 and len(entry["place"]) == 3


MIXAMO = {"hips": "Hips", "spine": "Spine", "chest": "Spine1", "upper_chest": "Spine2",
          "neck": "Neck", "head": "Head", "shoulder": "Shoulder", "upper_arm": "Arm",
          "forearm": "ForeArm", "hand": "Hand", "thigh": "UpLeg", "shin": "Leg",
          "foot": "Foot", "toe": "ToeBase"}


def write_rig(folder, name, vertices, faces):
    """The capsule humanoid as an artist rig (``NAME.bind.obj``, ``.joints.json`` with Mixamo
    names, ``.skin.npz`` binding each vertex to its nearest joint)."""
    roles, positions = human_joints()
    structure = dict(humanoid_structure())
    index = {r: k for k, r in enumerate(roles)}
    names = []
    for role in roles:
        base, side = (role.split(".") + [None])[:2]
        names.append(("Left" if side == "L" else "Right" if side == "R" else "") + MIXAMO[base])
    parents = [index[structure[r]] if structure[r] is not None else -1 for r in roles]
    trimesh.Trimesh(vertices, faces, process=False).export(folder / f"{name}.bind.obj")
    (folder / f"{name}.joints.json").write_text(json.dumps({
        "names": names, "positions": positions.tolist(), "parents": parents,
        "deforming": [True] * len(names)}))
    nearest = np.argmin(np.linalg.norm(vertices[:, None] - positions[None], axis=2), axis=1)
    weights = np.zeros((len(vertices), len(names)))
    weights[np.arange(len(vertices)), nearest] = 1.0
    np.savez(folder / f"{name}.skin.npz", weights=weights, names=np.array(names))


def test_forcerig_train_body_learns_the_tables_of_a_studios_rigs(tmp_path, monkeypatch):
    from forcerig.cli import main
    from forcerig.core.options import make_options
    from forcerig.pipeline import force_field

    studio = tmp_path / "studio"
    studio.mkdir()
    vertices, faces = figure(HUMAN_CENTRAL, HUMAN_LEFT)
    write_rig(studio, "capsule_human", vertices, faces)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--body-tables", "studio", "-o", "tables.json", "--voxel-size", "0.03125",
                 "-q"]) == 0
    tables = load_tables(tmp_path / "tables.json")
    assert tables["meta"]["models"] == ["studio/capsule_human (humanoid)"]
    # The same rows as the library's, on the same rig's field.
    model = load(studio / "capsule_human.bind.obj")
    field = force_field(model, voxel_size=0.03125,
                        max_refinement=make_options().max_refinement)
    roles, positions = human_joints()
    body = Body(plan="humanoid", confidence=1.0, up=UP_Y, front=FRONT_Z)
    rows = training_rows(body_interior(model, field, body), "humanoid", roles, positions)
    assert tables["plans"] == fit_tables({"humanoid": [rows]})["plans"]
    # The joint modes are the shipped ones (chosen on whole rigs under cross-validation).
    assert tables["joints"] == load_tables()["joints"]
    # A rig reads them back: its mirror-symmetric joints where the studio's rig has them.
    skeleton = place_by_anatomy(model, field, None, body,
                                tables=str(tmp_path / "tables.json"))
    placed = placed_by_role(skeleton)
    voxel = float(model.length_to_input(field.grid.voxel_size))
    for role in ("hips", "thigh.L", "hand.R"):
        assert np.linalg.norm(placed[role] - positions[roles.index(role)]) <= 2 * voxel


def test_forcerig_train_body_refuses_plan_without_body(tmp_path, monkeypatch, capsys):
    from forcerig.cli import main

    (tmp_path / "studio").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--plan", "humanoid", "studio", "-o", "t.json"]) == 2
    assert "--plan goes with --body" in capsys.readouterr().err
    assert not (tmp_path / "t.json").exists()


def _chain(points, parents, roles=None):
    from forcerig.body.placing import _skeleton

    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    return _skeleton(points, parents, roles if roles is not None else (None,) * n,
                     np.arange(n, dtype=np.float64), np.full(n, 7.0))


def test_rules_with_roles_gives_each_role_to_the_nearest_curve_joint_once():
    from forcerig.body.placing import rules_with_roles

    placed = _chain([(0, 0, 0), (0, 1, 0), (0, 1.1, 0)], [-1, 0, 1], ("hips", "spine", "chest"))
    rules = _chain([(0, 0.05, 0), (0, 0.5, 0), (0, 1.02, 0), (0, 2, 0)], [-1, 0, 1, 2])
    out = rules_with_roles(placed, rules)
    # The curve joints, parents, depths and forces are kept; spine takes the joint at 1.02
    # (0.02 away), chest the nearest one left (at 0.5; 2.0 is farther).
    assert np.array_equal(out.positions, rules.positions)
    assert np.array_equal(out.parents, rules.parents)
    assert np.array_equal(out.surface_distance, rules.surface_distance)
    assert np.array_equal(out.force, rules.force)
    assert out.roles == ("hips", "chest", "spine", None)
    assert [tuple(e) for e in out.edges] == [(0, 1), (1, 2), (2, 3)]


def test_with_rules_joints_adds_the_far_curve_joints_as_one_tree():
    from forcerig.body.placing import with_rules_joints

    placed = _chain([(0, 0, 0), (0, 1, 0), (1, 1, 0)], [-1, 0, 1], ("hips", "spine", "hand.L"))
    # Curve: a root near the hips, a joint near the spine, then a tail of two joints far from
    # the structure (its first hangs from a dropped curve joint: from the spine, the placed
    # joint nearest that one), and a far curve root's child.
    rules = _chain([(0, 0.01, 0), (0, 0.98, 0), (0, 2.0, 0), (0, 3.0, 0)], [-1, 0, 1, 2])
    out = with_rules_joints(placed, rules, gap=0.1)
    assert out.n_joints == 5
    assert np.array_equal(out.positions[:3], placed.positions)
    assert np.array_equal(out.positions[3:], rules.positions[2:])
    assert out.parents.tolist() == [-1, 0, 1, 1, 3]
    assert out.roles == ("hips", "spine", "hand.L", None, None)
    assert out.surface_distance.tolist() == [0.0, 1.0, 2.0, 2.0, 3.0]
    # Nothing beyond the gap: the placed skeleton itself.
    assert with_rules_joints(placed, rules, gap=10.0) is placed
    # A kept curve root hangs from the placed joint nearest it.
    far_root = _chain([(2, 1, 0), (0, 0.01, 0)], [-1, 0])
    joined = with_rules_joints(placed, far_root, gap=0.1)
    assert joined.parents.tolist() == [-1, 0, 1, 2]


def test_choose_joints_takes_the_lowest_median_regret_per_plan():
    from forcerig.body.tables import choose_joints

    # Anatomy has the lower median (0.031 against 0.032), but rig by rig "both" is at most
    # 0.002 from the best while anatomy loses 0.001 and 0.03: median regrets 0.001 and 0.
    rigs = [{"anatomy": 0.030, "rules": 0.05, "both": 0.032},
            {"anatomy": 0.031, "rules": 0.05, "both": 0.030},
            {"anatomy": 0.070, "rules": 0.05, "both": 0.040}]
    assert np.median([r["anatomy"] for r in rigs]) < np.median([r["both"] for r in rigs])
    rigs = rigs + rigs[1:]                                   # five rigs: a choice of its own
    fixed = {"humanoid": "anatomy"}   # the standard humanoid structure, whatever the scores
    assert choose_joints({"quadruped": rigs}) == {"quadruped": "both", "*": "both", **fixed}
    # A humanoid keeps its structure; its rigs still count in the choice over all rigs.
    assert choose_joints({"humanoid": rigs}) == {"*": "both", **fixed}
    # Ties go to the first mode; rigs lacking a mode are left out; a plan with fewer than
    # five rigs gets the choice over all rigs ("*").
    tie = [{"anatomy": 0.1, "rules": 0.1, "both": 0.1}] * 5
    few = [{"anatomy": 0.2, "rules": 0.1, "both": 0.3}] * 4
    assert choose_joints({"quadruped": tie, "winged": [{"rules": 0.1}]}) == \
        {"quadruped": "anatomy", "*": "anatomy", **fixed}
    assert choose_joints({"limbless": few}) == {"*": "rules", **fixed}
    assert choose_joints({"limbless": few, "quadruped": rigs}) == {"quadruped": "both",
                                                                 "*": "both", **fixed}


def test_joint_modes_from_the_tables_reach_the_placement(human, human_tables):
    from forcerig.body.placing import joints_mode

    model, body = human
    tables = fit_tables({}, joints={"humanoid": "rules"})
    assert tables["joints"] == {"humanoid": "rules"}
    assert joints_mode(tables, "humanoid") == "rules"
    assert joints_mode(tables, "quadruped") == "anatomy"
    assert joints_mode({"joints": {"humanoid": "nonsense"}}, "humanoid") == "anatomy"
    assert joints_mode({"joints": {"*": "both", "humanoid": "rules"}}, "winged") == "both"
    curve = _chain([(0.0, 0.9, 0.0), (0.0, 1.7, 0.0), (0.0, 3.0, 0.0)], [-1, 0, 1])
    anatomy = place_by_anatomy(model, None, curve, body, tables=human_tables)
    with_rules = dict(human_tables, joints={"humanoid": "rules"})
    as_rules = place_by_anatomy(model, None, curve, body, tables=with_rules)
    assert np.array_equal(as_rules.positions, curve.positions)
    assert set(as_rules.roles) == {"hips", "head", "neck"}   # each to its nearest curve joint
    both = place_by_anatomy(model, None, curve, body, tables=human_tables, mode="both")
    assert both.n_joints == anatomy.n_joints + 1             # only the joint above the head
    assert np.array_equal(both.positions[:anatomy.n_joints], anatomy.positions)
    assert np.array_equal(both.positions[-1], curve.positions[2])
