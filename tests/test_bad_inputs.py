"""Every bad file of tests/bad_inputs.py: one line naming the file and the problem, status 2,
no traceback, no output, through the command line; an InputError through the API. And the
awkward-but-good files (Latin-1 comments, a UTF-8 byte-order mark, CRLF) load and rig."""

from __future__ import annotations

import builtins
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import forcerig
from bad_inputs import BAD_CASES, CUBE_FACES, CUBE_VERTICES, GOOD_CASES, cube_obj_text
from forcerig.cli import main
from forcerig.core.errors import ForcerigError, InputError


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("forcerig: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_api_raises_an_input_error_naming_the_file(case, tmp_path):
    make, problem = BAD_CASES[case]
    path = make(tmp_path)
    with pytest.raises(InputError) as info:
        forcerig.load(path)
    assert isinstance(info.value, ForcerigError)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert re.search(problem, message, re.IGNORECASE), message
    assert "\n" not in message


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_cli_prints_one_line_exits_2_and_writes_nothing(case, tmp_path, capsys):
    make, problem = BAD_CASES[case]
    inputs = tmp_path / "in"
    inputs.mkdir()
    path = make(inputs)
    before = sorted(os.listdir(inputs))
    output = tmp_path / "rig.glb"
    status = main(["rig", str(path), "-q", "-o", str(output)])
    out, err = capsys.readouterr()
    assert status == 2
    line = _one_error_line(err)
    assert path.name in line
    assert re.search(problem, line, re.IGNORECASE), line
    assert out == ""
    assert not output.exists()
    assert sorted(os.listdir(tmp_path)) == ["in"]
    assert sorted(os.listdir(inputs)) == before


@pytest.mark.parametrize("case", ["obj_utf16", "stl_count_lies", "off_header_lies"])
def test_cli_in_a_process_of_its_own(case, tmp_path):
    make, problem = BAD_CASES[case]
    path = make(tmp_path)
    output = tmp_path / "rig.glb"
    result = subprocess.run([sys.executable, "-m", "forcerig.cli", "rig", str(path), "-q", "-o",
                             str(output)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    line = _one_error_line(result.stderr)
    assert path.name in line and re.search(problem, line, re.IGNORECASE), line
    assert result.stdout == ""
    assert not output.exists()


def test_an_unreadable_file_is_named_as_such(tmp_path, monkeypatch):
    """Tests run as root, where chmod 000 does not stop reading: the open fails here."""
    path = tmp_path / "locked.obj"
    path.write_text(cube_obj_text())

    def refuse(name, *args, **kwargs):
        if os.fspath(name) == str(path):
            raise PermissionError(13, "Permission denied", str(name))
        return builtins.open(name, *args, **kwargs)

    monkeypatch.setattr("forcerig.io.formats.open", refuse, raising=False)
    with pytest.raises(InputError, match=r"locked\.obj: cannot be read: permission denied"):
        forcerig.load(path)


def test_an_unreadable_file_through_the_cli(tmp_path, monkeypatch, capsys):
    path = tmp_path / "locked.stl"
    path.write_bytes(b"x" * 100)

    def refuse(name, *args, **kwargs):
        if os.fspath(name) == str(path):
            raise PermissionError(13, "Permission denied", str(name))
        return builtins.open(name, *args, **kwargs)

    monkeypatch.setattr("forcerig.io.formats.open", refuse, raising=False)
    status = main(["field", str(path), "-q"])
    line = _one_error_line(capsys.readouterr().err)
    assert status == 2 and "locked.stl" in line and "permission denied" in line


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root reads files whatever their permissions")
def test_chmod_000_file(tmp_path):
    path = tmp_path / "locked.obj"
    path.write_text(cube_obj_text())
    path.chmod(0)
    try:
        with pytest.raises(InputError, match="permission denied"):
            forcerig.load(path)
    finally:
        path.chmod(0o644)


@pytest.mark.parametrize("case", sorted(GOOD_CASES))
def test_awkward_but_valid_files_load_as_the_cube(case, tmp_path):
    model = forcerig.load(GOOD_CASES[case](tmp_path))
    # The cube is already the unit cube: the model's corners are its corners, exactly.
    np.testing.assert_array_equal(np.unique(model.vertices, axis=0), np.unique(CUBE_VERTICES,
                                                                               axis=0))
    assert len(model.faces) == 12 and model.n_parts == 1
    faces = {tuple(sorted(tuple(model.vertices[v]) for v in f)) for f in model.faces}
    assert faces == {tuple(sorted(tuple(CUBE_VERTICES[v]) for v in f)) for f in CUBE_FACES}


@pytest.mark.parametrize("case", ["obj_latin1_comment", "obj_latin1_comment_normals",
                                  "obj_utf8_bom", "obj_crlf"])
def test_awkward_but_valid_obj_files_rig(case, tmp_path, capsys):
    path = GOOD_CASES[case](tmp_path)
    output = tmp_path / "rig.glb"
    # A cube is one joint: the rig is asked for as it is, since the file is what is tested.
    status = main(["rig", str(path), "-q", "--allow-single-joint", "-o", str(output)])
    assert status == 0, capsys.readouterr().err
    assert output.stat().st_size > 0


def test_a_latin1_comment_reads_the_same_mesh_as_without(tmp_path):
    plain = tmp_path / "plain.obj"
    plain.write_text(cube_obj_text(normals=True))
    latin = GOOD_CASES["obj_latin1_comment_normals"](tmp_path)
    a, b = forcerig.load(plain), forcerig.load(latin)
    np.testing.assert_array_equal(a.input_vertices, b.input_vertices)
    np.testing.assert_array_equal(a.input_faces, b.input_faces)


def test_a_non_utf8_material_file_does_not_stop_the_mesh(tmp_path):
    material = "# caf\xe9\nnewmtl skin\nKd 0.8 0.6 0.5\n"
    (tmp_path / "cube.mtl").write_bytes(material.encode("latin-1"))
    path = tmp_path / "cube.obj"
    path.write_text("mtllib cube.mtl\nusemtl skin\n" + cube_obj_text(normals=True))
    model = forcerig.load(path)
    assert len(model.faces) == 12


@pytest.mark.parametrize("scale, words", [(1e300, "32-bit"), (-1e39, "32-bit"),
                                          (1e-35, "32-bit")])
def test_arrays_beyond_float32_are_refused_in_memory_too(scale, words):
    with pytest.raises(InputError, match=words):
        forcerig.load((CUBE_VERTICES * scale, CUBE_FACES))


def test_a_huge_model_is_refused_with_how_to_fix_it():
    with pytest.raises(InputError) as info:
        forcerig.rig((CUBE_VERTICES * 1e300, CUBE_FACES))
    assert "scale the model down (e.g. by 1e-300)" in str(info.value)


def test_a_model_just_inside_float32_still_loads():
    model = forcerig.load((CUBE_VERTICES * 1e38, CUBE_FACES))
    assert model.scale == 1e-38


def test_a_tilted_flat_mesh_is_refused_but_a_thin_one_is_not():
    rotation = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    sheet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float) @ rotation.T
    with pytest.raises(InputError, match="flat: all its faces lie in one plane"):
        forcerig.load((sheet, np.array([[0, 1, 2], [1, 3, 2]])))
    # A box a thousandth as thick as it is wide, tilted the same way, is a mesh.
    thin = (CUBE_VERTICES * [1, 1, 1e-3]) @ rotation.T
    assert len(forcerig.load((thin, CUBE_FACES)).faces) == 12


_FACE_VARIANTS = [("f 1//1", "f -8//-1"), ("f 1//1", "f 0//1"), ("f 1//1", "f 1//0"),
                  ("f 1//1", "f 1//2"), ("f 1//1 3//1 2//1", "f 1//1 3//1"), ("f 1//1", "f 1/1"),
                  ("f 1//1", "f -9//1"), ("f 1//1", "f 1//1 # c"), ("f 1//1", "f 1/x"),
                  ("vn 0 0 1\n", ""), ("f 1//1", "f +1//1"), ("f 1//1", "f 1//1/1"),
                  ("f 1//1", "f 99999999999999999999//1"), ("f 1//1", "f 1//-2")]


@pytest.mark.parametrize("old, new", [("", "")] + _FACE_VARIANTS)
def test_the_face_kernel_never_passes_what_the_line_check_refuses(old, new):
    from forcerig.io.formats import check_obj
    from forcerig.io.objtext import obj_faces_clean

    text = cube_obj_text(normals=True).replace(old, new, 1) if old else cube_obj_text(
        normals=True)
    clean = obj_faces_clean(np.frombuffer(text.encode(), dtype=np.uint8))
    try:
        check_obj(text, "x.obj")
        accepted = True
    except InputError:
        accepted = False
    assert accepted or not clean
    # Only the untouched cube and the relative index reaching the first vertex are sound.
    assert clean == (old == "" or new == "f -8//-1")
