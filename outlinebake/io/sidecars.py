"""Reading outline side-cars back: the outlines of a source as a scene of their own.

``bake`` writes a glTF side-car that holds only outline meshes (named
``<mesh>_outline``) and a USD side-car that, for a USD source, holds only
overrides of the source's prims (docs/sidecars.md); :func:`load_outlines` reads
either as a scene of outline meshes, composing a USD side-car over its source.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..core.bakeao import is_baked_ao
from ..core.mesh import Scene
from ..errors import InputError, ReadError
from .gltf_baked_ao import attach_baked_ao
from .registry import format_for, read_scene

#: the suffix of an outline mesh's name (what ``bake`` writes)
OUTLINE_SUFFIX = "_outline"


def load_outlines(path: str | os.PathLike, source: str | os.PathLike | None = None) -> Scene:
    """An outline side-car as a scene of outline meshes only.

    A file whose meshes are named ``*_outline`` (what bake writes, also a USD
    stage that composes the source and its side-car) keeps just those nodes, and
    the baked self-occlusion meshes (``<mesh>_ao``) of a GLB side-car with their
    float accessibility (:mod:`outlinebake.io.gltf_baked_ao`).
    The USD side-car of a USD source holds only overrides of the source's prims;
    given ``source``, it is composed over it (both as sublayers of a temporary
    layer) and read from there.
    """
    try:
        sc = read_scene(path)
    except ReadError:
        if not (source is not None and _is_usd(path) and _is_usd(source)):
            raise
        sc = _read_composed(Path(path), Path(source))
    sc = attach_baked_ao(sc, path)  # a glTF side-car's <mesh>_ao meshes, exactly
    keep = {i for i, m in enumerate(sc.meshes) if m.name.endswith(OUTLINE_SUFFIX) or is_baked_ao(m)}
    if keep and len(keep) < len(sc.meshes):
        sc = Scene(
            sc.meshes,
            tuple(n for n in sc.nodes if n.mesh is None or n.mesh in keep),
            source=str(path),
            up_axis=sc.up_axis,
            meters_per_unit=sc.meters_per_unit,
        )
    if not any(
        n.mesh is not None and sc.meshes[n.mesh].n_faces and not is_baked_ao(sc.meshes[n.mesh])
        for n in sc.nodes
    ):
        raise InputError(f"{path}: holds no outline mesh")
    return sc


def _is_usd(path: str | os.PathLike) -> bool:
    return format_for(Path(path)).name == "usd"


def _read_composed(sidecar: Path, source: Path) -> Scene:
    """The stage of ``sidecar`` over ``source``: both as sublayers of a temporary layer."""
    with tempfile.TemporaryDirectory(prefix="outlinebake-compose-") as tmp:
        layer = Path(tmp) / "composed.usda"
        layer.write_text(
            "#usda 1.0\n(\n    subLayers = [\n        @"
            f"{sidecar.resolve().as_posix()}@,\n        @"
            f"{source.resolve().as_posix()}@\n    ]\n)\n",
            encoding="utf-8",
        )
        return read_scene(layer)
