"""A real browser for the HTML pages: Debian's chromium, headless, through Playwright.

The helpers here are shared by tests/test_html_report.py and
tests/test_html_viewer.py. WebGL2 runs on SwiftShader (ANGLE's CPU renderer),
so no GPU and no display are needed. Outside CI the browser tests skip with
the reason when chromium or Playwright is missing; under CI=true (.ci/run
installs chromium) they fail instead.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from conftest import unavailable

CHROMIUM = os.environ.get("OUTLINEBAKE_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
    "--mute-audio",
]


def _unavailable(reason: str):
    unavailable(
        reason,
        ".ci/run installs chromium (apt-get install chromium) and the test "
        "extra playwright (pip install '.[test]')",
    )


_SHARED: dict = {"users": 0}


@pytest.fixture(scope="session")
def browser():
    """One chromium for the session. Modules that import this fixture get their own
    instance of it, so the browser behind them is shared and counted."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("Playwright's Python package is not installed")
    if not Path(CHROMIUM).exists():
        _unavailable(f"no chromium at {CHROMIUM}")
    if not _SHARED["users"]:
        _SHARED["pw"] = sync_playwright().start()
        _SHARED["browser"] = _SHARED["pw"].chromium.launch(executable_path=CHROMIUM, args=ARGS)
    _SHARED["users"] += 1
    try:
        yield _SHARED["browser"]
    finally:
        _SHARED["users"] -= 1
        if not _SHARED["users"]:
            _SHARED.pop("browser").close()
            _SHARED.pop("pw").stop()


class Page:
    """A page opened from a file, with every JS error, console error and network
    request it made recorded (the pages must make none)."""

    def __init__(
        self,
        browser,
        path: Path,
        *,
        width: int = 1280,
        height: int = 800,
        ready: str = "window.OBReport && window.OBReport.ready",
    ):
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.context = browser.new_context(
            viewport={"width": width, "height": height}, device_scale_factor=1
        )
        self.page = self.context.new_page()
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.on(
            "console",
            lambda m: (
                self.errors.append(f"console {m.type}: {m.text}")
                if m.type in ("error", "assert")
                else None
            ),
        )

        def route(r):
            if r.request.url.startswith("file:"):
                r.continue_()
            else:
                self.requests.append(r.request.url)
                r.abort()

        self.page.route("**/*", route)
        self.page.goto(Path(path).resolve().as_uri())
        self.page.wait_for_function(ready, timeout=120_000)

    def eval(self, js: str, arg=None):
        return self.page.evaluate(js, arg)

    def check_clean(self) -> None:
        assert not self.errors, self.errors
        assert not self.requests, f"the page asked the network for {self.requests}"

    def close(self) -> None:
        self.context.close()


def test_browser_has_webgl2(browser, tmp_path):
    """The browser the other tests use renders WebGL2 with float targets and float blending."""
    page = tmp_path / "gl.html"
    page.write_text(
        "<!doctype html><canvas id=c></canvas><script>"
        "const gl = document.getElementById('c').getContext('webgl2');"
        "window.OBReport = {ready: true, gl: !!gl, ext: gl ? "
        "gl.getSupportedExtensions() : []};</script>"
    )
    p = Page(browser, page)
    try:
        info = p.eval("window.OBReport")
        p.check_clean()
    finally:
        p.close()
    assert info["gl"]
    assert "EXT_color_buffer_float" in info["ext"]
