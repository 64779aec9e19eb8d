"""Readers and writers: round trips of every format, the registry, bad input."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from conftest import asset, cube_mesh

from outlinebake.core.mesh import Mesh, Node, Scene
from outlinebake.errors import ReadError, UnknownFormatError, WriteError
from outlinebake.io import (
    atomic_path,
    format_for,
    formats,
    read_scene,
    readable_suffixes,
    write_scene,
)


def _tri_sets(mesh: Mesh, transform=None) -> set:
    transform = np.eye(4) if transform is None else transform
    v = mesh.vertices @ transform[:3, :3].T + transform[:3, 3]
    return {tuple(sorted(tuple(np.round(v[i], 5)) for i in f)) for f in mesh.faces}


def _world_triangles(scene: Scene) -> set:
    out = set()
    for node in scene.nodes:
        if node.mesh is not None:
            out |= _tri_sets(scene.meshes[node.mesh], node.transform)
    return out


def test_registry_lists_every_format():
    names = {f.name for f in formats()}
    assert {"gltf", "obj", "ply", "stl", "off", "usd"} <= names
    assert set(readable_suffixes()) >= {
        "glb",
        "gltf",
        "obj",
        "off",
        "ply",
        "stl",
        "usd",
        "usda",
        "usdc",
        "usdz",
    }


def test_unknown_suffix_lists_the_readable_formats(tmp_path):
    with pytest.raises(UnknownFormatError) as err:
        format_for(tmp_path / "chair.fbx")
    msg = str(err.value)
    assert "chair.fbx" in msg and "unknown format 'fbx'" in msg
    assert "glb, gltf, obj, off, ply, stl, usd, usda, usdc, usdz" in msg


def test_suffix_is_case_insensitive(tmp_path):
    assert format_for("A.GLB").name == "gltf"


@pytest.mark.parametrize(
    "suffix", [".glb", ".gltf", ".obj", ".ply", ".stl", ".off", ".usda", ".usdc", ".usdz"]
)
def test_round_trip_single_mesh(tmp_path, suffix):
    cube = cube_mesh("crate")
    path = tmp_path / f"crate{suffix}"
    write_scene(path, Scene.single(cube))
    back = read_scene(path)
    assert back.n_faces == 12
    assert _world_triangles(back) == _tri_sets(cube)
    for m in back.meshes:
        assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64


@pytest.mark.parametrize("suffix", [".glb", ".gltf", ".usda"])
def test_round_trip_keeps_hierarchy_and_instancing(tmp_path, suffix):
    cube = cube_mesh("crate")
    t1 = np.eye(4)
    t1[:3, 3] = [2, 0, 0]
    t2 = np.diag([1.0, 2.0, 1.0, 1.0])
    t2[:3, 3] = [0, 5, 0]
    scene = Scene(
        (cube,), (Node("/yard", np.eye(4), None), Node("/yard/a", t1, 0), Node("/yard/b", t2, 0))
    )
    path = tmp_path / f"yard{suffix}"
    write_scene(path, scene)
    back = read_scene(path)
    # glTF keeps a shared mesh shared; the USD writer writes one Mesh prim per node
    assert len(back.meshes) == (2 if suffix == ".usda" else 1)
    placed = {n.name: n for n in back.nodes if n.mesh is not None}
    assert set(placed) == {"a", "b"}
    np.testing.assert_allclose(placed["a"].transform, t1, atol=1e-6)
    np.testing.assert_allclose(placed["b"].transform, t2, atol=1e-6)
    assert placed["a"].path.endswith("yard/a")


def test_write_is_atomic_and_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "x.glb"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("disk full")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.glb"]


def test_write_into_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(WriteError, match="folder does not exist"):
        write_scene(tmp_path / "nope" / "x.glb", Scene.single(cube_mesh()))


def test_obj_is_read_without_processing(tmp_path):
    # two coincident vertices must stay two (process=False); a degenerate face stays.
    # (trimesh's OBJ reader keeps only vertices that faces reference.)
    p = tmp_path / "t.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nv 5 5 5\nf 1 2 3\nf 4 3 2\nf 1 1 2\n")
    mesh = read_scene(p).meshes[0]
    assert mesh.n_vertices == 4 and mesh.n_faces == 3


def test_non_indexed_gltf_is_read():
    scene = read_scene(asset("b_trimesh_3storybuilding_noindices/no_indices_3storybuilding.glb"))
    assert scene.n_faces == 72 and len(scene.meshes) == 3


def test_gltf_box_hierarchy():
    scene = read_scene(asset("c_khronos_box/Box.gltf"))
    assert scene.n_faces == 12
    (node,) = [n for n in scene.nodes if n.mesh is not None]
    # Box.gltf rotates its root node by -90 degrees about X (Z-up to Y-up)
    np.testing.assert_allclose(node.transform[:3, :3] @ [0, 0, 1], [0, 1, 0], atol=1e-6)


def _gltf(tmp_path, uri: str):
    p = tmp_path / "evil.gltf"
    p.write_text(
        json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": uri, "byteLength": 36}]})
    )
    return p


@pytest.mark.parametrize(
    "uri",
    [
        "../secret.bin",
        "/etc/passwd",
        "http://example.com/a.bin",
        "https://example.com/a.bin",
        "file:///etc/passwd",
        "sub/../../x.bin",
        "%2e%2e/x.bin",
    ],
)
def test_gltf_uris_that_leave_the_folder_are_refused(tmp_path, uri):
    with pytest.raises(ReadError, match="refused"):
        read_scene(_gltf(tmp_path, uri))


def test_gltf_missing_buffer_is_named(tmp_path):
    with pytest.raises(ReadError, match="buffers\\[0\\] file 'gone.bin' is missing"):
        read_scene(_gltf(tmp_path, "gone.bin"))


@pytest.mark.parametrize(
    "name,data,reason",
    [
        ("empty.obj", b"", "file is empty"),
        ("empty.glb", b"", "file is empty"),
        ("junk.glb", b"this is not a glb file at all" * 10, "not a readable gltf file"),
        ("junk.gltf", b"{ not json", "not a glTF JSON file"),
        ("png.stl", b"\x89PNG\r\n\x1a\n" + b"\0" * 200, "not a readable stl file"),
        ("junk.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2", "not a readable"),
    ],
)
def test_broken_files_give_one_clear_reason(tmp_path, name, data, reason):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(ReadError) as err:
        read_scene(p)
    assert reason in str(err.value)
    assert str(p) in str(err.value)
    assert "\n" not in str(err.value)


def test_truncated_glb(tmp_path):
    src = tmp_path / "ok.glb"
    write_scene(src, Scene.single(cube_mesh()))
    data = src.read_bytes()
    cut = tmp_path / "cut.glb"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ReadError, match="cut.glb"):
        read_scene(cut)


def test_binary_stl_header_claiming_more_triangles_than_present(tmp_path):
    p = tmp_path / "short.stl"
    p.write_bytes(b"\0" * 80 + struct.pack("<I", 1000) + b"\0" * 50)
    with pytest.raises(ReadError):
        read_scene(p)


def test_file_without_triangles_is_refused(tmp_path):
    p = tmp_path / "points.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(ReadError, match="holds no triangles"):
        read_scene(p)


def test_missing_file(tmp_path):
    with pytest.raises(ReadError, match="no such file"):
        read_scene(tmp_path / "nope.obj")
