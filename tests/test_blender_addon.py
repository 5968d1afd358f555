"""The Blender extension: ``make blender-addon``'s zip installs with
``bpy.ops.extensions.package_install_files``, rigs the selected mesh as ``forcerig rig``
does on the same mesh, and animates the rig with a shipped clip as ``forcerig animate`` does
on that rig's ``.glb``.

Blender runs in its own venv (``.venv-blender``: bpy pins numpy 1.26), in a subprocess on
``tests/blender_addon_probe.py``, with ``BLENDER_USER_RESOURCES`` in a temporary folder so the
extension is installed there and nowhere else. One Blender process does it all (the install
and forcerig's first rig in it take most of the time; the kernels compile there once).
"""

from __future__ import annotations

import json
import os
import pathlib
import platform
import subprocess
import sys
import tomllib
import zipfile

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER_PYTHON = os.path.join(ROOT, ".venv-blender", "bin", "python")
PROBE = os.path.join(ROOT, "tests", "blender_addon_probe.py")
MESH = os.path.join(ROOT, "src", "forcerig", "data", "male_casual.obj")
CLIP_FILE = os.path.join(ROOT, "tests", "data", "cmu_like_walk.bvh")
WHEEL_CACHE = os.path.join(ROOT, "build", "blender-wheels")

sys.path.insert(0, os.path.join(ROOT, "tools"))
import build_blender_addon  # noqa: E402  (tools/ is not a package)

pytestmark = pytest.mark.slow


def _blender_or_skip():
    if not os.path.exists(BLENDER_PYTHON):
        pytest.skip("no Blender venv: create it with `python3.11 -m venv .venv-blender && "
                    ".venv-blender/bin/pip install bpy`")
    check = subprocess.run([BLENDER_PYTHON, "-c", "import bpy"], capture_output=True,
                           text=True, timeout=300)
    if check.returncode != 0:
        pytest.skip(f".venv-blender cannot import bpy: {check.stderr.strip().splitlines()[-1:]}")


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory):
    _blender_or_skip()
    out = tmp_path_factory.mktemp("dist")
    return build_blender_addon.build(str(out), BLENDER_PYTHON, WHEEL_CACHE)


@pytest.fixture(scope="module")
def mesh(tmp_path_factory):
    """The bundled figure with every coordinate rounded to a float32 and written exactly:
    Blender holds vertices in 32 bits, so the add-on and the command line rig the same
    numbers (rounding the original's six decimals moves this figure's spine joints by up to
    0.08, on the curve skeleton already)."""
    out = tmp_path_factory.mktemp("mesh") / "male_casual.obj"
    lines = []
    with open(MESH, encoding="utf-8") as handle:
        for line in handle:
            if line.startswith("v "):
                xyz = np.array(line.split()[1:4], dtype=np.float64).astype(np.float32)
                line = "v " + " ".join(repr(float(x)) for x in xyz) + "\n"
            lines.append(line)
    out.write_text("".join(lines), encoding="utf-8")
    return str(out)


@pytest.fixture(scope="module")
def probe(addon_zip, mesh, tmp_path_factory):
    resources = tmp_path_factory.mktemp("blender-user")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(resources))
    env.pop("PYTHONPATH", None)  # Blender's Python must see only what the extension installs
    result = subprocess.run([BLENDER_PYTHON, PROBE, "--", addon_zip, mesh, CLIP_FILE],
                            capture_output=True, text=True, timeout=1800, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    lines = [line for line in result.stdout.splitlines() if line.startswith("FORCERIG_ADDON ")]
    assert len(lines) == 1, result.stdout[-3000:] + result.stderr[-3000:]
    report = json.loads(lines[0].split(" ", 1)[1])
    report["resources"] = str(resources)
    return report


def _forcerig(*arguments):
    result = subprocess.run([sys.executable, "-m", "forcerig.cli", *map(str, arguments)],
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.fixture(scope="module")
def command_line_rig(mesh):
    out = pathlib.Path(mesh).with_suffix(".json")
    _forcerig("rig", mesh, "--format", "json", "-o", out)
    with open(out) as handle:
        return json.load(handle)


@pytest.fixture(scope="module")
def command_line_walk(mesh):
    """``forcerig animate RIG.glb walk`` on the command line's rig of the same mesh, read back
    from the file it writes: its ``walk`` animation as a clip (joint world matrices)."""
    from forcerig.motion.gltf_clip import read_gltf_clip

    rig = pathlib.Path(mesh).with_suffix(".glb")
    walk = pathlib.Path(mesh).with_suffix(".walk.glb")
    _forcerig("rig", mesh, "-o", rig)
    _forcerig("animate", rig, "walk", "-o", walk)
    return read_gltf_clip(str(walk), "walk")


def test_zip_is_an_extension_with_forcerig_and_its_wheels_less_what_blender_has(addon_zip):
    assert os.path.basename(addon_zip) == (f"forcerig_blender-"
                                           f"{build_blender_addon.project_version()}.zip")
    with zipfile.ZipFile(addon_zip) as archive:
        names = set(archive.namelist())
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    assert manifest["schema_version"] == "1.0.0" and manifest["type"] == "add-on"
    assert manifest["id"] == "forcerig_blender"
    assert manifest["version"] == build_blender_addon.project_version()
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert manifest["blender_version_min"] >= "4.2.0"
    assert "__init__.py" in names
    wheels = [path.removeprefix("./") for path in manifest["wheels"]]
    assert sorted(wheels) == sorted(n for n in names if n.startswith("wheels/"))
    bundled = {build_blender_addon.wheel_name(w) for w in wheels}
    ships, python = build_blender_addon.blender_ships(BLENDER_PYTHON)
    # forcerig and every dependency it declares, none of what Blender has (its numpy stays).
    assert {"forcerig", "scipy", "numba", "llvmlite", "trimesh", "embreex"} <= bundled
    assert not bundled & set(ships) and "numpy" in ships
    tag = "cp" + python.replace(".", "")
    for wheel in wheels:
        assert wheel.endswith(f"-{tag}-{tag}-" + wheel.split("-")[-1]) or "-none-" in wheel
    # Compiled wheels for this machine only: the zip names the one platform it runs on.
    system = {"Linux": "linux", "Darwin": "macos", "Windows": "windows"}[platform.system()]
    machine = {"x86_64": "x64", "AMD64": "x64", "aarch64": "arm64", "arm64": "arm64"}[
        platform.machine()]
    assert manifest["platforms"] == [f"{system}-{machine}"]


def test_install_enables_the_addon_and_keeps_blenders_numpy(probe):
    install = probe["install"]
    assert install["result"] == ["FINISHED"] and install["enabled"]
    assert install["operator"] == "FORCERIG_OT_rig"
    assert install["in_menu"] and install["panel"]
    assert install["animate_operator"] == "FORCERIG_OT_animate" and install["animate_menu"]
    # forcerig comes from the extension's wheels; numpy stays Blender's own.
    assert install["forcerig_path"].startswith(probe["resources"])
    assert not install["numpy_path"].startswith(probe["resources"])
    ships, _ = build_blender_addon.blender_ships(BLENDER_PYTHON)
    assert install["numpy"] == install["numpy_after_forcerig"] == ships["numpy"]


def test_rig_gives_the_command_lines_bones_and_skins_every_vertex(probe, command_line_rig):
    rig = probe["rig"]
    assert rig["result"] == ["FINISHED"], rig["message"]
    assert rig["armatures"] == 1
    names = command_line_rig["names"]
    assert sorted(rig["names"]) == sorted(names)
    parent_of = {name: (names[p] if p >= 0 else None)
                 for name, p in zip(names, command_line_rig["parents"])}
    assert dict(zip(rig["names"], rig["parents"])) == parent_of
    positions = dict(zip(names, np.array(command_line_rig["positions"])))
    heads = np.array(rig["heads"])
    expected = np.array([positions[name] for name in rig["names"]])
    np.testing.assert_allclose(heads, expected, atol=1e-5)

    # One vertex group per bone; every vertex's weights sum to one.
    assert sorted(rig["vertex_groups"]) == sorted(names)
    assert rig["weight_sums"][0] > 1 - 1e-5 and rig["weight_sums"][1] < 1 + 1e-5
    # The mesh: an Armature modifier on the new armature, parented to it, its own vertices
    # and faces as they were; the armature is the new selection.
    assert rig["modifiers"] == [["ARMATURE", rig["armature_name"]]]
    assert rig["parent"] == rig["armature_name"] == rig["active"]
    assert rig["vertices_unchanged"] and rig["polygons_unchanged"]


def test_posing_a_bone_moves_its_part_of_the_mesh_rigidly_and_nothing_else(probe):
    pose = probe["pose"]
    assert pose["vertices_in_subtree"] > 0 and pose["vertices_outside"] > 0
    assert pose["largest_move"] > 0.05  # fractions of the mesh's size
    assert pose["rigid_error"] < 1e-5
    assert pose["still_error"] < 1e-6


def test_undo_removes_the_rig_in_one_step(probe):
    undo = probe["undo"]
    assert undo == {"unchanged": True, "armatures": 0, "vertex_groups": 0, "modifiers": 0}


def test_world_transform_is_respected(probe, command_line_rig):
    moved = probe["moved"]
    assert moved["result"] == ["FINISHED"], moved["message"]
    positions = dict(zip(command_line_rig["names"], np.array(command_line_rig["positions"])))
    assert sorted(moved["names"]) == sorted(positions)
    expected = np.array([2.0 * positions[n] + [4.0, -2.0, 1.0] for n in moved["names"]])
    np.testing.assert_allclose(np.array(moved["heads"]), expected, atol=1e-4)


@pytest.mark.parametrize("case, words", [
    ("no active object", "select a mesh"),
    ("a camera", "is a camera, not a mesh"),
    ("an empty mesh", "empty"),
    ("a flat mesh", "flat"),
    ("a voxel size too small", "voxel"),
])
def test_mistakes_are_one_line_reports_and_change_nothing(probe, case, words):
    (outcome,) = [m for m in probe["mistakes"] if m["case"] == case]
    assert outcome["result"] == ["CANCELLED"]
    message = outcome["message"]
    assert message.startswith("Error: forcerig: ") and words in message, message
    assert "\n" not in message.strip() and "Traceback" not in message
    assert outcome["unchanged"]


OPTIONS_PROBE = r"""
import dataclasses, json, sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
import bpy
import forcerig_blender as addon
from forcerig.core.options import RigOptions, SkeletonOptions
addon.register()
properties = {p.identifier: p for p in bpy.ops.forcerig.rig.get_rna_type().properties
              if p.identifier != "rna_type"}
out = {"properties": {}}
for name, p in properties.items():
    out["properties"][name] = {
        "type": p.type, "default": p.default if p.type != "ENUM" else p.default,
        "items": [i.identifier for i in p.enum_items] if p.type == "ENUM" else None}

class Operator:  # the values an operator at its defaults holds
    pass
operator = Operator()
for name, p in properties.items():
    setattr(operator, name, p.default)
out["at_defaults"] = addon.overrides_of(operator)
operator.method, operator.voxel_size, operator.max_refinement = "paper", 0.02, "4"
out["changed"] = addon.overrides_of(operator)
addon.unregister()
out["unregistered"] = not hasattr(bpy.types, "VIEW3D_PT_forcerig")
print("FORCERIG_OPTIONS " + json.dumps(out))
"""


def test_operator_options_are_forcerigs_with_its_defaults_and_choices():
    """Every option of RigOptions and SkeletonOptions is a property of the operator, with
    forcerig's default and, for a named choice, forcerig's list; an operator left at its
    defaults passes forcerig no option (its run is the command line's)."""
    import dataclasses

    from forcerig.core import defaults
    from forcerig.core.options import RigOptions, SkeletonOptions

    _blender_or_skip()
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    result = subprocess.run([BLENDER_PYTHON, "-c", OPTIONS_PROBE, os.path.join(ROOT, "src"),
                             os.path.join(ROOT, "blender")], capture_output=True, text=True,
                            timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    (line,) = [x for x in result.stdout.splitlines() if x.startswith("FORCERIG_OPTIONS ")]
    out = json.loads(line.split(" ", 1)[1])
    properties = out["properties"]
    fields = [f for f in dataclasses.fields(RigOptions) if f.name != "skeleton"] + [
        f for f in dataclasses.fields(SkeletonOptions) if f.name != "method"]
    assert set(properties) == {f.name for f in fields} | {"show_more"}
    for field in fields:
        prop = properties[field.name]
        if field.name == "memory_limit":
            assert prop["default"] == "2GiB"
        elif field.default is None:  # a file or nothing: an empty path
            assert prop["type"] == "STRING" and prop["default"] == ""
        elif prop["type"] == "ENUM":
            assert prop["default"] == str(field.default)
        elif prop["type"] == "FLOAT":
            assert abs(prop["default"] - field.default) < 1e-6 * max(1, field.default)
        else:
            assert prop["default"] == field.default, field.name
    assert properties["binding"]["items"] == list(defaults.BINDINGS)
    assert properties["placement"]["items"] == list(defaults.PLACEMENTS)
    assert properties["max_refinement"]["items"] == [str(v) for v in defaults.MAX_REFINEMENTS]
    assert out["at_defaults"] == {}
    assert out["changed"] == {"method": "paper", "voxel_size": 0.02, "max_refinement": 4}
    assert out["unregistered"]


def test_the_interfaces_worker_thread_rigs_the_same_and_cancels_cleanly(probe, command_line_rig):
    worker = probe["worker"]
    assert sorted(worker["names"]) == sorted(command_line_rig["names"])
    # The bar the status line shows ends full and never runs back.
    assert worker["stage"] == "bind" and worker["percent"] >= 96
    assert worker["never_back"]
    assert worker["status"].startswith("forcerig: bind")
    assert worker["cancel"] == "cancelled; nothing was changed" and worker["cancel_unchanged"]


def test_rig_is_of_the_mesh_as_its_modifiers_make_it(probe):
    modified = probe["modified"]
    assert modified["result"] == ["FINISHED"], modified["message"]
    assert modified["evaluated_vertices"] > modified["own_vertices"]
    # forcerig on the evaluated mesh gives these bones, not those of the mesh without the
    # subdivision.
    assert modified["names_equal"] and modified["heads_error"] < 1e-5
    assert modified["differs_from_base"]
    # Every vertex of the object's own mesh is skinned; the Armature modifier comes first.
    assert modified["weight_sums"][0] > 1 - 1e-5 and modified["weight_sums"][1] < 1 + 1e-5
    assert modified["modifiers"] == ["ARMATURE", "SUBSURF"]


def _shipped(name, plan="humanoid"):
    from forcerig.motion.read import list_library

    (entry,) = [c for c in list_library() if c["name"] == name and c["plan"] == plan]
    return entry


def test_animate_makes_one_action_named_after_the_clip_with_its_frames(probe):
    animate = probe["animate"]
    assert animate["result"] == ["FINISHED"], animate["message"]
    walk = _shipped("walk")
    assert animate["new_actions"] == ["walk"] and animate["assigned"] == "walk"
    # One key a frame on every bone, from the scene's first frame; the scene plays the clip.
    assert animate["key_counts"] == [walk["frames"]]
    assert animate["keyed_bones"] == len(animate["names"])
    assert animate["fcurves"] >= 4 * len(animate["names"])
    assert animate["first_key"] == animate["frame_start"] == 1
    assert animate["frame_end"] - animate["frame_start"] + 1 == walk["frames"]
    assert animate["fps"] == pytest.approx(walk["fps"])
    assert animate["rotation_modes"] == ["QUATERNION"]


def test_animate_poses_the_bones_as_forcerig_animate_does(probe, command_line_walk):
    """Each bone's posed matrix (armature space) at a few frames is the joint's world matrix
    in the animation ``forcerig animate`` writes into the command line's rig of the same mesh:
    the same place (within a millionth of the rig's size) and the same turn from rest (all
    three axes: the bone's direction and its roll) within a hundredth of a degree."""
    from scipy.spatial.transform import Rotation

    animate = probe["animate"]
    clip = command_line_walk
    assert clip.n_frames == _shipped("walk")["frames"]
    names = animate["names"]
    index = [list(clip.names).index(name) for name in names]
    world = clip.world()[:, index]                       # (f, j, 4, 4)
    rest_world, _ = clip.rest_world()
    rest_world = rest_world[index]
    rest = np.array(animate["rest"])                     # Blender's bone.matrix_local
    size = float(np.ptp(rest[:, :3, 3], axis=0).max())
    np.testing.assert_allclose(rest[:, :3, 3], rest_world[:, :3, 3], atol=1e-5 * size)
    assert len(animate["frames"]) >= 4
    for frame, posed in zip(animate["frames"], np.array(animate["posed"])):
        expected = world[frame]
        heads = np.abs(posed[:, :3, 3] - expected[:, :3, 3]).max()
        assert heads < 1e-5 * size, (frame, heads / size)
        # turn from rest: posed @ rest^-1 in Blender, world @ bind^-1 in the file
        turn = posed[:, :3, :3] @ np.swapaxes(rest[:, :3, :3], 1, 2)
        turn_file = expected[:, :3, :3] @ np.linalg.inv(rest_world[:, :3, :3])
        # (the angle through scipy's quaternion: arccos of the trace loses float32's digits)
        angle = np.degrees(Rotation.from_matrix(np.swapaxes(turn, 1, 2) @ turn_file).magnitude())
        assert angle.max() < 0.01, (frame, names[int(angle.argmax())], angle.max())
    # The clip does move the bones (the comparison is not of two rest poses).
    last = np.array(animate["posed"])[-1]
    assert np.abs(last[:, :3, 3] - rest[:, :3, 3]).max() > 0.1 * size


def test_animate_reads_the_roles_from_the_bone_names_on_an_armature_forcerig_did_not_make(
        probe):
    names = probe["names"]
    assert names["stored_result"] == names["result"] == ["FINISHED"], names["message"]
    assert names["action"] == "walk.001"
    assert names["moves"] > 0.1
    assert names["difference"] < 1e-6


def test_animate_takes_a_clip_file(probe):
    from forcerig.motion.read import read_clip

    clip = read_clip(CLIP_FILE)
    animate = probe["file"]
    assert animate["result"] == ["FINISHED"], animate["message"]
    assert animate["action"] == clip.name == "cmu_like_walk"
    assert animate["keys"] == [clip.n_frames] and animate["frames"] == clip.n_frames
    assert animate["fps"] == pytest.approx(clip.fps)


def test_animate_moves_the_skinned_mesh(probe):
    moves = np.array(probe["animate"]["mesh_moves"])     # (frames, 2), over the mesh's size
    assert moves[:, 0].max() > 0.2        # it walks
    assert moves[1:, 1].min() > 0.02      # and its limbs swing (not only carried along)


def test_undo_removes_the_action_in_one_step(probe):
    assert probe["animate_undo"] == {"unchanged": True, "actions": [], "assigned": None}


@pytest.mark.parametrize("case, words", [
    ("no armature active", "select an armature"),
    ("a mesh with no armature", "is a mesh, not an armature"),
    ("an unknown clip", "moonwalk: is neither a clip file nor a shipped clip"),
    ("a missing clip file", "no such clip file"),
    ("a clip of another body plan", "is a clip for a quadruped body"),
    ("an armature with no readable roles", "no roles"),
])
def test_animate_mistakes_are_one_line_reports_and_change_nothing(probe, case, words):
    (outcome,) = [m for m in probe["animate_mistakes"] if m["case"] == case]
    assert outcome["result"] == ["CANCELLED"]
    message = outcome["message"]
    assert message.startswith("Error: forcerig: ") and words in message, message
    assert "\n" not in message.strip() and "Traceback" not in message
    assert outcome["unchanged"]
