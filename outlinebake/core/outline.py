"""Outline shells for OdSSAO (the paper's outline: an offset surface that encloses
the mesh).

:func:`outline_shell` takes the mesh welded by the integrated normals
(:func:`~outlinebake.core.normals.vertex_offsets`), drops the faces that
collapsed to a point or a line in the weld, moves every welded vertex by its
offset (``miter`` or ``paper``), optionally simplifies the shell with
fast-simplification, and *measures* that the source surface is inside:
every source vertex and every face centre (:mod:`outlinebake.core.clearance`).
The unsimplified shell is the reference; a simplified shell must keep every
point inside by ``min_clearance`` of what the reference gives it (at most of
the extent), else it is rebuilt from a larger extent (grown by the measured
shortfall), then with half the ratio, and in the end the unsimplified shell
is returned. The :class:`OutlineReport` says which happened and what the
clearance is.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, InputError
from .clearance import Attempt, Pieces, Source, assess, measure_min, prove
from .mesh import (
    Mesh,
    bbox_diagonal,
    column_bounds,
    drop_unused,
    remove_duplicate_faces,
    repeated_index,
    require_valid,
)
from .normals import NormalsOptions, OffsetOptions, resolve_extent, vertex_offsets
from .options import option
from .spatial import centred, closest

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
        0.0,
        "Fraction of the shell's faces to remove with fast-simplification (0: none, "
        "0.5: half); with max-error set, the largest fraction it searches.",
        "fraction",
    )
    max_error: float | None = option(
        None,
        "Instead of a fixed ratio, remove as many faces as keeps the simplified shell "
        "within this distance of the unsimplified one (symmetric, over vertices and face "
        "centres; found by bisection).",
        "bbox diagonal",
    )
    min_clearance: float = option(
        0.5,
        "A simplified shell must keep every source vertex and face centre inside by at "
        "least this (of the extent, or of the unsimplified shell's clearance there where "
        "that is under 0.8 extent); else it is rebuilt with a larger extent or less "
        "simplification.",
        "extent",
    )
    max_growth: float = option(
        2.0,
        "Largest extent a simplified shell may grow to before its simplification is "
        "backed off instead.",
        "extent",
    )
    max_attempts: int = option(
        6,
        "Simplified shells built and measured at most (growing the extent and halving "
        "the ratio); then the unsimplified shell is returned.",
        "count",
    )
    clearance_tolerance: float = option(
        0.01,
        "How far below the reported smallest clearance the true one may be: the "
        "search for it stops once it is known this closely (0: exact, but on shells "
        "that clear everything by nearly the same distance, such as a simplified sphere, "
        "it measures every point against its nearest faces).",
        "extent",
    )
    merge_coplanar: bool = option(
        True,
        "Merge the coplanar faces of a shell, slabs or repaired shell once it is built "
        "(fast-simplification's "
        "lossless collapses, taken only where the result is shown to be the same surface): "
        "the same solid with fewer faces for the count pass to draw.",
    )
    check_self_intersections: bool = option(
        True,
        "Find shell faces that cross other shell faces or fold over (deep concavities, "
        "slots narrower than twice the extent) and leave the sheets inside the shell out "
        "of the clearance; off, the clearance is to the nearest sheet (a lower bound).",
    )

    def __post_init__(self) -> None:
        if not 0.0 <= self.simplify < 1.0:
            raise ConfigError(f"simplify must be in [0, 1); got {self.simplify!r}")
        if self.max_error is not None and not (
            math.isfinite(self.max_error) and self.max_error >= 0
        ):
            raise ConfigError(f"max-error must be a non-negative distance; got {self.max_error!r}")
        if not (math.isfinite(self.min_clearance) and 0.0 <= self.min_clearance < 1.0):
            raise ConfigError(f"min-clearance must be in [0, 1); got {self.min_clearance!r}")
        if not (math.isfinite(self.max_growth) and self.max_growth >= 1.0):
            raise ConfigError(f"max-growth must be at least 1; got {self.max_growth!r}")
        if self.max_attempts < 1:
            raise ConfigError(f"max-attempts must be at least 1; got {self.max_attempts!r}")
        if not (math.isfinite(self.clearance_tolerance) and 0.0 <= self.clearance_tolerance <= 0.1):
            raise ConfigError(
                f"clearance-tolerance must be in [0, 0.1]; got {self.clearance_tolerance!r}"
            )

    def normals_options(self) -> NormalsOptions:
        """The :class:`NormalsOptions` these options imply."""
        return NormalsOptions(weld_tolerance=self.weld_tolerance, dedup_angle=self.dedup_angle)

    def offset_options(self, extent: float | None = None) -> OffsetOptions:
        """The :class:`OffsetOptions` these options imply (``extent`` overrides the field)."""
        return OffsetOptions(
            extent=self.extent if extent is None else float(extent),
            extent_rel=self.extent_rel,
            offset=self.offset,
            miter_limit=self.miter_limit,
        )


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
    far), and a share of ``c0(p)`` where it does not. A simplified shell that is
    not closed (where the unsimplified one is) fails; one that cuts in is rebuilt from offsets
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
    proved so directly (:func:`~.clearance.prove`: the smallest distance from a source
    point to it, and one winding number per connected piece of the source).
    The tree of the source points is built in a thread of its own while
    fast-simplification runs (see :class:`~.clearance.Source`).

    Deterministic: fast-simplification is (same input, same output), and so
    is everything here. fast-simplification keeps its state in its module,
    so shells must not be simplified from several threads at once
    (processes are fine).
    """
    from .kernels.parallel import release_scratch

    search = _ShellSearch(mesh, options or OutlineOptions())
    result = search.simplified() or search.reference()
    out = search.finish(result)
    release_scratch()
    return out


class _ShellSearch:
    """The state of one :func:`outline_shell` call: the source points, the welded
    shell faces and offsets, the reference (unsimplified) shell once measured, and
    the shells built and measured so far (``attempts``)."""

    def __init__(self, mesh: Mesh, options: OutlineOptions) -> None:
        require_valid(mesh, what="mesh")
        if mesh.n_faces == 0 or mesh.n_vertices == 0:
            raise InputError(f"mesh {mesh.name!r} has no faces; an outline needs a surface")
        self.mesh, self.options = mesh, options
        self.v_src = np.ascontiguousarray(mesh.vertices, np.float64)
        self.f_src = np.ascontiguousarray(mesh.faces, np.int64)
        self.e_req = resolve_extent(self.v_src, options.offset_options())
        if not self.e_req > 0:
            raise InputError(
                f"mesh {mesh.name!r}: the outline extent is 0 (a point-sized "
                "mesh, or extent 0); give a positive extent"
            )
        self.messages: list[str] = []
        self.attempts = 0
        self.simplify_requested = float(options.simplify)
        self._source_points()
        self._shell_faces()
        self._reference_offsets()
        self._reference: Attempt | None = None
        self.required: np.ndarray = np.zeros(0)
        self.slope: np.ndarray = np.zeros(0)

    def _source_points(self) -> None:
        """Every vertex a face uses, and every face centre, in a :class:`Source` whose
        tree is built while the offsets are computed and the shell is simplified."""
        from .kernels.faces import face_centroids

        v_src, f_src, options = self.v_src, self.f_src, self.options
        used = np.zeros(len(v_src), bool)
        used[f_src.reshape(-1)] = True
        self.used_idx = np.flatnonzero(used)
        centres = np.empty((len(f_src), 3))
        face_centroids(v_src, f_src, centres)  # v_src[f_src].mean(axis=1), bitwise
        self.points = np.concatenate([v_src[self.used_idx], centres])
        del centres
        lo, hi = column_bounds(v_src)
        simplifying = options.simplify > 0 or options.max_error is not None
        self.src = Source(self.points, (lo + hi) * 0.5, background=simplifying)

    def _shell_faces(self) -> None:
        """The offsets at the requested extent, and the shell's faces: the welded faces
        without those that collapsed to a point or a line (renumbered onto the welded
        vertices they use, ``base``)."""
        from .kernels.faces import face_area_volume

        mesh, options, v_src, f_src = self.mesh, self.options, self.v_src, self.f_src
        first = vertex_offsets(
            v_src, f_src, options.offset_options(self.e_req), options.normals_options()
        )
        self.offsets_cache: dict[float, Any] = {self.e_req: first}
        self.normals = normals = first.normals
        w = normals.welded
        wf = w.faces
        used_idx = self.used_idx
        self.src.set_pieces(
            lambda: Pieces(
                v_src,
                f_src,
                wf,
                len(w.vertices),
                w.inverse,
                used_idx,
                options.weld_tolerance * bbox_diagonal(v_src),
            )
        )
        self.repeated = repeated = repeated_index(wf)
        keep = np.flatnonzero(~repeated)
        if len(keep) == 0:
            raise InputError(
                f"mesh {mesh.name!r}: every face collapses to a point or a line "
                "when welded; there is no surface to outline"
            )
        kept = wf if len(keep) == len(wf) else wf[keep]
        in_shell = np.zeros(len(w.vertices), bool)
        in_shell[kept.reshape(-1)] = True
        if in_shell.all():  # the common case: nothing to renumber
            self.shell_vertices = np.arange(len(w.vertices))
            self.shell_faces, self.base = np.ascontiguousarray(kept, np.int64), w.vertices
        else:
            self.shell_vertices = np.flatnonzero(in_shell)
            remap = np.full(len(w.vertices), -1, np.int64)
            remap[self.shell_vertices] = np.arange(len(self.shell_vertices))
            self.shell_faces = remap[kept]
            self.base = w.vertices[self.shell_vertices]
        self.faces_before = len(self.shell_faces)
        self.base_centre = sum(column_bounds(self.base)) * 0.5
        # a room (negative enclosed volume) gets an inward shell, judged as one
        # (mesh.signed_volumes, summed in face order in one compiled pass)
        self.inward = bool(
            face_area_volume(
                self.base, self.shell_faces, self.base_centre, np.empty(len(self.shell_faces))
            )[0]
            < 0
        )

    def _reference_offsets(self) -> None:
        """The unsimplified shell's vertices, and its faces that turned over (the offsets
        of a slot narrower than twice the extent cross): the shell overlaps itself there
        even where no faces cross."""
        from .kernels.faces import folded_faces

        self.full_v = self.build(self.e_req)
        turned = np.empty(len(self.shell_faces), bool)
        folded_faces(
            self.base,
            self.base_centre,
            self.full_v,
            sum(column_bounds(self.full_v)) * 0.5,
            self.shell_faces,
            turned,
        )
        self.folded = np.flatnonzero(turned)
        self.folds = len(self.folded) > 0

    def offsets_at(self, e: float) -> Any:
        if e not in self.offsets_cache:
            self.offsets_cache[e] = vertex_offsets(
                self.v_src, self.f_src, self.options.offset_options(e), normals=self.normals
            )
        return self.offsets_cache[e]

    def build(self, e: float) -> np.ndarray:
        """The shell's vertices at extent ``e``."""
        off = self.offsets_at(e).welded_offsets
        idx = self.shell_vertices
        return self.base + (off if len(idx) == len(off) else off[idx])

    def measure(
        self,
        vs: np.ndarray,
        fs: np.ndarray,
        e: float,
        ratio: float,
        bound: np.ndarray | float,
        folded: np.ndarray | None = None,
        pre: tuple | None = None,
    ) -> Attempt:
        """One shell built and measured in full (:func:`~.clearance.assess`)."""
        self.attempts += 1
        att = assess(vs, fs, self.src, bound, self.options, folded, self.folds, self.inward, pre)
        att.extent, att.ratio = e, ratio
        log.debug(
            "outline %s: attempt %d, extent %.6g, ratio %.3f: %d faces, closed %s, "
            "min clearance %.6g (bound-limited where inf)",
            self.mesh.name,
            self.attempts,
            e,
            ratio,
            len(fs),
            att.closed,
            att.min,
        )
        return att

    def reference(self) -> Attempt:
        """The unsimplified shell, measured on first use (to 0.8 extent), and what it
        requires of a simplified one (``required``, ``slope``)."""
        if self._reference is None:
            e_req = self.e_req
            full = self._reference = self.measure(
                self.full_v, self.shell_faces, e_req, 0.0, _FULL_CLEARANCE * e_req, self.folded
            )
            c0 = full.clearance  # exact below 0.8 extent, inf above
            self.required = self.options.min_clearance * np.minimum(
                e_req, np.maximum(c0, 0.0) / _FULL_CLEARANCE
            )
            self.slope = np.clip(c0 / e_req, 0.1, 1.0)
        return self._reference

    def simplified(self) -> Attempt | None:
        """The first simplified shell that meets the requirements, growing the extent or
        halving the ratio; None where none does (or no simplification is asked for)."""
        options, e_req = self.options, self.e_req
        ratio = float(options.simplify)
        faces_before = self.faces_before
        if options.max_error is not None:
            self.src.wait_running()
            ratio = _ratio_for_error(
                self.full_v,
                self.shell_faces,
                ratio or _MAX_REDUCTION,
                options.max_error * bbox_diagonal(self.v_src),
            )
            self.messages.append(
                f"max-error {options.max_error:g} allows removing {ratio:.3f} of the faces"
            )
        self.simplify_requested = ratio
        if not (ratio > 0 and _target_faces(faces_before, ratio) < faces_before):
            return None
        found = self._search(ratio)
        if found is None:
            self.messages.append(
                "no simplified shell enclosed the surface within "
                "max-attempts; returning the unsimplified shell"
            )
        elif found.extent > e_req:
            self.messages.append(
                f"extent grown from {e_req:.6g} to {found.extent:.6g} so "
                "that the simplified shell encloses the surface"
            )
        return found

    def _search(self, ratio: float) -> Attempt | None:
        """Up to ``max_attempts`` simplified shells from ``ratio`` on (see
        :func:`outline_shell`)."""
        options, e_req = self.options, self.e_req
        done = 0
        e = e_req
        last = None
        while done < options.max_attempts and ratio >= _MIN_RATIO:
            done += 1
            att = self._attempt(e, ratio)
            if att is not None and att.measured_min:  # proved
                return att
            if att is None or (not att.closed and self.reference().closed):
                why = f"is not closed ({', '.join(att.codes)})" if att else "is empty"
                self.messages.append(
                    f"simplified shell (ratio {ratio:.3g}, extent {e:.4g}) {why}; halving the ratio"
                )
                ratio, e, last = ratio / 2, e_req, None
                continue
            short = self.required - att.clearance
            worst = int(np.argmax(short))
            if short[worst] <= 0:
                return att
            grown = e + short[worst] / self.slope[worst] * _GROWTH_MARGIN
            log.debug(
                "outline %s: point %d short by %.3g (needs %.3g, has %.3g)",
                self.mesh.name,
                worst,
                short[worst],
                self.required[worst],
                att.clearance[worst],
            )
            if (last is not None and short[worst] >= last) or grown > options.max_growth * e_req:
                self.messages.append(
                    f"simplified shell (ratio {ratio:.3g}, extent {e:.4g}) clears a point by "
                    f"{att.clearance[worst] / e_req:.3g} x extent, "
                    f"{self.required[worst] / e_req:.3g} needed; halving the ratio"
                )
                ratio, e, last = ratio / 2, e_req, None
                continue
            last = short[worst]
            e = grown
        return None

    def _attempt(self, e: float, ratio: float) -> Attempt | None:
        """The shell at extent ``e`` simplified by ``ratio``: proved (``measured_min``)
        or measured in full against the reference's requirements; None if empty."""
        options, e_req = self.options, self.e_req
        self.src.wait_running()
        vs, fs, clean = simplify_shell(
            self.full_v if e == e_req else self.build(e), self.shell_faces, ratio
        )
        if not len(fs):
            return None
        att, pre = prove(
            vs,
            fs,
            self.src,
            self.src.pieces,
            options,
            self.folds,
            self.inward,
            options.min_clearance * e_req,
            clean,
            options.clearance_tolerance * e_req,
        )
        if att is not None:
            self.attempts += 1
            att.extent, att.ratio = e, ratio
            log.debug(
                "outline %s: attempt %d, extent %.6g, ratio %.3f: %d faces, proved, "
                "min clearance %.6g",
                self.mesh.name,
                self.attempts,
                e,
                ratio,
                len(fs),
                att.min,
            )
            return att
        self.reference()
        return self.measure(vs, fs, e, ratio, self.required, pre=pre)

    def finish(self, result: Attempt) -> tuple[Mesh, OutlineReport]:
        """The shell ``result`` as a mesh, with its smallest clearance measured (branch
        and bound: only the points that can be within the tolerance of the minimum are
        measured to the end) and the report."""
        options, e_req, mesh = self.options, self.e_req, self.mesh
        tol = options.clearance_tolerance * e_req
        c = result.clearance if result.measured_min else measure_min(result, self.src, tol)
        i = int(np.argmin(c))
        c_min = float(c[i])
        if c_min <= 0:
            self.messages.append(
                f"the shell does not enclose the surface (clearance "
                f"{c_min / e_req:.3g} x extent): paper offsets at sharp "
                "corners, thin parts, knife edges or open borders?"
            )
        elif c_min < options.min_clearance * e_req:
            self.messages.append(
                f"the shell clears the surface by only {c_min / e_req:.3g} "
                "x extent (sharp tips or concavities that vertex offsets "
                "round off)"
            )
        locs = self._self_hit_locations(result)
        faces_out = len(result.faces)
        report = OutlineReport(
            name=mesh.name,
            extent=float(result.extent),
            extent_requested=float(e_req),
            offset=options.offset,
            faces_in=mesh.n_faces,
            faces_before_simplify=self.faces_before,
            faces_out=faces_out,
            vertices_out=len(result.vertices),
            simplify_requested=float(self.simplify_requested),
            simplify_achieved=(
                float(1.0 - faces_out / self.faces_before) if result.ratio > 0 else 0.0
            ),
            attempts=self.attempts,
            min_clearance=c_min / e_req,
            min_clearance_abs=c_min,
            min_clearance_point=self._point(i),
            inside_all=bool(c_min > 0),
            closed=result.closed,
            check_codes=result.codes,
            self_intersections=None if result.self_hits is None else int(len(result.self_hits)),
            self_intersection_locations=locs,
            clamped_vertices=int(len(self.offsets_at(result.extent).clamped)),
            fallback_vertices=int(len(self.normals.fallback)),
            degenerate_faces=int(len(self.normals.degenerate_faces)),
            dropped_faces=int(self.repeated.sum()),
            messages=tuple(self.messages),
        )
        out = Mesh(
            mesh.name,
            np.ascontiguousarray(result.vertices, np.float64),
            np.ascontiguousarray(result.faces, np.int64),
            metadata={"outline": {"extent": report.extent, "offset": options.offset}},
        )
        return out, report

    def _point(self, i: int) -> dict:
        """Source point ``i`` for the report: its position and vertex or face index."""
        where: dict = {"position": [float(x) for x in self.points[i]]}
        if i < len(self.used_idx):
            where["vertex"] = int(self.used_idx[i])
        else:
            where["face"] = int(i - len(self.used_idx))
        return where

    def _self_hit_locations(self, result: Attempt) -> tuple:
        """The centres of the first few self-overlapping faces (and the message)."""
        hits = result.self_hits
        if hits is None or not len(hits):
            return ()
        centres = result.vertices[result.faces[hits[:_MAX_LOCATIONS]]].mean(axis=1)
        self.messages.append(
            f"{len(hits)} shell faces cross other shell faces or lie folded "
            "inside the shell (concavities or slots deeper than the extent?); "
            "points inside both sheets count twice in the outline"
        )
        return tuple(tuple(float(x) for x in p) for p in centres)


def _target_faces(n_faces: int, ratio: float) -> int:
    """Faces fast-simplification aims at for ``ratio`` (its own rounding)."""
    return int((1.0 - ratio) * n_faces)


def simplify_shell(
    v: np.ndarray, f: np.ndarray, ratio: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """fast-simplification around the bounding-box centre; unreferenced vertices dropped.

    The third value: the faces form one closed, consistently wound manifold
    (:func:`.mesh.closed_clean`; unreferenced vertices do not change it).
    """
    import fast_simplification

    lo, hi = column_bounds(v)
    centre = (lo + hi) * 0.5
    # fresh, writable, C-ordered copies: its bindings refuse read-only arrays
    pts, tris = fast_simplification.simplify(
        np.ascontiguousarray(v - centre, np.float64),
        np.array(f, np.int64, order="C"),
        target_reduction=float(ratio),
    )
    tris = np.asarray(tris, np.int64).reshape(-1, 3)
    pts = np.asarray(pts, np.float64)
    tris = np.ascontiguousarray(tris[~repeated_index(tris)])
    # a collapse can leave a fin: two faces on the same three vertices, opposite
    # windings (a non-manifold edge); the pair is no surface, so both go. (A closed,
    # connected manifold of more than two faces has no such pair: skip the search.)
    from .mesh import closed_clean

    clean = len(tris) > 2 and closed_clean(tris, len(pts))
    if not clean:
        tris = remove_duplicate_faces(tris, len(pts), cancel_opposite=True)[0]
        clean = len(tris) > 2 and closed_clean(tris, len(pts))
    pts, tris = drop_unused(pts, tris)
    return pts + centre, tris, bool(clean)


def _ratio_for_error(v: np.ndarray, f: np.ndarray, hi: float, limit: float) -> float:
    """Largest ratio in (0, hi] whose simplified shell stays within ``limit`` (bisection).

    fast-simplification has no error-bounded mode (only a target count and
    ``lossless``); the deviation is the symmetric distance between the two
    surfaces over vertices and face centres, measured exactly (and only as far
    as ``limit``: beyond it the ratio fails anyway).
    """
    vc, _, centre = centred(v, v)
    a = np.concatenate([vc, vc[f].mean(axis=1)])

    def within(r: float) -> bool:
        vs, fs, _ = simplify_shell(v, f, r)
        if len(fs) == 0:
            return False
        vs = vs - centre
        b = np.concatenate([vs, vs[fs].mean(axis=1)])
        bound = np.full(len(a), limit)
        if not np.all(np.isfinite(closest(vs, fs, a, bound=bound)[0])):
            return False
        return bool(np.all(np.isfinite(closest(vc, f, b, bound=np.full(len(b), limit))[0])))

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
