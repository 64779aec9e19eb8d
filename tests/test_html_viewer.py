"""``preview --html``: OdSSAO in WebGL2, checked against the moderngl renderer.

The page counts outlines on its own (GLSL ES in outlinebake/web/viewer.js); for
a fixed camera its corner mask must agree with Renderer's on >= 99 % of the
pixels of every example scene.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pytest
from test_html_browser import Page, browser  # noqa: F401  (the fixture)

from outlinebake.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENES = sorted((ROOT / "examples" / "scenes").glob("*.glb"))
W, H = 320, 224
READY = "window.OBViewer && window.OBViewer.ready"


def _masks(scene_path: Path, tmp_path: Path, browser, **options):  # noqa: F811
    from outlinebake.cli.html_viewer import viewer_html
    from outlinebake.io.registry import read_scene
    from outlinebake.outlines import bake_outlines
    from outlinebake.render.camera import auto_views, gltf_cameras
    from outlinebake.render.context import create_context
    from outlinebake.render.renderer import Renderer, RenderOptions
    from outlinebake.render.verify import ao_radius

    scene = read_scene(scene_path)
    render = RenderOptions(width=W, height=H, **options)
    outlines = bake_outlines(scene, ao_radius(scene, render))
    cams = gltf_cameras(scene_path) or auto_views(scene, 1, aspect=W / H)
    cam = cams[0]
    ctx = create_context()  # headless EGL, as every renderer test: no context is a failure
    try:
        with Renderer(scene, outlines, render, ctx=ctx) as r:
            ref = r.render(cam, outputs=("mask",)).images["mask"]
    finally:
        ctx.release()
    page = tmp_path / f"{scene_path.stem}.html"
    page.write_text(viewer_html(scene, outlines, render, [cam]), encoding="utf-8")
    p = Page(browser, page, width=W + 40, height=H + 200, ready=READY)
    try:
        p.eval(f"OBViewer.setSize({W}, {H})")
        p.eval("OBViewer.useCamera(0)")
        raw = base64.b64decode(p.eval("OBViewer.readMask()"))
        p.check_clean()
    finally:
        p.close()
    web = np.frombuffer(raw, np.uint8).reshape(H, W).astype(bool)
    return ref, web


@pytest.mark.parametrize("scene_path", SCENES, ids=[s.stem for s in SCENES])
def test_browser_mask_agrees_with_renderer(scene_path, tmp_path, browser):  # noqa: F811
    ref, web = _masks(scene_path, tmp_path, browser)
    agree = float((ref == web).mean())
    union = (ref | web).sum()
    iou = float((ref & web).sum() / union) if union else 1.0
    print(
        f"\n{scene_path.stem}: {agree * 100:.2f} % of pixels agree, mask IoU {iou:.3f}, "
        f"masked {ref.mean() * 100:.1f} % (renderer) / {web.mean() * 100:.1f} % (browser)"
    )
    assert ref.any(), "the reference mask is empty: the comparison would say nothing"
    assert agree >= 0.99


def test_browser_zpass_counting_agrees_too(tmp_path, browser):  # noqa: F811
    """The paper's z-pass counting, from a camera outside every outline."""
    ref, web = _masks(
        ROOT / "examples" / "scenes" / "desert_city.glb", tmp_path, browser, counting="zpass"
    )
    assert ref.any()
    assert float((ref == web).mean()) >= 0.99


@pytest.fixture(scope="module")
def temple_page(tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer") / "temple.html"
    rc = main(
        [
            "preview",
            str(ROOT / "examples" / "scenes" / "temple.glb"),
            "--html",
            "-o",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    return out


def test_viewer_page_is_self_contained(temple_page):
    html = temple_page.read_text("utf-8")
    assert "default-src 'none'" in html
    assert "<script src" not in html and "<link" not in html


def test_every_panel_renders_without_errors(temple_page, browser):  # noqa: F811
    p = Page(browser, temple_page, width=640, height=520, ready=READY)
    try:
        panels = p.eval(
            "Object.keys(OBViewer.state) && Array.from("
            "document.querySelectorAll('#ob-panels button')).map(b => b.dataset.panel)"
        )
        assert {"phong", "corners", "masked_ao", "full_ao", "diff", "composed"} <= set(panels)
        seen = {}
        for name in panels:
            p.eval(f"OBViewer.setPanel('{name}')")
            p.page.wait_for_timeout(50)
            seen[name] = p.page.locator("#ob-canvas").screenshot()
        p.page.keyboard.press("o")  # the outlines, transparent, over the image
        p.page.wait_for_timeout(50)
        assert p.eval("OBViewer.state.outlines")
        # the camera is free: a drag moves it
        before = p.eval("OBViewer.orbit.yaw")
        box = p.page.locator("#ob-canvas").bounding_box()
        x, y = box["x"] + box["width"] * 0.8, box["y"] + box["height"] * 0.85
        p.page.mouse.move(x, y)
        p.page.mouse.down()
        p.page.mouse.move(x - 60, y - 20)
        p.page.mouse.up()
        assert p.eval("OBViewer.orbit.yaw") != before
        p.check_clean()
    finally:
        p.close()
    assert seen["masked_ao"] != seen["full_ao"] != seen["phong"]


def test_preview_html_refuses_a_png_name(tmp_path, capsys):
    rc = main(
        [
            "preview",
            str(ROOT / "examples" / "scenes" / "temple.glb"),
            "--html",
            "-o",
            str(tmp_path / "x.png"),
        ]
    )
    assert rc == 2
    assert "*.html" in capsys.readouterr().err


def test_browser_draws_baked_self_occlusion_and_mirrored_outlines(tmp_path, browser):  # noqa: F811
    """A wrapped curtain carries its baked self-occlusion (``<mesh>_ao``), which the page
    draws as the renderer does (a decal adding 2 where it is below self-ao-below), not
    as one more outline volume; a mirrored box's outward outline stays outward (the page
    once counted it as an inward part: +1 everywhere)."""
    pytest.importorskip("embreex")
    from test_self_ao import curtain

    from outlinebake.core.bakeao import is_baked_ao
    from outlinebake.core.mesh import Node, Scene
    from outlinebake.io import write_scene
    from outlinebake.outlines import bake_outlines
    from outlinebake.render.scenes import box_mesh

    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = (-1.5, 0.5, 1.0)
    scene = Scene(
        (curtain(), box_mesh("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))),
        (Node("/curtain", np.eye(4), 0), Node("/box", mirror, 1)),
    )
    path = tmp_path / "curtain.glb"
    write_scene(path, scene)
    assert any(is_baked_ao(m) for m in bake_outlines(scene, 0.5).meshes)
    ref, web = _masks(path, tmp_path, browser, radius=0.5)
    assert ref.any() and not ref.all()
    assert float((ref == web).mean()) >= 0.99
