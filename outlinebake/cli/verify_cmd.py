"""``outlinebake verify SCENE``: are the outlines good enough? Numbers, and a CI gate."""

from __future__ import annotations

import argparse
import json

from ..render.verify import VerifyOptions
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    add_common,
    add_option_flags,
    apply_flags,
    args_config,
    emit,
)
from ._render_common import add_render_arguments, concave_options, load_inputs

DESCRIPTION = """\
Render the scene with its outlines and measure, per view and overall: mask
coverage (pixels and tiles), the mask's recall and precision against the pixels
full AO darkens, the share of AO darkness outside the mask (missed occlusion),
the error of masked AO against full AO, and the time of every pass with masked /
full AO as a ratio measured in the same run. With --reference, also ray-traced
AO (embreex) as ground truth. Exit code 1 when recall is below --min-recall,
missed occlusion above --max-missed, or more of the surface than --max-outside
lies inside no outline (outlines that do not enclose their meshes), so CI can
gate on it.
"""

EPILOG = """\
examples:
  outlinebake verify town.glb                         bake outlines in memory, 3 views
  outlinebake verify town.glb --outlines build/town.outline.glb --json > verify.json
  outlinebake verify hall.obj --min-recall 0.98 --max-missed 0.02
  outlinebake verify town.glb --reference --width 540 --height 360
"""


def register(sub) -> None:
    p = sub.add_parser(
        "verify",
        help="measure how well the outlines mask the AO (CI gate)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    names = add_render_arguments(p)
    vnames = add_option_flags(
        p, VerifyOptions, title="verify options (also [tool.outlinebake.verify] in the config)"
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        default=None,
        help="write the report to FILE instead of standard output",
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names, verify_names=vnames)


def run(args: argparse.Namespace) -> int:
    from ..outlines import verify
    from ._common import Progress

    config = args_config(args)
    options = apply_flags(config.options("verify"), args, args.verify_names)
    render, scene, outlines, cameras = load_inputs(args, config, args.option_names, options.views)
    progress = Progress(
        "verify", args.quiet or args.json, plain=lambda n, total, cam: f"[{n}/{total}] {cam.name}"
    )
    progress.start(len(cameras))
    try:
        report = verify(
            scene,
            outlines,
            render=render,
            options=options,
            cameras=cameras,
            outline_options=config.options("outline"),
            concave=concave_options(args, config),
            progress=lambda n, total, cam: progress.advance(cam.name, cam),
        )
    finally:
        progress.close()
    if args.json:
        emit(json.dumps(report.to_dict(), indent=2), args.output)
    elif not args.quiet or not report.passed:
        emit(format_text(report), args.output)
    return EXIT_OK if report.passed else EXIT_FINDINGS


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def format_text(report) -> str:
    lines = [
        f"{report.source}: {len(report.views)} view(s) at {report.width}x{report.height} "
        f"on {report.renderer}; outlines {report.outlines}; AO radius {report.radius:.4g}; "
        f"{report.counting} counting, {report.strategy} masking"
    ]
    for v in report.views:
        m, e, t = v.metrics, v.error, v.timing()
        lines.append(
            f"  {v.camera.name}: coverage {_pct(m['coverage_pixels'])} of pixels, "
            f"{_pct(m['coverage_tiles'])} of tiles; recall {m['recall']:.3f}, precision "
            f"{m['precision']:.3f}, missed occlusion {_pct(m['missed_occlusion'])}, inside no "
            f"outline {_pct(m['outside_outlines'])}; masked vs "
            f"full AO max {e['max_abs']:.3g} rmse {e['rmse']:.3g}; masked/full AO time "
            f"{t.masked_over_full}, OdSSAO frame/full AO {t.odssao_frame_over_full}; "
            f"with the blur: masked/full blur {t.blur_masked_over_full}, OdSSAO frame/full "
            f"AO {t.odssao_blurred_over_full_blurred}"
        )
        if v.geometric and v.geometric.samples:
            g = v.geometric
            lines.append(
                f"    geometric check on {g.samples} pixels: mask agrees "
                f"{_pct(g.agreement)}, count agrees {_pct(g.count_agreement)}"
            )
        passes = ", ".join(f"{k} {p['ms']:.2f}" for k, p in v.passes.items())
        lines.append(f"    passes (median ms): {passes}")
        if v.reference:
            r = v.reference
            lines.append(
                f"    vs ray-traced AO: mask recall {r['mask']['recall']:.3f}; rmse "
                f"full {r['full_ao']['rmse']:.3f}, masked {r['masked_ao']['rmse']:.3f}, "
                f"stand-alone {r['standalone']['rmse']:.3f}; ssim full "
                f"{r['full_ao']['ssim']:.3f}, masked {r['masked_ao']['ssim']:.3f}"
            )
    o = report.overall
    m = o["mask"]
    lines.append(
        f"overall: recall {m['recall']:.3f}, precision {m['precision']:.3f}, missed "
        f"occlusion {_pct(m['missed_occlusion'])}, coverage {_pct(m['coverage_pixels'])}"
        f", inside no outline {_pct(m['outside_outlines'])}"
        f"; masked/full AO time {o['masked_over_full']}, OdSSAO frame/full AO "
        f"{o['odssao_frame_over_full']} ({o['odssao_blurred_over_full_blurred']} "
        "with the blur)"
    )
    lines.append("PASSED" if report.passed else "FAILED: " + "; ".join(report.reasons))
    return "\n".join(lines) + "\n"
