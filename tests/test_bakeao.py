"""``--concave bake``: a mesh's own AO, ray-traced per vertex into the glTF and USD side-cars."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh
from test_bake import parse_glb, validate_gltf

from outlinebake import bake as bake_mod
from outlinebake.bake import bake
from outlinebake.core.bakeao import BakeAOOptions, ao_samples, bake_mesh_ao
from outlinebake.core.mesh import Mesh, Node, Scene
from outlinebake.core.regions import ConcaveOptions
from outlinebake.errors import ConfigError, InputError
from outlinebake.io import write_scene
from outlinebake.render.scenes import box_room, l_block, translation

BAKE = ConcaveOptions(mode="bake")


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def _fine_l_block(name: str = "L") -> Mesh:
    """The L-block subdivided twice: vertices along its concave crease, not only at its ends."""
    m = l_block(name)
    v, f = m.vertices, m.faces
    for _ in range(2):
        v, f = trimesh.remesh.subdivide(v, f)
    return Mesh(name, v, f)


def _accessor(doc: dict, binary: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    dtype = {5126: np.float32, 5125: np.uint32}[acc["componentType"]]
    return np.frombuffer(binary, dtype, acc["count"] * width, view["byteOffset"]).reshape(
        acc["count"], width
    )


def _gltf_mesh(doc: dict, name: str) -> dict:
    (mesh,) = [m for m in doc["meshes"] if m["name"] == name]
    return mesh


# ------------------------------------------------------------------ core (no ray engine)


def _fake_trace(calls):
    def trace(vertices, faces, points, normals, *, radius, samples, seed):
        calls.append((len(vertices), len(points), radius, samples, seed))
        return np.clip(0.5 + 0.5 * normals[:, 1], 0.0, 1.0)

    return trace


def test_samples_are_welded_used_vertices_with_area_weighted_normals():
    cube = trimesh.creation.box()
    # split every face's corners (flat shading) and add an unused vertex
    v = np.vstack([cube.vertices[cube.faces].reshape(-1, 3), [[9.0, 9.0, 9.0]]])
    f = np.arange(len(cube.faces) * 3).reshape(-1, 3)
    verts, faces, normals = ao_samples(Mesh("c", v, f))
    assert len(verts) == 8 and faces.shape == (12, 3) and faces.max() == 7
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    # each corner's area-weighted normal: the diagonal (two triangles on one face of three,
    # one on the others, depending on the split; the sign always points out)
    assert np.all(np.sign(normals) == np.sign(verts))


def test_bake_mesh_ao_calls_the_tracer_once_and_checks_what_it_returns():
    calls = []
    ao = bake_mesh_ao(l_block(), 0.25, _fake_trace(calls), BakeAOOptions(samples=8, seed=3))
    assert calls == [(12, 12, 0.25, 8, 3)]
    assert ao.ao.dtype == np.float32 and len(ao.ao) == 12
    stats = ao.stats()
    assert stats["vertices"] == 12 and 0.0 <= stats["min"] <= stats["mean"] <= 1.0
    mesh = ao.mesh()
    assert mesh.name == "L_ao" and mesh.attributes["COLOR_0"].shape == (12, 3)
    assert np.all(mesh.attributes["COLOR_0"][:, 0] == ao.ao)
    assert mesh.metadata["extras"]["outlinebake"] == {
        "source_mesh": "L",
        "baked_ao": {"samples": 8, "seed": 3, "radius": 0.25},
    }
    with pytest.raises(InputError, match="outside"):
        bake_mesh_ao(l_block(), 0.25, lambda *a, **k: np.full(12, 1.5))
    with pytest.raises(InputError, match="returned 3 values"):
        bake_mesh_ao(l_block(), 0.25, lambda *a, **k: np.ones(3))
    with pytest.raises(InputError, match="radius"):
        bake_mesh_ao(l_block(), 0.0, _fake_trace([]))
    for bad in ({"samples": 0}, {"samples": True}, {"seed": -1}):
        with pytest.raises(ConfigError):
            BakeAOOptions(**bad)


def test_cache_key_has_the_ao_options_where_they_bake_anything():
    off = BakeAOOptions(self_ao="off")
    job = bake_mod.AssetJob(
        "x.glb", (), bake_mod.BakeOptions(), bake_mod.OutlineOptions(), bakeao=off
    )
    check = job.check
    assert "bakeao" not in bake_mod._options_dict(job, check)
    auto = bake_mod.AssetJob("x.glb", (), job.bake, job.outline)
    assert bake_mod._options_dict(auto, check)["bakeao"]["self_ao"] == "all"
    baked = bake_mod.AssetJob(
        "x.glb",
        (),
        job.bake,
        job.outline,
        concave=BAKE,
        bakeao=BakeAOOptions(samples=16, self_ao="off"),
    )
    opts = bake_mod._options_dict(baked, check)
    assert (
        opts["bakeao"] == {"samples": 16, "seed": 0, "self_ao": "off", "self_ao_below": 0.9}
        and opts["concave"]["concave"] == "bake"
    )


def test_without_a_ray_engine_the_asset_fails_naming_the_extra(tmp_path, monkeypatch):
    import outlinebake.render.reference as reference

    monkeypatch.setattr(reference, "has_embree", lambda: False)
    monkeypatch.setitem(sys.modules, "rtree", None)  # import rtree -> ImportError
    src = tmp_path / "L.glb"
    write_scene(src, Scene.single(l_block()))
    (r,) = bake([src], concave_options=BAKE).results
    assert r.status == "failed" and 'pip install "outlinebake[raytrace]"' in r.error
    assert not list(tmp_path.glob("*.outline.*"))


# ------------------------------------------------------------------ the side-cars (Embree)


@pytest.fixture(scope="module")
def baked_l(tmp_path_factory):
    pytest.importorskip("embreex")
    root = tmp_path_factory.mktemp("bakeao")
    src = root / "L.glb"
    write_scene(src, Scene.single(_fine_l_block()))
    run = bake([src], out_dir=root / "out", cache_dir=root / "cache", concave_options=BAKE)
    return root, run


def test_gltf_side_car_holds_the_outline_and_the_ao_mesh(baked_l):
    root, run = baked_l
    (r,) = run.results
    assert r.status == "built", r.error
    data = (root / "out" / "L.outline.glb").read_bytes()
    doc, binary = parse_glb(data)
    validate_gltf(doc, binary)
    assert {m["name"] for m in doc["meshes"]} == {"L_outline", "L_ao"}
    ao_mesh = _gltf_mesh(doc, "L_ao")
    (prim,) = ao_mesh["primitives"]
    attrs = prim["attributes"]
    color = doc["accessors"][attrs["COLOR_0"]]
    assert color["componentType"] == 5126 and color["type"] in ("VEC3", "VEC4")
    pos = _accessor(doc, binary, attrs["POSITION"]).astype(np.float64)
    rgb = _accessor(doc, binary, attrs["COLOR_0"])
    nrm = _accessor(doc, binary, attrs["NORMAL"])
    assert len(rgb) == len(pos) == r.meshes[0]["baked_ao"]["vertices"]
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-6)
    assert np.all(rgb[:, 0] == rgb[:, 1]) and np.all(rgb[:, 0] == rgb[:, 2])
    ao = rgb[:, 0].astype(np.float64)
    assert np.all(np.isfinite(ao)) and ao.min() >= 0.0 and ao.max() <= 1.0
    # positions are the source's welded vertices
    src = _fine_l_block()
    assert len(pos) == len(np.unique(src.vertices, axis=0))
    # lower in the concave crease (x = z = 1, between the caps) than at the convex corners
    crease = (
        (np.abs(pos[:, 0] - 1) < 1e-6)
        & (np.abs(pos[:, 2] - 1) < 1e-6)
        & (pos[:, 1] > 1e-6)
        & (pos[:, 1] < 1 - 1e-6)
    )
    corners = np.array(
        [[x, y, z] for x, z in [(0, 0), (2, 0), (2, 1), (1, 2), (0, 2)] for y in (0, 1)], np.float64
    )
    at_corner = np.array(
        [np.flatnonzero(np.all(np.abs(pos - c) < 1e-6, axis=1))[0] for c in corners]
    )
    assert crease.sum() >= 3
    assert ao[crease].max() < 0.8
    assert ao[at_corner].min() > 0.95
    # provenance, report
    extras = ao_mesh["extras"]["outlinebake"]
    assert extras["source_mesh"] == "L"
    assert extras["baked_ao"] == {"samples": 64, "seed": 0, "radius": r.meshes[0]["extent"]}
    stats = r.meshes[0]["baked_ao"]
    assert stats["min"] == pytest.approx(ao.min(), abs=1e-6)
    assert stats["mean"] == pytest.approx(ao.mean(), abs=1e-6)
    # placed by the same node: a child of /L with no transform of its own
    (l_node,) = [n for n in doc["nodes"] if n["name"] == "L"]
    (ao_node,) = [n for n in doc["nodes"] if n.get("mesh") == doc["meshes"].index(ao_mesh)]
    assert doc["nodes"].index(ao_node) in l_node["children"] and "matrix" not in ao_node
    assert doc["meshes"][l_node["mesh"]]["name"] == "L_outline"
    loaded = trimesh.load(root / "out" / "L.outline.glb", force="scene")
    assert len(loaded.geometry) == 2


def test_usd_side_car_has_the_ao_primvar(baked_l):
    from pxr import Usd, UsdGeom

    root, run = baked_l
    doc, binary = parse_glb((root / "out" / "L.outline.glb").read_bytes())
    attrs = _gltf_mesh(doc, "L_ao")["primitives"][0]["attributes"]
    gltf_ao = _accessor(doc, binary, attrs["COLOR_0"])[:, 0]
    stage = Usd.Stage.Open(str(root / "out" / "L.outline.usda"))
    prim = stage.GetPrimAtPath("/L/L_ao")
    assert prim and prim.IsA(UsdGeom.Mesh) and stage.GetPrimAtPath("/L/L_outline")
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar("ambientOcclusion")
    assert primvar and primvar.GetInterpolation() == UsdGeom.Tokens.vertex
    assert primvar.GetTypeName() == "float[]"
    values = np.asarray(primvar.Get(), np.float32)
    points = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    assert len(values) == len(points) == len(gltf_ao)
    np.testing.assert_array_equal(values, gltf_ao)
    assert UsdGeom.Imageable(prim).GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    info = dict(prim.GetCustomData()["outlinebake"])
    assert info["source_mesh"] == "L" and dict(info["baked_ao"])["samples"] == 64


def test_room_corners_are_occluded(tmp_path):
    pytest.importorskip("embreex")
    src = tmp_path / "room.glb"
    write_scene(src, box_room())
    (r,) = bake([src], mesh_class="room", concave_options=BAKE).results
    assert r.status == "built", r.error
    stats = r.meshes[0]["baked_ao"]
    assert stats["vertices"] == 8 and 0.2 < stats["min"] <= stats["mean"] < 0.6


def test_instanced_mesh_is_baked_once(tmp_path):
    pytest.importorskip("embreex")
    from pxr import Usd, UsdGeom

    src = tmp_path / "yard.glb"
    write_scene(
        src,
        Scene(
            (l_block("L"),),
            (
                Node("/yard", np.eye(4)),
                Node("/yard/a", np.eye(4), 0),
                Node("/yard/b", translation((4, 0, 0)), 0),
            ),
        ),
    )
    (r,) = bake([src], concave_options=BAKE).results
    assert r.status == "built", r.error
    assert len(r.meshes) == 1 and r.meshes[0]["nodes"] == 2
    doc, binary = parse_glb((tmp_path / "yard.outline.glb").read_bytes())
    validate_gltf(doc, binary)
    assert sorted(m["name"] for m in doc["meshes"]) == ["L_ao", "L_outline"]
    ao_index = [m["name"] for m in doc["meshes"]].index("L_ao")
    users = [n for n in doc["nodes"] if n.get("mesh") == ao_index]
    assert len(users) == 2 and all("matrix" not in n for n in users)
    stage = Usd.Stage.Open(str(tmp_path / "yard.outline.usda"))
    a, b = stage.GetPrimAtPath("/yard/a/L_ao"), stage.GetPrimAtPath("/yard/b/L_ao")
    assert a.IsInstanceable() and b.IsInstanceable()
    pa, pb = (UsdGeom.PrimvarsAPI(p).GetPrimvar("ambientOcclusion") for p in (a, b))
    assert pa.GetInterpolation() == "vertex" and list(pa.Get()) == list(pb.Get())
    from test_usd_sidecar import _compliance_problems

    assert _compliance_problems(tmp_path / "yard.outline.usda") == []
    world_b = np.array(UsdGeom.Xformable(b).ComputeLocalToWorldTransform(Usd.TimeCode.Default())).T
    np.testing.assert_allclose(world_b[:3, 3], [4, 0, 0])


def test_usd_source_gets_an_ao_sibling_override(tmp_path):
    pytest.importorskip("embreex")
    from pxr import Sdf, Usd, UsdGeom

    src = tmp_path / "L.usda"
    write_scene(src, Scene((l_block("L"),), (Node("/World/L", translation((1, 2, 3)), 0),)))
    (r,) = bake([src], concave_options=BAKE).results
    assert r.status == "built", r.error
    root = Sdf.Layer.CreateAnonymous(".usda")
    root.subLayerPaths = [str(tmp_path / "L.outline.usda"), str(src)]
    stage = Usd.Stage.Open(root)
    meshes = {p.GetName(): p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)}
    ao = next(p for n, p in meshes.items() if n.endswith("_ao"))
    outline = next(p for n, p in meshes.items() if n.endswith("_outline"))
    assert ao.GetParent() == outline.GetParent()
    cache = UsdGeom.XformCache()
    np.testing.assert_allclose(
        np.array(cache.GetLocalToWorldTransform(ao)),
        np.array(cache.GetLocalToWorldTransform(outline)),
    )
    pv = UsdGeom.PrimvarsAPI(ao).GetPrimvar("ambientOcclusion")
    assert pv.GetInterpolation() == "vertex"
    assert len(pv.Get()) == len(UsdGeom.Mesh(ao).GetPointsAttr().Get()) == 12


def _tree(folder) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_bake_mode_is_byte_identical_across_runs_and_workers(tmp_path):
    pytest.importorskip("embreex")
    work = tmp_path / "src"
    work.mkdir()
    write_scene(work / "L.glb", Scene.single(_fine_l_block()))
    write_scene(work / "L2.glb", Scene.single(l_block("L2", size=2.0)))
    kw = dict(concave_options=BAKE, cache_dir=tmp_path / "cache")
    one = bake([work], out_dir=tmp_path / "o1", workers=1, **kw)
    two = bake([work], out_dir=tmp_path / "o2", workers=2, **kw)
    assert not one.failed and not two.failed, [r.error for r in one.failed + two.failed]
    a, b = _tree(tmp_path / "o1"), _tree(tmp_path / "o2")
    assert len(a) == 4 and a == b
    again = bake([work], out_dir=tmp_path / "o1", workers=1, force=True, **kw)
    assert {r.status for r in again.results} == {"built"} and _tree(tmp_path / "o1") == a
    # the AO options are part of the cache key: another seed rebuilds and changes the AO
    other = bake([work], out_dir=tmp_path / "o1", bakeao_options=BakeAOOptions(seed=7), **kw)
    assert {r.status for r in other.results} == {"built"}
    assert _tree(tmp_path / "o1")["L.outline.glb"] != a["L.outline.glb"]
