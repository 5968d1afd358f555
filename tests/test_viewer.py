"""The rig viewer page: self-contained HTML, and in a real browser (Debian's chromium, driven
headless by Playwright) it loads cleanly, draws, shows a joint's weights when it is clicked and
bends the skin when a slider moves. The browser tests skip where no chromium is installed."""

from __future__ import annotations

import base64
import io
import os
import re
import shutil

import numpy as np
import pytest

from forcerig.core.errors import InputError, OptionError
from forcerig.export.gltf import pack_glb, parse_glb, read_glb, write_glb
from forcerig.motion.posing import axis_angle_matrix, pose
from forcerig.render import WEIGHT_COLOURS
from forcerig.viewer import THREE_VERSION, viewer_html, write_viewer
from test_posing import branch_rig

#: Where Debian installs chromium; CHROMIUM overrides.
CHROMIUM = os.environ.get("CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
#: Headless chromium without a GPU: WebGL by ANGLE on SwiftShader (software Vulkan).
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run",
                 "--disable-quic", "--use-gl=angle", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader"]
VIEWPORT = {"width": 900, "height": 600}


@pytest.fixture(scope="module")
def rig_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("viewer") / "branch.glb"
    write_glb(branch_rig(), path)
    return path


@pytest.fixture(scope="module")
def page_file(rig_file):
    return write_viewer(rig_file, rig_file.with_suffix(".html"))


# ---------------------------------------------------------------------------------------------
# The page as a file


def test_page_holds_the_rig_and_three_and_loads_nothing_from_outside(rig_file, page_file):
    text = open(page_file, encoding="utf-8").read()
    blob = re.search(r'<script type="application/octet-stream" id="forcerig-glb">([^<]*)</script>',
                     text).group(1)
    assert base64.b64decode(blob) == rig_file.read_bytes()
    assert f"three.js {THREE_VERSION}" in text
    # No element names another file or address: every script is inline.
    assert not re.search(r"<script[^>]*\bsrc=", text)
    assert not re.search(r"<link[^>]*href=\"(?!data:)", text)
    assert "FORCERIG_THREE" in text and "forcerigViewer" in text
    # The same rig gives the same page.
    assert viewer_html(rig_file) == text


def test_write_viewer_refuses_bad_outputs_and_inputs(rig_file, tmp_path):
    with pytest.raises(OptionError, match="html"):
        write_viewer(rig_file, tmp_path / "page.png")
    with pytest.raises(OptionError, match="does not exist"):
        write_viewer(rig_file, tmp_path / "missing" / "page.html")
    with pytest.raises(InputError, match="no such file"):
        write_viewer(tmp_path / "nothing.glb", tmp_path / "page.html")
    not_a_rig = tmp_path / "text.glb"
    not_a_rig.write_bytes(b"this is not a glTF file at all")
    with pytest.raises(InputError):
        write_viewer(not_a_rig, tmp_path / "page.html")
    assert not (tmp_path / "page.html").exists()
    # By default the page goes beside the rig.
    copy = tmp_path / "copy.glb"
    copy.write_bytes(rig_file.read_bytes())
    assert write_viewer(copy) == str(tmp_path / "copy.html")


def test_cli_view_writes_the_page_without_opening_it(rig_file, tmp_path, capsys):
    from forcerig.cli import main

    out = tmp_path / "view.html"
    assert main(["view", str(rig_file), "-o", str(out), "--no-open"]) == 0
    assert out.read_text(encoding="utf-8") == viewer_html(rig_file)
    assert str(out) in capsys.readouterr().out
    assert main(["view", str(tmp_path / "none.glb"), "--no-open"]) == 2
    assert "none.glb" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# In the browser


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no chromium at {CHROMIUM} (Debian: apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


@pytest.fixture()
def viewer(browser, page_file):
    page = browser.new_page(viewport=VIEWPORT)
    problems, requests = [], []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    url = "file://" + os.path.abspath(page_file)
    page.goto(url)
    page.wait_for_function("window.forcerigViewer && (forcerigViewer.ready || forcerigViewer.error)",
                           timeout=30000)
    assert page.evaluate("forcerigViewer.error") is None
    yield page, problems, _outside(requests, url)
    page.close()


def _outside(requests, url):
    """Requests for anything but the page itself and what the page made in memory."""
    return [r for r in requests if r != url and not r.startswith(("blob:", "data:"))]


def _canvas_pixels(page):
    from PIL import Image

    png = page.locator("canvas").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def test_page_loads_without_errors_or_requests_and_draws_the_rig(viewer):
    page, problems, requests = viewer
    page.wait_for_timeout(300)
    pixels = _canvas_pixels(page)
    assert problems == []
    assert requests == []                                  # nothing fetched, not even a favicon
    background = pixels[5, 5]
    differs = np.abs(pixels - background).sum(axis=2) > 30
    assert differs.mean() > 0.01                           # the mesh covers part of the canvas
    red = (pixels[:, :, 0] > 150) & (pixels[:, :, 1] < 90) & (pixels[:, :, 2] < 90)
    assert red.sum() > 20                                  # the skeleton's red joints and bones
    assert page.evaluate("forcerigViewer.jointCount") == 5
    summary = page.locator("#summary").inner_text()
    assert "joints\t5" in summary and "bones\t4" in summary
    assert f"vertices\t{page.evaluate('forcerigViewer.vertexCount')}" in summary


def test_clicking_a_joint_colours_the_mesh_by_its_weights(viewer, rig_file):
    page, problems, _ = viewer
    page.evaluate("forcerigViewer.setPlaying(false); forcerigViewer.setAnimationTime(0)")
    assert page.evaluate("forcerigViewer.meshColours()") is None
    before = _canvas_pixels(page)
    joint = 4                                              # up_2, the top of the cylinder
    where = page.evaluate(f"forcerigViewer.jointScreenPosition({joint})")
    page.mouse.move(where["x"], where["y"])
    assert page.locator("#tip").inner_text() == "up_2"     # its name on hover
    page.mouse.click(where["x"], where["y"])
    assert page.evaluate("forcerigViewer.selected()") == [joint]
    colours = np.array(page.evaluate("forcerigViewer.meshColours()")).reshape(-1, 3)
    weights = np.array(page.evaluate(f"forcerigViewer.jointWeights({joint})"))
    # The weights the page reads are the file's, and the colours are the ramp's ends at 0 and 1.
    rig = read_glb(rig_file)
    dense = rig.binding.dense(rig.skeleton.n_joints)[:, joint]
    np.testing.assert_allclose(weights, dense, atol=1e-6)
    assert (weights == 0).any() and (weights == 1).any()
    np.testing.assert_allclose(colours[weights == 0], np.broadcast_to(
        _srgb_to_linear(WEIGHT_COLOURS[0]), colours[weights == 0].shape), atol=1e-5)
    np.testing.assert_allclose(colours[weights == 1], np.broadcast_to(
        _srgb_to_linear(WEIGHT_COLOURS[-1]), colours[weights == 1].shape), atol=1e-5)
    page.wait_for_timeout(100)
    after = _canvas_pixels(page)
    assert (np.abs(after - before).sum(axis=2) > 30).sum() > 200    # the picture changed
    # Another joint, other colours; the background clears them.
    page.evaluate("forcerigViewer.selectJoint(1)")
    other = np.array(page.evaluate("forcerigViewer.meshColours()")).reshape(-1, 3)
    assert np.abs(other - colours).max() > 0.5
    page.evaluate("forcerigViewer.selectJoint(-1)")
    assert page.evaluate("forcerigViewer.meshColours()") is None
    assert problems == []


def test_a_slider_bends_the_skin_as_linear_blend_skinning_does(viewer, rig_file):
    page, problems, _ = viewer
    page.evaluate("forcerigViewer.setPlaying(false); forcerigViewer.setAnimationTime(0)")
    n = page.evaluate("forcerigViewer.vertexCount")
    rest = np.array(page.evaluate("forcerigViewer.skinnedPositions()")).reshape(n, 3)
    rig = read_glb(rig_file)
    np.testing.assert_allclose(rest, rig.model.input_vertices, atol=1e-5)   # the bind pose
    joint = 2                                              # up_1: bends the upper half
    page.evaluate(f"forcerigViewer.selectJoint({joint})")
    slider = page.locator("#sliders input[type=range]")
    assert slider.count() == 1
    before = _canvas_pixels(page)
    slider.fill("40")
    assert page.locator("#sliders .joint").inner_text().count("40") == 1
    bent = np.array(page.evaluate("forcerigViewer.skinnedPositions()")).reshape(n, 3)
    moved = np.linalg.norm(bent - rest, axis=1)
    assert moved.max() > 0.2
    # The same bend by forcerig's own skinning (posing.pose) puts every vertex in the same place.
    axis = page.evaluate(f"forcerigViewer.bendAxis({joint})")
    expected = pose(rig, {joint: axis_angle_matrix(axis, 40.0)})
    np.testing.assert_allclose(bent, expected, atol=1e-4)
    # Below the bent joint nothing moves.
    below = rig.model.input_vertices[:, 2] < -0.01
    assert moved[below].max() < 1e-5
    page.wait_for_timeout(100)
    after = _canvas_pixels(page)
    assert (np.abs(after - before).sum(axis=2) > 30).sum() > 200
    assert problems == []


def test_play_and_pause(viewer):
    page, problems, _ = viewer
    first = page.evaluate("forcerigViewer.animationTime()")
    page.wait_for_timeout(400)
    second = page.evaluate("forcerigViewer.animationTime()")
    assert second > first                                  # playing from the start
    page.locator("#play").click()
    assert page.locator("#play").inner_text() == "Play"
    paused = page.evaluate("forcerigViewer.animationTime()")
    page.wait_for_timeout(300)
    assert page.evaluate("forcerigViewer.animationTime()") == paused
    page.keyboard.press(" ")                               # the space bar plays again
    assert page.evaluate("forcerigViewer.playing()") is True
    assert problems == []


@pytest.mark.parametrize("make", ["textured_rig", "coloured_rig", "wide_rig", "single_joint_rig",
                                  "long_chain_rig"])
def test_other_rigs_load_and_keep_their_looks(browser, tmp_path, make):
    """A texture, vertex colours, six joints per vertex, one joint (no bone, no animation),
    300 joints."""
    import test_export

    path = tmp_path / f"{make}.glb"
    write_glb(getattr(test_export, make)(), path)
    page = browser.new_page(viewport=VIEWPORT)
    problems, requests = [], []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    url = "file://" + os.path.abspath(write_viewer(path))
    page.goto(url)
    page.wait_for_function("window.forcerigViewer && (forcerigViewer.ready || forcerigViewer.error)",
                           timeout=30000)
    assert page.evaluate("forcerigViewer.error") is None
    page.evaluate("forcerigViewer.setPlaying(false); forcerigViewer.setAnimationTime(0)")
    page.wait_for_timeout(100)
    first = _canvas_pixels(page)
    joint = min(1, page.evaluate("forcerigViewer.jointCount") - 1)
    page.evaluate(f"forcerigViewer.selectJoint({joint})")
    assert page.evaluate("forcerigViewer.meshColours()") is not None
    page.evaluate("forcerigViewer.selectJoint(-1)")
    page.wait_for_timeout(100)
    # Back to the texture, the vertex colours or the plain material, exactly as before.
    assert np.array_equal(_canvas_pixels(page), first)
    assert problems == [] and _outside(requests, url) == []
    page.close()


def test_the_summary_says_when_three_skins_with_fewer_joints_than_the_file(tmp_path):
    from forcerig.viewer import summary
    from test_export import wide_rig

    path = tmp_path / "wide.glb"
    write_glb(wide_rig(), path)
    info = summary(read_glb(path))
    assert info["joints_per_vertex"] == 6 and "first four" in info["note"]
    assert summary(read_glb(path)) == info                  # the same file, the same summary
    assert summary(read_glb(write_glb(branch_rig(), tmp_path / "b.glb") or tmp_path / "b.glb"))[
        "note"] is None


def test_no_browser_is_tried_without_a_display(monkeypatch, tmp_path):
    import webbrowser

    from forcerig import viewer

    tried = []
    monkeypatch.setattr(webbrowser, "open", lambda url: tried.append(url) or True)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert viewer.open_in_browser(tmp_path / "page.html") is False and tried == []
    monkeypatch.setenv("DISPLAY", ":0")
    assert viewer.open_in_browser(tmp_path / "page.html") is True
    assert tried == [(tmp_path / "page.html").resolve().as_uri()]


def _repack(glb: bytes, edit) -> bytes:
    """The glTF binary with its JSON changed by ``edit(gltf)``."""
    gltf, blob = parse_glb(glb, "rig")
    edit(gltf)
    return pack_glb(gltf, blob)


def _page_glb(text):
    return base64.b64decode(re.search(
        r'<script type="application/octet-stream" id="forcerig-glb">([^<]*)</script>', text).group(1))


def _page_summary(text):
    import json

    return json.loads(re.search(r'<script type="application/json" id="forcerig-summary">([^<]*)'
                                r'</script>', text).group(1))


def test_files_beside_the_rig_go_inside_the_page_and_missing_textures_turn_grey(rig_file, tmp_path):
    from PIL import Image

    Image.new("RGB", (2, 2), (255, 0, 0)).save(tmp_path / "skin tex.png")
    glb = _repack(rig_file.read_bytes(), lambda g: g.update(
        images=[{"uri": "skin%20tex.png"}, {"uri": "gone.jpg"}]))
    path = tmp_path / "external.glb"
    path.write_bytes(glb)
    text = viewer_html(path)
    inside, inside_blob = parse_glb(_page_glb(text), "page")
    images = inside["images"]
    assert images[0]["uri"] == "data:image/png;base64," + base64.b64encode(
        (tmp_path / "skin tex.png").read_bytes()).decode()
    assert images[1]["uri"].startswith("data:image/png;base64,")
    assert inside_blob == parse_glb(glb, "external")[1]   # same BIN
    assert "gone.jpg" in _page_summary(text)["note"]
    # A buffer that is not there cannot be drawn: one clear error.
    lost = tmp_path / "lost.glb"
    lost.write_bytes(_repack(rig_file.read_bytes(), lambda g: g["buffers"].append(
        {"uri": "more.bin", "byteLength": 4})))
    with pytest.raises(InputError, match="more.bin"):
        write_viewer(lost, tmp_path / "lost.html")
    assert not (tmp_path / "lost.html").exists()


def test_a_skin_forcerig_cannot_read_still_gets_a_page(rig_file, tmp_path):
    def two_trees(gltf):
        gltf["nodes"][0]["children"] = [1]        # joint 2 (up_1) and its child: a second tree
        gltf["scenes"][0]["nodes"].append(2)

    path = tmp_path / "two.glb"
    path.write_bytes(_repack(rig_file.read_bytes(), two_trees))
    with pytest.raises(InputError, match="2 trees"):
        read_glb(path)
    info = _page_summary(viewer_html(path))
    assert "cannot read this file as one rig" in info["note"] and "2 trees" in info["note"]
    assert (info["joints"], info["bones"]) == (5, 3)
    assert info["vertices"] == len(read_glb(rig_file).model.input_vertices)
    # Not a skinned glTF at all: the reader's error stands.
    plain = tmp_path / "plain.glb"
    plain.write_bytes(_repack(rig_file.read_bytes(), lambda g: [n.pop("skin", None)
                                                                 for n in g["nodes"]]))
    with pytest.raises(InputError):
        viewer_html(plain)
