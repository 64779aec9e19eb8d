"""Outline shells for OdSSAO (DESIGN points 3 and 5) and the proof that they enclose their surface.

:func:`outline_shell` takes the mesh welded by the integrated normals
(:func:`~outlinebake.core.normals.vertex_offsets`), drops the faces that
collapsed to a point or a line in the weld, moves every welded vertex by its
offset (``miter`` or ``paper``), optionally simplifies the shell with
fast-simplification, and *measures* that the source surface is inside:
every source vertex and every face centre. The unsimplified shell is the
reference; a simplified shell must keep every point inside by
``min_clearance`` of what the reference gives it (at most of the extent),
else it is rebuilt from a larger extent (grown by the measured shortfall),
then with half the ratio, and in the end the unsimplified shell is
returned. The :class:`OutlineReport` says which happened and what the
clearance is.

Clearance (:func:`measure_clearance`) is signed: positive inside.

- Inside is where the shell's *winding number* is 1 or more: the count the
  renderer makes (front faces +1, back faces -1). It is counted exactly along
  a +z ray: a crossing counts +1 or -1 by the face's orientation, and a ray
  through an edge or a vertex is decided by simulation of simplicity on edge
  functions computed once per undirected edge (endpoints in lexicographic
  order), so every crossing counts exactly once. Points in a block of the
  point tree whose bounding region touches no face share one ray.
- The distance is the exact float64 point-triangle distance (no sampling) to
  the nearest face that *bounds* the inside: winding 0 in front of it. Where
  the shell crosses itself (deep concavities, slots narrower than twice the
  extent) the sheets inside it are left out, found with one ray per face
  from its centroid; faces that cross other faces are kept whatever their
  front (so near them the clearance is a lower bound). The nearest-face
  search is a level-synchronous dual descent of two trees (triangles and
  points, each in Hilbert-curve order) pruned with slab-and-disk bounds,
  finished with exact distances; every bound is valid, so the minimum is
  exact. A search can be cut off at a bound (each point measured only as far
  as it must be), and ``"min"`` measures only the points that can hold the
  smallest clearance (branch and bound), or, with a tolerance, only those
  that can be that much nearer than the best found so far.
- ``sign="pseudonormal"`` instead takes the side of the nearest feature's
  angle-weighted pseudo-normal (Baerentzen & Aanaes 2005) and the distance to
  the nearest face: the same on a closed shell that does not cross itself,
  wrong near self-intersections (a point nearest to the other wall of a slot
  is still inside), so it is only a cross-check.

pymeshlab's point-to-mesh distance was the first choice: it returns
single-precision distances (about 1e-7 relative: not enough for an exact
test on a cube), its sign comes from the nearest face's normal, and it took
24 s for 2 M points against a 655 k-face sphere shell.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from .mesh import (Mesh, bbox_diagonal, edge_topology, require_valid,
                   signed_volumes, weld)
from .normals import NormalsOptions, OffsetOptions, _bbox, resolve_extent, vertex_offsets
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
#: points the unsimplified shell clears by this x extent count as fully cleared
_FULL_CLEARANCE = 0.8


def _same_as(cls: type, name: str, help: str | None = None) -> Any:
    """An options field with the default, help and unit of ``cls.name`` (one literal)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    meta = f.metadata
    return option(f.default, help or meta["help"], meta["unit"], meta["choices"])


@dataclass(frozen=True)
class OutlineOptions:
    """Options of `outline_shell`.

    The weld and offset fields take their defaults, help and units from
    :class:`~outlinebake.core.normals.NormalsOptions` and
    :class:`~outlinebake.core.normals.OffsetOptions` (one literal each).
    """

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
        0.5, "A simplified shell must keep every source vertex and face centre inside by at "
        "least this (of the extent, or of the unsimplified shell's clearance there where "
        "that is under 0.8 extent); else it is rebuilt with a larger extent or less "
        "simplification.", "extent")
    max_growth: float = option(
        2.0, "Largest extent a simplified shell may grow to before its simplification is "
        "backed off instead.", "extent")
    max_attempts: int = option(
        6, "Simplified shells built and measured at most (growing the extent and halving "
        "the ratio); then the unsimplified shell is returned.", "count")
    clearance_tolerance: float = option(
        0.01, "How far below the reported smallest clearance the true one may be: the "
        "search for it stops once it is known this closely (0: exact, but on shells "
        "that clear everything by nearly the same distance, such as a simplified sphere, "
        "it measures every point against its nearest faces).", "extent")
    check_self_intersections: bool = option(
        True, "Find shell faces that cross other shell faces or fold over (deep concavities, "
        "slots narrower than twice the extent) and leave the sheets inside the shell out "
        "of the clearance; off, the clearance is to the nearest sheet (a lower bound).")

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
        if not (math.isfinite(self.clearance_tolerance) and 0.0 <= self.clearance_tolerance
                <= 0.1):
            raise ConfigError("clearance-tolerance must be in [0, 0.1]; got "
                              f"{self.clearance_tolerance!r}")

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

    Distances are in scene units. ``extent`` is the extent the returned
    shell was built with (larger than ``extent_requested`` where a
    simplified shell had to grow). ``min_clearance`` is the smallest signed
    clearance of a source vertex or face centre (negative: outside) divided
    by ``extent_requested`` (the unit of the ``min_clearance`` option),
    ``min_clearance_abs`` the same in scene units: the exact clearance of the
    point ``min_clearance_point`` names (``{"position": [x, y, z], "vertex":
    i}`` or ``{..., "face": j}``, source indices), and no point's clearance is
    more than ``clearance_tolerance`` x extent below it (with tolerance 0 it is
    the exact minimum); near faces that cross other faces it is a lower bound.
    ``inside_all``: every point has positive clearance. ``closed``:
    ``check_mesh`` finds no error in the shell (``check_codes``: every code it
    reports). ``self_intersections``: shell faces that cross another shell
    face, are folded over (normal against their source face) or lie inside
    the shell (``None`` when the check is off), with the centres of the
    first few in ``self_intersection_locations``. ``clamped_vertices``,
    ``fallback_vertices``: welded vertices whose miter offset was clamped or
    whose normals cancelled; ``degenerate_faces``: source faces without area
    (no normal); ``dropped_faces``: those with a repeated vertex after the
    weld, left out of the shell. ``attempts``: shells built and measured.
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
    """One shell built and measured.

    ``clearance`` is exact where it is finite; ``+inf`` where the point is
    inside and no boundary face is within the bound it was measured to (the
    clearance is then larger than that bound).
    """

    vertices: np.ndarray
    faces: np.ndarray
    extent: float
    ratio: float
    clearance: np.ndarray
    closed: bool
    codes: tuple[str, ...]
    self_hits: np.ndarray | None
    boundary: np.ndarray
    #: the tree of the boundary faces (centred on the source points' centre), kept
    #: for :func:`_measure_min`
    boundary_tris: Any = None
    #: the smallest clearance is measured already (:func:`_prove`)
    measured_min: bool = False

    @property
    def min(self) -> float:
        return float(self.clearance.min()) if self.clearance.size else 0.0


def outline_shell(mesh: Mesh, options: OutlineOptions | None = None) -> tuple[Mesh, OutlineReport]:
    """Build the closed outline shell of ``mesh`` and prove that it encloses the surface.

    Returns the shell (welded vertices, float64, in the mesh's own space) and
    an :class:`OutlineReport`. The input is not modified. Raises
    :class:`~outlinebake.errors.InputError` for NaN coordinates, bad
    indices, an empty mesh or a zero extent.

    The unsimplified shell (offsets at the requested extent) is the
    reference: its clearance ``c0(p)`` at every source vertex and face centre
    ``p`` is what the offsets give (``extent`` on flat parts with miter
    offsets, less at sharp tips and concavities the vertex offsets round off;
    it is reported, never "fixed"). A simplified shell must keep every point
    inside by at least ``required(p) = min_clearance x min(extent, c0(p) /
    0.8)``: ``min_clearance x extent`` wherever the unsimplified shell clears
    the point by 0.8 extent or more (those points are only measured that
    far), and a share of ``c0(p)`` where it does not. A simplified shell that is not closed (where the
    unsimplified one is) fails; one that cuts in is rebuilt from offsets
    grown by ``(required - clearance) / slope`` at the worst point (``slope
    = c0 / extent`` there: clearance gained per unit of extent), while that
    shortfall shrinks and the extent stays within ``max_growth``; then the
    ratio is halved. After ``max_attempts`` simplified shells, or below a
    ratio of 0.01, the unsimplified shell is returned (``simplify_achieved``
    0, and ``messages`` says why). The smallest clearance of the returned
    shell is then measured, to ``clearance_tolerance`` (branch and bound).

    The unsimplified shell is measured only when needed: a simplified shell
    that is closed exactly, crosses itself nowhere and keeps every point
    inside by ``min_clearance x extent`` (the most ``required`` can be) is
    proved so directly (:func:`_prove`: the smallest distance from a source
    point to it, and one winding number per connected piece of the source).
    The tree of the source points is built in a thread of its own while
    fast-simplification runs (see :class:`_Source`).

    Deterministic: fast-simplification is (same input, same output), and so
    is everything here. fast-simplification keeps its state in its module,
    so shells must not be simplified from several threads at once
    (processes are fine).
    """
    options = options or OutlineOptions()
    require_valid(mesh, what="mesh")
    if mesh.n_faces == 0 or mesh.n_vertices == 0:
        raise InputError(f"mesh {mesh.name!r} has no faces; an outline needs a surface")
    from . import _geom_kernels as gk

    v_src = np.ascontiguousarray(mesh.vertices, np.float64)
    f_src = np.ascontiguousarray(mesh.faces, np.int64)
    e_req = resolve_extent(v_src, options.offset_options())
    if not e_req > 0:
        raise InputError(f"mesh {mesh.name!r}: the outline extent is 0 (a point-sized mesh, "
                         "or extent 0); give a positive extent")
    messages: list[str] = []

    # source points: every vertex a face uses, and every face centre
    used = np.zeros(len(v_src), bool)
    used[f_src.reshape(-1)] = True
    used_idx = np.flatnonzero(used)
    centres = np.empty((len(f_src), 3))
    gk.face_centroids(v_src, f_src, centres)  # v_src[f_src].mean(axis=1), bitwise
    points = np.concatenate([v_src[used_idx], centres])
    del centres

    # the tree of the source points is built while the offsets are computed and the
    # shell is simplified (see _Source)
    lo, hi = _bbox(v_src)
    simplifying = options.simplify > 0 or options.max_error is not None
    src = _Source(points, (lo + hi) * 0.5, background=simplifying)

    first = vertex_offsets(v_src, f_src, options.offset_options(e_req),
                           options.normals_options())
    normals = first.normals
    w = normals.welded
    wf = w.faces
    src.set_pieces(lambda: _Pieces(v_src, f_src, wf, len(w.vertices), w.inverse, used_idx,
                                   options.weld_tolerance * bbox_diagonal(v_src)))
    repeated = (wf[:, 0] == wf[:, 1]) | (wf[:, 1] == wf[:, 2]) | (wf[:, 2] == wf[:, 0])
    keep = np.flatnonzero(~repeated)
    if len(keep) == 0:
        raise InputError(f"mesh {mesh.name!r}: every face collapses to a point or a line "
                         "when welded; there is no surface to outline")
    kept = wf if len(keep) == len(wf) else wf[keep]
    ref = np.zeros(len(w.vertices), bool)
    ref[kept.reshape(-1)] = True
    if ref.all():  # the common case: nothing to renumber
        ref_idx = np.arange(len(w.vertices))
        shell_faces, base = np.ascontiguousarray(kept, np.int64), w.vertices
    else:
        ref_idx = np.flatnonzero(ref)
        remap = np.full(len(w.vertices), -1, np.int64)
        remap[ref_idx] = np.arange(len(ref_idx))
        shell_faces = remap[kept]
        base = w.vertices[ref_idx]

    base_centre = sum(_bbox(base)) * 0.5
    # a room (negative enclosed volume) gets an inward shell, judged as one
    # (mesh.signed_volumes, summed in face order in one compiled pass)
    inward = bool(gk.face_area_volume(base, shell_faces, base_centre,
                                      np.empty(len(shell_faces)))[0] < 0)
    offsets_cache: dict[float, Any] = {e_req: first}

    def offsets_at(e: float):
        if e not in offsets_cache:
            offsets_cache[e] = vertex_offsets(v_src, f_src, options.offset_options(e),
                                              normals=normals)
        return offsets_cache[e]

    def build(e: float) -> np.ndarray:
        off = offsets_at(e).welded_offsets
        return base + (off if len(ref_idx) == len(off) else off[ref_idx])

    attempts = 0

    folds = False

    def measure(vs: np.ndarray, fs: np.ndarray, e: float, ratio: float,
                bound: np.ndarray | float, folded: np.ndarray | None = None,
                pre: tuple | None = None) -> _Attempt:
        nonlocal attempts
        attempts += 1
        att = _assess(vs, fs, src, bound, options, folded, folds, inward, pre)
        att.extent, att.ratio = e, ratio
        log.debug("outline %s: attempt %d, extent %.6g, ratio %.3f: %d faces, closed %s, "
                  "min clearance %.6g (bound-limited where inf)", mesh.name, attempts, e, ratio,
                  len(fs), att.closed, att.min)
        return att

    # (1) the unsimplified shell: the reference every simplification is held to
    full_v = build(e_req)
    # faces that turned over (the offsets of a slot narrower than twice the extent
    # cross): the shell overlaps itself there even where no faces cross
    turned = np.empty(len(shell_faces), bool)
    gk.folded_faces(base, base_centre, full_v, sum(_bbox(full_v)) * 0.5,
                    shell_faces, turned)
    folded = np.flatnonzero(turned)
    folds = len(folded) > 0
    # it is measured only when needed: a simplified shell that clears every point by
    # min_clearance x extent meets every requirement the reference could set
    ref: dict[str, Any] = {}

    def reference() -> _Attempt:
        if "full" not in ref:
            full = ref["full"] = measure(full_v, shell_faces, e_req, 0.0,
                                         _FULL_CLEARANCE * e_req, folded)
            c0 = full.clearance  # exact below 0.8 extent, inf above
            ref["required"] = options.min_clearance * np.minimum(
                e_req, np.maximum(c0, 0.0) / _FULL_CLEARANCE)
            ref["slope"] = np.clip(c0 / e_req, 0.1, 1.0)
        return ref["full"]

    # (2) simplification, growing the extent or backing off the ratio
    result = None
    ratio = float(options.simplify)
    faces_before = len(shell_faces)
    if options.max_error is not None:
        src.wait_running()
        ratio = _ratio_for_error(full_v, shell_faces, ratio or _MAX_REDUCTION,
                                 options.max_error * bbox_diagonal(v_src))
        messages.append(f"max-error {options.max_error:g} allows removing {ratio:.3f} of the "
                        "faces")
    simplify_requested = ratio
    if ratio > 0 and _target_faces(faces_before, ratio) < faces_before:
        done = 0
        found = None
        e = e_req
        last = None
        while done < options.max_attempts and ratio >= _MIN_RATIO:
            src.wait_running()
            vs, fs, clean = _simplify(full_v if e == e_req else build(e), shell_faces, ratio)
            done += 1
            att = None
            if len(fs):
                attempts += 1
                att, pre = _prove(vs, fs, src, src.pieces, options, folds, inward,
                                  options.min_clearance * e_req, clean,
                                  options.clearance_tolerance * e_req)
                if att is not None:
                    att.extent, att.ratio = e, ratio
                    log.debug("outline %s: attempt %d, extent %.6g, ratio %.3f: %d faces, "
                              "proved, min clearance %.6g", mesh.name, attempts, e, ratio,
                              len(fs), att.min)
                    found = att
                    break
                reference()
                attempts -= 1  # the same shell, measured in full
                att = measure(vs, fs, e, ratio, ref["required"], pre=pre)
            if att is None or (not att.closed and reference().closed):
                why = f"is not closed ({', '.join(att.codes)})" if att else "is empty"
                messages.append(f"simplified shell (ratio {ratio:.3g}, extent {e:.4g}) {why}; "
                                "halving the ratio")
                ratio, e, last = ratio / 2, e_req, None
                continue
            required, slope = ref["required"], ref["slope"]
            short = required - att.clearance
            worst = int(np.argmax(short))
            if short[worst] <= 0:
                found = att
                break
            grown = e + short[worst] / slope[worst] * _GROWTH_MARGIN
            log.debug("outline %s: point %d short by %.3g (needs %.3g, has %.3g)", mesh.name,
                      worst, short[worst], required[worst], att.clearance[worst])
            if (last is not None and short[worst] >= last) or \
                    grown > options.max_growth * e_req:
                messages.append(f"simplified shell (ratio {ratio:.3g}, extent {e:.4g}) clears "
                                f"a point by {att.clearance[worst] / e_req:.3g} x extent, "
                                f"{required[worst] / e_req:.3g} needed; halving the ratio")
                ratio, e, last = ratio / 2, e_req, None
                continue
            last = short[worst]
            e = grown
        if found is not None:
            result = found
            if result.extent > e_req:
                messages.append(f"extent grown from {e_req:.6g} to {result.extent:.6g} so that "
                                "the simplified shell encloses the surface")
        else:
            messages.append("no simplified shell enclosed the surface within max-attempts; "
                            "returning the unsimplified shell")
    if result is None:
        result = reference()

    # the smallest clearance of the result (branch and bound: only the points that
    # can be within the tolerance of the minimum are measured to the end)
    tol = options.clearance_tolerance * e_req
    c = result.clearance if result.measured_min else _measure_min(result, src, tol)
    i = int(np.argmin(c))
    c_min = float(c[i])
    if c_min <= 0:
        messages.append(f"the shell does not enclose the surface (clearance {c_min / e_req:.3g} "
                        "x extent): paper offsets at sharp corners, thin parts, knife edges or "
                        "open borders?")
    elif c_min < options.min_clearance * e_req:
        messages.append(f"the shell clears the surface by only {c_min / e_req:.3g} x extent "
                        "(sharp tips or concavities that vertex offsets round off)")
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
        messages.append(f"{len(hits)} shell faces cross other shell faces or lie folded inside "
                        "the shell (concavities or slots deeper than the extent?); points "
                        "inside both sheets count twice in the outline")
    used_offsets = offsets_at(result.extent)
    faces_out = len(result.faces)
    report = OutlineReport(
        name=mesh.name, extent=float(result.extent), extent_requested=float(e_req),
        offset=options.offset, faces_in=mesh.n_faces, faces_before_simplify=faces_before,
        faces_out=faces_out, vertices_out=len(result.vertices),
        simplify_requested=float(simplify_requested),
        simplify_achieved=float(1.0 - faces_out / faces_before) if result.ratio > 0 else 0.0,
        attempts=attempts, min_clearance=c_min / e_req, min_clearance_abs=c_min,
        min_clearance_point=where, inside_all=bool(c_min > 0), closed=result.closed,
        check_codes=result.codes,
        self_intersections=None if hits is None else int(len(hits)),
        self_intersection_locations=locs,
        clamped_vertices=int(len(used_offsets.clamped)),
        fallback_vertices=int(len(normals.fallback)),
        degenerate_faces=int(len(normals.degenerate_faces)),
        dropped_faces=int(repeated.sum()), messages=tuple(messages))
    out = Mesh(mesh.name, np.ascontiguousarray(result.vertices, np.float64),
               np.ascontiguousarray(result.faces, np.int64),
               metadata={"outline": {"extent": report.extent, "offset": options.offset}})
    gk.release_scratch()
    return out, report


#: points from which the source tree is built beside fast-simplification
_BACKGROUND_POINTS = 1 << 16


class _Source:
    """The source points (vertices and face centres) around a fixed centre, in a tree.

    With ``background`` (and enough points) the tree is built by one serial kernel
    call in a thread of its own, started here: fast-simplification, which the
    caller runs next, holds Python's lock for its whole run and uses one core, so
    the other one builds the tree meanwhile. ``tree`` waits for it (and so does
    ``pieces``, see :meth:`set_pieces`).
    """

    def __init__(self, points: np.ndarray, centre: np.ndarray, background: bool = False
                 ) -> None:
        self.centre = centre
        self._p: np.ndarray | None = None
        self._tree: _Points | None = None
        self._pieces: _Pieces | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._make_pieces: Any = None
        self._started: threading.Event | None = None
        if not (background and len(points) >= _BACKGROUND_POINTS):
            self._p = points - centre
            self._tree = _Points(self._p)
            return
        started = threading.Event()

        def build() -> None:
            try:
                self._p = points - centre  # NumPy lets go of the lock for this
                self._tree = _Points(self._p, started=started)
                make = self._make_pieces  # set by then, or built when first asked for
                if make is not None:
                    self._pieces = make()
            except BaseException as exc:  # pragma: no cover - re-raised by .tree
                self._error = exc
                started.set()

        self._thread = threading.Thread(target=build, name="outlinebake-source-tree",
                                        daemon=True)
        self._thread.start()
        self._started = started

    def wait_running(self) -> None:
        """Return once the tree's kernel runs (Python's lock is free of it): call
        before something that holds the lock for long (fast-simplification)."""
        if self._started is not None:
            self._started.wait()

    def _join(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
            if self._error is not None:
                raise self._error

    @property
    def p(self) -> np.ndarray:
        """The points minus ``centre`` (n, 3)."""
        self._join()
        assert self._p is not None
        return self._p

    @property
    def tree(self) -> "_Points":
        self._join()
        assert self._tree is not None
        return self._tree

    def set_pieces(self, make: Any) -> None:
        """How to build :attr:`pieces`: the tree's thread does after the tree, if it
        has this by then; else the first :attr:`pieces` does."""
        self._make_pieces = make

    @property
    def pieces(self) -> "_Pieces":
        """The :class:`_Pieces` that ``pieces()`` built (after the tree, in its thread)."""
        self._join()
        if self._pieces is None and self._make_pieces is not None:
            self._pieces = self._make_pieces()
        assert self._pieces is not None
        return self._pieces


class _Pieces:
    """The connected pieces of the source surface, for :func:`_prove`.

    Faces join through shared welded vertices (pieces that only the weld joins
    are bridged by segments shorter than ``sqrt(3)`` weld cells). ``label``:
    the piece of each source point (vertices, then face centres); ``reps``: one
    point per piece; ``margin``: no point of the surface, nor of a bridge, is
    farther than this from a source point (the largest distance from a face
    centre to its corners, or a weld cell's diagonal).
    """

    def __init__(self, v: np.ndarray, f: np.ndarray, wf: np.ndarray, n_welded: int,
                 inverse: np.ndarray, used_idx: np.ndarray, cell: float) -> None:
        from . import _geom_kernels as gk

        roots = np.empty(n_welded, np.int64)
        reach = gk.source_components(np.ascontiguousarray(v, np.float64),
                                     np.ascontiguousarray(f, np.int64),
                                     np.ascontiguousarray(wf, np.int64), n_welded, roots)
        self.label = np.concatenate([roots[inverse[used_idx]], roots[wf[:, 0]]])
        first = np.empty(len(self.label), np.int64)
        self.reps = first[:gk.first_of_each(self.label, n_welded, first)].copy()
        self.margin = max(reach, math.sqrt(3.0) * cell)


def _prove(v: np.ndarray, f: np.ndarray, src: _Source, pieces: _Pieces,
           options: OutlineOptions, folds: bool, inward: bool, clearance: float,
           topology: bool | None = None, tolerance: float = 0.0
           ) -> tuple[_Attempt | None, tuple]:
    """A simplified shell proved to clear every source point by ``min_clearance x
    extent`` without measuring each point: the exact smallest distance ``d`` from a
    point to the shell, then one winding number per piece of the source surface.
    ``clearance``: what every point needs (scene units); ``topology``: what
    :func:`._geom_kernels.closed_clean_topology` said of the faces, if known;
    ``tolerance``: of the smallest distance (``_closest``'s ``"min"``).

    Where ``d`` exceeds the pieces' margin no piece meets the shell (the distance to
    it is 1-Lipschitz), so every point of a piece has the winding number of its
    representative: all are inside, by ``d`` or more. Only for a shell that is
    closed exactly (:func:`_clean_closed`) and crosses and folds nowhere (every face
    bounds the inside); anything else returns ``None`` with what was computed
    (``closed, codes, tree, self-hits``) for :func:`_assess`.
    """
    vc = v - src.centre
    closed = _clean_closed(v, f, options.weld_tolerance, inward, topology)
    codes: tuple[str, ...] = ()
    if not closed:
        closed, codes = _closed(v, f, options.weld_tolerance, inward)
        return None, (closed, codes, None, None)
    tris = _Triangles(vc, f)
    hits = _self_intersections(tris, f) if options.check_self_intersections else None
    pre = (closed, codes, tris, hits)
    if folds or (hits is not None and len(hits)):
        return None, pre
    d = _closest(vc, f, src.p, bound="min", tris=tris, pts=src.tree, distance_only=True,
                 tolerance=tolerance)[0]
    low = float(d.min()) - tolerance  # no point is nearer than this
    scale = float(_abs_max(vc) + _abs_max(src.p)) + 1.0
    need = max(pieces.margin * (1.0 + 1e-9) + 1e-12 * scale, clearance)
    if not low > need:
        return None, pre
    wn = _ray_winding(tris, src.p[pieces.reps])
    if not np.all(wn >= _inside_from(inward)):
        return None, pre
    hits = None if hits is None else np.zeros(0, np.int64)
    return _Attempt(v, f, 0.0, 0.0, d, True, (), hits, np.ones(len(f), bool), tris,
                    measured_min=True), pre


def _assess(v: np.ndarray, f: np.ndarray, src: _Source, bound: np.ndarray | float,
            options: OutlineOptions, folded: np.ndarray | None = None,
            folds: bool = False, inward: bool = False, pre: tuple | None = None) -> _Attempt:
    """Closedness, self-overlaps and clearance (exact up to ``bound``) of one shell.

    ``folded``: faces known to be folded over (normal against their source
    face); ``folds``: the shell may overlap itself without crossing (its
    unsimplified shell had folded faces), so which faces bound the inside is
    always worked out face by face. ``pre``: ``(closed, codes, tree, self-hits)``
    as :func:`_prove` left them (a ``None`` is computed here).
    """
    closed, codes, tris, hits = pre or (None, None, None, None)
    if closed is None:
        closed, codes = _closed(v, f, options.weld_tolerance, inward)
    overlap = None
    vc = v - src.centre
    tris = tris or _Triangles(vc, f)
    if options.check_self_intersections:
        hits = _self_intersections(tris, f) if hits is None else hits
        fold = np.zeros(0, np.int64) if folded is None else folded
        boundary = _boundary_faces(vc, f, hits, closed and not folds and len(fold) == 0,
                                   inward)
        overlap = np.union1d(np.union1d(hits, fold), np.flatnonzero(~boundary))
    else:
        boundary = np.ones(len(f), bool)
    inside = _winding(vc, f, src.p, tris=tris, pts=src.tree) >= _inside_from(inward)
    every = bool(boundary.all())
    fb = f if every else f[boundary]
    tb = tris if every else _Triangles(vc, fb)
    d = _closest(vc, fb, src.p, bound=np.broadcast_to(np.asarray(bound, np.float64),
                                                      (len(src.p),)),
                 tris=tb, pts=src.tree, distance_only=True)[0]
    out = ~inside & ~np.isfinite(d)
    if out.any():  # how far outside: measured to the end
        d[out] = _closest(vc, fb, src.p[out], tris=tb, distance_only=True)[0]
    return _Attempt(v, f, 0.0, 0.0, np.where(inside, d, -d), closed, codes, overlap, boundary,
                    tb)


def _measure_min(att: _Attempt, src: _Source, tolerance: float = 0.0) -> np.ndarray:
    """Clearances of an attempt with the smallest one measured: exact at its point,
    and no point's clearance more than ``tolerance`` below it (others may stay
    bounds)."""
    c = att.clearance
    if not np.all(c > 0):
        return c  # the outside points are exact already, and smallest
    vc = att.vertices - src.centre
    d = _closest(vc, att.faces[att.boundary], src.p, bound="min", tris=att.boundary_tris,
                 pts=src.tree, distance_only=True, tolerance=tolerance)[0]
    return np.where(np.isfinite(d), d, c)


def _centred(v: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo, hi = _bbox(v)
    centre = (lo + hi) * 0.5
    return v - centre, p - centre, centre


def _target_faces(n_faces: int, ratio: float) -> int:
    """Faces fast-simplification aims at for ``ratio`` (its own rounding)."""
    return int((1.0 - ratio) * n_faces)


def _inside_from(inward: bool) -> int:
    """Smallest winding number inside a shell: 1 for an object's, 0 for a room's.

    A room's shell faces inward and bounds an unbounded solid: the winding
    number is -1 inside the small box it draws and 0 everywhere else, which
    is where the room's own surface lies (depth-fail counting adds one for
    such an outline for the same reason).
    """
    return 0 if inward else 1


def _closed(v: np.ndarray, f: np.ndarray, weld_tolerance: float,
            inward: bool = False) -> tuple[bool, tuple[str, ...]]:
    """``check_mesh``'s verdict on a shell: closed (no error), and every code it reports.

    A shell that :func:`_clean_closed` proves clean gets ``(True, ())`` without
    running the rule set; any other shell is checked in full.
    """
    if _clean_closed(v, f, weld_tolerance, inward):
        return True, ()
    from .check import CheckOptions, check_mesh

    rep = check_mesh(Mesh("shell", v, f), CheckOptions(weld_tolerance=weld_tolerance,
                                                       mesh_class="room" if inward
                                                       else "object"))
    return rep.is_closed, tuple(fd.code for fd in rep.findings)


def _clean_closed(v: np.ndarray, f: np.ndarray, weld_tolerance: float,
                  inward: bool = False, topology: bool | None = None) -> bool:
    """Whether ``check_mesh`` (default rules, this weld tolerance, ``mesh_class`` room
    when ``inward``, else object) certainly finds nothing at all in the mesh, and
    the weld merges none of its vertices (so the faces themselves, not only their
    welded twins, form a closed surface).

    A sufficient test in O(faces): :func:`.check.clean_welded_stats` (one closed,
    wound, manifold piece; areas and volume clearly above the thresholds, with
    the class's sign). False means "not proven": the caller runs the rule set.
    ``topology``: the verdict of ``closed_clean_topology`` on ``f``, where the
    caller has it.
    """
    from .check import CheckOptions, clean_welded_stats
    from .normals import _weld_numba

    v = np.asarray(v, np.float64)
    f = np.ascontiguousarray(f, np.int64)
    if len(f) < 4 or f.ndim != 2 or f.shape[1] != 3 or not np.all(np.isfinite(v)):
        return False
    lo, hi = _bbox(v)
    if not weld_tolerance * float(np.linalg.norm(hi - lo)) > 0:
        return False  # no weld grid
    w, lo, hi = _weld_numba(v, f, weld_tolerance)
    if len(w.vertices) != len(v):
        return False  # the weld merges vertices: topology changes
    opts = CheckOptions(weld_tolerance=weld_tolerance, mesh_class="room" if inward else "object")
    return clean_welded_stats(v, f, lo, hi, opts, topology) is not None


def _simplify(v: np.ndarray, f: np.ndarray, ratio: float
              ) -> tuple[np.ndarray, np.ndarray, bool]:
    """fast-simplification around the bounding-box centre; unreferenced vertices dropped.

    The third value: the faces form one closed, consistently wound manifold
    (``closed_clean_topology``; unreferenced vertices do not change it).
    """
    import fast_simplification

    from .repair import _remove_duplicates, _repeated

    lo, hi = _bbox(v)
    centre = (lo + hi) * 0.5
    # fresh, writable, C-ordered copies: its bindings refuse read-only arrays
    pts, tris = fast_simplification.simplify(np.ascontiguousarray(v - centre, np.float64),
                                             np.array(f, np.int64, order="C"),
                                             target_reduction=float(ratio))
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    pts = np.asarray(pts, np.float64)
    tris = np.ascontiguousarray(tris[~_repeated(tris)])
    # a collapse can leave a fin: two faces on the same three vertices, opposite
    # windings (a non-manifold edge); the pair is no surface, so both go. (A closed,
    # connected manifold of more than two faces has no such pair: skip the search.)
    from . import _geom_kernels as gk

    clean = len(tris) > 2 and gk.closed_clean_topology(tris, len(pts))
    if not clean:
        tris = _remove_duplicates(tris, len(pts), cancel_opposite=True)[0]
        clean = len(tris) > 2 and gk.closed_clean_topology(tris, len(pts))
    used = np.zeros(len(pts), bool)
    used[tris.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    return pts[used] + centre, remap[tris], bool(clean)


def _ratio_for_error(v: np.ndarray, f: np.ndarray, hi: float, limit: float) -> float:
    """Largest ratio in (0, hi] whose simplified shell stays within ``limit`` (bisection).

    fast-simplification has no error-bounded mode (only a target count and
    ``lossless``); the deviation is the symmetric distance between the two
    surfaces over vertices and face centres, measured exactly (and only as far
    as ``limit``: beyond it the ratio fails anyway).
    """
    vc, _, centre = _centred(v, v)
    a = np.concatenate([vc, vc[f].mean(axis=1)])

    def within(r: float) -> bool:
        vs, fs, _ = _simplify(v, f, r)
        if len(fs) == 0:
            return False
        vs = vs - centre
        b = np.concatenate([vs, vs[fs].mean(axis=1)])
        bound = np.full(len(a), limit)
        if not np.all(np.isfinite(_closest(vs, fs, a, bound=bound)[0])):
            return False
        return bool(np.all(np.isfinite(_closest(vc, f, b, bound=np.full(len(b), limit))[0])))

    if within(hi):
        return float(hi)
    lo_r, hi_r = 0.0, float(hi)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo_r + hi_r)
        if within(mid):
            lo_r = mid
        else:
            hi_r = mid
    return lo_r


# --------------------------------------------------------------------------
# clearance


def measure_clearance(shell_vertices: np.ndarray, shell_faces: np.ndarray, points: np.ndarray,
                      *, sign: str = "winding", inward: bool | None = None) -> np.ndarray:
    """Signed clearance of ``points`` inside a shell: > 0 inside by that distance, < 0 outside.

    ``sign="winding"`` (the default): inside where the shell's winding number
    around the point is 1 or more, and the distance is the exact (float64)
    distance to the nearest face that *bounds* that inside (winding 0 in
    front of it). Sheets inside the shell (where it crosses itself) do not
    count, nor can they make a point look outside. ``sign="pseudonormal"``:
    the distance to the nearest face and the side of its angle-weighted
    pseudo-normal; the same for a closed shell without self-intersections,
    wrong near them. See the module docstring.

    Parameters
    ----------
    shell_vertices : (n, 3) float
    shell_faces : (m, 3) int
        Counter-clockwise from outside.
    points : (k, 3) float
    sign : "winding" or "pseudonormal"
    inward : bool or None
        The shell faces inward (a room's outline: inside is everywhere but the
        small box it draws). None: decided by the sign of its enclosed volume.
    """
    v = np.asarray(shell_vertices, np.float64)
    f = np.asarray(shell_faces, np.int64).reshape(-1, 3)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    require_valid(Mesh("shell", v, f), what="shell")
    if not np.all(np.isfinite(p)):
        raise InputError("points must be finite")
    if sign not in ("winding", "pseudonormal"):
        raise InputError(f"sign must be 'winding' or 'pseudonormal'; got {sign!r}")
    if len(f) == 0:
        raise InputError("the shell has no faces")
    vc, pc, _ = _centred(v, p)
    if sign == "pseudonormal":
        d, tri, region, q = _closest(vc, f, pc)
        normal = _pseudo_normals(vc, f)[tri, region]
        return np.where(np.einsum("ij,ij->i", pc - q, normal) < 0, d, -d)
    if inward is None:
        inward = bool(signed_volumes(v, f, np.zeros(len(f), np.int64), 1)[0] < 0)
    tris = _Triangles(vc, f)
    inside = _winding(vc, f, pc, tris=tris) >= _inside_from(inward)
    boundary = _boundary_faces(vc, f, _self_intersections(tris, f), inward=inward)
    d = _closest(vc, f[boundary], pc, tris=tris if boundary.all() else None,
                 distance_only=True)[0]
    return np.where(inside, d, -d)


def _boundary_faces(v: np.ndarray, f: np.ndarray, self_hits: np.ndarray | None,
                    simple: bool = False, inward: bool = False) -> np.ndarray:
    """Faces that bound the inside (winding 0 in front, 1 behind), as a mask.

    For an inward shell (a room's) the inside is where the winding number is
    0 and the outside where it is -1: the bounding faces have -1 in front.

    A face that crosses no other face has one winding number in front of it
    all along, found with a ray from its centroid along the axis its normal
    is closest to (the face itself left out; one less if the normal points
    down that axis). Faces that cross others (``self_hits``) are kept
    whatever their front is, and so is every face when ``self_hits`` is None
    (not known): the distance is then to the nearest sheet, a lower bound.
    """
    m = len(f)
    keep = np.ones(m, bool)
    if self_hits is None or m == 0:
        return keep
    if simple and len(self_hits) == 0:
        # closed, outward, crossing nowhere and folded nowhere: every face bounds
        # it (a part nested inside another would count too: a lower bound)
        return keep
    tri = v[f]
    n = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    centroid = tri.mean(axis=1)
    todo = np.ones(m, bool)
    todo[np.asarray(self_hits, np.int64)] = False
    todo &= np.any(n != 0, axis=1)
    axis = np.argmax(np.abs(n), axis=1)
    front = np.zeros(m, np.int64)
    for ax, perm in ((0, [1, 2, 0]), (1, [2, 0, 1]), (2, [0, 1, 2])):
        sel = np.flatnonzero(todo & (axis == ax))
        if len(sel) == 0:
            continue
        tris = _Triangles(v[:, perm], f)  # a cyclic permutation keeps the orientation
        w = _ray_winding(tris, centroid[sel][:, perm], exclude=sel)
        front[sel] = w - (n[sel, ax] < 0)
    keep[todo] = front[todo] == (-1 if inward else 0)
    if not keep.any():
        keep[:] = True  # nothing bounds an inside (an inverted shell): nearest sheet
    log.debug("boundary faces: %d of %d (%d cross others)", int(keep.sum()), m,
              len(self_hits))
    return keep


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


def _abs_max(x: np.ndarray) -> np.float64:
    """``np.abs(x).max()`` without the temporary (the same value: negation is exact)."""
    return max(x.max(), -x.min())


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot product of two (3, k) arrays."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# --- trees over curve-ordered items --------------------------------------
#
# Both the triangles and the query points are sorted along a Hilbert curve;
# node ``k`` of a tree level covers items ``[k * span, (k + 1) * span)``, and
# its children are nodes ``k * branch + [0, branch)`` of the next level. Node
# data is stored attribute-major, ``(15, count)``, so that gathering the nodes
# of many pairs gives contiguous rows (see the class docstrings for the rows).

_LEAF = 8         # triangles per leaf
_BRANCH = 4       # children per triangle node
_BLOCK = 4        # points per bottom block
_PBRANCH = 4      # children per point block
_CHUNK = 1 << 19  # pairs evaluated at once
_MIN_SAMPLE = 1 << 16  # points looked up for the upper bound of a "min" search


def _curve_order(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
    """Order of the rows of ``x`` (n, 3) along a 3-d Hilbert curve (deterministic).

    Skilling's transpose algorithm (AIP Conf. Proc. 707, 2004) on a grid of
    ``2**bits`` cells per side over the bounding box; unlike a Morton curve,
    consecutive cells are always neighbours, so runs of the order are compact
    blocks. Rows in one cell keep their order (as a stable sort would): the key
    sorted is the code with the row index in its low bits, so ``bits`` is what
    the index leaves of 64 (21 at most; 14 for two million rows). Returns the
    order, the sorted codes and the grid ``(lo, span, bits)``.
    """
    from . import _geom_kernels as gk

    x = np.ascontiguousarray(x, np.float64)
    n = len(x)
    lo, span, low, bits = _curve_grid(x)
    code = np.empty(n, np.uint64)
    gk.hilbert_codes(x, lo, span, bits, code)
    key = np.sort((code << np.uint64(low)) | np.arange(n, dtype=np.uint64))
    return ((key & np.uint64((1 << low) - 1)).astype(np.int64), key >> np.uint64(low),
            (lo, span, bits))


def _curve_grid(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The grid of :func:`_curve_order` for the rows of ``x``: its corner and
    size, the bits the row index takes, and the bits per axis of the code."""
    lo, hi = _bbox(x)
    low = max(1, (len(x) - 1).bit_length())
    return lo, np.where(hi > lo, hi - lo, 1.0), low, min(21, (64 - low) // 3)


def _spans(n: int, leaf: int, branch: int) -> list[int]:
    spans = [leaf]
    while spans[-1] < n:
        spans.append(spans[-1] * branch)
    return spans[::-1]  # root first


class _Triangles:
    """Triangles in curve order and the bounds of every tree node.

    Node rows: box centre (0-2), unit normal (3-5; 0 where the faces cancel),
    radius around the centre (6), slab min and max of ``normal . x`` (7, 8),
    lo (9-11), hi (12-14). Leaves are bounded exactly by their vertices, the
    nodes above by their children (a little looser).
    """

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        from . import _geom_kernels as gk

        v = np.ascontiguousarray(v, np.float64)
        f = np.ascontiguousarray(f, np.int64).reshape(-1, 3)
        centroids = np.empty((len(f), 3))
        gk.face_centroids(v, f, centroids)  # v[f].mean(axis=1), bitwise
        order, self.codes, self.grid = _curve_order(centroids)
        self.order = order
        self.m = m = len(f)

        self.a, self.b, self.c, self.normal, self.centroid, self.lo, self.hi = (
            np.empty((3, m)) for _ in range(7))
        self.radius = np.empty(m)
        # every triangle as a node of its own: rows 0-8 (the disk/slab bound; its box
        # is lo, hi)
        self.own = np.empty((9, m))
        self.spans = _spans(self.m, _LEAF, _BRANCH)
        # the leaves from their triangles (v[f][order]), exactly
        s = self.spans[-1]
        rows = np.empty((15, -(-m // s)))
        nsum = np.empty((3, rows.shape[1]))
        gk.triangle_rows(v, f, order, self.a, self.b, self.c, self.normal, self.centroid,
                         self.radius, self.lo, self.hi, self.own, s, rows, nsum)
        levels = [rows]
        # the nodes above from their children: a child lies in its slab and its ball,
        # so along the parent's normal it spans n . c_child +- (half-slab cos + r sin)
        for _ in self.spans[:-1]:
            child = levels[-1]
            starts = np.arange(0, child.shape[1], _BRANCH)
            node = np.arange(child.shape[1]) // _BRANCH
            rows = np.empty((15, len(starts)))
            rows[9:12] = np.minimum.reduceat(child[9:12], starts, axis=1)
            rows[12:15] = np.maximum.reduceat(child[12:15], starts, axis=1)
            rows[0:3] = (rows[9:12] + rows[12:15]) * 0.5
            d = child[0:3] - rows[0:3][:, node]
            rows[6] = np.maximum.reduceat(np.sqrt(_dot3(d, d)) + child[6], starts)
            nsum = np.add.reduceat(nsum, starts, axis=1)
            n = _unit_cols(nsum)
            rows[3:6] = n
            nn = n[:, node]
            cos = np.abs(_dot3(nn, child[3:6]))
            a = _dot3(child[3:6], child[0:3])
            half = np.maximum(child[8] - a, a - child[7])
            ext = half * cos + child[6] * np.sqrt(np.maximum(1.0 - cos * cos, 0.0))
            proj = _dot3(nn, child[0:3])
            rows[7] = np.minimum.reduceat(proj - ext, starts)
            rows[8] = np.maximum.reduceat(proj + ext, starts)
            levels.append(rows)
        self.levels = levels[::-1]


class _Points:
    """Query points in curve order and the bounds of every block.

    Block rows: centroid (0-2), unit normal of the best-fit plane (3-5),
    radius around the centroid (6), thickness along the normal (7), largest
    upper bound of the block's points (8), lo (9-11), hi (12-14). Rows 0-8
    are all the disk/slab bound needs.
    """

    def __init__(self, p: np.ndarray, started: threading.Event | None = None) -> None:
        from . import _geom_kernels as gk

        self.ub = np.zeros(len(p))
        self.n = len(p)
        self.spans = _spans(self.n, _BLOCK, _PBRANCH)
        self.levels = []
        if started is not None:
            self._one_call(np.ascontiguousarray(p, np.float64), started)
            return
        order = _curve_order(p)[0]
        self.order = order
        self.p = np.ascontiguousarray(p[order].T)  # (3, n)
        # the two finest levels from their points, the coarser ones from their
        # children (looser bounds, a fraction of the work)
        mom = None
        for level, s in enumerate(self.spans[::-1]):
            count = -(-self.n // s)
            rows = np.empty((15, count))
            child_mom, mom = mom, np.empty((10, count))
            if level < 2:
                gk.point_blocks_moments(self.p, s, rows, mom)
            else:
                gk.point_blocks_up(self.levels[-1], child_mom, rows, mom, _PBRANCH)
            rows[8] = 0.0
            self.levels.append(rows)
        self.levels.reverse()

    def _one_call(self, p: np.ndarray, started: threading.Event) -> None:
        """The same tree by :func:`._geom_kernels.point_tree` (one call, serial)."""
        from . import _geom_kernels as gk

        n = self.n
        lo, span, low, bits = _curve_grid(p)
        spans = np.asarray(self.spans[::-1], np.int64)  # finest first
        sizes = -(-n // spans)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.order = np.empty(n, np.int64)
        self.p = np.empty((3, n))
        rows = np.empty(15 * int(offsets[-1]))
        mom = np.empty(10 * int(offsets[-1]))
        started.set()
        gk.point_tree(p, lo, span, bits, low, spans, 2, self.order, self.p, rows, mom, offsets)
        self.levels = [rows[15 * offsets[L]:15 * offsets[L + 1]].reshape(15, -1)
                       for L in range(len(spans))][::-1]

    def set_bound(self, ub: np.ndarray | float) -> None:
        """Per-point upper bounds (in the caller's order), or one for all; blocks get
        their largest."""
        if np.ndim(ub) == 0:
            self.ub = np.full(self.n, float(ub))
            for rows in self.levels:
                rows[8] = float(ub)
            return
        self.ub = np.asarray(ub, np.float64)[self.order]
        for s, rows in zip(self.spans, self.levels):
            rows[8] = np.maximum.reduceat(self.ub, np.arange(0, self.n, s))

    def unsort(self, values: np.ndarray) -> np.ndarray:
        out = np.empty_like(values)
        out[self.order] = values
        return out


def _dual(points: _Points, tris: _Triangles, mode: int, skip: int = 0, slack2: float = 0.0,
          touched: bool = True) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """(block, leaf) pairs that the keep test ``mode`` cannot rule out: a
    level-synchronous dual descent of both trees, aligned at the bottom (the point
    tree's bottom less ``skip`` levels).

    ``mode`` (see :mod:`._geom_kernels`): ``MODE_BOUND`` keeps pairs whose lower
    bound is within the block's upper bound (``_geom_kernels._lb2 <= P[8]^2``),
    ``MODE_SLACK`` those within ``slack2``, ``MODE_RAY`` those a +z ray can join
    (``_geom_kernels._ray``). Also returns, per point level, the blocks that still
    had a pair there (with ``touched`` False: an empty dict).
    """
    from . import _geom_kernels as gk

    dp, dt = max(1, len(points.spans) - skip), len(tris.spans)
    steps = max(dp, dt) - 1

    def expand(P, T, b, t, fb, ft):
        return _expand_pairs(b, t, fb * ft, lambda b, t, ob, ot: gk.dual_expand(
            P, T, b, t, fb, ft, mode, float(slack2), ob, ot))

    zero = np.zeros(1, np.int64)
    bi, ti = expand(points.levels[0], tris.levels[0], zero, zero, 1, 1)

    def blocks(level: int, b: np.ndarray) -> np.ndarray:
        """``np.unique(b)`` for block indices of a point level, without a sort."""
        seen = np.zeros(points.levels[level].shape[1], bool)
        seen[b] = True
        return np.flatnonzero(seen)

    hit = {0: blocks(0, bi)} if touched else {}
    ip = it = 0
    for s in range(1, steps + 1):
        nip = max(0, dp - 1 - (steps - s))
        nit = max(0, dt - 1 - (steps - s))
        fb = _PBRANCH if nip > ip else 1
        ft = _BRANCH if nit > it else 1
        bi, ti = expand(points.levels[nip], tris.levels[nit], bi, ti, fb, ft)
        ip, it = nip, nit
        if touched:
            hit[ip] = blocks(ip, bi)
    return bi, ti, hit


def _expand_pairs(a: np.ndarray, b: np.ndarray, fan: int, expand: Any
                  ) -> tuple[np.ndarray, np.ndarray]:
    """One step of a tree descent: ``expand(a, b, out_a, out_b)`` (a kernel that
    writes the kept child pairs of the pairs ``a, b``, at most ``fan`` each, and
    returns how many) chunk by chunk, straight into one array per side (reserved
    for the worst case: only the pages written are ever touched)."""
    out_a = np.empty(len(a) * fan, np.int64)
    out_b = np.empty(len(a) * fan, np.int64)
    step = max(1, _CHUNK // fan)
    n = 0
    for k in range(0, len(a), step):
        n += expand(a[k:k + step], b[k:k + step], out_a[n:], out_b[n:])
    return out_a[:n], out_b[:n]


def _closest(v: np.ndarray, f: np.ndarray, p: np.ndarray, bound: Any = None, *,
             tris: "_Triangles | None" = None, pts: "_Points | None" = None,
             distance_only: bool = False, tolerance: float = 0.0
             ) -> tuple[np.ndarray, Any, Any, Any]:
    """Exact nearest point on the triangles ``v[f]`` of each point ``p`` (k, 3).

    Returns distance (k,), triangle index into ``f`` (k,), region (k,: 0
    face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca) and the nearest point (k, 3).
    Every lower bound the search prunes with is valid, so the result is the
    true minimum over all triangles (ties go to the lower curve rank).

    ``bound``: None measures every point; an array (k,) measures each point
    only as far as its bound (distance ``inf``, triangle -1 where nothing is
    that near); ``"min"`` measures only the points that can be nearest of all
    (the others get ``inf``), so the smallest distance is exact. ``tris`` and
    ``pts``: the trees of ``v[f]`` and ``p``, when the caller has them.
    ``distance_only``: only the distances are returned (the rest ``None``).

    ``tolerance`` (with ``"min"``): the smallest distance is only found this
    closely. The upper bound ``U`` (a sample point's distance to the triangles
    next to it along the curve) less ``tolerance`` is the bound every point is
    measured to; where no point is that near, the smallest distance is known to
    lie in ``[U - tolerance, U]`` and only the sample point's own exact distance
    (at most ``U``) is returned, so the smallest value returned is exact at its
    point and at most ``tolerance`` above the true minimum.
    """
    from scipy.spatial import cKDTree

    k = len(p)
    if k == 0 or len(f) == 0:
        return (np.full(k, np.inf), np.full(k, -1, np.int64), np.zeros(k, np.int64),
                np.zeros((k, 3)))
    from . import _geom_kernels as gk

    tris = tris or _Triangles(v, f)
    if pts is None and k > 1:
        # the point tree's block bounds assume distinct points: measure each position
        # once and give its result to every copy
        pu, inv = np.unique(p, axis=0, return_inverse=True)
        if len(pu) < k:
            return _closest_unique(v, f, p, pu, inv.reshape(-1), bound, tris,
                                   distance_only, tolerance)
    pts = pts or _Points(p)
    if bound is None or isinstance(bound, str):
        # upper bound: the exact distance to the triangle with the nearest centroid;
        # for "min" any point's will do, so only an even sample of the points (in
        # curve order) is measured, to the triangles next to it along the curve
        if bound is None:
            q = p
            near = cKDTree(tris.centroid.T).query(q, k=1, workers=-1)[1]
        else:
            step = max(1, k // _MIN_SAMPLE)
            q = np.ascontiguousarray(pts.p[:, ::step].T)
            lo, span, bits = tris.grid
            code = np.empty(len(q), np.uint64)
            gk.hilbert_codes(q, lo, span, bits, code)
            at = np.searchsorted(tris.codes, code)
            near = np.clip(at[:, None] + np.arange(-2, 2), 0, tris.m - 1).reshape(-1)
            q = np.repeat(q, 4, axis=0)
        pt = np.ascontiguousarray(q.T)
        d2 = np.empty(len(q))
        gk.point_triangle_many(pt, np.ascontiguousarray(tris.a[:, near]),
                               np.ascontiguousarray(tris.b[:, near]),
                               np.ascontiguousarray(tris.c[:, near]), d2,
                               np.empty(len(q), np.int64), np.empty((3, len(q))))
        ub = np.sqrt(d2)
        if bound == "min":
            witness = int(np.argmin(ub))
            top = float(ub[witness])
            witness = witness // 4 * step  # its index in curve order
            ub = max(top - tolerance, 0.0) if tolerance > 0 else top  # one for all
    else:
        ub = np.asarray(bound, np.float64).reshape(-1)
    scale = float(_abs_max(v) + _abs_max(p)) + 1.0
    pts.set_bound(ub * (1.0 + 1e-12) + 1e-12 * scale)
    # blocks of _BLOCK * _PBRANCH points against leaves, then blocks of _BLOCK
    # points against triangles, then points against triangles
    skip = 1 if len(pts.spans) > 1 else 0
    bi, ti, _ = _dual(pts, tris, gk.MODE_BOUND, skip, touched=False)
    best_d2 = np.full(k, np.inf)
    best_t = np.zeros(k, np.int64)
    best_r = np.zeros(k, np.int64)
    best_q = np.zeros((3, k))
    tspan, pspan = tris.spans[-1], pts.spans[-1]
    fan = _PBRANCH if skip else 1
    gk.closest_leaves(bi, ti, pts.levels[-1 - skip], pts.levels[-1], tris.own, tris.a, tris.b,
                      tris.c, tris.normal, tris.centroid, tris.radius, pts.p, pts.ub, tspan,
                      pspan, fan, bool(skip), best_d2, best_t, best_r, best_q)
    found = best_d2 <= pts.ub ** 2
    if bound is None and not found.all():
        # the pruned search missed a point it had an upper bound for (seen with blocks
        # of coplanar points on real assets): measure those against every triangle
        lost = np.flatnonzero(~found)
        log.debug("nearest-triangle search: %d of %d points measured by brute force",
                  len(lost), k)
        _brute_closest(tris, pts.p, lost, best_d2, best_t, best_r, best_q)
        found[lost] = True
    d = np.where(found, np.sqrt(best_d2), np.inf)
    if isinstance(bound, str) and tolerance > 0 and not found.any():
        # nothing within U - tolerance: the sample point's own exact distance (<= U)
        # stands for the minimum
        wp = np.ascontiguousarray(pts.p[:, witness:witness + 1].T)
        dw, tw, rw, qw = _closest(v, f, wp, bound=np.array([top * (1.0 + 1e-12)
                                                            + 1e-12 * scale]), tris=tris)
        if not np.isfinite(dw[0]):  # pragma: no cover - U is a distance to a triangle
            raise AssertionError("nearest-triangle search lost the sample point")
        d[witness] = dw[0]
        if distance_only:
            return pts.unsort(d), None, None, None
        tri = np.full(k, -1, np.int64)
        tri[witness] = tw[0]
        best_r[witness] = rw[0]
        best_q[:, witness] = qw[0]
        return pts.unsort(d), pts.unsort(tri), pts.unsort(best_r), pts.unsort(best_q.T)
    if distance_only:
        return pts.unsort(d), None, None, None
    tri = np.where(found, tris.order[best_t], -1)
    return pts.unsort(d), pts.unsort(tri), pts.unsort(best_r), pts.unsort(best_q.T)


def _brute_closest(tris: _Triangles, p: np.ndarray, rows: np.ndarray, best_d2: np.ndarray,
                   best_t: np.ndarray, best_r: np.ndarray, best_q: np.ndarray) -> None:
    """Exact nearest triangle of the points ``p[:, rows]`` (curve order) against every
    triangle of ``tris``, written into the ``best_*`` arrays (ties: the lower rank)."""
    from . import _geom_kernels as gk

    m = tris.m
    d2 = np.empty(m)
    region = np.empty(m, np.int64)
    q = np.empty((3, m))
    for i in rows.tolist():
        pt = np.ascontiguousarray(np.repeat(p[:, i:i + 1], m, axis=1))
        gk.point_triangle_many(pt, tris.a, tris.b, tris.c, d2, region, q)
        j = int(np.argmin(d2))
        best_d2[i], best_t[i], best_r[i] = d2[j], j, region[j]
        best_q[:, i] = q[:, j]


def _closest_unique(v, f, p, pu, inv, bound, tris, distance_only, tolerance):
    """:func:`_closest` of points with repeats: each distinct point ``pu`` once
    (``p = pu[inv]``); a per-point ``bound`` is measured to the largest of its
    copies' bounds and cut back to each copy's own."""
    own = None
    b = bound
    if bound is not None and not isinstance(bound, str):
        own = np.asarray(bound, np.float64).reshape(-1)
        b = np.full(len(pu), -np.inf)
        np.maximum.at(b, inv, own)
    d, t, r, q = _closest(v, f, pu, b, tris=tris, distance_only=distance_only,
                          tolerance=tolerance)
    d = d[inv]
    far = None
    if own is not None:
        far = d > own
        d = np.where(far, np.inf, d)
    if distance_only:
        return d, None, None, None
    t, r, q = t[inv], r[inv], q[inv]
    if far is not None:
        t = np.where(far, -1, t)
    return d, t, r, q


def _self_intersections(tris: _Triangles, f: np.ndarray) -> np.ndarray:
    """Faces that cross another face, ascending indices into ``f`` (the triangles of
    ``tris``): pymeshlab's face-face test (``check._self_intersecting_faces``) in
    float64 over the tree's self-join (see :mod:`._geom_kernels`).

    Faces sharing an edge (or all three vertices) do not cross; faces sharing
    one vertex cross where one face's edge opposite it, moved halfway towards
    it, pierces the other face's interior; other faces cross where they still
    meet when either is moved a little (touching and coplanar faces do not
    cross). pymeshlab's shared-vertex test has an absolute epsilon that hides
    such crossings on small models (a few cm across); this one does not
    depend on the scale. Deterministic (the set does not depend on the order
    pairs are visited in).
    """
    from . import _geom_kernels as gk

    m = tris.m
    if m < 2:
        return np.zeros(0, np.int64)
    fv = np.ascontiguousarray(np.asarray(f, np.int64)[tris.order])
    ai = bi = np.zeros(1, np.int64)
    for level in tris.levels[1:]:
        ai, bi = _expand_pairs(ai, bi, _BRANCH * _BRANCH, lambda a, b, oa, ob, T=level:
                               gk.self_expand(T, a, b, _BRANCH, oa, ob))
    hit = np.zeros(m, bool)
    gk.self_hits_leaves(ai, bi, tris.levels[-1], tris.lo, tris.hi, tris.a, tris.b, tris.c,
                        fv, tris.spans[-1], hit)
    out = np.zeros(m, bool)
    out[tris.order] = hit
    return np.flatnonzero(out)


def _winding(v: np.ndarray, f: np.ndarray, p: np.ndarray, *, tris: "_Triangles | None" = None,
             pts: "_Points | None" = None) -> np.ndarray:
    """Winding number of the triangles around each point ``p`` (k, 3).

    Points in a block whose bounding region touches no triangle share one
    winding number, so one ray per such block is cast (the coarsest such
    block of each point); points in blocks that touch the surface get their
    own ray. See :func:`_ray_winding`.
    """
    k = len(p)
    if k == 0 or len(f) == 0:
        return np.zeros(k, np.int64)
    tris = tris or _Triangles(v, f)
    pts = pts or _Points(p)
    scale = float(_abs_max(v) + _abs_max(p)) + 1.0
    slack2 = (1e-12 * scale) ** 2
    from . import _geom_kernels as gk

    _, _, touched = _dual(pts, tris, gk.MODE_SLACK, slack2=slack2)
    sizes = [pts.levels[level].shape[1] for level in range(len(pts.spans))]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    hit = np.zeros(int(sum(sizes)), bool)
    for level in range(len(pts.spans)):
        hit[offsets[level] + touched.get(level, np.zeros(0, np.int64))] = True
    need = np.empty(k, np.int64)
    inverse = np.empty(k, np.int64)
    n_rays = gk.winding_reps(k, np.asarray(pts.spans, np.int64), hit, offsets, need, inverse)
    need = need[:n_rays]
    w = _ray_winding(tris, pts.p[:, need].T)[inverse]
    log.debug("winding: %d points, %d rays", k, len(need))
    return pts.unsort(w)


def _ray_winding(tris: _Triangles, p: np.ndarray, exclude: np.ndarray | None = None
                 ) -> np.ndarray:
    """Winding number around each point, counted along a +z ray.

    A face crossed above the point counts +1 if it is counter-clockwise seen
    from +z (its normal points up: the ray leaves through it), -1 otherwise.
    Edge functions are computed per undirected edge with the endpoints in
    lexicographic order of position, and a zero is decided by simulation of
    simplicity (the point moved by (eps, eps^2)), so a ray through a shared
    edge or vertex counts each crossing exactly once, whatever rounding does.
    ``exclude`` gives, per point, a face (index into the faces ``tris`` was
    built from) that is not counted.
    """
    from . import _geom_kernels as gk

    k = len(p)
    pts = _Points(p)
    bi, ti, _ = _dual(pts, tris, gk.MODE_RAY, touched=False)
    wn = np.zeros(k, np.int64)
    ex = np.zeros(1, np.int64) if exclude is None else np.asarray(exclude, np.int64)
    gk.ray_winding_pairs(bi, ti, tris.levels[-1], tris.lo, tris.hi, tris.a, tris.b, tris.c,
                         tris.order, pts.p, pts.order, ex, exclude is not None,
                         pts.spans[-1], tris.spans[-1], wn)
    return pts.unsort(wn)
