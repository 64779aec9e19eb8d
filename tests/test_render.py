"""The OdSSAO renderer on llvmpipe: counting, masking, the pass graph, precision, goldens.

Geometric oracle: in :func:`boxes_on_floor` every outline is a miter shell, so the
outline of a box is the box grown by the extent ``r`` (sharp corners) and the
floor's outline reaches ``r`` above the floor. A floor point is masked exactly
when its Chebyshev distance to a box footprint is under ``r``; a box side point
exactly when it is less than ``r`` above the floor.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from outlinebake.outlines import bake_outlines
from outlinebake.render import Camera, Renderer, RenderOptions, auto_views, renderer
from outlinebake.render.context import create_context
from outlinebake.render.renderer import needed_passes
from outlinebake.render.scenes import box_positions, boxes_on_floor

GOLDEN = Path(__file__).parent / "golden"
REGEN = os.environ.get("OUTLINEBAKE_REGEN_GOLDEN") == "1"
R = 0.3


@pytest.fixture(scope="module")
def ctx():
    c = create_context()
    yield c
    c.release()


@pytest.fixture(scope="module")
def boxes():
    scene = boxes_on_floor()
    return scene, bake_outlines(scene, R)


def world_positions(frame, camera: Camera) -> np.ndarray:
    inv = np.linalg.inv(camera.view_matrix())
    p = frame.images["position"].astype(np.float64)
    return p @ inv[:3, :3].T + inv[:3, 3]


def expected_mask(scene, world, visible, r, offset=(0.0, 0.0, 0.0)):
    """(expected, decidable): the oracle, and pixels far enough from its boundary."""
    world = world - np.asarray(offset)
    x, y, z = world[..., 0], world[..., 1], world[..., 2]
    boxes = [(lo - offset, hi - offset) for lo, hi in box_positions(scene)]
    cheb = np.full(x.shape, np.inf)
    for lo, hi in boxes:
        dx = np.maximum(lo[0] - x, x - hi[0])
        dz = np.maximum(lo[2] - z, z - hi[2])
        cheb = np.minimum(cheb, np.maximum(dx, dz))
    floor = visible & (np.abs(y) < 1e-4 * r)
    side = visible & ~floor & (cheb < 1e-3 * r) & (y > 0)
    expected = (floor & (cheb < r)) | (side & (y < r))
    margin = 0.12 * r
    decidable = (floor & (np.abs(cheb - r) > margin)) | (side & (np.abs(y - r) > margin))
    return expected, decidable


def close_camera(scene, offset=(0.0, 0.0, 0.0), scale=1.0, eye_height=None):
    lo, hi = box_positions(scene)[0]
    corner = np.array([hi[0], lo[1], hi[2]])
    d = np.array([1.0, 0.0, 1.0]) / np.sqrt(2) * 3.0 * scale
    eye = corner + d
    eye[1] = lo[1] + (eye_height if eye_height is not None else 1.2 * scale)
    return Camera(tuple(eye), tuple(corner + np.array([0, 0.3 * scale, 0])), fov=50.0)


def test_passes_run_only_when_an_output_needs_them(ctx, boxes):
    scene, outlines = boxes
    cam = auto_views(scene, 1)[0]
    with Renderer(scene, outlines, RenderOptions(width=96, height=64, radius=R), ctx=ctx) as r:
        assert r.render(cam, outputs=("mask",)).ran == ["gbuffer", "count"]
        timing_only = r.render(cam, outputs=("mask",), read=False)
        assert timing_only.ran == ["gbuffer", "count"] and timing_only.images == {}
        assert r.render(cam, outputs=("phong",)).ran == ["gbuffer", "phong"]
        assert r.render(cam, outputs=("full_ao_raw",)).ran == ["gbuffer", "full_ao"]
        ran = r.render(cam, outputs=("masked_ao",)).ran
        assert ran == ["gbuffer", "count", "classify", "masked_ao", "blur_masked"]
        assert "full_ao" not in ran
    # nothing about outlines is needed for full AO alone: no outlines given works
    with Renderer(scene, None, RenderOptions(width=96, height=64, radius=R), ctx=ctx) as r:
        assert r.render(cam, outputs=("full_ao",)).ran == ["gbuffer", "full_ao", "blur_full"]
        with pytest.raises(Exception, match="need the outlines"):
            r.render(cam, outputs=("mask",))
    assert needed_passes(["composed"]) == [
        "gbuffer",
        "count",
        "classify",
        "masked_ao",
        "blur_masked",
        "compose",
    ]


@pytest.mark.parametrize("strategy", ["compute", "depth"])
def test_masked_ao_equals_full_ao_bit_for_bit_on_the_mask(ctx, boxes, strategy):
    scene, outlines = boxes
    opts = RenderOptions(width=200, height=136, radius=R, strategy=strategy)
    with Renderer(scene, outlines, opts, ctx=ctx) as r:
        for cam in auto_views(scene, 2):
            img = r.render(cam, outputs=("mask", "masked_ao_raw", "full_ao_raw")).images
            m = img["mask"]
            assert m.sum() > 200
            masked, full = img["masked_ao_raw"], img["full_ao_raw"]
            assert np.array_equal(masked[m].view(np.uint32), full[m].view(np.uint32))
            assert (masked[~m] == 1.0).all()
            assert (full[m] < 1.0).any()  # the identity is not between two blank images


def test_compute_and_depth_strategies_agree(ctx, boxes):
    scene, outlines = boxes
    cam = auto_views(scene, 1)[0]
    out = {}
    for strategy in ("compute", "depth"):
        with Renderer(
            scene,
            outlines,
            RenderOptions(width=160, height=100, radius=R, strategy=strategy),
            ctx=ctx,
        ) as r:
            f = r.render(cam, outputs=("masked_ao_raw", "tiles", "mask"))
            out[strategy] = f
    a, b = out["compute"].images, out["depth"].images
    np.testing.assert_allclose(a["masked_ao_raw"], b["masked_ao_raw"], atol=1e-6)
    np.testing.assert_array_equal(a["tiles"], b["tiles"])
    assert out["compute"].masked_tiles == int(a["tiles"].sum()) > 0


def test_boxes_on_a_floor_mask_the_contact_bands_not_the_open_floor(ctx, boxes):
    scene, outlines = boxes
    with Renderer(scene, outlines, RenderOptions(width=320, height=220, radius=R), ctx=ctx) as r:
        for cam in auto_views(scene, 2) + [close_camera(scene)]:
            f = r.render(cam, outputs=("position", "visible", "mask"))
            expected, decidable = expected_mask(
                scene, world_positions(f, cam), f.images["visible"], R
            )
            got = f.images["mask"]
            assert expected[decidable].sum() > 100
            wrong = (got != expected) & decidable
            assert wrong.sum() <= 0.002 * decidable.sum(), (cam.name, wrong.sum())
            # the open floor far from every box is never masked
            assert not (got & decidable & ~expected).any() or wrong.sum() < 5


def test_counting_with_the_camera_inside_an_outline(ctx, boxes):
    """The eye is inside the floor's outline (lower than the extent): zfail stays right,
    zpass (the paper's) loses the contact bands, since it counts from the eye."""
    scene, outlines = boxes
    cam = close_camera(scene, eye_height=0.5 * R)
    got = {}
    for counting in ("zfail", "zpass"):
        with Renderer(
            scene,
            outlines,
            RenderOptions(width=240, height=160, radius=R, counting=counting),
            ctx=ctx,
        ) as r:
            f = r.render(cam, outputs=("position", "visible", "mask"))
            expected, decidable = expected_mask(
                scene, world_positions(f, cam), f.images["visible"], R
            )
            got[counting] = (
                ((f.images["mask"] != expected) & decidable).sum(),
                expected[decidable].sum(),
            )
    wrong, total = got["zfail"]
    assert total > 100 and wrong <= 0.002 * total
    wrong_zpass, _ = got["zpass"]
    assert wrong_zpass > 0.5 * total


def test_counting_survives_a_far_translation_and_a_tiny_extent(ctx):
    """1e5 from the origin, extent 1e-3 of the scene's size: camera-relative matrices in
    float64 and a tight depth range keep the mask the same as at the origin."""
    masks = []
    for offset in ((0.0, 0.0, 0.0), (1e5, 1e5, -1e5)):
        scene = boxes_on_floor(offset=offset)
        diag = float(np.linalg.norm(np.ptp(np.vstack([scene.meshes[0].vertices + offset]), axis=0)))
        r = 1e-3 * diag
        outlines = bake_outlines(scene, r)
        lo, _ = box_positions(scene)[0]
        _, hi = box_positions(scene)[0]
        corner = np.array([hi[0], lo[1], hi[2]])
        eye = corner + np.array([0.05, 0.04, 0.07])
        cam = Camera(tuple(eye), tuple(corner), fov=50.0)
        with Renderer(
            scene, outlines, RenderOptions(width=240, height=160, radius=r), ctx=ctx
        ) as rr:
            f = rr.render(cam, outputs=("position", "visible", "mask"))
        expected, decidable = expected_mask(
            scene, world_positions(f, cam), f.images["visible"], r, offset
        )
        got = f.images["mask"]
        assert expected[decidable].sum() > 200
        assert ((got != expected) & decidable).sum() <= 0.003 * decidable.sum()
        masks.append(got)
    assert (masks[0] != masks[1]).mean() < 0.003


def test_a_room_counts_one_on_its_walls_in_both_countings(ctx):
    """The paper's single (inward) outline of a room: one everywhere, corners lost. The
    target starts at the number of inward outlines under zfail (they hold infinity)."""
    from conftest import EXAMPLES

    from outlinebake.core.regions import ConcaveOptions
    from outlinebake.io import read_scene

    scene = read_scene(EXAMPLES / "assets" / "rooms" / "hall.obj")
    r = 0.2
    outlines = bake_outlines(scene, r, concave=ConcaveOptions(mode="ignore"))
    cams = auto_views(scene, 2)
    assert cams[0].name.startswith("interior")
    for counting in ("zfail", "zpass"):
        with Renderer(
            scene,
            outlines,
            RenderOptions(width=160, height=100, radius=r, counting=counting),
            ctx=ctx,
        ) as rr:
            f = rr.render(cams[0], outputs=("count", "visible"))
            c = f.images["count"][f.images["visible"]]
            assert (c == 1.0).mean() > 0.995, (counting, np.unique(c, return_counts=True))


def test_stand_alone_and_blur_stay_in_range(ctx, boxes):
    scene, outlines = boxes
    cam = auto_views(scene, 1)[0]
    with Renderer(scene, outlines, RenderOptions(width=160, height=100, radius=R), ctx=ctx) as r:
        img = r.render(cam, outputs=("standalone", "masked_ao", "full_ao", "mask")).images
    for k in ("standalone", "masked_ao", "full_ao"):
        assert np.isfinite(img[k]).all() and img[k].min() >= 0 and img[k].max() <= 1.0 + 1e-6
    assert img["standalone"][img["mask"]].mean() < 0.9
    assert img["standalone"][~img["mask"]].min() >= 0.5


# ------------------------------------------------------------------ golden images


def _compare_golden(name: str, image: np.ndarray, tmp_path: Path) -> None:
    from PIL import Image

    path = GOLDEN / f"{name}.png"
    if REGEN or not path.exists():
        if not REGEN:
            pytest.fail(f"no golden image {path}; run with OUTLINEBAKE_REGEN_GOLDEN=1")
        Image.fromarray(image).save(path)
        return
    ref = np.asarray(Image.open(path).convert(image.ndim == 3 and "RGB" or "L"))
    assert ref.shape == image.shape, f"{name}: size {image.shape} != golden {ref.shape}"
    diff = np.abs(ref.astype(np.int16) - image.astype(np.int16))
    bad = diff > 3
    if bad.mean() > 0.002 or diff.mean() > 0.5:
        out = tmp_path / f"{name}.diff.png"
        Image.fromarray((np.clip(diff * 16, 0, 255)).astype(np.uint8)).save(out)
        Image.fromarray(image).save(tmp_path / f"{name}.actual.png")
        pytest.fail(
            f"{name} differs from {path} on {bad.mean():.2%} of pixels (mean "
            f"{diff.mean():.2f}/255); diff image: {out}; regenerate with "
            "OUTLINEBAKE_REGEN_GOLDEN=1 if the change is intended"
        )


def test_golden_images(ctx, boxes, tmp_path):
    if "llvmpipe" not in ctx.info["GL_RENDERER"]:
        pytest.skip("golden images are for Mesa llvmpipe only; other renderers round differently")
    scene, outlines = boxes
    cam = auto_views(scene, 1)[0]
    with Renderer(scene, outlines, RenderOptions(width=192, height=128, radius=R), ctx=ctx) as r:
        img = r.render(cam, outputs=("composed", "mask", "full_ao")).images
    _compare_golden("boxes_composed", img["composed"], tmp_path)
    _compare_golden("boxes_mask", (img["mask"] * 255).astype(np.uint8), tmp_path)
    _compare_golden(
        "boxes_full_ao", (np.clip(img["full_ao"], 0, 1) * 255).astype(np.uint8), tmp_path
    )


def test_inward_parts_count_per_part_not_per_mesh(ctx):
    """Two rooms' single (inward) shells, as two meshes or merged into one: the
    depth-fail count starts at the number of inward *parts*, so both agree."""
    from outlinebake.core.mesh import Mesh, Node, Scene
    from outlinebake.core.regions import ConcaveOptions
    from outlinebake.render.scenes import box_room, translation

    one = box_room((4.0, 3.0, 4.0))
    room = one.meshes[0]
    scene = Scene((room,), (Node("/a", np.eye(4), 0), Node("/b", translation((5, 0, 0)), 0)))
    shells = bake_outlines(scene, 0.2, concave=ConcaveOptions(mode="ignore"))
    verts, faces, offset = [], [], 0
    for node in shells.nodes:
        m = shells.meshes[node.mesh]
        verts.append(m.vertices @ node.transform[:3, :3].T + node.transform[:3, 3])
        faces.append(m.faces + offset)
        offset += m.n_vertices
    merged = Scene(
        (Mesh("all", np.vstack(verts), np.vstack(faces)),), (Node("/all", np.eye(4), 0),)
    )
    cam = Camera((0.0, 1.2, 0.0), (1.9, 0.5, 1.0), fov=70.0)
    opts = RenderOptions(width=120, height=80, radius=0.2)
    with Renderer(scene, shells, opts, ctx=ctx) as a, Renderer(scene, merged, opts, ctx=ctx) as b:
        fa = a.render(cam, outputs=("count", "visible"))
        fb = b.render(cam, outputs=("count",))
    vis = fa.images["visible"]
    assert vis.any()
    np.testing.assert_array_equal(fa.images["count"][vis], fb.images["count"][vis])


def _listed(buffer) -> set[tuple[int, int, int]]:
    """A blur pass's list of half tiles read back, checked for its form (in tile
    order and by half, two per work group, none twice), as the set of (tile x, tile y
    from the bottom, half)."""
    groups, _, _, n = np.frombuffer(buffer.read(16), np.uint32).tolist()
    assert groups == (n + 1) // 2
    ids = np.frombuffer(buffer.read(4 * n, offset=16), np.uint32) if n else np.zeros(0, np.uint32)
    x, half, y = (ids & 0x3FFF).astype(np.int64), ids >> 14 & 3, (ids >> 16).astype(np.int64)
    assert np.all(np.diff((y * 16384 + x) * 4 + half) > 0)
    return set(zip(x.tolist(), y.tolist(), half.tolist()))


def _grown(cells: np.ndarray, reach: int, axis: int) -> np.ndarray:
    """``cells`` grown by ``reach`` cells along ``axis`` (1: x, 0: y)."""
    n = cells.shape[axis]
    padded = np.pad(cells, [(reach, reach) if a == axis else (0, 0) for a in (0, 1)])
    out = np.zeros_like(cells)
    for d in range(-reach, reach + 1):
        out |= np.take(padded, np.arange(reach + d, reach + d + n), axis=axis)
    return out


def _cover(cells: np.ndarray) -> set[tuple[int, int, int]]:
    """The half tiles (x, y, half) that cover quarter ``cells`` (2 TH, 2 TW) as the
    lists do: one row or column of two, or one quarter, as that half (0 / 1 lower /
    upper rows, 2 / 3 left / right columns); more, or a diagonal, as both rows."""
    out = set()
    th, tw = cells.shape[0] // 2, cells.shape[1] // 2
    for y in range(th):
        for x in range(tw):
            c = cells[2 * y : 2 * y + 2, 2 * x : 2 * x + 2]  # [b, a]
            if not c.any():
                continue
            if not c[1].any():
                halves = [0]
            elif not c[0].any():
                halves = [1]
            elif c[:, 0].all() and not c[:, 1].any():
                halves = [2]
            elif c[:, 1].all() and not c[:, 0].any():
                halves = [3]
            else:
                halves = [0, 1]
            out |= {(x, y, h) for h in halves}
    return out


@pytest.mark.parametrize(
    "size,blur_radius,tile",
    [
        ((200, 136), 4, 8),
        ((203, 131), 9, 8),
        ((160, 100), 4, 4),
        ((150, 97), 3, 8),
        ((122, 90), 2, 4),
        ((230, 150), 5, 16),
        ((131, 97), 30, 4),  # a reach of 15 quarters: the compaction's general path
    ],
)
@pytest.mark.parametrize("group", [None, 1024])
def test_masked_blur_equals_the_full_blur_of_masked_ao_bit_for_bit(
    ctx, boxes, size, blur_radius, tile, group, monkeypatch
):
    """The blur of masked AO runs only on the half tiles that cover the quarter
    tiles within the blur radius of a masked quarter; everywhere (on and off them)
    it gives the bits of the same blur run over the whole image, since off the mask
    masked AO is exactly 1."""
    if group is not None:  # the compaction's work group as on a GPU
        monkeypatch.setattr(renderer, "COMPACT_CPU", group)
    scene, outlines = boxes
    common = dict(width=size[0], height=size[1], radius=R, blur_radius=blur_radius, tile=tile)
    quarter = tile // 2
    reach = -(-blur_radius // quarter)
    out: dict[bool, list] = {}
    lists = []  # per view: the halves of both passes
    for masked_blur in (True, False):
        with Renderer(
            scene, outlines, RenderOptions(masked_blur=masked_blur, **common), ctx=ctx
        ) as r:
            out[masked_blur] = []
            for cam in auto_views(scene, 2) + [close_camera(scene)]:
                out[masked_blur].append(
                    r.render(cam, outputs=("masked_ao", "masked_ao_raw", "count", "tiles"))
                )
                if masked_blur:
                    lists.append((_listed(r.b_blur_h), _listed(r.b_blur_v)))
    kinds = set()
    for a, b, (h, v) in zip(out[True], out[False], lists):
        ia, ib = a.images, b.images
        assert np.array_equal(
            ia["masked_ao_raw"].view(np.uint32), ib["masked_ao_raw"].view(np.uint32)
        )
        assert np.array_equal(ia["masked_ao"].view(np.uint32), ib["masked_ao"].view(np.uint32))
        assert (ia["masked_ao"] < 1.0).any()
        # the lists against the oracle: the quarters with a count >= 2 (as classified;
        # their tiles are the masked tiles), grown by the reach in x (the horizontal
        # pass), then in y (the vertical one), each covered by halves
        th, tw = ia["tiles"].shape
        masked = np.zeros((th * tile, tw * tile), bool)
        masked[: size[1], : size[0]] = ia["count"][::-1] >= 1.5  # GL rows from the bottom
        cells = masked.reshape(2 * th, quarter, 2 * tw, quarter).any(axis=(1, 3))
        assert np.array_equal(cells.reshape(th, 2, tw, 2).any(axis=(1, 3)), ia["tiles"][::-1])
        grown_x = _grown(cells, reach, 1)
        assert h == _cover(grown_x) and v == _cover(_grown(grown_x, reach, 0))
        kinds |= {k for *_, k in h | v}
        # work skipped: fewer halves than the image's (the horizontal pass's may be
        # fewer than the masked tiles' too)
        assert 0 < len(h) < len(v) == a.blur_halves < 2 * a.total_tiles
        assert b.blur_halves is None
    assert kinds == {0, 1, 2, 3}  # rows and columns, lower, upper, left and right


def test_blur_of_an_all_one_image_is_exactly_one(ctx, boxes):
    """The property the masked blur rests on, on the full-image path: where every tap
    reads 1 the bilateral blur writes exactly 1 (not 1 - 1 ulp from a division)."""
    scene, _ = boxes
    with Renderer(scene, None, RenderOptions(width=96, height=64, radius=R), ctx=ctx) as r:
        cam = auto_views(scene, 1)[0]
        r.render(cam, outputs=("full_ao_raw",), read=False)
        r.f_ao["full"].clear(1.0, 1.0, 1.0, 1.0)
        r._blur("full")
        out = r._read(r.t_blurred["full"], 1)[..., 0]
    assert (out.view(np.uint32) == np.float32(1.0).view(np.uint32)).all()


def test_merged_outlines_count_as_one_draw_per_node(ctx, boxes):
    """merge-outlines (the default) draws every placed outline from one world-space
    buffer: the same counts as a draw per node, mirrored nodes and rooms included
    (but for the odd silhouette pixel the two roundings put on different sides)."""
    from outlinebake.core.mesh import Node, Scene
    from outlinebake.core.regions import ConcaveOptions
    from outlinebake.render.scenes import box_room

    scene, outlines = boxes
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirrored = Scene(
        scene.meshes,
        scene.nodes
        + tuple(Node(n.name + "_m", mirror @ n.transform, n.mesh) for n in scene.nodes[1:]),
    )
    room = box_room((9.0, 3.0, 9.0))
    cases = [
        (scene, outlines, auto_views(scene, 1)[0]),
        (mirrored, bake_outlines(mirrored, R), auto_views(mirrored, 1)[0]),
        (
            room,
            bake_outlines(room, 0.2, concave=ConcaveOptions(mode="ignore")),
            auto_views(room, 1)[0],
        ),
    ]
    for sc, ol, cam in cases:
        counts = {}
        for merge in (True, False):
            with Renderer(
                sc,
                ol,
                RenderOptions(width=200, height=136, radius=R, merge_outlines=merge),
                ctx=ctx,
            ) as r:
                assert len(r._outline_draws) == (1 if merge else len(ol.nodes))
                f = r.render(cam, outputs=("count", "visible"))
                counts[merge] = f.images["count"][f.images["visible"]]
        assert (counts[True] != counts[False]).mean() < 2e-3
        # a mirrored node's outward outline stays outward: it does not hold infinity
        assert counts[True].min() >= 1 and (counts[True] >= 2).mean() < 0.5


def test_isolated_outlines_are_skipped_with_the_same_counts(ctx, boxes):
    """skip-isolated (the default) leaves out the outline of a mesh whose outline box
    meets no other mesh's box: the G-buffer writes its 1 instead, and every count
    (so the mask) stays the same; the floor's and the boxes' outlines, which overlap,
    are drawn."""
    from outlinebake.core.mesh import Node, Scene
    from outlinebake.render.renderer import isolated_outlines
    from outlinebake.render.scenes import box_mesh, translation

    scene, outlines = boxes
    assert isolated_outlines(scene, outlines)[0] == []
    far = box_mesh("far", (-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))
    lone = Scene(
        scene.meshes + (far,),
        scene.nodes + (Node("/far", translation((0.0, 0.0, 9.0)), len(scene.meshes)),),
    )
    lone_outlines = bake_outlines(lone, R)
    skipped, based = isolated_outlines(lone, lone_outlines)
    assert skipped == [len(lone.nodes) - 1] and based == {len(lone.nodes) - 1}
    cam = Camera((6.0, 5.0, 12.0), (0.0, 0.3, 3.0), fov=60.0)
    for counting in ("zfail", "zpass"):
        got = {}
        for skip in (True, False):
            with Renderer(
                lone,
                lone_outlines,
                RenderOptions(
                    width=240, height=160, radius=R, skip_isolated=skip, counting=counting
                ),
                ctx=ctx,
            ) as r:
                assert r.skipped == (skipped if skip else [])
                f = r.render(cam, outputs=("count", "visible", "mask", "masked_ao"))
                got[skip] = f.images
        vis = got[True]["visible"]
        assert np.array_equal(got[True]["count"][vis], got[False]["count"][vis]), counting
        assert np.array_equal(got[True]["mask"], got[False]["mask"])
        assert np.array_equal(
            got[True]["masked_ao"].view(np.uint32), got[False]["masked_ao"].view(np.uint32)
        )
        assert got[True]["mask"].sum() > 100


def _subdivided(mesh, times: int = 2):
    """``mesh`` with every triangle split in four ``times`` times (vertices shared)."""
    from outlinebake.core.mesh import Mesh

    v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    for _ in range(times):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = len(v) + inv.reshape(3, -1).T
        v = np.vstack([v, (v[uniq[:, 0]] + v[uniq[:, 1]]) / 2])
        a, b, c = f.T
        ab, bc, ca = mid.T
        f = np.concatenate(
            [np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
        )
    return Mesh(mesh.name, v, f)


def test_box_shaped_outlines_are_drawn_as_twelve_triangles(ctx, boxes):
    """box-outlines (the default): an outline that is an axis-aligned box, however
    finely tessellated, is drawn as the box's 12 triangles: the same counts; an
    outline that is not a box (a sphere-like or open one) is drawn as it is."""
    from outlinebake.render.renderer import box_outline

    scene, outlines = boxes
    fine = outlines.replace_meshes(tuple(_subdivided(m) for m in outlines.meshes))
    assert all(m.n_faces == 16 * n.n_faces for m, n in zip(fine.meshes, outlines.meshes))
    assert all(box_outline(m) is not None for m in fine.meshes)
    # not a box: a corner pulled in, or a face missing
    bent = fine.meshes[0].vertices.copy()
    bent[0] += 0.01 * (bent.mean(axis=0) - bent[0])
    assert box_outline(fine.meshes[0].replace(vertices=bent)) is None
    assert box_outline(fine.meshes[0].replace(faces=fine.meshes[0].faces[1:])) is None
    cam = auto_views(scene, 1)[0]
    counts = {}
    for on in (True, False):
        with Renderer(
            scene, fine, RenderOptions(width=200, height=136, radius=R, box_outlines=on), ctx=ctx
        ) as r:
            assert len(r.boxed) == (len(fine.meshes) if on else 0)
            f = r.render(cam, outputs=("count", "visible", "mask"))
            counts[on] = f.images["count"][f.images["visible"]]
    assert (counts[True] != counts[False]).mean() < 2e-3
    assert (counts[True] >= 2).sum() > 100
