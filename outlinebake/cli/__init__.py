"""The command line: ``outlinebake SUBCOMMAND ...``; every action is a library call.

``main(argv) -> int`` never calls ``sys.exit`` itself, so tests call it in process.
Exit codes: 0 fine, 1 findings at or above ``--fail-on`` (or a refused repair),
2 usage errors or unreadable input.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence

from .._version import __version__
from ..errors import OutlinebakeError
from . import (
    bake_cmd,
    bench_cmd,
    check_cmd,
    formats_cmd,
    normals_cmd,
    outline_cmd,
    preview_cmd,
    repair_cmd,
    verify_cmd,
)
from ._common import EXIT_OK, EXIT_USAGE, UsageError, error_line, setup_logging

COMMANDS = (
    bake_cmd,
    check_cmd,
    repair_cmd,
    outline_cmd,
    normals_cmd,
    preview_cmd,
    verify_cmd,
    bench_cmd,
    formats_cmd,
)

DESCRIPTION = """\
Prepare meshes for Outline-dependent Screen-Space Ambient Occlusion (OdSSAO).

OdSSAO draws a closed outline shell around every object and computes AO only
where two outlines overlap (the corners). That needs closed, consistently and
outwardly oriented meshes; outlinebake checks them, repairs them, and bakes
the outline side-cars.
"""

EPILOG = """\
examples:
  outlinebake bake assets/                   write NAME.outline.glb / .usda beside every asset
  outlinebake check assets/                  lint every mesh under assets/
  outlinebake check --format sarif -o out.sarif "assets/**/*.glb"
  outlinebake repair broken.obj -o fixed.glb
  outlinebake outline crate.glb -o crate.outline.glb --extent 0.25
  outlinebake normals crate.glb -o crate.normals.glb
  outlinebake preview town.glb -o preview.png    the corner mask and the AO, as panels
  outlinebake verify town.glb                    mask recall and pass times (exit 1 if poor)
  outlinebake bench town.glb --sweep counting=zpass,zfail -o bench/   accuracy against time
  outlinebake formats                        list the readable file formats

Run 'outlinebake COMMAND --help' for the options of each command.
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # exit code 2 with a one-line reason
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="outlinebake",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"outlinebake {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for cmd in COMMANDS:
        cmd.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    parser = build_parser()
    args = None
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_USAGE
        setup_logging(args)
        return int(args.run(args))
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0) if isinstance(exc.code, int) else 0
    except UsageError as exc:
        error_line(str(exc).split(": ", 1)[-1] if ": " in str(exc) else str(exc))
        return EXIT_USAGE
    except OutlinebakeError as exc:
        if args is not None and getattr(args, "debug", False):
            traceback.print_exc()
        error_line(str(exc))
        return EXIT_USAGE
    except KeyboardInterrupt:
        error_line("interrupted")
        return 130
    except BrokenPipeError:  # `outlinebake ... | head`: the reader has gone, nothing to say
        try:
            sys.stdout = open(os.devnull, "w")  # no second error when Python flushes at exit
        except OSError:
            pass
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001
        if args is not None and getattr(args, "debug", False):
            raise
        error_line(
            f"unexpected {type(exc).__name__}: {exc} (run with --debug for a traceback "
            "and report it)"
        )
        return EXIT_USAGE


def console_main() -> None:
    sys.exit(main())
