"""One registry of mesh formats, looked up by (compound) suffix.

Readers take a path and return a :class:`~outlinebake.core.mesh.Scene`;
writers take a path and a scene. The registry also builds the CLI's list of
formats and the formats page of the docs. The built-in backends
(:mod:`~outlinebake.io.trimesh_formats`, :mod:`~outlinebake.io.usd`) each list
their :class:`~outlinebake.io.format.Format` entries in ``FORMATS``; the
registry imports them on first use and registers those, and a backend never
imports the registry. Every write goes through
:func:`~outlinebake.io.files.atomic_path` (re-exported here with the other file
helpers of :mod:`outlinebake.io.files`).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..core.mesh import Scene
from ..errors import OutlinebakeError, ReadError, UnknownFormatError
from .files import (
    OWNERLESS_TEMP_AGE_S,
    TEMP_PREFIX,
    atomic_path,
    check_regular_file,
    open_regular,
    os_reason,
    read_bytes,
    remove_stale_temps,
    temp_prefix,
)
from .format import Format, Reader, Writer

__all__ = [
    "OWNERLESS_TEMP_AGE_S",
    "TEMP_PREFIX",
    "Format",
    "Reader",
    "Writer",
    "atomic_path",
    "check_regular_file",
    "format_for",
    "formats",
    "is_mesh_file",
    "open_regular",
    "os_reason",
    "parser_reason",
    "read_bytes",
    "read_scene",
    "readable_suffixes",
    "register_format",
    "remove_stale_temps",
    "temp_prefix",
    "writable_suffixes",
    "write_scene",
]

_FORMATS: dict[str, Format] = {}


def register_format(fmt: Format) -> Format:
    """Add (or replace) a format; each suffix maps to the last format registering it."""
    for s in fmt.suffixes:
        _FORMATS[s.lower()] = fmt
    return fmt


def formats() -> list[Format]:
    """Registered formats, each once, sorted by name."""
    _load_builtin()
    seen: dict[str, Format] = {}
    for fmt in _FORMATS.values():
        seen.setdefault(fmt.name, fmt)
    return sorted(seen.values(), key=lambda f: f.name)


def readable_suffixes() -> list[str]:
    _load_builtin()
    return sorted(s.lstrip(".") for s, f in _FORMATS.items() if f.reader)


def writable_suffixes() -> list[str]:
    _load_builtin()
    return sorted(s.lstrip(".") for s, f in _FORMATS.items() if f.writer)


def format_for(path: str | os.PathLike, *, write: bool = False) -> Format:
    """The format of ``path`` by its longest registered suffix (case-insensitive)."""
    _load_builtin()
    name = Path(path).name.lower()
    matches = [
        s
        for s in _FORMATS
        if name.endswith(s) and (_FORMATS[s].writer if write else _FORMATS[s].reader)
    ]
    if not matches:
        suffix = "".join(Path(path).suffixes[-1:]).lstrip(".") or "(none)"
        known = writable_suffixes() if write else readable_suffixes()
        verb = "writable" if write else "readable"
        raise UnknownFormatError(
            path, f"unknown format '{suffix}'; {verb} formats: " + ", ".join(known)
        )
    return _FORMATS[max(matches, key=len)]


def is_mesh_file(path: str | os.PathLike) -> bool:
    """True when some reader claims ``path`` by its suffix."""
    try:
        format_for(path)
        return True
    except UnknownFormatError:
        return False


def read_scene(path: str | os.PathLike) -> Scene:
    """Read any registered format; every failure becomes one :class:`ReadError`.

    A file without a single triangle (only points, lines, or nothing) is a
    failure too: there is nothing to check, repair or outline.
    """
    p = Path(path)
    fmt = format_for(p)
    if check_regular_file(p).st_size == 0:
        raise ReadError(p, "file is empty")
    try:
        scene = fmt.reader(p)  # type: ignore[misc]
    except OutlinebakeError:
        raise
    except MemoryError:
        raise ReadError(
            p, f"not a readable {fmt.name} file (out of memory while parsing)"
        ) from None
    except RecursionError:
        raise ReadError(p, f"not a readable {fmt.name} file (nested too deeply)") from None
    except OSError as exc:
        raise ReadError(p, f"not a readable {fmt.name} file: {os_reason(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - third-party parsers raise anything
        raise ReadError(p, f"not a readable {fmt.name} file: {parser_reason(exc)}") from exc
    if scene.n_faces == 0:
        raise ReadError(p, "holds no triangles")
    return scene


def parser_reason(exc: BaseException) -> str:
    """A one-line reason for an exception a third-party parser raised.

    The first line of its message when it says something; never the bare name of
    a Python exception (an ``AssertionError`` without text, a missing optional
    module trimesh reaches for when it guesses a text encoding, a ``None``
    subscripted), which says nothing about the file.
    """
    text = str(exc).strip()
    first = text.splitlines()[0].strip() if text else ""
    if isinstance(exc, ImportError) or "charset_normalizer" in first or "chardet" in first:
        return (
            "corrupt data (binary data where text was expected, or a length that "
            "does not match the file)"
        )
    if isinstance(exc, AssertionError) or not first:
        return "corrupt or inconsistent data"
    if isinstance(exc, (TypeError, AttributeError, IndexError, KeyError)):
        return "corrupt or inconsistent data (a field is missing or has the wrong type)"
    if isinstance(exc, (OverflowError, ZeroDivisionError)):
        return "corrupt data (a number out of range)"
    if isinstance(exc, UnicodeError):
        return "corrupt data (text that is not valid UTF-8)"
    for known, plain in _KNOWN_REASONS:
        if known in first:
            return plain
    if len(first) > 200:
        first = first[:200] + "..."
    return first


#: messages of trimesh's parsers that read like a program fault, in plain words
_KNOWN_REASONS = (
    (
        "PLY is unexpected length",
        "truncated or corrupt: the data does not match the "
        "header's element counts (header.element)",
    ),
    (
        "unexpected length",
        "truncated or corrupt: the data does not match the lengths its header declares (header)",
    ),
    (
        "could not be read to its end due to unmatched data",
        "corrupt data: text where numbers are expected",
    ),
    (
        "cannot reshape array",
        "corrupt or inconsistent data: an array's length does not match its declared shape",
    ),
)


def write_scene(path: str | os.PathLike, scene: Scene) -> Path:
    """Write ``scene`` in the format of ``path``'s suffix, atomically."""
    p = Path(path)
    fmt = format_for(p, write=True)
    with atomic_path(p) as tmp:
        fmt.writer(tmp, scene)  # type: ignore[misc]
    return p


_loaded = False


def _load_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from . import trimesh_formats, usd

    for fmt in (*trimesh_formats.FORMATS, *usd.FORMATS):
        register_format(fmt)
