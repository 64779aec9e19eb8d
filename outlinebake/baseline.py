"""Baselines: record today's findings so that only new ones fail CI.

A baseline is a JSON file listing ``(path, mesh, code, count)``. A finding is
suppressed when the baseline holds the same file, mesh and code with a count
at least as large; a finding that got worse (more elements) is reported.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from .core.check import FileReport, Severity
from .errors import ConfigError
from .io.registry import atomic_path

BASELINE_VERSION = 1


def _key(path: str, mesh: str, code: str) -> tuple[str, str, str]:
    return (path.replace("\\", "/"), mesh, code)


def baseline_entries(reports: Iterable[FileReport], relative) -> list[dict]:
    """The entries a baseline of ``reports`` holds (severity off excluded), sorted."""
    counts: dict[tuple[str, str, str], int] = {}
    for rep in reports:
        for mesh in rep.meshes:
            for f in mesh.findings:
                if f.severity is Severity.OFF:
                    continue
                k = _key(relative(rep.path), mesh.name, f.code)
                counts[k] = max(counts.get(k, 0), f.count)
    return [
        {"path": p, "mesh": m, "code": c, "count": n} for (p, m, c), n in sorted(counts.items())
    ]


def write_baseline(path: str | os.PathLike, reports: Sequence[FileReport], relative) -> int:
    """Write a baseline file atomically; returns the number of entries."""
    entries = baseline_entries(reports, relative)
    text = (
        json.dumps(
            {"version": BASELINE_VERSION, "tool": "outlinebake", "entries": entries}, indent=2
        )
        + "\n"
    )
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return len(entries)


def read_baseline(path: str | os.PathLike) -> dict[tuple[str, str, str], int]:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(
            f"{path}: no such baseline file (create it with --write-baseline)"
        ) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a baseline file: {exc}") from exc
    if not isinstance(data, dict) or data.get("version") != BASELINE_VERSION:
        raise ConfigError(f"{path}: not an outlinebake baseline (version {BASELINE_VERSION})")
    try:
        return {_key(e["path"], e["mesh"], e["code"]): int(e["count"]) for e in data["entries"]}
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: malformed baseline entry: {exc}") from exc


def apply_baseline(
    reports: Sequence[FileReport], baseline: dict, relative
) -> tuple[list[FileReport], int]:
    """Drop findings the baseline knows; returns the new reports and how many were dropped."""
    out, dropped = [], 0
    for rep in reports:
        meshes = []
        for mesh in rep.meshes:
            keep = []
            for f in mesh.findings:
                known = baseline.get(_key(relative(rep.path), mesh.name, f.code))
                if known is not None and f.count <= known:
                    dropped += 1
                else:
                    keep.append(f)
            meshes.append(dataclasses.replace(mesh, findings=tuple(keep)))
        out.append(dataclasses.replace(rep, meshes=tuple(meshes)))
    return out, dropped
