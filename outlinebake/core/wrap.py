"""Wrap outlines: a closed shell around any triangle soup, for meshes nothing else serves.

A mesh that is open, non-manifold, inconsistently wound or made of loose
pieces has no inside, so neither its own extruded shell nor crease slabs can
be proven to enclose it. :func:`wrap_outline` builds an *offset wrap*: CGAL's
3D alpha wrapping (``CGAL::alpha_wrap_3``, through the ``cgal`` package) of
the mesh's faces (or of its points, where no face has area), at
``offset = extent``. The result is watertight, orientable and 2-manifold, and
lies outside the input by construction, about ``extent`` away from every part
of it, on both sides of a sheet.

The wrap is then extruded by ``grow`` x extent with miter offsets (its faces
lie on the offset surface only at their corners and may pass close to a sharp
edge between them), simplified with fast-simplification (as far as
``WrapOptions.simplify`` asks, backed off by halving) and *proven*: every source
vertex and face centre must lie inside the simplified shell by at least
``min_clearance`` x extent (:func:`~outlinebake.core.clearance.measure_clearance`,
exact float64 distances and winding numbers), and the shell must pass
``check`` as a closed object. When even the unsimplified wrap cannot be
proven (or CGAL is not installed), the convex hull of the points grown by a
cube of half-side ``extent`` is returned: closed, convex and enclosing every
point by at least ``extent`` by construction, if coarse.

A convex piece (every point on its convex hull: a quad, a panel, a convex
prop) skips the wrap: its hull grown by the cube is as close and has a handful
of faces.

The probe size ``alpha`` (a multiple of the extent) decides how far the wrap
follows concavities: cavities and gaps narrower than about ``alpha`` are
bridged. The wrap's face count grows with the area over ``alpha**2``; the
input's face count hardly matters.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import tempfile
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


@dataclass(frozen=True)
class WrapOptions:
    """Options of :func:`wrap_outline`."""

    alpha: float = option(
        6.0, "Size of the wrap's probe as a multiple of the extent: gaps and cavities "
        "narrower than this are bridged; larger gives fewer faces and a looser wrap.",
        "extent")
    offset: float = option(
        0.7, "How far the alpha wrap lies from the mesh before it is extruded.", "extent")
    grow: float = option(
        0.6, "How far the wrap is then extruded along its integrated normals (miter), so "
        "that its faces, which may pass close to the mesh between their corners, clear it.",
        "extent")
    simplify: float = option(
        0.75, "Fraction of the extruded wrap's faces removed with fast-simplification "
        "(backed off until the result is proven to enclose the mesh).", "fraction")
    min_clearance: float = option(
        0.25, "Every point of the source's faces must lie this far inside the wrap "
        "(certified, not sampled).", "extent")

    def __post_init__(self) -> None:
        for name, value, lo in (("alpha", self.alpha, 0.5), ("offset", self.offset, 0.0),
                                ("grow", self.grow, 0.0)):
            if not (math.isfinite(value) and value > lo):
                raise ConfigError(f"wrap {name} must be above {lo:g} (x extent); "
                                  f"got {value!r}")
        if not 0.0 <= self.simplify < 1.0:
            raise ConfigError(f"wrap simplify must be in [0, 1); got {self.simplify!r}")
        if not (math.isfinite(self.min_clearance) and 0.0 < self.min_clearance < 1.0):
            raise ConfigError("wrap min-clearance must be in (0, 1); got "
                              f"{self.min_clearance!r}")


@dataclass(frozen=True)
class WrapReport:
    """What :func:`wrap_outline` built and proved. Data only.

    ``method``: ``"alpha-wrap"`` (CGAL) or ``"hull"`` (the convex fallback).
    ``min_clearance``: the smallest clearance of a source vertex or face centre,
    divided by ``extent``. ``faces_wrap``: faces of the unsimplified wrap.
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
        return {"name": self.name, "method": self.method, "extent": self.extent,
                "alpha": self.alpha, "faces_in": self.faces_in, "faces_wrap": self.faces_wrap,
                "faces_out": self.faces_out, "simplify_achieved": self.simplify_achieved,
                "min_clearance": self.min_clearance, "inside_all": self.inside_all,
                "closed": self.closed, "attempts": self.attempts,
                "messages": list(self.messages)}


def has_cgal() -> bool:
    """Whether CGAL's alpha wrapping can be imported."""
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


def wrap_outline(mesh: Mesh, extent: float, options: WrapOptions | None = None,
                 *, weld_tolerance: float = 1e-6) -> tuple[Mesh, WrapReport]:
    """A closed outward shell about ``extent`` outside every face of ``mesh``, proven.

    Works on any input with at least one finite vertex: open, non-manifold,
    inconsistently wound, self-intersecting, flat, a line or a point. Steps:
    the alpha wrap at ``offset`` x extent; its miter extrusion by ``grow`` x
    extent (miter offsets of its integrated normals), simplified as
    ``simplify`` asks, the ratio halved until it is certified
    (:func:`certify_clearance`: every point of every source face at least
    ``min_clearance`` x extent inside, and the shell closed); the same extruded
    by twice ``grow``; else the convex fallback (:func:`hull_wrap`). A convex
    piece takes its grown hull first.
    """
    from .clearance import measure_clearance
    from .outline import simplify_shell as _simplify
    from .topology import check_verdict as _closed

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
    wrap = None
    if _convex(pts, 1e-3 * extent, max_volume=surface_area(v, f) * extent):
        # a convex piece (a quad, a panel, a convex prop): its grown hull is as close
        # as a wrap would be, with a handful of faces. Not a box without its lid (a
        # sky box, a room's walls): its hull would fill the room, adding one to the
        # count of everything inside; its hull must hold no more than a shell one
        # extent thick around its surface would
        hv, hf = hull_wrap(pts, extent)
        low = float(measure_clearance(hv, hf, pts, inward=False).min())
        if low >= need and _closed(hv, hf, weld_tolerance)[0]:  # convex: exact
            return Mesh(mesh.name, hv, hf), WrapReport(
                mesh.name, "hull", float(extent), float(options.alpha), mesh.n_faces, 0,
                len(hf), 0.0, low / extent, True, True, 1, ("convex: its grown hull",))
    if has_cgal():
        try:
            wv, wf = _alpha_wrap(v, f, options.alpha * extent, options.offset * extent)
            if len(wf) >= 4:
                wrap = Mesh(mesh.name, wv, wf)
                faces_wrap = len(wf)
        except RuntimeError as exc:  # pragma: no cover - CGAL refused the input
            messages.append(f"alpha wrap failed ({exc}); convex hull used")
    else:
        messages.append('CGAL is not installed (pip install "outlinebake[wrap]"); '
                        "convex hull used")
    low = float("nan")
    if wrap is not None:
        ratios = [options.simplify] if options.simplify > 0 else []
        while ratios and ratios[-1] / 2 >= _MIN_RATIO:
            ratios.append(ratios[-1] / 2)
        # extruded by grow, then (where sharp or narrow places keep it closer) by twice that
        for grow in (options.grow, 2 * options.grow):
            base_v, base_f = _extrude(wrap, grow * extent, weld_tolerance)
            for ratio in ratios + [0.0]:
                attempts += 1
                if ratio > 0:
                    sv, sf, clean = _simplify(base_v, base_f, ratio)
                else:
                    sv, sf, clean = base_v, base_f, True
                if not clean or len(sf) < 4:
                    continue
                if len(f):
                    ok, low = certify_clearance(sv, sf, v, f, need)
                else:  # points only: the points are the surface
                    low = proven_clearance(sv, sf, pts)
                    ok = low >= need
                if ok and _closed(sv, sf, weld_tolerance)[0]:
                    return Mesh(mesh.name, sv, sf), WrapReport(
                        mesh.name, "alpha-wrap", float(extent), float(options.alpha),
                        mesh.n_faces, faces_wrap, len(sf), float(1 - len(sf) / len(base_f)),
                        low / extent, True, True, attempts, tuple(messages))
        messages.append("the alpha wrap could not be proven to enclose the mesh (smallest "
                        f"clearance {low / extent:.3f} x extent); convex hull used")
    hv, hf = hull_wrap(pts, extent)
    attempts += 1
    low = float(measure_clearance(hv, hf, pts, inward=False).min())
    closed = _closed(hv, hf, weld_tolerance)[0]
    return Mesh(mesh.name, hv, hf), WrapReport(
        mesh.name, "hull", float(extent), float(options.alpha), mesh.n_faces, faces_wrap,
        len(hf), 0.0, low / extent, bool(low > 0), bool(closed), attempts, tuple(messages))


def _extrude(wrap: Mesh, distance: float, weld_tolerance: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """The wrap moved ``distance`` along its integrated normals with miter offsets
    (every face exactly that far from where it was; see
    :func:`~outlinebake.core.normals.vertex_offsets`), on its welded vertices."""
    from .normals import NormalsOptions, OffsetOptions, vertex_offsets

    off = vertex_offsets(wrap.vertices, wrap.faces, OffsetOptions(extent=distance),
                         NormalsOptions(weld_tolerance=weld_tolerance))
    w = off.normals.welded
    f = np.asarray(w.faces, np.int64)
    f = f[~repeated_index(f)]
    return np.asarray(w.vertices, np.float64) + off.welded_offsets, np.ascontiguousarray(f)


def certify_clearance(v: np.ndarray, f: np.ndarray, src_v: np.ndarray, src_f: np.ndarray,
                      need: float) -> tuple[bool, float]:
    """Whether every point of the source *surface* lies at least ``need`` inside the
    closed shell ``v[f]``, and the smallest clearance of the source surface.

    Vertices and face centres are not enough where a shell was simplified: a shell
    face may dip through the middle of a large source face between them. This is
    exact instead: the distance between every source triangle and every shell
    triangle that could come within ``need`` of it (a conservative ball test on
    their centroids) is the exact triangle-triangle distance in float64 (0 where
    they cross; else the least of the six vertex-face and nine edge-edge
    distances). A source triangle that keeps ``need`` from the whole shell surface
    lies on one side of it, and its centroid's exact winding number says which.
    """
    from scipy.spatial import cKDTree

    from .spatial import Triangles as _Triangles
    from .spatial import centred as _centred
    from .spatial import winding as _winding

    sv = np.asarray(src_v, np.float64)
    sf = np.asarray(src_f, np.int64).reshape(-1, 3)
    if len(sf):
        sf = sf[np.all(np.isfinite(sv)[sf].all(axis=2), axis=1)]
        # a face repeated (stacked copies) is judged once
        sf = sf[np.unique(np.sort(sf, axis=1), axis=0, return_index=True)[1]]
    if not len(sf):
        return False, float("-inf")
    tri = sv[sf]                                                     # (m, 3, 3)
    vc, _, centre = _centred(np.asarray(v, np.float64), tri.reshape(-1, 3))
    f = np.ascontiguousarray(f, np.int64)
    tri = tri - centre
    shell = vc[f]                                                    # (n, 3, 3)
    c_src, c_sh = tri.mean(axis=1), shell.mean(axis=1)
    r_src = np.linalg.norm(tri - c_src[:, None], axis=2).max(axis=1)
    r_sh = np.linalg.norm(shell - c_sh[:, None], axis=2).max(axis=1)
    inside = _winding(vc, f, c_src, tris=_Triangles(vc, f)) >= 1
    if not inside.all():
        return False, float("-inf")
    # every shell triangle within need of a source triangle has its centroid within
    # r_src + r_sh + need of the source triangle's centroid
    reach = r_src + float(r_sh.max()) + need
    lists = cKDTree(c_sh).query_ball_point(c_src, reach * (1 + 1e-9) + 1e-12)
    counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
    if not counts.sum():  # no shell face within reach of any source face
        return True, float(reach.min())
    i = np.repeat(np.arange(len(tri)), counts)
    j = np.fromiter(itertools.chain.from_iterable(lists), np.int64, int(counts.sum()))
    keep = np.linalg.norm(c_src[i] - c_sh[j], axis=1) <= (r_src[i] + r_sh[j] + need) * (
        1 + 1e-9) + 1e-12
    i, j = i[keep], j[keep]
    # a triangle wholly on one side of the other's plane, farther than need, is farther
    # than need from all of it (a point's distance to a plane is at most its distance
    # to any part of the plane)
    for a, b in ((tri, shell), (shell, tri)):
        ia, ib = (i, j) if a is tri else (j, i)
        ta, tb = a[ia], b[ib]
        n = np.cross(ta[:, 1] - ta[:, 0], ta[:, 2] - ta[:, 0])
        ln = np.linalg.norm(n, axis=1)
        ok = ln > 0
        h = np.einsum("ikj,ij->ik", tb - ta[:, :1], n) / np.where(ok, ln, 1.0)[:, None]
        far = ok & ((h.min(axis=1) > need) | (h.max(axis=1) < -need))
        i, j = i[~far], j[~far]
    low = float(reach.min()) if not len(i) else float(_triangle_distances(tri[i],
                                                                           shell[j]).min())
    return low >= need, low


def _triangle_distances(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Exact distance between triangle pairs (k, 3, 3) and (k, 3, 3): 0 where they
    cross, else the least vertex-face and edge-edge distance."""
    from .kernels import nearest as gk

    k = len(t1)
    best = np.full(k, np.inf)
    d2 = np.empty(k)
    region = np.empty(k, np.int64)
    q = np.empty((3, k))
    for a, b in ((t1, t2), (t2, t1)):
        ta, tb, tc = (np.ascontiguousarray(b[:, n].T) for n in range(3))
        for n in range(3):
            gk.point_triangle_many(np.ascontiguousarray(a[:, n].T), ta, tb, tc, d2, region, q)
            best = np.minimum(best, np.sqrt(d2))
    for m in range(3):
        p1, q1 = t1[:, m], t1[:, (m + 1) % 3]
        for n in range(3):
            best = np.minimum(best, _segment_distances(p1, q1, t2[:, n], t2[:, (n + 1) % 3]))
    crossing = np.zeros(k, bool)
    for a, b in ((t1, t2), (t2, t1)):
        for m in range(3):
            crossing |= _segment_crosses(a[:, m], a[:, (m + 1) % 3], b)
    return np.where(crossing, 0.0, best)


def _segment_distances(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments p1q1 and p2q2, row by row (Ericson 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    ff = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > tiny, np.clip((b * ff - c * e) / denom, 0, 1), 0.0)
        t = np.where(e > tiny, (b * s + ff) / e, 0.0)
        s = np.where(t < 0, np.where(a > tiny, np.clip(-c / a, 0, 1), 0.0), s)
        s = np.where(t > 1, np.where(a > tiny, np.clip((b - c) / a, 0, 1), 0.0), s)
        t = np.clip(t, 0, 1)
    s = np.nan_to_num(s)
    t = np.nan_to_num(t)
    return np.linalg.norm(p1 + d1 * s[:, None] - (p2 + d2 * t[:, None]), axis=1)


def _segment_crosses(p, q, tri) -> np.ndarray:
    """Whether segment pq passes through triangle ``tri`` (k, 3, 3) off its plane's
    edge cases (touching within the plane is a distance 0 the other tests find)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    dp = np.einsum("ij,ij->i", n, p - a)
    dq = np.einsum("ij,ij->i", n, q - a)
    straddle = (dp * dq <= 0) & (dp != dq)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(straddle, dp / (dp - dq), 0.0)
    x = p + (q - p) * t[:, None]
    s1 = np.einsum("ij,ij->i", np.cross(b - a, x - a), n)
    s2 = np.einsum("ij,ij->i", np.cross(c - b, x - b), n)
    s3 = np.einsum("ij,ij->i", np.cross(a - c, x - c), n)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return straddle & inside


def proven_clearance(v: np.ndarray, f: np.ndarray, points: np.ndarray) -> float:
    """The smallest clearance of ``points`` inside the closed shell ``v[f]``, exactly:
    a negative number when a point is outside (winding number below 1, counted
    exactly), else the distance of the point nearest to any shell face (float64
    point-triangle distances; sheets inside the shell count too, so this is a lower
    bound where the shell crosses itself)."""
    from .spatial import Triangles as _Triangles
    from .spatial import centred as _centred
    from .spatial import closest as _closest
    from .spatial import winding as _winding

    vc, pc, _ = _centred(np.asarray(v, np.float64), np.asarray(points, np.float64))
    f = np.ascontiguousarray(f, np.int64)
    tris = _Triangles(vc, f)
    inside = _winding(vc, f, pc, tris=tris) >= 1
    d = _closest(vc, f, pc, tris=tris, distance_only=True)[0]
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
    signed = (p - centre) @ hull.equations[:, :3].T + hull.equations[:, 3]
    if max_volume is not None and hull.volume > max_volume:
        return False
    return bool(np.all(signed.max(axis=1) >= -tol))


def hull_wrap(points: np.ndarray, extent: float) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``points`` grown by a cube of half-side ``extent`` (outward faces).

    The cube holds the ball of radius ``extent``, so every point is at least
    ``extent`` inside. Points are deduplicated first; the hull is taken around
    their centre (float64).
    """
    from scipy.spatial import ConvexHull

    p = np.unique(np.asarray(points, np.float64), axis=0)
    centre = (p.min(axis=0) + p.max(axis=0)) * 0.5
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)],
                       np.float64) * extent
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


def _alpha_wrap(v: np.ndarray, f: np.ndarray, alpha: float, offset: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """CGAL's alpha wrap of the faces with area (or of the points, if none has area),
    computed around the box centre and scaled to a unit diagonal; outward faces."""
    from CGAL.CGAL_Alpha_wrap_3 import Int_Vector, Point_3_Vector, Polygon_Vector, alpha_wrap_3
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
        polygons = Polygon_Vector()
        polygons.reserve(len(f))
        for i, j, k in remap[f].tolist():
            tri = Int_Vector()
            tri.append(i)
            tri.append(j)
            tri.append(k)
            polygons.append(tri)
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
    with tempfile.TemporaryDirectory(prefix="outlinebake-wrap-") as d:
        path = os.path.join(d, "wrap.off")
        poly.write_to_file(path)
        with open(path, encoding="ascii") as fh:
            tokens = fh.read().split()
    if not tokens or tokens[0] != "OFF":
        raise RuntimeError("CGAL wrote no OFF file")
    nv, nf = int(tokens[1]), int(tokens[2])
    if nv != n_vertices:
        raise RuntimeError(f"CGAL's OFF has {nv} vertices, points() {n_vertices}")
    start = 4 + 3 * nv
    rows = np.array(tokens[start:start + 4 * nf], np.int64).reshape(nf, 4)
    if not np.all(rows[:, 0] == 3):
        raise RuntimeError("the alpha wrap has faces that are not triangles")
    return np.ascontiguousarray(rows[:, 1:])
