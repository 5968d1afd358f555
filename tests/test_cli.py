"""The command line end to end: summaries, outputs, and one-line errors for bad input."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from forcerig.cli import main


def write_mesh(path, mesh):
    mesh.export(path)
    return str(path)


@pytest.fixture
def sphere_file(tmp_path):
    return write_mesh(tmp_path / "sphere.obj", trimesh.creation.icosphere(3))


def run(argv, capsys):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_field_summary_and_npz(sphere_file, tmp_path, capsys):
    out_file = tmp_path / "field.npz"
    status, out, err = run(["field", sphere_file, "-o", out_file, "--voxel-size", 1 / 32], capsys)
    assert status == 0, err
    assert "interior:" in out and "rays:" in out and "escaped" in out
    saved = np.load(out_file)
    assert saved["magnitude"].shape == (len(saved["points"]),)
    # Points come back in the input's frame: inside the unit-radius sphere.
    assert np.linalg.norm(saved["points"], axis=1).max() < 1.0
    assert sorted(os.listdir(tmp_path)) == ["field.npz", "sphere.obj"]


@pytest.mark.parametrize("directions, count", [("lattice", 98), ("fibonacci", 60)])
def test_field_direction_sets(sphere_file, capsys, directions, count):
    status, out, err = run(["field", sphere_file, "--voxel-size", 1 / 24, "--rays",
                            100 if directions == "lattice" else 60, "--directions", directions],
                           capsys)
    assert status == 0, err
    line = next(x for x in out.splitlines() if x.startswith("rays:"))
    words = line.split()  # rays: CAST cast for PAIRS point-direction pairs (...)
    cast, pairs = int(words[1]), int(words[4])
    assert f"({count} {directions} directions" in line
    interior = int(next(x for x in out.splitlines() if x.startswith("interior:")).split()[1])
    assert pairs == interior * count
    # On the lattice the points along a grid line share their rays.
    assert (cast < pairs / 2) if directions == "lattice" else (cast == pairs)


def bad_inputs(tmp_path):
    cases = {}
    cases["missing"] = (str(tmp_path / "nope.obj"), "no such file")
    empty = tmp_path / "empty.obj"
    empty.write_text("")
    cases["empty"] = (str(empty), "empty")
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"ply\nformat nonsense\n\x00\x01\x02")
    cases["garbage"] = (str(garbage), "end_header")
    points = tmp_path / "points.obj"
    points.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    cases["no faces"] = (str(points), "no")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    cases["nan"] = (str(nan), "NaN")
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    cases["flat"] = (str(flat), "flat")
    suffix = tmp_path / "mesh.xyz"
    suffix.write_text("1 2 3\n")
    cases["suffix"] = (str(suffix), "unsupported")
    return cases


@pytest.mark.parametrize("case", ["missing", "empty", "garbage", "no faces", "nan", "flat", "suffix"])
def test_bad_input_gives_one_line_and_status_2(case, tmp_path, capsys):
    path, words = bad_inputs(tmp_path)[case]
    out_file = tmp_path / "out.npz"
    status, out, err = run(["field", path, "-o", out_file], capsys)
    assert status == 2
    lines = [line for line in err.splitlines() if line.startswith("forcerig: error:")]
    assert len(lines) == 1, err
    assert os.path.basename(path) in lines[0] and words.lower() in lines[0].lower()
    assert "Traceback" not in err
    assert not out_file.exists()


def test_voxel_size_without_interior_and_too_big_grid(sphere_file, tmp_path, capsys):
    plate = write_mesh(tmp_path / "plate.stl", trimesh.creation.box([1.0, 1.0, 0.05]))
    status, _, err = run(["field", plate, "--voxel-size", 0.2], capsys)
    assert status == 2 and "smaller voxel size" in err and "plate.stl" in err
    status, _, err = run(["field", sphere_file, "--voxel-size", 0.0005], capsys)
    assert status == 2 and "use --voxel-size >= " in err
    status, _, err = run(["field", sphere_file, "--voxel-size", -1], capsys)
    assert status == 2 and "--voxel-size must be a number in (0, 1)" in err


def test_help_shows_defaults(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["field", "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "0.015625" in out and "default: 100" in out and "default: auto" in out


def test_console_script_entry_point(sphere_file):
    """The installed process, start-up included: status 2 and one line for a missing file."""
    result = subprocess.run([sys.executable, "-m", "forcerig.cli", "field", sphere_file + "x"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith("forcerig: error:")


@pytest.fixture(scope="module")
def capsule_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("capsule")
    return write_mesh(folder / "capsule.ply",
                      trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16]))


def test_rig_writes_each_format(capsule_file, tmp_path, capsys):
    for name in ("rig.glb", "rig.json", "rig.txt"):
        status, out, err = run(["rig", capsule_file, "-o", tmp_path / name], capsys)
        assert status == 0, err
        assert (tmp_path / name).stat().st_size > 0
        assert "joints" in out and "time:" in out
    text = (tmp_path / "rig.txt").read_text()
    assert text.startswith("joints ") and "\nroot " in text and "\nskin " in text


def test_rig_picture_and_paper_method(capsule_file, tmp_path, capsys):
    # The paper's plain pipeline finds a single joint in this capsule: written only on request.
    status, out, err = run(["rig", capsule_file, "-o", tmp_path / "a.glb", "--method", "paper",
                            "--picture", tmp_path / "a.png", "--allow-single-joint"], capsys)
    assert status == 0, err
    assert "binding:   smooth," in out
    assert ("forcerig: warning: the skeleton has 1 joint(s) and no bone; written because of "
            "--allow-single-joint") in err.splitlines()
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_output_suffix_is_refused(capsule_file, tmp_path, capsys):
    status, _, err = run(["rig", capsule_file, "-o", tmp_path / "rig.abc"], capsys)
    assert status == 2 and "rig.abc" in err
    assert not (tmp_path / "rig.abc").exists()


def test_skeleton_then_bind_then_pose(capsule_file, tmp_path, capsys):
    skeleton = tmp_path / "skel.json"
    status, _, err = run(["skeleton", capsule_file, "-o", skeleton], capsys)
    assert status == 0, err
    status, _, err = run(["bind", capsule_file, "--skeleton", skeleton, "-o", tmp_path / "b.glb"],
                         capsys)
    assert status == 0, err
    import json

    written = json.loads(skeleton.read_text())
    # Rotating the root by 90 degrees about z turns every vertex by 90 degrees about the root
    # (named by the body stage: the first joint's name, whatever the plan).
    status, _, err = run(["pose", tmp_path / "b.glb", "--rotate", f"{written['names'][0]}=z:90",
                          "-o", tmp_path / "posed.obj"], capsys)
    assert status == 0, err
    root = np.array(written["positions"][0])
    rest = trimesh.load(capsule_file, process=False).vertices
    posed = trimesh.load(tmp_path / "posed.obj", process=False).vertices
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(posed, (rest - root) @ turn.T + root, atol=1e-4)


def test_pose_with_a_bad_rotation_is_one_line(capsule_file, tmp_path, capsys):
    run(["rig", capsule_file, "-o", tmp_path / "r.glb"], capsys)
    status, _, err = run(["pose", tmp_path / "r.glb", "--rotate", "root=w:ten",
                          "-o", tmp_path / "p.obj"], capsys)
    assert status == 2 and "root=w:ten" in err
    assert not (tmp_path / "p.obj").exists()


def test_demo_writes_a_rig_a_picture_and_its_viewer_page(tmp_path, capsys):
    status, out, err = run(["demo", "-o", tmp_path], capsys)
    assert status == 0, err
    assert (tmp_path / "wolf.glb").exists() and (tmp_path / "wolf.png").exists()
    page = (tmp_path / "wolf.html").read_text(encoding="utf-8")
    # The page carries the very rig the demo wrote.
    import base64

    assert base64.b64encode((tmp_path / "wolf.glb").read_bytes()).decode("ascii") in page


def test_eval_a_rig_against_its_own_reference(tmp_path, capsys):
    """A rig compared with itself: every distance 0, every joint matched."""
    # Vertices all along the capsule (trimesh's has none between its two caps), so that every
    # joint has some weight: a joint with none is not a deforming joint of the reference.
    capsule = trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16])
    capsule = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(capsule.vertices, capsule.faces,
                                                                max_edge=0.2))
    mesh = write_mesh(tmp_path / "capsule.ply", capsule)
    rig = tmp_path / "rig.glb"
    assert run(["rig", mesh, "-o", rig], capsys)[0] == 0
    status, out, err = run(["eval", rig, rig, "--mesh", mesh], capsys)
    assert status == 0, err
    lines = {line[:17].strip(): line[17:] for line in out.splitlines()}
    assert lines["CD-J2J"].split()[0] == "0.0000"
    assert lines["CD-J2J"].endswith("x the longest side of the mesh's box; joint to nearest "
                                    "joint, mean of both ways (lower is better)")
    assert lines["joint precision"].split()[0] == "1.0000"
    assert "cd_j2j" not in out and "joint_iou" not in out


def test_eval_needs_two_rigs_or_a_dataset(capsys):
    status, _, err = run(["eval"], capsys)
    assert status == 2 and "--dataset" in err


def test_an_output_in_a_missing_folder_is_refused_before_the_work(capsule_file, tmp_path, capsys,
                                                                 monkeypatch):
    import forcerig.pipeline

    def must_not_run(*args, **kwargs):
        raise AssertionError("rigged before checking the output")

    monkeypatch.setattr(forcerig.pipeline, "rig", must_not_run)
    status, _, err = run(["rig", capsule_file, "-o", tmp_path / "missing" / "x.glb"], capsys)
    assert status == 2 and "does not exist" in err
