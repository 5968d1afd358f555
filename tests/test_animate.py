"""Animated rigs (issue 20): ``forcerig.animate`` and the ``forcerig animate`` / ``clips`` /
``rig --animate`` commands write clips as named glTF animations that validate, read back to
the retargeted motion, import into Blender one action per clip and survive FBX; bad clips are
refused in one line with nothing written.

The rig is the RiggedFigure (CC-BY 4.0, Cesium; ``tests/data``): its bind mesh and artist
skeleton, roles read from the joint names, each vertex bound to its nearest joint.
"""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

import forcerig
from forcerig.body.names import roles_of
from forcerig.cli import main
from forcerig.core.errors import InputError
from forcerig.core.results import Binding, Skeleton
from forcerig.export.gltf import parse_glb
from forcerig.motion.gltf_clip import read_gltf_clip
from forcerig.pipeline import Rig

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data")
CMU = os.path.join(DATA, "cmu_like_walk.bvh")
ROOT = os.path.dirname(HERE)
BLENDER_PYTHON = os.path.join(ROOT, ".venv-blender", "bin", "python")


def figure_rig(roles=True):
    model = forcerig.load(os.path.join(DATA, "rigged_figure.bind.obj"))
    with open(os.path.join(DATA, "rigged_figure.joints.json"), encoding="utf-8") as handle:
        d = json.load(handle)
    positions = np.asarray(d["positions"], dtype=np.float64)
    parents = np.asarray(d["parents"], dtype=np.int64)
    n = len(parents)
    bones = np.stack([parents[parents >= 0], np.flatnonzero(parents >= 0)], axis=1)
    skeleton = Skeleton(positions=positions, parents=parents, names=tuple(d["names"]),
                        surface_distance=np.full(n, 0.01), force=np.ones(n),
                        edges=np.sort(bones, axis=1),
                        roles=tuple(roles_of(d["names"], parents, positions)) if roles else None)
    vertices = model.input_vertices
    nearest = np.argmin(np.linalg.norm(vertices[:, None] - positions[None], axis=2), axis=1)
    binding = Binding(nearest[:, None].astype(np.int64), np.ones((len(vertices), 1)), "rigid")
    return Rig(model=model, skeleton=skeleton, binding=binding)


def joint_world_positions(path, animation):
    """World positions of the skin's joints, frame by frame, read back from the file as a
    clip (the file's own node tree and channels)."""
    clip = read_gltf_clip(path, animation)
    with open(path, "rb") as handle:
        document, _ = parse_glb(handle.read(), str(path))
    nodes = document["nodes"]
    joints = [nodes[k].get("name") for k in document["skins"][0]["joints"]]
    index = [clip.names.index(n) for n in joints]
    return clip.world()[..., :3, 3][:, index]


def test_animate_writes_each_clip_as_a_named_animation_that_reads_back(tmp_path):
    rig = figure_rig()
    out = tmp_path / "figure.glb"
    motions = forcerig.animate(rig, ["walk", "wave", CMU], out)
    assert [m.name for m in motions] == ["walk", "wave", "cmu_like_walk"]
    with open(out, "rb") as handle:
        document, _ = parse_glb(handle.read(), str(out))
    assert [a["name"] for a in document["animations"]] == ["walk", "wave", "cmu_like_walk"]
    for motion in motions:
        times = np.arange(motion.n_frames) / motion.fps
        back = joint_world_positions(out, motion.name)
        height = np.ptp(rig.skeleton.positions, axis=0).max()
        assert back.shape == motion.positions.shape
        # float32 in the file
        assert np.abs(back - motion.positions).max() < 1e-5 * height
        assert len(times) == len(back)


def test_animated_rig_passes_the_khronos_validator(tmp_path):
    from test_export import assert_valid

    out = tmp_path / "figure.glb"
    forcerig.animate(figure_rig(), ["walk", "run", "idle", "jump", "cheer", "wave", CMU], out)
    assert_valid([out])


def test_a_rig_read_from_a_file_is_animated_in_place_of_nothing(tmp_path):
    """An animated .glb animated again keeps its animations and adds the new ones; --replace
    drops them."""
    first = tmp_path / "a.glb"
    forcerig.animate(figure_rig(), ["walk"], first)
    second = tmp_path / "b.glb"
    forcerig.animate(first, ["run"], second)
    third = tmp_path / "c.glb"
    forcerig.animate(first, ["run"], third, keep_animations=False)
    names = []
    for path in (second, third):
        with open(path, "rb") as handle:
            names.append([a["name"] for a in parse_glb(handle.read(), "x")[0]["animations"]])
    assert names == [["walk", "run"], ["run"]]
    # the rig read back from the file is the rig that was written: the same motion
    again = forcerig.animate(first, ["run"])[0]
    direct = forcerig.animate(figure_rig(), ["run"])[0]
    np.testing.assert_allclose(again.positions, direct.positions, atol=1e-5)


def test_a_rig_without_roles_is_refused(tmp_path):
    rig = figure_rig(roles=False)
    rig = Rig(model=rig.model, binding=rig.binding,
              skeleton=Skeleton(**{**rig.skeleton.__dict__,
                                   "names": tuple(f"joint_{k}" for k in range(19))}))
    with pytest.raises(InputError, match="no roles"):
        forcerig.animate(rig, ["walk"], tmp_path / "x.glb")
    assert not (tmp_path / "x.glb").exists()


# ---- the command line ----------------------------------------------------------------------

@pytest.fixture()
def figure_file(tmp_path):
    path = tmp_path / "figure.glb"
    from forcerig.export.gltf import write_glb

    write_glb(figure_rig(), path)
    return path


def test_cli_animate_writes_and_says_what_it_did(figure_file, tmp_path, capsys):
    out = tmp_path / "walking.glb"
    assert main(["animate", str(figure_file), "walk", CMU, "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "animation: walk, 33 frames at 30 fps" in said
    assert "cmu_like_walk, 129 frames at 120 fps" in said and "wrote:" in said
    with open(out, "rb") as handle:
        names = [a["name"] for a in parse_glb(handle.read(), "x")[0]["animations"]]
    assert names == ["demo", "walk", "cmu_like_walk"]


@pytest.mark.parametrize("clip, message", [
    ("gallop", "is a clip for a quadruped body and the rig .* is a humanoid"),
    ("moonwalk", "neither a clip file nor a shipped clip"),
    ("missing.bvh", "no such clip file"),
])
def test_cli_animate_refuses_bad_clips_in_one_line_and_writes_nothing(figure_file, tmp_path,
                                                                       capsys, clip, message):
    out = tmp_path / "out.glb"
    status = main(["animate", str(figure_file), "walk", clip, "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and err.startswith("forcerig: error: ")
    import re

    assert re.search(message, err), err


def test_cli_animate_with_a_bone_map(figure_file, tmp_path, capsys):
    from forcerig.motion.bvh import bvh_text, read_bvh

    clip = forcerig.read_clip(CMU)
    odd = tuple(f"j{k}" for k in range(clip.n_bones))
    path = tmp_path / "odd.bvh"
    path.write_text(bvh_text(clip.__class__(**{**clip.__dict__, "names": odd}), end_sites=False))
    assert all(r is None for r in forcerig.read_clip(path).roles)
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({o: r for o, r in zip(odd, clip.roles) if r}))
    out = tmp_path / "out.glb"
    assert main(["animate", str(figure_file), str(path), "--map", str(mapping), "-o",
                 str(out), "--replace"]) == 0
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    bad.write_text('{"j0": "tentacle"}')
    assert main(["animate", str(figure_file), str(path), "--map", str(bad), "-o",
                 str(tmp_path / "no.glb")]) == 2
    assert "neither a role" in capsys.readouterr().err
    assert not (tmp_path / "no.glb").exists()
    # reading both back: the mapped animation moves the figure's arms
    positions = joint_world_positions(out, "odd")
    assert np.ptp(positions, axis=0).max() > 0.01


def test_cli_clips_lists_the_library(capsys):
    assert main(["clips"]) == 0
    out = capsys.readouterr().out
    for name in ("walk", "run", "idle", "jump", "wave", "gallop"):
        assert name in out
    assert "humanoid" in out and "quadruped" in out and "CC0" in out
    assert main(["clips", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    walk = next(c for c in listed if c["name"] == "walk" and c["plan"] == "humanoid")
    assert walk["frames"] == 33 and walk["fps"] == 30.0 and walk["loop"]


def test_cli_rig_animate_puts_the_clip_in_place_of_the_demo(tmp_path, monkeypatch, capsys):
    """``forcerig rig MODEL --animate walk``: the rig (here the figure, standing in for the
    pipeline's result so that the wiring is tested whatever the body stage gives) is written
    with the walk and without the demo."""
    import forcerig.pipeline

    rig = figure_rig()
    monkeypatch.setattr(forcerig.pipeline, "rig", lambda *a, **k: rig)
    monkeypatch.setattr("forcerig.cli.commands.unusable_check", lambda *a, **k: None)
    monkeypatch.setattr("forcerig.cli.commands._summarise_rig", lambda *a, **k: None)
    out = tmp_path / "walker.glb"
    model = os.path.join(DATA, "rigged_figure.bind.obj")
    assert main(["rig", model, "--animate", "walk", "--animate", "idle", "-o", str(out),
                 "-q"]) == 0
    with open(out, "rb") as handle:
        names = [a["name"] for a in parse_glb(handle.read(), "x")[0]["animations"]]
    assert names == ["walk", "idle"]
    assert main(["rig", model, "--animate", "gallop", "-o", str(tmp_path / "no.glb")]) == 2
    assert "quadruped" in capsys.readouterr().err and not (tmp_path / "no.glb").exists()


def test_the_pipelines_own_rig_is_animated_end_to_end(tmp_path, capsys):
    """``forcerig rig MODEL --animate``, nothing stood in: the pipeline's rig (its body plan,
    roles and standard names from the body stage) gets the clips; the file validates, holds
    them by name with a channel for every joint, and its hips walk forward as the motion's
    do, read back through the file's own node tree."""
    from test_export import assert_valid

    out = tmp_path / "figure.glb"
    model = os.path.join(DATA, "rigged_figure.bind.obj")
    assert main(["rig", model, "--body", "humanoid", "--animate", "walk", "--animate", CMU,
                 "-o", str(out), "-q"]) == 0
    assert_valid([out])
    with open(out, "rb") as handle:
        document, _ = parse_glb(handle.read(), "x")
    assert [a["name"] for a in document["animations"]] == ["walk", "cmu_like_walk"]
    joints = document["skins"][0]["joints"]
    for animation in document["animations"]:
        rotated = {c["target"]["node"] for c in animation["channels"]
                   if c["target"]["path"] == "rotation"}
        assert set(joints) <= rotated
    rig = forcerig.rig(model, body="humanoid")
    motion = forcerig.animate(rig, ["walk"])[0]
    hips = rig.skeleton.roles.index("hips")
    read_back = joint_world_positions(out, "walk")
    height = np.ptp(rig.model.input_vertices, axis=0).max()
    np.testing.assert_allclose(read_back, motion.positions, atol=1e-4 * height)
    front = rig.body.front
    assert (motion.positions[-1, hips] - motion.positions[0, hips]) @ front > 0.2 * height


def test_a_humanoid_clip_onto_the_pipelines_quadruped_is_refused_in_one_line(tmp_path, capsys):
    """The wolf rigged by the pipeline is a quadruped: a humanoid's BVH is refused naming both
    plans, exit 2, nothing written."""
    out = tmp_path / "wolf.glb"
    model = os.path.join(DATA, "quaternius_wolf.bind.obj")
    assert main(["rig", model, "--body", "quadruped", "--animate", CMU, "-o", str(out),
                 "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("forcerig: error: ")
    assert "humanoid" in err[0] and "quadruped" in err[0]
    assert not out.exists() and not list(tmp_path.iterdir())


# ---- Blender -------------------------------------------------------------------------------

def _need_blender():
    if not os.path.exists(BLENDER_PYTHON):
        pytest.skip("no Blender venv (.venv-blender with bpy)")
    check = subprocess.run([BLENDER_PYTHON, "-c", "import bpy"], capture_output=True,
                           text=True, timeout=300)
    if check.returncode != 0:
        pytest.skip(".venv-blender cannot import bpy")
    return forcerig.export.fbx.Blender(BLENDER_PYTHON, "python", "test")


@pytest.mark.slow
def test_blender_imports_one_action_per_clip_and_fbx_keeps_them(tmp_path, monkeypatch):
    import forcerig.export.fbx as fbx

    blender = _need_blender()
    glb = tmp_path / "figure.glb"
    forcerig.animate(figure_rig(), ["walk", "wave", CMU], glb)
    report = fbx.glb_to_fbx(glb, tmp_path / "figure.fbx", blender=blender)
    # Blender's glTF importer: one action per animation, named after it (a suffix per object)
    actions = report["actions"]
    assert len(actions) == 3
    for name in ("walk", "wave", "cmu_like_walk"):
        assert sum(a.startswith(name) for a in actions) == 1, actions
    # the FBX read back through Blender holds the three animations, with their frames
    converted = fbx.fbx_to_gltf(tmp_path / "figure.fbx", tmp_path, blender=blender)
    with open(converted, "rb") as handle:
        document, _ = parse_glb(handle.read(), converted)
    assert len(document.get("animations") or []) == 3
    clips = forcerig.motion.read.read_clips([converted])
    walk = next(c for c in clips if c.name.endswith("|walk"))
    assert abs(walk.duration - 32 / 30) < 0.1
    # and an FBX clip retargets like any other, named after its take
    monkeypatch.setenv("FORCERIG_BLENDER", BLENDER_PYTHON)
    motions = forcerig.animate(figure_rig(), [tmp_path / "figure.fbx"])
    assert motions[0].name in ("walk", "wave", "cmu_like_walk") and motions[0].n_frames > 2


def test_cli_rig_refuses_bad_clips_before_rigging(tmp_path, monkeypatch, capsys):
    import forcerig.pipeline

    def never(*args, **kwargs):
        raise AssertionError("rigged before the clips were checked")

    monkeypatch.setattr(forcerig.pipeline, "rig", never)
    model = os.path.join(DATA, "rigged_figure.bind.obj")
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nnonsense\n")
    for clip in ("moonwalk", str(bad)):
        assert main(["rig", model, "--animate", clip, "-o", str(tmp_path / "x.glb")]) == 2
        assert "forcerig: error:" in capsys.readouterr().err
    assert main(["rig", model, "--animate", "walk", "--format", "json",
                 "-o", str(tmp_path / "x.json")]) == 2
    assert "--animate writes animations" in capsys.readouterr().err
    assert not list(tmp_path.glob("x.*"))
