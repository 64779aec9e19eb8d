"""``outlinebake outline`` and ``outlinebake normals`` from the command line."""

from __future__ import annotations

import json

import numpy as np
from conftest import cube_mesh

from outlinebake.cli import main
from outlinebake.core.check import check_mesh
from outlinebake.core.mesh import Scene
from outlinebake.io import read_scene, write_scene


def test_outline_command_writes_an_enclosing_closed_shell(tmp_path, capsys):
    src = tmp_path / "cube.obj"
    write_scene(src, Scene.single(cube_mesh()))
    out = tmp_path / "cube.outline.glb"
    assert main(["outline", str(src), "-o", str(out), "--extent", "0.1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (rep,) = doc["meshes"]
    assert doc["ok"] and rep["inside_all"] and rep["closed"]
    assert abs(rep["extent"] - 0.1) < 1e-12
    assert abs(rep["min_clearance"] - 1.0) < 1e-6  # miter: every face exactly extent away
    shell = read_scene(out).meshes[0]
    assert check_mesh(shell).findings == ()
    np.testing.assert_allclose(np.abs(shell.vertices).max(axis=0), 0.6, atol=1e-6)


def test_outline_command_paper_offsets(tmp_path, capsys):
    src = tmp_path / "cube.obj"
    write_scene(src, Scene.single(cube_mesh()))
    out = tmp_path / "o.glb"
    assert (
        main(
            ["outline", str(src), "-o", str(out), "--extent", "0.1", "--offset", "paper", "--json"]
        )
        == 0
    )
    (rep,) = json.loads(capsys.readouterr().out)["meshes"]
    assert abs(rep["min_clearance"] - 1 / np.sqrt(3)) < 1e-6


def test_normals_command_writes_unit_normals_shared_by_split_vertices(tmp_path, capsys):
    c = cube_mesh()
    v = c.vertices[c.faces.reshape(-1)]  # hard-edged export: each face its own vertices
    split = c.replace(vertices=v, faces=np.arange(len(v)).reshape(-1, 3))
    src = tmp_path / "split.glb"
    write_scene(src, Scene.single(split))
    out = tmp_path / "split.normals.glb"
    assert main(["normals", str(src), "-o", str(out), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["meshes"]
    assert row["vertices"] == 36 and row["welded_vertices"] == 8
    from test_bake import parse_glb

    doc, binary = parse_glb(out.read_bytes())
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    assert set(attrs) == {"POSITION", "NORMAL", "_OUTLINE_OFFSET"}

    def accessor(i):
        acc = doc["accessors"][i]
        view = doc["bufferViews"][acc["bufferView"]]
        return np.frombuffer(binary, np.float32, acc["count"] * 3, view["byteOffset"]).reshape(
            -1, 3
        )

    pos, n, off = (accessor(attrs[k]) for k in ("POSITION", "NORMAL", "_OUTLINE_OFFSET"))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)
    np.testing.assert_allclose(n, np.sign(pos) / np.sqrt(3), atol=1e-6)  # no cracks
    np.testing.assert_allclose(off, np.sign(pos), atol=1e-6)  # miter: (+-1, +-1, +-1)
