"""Image metrics of ``outlinebake verify`` and the ray-traced AO reference."""

from __future__ import annotations

import numpy as np
import pytest

from outlinebake.errors import InputError, MissingDependencyError
from outlinebake.render import reference
from outlinebake.render.metrics import (
    AOError,
    MaskMetrics,
    ao_error,
    mask_metrics,
    max_abs,
    rmse,
    ssim,
    tile_mask,
)
from outlinebake.render.reference import has_embree, raytraced_ao

C1, C2 = 0.01**2, 0.03**2

# --------------------------------------------------------------------------- metrics


def test_rmse_and_max_abs_with_and_without_where():
    a = np.array([[0.0, 1.0], [2.0, 3.0]])
    b = np.zeros((2, 2))
    assert rmse(a, b) == pytest.approx(np.sqrt(14 / 4))
    assert max_abs(a, b) == 3.0
    diag = np.array([[True, False], [False, True]])
    assert rmse(a, b, diag) == pytest.approx(np.sqrt(9 / 2))
    assert max_abs(a, b, np.array([[True, True], [False, False]])) == 1.0
    none = np.zeros((2, 2), dtype=bool)
    assert rmse(a, b, none) == 0.0 and max_abs(a, b, none) == 0.0
    # Unselected pixels are ignored, NaN included.
    a_nan = a.copy()
    a_nan[0, 1] = np.nan
    assert rmse(a_nan, b, diag) == pytest.approx(np.sqrt(9 / 2))
    with pytest.raises(InputError):
        rmse(a_nan, b)
    assert isinstance(rmse(a, b), float) and isinstance(max_abs(a, b), float)


def test_shape_mismatch_raises():
    a = np.zeros((4, 5))
    with pytest.raises(InputError):
        rmse(a, np.zeros((5, 4)))
    with pytest.raises(InputError):
        max_abs(a, a, np.ones((4, 4), dtype=bool))
    with pytest.raises(InputError):
        ssim(a, np.zeros((4, 6)))
    with pytest.raises(InputError):
        ssim(np.zeros(5), np.zeros(5))
    with pytest.raises(InputError):
        mask_metrics(np.zeros((4, 5), bool), np.ones((4, 4), bool), a)
    with pytest.raises(InputError):
        mask_metrics(np.zeros((3, 5), bool), np.ones((4, 5), bool), a)
    with pytest.raises(InputError):
        ao_error(a, a, np.ones((5, 4), bool))
    with pytest.raises(InputError):
        tile_mask(np.zeros(7, bool), 4)
    with pytest.raises(InputError):
        tile_mask(np.zeros((4, 4), bool), 0)


def test_ssim_identical_negative_and_constant():
    rng = np.random.default_rng(3)
    a = rng.random((32, 40))
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    neg = ssim(a, 1.0 - a)
    assert neg < 0.5
    assert neg < 0.0  # structure is anti-correlated
    # Constant images: no NaN, the luminance term alone.
    z = np.zeros((16, 16))
    assert ssim(z, z) == 1.0
    s01 = ssim(z, np.ones((16, 16)))
    assert np.isfinite(s01)
    assert s01 == pytest.approx(C1 / (1.0 + C1), rel=1e-9)
    s56 = ssim(np.full((9, 9), 0.5), np.full((9, 9), 0.6))
    assert s56 == pytest.approx((2 * 0.5 * 0.6 + C1) / (0.25 + 0.36 + C1), rel=1e-9)
    # data_range scales the constants.
    s01_255 = ssim(z, np.ones((16, 16)), data_range=255.0)
    c1 = (0.01 * 255) ** 2
    assert s01_255 == pytest.approx(c1 / (1.0 + c1), rel=1e-9)
    assert ssim(a, 1.0 - a, np.zeros(a.shape, bool)) == 1.0


def test_ssim_window_radius_is_five_pixels():
    rng = np.random.default_rng(5)
    a = rng.random((33, 33))
    b = a.copy()
    b[16, 16] += 0.5
    yy, xx = np.mgrid[:33, :33]
    cheb = np.maximum(abs(yy - 16), abs(xx - 16))
    # Pixels more than 5 away never see the change; those at 5 do.
    assert ssim(a, b, cheb > 5) == pytest.approx(1.0, abs=1e-12)
    assert ssim(a, b, (yy == 16) & (xx == 21)) < 1.0 - 1e-9
    assert ssim(a, b, cheb <= 2) < 0.99
    with pytest.raises(InputError):
        ssim(a, b, sigma=0.0)
    bad = a.copy()
    bad[0, 0] = np.inf
    with pytest.raises(InputError):
        ssim(bad, a)


def test_tile_mask_partial_last_tile():
    m = np.zeros((5, 7), dtype=bool)
    assert tile_mask(m, 4).shape == (2, 2)
    assert not tile_mask(m, 4).any()
    m[4, 6] = True  # the lone pixel of the partial bottom-right tile
    np.testing.assert_array_equal(tile_mask(m, 4), [[False, False], [False, True]])
    m[0, 3] = True
    np.testing.assert_array_equal(tile_mask(m, 4), [[True, False], [False, True]])
    np.testing.assert_array_equal(tile_mask(m, 1), m)
    assert tile_mask(m, 100).shape == (1, 1) and tile_mask(m, 100)[0, 0]
    assert tile_mask(np.zeros((8, 16), bool), 8).shape == (1, 2)


def _hand_scene():
    nan = np.nan
    ao = np.array(
        [[1.0, 0.5, 0.2, nan], [1.0, 0.8, 0.95, nan], [0.0, 1.0, 1.0, nan], [1.0, 1.0, 1.2, nan]]
    )
    visible = np.ones((4, 4), dtype=bool)
    visible[:, 3] = False
    mask = np.array([[0, 1, 1, 1], [0, 1, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]], dtype=bool)
    return mask, visible, ao


def test_mask_metrics_by_hand():
    mask, visible, ao = _hand_scene()
    mm = mask_metrics(mask, visible, ao, tile=2, dark_threshold=0.9)
    assert isinstance(mm, MaskMetrics)
    assert mm.visible_pixels == 12
    assert mm.mask_pixels == 4  # (0,3) is masked but shows background
    assert mm.coverage_pixels == pytest.approx(4 / 12)
    assert mm.dark_pixels == 4  # 0.5, 0.2, 0.8, 0.0 (0.95 is not dark)
    assert mm.recall == pytest.approx(3 / 4)  # (2,0) is missed
    assert mm.precision == pytest.approx(3 / 4)  # (3,0) is masked but bright
    # occlusion 0.5 + 0.8 + 0.2 + 0.05 + 1.0 = 2.55 (1.2 clips to 0); missed 0.05 + 1.0
    assert mm.missed_occlusion == pytest.approx(1.05 / 2.55)
    # 2x2 tiles: all four hold a visible pixel; the bottom-right holds no mask.
    assert mm.coverage_tiles == pytest.approx(3 / 4)
    # 3x3 tiles (partial last row/column): the right column of tiles is background only.
    assert mask_metrics(mask, visible, ao, tile=3).coverage_tiles == 1.0
    d = mm.to_dict()
    assert d == {
        "visible_pixels": 12,
        "mask_pixels": 4,
        "coverage_pixels": 0.333333,
        "coverage_tiles": 0.75,
        "dark_pixels": 4,
        "recall": 0.75,
        "precision": 0.75,
        "missed_occlusion": 0.411765,
    }
    assert all(type(v) in (int, float) for v in d.values())
    assert type(d["visible_pixels"]) is int and type(d["recall"]) is float


def test_mask_metrics_edge_cases():
    mask, visible, ao = _hand_scene()
    # A full mask misses nothing.
    full = mask_metrics(np.ones((4, 4), bool), visible, ao, tile=2)
    assert full.recall == 1.0 and full.missed_occlusion == 0.0 and full.coverage_pixels == 1.0
    assert full.precision == pytest.approx(4 / 12)
    # An empty mask: precision 1 by convention, recall 0, everything missed.
    empty = mask_metrics(np.zeros((4, 4), bool), visible, ao, tile=2)
    assert empty.precision == 1.0 and empty.recall == 0.0 and empty.missed_occlusion == 1.0
    assert empty.coverage_tiles == 0.0
    # No darkness at all.
    bright = mask_metrics(mask, visible, np.ones((4, 4)))
    assert bright.dark_pixels == 0 and bright.recall == 1.0 and bright.missed_occlusion == 0.0
    # Nothing visible.
    blind = mask_metrics(mask, np.zeros((4, 4), bool), ao)
    assert blind.visible_pixels == 0 and blind.coverage_pixels == 0.0
    assert blind.coverage_tiles == 0.0 and blind.recall == 1.0 and blind.precision == 1.0
    # The threshold is strict: 0.8 is not below 0.8.
    assert mask_metrics(mask, visible, ao, dark_threshold=0.8).dark_pixels == 3
    with pytest.raises(InputError):  # a visible NaN
        mask_metrics(mask, np.ones((4, 4), bool), ao)


def test_ao_error():
    rng = np.random.default_rng(11)
    ref = rng.random((24, 24))
    visible = np.zeros((24, 24), bool)
    visible[4:20, 2:22] = True
    ref_bg = np.where(visible, ref, np.nan)
    same = ao_error(ref_bg, ref_bg, visible)
    assert isinstance(same, AOError)
    assert same.max_abs == 0.0 and same.rmse == 0.0 and same.ssim == pytest.approx(1.0)
    test = ref.copy()
    test[10, 10] += 0.3
    test[0, 0] += 5.0  # background: ignored
    err = ao_error(test, ref_bg, visible)
    assert err.max_abs == pytest.approx(0.3)
    assert err.rmse == pytest.approx(0.3 / np.sqrt(visible.sum()))
    assert 0.0 < err.ssim < 1.0
    d = err.to_dict()
    assert set(d) == {"max_abs", "rmse", "ssim"} and all(type(v) is float for v in d.values())
    assert d["max_abs"] == 0.3
    with pytest.raises(InputError):
        ao_error(test, np.where(visible, np.nan, ref), visible)


# --------------------------------------------------------------------------- ray-traced AO


def _quad(c0, du, dv):
    c0, du, dv = (np.asarray(x, dtype=np.float64) for x in (c0, du, dv))
    return np.array([c0, c0 + du, c0 + du + dv, c0 + dv]), np.array([[0, 1, 2], [0, 2, 3]])


def _merge(*quads):
    vs, fs, off = [], [], 0
    for v, f in quads:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs), np.vstack(fs)


def _floor(half=50.0, z=0.0):
    return _quad([-half, -half, z], [2 * half, 0, 0], [0, 2 * half, 0])


def _corner(size=100.0):
    """Floor z=0 and walls x=0, y=0, all over [0, size]: the inside of a box corner."""
    return _merge(
        _quad([0, 0, 0], [size, 0, 0], [0, size, 0]),
        _quad([0, 0, 0], [0, size, 0], [0, 0, size]),
        _quad([0, 0, 0], [0, 0, size], [size, 0, 0]),
    )


UP = np.array([[0.0, 0.0, 1.0]])
DIAG = np.ones((1, 3)) / np.sqrt(3.0)


@pytest.fixture
def embree():
    pytest.importorskip("embreex")


def test_open_floor_is_fully_accessible(embree):
    v, f = _floor()
    pts = np.array([[0.0, 0.0, 0.0], [10.0, -20.0, 0.0], [0.0, 0.0, 0.0]])
    nrm = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    ao = raytraced_ao(v, f, pts, nrm, radius=10.0, samples=64)
    assert ao.dtype == np.float32 and ao.shape == (3,)
    np.testing.assert_array_equal(ao, 1.0)


def test_corner_of_three_walls(embree):
    # Normal along the diagonal: the open octant holds sqrt(3)/4 ~ 0.433 of the
    # cosine-weighted hemisphere; every other ray hits a wall at once.
    v, f = _corner()
    ao = raytraced_ao(v, f, np.zeros((1, 3)), DIAG, radius=50.0, samples=256)
    assert 0.38 < ao[0] < 0.49
    # Several seeds average close to the analytic value.
    many = [
        raytraced_ao(v, f, np.zeros((1, 3)), DIAG, radius=50.0, samples=256, seed=s)[0]
        for s in range(8)
    ]
    assert np.mean(many) == pytest.approx(np.sqrt(3) / 4, abs=0.02)
    # A floor point near the corner is partly occluded, one far out in the room is not.
    near_far = raytraced_ao(
        v,
        f,
        np.array([[0.5, 0.5, 0.0], [60.0, 60.0, 0.0]]),
        np.repeat(UP, 2, axis=0),
        radius=5.0,
        samples=128,
    )
    assert 0.3 < near_far[0] < 0.95
    assert near_far[1] == 1.0


def test_rays_bounded_near_the_radius_count_what_unbounded_rays_count(embree, monkeypatch):
    # Embree stops each ray a little past the radius; the float64 test of the hit's
    # distance decides as before. A bumpy sheet far larger than the radius, with a
    # ceiling at about the radius (hits just inside and just outside it): the same
    # values, bit for bit, as rays that run on to their first hit however far.
    rng = np.random.default_rng(3)
    n = 40
    x, y = np.meshgrid(np.linspace(0, 100, n), np.linspace(0, 100, n))
    z = np.sin(x / 5) * np.cos(y / 7) + rng.normal(0, 0.05, x.shape)
    v = np.c_[x.ravel(), y.ravel(), z.ravel()]
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    f = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    v, f = _merge((v, f), _floor(z=2.5))
    pts = v[: n * n : 7]
    nrm = np.repeat(UP, len(pts), axis=0)
    bounded = raytraced_ao(v, f, pts, nrm, radius=2.0, samples=32)
    monkeypatch.setattr(reference, "_TFAR_SLACK", 1e30)  # rays as long as they go
    unbounded = raytraced_ao(v, f, pts, nrm, radius=2.0, samples=32)
    np.testing.assert_array_equal(bounded, unbounded)
    assert 0.0 < bounded.min() < 1.0 and bounded.max() == 1.0


def test_rays_traced_on_several_threads_give_the_same_values(embree, monkeypatch):
    # chunks of rays go to a thread pool where the parallel kernels may run; each chunk
    # writes its own points, so the thread count never changes a value
    v, f = _corner()
    rng = np.random.default_rng(4)
    pts = rng.uniform(0.1, 20, (500, 3)) * [1, 1, 0]
    nrm = np.repeat(UP, len(pts), axis=0)
    monkeypatch.setattr(reference, "_ray_threads", lambda chunks: 1)
    one = raytraced_ao(v, f, pts, nrm, radius=15.0, samples=16, chunk=160)
    used = []
    monkeypatch.setattr(reference, "_ray_threads", lambda chunks: used.append(chunks) or 3)
    three = raytraced_ao(v, f, pts, nrm, radius=15.0, samples=16, chunk=160)
    assert used == [50]
    np.testing.assert_array_equal(one, three)
    assert 0.0 < one.min() < one.max() <= 1.0


def test_low_ceiling_is_nearly_black(embree):
    v, f = _merge(_floor(), _quad([-5, -5, 0.01], [10, 0, 0], [0, 10, 0]))
    ao = raytraced_ao(v, f, np.zeros((1, 3)), UP, radius=1.0, samples=128)
    assert ao[0] < 0.02


def test_radius_bounds_the_occlusion(embree):
    # A ceiling 2 above the floor: hits travel >= 2.
    v, f = _merge(_floor(), _floor(z=2.0))
    pts, nrm = np.zeros((1, 3)), UP
    assert raytraced_ao(v, f, pts, nrm, radius=1.0)[0] == 1.0
    assert raytraced_ao(v, f, pts, nrm, radius=1.99)[0] == 1.0
    # Within radius 4 a ray hits when cos(theta) >= 1/2: 3/4 of the cosine-weighted
    # hemisphere, exactly 48 of the 64 stratified samples.
    assert raytraced_ao(v, f, pts, nrm, radius=4.0, samples=64)[0] == pytest.approx(0.25, abs=0.02)
    assert raytraced_ao(v, f, pts, nrm, radius=1000.0)[0] == 0.0


def _room_points(n=300):
    rng = np.random.default_rng(7)
    pts = np.c_[rng.uniform(0.0, 4.0, (n, 2)), np.zeros(n)]
    return pts, np.tile(UP, (n, 1))


def test_deterministic_and_chunk_independent(embree):
    v, f = _corner()
    pts, nrm = _room_points()
    a = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32, seed=4)
    b = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32, seed=4)
    c = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32, seed=4, chunk=100)
    d = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32, seed=4, chunk=1)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(a, d)
    assert 0.0 <= a.min() and a.max() <= 1.0 and a.min() < 0.9
    # Each point's rays depend on its index only: a prefix gives the same values.
    np.testing.assert_array_equal(
        raytraced_ao(v, f, pts[:50], nrm[:50], radius=3.0, samples=32, seed=4), a[:50]
    )
    e = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32, seed=5)
    assert not np.array_equal(a, e)


def test_far_from_origin_scene_matches(embree):
    v, f = _corner()
    pts, nrm = _room_points()
    near = raytraced_ao(v, f, pts, nrm, radius=3.0, samples=32)
    shift = np.array([1e5, -1e5, 1e5]) + 0.3
    far = raytraced_ao(v + shift, f, pts + shift, nrm, radius=3.0, samples=32)
    np.testing.assert_allclose(far, near, rtol=0, atol=1e-6)


def test_bad_normals_and_empty_input(embree):
    v, f = _corner()
    pts = np.zeros((3, 3))
    nrm = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [1.0, 1.0, 1.0]])
    ao = raytraced_ao(v, f, pts, nrm, radius=5.0, samples=64)
    assert ao[0] == 1.0 and ao[1] == 1.0 and ao[2] < 0.6
    # Normals are normalised: a scaled normal gives the same answer.
    np.testing.assert_array_equal(
        raytraced_ao(v, f, pts, nrm * 1e-3, radius=5.0, samples=64)[2:], ao[2:]
    )
    empty = raytraced_ao(v, f, np.zeros((0, 3)), np.zeros((0, 3)), radius=1.0)
    assert empty.shape == (0,) and empty.dtype == np.float32
    # No faces: nothing occludes.
    np.testing.assert_array_equal(
        raytraced_ao(v, np.zeros((0, 3), np.int64), pts, nrm, radius=5.0), 1.0
    )


def test_input_validation(embree):
    v, f = _floor()
    p = np.zeros((2, 3))
    n = np.tile(UP, (2, 1))
    for kwargs in (
        {"radius": 0.0},
        {"radius": np.inf},
        {"radius": 1.0, "samples": 0},
        {"radius": 1.0, "chunk": 0},
        {"radius": 1.0, "bias": -1.0},
        {"radius": 1.0, "seed": -1},
    ):
        with pytest.raises(InputError):
            raytraced_ao(v, f, p, n, **kwargs)
    with pytest.raises(InputError):
        raytraced_ao(v, f, np.zeros((2, 2)), n, radius=1.0)
    with pytest.raises(InputError):
        raytraced_ao(v, f, p, n[:1], radius=1.0)
    with pytest.raises(InputError):
        raytraced_ao(v[:, :2], f, p, n, radius=1.0)
    with pytest.raises(InputError):
        raytraced_ao(v, f + 10, p, n, radius=1.0)
    with pytest.raises(InputError):
        raytraced_ao(v, f.astype(float), p, n, radius=1.0)
    with pytest.raises(InputError):
        raytraced_ao(v, f, np.full((2, 3), np.nan), n, radius=1.0)


def test_missing_embree_names_the_extra(monkeypatch):
    monkeypatch.setattr(reference, "has_embree", lambda: False)
    v, f = _floor()
    with pytest.raises(MissingDependencyError, match=r"outlinebake\[raytrace\]"):
        raytraced_ao(v, f, np.zeros((1, 3)), UP, radius=1.0)
    # The slow fallback works where trimesh's pure-Python tracer (rtree) is installed.
    try:
        import rtree  # noqa: F401
    except ImportError:
        with pytest.raises(MissingDependencyError, match="rtree"):
            raytraced_ao(v, f, np.zeros((1, 3)), UP, radius=1.0, allow_slow=True)
    else:
        cv, cf = _corner()
        slow = raytraced_ao(
            cv, cf, np.zeros((1, 3)), DIAG, radius=50.0, samples=32, allow_slow=True
        )
        assert 0.3 < slow[0] < 0.6


def test_has_embree_agrees_with_import():
    try:
        import embreex  # noqa: F401
    except ImportError:
        assert has_embree() is False
    else:
        assert has_embree() is True
