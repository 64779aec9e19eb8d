"""One registry of mesh formats, looked up by (compound) suffix.

Readers take a path and return a :class:`~outlinebake.core.mesh.Scene`;
writers take a path and a scene. The registry also builds the CLI's list of
formats and the formats page of the docs. Every write goes through
:func:`atomic_path`: a temporary file in the target folder, renamed over the
target only when complete, so a crash never leaves half a file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from ..core.mesh import Scene
from ..errors import OutlinebakeError, ReadError, UnknownFormatError, WriteError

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


_FORMATS: dict[str, Format] = {}

#: temporary files of unfinished writes start with this; a rerun may delete them
TEMP_PREFIX = ".outlinebake-tmp-"


def temp_prefix(target: str | os.PathLike) -> str:
    """Prefix of the temporary files that writes of ``target`` use (beside it).

    Named after the target, so that removing the leftovers of one target never
    touches a concurrent write of another in the same folder.
    """
    return f"{TEMP_PREFIX}{Path(target).name}."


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
    matches = [s for s in _FORMATS if name.endswith(s)
               and (_FORMATS[s].writer if write else _FORMATS[s].reader)]
    if not matches:
        suffix = "".join(Path(path).suffixes[-1:]).lstrip(".") or "(none)"
        known = writable_suffixes() if write else readable_suffixes()
        verb = "writable" if write else "readable"
        raise UnknownFormatError(path, f"unknown format '{suffix}'; {verb} formats: "
                                 + ", ".join(known))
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
    if not p.exists():
        raise ReadError(p, "no such file")
    if p.is_dir():
        raise ReadError(p, "is a folder, not a file")
    if p.stat().st_size == 0:
        raise ReadError(p, "file is empty")
    try:
        scene = fmt.reader(p)  # type: ignore[misc]
    except OutlinebakeError:
        raise
    except MemoryError:
        raise ReadError(p, f"not a readable {fmt.name} file (out of memory while parsing)")
    except Exception as exc:  # noqa: BLE001 - third-party parsers raise anything
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ReadError(p, f"not a readable {fmt.name} file: {reason}") from exc
    if scene.n_faces == 0:
        raise ReadError(p, "holds no triangles")
    return scene


def write_scene(path: str | os.PathLike, scene: Scene) -> Path:
    """Write ``scene`` in the format of ``path``'s suffix, atomically."""
    p = Path(path)
    fmt = format_for(p, write=True)
    with atomic_path(p) as tmp:
        fmt.writer(tmp, scene)  # type: ignore[misc]
    return p


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it over ``target`` on success.

    The temporary name keeps the target's suffixes (libraries pick the format
    from them). On any error the temporary file is removed and the target is
    untouched.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise WriteError(target, "the folder does not exist")
    suffix = "".join(target.suffixes[-2:])  # NAME.outline.glb keeps ".outline.glb"
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=temp_prefix(target), suffix=suffix, dir=folder)
    except OSError as exc:
        raise WriteError(target, f"cannot write in {folder}: {exc.strerror or exc}") from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, WriteError):
            raise
        raise WriteError(target, exc.strerror or str(exc)) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


_loaded = False


def _load_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from . import trimesh_formats, usd  # noqa: F401  (they register themselves)
