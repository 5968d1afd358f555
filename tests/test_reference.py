"""Reading artist reference rigs (forcerig.io.reference), on a tiny hand-made rig."""

import json

import numpy as np
import pytest

from forcerig.core.errors import InputError
from forcerig.io.reference import list_references, read_reference

# A unit cube, 8 vertices, 12 triangles.
CUBE_V = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    dtype=float,
)
CUBE_F = np.array(
    [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
     [2, 3, 7], [2, 7, 6], [1, 2, 6], [1, 6, 5], [0, 4, 7], [0, 7, 3]]
)

# Joints in file order: 0 helper root (not deforming), 1 "tail" whose parent 3 comes later,
# 2 "hip" under the helper, 3 "spine" under hip, 4 "pole" (not deforming) under hip,
# 5 "toe" under the pole (re-linked to hip), 6 a second helper root, 7 "prop" under it.
NAMES = ["helper", "tail", "hip", "spine", "pole", "toe", "helper2", "prop"]
PARENTS = [-1, 3, 0, 2, 2, 4, -1, 6]
DEFORMING = [False, True, True, True, False, True, False, True]
POSITIONS = [[0.5, 0.5, 0.5], [0.5, 0.5, 0.9], [0.5, 0.5, 0.5], [0.5, 0.5, 0.7],
             [3.0, 0.0, 0.0], [0.5, 0.1, 0.5], [0.0, 0.0, 0.0], [0.25, 0.5, 0.5]]


def write_rig(folder, name="tiny", weights=None, **overrides):
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_V] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in CUBE_F]
    (folder / f"{name}.bind.obj").write_text("\n".join(lines) + "\n")
    joints = {"names": NAMES, "positions": POSITIONS, "parents": PARENTS, "deforming": DEFORMING}
    joints.update(overrides)
    (folder / f"{name}.joints.json").write_text(json.dumps(joints))
    if weights is None:
        weights = np.zeros((8, len(NAMES)))
        weights[:, 2] = 0.5  # hip
        weights[:4, 1] = 0.5  # tail
        weights[4:, 5] = 0.25  # toe: these rows sum to 0.75 and are renormalised
    np.savez(folder / f"{name}.skin.npz", weights=weights.astype(np.float16), names=np.array(NAMES))
    return weights


def test_deforming_joints_relinked_reordered_and_renormalised(tmp_path):
    weights = write_rig(tmp_path)
    ref = read_reference(tmp_path, "tiny")
    sk = ref.skeleton
    # Deforming joints, parents before children, smallest file index first among those ready.
    assert ref.names == ("hip", "spine", "tail", "toe", "prop")
    assert sk.names == ref.names
    np.testing.assert_array_equal(ref.joint_index, [2, 3, 1, 5, 7])
    # hip and prop are roots (their helper parents dropped); toe re-linked past the pole to hip.
    np.testing.assert_array_equal(sk.parents, [-1, 0, 1, 0, -1])
    np.testing.assert_array_equal(sk.bones, [[0, 1], [1, 2], [0, 3]])
    np.testing.assert_array_equal(sk.edges, [[0, 1], [0, 3], [1, 2]])
    np.testing.assert_allclose(sk.positions, np.array(POSITIONS)[[2, 3, 1, 5, 7]])
    # Distances to the cube's surface, by hand.
    np.testing.assert_allclose(sk.surface_distance, [0.5, 0.3, 0.1, 0.1, 0.25], atol=1e-12)
    assert np.isnan(sk.force).all()
    # Weights: deforming columns in the new order, rows summing to 1.
    expected = weights[:, [2, 3, 1, 5, 7]]
    expected = expected / expected.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(ref.weights, expected, atol=1e-12)
    np.testing.assert_allclose(ref.weights.sum(axis=1), 1.0)
    assert ref.weights.dtype == np.float64
    assert ref.model_path == str(tmp_path / "tiny.bind.obj")


def test_list_references_needs_all_three_files(tmp_path):
    write_rig(tmp_path, "a")
    write_rig(tmp_path, "b")
    (tmp_path / "b.skin.npz").unlink()
    (tmp_path / "c.bind.obj").write_text("")
    assert list_references(tmp_path) == ["a"]
    with pytest.raises(InputError, match="no such folder"):
        list_references(tmp_path / "nowhere")


def test_missing_file_is_named(tmp_path):
    write_rig(tmp_path)
    (tmp_path / "tiny.skin.npz").unlink()
    with pytest.raises(InputError, match=r"tiny\.skin\.npz: no such file"):
        read_reference(tmp_path, "tiny")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"parents": [-1, 3, 0, 2, 2, 4, -1]}, r"'parents' must have shape \(8,\)"),
        ({"parents": [-1, 3, 0, 1, 2, 4, -1, 6]}, "cycle"),
        ({"parents": [-1, 3, 0, 2, 2, 4, -1, 9]}, "joint 7 has parent 9"),
        ({"positions": [[0, 0]] * 8}, r"'positions' must have shape \(8, 3\)"),
        ({"deforming": [0, 1, 1, 1, 0, 1, 0, 1]}, "'deforming' must be 8 booleans"),
        ({"deforming": [False] * 8}, "no joint is marked deforming"),
    ],
)
def test_malformed_joints_file(tmp_path, overrides, message):
    write_rig(tmp_path, **overrides)
    with pytest.raises(InputError, match=message) as info:
        read_reference(tmp_path, "tiny")
    assert "tiny.joints.json" in str(info.value)


def test_missing_key_and_bad_json(tmp_path):
    write_rig(tmp_path)
    data = json.loads((tmp_path / "tiny.joints.json").read_text())
    del data["deforming"]
    (tmp_path / "tiny.joints.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="has no 'deforming' key"):
        read_reference(tmp_path, "tiny")
    (tmp_path / "tiny.joints.json").write_text("{not json")
    with pytest.raises(InputError, match="cannot read joints JSON"):
        read_reference(tmp_path, "tiny")


def test_bad_weights(tmp_path):
    w = np.zeros((7, 8))
    w[:, 2] = 1
    write_rig(tmp_path, weights=w)
    with pytest.raises(InputError, match="7 weight rows but tiny.bind.obj has 8 vertices"):
        read_reference(tmp_path, "tiny")
    w = np.zeros((8, 8))
    w[:, 2] = 1
    w[3] = 0
    w[3, 4] = 1  # only on the pole, which is not deforming
    write_rig(tmp_path, weights=w)
    with pytest.raises(InputError, match=r"tiny\.skin\.npz: 1 of 8 vertices \(first: 3\)"):
        read_reference(tmp_path, "tiny")
    w[3, 4] = -1
    write_rig(tmp_path, weights=w)
    with pytest.raises(InputError, match="negative"):
        read_reference(tmp_path, "tiny")
    (tmp_path / "tiny.skin.npz").write_bytes(b"garbage")
    with pytest.raises(InputError, match="cannot read skin weights"):
        read_reference(tmp_path, "tiny")


def test_names_must_match(tmp_path):
    write_rig(tmp_path)
    w = np.load(tmp_path / "tiny.skin.npz")["weights"]
    np.savez(tmp_path / "tiny.skin.npz", weights=w, names=np.array(NAMES[::-1]))
    with pytest.raises(InputError, match="names.*differ"):
        read_reference(tmp_path, "tiny")
