"""Screenshot of the viewer page for the README: docs/viewer.png.

Rigs the bundled wolf, writes its page, opens it in headless chromium (Debian's, by Playwright),
selects a foreleg joint, bends it with its slider, and saves the picture.

    python tools/viewer/screenshot.py [docs/viewer.png]
"""

from __future__ import annotations

import os
import sys
import tempfile

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
        "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def main(out: str = "docs/viewer.png", joint: str = "joint_18", degrees: int = -35) -> None:
    from playwright.sync_api import sync_playwright

    from forcerig.data import WOLF
    from forcerig.export import write
    from forcerig.pipeline import rig
    from forcerig.viewer import write_viewer

    with tempfile.TemporaryDirectory() as folder:
        glb = os.path.join(folder, "wolf.glb")
        write(rig(WOLF), glb)
        page_file = write_viewer(glb, os.path.join(folder, "wolf.html"))
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            page = browser.new_page(viewport={"width": 960, "height": 600})
            page.goto("file://" + page_file)
            page.wait_for_function("window.forcerigViewer && forcerigViewer.ready")
            page.evaluate("forcerigViewer.setPlaying(false); forcerigViewer.setAnimationTime(0)")
            index = page.evaluate(f"forcerigViewer.jointNames.indexOf({joint!r})")
            where = page.evaluate(f"forcerigViewer.jointScreenPosition({index})")
            page.mouse.click(where["x"], where["y"])
            page.locator("#sliders input[type=range]").first.fill(str(degrees))
            page.mouse.move(where["x"], where["y"])
            page.wait_for_timeout(300)
            page.screenshot(path=out)
            browser.close()
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
