"""Image metrics that ``outlinebake verify`` uses to judge an AO mask.

Pure numpy/scipy. Every image is a 2-D array of shape ``(H, W)`` with row 0 at
the top of the image; masks are boolean images of the same shape. Values are
computed in float64 and every returned number is finite.

* :func:`rmse`, :func:`max_abs`, :func:`ssim` compare two images, optionally
  over a subset of pixels (``where``);
* :func:`tile_mask` reduces a mask to the tiles that hold a true pixel;
* :func:`mask_metrics` scores a screen-space AO mask against a reference AO
  image (:class:`MaskMetrics`);
* :func:`ao_error` scores a test AO image against a reference
  (:class:`AOError`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

from ..errors import InputError

__all__ = [
    "AOError",
    "MaskMetrics",
    "ao_error",
    "mask_metrics",
    "max_abs",
    "rmse",
    "ssim",
    "tile_mask",
]

#: SSIM stabilising constants (Wang et al. 2004).
SSIM_K1 = 0.01
SSIM_K2 = 0.03
#: Gaussian truncation in sigmas: a window radius of 5 (11 taps) at sigma 1.5.
SSIM_TRUNCATE = 3.5


def _image(x: object, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 2:
        raise InputError(f"{name} must be a 2-D image (H, W), got shape {a.shape}")
    if a.dtype == bool:
        return a.astype(np.float64)
    if not (np.issubdtype(a.dtype, np.number)):
        raise InputError(f"{name} must be numeric, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def _bool_image(x: object, name: str, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(x)
    if a.shape != shape:
        raise InputError(f"{name} has shape {a.shape}, expected {shape}")
    return a.astype(bool, copy=False)


def _pair(a: object, b: object, where: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both images as float64 plus the selection (all true when ``where`` is None)."""
    x = _image(a, "a")
    y = _image(b, "b")
    if x.shape != y.shape:
        raise InputError(f"images differ in shape: {x.shape} vs {y.shape}")
    sel = np.ones(x.shape, dtype=bool) if where is None else _bool_image(where, "where", x.shape)
    return x, y, sel


def _selected_diff(a: object, b: object, where: object) -> np.ndarray:
    x, y, sel = _pair(a, b, where)
    xs, ys = x[sel], y[sel]
    if not (np.isfinite(xs).all() and np.isfinite(ys).all()):
        raise InputError("images hold NaN or infinite values in the selected pixels")
    return xs - ys


def rmse(a: np.ndarray, b: np.ndarray, where: np.ndarray | None = None) -> float:
    """Root-mean-square difference of two images.

    Parameters
    ----------
    a, b : ndarray, shape (H, W), numeric
        The images (converted to float64).
    where : ndarray of bool, shape (H, W), optional
        Pixels to compare; all when None. Pixels outside it are ignored
        (they may hold NaN).

    Returns
    -------
    float
        ``sqrt(mean((a - b)**2))`` over the selected pixels; 0.0 when no pixel
        is selected.

    Raises
    ------
    InputError
        Shapes differ, an image is not 2-D, or a selected pixel is not finite.
    """
    d = _selected_diff(a, b, where)
    if d.size == 0:
        return 0.0
    return float(np.sqrt(np.mean(d * d)))


def max_abs(a: np.ndarray, b: np.ndarray, where: np.ndarray | None = None) -> float:
    """Largest absolute difference of two images over the selected pixels.

    Parameters
    ----------
    a, b : ndarray, shape (H, W), numeric
        The images (converted to float64).
    where : ndarray of bool, shape (H, W), optional
        Pixels to compare; all when None.

    Returns
    -------
    float
        ``max(|a - b|)`` over the selected pixels; 0.0 when none is selected.

    Raises
    ------
    InputError
        As :func:`rmse`.
    """
    d = _selected_diff(a, b, where)
    if d.size == 0:
        return 0.0
    return float(np.max(np.abs(d)))


def ssim(
    a: np.ndarray,
    b: np.ndarray,
    where: np.ndarray | None = None,
    *,
    data_range: float = 1.0,
    sigma: float = 1.5,
) -> float:
    """Mean structural similarity (Wang et al. 2004) of two images.

    Local means, variances and the covariance are Gaussian-weighted
    (:func:`scipy.ndimage.gaussian_filter`, ``truncate=3.5``: a window radius
    of 5, i.e. 11 taps, at ``sigma=1.5``; borders by reflection), with
    population (not sample) statistics, ``K1 = 0.01`` and ``K2 = 0.03``. The
    SSIM map is averaged over ``where``; nothing is cropped at the borders.

    Parameters
    ----------
    a, b : ndarray, shape (H, W), numeric
        The images; all pixels must be finite (the window mixes neighbours,
        including unselected ones).
    where : ndarray of bool, shape (H, W), optional
        Pixels whose SSIM values are averaged; all when None.
    data_range : float
        Dynamic range of the pixel values (1.0 for AO in [0, 1]); > 0.
    sigma : float
        Standard deviation of the Gaussian window in pixels; > 0.

    Returns
    -------
    float
        In [-1, 1]; 1.0 for identical images (constant ones included) and 1.0
        when no pixel is selected.

    Raises
    ------
    InputError
        Shapes differ, an image is not 2-D or holds a non-finite value, or
        ``data_range``/``sigma`` is not a positive finite number.
    """
    x, y, sel = _pair(a, b, where)
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError("ssim needs finite images (the window reads every pixel)")
    if not (np.isfinite(data_range) and data_range > 0):
        raise InputError(f"data_range must be a positive finite number, got {data_range!r}")
    if not (np.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma must be a positive finite number, got {sigma!r}")
    if not sel.any():
        return 1.0

    def blur(img: np.ndarray) -> np.ndarray:
        return gaussian_filter(img, sigma=float(sigma), truncate=SSIM_TRUNCATE, mode="reflect")

    mx, my = blur(x), blur(y)
    # Float round-off can leave a variance a hair below zero: clip it.
    vx = np.maximum(blur(x * x) - mx * mx, 0.0)
    vy = np.maximum(blur(y * y) - my * my, 0.0)
    cxy = blur(x * y) - mx * my
    c1 = (SSIM_K1 * data_range) ** 2
    c2 = (SSIM_K2 * data_range) ** 2
    num = (2.0 * mx * my + c1) * (2.0 * cxy + c2)
    den = (mx * mx + my * my + c1) * (vx + vy + c2)  # >= c1 * c2 > 0
    smap = np.clip(num / den, -1.0, 1.0)
    return float(np.mean(smap[sel]))


def tile_mask(mask: np.ndarray, tile: int) -> np.ndarray:
    """Which ``tile x tile`` tiles hold at least one true pixel.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        The mask (any dtype is taken as truthiness).
    tile : int
        Tile edge in pixels, >= 1. The last row/column of tiles may be partial.

    Returns
    -------
    ndarray of bool, shape (ceil(H / tile), ceil(W / tile))
        Tile ``(i, j)`` covers rows ``i*tile:(i+1)*tile`` and columns
        ``j*tile:(j+1)*tile``.

    Raises
    ------
    InputError
        ``mask`` is not 2-D or ``tile`` is not a positive integer.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError(f"mask must be a 2-D image (H, W), got shape {m.shape}")
    if isinstance(tile, bool) or not isinstance(tile, (int, np.integer)) or tile < 1:
        raise InputError(f"tile must be a positive integer, got {tile!r}")
    t = int(tile)
    h, w = m.shape
    th, tw = -(-h // t), -(-w // t)
    padded = np.zeros((th * t, tw * t), dtype=bool)
    padded[:h, :w] = m.astype(bool, copy=False)
    return padded.reshape(th, t, tw, t).any(axis=(1, 3))


def _ratio(num: float, den: float, empty: float) -> float:
    return float(num / den) if den > 0 else float(empty)


@dataclass(frozen=True)
class MaskMetrics:
    """How well a screen-space AO mask covers the occlusion of a reference.

    Attributes
    ----------
    visible_pixels : int
        Pixels showing geometry.
    mask_pixels : int
        Visible pixels inside the mask (mask pixels over the background are
        not counted).
    coverage_pixels : float
        ``mask_pixels / visible_pixels`` (0.0 with no visible pixel).
    coverage_tiles : float
        Tiles holding a masked visible pixel / tiles holding a visible pixel
        (0.0 with no visible pixel).
    dark_pixels : int
        Visible pixels whose reference AO is below the dark threshold.
    recall : float
        Masked dark pixels / dark pixels (1.0 with no dark pixel).
    precision : float
        Masked dark pixels / masked visible pixels (1.0 with nothing masked).
    missed_occlusion : float
        Occlusion ``1 - clip(ao, 0, 1)`` summed over visible unmasked pixels,
        divided by the same sum over all visible pixels (0.0 when there is no
        occlusion at all).
    """

    visible_pixels: int
    mask_pixels: int
    coverage_pixels: float
    coverage_tiles: float
    dark_pixels: int
    recall: float
    precision: float
    missed_occlusion: float

    def to_dict(self) -> dict[str, int | float]:
        """Plain Python ints and floats (floats rounded to 6 decimals)."""
        return {
            k: (int(v) if isinstance(v, (int, np.integer)) else round(float(v), 6))
            for k, v in asdict(self).items()
        }


def mask_metrics(
    mask: np.ndarray,
    visible: np.ndarray,
    reference_ao: np.ndarray,
    *,
    tile: int = 8,
    dark_threshold: float = 0.9,
) -> MaskMetrics:
    """Score an AO mask against a reference AO image.

    Parameters
    ----------
    mask : ndarray of bool, shape (H, W)
        Pixels the screen-space AO pass runs on.
    visible : ndarray of bool, shape (H, W)
        Pixels showing geometry (not background).
    reference_ao : ndarray, shape (H, W), numeric
        Reference accessibility (1 = open, 0 = fully occluded). Only visible
        pixels are read; they must be finite (background may hold NaN).
    tile : int
        Tile edge in pixels for :attr:`MaskMetrics.coverage_tiles`.
    dark_threshold : float
        A visible pixel is dark when its reference AO is below this.

    Returns
    -------
    MaskMetrics

    Raises
    ------
    InputError
        Shapes differ, an image is not 2-D, a visible reference pixel is not
        finite, ``tile`` is not a positive integer or ``dark_threshold`` is
        not finite.
    """
    ao = _image(reference_ao, "reference_ao")
    m = _bool_image(mask, "mask", ao.shape)
    vis = _bool_image(visible, "visible", ao.shape)
    if not np.isfinite(dark_threshold):
        raise InputError(f"dark_threshold must be finite, got {dark_threshold!r}")
    ao_vis = ao[vis]
    if not np.isfinite(ao_vis).all():
        raise InputError("reference_ao holds NaN or infinite values in visible pixels")

    mv = m & vis
    n_vis = int(np.count_nonzero(vis))
    n_mask = int(np.count_nonzero(mv))
    dark = vis & (ao < dark_threshold) if n_vis else np.zeros(ao.shape, dtype=bool)
    n_dark = int(np.count_nonzero(dark))
    n_dark_masked = int(np.count_nonzero(dark & m))

    vis_tiles = int(np.count_nonzero(tile_mask(vis, tile)))
    mask_tiles = int(np.count_nonzero(tile_mask(mv, tile)))

    occ = np.zeros(ao.shape, dtype=np.float64)
    occ[vis] = 1.0 - np.clip(ao_vis, 0.0, 1.0)
    occ_total = float(occ.sum())
    occ_missed = float(occ[vis & ~m].sum())

    return MaskMetrics(
        visible_pixels=n_vis,
        mask_pixels=n_mask,
        coverage_pixels=_ratio(n_mask, n_vis, 0.0),
        coverage_tiles=_ratio(mask_tiles, vis_tiles, 0.0),
        dark_pixels=n_dark,
        recall=_ratio(n_dark_masked, n_dark, 1.0),
        precision=_ratio(n_dark_masked, n_mask, 1.0),
        missed_occlusion=_ratio(occ_missed, occ_total, 0.0),
    )


@dataclass(frozen=True)
class AOError:
    """Difference between a test AO image and a reference over visible pixels.

    Attributes
    ----------
    max_abs : float
        Largest absolute difference.
    rmse : float
        Root-mean-square difference.
    ssim : float
        Mean structural similarity (:func:`ssim`, data range 1).
    """

    max_abs: float
    rmse: float
    ssim: float

    def to_dict(self) -> dict[str, float]:
        """Plain Python floats rounded to 6 decimals."""
        return {k: round(float(v), 6) for k, v in asdict(self).items()}


def ao_error(test: np.ndarray, reference: np.ndarray, visible: np.ndarray) -> AOError:
    """Compare a test AO image with a reference over the visible pixels.

    Parameters
    ----------
    test, reference : ndarray, shape (H, W), numeric
        AO images (accessibility in [0, 1]). Only visible pixels are read;
        background may hold anything, NaN included (it is set to 1.0 in both
        images before the SSIM window runs).
    visible : ndarray of bool, shape (H, W)
        Pixels showing geometry.

    Returns
    -------
    AOError
        All 0.0 error (and SSIM 1.0) when no pixel is visible.

    Raises
    ------
    InputError
        Shapes differ, an image is not 2-D or a visible pixel is not finite.
    """
    t, r, vis = _pair(test, reference, visible)
    if not (np.isfinite(t[vis]).all() and np.isfinite(r[vis]).all()):
        raise InputError("AO images hold NaN or infinite values in visible pixels")
    t = np.where(vis, t, 1.0)
    r = np.where(vis, r, 1.0)
    return AOError(
        max_abs=max_abs(t, r, vis), rmse=rmse(t, r, vis), ssim=ssim(t, r, vis, data_range=1.0)
    )
