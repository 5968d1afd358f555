"""The evaluation metrics, against answers worked out by hand."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from forcerig import evaluate as E
from forcerig.skeleton import Skeleton
from forcerig.binding.skinning import Binding

RIGGED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "rigged")


def skeleton(positions, parents):
    positions = np.asarray(positions, dtype=np.float64)
    parents = np.asarray(parents, dtype=np.int64)
    child = np.flatnonzero(parents >= 0)
    edges = np.sort(np.stack([parents[child], child], axis=1), axis=1).reshape(-1, 2)
    n = len(parents)
    return Skeleton(positions=positions, parents=parents,
                    names=tuple(f"j{i}" for i in range(n)), surface_distance=np.zeros(n),
                    force=np.zeros(n), edges=edges)


def rz(degrees):
    a = math.radians(degrees)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                     [0.0, 0.0, 1.0]])


# ---------------------------------------------------------------------------- distances

def test_bbox_scale_is_longest_side():
    assert E.bbox_scale([[0, 0, 0], [1, 4, 2], [0.5, -1, 0]]) == 5.0


def test_cd_j2j_two_joints_against_one():
    a = [[0, 0, 0], [1, 0, 0]]
    b = [[0, 0, 0]]
    # a -> b: (0 + 1) / 2 = 0.5; b -> a: 0; mean 0.25.
    assert E.cd_j2j(a, b) == pytest.approx(0.25)
    assert E.cd_j2j(b, a) == pytest.approx(0.25)
    assert E.cd_j2j(a, b, scale=2.0) == pytest.approx(0.125)
    assert E.cd_j2j(a, a) == 0.0


def test_point_segment_distances_inside_and_past_the_ends():
    d = E.point_segment_distances([[1, 1, 0], [3, 0, 0], [-1, 0, 0], [0.5, 0, 0]],
                                  [[0, 0, 0]], [[2, 0, 0]])
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0, 0.0])
    # Nearest of two segments; a zero-length one is a point.
    d = E.point_segment_distances([[0, 3, 0]], [[0, 0, 0], [0, 5, 0]], [[2, 0, 0], [0, 5, 0]])
    np.testing.assert_allclose(d, [2.0])


def test_j2b_one_bone_and_a_lone_joint():
    bone = np.array([[0, 0, 0], [1, 0, 0]], dtype=float)
    lone = np.array([[0, 2, 0]], dtype=float)
    # Joints of the bone to the lone joint: 2 and sqrt(5); the lone joint to the bone: 2.
    assert E.j2b_directed(bone, lone, np.zeros((0, 2), int)) == pytest.approx((2 + math.sqrt(5)) / 2)
    assert E.j2b_directed(lone, bone, [[0, 1]]) == pytest.approx(2.0)
    expected = ((2 + math.sqrt(5)) / 2 + 2.0) / 2
    assert E.cd_j2b(bone, [[0, 1]], lone, np.zeros((0, 2), int)) == pytest.approx(expected)
    assert E.cd_j2b(bone, [[0, 1]], lone, np.zeros((0, 2), int), scale=4.0) == pytest.approx(expected / 4)


def test_j2b_joint_above_the_middle_of_a_bone():
    # (1, 1, 0) is 1 from the bone (0,0,0)-(2,0,0) but sqrt(2) from both of its joints.
    assert E.j2b_directed([[1, 1, 0]], [[0, 0, 0], [2, 0, 0]], [[0, 1]]) == pytest.approx(1.0)


def test_j2b_of_a_forest_with_itself_is_zero():
    # Joint 2 is a root with no bone: it is still part of the skeleton.
    positions = np.array([[0, 0, 0], [1, 0, 0], [5, 5, 5]], dtype=float)
    bones = np.array([[0, 1]])
    assert E.cd_j2b(positions, bones, positions, bones) == 0.0
    assert E.cd_b2b(positions, bones, positions, bones) == 0.0


def test_b2b_parallel_bones():
    a = np.array([[0, 0, 0], [2, 0, 0]], dtype=float)
    b = a + [0, 0.3, 0]
    assert E.cd_b2b(a, [[0, 1]], b, [[0, 1]]) == pytest.approx(0.3)


def test_b2b_bone_against_a_point_and_a_shorter_bone():
    bone = np.array([[0, 0, 0], [1, 0, 0]], dtype=float)
    point = np.array([[0, 0, 0]], dtype=float)
    # Along the bone the distance to the point grows from 0 to 1: mean 1/2; the point lies on
    # the bone: 0. CD-B2B = 1/4.
    assert E.cd_b2b(bone, [[0, 1]], point, np.zeros((0, 2), int)) == pytest.approx(0.25)
    long = np.array([[0, 0, 0], [2, 0, 0]], dtype=float)
    # long -> bone: 0 on [0, 1], x - 1 on [1, 2]: (1/2) / 2 = 1/4; bone -> long: 0.
    assert E.cd_b2b(long, [[0, 1]], bone, [[0, 1]]) == pytest.approx(0.125)
    assert E.cd_b2b(long, [[0, 1]], bone, [[0, 1]], scale=0.5) == pytest.approx(0.25)


def test_sample_bones_spreads_by_length():
    points, weights = E.sample_bones([[0, 0, 0], [1, 0, 0], [1, 3, 0]], [[0, 1], [1, 2]], 40)
    assert weights.sum() == pytest.approx(1.0)
    on_first = points[:, 1] == 0
    assert weights[on_first].sum() == pytest.approx(0.25)
    assert on_first.sum() == 10


# ---------------------------------------------------------------------------- joint matching

def test_precision_recall_iou_with_known_matches():
    reference = [[0, 0, 0], [10, 0, 0]]
    predicted = [[0.5, 0, 0], [0, 0.5, 0], [5, 0, 0]]
    precision, recall = E.joint_precision_recall(predicted, reference, 1.0)
    assert precision == pytest.approx(2 / 3)
    assert recall == pytest.approx(1 / 2)
    # One-to-one: only one predicted joint can take reference joint 0: 1 / (3 + 2 - 1).
    assert E.joint_iou(predicted, reference, 1.0) == pytest.approx(0.25)


def test_matching_maximises_pairs_not_greedy_nearest():
    reference = [[0, 0, 0], [1.5, 0, 0]]
    # Predicted 0 is nearest to reference 0 but also within reference 1; predicted 1 can only
    # match reference 0. Greedy nearest matching would give one pair, the optimum two.
    predicted = [[0.6, 0, 0], [-0.5, 0, 0]]
    pairs = E.match_joints(predicted, reference, 1.0)
    np.testing.assert_array_equal(pairs, [[0, 1], [1, 0]])
    assert E.joint_iou(predicted, reference, 1.0) == 1.0


def test_tolerance_is_per_reference_joint():
    reference = [[0, 0, 0], [7, 0, 0]]
    predicted = [[3, 0, 0]]
    assert E.joint_precision_recall(predicted, reference, [0.1, 5.0]) == (1.0, 0.5)
    assert E.joint_precision_recall(predicted, reference, [5.0, 0.1]) == (1.0, 0.5)
    assert E.joint_precision_recall(predicted, reference, [2.0, 2.0]) == (0.0, 0.0)
    assert E.joint_iou(predicted, reference, [2.0, 2.0]) == 0.0


def test_local_shape_diameter_of_a_ball_and_a_tube():
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    d = E.local_shape_diameter([[0, 0, 0]], ball.vertices, ball.faces)
    assert d[0] == pytest.approx(2.0, rel=0.01)
    tube = trimesh.creation.cylinder(radius=0.5, height=20.0, sections=128)
    d = E.local_shape_diameter([[0, 0, 0]], tube.vertices, tube.faces)
    # Twice the median of 0.5 / sin(theta) over directions: 1 / sin 60 deg.
    assert d[0] == pytest.approx(1.0 / math.sin(math.radians(60)), rel=0.01)


# ---------------------------------------------------------------------------- skinning

def test_skin_l1_of_known_weights():
    predicted = [[1.0, 0.0], [0.5, 0.5]]
    reference = [[0.0, 1.0], [0.5, 0.5]]
    assert E.skin_l1(predicted, reference) == pytest.approx(1.0)   # (2 + 0) / 2
    assert E.skin_l1([[2.0, 0.0]], [[1.0, 0.0]]) == 0.0            # rows are normalised
    assert E.skin_l1([[0.75, 0.25]], [[0.25, 0.75]]) == pytest.approx(1.0)


def test_influence_precision_recall():
    predicted = [[0.6, 0.4, 0.0], [1.0, 0.0, 0.0]]
    reference = [[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]]
    # Vertex 0: P = {0, 1}, R = {0}: 1/2, 1. Vertex 1: P = {0}, R = {0, 1}: 1, 1/2.
    assert E.influence_precision_recall(predicted, reference) == (0.75, 0.75)
    # Below the threshold (0.01) a weight is no influence.
    assert E.influence_precision_recall([[0.995, 0.005]], [[1.0, 0.0]]) == (1.0, 1.0)
    assert E.influence_precision_recall([[0.9, 0.1]], [[1.0, 0.0]], threshold=0.2) == (1.0, 1.0)


def test_deformation_error_simple_case():
    positions = [[0, 0, 0], [1, 0, 0]]
    parents = [-1, 0]
    vertices = [[2, 0, 0], [0, 0, 0]]
    rotations = np.stack([np.eye(3), rz(90)])
    # Bound to the child, (2, 0, 0) goes to (1, 1, 0); bound to the root it stays: sqrt(2).
    # The vertex at the root stays with either binding.
    ours = [[0.0, 1.0], [1.0, 0.0]]
    theirs = [[1.0, 0.0], [1.0, 0.0]]
    mean, worst = E.deformation_error(vertices, positions, parents, ours, theirs,
                                      rotations=rotations)
    assert mean == pytest.approx(math.sqrt(2) / 2)
    assert worst == pytest.approx(math.sqrt(2))
    # Half-and-half: (1.5, 0.5, 0) against (2, 0, 0).
    mean, worst = E.deformation_error(vertices[:1], positions, parents, [[0.5, 0.5]],
                                      [[1.0, 0.0]], rotations=rotations, scale=2.0)
    assert mean == pytest.approx(math.sqrt(0.5) / 2)
    assert worst == pytest.approx(math.sqrt(0.5) / 2)


def test_deformation_error_zero_for_equal_weights_and_seeded():
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(5, 3))
    parents = [-1, 0, 1, 1, 3]
    vertices = rng.normal(size=(50, 3))
    w = rng.random((50, 5))
    other = rng.random((50, 5))
    assert E.deformation_error(vertices, positions, parents, w, w) == (0.0, 0.0)
    first = E.deformation_error(vertices, positions, parents, w, other, seed=3)
    again = E.deformation_error(vertices, positions, parents, w, other, seed=3)
    assert first == again and first[0] > 0 and first[1] >= first[0]
    assert E.deformation_error(vertices, positions, parents, w, other, seed=4) != first


def test_random_rotations_are_rotations_within_the_angle():
    r = E.random_rotations(200, max_angle=30.0, rng=7)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", r, r), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0)
    angles = np.degrees(np.arccos(np.clip((np.trace(r, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert angles.max() <= 30.0 + 1e-9 and angles.max() > 25.0
    np.testing.assert_array_equal(r, E.random_rotations(200, max_angle=30.0, rng=7))


def test_inputs_are_not_modified():
    w = np.array([[2.0, 0.0], [1.0, 1.0]])
    copy = w.copy()
    E.skin_l1(w, w)
    E.influence_precision_recall(w, w)
    E.deformation_error([[0, 0, 0], [1, 1, 1]], [[0, 0, 0], [1, 0, 0]], [-1, 0], w, w)
    np.testing.assert_array_equal(w, copy)


# ---------------------------------------------------------------------------- whole rigs

class _Reference:
    def __init__(self, skeleton, weights, model_path=None):
        self.skeleton = skeleton
        self.weights = weights
        self.model_path = model_path


def _box_rig():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=(4.0, 1.0, 1.0)).subdivide().subdivide()
    skel = skeleton([[-1.5, 0, 0], [0, 0, 0], [1.5, 0, 0]], [-1, 0, 1])
    x = box.vertices[:, 0]
    weights = np.stack([np.clip(-x / 2, 0, 1), 1 - np.abs(x) / 2, np.clip(x / 2, 0, 1)], axis=1)
    return box, skel, weights


def test_a_reference_against_itself():
    box, skel, weights = _box_rig()
    reference = _Reference(skel, weights)
    binding = Binding(joints=np.tile(np.arange(3), (len(weights), 1)), weights=weights,
                      method="test")
    metrics = E.evaluate_rig((skel, binding), reference, (box.vertices, box.faces))
    for key in ("cd_j2j", "cd_j2b", "cd_b2b", "skin_l1", "deform_mean", "deform_max"):
        assert metrics[key] == pytest.approx(0.0, abs=1e-12), key
    for key in ("joint_precision", "joint_recall", "joint_iou", "skin_precision", "skin_recall",
                "joint_ratio"):
        assert metrics[key] == 1.0, key
    assert metrics["n_joints"] == metrics["n_joints_reference"] == 3
    assert list(metrics) == list(E.METRICS)


def test_a_shifted_skeleton_on_a_box():
    box, skel, weights = _box_rig()
    reference = _Reference(skel, weights)
    # Two joints, 0.25 above the reference's end joints: inside their shape diameter (> 1).
    ours = skeleton([[-1.5, 0.25, 0], [1.5, 0.25, 0]], [-1, 0])
    metrics = E.evaluate_rig(ours, reference, (box.vertices, box.faces))
    scale = 4.0
    # ours -> ref: 0.25 each; ref -> ours: 0.25, 0.25 and 0.25 for the middle one (it is not
    # nearer a predicted joint than sqrt(1.5^2 + 0.25^2)): (0.25 + mean(0.25, 1.5207, 0.25))/2.
    middle = math.hypot(1.5, 0.25)
    assert metrics["cd_j2j"] == pytest.approx((0.25 + (0.5 + middle) / 3) / 2 / scale)
    assert metrics["cd_j2b"] == pytest.approx(0.25 / scale)
    assert metrics["cd_b2b"] == pytest.approx(0.25 / scale)
    assert metrics["joint_precision"] == 1.0
    assert metrics["joint_recall"] == pytest.approx(2 / 3)
    assert metrics["joint_iou"] == pytest.approx(2 / 3)
    assert metrics["joint_precision_1to1"] == 1.0
    assert metrics["joint_recall_1to1"] == pytest.approx(2 / 3)
    # A tenth of the shape diameter (about 0.1 here) is tighter than 0.25: nothing matches.
    tight = E.evaluate_rig(ours, reference, (box.vertices, box.faces), tolerance_factor=0.1)
    assert tight["joint_precision"] == tight["joint_recall"] == tight["joint_iou"] == 0.0
    assert metrics["joint_ratio"] == pytest.approx(2 / 3)
    assert "skin_l1" not in metrics
    # Skinning metrics from weights given on the reference skeleton.
    rigid = np.eye(3)[np.argmax(weights, axis=1)]
    metrics = E.evaluate_rig(ours, reference, (box.vertices, box.faces), skin=rigid)
    assert metrics["skin_l1"] == pytest.approx(np.abs(rigid - weights).sum(axis=1).mean())
    assert metrics["deform_mean"] > 0


@pytest.mark.skipif(not os.path.isdir(RIGGED), reason="shared rigged data not present")
def test_an_artist_reference_against_itself():
    from forcerig.io.reference import read_reference

    reference = read_reference(RIGGED, "quaternius_cow")   # a forest: lone roots count
    metrics = E.evaluate_rig(reference.skeleton, reference, reference.model_path,
                             skin=reference.weights)
    for key in ("cd_j2j", "cd_j2b", "cd_b2b", "skin_l1", "deform_mean", "deform_max"):
        assert metrics[key] == pytest.approx(0.0, abs=1e-12), key
    for key in ("joint_precision", "joint_recall", "joint_iou", "skin_precision", "skin_recall"):
        assert metrics[key] == 1.0, key


# ---------------------------------------------------------------------------- data sets

def _write_dataset(folder):
    """One model, ``bar``: a subdivided 4 x 1 x 1 box with a three-joint artist skeleton and a
    non-deforming helper root."""
    import json

    box, skel, weights = _box_rig()
    with open(folder / "bar.bind.obj", "w") as handle:
        for v in box.vertices:
            handle.write(f"v {v[0]:.9g} {v[1]:.9g} {v[2]:.9g}\n")
        for f in box.faces:
            handle.write(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n")
    names = ["helper", "a", "b", "c"]
    joints = {"names": names,
              "positions": [[0, 5, 0]] + skel.positions.tolist(),
              "parents": [-1, 0, 1, 2],
              "deforming": [False, True, True, True]}
    (folder / "bar.joints.json").write_text(json.dumps(joints))
    full = np.concatenate([np.zeros((len(weights), 1)), weights], axis=1)
    np.savez(folder / "bar.skin.npz", weights=full.astype(np.float16), names=np.array(names))
    return box, skel, weights


def test_evaluate_dataset_writes_the_report(tmp_path):
    import json

    from forcerig.pipeline import Rig, RigOptions
    from forcerig.io.reference import read_reference

    data = tmp_path / "data"
    data.mkdir()
    _write_dataset(data)
    calls = []

    def artist_rigger(model, **options):
        calls.append(options)
        reference = read_reference(data, "bar")
        n, j = reference.weights.shape
        return Rig(model=model, skeleton=reference.skeleton,
                   binding=Binding(np.tile(np.arange(j), (n, 1)), reference.weights, "artist"),
                   options=RigOptions(binding="smooth-euclidean-joints"))

    seen = []
    out = tmp_path / "report"
    report = E.evaluate_dataset(data, out, rig_function=artist_rigger, voxel_size=0.05,
                                progress=lambda *a: seen.append(a))
    assert calls == [{"voxel_size": 0.05}]
    assert seen == [("bar", 0, 1), ("bar", 1, 1)]
    row = report["models"]["bar"]
    assert row["n_joints"] == row["n_joints_reference"] == 3          # the helper is dropped
    assert row["cd_j2j"] == 0.0 and row["joint_precision"] == 1.0 and row["joint_iou"] == 1.0
    assert 0.0 <= row["skin_l1"] <= 2.0 and "skin_l1_paper" in row
    assert report["statistics"]["median"]["cd_j2j"] == 0.0
    assert json.loads((out / "report.json").read_text())["models"]["bar"]["n_joints"] == 3
    text = (out / "report.md").read_text()
    assert "| bar | 3 | 3 | 1.00 | 0.0000 |" in text
    assert "| **mean** |" in text and "| **median** |" in text
    assert (out / "bar.png").stat().st_size > 1000


def test_evaluate_dataset_reports_a_failing_model(tmp_path):
    from forcerig.core.errors import InputError

    data = tmp_path / "data"
    data.mkdir()
    _write_dataset(data)

    def broken(model, **options):
        raise InputError("cannot rig this", "bar")

    report = E.evaluate_dataset(data, tmp_path / "out", rig_function=broken, pictures=False)
    assert "cannot rig this" in report["models"]["bar"]["error"]
    assert "failed" in (tmp_path / "out" / "report.md").read_text()


def test_reference_from_rig_drops_weightless_joints():
    from forcerig.pipeline import Rig

    box, _, weights = _box_rig()
    # Joint 0 is a weightless helper root; joint 2 a weightless joint between 1 and 3.
    skel = skeleton([[0, 5, 0], [-1.5, 0, 0], [-0.5, 0, 0], [1.5, 0, 0]], [-1, 0, 1, 2])
    dense = np.zeros((len(weights), 4))
    dense[:, 1] = weights[:, 0] + weights[:, 1] / 2
    dense[:, 3] = weights[:, 2] + weights[:, 1] / 2
    n = len(dense)
    rig = Rig(model=None, skeleton=skel,
              binding=Binding(np.tile(np.arange(4), (n, 1)), dense, "test"))
    reference = E.reference_from_rig(rig, name="bar", model_path="bar.glb")
    np.testing.assert_array_equal(reference.joint_index, [1, 3])
    np.testing.assert_array_equal(reference.skeleton.parents, [-1, 0])
    np.testing.assert_allclose(reference.weights, dense[:, [1, 3]])
    assert reference.names == ("j1", "j3")


# ---------------------------------------------------------------------------- rig files

def _box_reference_rig():
    import forcerig
    from forcerig.pipeline import Rig

    box, skel, weights = _box_rig()
    model = forcerig.load((box.vertices, box.faces))
    n = len(weights)
    binding = Binding(np.tile(np.arange(3), (n, 1)), weights, "artist")
    return Rig(model=model, skeleton=skel, binding=binding), box


def _write_obj(path, vertices, faces):
    with open(path, "w") as handle:
        for v in vertices:
            handle.write(f"v {float(v[0])!r} {float(v[1])!r} {float(v[2])!r}\n")
        for f in faces:
            handle.write(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n")


def test_rignet_reference_against_itself_and_a_moved_copy(tmp_path):
    import dataclasses

    from forcerig.export.rignet import write_rignet

    rig, box = _box_reference_rig()
    _write_obj(tmp_path / "bar.obj", box.vertices, box.faces)
    write_rignet(rig, tmp_path / "bar_rig.txt")
    # The mesh of NAME_rig.txt is found as NAME.obj beside it.
    metrics = E.evaluate_files(tmp_path / "bar_rig.txt", tmp_path / "bar_rig.txt")
    assert metrics["cd_j2j"] == 0.0 and metrics["joint_iou"] == 1.0
    assert metrics["skin_l1"] == 0.0 and metrics["deform_max"] == 0.0
    moved = dataclasses.replace(rig, skeleton=dataclasses.replace(
        rig.skeleton, positions=rig.skeleton.positions + [0.0, 0.2, 0.0]))
    write_rignet(moved, tmp_path / "moved.txt")
    metrics = E.evaluate_files(tmp_path / "moved.txt", tmp_path / "bar_rig.txt",
                               mesh=tmp_path / "bar.obj")
    assert metrics["cd_j2j"] == pytest.approx(0.2 / 4.0)
    assert "skin_l1" not in metrics          # bound to another skeleton: no skinning metrics


def test_glb_reference_drops_weightless_joints(tmp_path):
    from forcerig.export.gltf import write_glb
    from forcerig.pipeline import Rig

    rig, box = _box_reference_rig()
    # Add a weightless helper root above the three joints.
    helper = skeleton([[0, 3, 0], [-1.5, 0, 0], [0, 0, 0], [1.5, 0, 0]], [-1, 0, 1, 2])
    binding = Binding(rig.binding.joints + 1, rig.binding.weights, "artist")
    write_glb(Rig(model=rig.model, skeleton=helper, binding=binding), tmp_path / "bar.glb",
              animation=False)
    reference, model = E.read_reference_file(tmp_path / "bar.glb")
    assert reference.n_joints == 3
    np.testing.assert_allclose(reference.skeleton.positions, rig.skeleton.positions, atol=1e-6)
    metrics = E.evaluate_files(tmp_path / "bar.glb", tmp_path / "bar.glb")
    # The helper, 3 above the middle joint, counts as one of our four joints: 3 / 4 one way, 0
    # the other, over a box 4 long.
    assert metrics["cd_j2j"] == pytest.approx(0.75 / 2 / 4.0)
    # Our glb holds the helper too; its weights over the reference's joints are used.
    assert metrics["skin_l1"] == pytest.approx(0.0, abs=1e-6)
    assert metrics["joint_precision"] == pytest.approx(0.75)   # the helper matches nothing


@pytest.mark.skipif(not os.path.isdir(RIGGED), reason="shared rigged data not present")
@pytest.mark.parametrize("name", ["fox", "quaternius_cow", "webxr_hand_left"])
def test_artist_glb_reads_as_the_shared_reference(name):
    """fox: helper roots; cow: an FBX conversion with its mesh node turned upright; the hand:
    25 joints with a flat hierarchy (a forest)."""
    from forcerig.io.reference import read_reference

    from_glb, model = E.read_reference_glb(os.path.join(RIGGED, name + ".glb"))
    reference = read_reference(RIGGED, name)
    scale = E.bbox_scale(model.input_vertices)
    assert len(model.input_vertices) == reference.n_vertices
    assert set(from_glb.names) == set(reference.names)
    order = [from_glb.names.index(n) for n in reference.names]
    np.testing.assert_allclose(from_glb.skeleton.positions[order], reference.skeleton.positions,
                               atol=1e-5 * scale)
    assert E.skin_l1(from_glb.weights[:, order], reference.weights) < 1e-3   # float16 storage


def test_format_comparison_puts_reports_side_by_side():
    def report(j2j, met):
        return {"statistics": {"median": {"cd_j2j": j2j, "joint_ratio": 1.0},
                               "max": {"cd_j2j": 2 * j2j}},
                "targets": [{"met": m} for m in met]}

    text = E.format_comparison({"paper": report(0.05, [False, True]),
                                "forcerig": report(0.03, [True, True])})
    lines = text.splitlines()
    assert lines[0] == "| median over models | paper | forcerig |"
    assert "| CD-J2J | 0.0500 | 0.0300 |" in lines
    assert "| CD-J2J (worst model) | 0.1000 | 0.0600 |" in lines
    assert lines[-1] == "| targets met | 1 of 2 | 2 of 2 |"
    assert not any("skin L1" in line for line in lines)     # not measured by either


def test_surface_tolerance_is_twice_the_distance_to_the_surface():
    from types import SimpleNamespace

    from forcerig.evaluate import surface_tolerance

    reference = SimpleNamespace(surface_distance=np.array([0.5, 0.0, 2.25]))
    assert np.array_equal(surface_tolerance(reference), [1.0, 0.0, 4.5])
