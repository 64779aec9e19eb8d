"""Screenshots for docs/viewer.md, taken by the headless chromium the tests use.

    python tools/html_screenshots.py            # writes docs/img/viewer-*.png, report-*.png

Needs chromium (apt-get install chromium) and Playwright (pip install playwright);
reads the real assets in ../shared/assets when they are there. Also prints the
frame times it measured (SwiftShader, this machine's CPU).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT.parent / "shared" / "assets"
IMG = ROOT / "docs" / "img"
sys.path.insert(0, str(ROOT / "tests"))

from test_html_browser import ARGS, CHROMIUM  # noqa: E402


def run(*args: str, cwd: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "outlinebake", *args],
        cwd=cwd,
        check=False,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )


def shrink(path: Path) -> None:
    from PIL import Image

    img = Image.open(path).convert("RGB")
    img.save(path, optimize=True)


def main() -> int:
    from playwright.sync_api import sync_playwright

    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        broken = tmp / "broken"
        broken.mkdir()
        for rel in (
            "d_assimp_sphere_with_hole/sphereWithHole.stl",
            "d_trimesh_joined_tetrahedra/joined_tetrahedra.obj",
            "d_trimesh_soup/soup.stl",
        ):
            if (ASSETS / rel).exists():
                shutil.copy(ASSETS / rel, broken)
        shutil.copy(ROOT / "examples" / "assets" / "rooms" / "hall.obj", broken)
        run(
            "check",
            "--quiet",
            "--format",
            "html",
            "-o",
            str(tmp / "broken.html"),
            "broken",
            cwd=tmp,
        )
        sponza = ASSETS / "a_sponza_crytek_split"
        if sponza.exists():
            run(
                "check",
                "--quiet",
                "--exit-zero",
                "--format",
                "html",
                "-o",
                str(tmp / "sponza.html"),
                str(sponza),
                cwd=tmp,
            )
        run(
            "preview",
            str(ROOT / "examples" / "scenes" / "temple.glb"),
            "--html",
            "-o",
            str(tmp / "temple.html"),
            "--quiet",
            cwd=tmp,
        )

        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = b.new_page(viewport={"width": 1200, "height": 700}, device_scale_factor=1)
            errors: list[str] = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))

            page.goto((tmp / "broken.html").as_uri())
            page.wait_for_function("window.OBReport && OBReport.ready")
            page.click("li.finding >> text=open-boundary-edge")
            page.wait_for_timeout(300)
            page.screenshot(path=IMG / "report-finding.png")
            if (tmp / "sponza.html").exists():
                page.goto((tmp / "sponza.html").as_uri())
                page.wait_for_function("window.OBReport && OBReport.ready")
                page.evaluate(
                    "OBReport.orbit.yaw = 1.57; OBReport.orbit.pitch = 0.12; "
                    "OBReport.orbit.distance *= 0.3; OBReport.orbit.onChange()"
                )
                page.wait_for_timeout(500)
                page.screenshot(path=IMG / "report-sponza.png")
                t = page.evaluate("OBReport.frameTime(20)")
                print(
                    f"Sponza report: median {t['median']:.0f} ms, min {t['min']:.0f} ms "
                    f"({page.evaluate('OBReport.renderer')})"
                )
            page.goto((tmp / "temple.html").as_uri())
            page.wait_for_function("window.OBViewer && OBViewer.ready")
            page.evaluate(
                "OBViewer.useCamera(-1); OBViewer.orbit.yaw = 0.6; "
                "OBViewer.orbit.pitch = 0.5; OBViewer.orbit.distance *= 0.75; "
                "OBViewer.orbit.onChange()"
            )
            for panel in ("corners", "masked_ao", "composed"):
                page.evaluate(f"OBViewer.setPanel('{panel}')")
                page.wait_for_timeout(300)
                page.screenshot(path=IMG / f"viewer-{panel.replace('_', '-')}.png")
            page.evaluate("OBViewer.setPanel('phong')")
            page.keyboard.press("o")
            page.wait_for_timeout(300)
            page.screenshot(path=IMG / "viewer-outlines.png")
            for panel in ("composed", "corners"):
                t = page.evaluate(f"OBViewer.frameTime(5, '{panel}')")
                size = page.evaluate(
                    "[document.getElementById('ob-canvas').width, "
                    "document.getElementById('ob-canvas').height]"
                )
                print(
                    f"viewer, temple, {panel} at {size[0]}x{size[1]}: median {t['median']:.0f} ms"
                )
            b.close()
        for f in IMG.glob("*.png"):
            if f.name.startswith(("viewer-", "report-")):
                shrink(f)
        if errors:
            print("errors in the pages:", errors)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
