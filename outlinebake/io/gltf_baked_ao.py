"""The baked AO meshes (``<mesh>_ao``) of a glTF side-car, with their accessibility exact.

trimesh reads ``COLOR_0`` as 8-bit vertex colours; the renderer's self-occlusion
test (:mod:`outlinebake.core.bakeao`) wants the float32 values the bake wrote.
:func:`attach_baked_ao` reads them from the GLB's own accessors and attaches them
to the scene's meshes of the same name, where the positions agree vertex for vertex.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.bakeao import AO_ATTRIBUTE, AO_SUFFIX
from ..core.mesh import Scene
from .gltf_check import split_glb

__all__ = ["attach_baked_ao"]

_FLOAT = 5126
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _accessor(doc: dict, binary: bytes, index: int) -> np.ndarray | None:
    """A tightly packed float accessor of the BIN chunk, or None for anything else."""
    acc = doc["accessors"][index]
    width = _WIDTH.get(acc.get("type"))
    if (
        acc.get("componentType") != _FLOAT
        or width is None
        or "bufferView" not in acc
        or acc.get("sparse") is not None
    ):
        return None
    view = doc["bufferViews"][acc["bufferView"]]
    if view.get("buffer", 0) != 0 or view.get("byteStride", 4 * width) != 4 * width:
        return None
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    count = int(acc["count"])
    if start + 4 * width * count > len(binary):
        return None
    return np.frombuffer(binary, "<f4", count * width, start).reshape(count, width)


def attach_baked_ao(scene: Scene, path: str | Path) -> Scene:
    """``scene`` (read from the GLB side-car ``path``) with ``COLOR_0`` attached to its
    ``<mesh>_ao`` meshes; unchanged for any other file or when nothing matches."""
    path = Path(path)
    if path.suffix.lower() != ".glb" or not any(m.name.endswith(AO_SUFFIX) for m in scene.meshes):
        return scene
    doc, binary = split_glb(path, path.read_bytes())
    if binary is None:
        return scene
    found: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for m in doc.get("meshes", []):
        name, prims = m.get("name", ""), m.get("primitives", [])
        if not name.endswith(AO_SUFFIX) or len(prims) != 1:
            continue
        attrs = prims[0].get("attributes", {})
        if AO_ATTRIBUTE not in attrs or "POSITION" not in attrs:
            continue
        pos = _accessor(doc, binary, attrs["POSITION"])
        col = _accessor(doc, binary, attrs[AO_ATTRIBUTE])
        if pos is not None and col is not None and col.shape[1] == 3:
            found[name] = (pos, col)
    if not found:
        return scene
    meshes = []
    for mesh in scene.meshes:
        hit = found.get(mesh.name)
        if (
            hit is not None
            and len(hit[0]) == mesh.n_vertices
            and np.allclose(
                hit[0],
                mesh.vertices,
                rtol=0,
                atol=1e-6 * max(1.0, float(np.abs(mesh.vertices).max(initial=0.0))),
            )
        ):
            mesh = mesh.replace(attributes={AO_ATTRIBUTE: np.array(hit[1], np.float32)})
        meshes.append(mesh)
    return scene.replace_meshes(meshes)
