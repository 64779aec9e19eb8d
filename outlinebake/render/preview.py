"""`preview`: one PNG of captioned panels per view, like the paper's Figure 5."""

from __future__ import annotations

import numpy as np

from ..core.mesh import Scene
from ..core.outline import OutlineOptions
from ..errors import InputError, MissingDependencyError
from .camera import Camera, auto_views
from .renderer import Frame, RenderOptions, Renderer

#: panel -> (caption, renderer outputs it needs)
PANELS: dict[str, tuple[str, tuple[str, ...]]] = {
    "phong": ("Phong", ("phong",)),
    "corners": ("Highlighted corners (count >= 2)", ("phong", "mask")),
    "masked_ao": ("OdSSAO: AO on the mask only", ("masked_ao",)),
    "full_ao": ("Full AO (baseline)", ("full_ao",)),
    "standalone": ("Stand-alone: the mask as AO", ("standalone",)),
    "diff": ("|masked - full| x 10, before blur", ("masked_ao_raw", "full_ao_raw", "visible")),
    "composed": ("Phong with OdSSAO", ("composed",)),
}
DEFAULT_PANELS = ("phong", "corners", "masked_ao", "full_ao", "standalone", "diff")
CAPTION = 30


def panel_outputs(panels) -> tuple[str, ...]:
    """The renderer outputs a list of panels needs (so only their passes run)."""
    out: list[str] = []
    for p in panels:
        if p not in PANELS:
            raise InputError(f"unknown panel {p!r}; known: {', '.join(PANELS)}")
        out += [o for o in PANELS[p][1] if o not in out]
    return tuple(out)


def _grey(a: np.ndarray) -> np.ndarray:
    g = (np.clip(a, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


def panel_image(name: str, img: dict[str, np.ndarray]) -> np.ndarray:
    """The RGB uint8 image of one panel from a frame's outputs."""
    if name in ("phong", "composed"):
        return img[name]
    if name == "corners":
        out = img["phong"].astype(np.float32)
        m = img["mask"]
        out[m] = out[m] * 0.45 + np.array([255.0, 140.0, 0.0]) * 0.55
        return out.astype(np.uint8)
    if name == "diff":
        d = np.abs(img["masked_ao_raw"] - img["full_ao_raw"]) * 10.0
        out = np.zeros(d.shape + (3,), np.uint8)
        out[..., 0] = (np.clip(d, 0, 1) * 255).astype(np.uint8)
        out[~img["visible"]] = (40, 40, 48)
        return out
    return _grey(img[name])


def compose_sheet(rows: list[list[tuple[str, np.ndarray]]]):
    """A PIL image: one row per view, one captioned panel per column."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise MissingDependencyError("Pillow is needed for PNG previews: pip install Pillow") \
            from exc
    h, w = rows[0][0][1].shape[:2]
    cols = max(len(r) for r in rows)
    sheet = Image.new("RGB", (cols * w, len(rows) * (h + CAPTION)), (24, 24, 28))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=18)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    for r, row in enumerate(rows):
        for c, (caption, a) in enumerate(row):
            x, y = c * w, r * (h + CAPTION)
            sheet.paste(Image.fromarray(a), (x, y + CAPTION))
            draw.text((x + 8, y + 6), caption, fill=(235, 235, 235), font=font)
    return sheet


def preview(scene: Scene, outlines: Scene | None = None, *, render: RenderOptions | None = None,
            cameras: list[Camera] | None = None, views: int = 1, panels=DEFAULT_PANELS,
            outline_options: OutlineOptions | None = None, concave=None, ctx=None):
    """Render the panels of every view; returns ``(PIL image, frames)``.

    Without ``outlines`` they are baked in memory with the AO radius as extent.
    """
    from .verify import ao_radius, bake_outlines

    render = render or RenderOptions()
    panels = tuple(panels)
    outputs = panel_outputs(panels)
    needs_outlines = any(o not in ("phong", "full_ao", "full_ao_raw", "visible")
                         for o in outputs)
    if outlines is None and needs_outlines:
        outlines = bake_outlines(scene, ao_radius(scene, render), outline_options, concave)
    cameras = cameras or auto_views(scene, views)
    frames: list[Frame] = []
    rows = []
    with Renderer(scene, outlines, render, ctx=ctx) as renderer:
        for cam in cameras:
            frame = renderer.render(cam, outputs=outputs)
            frames.append(frame)
            rows.append([(f"{cam.name}: {PANELS[p][0]}" if len(cameras) > 1 else PANELS[p][0],
                          panel_image(p, frame.images)) for p in panels])
    return compose_sheet(rows), frames
