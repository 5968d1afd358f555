"""Pictures that help judge a rig: skin-weight colours, joint labels, the posed mesh, and views
that follow the model's own front."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from forcerig.cli import main
from forcerig.export.gltf import read_glb, write_glb
from forcerig.render import WEIGHT_COLOURS, facing, render_rig, weight_colours
from test_posing import branch_rig, chain_rig


def _read_png(path):
    from matplotlib.image import imread

    return imread(path)[:, :, :3].astype(np.float64)


def _rotation_about_y(degrees):
    a = np.radians(degrees)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def animal(heading_degrees=0.0, raised_tail=False):
    """A four-legged box animal along +X (head raised at +X, a low tail at -X, or a thin one
    raised higher than the head), turned about the vertical by ``heading_degrees``
    (counter-clockwise seen from above)."""
    def box(extents, centre):
        return trimesh.creation.box(extents=extents, transform=trimesh.transformations
                                    .translation_matrix(centre))

    parts = [box((4.0, 1.0, 1.2), (0, 1.5, 0)),             # body
             box((1.0, 1.0, 0.9), (2.3, 2.5, 0)),           # head, above the body's front
             box((0.2, 2.4, 0.2), (-2.1, 3.1, 0)) if raised_tail else
             box((1.5, 0.3, 0.3), (-2.6, 1.3, 0))]          # tail, at the back
    parts += [box((0.4, 1.0, 0.4), (x, 0.5, z)) for x in (-1.6, 1.6) for z in (-0.4, 0.4)]
    mesh = trimesh.util.concatenate(parts)
    # Turning by +h about +Y takes +X to (cos h, 0, -sin h).
    vertices = mesh.vertices @ _rotation_about_y(heading_degrees).T
    return vertices, mesh.faces


@pytest.mark.parametrize("heading", [0.0, 180.0, 30.0, -60.0, 90.0, 135.0])
@pytest.mark.parametrize("raised_tail", [False, True])
def test_the_front_of_an_animal_is_its_head_end_along_its_body(heading, raised_tail):
    vertices, faces = animal(heading, raised_tail)
    a = np.radians(heading)
    expected = np.array([np.cos(a), 0.0, -np.sin(a)])
    if abs(expected[2]) >= np.sqrt(0.5) + 1e-9:
        # Along the file's own front axis (glTF +Z) the convention decides the sign.
        expected = expected * np.sign(expected[2])
    found = facing(vertices, faces)
    assert found[1] == 0.0
    assert np.degrees(np.arccos(np.clip(found @ expected, -1, 1))) <= 1.5


def test_the_front_of_an_upright_figure_faces_the_conventional_side():
    # A T-shaped figure, wide along x, thin along z, a nose on its +Z side: mirror-symmetric
    # about x = 0, so it faces +Z or -Z, and glTF's convention says +Z.
    torso = trimesh.creation.box(extents=(1.0, 3.0, 0.5))
    arms = trimesh.creation.box(extents=(4.0, 0.4, 0.4),
                                transform=trimesh.transformations.translation_matrix((0, 1, 0)))
    nose = trimesh.creation.box(extents=(0.2, 0.2, 0.3),
                                transform=trimesh.transformations.translation_matrix((0, 1.3, 0.3)))
    mesh = trimesh.util.concatenate([torso, arms, nose])
    np.testing.assert_allclose(facing(mesh.vertices, mesh.faces), [0, 0, 1], atol=1e-9)
    # Z-up (Blender's convention): the same figure turned so that its up is +Z faces -Y.
    to_z_up = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_allclose(facing(mesh.vertices @ to_z_up.T, mesh.faces, up="z"), [0, -1, 0],
                               atol=1e-9)


def test_the_front_view_looks_at_the_head():
    # Seen from its front, the animal shows a narrow silhouette (its width, 1.2), not its
    # length (4 + head + tail) as the fixed +Z view would.
    vertices, faces = animal(0.0)
    from forcerig.render import project

    front = facing(vertices, faces)
    seen = project(vertices, "front", front=front)
    assert np.ptp(seen[:, 0]) == pytest.approx(1.2, abs=1e-9)
    assert seen[:, 2].argmax() in np.flatnonzero(vertices[:, 0] == vertices[:, 0].max())
    fixed = project(vertices, "front")
    assert np.ptp(fixed[:, 0]) > 5


def test_weight_colours_are_the_ramp_ends_at_0_and_1():
    colours = weight_colours([0.0, 1.0, 0.5, -0.2, 1.7])
    np.testing.assert_array_equal(colours[0], WEIGHT_COLOURS[0])
    np.testing.assert_array_equal(colours[1], WEIGHT_COLOURS[-1])
    np.testing.assert_array_equal(colours[2], WEIGHT_COLOURS[len(WEIGHT_COLOURS) // 2])
    np.testing.assert_array_equal(colours[3], WEIGHT_COLOURS[0])        # clipped
    np.testing.assert_array_equal(colours[4], WEIGHT_COLOURS[-1])


def test_a_weights_picture_colours_each_vertex_by_its_weight(tmp_path):
    # Two cubes side by side: the left one's vertices weigh 0, the right one's 1. Each is drawn
    # in its end colour of the ramp (times its shade: the same hue).
    left = trimesh.creation.box(extents=(1, 1, 1),
                                transform=trimesh.transformations.translation_matrix((-1, 0, 0)))
    right = trimesh.creation.box(extents=(1, 1, 1),
                                 transform=trimesh.transformations.translation_matrix((1, 0, 0)))
    mesh = trimesh.util.concatenate([left, right])
    weights = (mesh.vertices[:, 0] > 0).astype(float)
    path = tmp_path / "weights.png"
    render_rig(path, mesh.vertices, mesh.faces, views=("front",), view_size=200, front=None,
               vertex_weights=weights)
    image = _read_png(path)
    for x, end in ((60, WEIGHT_COLOURS[0]), (140, WEIGHT_COLOURS[-1])):
        pixel = image[100, x]
        shade = pixel.sum() / np.sum(end)
        assert 0.4 < shade <= 1.01
        np.testing.assert_allclose(pixel, np.array(end) * shade, atol=0.015)
    with pytest.raises(ValueError, match="vertex_weights"):
        render_rig(path, mesh.vertices, mesh.faces, vertex_weights=weights[:5])


def test_joint_labels_write_the_names(tmp_path):
    rig = chain_rig()
    plain, labelled = tmp_path / "plain.png", tmp_path / "labels.png"
    for path, labels in ((plain, False), (labelled, True)):
        render_rig(path, rig.model.input_vertices, rig.model.input_faces,
                   [(rig.skeleton, "tab:red", None)], views=("side",), view_size=480,
                   joint_labels=labels)
    a, b = _read_png(plain), _read_png(labelled)
    changed = np.abs(a - b).max(axis=2) > 0.3
    assert changed.sum() > 60                    # three names in dark type ...
    assert changed.sum() < 0.01 * changed.size   # ... and nothing else
    rows, cols = np.nonzero(changed)
    assert cols.max() < a.shape[1] - 2          # the last one ends inside the picture


def test_rig_weights_picture_and_pose_picture_from_the_cli(tmp_path, capsys):
    rig_file = tmp_path / "branch.glb"
    write_glb(branch_rig(), rig_file)
    rest, posed = tmp_path / "rest.png", tmp_path / "posed.png"
    assert main(["pose", str(rig_file), "-o", str(tmp_path / "rest.obj"), "--picture", str(rest),
                 "-q"]) == 0
    assert main(["pose", str(rig_file), "--rotate", "up_1=x:90", "-o",
                 str(tmp_path / "posed.obj"), "--picture", str(posed)]) == 0
    assert f"picture:   {posed}" in capsys.readouterr().out
    # The cylinder (radius 0.2) lies along z from -1 to 1; up_1 at z = 0.5 turned by 90 degrees
    # puts the last half unit upright, so from above (the right-hand panel) the silhouette's
    # length goes from 2 to 1.5 + 0.2 (the radius of the bent part) against a width of 0.4.

    def top_aspect(path):
        image = _read_png(path)
        panel = image[:, 2 * image.shape[1] // 3:]
        # The mesh's greys (not the dark type of the labels and titles, nor the red skeleton).
        mesh = (np.abs(panel[:, :, 0] - panel[:, :, 2]) < 0.06) & (panel.max(axis=2) < 0.97) & \
            (panel.min(axis=2) > 0.45)
        rows = np.flatnonzero(mesh.sum(axis=1) > 20)
        cols = np.flatnonzero(mesh.sum(axis=0) > 20)
        sides = sorted([np.ptp(rows), np.ptp(cols)])
        return sides[1] / sides[0]

    assert top_aspect(rest) == pytest.approx(2.0 / 0.4, rel=0.03)
    assert top_aspect(posed) == pytest.approx(1.7 / 0.4, rel=0.03)
    assert main(["pose", str(rig_file), "-o", str(tmp_path / "x.obj"), "--picture",
                 str(tmp_path / "x.jpg")]) == 2
    assert "written as .png" in capsys.readouterr().err
    assert not (tmp_path / "x.obj").exists()


def test_rig_with_weights_picture_and_view(tmp_path, capsys):
    from forcerig.data import WOLF
    from forcerig.viewer import viewer_html

    out = tmp_path / "wolf.glb"
    picture = tmp_path / "wolf.png"
    status = main(["rig", WOLF, "-o", str(out), "--picture", str(picture), "--weights",
                   "joint_18", "--view", "--no-open", "-q"])
    assert status == 0, capsys.readouterr().err
    assert (tmp_path / "wolf.html").read_text(encoding="utf-8") == viewer_html(out)
    image = _read_png(picture)
    blue = (image[:, :, 2] > 0.5) & (image[:, :, 0] < 0.35)
    assert blue.sum() > 10000                        # the grey wolf has no blue: it is coloured
    rig = read_glb(out)
    assert "joint_18" in rig.skeleton.names
    # A joint that is not there, or --weights without a picture: one line, status 2.
    for argv in (["--picture", str(tmp_path / "p.png"), "--weights", "nope"],
                 ["--weights", "joint_18"], ["--view", "--format", "json"]):
        assert main(["rig", WOLF, "-o", str(tmp_path / "w2.glb"), "-q", *argv]) == 2
        assert "forcerig: error:" in capsys.readouterr().err
    assert not (tmp_path / "w2.glb").exists() and not (tmp_path / "p.png").exists()
