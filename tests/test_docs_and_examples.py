"""Docs that are generated stay current; examples run and check their own results."""

from __future__ import annotations

import runpy
import subprocess
import sys

from conftest import EXAMPLES, ROOT


def test_generated_reference_pages_are_current():
    res = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "gen_docs.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_check_and_repair_example(capsys):
    summary = runpy.run_path(str(EXAMPLES / "check_and_repair.py"))["main"]()
    assert summary["holes_filled"] >= 1
    assert "after: clean" in capsys.readouterr().out


def test_make_room_example_reproduces_the_committed_room(tmp_path, monkeypatch):
    ns = runpy.run_path(str(EXAMPLES / "make_room.py"))
    out = tmp_path / "hall.obj"
    monkeypatch.setitem(ns["main"].__globals__, "OUT", out)
    ns["main"]()
    assert out.read_bytes() == (EXAMPLES / "assets" / "rooms" / "hall.obj").read_bytes()


def test_readme_quick_start_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = 'pip install ".[test]" && python -m pytest'
    assert f"pip install . && outlinebake bake examples/ -o build/outlines\n{test_cmd}\n" in readme
    assert [line for line in ci.splitlines() if line.strip() == test_cmd] == [test_cmd]


def test_rule_links_in_sarif_have_anchors():
    text = (ROOT / "docs" / "rules.md").read_text()
    from outlinebake.core.check import RULES

    for code in RULES:
        assert f'<a id="{code.lower()}"></a>' in text


def test_public_api_is_exported():
    import outlinebake as ob

    for name in ob.__all__:
        assert hasattr(ob, name), name
    for name in (
        "integrated_normals",
        "vertex_offsets",
        "outline_shell",
        "check_mesh",
        "repair_mesh",
        "bake_assets",
        "read_scene",
        "write_scene",
    ):
        assert callable(getattr(ob, name))
    import importlib

    assert importlib.import_module("outlinebake.bake").bake is ob.bake_assets


#: meshes of make_scenes.py that a third-party library builds (trimesh's subdivision,
#: manifold3d's boolean): their triangles may change with its version, so where they
#: differ they are compared by properties; the rooms among them face inwards
THIRD_PARTY_MESHES = {"ground", "hall", "pillar", "wall_panel", "corridor"}
THIRD_PARTY_PREFIXES = ("house_",)
ROOMS = {"hall", "corridor"}
#: their triangle count may differ from the committed one by this fraction (manifold3d
#: 4.0 merges coplanar triangles that 3.x kept: 4,768 triangles against 5,440)
TRIANGLE_COUNT_TOLERANCE = 0.25


def assert_same_solid(new, old, mesh_class: str) -> None:
    """``new`` is the committed ``old`` mesh by its properties: closed and oriented
    (no check errors as ``mesh_class``), the same bounding box, area and volume (to
    the float32 the file stores), every corner and face centre of each on the
    other's surface, and a triangle count within TRIANGLE_COUNT_TOLERANCE."""
    import numpy as np

    import outlinebake as ob
    from outlinebake.core.check import CheckOptions
    from outlinebake.core.clearance import measure_clearance

    for m in (new, old):
        rep = ob.check_mesh(m, CheckOptions(mesh_class=mesh_class))
        assert not [f.code for f in rep.findings if f.severity.value == "error"], m.name
    diag = float(np.linalg.norm(np.ptp(old.vertices, axis=0)))
    tol = 1e-6 * diag  # float32 coordinates
    np.testing.assert_allclose(new.vertices.min(axis=0), old.vertices.min(axis=0), atol=tol)
    np.testing.assert_allclose(new.vertices.max(axis=0), old.vertices.max(axis=0), atol=tol)

    def area_volume(m):
        a, b, c = (m.vertices[m.faces[:, k]] for k in range(3))
        cr = np.cross(b - a, c - a)
        return 0.5 * np.linalg.norm(cr, axis=1).sum(), np.einsum("ij,ij->", a, cr) / 6.0

    for x, y in zip(area_volume(new), area_volume(old)):
        assert abs(x - y) <= 1e-5 * abs(y), (new.name, x, y)
    for a, b in ((new, old), (old, new)):
        points = np.concatenate([a.vertices, a.vertices[a.faces].mean(axis=1)])
        c = measure_clearance(b.vertices, b.faces, points, sign="pseudonormal")
        assert np.abs(c).max() <= tol, (a.name, float(np.abs(c).max()))
    assert abs(new.n_faces - old.n_faces) <= TRIANGLE_COUNT_TOLERANCE * old.n_faces


def test_make_scenes_example_reproduces_the_committed_scenes(tmp_path):
    """The scenes make_scenes.py writes are the committed ones: outlinebake's own output
    (node tree, names, transforms, its own meshes, the file bytes of a scene whose
    meshes all match) exactly; the meshes a third-party library builds by properties."""
    import numpy as np

    import outlinebake as ob

    ns = runpy.run_path(str(EXAMPLES / "make_scenes.py"))
    written = ns["main"](tmp_path)
    assert [p.name for p in written] == ["desert_city.glb", "temple.glb", "corridor.glb"]
    for p in written:
        committed = EXAMPLES / "scenes" / p.name
        new, old = ob.read_scene(p), ob.read_scene(committed)
        assert [(n.path, n.mesh) for n in new.nodes] == [(n.path, n.mesh) for n in old.nodes]
        for a, b in zip(new.nodes, old.nodes):
            np.testing.assert_array_equal(a.transform, b.transform, err_msg=a.path)
        assert [m.name for m in new.meshes] == [m.name for m in old.meshes]
        same = True
        for a, b in zip(new.meshes, old.meshes):
            if a.name in THIRD_PARTY_MESHES or a.name.startswith(THIRD_PARTY_PREFIXES):
                exact = (
                    a.vertices.shape == b.vertices.shape
                    and a.faces.shape == b.faces.shape
                    and np.array_equal(a.vertices, b.vertices)
                    and np.array_equal(a.faces, b.faces)
                )
                if not exact:
                    same = False
                    assert_same_solid(a, b, "room" if a.name in ROOMS else "object")
                continue
            np.testing.assert_array_equal(a.vertices, b.vertices, err_msg=a.name)
            np.testing.assert_array_equal(a.faces, b.faces, err_msg=a.name)
        if same:  # the same meshes: our writer writes the same bytes
            assert p.read_bytes() == committed.read_bytes(), p.name
    # and twice the same bytes whatever the third-party meshes are
    again = ns["main"](tmp_path / "again")
    assert [p.read_bytes() for p in again] == [p.read_bytes() for p in written]


def test_examples_readme_commands_run(tmp_path, monkeypatch, capsys):
    """The three commands of examples/README.md, as written, on the committed scenes
    (the bench at a smaller size and fewer frames to keep the suite quick)."""
    import re
    import shlex
    import shutil

    from outlinebake.cli import main

    text = (EXAMPLES / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
    commands = [shlex.split(line) for line in block.strip().splitlines()]
    assert [c[:2] for c in commands] == [
        ["outlinebake", "bake"],
        ["outlinebake", "preview"],
        ["outlinebake", "bench"],
    ]
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    monkeypatch.chdir(tmp_path)
    bake, preview, bench = (c[1:] for c in commands)
    assert main(bake) == 0
    assert main(preview) == 0 and (tmp_path / "temple.png").is_file()
    small = (
        bench[: bench.index("--size")]
        + ["--size", "160x112", "--repeat", "1", "--reference-samples", "4"]
        + bench[bench.index("-o") :]
    )
    assert main(small) == 0
    assert (tmp_path / "build" / "bench" / "results.md").is_file()
    md = (tmp_path / "build" / "bench" / "results.md").read_text()
    for scene in ("desert_city.glb", "temple.glb", "corridor.glb"):
        assert f"| {scene} | concave=ignore |" in md
