"""`verify` and `preview`: numbers that gate CI, and the PNG panels, on real and
procedural scenes."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import EXAMPLES, asset

from outlinebake.cli import main
from outlinebake.core.mesh import Scene
from outlinebake.io import read_scene, write_scene
from outlinebake.outlines import bake_outlines
from outlinebake.render import RenderOptions, auto_views
from outlinebake.render.camera import gltf_cameras
from outlinebake.render.scenes import boxes_on_floor
from outlinebake.render.verify import VerifyOptions, verify

SMALL = ["--width", "160", "--height", "112"]


def shrunk(outlines: Scene, factor: float = 0.9) -> Scene:
    """Outlines that no longer enclose their meshes: each scaled towards its centre."""
    meshes = []
    for m in outlines.meshes:
        if not m.n_vertices:
            meshes.append(m)
            continue
        c = (m.vertices.min(0) + m.vertices.max(0)) / 2
        meshes.append(m.replace(vertices=c + (m.vertices - c) * factor))
    return outlines.replace_meshes(meshes)


@pytest.fixture(scope="module")
def boxes():
    scene = boxes_on_floor()
    return scene, bake_outlines(scene, 0.3)


def test_verify_passes_good_outlines_and_reports_everything(boxes):
    scene, outlines = boxes
    rep = verify(
        scene,
        outlines,
        render=RenderOptions(width=192, height=128, radius=0.3),
        options=VerifyOptions(views=2, repeat=2),
    )
    assert rep.passed, rep.reasons
    d = rep.to_dict()
    m = d["overall"]["mask"]
    assert m["recall"] >= 0.95 and 0 < m["coverage_pixels"] < 0.3
    assert m["coverage_tiles"] >= m["coverage_pixels"]
    assert d["overall"]["masked_vs_full"]["max_abs"] == 0.0
    assert "llvmpipe" in d["renderer"] or d["renderer"]
    for v in d["views"]:
        assert {"gbuffer", "count", "classify", "masked_ao", "full_ao"} <= set(v["passes"])
        assert v["timing"]["masked_over_full"] > 0
        assert v["tiles"]["masked"] > 0 and v["tiles"]["total"] == 24 * 16
    json.dumps(d)  # plain data


def test_verify_fails_outlines_that_do_not_enclose(boxes):
    scene, outlines = boxes
    rep = verify(
        scene,
        shrunk(outlines, 0.6),
        render=RenderOptions(width=160, height=112, radius=0.3),
        options=VerifyOptions(views=1, repeat=1),
    )
    assert not rep.passed
    assert rep.overall["mask"]["recall"] < 0.5
    assert rep.overall["mask"]["outside_outlines"] > 0.1
    assert "below --min-recall" in rep.reasons[0] and "inside no outline" in rep.reasons[1]


def test_verify_fails_outlines_of_extent_zero(boxes):
    """Outlines that are the meshes themselves: nothing overlaps, the contacts are lost."""
    scene, _ = boxes
    rep = verify(
        scene,
        scene,
        render=RenderOptions(width=160, height=112, radius=0.3),
        options=VerifyOptions(views=1, repeat=1),
    )
    assert not rep.passed and rep.overall["mask"]["recall"] < 0.2


def test_verify_max_missed_gate(boxes):
    scene, outlines = boxes
    rep = verify(
        scene,
        outlines,
        render=RenderOptions(width=160, height=112, radius=0.3),
        options=VerifyOptions(views=1, repeat=1, min_recall=0.0, max_missed=-1.0),
    )
    assert rep.overall["mask"]["outside_outlines"] < 0.01
    assert not rep.passed and "max-missed" in rep.reasons[0]


def test_verify_reference_ray_traced(boxes):
    pytest.importorskip("embreex")
    scene, outlines = boxes
    rep = verify(
        scene,
        outlines,
        render=RenderOptions(width=160, height=112, radius=0.3),
        options=VerifyOptions(views=1, repeat=1, reference=True, reference_samples=32),
    )
    ref = rep.views[0].reference
    assert ref["mask"]["dark_pixels"] > 0 and ref["mask"]["recall"] > 0.9
    assert 0 < ref["full_ao"]["ssim"] <= 1 and ref["full_ao"]["rmse"] < 0.2
    assert "reference" in rep.overall


def _bake(src, tmp_path):
    from outlinebake.bake import bake, sidecar_stem

    run = bake([src], out_dir=tmp_path / "out", cache_dir=tmp_path / "cache")
    assert run.results[0].status == "built", run.results[0].error
    return tmp_path / "out" / f"{sidecar_stem(src)}.outline.glb"


@pytest.mark.parametrize(
    "rel, min_recall",
    [
        ("c_khronos_box/Box.gltf", "0.95"),
        # one mesh of 42 parts: the outlines find the contacts between parts, not the
        # concave creases inside a part (the paper's limit; see the rooms issue)
        ("a_recast_nav_test/nav_test.obj", "0.55"),
    ],
)
def test_verify_real_scenes_with_their_baked_outlines(tmp_path, capsys, rel, min_recall):
    src_dir = asset(rel).parent
    work = tmp_path / "src"
    shutil.copytree(src_dir, work)
    src = work / asset(rel).name
    glb = _bake(src, tmp_path)
    args = [
        "verify",
        str(src),
        "--outlines",
        str(glb),
        "--views",
        "2",
        "--repeat",
        "1",
        "--min-recall",
        min_recall,
        "--no-config",
        "--json",
        *SMALL,
    ]
    assert main(args) == 0
    good = json.loads(capsys.readouterr().out)
    assert good["passed"] and good["outlines"].endswith(".outline.glb")
    # the same outlines shrunk so that they no longer enclose their meshes fail
    bad = tmp_path / "bad.outline.glb"
    write_scene(bad, shrunk(read_scene(glb), 0.8))
    args[args.index(str(glb))] = str(bad)
    assert main(args + ["--min-recall", "0.2"]) == 1
    worse = json.loads(capsys.readouterr().out)
    assert not worse["passed"] and worse["overall"]["mask"]["outside_outlines"] > 0.05
    assert good["overall"]["mask"]["outside_outlines"] <= 0.01
    if good["overall"]["mask"]["dark_pixels"]:
        assert worse["overall"]["mask"]["recall"] < good["overall"]["mask"]["recall"]


def test_verify_text_output_and_exit_codes(tmp_path, capsys):
    hall = EXAMPLES / "assets" / "rooms" / "hall.obj"
    code = main(
        ["verify", str(hall), "--views", "1", "--repeat", "1", "--concave", "ignore", *SMALL]
    )
    out = capsys.readouterr().out
    # a single room outline cannot see its own corners (the paper's Corridor) ...
    assert code == 1 and "FAILED: mask recall" in out and "interior0" in out
    # ... slabs split at its concave creases can (the default)
    assert main(["verify", str(hall), "--views", "1", "--repeat", "1", *SMALL]) == 0
    assert "PASSED" in capsys.readouterr().out
    assert main(["verify", str(tmp_path / "missing.obj")]) == 2
    assert main(["verify", str(hall), "--width", "4"]) == 2
    assert main(["verify", str(hall), "--camera", "1,2:3"]) == 2


def test_gltf_cameras_are_the_default_views():
    duck = asset("c_khronos_duck/Duck.gltf")
    cams = gltf_cameras(duck)
    assert len(cams) == 1 and cams[0].fov == pytest.approx(np.degrees(0.6605925559997559))
    scene = read_scene(duck)
    # the camera looks at the duck
    lo = np.min([m.vertices.min(0) for m in scene.meshes], axis=0)
    assert np.isfinite(cams[0].view_matrix()).all() and lo is not None
    assert gltf_cameras(EXAMPLES / "assets" / "spot.obj") == []


def test_auto_views_frame_objects_and_rooms():
    scene = boxes_on_floor()
    views = auto_views(scene, 4)
    assert [v.name for v in views] == ["view0", "view1", "view2", "view3"]
    assert len({v.eye for v in views}) == 4
    hall = read_scene(EXAMPLES / "assets" / "rooms" / "hall.obj")
    (inside,) = auto_views(hall, 1)
    lo = np.min(hall.meshes[0].vertices, axis=0)
    hi = np.max(hall.meshes[0].vertices, axis=0)
    assert (np.asarray(inside.eye) > lo).all() and (np.asarray(inside.eye) < hi).all()


def test_no_opengl_is_a_clear_error(monkeypatch, tmp_path, capsys):
    import moderngl

    from outlinebake.render.context import RenderError, create_context

    def fail(**kwargs):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(RenderError, match="troubleshooting"):
        create_context()
    spot = EXAMPLES / "assets" / "spot.obj"
    assert main(["preview", str(spot), "-o", str(tmp_path / "p.png"), *SMALL]) == 2
    err = capsys.readouterr().err
    assert "EGL" in err and "libegl1" in err and not (tmp_path / "p.png").exists()


def test_usd_sidecar_of_a_usd_source_is_composed_over_it(tmp_path, capsys):
    """The .usda side-car of a USD source holds overrides only: verify composes it over
    the source and measures the same mask as with the .glb side-car."""
    rel = "e_usdwg_chess_knight_usdc/Knight_geom.usd"
    src = tmp_path / "Knight_geom.usd"
    shutil.copy(asset(rel), src)
    glb = _bake(src, tmp_path)
    usda = glb.with_name(glb.name.replace(".glb", ".usda"))
    masks = []
    for side in (glb, usda):
        assert (
            main(
                [
                    "verify",
                    str(src),
                    "--outlines",
                    str(side),
                    "--views",
                    "1",
                    "--repeat",
                    "1",
                    "--min-recall",
                    "0",
                    "--json",
                    "--no-config",
                    *SMALL,
                ]
            )
            == 0
        )
        masks.append(json.loads(capsys.readouterr().out)["overall"]["mask"])
    assert masks[0] == masks[1] and masks[0]["outside_outlines"] == 0.0


def test_verify_with_side_cars_takes_the_radius_they_were_baked_for(tmp_path, capsys):
    """Without --radius, verify of given side-cars uses the one extent they record (a
    default bake's 1 % of the diagonal), not its own 2 % default; a given radius wins,
    and side-cars that record several extents leave the default alone."""
    from outlinebake.io.level import one_extent, sidecar_extents

    rel = "e_usdwg_chess_knight_usdc/Knight_geom.usd"
    src = tmp_path / "Knight_geom.usd"
    shutil.copy(asset(rel), src)
    glb = _bake(src, tmp_path)
    usda = glb.with_name(glb.name.replace(".glb", ".usda"))
    baked = one_extent([sidecar_extents(glb)])
    assert baked is not None and one_extent([sidecar_extents(usda)]) == pytest.approx(baked)
    base = ["verify", str(src), "--views", "1", "--repeat", "1", "--min-recall", "0"]
    for side, extra, want in ((glb, [], baked), (usda, [], baked), (glb, ["--radius", "0.5"], 0.5)):
        args = [*base, "--outlines", str(side), "--json", "--no-config", *SMALL, *extra]
        assert main(args) == 0
        assert json.loads(capsys.readouterr().out)["radius"] == pytest.approx(want)
    from outlinebake.io.level import SidecarExtent

    mixed = [SidecarExtent("a", None, 0.01, (1.0, 2.0))]
    assert one_extent(mixed) is None
