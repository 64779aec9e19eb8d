"""``outlinebake check PATH...``: the closed-polyhedron lint."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..baseline import apply_baseline, read_baseline, write_baseline
from ..batch import check_files, discover
from ..config import Config
from ..core.check import RULES, CheckOptions, FileReport, Severity, rule_for
from ..core.mesh import MESH_CLASSES
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    EXIT_USAGE,
    Progress,
    UsageError,
    add_common,
    add_option_flags,
    apply_flags,
    args_config,
    emit,
    use_color,
)
from .report_formats import FORMATS, render

DESCRIPTION = """\
Check that meshes are closed polyhedra, as OdSSAO outlines need: every edge
shared by exactly two faces, consistent winding, outward orientation (inward
for rooms), no degenerate or duplicate faces. Each finding has a stable rule
code (see docs/rules.md) and example locations (vertex index, world position).

PATH may be files, folders (searched recursively) or globs ("assets/**/*.glb").
Exit code: 0 clean, 1 findings at or above --fail-on, 2 unreadable input or
bad usage.
"""

EPILOG = """\
examples:
  outlinebake check examples/
  outlinebake check --format json -o report.json assets/
  outlinebake check --format sarif -o outlinebake.sarif "assets/**/*.glb"
  outlinebake check --format html -o report.html assets/   # findings drawn in 3D (WebGL2)
  outlinebake check --class room rooms/hall.glb
  outlinebake check --rule OB012=off --self-intersections props/
  outlinebake check --write-baseline baseline.json assets/   # accept what is there today
  outlinebake check --baseline baseline.json assets/         # fail only on new findings
"""


def register(sub) -> None:
    p = sub.add_parser(
        "check",
        help="lint meshes: closed, manifold, consistently oriented",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="files, folders or globs")
    p.add_argument(
        "--format", choices=FORMATS, default="text", help="report format (default: text)"
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="FILE",
        help="write the report to FILE instead of standard output",
    )
    p.add_argument(
        "--fail-on",
        choices=[s.value for s in Severity if s is not Severity.OFF],
        help=f"exit 1 when a finding is at or above this severity "
        f"(default: {Config().fail_on.value}, or the config's fail-on)",
    )
    p.add_argument(
        "--exit-zero",
        action="store_true",
        help="exit 0 even when findings are at or above --fail-on",
    )
    p.add_argument(
        "--rule",
        action="append",
        default=[],
        metavar="CODE=SEVERITY",
        help="set a rule's severity (off, info, warning, error); repeatable; "
        "CODE may be the rule name, e.g. disconnected-components=off",
    )
    p.add_argument(
        "--class",
        dest="mesh_class",
        choices=MESH_CLASSES,
        help="treat every mesh as an object (closed, outward), a room (closed, "
        "inward) or an open surface; default: object, or the config's overrides",
    )
    p.add_argument(
        "--baseline",
        type=Path,
        metavar="FILE",
        help="ignore findings recorded in this baseline file",
    )
    p.add_argument(
        "--write-baseline",
        type=Path,
        metavar="FILE",
        help="record the current findings as the baseline and exit 0",
    )
    names = add_option_flags(
        p,
        CheckOptions,
        skip=("mesh_class", "severities"),
        title="check options (also [tool.outlinebake.check] in the config)",
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names)


def _parse_rules(items: list[str]) -> dict[str, Severity]:
    out = {}
    for item in items:
        code, sep, sev = item.partition("=")
        if not sep:
            raise UsageError(f"--rule expects CODE=SEVERITY, got {item!r}")
        try:
            rule = rule_for(code.strip())
        except KeyError:
            raise UsageError(f"--rule: unknown rule {code!r}; rules: " + ", ".join(RULES)) from None
        try:
            out[rule.code] = Severity(sev.strip().lower())
        except ValueError:
            raise UsageError(
                f"--rule {item}: severity must be off, info, warning or error"
            ) from None
    return out


def _load(args: argparse.Namespace) -> Config:
    config = args_config(args)
    check = apply_flags(config.options("check"), args, args.option_names)
    rules = {**config.rules, **_parse_rules(args.rule)}
    fail_on = Severity(args.fail_on) if args.fail_on else config.fail_on
    config = dataclasses.replace(
        config, sections={**config.sections, "check": check}, rules=rules, fail_on=fail_on
    )
    if args.mesh_class:
        # the command line wins over every override's class
        config = dataclasses.replace(
            config,
            overrides=tuple(dataclasses.replace(o, mesh_class=None) for o in config.overrides),
        )
        check = dataclasses.replace(check, mesh_class=args.mesh_class)
        config = dataclasses.replace(config, sections={**config.sections, "check": check})
    return config


def run(args: argparse.Namespace) -> int:
    config = _load(args)
    files, problems = discover(args.paths)
    progress = Progress("checking", args.quiet)
    progress.start(len(files))
    try:
        reports = problems + check_files(
            files, config, on_done=lambda r: progress.advance(Path(r.path).name, r)
        )
    finally:
        progress.close()
    reports.sort(key=lambda r: r.path)

    if args.write_baseline:
        n = write_baseline(args.write_baseline, reports, config.relative)
        if not args.quiet:
            sys.stderr.write(f"outlinebake: wrote {n} baseline entries to {args.write_baseline}\n")
        return EXIT_OK
    baseline = args.baseline or config.baseline
    if baseline:
        reports, dropped = apply_baseline(reports, read_baseline(baseline), config.relative)
        if dropped and args.verbose:
            sys.stderr.write(f"outlinebake: {dropped} known findings suppressed by {baseline}\n")

    extra = {}
    if args.format == "html":  # the page draws the findings: read the meshes again
        from .html_report import report_geometry

        extra["geometry"] = report_geometry(reports, config)
    text = render(
        args.format,
        reports,
        color=use_color(args, sys.stdout) and not args.output,
        fail_on=config.fail_on,
        root=config.root if config.path else Path.cwd(),
        **extra,
    )
    if not (args.quiet and args.format == "text" and not args.output):
        emit(text, args.output)
    return exit_code(reports, config.fail_on, args.exit_zero)


def exit_code(reports: list[FileReport], fail_on: Severity, exit_zero: bool = False) -> int:
    """2 for unreadable files or invalid data, 1 for findings at or above ``fail_on``, else 0."""
    if any(r.error for r in reports) or any(
        f.rule.invalid_data and f.severity is not Severity.OFF for r in reports for f in r.findings
    ):
        return EXIT_USAGE
    if exit_zero:
        return EXIT_OK
    worst = max((f.severity.rank for r in reports for f in r.findings), default=0)
    return EXIT_FINDINGS if worst >= fail_on.rank else EXIT_OK
