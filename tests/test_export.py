"""Export: skinned glTF (checked by the Khronos validator and read back independently),
skeleton JSON, RigNet text, posed meshes, atomic writes."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import forcerig
from forcerig import export
from forcerig.core.errors import InputError, OptionError
from forcerig.export import gltf as gltf_module
from forcerig.export.gltf import writer as gltf_writer
from forcerig.export.gltf import glb_bytes, parse_glb, read_accessor, read_glb, write_glb
from forcerig.export.rignet import read_rignet, write_rignet
from forcerig.export.skeleton_json import read_skeleton_json, write_skeleton_json
from forcerig.pipeline import Rig, RigOptions
from forcerig.motion.posing import axis_angle_matrix, pose
from forcerig.binding.skinning import Binding
from test_posing import _axis_weights, _skeleton, branch_rig, chain_rig, cylinder_model

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VALIDATE_JS = os.path.join(ROOT, "tools", "validate_gltf.js")
VALIDATOR_DIR = os.path.join(ROOT, "tools", "node_modules", "gltf-validator")


# ---------------------------------------------------------------------------------------------
# More rigs: textured, vertex colours, more than four joints per vertex


def textured_rig():
    from PIL import Image

    mesh = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=12).subdivide_to_size(0.25)
    v = mesh.vertices
    uv = np.stack([(np.arctan2(v[:, 1], v[:, 0]) / (2 * np.pi)) % 1.0, (v[:, 2] + 1) / 2], 1)
    pixels = (np.arange(16 * 16 * 3).reshape(16, 16, 3) * 7 % 256).astype(np.uint8)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(pixels))
    model = forcerig.load(mesh, source="textured")
    assert model.uv is not None
    rig = chain_rig()
    binding = _axis_weights(model.input_vertices[:, 2], rig.skeleton.positions[:, 2])
    return Rig(model=model, skeleton=rig.skeleton, binding=binding)


def coloured_rig():
    mesh = trimesh.creation.cylinder(radius=0.2, height=2.0, sections=12).subdivide_to_size(0.25)
    colours = np.zeros((len(mesh.vertices), 4), dtype=np.uint8)
    colours[:, 0] = np.linspace(0, 255, len(mesh.vertices)).astype(np.uint8)
    colours[:, 3] = 255
    mesh.visual.vertex_colors = colours
    model = forcerig.load(mesh, source="coloured")
    rig = branch_rig()
    binding = _axis_weights(model.input_vertices[:, 2], rig.skeleton.positions[:, 2])
    return Rig(model=model, skeleton=rig.skeleton, binding=binding)


def wide_rig():
    """Six joints per vertex (two JOINTS/WEIGHTS sets), with duplicate joints in a row."""
    rig = branch_rig()
    n = len(rig.model.input_vertices)
    rng = np.random.default_rng(7)
    joints = rng.integers(0, rig.skeleton.n_joints, (n, 6))
    weights = rng.random((n, 6))
    weights[:, 5] = 0.0
    joints[:, 5] = 0
    joints[::3, 1] = joints[::3, 0]  # the same joint twice: glTF wants it once
    weights /= weights.sum(axis=1, keepdims=True)
    binding = Binding(joints=joints, weights=weights, method="random")
    return Rig(model=rig.model, skeleton=rig.skeleton, binding=binding,
               options=RigOptions(joints_per_vertex=6))


def single_joint_rig():
    """One joint, every vertex bound to it (the paper's disk-like models give one joint)."""
    model = cylinder_model()
    skeleton = _skeleton([[0.0, 0.0, 0.0]], [-1])
    n = len(model.input_vertices)
    binding = Binding(np.zeros((n, 1), dtype=np.int64), np.ones((n, 1)), "rigid")
    return Rig(model=model, skeleton=skeleton, binding=binding)


def long_chain_rig():
    """300 joints along the axis: more than a byte can index, so JOINTS_0 is unsigned short."""
    model = cylinder_model()
    z = np.linspace(-1.0, 1.0, 300)
    positions = np.stack([np.zeros(300), np.zeros(300), z], axis=1)
    skeleton = _skeleton(positions, np.arange(-1, 299))
    binding = _axis_weights(model.input_vertices[:, 2], z)
    return Rig(model=model, skeleton=skeleton, binding=binding)


ALL_RIGS = [chain_rig, branch_rig, textured_rig, coloured_rig, wide_rig, single_joint_rig,
            long_chain_rig]


# ---------------------------------------------------------------------------------------------
# The Khronos glTF Validator


def validate(paths):
    if shutil.which("node") is None:
        pytest.skip("node is not on the PATH: cannot run the Khronos glTF Validator")
    if not os.path.isdir(VALIDATOR_DIR):
        pytest.skip("gltf-validator is not installed: run `npm install` in tools/")
    result = subprocess.run(
        ["node", VALIDATE_JS, *map(str, paths)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode in (0, 1), result.stderr
    reports = json.loads(result.stdout)
    assert len(reports) == len(paths)
    return reports


def assert_valid(paths):
    for report in validate(paths):
        messages = [m for m in report["messages"] if m["severity"] <= 1]
        assert report["numErrors"] == 0 and report["numWarnings"] == 0, (report["uri"], messages)


@pytest.mark.parametrize("make", ALL_RIGS)
def test_glb_passes_the_khronos_validator(make, tmp_path):
    path = tmp_path / f"{make.__name__}.glb"
    write_glb(make(), path)
    [report] = validate([path])
    assert report["numErrors"] == 0, report["messages"]
    assert report["numWarnings"] == 0, report["messages"]
    assert report["info"]["hasSkins"] is True
    assert report["info"]["animationCount"] == (0 if make is single_joint_rig else 1)
    assert report["info"]["hasTextures"] is (make is textured_rig)
    assert report["info"]["maxInfluences"] == (8 if make is wide_rig else 4)
    assert report["info"]["maxUVs"] == (1 if make is textured_rig else 0)


def test_validator_really_checks(tmp_path):
    # The same file with weights summing to 0.5 must fail, or the test above proves nothing.
    rig = chain_rig()
    half = Binding(rig.binding.joints, rig.binding.weights * 0.5, "half")
    original = gltf_writer._exact_float32_weights
    try:
        gltf_writer._exact_float32_weights = lambda w: (w * 0.5).astype(np.float32)
        data = glb_bytes(Rig(rig.model, rig.skeleton, half))
    finally:
        gltf_writer._exact_float32_weights = original
    path = tmp_path / "bad.glb"
    path.write_bytes(data)
    [report] = validate([path])
    codes = {m["code"] for m in report["messages"]}
    assert "ACCESSOR_WEIGHTS_NON_NORMALIZED" in codes


def test_posed_and_exported_files_validate(tmp_path):
    rig = textured_rig()
    posed = pose(rig, {"joint_01": axis_angle_matrix([1, 0, 0], 60)})
    paths = [tmp_path / "posed.glb", tmp_path / "posed_plain.glb", tmp_path / "again.glb"]
    export.write_posed(paths[0], posed, rig.model.input_faces, model=rig.model)
    export.write_posed(paths[1], posed, rig.model.input_faces)
    export.write(read_glb(_write(rig, tmp_path / "first.glb")), paths[2])
    assert_valid(paths)


def _write(rig, path):
    write_glb(rig, path)
    return path


# ---------------------------------------------------------------------------------------------
# The file's layout: the GLB header and chunks as the specification lays them out, decoded by
# forcerig's one GLB reader (forcerig.io.glb) and trimesh.


def _raw(path):
    data = open(path, "rb").read()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and version == 2 and length == len(data)
    (json_length,) = struct.unpack("<I", data[12:16])
    assert data[16:20] == b"JSON"
    assert data[20 + json_length + 4 : 20 + json_length + 8] == b"BIN\0"
    document, blob = parse_glb(data, str(path))
    assert all("byteStride" not in view for view in document["bufferViews"])
    return document, blob


def test_glb_structure_read_back_independently(tmp_path):
    rig = branch_rig()
    path = _write(rig, tmp_path / "branch.glb")
    document, blob = _raw(path)
    skeleton, n = rig.skeleton, rig.skeleton.n_joints

    # Every bufferView is 4-byte aligned; inverse binds and animation data have no target.
    for view in document["bufferViews"]:
        assert view.get("byteOffset", 0) % 4 == 0
    [skin] = document["skins"]
    assert "target" not in document["bufferViews"][document["accessors"][skin["inverseBindMatrices"]]["bufferView"]]
    for animation in document["animations"]:
        for sampler in animation["samplers"]:
            for key in ("input", "output"):
                view = document["accessors"][sampler[key]]["bufferView"]
                assert "target" not in document["bufferViews"][view]

    # Joints: one node each, named, with the hierarchy as children, bind translations local.
    nodes = document["nodes"]
    joint_nodes = skin["joints"]
    assert len(joint_nodes) == n
    assert [nodes[k]["name"] for k in joint_nodes] == list(skeleton.names)
    parents = np.full(n, -1)
    for slot, k in enumerate(joint_nodes):
        for child in nodes[k].get("children", []):
            parents[joint_nodes.index(child)] = slot
    np.testing.assert_array_equal(parents, skeleton.parents)
    world = np.zeros((n, 3))
    for slot, k in enumerate(joint_nodes):
        assert "rotation" not in nodes[k] and "scale" not in nodes[k] and "matrix" not in nodes[k]
        local = np.array(nodes[k].get("translation", [0, 0, 0]))
        world[slot] = local + (world[parents[slot]] if parents[slot] >= 0 else 0)
    np.testing.assert_allclose(world, skeleton.positions, atol=1e-6)

    # Inverse bind matrices, column-major: translation in elements 12..14.
    ibm = read_accessor(document, blob, skin["inverseBindMatrices"]).reshape(n, 4, 4)
    expected = np.tile(np.eye(4), (n, 1, 1))
    expected[:, :3, 3] = -skeleton.positions
    np.testing.assert_allclose(ibm.transpose(0, 2, 1), expected, atol=1e-6)

    # The skinned mesh node is a scene root with no transform of its own.
    scene = document["scenes"][document.get("scene", 0)]
    [mesh_node] = [k for k, node in enumerate(nodes) if "mesh" in node]
    assert mesh_node in scene["nodes"] and nodes[mesh_node]["skin"] == 0
    assert not any(key in nodes[mesh_node] for key in ("translation", "rotation", "scale", "matrix"))
    assert joint_nodes[0] in scene["nodes"]

    # Geometry and weights.
    [primitive] = document["meshes"][0]["primitives"]
    attributes = primitive["attributes"]
    positions = read_accessor(document, blob, attributes["POSITION"])
    np.testing.assert_allclose(positions, rig.model.input_vertices, atol=1e-6)
    accessor = document["accessors"][attributes["POSITION"]]
    assert accessor["min"] == positions.min(axis=0).tolist()
    assert accessor["max"] == positions.max(axis=0).tolist()
    normals = read_accessor(document, blob, attributes["NORMAL"]).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    side = np.abs(rig.model.input_vertices[:, 2]) < 0.9  # on the cylinder's side, normals radial
    radial = rig.model.input_vertices[side, :2] / np.linalg.norm(rig.model.input_vertices[side, :2], axis=1)[:, None]
    assert (np.einsum("ij,ij->i", normals[side, :2], radial) > 0.9).all()
    faces = read_accessor(document, blob, primitive["indices"]).reshape(-1, 3)
    np.testing.assert_array_equal(faces, rig.model.input_faces)
    joints = read_accessor(document, blob, attributes["JOINTS_0"]).astype(np.int64)
    weights = read_accessor(document, blob, attributes["WEIGHTS_0"]).astype(np.float64)
    assert (weights >= 0).all()
    assert np.abs(weights.sum(axis=1) - 1.0).max() <= 1e-7
    assert (joints[weights == 0] == 0).all()
    dense = np.zeros((len(joints), n))
    np.add.at(dense, (np.repeat(np.arange(len(joints)), 4), joints.ravel()), weights.ravel())
    np.testing.assert_allclose(dense, rig.binding.dense(n), atol=1e-7)

    # Geometry as trimesh reads it.
    loaded = trimesh.load(path, force="mesh", process=False)
    np.testing.assert_allclose(loaded.vertices, rig.model.input_vertices, atol=1e-6)
    np.testing.assert_array_equal(loaded.faces, rig.model.input_faces)


def test_demo_animation_bends_each_limb_in_turn(tmp_path):
    rig = branch_rig()
    document, blob = _raw(_write(rig, tmp_path / "branch.glb"))
    [animation] = document["animations"]
    names = rig.skeleton.names
    windows, peaks = {}, {}
    for channel in animation["channels"]:
        assert channel["target"]["path"] == "rotation"
        sampler = animation["samplers"][channel["sampler"]]
        times_accessor = document["accessors"][sampler["input"]]
        times = read_accessor(document, blob, sampler["input"])
        assert times_accessor["min"] == [float(times.min())]
        assert times_accessor["max"] == [float(times.max())]
        quaternions = read_accessor(document, blob, sampler["output"]).astype(np.float64)
        np.testing.assert_allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-6)
        angles = np.degrees(Rotation.from_quat(quaternions).magnitude())
        assert angles[0] == pytest.approx(0, abs=1e-4) and angles[-1] == pytest.approx(0, abs=1e-4)
        peaks[names[channel["target"]["node"]]] = angles.max()
        windows[names[channel["target"]["node"]]] = (float(times.min()), float(times.max()))
    # Two limbs (down and up), each of two joints, one second each, one after the other.
    assert windows == {
        "down_1": (0.0, 1.0), "down_2": (0.0, 1.0), "up_1": (1.0, 2.0), "up_2": (1.0, 2.0)
    }
    # 45 degrees per limb, spread over its two joints.
    for name in windows:
        assert peaks[name] == pytest.approx(22.5, abs=1e-3)

    # A long chain bends by 45 degrees in all, not 10 or more per joint.
    many = long_chain_rig()
    [(times, keys)] = gltf_module.demo_keyframes(many.skeleton)
    total = sum(np.degrees(Rotation.from_quat(q[1].astype(float)).magnitude()) for q in keys.values())
    assert len(keys) == many.skeleton.n_joints - 1
    assert total == pytest.approx(45.0, abs=0.01)


def test_same_rig_gives_identical_bytes(tmp_path):
    first = _write(textured_rig(), tmp_path / "a.glb").read_bytes()
    second = _write(textured_rig(), tmp_path / "b.glb").read_bytes()
    assert first == second
    assert glb_bytes(wide_rig()) == glb_bytes(wide_rig())


def test_glb_round_trip(tmp_path):
    for make in (single_joint_rig, long_chain_rig, branch_rig, wide_rig, textured_rig):
        rig = make()
        back = read_glb(_write(rig, tmp_path / f"{make.__name__}.glb"))
        assert back.field is None
        assert back.skeleton.names == rig.skeleton.names
        np.testing.assert_array_equal(back.skeleton.parents, rig.skeleton.parents)
        np.testing.assert_allclose(back.skeleton.positions, rig.skeleton.positions, atol=1e-6)
        np.testing.assert_array_equal(back.skeleton.surface_distance, rig.skeleton.surface_distance)
        np.testing.assert_array_equal(back.skeleton.force, rig.skeleton.force)
        np.testing.assert_array_equal(back.skeleton.edges, rig.skeleton.edges)
        n = rig.skeleton.n_joints
        np.testing.assert_allclose(back.binding.dense(n), rig.binding.dense(n), atol=1e-6)
        np.testing.assert_allclose(back.binding.weights.sum(axis=1), 1.0, atol=1e-12)
        assert back.binding.method == rig.binding.method
        assert back.options == rig.options
        np.testing.assert_allclose(back.model.input_vertices, rig.model.input_vertices, atol=1e-6)
        np.testing.assert_array_equal(back.model.input_faces, rig.model.input_faces)
        rotations = {rig.skeleton.names[-1]: axis_angle_matrix([0, 1, 0], 35)}
        np.testing.assert_allclose(pose(back, rotations), pose(rig, rotations), atol=1e-5)
    np.testing.assert_allclose(back.model.uv, rig.model.uv, atol=1e-6)
    assert back.model.visual.material.baseColorTexture.size == (16, 16)


def test_joint_indices_are_bytes_or_shorts(tmp_path):
    for make, component in [(chain_rig, 5121), (long_chain_rig, 5123)]:
        rig = make()
        document, blob = _raw(_write(rig, tmp_path / f"{make.__name__}.glb"))
        attributes = document["meshes"][0]["primitives"][0]["attributes"]
        assert document["accessors"][attributes["JOINTS_0"]]["componentType"] == component
        joints = read_accessor(document, blob, attributes["JOINTS_0"])
        assert joints.max() == rig.binding.joints.max()


def test_read_glb_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_glb(tmp_path / "missing.glb")
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not a glb at all")
    with pytest.raises(InputError, match="junk.glb.*not a binary glTF"):
        read_glb(junk)
    static = tmp_path / "static.glb"
    rig = chain_rig()
    export.write_posed(static, rig.model.input_vertices, rig.model.input_faces)
    with pytest.raises(InputError, match="no skinned mesh"):
        read_glb(static)


# ---------------------------------------------------------------------------------------------
# Atomic writes


def _listing(folder):
    return sorted(os.listdir(folder))


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    rig = chain_rig()
    broken = Rig(rig.model, rig.skeleton, Binding(rig.binding.joints[:5], rig.binding.weights[:5], "x"))
    with pytest.raises(InputError):
        write_glb(broken, tmp_path / "broken.glb")  # fails while building, after the temp file
    assert _listing(tmp_path) == []

    # A failure after the bytes are written (at fsync) leaves no new file either, and an
    # existing file as it was.
    from forcerig.io import atomic

    old = tmp_path / "rig.glb"
    old.write_bytes(b"previous content")

    def fail(fd):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "fsync", fail)
    for target, writer in [
        (old, lambda p: write_glb(rig, p)),
        (tmp_path / "rig.json", lambda p: write_skeleton_json(rig.skeleton, p)),
        (tmp_path / "rig.txt", lambda p: write_rignet(rig, p)),
        (tmp_path / "posed.obj", lambda p: export.write_posed(p, rig.model.input_vertices, rig.model.input_faces)),
    ]:
        with pytest.raises(OSError, match="disk full"):
            writer(target)
        assert _listing(tmp_path) == ["rig.glb"]
    assert old.read_bytes() == b"previous content"


def test_written_files_get_normal_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        path = _write(chain_rig(), tmp_path / "rig.glb")
    finally:
        os.umask(mask)
    assert os.stat(path).st_mode & 0o777 == 0o644


def test_missing_folder_is_an_option_error(tmp_path):
    with pytest.raises(OptionError, match="does not exist"):
        write_glb(chain_rig(), tmp_path / "no" / "such" / "rig.glb")


# ---------------------------------------------------------------------------------------------
# Skeleton JSON and RigNet text


def test_skeleton_json_round_trip(tmp_path):
    rig = branch_rig()
    options = RigOptions(voxel_size=0.02, joints_per_vertex=3)
    path = tmp_path / "skeleton.json"
    write_skeleton_json(rig.skeleton, path, options=options)
    data = json.loads(path.read_text())
    assert data["names"] == list(rig.skeleton.names)
    assert data["bones"] == rig.skeleton.bones.tolist()
    assert data["options"] == json.loads(json.dumps(dataclasses.asdict(options)))
    assert data["forcerig_version"] == forcerig.__version__
    back = read_skeleton_json(path)
    assert back.names == rig.skeleton.names
    for key in ("positions", "parents", "surface_distance", "force", "edges"):
        np.testing.assert_array_equal(getattr(back, key), getattr(rig.skeleton, key))
    # Same skeleton, same bytes.
    again = tmp_path / "again.json"
    write_skeleton_json(rig.skeleton, again, options=options)
    assert again.read_bytes() == path.read_bytes()


@pytest.mark.parametrize(
    "content, message",
    [
        ("{not json", "not a skeleton JSON"),
        ("[1, 2]", "top level is not an object"),
        ('{"names": ["root"], "parents": [-1]}', "lacks 'positions'"),
        ('{"names": ["root", "a"], "positions": [[0, 0, 0]], "parents": [-1, 0]}', "shape"),
        ('{"names": ["root", "a"], "positions": [[0, 0, 0], [1, 0, 0]], "parents": [-1, 1]}',
         "parents must come before"),
        ('{"names": ["root", "root"], "positions": [[0, 0, 0], [1, 0, 0]], "parents": [-1, 0]}',
         "more than once"),
        ('{"names": ["root"], "positions": [[0, "x", 0]], "parents": [-1]}', "positions"),
    ],
)
def test_skeleton_json_malformed(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as caught:
        read_skeleton_json(path)
    assert "bad.json" in str(caught.value)


def test_rignet_round_trip(tmp_path):
    rig = wide_rig()
    path = tmp_path / "rig.txt"
    write_rignet(rig, path)
    lines = path.read_text().splitlines()
    assert lines[0].split()[:2] == ["joints", "root"]
    assert sum(line.startswith("joints ") for line in lines) == rig.skeleton.n_joints
    assert [line for line in lines if line.startswith("root ")] == ["root root"]
    assert sum(line.startswith("skin ") for line in lines) == len(rig.model.input_vertices)
    assert sum(line.startswith("hier ") for line in lines) == rig.skeleton.n_joints - 1
    skeleton, binding = read_rignet(path)
    assert skeleton.names == rig.skeleton.names
    np.testing.assert_array_equal(skeleton.parents, rig.skeleton.parents)
    np.testing.assert_array_equal(skeleton.positions, rig.skeleton.positions)
    n = rig.skeleton.n_joints
    np.testing.assert_allclose(binding.dense(n), rig.binding.dense(n), atol=1e-15)


def test_rignet_reorders_children_listed_first(tmp_path):
    path = tmp_path / "rig.txt"
    path.write_text(
        "joints hand 2 0 0\njoints root 0 0 0\njoints elbow 1 0 0\nroot root\n"
        "skin 0 hand 0.5 elbow 0.5\nskin 1 root 2\n"
        "hier root elbow\nhier elbow hand\n"
    )
    skeleton, binding = read_rignet(path)
    assert skeleton.names == ("root", "elbow", "hand")
    np.testing.assert_array_equal(skeleton.parents, [-1, 0, 1])
    np.testing.assert_array_equal(skeleton.positions[:, 0], [0, 1, 2])
    np.testing.assert_allclose(binding.dense(3), [[0, 0.5, 0.5], [1, 0, 0]])


@pytest.mark.parametrize(
    "content, message",
    [
        ("joints a 0 0\n", "line 1"),
        ("joints a 0 0 0\nroot b\nskin 0 a 1\n", "root 'b' is not a joint"),
        ("joints a 0 0 0\njoints b 1 0 0\nroot a\nskin 0 a 1\n", "'b' has no parent"),
        ("joints a 0 0 0\nroot a\nskin 0 c 1\n", "unknown joint 'c'"),
        ("joints a 0 0 0\nroot a\nskin 1 a 1\n", "vertex 0 has no 'skin'"),
        ("joints a 0 0 0\nroot a\nbones a\n", "unknown record 'bones'"),
        ("joints a 0 0 0\nroot a\nskin 0 a x\n", "'x' is not a number"),
    ],
)
def test_rignet_malformed(tmp_path, content, message):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(InputError, match=message) as caught:
        read_rignet(path)
    assert "bad.txt" in str(caught.value)


# ---------------------------------------------------------------------------------------------
# write(), write_posed(), read_skeleton()


def test_write_chooses_the_format_by_suffix(tmp_path):
    rig = chain_rig()
    assert export.write(rig, tmp_path / "r.glb") == "glb"
    assert export.write(rig, tmp_path / "r.json") == "json"
    assert export.write(rig, tmp_path / "r.txt") == "rignet"
    assert export.write(rig, tmp_path / "other.dat", format="rignet") == "rignet"
    assert (tmp_path / "r.glb").read_bytes()[:4] == b"glTF"
    assert json.loads((tmp_path / "r.json").read_text())["names"] == list(rig.skeleton.names)
    assert (tmp_path / "other.dat").read_text() == (tmp_path / "r.txt").read_text()
    with pytest.raises(OptionError, match="'r.abc'"):
        export.write(rig, "r.abc")
    with pytest.raises(OptionError, match="unknown format 'usd'"):
        export.write(rig, tmp_path / "r.glb", format="usd")
    for name in ("r.glb", "r.json", "r.txt"):
        skeleton = export.read_skeleton(tmp_path / name, model=rig.model)
        assert skeleton.names == rig.skeleton.names
        np.testing.assert_allclose(skeleton.positions, rig.skeleton.positions, atol=1e-6)


def test_read_skeleton_rejects_another_models_skeleton(tmp_path):
    rig = chain_rig()
    far = dataclasses.replace(rig.skeleton, positions=rig.skeleton.positions * 100)
    write_skeleton_json(far, tmp_path / "far.json")
    with pytest.raises(InputError, match="far outside the model"):
        export.read_skeleton(tmp_path / "far.json", model=rig.model)


def test_write_posed_obj(tmp_path):
    rig = chain_rig()
    posed = pose(rig, {"joint_01": axis_angle_matrix([1, 0, 0], 45)})
    assert export.write_posed(tmp_path / "posed.obj", posed, rig.model.input_faces) == "obj"
    loaded = trimesh.load(tmp_path / "posed.obj", process=False, maintain_order=True)
    np.testing.assert_allclose(loaded.vertices, posed, rtol=1e-8, atol=1e-9)
    np.testing.assert_array_equal(loaded.faces, rig.model.input_faces)
    with pytest.raises(OptionError, match=r"\.obj or \.glb"):
        export.write_posed(tmp_path / "posed.stl", posed, rig.model.input_faces)
    assert sorted(os.listdir(tmp_path)) == ["posed.obj"]


def test_writers_do_not_modify_the_rig(tmp_path):
    rig = wide_rig()
    before = {
        "joints": rig.binding.joints.copy(),
        "weights": rig.binding.weights.copy(),
        "positions": rig.skeleton.positions.copy(),
        "parents": rig.skeleton.parents.copy(),
        "vertices": rig.model.input_vertices.copy(),
    }
    for suffix in (".glb", ".json", ".txt"):
        export.write(rig, tmp_path / f"rig{suffix}")
    export.write_posed(tmp_path / "posed.glb", rig.model.input_vertices, rig.model.input_faces,
                       model=rig.model)
    np.testing.assert_array_equal(rig.binding.joints, before["joints"])
    np.testing.assert_array_equal(rig.binding.weights, before["weights"])
    np.testing.assert_array_equal(rig.skeleton.positions, before["positions"])
    np.testing.assert_array_equal(rig.skeleton.parents, before["parents"])
    np.testing.assert_array_equal(rig.model.input_vertices, before["vertices"])


def test_options_written_and_read_once():
    from forcerig.core.jsonable import options_from_dict, options_to_dict
    from forcerig.pipeline import make_options

    options = make_options(method="paper", binding="rigid", voxel_size=0.03)
    data = options_to_dict(options)
    assert json.loads(json.dumps(data, allow_nan=False)) == data
    assert options_from_dict(data) == options
    assert options_to_dict(None) is None
    # Written by another version: unknown names are left out, values that do not validate
    # fall back to the defaults, anything but a dict gives the defaults.
    assert options_from_dict({"binding": "rigid", "no_such_option": 1}) == RigOptions(binding="rigid")
    assert options_from_dict({"binding": "rigid", "skeleton": {"no_such_option": 1}}) == \
        RigOptions(binding="rigid")
    assert options_from_dict({"voxel_size": -1.0}) == RigOptions()
    assert options_from_dict(None) == options_from_dict([1, 2]) == RigOptions()
    with pytest.raises(TypeError, match="dataclass or a dict"):
        options_to_dict(3)


def test_read_accessor_strided_normalised_and_scalar():
    # Two interleaved attributes in one bufferView (stride 12): a float32 pair and four
    # normalised bytes; then uint16 indices after it.
    positions = np.array([[1.5, -2.0], [0.25, 8.0], [3.0, 0.5]], dtype="<f4")
    colours = np.array([[0, 51, 255, 102], [255, 0, 0, 255], [17, 34, 68, 136]], dtype=np.uint8)
    rows = b"".join(p.tobytes() + c.tobytes() for p, c in zip(positions, colours))
    indices = np.array([2, 0, 1], dtype="<u2").tobytes()
    document = {
        "asset": {"version": "2.0"}, "buffers": [{"byteLength": 44}],
        "bufferViews": [{"buffer": 0, "byteLength": 36, "byteStride": 12},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 0, "byteOffset": 8, "componentType": 5121, "count": 3,
             "type": "VEC4", "normalized": True},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"bufferView": 0, "byteOffset": 4, "componentType": 5126, "count": 4, "type": "VEC2"},
        ],
    }
    document_back, blob = parse_glb(gltf_module.pack_glb(document, rows + indices + b"\0\0"), "t")
    assert document_back == document
    np.testing.assert_array_equal(read_accessor(document, blob, 0), positions)
    np.testing.assert_array_equal(read_accessor(document, blob, 1), colours / 255.0)
    index = read_accessor(document, blob, 2)
    assert index.dtype == np.int64 and index.tolist() == [2, 0, 1]
    with pytest.raises(ValueError, match="accessor 3 runs past"):
        read_accessor(document, blob, 3)
