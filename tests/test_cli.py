"""The CLI in process (``main([...])``) and once through the installed console script."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT, asset, cube_mesh

from outlinebake import __version__
from outlinebake.cli import main
from outlinebake.core.mesh import Mesh, Scene
from outlinebake.io import read_scene, write_scene


@pytest.fixture
def work(tmp_path, monkeypatch):
    """An empty project folder as the working directory (no config above it)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _write(path, mesh: Mesh):
    write_scene(path, Scene.single(mesh))
    return path


def _holed(name="holed"):
    c = cube_mesh(name)
    return c.replace(faces=c.faces[1:])


def run_json(capsys, *argv) -> tuple[int, dict]:
    code = main([*argv, "--format", "json"])
    return code, json.loads(capsys.readouterr().out)


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"outlinebake {__version__}"


@pytest.mark.parametrize("cmd", [[], ["check"], ["repair"], ["formats"]])
def test_help_explains_with_an_example(capsys, cmd):
    assert main([*cmd, "--help"]) == 0
    out = capsys.readouterr().out
    assert "example" in out and "outlinebake" in out


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_usage_error_is_exit_2(capsys):
    assert main(["check"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("outlinebake: error:") and "Traceback" not in err


def test_clean_file_exits_0(work, capsys):
    p = _write(work / "cube.glb", cube_mesh())
    assert main(["check", str(p)]) == 0
    assert "ok" in capsys.readouterr().out


def test_findings_exit_1_and_exit_zero(work, capsys):
    p = _write(work / "holed.obj", _holed())
    assert main(["check", str(p)]) == 1
    assert "OB001" in capsys.readouterr().out
    assert main(["check", str(p), "--exit-zero"]) == 0


def test_fail_on_and_rule_override(work, capsys):
    p = _write(work / "holed.obj", _holed())
    assert main(["check", str(p), "--rule", "OB001=warning"]) == 0
    assert (
        main(["check", str(p), "--rule", "open-boundary-edge=warning", "--fail-on", "warning"]) == 1
    )
    assert main(["check", str(p), "--rule", "OB999=off"]) == 2
    capsys.readouterr()


def test_json_report_shape(work, capsys):
    p = _write(work / "holed.obj", _holed())
    code, doc = run_json(capsys, "check", str(p))
    assert code == 1
    assert set(doc) >= {"version", "files"}
    (f,) = doc["files"]
    (m,) = f["meshes"]
    (finding,) = m["findings"]
    assert finding["code"] == "OB001" and finding["count"] == 3
    assert {"code", "severity", "message", "count", "locations"} <= set(finding)


def test_folders_and_globs_and_bad_files_in_one_run(work, capsys):
    (work / "sub").mkdir()
    _write(work / "sub" / "a.glb", cube_mesh())
    _write(work / "sub" / "b.stl", _holed())
    (work / "sub" / "broken.obj").write_bytes(b"")
    (work / "sub" / "notes.txt").write_text("not a mesh")
    code, doc = run_json(capsys, "check", "sub", "*.nothing*", "missing.glb")
    assert code == 2  # unreadable input wins over findings
    by = {f["path"]: f for f in doc["files"]}
    assert by["sub/a.glb"]["error"] is None and by["sub/b.stl"]["meshes"][0]["findings"]
    assert "empty" in by["sub/broken.obj"]["error"]
    assert by["missing.glb"]["error"] == "no such file or folder"
    assert "matches no mesh files" in by["*.nothing*"]["error"]
    assert "sub/notes.txt" not in by


def test_glob_pattern(work, capsys):
    (work / "a" / "b").mkdir(parents=True)
    _write(work / "a" / "b" / "deep.glb", cube_mesh())
    code, doc = run_json(capsys, "check", "a/**/*.glb")
    assert code == 0 and [f["path"] for f in doc["files"]] == ["a/b/deep.glb"]


def test_bad_input_is_one_line_without_traceback(work, capsys):
    v = cube_mesh().vertices.copy()
    v[0] = np.nan
    p = work / "nan.obj"
    p.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in v)
        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in cube_mesh().faces)
    )
    junk = work / "junk.glb"
    junk.write_bytes(b"garbage" * 20)
    good = _write(work / "good.glb", cube_mesh())
    code = main(["check", str(p), str(junk), str(good)])
    out = capsys.readouterr()
    assert code == 2
    assert "OB008" in out.out and "junk.glb" in out.out and "Traceback" not in out.out + out.err
    assert "good.glb" in out.out


def test_sarif_and_junit_outputs(work, capsys):
    p = _write(work / "holed.glb", _holed())
    assert main(["check", str(p), "--format", "sarif", "-o", "r.sarif"]) == 1
    sarif = json.loads((work / "r.sarif").read_text())
    assert sarif["version"] == "2.1.0"
    assert sarif["runs"][0]["results"][0]["ruleId"] == "OB001"
    assert main(["check", str(p), "--format", "junit", "-o", "r.xml"]) == 1
    root = ET.parse(work / "r.xml").getroot()
    assert root.find(".//testcase/failure").get("type") == "OB001"
    assert main(["check", str(p), "--format", "github"]) == 1
    assert capsys.readouterr().out.startswith("::error file=holed.glb")


def test_config_overrides_rooms_and_unknown_keys(work, capsys):
    (work / "rooms").mkdir()
    inward = cube_mesh("hall")
    inward = inward.replace(faces=inward.faces[:, ::-1])
    _write(work / "rooms" / "hall.glb", inward)
    _write(work / "hall.glb", inward)
    (work / "pyproject.toml").write_text(
        '[project]\nname = "game"\n\n[tool.outlinebake]\n'
        '[[tool.outlinebake.overrides]]\npaths = ["rooms/**"]\nclass = "room"\n'
    )
    code, doc = run_json(capsys, "check", ".")
    by = {f["path"]: f for f in doc["files"]}
    assert by["rooms/hall.glb"]["meshes"][0]["findings"] == []
    assert by["rooms/hall.glb"]["meshes"][0]["class"] == "room"
    assert by["hall.glb"]["meshes"][0]["findings"][0]["code"] == "OB005"
    assert code == 1
    # --class on the command line wins
    assert main(["check", ".", "--class", "room"]) == 0
    capsys.readouterr()
    (work / "outlinebake.toml").write_text("[check]\nweld-tolerence = 1e-5\n")
    assert main(["check", "."]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'weld-tolerence'" in err and "weld-tolerance" in err


def test_config_check_options_and_rules(work, capsys):
    _write(work / "holed.glb", _holed())
    (work / "outlinebake.toml").write_text(
        'fail-on = "warning"\n[rules]\nopen-boundary-edge = "info"\n[check]\nmax-locations = 1\n'
    )
    code, doc = run_json(capsys, "check", "holed.glb")
    (finding,) = doc["files"][0]["meshes"][0]["findings"]
    assert finding["severity"] == "info" and len(finding["locations"]) == 1
    assert code == 0
    assert main(["check", "holed.glb", "--no-config"]) == 1
    capsys.readouterr()


def test_baseline_suppresses_known_findings_only(work, capsys):
    p = _write(work / "holed.glb", _holed())
    assert main(["check", str(p), "--write-baseline", "base.json"]) == 0
    assert main(["check", str(p), "--baseline", "base.json"]) == 0
    # a worse mesh (more open edges) fails again
    c = cube_mesh("holed")
    _write(p, c.replace(faces=c.faces[3:]))
    assert main(["check", str(p), "--baseline", "base.json"]) == 1
    assert main(["check", str(p), "--baseline", "missing.json"]) == 2
    capsys.readouterr()


def test_output_file_is_written_atomically(work, capsys):
    p = _write(work / "cube.glb", cube_mesh())
    assert main(["check", str(p), "--format", "json", "-o", "report.json"]) == 0
    assert json.loads((work / "report.json").read_text())["files"][0]["error"] is None
    assert sorted(x.name for x in work.iterdir()) == ["cube.glb", "report.json"]


def test_repair_command(work, capsys):
    src = _write(work / "holed.obj", _holed())
    before = src.read_bytes()
    assert main(["repair", str(src), "-o", "fixed.glb", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["written"] and src.read_bytes() == before
    assert main(["check", "fixed.glb"]) == 0
    capsys.readouterr()


def test_repair_in_place_keeps_a_backup(work, capsys):
    src = _write(work / "holed.obj", _holed())
    before = src.read_bytes()
    assert main(["repair", str(src), "--in-place"]) == 0
    assert (work / "holed.obj.bak").read_bytes() == before
    assert main(["check", str(src)]) == 0
    capsys.readouterr()


def test_repair_refusal_is_exit_1_and_writes_nothing(work, capsys):
    src = _write(work / "holed.obj", _holed())
    assert (
        main(["repair", str(src), "-o", "out.obj", "--max-deviation", "1e-9", "--no-fill-holes"])
        == 1
    )
    assert not (work / "out.obj").exists()
    assert "not repaired" in capsys.readouterr().out


def test_repair_usage_errors(work, capsys):
    src = _write(work / "c.obj", cube_mesh())
    assert main(["repair", str(src)]) == 2
    assert main(["repair", str(src), "-o", "x.fbx"]) == 2
    assert "writable formats" in capsys.readouterr().err


def test_formats_command(capsys):
    assert main(["formats", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} >= {"gltf", "obj", "usd"}


def test_examples_folder_is_clean(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(["check", "examples/"]) == 0, capsys.readouterr().out


def test_quick_start_bake_of_the_examples(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the repository's pyproject marks examples/assets/rooms as rooms
    out = tmp_path / "outlines"
    code = main(
        ["bake", "examples/", "-o", str(out), "-j", "1", "--cache-dir", str(tmp_path / "cache")]
    )
    assert code == 0, capsys.readouterr().out
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.outline.*"))
    assert names == [
        "assets/Box.outline.glb",
        "assets/Box.outline.usda",
        "assets/rooms/hall.outline.glb",
        "assets/rooms/hall.outline.usda",
        "assets/spot.outline.glb",
        "assets/spot.outline.usda",
        "scenes/corridor.outline.glb",
        "scenes/corridor.outline.usda",
        "scenes/desert_city.outline.glb",
        "scenes/desert_city.outline.usda",
        "scenes/temple.outline.glb",
        "scenes/temple.outline.usda",
    ]


def test_real_assets_through_the_cli(work, capsys):
    code, doc = run_json(
        capsys, "check", str(asset("d_trimesh_soup/soup.stl")), str(asset("c_spot_cow/spot.obj"))
    )
    assert code == 1
    by = {f["path"].rsplit("/", 1)[-1]: f for f in doc["files"]}
    assert by["spot.obj"]["meshes"][0]["findings"] == []
    assert "OB001" in {x["code"] for x in by["soup.stl"]["meshes"][0]["findings"]}


def test_installed_console_script(tmp_path):
    assert shutil.which("outlinebake"), "pip install . puts the outlinebake script on PATH"
    p = _write(tmp_path / "holed.glb", _holed())
    env = {**os.environ, "NO_COLOR": "1"}
    res = subprocess.run(
        ["outlinebake", "check", str(p), "--format", "json"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    assert res.returncode == 1, res.stderr
    assert json.loads(res.stdout)["files"][0]["meshes"][0]["findings"][0]["code"] == "OB001"
    res = subprocess.run(
        [sys.executable, "-m", "outlinebake", "--version"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert res.returncode == 0 and __version__ in res.stdout


def test_read_back_of_repaired_examples_is_possible():
    assert read_scene(EXAMPLES / "assets" / "spot.obj").n_faces == 5856


@pytest.mark.parametrize(("flag", "method"), [("union", "offset-union"), ("auto", "offset-union")])
def test_bake_wrap_method_flag_reaches_the_wrap(work, flag, method):
    # a wavy open sheet of 18 faces: capping its border would double its area, so
    # bake wraps it; 18 faces is under union-faces, so auto takes the union too
    x, y = np.meshgrid(np.linspace(0, 1, 4), np.linspace(0, 1, 4))
    v = np.stack([x.ravel(), y.ravel(), 0.2 * np.sin(3 * x.ravel())], 1)
    idx = np.arange(16).reshape(4, 4)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    f = np.concatenate([np.stack(t, -1).reshape(-1, 3) for t in ((a, b, c), (a, c, d))])
    p = _write(work / "sheet.glb", Mesh("sheet", v, f))
    code = main(["bake", str(p), "-o", "out", "--wrap-method", flag, "--report", "r.json"])
    assert code == 0
    (mesh,) = json.loads((work / "r.json").read_text())["assets"][0]["meshes"]
    assert mesh["rung"] == "wrap" and mesh["method"] == method


def test_bake_names_the_files_of_other_3d_formats_it_leaves_out(tmp_path, capsys):
    """A folder of FBX exports bakes nothing: the summary says why, and the report
    lists them (textures and buffers beside the meshes are not mentioned)."""
    from outlinebake.io import write_scene

    src = tmp_path / "art"
    (src / "props").mkdir(parents=True)
    write_scene(src / "cube.glb", Scene.single(cube_mesh("cube")))
    for name in ("props/crate.fbx", "props/barrel.FBX", "rig.blend"):
        (src / name).write_bytes(b"not read")
    (src / "props" / "crate.png").write_bytes(b"a texture")
    report = tmp_path / "report.json"
    args = ["bake", str(src), "-o", str(tmp_path / "out"), "--report", str(report)]
    assert main([*args, "--no-config"]) == 0
    out = capsys.readouterr().out
    assert "note: 3 file(s) in 3D formats outlinebake does not read were not baked" in out
    assert "(1 .blend, 2 .fbx)" in out and "png" not in out
    listed = json.loads(report.read_text())["not_read"]
    assert sorted(Path(p).name for p in listed) == ["barrel.FBX", "crate.fbx", "rig.blend"]
