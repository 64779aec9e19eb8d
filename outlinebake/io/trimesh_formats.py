"""glTF 2.0, OBJ, PLY, STL and OFF through trimesh, with no silent processing.

trimesh is always called with ``process=False``: nothing is merged, dropped
or re-ordered behind the user's back (``check`` must see the file as it is).
A ``.gltf`` whose buffers or images point outside its folder, or to the
network, is refused before anything is loaded.
"""

from __future__ import annotations

import io
import json
import logging
import re
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..core.mesh import Mesh, Node, Scene
from ..errors import ReadError
from .gltf_write import write_gltf
from .registry import Format, register_format

log = logging.getLogger(__name__)


def _check_gltf_uris(path: Path) -> None:
    """Refuse external references that leave the file's folder or need the network."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ReadError(path, "not a glTF JSON file (not UTF-8 text)") from exc
    except json.JSONDecodeError as exc:
        raise ReadError(path, f"not a glTF JSON file: {exc.msg} at line {exc.lineno}") from exc
    if not isinstance(doc, dict) or "asset" not in doc:
        raise ReadError(path, "not a glTF file: no 'asset' object")
    folder = path.parent.resolve()
    for kind in ("buffers", "images"):
        for i, item in enumerate(doc.get(kind) or []):
            uri = item.get("uri") if isinstance(item, dict) else None
            if not uri or uri.startswith("data:"):
                continue
            low = uri.lower()
            if "://" in low or low.startswith(("//", "file:")):
                raise ReadError(path, f"{kind}[{i}] uri '{uri}' points to the network or an "
                                "absolute location; refused (only files beside the .gltf are read)")
            target = (folder / unquote(uri)).resolve()
            if target != folder and folder not in target.parents:
                raise ReadError(path, f"{kind}[{i}] uri '{uri}' leaves the folder of the file; "
                                "refused (no path traversal)")
            if kind == "buffers" and not target.is_file():
                raise ReadError(path, f"buffers[{i}] file '{uri}' is missing")


def _node_path(graph, node: str) -> str:
    parents = graph.transforms.parents
    names = [node]
    seen = {node}
    while names[-1] in parents:
        parent = parents[names[-1]]
        if parent == graph.base_frame or parent in seen:
            break
        seen.add(parent)
        names.append(parent)
    return "/" + "/".join(str(n).replace("/", "_") for n in reversed(names))


def read_trimesh(path: Path) -> Scene:
    """Read a file trimesh understands into a :class:`Scene` (instancing kept)."""
    import trimesh

    suffix = path.suffix.lower()
    if suffix == ".gltf":
        _check_gltf_uris(path)
    file_type = suffix.lstrip(".")
    with open(path, "rb") as fh:
        data = fh.read()
    loaded = trimesh.load_scene(io.BytesIO(data), file_type=file_type, process=False,
                                resolver=trimesh.resolvers.FilePathResolver(str(path))
                                if suffix in (".gltf", ".obj") else None)
    meshes: list[Mesh] = []
    index: dict[str, int] = {}
    skipped = []
    for name, geom in loaded.geometry.items():
        if not isinstance(geom, trimesh.Trimesh):
            skipped.append(name)
            continue
        faces = np.asarray(geom.faces)
        index[name] = len(meshes)
        meshes.append(Mesh(str(name), np.asarray(geom.vertices, np.float64),
                           faces.astype(np.int64).reshape(-1, 3)))
    nodes = []
    graph = loaded.graph
    # every node of the hierarchy, also those that only carry a transform, so
    # that writers can reproduce names and local transforms exactly
    for node in sorted(graph.nodes, key=_natural_key):
        if node == graph.base_frame:
            continue
        transform, geom_name = graph.get(node)
        if geom_name is not None and geom_name not in index:
            geom_name = None  # a point cloud or path: keep the node, drop the geometry
        nodes.append(Node(_node_path(graph, node), np.asarray(transform, np.float64),
                          index.get(geom_name) if geom_name is not None else None))
    nodes.sort(key=lambda n: _natural_key(n.path))
    meta = {"format": file_type}
    if skipped:
        meta["skipped_geometry"] = skipped
        log.debug("%s: skipped %d non-triangle geometries", path, len(skipped))
    return Scene(tuple(meshes), tuple(nodes), source=str(path), up_axis="Y",
                 meters_per_unit=1.0, metadata=meta)


def _natural_key(s: str) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(s))]


def write_single(path: Path, scene: Scene) -> None:
    """Write a single-mesh format: all nodes concatenated in world space."""
    import trimesh

    mesh = scene.flattened()
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    file_type = path.suffix.lower().lstrip(".")
    kwargs = {"include_normals": False, "include_texture": False} if file_type == "obj" else {}
    data = tm.export(file_type=file_type, **kwargs)
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


for _name, _suffixes, _desc, _writer in [
    ("gltf", (".gltf", ".glb"), "glTF 2.0, JSON + buffers or binary (trimesh reads, "
     "outlinebake writes)", write_gltf),
    ("obj", (".obj",), "Wavefront OBJ (trimesh)", write_single),
    ("ply", (".ply",), "Stanford PLY, ASCII or binary (trimesh)", write_single),
    ("stl", (".stl",), "STL, ASCII or binary (trimesh)", write_single),
    ("off", (".off",), "Object File Format (trimesh)", write_single),
]:
    register_format(Format(_name, _suffixes, _desc, reader=read_trimesh, writer=_writer))
