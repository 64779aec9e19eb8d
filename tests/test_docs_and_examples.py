"""Docs that are generated stay current; examples run and check their own results."""

from __future__ import annotations

import runpy
import subprocess
import sys

from conftest import EXAMPLES, ROOT


def test_generated_reference_pages_are_current():
    res = subprocess.run([sys.executable, str(ROOT / "tools" / "gen_docs.py"), "--check"],
                         capture_output=True, text=True)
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
    for name in ("integrated_normals", "vertex_offsets", "outline_shell", "check_mesh",
                 "repair_mesh", "bake_assets", "read_scene", "write_scene"):
        assert callable(getattr(ob, name))
    import importlib
    assert importlib.import_module("outlinebake.bake").bake is ob.bake_assets


def test_make_scenes_example_reproduces_the_committed_scenes(tmp_path):
    ns = runpy.run_path(str(EXAMPLES / "make_scenes.py"))
    written = ns["main"](tmp_path)
    assert [p.name for p in written] == ["desert_city.glb", "temple.glb", "corridor.glb"]
    for p in written:
        assert p.read_bytes() == (EXAMPLES / "scenes" / p.name).read_bytes(), p.name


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
    assert [c[:2] for c in commands] == [["outlinebake", "bake"], ["outlinebake", "preview"],
                                         ["outlinebake", "bench"]]
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    monkeypatch.chdir(tmp_path)
    bake, preview, bench = (c[1:] for c in commands)
    assert main(bake) == 0
    assert main(preview) == 0 and (tmp_path / "temple.png").is_file()
    small = bench[:bench.index("--size")] + ["--size", "160x112", "--repeat", "1",
                                              "--reference-samples", "4"] + \
        bench[bench.index("-o"):]
    assert main(small) == 0
    assert (tmp_path / "build" / "bench" / "results.md").is_file()
    md = (tmp_path / "build" / "bench" / "results.md").read_text()
    for scene in ("desert_city.glb", "temple.glb", "corridor.glb"):
        assert f"| {scene} | concave=ignore |" in md
