"""A mesh file format: its name, suffixes and reader / writer (what the registry keys)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..core.mesh import Scene

Reader = Callable[[Path], Scene]
Writer = Callable[[Path, Scene], None]


@dataclass(frozen=True)
class Format:
    """A file format: its name, suffixes (lower case, with dot) and functions."""

    name: str
    suffixes: tuple[str, ...]
    description: str
    reader: Reader | None = None
    writer: Writer | None = None
