"""Blender (the ``bpy`` package) opens our .glb: one armature, our bones, our weights, and
posing a bone moves the vertices as forcerig's own ``pose`` does.

Blender runs in its own venv (``.venv-blender``: bpy pins numpy 1.26), in a subprocess on
``tests/blender_probe.py``.
"""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
from scipy.spatial import cKDTree

from forcerig.export.gltf import write_glb
from forcerig.motion.posing import axis_angle_matrix, pose
from test_export import single_joint_rig, wide_rig
from test_posing import branch_rig

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER_PYTHON = os.path.join(ROOT, ".venv-blender", "bin", "python")
PROBE = os.path.join(ROOT, "tests", "blender_probe.py")

pytestmark = pytest.mark.slow


def run_probe(path, bone, axis, degrees):
    if not os.path.exists(BLENDER_PYTHON):
        pytest.skip(
            "no Blender venv: create it with `python3.11 -m venv .venv-blender && "
            ".venv-blender/bin/pip install bpy`"
        )
    check = subprocess.run([BLENDER_PYTHON, "-c", "import bpy"], capture_output=True, text=True,
                           timeout=300)
    if check.returncode != 0:
        pytest.skip(f".venv-blender cannot import bpy: {check.stderr.strip().splitlines()[-1:]}")
    result = subprocess.run(
        [BLENDER_PYTHON, PROBE, str(path), bone, *map(str, axis), str(degrees)],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    lines = [line for line in result.stdout.splitlines() if line.startswith("FORCERIG_PROBE ")]
    assert len(lines) == 1, result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads(lines[0].split(" ", 1)[1])


@pytest.mark.parametrize(
    "make, bone", [(branch_rig, "up_1"), (wide_rig, "down_1"), (single_joint_rig, "root")]
)
def test_blender_imports_and_poses_our_glb(make, bone, tmp_path):
    rig = make()
    skeleton = rig.skeleton
    names = list(skeleton.names)
    path = tmp_path / "rig.glb"
    write_glb(rig, path)
    axis, degrees = (1.0, 0.0, 0.0), 35.0
    report = run_probe(path, bone, axis, degrees)

    # One armature, one bone per joint with our hierarchy, one vertex group per joint.
    assert report["armatures"] == 1 and report["meshes"] == 1
    assert sorted(report["bones"]) == sorted(names)
    for child, parent in enumerate(skeleton.parents):
        expected = names[parent] if parent >= 0 else None
        assert report["bone_parents"][names[child]] == expected
    assert sorted(report["vertex_groups"]) == sorted(names)
    assert report["actions"] == ([] if skeleton.n_joints == 1 else ["demo"])
    np.testing.assert_allclose(report["bone_head"], skeleton.positions[names.index(bone)], atol=1e-5)

    # Blender's vertices are ours (matched by bind position: the importer may reorder).
    rest = np.array(report["rest"])
    bind = rig.model.input_vertices
    assert len(rest) == len(bind)
    distance, ours = cKDTree(bind).query(rest)
    assert distance.max() < 1e-5
    assert len(np.unique(ours)) == len(bind)

    # The weights we wrote.
    blender_weights = np.zeros((len(rest), len(names)))
    for i, groups in enumerate(report["weights"]):
        for name, weight in groups.items():
            blender_weights[i, names.index(name)] = weight
    np.testing.assert_allclose(blender_weights, rig.binding.dense(len(names))[ours], atol=1e-3)

    # Posing the bone in Blender moves the vertices as our pose does, and only those.
    posed = np.array(report["posed"])
    expected = pose(rig, {bone: axis_angle_matrix(axis, degrees)})[ours]
    moved = np.linalg.norm(expected - bind[ours], axis=1) > 1e-6
    assert moved.sum() > len(bind) // 10
    np.testing.assert_allclose(posed, expected, atol=1e-4)
    np.testing.assert_allclose(posed[~moved], rest[~moved], atol=1e-5)
