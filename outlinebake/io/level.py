"""A level made of many files, read as one scene.

Game levels come as folders of parts (the Crytek Sponza: 381 OBJ files in world
space). :func:`read_level` reads each file and concatenates their meshes and
nodes into one :class:`~outlinebake.core.mesh.Scene`: every node path is
prefixed by its file's path relative to the level's folder (``/models/a.obj/a``),
so nodes stay apart and a side-car's nodes find their source's
(:func:`combine_scenes` does the same for the side-cars), and mesh names are
kept unique. A level needs one extent in scene units for all its files;
:func:`sidecar_extents` and :func:`mixed_extents` tell when side-cars were baked
with a per-file ``extent-rel`` instead.
"""

from __future__ import annotations

import json
import logging
import math
import os
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.mesh import Node, Scene
from ..errors import InputError, ReadError

log = logging.getLogger(__name__)


def level_prefix(file: str | os.PathLike, base: str | os.PathLike | None) -> str:
    """The node-path prefix of ``file`` in a level: ``/`` and its path relative to
    ``base`` (its name alone when it does not lie under ``base``)."""
    f = Path(file)
    rel: Path | None = None
    if base is not None:
        try:
            rel = f.resolve().relative_to(Path(base).resolve())
        except ValueError:
            rel = None
    return "/" + (rel.as_posix() if rel is not None and str(rel) != "." else f.name)


def combine_scenes(parts: Sequence[tuple[str, Scene]], *, source: str = "") -> Scene:
    """One scene of several: ``(prefix, scene)`` pairs, meshes and nodes concatenated.

    Each node path becomes ``prefix + path``; a mesh whose name another part already
    used is renamed ``PREFIX:NAME`` (``#k`` appended if that is taken too). Up axis
    and units must agree (an :class:`InputError` names the first file that differs).
    """
    meshes, nodes, names = [], [], set()
    up, mpu, first = None, None, ""
    for prefix, sc in parts:
        if up is None:
            up, mpu, first = sc.up_axis, sc.meters_per_unit, prefix
        elif sc.up_axis != up or abs(sc.meters_per_unit - mpu) > 1e-9 * max(abs(mpu), 1e-300):
            raise InputError(
                f"{prefix.lstrip('/')}: up axis {sc.up_axis}, {sc.meters_per_unit:g} "
                f"m per unit, but {first.lstrip('/')} has {up}, {mpu:g}: the files "
                "of a level must share their axes and units"
            )
        offset = len(meshes)
        for m in sc.meshes:
            name = m.name
            if name in names:
                name = f"{prefix.lstrip('/')}:{m.name}"
                k = 2
                while name in names:
                    name, k = f"{prefix.lstrip('/')}:{m.name}#{k}", k + 1
            names.add(name)
            meshes.append(m if name == m.name else m.replace(name=name))
        for n in sc.nodes:
            nodes.append(
                Node(
                    prefix.rstrip("/") + (n.path if n.path.startswith("/") else "/" + n.path),
                    n.transform,
                    None if n.mesh is None else n.mesh + offset,
                )
            )
    return Scene(
        tuple(meshes),
        tuple(nodes),
        source=source,
        up_axis=up or "Y",
        meters_per_unit=1.0 if mpu is None else mpu,
        metadata={"level": [p for p, _ in parts]},
    )


def level_name(inputs: Sequence[str | os.PathLike], n_files: int) -> str:
    """How a level is named in reports: its inputs and the number of files."""
    shown = ", ".join(str(p) for p in inputs[:3]) + (", ..." if len(inputs) > 3 else "")
    return f"{shown} ({n_files} {'file' if n_files == 1 else 'files'})"


def read_level(
    sources: Iterable[str | os.PathLike | tuple[Path, Path]],
    *,
    base: str | os.PathLike | None = None,
    source: str = "",
) -> Scene:
    """Read several mesh files as one scene (a level).

    ``sources``: files, or ``(file, base)`` pairs as
    :func:`~outlinebake.bake.discover_sources` gives them (``base``: the folder the
    file's relative path is taken from; ``base=`` serves files given alone, and
    defaults to their common folder). Node paths are prefixed by that relative path
    (:func:`level_prefix`), mesh names kept unique (:func:`combine_scenes`).
    Raises :class:`~outlinebake.errors.ReadError` for a file that cannot be read.
    """
    from .registry import read_scene

    pairs = [(Path(s[0]), Path(s[1])) if isinstance(s, tuple) else (Path(s), None) for s in sources]
    if not pairs:
        raise InputError("the level holds no mesh files")
    if base is None and any(b is None for _, b in pairs):
        try:
            base = os.path.commonpath([str(f.resolve().parent) for f, _ in pairs])
        except ValueError:
            base = None
    parts = [(level_prefix(f, b if b is not None else base), read_scene(f)) for f, b in pairs]
    return combine_scenes(
        parts, source=source or level_name([str(f) for f, _ in pairs], len(pairs))
    )


# --------------------------------------------------------------------------- extents


@dataclass(frozen=True)
class SidecarExtent:
    """What a glTF side-car records about its extent: the option it was baked with
    (``extent`` in scene units, or ``extent_rel`` of each mesh's diagonal when that is
    unset) and each outline mesh's extent (``extras.outlinebake.extent``)."""

    path: str
    option_extent: float | None
    option_extent_rel: float | None
    mesh_extents: tuple[float, ...]

    @property
    def per_file(self) -> bool:
        """Baked with a relative extent (no ``extent`` in scene units)."""
        return self.option_extent is None and bool(self.mesh_extents)


def _gltf_json(path: Path) -> dict:
    with open(path, "rb") as fh:
        head = fh.read(12)
        if head[:4] != b"glTF":
            return json.loads(head + fh.read())
        length = struct.unpack("<I", fh.read(4))[0]
        if fh.read(4) != b"JSON":
            raise ValueError("the first chunk is not JSON")
        return json.loads(fh.read(length))


def sidecar_extents(path: str | os.PathLike) -> SidecarExtent | None:
    """The extents a side-car (``.outline.glb`` / ``.gltf``, or a USD layer) records;
    ``None`` for another format or a file without outlinebake's facts."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".usd", ".usda", ".usdc"):
        prov, metas = _usd_facts(p)
    elif suffix in (".glb", ".gltf"):
        prov, metas = _gltf_facts(p)
    else:
        return None
    opts = (prov.get("options") or {}).get("outline") or {}
    ext = [float(e) for e in (m.get("extent") for m in metas) if isinstance(e, (int, float))]
    if not prov and not ext:
        return None
    num = lambda v: float(v) if isinstance(v, (int, float)) else None  # noqa: E731
    return SidecarExtent(str(p), num(opts.get("extent")), num(opts.get("extent_rel")), tuple(ext))


def _gltf_facts(p: Path) -> tuple[dict, list[dict]]:
    """A glTF side-car's ``asset.extras.outlinebake`` and each mesh's
    ``extras.outlinebake``."""
    try:
        doc = _gltf_json(p)
    except (OSError, ValueError, struct.error) as exc:
        raise ReadError(p, f"cannot read its glTF header: {exc}") from None
    prov = ((doc.get("asset") or {}).get("extras") or {}).get("outlinebake") or {}
    metas = [((m.get("extras") or {}).get("outlinebake") or {}) for m in doc.get("meshes") or []]
    return prov, metas


def _usd_facts(p: Path) -> tuple[dict, list[dict]]:
    """A USD side-car's ``customLayerData["outlinebake"]`` and each outline prim's
    ``customData["outlinebake"]``."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(p))
    if layer is None:
        raise ReadError(p, "cannot open it as a USD layer")
    metas: list[dict] = []

    def visit(path) -> None:
        spec = layer.GetPrimAtPath(path) if path.IsPrimPath() else None
        if spec is not None and spec.name.endswith("_outline"):
            metas.append(dict(spec.customData.get("outlinebake") or {}))

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return dict(layer.customLayerData.get("outlinebake") or {}), metas


def mixed_extents(records: Sequence[SidecarExtent], *, rel_tol: float = 1e-6) -> str | None:
    """A warning when the side-cars of one level record different extents and some were
    baked with a per-file ``extent-rel``; ``None`` when the level is consistent.

    (Outlines baked with one ``--extent`` may still record slightly larger extents
    where a shell was rebuilt to gain clearance: that is not mixing.)
    """
    rel = [r for r in records if r.per_file]
    if len(records) < 2 or not rel:
        return None
    values = [e for r in records for e in r.mesh_extents]
    if not values:
        return None
    lo, hi = min(values), max(values)
    if hi - lo <= rel_tol * max(abs(hi), 1e-300):
        return None
    return (
        f"the side-cars of this level record different extents ({lo:.4g} to {hi:.4g} "
        f"scene units; {len(rel)} of {len(records)} files were baked with a per-file "
        "extent-rel): a level needs one extent for all its files; bake it with "
        "--extent R (the AO radius in scene units) and verify with --radius R"
    )


def one_extent(records: Sequence[SidecarExtent], *, rel_tol: float = 1e-6) -> float | None:
    """The one extent (scene units) every mesh of these side-cars records, or None when
    they record none or several (a per-mesh ``extent-rel`` bake): the AO radius the
    outlines were baked for."""
    values = [e for r in records for e in r.mesh_extents if math.isfinite(e) and e > 0]
    if not values:
        return None
    lo, hi = min(values), max(values)
    return hi if hi - lo <= rel_tol * hi else None


def warn_mixed_extents(records: Sequence[SidecarExtent]) -> str | None:
    """Log :func:`mixed_extents`'s warning (once per call) and return it."""
    msg = mixed_extents(records)
    if msg:
        log.warning("%s", msg)
    return msg
