"""``outlinebake bake PATH... [-o OUTDIR]``: write outline side-cars for every asset."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..bake import AssetResult, BakeOptions, BakeRun, bake
from ..core.mesh import MESH_CLASSES
from ..core.outline import OutlineOptions
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    Progress,
    UsageError,
    add_common,
    add_option_flags,
    apply_flags,
    args_config,
    emit,
)

DESCRIPTION = """\
Bake OdSSAO outlines: for every asset, read it, check that its meshes are
closed (repair them with --repair), compute the outline of every distinct mesh
once (instances share it), and write NAME.outline.glb and NAME.outline.usda
next to the source, or under OUTDIR mirroring the source tree. The side-cars
keep the source's node hierarchy, names and transforms, and record the tool
version, the options and the source's SHA-256.

Incremental: an asset whose content, options and tool version are unchanged is
skipped (--force rebuilds). One failing asset never stops the others; the exit
code is 1 if any failed. Writes are atomic; a source file is never touched.
"""

EPILOG = """\
examples:
  outlinebake bake examples/
  outlinebake bake assets/ -o build/outlines -j 8 --report bake.json
  outlinebake bake assets/ -o build/outlines --report-html bake.html
  outlinebake bake "levels/**/*.glb" --extent 0.5 --simplify 0.5
  outlinebake bake assets/ --shard 2/4           # the 2nd of 4 CI jobs
  outlinebake bake assets/ --dry-run             # list what would be built
  outlinebake bake assets/ --scheduler tcp://dask-scheduler:8786
"""


def register(sub) -> None:
    p = sub.add_parser(
        "bake",
        help="write outline side-cars (glTF and USD) for every asset",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="files, folders or globs")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUTDIR",
        help="write side-cars under OUTDIR, mirroring the source tree "
        "(default: next to each source)",
    )
    p.add_argument(
        "-j",
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="assets baked in parallel (default: the CPU count)",
    )
    p.add_argument(
        "--force", action="store_true", help="rebuild assets the cache says are up to date"
    )
    p.add_argument("--dry-run", action="store_true", help="list what would be built and exit")
    p.add_argument(
        "--shard",
        metavar="I/N",
        help="bake only the I-th of N deterministic slices of the inputs (for CI matrices)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the assets to this Dask scheduler (pip install 'outlinebake[dask]')",
    )
    p.add_argument(
        "--report",
        type=Path,
        metavar="FILE.json",
        help="write a JSON report of every asset and mesh",
    )
    p.add_argument(
        "--report-html",
        type=Path,
        metavar="FILE.html",
        help="also write the check's HTML report of the sources: findings drawn "
        "in a WebGL2 view, what bake did per file (docs/viewer.md)",
    )
    p.add_argument(
        "--cache-dir",
        type=Path,
        metavar="DIR",
        help="where the incremental cache lives (default: OUTDIR/.outlinebake-cache "
        "or ./.outlinebake-cache)",
    )
    p.add_argument(
        "--class",
        dest="mesh_class",
        choices=MESH_CLASSES,
        help="treat every mesh as an object, a room or an open surface "
        "(default: object, or the config's overrides)",
    )
    bake_names = add_option_flags(
        p, BakeOptions, title="side-car options (also [tool.outlinebake.bake] in the config)"
    )
    outline_names = add_option_flags(
        p, OutlineOptions, title="outline options (also [tool.outlinebake.outline] in the config)"
    )
    add_common(p)
    from ..core.regions import ConcaveOptions

    concave_names = add_option_flags(
        p,
        ConcaveOptions,
        title="concave creases, rooms and open surfaces (also [tool.outlinebake.concave])",
    )
    from ..core.bakeao import BakeAOOptions

    bakeao_names = add_option_flags(
        p,
        BakeAOOptions,
        title="--concave bake: the baked AO (also [tool.outlinebake.bakeao])",
        rename={"samples": "ao-samples", "seed": "ao-seed"},
    )
    from ..core.wrap import WrapOptions

    wrap_names = add_option_flags(
        p,
        WrapOptions,
        title="the wrap, for meshes that neither "
        "closed shells nor slabs serve (also [tool.outlinebake.wrap])",
        rename={
            n: f"wrap-{n.replace('_', '-')}"
            for n in (
                "method",
                "union_faces",
                "alpha",
                "offset",
                "grow",
                "simplify",
                "min_clearance",
            )
        },
    )
    p.set_defaults(
        run=run,
        bake_names=bake_names,
        outline_names=outline_names,
        concave_names=concave_names,
        bakeao_names=bakeao_names,
        wrap_names=wrap_names,
    )


def _plain_line(n: int, total: int, r: AssetResult) -> str:
    extra = f": {r.error}" if r.error else ""
    return f"[{n}/{total}] {r.status} {r.source} ({r.seconds:.2f} s){extra}"


def run(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise UsageError("--jobs must be at least 1")
    config = args_config(args)
    bake_options = apply_flags(config.options("bake"), args, args.bake_names)
    outline_options = apply_flags(config.options("outline"), args, args.outline_names)
    concave_options = apply_flags(config.options("concave"), args, args.concave_names)
    bakeao_options = apply_flags(config.options("bakeao"), args, args.bakeao_names)
    wrap_options = apply_flags(config.options("wrap"), args, args.wrap_names)
    progress = Progress("baking", args.quiet or args.dry_run, plain=_plain_line)
    try:
        result = bake(
            args.paths,
            config,
            bake_options=bake_options,
            outline_options=outline_options,
            concave_options=concave_options,
            bakeao_options=bakeao_options,
            wrap_options=wrap_options,
            out_dir=args.output,
            workers=args.jobs,
            force=args.force,
            dry_run=args.dry_run,
            shard_spec=args.shard,
            scheduler=args.scheduler,
            mesh_class=args.mesh_class,
            cache_dir=args.cache_dir,
            on_start=progress.start,
            on_done=lambda r: progress.advance(Path(r.source).name, r),
        )
    except ValueError as exc:  # a malformed --shard
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        progress.close()
        sys.stderr.write(
            "outlinebake: interrupted; finished assets are cached, rerun to continue\n"
        )
        return 130
    progress.close()
    if args.report:
        emit(json.dumps(result.to_dict(), indent=2), args.report)
    if args.report_html and not args.dry_run:
        from .html_report import sources_report_html

        notes = {
            r.source: f"bake: {r.status}"
            + (f": {r.error}" if r.error else "")
            + (f": {', '.join(r.outputs)}" if r.outputs else "")
            for r in result.results
        }
        emit(
            sources_report_html(
                [r.source for r in result.results], config, notes=notes, mesh_class=args.mesh_class
            ),
            args.report_html,
        )
    if args.dry_run:
        for r in result.results:
            line = (
                f"{r.source}: error: {r.error}"
                if r.error
                else f"{r.source} -> {', '.join(r.outputs)}"
            )
            sys.stdout.write(line + "\n")
        return EXIT_OK if not result.failed else EXIT_FINDINGS
    if not args.quiet:
        _print_summary(result, verbose=args.verbose > 0)
    return EXIT_FINDINGS if result.failed else EXIT_OK


def _print_summary(run: BakeRun, verbose: bool) -> None:
    s = run.summary()
    out = sys.stdout
    for r in run.failed:
        out.write(f"{r.source}: failed: {r.error}\n")
        for f in r.findings[:5]:
            out.write(f"  {f['code']} mesh '{f['mesh']}': {f['message']}\n")
    if verbose:
        for r in run.results:
            for w in r.warnings:
                out.write(f"{r.source}: warning: {w}\n")
    if run.other_3d:
        out.write(other_3d_note(run.other_3d) + "\n")
    rows = [
        (
            "assets",
            f"{s['assets']:,} ({s['built']} built, {s['cached']} cached, {s['failed']} failed)",
        ),
        ("meshes", f"{s['meshes']:,}"),
        ("triangles in / out", f"{s['faces_in']:,} / {s['faces_out']:,}"),
        ("warnings", f"{s['warnings']:,}"),
        ("time", f"{s['seconds']:.2f} s with {s['jobs']} worker(s)"),
    ]
    if out.isatty():
        from rich.console import Console
        from rich.table import Table

        table = Table(title="outlinebake bake", show_header=False)
        for k, v in rows:
            table.add_row(k, v)
        Console(file=out).print(table)
    else:
        out.write("; ".join(f"{k}: {v}" for k, v in rows) + "\n")


def other_3d_note(paths: list[str]) -> str:
    """One line naming the files of other 3D formats a bake left out, by suffix."""
    from collections import Counter

    by = Counter(Path(p).suffix.lower() for p in paths)
    kinds = ", ".join(f"{n} {suffix}" for suffix, n in sorted(by.items()))
    return (
        f"note: {len(paths)} file(s) in 3D formats outlinebake does not read were not baked "
        f"({kinds}); export them as glTF (.glb) or USD to bake them"
    )
