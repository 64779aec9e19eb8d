"""USD outline side-cars: stand-alone hierarchies (non-USD sources) and overrides (USD sources)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
import trimesh  # noqa: E402
from conftest import asset as _asset  # noqa: E402
from conftest import rot_z as _rot_z  # noqa: E402
from conftest import translate as _translate  # noqa: E402
from pxr import Sdf, Usd, UsdGeom, UsdUtils, Vt  # noqa: E402

from outlinebake.core.mesh import Mesh, Node, Scene  # noqa: E402
from outlinebake.errors import WriteError  # noqa: E402
from outlinebake.io.registry import read_scene  # noqa: E402
from outlinebake.io.usd_sidecar import PROTOTYPE_ROOT, usd_dict_value, write_usd_sidecar  # noqa: E402

USD_ASSETS = [
    "e_usdwg_teapot_component/Teapot.usd",
    "e_openusd_lefthanded_mesh/lefthandedMesh.usda",
    "e_usdwg_chess_knight_usdc/Knight_geom.usd",
]

PROVENANCE = {
    "tool": "outlinebake",
    "version": "0.1.0",
    "source": "scene.glb",
    "sha256": "ab" * 32,
    "dropped": None,
    "options": {
        "extent": 0.05,
        "offset": "miter",
        "miter_limit": 4,
        "simplify": False,
        "ratios": [0.5, 1],
        "names": ["a", "b"],
        "none_here": None,
        "nested": {"deep": True},
    },
}
# what USD gives back: None dropped, lists of numbers/strings as typed arrays
PROVENANCE_BACK = {
    "tool": "outlinebake",
    "version": "0.1.0",
    "source": "scene.glb",
    "sha256": "ab" * 32,
    "options": {
        "extent": 0.05,
        "offset": "miter",
        "miter_limit": 4,
        "simplify": False,
        "ratios": [0.5, 1.0],
        "names": ["a", "b"],
        "nested": {"deep": True},
    },
}


# --------------------------------------------------------------------------
# helpers


def _plain(value):
    """Vt arrays and nested dictionaries as plain Python lists and dicts."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if hasattr(value, "__len__") and not isinstance(value, (str, bytes)):
        return [_plain(v) for v in value]
    return value


def _compliance_problems(path: Path) -> list[str]:
    """Failures the USD compliance checker reports for ``path`` on its own.

    usd-core up to 25.x ships the Python ``UsdUtils.ComplianceChecker``; from
    26.x it is gone and ``usdchecker`` runs the ``UsdValidation`` validators,
    so this runs every registered validator instead (on the default traversal
    and on every prim, so that prims under ``over`` ancestors are checked
    too), counting errors and warnings.
    """
    checker_cls = getattr(UsdUtils, "ComplianceChecker", None)
    if checker_cls is not None:
        checker = checker_cls(
            arkit=False,
            skipARKitRootLayerCheck=True,
            rootPackageOnly=False,
            skipVariants=False,
            verbose=False,
        )
        checker.CheckCompliance(str(path))
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    return [f"{name}: {msg}" for name, msg in _validation(path)]


def _validation(path: Path) -> list[tuple[str, str]]:
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    stage = Usd.Stage.Open(str(path))
    errors = list(context.Validate(stage)) + list(context.Validate(list(stage.TraverseAll())))
    bad = (UsdValidation.ValidationErrorType.Error, UsdValidation.ValidationErrorType.Warn)
    out = {
        (f"{e.GetValidator().GetMetadata().name}/{e.GetName()}", e.GetMessage())
        for e in errors
        if e.GetType() in bad
    }
    return sorted(out)


def _grown(mesh: Mesh, factor: float = 1.1) -> Mesh:
    """A cheap stand-in for an outline: the mesh scaled about its bounding-box centre."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    c = (lo + hi) / 2
    return Mesh(mesh.name, (mesh.vertices - c) * factor + c, mesh.faces)


def _world(prim) -> np.ndarray:
    """A prim's world transform, column-vector convention."""
    m = UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(prim)
    return np.array(m, dtype=np.float64).reshape(4, 4).T


def _points(prim) -> np.ndarray:
    return np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(), np.float64)


def _box(name: str, extents=(1.0, 1.0, 1.0)) -> Mesh:
    b = trimesh.creation.box(extents=extents)
    return Mesh(name, b.vertices, b.faces)


def _check_outline_prim(prim, outline: Mesh) -> None:
    geom = UsdGeom.Mesh(prim)
    assert prim.IsA(UsdGeom.Mesh)
    np.testing.assert_allclose(_points(prim), outline.vertices, rtol=1e-6, atol=1e-6)
    assert list(geom.GetFaceVertexCountsAttr().Get()) == [3] * outline.n_faces
    assert np.array_equal(
        np.asarray(geom.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3), outline.faces
    )
    assert geom.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    assert geom.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
    assert geom.GetDoubleSidedAttr().HasAuthoredValue()
    assert geom.GetDoubleSidedAttr().Get() is False
    assert geom.GetPointsAttr().GetTypeName() == Sdf.ValueTypeNames.Point3fArray
    extent = np.asarray(geom.GetExtentAttr().Get(), np.float64)
    pts = _points(prim)
    np.testing.assert_allclose(extent, [pts.min(axis=0), pts.max(axis=0)], atol=1e-7)
    computed = UsdGeom.Boundable.ComputeExtentFromPlugins(geom, Usd.TimeCode.Default())
    np.testing.assert_allclose(extent, np.asarray(computed, np.float64), atol=1e-7)


def test_the_compliance_helper_is_not_vacuous(tmp_path):
    bad = tmp_path / "bad.usda"
    layer = Sdf.Layer.CreateNew(str(bad))
    for p in ("/o/m", "/o/m/n"):  # a gprim under a gprim, below an over
        spec = Sdf.CreatePrimInLayer(layer, p)
        spec.specifier, spec.typeName = Sdf.SpecifierDef, "Mesh"
    layer.Save()
    problems = " ".join(_compliance_problems(bad))
    assert "/o/m/n" in problems and "metersPerUnit" in problems


# --------------------------------------------------------------------------
# non-USD source: the node hierarchy, shared meshes stored once


def _gltf_like_scene() -> tuple[Scene, list[Mesh | None]]:
    cube = _box("cube")  # drawn by /root/a and /root/d
    tetra = Mesh(
        "tetra",
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
        [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    slab = _box("slab mesh", (2.0, 0.2, 1.0))  # under a path component that is no node
    bare = _box("bare")  # gets no outline
    root = _translate(1, 2, 3)
    a = root @ _rot_z(30) @ np.diag([2.0, 0.5, 1.5, 1.0])  # rotated and (non-uniformly) scaled
    nodes = [
        Node("/root", root),
        Node("/root/a", a, 0),
        Node("/root/a/b c", a @ _translate(0, 1, 0) @ _rot_z(-90), 1),
        Node("/root/d", root @ _translate(-3, 0, 0), 0),
        Node("/root/x/y", root @ _translate(0, 0, 5), 2),
        Node("/root/e", root @ _translate(0, -4, 0), 3),
    ]
    scene = Scene(
        (cube, tetra, slab, bare),
        tuple(nodes),
        source="scene.glb",
        up_axis="Z",
        meters_per_unit=0.01,
    )
    outlines = [_grown(cube), _grown(tetra, 1.2), _grown(slab), None]
    return scene, outlines


def _mesh_provenance(scene: Scene) -> list[dict | None]:
    return [
        {"mesh": m.name, "faces": m.n_faces, "extent": 0.05, "closed": True, "deviation": None}
        for m in scene.meshes[:-1]
    ] + [None]


def _write_gltf_like(path: Path) -> tuple[Scene, list[Mesh | None]]:
    scene, outlines = _gltf_like_scene()
    write_usd_sidecar(
        path, scene, outlines, provenance=PROVENANCE, mesh_provenance=_mesh_provenance(scene)
    )
    return scene, outlines


EXPECTED_OUTLINES = {  # source node path -> outline prim path
    "/root/a": "/root/a/cube_outline",
    "/root/a/b c": "/root/a/b_c/tetra_outline",
    "/root/d": "/root/d/cube_outline",
    "/root/x/y": "/root/x/y/slab_mesh_outline",
}


def test_hierarchy_sidecar_structure_and_geometry(tmp_path):
    path = tmp_path / "scene.outline.usda"
    scene, outlines = _write_gltf_like(path)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/root")
    # the source's hierarchy, names sanitised, every component an Xform
    for p in ["/root", "/root/a", "/root/a/b_c", "/root/d", "/root/x", "/root/x/y", "/root/e"]:
        prim = stage.GetPrimAtPath(p)
        assert prim and prim.IsDefined() and prim.GetTypeName() == "Xform", p
    assert not stage.GetPrimAtPath("/root/e").GetChildren()  # no outline for "bare"
    assert not UsdGeom.Xformable(stage.GetPrimAtPath("/root/x")).GetOrderedXformOps()
    by_path = {n.path: n for n in scene.nodes}
    for node_path, outline_path in EXPECTED_OUTLINES.items():
        node = by_path[node_path]
        prim = stage.GetPrimAtPath(outline_path)
        assert prim and prim.IsDefined(), outline_path
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(outline_path.rsplit("/", 1)[0]))
        ops = xf.GetOrderedXformOps()
        assert [op.GetOpName() for op in ops] == ["xformOp:transform"]
        assert not UsdGeom.Xformable(prim).GetOrderedXformOps()  # identity
        np.testing.assert_allclose(_world(prim), node.transform, atol=1e-9)
        _check_outline_prim(prim, outlines[node.mesh])
        info = _plain(dict(prim.GetCustomDataByKey("outlinebake")))
        mp = _mesh_provenance(scene)[node.mesh]
        assert info == {k: v for k, v in mp.items() if v is not None}
    # provenance
    assert _plain(dict(stage.GetRootLayer().customLayerData["outlinebake"])) == PROVENANCE_BACK


def test_hierarchy_shared_mesh_is_stored_once_and_reads_back_as_instances(tmp_path):
    path = tmp_path / "scene.outline.usda"
    scene, outlines = _write_gltf_like(path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    with_points = []
    layer.Traverse(
        Sdf.Path.absoluteRootPath,
        lambda p: with_points.append(str(p.GetPrimPath())) if p.name == "points" else None,
    )
    # three outlines, the shared cube's geometry once, under the abstract prototype root
    assert sorted(with_points) == sorted(
        [
            f"/{PROTOTYPE_ROOT}/cube_outline",
            "/root/a/b_c/tetra_outline",
            "/root/x/y/slab_mesh_outline",
        ]
    )
    stage = Usd.Stage.Open(layer)
    assert stage.GetPrimAtPath(f"/{PROTOTYPE_ROOT}").IsAbstract()
    a, d = (stage.GetPrimAtPath(EXPECTED_OUTLINES[p]) for p in ("/root/a", "/root/d"))
    assert a.IsInstance() and d.IsInstance() and a.GetPrototype() == d.GetPrototype()

    back = read_scene(path)
    assert back.up_axis == "Z" and back.meters_per_unit == pytest.approx(0.01)
    assert len(back.meshes) == 3
    got = {n.path: n for n in back.nodes}
    assert set(got) == set(EXPECTED_OUTLINES.values())
    assert got["/root/a/cube_outline"].mesh == got["/root/d/cube_outline"].mesh
    by_path = {n.path: n for n in scene.nodes}
    for node_path, outline_path in EXPECTED_OUTLINES.items():
        src, node = by_path[node_path], got[outline_path]
        np.testing.assert_allclose(node.transform, src.transform, atol=1e-9)
        np.testing.assert_allclose(
            back.meshes[node.mesh].vertices, outlines[src.mesh].vertices, rtol=1e-6, atol=1e-6
        )
        assert np.array_equal(back.meshes[node.mesh].faces, outlines[src.mesh].faces)


def test_hierarchy_sidecar_passes_the_compliance_checker(tmp_path):
    path = tmp_path / "scene.outline.usda"
    _write_gltf_like(path)
    assert _compliance_problems(path) == []


def test_outline_names_do_not_collide_with_nodes(tmp_path):
    cube = _box("cube")
    scene = Scene(
        (cube,),
        (
            Node("/n", np.eye(4), 0),
            Node("/n/cube_outline", _translate(1, 0, 0)),
            Node("/n 2", np.eye(4), 0),
            Node("/n_2", _translate(0, 1, 0), 0),
        ),
    )
    path = tmp_path / "c.outline.usda"
    write_usd_sidecar(path, scene, [_grown(cube)], provenance={}, mesh_provenance=[None])
    stage = Usd.Stage.Open(str(path))
    assert stage.GetPrimAtPath("/n/cube_outline").IsA(UsdGeom.Xform)  # the source's node
    assert stage.GetPrimAtPath("/n/cube_outline_1").IsA(UsdGeom.Mesh)
    assert stage.GetPrimAtPath("/n_2/cube_outline") and stage.GetPrimAtPath("/n_2_1/cube_outline")
    np.testing.assert_allclose(
        _world(stage.GetPrimAtPath("/n_2_1/cube_outline")), _translate(0, 1, 0)
    )
    back = read_scene(path)
    assert len(back.meshes) == 1 and len(back.nodes) == 3


# --------------------------------------------------------------------------
# USD sources: an override layer composed over the source


def _usd_sidecar(tmp_path: Path, source: Path, name: str = "sidecar.outline.usda"):
    scene = read_scene(source)
    outlines = [_grown(m) for m in scene.meshes]
    out = tmp_path / name
    write_usd_sidecar(
        out,
        scene,
        outlines,
        provenance=PROVENANCE,
        mesh_provenance=[{"mesh": m.name} for m in scene.meshes],
        source_layer=source.name,
    )
    return scene, outlines, out


def _root_layer(tmp_path: Path, sidecar: Path, source: Path) -> Path:
    """``root.usda`` sublayering the side-car (relative) and the source (absolute)."""
    side = Sdf.Layer.FindOrOpen(str(sidecar))
    meta = f'    defaultPrim = "{side.defaultPrim}"\n' if side.defaultPrim else ""
    up = side.pseudoRoot.GetInfo("upAxis")
    mpu = side.pseudoRoot.GetInfo("metersPerUnit")
    root = tmp_path / "root.usda"
    root.write_text(
        f'#usda 1.0\n(\n{meta}    metersPerUnit = {mpu}\n    upAxis = "{up}"\n'
        f"    subLayers = [\n        @./{sidecar.name}@,\n"
        f"        @{source.resolve()}@\n    ]\n)\n"
    )
    return root


@pytest.mark.parametrize("rel", USD_ASSETS)
def test_usd_sidecar_composes_over_the_source(tmp_path, rel):
    source = _asset(rel)
    scene, outlines, sidecar = _usd_sidecar(tmp_path, source)
    stage = Usd.Stage.Open(str(_root_layer(tmp_path, sidecar, source)), Usd.Stage.LoadAll)
    assert scene.nodes
    for node in scene.nodes:
        src_prim = stage.GetPrimAtPath(node.path)
        assert src_prim and src_prim.IsA(UsdGeom.Mesh), node.path  # the source is intact
        expected = (
            Sdf.Path(node.path).GetParentPath().AppendChild(Sdf.Path(node.path).name + "_outline")
        )
        prim = stage.GetPrimAtPath(expected)
        assert prim and prim.IsDefined() and prim.IsA(UsdGeom.Mesh), expected
        np.testing.assert_allclose(_world(prim), node.transform, atol=1e-9)
        np.testing.assert_allclose(_world(prim), _world(src_prim), atol=1e-9)
        _check_outline_prim(prim, outlines[node.mesh])
        assert _plain(dict(prim.GetCustomDataByKey("outlinebake"))) == {
            "mesh": scene.meshes[node.mesh].name
        }
    assert not [
        p
        for p in Usd.PrimRange.Stage(stage)
        if p.IsA(UsdGeom.Gprim) and p.GetParent().IsA(UsdGeom.Gprim)
    ]  # no nested gprims
    side = Usd.Stage.Open(str(sidecar))
    assert UsdGeom.GetStageUpAxis(side) == scene.up_axis
    assert UsdGeom.GetStageMetersPerUnit(side) == pytest.approx(scene.meters_per_unit)
    assert _plain(dict(side.GetRootLayer().customLayerData["outlinebake"])) == PROVENANCE_BACK
    assert not side.GetRootLayer().subLayerPaths  # the user composes
    # every prim the side-car authors is an override except the outlines themselves
    specs = []
    side.GetRootLayer().Traverse(
        Sdf.Path.absoluteRootPath, lambda p: specs.append(p) if p.IsPrimPath() else None
    )
    for p in specs:
        spec = side.GetRootLayer().GetPrimAtPath(p)
        assert (spec.specifier == Sdf.SpecifierDef) == p.name.endswith("_outline"), p
    # read back through outlinebake: the source meshes plus one outline per mesh node
    back = read_scene(tmp_path / "root.usda")
    assert len(back.nodes) == 2 * len(scene.nodes)


@pytest.mark.parametrize("rel", USD_ASSETS)
def test_usd_sidecar_passes_the_compliance_checker(tmp_path, rel):
    source = _asset(rel)
    _scene, _outlines, sidecar = _usd_sidecar(tmp_path, source)
    # opened alone the side-car's prims are overs without a defining opinion: the checks run
    # on the stage's traversal and on every prim (the outlines under the overs included)
    assert _compliance_problems(sidecar) == []
    if getattr(UsdUtils, "ComplianceChecker", None) is None:
        # composed over the source, the side-car adds no problem the source does not have
        root = _root_layer(tmp_path, sidecar, source)
        composed = {name for name, _ in _validation(root)}
        alone = {name for name, _ in _validation(source)}
        metadata = {
            "usdValidation:StageMetadataChecker/MissingDefaultPrim",
            "usdGeomValidators:StageMetadataChecker/MissingMetersPerUnitMetadata",
        }
        assert composed <= alone - metadata


def test_teapot_outline_follows_the_model_variant(tmp_path):
    source = _asset("e_usdwg_teapot_component/Teapot.usd")
    _scene, _outlines, sidecar = _usd_sidecar(tmp_path, source)
    layer = Sdf.Layer.FindOrOpen(str(sidecar))
    assert layer.GetPrimAtPath("/Teapot{modelVariant=Utah}Geometry_outline")
    # the shading variant only binds materials: it does not hold the outline
    assert "shadingVariant" not in layer.ExportToString()
    root = _root_layer(tmp_path, sidecar, source)
    stage = Usd.Stage.Open(str(root), Usd.Stage.LoadAll)
    assert stage.GetPrimAtPath("/Teapot/Geometry_outline")
    teapot = stage.GetPrimAtPath("/Teapot")
    shading = teapot.GetVariantSets().GetVariantSet("shadingVariant")
    other = [v for v in shading.GetVariantNames() if v != shading.GetVariantSelection()]
    assert other
    shading.SetVariantSelection(other[0])  # another glaze, same shape
    assert stage.GetPrimAtPath("/Teapot/Geometry_outline")
    teapot.GetVariantSets().GetVariantSet("modelVariant").SetVariantSelection("Fancy")
    assert stage.GetPrimAtPath("/Teapot/Geometry")  # the other teapot's mesh
    assert not stage.GetPrimAtPath("/Teapot/Geometry_outline")  # no stale Utah outline


SYNTHETIC_SOURCE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World" (
    kind = "assembly"
)
{
    double3 xformOp:translate = (10, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]

    def Xform "tree1" (
        instanceable = true
        references = </_Protos/Tree>
    )
    {
        double3 xformOp:translate = (0, 0, 1)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Xform "tree2" (
        instanceable = true
        references = </_Protos/Tree>
    )
    {
        double3 xformOp:translate = (0, 0, 2)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Xform "tree3" (
        instanceable = true
        references = @./tree.usda@</Tree>
    )
    {
        double3 xformOp:translate = (0, 0, 3)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Mesh "box1" (
        instanceable = true
        references = </Protos/Box>
    )
    {
        double3 xformOp:translate = (3, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def Mesh "box2" (
        instanceable = true
        references = </Protos/Box>
    )
    {
        double3 xformOp:translate = (4, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def PointInstancer "rocks"
    {
        point3f[] positions = [(0, 5, 0), (1, 5, 0), (2, 5, 0)]
        int[] protoIndices = [0, 0, 1]
        rel prototypes = [</World/rocks/Protos/Rock>, </World/rocks/Protos/pebble>]

        def Scope "Protos"
        {
            def Xform "Rock"
            {
                double3 xformOp:scale = (2, 2, 2)
                uniform token[] xformOpOrder = ["xformOp:scale"]

                def Mesh "rock"
                {
                    int[] faceVertexCounts = [3, 3, 3, 3]
                    int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
                    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
                    double3 xformOp:translate = (0, 0.5, 0)
                    uniform token[] xformOpOrder = ["xformOp:translate"]
                }
            }

            def Mesh "pebble"
            {
                int[] faceVertexCounts = [3, 3, 3, 3]
                int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
                point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
            }
        }
    }

    def Xform "moved"
    {
        double3 xformOp:translate = (0, 7, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]

        def Mesh "pinned"
        {
            int[] faceVertexCounts = [3, 3, 3, 3]
            int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
            point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
            uniform token purpose = "render"
            token visibility = "invisible"
            double3 xformOp:translate = (1, 1, 1)
            uniform token[] xformOpOrder = ["!resetXformStack!", "xformOp:translate"]
        }

        def Xform "pinned_outline"
        {
        }
    }

    def Xform "swap" (
        variants = {
            string look = "red"
            string shape = "tall"
        }
        prepend variantSets = ["shape", "look"]
    )
    {
        variantSet "look" = {
            "blue" {
                over "geo"
                {
                    color3f[] primvars:displayColor = [(0, 0, 1)]
                }
            }
            "red" {
                over "geo"
                {
                    color3f[] primvars:displayColor = [(1, 0, 0)]
                }
            }
        }
        variantSet "shape" = {
            "flat" {
                def Mesh "geo"
                {
                    int[] faceVertexCounts = [3, 3, 3, 3]
                    int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
                    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 0.1, 0), (0, 0, 1)]
                }
            }
            "tall" {
                def Mesh "geo"
                {
                    int[] faceVertexCounts = [3, 3, 3, 3]
                    int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
                    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 5, 0), (0, 0, 1)]
                }
            }
        }
    }
}

class "_Protos"
{
    def Xform "Tree"
    {
        def Mesh "leaf"
        {
            int[] faceVertexCounts = [3, 3, 3, 3]
            int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
            point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
            double3 xformOp:translate = (0, 1, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }
    }
}

def Scope "Protos"
{
    def Mesh "Box"
    {
        int[] faceVertexCounts = [3, 3, 3, 3]
        int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (2, 0, 0), (0, 2, 0), (0, 0, 2)]
    }
}
"""


TREE_FILE = """#usda 1.0
(
    defaultPrim = "Tree"
)

def Xform "Tree"
{
    def Mesh "leaf"
    {
        int[] faceVertexCounts = [3, 3, 3, 3]
        int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    }
}
"""


def test_usd_sidecar_instancing_variants_and_copied_opinions(tmp_path, caplog):
    source = tmp_path / "src" / "city.usda"
    source.parent.mkdir()
    source.write_text(SYNTHETIC_SOURCE)
    (source.parent / "tree.usda").write_text(TREE_FILE)
    with caplog.at_level(logging.WARNING, logger="outlinebake"):
        scene, outlines, sidecar = _usd_sidecar(tmp_path, source, "city.outline.usda")
    layer = Sdf.Layer.FindOrOpen(str(sidecar))
    # the pebble is itself a point-instancer prototype root (a sibling would not be
    # instanced) and tree3 is an instance of another file's prim: both skipped
    skipped = sorted(layer.customLayerData["outlinebake"]["skipped"])
    assert skipped == ["/World/rocks/instance_2", "/World/tree3/leaf"]
    assert "skipped" in caplog.text
    assert not layer.GetPrimAtPath("/World/rocks/Protos/pebble_outline")

    stage = Usd.Stage.Open(str(_root_layer(tmp_path, sidecar, source)), Usd.Stage.LoadAll)
    by_path = {n.path: n for n in scene.nodes}
    # instanceable Mesh prims are ordinary prims: one sibling each, geometry stored once
    for name in ("box1", "box2"):
        prim = stage.GetPrimAtPath(f"/World/{name}_outline")
        assert prim.IsInstance()
        np.testing.assert_allclose(_world(prim), by_path[f"/World/{name}"].transform, atol=1e-12)
        _check_outline_prim(prim, outlines[by_path[f"/World/{name}"].mesh])
    assert layer.GetPrimAtPath(f"/{PROTOTYPE_ROOT}/box1_outline").attributes.get("points")
    assert not layer.GetPrimAtPath("/World/box1_outline").attributes.get("points")
    # the point instancer's prototype mesh gets its outline beside it, inside the prototype
    rock = stage.GetPrimAtPath("/World/rocks/Protos/Rock/rock_outline")
    local = np.array(UsdGeom.Xformable(rock).GetLocalTransformation()).T
    np.testing.assert_allclose(local, _translate(0, 0.5, 0), atol=1e-12)
    # native instances of a class in the same layer stack: the outline sits beside the
    # class's mesh, every instance composes it as an instance proxy
    assert layer.GetPrimAtPath("/_Protos/Tree/leaf_outline")
    for name in ("tree1", "tree2"):
        proxy = stage.GetPrimAtPath(f"/World/{name}/leaf_outline")
        assert proxy and proxy.IsInstanceProxy()
        np.testing.assert_allclose(
            _world(proxy), by_path[f"/World/{name}/leaf"].transform, atol=1e-12
        )
        _check_outline_prim(proxy, outlines[by_path[f"/World/{name}/leaf"].mesh])
    # a mesh that resets the transform stack: the outline resets it too, and copies
    # purpose and visibility; the name is free of the source's own "pinned_outline"
    pinned = stage.GetPrimAtPath("/World/moved/pinned_outline_1")
    assert UsdGeom.Xformable(pinned).GetResetXformStack()
    np.testing.assert_allclose(_world(pinned), by_path["/World/moved/pinned"].transform)
    assert UsdGeom.Imageable(pinned).GetPurposeAttr().Get() == "render"
    assert UsdGeom.Imageable(pinned).GetVisibilityAttr().Get() == "invisible"
    # variant geometry: the outline lives in the "shape" variant, not in "look"
    assert layer.GetPrimAtPath("/World{shape=tall}swap/geo_outline") is None
    assert layer.GetPrimAtPath("/World/swap{shape=tall}geo_outline")
    swap = stage.GetPrimAtPath("/World/swap")
    swap.GetVariantSets().GetVariantSet("look").SetVariantSelection("blue")
    assert stage.GetPrimAtPath("/World/swap/geo_outline")
    swap.GetVariantSets().GetVariantSet("shape").SetVariantSelection("flat")
    assert stage.GetPrimAtPath("/World/swap/geo")
    assert not stage.GetPrimAtPath("/World/swap/geo_outline")
    swap.GetVariantSets().GetVariantSet("shape").SetVariantSelection("tall")

    # read back composed: every instance of the rock draws the outline with the rock
    back = read_scene(tmp_path / "root.usda")
    nodes = {n.path: n for n in back.nodes}
    for i in (0, 1):
        rock_node = nodes[f"/World/rocks/instance_{i}/rock"]
        outline_node = nodes[f"/World/rocks/instance_{i}/rock_outline"]
        np.testing.assert_allclose(outline_node.transform, rock_node.transform, atol=1e-12)
    assert [p for p in nodes if p.startswith("/World/rocks/instance_2")] == [
        "/World/rocks/instance_2"
    ]  # the pebble, no outline
    for name in ("tree1", "tree2"):
        np.testing.assert_allclose(
            nodes[f"/World/{name}/leaf_outline"].transform,
            nodes[f"/World/{name}/leaf"].transform,
            atol=1e-12,
        )
    assert "/World/tree3/leaf" in nodes and "/World/tree3/leaf_outline" not in nodes
    assert _compliance_problems(sidecar) == []


def test_usd_sidecar_needs_the_source(tmp_path):
    source = _asset("e_openusd_lefthanded_mesh/lefthandedMesh.usda")
    scene = read_scene(source)
    gone = Scene(scene.meshes, scene.nodes, source=str(tmp_path / "gone.usda"))
    with pytest.raises(WriteError, match="cannot open the USD source"):
        write_usd_sidecar(
            tmp_path / "x.outline.usda",
            gone,
            list(scene.meshes),
            provenance={},
            mesh_provenance=[None],
            source_layer="gone.usda",
        )


# --------------------------------------------------------------------------
# formats, determinism, errors


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_sidecar_bytes_are_deterministic(tmp_path, suffix):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = tmp_path / "a" / f"scene.outline{suffix}"
    second = tmp_path / "b" / f".outlinebake-tmp-x123{suffix}"  # a temporary name
    _write_gltf_like(first)
    _write_gltf_like(second)
    assert first.read_bytes() == second.read_bytes()
    if suffix == ".usdc":
        assert first.read_bytes().startswith(b"PXR-USDC")
    else:
        assert first.read_bytes().startswith(b"#usda")
    assert b"outlinebake-tmp" not in second.read_bytes()
    back = read_scene(second)
    assert len(back.meshes) == 3 and len(back.nodes) == 4
    source = _asset("e_usdwg_chess_knight_usdc/Knight_geom.usd")
    _s, _o, one = _usd_sidecar(tmp_path / "a", source, f"Knight_geom.outline{suffix}")
    _s, _o, two = _usd_sidecar(tmp_path / "b", source, f".outlinebake-tmp-y9{suffix}")
    assert one.read_bytes() == two.read_bytes()


def test_usdc_sidecar_reads_like_usda(tmp_path):
    _write_gltf_like(tmp_path / "s.outline.usdc")
    _write_gltf_like(tmp_path / "s.outline.usda")
    a = Usd.Stage.Open(str(tmp_path / "s.outline.usda"))
    c = Usd.Stage.Open(str(tmp_path / "s.outline.usdc"))
    assert Sdf.Layer.FindOrOpen(str(tmp_path / "s.outline.usdc")).GetFileFormat().formatId == "usdc"
    for p in EXPECTED_OUTLINES.values():
        assert np.array_equal(_points(a.GetPrimAtPath(p)), _points(c.GetPrimAtPath(p)))
    assert _plain(dict(c.GetRootLayer().customLayerData["outlinebake"])) == PROVENANCE_BACK
    assert _compliance_problems(tmp_path / "s.outline.usdc") == []


def test_sidecar_input_errors(tmp_path):
    scene, outlines = _gltf_like_scene()
    with pytest.raises(ValueError, match="outlines"):
        write_usd_sidecar(
            tmp_path / "s.outline.usda",
            scene,
            outlines[:-1],
            provenance={},
            mesh_provenance=[None] * 4,
        )
    with pytest.raises(WriteError, match="side-car"):
        write_usd_sidecar(
            tmp_path / "s.outline.obj", scene, outlines, provenance={}, mesh_provenance=[None] * 4
        )
    sideways = Scene(scene.meshes, scene.nodes, up_axis="X")
    with pytest.raises(WriteError, match="upAxis"):
        write_usd_sidecar(
            tmp_path / "s.outline.usda",
            sideways,
            outlines,
            provenance={},
            mesh_provenance=[None] * 4,
        )
    assert not list(tmp_path.iterdir())


def test_usd_dict_value_conversions():
    got = usd_dict_value(
        {
            "b": True,
            "i": 3,
            "big": 1 << 40,
            "f": 0.5,
            "s": "x",
            "none": None,
            "ints": [1, 2],
            "bigs": [1, 1 << 40],
            "mixed": [1, 2.5],
            "flags": [True, False],
            "np": np.float32(0.25),
            "arr": np.array([1.0, 2.0]),
            "empty": [],
            "records": [{"a": 1}, {"b": None}],
            "path": Path("a/b"),
            "nested": {"k": {"none": None, "v": np.int64(7)}},
        }
    )
    assert isinstance(got["ints"], Vt.IntArray) and list(got["ints"]) == [1, 2]
    assert isinstance(got["bigs"], Vt.Int64Array)
    assert isinstance(got["mixed"], Vt.DoubleArray) and list(got["mixed"]) == [1.0, 2.5]
    assert isinstance(got["flags"], Vt.BoolArray)
    assert isinstance(got["arr"], Vt.DoubleArray)
    assert got["records"] == '[{"a":1},{"b":null}]'
    assert got["nested"] == {"k": {"v": 7}} and "none" not in got
    assert got["np"] == 0.25 and got["path"] == "a/b" and got["big"] == 1 << 40
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.customLayerData = {"outlinebake": got}  # every value is storable
    assert layer.customLayerData["outlinebake"]["nested"] == {"k": {"v": 7}}
