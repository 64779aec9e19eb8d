"""An extent in scene units is an extent in the world: a mesh under a scaled node
(a glTF in centimetres under a 0.01 node, a KHR_mesh_quantization mesh, the
virtual city's buildings at 0.0002-0.38) gets an outline that clears it by the
extent where it is drawn, not by the extent in its own units."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import asset, cube_mesh, rot_z
from test_ladder import assert_encloses

from outlinebake.cli import main
from outlinebake.core.mesh import Mesh, Node, Scene, transform_points
from outlinebake.core.scene_outline import SceneOutlineOptions, node_scale, outline_scene
from outlinebake.io import read_scene, write_scene
from outlinebake.io.level import mixed_extents, sidecar_extents
from outlinebake.io.sidecars import load_outlines
from outlinebake.outlines import bake_outlines


def _node(t: np.ndarray, mesh: int | None = 0, path: str = "/n") -> Node:
    return Node(path, t, mesh)


def _scaled(sx: float, sy: float | None = None, sz: float | None = None) -> np.ndarray:
    t = np.eye(4)
    t[0, 0], t[1, 1], t[2, 2] = sx, sx if sy is None else sy, sx if sz is None else sz
    return t


def world(scene: Scene, index: int = 0) -> Mesh:
    """Mesh ``index`` of ``scene`` placed by its first node (the world it is seen in)."""
    node = scene.nodes_of(index)[0]
    m = scene.meshes[index]
    f = m.faces[:, ::-1] if np.linalg.det(node.transform[:3, :3]) < 0 else m.faces
    return Mesh(m.name, transform_points(m.vertices, node.transform), f)


def test_node_scale_is_the_least_stretch_of_the_nodes():
    assert node_scale([]) == 1.0
    assert node_scale([_node(rot_z(37.0))]) == 1.0  # a rotation's float noise is 1
    mirrored = _scaled(-1.0, 1.0, 1.0)
    mirrored[:3, 3] = (5.0, 0.0, 0.0)
    assert node_scale([_node(mirrored)]) == 1.0
    assert node_scale([_node(_scaled(0.01))]) == pytest.approx(0.01, rel=1e-12)
    assert node_scale([_node(rot_z(30.0) @ _scaled(2.0, 0.5, 3.0))]) == pytest.approx(0.5)
    # instances: the least of them; a node that flattens the mesh draws nothing
    nodes = [_node(_scaled(0.2)), _node(_scaled(0.05)), _node(_scaled(0.0)), _node(_scaled(4.0))]
    assert node_scale(nodes) == pytest.approx(0.05)
    assert node_scale([_node(_scaled(0.0))]) == 1.0
    assert node_scale([_node(np.full((4, 4), np.nan))]) == 1.0


@pytest.mark.parametrize(
    "transform",
    [_scaled(0.01), rot_z(20.0) @ _scaled(0.02, 0.01, 0.05), _scaled(-0.01, 0.01, 0.01)],
    ids=["uniform", "anisotropic", "mirrored"],
)
def test_an_outline_clears_a_scaled_mesh_by_the_extent_in_the_world(transform):
    """A 100-unit cube under a node that scales it to about a metre, outlined with an
    extent of 0.1 scene units: every point of the placed cube lies inside the placed
    outline and at least a quarter of 0.1 from it (at the old, unscaled extent it was
    0.1 of the cube's own units out: 0.001 in the world)."""
    scene = Scene(meshes=(cube_mesh("c", 100.0),), nodes=(_node(transform),))
    res = outline_scene(scene, SceneOutlineOptions(extent=0.1))
    m = res.meshes[0]
    assert m.scale == pytest.approx(node_scale(scene.nodes))
    assert m.extent == pytest.approx(0.1)
    assert m.to_dict()["extent"] == pytest.approx(0.1)
    assert m.report is not None and m.report.extent == pytest.approx(0.1 / m.scale)
    assert_encloses(world(res.outlines), world(scene), clearance=0.25 * 0.1)


def test_every_instance_is_cleared_by_the_least_scaled_one():
    mesh = cube_mesh("c", 10.0)
    far = _scaled(0.5)
    far[:3, 3] = (40.0, 0.0, 0.0)
    scene = Scene(meshes=(mesh,), nodes=(_node(_scaled(0.1), path="/a"), _node(far, path="/b")))
    outlines = bake_outlines(scene, 0.2)
    for node in scene.nodes:
        placed = Scene(meshes=scene.meshes, nodes=(node,))
        shell = Scene(meshes=outlines.meshes, nodes=(node,))
        assert_encloses(world(shell), world(placed), clearance=0.25 * 0.2)


def test_bake_of_the_khronos_duck_at_an_extent_in_scene_units(tmp_path):
    """The Duck's mesh is in centimetres under a 0.01 node: bake --extent 0.05 (scene
    units, a fiftieth of its 2.5 diagonal) writes an outline about 0.05 from it in the
    world and records the extent in scene units, with the node's scale beside it."""
    src = asset("c_khronos_duck/Duck.gltf")
    report = tmp_path / "r.json"
    out = tmp_path / "out"
    args = ["bake", str(src), "-o", str(out), "--extent", "0.05", "--no-config", "-q"]
    assert main([*args, "--report", str(report)]) == 0
    entry = json.loads(report.read_text())["assets"][0]["meshes"][0]
    assert entry["extent"] == pytest.approx(0.05)
    assert entry["node_scale"] == pytest.approx(0.01, rel=1e-6)
    source = read_scene(src)
    outline = load_outlines(out / "Duck.outline.glb", src)
    placed, shell = world(source), world(outline)
    # the outline reaches out about the extent beyond the duck's box in the world
    grow = np.max(shell.vertices, axis=0) - np.max(placed.vertices, axis=0)
    assert np.all(grow > 0.25 * 0.05) and np.all(grow < 3 * 0.05), grow
    assert_encloses(shell, placed, clearance=0.0)


def test_a_level_bake_of_a_scaled_file_records_scene_units(tmp_path):
    """Two files of one level, one of them under a 0.01 node: the side-cars record one
    extent (no mixed-extent warning) and both outlines clear by it in the world."""
    root = tmp_path / "level"
    root.mkdir()
    write_scene(root / "plain.glb", Scene.single(cube_mesh("a", 1.0)))
    t = _scaled(0.01)
    t[:3, 3] = (3.0, 0.0, 0.0)
    write_scene(root / "cm.glb", Scene(meshes=(cube_mesh("b", 100.0),), nodes=(_node(t),)))
    out = tmp_path / "out"
    assert main(["bake", str(root), "-o", str(out), "--extent", "0.1", "-j", "1", "-q"]) == 0
    records = [sidecar_extents(out / f"{name}.outline.glb") for name in ("plain", "cm")]
    assert [r.mesh_extents for r in records] == [(pytest.approx(0.1),)] * 2
    assert mixed_extents(records) is None
    for name in ("plain", "cm"):
        src = read_scene(root / f"{name}.glb")
        shell = load_outlines(out / f"{name}.outline.glb", root / f"{name}.glb")
        assert_encloses(world(shell), world(src), clearance=0.25 * 0.1)
