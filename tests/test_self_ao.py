"""Baked self-occlusion (``self-ao``): a wrapped mesh's own AO in the side-car, masked at
render time.

A folded sheet with a non-manifold edge (as Sponza's curtains) takes the wrap: one
closed volume around all its folds, so the count never reaches 2 in the folds. Its
own AO, ray-traced per vertex on both sides, is baked once; the renderer adds 2 to
the count where it is below ``self-ao-below``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_bake import parse_glb

from outlinebake.bake import BakeOptions, bake
from outlinebake.core.bakeao import (
    AO_ATTRIBUTE,
    BakeAOOptions,
    bake_mesh_ao,
    is_baked_ao,
    split_baked_ao,
)
from outlinebake.core.mesh import Mesh, Node, Scene
from outlinebake.errors import ConfigError
from outlinebake.io import write_scene

RADIUS = 0.5


def curtain(name: str = "curtain") -> Mesh:
    """A zig-zag sheet hanging along y (6 folds 0.6 deep, 0.5 apart) with one fin face on
    a fold edge: an open non-manifold sheet, which repair does not close, so the ladder
    wraps it."""
    xs = np.arange(13) * 0.5
    zs = np.where(np.arange(13) % 2 == 0, 0.0, 0.6)
    ys = np.linspace(0.0, 3.0, 7)
    v = np.array([[x, y, z] for y in ys for x, z in zip(xs, zs)], np.float64)
    n = len(xs)
    f = []
    for r in range(6):
        for c in range(n - 1):
            a, b = r * n + c, r * n + c + 1
            f += [[a, b, b + n], [a, b + n, a + n]]
    v = np.vstack([v, [[xs[1], ys[1], -0.5]]])
    f.append([n + 1, 1, len(v) - 1])
    return Mesh(name, v, np.array(f, np.int64))


def _trace():
    pytest.importorskip("embreex")
    from outlinebake.render.reference import raytraced_ao

    return raytraced_ao


def test_options_are_checked():
    with pytest.raises(ConfigError):
        BakeAOOptions(self_ao="always")
    with pytest.raises(ConfigError):
        BakeAOOptions(self_ao_below=1.5)
    from outlinebake.errors import InputError
    from outlinebake.render import RenderOptions

    with pytest.raises(InputError):
        RenderOptions(self_ao_below=-0.1)


def test_an_open_sheet_is_baked_on_both_sides():
    ao = bake_mesh_ao(curtain(), RADIUS, _trace())
    assert ao.back is not None and len(ao.back) == len(ao.ao)
    # the folds occlude themselves on both sides: the inner fold edges of one side are
    # the outer ones of the other
    front_low, back_low = ao.ao < 0.9, ao.back < 0.9
    assert front_low.any() and back_low.any() and (front_low != back_low).any()
    m = ao.mesh()
    assert m.n_vertices == 2 * len(ao.vertices) and m.n_faces == 2 * len(ao.faces)
    np.testing.assert_array_equal(m.faces[len(ao.faces) :] - len(ao.vertices), ao.faces[:, ::-1])
    grey = m.attributes[AO_ATTRIBUTE]
    np.testing.assert_array_equal(grey[:, 0], np.concatenate([ao.ao, ao.back]))
    assert m.metadata["extras"]["outlinebake"]["baked_ao"]["two_sided"] is True


def _recall(outlines: Scene, scene: Scene, *, self_ao: bool) -> list[dict]:
    from outlinebake.render import RenderOptions
    from outlinebake.render.camera import parse_camera
    from outlinebake.render.verify import VerifyOptions, verify

    cams = [
        parse_camera("3,1.5,6:3,1.5,0:50", "Y"),  # the front (the faces' side)
        parse_camera("3,1.5,-5:3,1.5,0:50", "Y"),
    ]  # the back
    rep = verify(
        scene,
        outlines,
        cameras=cams,
        render=RenderOptions(width=200, height=136, radius=RADIUS, self_ao=self_ao),
        options=VerifyOptions(reference=True, repeat=1, reference_samples=32, min_recall=0.0),
    )
    return [{**v.reference["mask"], **v.geometric.to_dict()} for v in rep.views]


def test_the_mask_covers_the_sheets_own_occlusion_from_both_sides():
    _trace()
    from outlinebake.outlines import bake_outlines

    scene = Scene.single(curtain())
    outlines = bake_outlines(scene, RADIUS)
    kinds = [
        m.metadata["extras"]["outlinebake"]["kind"] for m in outlines.meshes if not is_baked_ao(m)
    ]
    assert kinds == ["wrap"]
    assert sum(is_baked_ao(m) for m in outlines.meshes) == 1
    without = _recall(outlines, scene, self_ao=False)
    with_ao = _recall(outlines, scene, self_ao=True)
    for a, b in zip(without, with_ao):
        # the wrap alone: one volume, the count is 1 on the whole sheet
        assert a["recall"] < 0.05
        assert b["recall"] >= 0.95
        # the geometric check sees the outlines' count, and the renderer's own part apart
        assert b["agreement"] == 1.0 and b["count_agreement"] == 1.0
        # per-vertex values spread over the strips next to a fold: the project's coverage
        # goal (2 x the occluded share + 0.05) still holds
        share = b["dark_pixels"] / b["visible_pixels"]
        assert b["coverage_pixels"] <= 2 * share + 0.05 and b["precision"] > 0.5


@pytest.fixture(scope="module")
def baked_curtain(tmp_path_factory):
    _trace()
    root = tmp_path_factory.mktemp("selfao")
    src = root / "curtain.glb"
    write_scene(src, Scene.single(curtain()))
    runs = [
        bake(
            [src],
            out_dir=root / f"out{k}",
            cache_dir=root / f"cache{k}",
            bake_options=BakeOptions(),
        )
        for k in (0, 1)
    ]
    return root, src, runs


def test_bake_writes_the_self_ao_into_the_gltf_side_car(baked_curtain):
    from outlinebake.cli._level import load_inputs_outlines
    from outlinebake.outlines import bake_outlines

    root, src, runs = baked_curtain
    (r,) = runs[0].results
    assert r.status == "built", r.error
    entry = r.meshes[0]
    assert entry["rung"] == "wrap" and entry["baked_ao"]["kept"] is True
    doc, _ = parse_glb((root / "out0" / "curtain.outline.glb").read_bytes())
    assert {m["name"] for m in doc["meshes"]} == {"curtain_outline", "curtain_ao"}
    assert doc["asset"]["extras"]["outlinebake"]["options"]["bakeao"]["self_ao"] == "all"
    # the loader reads the float accessibility exactly, and it is what memory bakes
    loaded = load_inputs_outlines(root / "out0", [str(src)], None)
    ao_meshes = [m for m in loaded.meshes if is_baked_ao(m)]
    assert len(ao_meshes) == 1
    mem = [
        m for m in bake_outlines(Scene.single(curtain()), entry["extent"]).meshes if is_baked_ao(m)
    ]
    np.testing.assert_array_equal(
        ao_meshes[0].attributes[AO_ATTRIBUTE], mem[0].attributes[AO_ATTRIBUTE]
    )
    outl, baked = split_baked_ao(loaded)
    assert baked is not None and all(
        not is_baked_ao(outl.meshes[n.mesh]) for n in outl.nodes if n.mesh is not None
    )


def test_usd_side_car_carries_both_sides(baked_curtain):
    from pxr import Usd, UsdGeom

    root, _, runs = baked_curtain
    stage = Usd.Stage.Open(str(root / "out0" / "curtain.outline.usda"))
    prim = stage.GetPrimAtPath("/curtain/curtain_ao")
    assert prim and prim.IsA(UsdGeom.Mesh)
    values = np.asarray(UsdGeom.PrimvarsAPI(prim).GetPrimvar("ambientOcclusion").Get())
    doc, _ = parse_glb((root / "out0" / "curtain.outline.glb").read_bytes())
    (mesh,) = [m for m in doc["meshes"] if m["name"] == "curtain_ao"]
    count = doc["accessors"][mesh["primitives"][0]["attributes"]["COLOR_0"]]["count"]
    assert len(values) == count == runs[0].results[0].meshes[0]["baked_ao"]["vertices"]
    assert values.min() < 0.9


def test_self_ao_bakes_are_deterministic(baked_curtain):
    root, _, _ = baked_curtain
    for name in ("curtain.outline.glb", "curtain.outline.usda"):
        assert (root / "out0" / name).read_bytes() == (root / "out1" / name).read_bytes()


def test_closed_meshes_and_self_ao_off_bake_no_ao(tmp_path):
    _trace()
    import trimesh

    box = trimesh.creation.box((1.0, 1.0, 1.0))
    src = tmp_path / "box.obj"
    write_scene(src, Scene.single(Mesh("box", box.vertices, box.faces)))
    sheet = tmp_path / "curtain.glb"
    write_scene(sheet, Scene.single(curtain()))
    run = bake([src], out_dir=tmp_path / "a", cache_dir=tmp_path / "ca")
    assert "baked_ao" not in run.results[0].meshes[0]  # a shell: nothing traced
    run = bake(
        [sheet],
        out_dir=tmp_path / "b",
        cache_dir=tmp_path / "cb",
        bakeao_options=BakeAOOptions(self_ao="off"),
    )
    doc, _ = parse_glb((tmp_path / "b" / "curtain.outline.glb").read_bytes())
    assert [m["name"] for m in doc["meshes"]] == ["curtain_outline"]
    assert "baked_ao" not in run.results[0].meshes[0]


def test_renderer_without_baked_ao_adds_nothing():
    from outlinebake.outlines import bake_outlines
    from outlinebake.render import Renderer, RenderOptions
    from outlinebake.render.camera import parse_camera
    from outlinebake.render.scenes import l_block

    scene = Scene((l_block(),), (Node("/L", np.eye(4), 0),))
    outlines = bake_outlines(scene, 0.25)
    with Renderer(scene, outlines, RenderOptions(width=64, height=48, radius=0.25)) as r:
        img = r.render(parse_camera("4,3,4:1,0.5,1:45", "Y"), outputs=("self_count", "count"))
    assert not img.images["self_count"].any()
    assert json.dumps(RenderOptions().self_ao)


def test_self_ao_all_masks_the_smooth_folds_of_a_closed_mesh(tmp_path):
    """The Duck is closed and smooth: its slabs count no fold (no crease), so with
    ``auto`` (wraps only) its own occlusion is missed; ``all`` bakes it into the side-car
    and the mask finds it (recall against ray-traced AO 0.21 -> 0.95 at 1080x720, two
    views; here at 200x136)."""
    _trace()
    from conftest import asset

    from outlinebake.core.outline import OutlineOptions
    from outlinebake.io import read_scene
    from outlinebake.io.sidecars import load_outlines
    from outlinebake.render import RenderOptions
    from outlinebake.render.verify import VerifyOptions, verify

    src = asset("c_khronos_duck/Duck.gltf")
    scene = read_scene(src)
    recall = {}
    for mode in ("auto", "all"):
        out = tmp_path / mode
        run = bake(
            [src],
            outline_options=OutlineOptions(extent=0.1),
            bakeao_options=BakeAOOptions(self_ao=mode),
            out_dir=out,
            force=True,
        )
        entry = run.results[0].meshes[0]
        assert entry["rung"] == "slabs"
        assert entry.get("baked_ao", {}).get("kept", False) is (mode == "all")
        outlines = load_outlines(out / "Duck.outline.glb", src)
        rep = verify(
            scene,
            outlines,
            render=RenderOptions(width=200, height=136, radius=0.1),
            options=VerifyOptions(
                views=2, reference=True, repeat=1, reference_samples=32, min_recall=0.0
            ),
        )
        recall[mode] = rep.overall["reference"]["mask"]["recall"]
    assert recall["auto"] < 0.5 and recall["all"] >= 0.85, recall


def test_self_ao_all_keeps_only_faces_the_extent_can_resolve():
    """A per-vertex value is interpolated across its faces: on a face much longer than
    the AO radius it would mask the face whole or not at all (a six-face room's corners
    are all self-occluded). ``all`` keeps a non-wrap mesh's bake on the faces whose
    longest edge is at most FINE_FACE x the extent, and traces nothing for a mesh that
    has none; a wrap keeps every face, as ``auto`` always did."""
    from outlinebake.core.bakeao import FINE_FACE, _longest_edges, mesh_self_ao
    from outlinebake.render.scenes import box_room

    def never(*args, **kwargs):
        raise AssertionError("a coarse mesh is not traced")

    room = box_room((6.0, 3.0, 4.0)).meshes[0]
    assert mesh_self_ao(room, "slabs", 0.1, never) == (None, False)
    # a fine fold (the curtain, 0.5 apart) beside one long panel
    sheet = curtain()
    panel = np.array([[0.0, -1.0, 0.0], [6.0, -1.0, 0.0], [6.0, -1.0, 3.0]])
    v = np.vstack([sheet.vertices, panel])
    f = np.vstack([sheet.faces, [[len(sheet.vertices) + k for k in range(3)]]])
    mixed = Mesh("mixed", v, f)
    extent = 0.5
    ao, keep = mesh_self_ao(mixed, "shell", extent, _trace(), BakeAOOptions(self_ao="all"))
    assert keep and ao is not None
    assert np.all(_longest_edges(ao.vertices, ao.faces) <= FINE_FACE * extent)
    assert len(ao.faces) == len(sheet.faces) - 1  # the panel and the long fin left out
    wrap, _ = mesh_self_ao(mixed, "wrap", extent, _trace(), BakeAOOptions(self_ao="all"))
    assert wrap is not None and len(wrap.faces) == len(f)


def test_a_mesh_with_invalid_rows_is_baked_on_the_rest(tmp_path):
    """A face through a non-finite vertex, or past the last one, is left out of the bake
    (as the ladder leaves it out of the outline) instead of failing the file: a sheet
    with one NaN vertex once built its wrap and then lost the file to the AO bake."""
    sheet = curtain()
    n = len(sheet.vertices)
    v = np.vstack([sheet.vertices, [[np.nan, 0.0, 0.0]]])
    f = np.vstack([sheet.faces, [[0, 1, n], [0, 1, n + 5]]])
    bad = Mesh("bad", v, f)
    ao, keep = mesh_self_ao_of(bad)
    assert keep and ao is not None and len(ao.faces) == len(sheet.faces)
    src = tmp_path / "bad.obj"
    rows = [f"v {x} {y} {z}" for x, y, z in v] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f[:-1]
    ]
    src.write_text("\n".join(rows) + "\n")
    run = bake([src], out_dir=tmp_path / "out", force=True)
    assert run.results[0].status == "built", run.results[0].error


def mesh_self_ao_of(mesh: Mesh):
    from outlinebake.core.bakeao import mesh_self_ao

    return mesh_self_ao(mesh, "wrap", RADIUS, _trace())
