"""``outlinebake bench SCENE... --sweep KEY=V1,V2 -o DIR``: what accuracy costs in time."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import EXIT_OK, UsageError, add_common, add_option_flags, apply_flags

DESCRIPTION = """\
Sweep bake and render options over scenes and measure, for every point: the
preprocessing time (bakes are cached between points that share bake options),
outline triangles, every render pass (mean and worst of --repeat frames), masked
/ full AO time, mask coverage, recall, missed occlusion, RMSE / SSIM against full
AO and against ray-traced AO (with embreex). Full AO, masked AO, stand-alone and
ray-traced AO are measured in every point as the baselines. Writes
results.csv, results.json, results.md (the paper's Table 1 plus the accuracy
columns it lacks) and pareto.png (accuracy against time, the front marked) into
-o DIR, and prints the table. One key at a time by default; --grid for every
combination.
"""

EPILOG = """\
sweepable keys: extent (outline extent, scene units; default the AO radius) and
every option of [render], [outline] and [concave], e.g. counting, strategy,
tile, samples, radius, offset, dedup-angle, simplify, concave, crease-angle.

scenes: files, or the built-in procedural scenes builtin:boxes_on_floor,
builtin:l_block_on_floor, builtin:box_room, builtin:corridor.

examples:
  outlinebake bench town.glb --sweep counting=zpass,zfail -o bench/
  outlinebake bench examples/scenes/*.glb --sweep offset=paper,miter --sweep samples=4,8 -o bench/
  outlinebake bench builtin:corridor --sweep concave=ignore,split --size 540x360 -o bench/
"""


def register(sub) -> None:
    from ..render.renderer import RenderOptions

    p = sub.add_parser(
        "bench",
        help="sweep options: accuracy against time, Table 1 and a plot",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenes",
        nargs="+",
        metavar="SCENE",
        help="scene files or builtin:NAME; a folder is one scene (a level of its "
        "files, recursively)",
    )
    p.add_argument(
        "--level",
        action="store_true",
        help="all the SCENE files and folders are one scene (a level)",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="DIR",
        help="folder for results.csv, results.json, results.md and pareto.png",
    )
    p.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="an option and its values (repeatable)",
    )
    p.add_argument(
        "--grid",
        action="store_true",
        help="every combination of the sweeps instead of one key at a time",
    )
    p.add_argument(
        "--size",
        default=None,
        metavar="WxH",
        help="image size of each view (default: the render options, 1080x720)",
    )
    p.add_argument(
        "--repeat",
        type=int,
        default=5,
        metavar="N",
        help="timed frames per view and point (default: 5)",
    )
    p.add_argument(
        "--views",
        type=int,
        default=1,
        metavar="N",
        help="views framed automatically per scene (default: 1)",
    )
    p.add_argument(
        "--no-reference",
        action="store_true",
        help="skip the ray-traced reference even when embreex is installed",
    )
    p.add_argument(
        "--reference-samples",
        type=int,
        default=32,
        metavar="N",
        help="rays per pixel of the ray-traced reference (default: 32)",
    )
    p.add_argument(
        "--min-recall",
        type=float,
        default=0.95,
        metavar="R",
        help="the recall the 'best setting' summary asks for (default: 0.95)",
    )
    names = add_option_flags(
        p,
        RenderOptions,
        title="render options before the sweep (also [tool.outlinebake.render])",
        skip=("width", "height"),
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names)


def load_scene(spec: str):
    from ..errors import InputError
    from ..io.registry import read_scene
    from ..render import scenes

    if spec.startswith("builtin:"):
        name = spec.split(":", 1)[1]
        makers = {
            "boxes_on_floor": scenes.boxes_on_floor,
            "l_block_on_floor": scenes.l_block_on_floor,
            "box_room": scenes.box_room,
            "corridor": scenes.corridor,
        }
        if name not in makers:
            raise InputError(f"{spec}: unknown built-in scene; known: {', '.join(makers)}")
        return name, makers[name]()
    if Path(spec).is_dir():
        return load_level([spec])
    return Path(spec).name, read_scene(spec)


def load_level(specs: list[str]):
    """Several files or folders as one scene (a level)."""
    from ._level import display_path, read_inputs

    return display_path(specs).name, read_inputs(specs)[0]


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from ..bench import (
        BenchOptions,
        parse_sweep,
        plan_points,
        results_markdown,
        run_bench,
        write_results,
    )
    from ._common import Progress, args_config

    if args.repeat < 1 or args.views < 1:
        raise UsageError("--repeat and --views must be at least 1")
    config = args_config(args)
    render = apply_flags(config.options("render"), args, args.option_names)
    if args.size:
        try:
            w, h = (int(x) for x in args.size.lower().split("x"))
        except ValueError:
            raise UsageError(
                f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 1080x720"
            ) from None
        render = dataclasses.replace(render, width=w, height=h)
    sweeps = [parse_sweep(s) for s in args.sweep]
    if args.level and any(s.startswith("builtin:") for s in args.scenes):
        raise UsageError("--level: the scenes of a level are files or folders, not builtin:")
    scenes = [load_level(args.scenes)] if args.level else [load_scene(s) for s in args.scenes]
    points = plan_points(sweeps, args.grid)
    options = BenchOptions(
        repeat=args.repeat,
        views=args.views,
        grid=args.grid,
        reference=not args.no_reference,
        reference_samples=args.reference_samples,
        min_recall=args.min_recall,
    )
    progress = Progress("bench", args.quiet, plain=lambda n, total, label: f"[{n}/{total}] {label}")
    progress.start(len(scenes) * len(points))
    try:
        result = run_bench(
            scenes,
            sweeps,
            render=render,
            outline=config.options("outline"),
            concave=config.options("concave"),
            options=options,
            progress=lambda n, total, label: progress.advance(label, label),
        )
    finally:
        progress.close()
    files = write_results(result, args.output, args.min_recall)
    if not args.quiet:
        sys.stdout.write(results_markdown(result, args.min_recall))
        sys.stdout.write("wrote " + ", ".join(str(f) for f in files) + "\n")
    return EXIT_OK
