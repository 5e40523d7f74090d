"""Open a replay HTML file in a real headless Chromium (Playwright, WebGL through SwiftShader)
with every request other than `file:` refused, and drive its playback bar.

    with open_replay(path) as page:     # pytest.skip with the reason where the browser is missing
        page.show_time(1.5)             # pause and jump to t = 1.5 s
        image = page.canvas_image()     # (H, W, 3) uint8 of the 3-D view

Chromium is Debian's (`CHROMIUM`, `apt-get install chromium`), not Playwright's download.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = os.environ.get("TASKSPACE_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--disable-gpu-sandbox"]
VIEWPORT = {"width": 800, "height": 560}


def browser_missing() -> str | None:
    """Why the browser test cannot run here (None when it can)."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the Python package playwright is not installed (make browser installs it)"
    if not (Path(CHROMIUM).is_file() or shutil.which(CHROMIUM)):
        return f"no Chromium at {CHROMIUM} (make browser installs Debian's chromium)"
    return None


class ReplayPage:
    """A replay open in the browser. refused: the URLs of the requests that were refused."""

    def __init__(self, page, refused: list[str], console: list[str]):
        self.page = page
        self.refused = refused
        self.console = console

    def hide_notices(self) -> None:
        """Hide viser's notifications (e.g. 'Software WebGL rendering detected') from the screenshots."""
        self.page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")

    def pause(self) -> None:
        """Press the playback bar's pause button (it shows the play icon once paused)."""
        # force: the bar re-renders every frame while playing, so Playwright's "stable" wait may never end
        self.page.locator("button:has(svg.tabler-icon-player-pause-filled)").first.click(force=True)
        self.page.wait_for_selector("button:has(svg.tabler-icon-player-play-filled)")

    def show_time(self, t: float, settle_ms: int = 1200) -> None:
        """Pause the playback and jump to t seconds (the time field of the playback bar)."""
        if self.page.locator("button:has(svg.tabler-icon-player-pause-filled)").count():
            self.pause()
        self.page.locator("input:not([readonly])").first.fill(f"{t:g}", force=True)
        self.page.wait_for_timeout(settle_ms)

    def canvas_image(self) -> np.ndarray:
        from PIL import Image

        box = self.page.locator("canvas").first.bounding_box()
        png = self.page.screenshot(clip=box)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def screenshot(self, path: Path) -> None:
        self.page.screenshot(path=str(path))


@contextlib.contextmanager
def open_replay(path: Path, timeout_ms: int = 90000):
    """The replay open in headless Chromium, its canvas shown (see the module docstring)."""
    reason = browser_missing()
    if reason:
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    refused: list[str] = []
    console: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport=VIEWPORT)

            def route(request_route):
                url = request_route.request.url
                if url.startswith("file:"):
                    request_route.continue_()
                else:
                    refused.append(url)
                    request_route.abort()

            page.route("**/*", route)
            page.on("console", lambda m: console.append(m.text))
            page.goto(Path(path).resolve().as_uri())
            page.wait_for_selector("canvas", state="visible", timeout=timeout_ms)
            page.wait_for_function("() => !document.querySelector('.mantine-Progress-root')", timeout=timeout_ms)
            replay = ReplayPage(page, refused, console)
            page.wait_for_timeout(1500)
            replay.hide_notices()
            yield replay
        finally:
            browser.close()
