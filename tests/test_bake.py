"""``bake``: side-cars for real assets, determinism across workers, the cache, bad input."""

from __future__ import annotations

import json
import os
import shutil
import struct

import numpy as np
import pytest
import trimesh
from conftest import EXAMPLES, asset, cube_mesh, tetra_mesh

from outlinebake import bake as bake_mod
from outlinebake.bake import bake, sidecar_stem
from outlinebake.cli import main
from outlinebake.core.clearance import measure_clearance
from outlinebake.core.mesh import Node, Scene
from outlinebake.io import read_scene, write_scene

CLOSED_ASSETS = [
    "c_khronos_box/Box.gltf",
    "c_khronos_duck/Duck.gltf",
    "c_spot_cow/spot.obj",
    "d_assimp_box_bad_normals/BoxBadNormals.glb",
    "e_openusd_lefthanded_mesh/lefthandedMesh.usda",
    "e_usdwg_chess_knight_usdc/Knight_geom.usd",
]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Bake runs keep their default cache in the working directory: keep it out of the repo."""
    monkeypatch.chdir(tmp_path)


# ------------------------------------------------------------------ a glTF validity check


def parse_glb(data: bytes) -> tuple[dict, bytes]:
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    jlen, jtype = struct.unpack_from("<I4s", data, 12)
    assert jtype == b"JSON" and jlen % 4 == 0
    doc = json.loads(data[20 : 20 + jlen])
    binary = b""
    if 20 + jlen < len(data):
        blen, btype = struct.unpack_from("<I4s", data, 20 + jlen)
        assert btype == b"BIN\0" and blen % 4 == 0
        binary = data[28 + jlen : 28 + jlen + blen]
    return doc, binary


def validate_gltf(doc: dict, binary: bytes) -> None:
    """The Khronos validator's structural and accessor-bounds rules that apply to side-cars."""
    assert doc["asset"]["version"] == "2.0"
    sizes = {5126: 4, 5125: 4, 5123: 2, 5121: 1}
    widths = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    views = doc.get("bufferViews", [])
    if views:
        assert doc["buffers"][0]["byteLength"] <= len(binary)
    for v in views:
        assert v["byteOffset"] % 4 == 0 and v["byteOffset"] + v["byteLength"] <= len(binary)
    arrays = []
    for acc in doc.get("accessors", []):
        view = views[acc["bufferView"]]
        n = acc["count"] * widths[acc["type"]]
        assert n * sizes[acc["componentType"]] <= view["byteLength"]
        dtype = {5126: np.float32, 5125: np.uint32}[acc["componentType"]]
        a = np.frombuffer(binary, dtype, n, view["byteOffset"]).reshape(acc["count"], -1)
        assert np.all(np.isfinite(a))
        if "min" in acc:
            np.testing.assert_array_equal(a.min(axis=0), np.float32(acc["min"]))
            np.testing.assert_array_equal(a.max(axis=0), np.float32(acc["max"]))
        arrays.append(a)
    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            pos = doc["accessors"][prim["attributes"]["POSITION"]]
            assert pos["type"] == "VEC3" and pos["componentType"] == 5126 and "min" in pos
            idx = arrays[prim["indices"]]
            assert idx.size % 3 == 0 and idx.max() < pos["count"]
            assert views[pos["bufferView"]]["target"] == 34962
            assert views[doc["accessors"][prim["indices"]]["bufferView"]]["target"] == 34963
    # a node hierarchy is a forest: every node has at most one parent, no cycles
    parents: dict[int, int] = {}
    for i, node in enumerate(doc.get("nodes", [])):
        for c in node.get("children", []):
            assert c not in parents and c != i
            parents[c] = i
        if "matrix" in node:
            assert len(node["matrix"]) == 16
        if "mesh" in node:
            assert 0 <= node["mesh"] < len(doc["meshes"])
    for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        assert root not in parents


def _world(scene: Scene) -> dict[str, np.ndarray]:
    return {n.name: n.transform for n in scene.nodes if n.mesh is not None}


# ------------------------------------------------------------------ real assets


@pytest.mark.parametrize("rel", CLOSED_ASSETS, ids=[c.split("/")[0] for c in CLOSED_ASSETS])
def test_real_assets_bake_and_load_back(tmp_path, rel):
    src_dir = asset(rel).parent
    work = tmp_path / "src"
    shutil.copytree(src_dir, work)
    source = work / asset(rel).name
    run = bake([source], out_dir=tmp_path / "out", cache_dir=tmp_path / "cache")
    (result,) = run.results
    assert result.status == "built", result.error
    glb, usd = (
        tmp_path / "out" / f"{sidecar_stem(source)}.outline.glb",
        tmp_path / "out" / f"{sidecar_stem(source)}.outline.usda",
    )
    assert glb.is_file() and usd.is_file()
    validate_gltf(*parse_glb(glb.read_bytes()))
    src_scene = read_scene(source)
    back = read_scene(glb)
    # same node names and world transforms as the source, in trimesh too
    src_world = _world(src_scene)
    for name, t in _world(back).items():
        if name.endswith("_ao") and name not in src_world:
            continue  # a baked self-occlusion, drawn by a child node (self-ao)
        np.testing.assert_allclose(t, src_world[name], atol=1e-6)
    loaded = trimesh.load_scene(glb)
    assert set(src_world) <= set(loaded.graph.nodes)
    # every outline encloses its source mesh
    for i, mesh in enumerate(src_scene.meshes):
        if not src_scene.nodes_of(i):
            continue
        shell = next(m for m in back.meshes if m.name == f"{mesh.name}_outline")
        pts = np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)])
        assert measure_clearance(shell.vertices, shell.faces, pts).min() > 0
    # provenance
    doc, _ = parse_glb(glb.read_bytes())
    prov = doc["asset"]["extras"]["outlinebake"]
    assert prov["source"]["name"] == source.name and len(prov["source"]["sha256"]) == 64
    assert all("outlinebake" in m["extras"] for m in doc["meshes"])
    from pxr import Usd

    stage = Usd.Stage.Open(str(usd))
    assert any(p.GetTypeName() == "Mesh" for p in stage.TraverseAll())  # under overs


def test_an_outline_that_does_not_enclose_fails_the_asset_and_writes_nothing(tmp_path):
    """Paper offsets (the unit average) cut into a sharp tetrahedron: its outline does not
    enclose it, so with --strict the asset fails with the reason and no side-car is
    written; by default the mesh takes the wrap and says why."""
    from outlinebake.bake import BakeOptions
    from outlinebake.core.outline import OutlineOptions

    src = tmp_path / "tetra.glb"
    write_scene(src, Scene.single(tetra_mesh("tetra")))
    (r,) = bake(
        [src], outline_options=OutlineOptions(offset="paper"), bake_options=BakeOptions(strict=True)
    ).results
    assert r.status == "failed" and "does not enclose" in r.error
    assert not list(tmp_path.glob("*.outline.*"))
    (r,) = bake([src], outline_options=OutlineOptions(offset="paper")).results
    assert r.status == "built"
    assert r.meshes[0]["rung"] == "wrap" and "could not be proven" in r.meshes[0]["reason"]
    (r,) = bake([src], force=True).results  # miter offsets keep every face extent away
    assert r.status == "built" and r.meshes[0]["rung"] == "shell"


def test_instancing_is_kept(tmp_path):
    t = np.eye(4)
    t[:3, 3] = [3, 0, 0]
    src = tmp_path / "yard.glb"
    write_scene(
        src,
        Scene(
            (cube_mesh("crate"),),
            (Node("/yard", np.eye(4)), Node("/yard/a", np.eye(4), 0), Node("/yard/b", t, 0)),
        ),
    )
    (r,) = bake([src], cache_dir=tmp_path / "c").results
    assert r.status == "built" and r.meshes[0]["nodes"] == 2
    doc, _ = parse_glb((tmp_path / "yard.outline.glb").read_bytes())
    assert len(doc["meshes"]) == 1
    assert [n["name"] for n in doc["nodes"]] == ["yard", "a", "b"]
    assert doc["nodes"][1]["mesh"] == doc["nodes"][2]["mesh"] == 0


def _examples(tmp_path):
    """The bundled objects (rooms are left to the rooms issue) and a few crates."""
    work = tmp_path / "assets"
    shutil.copytree(EXAMPLES / "assets", work, ignore=shutil.ignore_patterns("rooms"))
    for i in range(3):
        c = cube_mesh(f"crate{i}", size=1 + i)
        write_scene(work / f"crate{i}.glb", Scene.single(c))
    return work


def _tree_bytes(folder) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and ".outlinebake-cache" not in p.as_posix()
    }


def test_byte_identical_with_one_and_two_workers_and_cached_rerun(tmp_path):
    work = _examples(tmp_path)
    run1 = bake([work], out_dir=tmp_path / "o1", workers=1)
    run2 = bake([work], out_dir=tmp_path / "o2", workers=2)
    assert not run1.failed and not run2.failed, [r.error for r in run1.failed + run2.failed]
    a, b = _tree_bytes(tmp_path / "o1"), _tree_bytes(tmp_path / "o2")
    assert a and a == b
    again = bake([work], out_dir=tmp_path / "o1", workers=1)
    assert {r.status for r in again.results} == {"cached"}
    forced = bake([work], out_dir=tmp_path / "o1", workers=1, force=True)
    assert {r.status for r in forced.results} == {"built"}
    assert _tree_bytes(tmp_path / "o1") == a


def test_status_is_an_enum_and_the_report_writes_its_string(tmp_path):
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    run = bake([src])
    assert run.results[0].status is bake_mod.AssetStatus.BUILT
    doc = json.loads(json.dumps(run.to_dict()))
    assert doc["assets"][0]["status"] == "built" and doc["summary"]["built"] == 1
    assert [k for k in doc["summary"] if k in {s.value for s in bake_mod.AssetStatus}] == [
        "built",
        "cached",
        "failed",
        "planned",
    ]
    assert f"{bake([src]).results[0].status}" == "cached"


def test_changed_source_or_options_rebuild(tmp_path):
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    assert bake([src]).results[0].status == "built"
    assert bake([src]).results[0].status == "cached"
    write_scene(src, Scene.single(cube_mesh("c", size=2)))
    assert bake([src]).results[0].status == "built"
    from outlinebake.core.outline import OutlineOptions

    assert bake([src], outline_options=OutlineOptions(extent=0.2)).results[0].status == "built"
    (tmp_path / "c.outline.glb").unlink()
    assert bake([src], outline_options=OutlineOptions(extent=0.2)).results[0].status == "built"


def test_failing_asset_does_not_stop_the_others(tmp_path, capsys):
    good = tmp_path / "good.glb"
    write_scene(good, Scene.single(cube_mesh("good")))
    holed = cube_mesh("holed")
    write_scene(tmp_path / "holed.glb", Scene.single(holed.replace(faces=holed.faces[1:])))
    (tmp_path / "junk.glb").write_bytes(b"junk" * 10)
    code = main(
        ["bake", str(tmp_path), "-j", "1", "--strict", "--report", str(tmp_path / "r.json")]
    )
    assert code == 1
    report = json.loads((tmp_path / "r.json").read_text())
    by = {r["source"].rsplit("/", 1)[-1]: r for r in report["assets"]}
    assert by["good.glb"]["status"] == "built"
    assert by["holed.glb"]["status"] == "failed" and "OB001" in by["holed.glb"]["error"]
    assert by["junk.glb"]["status"] == "failed"
    assert report["summary"]["failed"] == 2
    out = capsys.readouterr().out
    assert "holed.glb: failed" in out and "--repair" in out
    # --strict --repair bakes it
    assert main(["bake", str(tmp_path / "holed.glb"), "--strict", "--repair", "-j", "1"]) == 0
    capsys.readouterr()
    # by default the holed mesh is repaired and only the unreadable file fails
    code = main(
        ["bake", str(tmp_path), "-j", "1", "--force", "--report", str(tmp_path / "r2.json")]
    )
    assert code == 1
    report = json.loads((tmp_path / "r2.json").read_text())
    by = {r["source"].rsplit("/", 1)[-1]: r for r in report["assets"]}
    assert by["holed.glb"]["status"] == "built"
    assert by["holed.glb"]["meshes"][0]["rung"] == "repaired"
    assert any("OB001" in w for w in by["holed.glb"]["warnings"])
    assert report["summary"]["failed"] == 1
    capsys.readouterr()


def test_dry_run_and_shards(tmp_path, capsys):
    for i in range(5):
        write_scene(tmp_path / f"c{i}.glb", Scene.single(cube_mesh(f"c{i}")))
    assert main(["bake", str(tmp_path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.count("-> ") == 5 and not list(tmp_path.glob("*.outline.*"))
    got = []
    for i in (1, 2):
        assert main(["bake", str(tmp_path), "--dry-run", "--shard", f"{i}/2"]) == 0
        got.append([ln.split(" ->")[0] for ln in capsys.readouterr().out.splitlines()])
    assert sorted(got[0] + got[1]) == sorted(str(tmp_path / f"c{i}.glb") for i in range(5))
    assert not set(got[0]) & set(got[1])
    assert main(["bake", str(tmp_path), "--shard", "3/2"]) == 2
    capsys.readouterr()


def test_unwritable_output_is_a_clear_failure(tmp_path):
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    blocker = tmp_path / "out"
    blocker.write_text("a file where the output folder should be")
    (r,) = bake([src], out_dir=blocker, cache_dir=tmp_path / "cache").results
    assert r.status == "failed" and r.error
    assert not list((tmp_path / "cache").glob("*.json")) if (tmp_path / "cache").exists() else True


def test_disk_full_leaves_nothing_half_written(tmp_path):
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    import outlinebake.io.usd_sidecar as sidecar

    def full(path, *a, **k):
        path.write_bytes(b"partial")
        raise OSError(28, "No space left on device")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sidecar, "write_usd_sidecar", full)
        (r,) = bake([src]).results
    assert r.status == "failed" and "No space left" in r.error
    names = sorted(p.name for p in tmp_path.iterdir())
    assert not [n for n in names if n.startswith(".outlinebake-tmp-")]
    (r,) = bake([src]).results  # not cached: rebuilt
    assert r.status == "built"


def test_source_changing_during_the_run_writes_nothing(tmp_path, monkeypatch):
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    real = bake_mod.content_hash
    calls = []

    def drifting(path):
        calls.append(path)
        own, full = real(path)
        return (own, full) if len(calls) == 1 else (own, "0" * 64)

    monkeypatch.setattr(bake_mod, "content_hash", drifting)
    (r,) = bake([src]).results
    assert r.status == "failed" and "changed during the run" in r.error
    assert not list(tmp_path.glob("*.outline.*"))


def test_interrupted_run_leaves_no_partial_files_and_resumes(tmp_path):
    for i in range(3):
        write_scene(tmp_path / f"c{i}.glb", Scene.single(cube_mesh(f"c{i}")))
    real = bake_mod._write_outputs
    seen = []
    with pytest.MonkeyPatch.context() as mp:

        def interrupt(job, *a, **k):
            seen.append(job.source)
            if len(seen) == 2:  # Ctrl-C in the middle of the second asset's first write
                import outlinebake.io.gltf_write as gw

                mp.setattr(gw, "write_gltf", _raise_interrupt)
            return real(job, *a, **k)

        mp.setattr(bake_mod, "_write_outputs", interrupt)
        with pytest.raises(KeyboardInterrupt):
            bake([tmp_path], workers=1)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert not [n for n in names if n.startswith(".outlinebake-tmp-")]
    assert "c0.outline.glb" in names and "c1.outline.glb" not in names
    statuses = [r.status for r in bake([tmp_path], workers=1).results]
    assert statuses == ["cached", "built", "built"]


def _raise_interrupt(path, *a, **k):
    path.write_bytes(b"half")
    raise KeyboardInterrupt


def test_dask_local_cluster_gives_the_same_bytes(tmp_path):
    import distributed

    work = _examples(tmp_path)
    local = bake([work], out_dir=tmp_path / "local", workers=1)
    assert not local.failed
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = bake([work], out_dir=tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert not remote.failed, [r.error for r in remote.failed]
    assert _tree_bytes(tmp_path / "local") == _tree_bytes(tmp_path / "dask")


@pytest.mark.parametrize("setting", ["0", "1"])
def test_bake_keeps_freed_memory_unless_told_not_to(setting):
    # a fresh process: the allocator setting is process-wide; only glibc has it
    import platform
    import subprocess
    import sys

    glibc = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"
    expected = setting == "1" and glibc
    code = "from outlinebake.bake import keep_freed_memory as k; print(k(), k())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "OUTLINEBAKE_KEEP_FREED_MEMORY": setting},
        check=True,
    ).stdout.split()
    assert out == [str(expected)] * 2
