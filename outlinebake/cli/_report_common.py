"""What the report renderers share (:mod:`.report_formats`, :mod:`.html_report`): the
findings shown, their counts, and paths as the reports display them."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path, PurePath

from ..core.check import FileReport, Finding, MeshReport, Severity


def display_path(path: str, root: Path | None = None) -> str:
    """``path`` relative to ``root`` (default cwd) when inside it, with ``/`` separators.

    Relative paths are taken as relative to the current directory. Paths
    outside ``root`` are shown absolute.
    """
    root = Path.cwd() if root is None else Path(root)
    p = Path(path)
    if not p.is_absolute():
        p = Path.cwd() / p
    p = Path(os.path.normpath(p))
    base = Path(os.path.normpath(root if root.is_absolute() else Path.cwd() / root))
    for a, b in ((p, base), (_resolve(p), _resolve(base))):
        try:
            rel = a.relative_to(b)
        except ValueError:
            continue
        return rel.as_posix() if rel.parts else "."
    return PurePath(p).as_posix()


def _resolve(p: Path) -> Path:
    try:
        return p.resolve()
    except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13)
        return p


def _shown(f: Finding) -> bool:
    return f.severity is not Severity.OFF


def _findings(mesh: MeshReport) -> list[Finding]:
    return [f for f in mesh.findings if _shown(f)]


def _counts(reports: Sequence[FileReport]) -> dict[str, int]:
    c = {
        "files": len(reports),
        "unreadable": sum(1 for r in reports if r.error is not None),
        "meshes": sum(len(r.meshes) for r in reports),
        "error": 0,
        "warning": 0,
        "info": 0,
    }
    for r in reports:
        for m in r.meshes:
            for f in _findings(m):
                c[f.severity.value] += 1
    return c
