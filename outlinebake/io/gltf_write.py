"""A small, deterministic glTF 2.0 writer (``.glb`` and ``.gltf`` with an embedded buffer).

Written here rather than through trimesh so that the output is exactly what
OdSSAO side-cars need and nothing else: the scene's node hierarchy with names
and matrices, one mesh per scene mesh (shared meshes stay shared), POSITION as
float32 with min/max, uint32 indices, optional per-vertex attributes, and
``extras`` on the asset, the nodes and the meshes. The same scene always gives
the same bytes.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..core.mesh import Scene

_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def _json_safe(value: Any) -> Any:
    """Plain JSON types (numpy scalars and arrays become numbers and lists, NaN becomes null)."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if np.isfinite(f) else None
    if isinstance(value, Path):
        return value.as_posix()
    return value


class _Buffer:
    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, data: np.ndarray, component: int, target: int, *, minmax: bool) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        pad = (-self.length) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.length += pad
        self.views.append(
            {"buffer": 0, "byteOffset": self.length, "byteLength": len(raw), "target": target}
        )
        self.chunks.append(raw)
        self.length += len(raw)
        width = 1 if data.ndim == 1 else data.shape[1]
        acc: dict = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": int(len(data) if data.ndim > 1 else data.size),
            "type": _TYPES[width],
        }
        if minmax:
            d = data.reshape(len(data), -1)
            conv = float if component == _FLOAT else int
            acc["min"] = [conv(x) for x in d.min(axis=0)]
            acc["max"] = [conv(x) for x in d.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.chunks)


def _matrix(t: np.ndarray) -> list[float] | None:
    if np.allclose(t, np.eye(4), rtol=0, atol=0):
        return None
    return [float(x) for x in np.asarray(t, np.float64).flatten(order="F")]  # column-major


def gltf_document(scene: Scene, *, extras: dict | None = None) -> tuple[dict, bytes]:
    """The glTF JSON document and its binary buffer for ``scene``."""
    buf = _Buffer()
    meshes, mesh_index = [], {}
    for i, mesh in enumerate(scene.meshes):
        if mesh.n_faces == 0:
            continue
        pos = buf.add(mesh.vertices.astype(np.float32), _FLOAT, _ARRAY_BUFFER, minmax=True)
        attrs = {"POSITION": pos}
        for key in sorted(mesh.attributes):
            a = np.asarray(mesh.attributes[key])
            attrs[key] = buf.add(
                a.astype(np.float32), _FLOAT, _ARRAY_BUFFER, minmax=key.startswith("_")
            )
        idx = buf.add(
            mesh.faces.reshape(-1).astype(np.uint32), _UINT, _ELEMENT_ARRAY_BUFFER, minmax=False
        )
        entry: dict = {
            "name": mesh.name or f"mesh_{i}",
            "primitives": [{"attributes": attrs, "indices": idx, "mode": 4}],
        }
        if mesh.metadata.get("extras"):
            entry["extras"] = _json_safe(mesh.metadata["extras"])
        mesh_index[i] = len(meshes)
        meshes.append(entry)

    # nodes: one per path component, in first-seen order (ancestors before children)
    world = {n.path: n for n in scene.nodes}
    nodes: list[dict] = []
    node_of: dict[str, int] = {}
    roots: list[int] = []

    def nearest_world(path: str) -> np.ndarray:
        p = path
        while "/" in p.strip("/"):
            p = p.rsplit("/", 1)[0]
            if p in world:
                return world[p].transform
        return np.eye(4)

    def ensure(path: str) -> int:
        if path in node_of:
            return node_of[path]
        parent = path.rsplit("/", 1)[0]
        parent_idx = ensure(parent) if parent else None
        entry: dict = {"name": path.rsplit("/", 1)[-1]}
        node = world.get(path)
        if node is not None:
            m = _matrix(np.linalg.inv(nearest_world(path)) @ node.transform)
            if m is not None:
                entry["matrix"] = m
            if node.mesh is not None and node.mesh in mesh_index:
                entry["mesh"] = mesh_index[node.mesh]
        node_of[path] = len(nodes)
        nodes.append(entry)
        if parent_idx is None:
            roots.append(node_of[path])
        else:
            nodes[parent_idx].setdefault("children", []).append(node_of[path])
        return node_of[path]

    for node in scene.nodes:
        ensure(node.path if node.path.startswith("/") else "/" + node.path)

    doc: dict = {"asset": {"version": "2.0", "generator": f"outlinebake {__version__}"}}
    if extras:
        doc["asset"]["extras"] = _json_safe(extras)
    doc["scene"] = 0
    doc["scenes"] = [{"nodes": roots}]
    doc["nodes"] = nodes
    if meshes:
        doc["meshes"] = meshes
        doc["accessors"] = buf.accessors
        doc["bufferViews"] = buf.views
        doc["buffers"] = [{"byteLength": buf.length}]
    return doc, buf.bytes()


def write_gltf(path: Path, scene: Scene, *, extras: dict | None = None) -> None:
    """Write ``.glb`` (binary) or ``.gltf`` (JSON, buffer embedded as a data URI)."""
    doc, binary = gltf_document(
        scene, extras=extras if extras is not None else scene.metadata.get("extras")
    )
    if Path(path).suffix.lower() == ".gltf":
        if binary:
            doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
                binary
            ).decode("ascii")
        Path(path).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        return
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    binary += b"\0" * ((-len(binary)) % 4)
    chunks = struct.pack("<I4s", len(js), b"JSON") + js
    if binary:
        chunks += struct.pack("<I4s", len(binary), b"BIN\0") + binary
    header = struct.pack("<4sII", b"glTF", 2, 12 + len(chunks))
    Path(path).write_bytes(header + chunks)
