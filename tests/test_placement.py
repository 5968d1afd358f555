"""The learned joint placement: tree export, the shipped model, training, the CLI."""

import json
import os

import numpy as np
import pytest
import trimesh

from forcerig.skeleton import placement as P
from forcerig.cli import main
from forcerig.core.errors import InputError
from forcerig.evaluate import surface_tolerance
from forcerig.pipeline import clean_chains, force_field, rig, skeletonize
from forcerig.io.reference import read_reference
from forcerig.core.options import SkeletonOptions
from forcerig.evaluate.training import train_placement

VOXEL = 0.04


def _capsule(length=3.0, radius=0.4, axis=2):
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[24, 24])
    if axis != 2:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return mesh


def _write_rig(folder, name, mesh, joints, parents):
    """A model laid out like the shared data: one-hot weights to the nearest joint."""
    vertices = np.asarray(mesh.vertices)
    mesh.export(str(folder / f"{name}.bind.obj"))
    names = [f"j{i}" for i in range(len(joints))]
    (folder / f"{name}.joints.json").write_text(json.dumps({
        "names": names, "positions": np.asarray(joints).tolist(), "parents": parents,
        "deforming": [True] * len(joints)}))
    nearest = np.linalg.norm(vertices[:, None] - np.asarray(joints)[None], axis=2).argmin(axis=1)
    weights = np.zeros((len(vertices), len(joints)), dtype=np.float16)
    weights[np.arange(len(vertices)), nearest] = 1
    np.savez(folder / f"{name}.skin.npz", weights=weights, names=np.array(names))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Three capsules of different lengths, their artist joints evenly along the axis."""
    folder = tmp_path_factory.mktemp("rigs")
    for k, length in enumerate((2.0, 3.0, 4.0)):
        n = 3 + k
        z = np.linspace(-0.5 * length, 0.5 * length, n)
        joints = np.stack([np.zeros(n), np.zeros(n), z], axis=1)
        _write_rig(folder, f"capsule{k}", _capsule(length), joints, [-1] + list(range(n - 1)))
    return folder


def test_forest_export_matches_scikit_learn():
    sklearn = pytest.importorskip("sklearn.ensemble")
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 5))
    y = np.sin(x[:, 0]) + x[:, 1] * x[:, 2]
    model = sklearn.GradientBoostingRegressor(n_estimators=30, max_depth=3, init="zero",
                                              random_state=0).fit(x, y)
    forest = P._Forest.from_sklearn(model)
    test = rng.normal(size=(100, 5))
    assert np.allclose(forest(test), model.predict(test), rtol=0, atol=1e-9)
    back = P._Forest.from_dict(json.loads(json.dumps(forest.to_dict())))
    assert np.array_equal(back(test), forest(test))


def test_shipped_model_loads_and_is_small():
    assert os.path.getsize(P.SHIPPED) < 1_000_000
    placement = P.load_placement()
    assert placement is P.load_placement()  # loaded once
    assert len(placement.meta["models"]) == 62
    assert placement.count.roots.size > 0 and placement.score.roots.size > 0


def test_bad_placement_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{}")
    with pytest.raises(InputError, match="not a placement file"):
        P.load_placement(path)
    with pytest.raises(InputError, match="missing.json: no such file"):
        P.load_placement(tmp_path / "missing.json")


def test_learned_capsule_gets_its_axis():
    mesh = _capsule(3.0, 0.4, axis=0)
    result = rig(mesh, voxel_size=VOXEL, placement="learned", allow_single_joint=True)
    positions = result.skeleton.positions
    assert result.skeleton.n_joints >= 2
    # Every joint on the capsule's axis (x after the rotation), within a voxel of the unit
    # cube (the capsule's length, 3.8, is the unit).
    assert np.abs(positions[:, 1:]).max() <= 3.8 * VOXEL
    spread = positions[:, 0].max() - positions[:, 0].min()
    assert spread > 0.5 * 3.0


def test_even_placement_spacing(monkeypatch):
    mesh = _capsule(3.0, 0.4)
    field = force_field(mesh, voxel_size=VOXEL)
    monkeypatch.setattr("forcerig.skeleton.steps.MIRROR_IOU", 0.0)
    skeleton = skeletonize(field, SkeletonOptions(placement="even", tip_ratio=0.0))
    stage = clean_chains(field)
    assert len(stage.chains) == 1
    length = stage.chains[0].length(stage.graph)
    expected = max(1, int(np.floor(length / (P.EVEN_SPACING * VOXEL) + 0.5))) + 1
    assert skeleton.n_joints == expected


def test_training_is_deterministic(dataset):
    pytest.importorskip("sklearn")
    options = {"voxel_size": VOXEL}
    from forcerig.pipeline import make_options

    a = train_placement(dataset, options=make_options(**options)).to_json()
    b = train_placement(dataset, options=make_options(**options)).to_json()
    assert a == b
    data = json.loads(a)
    assert data["format"] == P.FORMAT
    assert data["meta"]["models"] == ["capsule0", "capsule1", "capsule2"]


def test_training_rows_snap_the_artist_joints(dataset):
    reference = read_reference(dataset, "capsule2")
    field = force_field(reference.model_path, voxel_size=VOXEL)
    stage = clean_chains(field)
    # Three joints on the axis, well inside.
    joints = np.array([[0, 0, -1.0], [0, 0, 0.0], [0, 0, 1.0]])
    surface = np.array([0.4, 0.4, 0.4])
    chain_x, counts, point_x, point_y = P.training_rows(field, stage, joints, surface)
    assert chain_x.shape == (1, len(P.CHAIN_FEATURES))
    assert point_x.shape == (len(point_y), len(P.CHAIN_FEATURES) + len(P.POINT_FEATURES))
    # The inner three snap onto the isolated chain, each a bump of height 1 at its point.
    assert counts.tolist() == [3.0]
    assert int((point_y == 1.0).sum()) == 3
    assert ((point_y >= 0) & (point_y <= 1)).all()


def test_cli_train_then_rig(dataset, tmp_path):
    pytest.importorskip("sklearn")
    out = tmp_path / "placement.json"
    assert main(["train", str(dataset), "-o", str(out), "--voxel-size", str(VOXEL), "-q"]) == 0
    assert P.load_placement(out).meta["models"] == ["capsule0", "capsule1", "capsule2"]
    glb = tmp_path / "capsule.glb"
    assert main(["rig", str(dataset / "capsule1.bind.obj"), "-o", str(glb), "--voxel-size",
                 str(VOXEL), "--placement", str(out), "-q", "--allow-single-joint"]) == 0
    assert glb.exists()


def test_cli_missing_placement(dataset, tmp_path, capsys):
    glb = tmp_path / "x.glb"
    status = main(["rig", str(dataset / "capsule1.bind.obj"), "-o", str(glb), "--placement",
                   str(tmp_path / "nope.json"), "-q"])
    assert status == 2
    assert "nope.json" in capsys.readouterr().err
    assert not glb.exists()


def test_cli_train_refuses_a_bad_output(dataset, tmp_path, capsys):
    assert main(["train", str(dataset), "-o", str(tmp_path / "p.txt"), "-q"]) == 2
    assert ".json" in capsys.readouterr().err


def test_surface_tolerance():
    class Skeleton:
        surface_distance = np.array([0.5, 2.0])

    assert surface_tolerance(Skeleton()).tolist() == [1.0, 4.0]


SPOT = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "meshes", "spot.obj")


@pytest.mark.skipif(not os.path.exists(SPOT), reason="needs ../shared/data/meshes/spot.obj")
def test_mirror_limbs_gives_spot_both_horns():
    from forcerig.skeleton import chain_degrees, grid_mirror_plane

    field = force_field(SPOT)
    axis, m, _ = grid_mirror_plane(field.grid, min_iou=0.9)
    h = field.grid.voxel_size
    plane = field.grid.origin[axis] + (0.5 * m + 0.5) * h

    def unpaired(options):
        stage = clean_chains(field, options)
        degree = chain_degrees(stage.chains)
        leaves = [n for n, d in degree.items() if d == 1]
        points = stage.graph.positions
        on = np.unique(np.concatenate([c.path for c in stage.chains]))
        count = 0
        for leaf in leaves:
            if abs(points[leaf, axis] - plane) < 3 * h:
                continue
            mirrored = points[leaf].copy()
            mirrored[axis] = 2 * plane - mirrored[axis]
            if np.linalg.norm(points[on] - mirrored, axis=1).min() > 3 * h:
                count += 1
        return count

    assert unpaired(SkeletonOptions()) == 1  # one horn
    assert unpaired(SkeletonOptions(mirror_limbs=True)) == 0
