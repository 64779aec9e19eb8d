"""Outline shells for OdSSAO (DESIGN points 3 and 5) and the proof that they enclose their surface.

:func:`outline_shell` welds the mesh, moves every welded vertex by its
integrated-normal offset (:func:`~outlinebake.core.normals.vertex_offsets`,
``miter`` or ``paper``), drops the faces that collapsed to a point or a line
in the weld, optionally simplifies the shell with fast-simplification, and
then *measures* that the source surface is inside: every source vertex and
every face centre must be inside the shell by at least ``min_clearance x
extent``. A simplified shell that cuts into the surface is rebuilt from a
larger extent (grown by the measured deficit), then with a smaller
simplification ratio, and in the end the unsimplified shell is returned; the
:class:`OutlineReport` says which happened and what the clearance is.

Clearance (:func:`measure_clearance`) is the exact float64 distance from a
point to the nearest shell triangle (vectorised point-triangle distance with
a dual-tree search over Morton-ordered triangles and points: no sampling),
signed by whether the point is inside the shell:

- ``winding``: the winding number of the shell around the point, counted
  exactly along a ray in +z (crossings signed by the face's orientation; a
  ray through an edge or a vertex is decided by simulation of simplicity on
  edge functions computed once per undirected edge, so every crossing counts
  exactly once). Inside is winding >= 1. This is the quantity the renderer
  counts (front faces +1, back faces -1), it stays right on self-intersecting
  shells (the narrow slot of a deep concavity: a point can be nearest to a
  sheet of the *other* wall and still be inside), and on open shells it is
  the count the renderer would see along that ray;
- ``pseudonormal``: the side of the nearest feature's angle-weighted
  pseudo-normal (Baerentzen & Aanaes 2005): free once the nearest point is
  known and exact for a closed, consistently oriented shell *without*
  self-intersections, wrong near self-intersections. ``auto`` uses it only
  when the shell is closed and has no self-intersecting faces, else
  ``winding``.

pymeshlab's point-to-mesh distance was the first choice, but it returns
single-precision distances (1e-7 relative: not enough for an exact test on a
cube) and took 24 s for 2 M points on a 655 k-face sphere shell; the search
here is exact and several times faster on that case.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from .mesh import Mesh, bbox_diagonal, edge_topology, require_valid, weld
from .normals import NormalsOptions, OffsetOptions, resolve_extent, vertex_offsets
from .options import option

log = logging.getLogger(__name__)

#: grow the extent this much past the measured deficit, so that a linear
#: response passes on the next attempt instead of landing exactly on the limit
_GROWTH_MARGIN = 1.05
#: where ``max_error`` searches for a ratio, when ``simplify`` does not bound it
_MAX_REDUCTION = 0.99
#: bisection steps of the ``max_error`` search (ratio resolution 2**-steps)
_BISECTION_STEPS = 6
#: the simplification is given up once the ratio is halved below this
_MIN_RATIO = 0.01
#: example locations kept in the report
_MAX_LOCATIONS = 5


def _same_as(cls: type, name: str, help: str | None = None) -> Any:
    """An options field with the default, help and unit of ``cls.name`` (one literal)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    meta = f.metadata
    return option(f.default, help or meta["help"], meta["unit"], meta["choices"])


@dataclass(frozen=True)
class OutlineOptions:
    """Options of `outline_shell`."""

    weld_tolerance: float = _same_as(NormalsOptions, "weld_tolerance")
    dedup_angle: float = _same_as(NormalsOptions, "dedup_angle")
    extent: float | None = _same_as(OffsetOptions, "extent")
    extent_rel: float = _same_as(OffsetOptions, "extent_rel")
    offset: str = _same_as(OffsetOptions, "offset")
    miter_limit: float = _same_as(OffsetOptions, "miter_limit")
    simplify: float = option(
        0.0, "Fraction of the shell's faces to remove with fast-simplification (0: none, "
        "0.5: half); with max-error set, the largest fraction it searches.", "fraction")
    max_error: float | None = option(
        None, "Instead of a fixed ratio, remove as many faces as keeps the simplified shell "
        "within this distance of the unsimplified one (symmetric, over vertices and face "
        "centres; found by bisection).", "bbox diagonal")
    min_clearance: float = option(
        0.5, "Every source vertex and face centre must be inside the shell by at least this; "
        "a simplified shell that is not is rebuilt with a larger extent or less "
        "simplification.", "extent")
    max_growth: float = option(
        2.0, "Largest extent the enclosure may grow to before the simplification is backed "
        "off instead.", "extent")
    max_attempts: int = option(
        6, "Shells built and measured at most while growing the extent, and again while "
        "growing and backing off the simplification.", "count")
    check_self_intersections: bool = option(
        True, "Look for shell faces that cross other shell faces (deep concavities, narrow "
        "slots); off, the clearance sign always uses the winding number.")

    def __post_init__(self) -> None:
        if not 0.0 <= self.simplify < 1.0:
            raise ConfigError(f"simplify must be in [0, 1); got {self.simplify!r}")
        if self.max_error is not None and not (math.isfinite(self.max_error)
                                               and self.max_error >= 0):
            raise ConfigError(f"max-error must be a non-negative distance; got {self.max_error!r}")
        if not (math.isfinite(self.min_clearance) and 0.0 <= self.min_clearance < 1.0):
            raise ConfigError(f"min-clearance must be in [0, 1); got {self.min_clearance!r}")
        if not (math.isfinite(self.max_growth) and self.max_growth >= 1.0):
            raise ConfigError(f"max-growth must be at least 1; got {self.max_growth!r}")
        if self.max_attempts < 1:
            raise ConfigError(f"max-attempts must be at least 1; got {self.max_attempts!r}")

    def normals_options(self) -> NormalsOptions:
        """The :class:`NormalsOptions` these options imply."""
        return NormalsOptions(weld_tolerance=self.weld_tolerance, dedup_angle=self.dedup_angle)

    def offset_options(self, extent: float | None = None) -> OffsetOptions:
        """The :class:`OffsetOptions` these options imply (``extent`` overrides the field)."""
        return OffsetOptions(extent=self.extent if extent is None else float(extent),
                             extent_rel=self.extent_rel, offset=self.offset,
                             miter_limit=self.miter_limit)


@dataclass(frozen=True)
class OutlineReport:
    """What :func:`outline_shell` built and measured. Data only.

    Distances are in scene units unless the name says ``relative``;
    ``min_clearance`` is the smallest signed clearance of a source vertex or
    face centre divided by ``extent_requested`` (the unit ``min_clearance`` in
    the options is measured in), ``min_clearance_abs`` the same in scene
    units. ``min_clearance_point`` is ``{"position": [x, y, z], "vertex": i}``
    or ``{..., "face": j}`` with source indices. ``self_intersections`` is
    ``None`` when the check was off.
    """

    name: str
    extent: float
    extent_requested: float
    offset: str
    faces_in: int
    faces_before_simplify: int
    faces_out: int
    vertices_out: int
    simplify_requested: float
    simplify_achieved: float
    attempts: int
    min_clearance: float
    min_clearance_abs: float
    min_clearance_point: dict
    inside_all: bool
    closed: bool
    check_codes: tuple[str, ...]
    self_intersections: int | None
    self_intersection_locations: tuple[tuple[float, float, float], ...]
    clamped_vertices: int
    fallback_vertices: int
    degenerate_faces: int
    dropped_faces: int
    clearance_sign: str
    messages: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["check_codes"] = list(self.check_codes)
        d["self_intersection_locations"] = [list(p) for p in self.self_intersection_locations]
        d["messages"] = list(self.messages)
        return d


# --------------------------------------------------------------------------
# the shell


@dataclass
class _Attempt:
    vertices: np.ndarray
    faces: np.ndarray
    extent: float
    ratio: float
    clearance: np.ndarray
    closed: bool
    codes: tuple[str, ...]
    self_hits: np.ndarray | None
    sign: str

    @property
    def min(self) -> float:
        return float(self.clearance.min()) if self.clearance.size else 0.0


def outline_shell(mesh: Mesh, options: OutlineOptions | None = None) -> tuple[Mesh, OutlineReport]:
    """Build the closed outline shell of ``mesh`` and prove that it encloses the surface.

    Returns the shell (welded vertices, float64, in the mesh's own space) and
    an :class:`OutlineReport`. The input is not modified. Raises
    :class:`~outlinebake.errors.InputError` for NaN coordinates, bad
    indices, an empty mesh or a zero extent.

    Steps: (1) offsets at the requested extent; the unsimplified shell is
    measured and, should some source point be closer than ``min_clearance x
    extent`` (``paper`` offsets at sharp corners), the extent grows by
    ``deficit / slope`` (``slope``: clearance gained per unit of extent,
    measured) up to ``max_attempts`` times and ``max_growth``; (2) with
    ``simplify`` (or ``max_error``), the shell is simplified and measured
    against the *source* points; a shell that is not closed (where the
    unsimplified one was), or that cuts into the surface, is rebuilt with the
    extent grown by the deficit, and once growing fails or passes
    ``max_growth`` the ratio is halved; (3) if no simplified shell passes
    within ``max_attempts``, the unsimplified shell of step 1 is returned
    (``simplify_achieved`` 0, and a message says why).
    """
    options = options or OutlineOptions()
    require_valid(mesh, what="mesh")
    if mesh.n_faces == 0 or mesh.n_vertices == 0:
        raise InputError(f"mesh {mesh.name!r} has no faces; an outline needs a surface")
    v_src = np.asarray(mesh.vertices, np.float64)
    f_src = np.asarray(mesh.faces, np.int64)
    e_req = resolve_extent(v_src, options.offset_options())
    if not e_req > 0:
        raise InputError(f"mesh {mesh.name!r}: the outline extent is 0 (a point-sized mesh, "
                         "or extent 0); give a positive extent")
    messages: list[str] = []

    # source points: every vertex a face uses, and every face centre
    used = np.zeros(len(v_src), bool)
    used[f_src.reshape(-1)] = True
    used_idx = np.flatnonzero(used)
    points = np.concatenate([v_src[used_idx], v_src[f_src].mean(axis=1)])

    first = vertex_offsets(v_src, f_src, options.offset_options(e_req),
                           options.normals_options())
    normals = first.normals
    w = normals.welded
    wf = w.faces
    repeated = (wf[:, 0] == wf[:, 1]) | (wf[:, 1] == wf[:, 2]) | (wf[:, 2] == wf[:, 0])
    keep = np.flatnonzero(~repeated)
    if len(keep) == 0:
        raise InputError(f"mesh {mesh.name!r}: every face collapses to a point or a line "
                         "when welded; there is no surface to outline")
    ref = np.zeros(len(w.vertices), bool)
    ref[wf[keep].reshape(-1)] = True
    ref_idx = np.flatnonzero(ref)
    remap = np.full(len(w.vertices), -1, np.int64)
    remap[ref_idx] = np.arange(len(ref_idx))
    shell_faces = remap[wf[keep]]
    base = w.vertices[ref_idx]
    offsets_cache: dict[float, Any] = {e_req: first}

    def offsets_at(e: float):
        if e not in offsets_cache:
            offsets_cache[e] = vertex_offsets(v_src, f_src, options.offset_options(e),
                                              normals=normals)
        return offsets_cache[e]

    def build(e: float) -> np.ndarray:
        return base + offsets_at(e).welded_offsets[ref_idx]

    diag = bbox_diagonal(v_src)
    target = options.min_clearance * e_req
    attempts = 0

    def measure(vs: np.ndarray, fs: np.ndarray, e: float, ratio: float) -> _Attempt:
        nonlocal attempts
        attempts += 1
        closed, codes = _closed(vs, fs, options.weld_tolerance)
        hits = None
        if options.check_self_intersections:
            from .check import _self_intersecting_faces
            hits = _self_intersecting_faces(vs, fs)
        sign = "pseudonormal" if closed and hits is not None and len(hits) == 0 else "winding"
        c = _signed_clearance(vs, fs, points, sign)
        log.debug("outline %s: attempt %d, extent %.6g, ratio %.3f: %d faces, min clearance "
                  "%.6g (target %.6g), closed %s, sign %s", mesh.name, attempts, e, ratio,
                  len(fs), float(c.min()), target, closed, sign)
        return _Attempt(vs, fs, e, ratio, c, closed, codes, hits, sign)

    # (1) the unsimplified shell, grown until it encloses the surface
    e = e_req
    full = measure(build(e), shell_faces, e, 0.0)
    slope = 1.0
    for _ in range(options.max_attempts - 1):
        if full.min >= target:
            break
        slope = float(np.clip(full.min / full.extent, 0.1, 1.0)) if full.min > 0 else 0.1
        grown = full.extent + (target - full.min) / slope * _GROWTH_MARGIN
        if grown > options.max_growth * e_req:
            messages.append(f"the unsimplified shell does not clear the surface by "
                            f"{options.min_clearance:g} x extent, and growing the extent past "
                            f"max-growth ({options.max_growth:g}) was not tried")
            break
        trial = measure(build(grown), shell_faces, grown, 0.0)
        if trial.min <= full.min:
            break
        full = trial
    if full.min >= target and full.min > 0:
        slope = float(np.clip(full.min / full.extent, 0.1, 1.0))
    elif not messages:
        messages.append(f"the unsimplified shell clears the surface by only "
                        f"{full.min / e_req:.3g} x extent (wanted {options.min_clearance:g}); "
                        "thin parts, open borders or knife edges?")
    e_base = full.extent

    # (2) simplification
    result = full
    ratio = float(options.simplify)
    simplify_requested = ratio
    faces_before = len(shell_faces)
    if options.max_error is not None:
        ratio = _ratio_for_error(full.vertices, shell_faces, ratio or _MAX_REDUCTION,
                                 options.max_error * diag)
        simplify_requested = ratio
        messages.append(f"max-error {options.max_error:g} allows removing {ratio:.3f} of the "
                        "faces")
    if ratio > 0 and _target_faces(faces_before, ratio) < faces_before:
        done = 0
        found = None
        e = e_base
        last_min = None
        while done < options.max_attempts and ratio >= _MIN_RATIO:
            vs, fs = _simplify(full.vertices, shell_faces, ratio) if e == e_base else \
                _simplify(build(e), shell_faces, ratio)
            done += 1
            att = measure(vs, fs, e, ratio)
            if (full.closed and not att.closed) or len(fs) == 0:
                why = "is not closed" if len(fs) else "is empty"
                messages.append(f"simplified shell (ratio {ratio:.3g}, extent {e:.4g}) {why}; "
                                "backing off")
                ratio, e, last_min = ratio / 2, e_base, None
                continue
            if att.min >= target:
                found = att
                break
            grown = e + (target - att.min) / slope * _GROWTH_MARGIN
            if (last_min is not None and att.min <= last_min) or \
                    grown > options.max_growth * e_req:
                messages.append(f"simplified shell (ratio {ratio:.3g}) clears the surface by "
                                f"{att.min / e_req:.3g} x extent at extent {e:.4g}; backing off")
                ratio, e, last_min = ratio / 2, e_base, None
                continue
            last_min = att.min
            e = grown
        if found is not None:
            result = found
            if result.extent > e_base:
                messages.append(f"extent grown from {e_base:.6g} to {result.extent:.6g} so that "
                                "the simplified shell encloses the surface")
        else:
            messages.append("no simplified shell enclosed the surface within max-attempts; "
                            "returning the unsimplified shell")

    # report
    c = result.clearance
    i = int(np.argmin(c))
    where: dict = {"position": [float(x) for x in points[i]]}
    if i < len(used_idx):
        where["vertex"] = int(used_idx[i])
    else:
        where["face"] = int(i - len(used_idx))
    hits = result.self_hits
    locs: tuple = ()
    if hits is not None and len(hits):
        centres = result.vertices[result.faces[hits[:_MAX_LOCATIONS]]].mean(axis=1)
        locs = tuple(tuple(float(x) for x in p) for p in centres)
        messages.append(f"{len(hits)} shell faces cross other shell faces (concavities deeper "
                        "than the extent?); such points count twice in the outline")
    used_offsets = offsets_at(result.extent)
    faces_out = len(result.faces)
    report = OutlineReport(
        name=mesh.name, extent=float(result.extent), extent_requested=float(e_req),
        offset=options.offset, faces_in=mesh.n_faces, faces_before_simplify=faces_before,
        faces_out=faces_out, vertices_out=len(result.vertices),
        simplify_requested=float(simplify_requested),
        simplify_achieved=float(1.0 - faces_out / faces_before) if result.ratio > 0 else 0.0,
        attempts=attempts, min_clearance=float(c[i] / e_req), min_clearance_abs=float(c[i]),
        min_clearance_point=where, inside_all=bool(np.all(c > 0)), closed=result.closed,
        check_codes=result.codes,
        self_intersections=None if hits is None else int(len(hits)),
        self_intersection_locations=locs,
        clamped_vertices=int(len(used_offsets.clamped)),
        fallback_vertices=int(len(normals.fallback)),
        degenerate_faces=int(len(normals.degenerate_faces)),
        dropped_faces=int(repeated.sum()), clearance_sign=result.sign,
        messages=tuple(messages))
    out = Mesh(mesh.name, np.ascontiguousarray(result.vertices, np.float64),
               np.ascontiguousarray(result.faces, np.int64),
               metadata={"outline": {"extent": report.extent, "offset": options.offset}})
    return out, report


def _target_faces(n_faces: int, ratio: float) -> int:
    """Faces fast-simplification aims at for ``ratio`` (its own rounding)."""
    return int((1.0 - ratio) * n_faces)


def _closed(v: np.ndarray, f: np.ndarray, weld_tolerance: float) -> tuple[bool, tuple[str, ...]]:
    from .check import CheckOptions, check_mesh

    rep = check_mesh(Mesh("shell", v, f), CheckOptions(weld_tolerance=weld_tolerance))
    return rep.is_closed, tuple(fd.code for fd in rep.findings)


def _simplify(v: np.ndarray, f: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """fast-simplification around the bounding-box centre; unreferenced vertices dropped."""
    import fast_simplification

    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) * 0.5
    pts, tris = fast_simplification.simplify(np.ascontiguousarray(v - centre),
                                             np.ascontiguousarray(f, np.int64),
                                             target_reduction=float(ratio))
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    pts = np.asarray(pts, np.float64)
    bad = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 2] == tris[:, 0])
    tris = tris[~bad]
    used = np.zeros(len(pts), bool)
    used[tris.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    return pts[used] + centre, remap[tris]


def _ratio_for_error(v: np.ndarray, f: np.ndarray, hi: float, limit: float) -> float:
    """Largest ratio in (0, hi] whose simplified shell stays within ``limit`` (bisection).

    fast-simplification has no error-bounded mode (only a target count and
    ``lossless``); the deviation is the symmetric distance between the two
    surfaces over vertices and face centres, measured exactly.
    """
    def deviation(r: float) -> float:
        vs, fs = _simplify(v, f, r)
        if len(fs) == 0:
            return math.inf
        a = np.concatenate([v, v[f].mean(axis=1)])
        b = np.concatenate([vs, vs[fs].mean(axis=1)])
        return max(float(_closest(vs, fs, a)[0].max()), float(_closest(v, f, b)[0].max()))

    if deviation(hi) <= limit:
        return float(hi)
    lo_r, hi_r = 0.0, float(hi)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo_r + hi_r)
        if deviation(mid) <= limit:
            lo_r = mid
        else:
            hi_r = mid
    return lo_r


# --------------------------------------------------------------------------
# clearance


def measure_clearance(shell_vertices: np.ndarray, shell_faces: np.ndarray, points: np.ndarray,
                      *, sign: str = "auto") -> np.ndarray:
    """Signed clearance of ``points`` inside a shell: > 0 inside by that distance, < 0 outside.

    The magnitude is the exact (float64) distance to the nearest shell
    triangle; the sign is the shell's winding number around the point (inside
    where it is >= 1) or, for ``sign="pseudonormal"``, the side of the
    nearest feature's angle-weighted pseudo-normal (exact for closed shells
    without self-intersections). ``auto`` picks ``pseudonormal`` for a closed
    shell without self-intersecting faces and ``winding`` otherwise. See the
    module docstring.

    Parameters
    ----------
    shell_vertices : (n, 3) float
    shell_faces : (m, 3) int
        Counter-clockwise from outside.
    points : (k, 3) float
    sign : "auto", "winding" or "pseudonormal"
    """
    v = np.asarray(shell_vertices, np.float64)
    f = np.asarray(shell_faces, np.int64).reshape(-1, 3)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    require_valid(Mesh("shell", v, f), what="shell")
    if not np.all(np.isfinite(p)):
        raise InputError("points must be finite")
    if sign not in ("auto", "winding", "pseudonormal"):
        raise InputError(f"sign must be 'auto', 'winding' or 'pseudonormal'; got {sign!r}")
    if len(f) == 0:
        raise InputError("the shell has no faces")
    if sign == "auto":
        from .check import _self_intersecting_faces

        closed, _ = _closed(v, f, 0.0)
        sign = "pseudonormal" if closed and len(_self_intersecting_faces(v, f)) == 0 \
            else "winding"
    return _signed_clearance(v, f, p, sign)


def _signed_clearance(v: np.ndarray, f: np.ndarray, p: np.ndarray, sign: str) -> np.ndarray:
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) * 0.5
    vc, pc = v - centre, p - centre
    if sign == "winding":
        d = _closest(vc, f, pc)[0]
        inside = _winding(vc, f, pc) >= 1
    else:
        d, tri, region, q = _closest(vc, f, pc)
        normal = _pseudo_normals(vc, f)[tri, region]
        inside = np.einsum("ij,ij->i", pc - q, normal) < 0
    return np.where(inside, d, -d)


def _pseudo_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m, 7, 3): face normal, vertex a, b, c pseudo-normals, edge ab, bc, ca pseudo-normals.

    Vertex pseudo-normals are angle-weighted sums of the face normals around
    the (exactly welded) vertex; edge pseudo-normals the sum of the faces on
    the edge.
    """
    w = weld(v, f, 0.0)
    wv, wf = w.vertices, w.faces
    a, b, c = wv[wf[:, 0]], wv[wf[:, 1]], wv[wf[:, 2]]
    n = _unit(np.cross(b - a, c - a))
    corners = []
    for p0, p1, p2 in ((a, b, c), (b, c, a), (c, a, b)):
        e1, e2 = p1 - p0, p2 - p0
        corners.append(np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=1),
                                  np.einsum("ij,ij->i", e1, e2)))
    angle = np.stack(corners, axis=1)  # (m, 3)
    vn = np.zeros_like(wv)
    for k in range(3):
        np.add.at(vn, wf[:, k], n * angle[:, k:k + 1])
    topo = edge_topology(wf, len(wv))
    en = np.zeros((len(topo), 3))
    np.add.at(en, topo.halfedge_edge, np.repeat(n, 3, axis=0))
    he = topo.halfedge_edge.reshape(-1, 3)
    return np.stack([n, vn[wf[:, 0]], vn[wf[:, 1]], vn[wf[:, 2]],
                     en[he[:, 0]], en[he[:, 1]], en[he[:, 2]]], axis=1)


def _unit(x: np.ndarray) -> np.ndarray:
    """Rows of ``x`` (n, 3) scaled to unit length; zero rows stay zero."""
    length = np.sqrt(np.einsum("ij,ij->i", x, x))
    out = np.zeros_like(x)
    nz = length > 0
    out[nz] = x[nz] / length[nz, None]
    return out


def _unit_cols(x: np.ndarray) -> np.ndarray:
    """Columns of ``x`` (3, n) scaled to unit length; zero columns stay zero."""
    length = np.sqrt(_dot3(x, x))
    out = np.zeros_like(x)
    nz = length > 0
    out[:, nz] = x[:, nz] / length[nz]
    return out


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot product of two (3, k) arrays."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# --- Morton-ordered trees -------------------------------------------------
#
# Both the triangles and the query points are sorted along a Morton curve;
# node ``k`` of a tree level covers items ``[k * span, (k + 1) * span)``, and
# its children are nodes ``k * branch + [0, branch)`` of the next level. Node
# data is stored attribute-major, ``(15, count)``, so that gathering the nodes
# of many pairs gives contiguous rows.

_LEAF = 4         # triangles per leaf
_BRANCH = 4       # children per triangle node
_BLOCK = 8        # points per bottom block
_PBRANCH = 4      # children per point block
_CHUNK = 1 << 19  # pairs evaluated at once


def _spread(x: np.ndarray) -> np.ndarray:
    x = x.astype(np.uint64) & np.uint64(0x1FFFFF)
    x = (x | (x << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x1249249249249249)
    return x


def _morton_order(x: np.ndarray) -> np.ndarray:
    """Order of the rows of ``x`` (n, 3) along a 63-bit Morton curve (stable, deterministic)."""
    lo, hi = x.min(axis=0), x.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((x - lo) / span * ((1 << 21) - 1)).astype(np.int64), 0, (1 << 21) - 1)
    code = (_spread(q[:, 0]) | (_spread(q[:, 1]) << np.uint64(1))
            | (_spread(q[:, 2]) << np.uint64(2)))
    return np.argsort(code, kind="stable")


def _spans(n: int, leaf: int, branch: int) -> list[int]:
    spans = [leaf]
    while spans[-1] < n:
        spans.append(spans[-1] * branch)
    return spans[::-1]  # root first


class _Triangles:
    """Triangles in Morton order and the bounds of every tree node.

    Node rows: lo (0-2), hi (3-5), box centre (6-8), unit normal (9-11; 0
    where the faces cancel), radius (12: farthest vertex from the centre),
    slab min and max of ``normal . x`` over the vertices (13, 14).
    """

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        tri = v[f]  # (m, 3, 3)
        order = _morton_order(tri.mean(axis=1))
        self.order = order
        tri = tri[order]
        self.m = len(tri)
        self.a = np.ascontiguousarray(tri[:, 0].T)
        self.b = np.ascontiguousarray(tri[:, 1].T)
        self.c = np.ascontiguousarray(tri[:, 2].T)
        corners = (self.a, self.b, self.c)
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).T
        self.normal = _unit_cols(cross)
        self.centroid = (self.a + self.b + self.c) / 3.0
        self.radius = np.sqrt(np.max([_dot3(x - self.centroid, x - self.centroid)
                                      for x in corners], axis=0))
        self.lo = np.minimum(np.minimum(self.a, self.b), self.c)
        self.hi = np.maximum(np.maximum(self.a, self.b), self.c)
        self.spans = _spans(self.m, _LEAF, _BRANCH)
        self.levels = []
        for s in self.spans:
            starts = np.arange(0, self.m, s)
            node = np.arange(self.m) // s
            rows = np.empty((15, len(starts)))
            rows[0:3] = np.minimum.reduceat(self.lo, starts, axis=1)
            rows[3:6] = np.maximum.reduceat(self.hi, starts, axis=1)
            rows[6:9] = (rows[0:3] + rows[3:6]) * 0.5
            cn = rows[6:9][:, node]
            rows[12] = np.sqrt(np.maximum.reduceat(
                np.max([_dot3(x - cn, x - cn) for x in corners], axis=0), starts))
            n = _unit_cols(np.add.reduceat(cross, starts, axis=1))
            rows[9:12] = n
            proj = np.array([_dot3(x, n[:, node]) for x in corners])
            rows[13] = np.minimum.reduceat(proj.min(axis=0), starts)
            rows[14] = np.maximum.reduceat(proj.max(axis=0), starts)
            self.levels.append(rows)
        # every triangle as a node of its own (flat slab)
        rows = np.empty((15, self.m))
        rows[0:3], rows[3:6] = self.lo, self.hi
        rows[6:9] = (self.lo + self.hi) * 0.5
        rows[9:12] = self.normal
        cn = rows[6:9]
        rows[12] = np.sqrt(np.max([_dot3(x - cn, x - cn) for x in corners], axis=0))
        proj = np.array([_dot3(x, self.normal) for x in corners])
        rows[13], rows[14] = proj.min(axis=0), proj.max(axis=0)
        self.own = rows


class _Points:
    """Query points in Morton order and the bounds of every block.

    Block rows: lo (0-2), hi (3-5), box centre (6-8), unit normal of the
    best-fit plane (9-11), radius around the centre (12), thickness along the
    normal (13), largest upper bound of the block's points (14).
    """

    def __init__(self, p: np.ndarray, ub: np.ndarray) -> None:
        order = _morton_order(p)
        self.order = order
        self.p = np.ascontiguousarray(p[order].T)  # (3, n)
        self.ub = np.asarray(ub, np.float64)[order]
        self.n = len(p)
        self.spans = _spans(self.n, _BLOCK, _PBRANCH)
        self.levels = []
        for s in self.spans:
            starts = np.arange(0, self.n, s)
            node = np.arange(self.n) // s
            rows = np.empty((15, len(starts)))
            rows[0:3] = np.minimum.reduceat(self.p, starts, axis=1)
            rows[3:6] = np.maximum.reduceat(self.p, starts, axis=1)
            rows[6:9] = (rows[0:3] + rows[3:6]) * 0.5
            d = self.p - rows[6:9][:, node]
            rows[12] = np.sqrt(np.maximum.reduceat(_dot3(d, d), starts))
            cov = np.empty((len(starts), 3, 3))
            for i in range(3):
                for j in range(i, 3):
                    cov[:, i, j] = cov[:, j, i] = np.add.reduceat(d[i] * d[j], starts)
            nb = np.linalg.eigh(cov)[1][:, :, 0].T
            rows[9:12] = nb
            rows[13] = np.maximum.reduceat(np.abs(_dot3(d, nb[:, node])), starts)
            rows[14] = np.maximum.reduceat(self.ub, starts)
            self.levels.append(rows)

    def unsort(self, values: np.ndarray) -> np.ndarray:
        out = np.empty_like(values)
        out[self.order] = values
        return out


def _block_node_lb2(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Squared lower bound of the distance between any point of a block and any point of a node.

    The larger of the box-box distance and (normal gap)^2 + (tangential
    gap)^2 in the node's frame: the node lies in a slab along its normal and
    in a ball; the block in a disk (radius, thickness along its own normal).
    """
    g0 = np.maximum(np.maximum(T[0] - P[3], P[0] - T[3]), 0.0)
    g1 = np.maximum(np.maximum(T[1] - P[4], P[1] - T[4]), 0.0)
    g2 = np.maximum(np.maximum(T[2] - P[5], P[2] - T[5]), 0.0)
    box2 = g0 * g0 + g1 * g1 + g2 * g2
    n, cb = T[9:12], P[6:9]
    cos = np.abs(_dot3(n, P[9:12]))
    ext = P[12] * np.sqrt(np.maximum(1.0 - cos * cos, 0.0)) + P[13] * cos
    a = _dot3(n, cb)
    sd = np.maximum(np.maximum(T[13] - a - ext, a - ext - T[14]), 0.0)
    q = cb - T[6:9]
    qn = _dot3(n, q)
    td = np.maximum(np.sqrt(np.maximum(_dot3(q, q) - qn * qn, 0.0)) - T[12] - P[12], 0.0)
    return np.maximum(box2, sd * sd + td * td)


def _point_node_lb2(p: np.ndarray, T: np.ndarray) -> np.ndarray:
    """:func:`_block_node_lb2` for single points ``p`` (3, k)."""
    g0 = np.maximum(np.maximum(T[0] - p[0], p[0] - T[3]), 0.0)
    g1 = np.maximum(np.maximum(T[1] - p[1], p[1] - T[4]), 0.0)
    g2 = np.maximum(np.maximum(T[2] - p[2], p[2] - T[5]), 0.0)
    box2 = g0 * g0 + g1 * g1 + g2 * g2
    n = T[9:12]
    a = _dot3(n, p)
    sd = np.maximum(np.maximum(T[13] - a, a - T[14]), 0.0)
    q = p - T[6:9]
    qn = _dot3(n, q)
    td = np.maximum(np.sqrt(np.maximum(_dot3(q, q) - qn * qn, 0.0)) - T[12], 0.0)
    return np.maximum(box2, sd * sd + td * td)


def _block_node_ray(P: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Whether a +z ray from some point of the block's box can meet the node's box."""
    return ((P[0] <= T[3]) & (T[0] <= P[3]) & (P[1] <= T[4]) & (T[1] <= P[4])
            & (P[2] <= T[5]))


def _dual(points: _Points, tris: _Triangles, keep
          ) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """(bottom block, leaf) pairs that ``keep(P, T)`` cannot rule out: a level-synchronous
    dual descent of both trees (aligned at the bottom).

    Also returns, per point level, the blocks that still had a pair there.
    """
    dp, dt = len(points.spans), len(tris.spans)
    steps = max(dp, dt) - 1
    bi = np.zeros(1, np.int64)
    ti = np.zeros(1, np.int64)
    ok = keep(points.levels[0][:, bi], tris.levels[0][:, ti])
    bi, ti = bi[ok], ti[ok]
    touched = {0: np.unique(bi)}
    ip = it = 0
    for s in range(1, steps + 1):
        nip = max(0, dp - 1 - (steps - s))
        nit = max(0, dt - 1 - (steps - s))
        fb = _PBRANCH if nip > ip else 1
        ft = _BRANCH if nit > it else 1
        np_count, nt_count = points.levels[nip].shape[1], tris.levels[nit].shape[1]
        out_b, out_t = [], []
        step = max(1, _CHUNK // (fb * ft))
        for k in range(0, len(bi), step):
            b = bi[k:k + step]
            t = ti[k:k + step]
            if fb > 1:
                b = (b[:, None] * fb + np.arange(fb)).reshape(-1)
                t = np.repeat(t, fb)
            if ft > 1:
                t = (t[:, None] * ft + np.arange(ft)).reshape(-1)
                b = np.repeat(b, ft)
            valid = (b < np_count) & (t < nt_count)
            b, t = b[valid], t[valid]
            ok = keep(points.levels[nip][:, b], tris.levels[nit][:, t])
            out_b.append(b[ok])
            out_t.append(t[ok])
        bi = np.concatenate(out_b) if out_b else np.zeros(0, np.int64)
        ti = np.concatenate(out_t) if out_t else np.zeros(0, np.int64)
        ip, it = nip, nit
        touched[ip] = np.unique(bi)
    return bi, ti, touched


def _point_pairs(points: _Points, tris: _Triangles, bi: np.ndarray, ti: np.ndarray):
    """(point, leaf) pairs of the (bottom block, leaf) pairs, in chunks."""
    pspan = points.spans[-1]
    step = max(1, _CHUNK // pspan)
    for k in range(0, len(bi), step):
        b, t = bi[k:k + step], ti[k:k + step]
        pid = (b[:, None] * pspan + np.arange(pspan)).reshape(-1)
        leaf = np.repeat(t, pspan)
        ok = pid < points.n
        yield pid[ok], leaf[ok]


def _leaf_triangles(tris: _Triangles, pid: np.ndarray, leaf: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    tspan = tris.spans[-1]
    tid = (leaf[:, None] * tspan + np.arange(tspan)).reshape(-1)
    pid = np.repeat(pid, tspan)
    ok = tid < tris.m
    return pid[ok], tid[ok]


def _closest(v: np.ndarray, f: np.ndarray, p: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact nearest point on the triangles ``v[f]`` of each point ``p`` (k, 3).

    Returns distance (k,), triangle index into ``f`` (k,), region (k,: 0
    face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca) and the nearest point (k, 3).
    Every lower bound the search prunes with is valid, so the result is the
    true minimum over all triangles (ties go to the lower Morton rank).
    """
    from scipy.spatial import cKDTree

    k = len(p)
    if k == 0:
        return np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    tris = _Triangles(v, f)
    # upper bound: the exact distance to the triangle with the nearest centroid
    near = cKDTree(tris.centroid.T).query(p, k=1, workers=-1)[1]
    pt = np.ascontiguousarray(p.T)
    ub = np.sqrt(_point_triangle(pt, tris.a[:, near], tris.b[:, near], tris.c[:, near])[0])
    scale = float(np.abs(v).max() + np.abs(p).max()) + 1.0
    pts = _Points(p, ub * (1.0 + 1e-12) + 1e-12 * scale)

    bi, ti, _ = _dual(pts, tris, lambda P, T: _block_node_lb2(P, T) <= P[14] * P[14])
    best_d2 = np.full(k, np.inf)
    best_t = np.zeros(k, np.int64)
    best_r = np.zeros(k, np.int64)
    best_q = np.zeros((3, k))
    tspan, pspan = tris.spans[-1], pts.spans[-1]
    step = max(1, _CHUNK // (tspan * pspan))
    for k0 in range(0, len(bi), step):
        # (block, triangle) pairs, then (point, triangle) pairs
        b = np.repeat(bi[k0:k0 + step], tspan)
        tid = (ti[k0:k0 + step, None] * tspan + np.arange(tspan)).reshape(-1)
        ok = tid < tris.m
        b, tid = b[ok], tid[ok]
        P = pts.levels[-1][:, b]
        ok = _block_node_lb2(P, tris.own[:, tid]) <= P[14] * P[14]
        b, tid = b[ok], tid[ok]
        pid = (b[:, None] * pspan + np.arange(pspan)).reshape(-1)
        tid = np.repeat(tid, pspan)
        ok = pid < k
        pid, tid = pid[ok], tid[ok]
        pp = pts.p[:, pid]
        n = tris.normal[:, tid]
        plane = _dot3(n, pp - tris.a[:, tid])
        q = pp - tris.centroid[:, tid]
        qn = _dot3(n, q)
        td = np.maximum(np.sqrt(np.maximum(_dot3(q, q) - qn * qn, 0.0)) - tris.radius[tid], 0.0)
        ok = plane * plane + td * td <= pts.ub[pid] ** 2
        pid, tid, pp = pid[ok], tid[ok], pp[:, ok]
        d2, region, qpt = _point_triangle(pp, tris.a[:, tid], tris.b[:, tid], tris.c[:, tid])
        order = np.lexsort((tid, d2, pid))
        first = np.ones(len(order), bool)
        first[1:] = pid[order][1:] != pid[order][:-1]
        sel = order[first]
        sel = sel[d2[sel] < best_d2[pid[sel]]]
        i = pid[sel]
        best_d2[i], best_t[i], best_r[i] = d2[sel], tid[sel], region[sel]
        best_q[:, i] = qpt[:, sel]
    if not np.all(np.isfinite(best_d2)):  # pragma: no cover - the bounds are valid
        raise AssertionError("nearest-triangle search lost a point")
    return (pts.unsort(np.sqrt(best_d2)), pts.unsort(tris.order[best_t]), pts.unsort(best_r),
            pts.unsort(best_q.T))


def _point_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared distance, region and nearest point of ``p`` on triangles ``abc``.

    All (3, k). Voronoi regions as in Ericson, Real-Time Collision Detection
    5.1.5; region 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca. A degenerate
    triangle is treated as its three edges.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot3(ab, ap), _dot3(ac, ap)
    bp = p - b
    d3, d4 = _dot3(ab, bp), _dot3(ac, bp)
    cp = p - c
    d5, d6 = _dot3(ab, cp), _dot3(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    region = np.select(
        [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (vc <= 0) & (d1 >= 0) & (d3 <= 0),
         (d6 >= 0) & (d5 <= d6), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
         (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)], [1, 2, 4, 3, 6, 5], 0)
    denom = va + vb + vc
    flat = (region == 0) & ~(denom > 0)
    q = np.empty_like(p)
    for code, corner in ((1, a), (2, b), (3, c)):
        m = region == code
        q[:, m] = corner[:, m]
    for code, s0, e, num, den in ((4, a, ab, d1, d1 - d3), (6, a, ac, d2, d2 - d6),
                                  (5, b, c - b, d4 - d3, (d4 - d3) + (d5 - d6))):
        m = np.flatnonzero(region == code)
        dm = den[m]
        t = np.clip(np.divide(num[m], dm, out=np.zeros(len(m)), where=dm > 0), 0.0, 1.0)
        q[:, m] = s0[:, m] + t * e[:, m]
    m = np.flatnonzero((region == 0) & ~flat)
    inv = 1.0 / denom[m]
    q[:, m] = a[:, m] + (vb[m] * inv) * ab[:, m] + (vc[m] * inv) * ac[:, m]
    if flat.any():
        m = np.flatnonzero(flat)
        best = np.full(len(m), np.inf)
        for code, s0, s1 in ((4, a, b), (5, b, c), (6, c, a)):
            e = s1[:, m] - s0[:, m]
            ee = _dot3(e, e)
            t = np.clip(np.divide(_dot3(p[:, m] - s0[:, m], e), ee, out=np.zeros(len(m)),
                                  where=ee > 0), 0.0, 1.0)
            pt = s0[:, m] + t * e
            dd = _dot3(p[:, m] - pt, p[:, m] - pt)
            better = dd < best
            best[better] = dd[better]
            q[:, m[better]] = pt[:, better]
            region[m[better]] = code
    diff = p - q
    return _dot3(diff, diff), region, q


def _winding(v: np.ndarray, f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Winding number of the triangles around each point ``p`` (k, 3).

    Points in a block whose bounding region touches no triangle share one
    winding number, so one ray per such block is cast (the coarsest such
    block of each point); points in blocks that touch the surface get their
    own ray. See :func:`_ray_winding`.
    """
    k = len(p)
    if k == 0:
        return np.zeros(0, np.int64)
    tris = _Triangles(v, f)
    pts = _Points(p, np.zeros(k))
    scale = float(np.abs(v).max() + np.abs(p).max()) + 1.0
    slack2 = (1e-12 * scale) ** 2
    _, _, touched = _dual(pts, tris, lambda P, T: _block_node_lb2(P, T) <= slack2)
    idx = np.arange(k)
    rep = idx.copy()
    assigned = np.zeros(k, bool)
    for level, span in enumerate(pts.spans):
        block = idx // span
        hit = np.zeros(pts.levels[level].shape[1], bool)
        hit[touched.get(level, np.zeros(0, np.int64))] = True
        free = ~hit[block] & ~assigned
        rep[free] = block[free] * span
        assigned |= free
    need, inverse = np.unique(rep, return_inverse=True)
    w = _ray_winding(tris, pts.p[:, need].T)[inverse.reshape(-1)]
    log.debug("winding: %d points, %d rays", k, len(need))
    return pts.unsort(w)


def _ray_winding(tris: _Triangles, p: np.ndarray) -> np.ndarray:
    """Winding number around each point, counted along a +z ray.

    A face crossed above the point counts +1 if it is counter-clockwise seen
    from +z (its normal points up: the ray leaves through it), -1 otherwise.
    Edge functions are computed per undirected edge with the endpoints in
    lexicographic order of position, and a zero is decided by simulation of
    simplicity (the point moved by (eps, eps^2)), so a ray through a shared
    edge or vertex counts each crossing exactly once, whatever rounding does.
    """
    k = len(p)
    pts = _Points(p, np.zeros(k))
    bi, ti, _ = _dual(pts, tris, _block_node_ray)
    wn = np.zeros(k, np.int64)
    leaf_rows = tris.levels[-1]
    for pid, leaf in _point_pairs(pts, tris, bi, ti):
        pp = pts.p[:, pid]
        T = leaf_rows[:, leaf]
        ok = ((T[0] <= pp[0]) & (pp[0] <= T[3]) & (T[1] <= pp[1]) & (pp[1] <= T[4])
              & (pp[2] <= T[5]))
        pid, tid = _leaf_triangles(tris, pid[ok], leaf[ok])
        pp = pts.p[:, pid]
        lo, hi = tris.lo[:, tid], tris.hi[:, tid]
        ok = ((lo[0] <= pp[0]) & (pp[0] <= hi[0]) & (lo[1] <= pp[1]) & (pp[1] <= hi[1])
              & (pp[2] <= hi[2]))
        pid, tid, pp = pid[ok], tid[ok], pp[:, ok]
        if len(tid) == 0:
            continue
        corners = (tris.a[:, tid], tris.b[:, tid], tris.c[:, tid])
        signs, values = [], []
        for j in range(3):
            s0, s1 = corners[j], corners[(j + 1) % 3]
            swap = (s1[0] < s0[0]) | ((s1[0] == s0[0]) & (
                (s1[1] < s0[1]) | ((s1[1] == s0[1]) & (s1[2] < s0[2]))))
            e0 = np.where(swap, s1, s0)
            e1 = np.where(swap, s0, s1)
            dx, dy = e1[0] - e0[0], e1[1] - e0[1]
            val = dx * (pp[1] - e0[1]) - dy * (pp[0] - e0[0])
            sos = np.where(dy != 0, -np.sign(dy), np.sign(dx))
            flip = np.where(swap, -1.0, 1.0)
            signs.append(np.where(val != 0, np.sign(val), sos) * flip)
            values.append(val * flip)
        s = np.stack(signs)
        hit = np.all(s > 0, axis=0) | np.all(s < 0, axis=0)
        if not hit.any():
            continue
        # height of the crossing; values[j] weighs the corner opposite edge j
        e = np.stack(values)[:, hit]
        tot = e.sum(axis=0)
        za, zb, zc = corners[0][2, hit], corners[1][2, hit], corners[2][2, hit]
        good = tot != 0
        z = np.where(good, (e[1] * za + e[2] * zb + e[0] * zc) / np.where(good, tot, 1.0),
                     np.maximum(np.maximum(za, zb), zc))
        above = z > pp[2, hit]
        contrib = np.where(s[0, hit] > 0, 1, -1) * above
        wn += np.bincount(pid[hit], weights=contrib, minlength=k).astype(np.int64)
    return pts.unsort(wn)
