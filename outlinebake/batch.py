"""Running work over many files: discovery of inputs and the per-file check job.

Discovery takes files, folders (recursive) and globs and returns mesh files in
a deterministic order. Each per-file job returns data (a report), never
raises for a bad file: one unreadable asset never stops the others.
"""

from __future__ import annotations

import glob
import logging
import os
from pathlib import Path
from typing import Callable, Iterable, Sequence

from .config import Config
from .core.check import FileReport, check_scene
from .errors import OutlinebakeError, ReadError
from .io.registry import format_for, is_mesh_file, read_scene

log = logging.getLogger(__name__)

#: names that hold outputs of this tool, not sources
SIDECAR_MARK = ".outline."


def _is_source(path: Path) -> bool:
    return is_mesh_file(path) and SIDECAR_MARK not in path.name


def discover(inputs: Iterable[str | os.PathLike]) -> tuple[list[Path], list[FileReport]]:
    """Expand inputs into mesh files.

    Returns the files (sorted, each once) and reports for inputs that do not
    exist, match nothing or have an unknown format (so the run can say so and
    exit 2 while checking everything else).
    """
    found: dict[str, Path] = {}
    problems: list[FileReport] = []
    for raw in inputs:
        s = str(raw)
        p = Path(s)
        if p.is_dir():
            for root, dirs, files in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                for name in sorted(files):
                    f = Path(root) / name
                    if not name.startswith(".") and _is_source(f):
                        found.setdefault(str(f), f)
        elif p.exists():
            try:
                format_for(p)
            except ReadError as exc:
                problems.append(FileReport(s, error=exc.reason))
                continue
            found.setdefault(str(p), p)
        elif glob.has_magic(s):
            matches = [Path(m) for m in sorted(glob.glob(s, recursive=True))]
            files = [m for m in matches if m.is_file() and _is_source(m)]
            if not files:
                problems.append(FileReport(s, error="the pattern matches no mesh files"))
            for f in files:
                found.setdefault(str(f), f)
        else:
            problems.append(FileReport(s, error="no such file or folder"))
    return sorted(found.values(), key=lambda f: f.as_posix()), problems


def check_file(path: Path, config: Config) -> FileReport:
    """Read and check one file; read failures come back as ``FileReport.error``."""
    try:
        scene = read_scene(path)
    except OutlinebakeError as exc:
        reason = exc.reason if isinstance(exc, ReadError) else str(exc)
        return FileReport(str(path), error=reason)
    if scene.n_faces == 0:
        return FileReport(str(path), error="holds no triangles")
    options = config.check_options_for(path)
    return FileReport(str(path), tuple(check_scene(scene, options, file=str(path))))


def check_files(files: Sequence[Path], config: Config,
                on_done: Callable[[FileReport], None] | None = None) -> list[FileReport]:
    """Check files in order; ``on_done`` is called after each (for progress)."""
    reports = []
    for f in files:
        rep = check_file(f, config)
        reports.append(rep)
        if on_done:
            on_done(rep)
    return reports
