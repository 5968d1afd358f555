"""A corpus of bad options and bad output locations, generated here (no binaries checked in).

Every case asserts: exit status 2; exactly one stderr line, ``forcerig: error: ...``, naming the
file (or the flag) and the problem; no traceback; nothing written; the input files unchanged
(hash before and after). Runs use ``-q`` so that stderr holds nothing but errors.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import trimesh

import forcerig
from forcerig.cli import main
from forcerig.core.errors import ForcerigError, OptionError, OutputError, UnusableRigError
from forcerig.io import atomic

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _hashes(folder) -> dict:
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = os.path.join(root, name)
            key = os.path.relpath(path, folder)
            if os.path.isfile(path) and not os.path.islink(path):
                with open(path, "rb") as handle:
                    out[key] = hashlib.sha256(handle.read()).hexdigest()
            else:
                out[key] = "link" if os.path.islink(path) else "folder"
    return out


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A capsule as OBJ and as GLB, a skeleton JSON and a rig GLB made from it."""
    folder = tmp_path_factory.mktemp("inputs")
    capsule = trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16])
    capsule.export(folder / "capsule.obj")
    capsule.export(folder / "fox.glb")
    assert main(["rig", str(folder / "capsule.obj"), "-o", str(folder / "rig.glb"), "-q"]) == 0
    assert main(["skeleton", str(folder / "capsule.obj"), "-o", str(folder / "skel.json"),
                 "-q"]) == 0
    return folder


@pytest.fixture
def work(inputs, tmp_path, monkeypatch):
    """A fresh folder holding copies of the inputs, as the current folder."""
    import shutil

    for name in os.listdir(inputs):
        shutil.copy(inputs / name, tmp_path / name)
    (tmp_path / "a_file").write_text("not a folder\n")
    (tmp_path / "a_folder").mkdir()
    monkeypatch.chdir(tmp_path)
    return tmp_path


def refused(argv, capsys, folder, *words):
    """Run ``argv``; check status 2, one error line holding every word, no change on disk."""
    before = _hashes(folder)
    status = main([str(a) for a in argv] + ["-q"])
    out, err = capsys.readouterr()
    assert status == 2, (argv, out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("forcerig: error: "), err
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert _hashes(folder) == before, "a file was written, changed or removed"
    assert out == ""
    return lines[0]


def _no_work(monkeypatch):
    """Any stage that runs fails the test: the error must come before the work."""
    import forcerig.field.force
    import forcerig.io.model
    import forcerig.pipeline

    def must_not_run(*args, **kwargs):
        raise AssertionError("work started before the options and outputs were checked")

    monkeypatch.setattr(forcerig.pipeline, "rig", must_not_run)
    monkeypatch.setattr(forcerig.pipeline, "field_with", must_not_run)
    monkeypatch.setattr(forcerig.pipeline, "skeleton_with", must_not_run)
    monkeypatch.setattr(forcerig.field.force, "force_field", must_not_run)
    monkeypatch.setattr(forcerig.io.model, "load", must_not_run)


# --------------------------------------------------------------------------------------------
# Outputs that would overwrite an input

def test_default_output_beside_its_glb_input_does_not_clobber_it(work, capsys):
    before = _hashes(work)
    status = main(["rig", "fox.glb"])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert ("forcerig: writing fox.rig.glb: the default name fox.glb is the input fox.glb, "
            "which forcerig never overwrites") in err.splitlines()
    assert "wrote:     fox.rig.glb" in out.splitlines()
    after = _hashes(work)
    assert after.pop("fox.rig.glb") and after == before


def test_bind_default_output_beside_its_glb_input_does_not_clobber_it(work, capsys):
    before = _hashes(work)
    status = main(["bind", "fox.glb", "--skeleton", "skel.json", "-q"])
    _, err = capsys.readouterr()
    assert status == 0, err
    after = _hashes(work)
    assert after.pop("fox.rig.glb") and after == before


@pytest.mark.parametrize("how", ["same", "dotted", "absolute", "symlink", "hardlink"])
def test_output_equal_to_the_input_is_refused(work, capsys, monkeypatch, how):
    _no_work(monkeypatch)
    target = {"same": "fox.glb", "dotted": "a_folder/../fox.glb",
              "absolute": str(work / "fox.glb"), "symlink": "link.glb",
              "hardlink": "hard.glb"}[how]
    if how == "symlink":
        os.symlink("fox.glb", "link.glb")
    if how == "hardlink":
        os.link("fox.glb", "hard.glb")
    refused(["rig", "fox.glb", "-o", target], capsys, work, "it is the input file fox.glb",
            "never overwrites", f"output {target} (-o)")


def test_output_equal_to_an_input_is_refused_by_bind_and_pose(work, capsys, monkeypatch):
    _no_work(monkeypatch)
    refused(["bind", "fox.glb", "--skeleton", "skel.json", "-o", "./fox.glb"], capsys, work,
            "it is the input file fox.glb")
    refused(["bind", "capsule.obj", "--skeleton", "skel.json", "-o", "skel.json"], capsys, work,
            "it is the input file skel.json")
    refused(["bind", "capsule.obj", "--skeleton", "rig.glb", "-o", "rig.glb"], capsys, work,
            "it is the input file rig.glb")
    refused(["pose", "rig.glb", "--rotate", "root=z:10", "-o", "rig.glb"], capsys, work,
            "it is the input file rig.glb")


# --------------------------------------------------------------------------------------------
# Output locations: checked before the work

OUTPUT_CASES = [
    # (argv after the model, words of the message)
    (["-o", "missing/x.glb"], ["output missing/x.glb (-o)", "folder missing does not exist"]),
    (["-o", "a_file/x.glb"], ["output a_file/x.glb (-o)", "a_file is not a folder",
                              "(a_file is a file)"]),
    (["-o", "a_file/deeper/x.glb"], ["(a_file is a file)"]),
    (["-o", "a_folder"], ["output a_folder (-o)", "it is a folder"]),
    (["-o", "rig.abc"], ["rig.abc (-o)", "suffix .abc", "use .glb, .json, .txt or .fbx"]),
    (["-o", "rig.gltf"], ["rig.gltf (-o)", "forcerig writes glTF as a binary: .glb"]),
    (["-o", "rig"], ["rig (-o)", "suffix (none)"]),
    (["-o", "x.glb", "--format", "json"], ["--format json writes skeleton JSON",
                                           "-o x.glb ends in .glb", "name it .json"]),
    (["-o", "x.json", "--format", "glb"], ["--format glb writes a glTF binary",
                                           "-o x.json ends in .json"]),
    (["-o", "x", "--format", "rignet"], ["--format rignet writes RigNet text", "no suffix"]),
    (["--picture", "missing/p.png"], ["picture missing/p.png (--picture)",
                                      "folder missing does not exist"]),
    (["--picture", "a_folder"], ["picture a_folder (--picture)", "it is a folder"]),
    (["--picture", "a_file/p.png"], ["picture a_file/p.png (--picture)", "(a_file is a file)"]),
    (["--picture", "p.jpg"], ["picture p.jpg (--picture)", "written as .png, not .jpg"]),
    (["--picture", "p"], ["picture p (--picture)", "not a name without suffix"]),
    (["--picture", "capsule.obj"], ["picture capsule.obj (--picture)", "not .obj"]),
    (["-o", "x.glb", "--picture", "missing/p.png"], ["picture missing/p.png"]),
]


@pytest.mark.parametrize("extra, words", OUTPUT_CASES, ids=[" ".join(c[0]) for c in OUTPUT_CASES])
def test_bad_output_locations_of_rig(work, capsys, monkeypatch, extra, words):
    _no_work(monkeypatch)
    refused(["rig", "capsule.obj", *extra], capsys, work, *words)


@pytest.mark.parametrize("command", [
    ["skeleton", "capsule.obj", "-o", "missing/s.json"],
    ["skeleton", "capsule.obj", "-o", "s.glb"],
    ["field", "capsule.obj", "-o", "missing/f.npz"],
    ["field", "capsule.obj", "-o", "f.glb"],
    ["bind", "capsule.obj", "--skeleton", "skel.json", "-o", "missing/b.glb"],
    ["bind", "capsule.obj", "--skeleton", "skel.json", "-o", "a_folder"],
    ["bind", "capsule.obj", "--skeleton", "skel.json", "-o", "b.glb", "--format", "rignet"],
    ["pose", "rig.glb", "--rotate", "root=z:10", "-o", "missing/p.obj"],
    ["pose", "rig.glb", "--rotate", "root=z:10", "-o", "p.stl"],
    ["demo", "-o", "a_file"],
    ["demo", "-o", "a_file/inner"],
    ["eval", "--dataset", ".", "-o", "a_file"],
    ["eval", "--dataset", "a_folder", "-o", "a_folder"],
])
def test_bad_output_locations_of_every_command(work, capsys, monkeypatch, command):
    _no_work(monkeypatch)
    line = refused(command, capsys, work)
    named = command[command.index("-o") + 1]
    assert named in line or named.split("/")[0] in line


def test_a_folder_that_cannot_be_written_is_refused_before_the_work(work, capsys, monkeypatch):
    _no_work(monkeypatch)
    monkeypatch.setattr(atomic, "folder_writable", lambda folder: False)
    refused(["rig", "capsule.obj", "-o", "a_folder/x.glb"], capsys, work,
            "output a_folder/x.glb (-o)", "no permission to create files in folder a_folder")
    refused(["rig", "capsule.obj"], capsys, work, "output capsule.glb (-o)",
            "no permission to create files in folder .")
    refused(["rig", "capsule.obj", "-o", "x.glb", "--picture", "a_folder/p.png"], capsys, work)
    refused(["demo", "-o", "a_folder/new"], capsys, work, "no permission")
    refused(["eval", "--dataset", ".", "-o", "a_folder/report"], capsys, work, "no permission")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(work, capsys, monkeypatch):
    _no_work(monkeypatch)
    locked = work / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        refused(["rig", "capsule.obj", "-o", "locked/x.glb"], capsys, work, "no permission")
    finally:
        locked.chmod(0o755)


# --------------------------------------------------------------------------------------------
# Options: every one checked before the work, named by its flag

OPTION_CASES = [
    (["--rays", "0"], "--rays must be an integer in [6, 10000], got 0"),
    (["--rays", "5"], "--rays must be an integer in [6, 10000], got 5"),
    (["--rays", "10001"], "--rays must be an integer in [6, 10000], got 10001"),
    (["--voxel-size", "0"], "--voxel-size must be a number in (0, 1) (a fraction of the unit "
                            "cube), got 0.0"),
    (["--voxel-size", "1"], "--voxel-size must be a number in (0, 1) (a fraction of the unit "
                            "cube), got 1.0"),
    (["--voxel-size", "-0.1"], "got -0.1"),
    (["--voxel-size", "nan"], "got nan"),
    (["--voxel-size", "inf"], "got inf"),
    (["--octree-level", "0"], "--octree-level must be an integer in [1, 12], got 0"),
    (["--octree-level", "13"], "--octree-level must be an integer in [1, 12], got 13"),
    (["--joints-per-vertex", "0"], "--joints-per-vertex must be an integer >= 1, got 0"),
    (["--joints-per-vertex", "-3"], "--joints-per-vertex must be an integer >= 1, got -3"),
]


@pytest.mark.parametrize("extra, words", OPTION_CASES, ids=[" ".join(c[0]) for c in OPTION_CASES])
def test_bad_options_are_refused_before_the_work_by_their_flag(work, capsys, monkeypatch, extra,
                                                               words):
    _no_work(monkeypatch)
    line = refused(["rig", "capsule.obj", "-o", "x.glb", *extra], capsys, work, words)
    assert line.startswith("forcerig: error: --") and line.endswith(words.split(", ")[-1])
    for python_name in ("n_rays", "voxel_size", "octree_level", "joints_per_vertex"):
        assert python_name not in line


@pytest.mark.parametrize("command", [
    ["field", "capsule.obj", "--rays", "0"],
    ["skeleton", "capsule.obj", "--octree-level", "99"],
    ["bind", "capsule.obj", "--skeleton", "skel.json", "--joints-per-vertex", "0"],
    ["bind", "capsule.obj", "--skeleton", "skel.json", "--voxel-size", "2"],
    ["eval", "--dataset", ".", "--rays", "1"],
])
def test_bad_options_of_every_command(work, capsys, monkeypatch, command):
    _no_work(monkeypatch)
    flag = next(a for a in command if a.startswith("--") and a not in ("--dataset", "--skeleton"))
    refused(command, capsys, work, f"forcerig: error: {flag} must be")


@pytest.mark.parametrize("argv, line", [
    (["rig", "capsule.obj", "--rays", "10.5"],
     "forcerig: error: argument --rays: invalid int value: '10.5' (see forcerig rig --help)"),
    (["rig", "capsule.obj", "--voxel-size", "fine"],
     "forcerig: error: argument --voxel-size: invalid float value: 'fine' "
     "(see forcerig rig --help)"),
    (["rig", "capsule.obj", "--directions", "a\nb"],
     "forcerig: error: argument --directions: invalid choice: 'a\\nb' (choose from "
     "'lattice', 'fibonacci') (see forcerig rig --help)"),
    (["bind", "capsule.obj", "-o", "b.glb"],
     "forcerig: error: the following arguments are required: --skeleton "
     "(see forcerig bind --help)"),
    (["rig", "capsule.obj", "--method", "quick"],
     "forcerig: error: argument --method: invalid choice: 'quick' (choose from 'forcerig', "
     "'paper') (see forcerig rig --help)"),
])
def test_usage_mistakes_are_one_line_too(work, capsys, argv, line):
    before = _hashes(work)
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    out, err = capsys.readouterr()
    assert err.splitlines() == [line] and out == ""
    assert _hashes(work) == before


def test_bind_default_output_is_not_its_skeleton_input(work, capsys):
    import shutil

    shutil.copy("rig.glb", "capsule.glb")  # bind capsule.obj to capsule.glb's skeleton
    before = _hashes(work)
    assert main(["bind", "capsule.obj", "--skeleton", "capsule.glb", "-q"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == ["forcerig: writing capsule.rig.glb: the default name "
                                "capsule.glb is the input capsule.glb, which forcerig never "
                                "overwrites"]
    after = _hashes(work)
    assert after.pop("capsule.rig.glb") and after == before


def test_rig_options_validate_themselves():
    from forcerig.pipeline import RigOptions, make_options

    for field, value, problem in [
        ("n_rays", 0, "must be an integer in [6, 10000], got 0"),
        ("n_rays", True, "must be an integer in [6, 10000], got True"),
        ("n_rays", 10.0, "must be an integer in [6, 10000], got 10.0"),
        ("octree_level", 13, "must be an integer in [1, 12], got 13"),
        ("voxel_size", 0.0, "must be a number in (0, 1) (a fraction of the unit cube), got 0.0"),
        ("voxel_size", "0.1", "must be a number in (0, 1) (a fraction of the unit cube), got '0.1'"),
        ("joints_per_vertex", 0, "must be an integer >= 1, got 0"),
        ("directions", "grid", "must be one of lattice, fibonacci, got 'grid'"),
        ("backend", "gpu", "must be one of auto, embree, octree, got 'gpu'"),
        ("method", "magic", "must be one of forcerig, paper, got 'magic'"),
    ]:
        with pytest.raises(OptionError) as caught:
            RigOptions(**{field: value})
        assert (caught.value.option, caught.value.problem) == (field, problem)
        assert str(caught.value) == f"{field} {problem}"
        with pytest.raises(OptionError):
            make_options(**{field: value})
    with pytest.raises(OptionError, match="binding must be one of rigid, smooth, "):
        RigOptions(binding="soft")


# --------------------------------------------------------------------------------------------
# File names with control characters

def test_a_newline_in_a_file_name_stays_on_one_line(work, capsys, monkeypatch):
    _no_work(monkeypatch)
    os.mkdir("two\nlines")
    line = refused(["rig", "capsule.obj", "-o", "no\nwhere/x.glb"], capsys, work)
    assert "'no\\nwhere/x.glb'" in line and "folder 'no\\nwhere' does not exist" in line
    line = refused(["rig", "capsule.obj", "-o", "two\nlines"], capsys, work)
    assert "'two\\nlines'" in line and "it is a folder" in line
    line = refused(["rig", "capsule.obj", "-o", "tab\there.abc"], capsys, work)
    assert "'tab\\there.abc'" in line


def test_a_newline_in_a_written_name_keeps_the_summary_lines_whole(work, capsys):
    assert main(["skeleton", "capsule.obj", "-o", "two\nlines.json"]) == 0
    out = capsys.readouterr().out
    assert "wrote:     'two\\nlines.json'" in out.splitlines()
    assert os.path.exists("two\nlines.json")


def test_a_missing_input_with_a_control_character_is_one_line(work, capsys):
    line = refused(["field", "gone\r\n\x1b[2J.obj"], capsys, work)
    assert "gone\\r\\n\\x1b[2J.obj" in line


def test_error_names_are_quoted_only_when_needed():
    from forcerig.core.errors import InputError, one_line, quote_name

    assert quote_name("fox.glb") == "fox.glb"
    assert quote_name("my fox.glb") == "my fox.glb"
    assert quote_name("fox\n.glb") == "'fox\\n.glb'"
    assert quote_name("fox.glb ") == "'fox.glb '"
    assert quote_name("") == "''"
    assert str(InputError("cannot read", "a\nb.obj")) == "'a\\nb.obj': cannot read"
    assert one_line("a\nb\tc\x00") == "a\\nb\\tc\\x00"


# --------------------------------------------------------------------------------------------
# A rig that is not a rig

def test_a_one_joint_rig_is_refused_with_a_measured_voxel_size(work, capsys, inputs):
    line = refused(["rig", "capsule.obj", "--voxel-size", "0.25", "-o", "x.glb"], capsys, work,
                   "forcerig: error: capsule.obj: not a usable rig: the skeleton has 1 joint "
                   "and no bone at voxel size 0.25; joints measured at finer voxel sizes: ",
                   "or give --allow-single-joint to write it anyway")
    # The size named is one measured, and rigging at it gives a usable skeleton.
    named = float(line.split("rerun with --voxel-size ")[1].split()[0])
    assert main(["rig", "capsule.obj", "--voxel-size", str(named), "-o", "y.glb", "-q"]) == 0
    assert forcerig.export.read_glb("y.glb").skeleton.n_joints >= 2


def test_allow_single_joint_writes_it_with_a_warning(work, capsys):
    status = main(["rig", "capsule.obj", "--voxel-size", "0.25", "-o", "x.glb",
                   "--allow-single-joint"])
    _, err = capsys.readouterr()
    assert status == 0, err
    assert ("forcerig: warning: the skeleton has 1 joint(s) and no bone; written because of "
            "--allow-single-joint") in err.splitlines()
    assert forcerig.export.read_glb("x.glb").skeleton.n_joints == 1


def test_skeleton_command_refuses_a_one_joint_skeleton_too(work, capsys):
    refused(["skeleton", "capsule.obj", "--voxel-size", "0.25", "-o", "s.json"], capsys, work,
            "not a usable rig", "--allow-single-joint")
    assert main(["skeleton", "capsule.obj", "--voxel-size", "0.25", "-o", "s.json", "-q",
                 "--allow-single-joint"]) == 0


def test_api_raises_unusable_rig_error_carrying_the_rig(inputs):
    with pytest.raises(UnusableRigError) as caught:
        forcerig.rig(str(inputs / "capsule.obj"), voxel_size=0.25)
    error = caught.value
    assert isinstance(error, ForcerigError)
    assert error.rig.skeleton.n_joints == 1
    sizes = [size for size, _ in error.tried]
    assert sizes == [0.125, 0.0625, 0.03125, 0.015625, 0.0078125][:len(sizes)]
    assert error.suggested_voxel_size in sizes
    assert dict(error.tried)[error.suggested_voxel_size] >= 2
    assert "allow_single_joint=True" in str(error)
    single = forcerig.rig(str(inputs / "capsule.obj"), voxel_size=0.25, allow_single_joint=True)
    np.testing.assert_array_equal(single.skeleton.positions, error.rig.skeleton.positions)


def test_suggestion_rule(monkeypatch):
    """The coarsest usable size whose limb ends the next halving does not add to; else the
    coarsest usable one; the ladder ends one halving below the default."""
    import forcerig.pipeline
    from forcerig.pipeline import RigOptions, suggest_voxel_size

    class Field:
        def __init__(self, size):
            self.size = size

    def fake_skeleton(joints, leaves):
        # ``leaves`` chains from the root, the joints dealt out among them in turn.
        parents = np.array([-1] + [k - leaves if k - leaves >= 1 else 0
                                   for k in range(1, joints)])
        return forcerig.Skeleton(positions=np.zeros((joints, 3)), parents=parents,
                                 names=tuple(f"j{k}" for k in range(joints)),
                                 surface_distance=np.zeros(joints), force=np.zeros(joints),
                                 edges=np.zeros((0, 2), dtype=np.int64))

    def run(table):
        monkeypatch.setattr(forcerig.pipeline, "force_field",
                            lambda model, voxel_size, **kw: Field(voxel_size))
        monkeypatch.setattr(forcerig.pipeline, "skeletonize",
                            lambda field, options: fake_skeleton(*table[field.size]))
        return suggest_voxel_size(None, RigOptions(voxel_size=0.5))

    ladder = [0.25, 0.125, 0.0625, 0.03125, 0.015625, 0.0078125]
    # (joints, limb ends) by voxel size
    table = dict(zip(ladder, [(1, 1), (3, 2), (12, 3), (13, 3), (19, 5), (22, 5)]))
    assert run(table) == (0.0625, ((0.25, 1), (0.125, 3), (0.0625, 12), (0.03125, 13)))
    table = dict(zip(ladder, [(1, 1), (1, 1), (3, 2), (5, 4), (9, 6), (12, 8)]))
    assert run(table) == (0.0625, tuple((s, table[s][0]) for s in ladder))
    table = dict(zip(ladder, [(1, 1)] * 6))
    assert run(table) == (None, tuple((s, 1) for s in ladder))


# --------------------------------------------------------------------------------------------
# The API: a ForcerigError subclass for each

def test_api_output_errors_are_forcerig_errors(inputs, tmp_path, monkeypatch):
    rig = forcerig.export.read_glb(str(inputs / "rig.glb"))
    (tmp_path / "file").write_text("x")
    (tmp_path / "folder.glb").mkdir()
    for target, words in [(tmp_path / "missing" / "r.glb", "does not exist"),
                          (tmp_path / "file" / "r.glb", "is a file"),
                          (tmp_path / "folder.glb", "it is a folder")]:
        with pytest.raises(OutputError, match=words):
            forcerig.export.write(rig, target)
    monkeypatch.setattr(atomic, "folder_writable", lambda folder: False)
    with pytest.raises(OutputError, match="no permission to create files"):
        forcerig.export.write(rig, tmp_path / "r.glb")
    monkeypatch.undo()

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.tempfile, "mkstemp", denied)
    with pytest.raises(OutputError, match="permission denied"):
        forcerig.export.write(rig, tmp_path / "r.glb")
    assert sorted(os.listdir(tmp_path)) == ["file", "folder.glb"]


# --------------------------------------------------------------------------------------------
# Help texts

def _help(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--help"])
    assert stop.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_help_texts(capsys):
    rig = _help(capsys, "rig")
    assert ("default: in the current folder, MODEL's name with .glb, .skeleton.json for "
            "--format json, .txt for --format rignet") in rig
    assert "--allow-single-joint" in rig
    bind = _help(capsys, "bind")
    assert "--method" not in bind and "glb: skinned, animated glTF binary" in bind
    assert "(default: shepard-volume-bones)" in bind
    assert "(default: out/demo)" in _help(capsys, "demo")
    pose = _help(capsys, "pose")
    assert "the axis is in the mesh's own coordinates in the rest (bind) pose" in pose


# --------------------------------------------------------------------------------------------
# Progress off a terminal: one line per stage

def test_progress_off_a_terminal_is_one_line_per_stage(work, capsys, monkeypatch):
    import forcerig.core.compiled

    monkeypatch.setattr(forcerig.core.compiled, "cache_is_warm", lambda skip=(): True)
    assert main(["rig", "capsule.obj", "-o", "x.glb", "--picture", "x.png"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == [f"  {stage} ..." for stage in
                                ("load", "voxelize", "scene", "rays", "skeleton", "bind",
                                 "picture", "write")]


def test_progress_on_a_terminal_is_a_bar_redrawn_in_place(monkeypatch):
    import io

    from forcerig.cli import TerminalProgress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    clock = iter([0.0, 0.5, 1.0, 1.0])
    monkeypatch.setattr("forcerig.cli.terminal.time.perf_counter", lambda: next(clock))
    screen = Terminal()
    progress = TerminalProgress(True, stream=screen)
    progress("rays", 0, 4)
    progress("rays", 2, 4)
    progress("rays", 4, 4)
    progress("bind", 1, 1)
    assert screen.getvalue() == (
        "\r  rays           [------------------------]   0.0%    0.0s"
        "\r  rays           [############------------]  50.0%    0.5s"
        "\r  rays           [########################] 100.0%    1.0s\n"
        "\r  bind           [########################] 100.0%    0.0s\n")


def test_first_run_compiles_as_its_own_stages(work, capsys, monkeypatch):
    import forcerig.core.compiled

    monkeypatch.setattr(forcerig.core.compiled, "cache_is_warm", lambda skip=(): False)
    assert main(["field", "capsule.obj"]) == 0
    lines = capsys.readouterr().err.splitlines()
    stages = ("load", "voxelize", "scene", "rays")
    assert lines[0].startswith("forcerig: first run: compiling")
    assert lines[1:] == [f"  compile: {s} ..." for s in stages] + [f"  {s} ..." for s in stages]


# --------------------------------------------------------------------------------------------
# Signals and concurrent writers (real processes)

_SLOW_WRITER = textwrap.dedent("""
    import os, sys, time
    from forcerig.io import atomic
    real_fsync = atomic.os.fsync
    def slow_fsync(fd):
        real_fsync(fd)
        open(sys.argv[2], "w").close()   # the temporary file is complete: tell the test
        time.sleep(60)
    atomic.os.fsync = slow_fsync
    from forcerig.cli import main
    sys.exit(main(["field", sys.argv[1], "-o", sys.argv[3], "-q", "--voxel-size", "0.0625"]))
""")


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(REPO, "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.mark.parametrize("signum, status, last", [
    (signal.SIGTERM, 143, "forcerig: terminated"),
    (signal.SIGINT, 130, "forcerig: interrupted"),
    (signal.SIGKILL, -9, None),
])
def test_a_signal_during_the_write_leaves_no_partial_output(inputs, tmp_path, signum, status,
                                                           last):
    out, ready = tmp_path / "out" / "field.npz", tmp_path / "ready"
    out.parent.mkdir()
    process = subprocess.Popen([sys.executable, "-c", _SLOW_WRITER, str(inputs / "capsule.obj"),
                                str(ready), str(out)], env=_env(), stderr=subprocess.PIPE,
                               text=True)
    deadline = time.monotonic() + 240
    while not ready.exists():
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.05)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == status, err
    if last is not None:
        assert err.splitlines()[-1] == last and "Traceback" not in err
        assert os.listdir(out.parent) == []  # no output, no temporary file
    else:
        assert not out.exists()  # SIGKILL cannot be caught: no output (a .tmp may remain)


_RACER = textwrap.dedent("""
    import sys
    from forcerig.io.atomic import atomic_write
    size = int(sys.argv[2])
    atomic_write(sys.argv[1], (bytes([size % 251]) * 65536 for _ in range(size)))
""")


def test_four_writers_of_one_output_leave_one_complete_file(tmp_path):
    target = tmp_path / "same.bin"
    sizes = [40, 41, 42, 43]
    processes = [subprocess.Popen([sys.executable, "-c", _RACER, str(target), str(n)],
                                  env=_env()) for n in sizes]
    assert [p.wait(timeout=120) for p in processes] == [0, 0, 0, 0]
    data = target.read_bytes()
    assert len(data) in {n * 65536 for n in sizes}
    n = len(data) // 65536
    assert data == bytes([n % 251]) * len(data)
    assert os.listdir(tmp_path) == ["same.bin"]


# --------------------------------------------------------------------------------------------
# The README's API example runs

def test_readme_api_example_runs(tmp_path, monkeypatch):
    from forcerig.data import DEMO_MODEL

    with open(os.path.join(REPO, "README.md"), encoding="utf-8") as handle:
        text = handle.read()
    block = text.split("## Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    os.symlink(DEMO_MODEL, "character.obj")
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    posed = namespace["posed"]
    assert posed.shape == namespace["rig"].model.input_vertices.shape
    assert os.path.getsize("character.glb") > 0
