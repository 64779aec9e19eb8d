"""Wrap outlines: a closed shell around any triangle soup, for meshes nothing else serves.

A mesh that is open, non-manifold, inconsistently wound or made of loose
pieces has no inside, so neither its own extruded shell nor crease slabs can
be proven to enclose it. :func:`wrap_outline` builds a closed volume around it
by one of two methods (``WrapOptions.method``; ``auto`` picks by the face count,
as measured by ``benchmarks/wrap_methods.py``):

* the **offset union** (:func:`~outlinebake.core.offset_union.offset_union`,
  manifold3d): one convex piece per face (the face grown by an octahedron that
  holds the ball of radius ``offset`` x extent), united. It holds every point
  within ``offset`` x extent of a face by construction, follows every cavity
  wider than twice that, and has about as many faces as the input; its time
  grows with the input's faces (the pieces overlap), so ``auto`` takes it for
  meshes of up to ``union_faces`` faces, and for every mesh without CGAL.
* CGAL's 3D **alpha wrap** (``CGAL::alpha_wrap_3``, the ``cgal`` package) of the
  faces (or of the points, where no face has area) at ``offset`` x extent:
  watertight, orientable, 2-manifold and outside the input by construction;
  cavities narrower than the probe ``alpha`` are bridged. Its face count grows
  with the area over ``alpha**2``, whatever the input's. Its faces lie on the
  offset surface only at their corners and may pass close to a sharp edge
  between them, so it is extruded by ``grow`` x extent with miter offsets (then,
  if that cannot be proven, by twice that).

Either is then simplified with fast-simplification (as far as
``WrapOptions.simplify`` asks, backed off by halving) and *proven*: every point
of every source face must lie inside the simplified shell by at least
``min_clearance`` x extent (:func:`certify_clearance`: exact float64
triangle-triangle distances and winding numbers), and the shell must pass
``check`` as a closed object. When even the unsimplified shell cannot be
proven, the convex hull of the points grown by a cube of half-side ``extent``
is returned: closed, convex and enclosing every point by at least ``extent``
by construction, if coarse.

A convex piece (every point on its convex hull: a quad, a panel, a convex
prop) skips both: its hull grown by the cube is as close and has a handful
of faces.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .mesh import Mesh, repeated_index, signed_volumes, surface_area
from .options import option

log = logging.getLogger(__name__)

#: simplification ratios below this are not tried (the unsimplified wrap is next)
_MIN_RATIO = 0.1
#: the wrap of a mesh whose box diagonal is under this x extent uses this x extent as scale
_TINY = 1e-9
#: points per block of the plane tests of convex hulls
_BLOCK = 4096


@dataclass(frozen=True)
class WrapOptions:
    """Options of :func:`wrap_outline`."""

    method: str = option(
        "auto",
        "How the wrap is built: 'union', the offset of every face by 'offset' x extent "
        "(manifold3d: a union of one convex piece per face; follows cavities); 'alpha', "
        "CGAL's alpha wrap (outlinebake[wrap]) extruded by 'grow'; 'auto', the union for "
        "meshes of at most 'union-faces' faces (or any, without CGAL), else the alpha wrap.",
        choices=("auto", "union", "alpha"),
    )
    union_faces: int = option(
        600,
        "With method 'auto', the most faces a mesh may have to take the offset union "
        "(its time grows with the faces, the alpha wrap's with the area over its probe; "
        "benchmarks/wrap_methods.py measures both).",
        "faces",
    )
    alpha: float = option(
        2.0,
        "Size of the wrap's probe as a multiple of the extent: gaps and cavities "
        "narrower than this are bridged; larger gives fewer faces and a looser wrap.",
        "extent",
    )
    offset: float = option(
        0.7,
        "How far the wrap lies from the mesh at least (a union: every point this near "
        "a face is inside; an alpha wrap: before it is extruded).",
        "extent",
    )
    grow: float = option(
        0.6,
        "How far an alpha wrap is then extruded along its integrated normals (miter), so "
        "that its faces, which may pass close to the mesh between their corners, clear it.",
        "extent",
    )
    simplify: float = option(
        0.75,
        "Fraction of the extruded wrap's faces removed with fast-simplification "
        "(backed off until the result is proven to enclose the mesh).",
        "fraction",
    )
    min_clearance: float = option(
        0.25,
        "Every point of the source's faces must lie this far inside the wrap "
        "(certified, not sampled).",
        "extent",
    )

    def __post_init__(self) -> None:
        if self.method not in ("auto", "union", "alpha"):
            raise ConfigError(
                f"wrap method must be 'auto', 'union' or 'alpha'; got {self.method!r}"
            )
        if self.union_faces < 0:
            raise ConfigError(f"wrap union-faces must be 0 or more; got {self.union_faces!r}")
        for name, value, lo in (
            ("alpha", self.alpha, 0.5),
            ("offset", self.offset, 0.0),
            ("grow", self.grow, 0.0),
        ):
            if not (math.isfinite(value) and value > lo):
                raise ConfigError(f"wrap {name} must be above {lo:g} (x extent); got {value!r}")
        if not 0.0 <= self.simplify < 1.0:
            raise ConfigError(f"wrap simplify must be in [0, 1); got {self.simplify!r}")
        if not (math.isfinite(self.min_clearance) and 0.0 < self.min_clearance < 1.0):
            raise ConfigError(f"wrap min-clearance must be in (0, 1); got {self.min_clearance!r}")


@dataclass(frozen=True)
class WrapReport:
    """What :func:`wrap_outline` built and proved. Data only.

    ``method``: ``"offset-union"`` (manifold3d), ``"alpha-wrap"`` (CGAL) or ``"hull"``
    (a convex piece, or the fallback).
    ``min_clearance``: divided by ``extent``, what :func:`certify_clearance` gives
    for the wrap (the smallest exact distance of a source triangle to a shell
    triangle that could come within the limit; at least the limit), or for a hull
    the smallest clearance of a source vertex or face centre. ``faces_wrap``: faces
    of the unsimplified wrap.
    """

    name: str
    method: str
    extent: float
    alpha: float
    faces_in: int
    faces_wrap: int
    faces_out: int
    simplify_achieved: float
    min_clearance: float
    inside_all: bool
    closed: bool
    attempts: int
    messages: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "method": self.method,
            "extent": self.extent,
            "alpha": self.alpha,
            "faces_in": self.faces_in,
            "faces_wrap": self.faces_wrap,
            "faces_out": self.faces_out,
            "simplify_achieved": self.simplify_achieved,
            "min_clearance": self.min_clearance,
            "inside_all": self.inside_all,
            "closed": self.closed,
            "attempts": self.attempts,
            "messages": list(self.messages),
        }


@functools.cache
def has_cgal() -> bool:
    """Whether CGAL's alpha wrapping can be imported (tried once: ``auto`` asks per mesh,
    and a failed import is not cached by Python)."""
    try:
        import CGAL.CGAL_Alpha_wrap_3  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def source_points(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The points an outline must enclose: the finite vertices the faces use and the
    centres of the faces (all of them, in float64)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    ok = np.all(np.isfinite(v), axis=1)
    f = f[np.all(ok[f], axis=1)] if len(f) else f
    used = np.unique(f) if len(f) else np.flatnonzero(ok)
    return np.concatenate([v[used], v[f].mean(axis=1)]) if len(f) else v[used]


def wrap_outline(
    mesh: Mesh, extent: float, options: WrapOptions | None = None, *, weld_tolerance: float = 1e-6
) -> tuple[Mesh, WrapReport]:
    """A closed outward shell about ``extent`` outside every face of ``mesh``, proven.

    Works on any input with at least one finite vertex: open, non-manifold,
    inconsistently wound, self-intersecting, flat, a line or a point. Steps:
    the offset union or the extruded alpha wrap (module docstring;
    :func:`method_for` says which), simplified as ``simplify`` asks, the ratio
    halved until it is certified (:func:`certify_clearance`: every point of
    every source face at least ``min_clearance`` x extent inside, and the shell
    closed); else the convex fallback (:func:`hull_wrap`). A convex piece takes
    its grown hull first.
    """
    from .outline import simplify_shell
    from .topology import check_verdict

    options = options or WrapOptions()
    if not (math.isfinite(extent) and extent > 0):
        raise ConfigError(f"wrap extent must be a positive distance; got {extent!r}")
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    pts = source_points(v, f)
    if not len(pts):
        raise ConfigError(f"mesh {mesh.name!r} has no finite vertex to wrap")
    messages: list[str] = []
    need = options.min_clearance * extent
    attempts, faces_wrap = 0, 0
    if _convex(pts, 1e-3 * extent, max_volume=surface_area(v, f) * extent):
        # a convex piece (a quad, a panel, a convex prop): its grown hull is as close
        # as a wrap would be, with a handful of faces. Not a box without its lid (a
        # sky box, a room's walls): its hull would fill the room, adding one to the
        # count of everything inside; its hull must hold no more than a shell one
        # extent thick around its surface would
        hv, hf = hull_wrap(pts, extent)
        low = _hull_clearance(hv, hf, pts)
        if low >= need and check_verdict(hv, hf, weld_tolerance)[0]:  # convex: exact
            return Mesh(mesh.name, hv, hf), WrapReport(
                mesh.name,
                "hull",
                float(extent),
                float(options.alpha),
                mesh.n_faces,
                0,
                len(hf),
                0.0,
                low / extent,
                True,
                True,
                1,
                ("convex: its grown hull",),
            )
    low = float("nan")
    surface = None
    ratios = [options.simplify] if options.simplify > 0 else []
    while ratios and ratios[-1] / 2 >= _MIN_RATIO:
        ratios.append(ratios[-1] / 2)
    for method, faces_wrap, base_v, base_f in _bases(
        mesh, extent, options, weld_tolerance, messages
    ):
        if surface is None and len(f):
            surface = source_surface(v, f)
        for ratio in ratios + [0.0]:
            attempts += 1
            if ratio > 0:
                sv, sf, clean = simplify_shell(base_v, base_f, ratio)
            else:
                sv, sf, clean = base_v, base_f, True
            if not clean or len(sf) < 4:
                continue
            if len(f):
                ok, low = certify_clearance(sv, sf, v, f, need, source=surface)
            else:  # points only: the points are the surface
                low = proven_clearance(sv, sf, pts)
                ok = low >= need
            if ok and check_verdict(sv, sf, weld_tolerance)[0]:
                return Mesh(mesh.name, sv, sf), WrapReport(
                    mesh.name,
                    method,
                    float(extent),
                    float(options.alpha),
                    mesh.n_faces,
                    faces_wrap,
                    len(sf),
                    float(1 - len(sf) / len(base_f)),
                    low / extent,
                    True,
                    True,
                    attempts,
                    tuple(messages),
                )
    if attempts:
        messages.append(
            "the wrap could not be proven to enclose the mesh (smallest "
            f"clearance {low / extent:.3f} x extent); convex hull used"
        )
    hv, hf = hull_wrap(pts, extent)
    attempts += 1
    low = _hull_clearance(hv, hf, pts)
    closed = check_verdict(hv, hf, weld_tolerance)[0]
    return Mesh(mesh.name, hv, hf), WrapReport(
        mesh.name,
        "hull",
        float(extent),
        float(options.alpha),
        mesh.n_faces,
        faces_wrap,
        len(hf),
        0.0,
        low / extent,
        bool(low > 0),
        bool(closed),
        attempts,
        tuple(messages),
    )


def method_for(options: WrapOptions, n_faces: int) -> str:
    """The method ``options`` build a wrap of ``n_faces`` faces by: ``union`` or ``alpha``."""
    if options.method == "auto":
        return "union" if n_faces <= options.union_faces or not has_cgal() else "alpha"
    return options.method


def _bases(
    mesh: Mesh, extent: float, options: WrapOptions, weld_tolerance: float, messages: list[str]
) -> Iterator[tuple[str, int, np.ndarray, np.ndarray]]:
    """The unsimplified shells :func:`wrap_outline` tries in turn, as (method, faces of
    the wrap, vertices, faces): the offset union (:func:`~outlinebake.core.offset_union.
    offset_union`); or the alpha wrap extruded by ``grow``, then by twice that (where
    sharp or narrow places keep it closer). Says in ``messages`` why there is none."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    if method_for(options, mesh.n_faces) == "union":
        from .offset_union import offset_union

        try:
            uv, uf = offset_union(v, f, options.offset * extent)
        except (RuntimeError, ValueError) as exc:  # pragma: no cover - manifold3d refused
            messages.append(f"offset union failed ({exc}); convex hull used")
            return
        if len(uf) >= 4:
            yield "offset-union", len(uf), uv, uf
        return
    if not has_cgal():
        messages.append('CGAL is not installed (pip install "outlinebake[wrap]"); convex hull used')
        return
    try:
        wv, wf = _alpha_wrap(v, f, options.alpha * extent, options.offset * extent)
    except RuntimeError as exc:  # pragma: no cover - CGAL refused the input
        messages.append(f"alpha wrap failed ({exc}); convex hull used")
        return
    if len(wf) < 4:
        return
    wrap = Mesh(mesh.name, wv, wf)
    for grow in (options.grow, 2 * options.grow):
        base_v, base_f = _extrude(wrap, grow * extent, weld_tolerance)
        yield "alpha-wrap", len(wf), base_v, base_f


def _hull_clearance(hv: np.ndarray, hf: np.ndarray, pts: np.ndarray) -> float:
    """The smallest clearance of ``pts`` inside the grown hull: exact by its planes
    (:func:`_convex_clearance`); by :func:`~outlinebake.core.clearance.measure_clearance`
    should the hull not be convex within rounding."""
    from .clearance import measure_clearance

    low = _convex_clearance(hv, hf, pts)
    if math.isnan(low):
        low = float(measure_clearance(hv, hf, pts, inward=False).min())
    return low


def _extrude(wrap: Mesh, distance: float, weld_tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """The wrap moved ``distance`` along its integrated normals with miter offsets
    (every face exactly that far from where it was; see
    :func:`~outlinebake.core.normals.vertex_offsets`), on its welded vertices."""
    from .normals import NormalsOptions, OffsetOptions, vertex_offsets

    off = vertex_offsets(
        wrap.vertices,
        wrap.faces,
        OffsetOptions(extent=distance),
        NormalsOptions(weld_tolerance=weld_tolerance),
    )
    w = off.normals.welded
    f = np.asarray(w.faces, np.int64)
    f = f[~repeated_index(f)]
    return np.asarray(w.vertices, np.float64) + off.welded_offsets, np.ascontiguousarray(f)


@dataclass(frozen=True)
class SourceSurface:
    """The source faces a certification measures, prepared once per source
    (:func:`source_surface`): each distinct finite triangle (``tri``, (m, 3, 3)
    float64), its centroid and radius (largest vertex distance from the centroid),
    ``reps``: one triangle per group of triangles connected through shared
    vertices; ``points``: the distinct vertices and the centroids."""

    tri: np.ndarray
    centroid: np.ndarray
    radius: np.ndarray
    reps: np.ndarray
    points: np.ndarray


def source_surface(src_v: np.ndarray, src_f: np.ndarray) -> SourceSurface:
    """The :class:`SourceSurface` of faces ``src_f`` on vertices ``src_v``: faces that
    use a non-finite vertex are left out, a face repeated (stacked copies, in any
    vertex order) is judged once."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    sv = np.asarray(src_v, np.float64)
    sf = np.asarray(src_f, np.int64).reshape(-1, 3)
    if len(sf):
        sf = sf[np.all(np.isfinite(sv)[sf].all(axis=2), axis=1)]
        sf = sf[np.unique(np.sort(sf, axis=1), axis=0, return_index=True)[1]]
    tri = sv[sf]  # (m, 3, 3)
    c = tri.mean(axis=1)
    r = np.linalg.norm(tri - c[:, None], axis=2).max(axis=1) if len(sf) else np.zeros(0)
    reps = np.zeros(0, np.int64)
    if len(sf):
        n = int(sf.max()) + 1
        graph = coo_matrix(
            (
                np.ones(2 * len(sf)),
                (np.concatenate([sf[:, 0], sf[:, 0]]), np.concatenate([sf[:, 1], sf[:, 2]])),
            ),
            shape=(n, n),
        )
        label = connected_components(graph, directed=False)[1][sf[:, 0]]
        reps = np.unique(label, return_index=True)[1]
        points = np.concatenate([np.unique(tri.reshape(-1, 3), axis=0), c])
    else:
        points = np.zeros((0, 3))
    return SourceSurface(tri, c, r, reps, points)


def certify_clearance(
    v: np.ndarray,
    f: np.ndarray,
    src_v: np.ndarray,
    src_f: np.ndarray,
    need: float,
    *,
    source: SourceSurface | None = None,
) -> tuple[bool, float]:
    """Whether every point of the source *surface* lies at least ``need`` inside the
    closed shell ``v[f]``, and a lower bound on the clearance of every point of that
    surface: the exact smallest clearance where it is below ``need`` (the shell
    fails); ``need`` where the shell certifies (no point comes nearer; how much
    farther it stays is not measured); ``-inf`` where a part of the source is outside.

    Vertices and face centres are not enough where a shell was simplified: a shell
    face may dip through the middle of a large source face between them. This is
    exact instead: the distance between every source triangle and every shell
    triangle that could come within ``need`` of it (a conservative ball test on
    their centroids, then a plane test each way) is the exact
    triangle-triangle distance in float64 (0 where they cross; else the least of
    the six vertex-face and nine edge-edge distances). Triangles that keep ``need``
    from the whole shell surface lie on one side of it, and so does a group of them
    connected through shared vertices: one exact winding number per group says
    which. ``source``: the prepared source faces (:func:`source_surface`), where the
    caller certifies several shells against one source.
    """

    from .spatial import Triangles, centred, winding

    src = source if source is not None else source_surface(src_v, src_f)
    if not len(src.tri):
        return False, float("-inf")
    vc, _, centre = centred(np.asarray(v, np.float64), src.tri.reshape(-1, 3))
    f = np.ascontiguousarray(f, np.int64)
    reps = np.ascontiguousarray(src.centroid[src.reps] - centre)
    tris = Triangles(vc, f)
    if not (winding(vc, f, reps, tris=tris) >= 1).all():
        return False, float("-inf")
    tri = src.tri - centre  # (m, 3, 3)
    c_src, r_src = src.centroid - centre, src.radius
    shell = vc[f]  # (n, 3, 3)
    c_sh = shell.mean(axis=1)
    r_sh = np.linalg.norm(shell - c_sh[:, None], axis=2).max(axis=1)
    # every shell triangle within need of a source triangle has its centroid within
    # r_src + r_sh + need of the source triangle's centroid (the pairs are found through
    # grids of the shell's centroids, :func:`pair_grid`; compiled: the ball test, a
    # plane test each way, then the exact distance)
    from .kernels import pairs as wk

    low = float(
        wk.near_min_grid(
            np.ascontiguousarray(tri),
            np.ascontiguousarray(shell),
            np.ascontiguousarray(c_src),
            r_src,
            np.ascontiguousarray(c_sh),
            r_sh,
            float(need),
            *pair_grid(c_sh, r_sh, float(need)),
        )
    )
    # the pairs examined are those that could come within need: below need, their
    # least distance is the surface's; at or above it, pairs left out may lie nearer
    # than the least examined one, and what is certain is need itself
    if not np.isfinite(low) or low > need:
        low = float(need)
    return low >= need, low


#: cubes per axis of a :func:`pair_grid` at most (its keys stay far inside int64)
_GRID_CELLS = 1 << 20


def pair_grid(centroids: np.ndarray, radii: np.ndarray, need: float) -> tuple[np.ndarray, ...]:
    """The grids :func:`~outlinebake.core.kernels.pairs.near_min_grid` finds a shell's
    triangles near a source triangle by: the triangles grouped by radius (up to
    ``need``, then each doubling: one large triangle does not widen every search),
    each group's centroids in cubes of side twice the sum of its largest radius and
    ``need`` (at most :data:`_GRID_CELLS` per axis). Returns ``(lo, radius, cell,
    dims, cls_start, keys, starts, members)`` as that kernel documents."""
    c = np.asarray(centroids, np.float64)
    r = np.asarray(radii, np.float64)
    base = max(float(need), float(r.max()) * 1e-12 if len(r) else 0.0, 1e-300)
    with np.errstate(divide="ignore"):
        group = np.where(r > base, np.ceil(np.log2(np.maximum(r, base) / base)), 0.0)
    group = group.astype(np.int64)
    los, radius, cells, dims, cls_start = [], [], [], [], [0]
    keys, counts, members = [], [], []
    for g in np.unique(group):
        idx = np.flatnonzero(group == g)
        cg = c[idx]
        lo, hi = cg.min(axis=0), cg.max(axis=0)
        rg = float(r[idx].max())
        cell = max(2.0 * (rg + need), float((hi - lo).max()) / (_GRID_CELLS - 2), 1e-300)
        ijk = np.floor((cg - lo) / cell).astype(np.int64)
        # floor((hi - lo) / cell) + 1 cubes hold every centroid, one more spares a clip
        dim = np.floor((hi - lo) / cell).astype(np.int64) + 2
        key = (ijk[:, 0] * dim[1] + ijk[:, 1]) * dim[2] + ijk[:, 2]
        order = np.argsort(key, kind="stable")
        ukey, count = np.unique(key[order], return_counts=True)
        los.append(lo)
        radius.append(rg)
        cells.append(cell)
        dims.append(dim)
        keys.append(ukey)
        counts.append(count)
        members.append(idx[order])
        cls_start.append(cls_start[-1] + len(ukey))
    count = np.concatenate(counts) if counts else np.zeros(0, np.int64)
    return (
        np.array(los, np.float64).reshape(-1, 3),
        np.array(radius, np.float64),
        np.array(cells, np.float64),
        np.array(dims, np.int64).reshape(-1, 3),
        np.array(cls_start, np.int64),
        np.concatenate(keys) if keys else np.zeros(0, np.int64),
        np.concatenate([[0], np.cumsum(count)]).astype(np.int64),
        np.concatenate(members) if members else np.zeros(0, np.int64),
    )


def _triangle_distances(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Exact distance between triangle pairs (k, 3, 3) and (k, 3, 3): 0 where they
    cross, else the least vertex-face and edge-edge distance."""
    from .kernels import pairs as wk

    out = np.empty(len(t1))
    wk.triangle_distances(
        np.ascontiguousarray(t1, np.float64), np.ascontiguousarray(t2, np.float64), out
    )
    return out


def proven_clearance(v: np.ndarray, f: np.ndarray, points: np.ndarray) -> float:
    """The smallest clearance of ``points`` inside the closed shell ``v[f]``, exactly:
    a negative number when a point is outside (winding number below 1, counted
    exactly), else the distance of the point nearest to any shell face (float64
    point-triangle distances; sheets inside the shell count too, so this is a lower
    bound where the shell crosses itself)."""
    from .spatial import Triangles, centred, closest, winding

    vc, pc, _ = centred(np.asarray(v, np.float64), np.asarray(points, np.float64))
    f = np.ascontiguousarray(f, np.int64)
    tris = Triangles(vc, f)
    inside = winding(vc, f, pc, tris=tris) >= 1
    d = closest(vc, f, pc, tris=tris, distance_only=True)[0]
    low = float(d.min())
    return low if inside.all() else -low


def _convex(points: np.ndarray, tol: float, max_volume: float | None = None) -> bool:
    """Whether every point lies on the boundary of the points' convex hull (within
    ``tol``): a convex surface, closed or open, flat or not; and, given
    ``max_volume``, whether the hull holds at most that volume."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.unique(np.asarray(points, np.float64), axis=0)
    if len(p) < 4:
        return True
    centre = (p.min(axis=0) + p.max(axis=0)) * 0.5
    try:
        hull = ConvexHull(p - centre, qhull_options="QJ")
    except (QhullError, ValueError):
        return False
    if max_volume is not None and hull.volume > max_volume:
        return False
    # the hull's vertices are on it; the other points in blocks, stopping at the first
    # point inside (most non-convex meshes have one among the first)
    rest = np.ones(len(p), bool)
    rest[hull.vertices] = False
    q = p[rest] - centre
    normal, offset = hull.equations[:, :3].T, hull.equations[:, 3]
    for start in range(0, len(q), _BLOCK):
        signed = q[start : start + _BLOCK] @ normal + offset
        if not np.all(signed.max(axis=1) >= -tol):
            return False
    return True


def _convex_clearance(v: np.ndarray, f: np.ndarray, points: np.ndarray) -> float:
    """The smallest clearance of ``points`` inside the closed shell ``v[f]`` where that
    shell is convex: the least distance of a point to the faces' planes (inside a
    convex polytope, the distance to its boundary is exactly that; outside, some
    plane's is negative). Convexity is checked first (every vertex on the inner side
    of every face's plane, within 1e-12 of its size, which the result is lowered by); ``nan``
    where it does not hold."""
    v = np.asarray(v, np.float64)
    centre = (v.min(axis=0) + v.max(axis=0)) * 0.5
    t = v[np.asarray(f, np.int64)] - centre
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    ln = np.linalg.norm(n, axis=1)
    n, t = n[ln > 0] / ln[ln > 0, None], t[ln > 0]
    offset = np.einsum("ij,ij->i", n, t[:, 0])
    tol = 1e-12 * float(np.abs(v - centre).max())
    if not len(n) or float(((v - centre) @ n.T - offset).max()) > tol:
        return float("nan")
    q = np.asarray(points, np.float64) - centre
    low = min(float((offset - q[s : s + _BLOCK] @ n.T).min()) for s in range(0, len(q), _BLOCK))
    return low - tol


def hull_wrap(points: np.ndarray, extent: float) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``points`` grown by a cube of half-side ``extent`` (outward faces).

    The cube holds the ball of radius ``extent``, so every point is at least
    ``extent`` inside. Points are deduplicated first; the hull is taken around
    their centre (float64).
    """
    from scipy.spatial import ConvexHull

    p = np.unique(np.asarray(points, np.float64), axis=0)
    centre = (p.min(axis=0) + p.max(axis=0)) * 0.5
    corners = (
        np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64)
        * extent
    )
    grown = ((p - centre)[:, None, :] + corners[None]).reshape(-1, 3)
    hull = ConvexHull(grown)
    used = np.unique(hull.simplices)
    remap = np.full(len(grown), -1, np.int64)
    remap[used] = np.arange(len(used))
    hv = grown[used]
    hf = remap[hull.simplices].astype(np.int64)
    # orient every face away from the hull's interior point
    inner = hv.mean(axis=0)
    n = np.cross(hv[hf[:, 1]] - hv[hf[:, 0]], hv[hf[:, 2]] - hv[hf[:, 0]])
    flip = np.einsum("ij,ij->i", n, hv[hf[:, 0]] - inner) < 0
    hf[flip] = hf[flip][:, ::-1]
    return hv + centre, hf


def _alpha_wrap(
    v: np.ndarray, f: np.ndarray, alpha: float, offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """CGAL's alpha wrap of the faces with area (or of the points, if none has area),
    computed around the box centre and scaled to a unit diagonal; outward faces."""
    from CGAL.CGAL_Alpha_wrap_3 import (
        Point_3_Vector,
        Polygon_Vector,
        alpha_wrap_3,
    )
    from CGAL.CGAL_Kernel import Point_3
    from CGAL.CGAL_Polyhedron_3 import Polyhedron_3

    finite = np.all(np.isfinite(v), axis=1)
    if len(f):
        f = f[np.all(finite[f], axis=1)]
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        f = f[np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0]
    used = np.unique(f) if len(f) else np.flatnonzero(finite)
    p = v[used]
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = (lo + hi) * 0.5
    scale = max(float(np.linalg.norm(hi - lo)), offset, _TINY)
    q = (p - centre) / scale
    points = Point_3_Vector()
    points.reserve(len(q))
    for x, y, z in q.tolist():
        points.append(Point_3(x, y, z))
    out = Polyhedron_3()
    if len(f):
        remap = np.full(len(v), -1, np.int64)
        remap[used] = np.arange(len(used))
        polygons = Polygon_Vector(remap[f].tolist())  # the bindings convert the lists
        alpha_wrap_3(points, polygons, alpha / scale, offset / scale, out)
    else:
        alpha_wrap_3(points, alpha / scale, offset / scale, out)
    wv = np.array([(pt.x(), pt.y(), pt.z()) for pt in out.points()], np.float64)
    wf = _polyhedron_faces(out, len(wv))
    if len(wf) and signed_volumes(wv, wf, np.zeros(len(wf), np.int64), 1)[0] < 0:
        wf = wf[:, ::-1].copy()
    return wv * scale + centre, wf


def _polyhedron_faces(poly, n_vertices: int) -> np.ndarray:
    """The triangles of a CGAL Polyhedron_3, as vertex indices in ``points()`` order.

    The bindings give no vertex indices; its OFF writer numbers vertices in the
    same order as ``points()``, so the faces are read back from that file.
    """
    fd, path = tempfile.mkstemp(prefix="outlinebake-wrap-", suffix=".off")
    os.close(fd)
    try:
        poly.write_to_file(path)
        with open(path, encoding="ascii") as fh:
            tokens = fh.read().split()
    finally:
        os.unlink(path)
    if not tokens or tokens[0] != "OFF":
        raise RuntimeError("CGAL wrote no OFF file")
    nv, nf = int(tokens[1]), int(tokens[2])
    if nv != n_vertices:
        raise RuntimeError(f"CGAL's OFF has {nv} vertices, points() {n_vertices}")
    start = 4 + 3 * nv
    rows = np.array(tokens[start : start + 4 * nf], np.int64).reshape(nf, 4)
    if not np.all(rows[:, 0] == 3):
        raise RuntimeError("the alpha wrap has faces that are not triangles")
    return np.ascontiguousarray(rows[:, 1:])
