"""USD reading and writing: real assets, concave polygons, instancing, transforms, round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

pxr = pytest.importorskip("pxr")
from conftest import asset as _asset  # noqa: E402
from conftest import rot_z as _rot_z  # noqa: E402
from conftest import translate as _translate  # noqa: E402
from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: E402

from outlinebake.core.mesh import Mesh, Node, Scene, connected_components, signed_volumes  # noqa: E402
from outlinebake.errors import ReadError  # noqa: E402
from outlinebake.io.registry import format_for, read_scene, write_scene  # noqa: E402
from outlinebake.io.usd import ear_clip, read_usd, triangulate, usd_safe_path, write_usd  # noqa: E402


def _volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    count, labels = connected_components(faces, len(vertices))
    return float(signed_volumes(vertices, faces, labels, count).sum())


def _world(node: Node, mesh: Mesh) -> np.ndarray:
    """World positions of a node's mesh vertices, ``(n, 3)``."""
    v = np.c_[mesh.vertices, np.ones(len(mesh.vertices))]
    return (v @ node.transform.T)[:, :3]


def _scale(s: float) -> np.ndarray:
    return np.diag([s, s, s, 1.0])


TRIANGLE = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


def _define_triangle(stage: Usd.Stage, path: str) -> UsdGeom.Mesh:
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(TRIANGLE)
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    return mesh


# --------------------------------------------------------------------------
# real assets


def test_usd_suffixes_are_registered():
    for name in ("a.usd", "a.usda", "a.usdc", "A.USDZ"):
        assert format_for(name).name == "usd"
        assert format_for(name, write=True).name == "usd"


def test_lefthanded_mesh_gets_positive_volume():
    path = _asset("e_openusd_lefthanded_mesh/lefthandedMesh.usda")
    scene = read_usd(path)
    assert len(scene.meshes) == 1 and len(scene.nodes) == 1
    mesh = scene.meshes[0]
    assert mesh.metadata["orientation"] == "leftHanded"
    assert mesh.metadata["prim_path"] == "/xform/bottomPanel"
    assert mesh.n_faces == 868
    assert scene.up_axis == "Z"
    # closed: every edge used by exactly two faces
    e = np.sort(
        np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]),
        axis=1,
    )
    _, edge_use = np.unique(e, axis=0, return_counts=True)
    assert np.all(edge_use == 2)
    honoured = _volume(mesh.vertices, mesh.faces)
    assert honoured > 0

    # the same polygons with their winding as authored (orientation ignored): sign flips
    stage = Usd.Stage.Open(str(path))
    geom = UsdGeom.Mesh(stage.GetPrimAtPath("/xform/bottomPanel"))
    raw, _ = triangulate(
        np.asarray(geom.GetPointsAttr().Get()),
        np.asarray(geom.GetFaceVertexCountsAttr().Get()),
        np.asarray(geom.GetFaceVertexIndicesAttr().Get()),
    )
    naive = _volume(mesh.vertices, raw)
    assert naive == pytest.approx(-honoured)


def test_knight_usd_suffix():
    # SOURCES.md calls this file a crate, but it is usda text behind a .usd suffix;
    # test_knight_as_crate reads the same layer re-encoded as crate
    scene = read_scene(_asset("e_usdwg_chess_knight_usdc/Knight_geom.usd"))
    assert scene.n_faces == 11184
    assert len(scene.meshes) == 1
    assert scene.metadata == {"format": "usd", "default_prim": "/Knight"}
    mesh = scene.meshes[0]
    assert _volume(mesh.vertices, mesh.faces) > 0  # leftHanded, honoured


def test_teapot_component_default_variant():
    scene = read_scene(_asset("e_usdwg_teapot_component/Teapot.usd"))
    assert scene.n_faces == 2472
    assert [n.path for n in scene.nodes] == ["/Teapot/Geometry"]
    assert scene.meshes[0].name == "Geometry"
    assert scene.up_axis == "Y" and scene.meters_per_unit == 1.0


def test_roughness_usdz():
    path = _asset("e_usdwg_roughness_test_usdz/RoughnessTest.usdz")
    scene = read_scene(path)
    assert len(scene.meshes) == 6
    assert len(scene.nodes) == 6
    assert scene.n_faces == 504
    assert scene.up_axis == "Z"
    assert scene.source == str(path)


# --------------------------------------------------------------------------
# triangulation


def _embed(xy: list[tuple[float, float]]) -> np.ndarray:
    """2-D polygon corners placed in a tilted plane in 3-D, ``(n, 3)``."""
    p = np.c_[np.asarray(xy, float), np.zeros(len(xy))]
    a, b = np.radians(35.0), np.radians(-20.0)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    return p @ (ry @ rx).T + [3.0, -1.0, 2.0]


# An L-shaped hexagon, started next to its reflex corner so a fan would flip a triangle.
L_HEXAGON = [(2, 1), (1, 1), (1, 2), (0, 2), (0, 0), (2, 0)]
# Arrow (dart) quads with the reflex corner at each position.
DART = [(0, 0), (2, 1), (0, 2), (0.6, 1)]
DARTS = [DART[k:] + DART[:k] for k in range(4)]
# A five-pointed star: ten corners, five of them reflex.
STAR = [
    (
        np.cos(np.pi / 2 + i * np.pi / 5) * (1.0 if i % 2 == 0 else 0.4),
        np.sin(np.pi / 2 + i * np.pi / 5) * (1.0 if i % 2 == 0 else 0.4),
    )
    for i in range(10)
]


def _write_polygons(
    path: Path, polygons: list[list[tuple[float, float]]], orientation: str = "rightHanded"
) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    points, counts, indices = [], [], []
    for poly in polygons:
        indices += list(range(len(points), len(points) + len(poly)))
        points += [tuple(map(float, p)) for p in _embed(poly)]
        counts.append(len(poly))
    mesh = UsdGeom.Mesh.Define(stage, "/Polygons")
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreateOrientationAttr(orientation)
    stage.Save()


@pytest.mark.parametrize("orientation", ["rightHanded", "leftHanded"])
def test_concave_polygons_triangulate_exactly(tmp_path, orientation):
    polygons = [L_HEXAGON, *DARTS, STAR]
    path = tmp_path / "concave.usda"
    _write_polygons(path, polygons, orientation)
    scene = read_scene(path)
    mesh = scene.meshes[0]
    v, f = mesh.vertices, mesh.faces
    assert mesh.n_faces == sum(len(p) - 2 for p in polygons)
    sign = 1.0 if orientation == "rightHanded" else -1.0  # output is always right-handed
    first_tri, first_vertex = 0, 0
    for poly in polygons:
        n = len(poly)
        corners = v[first_vertex : first_vertex + n]
        newell = np.cross(corners - corners[0], np.roll(corners, -1, axis=0) - corners[0]).sum(0)
        area = 0.5 * np.linalg.norm(newell)
        unit = sign * newell / np.linalg.norm(newell)
        tris = f[first_tri : first_tri + n - 2]
        assert tris.min() >= first_vertex and tris.max() < first_vertex + n
        cross = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
        signed = 0.5 * cross @ unit
        assert np.all(signed > 0), f"flipped or empty triangle in {poly}"
        assert signed.sum() == pytest.approx(area, rel=1e-9)
        assert 0.5 * np.linalg.norm(cross, axis=1).sum() == pytest.approx(area, rel=1e-9)
        first_tri += n - 2
        first_vertex += n


def _check_ear_clip(xy) -> None:
    """ear_clip gives n-2 triangles, none clockwise, covering the polygon's area exactly."""
    xy = np.asarray(xy, float)
    tris = np.asarray(ear_clip(xy))
    assert tris.shape == (len(xy) - 2, 3)
    a, b, c = xy[tris[:, 0]], xy[tris[:, 1]], xy[tris[:, 2]]
    signed = 0.5 * (
        (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    )
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    scale = np.ptp(xy, axis=0).max() ** 2
    assert signed.min() >= -1e-12 * scale
    assert np.abs(signed).sum() == pytest.approx(area, rel=1e-9)


def test_ear_clip_keyhole_collinear_and_comb():
    # a square with a square hole joined by a bridge (repeated corners)
    _check_ear_clip(
        [(0, 0), (4, 0), (4, 4), (0, 4), (0, 0), (1, 1), (1, 3), (3, 3), (3, 1), (1, 1)]
    )
    # collinear and repeated corners
    _check_ear_clip([(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (2, 1), (2, 1), (1, 1), (0, 1)])
    # a comb: many reflex corners in a row
    teeth = [(x, 1.0 if i % 2 else 3.0) for i, x in enumerate(np.arange(4.5, 0, -0.5))]
    _check_ear_clip([(0, 0), (5, 0), (5, 3), *teeth, (0, 3)])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.05, 1.0), st.floats(0.2, 5.0)), min_size=3, max_size=40))
def test_ear_clip_star_shaped_polygons(spokes):
    """Star-shaped polygons (sorted angles, random radii) are simple: exact area, none flipped."""
    gaps = np.array([g for g, _ in spokes])
    assume(gaps.max() < 0.45 * gaps.sum())  # every gap below pi: origin in the kernel
    angles = 2 * np.pi * np.cumsum(gaps) / gaps.sum()
    radii = np.array([r for _, r in spokes])
    _check_ear_clip(np.c_[radii * np.cos(angles), radii * np.sin(angles)])


def test_triangulate_quad_uses_reflex_diagonal():
    pts = np.c_[np.asarray(DART, float), np.zeros(4)]
    faces, skipped = triangulate(pts, [4], [0, 1, 2, 3])
    assert skipped == 0
    # reflex corner 3: diagonal 3-1, both triangles counter-clockwise
    assert sorted(map(tuple, np.sort(faces, axis=1))) == [(0, 1, 3), (1, 2, 3)]


def test_triangulate_skips_short_polygons_and_holes():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    counts = [3, 2, 4, 1, 3]
    indices = [0, 1, 2, 0, 1, 0, 1, 2, 3, 0, 0, 2, 3]
    faces, skipped = triangulate(pts, counts, indices, holes=[4, 99])
    assert skipped == 2
    assert len(faces) == 1 + 2
    with pytest.raises(ValueError, match="faceVertexCounts"):
        triangulate(pts, [3, 3], [0, 1, 2])


def test_triangulate_broken_polygons_do_not_crash():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [np.nan, 1, 0], [0, 2, 0]], float)
    counts = [4, 4, 5, 6]
    indices = [0, 1, 2, 7, 0, 1, 2, 3, 0, 1, 2, 3, 4, 0, 1, -1, 2, 9, 4]
    faces, _ = triangulate(pts, counts, indices)
    assert len(faces) == 2 + 2 + 3 + 4
    assert {7, -1, 9} <= set(faces.ravel().tolist())  # out-of-range kept for check
    assert faces[:2].tolist() == [[0, 1, 2], [0, 2, 7]]  # fan fallback


def _write_raw_mesh(path: Path, points, counts, indices) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    stage.Save()


def test_broken_mesh_data(tmp_path):
    # non-finite points and out-of-range indices are read as they are (check reports them)
    bad = tmp_path / "bad.usda"
    _write_raw_mesh(
        bad, [(0, 0, 0), (1, 0, 0), (float("nan"), 1, 0), (0, 1, 0)], [3, 4], [0, 1, 2, 0, 1, 5, 3]
    )
    mesh = read_usd(bad).meshes[0]
    assert np.isnan(mesh.vertices).any()
    assert mesh.faces.max() == 5 and mesh.n_faces == 3
    # index count that does not match the polygon counts is a ReadError
    mismatch = tmp_path / "mismatch.usda"
    _write_raw_mesh(mismatch, TRIANGLE, [3, 3], [0, 1, 2])
    with pytest.raises(ReadError, match="faceVertexCounts sum to 6"):
        read_scene(mismatch)


# --------------------------------------------------------------------------
# transforms and instancing


def test_world_transforms_compose(tmp_path):
    path = tmp_path / "nested.usda"
    stage = Usd.Stage.CreateNew(str(path))
    a = UsdGeom.Xform.Define(stage, "/A")
    a.AddTranslateOp().Set((1, 2, 3))
    a.AddRotateXYZOp().Set((0, 0, 90))
    b = UsdGeom.Xform.Define(stage, "/A/B")
    b.AddScaleOp().Set((2, 2, 2))
    m = _define_triangle(stage, "/A/B/M")
    m.AddTranslateOp().Set((0, 0, 1))
    stage.Save()

    scene = read_usd(path)
    assert [n.path for n in scene.nodes] == ["/A/B/M"]
    node = scene.nodes[0]
    expected = _translate(1, 2, 3) @ _rot_z(90) @ _scale(2) @ _translate(0, 0, 1)
    assert np.allclose(node.transform, expected)
    world = _world(node, scene.meshes[node.mesh])
    assert np.allclose(world[1], [1, 4, 5])  # vertex (1, 0, 0)
    assert np.allclose(scene.meshes[0].vertices, TRIANGLE)  # points stay local


def test_stage_units_recorded(tmp_path):
    path = tmp_path / "units.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    _define_triangle(stage, "/Root/Tri")
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Root"))
    stage.Save()
    scene = read_usd(path)
    assert scene.up_axis == "Z"
    assert scene.meters_per_unit == pytest.approx(0.01)
    assert scene.metadata == {"format": "usd", "default_prim": "/Root"}
    assert scene.meshes[0].metadata == {
        "prim_path": "/Root/Tri",
        "orientation": "rightHanded",
        "skipped_polygons": 0,
    }


def _instancing_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.CreateNew(str(path))
    protos = stage.CreateClassPrim("/Protos")
    assert protos
    UsdGeom.Xform.Define(stage, "/Protos/Box")
    _define_triangle(stage, "/Protos/Box/Geom").AddTranslateOp().Set((0, 0, 1))
    UsdGeom.Xform.Define(stage, "/World")
    for i in range(3):
        inst = UsdGeom.Xform.Define(stage, f"/World/Inst_{i}")
        inst.AddTranslateOp().Set((10.0 * i, 0, 0))
        inst.AddRotateZOp().Set(90.0 * i)
        inst.GetPrim().GetReferences().AddInternalReference("/Protos/Box")
        inst.GetPrim().SetInstanceable(True)

    pi = UsdGeom.PointInstancer.Define(stage, "/World/Scatter")
    pi.AddTranslateOp().Set((0, 100, 0))
    UsdGeom.Scope.Define(stage, "/World/Scatter/Prototypes")
    _define_triangle(stage, "/World/Scatter/Prototypes/A").AddTranslateOp().Set((0, 0, 2))
    UsdGeom.Xform.Define(stage, "/World/Scatter/Prototypes/B").AddScaleOp().Set((2, 2, 2))
    _define_triangle(stage, "/World/Scatter/Prototypes/B/Leaf").AddTranslateOp().Set((1, 0, 0))
    pi.CreatePrototypesRel().SetTargets(
        [Sdf.Path("/World/Scatter/Prototypes/A"), Sdf.Path("/World/Scatter/Prototypes/B")]
    )
    pi.CreateProtoIndicesAttr([0, 1, 1, 0, 1])
    pi.CreatePositionsAttr([(float(i), 0, 0) for i in range(5)])
    s = np.sqrt(0.5)
    turn = [Gf.Quath(1, 0, 0, 0), Gf.Quath(s, 0, 0, s)]  # identity, 90 degrees about z
    pi.CreateOrientationsAttr([turn[i % 2] for i in range(5)])
    stage.Save()
    return stage


def test_instancing_reads_prototypes_once(tmp_path):
    path = tmp_path / "instancing.usda"
    _instancing_stage(path)
    scene = read_scene(path)

    assert len(scene.meshes) == 3  # Geom, A, Leaf: each read once
    assert sorted(m.name for m in scene.meshes) == ["A", "Geom", "Leaf"]
    by_path = {n.path: n for n in scene.nodes}
    assert len(scene.nodes) == 3 + 5  # prototypes not drawn on their own
    assert sorted(by_path) == sorted(
        [f"/World/Inst_{i}/Geom" for i in range(3)]
        + [
            "/World/Scatter/instance_0",
            "/World/Scatter/instance_1/Leaf",
            "/World/Scatter/instance_2/Leaf",
            "/World/Scatter/instance_3",
            "/World/Scatter/instance_4/Leaf",
        ]
    )
    geom = {by_path[f"/World/Inst_{i}/Geom"].mesh for i in range(3)}
    assert len(geom) == 1
    assert len({by_path[p].mesh for p in by_path if p.endswith("/Leaf")}) == 1

    vertex = np.array([1.0, 0, 0, 1])  # TRIANGLE[1]
    for i in range(3):
        node = by_path[f"/World/Inst_{i}/Geom"]
        want = _translate(10 * i, 0, 0) @ _rot_z(90 * i) @ _translate(0, 0, 1) @ vertex
        assert np.allclose(_world(node, scene.meshes[node.mesh])[1], want[:3])
    base = _translate(0, 100, 0)
    for i, proto in enumerate([0, 1, 1, 0, 1]):
        place = base @ _translate(i, 0, 0) @ _rot_z(90 * (i % 2))
        if proto == 0:
            node, want = by_path[f"/World/Scatter/instance_{i}"], place @ _translate(0, 0, 2)
        else:
            node = by_path[f"/World/Scatter/instance_{i}/Leaf"]
            want = place @ _scale(2) @ _translate(1, 0, 0)
        # orientations are half-precision quaternions (quath[]): compare to 1e-3
        assert np.allclose(node.transform, want, atol=1e-3)
        assert np.allclose(_world(node, scene.meshes[node.mesh])[1], (want @ vertex)[:3], atol=1e-3)


def test_point_instancer_respects_invisible_ids(tmp_path):
    path = tmp_path / "instancing.usda"
    stage = _instancing_stage(path)
    UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Scatter")).CreateInvisibleIdsAttr([2])
    stage.Save()
    paths = [n.path for n in read_usd(path).nodes]
    assert len(paths) == 3 + 4
    assert not any(p.startswith("/World/Scatter/instance_2") for p in paths)


# --------------------------------------------------------------------------
# writing


def _tetra() -> Mesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return Mesh("tetra", v, f)


def _round_trip_scene() -> Scene:
    group = _translate(5, 0, 0) @ _rot_z(30)
    return Scene(
        meshes=(_tetra(),),
        nodes=(
            Node("/root/group 1", group, None),
            Node("/root/group 1/3rd-piece", group @ _translate(0, 1, 0) @ _scale(0.5), 0),
            Node("/root/other", _rot_z(-45) @ _translate(0, 0, 3), 0),
        ),
        up_axis="Z",
        meters_per_unit=0.01,
    )


def test_usd_safe_path():
    assert usd_safe_path("/root/group 1/3rd-piece") == "/root/group_1/_3rd_piece"
    assert usd_safe_path("/a//b/") == "/a/b"
    assert usd_safe_path("/ünï.côde") == "/_n__c_de"
    for p in ("/root/group 1/3rd-piece", "/9/x.y", "/-"):
        assert Sdf.Path.IsValidPathString(usd_safe_path(p))


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd", ".usdz"])
def test_round_trip(tmp_path, suffix):
    scene = _round_trip_scene()
    path = write_scene(tmp_path / f"scene{suffix}", scene)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # temp file renamed
    back = read_scene(path)
    assert back.up_axis == "Z" and back.meters_per_unit == pytest.approx(0.01)
    assert back.metadata["default_prim"] == "/root"
    expected = {usd_safe_path(n.path): n for n in scene.nodes if n.mesh is not None}
    got = {n.path: n for n in back.nodes}
    assert set(got) == set(expected) == {"/root/group_1/_3rd_piece", "/root/other"}
    for p, node in got.items():
        mesh, orig = back.meshes[node.mesh], scene.meshes[expected[p].mesh]
        assert np.array_equal(mesh.faces, orig.faces)
        assert np.allclose(mesh.vertices, orig.vertices)
        assert np.allclose(node.transform, expected[p].transform)
        assert np.allclose(_world(node, mesh), _world(expected[p], orig))
        assert mesh.metadata["orientation"] == "rightHanded"
    if suffix in (".usdc", ".usd"):
        assert path.read_bytes()[:8] == b"PXR-USDC"
    if suffix == ".usda":
        text = path.read_text()
        assert 'uniform token subdivisionScheme = "none"' in text
        assert "xformOp:transform" in text and "extent" in text


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_write_is_deterministic(tmp_path, suffix):
    scene = _round_trip_scene()
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = write_scene(tmp_path / "a" / f"scene{suffix}", scene).read_bytes()
    second = write_scene(tmp_path / "b" / f"scene{suffix}", scene).read_bytes()
    assert first == second


def test_write_duplicate_paths_and_world_nodes(tmp_path):
    # nodes without a parent node carry their whole world transform; a repeated path is renamed
    scene = Scene(
        (_tetra(),), (Node("/a/b", _translate(1, 2, 3), 0), Node("/a/b", _translate(4, 5, 6), 0))
    )
    path = tmp_path / "dup.usda"
    write_usd(path, scene)
    back = read_usd(path)
    assert [n.path for n in back.nodes] == ["/a/b", "/a/b_1"]
    assert np.allclose(back.nodes[1].transform, _translate(4, 5, 6))


# --------------------------------------------------------------------------
# broken files


def _knight_crate(tmp_path: Path) -> Path:
    """The knight re-encoded as a crate (``.usdc``) file."""
    knight = _asset("e_usdwg_chess_knight_usdc/Knight_geom.usd")
    crate = tmp_path / "knight.usdc"
    assert Sdf.Layer.FindOrOpen(str(knight)).Export(str(crate))
    assert crate.read_bytes()[:8] == b"PXR-USDC"
    return crate


def test_knight_as_crate(tmp_path):
    assert read_usd(_knight_crate(tmp_path)).n_faces == 11184


def test_corrupt_files_raise_read_error(tmp_path):
    data = _knight_crate(tmp_path).read_bytes()
    broken = []
    for n in (100, len(data) // 2, len(data) - 10):
        broken.append(tmp_path / f"truncated_{n}.usdc")
        broken[-1].write_bytes(data[:n])
    garbage = tmp_path / "garbage.usda"
    garbage.write_bytes(b"\x00\x01garbage, not a layer\xff\xfe" * 10)
    empty = tmp_path / "empty.usda"
    empty.write_bytes(b"")
    for path in (*broken, garbage, empty):
        with pytest.raises(ReadError) as info:
            read_scene(path)
        reason = info.value.reason
        assert reason and "\n" not in reason and "pxrInternal" not in reason
    with pytest.raises(ReadError, match="empty"):
        read_usd(empty)
    with pytest.raises(ReadError, match="corrupt"):
        read_usd(broken[0])
