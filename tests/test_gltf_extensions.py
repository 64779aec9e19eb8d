"""glTF as real pipelines write it: quantized positions (KHR_mesh_quantization),
Draco-compressed meshes, GPU instancing, meshopt-compressed buffers. Each is read as
the specification describes it, or refused with a plain reason; none is read as
zeros or at the wrong size."""

from __future__ import annotations

import base64
import sys

import numpy as np
import pytest
import trimesh
from conftest import cube_mesh
from test_hardening import gltf_doc, write_gltf_doc
from test_ladder import assert_encloses
from test_node_scale import world

from outlinebake.cli import main
from outlinebake.core.mesh import Scene
from outlinebake.errors import ReadError
from outlinebake.io import read_scene
from outlinebake.io.sidecars import load_outlines


def _with_buffer(doc: dict, data: bytes) -> int:
    """Append ``data`` as a buffer and one bufferView over it; the view's index."""
    doc["buffers"].append(
        {
            "byteLength": len(data),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
        }
    )
    doc["bufferViews"].append(
        {"buffer": len(doc["buffers"]) - 1, "byteOffset": 0, "byteLength": len(data)}
    )
    return len(doc["bufferViews"]) - 1


@pytest.mark.parametrize("component, dtype, top", [(5122, np.int16, 32767), (5121, np.uint8, 255)])
def test_normalized_integer_positions_are_divided_out(tmp_path, component, dtype, top):
    """A normalized integer POSITION means the integer over the type's largest value
    (trimesh reads the raw integers: 32767 times too large for int16). The outline is
    written in the same units, so an engine that reads the file as glTF says finds it
    around the mesh."""
    c = cube_mesh("q", 1.0)
    unit = np.asarray(c.vertices) - np.min(c.vertices, axis=0)  # 0..1
    q = np.round(unit * top).astype(dtype)
    doc = gltf_doc(unit, c.faces)
    view = _with_buffer(doc, q.tobytes())
    doc["accessors"][0] = {
        "bufferView": view,
        "componentType": component,
        "normalized": True,
        "count": len(q),
        "type": "VEC3",
        "min": [0, 0, 0],
        "max": [top] * 3,
    }
    doc["nodes"] = [{"mesh": 0, "name": "m", "scale": [2.0, 2.0, 2.0]}]
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_mesh_quantization"]
    p = write_gltf_doc(tmp_path / "quantized.gltf", doc)
    m = read_scene(p).meshes[0]
    np.testing.assert_allclose(np.min(m.vertices, axis=0), 0.0)
    np.testing.assert_allclose(np.max(m.vertices, axis=0), 1.0)
    out = tmp_path / "out"
    assert main(["bake", str(p), "-o", str(out), "--extent", "0.1", "--no-config", "-q"]) == 0
    shell = load_outlines(out / "quantized.outline.glb", p)
    assert_encloses(world(shell), world(read_scene(p)), clearance=0.25 * 0.1)


def test_gpu_instances_become_child_nodes_and_each_gets_its_outline(tmp_path):
    """EXT_mesh_gpu_instancing draws the node's mesh once per instance (and not at the
    node itself): three crates, three child nodes, three placed outlines."""
    c = cube_mesh("crate", 1.0)
    doc = gltf_doc(c.vertices, c.faces, nodes=[{"mesh": 0, "name": "crates"}])
    t = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0]], np.float32)
    s = np.array([[1, 1, 1], [2, 2, 2], [0.5, 0.5, 0.5]], np.float32)
    accessors = []
    for arr in (t, s):
        accessors.append(len(doc["accessors"]))
        doc["accessors"].append(
            {
                "bufferView": _with_buffer(doc, arr.tobytes()),
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
            }
        )
    doc["nodes"][0]["translation"] = [10.0, 0.0, 0.0]
    doc["nodes"][0]["extensions"] = {
        "EXT_mesh_gpu_instancing": {
            "attributes": {"TRANSLATION": accessors[0], "SCALE": accessors[1]}
        }
    }
    doc["extensionsUsed"] = ["EXT_mesh_gpu_instancing"]
    p = write_gltf_doc(tmp_path / "crates.gltf", doc)
    scene = read_scene(p)
    drawn = [n for n in scene.nodes if n.mesh is not None]
    assert [n.path for n in drawn] == [f"/crates/crates_instance{k}" for k in range(3)]
    np.testing.assert_allclose([n.transform[:3, 3] for n in drawn], t + [10.0, 0.0, 0.0])
    np.testing.assert_allclose([np.diag(n.transform)[:3] for n in drawn], s)
    out = tmp_path / "out"
    assert main(["bake", str(p), "-o", str(out), "--extent", "0.1", "--no-config", "-q"]) == 0
    outlines = load_outlines(out / "crates.outline.glb", p)
    placed = [n for n in outlines.nodes if n.mesh is not None]
    assert len(placed) == 3
    for node, src in zip(placed, drawn):
        shell = Scene(outlines.meshes, (node,))
        assert_encloses(world(shell), world(Scene(scene.meshes, (src,))), clearance=0.025)


def _draco_glb(tmp_path):
    pytest.importorskip("DracoPy")
    ball = trimesh.creation.icosphere(2)
    sc = trimesh.Scene()
    sc.add_geometry(ball, node_name="ball")
    p = tmp_path / "ball.glb"
    p.write_bytes(trimesh.exchange.gltf.export_glb(sc, extension_draco=True))
    return p, ball


def test_a_draco_compressed_mesh_is_decoded(tmp_path):
    p, ball = _draco_glb(tmp_path)
    m = read_scene(p).meshes[0]
    assert m.n_faces == len(ball.faces)
    # Draco quantizes positions (to 1/2^14 of the box here), nothing more
    np.testing.assert_allclose(
        np.sort(m.vertices, axis=0), np.sort(ball.vertices, axis=0), atol=1e-3
    )


def test_draco_without_dracopy_is_refused_not_read_as_zeros(tmp_path, monkeypatch):
    p, _ = _draco_glb(tmp_path)
    monkeypatch.setitem(sys.modules, "DracoPy", None)  # import DracoPy now fails
    with pytest.raises(ReadError, match="Draco-compressed.*pip install DracoPy"):
        read_scene(p)


def test_meshopt_compressed_buffers_are_refused_with_the_reason(tmp_path):
    c = cube_mesh()
    doc = gltf_doc(c.vertices, c.faces)
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["EXT_meshopt_compression"]
    doc["buffers"].append(
        {"byteLength": 1024, "extensions": {"EXT_meshopt_compression": {"fallback": True}}}
    )
    p = write_gltf_doc(tmp_path / "packed.gltf", doc)
    with pytest.raises(ReadError, match="EXT_meshopt_compression, which outlinebake cannot decode"):
        read_scene(p)
