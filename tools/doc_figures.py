"""Regenerate the figures of the documentation: python tools/doc_figures.py regenerates docs/img/.

Our own versions of the paper's figures (Park & Baek 2021), rendered by the
library itself: the procedural scenes of ``outlinebake.render.scenes``, the
outlines baked in memory by ``outlinebake.outlines.preview`` (with the AO
radius as the extent), headless OpenGL through EGL (a GPU, or Mesa llvmpipe on
the CPU). Every panel is 480x320; the files stay well under 300 KB.

- ``figure5-boxes.png``: boxes on a floor: Phong, highlighted corners, masked
  AO, full AO (the paper's Figure 5);
- ``counting-zpass-zfail.png``: the eye lower than the extent above the floor,
  zpass against zfail counting (ours);
- ``l-block-concave.png``: an L-shaped block, ``concave="ignore"`` against
  ``"split"`` (the paper's Section 3.2);
- ``corridor-concave.png``: the corridor, ``concave="ignore"`` (the paper's
  Corridor problem) against ``"split"``;
- ``standalone.png``: full AO against the stand-alone mode, the mask itself as
  AO (the paper's Figure 6).

Deterministic: fixed scenes, fixed cameras, fixed options, no timestamps in
the PNGs; on one machine (one ``GL_RENDERER``) a rerun writes the same bytes.
Another driver may differ in the last bit of a few pixels.

Run:  python tools/doc_figures.py            (write docs/img/*.png)
      python tools/doc_figures.py -o DIR     (write somewhere else)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from outlinebake.core.regions import ConcaveOptions
from outlinebake.outlines import preview
from outlinebake.render import Camera, RenderOptions, scenes
from outlinebake.render.preview import PANELS, compose_sheet, panel_image

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "img"
RENDER = RenderOptions(width=480, height=320)

BOXES_CAM = Camera((5.5, 3.6, 4.5), (0.0, 0.3, 0.0), fov=45.0, name="boxes")
# lower than the AO radius (= the extent, 0.02 x the 14.2 diagonal = 0.28) above the floor
LOW_CAM = Camera((3.2, 0.12, 2.4), (-1.0, 0.4, -1.0), fov=60.0, name="low")
L_CAM = Camera((3.2, 2.6, 3.6), (-0.2, 0.4, -0.2), fov=45.0, name="L")
CORRIDOR_CAM = Camera((-3.6, 1.2, 0.0), (1.47, -0.35, 3.55), fov=70.0, name="corridor")


def _panels(scene, camera, panels, *, render=RENDER, concave=None):
    """The RGB arrays of ``panels`` for one view (outlines baked in memory)."""
    _, frames = preview(scene, render=render, cameras=[camera], panels=panels, concave=concave)
    return {p: panel_image(p, frames[0].images) for p in panels}, frames[0].renderer


def figure5_boxes():
    panels = ("phong", "corners", "masked_ao", "full_ao")
    img, renderer = _panels(scenes.boxes_on_floor(), BOXES_CAM, panels)
    return compose_sheet([[(PANELS[p][0], img[p]) for p in panels]]), renderer


def counting_zpass_zfail():
    row = []
    for counting, label in (("zpass", "zpass (the paper's)"), ("zfail", "zfail (default)")):
        render = dataclasses.replace(RENDER, counting=counting)
        img, renderer = _panels(scenes.boxes_on_floor(), LOW_CAM, ("corners",), render=render)
        row.append((f"{label}: corners", img["corners"]))
    return compose_sheet([row]), renderer


def _concave_rows(scene, camera):
    panels = ("corners", "masked_ao", "full_ao")
    short = {"corners": "corners", "masked_ao": "masked AO", "full_ao": "full AO"}
    rows = []
    for mode, label in (("ignore", "concave=ignore (paper)"), ("split", "concave=split")):
        img, renderer = _panels(scene, camera, panels, concave=ConcaveOptions(mode=mode))
        rows.append(
            [
                (f"{label}: {short[p]}" if p != "full_ao" else "full AO (baseline)", img[p])
                for p in panels
            ]
        )
    return compose_sheet(rows), renderer


def l_block_concave():
    return _concave_rows(scenes.l_block_on_floor(), L_CAM)


def corridor_concave():
    return _concave_rows(scenes.corridor(), CORRIDOR_CAM)


def standalone():
    panels = ("full_ao", "standalone")
    img, renderer = _panels(scenes.boxes_on_floor(), BOXES_CAM, panels)
    return compose_sheet([[(PANELS[p][0], img[p]) for p in panels]]), renderer


FIGURES = {
    "figure5-boxes.png": figure5_boxes,
    "counting-zpass-zfail.png": counting_zpass_zfail,
    "l-block-concave.png": l_block_concave,
    "corridor-concave.png": corridor_concave,
    "standalone.png": standalone,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", type=Path, default=OUT, help="folder (default: docs/img)")
    ap.add_argument(
        "names", nargs="*", help=f"figures to make (default: all of {', '.join(FIGURES)})"
    )
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in FIGURES]
    if unknown:
        ap.error(f"unknown figure(s) {', '.join(unknown)}")
    args.output.mkdir(parents=True, exist_ok=True)
    for name in args.names or FIGURES:
        t0 = time.perf_counter()
        sheet, renderer = FIGURES[name]()
        path = args.output / name
        sheet.save(path, format="PNG", optimize=True)
        print(
            f"wrote {path} ({sheet.width}x{sheet.height}, {path.stat().st_size / 1024:.0f} KB, "
            f"{time.perf_counter() - t0:.1f} s on {renderer})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
