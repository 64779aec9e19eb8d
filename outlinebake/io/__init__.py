"""Readers and writers, one registry keyed by suffix (glTF, OBJ, PLY, STL, OFF, USD)."""

from .registry import (
    Format,
    atomic_path,
    format_for,
    formats,
    is_mesh_file,
    read_scene,
    readable_suffixes,
    register_format,
    writable_suffixes,
    write_scene,
)

__all__ = [
    "Format",
    "atomic_path",
    "format_for",
    "formats",
    "is_mesh_file",
    "read_scene",
    "readable_suffixes",
    "register_format",
    "writable_suffixes",
    "write_scene",
]
