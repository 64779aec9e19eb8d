"""``outlinebake preview SCENE -o preview.png``: the corner mask and the AO, as panels."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..render.preview import COLUMNS, DEFAULT_PANELS, PANELS, SHEET_WIDTH, panel_outputs
from ..render.renderer import needed_passes
from ._common import EXIT_OK, UsageError, add_common, args_config, emit
from ._render_common import add_render_arguments, concave_options, load_inputs

DESCRIPTION = """\
Render the scene with its outlines (headless OpenGL: a GPU, or Mesa llvmpipe on
the CPU) and write one PNG with the captioned panels of each view in a grid
(3 x 2 for the six default panels, like the paper's Figure 5: Phong shading,
the highlighted corners where two outlines overlap, AO computed on the mask
only, full AO, the stand-alone mode (the mask itself as AO) and the difference
between masked and full AO), scaled to fit a screen, and under them the time
of every pass as a bar chart. Only the passes the chosen panels need are run.
"""

EPILOG = (
    f"""\
panels (--show or --panels, comma separated; default {",".join(DEFAULT_PANELS)}):
"""
    + "".join(f"  {k:<11} {v[0]}\n" for k, v in PANELS.items())
    + """
examples:
  outlinebake preview town.glb -o preview.png
  outlinebake preview town.glb --outlines build/town.outline.glb -o preview.png --views 3
  outlinebake preview hall.obj --show phong,corners --width 640 --height 400 -o corners.png
  outlinebake preview town.glb --camera 12,6,12:0,0,0:45 -o close.png
  outlinebake preview town.glb --outlines build/town.outline.glb --html -o view.html
"""
)


def register(sub) -> None:
    p = sub.add_parser(
        "preview",
        help="render the corner mask and the AO to a PNG",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    names = add_render_arguments(p)
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="PNG",
        required=True,
        help="the PNG to write (with --html: the HTML page)",
    )
    p.add_argument(
        "--html",
        action="store_true",
        help="write one self-contained HTML page instead: the scene, its outlines "
        "and OdSSAO computed live in WebGL2, every panel, the camera free "
        "(docs/viewer.md)",
    )
    p.add_argument(
        "--show",
        "--panels",
        dest="show",
        metavar="PANELS",
        default=",".join(DEFAULT_PANELS),
        help="panels to render, comma separated (see below)",
    )
    p.add_argument(
        "--columns",
        type=int,
        default=COLUMNS,
        metavar="N",
        help=f"panels per row of a view's grid (default: {COLUMNS})",
    )
    p.add_argument(
        "--sheet-width",
        type=int,
        default=SHEET_WIDTH,
        metavar="PX",
        help="scale the panels down so that the PNG is at most this wide "
        f"(default: {SHEET_WIDTH}; 0: panels at their rendered size)",
    )
    p.add_argument(
        "--no-chart", action="store_true", help="no bar chart of the pass times under the panels"
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=3,
        metavar="N",
        help="frames per view for the pass times (median, after an untimed one; default: 3)",
    )
    p.add_argument(
        "--views",
        type=int,
        default=1,
        metavar="N",
        help="views framed automatically when the scene has no camera (default: 1)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print what was rendered (views, passes and their times) as JSON",
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names)


def run(args: argparse.Namespace) -> int:
    from ..io.registry import atomic_path
    from ..outlines import preview

    panels = [s.strip() for s in args.show.split(",") if s.strip()]
    bad = [s for s in panels if s not in PANELS]
    if bad or not panels:
        raise UsageError(
            f"--show: unknown panel {', '.join(bad) or '(none)'}; known: {', '.join(PANELS)}"
        )
    if args.html:
        return _run_html(args)
    if args.output.suffix.lower() != ".png":
        raise UsageError(f"-o {args.output}: the preview is a PNG (name it *.png)")
    if args.views < 1:
        raise UsageError("--views must be at least 1")
    if args.columns < 1 or args.repeat < 1 or args.sheet_width < 0:
        raise UsageError("--columns and --repeat must be at least 1, --sheet-width at least 0")
    config = args_config(args)
    render, scene, outlines, cameras = load_inputs(args, config, args.option_names, args.views)
    sheet, frames = preview(
        scene,
        outlines,
        render=render,
        cameras=cameras,
        panels=panels,
        outline_options=config.options("outline"),
        concave=concave_options(args, config),
        columns=args.columns,
        max_width=args.sheet_width or None,
        chart=not args.no_chart,
        repeat=args.repeat,
    )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.output) as tmp:
        sheet.save(tmp, format="PNG")
    info = {
        "scene": str(args.scene),
        "output": str(args.output),
        "outlines": str(args.outlines) if args.outlines else "baked in memory",
        "renderer": frames[0].renderer,
        "resolution": [render.width, render.height],
        "panels": panels,
        "size": [sheet.width, sheet.height],
        "passes_needed": needed_passes(panel_outputs(panels)),
        "views": [
            {"camera": f.camera.to_dict(), "passes": [p.to_dict() for p in f.passes]}
            for f in frames
        ],
    }
    if args.json:
        emit(json.dumps(info, indent=2), None)
    elif not args.quiet:
        times = ", ".join(f"{p.name} {p.seconds * 1e3:.1f} ms" for p in frames[0].passes)
        sys.stdout.write(
            f"wrote {args.output} ({sheet.width}x{sheet.height}): {len(frames)} "
            f"view(s) x {len(panels)} panels rendered at {render.width}x"
            f"{render.height} on {frames[0].renderer}\n"
            f"  passes ({frames[0].camera.name}): {times}\n"
        )
    return EXIT_OK


def _run_html(args: argparse.Namespace) -> int:
    """``--html``: the live WebGL2 viewer (outlines baked in memory when not given)."""
    from ..io.registry import atomic_path
    from ..outlines import render_outlines
    from .html_viewer import viewer_html

    if args.output.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"-o {args.output}: with --html the output is a page (name it *.html)")
    config = args_config(args)
    render, scene, outlines, cameras = load_inputs(args, config, args.option_names, args.views)
    if outlines is None:
        outlines = render_outlines(
            scene, render, config.options("outline"), concave_options(args, config)
        )
    panel = next((p for p in args.show.split(",") if p.strip()), "corners").strip()
    text = viewer_html(
        scene,
        outlines,
        render,
        cameras,
        title=f"outlinebake preview: {args.scene.name}",
        panel=panel if panel in PANELS else "corners",
    )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.output) as tmp:
        tmp.write_text(text, encoding="utf-8")
    if not args.quiet:
        sys.stdout.write(
            f"wrote {args.output}: {len(cameras)} camera(s), outlines "
            f"{args.outlines or 'baked in memory'}\n"
        )
    return EXIT_OK
