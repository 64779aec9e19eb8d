"""Pieces every subcommand shares: flags built from options dataclasses, output, logging."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import types
import typing
from pathlib import Path
from typing import Any, TextIO

from ..core.options import describe
from ..io.registry import atomic_path

EXIT_OK, EXIT_FINDINGS, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad command line: exit code 2."""


def add_option_flags(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    skip: tuple[str, ...] = (),
    only: tuple[str, ...] = (),
    rename: dict[str, str] | None = None,
    title: str = "",
) -> list[str]:
    """Add one flag per documented field of ``cls``; defaults come from the dataclass.

    Every flag defaults to ``None`` so that a value from the config file is
    kept unless the flag is given. Returns the python names added.
    """
    group = parser.add_argument_group(title or f"{cls.__name__} (also settable in the config)")
    added = []
    rename = rename or {}
    for info in describe(cls):
        if info.name in skip or (only and info.name not in only):
            continue
        flag = "--" + rename.get(info.name, info.key)
        unit = f" [{info.unit}]" if info.unit else ""
        help_ = f"{info.help}{unit} (default: {info.default})"
        t = info.type
        if typing.get_origin(t) in (typing.Union, types.UnionType):
            t = next(a for a in typing.get_args(t) if a is not type(None))
        if t is bool:
            group.add_argument(
                flag,
                dest=info.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=help_,
            )
        else:
            group.add_argument(
                flag,
                dest=info.name,
                type=t,
                default=None,
                metavar=info.key.upper().replace("-", "_") if not info.choices else None,
                choices=list(info.choices) or None,
                help=help_,
            )
        added.append(info.name)
    return added


def apply_flags(options: Any, args: argparse.Namespace, names: list[str]) -> Any:
    """``options`` with the fields that were given on the command line replaced."""
    given = {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
    return dataclasses.replace(options, **given) if given else options


def add_common(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("general")
    g.add_argument(
        "--config",
        metavar="FILE",
        type=Path,
        help="use this config file instead of searching upwards for "
        "outlinebake.toml / pyproject.toml",
    )
    g.add_argument("--no-config", action="store_true", help="ignore config files")
    g.add_argument("-q", "--quiet", action="store_true", help="only errors")
    g.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more detail (-vv: debug log of every step)",
    )
    g.add_argument("--debug", action="store_true", help="show tracebacks of unexpected errors")
    g.add_argument(
        "--color",
        choices=("auto", "always", "never"),
        default="auto",
        help="colour the text output (default: auto, on a terminal)",
    )


def setup_logging(args: argparse.Namespace) -> None:
    level = logging.WARNING
    if getattr(args, "quiet", False):
        level = logging.ERROR
    elif getattr(args, "verbose", 0) >= 2 or getattr(args, "debug", False):
        level = logging.DEBUG
    elif getattr(args, "verbose", 0) == 1:
        level = logging.INFO
    # a file name that is not UTF-8 is printed with its bytes escaped, never an error
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            pass
    _compile_notice(level)
    logging.basicConfig(
        level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr, force=True
    )
    # third-party warnings (numpy's RuntimeWarnings on broken input, trimesh's, ...)
    # go through the log, one line each, and only with -v: a run's standard error
    # holds outlinebake's own messages
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(
        logging.INFO if level <= logging.INFO else logging.CRITICAL
    )
    if level > logging.INFO:
        for name in ("trimesh", "numba", "distributed", "PIL"):
            logging.getLogger(name).setLevel(logging.ERROR)


def _compile_notice(level: int) -> None:
    """The line that says numba kernels are being compiled (``core/_jit.py``, INFO on
    ``outlinebake.compile``): shown as it is on stderr unless ``--quiet``; with ``-v``
    the root handler shows it like every other record."""
    notice = logging.getLogger("outlinebake.compile")
    for h in [h for h in notice.handlers if getattr(h, "outlinebake_notice", False)]:
        notice.removeHandler(h)
    notice.propagate = True
    notice.setLevel(logging.NOTSET)
    if logging.INFO < level <= logging.WARNING:
        h = logging.StreamHandler(sys.stderr)
        h.setFormatter(logging.Formatter("%(message)s"))
        h.outlinebake_notice = True  # type: ignore[attr-defined]
        notice.addHandler(h)
        notice.setLevel(logging.INFO)
        notice.propagate = False


def use_color(args: argparse.Namespace, stream: TextIO) -> bool:
    if args.color == "always":
        return True
    if args.color == "never" or os.environ.get("NO_COLOR"):
        return False
    return bool(getattr(stream, "isatty", lambda: False)())


def emit(text: str, output: Path | None) -> None:
    """Write a report to ``output`` atomically, or to stdout."""
    if output is None or str(output) == "-":
        text = text if text.endswith("\n") or not text else text + "\n"
        try:
            sys.stdout.write(text)
        except UnicodeEncodeError:  # a file name that is not UTF-8: show its bytes escaped
            sys.stdout.write(printable(text))
        sys.stdout.flush()
        return
    with atomic_path(output) as tmp:
        # a non-UTF-8 file name is written as its own bytes
        tmp.write_text(
            text if text.endswith("\n") else text + "\n", encoding="utf-8", errors="surrogateescape"
        )


def printable(text: str) -> str:
    """``text`` with the bytes of non-UTF-8 file names (lone surrogates) as ``\\xNN``."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def error_line(message: str) -> None:
    """One line on standard error: ``outlinebake: error: MESSAGE``."""
    message = " ".join(printable(str(message)).split())
    sys.stderr.write(f"outlinebake: error: {message}\n")


def args_config(args: argparse.Namespace):
    """The config the common flags ask for: ``--config FILE``, none with
    ``--no-config``, else the one found upwards from the working directory."""
    from ..config import Config, load_config

    return Config() if args.no_config else load_config(args.config)


def mesh_command_inputs(args: argparse.Namespace, section: str):
    """Shared start of the one-file commands: formats checked, options merged, scene read.

    Returns ``(options, scene, config)``: the config's ``section`` options with
    the flags given on the command line applied, the scene of ``args.input``,
    and the config (for the commands that read other sections too).
    """
    from ..io.registry import format_for, read_scene

    format_for(args.input)
    format_for(args.output, write=True)
    config = args_config(args)
    options = apply_flags(config.options(section), args, args.option_names)
    return options, read_scene(args.input), config


class Progress:
    """A rich bar on standard error when it is a terminal; otherwise, if ``plain``
    is given, one line per item from ``plain(n, total, item)`` (CI logs)."""

    def __init__(self, what: str, quiet: bool, plain=None) -> None:
        self.what, self.quiet, self.plain = what, quiet, plain
        self.total, self.n, self.bar = 0, 0, None

    def start(self, total: int) -> None:
        self.total = total
        if not self.quiet and total > 1 and sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, TimeElapsedColumn
            from rich.progress import Progress as Bar

            self.bar = Bar(
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                transient=True,
            )
            self.task = self.bar.add_task(self.what, total=total)
            self.bar.start()

    def advance(self, name: str, item: Any) -> None:
        self.n += 1
        if self.bar:
            self.bar.update(self.task, advance=1, description=name[:32])
        elif self.plain and not self.quiet:
            sys.stderr.write(self.plain(self.n, self.total, item) + "\n")

    def close(self) -> None:
        if self.bar:
            self.bar.stop()
