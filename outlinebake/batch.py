"""Running work over many files: discovery of inputs and the per-file check job.

Discovery takes files, folders (recursive) and globs and returns mesh files in
a deterministic order. Each per-file job returns data (a report), never
raises for a bad file: one unreadable asset never stops the others.
"""

from __future__ import annotations

import glob
import logging
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from .config import Config
from .core.check import FileReport, check_scene
from .errors import OutlinebakeError, ReadError
from .io.registry import format_for, is_mesh_file, os_reason, read_scene

log = logging.getLogger(__name__)

#: names that hold outputs of this tool, not sources
SIDECAR_MARK = ".outline."


def _is_source(path: Path) -> bool:
    return is_mesh_file(path) and SIDECAR_MARK not in path.name


#: 3D formats outlinebake does not read: a folder's files of these are named, not baked
OTHER_3D_SUFFIXES = (
    ".fbx", ".dae", ".blend", ".3ds", ".max", ".ma", ".mb", ".c4d", ".lwo", ".abc",
    ".x3d", ".wrl", ".3mf", ".ifc", ".dxf",
)  # fmt: skip


def discover_inputs(
    inputs: Iterable[str | os.PathLike],
    *,
    sidecars_ok: bool = True,
    other_3d: list[str] | None = None,
) -> tuple[list[tuple[Path, Path]], list[tuple[str, str]]]:
    """Expand files, folders (recursive) and globs into mesh files.

    Returns ``(file, base)`` pairs, sorted and each file once (``base`` is the
    folder a file's relative path is mirrored from: the folder argument, a
    glob's fixed prefix, or a file's own folder), and ``(input, reason)`` for
    inputs that do not exist, match nothing or have an unknown format, so a
    run can report them and go on with everything else. Side-cars
    (``*.outline.*``) are never picked up from folders or globs; named
    explicitly they are refused unless ``sidecars_ok``. Files of another 3D format
    (:data:`OTHER_3D_SUFFIXES`: FBX, Collada, Blender, ...) that a folder or glob holds
    are appended to ``other_3d`` when it is given (a folder of FBX files bakes
    nothing; the caller can say why).
    """
    found: dict[str, tuple[Path, Path]] = {}
    problems: list[tuple[str, str]] = []
    for raw in inputs:
        s = str(raw)
        p = Path(s)
        if p.is_dir():

            def unreadable(exc: OSError, top: str = s) -> None:
                # a folder that cannot be listed is an input that cannot be read,
                # not an empty one: report it rather than pass with "0 files"
                where = exc.filename if exc.filename is not None else top
                problems.append((os.fsdecode(where), "cannot list the folder: " + os_reason(exc)))

            for root, dirs, files in os.walk(p, onerror=unreadable):
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                for name in sorted(files):
                    f = Path(root) / name
                    if name.startswith("."):
                        continue
                    if _is_source(f):
                        found.setdefault(str(f), (f, p))
                    elif other_3d is not None and f.suffix.lower() in OTHER_3D_SUFFIXES:
                        other_3d.append(str(f))
        elif p.exists():
            try:
                format_for(p)
            except ReadError as exc:
                problems.append((s, exc.reason))
                continue
            if not sidecars_ok and SIDECAR_MARK in p.name:
                problems.append((s, "is an outline side-car, not a source"))
                continue
            found.setdefault(str(p), (p, p.parent))
        elif glob.has_magic(s):
            base = Path(s.split("*")[0].split("?")[0].split("[")[0] or ".")
            base = base if base.is_dir() else base.parent
            matches = [Path(m) for m in sorted(glob.glob(s, recursive=True))]
            files = [m for m in matches if m.is_file() and _is_source(m)]
            if other_3d is not None:
                other_3d += [
                    str(m) for m in matches if m.is_file() and m.suffix.lower() in OTHER_3D_SUFFIXES
                ]
            if not files:
                problems.append((s, "the pattern matches no mesh files"))
            for f in files:
                found.setdefault(str(f), (f, base))
        else:
            problems.append((s, "no such file or folder"))
    return sorted(found.values(), key=lambda fb: fb[0].as_posix()), problems


def discover(inputs: Iterable[str | os.PathLike]) -> tuple[list[Path], list[FileReport]]:
    """Mesh files to check, and a report for every input that gives none."""
    pairs, problems = discover_inputs(inputs)
    return [f for f, _ in pairs], [FileReport(s, error=reason) for s, reason in problems]


def check_file(path: Path, config: Config) -> FileReport:
    """Read and check one file; read failures come back as ``FileReport.error``."""
    try:
        scene = read_scene(path)
    except OutlinebakeError as exc:
        reason = exc.reason if isinstance(exc, ReadError) else str(exc)
        return FileReport(str(path), error=reason)
    options = config.check_options_for(path)
    return FileReport(str(path), tuple(check_scene(scene, options, file=str(path))))


def check_files(
    files: Sequence[Path], config: Config, on_done: Callable[[FileReport], None] | None = None
) -> list[FileReport]:
    """Check files in order; ``on_done`` is called after each (for progress)."""
    reports = []
    for f in files:
        rep = check_file(f, config)
        reports.append(rep)
        if on_done:
            on_done(rep)
    return reports
