"""``check --format html``: a self-contained page, and what a real browser makes of it."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import asset
from test_html_browser import Page, browser  # noqa: F401  (the fixture)

from outlinebake.cli import main
from outlinebake.cli.html_report import mesh_geometry, render_html
from outlinebake.core.check import CheckOptions, check_mesh
from outlinebake.core.mesh import Mesh
from outlinebake.render.scenes import box_mesh

ROOT = Path(__file__).resolve().parents[1]


def _data(html: str) -> dict:
    m = re.search(r'<script type="application/json" id="ob-data">(.*?)</script>', html, re.S)
    return json.loads(m.group(1))


def _floats(s: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), "<f4")


def _box(flip_one: bool = False, hole: bool = False) -> Mesh:
    unit = box_mesh("box", [0, 0, 0], [1, 1, 1])
    f = unit.faces.copy()
    if flip_one:
        f[0] = f[0][::-1]
    if hole:
        f = f[1:]
    return Mesh("box", unit.vertices, f)


@pytest.fixture(scope="module")
def broken_report(tmp_path_factory):
    """The report of a few broken real assets and the bundled examples."""
    out = tmp_path_factory.mktemp("html") / "report.html"
    inputs = [
        str(asset("d_assimp_sphere_with_hole")),
        str(asset("d_trimesh_joined_tetrahedra")),
        str(asset("d_trimesh_soup")),
        str(ROOT / "examples" / "assets"),
    ]
    rc = main(["check", "--quiet", "--format", "html", "-o", str(out), *inputs])
    assert rc == 1
    return out


WEB = ROOT / "outlinebake" / "web"


@pytest.mark.parametrize("js", sorted(WEB.glob("*.js")), ids=lambda p: p.name)
def test_web_scripts_lint(js):
    """The pages' own JavaScript: strict mode, no network, nothing evaluated from
    strings, nothing that would end the inline <script> early; valid syntax
    (``node --check``, where node is installed)."""
    import shutil
    import subprocess

    text = js.read_text("utf-8")
    assert '"use strict";' in text
    assert not re.search(r"https?://|fetch\(|XMLHttpRequest|WebSocket|importScripts", text)
    assert not re.search(r"\beval\(|new Function\(", text)
    assert "</script" not in text.lower()
    node = shutil.which("node")
    if node:
        res = subprocess.run([node, "--check", str(js)], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


def test_finding_geometry_is_all_of_it():
    """Every open edge is a segment (the report keeps only 5 example locations)."""
    mesh = _box(hole=True)
    rep = check_mesh(mesh, CheckOptions(max_locations=1))
    g = mesh_geometry(mesh, rep, np.eye(4))
    assert g.shapes["OB001"].lines.shape == (3, 2, 3)
    flipped = _box(flip_one=True)
    rep = check_mesh(flipped, CheckOptions())
    assert {f.code for f in rep.findings} >= {"OB004"}
    g = mesh_geometry(flipped, rep, np.eye(4))
    assert list(g.shapes["OB004"].faces) == [0]  # the one face wound against the rest
    assert len(g.shapes["OB004"].lines) == 3


def test_page_is_self_contained(broken_report):
    html = broken_report.read_text("utf-8")
    assert html.startswith("<!doctype html>")
    # nothing is fetched: no src/href attributes to other files, no URLs in the code
    assert not re.search(r"""\b(src|href)\s*=\s*["'](?!data:|#)""", html)
    assert "default-src 'none'" in html
    assert "{{" not in html.split('id="ob-data"')[0]
    data = _data(html)
    paths = [f["path"] for f in data["files"]]
    assert any(p.endswith("sphereWithHole.stl") for p in paths)
    sphere = next(f for f in data["files"] if f["path"].endswith("sphereWithHole.stl"))
    codes = {x["code"]: x for m in sphere["meshes"] for x in m["findings"]}
    assert codes["OB001"]["lines"][1] == 2 * 9  # all 9 open edges, two points each
    assert codes["OB003"]["points"][1] == 2  # both bow-tie vertices
    pos = _floats(data["buffers"]["positions"])
    assert len(pos) % 3 == 0 and np.isfinite(pos).all()


def test_html_without_geometry_still_lists():
    from outlinebake.core.check import FileReport

    html = render_html([FileReport("x.obj", error="no such file")])
    assert _data(html)["files"][0]["error"] == "no such file"


def test_report_in_browser(browser, broken_report, tmp_path):  # noqa: F811
    p = Page(browser, broken_report)
    try:
        info = p.eval(
            "({gl: OBReport.gl, n: OBReport.findings, "
            "items: document.querySelectorAll('li.finding').length, "
            "files: document.querySelectorAll('details.file').length})"
        )
        assert info["gl"], "no WebGL2 in the test browser"
        assert info["n"] == info["items"] >= 6
        assert info["files"] == 6
        # clicking a finding frames it: the camera moves to its box and it is selected
        before = p.eval("OBReport.orbit.target.slice()")
        p.page.click("li.finding[data-id='1']")
        p.page.wait_for_timeout(100)
        after = p.eval(
            "({t: OBReport.orbit.target.slice(), f: OBReport.state.finding, "
            "sel: document.querySelector('li.finding.selected').dataset.id})"
        )
        assert after["f"] == 1 and after["sel"] == "1"
        assert after["t"] != before
        # the canvas shows something besides the background
        p.page.mouse.move(900, 400)
        p.page.mouse.down()
        p.page.mouse.move(950, 420)
        p.page.mouse.up()
        p.page.mouse.wheel(0, -200)
        p.page.wait_for_timeout(100)
        shot = p.page.locator("#ob-canvas").screenshot()
        from io import BytesIO

        from PIL import Image

        img = np.asarray(Image.open(BytesIO(shot)).convert("RGB")).astype(int)
        assert (np.abs(img - img[0, 0]).sum(axis=2) > 30).mean() > 0.01
        p.check_clean()
    finally:
        p.close()


def test_sponza_report_stays_interactive(browser, tmp_path):  # noqa: F811
    """381 OBJ parts, 262k triangles: the page loads and draws; the frame time is printed
    (and in docs/viewer.md), not asserted."""
    sponza = asset("a_sponza_crytek_split")
    out = tmp_path / "sponza.html"
    rc = main(["check", "--quiet", "--exit-zero", "--format", "html", "-o", str(out), str(sponza)])
    assert rc == 0
    p = Page(browser, out)
    try:
        assert p.eval("OBReport.triangles") > 250_000
        # a simplified copy is drawn while the camera moves
        assert 0 < p.eval("OBReport.proxyTriangles") < 0.3 * p.eval("OBReport.triangles")
        t = p.eval("OBReport.frameTime(10)")
        m = p.eval("OBReport.frameTime(10, true)")
        p.check_clean()
    finally:
        p.close()
    print(
        f"\nSponza report ({out.stat().st_size / 1e6:.1f} MB): median frame {t['median']:.1f} ms "
        f"(min {t['min']:.1f}), moving (proxy) {m['median']:.1f} ms (min {m['min']:.1f})"
    )


def test_bake_report_html(browser, tmp_path):  # noqa: F811
    """``bake --report-html``: the check's page of the sources, with what bake did."""
    out = tmp_path / "bake.html"
    rc = main(
        [
            "bake",
            "--quiet",
            str(ROOT / "examples" / "assets"),
            "-o",
            str(tmp_path / "o"),
            "--report-html",
            str(out),
        ]
    )
    assert rc == 0
    data = _data(out.read_text("utf-8"))
    assert all(f["note"].startswith("bake: built") for f in data["files"])
    p = Page(browser, out)
    try:
        assert p.eval("document.querySelectorAll('details.file .note').length") == len(
            data["files"]
        )
        p.check_clean()
    finally:
        p.close()
