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
ever NaN. Everything is vectorised NumPy: no Python loop per vertex or face.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from .mesh import Mesh, Welded, face_cross, require_valid, weld
from .options import option

log = logging.getLogger(__name__)

#: a fixed direction with incommensurable components: ordering normals by their
#: projection on it breaks the remaining ties for all but identical normals.
_KEY = np.array([1.0, math.sqrt(2.0), math.sqrt(3.0)]) / math.sqrt(6.0)


@dataclass(frozen=True)
class NormalsOptions:
    """Options of `integrated_normals`."""

    weld_tolerance: float = option(
        1e-6, "Positions closer than this are one vertex (seams get one normal).",
        "bbox diagonal")
    dedup_angle: float = option(
        2.0, "Face normals at most this far apart count once at a vertex (Algorithm 2's "
        "duplicates); flat regions and tessellation noise fall below it.", "degrees")
    area_tolerance: float = option(
        1e-12, "Faces with less area than this have no normal and are excluded.",
        "bbox diagonal squared")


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
    return np.stack([np.bincount(index, weights=values[:, j], minlength=size)
                     for j in range(values.shape[1])], axis=1)


def integrated_normals(vertices: np.ndarray, faces: np.ndarray,
                       options: NormalsOptions | None = None) -> IntegratedNormals:
    """Deduplicated integrated normals of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float
        Finite positions (``InputError`` otherwise).
    faces : (m, 3) int
        Indices into ``vertices``, counter-clockwise from outside.
    options : NormalsOptions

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
    require_valid(Mesh("normals", vertices, faces), what="mesh")
    w = weld(vertices, faces, options.weld_tolerance)
    nw = len(w.vertices)
    f = w.faces
    diag = float(np.linalg.norm(w.vertices.max(axis=0) - w.vertices.min(axis=0))) if nw else 0.0

    cross, _ = face_cross(w.vertices, f)
    fn, length = _normalise(cross)
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    bad = repeated | (0.5 * length <= options.area_tolerance * diag * diag)
    good = np.flatnonzero(~bad)
    degenerate = np.flatnonzero(bad)

    cv = f[good].reshape(-1)                     # vertex of each corner
    cn = np.repeat(fn[good], 3, axis=0)          # normal of each corner
    cos_dedup = math.cos(math.radians(options.dedup_angle))
    cos_half = math.cos(math.radians(options.dedup_angle) * 0.5)

    # --- one cluster where every normal is within half the angle of the mean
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

    # --- leader clustering for the rest (corners of hard edges)
    multi = (corner_count > 0) & ~single
    if multi.any():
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
            leaders = todo[first]                         # first unassigned per vertex
            group = np.cumsum(first) - 1                  # leader of each todo corner
            lead_n = n_sel[leaders][group]
            join = np.einsum("ij,ij->i", n_sel[todo], lead_n) >= cos_dedup
            join[first] = True
            cluster[todo[join]] = n_clusters + group[join]
            n_clusters += len(leaders)
            todo = todo[~join]
        reps, _ = _normalise(_scatter_sum(cluster, n_sel, n_clusters))
        rep_vertex = np.zeros(n_clusters, np.int64)
        rep_vertex[cluster] = v_sel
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
    log.debug("integrated normals: %d vertices (%d welded), %d with several unique normals, "
              "%d degenerate faces, %d fallbacks", len(vertices), nw, int(multi.sum()),
              len(degenerate), len(fallback))
    inv = w.inverse
    return IntegratedNormals(normals[inv], valid[inv], count[inv], w, normals, valid, count,
                             gram, gram_vertices, total, degenerate, fallback)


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
        None, "Outline distance in scene units; the occlusion radius of the AO it feeds. "
        "When unset, extent-rel is used.", "scene units")
    extent_rel: float = option(0.01, "Outline distance when extent is unset.", "bbox diagonal")
    offset: str = option(
        "miter", "paper: along the unit integrated normal (corners end up extent/sqrt(3) "
        "from the faces); miter: every face stays extent away.", choices=("miter", "paper"))
    miter_limit: float = option(
        4.0, "Longest miter offset; longer ones (near-opposite normals) are clamped.",
        "extent")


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
        diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if len(v) else 0.0
        e = float(options.extent_rel) * diag
    if not math.isfinite(e) or e < 0:
        from ..errors import InputError
        raise InputError(f"extent must be a finite, non-negative distance; got {e}")
    return e


def miter_directions(normals: IntegratedNormals, miter_limit: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm ``x`` with ``u_i . x = 1`` per welded vertex, and the clamped vertices.

    One unique normal: ``x = u``. Two: ``x = (u1 + u2) / (1 + u1 . u2)``.
    More: ``x = pinv(sum u u^T) sum u`` (the least-squares solution of
    minimum norm), by a batched symmetric eigen-decomposition.
    """
    count = normals.welded_count
    total, gram = normals.total, normals.gram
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


def vertex_offsets(vertices: np.ndarray, faces: np.ndarray,
                   options: OffsetOptions | None = None,
                   normals_options: NormalsOptions | None = None,
                   normals: IntegratedNormals | None = None) -> Offsets:
    """Per-vertex outline offsets (see the module docstring for ``paper`` and ``miter``)."""
    options = options or OffsetOptions()
    if options.offset not in ("miter", "paper"):
        from ..errors import InputError
        raise InputError(f"offset must be 'miter' or 'paper'; got {options.offset!r}")
    normals = normals or integrated_normals(vertices, faces, normals_options)
    extent = resolve_extent(vertices, options)
    if options.offset == "paper":
        x, clamped = normals.welded_normals, np.zeros(0, np.int64)
    else:
        x, clamped = miter_directions(normals, options.miter_limit)
    welded = x * extent
    return Offsets(welded[normals.welded.inverse], welded, extent, clamped, normals)
