"""Deduplicated integrated normals (Park & Baek 2021, Algorithm 2) and the offsets they give.

For every vertex: weld coincident positions, collect the normals of the
non-degenerate faces around it, count near-duplicates once (angle at most
``dedup_angle``), and average the unique ones. A flat region contributes one
normal however it is triangulated, so the result does not depend on the
triangulation, and split vertices (UV seams, hard edges) get one normal, so
the outline has no cracks (the paper's Figure 4, middle).

Offsets move each vertex by ``extent``:

- ``offset="paper"``: along the unit integrated normal (a cube corner then
  ends up only ``extent / sqrt(3)`` from each face);
- ``offset="miter"``: the minimum-norm ``x`` with ``u_i . x = 1`` for the
  unique normals ``u_i`` (least squares where they disagree), so every face
  stays ``extent`` away; clamped to ``miter_limit`` where the system is
  ill-conditioned (like SVG's miter limit).

All arithmetic is float64 relative to the bounding-box centre; no output is
ever NaN. No Python loop per vertex or face: the work is done by compiled
numba kernels (``kernels/normals.py``, compiled on first use and cached on disk), or
with ``backend="numpy"`` by the vectorised NumPy reference, which gives the
same results to rounding.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .mesh import (
    Mesh,
    Welded,
    column_bounds,
    face_cross,
    repeated_index,
    require_valid,
    weld,
    weld_with_bounds,
)
from .options import option

log = logging.getLogger(__name__)

#: implementations of the heavy lifting: compiled kernels (``outlinebake.core.kernels.normals``,
#: the default where numba is installed) or the vectorised NumPy reference
BACKENDS = ("numba", "numpy")
_KERNELS = None
_DEFAULT_BACKEND: str | None = None


def _kernels():
    """The numba kernels, imported on first use (importing outlinebake compiles nothing)."""
    global _KERNELS
    if _KERNELS is None:
        from .kernels import normals as kernels

        _KERNELS = kernels
    return _KERNELS


def _backend(backend: str | None) -> str:
    """The backend to use: ``backend``, or by default numba where it can be imported."""
    global _DEFAULT_BACKEND
    if backend is None:
        if _DEFAULT_BACKEND is None:
            try:
                import numba  # noqa: F401

                _DEFAULT_BACKEND = "numba"
            except ImportError:  # pragma: no cover - numba is a dependency
                log.warning("numba is not installed: integrated normals use the slower NumPy code")
                _DEFAULT_BACKEND = "numpy"
        return _DEFAULT_BACKEND
    if backend not in BACKENDS:
        from ..errors import InputError

        raise InputError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    return backend


def _ro(a: np.ndarray, dtype=None) -> np.ndarray:
    """A read-only, C-contiguous view (so every kernel is compiled for one signature)."""
    a = np.ascontiguousarray(a, dtype=dtype).view()
    a.flags.writeable = False
    return a


#: a fixed direction with incommensurable components: ordering normals by their
#: projection on it breaks the remaining ties for all but identical normals.
_KEY = np.array([1.0, math.sqrt(2.0), math.sqrt(3.0)]) / math.sqrt(6.0)


@dataclass(frozen=True)
class NormalsOptions:
    """Options of `integrated_normals`."""

    weld_tolerance: float = option(
        1e-6,
        "Positions closer than this are one vertex (seams get one normal); faces "
        "thinner than this (slivers whose corners are collinear to within it) have no "
        "reliable normal and are excluded like zero-area faces.",
        "bbox diagonal",
    )
    dedup_angle: float = option(
        2.0,
        "Face normals at most this far apart count once at a vertex (Algorithm 2's "
        "duplicates); flat regions and tessellation noise fall below it.",
        "degrees",
    )
    area_tolerance: float = option(
        1e-12,
        "Faces with less area than this have no normal and are excluded.",
        "bbox diagonal squared",
    )


@dataclass(frozen=True, eq=False)
class IntegratedNormals:
    """Result of :func:`integrated_normals`.

    Attributes
    ----------
    normals : (n, 3) float64
        Unit integrated normal of each source vertex; ``0`` where
        ``count == 0`` (a vertex no non-degenerate face uses).
    valid : (n,) bool
        False where the unique normals cancel (knife edges, thin sheets): the
        normal is then a fallback (see :func:`integrated_normals`), or where
        ``count == 0``.
    count : (n,) int64
        Number of unique normals averaged at each source vertex.
    welded : Welded
        The weld used; all per-vertex arrays exist per welded vertex too
        (``welded_*`` fields) and ``normals = welded_normals[welded.inverse]``.
    welded_normals, welded_valid, welded_count
        The same per welded vertex.
    gram : (g, 3, 3) float64
        ``sum u u^T`` over the unique normals of the welded vertices
        ``gram_vertices`` (those with 3 or more unique normals).
    gram_vertices : (g,) int64
    total : (k, 3) float64
        ``sum u`` over the unique normals of each welded vertex.
    degenerate_faces : (d,) int64
        Faces excluded for having no area.
    fallback : (j,) int64
        Welded vertices whose unique normals cancelled.
    """

    normals: np.ndarray
    valid: np.ndarray
    count: np.ndarray
    welded: Welded
    welded_normals: np.ndarray
    welded_valid: np.ndarray
    welded_count: np.ndarray
    gram: np.ndarray
    gram_vertices: np.ndarray
    total: np.ndarray
    degenerate_faces: np.ndarray
    fallback: np.ndarray


def _normalise(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    out = np.zeros_like(v)
    nz = length > 0
    out[nz] = v[nz] / length[nz, None]
    return out, length


def _scatter_sum(index: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    """Row sums of ``values`` grouped by ``index``; ``values`` is (m,) or (m, c)."""
    if values.ndim == 1:
        return np.bincount(index, weights=values, minlength=size)
    return np.stack(
        [np.bincount(index, weights=values[:, j], minlength=size) for j in range(values.shape[1])],
        axis=1,
    )


def integrated_normals(
    vertices: np.ndarray,
    faces: np.ndarray,
    options: NormalsOptions | None = None,
    *,
    backend: str | None = None,
) -> IntegratedNormals:
    """Deduplicated integrated normals of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float
        Finite positions (``InputError`` otherwise).
    faces : (m, 3) int
        Indices into ``vertices``, counter-clockwise from outside.
    options : NormalsOptions
    backend : {"numba", "numpy"}, optional
        Compiled kernels (the default where numba is installed) or the NumPy
        reference; they agree to rounding.

    Clustering at a vertex is leader clustering in an order that moves with
    the mesh: normals closest to the vertex's mean normal first (ties broken by
    the projection on a fixed direction). The first unassigned normal leads a
    cluster and takes every unassigned normal within ``dedup_angle`` of it; a
    cluster's unique normal is the normalised mean of its members. Vertices
    whose normals all lie within half the angle of their mean form one cluster
    directly (the common, smooth case). The order depends neither on face order
    nor on vertex numbering nor (but for exact ties) on rotations, so neither
    does the result.

    Where the unique normals cancel (their mean is shorter than 1e-9), the
    fallback is the direction from the mean of the vertex's neighbours to the
    vertex (outward at a knife edge), or zero where that is zero too (inside
    a double-sided plane: the vertex does not move); those vertices are
    ``valid = False`` and listed in ``fallback``.
    """
    options = options or NormalsOptions()
    mesh = Mesh("normals", vertices, faces)
    require_valid(mesh, what="mesh")
    if _backend(backend) == "numba":
        return _integrated_normals_numba(mesh.vertices, mesh.faces, options)
    return _integrated_normals_numpy(vertices, faces, options)


def _integrated_normals_numpy(
    vertices: np.ndarray, faces: np.ndarray, options: NormalsOptions
) -> IntegratedNormals:
    """:func:`integrated_normals` with NumPy array operations (the reference)."""
    w = weld(vertices, faces, options.weld_tolerance)
    nw = len(w.vertices)
    f = w.faces
    fn, good, degenerate = _reliable_faces(w, options)
    cv = f[good].reshape(-1)  # vertex of each corner
    cn = np.repeat(fn[good], 3, axis=0)  # normal of each corner
    cos_dedup = math.cos(math.radians(options.dedup_angle))
    cos_half = math.cos(math.radians(options.dedup_angle) * 0.5)

    # one cluster where every normal is within half the angle of the mean
    mean, _ = _normalise(_scatter_sum(cv, cn, nw))
    dots = np.einsum("ij,ij->i", cn, mean[cv])
    worst = np.full(nw, np.inf)
    np.minimum.at(worst, cv, dots)
    corner_count = np.bincount(cv, minlength=nw)
    single = (corner_count > 0) & (worst >= cos_half)
    total = np.where(single[:, None], mean, 0.0)
    count = single.astype(np.int64)
    gram_vertices = np.zeros(0, np.int64)
    gram = np.zeros((0, 3, 3))

    # leader clustering for the rest (corners of hard edges)
    multi = (corner_count > 0) & ~single
    if multi.any():
        reps, rep_vertex = _leader_clusters(cv, cn, dots, multi, cos_dedup)
        total += _scatter_sum(rep_vertex, reps, nw)
        count += np.bincount(rep_vertex, minlength=nw)
        gram_vertices = np.flatnonzero(count >= 3)
        slot = np.full(nw, -1, np.int64)
        slot[gram_vertices] = np.arange(len(gram_vertices))
        keep = slot[rep_vertex] >= 0
        outer = (reps[keep, :, None] * reps[keep, None, :]).reshape(-1, 9)
        gram = _scatter_sum(slot[rep_vertex[keep]], outer, len(gram_vertices)).reshape(-1, 3, 3)

    normals, tlen = _normalise(total)
    valid = count > 0
    cancelled = valid & (tlen <= 1e-9 * np.maximum(count, 1))
    fallback = np.flatnonzero(cancelled)
    if len(fallback):
        normals[fallback] = _fallback_normals(w.vertices, f[good], fallback)
        valid[fallback] = False
    log.debug(
        "integrated normals: %d vertices (%d welded), %d with several unique normals, "
        "%d degenerate faces, %d fallbacks",
        len(vertices),
        nw,
        int(multi.sum()),
        len(degenerate),
        len(fallback),
    )
    inv = w.inverse
    return IntegratedNormals(
        normals[inv],
        valid[inv],
        count[inv],
        w,
        normals,
        valid,
        count,
        gram,
        gram_vertices,
        total,
        degenerate,
        fallback,
    )


def _reliable_faces(
    w: Welded, options: NormalsOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit normals of the welded faces, the faces whose normal counts (``good``) and
    the others (``degenerate``: a repeated vertex, no area, or thinner than the weld)."""
    nw = len(w.vertices)
    f = w.faces
    diag = float(np.linalg.norm(w.vertices.max(axis=0) - w.vertices.min(axis=0))) if nw else 0.0
    cross, _ = face_cross(w.vertices, f)
    fn, length = _normalise(cross)
    repeated = repeated_index(f)
    v = w.vertices
    longest = (
        np.sqrt(
            np.max(
                np.stack(
                    [
                        np.einsum("ij,ij->i", d, d)
                        for d in (
                            v[f[:, 1]] - v[f[:, 0]],
                            v[f[:, 2]] - v[f[:, 1]],
                            v[f[:, 0]] - v[f[:, 2]],
                        )
                    ]
                ),
                axis=0,
            )
        )
        if len(f)
        else np.zeros(0)
    )
    bad = (
        repeated
        | (0.5 * length <= options.area_tolerance * diag * diag)
        | (length <= options.weld_tolerance * diag * longest)
    )  # thinner than the weld: a sliver
    return fn, np.flatnonzero(~bad), np.flatnonzero(bad)


def _leader_clusters(
    cv: np.ndarray, cn: np.ndarray, dots: np.ndarray, multi: np.ndarray, cos_dedup: float
) -> tuple[np.ndarray, np.ndarray]:
    """Leader clustering of the corners (vertex ``cv``, normal ``cn``, ``dots`` with the
    vertex's mean) at the vertices ``multi``: the unique normal of each cluster and its
    vertex (see :func:`integrated_normals`)."""
    sel = np.flatnonzero(multi[cv])
    v_sel, n_sel = cv[sel], cn[sel]
    order = np.lexsort((n_sel @ _KEY, -dots[sel], v_sel))
    v_sel, n_sel = v_sel[order], n_sel[order]
    cluster = np.full(len(v_sel), -1, np.int64)
    n_clusters = 0
    todo = np.arange(len(v_sel))
    while len(todo):
        tv = v_sel[todo]
        first = np.ones(len(todo), bool)
        first[1:] = tv[1:] != tv[:-1]
        leaders = todo[first]  # first unassigned per vertex
        group = np.cumsum(first) - 1  # leader of each todo corner
        lead_n = n_sel[leaders][group]
        join = np.einsum("ij,ij->i", n_sel[todo], lead_n) >= cos_dedup
        join[first] = True
        cluster[todo[join]] = n_clusters + group[join]
        n_clusters += len(leaders)
        todo = todo[~join]
    reps, _ = _normalise(_scatter_sum(cluster, n_sel, n_clusters))
    rep_vertex = np.zeros(n_clusters, np.int64)
    rep_vertex[cluster] = v_sel
    return reps, rep_vertex


def _integrated_normals_numba(
    vertices: np.ndarray, faces: np.ndarray, options: NormalsOptions
) -> IntegratedNormals:
    """:func:`integrated_normals` by the kernels of ``kernels/normals.py``: the same steps.

    The arrays are allocated here, by NumPy (see the ``kernels.normals`` docstring).
    """
    k = _kernels()
    w, lo, hi = weld_with_bounds(vertices, faces, options.weld_tolerance, compiled=True)
    wv, wf, inv = _ro(w.vertices, np.float64), _ro(w.faces, np.int64), _ro(w.inverse)
    nw, m, n = len(wv), len(wf), len(inv)
    diag, centre = float(np.linalg.norm(hi - lo)), (lo + hi) * 0.5
    area_limit = float(options.area_tolerance * diag * diag)
    height_limit = float(options.weld_tolerance * diag)
    cos_dedup = math.cos(math.radians(options.dedup_angle))
    cos_half = math.cos(math.radians(options.dedup_angle) * 0.5)

    fn, acc = np.empty((m, 3)), np.zeros((nw, 4))
    count, total, start = np.empty(nw, np.int64), np.empty((nw, 3)), np.empty(nw, np.int64)
    degenerate = np.empty(m, np.int64)
    n_degenerate, n_multi, n_corners, _ = k.corner_means(
        wv,
        wf,
        _ro(centre),
        area_limit,
        height_limit,
        cos_half,
        fn,
        acc,
        count,
        total,
        start,
        degenerate,
    )
    degenerate = degenerate[:n_degenerate].copy()
    if n_multi:
        gram, gram_vertices = np.empty((n_multi, 3, 3)), np.empty(n_multi, np.int64)
        n_gram = k.cluster(
            wf,
            _ro(fn),
            _ro(degenerate),
            cos_dedup,
            cos_half,
            _ro(_KEY),
            acc,
            count,
            total,
            _ro(start),
            np.empty(nw, np.int64),
            np.empty((n_corners, 3)),
            gram,
            gram_vertices,
        )
        gram, gram_vertices = gram[:n_gram].copy(), gram_vertices[:n_gram].copy()
    else:
        gram, gram_vertices = np.zeros((0, 3, 3)), np.zeros(0, np.int64)
    del fn, acc, start

    normals, valid, fallback = np.empty((nw, 3)), np.empty(nw, bool), np.empty(nw, np.int64)
    src_normals, src_valid, src_count = np.empty((n, 3)), np.empty(n, bool), np.empty(n, np.int64)
    n_fallback = k.finish(
        _ro(total), _ro(count), inv, normals, valid, fallback, src_normals, src_valid, src_count
    )
    fallback = fallback[:n_fallback].copy()
    if n_fallback:
        good = np.ones(m, bool)
        good[degenerate] = False
        normals[fallback] = _fallback_normals(w.vertices, w.faces[good], fallback)
        src_normals, src_valid = normals[w.inverse], valid[w.inverse]
    log.debug(
        "integrated normals: %d vertices (%d welded), %d with several unique normals, "
        "%d degenerate faces, %d fallbacks",
        n,
        nw,
        n_multi,
        n_degenerate,
        n_fallback,
    )
    return IntegratedNormals(
        src_normals,
        src_valid,
        src_count,
        w,
        normals,
        valid,
        count,
        gram,
        gram_vertices,
        total,
        degenerate,
        fallback,
    )


def _fallback_normals(v: np.ndarray, faces: np.ndarray, which: np.ndarray) -> np.ndarray:
    """Directions for vertices whose unique normals cancel: away from their neighbours.

    At a knife edge or the rim of a thin sheet this points out of the edge; for
    a vertex surrounded symmetrically (inside a double-sided plane) it is zero
    and the vertex does not move.
    """
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    mask = np.isin(a, which)
    # sum of (neighbour - vertex): relative, so no precision is lost far from the origin
    nb_sum = _scatter_sum(a[mask], v[b[mask]] - v[a[mask]], len(v))
    nb_cnt = np.bincount(a[mask], minlength=len(v))
    away = -nb_sum[which] / np.maximum(nb_cnt[which], 1)[:, None]
    return _normalise(away)[0]


@dataclass(frozen=True)
class OffsetOptions:
    """Options of `vertex_offsets` (how far and how the outline is extruded)."""

    extent: float | None = option(
        None,
        "Outline distance in scene units; the occlusion radius of the AO it feeds. "
        "When unset, extent-rel is used.",
        "scene units",
    )
    extent_rel: float = option(0.01, "Outline distance when extent is unset.", "bbox diagonal")
    offset: str = option(
        "miter",
        "paper: along the unit integrated normal (corners end up extent/sqrt(3) "
        "from the faces); miter: every face stays extent away.",
        choices=("miter", "paper"),
    )
    miter_limit: float = option(
        4.0, "Longest miter offset; longer ones (near-opposite normals) are clamped.", "extent"
    )


@dataclass(frozen=True, eq=False)
class Offsets:
    """Result of :func:`vertex_offsets`.

    Attributes
    ----------
    offsets : (n, 3) float64
        Displacement of each source vertex (already times ``extent``).
    welded_offsets : (k, 3) float64
        The same per welded vertex.
    extent : float
        The extent used, in scene units.
    clamped : (c,) int64
        Welded vertices whose miter offset was clamped to ``miter_limit``.
    normals : IntegratedNormals
    """

    offsets: np.ndarray
    welded_offsets: np.ndarray
    extent: float
    clamped: np.ndarray
    normals: IntegratedNormals


def resolve_extent(vertices: np.ndarray, options: OffsetOptions) -> float:
    """``extent`` in scene units (from ``extent_rel`` and the bounding box when unset)."""
    if options.extent is not None:
        e = float(options.extent)
    else:
        v = np.asarray(vertices, np.float64)
        if len(v):
            lo, hi = column_bounds(v)
            diag = float(np.linalg.norm(hi - lo))
        else:
            diag = 0.0
        e = float(options.extent_rel) * diag
    if not math.isfinite(e) or e < 0:
        from ..errors import InputError

        raise InputError(f"extent must be a finite, non-negative distance; got {e}")
    return e


def miter_directions(
    normals: IntegratedNormals, miter_limit: float, *, backend: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm ``x`` with ``u_i . x = 1`` per welded vertex, and the clamped vertices.

    One unique normal: ``x = u``. Two: ``x = (u1 + u2) / (1 + u1 . u2)``.
    More: ``x = pinv(sum u u^T) sum u`` (the least-squares solution of
    minimum norm), by a batched symmetric eigen-decomposition. ``backend`` as
    for :func:`integrated_normals`.
    """
    if _backend(backend) == "numba":
        k = len(normals.welded_count)
        x, clamped = np.zeros((k, 3)), np.empty(k, np.int64)
        n_clamped = _kernels().miter(
            _ro(normals.welded_count, np.int64),
            _ro(normals.total, np.float64),
            _ro(normals.gram, np.float64).reshape(-1, 3, 3),
            _ro(normals.gram_vertices, np.int64),
            _ro(normals.fallback, np.int64),
            _ro(normals.welded_normals, np.float64),
            float(miter_limit),
            x,
            clamped,
        )
        return x, clamped[:n_clamped].copy()
    count = normals.welded_count
    total = normals.total
    x = np.zeros_like(total)
    one = count == 1
    x[one] = total[one]
    two = count == 2
    if two.any():
        # u1 + u2 = total; 1 + u1 . u2 = |total|^2 / 2 (no cancellation near -1)
        t = total[two]
        denom = 0.5 * np.einsum("ij,ij->i", t, t)
        ok = denom > 0
        xt = np.zeros_like(t)
        xt[ok] = t[ok] / denom[ok, None]
        x[two] = xt
    many = normals.gram_vertices
    if len(many):
        vals, vecs = np.linalg.eigh(normals.gram)
        inv = np.where(vals > 1e-10 * vals[:, -1:], 1.0 / np.where(vals > 0, vals, 1.0), 0.0)
        proj = np.einsum("kji,kj->ki", vecs, total[many])  # V^T s
        x[many] = np.einsum("kij,kj->ki", vecs, proj * inv)
    # where the normals cancelled, move along the fallback direction
    fb = normals.fallback
    x[fb] = normals.welded_normals[fb]
    length = np.sqrt(np.einsum("ij,ij->i", x, x))
    over = length > miter_limit
    x[over] *= (miter_limit / length[over])[:, None]
    return x, np.flatnonzero(over)


def vertex_offsets(
    vertices: np.ndarray,
    faces: np.ndarray,
    options: OffsetOptions | None = None,
    normals_options: NormalsOptions | None = None,
    normals: IntegratedNormals | None = None,
    *,
    backend: str | None = None,
) -> Offsets:
    """Per-vertex outline offsets (see the module docstring for ``paper`` and ``miter``).

    ``backend`` as for :func:`integrated_normals`.
    """
    options = options or OffsetOptions()
    if options.offset not in ("miter", "paper"):
        from ..errors import InputError

        raise InputError(f"offset must be 'miter' or 'paper'; got {options.offset!r}")
    backend = _backend(backend)
    normals = normals or integrated_normals(vertices, faces, normals_options, backend=backend)
    extent = resolve_extent(vertices, options)
    if options.offset == "paper":
        x, clamped = normals.welded_normals, np.zeros(0, np.int64)
    else:
        x, clamped = miter_directions(normals, options.miter_limit, backend=backend)
    if backend == "numba":
        # x is our own array (miter) or a copy (paper): scaled in place
        welded = np.array(x, np.float64, order="C") if options.offset == "paper" else x
        inv = _ro(normals.welded.inverse, np.int64)
        offsets = np.empty((len(inv), 3))
        _kernels().scale_take_rows(welded, float(extent), inv, offsets)
    else:
        welded = x * extent
        offsets = welded[normals.welded.inverse]
    return Offsets(offsets, welded, extent, clamped, normals)
