"""Files as they come from the wild (issue 22): paths that are not regular files (a named pipe,
a link to a device, a link loop), reads bounded by the size the file reports, glTF resources
confined to the model's folder, strict data: URIs, trimesh's log kept off the terminal, and
compressed glTF geometry (Draco, meshopt) read with its decoder or refused naming it. Every
command and the Python API go through the one place a file is opened
(:func:`forcerig.io.formats.open_regular`)."""

from __future__ import annotations

import base64
import json
import os
import re
import sys
import threading

import numpy as np
import pytest

import forcerig
from bad_inputs import CUBE_FACES, CUBE_VERTICES, _gltf_document, cube_obj_text
from forcerig.cli import main
from forcerig.core.errors import InputError, MissingDependencyError
from forcerig.io import formats
from forcerig.io.glb import pack_glb

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX files")


def _within(seconds, function, *args):
    """``function(*args)``, failing the test (not hanging it) if it has not returned after
    ``seconds``: what a blocked open or an endless read would do."""
    outcome = {}

    def run():
        try:
            outcome["value"] = function(*args)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"{function.__name__}{args} still running after {seconds} s"
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


def _error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("forcerig: error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def hostile(tmp_path):
    """Paths that are no regular file, each with the words its refusal must say."""
    folder = tmp_path / "in"
    folder.mkdir()
    for suffix in (".obj", ".json", ".glb"):  # as meshes, skeletons and rigs
        os.mkfifo(folder / f"pipe{suffix}")
        (folder / f"zero{suffix}").symlink_to("/dev/zero")
        (folder / f"loop_a{suffix}").symlink_to(f"loop_b{suffix}")
        (folder / f"loop_b{suffix}").symlink_to(f"loop_a{suffix}")
    (folder / "broken.obj").symlink_to("nowhere.obj")
    return {
        "pipe.obj": r"is a named pipe \(FIFO\), not a regular file",
        "zero.obj": r"leads \(through a link\) to /dev/zero, a character device",
        "loop_a.obj": r"is a link loop",
        "broken.obj": r"is a broken link to nowhere\.obj \(which does not exist\)",
    }, folder


def test_the_api_refuses_what_is_no_regular_file_at_once(hostile):
    cases, folder = hostile
    for name, problem in cases.items():
        path = folder / name
        for read in (forcerig.load, forcerig.export.read_skeleton_json,
                     forcerig.export.read_glb, forcerig.export.read_rignet):
            with pytest.raises(InputError, match=problem) as info:
                _within(20, read, path)
            assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


def _commands(mesh, good_obj):
    skeleton, rig = mesh[:-4] + ".json", mesh[:-4] + ".glb"
    return [
        ["rig", mesh], ["skeleton", mesh], ["field", mesh], ["bind", mesh, "--skeleton", skeleton],
        ["bind", good_obj, "--skeleton", skeleton], ["pose", rig], ["eval", rig, rig],
        ["eval", rig, rig, "--mesh", mesh], ["view", rig, "--no-open"],
    ]


@pytest.mark.parametrize("name", ["pipe.obj", "zero.obj", "loop_a.obj"])
def test_every_command_refuses_in_one_line(hostile, name, tmp_path, capsys):
    cases, folder = hostile
    good = tmp_path / "cube.obj"
    good.write_text(cube_obj_text())
    for command in _commands(str(folder / name), str(good)):
        output = tmp_path / "out" / "result"
        os.makedirs(output.parent, exist_ok=True)
        argv = command + ["-q", "-o", str(output) + (".glb" if command[0] != "skeleton"
                                                      and command[0] != "field" else
                                                      ".json" if command[0] == "skeleton"
                                                      else ".npz")]
        if command[0] == "view":
            argv = command + ["-q", "-o", str(output) + ".html"]
        status = _within(30, main, argv)
        line = _error_line(capsys.readouterr().err)
        assert status == 2, (command, line)
        assert name[:-4] in line and re.search(cases[name], line), (command, line)
        assert os.listdir(output.parent) == []


def test_batch_reports_each_and_goes_on(hostile, tmp_path, capsys):
    from forcerig.data import DEMO_MODEL

    _, given = hostile
    folder = tmp_path / "meshes"  # each of the hostile kinds once, and a good mesh
    folder.mkdir()
    for name in ("pipe.obj", "zero.obj", "loop_a.obj", "loop_b.obj"):
        os.rename(given / name, folder / name)
    (folder / "wolf.obj").write_bytes(open(DEMO_MODEL, "rb").read())
    out = tmp_path / "out"
    status = _within(120, main, ["batch", str(folder), "-o", str(out), "-q", "--jobs", "1"])
    err = capsys.readouterr().err
    assert "Traceback" not in err and (out / "manifest.jsonl").exists(), err
    records = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    by_name = {os.path.basename(r["input"]): r for r in records}
    assert by_name["wolf.obj"]["status"] == "ok", by_name
    for name in ("pipe.obj", "zero.obj", "loop_a.obj"):
        assert by_name[name]["status"] == "failed", by_name[name]
    assert "named pipe" in by_name["pipe.obj"]["error"]
    assert "link loop" in by_name["loop_a.obj"]["error"]
    assert status == 1


def test_a_file_read_is_no_longer_than_its_size(tmp_path):
    """/proc files report size 0 whatever they hold: the stat size bounds the read."""
    link = tmp_path / "status.obj"
    link.symlink_to("/proc/self/status")
    assert formats.read_bytes(link) == b""
    with pytest.raises(InputError, match="the file is empty"):
        forcerig.load(link)


def test_a_file_over_the_limit_is_refused_unread(tmp_path):
    path = tmp_path / "big.obj"
    path.write_bytes(b"v 0 0 0\n" * 1000)
    with pytest.raises(InputError, match=r"big\.obj: is 8000 bytes, more than the 4000 "
                                         r"bytes forcerig reads from one file"):
        formats.read_bytes(path, limit=4000)
    assert formats.read_bytes(path, limit=8000) == path.read_bytes()


def _gltf(folder, uri, name="model.gltf"):
    document, blob = _gltf_document(uri, CUBE_VERTICES, CUBE_FACES)
    path = folder / name
    path.write_text(json.dumps(document))
    return path, blob


@pytest.mark.parametrize("uri, problem", [
    ("../../../etc/hostname", r"leads out of the model's folder \('\.\.'\)"),
    ("/etc/hostname", r"is an absolute path"),
    ("file:///etc/hostname", r"uses the scheme 'file:'"),
    ("https://example.org/cube.bin", r"uses the scheme 'https:'"),
    ("sub/%2E%2E/%2E%2E/outside.bin", r"leads out of the model's folder"),
])
def test_gltf_resources_outside_the_folder_are_refused_unread(tmp_path, monkeypatch, uri,
                                                               problem):
    folder = tmp_path / "model"
    folder.mkdir()
    (tmp_path / "outside.bin").write_bytes(b"\0" * 1000)
    path, _ = _gltf(folder, uri)
    opened = []
    real_open = os.open
    monkeypatch.setattr(os, "open", lambda name, *a, **k: (opened.append(os.fspath(name)),
                                                           real_open(name, *a, **k))[1])
    with pytest.raises(InputError) as info:
        forcerig.load(path)
    message = str(info.value)
    assert repr(uri) in message and "refused unread" in message, message
    assert re.search(problem, message), message
    assert opened == [str(path)]  # the model itself, nothing it names


def test_a_link_in_the_folder_leading_out_is_refused(tmp_path):
    folder = tmp_path / "model"
    folder.mkdir()
    _, blob = _gltf(folder, "cube.bin")
    (tmp_path / "secret.bin").write_bytes(blob)
    (folder / "cube.bin").symlink_to(tmp_path / "secret.bin")
    with pytest.raises(InputError, match=r"leads \(through a link\) out of the model's folder"):
        forcerig.load(folder / "model.gltf")


def test_a_buffer_below_the_folder_is_read(tmp_path):
    folder = tmp_path / "model"
    (folder / "data").mkdir(parents=True)
    path, blob = _gltf(folder, "data/cube%20mesh.bin")
    (folder / "data" / "cube mesh.bin").write_bytes(blob)
    model = forcerig.load(path)
    assert model.faces.shape == (12, 3)


@pytest.mark.parametrize("payload, problem", [
    ("AAA", r"not valid base64"),
    ("AAAA!!!!", r"not valid base64"),
    (base64.b64encode(b"\0" * 10).decode(), r"declares \d+ bytes but its data: uri holds 10 "
                                            r"\(it is cut short\)"),
])
def test_data_uris_are_strict(tmp_path, payload, problem):
    path, _ = _gltf(tmp_path, "data:application/octet-stream;base64," + payload)
    with pytest.raises(InputError, match=problem) as info:
        forcerig.load(path)
    assert "AssertionError" not in str(info.value) and "\n" not in str(info.value)


def test_a_whole_data_uri_is_read(tmp_path):
    document, blob = _gltf_document(None, CUBE_VERTICES, CUBE_FACES)
    document["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                     + base64.b64encode(blob).decode())
    path = tmp_path / "embedded.gltf"
    path.write_text(json.dumps(document))
    assert forcerig.load(path).faces.shape == (12, 3)


def test_library_warnings_never_reach_the_terminal(tmp_path, capsys):
    """trimesh logs a line for a material file that is not there; forcerig says it once, in
    its own words, as a warning (the mesh is read without its materials)."""
    path = tmp_path / "materials.obj"
    path.write_text("mtllib nowhere.mtl\nusemtl skin\n" + cube_obj_text())
    status = main(["field", str(path), "-o", str(tmp_path / "f.npz")])
    err = capsys.readouterr().err
    assert status == 0, err
    lines = [line for line in err.splitlines() if "warning" in line.lower()]
    assert lines == [f"forcerig: warning: {path}: left out nowhere.mtl, which it names: no "
                     "such file"], err
    assert all(not line.lower().startswith(("unable", "warning:", "trimesh")) for line in
               err.splitlines()), err


# --- compressed glTF -----------------------------------------------------------------------

def _wolf():
    from forcerig.data import DEMO_MODEL

    model = forcerig.load(DEMO_MODEL)
    return np.asarray(model.vertices), np.asarray(model.faces)


def _same_mesh(model, vertices, faces, tolerance):
    """The same triangles: each vertex read within ``tolerance`` of one compressed, and the
    faces, through that match, the faces compressed (each in any rotation of its corners)."""
    from scipy.spatial import cKDTree

    distance, match = cKDTree(vertices).query(np.asarray(model.vertices))
    assert distance.max() <= tolerance

    def rotated(f):
        f = np.asarray(f)
        f = np.array([np.roll(t, -int(np.argmin(t))) for t in f])
        return f[np.lexsort(f.T[::-1])]
    assert np.array_equal(rotated(match[np.asarray(model.faces)]), rotated(faces))


def test_draco_glb_reads_as_the_mesh_it_compresses(tmp_path):
    pytest.importorskip("DracoPy")
    from compressed_gltf import draco_glb

    vertices, faces = _wolf()
    path = tmp_path / "wolf_draco.glb"
    path.write_bytes(draco_glb(vertices, faces))
    model = forcerig.load(path)
    extent = np.ptp(vertices, axis=0).max()
    # 16-bit quantisation over the largest extent: at most half a step per coordinate.
    _same_mesh(model, vertices, faces, extent / (2**16 - 1))


@pytest.mark.parametrize("extension", ["EXT_meshopt_compression", "KHR_meshopt_compression"])
def test_meshopt_glb_reads_exactly(tmp_path, extension):
    pytest.importorskip("meshopt")
    from compressed_gltf import meshopt_glb

    vertices, faces = _wolf()
    path = tmp_path / "wolf_meshopt.glb"
    path.write_bytes(meshopt_glb(vertices, faces, extension=extension))
    model = forcerig.load(path)
    _same_mesh(model, vertices.astype(np.float32).astype(np.float64), faces, 1e-12)


@pytest.mark.parametrize("module, extension, package", [
    ("DracoPy", "KHR_draco_mesh_compression", "DracoPy"),
    ("meshopt", "EXT_meshopt_compression", "meshopt"),
])
def test_a_missing_decoder_is_named_with_how_to_get_it(tmp_path, monkeypatch, capsys, module,
                                                       extension, package):
    pytest.importorskip(module)
    from compressed_gltf import draco_glb, meshopt_glb

    make = draco_glb if module == "DracoPy" else meshopt_glb
    path = tmp_path / "compressed.glb"
    path.write_bytes(make(CUBE_VERTICES, CUBE_FACES))
    monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    with pytest.raises(MissingDependencyError, match=f"needs the glTF extension {extension}"):
        forcerig.load(path)
    status = main(["rig", str(path), "-q", "-o", str(tmp_path / "out.glb")])
    line = _error_line(capsys.readouterr().err)
    assert status == 2 and f"pip install {package}" in line and "one point" not in line


def test_compressed_data_that_lies_is_refused_in_one_line(tmp_path):
    pytest.importorskip("meshopt")
    pytest.importorskip("DracoPy")
    from compressed_gltf import draco_glb, meshopt_glb

    path = tmp_path / "lie.glb"
    path.write_bytes(meshopt_glb(CUBE_VERTICES, CUBE_FACES, lie_count=10**9))
    with pytest.raises(InputError, match=r"bufferView 0 declares 1000000000 elements of 12 "
                                         r"bytes .* more than meshopt can hold"):
        forcerig.load(path)
    path.write_bytes(draco_glb(CUBE_VERTICES, CUBE_FACES, drop_position_id=True))
    with pytest.raises(InputError, match=r"Draco data has no attribute 99 \(POSITION\)"):
        forcerig.load(path)
    data = bytearray(draco_glb(CUBE_VERTICES, CUBE_FACES))
    start = 20 + int.from_bytes(data[12:16], "little") + 8  # the BIN chunk: the Draco data
    data[start:start + 8] = b"NOTDRACO"
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"Draco data cannot be decoded"):
        forcerig.load(path)


def test_a_plain_glb_is_untouched_by_the_decoders(tmp_path):
    from forcerig.io.compressed import compression_of, decompress_gltf

    document, blob = _gltf_document(None, CUBE_VERTICES, CUBE_FACES)
    assert compression_of(document) == []
    assert decompress_gltf(document, blob, str(tmp_path), "x.glb") == (document, blob)
    path = tmp_path / "plain.glb"
    path.write_bytes(pack_glb(document, blob))
    assert forcerig.load(path).faces.shape == (12, 3)


# --- refusing is fast ------------------------------------------------------------------------

def test_a_convex_lump_is_refused_without_the_finer_voxel_ladder(tmp_path):
    """The 12-triangle cube has one joint at every voxel size: its refusal says why, measuring
    no finer size (each would cost eight times the run); the capsule at 0.25 (a few voxels
    deep) still gets its ladder (tests/test_cli_errors.py)."""
    from forcerig.core.errors import UnusableRigError
    from forcerig.pipeline import limbless_at_any_size

    path = tmp_path / "cube.obj"
    path.write_text(cube_obj_text())
    with pytest.raises(UnusableRigError) as caught:
        forcerig.rig(path)
    error = caught.value
    assert error.tried == () and error.suggested_voxel_size is None
    assert "the shape is convex (its volume is 100% of its convex hull's), with no parts or " \
           "limbs to bend at any voxel size" in str(error)
    assert limbless_at_any_size(error.rig.field) == pytest.approx(1.0)
