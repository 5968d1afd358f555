"""FBX through Blender: read back by Blender's own FBX importer, the file holds one armature
with our bone names and hierarchy, our weights on every vertex (within 1e-4), and the demo
animation; without Blender, one line saying how to get it and no file."""

from __future__ import annotations

import json
import os
import stat
import subprocess

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import forcerig
from forcerig import export
from forcerig.cli import main
from forcerig.core.errors import ExternalToolError, MissingDependencyError
from forcerig.export import fbx
from test_export import wide_rig
from test_posing import branch_rig

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER_PYTHON = os.path.join(ROOT, ".venv-blender", "bin", "python")
PROBE = os.path.join(ROOT, "tests", "fbx_probe.py")


@pytest.fixture
def blender(monkeypatch):
    if not os.path.exists(BLENDER_PYTHON):
        pytest.skip("no Blender venv: `make test` creates .venv-blender (pip install bpy)")
    monkeypatch.setenv(fbx.BLENDER_VARIABLE, BLENDER_PYTHON)
    return BLENDER_PYTHON


@pytest.fixture
def no_blender(monkeypatch, tmp_path):
    """An environment with no Blender anywhere: no variable, nothing on PATH, no bpy here."""
    monkeypatch.delenv(fbx.BLENDER_VARIABLE, raising=False)
    empty = tmp_path / "empty-bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    real_find_spec = fbx.importlib.util.find_spec
    monkeypatch.setattr(fbx.importlib.util, "find_spec",
                        lambda name, *a: None if name == "bpy" else real_find_spec(name, *a))


def read_back(path):
    done = subprocess.run([BLENDER_PYTHON, PROBE, str(path)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = [line for line in done.stdout.splitlines() if line.startswith("FORCERIG_PROBE ")]
    assert len(lines) == 1, done.stdout[-3000:] + done.stderr[-3000:]
    return json.loads(lines[0].split(" ", 1)[1])


@pytest.mark.slow
@pytest.mark.parametrize("make", [branch_rig, wide_rig])
def test_fbx_read_back_by_blender_has_our_bones_weights_and_animation(make, blender, tmp_path):
    rig = make()
    path = tmp_path / "rig.fbx"
    assert export.write(rig, path) == "fbx"
    assert path.read_bytes()[:21] == b"Kaydara FBX Binary  \x00"
    assert_same_rig(read_back(path), rig)


def assert_same_rig(report, rig):
    """Blender's reading of our FBX: one armature, our bones and parents, our weights."""
    names = list(rig.skeleton.names)
    assert report["armatures"] == 1 and report["meshes"] == 1
    assert report["objects"] == ["ARMATURE", "MESH"]
    expected = {names[j]: (names[p] if p >= 0 else None) for j, p in enumerate(rig.skeleton.parents)}
    assert report["bones"] == expected
    assert len(report["actions"]) == 1 and next(iter(report["actions"].values())) > 0

    # Blender splits vertices by normals and UVs: match each of its vertices to ours by position.
    rest = np.array(report["rest"])
    bind = rig.model.input_vertices
    distance, ours = cKDTree(bind).query(rest)
    assert distance.max() < 1e-5
    assert len(np.unique(ours)) == len(bind)
    weights = np.zeros((len(rest), len(names)))
    for i, groups in enumerate(report["weights"]):
        for name, weight in groups.items():
            weights[i, names.index(name)] = weight
    np.testing.assert_allclose(weights, rig.binding.dense(len(names))[ours], rtol=0, atol=1e-4)


@pytest.mark.slow
def test_fbx_is_deterministic_and_replaces_a_file_only_when_done(blender, tmp_path):
    rig = branch_rig()
    first, second = tmp_path / "a.fbx", tmp_path / "b.fbx"
    fbx.write_fbx(rig, first)
    second.write_bytes(b"old")
    fbx.write_fbx(rig, second)
    assert first.read_bytes() == second.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fbx", "b.fbx"]


@pytest.mark.slow
def test_cli_rig_to_fbx(blender, tmp_path, capsys):
    model = tmp_path / "capsule.ply"
    trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16]).export(model)
    for argv, name in (([], "a.fbx"), (["--format", "fbx"], "b.fbx")):
        status = main(["rig", str(model), "-o", str(tmp_path / name), "-q", *argv])
        out, err = capsys.readouterr()
        assert status == 0, err
        assert (tmp_path / name).read_bytes()[:18] == b"Kaydara FBX Binary"
    # The very rig forcerig makes of this model (deterministic), as Blender reads it back.
    assert_same_rig(read_back(tmp_path / "a.fbx"), forcerig.rig(str(model)))


def test_without_blender_one_line_says_how_to_get_it(no_blender, tmp_path, capsys):
    with pytest.raises(MissingDependencyError, match="writing FBX needs Blender"):
        fbx.find_blender()
    model = tmp_path / "capsule.ply"
    trimesh.creation.capsule(height=2.0, radius=0.4, count=[8, 8]).export(model)
    status = main(["rig", str(model), "-o", str(tmp_path / "rig.fbx")])
    out, err = capsys.readouterr()
    assert status == 2
    assert err == f"forcerig: error: {fbx.HOW_TO_GET_BLENDER}\n"
    assert out == ""  # refused before rigging
    assert sorted(p.name for p in tmp_path.iterdir()) == ["capsule.ply", "empty-bin"]


def test_blender_found_in_order(no_blender, tmp_path, monkeypatch):
    on_path = tmp_path / "empty-bin" / "blender"
    on_path.write_text("#!/bin/sh\nexit 0\n")
    on_path.chmod(on_path.stat().st_mode | stat.S_IXUSR)
    found = fbx.find_blender()
    assert (found.executable, found.kind, found.origin) == (str(on_path), "blender", "PATH")
    assert found.command("s.py", "a", "b")[-5:] == ["--python", "s.py", "--", "a", "b"]

    monkeypatch.setenv(fbx.BLENDER_VARIABLE, "/no/such/python3")
    with pytest.raises(MissingDependencyError, match="FORCERIG_BLENDER='/no/such/python3' is not"):
        fbx.find_blender()
    python = tmp_path / "python3.11"
    python.write_text("#!/bin/sh\nexit 0\n")
    python.chmod(python.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv(fbx.BLENDER_VARIABLE, str(python))
    found = fbx.find_blender()
    assert (found.kind, found.origin) == ("python", "FORCERIG_BLENDER")
    assert found.command("s.py", "a", "b") == [str(python), "s.py", "a", "b"]


def test_a_failing_blender_is_one_error_and_leaves_the_old_file(no_blender, tmp_path, monkeypatch):
    fake = tmp_path / "python-broken"
    fake.write_text("#!/bin/sh\necho 'noise' >&2\necho 'FORCERIG_FBX_ERROR RuntimeError: no' >&2\n"
                    "exit 1\n")
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv(fbx.BLENDER_VARIABLE, str(fake))
    target = tmp_path / "rig.fbx"
    target.write_bytes(b"old")
    with pytest.raises(ExternalToolError) as caught:
        fbx.write_fbx(branch_rig(), target)
    assert str(caught.value) == (f"{target}: Blender ({fake}, from FORCERIG_BLENDER) could not "
                                 "export FBX: RuntimeError: no")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty-bin", "python-broken", "rig.fbx"]


@pytest.mark.slow
def test_batch_to_fbx(blender, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16]).export(folder / "cap.ply")
    (result,) = list(forcerig.rig_many([folder / "cap.ply"], tmp_path / "out", format="fbx",
                                       jobs=1))
    assert (result.status, result.output) == ("ok", str(tmp_path / "out" / "cap.fbx"))
    assert_same_rig(read_back(result.output), forcerig.rig(str(folder / "cap.ply")))


def test_batch_to_fbx_without_blender_is_refused_before_the_work(no_blender, tmp_path):
    with pytest.raises(MissingDependencyError, match="writing FBX needs Blender"):
        forcerig.rig_many([tmp_path / "x.ply"], tmp_path / "out", format="fbx")
    assert not (tmp_path / "out").exists()
