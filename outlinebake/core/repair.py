"""Repair: turn a mesh into a closed, consistently and outwardly oriented polyhedron.

:func:`repair_mesh` runs these steps, counts what each one changed in a
:class:`RepairReport`, and never modifies its input:

1. refuse broken data (:func:`~outlinebake.core.mesh.require_valid`: NaN
   coordinates or out-of-range indices raise :class:`~outlinebake.errors.InputError`;
   guessing which faces a NaN vertex should have had is not a repair);
2. weld coincident positions (``weld_tolerance``, the same grid weld ``check`` uses);
3. drop faces with a repeated vertex index;
4. drop duplicate faces (same three vertices): copies with the same winding
   are kept once; a pair with opposite windings cancels (an internal wall
   between two solids that touch) for closed classes and is kept once for
   ``open`` meshes;
5. make the winding consistent inside each edge-connected part (the
   minority of faces is flipped);
6. collapse needle faces (an edge shorter than twice the weld tolerance) and
   resolve cap faces (zero area, one vertex on the opposite edge) by flipping
   that edge with the neighbour, which keeps the surface exactly and closes
   the T-junction; a cap on a hole's rim is dropped;
7. cut non-manifold edges (3+ faces) into manifold sheets: the faces around
   such an edge are taken in angular order and paired into folds, each face
   with the neighbour its back side faces (faces of one part first), so that
   every pair encloses the same side; the edge's vertices get one copy per
   pair, and a face left without a partner keeps the edge as a border (a fin:
   what the next step cannot close leaves the mesh open);
8. fill holes of at most ``max_hole_edges`` boundary edges, flat, by ear
   clipping around each hole's rim (objects and rooms only);
9. split bow-tie vertices: a vertex whose faces form several fans (groups
   joined through the edges at that vertex) gets one copy per fan. This comes
   after the filling, which joins holes that meet at a vertex into one closed
   fan; what is left are parts that touch at a point (two cubes sharing a
   corner). As :func:`~outlinebake.core.check.check_mesh` judges the welded
   mesh, each copy (here and in step 7) is pulled into its own fan, by
   ``1e-4`` of the diagonal (at least four weld tolerances, at most a quarter
   of the fan's shortest edge), so that the copies stay apart when welded;
10. orient each closed part outward (positive signed volume), or inward for a
    ``room``; a part that encloses no volume is refused;
11. pass the result through manifold3d (float64 ``Mesh64``; flipped for a
    room) as the guarantee of an oriented 2-manifold (its status must be
    ``NoError``). Its output is not used: its cleanup collapses edges it deems
    unnecessary, which on some real meshes moves the surface and pinches it
    (OB002/OB003 after welding); ours is kept, so a clean mesh keeps its
    vertex and face order and every position stays bit-identical;
12. measure how far the surface moved (symmetric Hausdorff distance between
    the input and the result, see :func:`surface_deviation`) and refuse more
    than ``max_deviation``. Hole fillings are new surface, not moved surface:
    how far they reach from the input (about the hole's radius) is reported
    as ``fill_distance`` and bounded by ``max_hole_edges``, not by
    ``max_deviation`` (else no default could close a missing triangle of a
    low-poly mesh: on a unit cube that patch reaches 17 % of the diagonal);
13. refuse a result with fewer parts than the input, other than parts that had
    no area at all (reported as ``components_removed``);
14. run :func:`~outlinebake.core.check.check_mesh` on the result and refuse any
    remaining error.

Every refusal is a :class:`~outlinebake.errors.RepairError` naming the mesh,
the measured value and the way out. The result is deterministic: the same
input gives bit-identical arrays.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from ..errors import MissingDependencyError, RepairError
from .check import CheckOptions, Severity, bowtie_vertices, check_mesh
from .mesh import (
    MESH_CLASSES,
    EdgeTopology,
    Mesh,
    bbox_diagonal,
    connected_components,
    drop_unused,
    edge_topology,
    face_normals,
    remove_duplicate_faces,
    repeated_index,
    require_valid,
    signed_volumes,
    weld,
)
from .options import option

log = logging.getLogger(__name__)

_CHECK_DEFAULTS = CheckOptions()


@dataclass(frozen=True)
class RepairOptions:
    """Options of `repair_mesh`."""

    weld_tolerance: float = option(
        1e-6, "Positions closer than this are merged into one vertex.", "bbox diagonal"
    )
    fill_holes: bool = option(
        True, "Close holes with new faces (objects and rooms; never for open meshes)."
    )
    max_hole_edges: int = option(
        1000, "Largest hole to fill, counted in its boundary edges.", "edges"
    )
    max_deviation: float = option(
        0.01,
        "Refuse a repair that moves the surface further than this (symmetric "
        "Hausdorff distance between input and result; hole fillings are limited by "
        "max-hole-edges instead).",
        "bbox diagonal",
    )
    mesh_class: str = option(
        "object",
        "What the mesh is (auto: a room if its largest closed part faces inward, "
        "else an object): a closed object (outward), a closed room (inward) "
        "or an open surface (may have borders).",
        choices=MESH_CLASSES,
    )


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair_mesh` changed. Data only.

    Counts refer to the welded mesh unless they say otherwise. ``components``
    are parts connected through shared (welded) vertices, as ``check`` counts
    them (``components_removed``: parts that had no area at all).

    ``hausdorff`` is how far the surface that was there moved: the symmetric
    Hausdorff distance between the input (faces with area) and the result
    without its hole fillings; ``max_deviation`` limits it. ``fill_distance``
    is how far the hole fillings reach from the input surface (for a flat
    patch: about the radius of the hole); it is reported, and limited only
    through ``max_hole_edges``. Both are in the mesh's units, the
    ``*_relative`` ones in bounding-box diagonals of the input.

    ``manifold_accepted`` is ``None`` for ``open`` meshes (manifold3d only
    takes closed ones); ``genus`` is the sum of the genera of the closed parts
    (``parts - euler_characteristic / 2``: 0 for spheres, 1 for a torus;
    ``None`` for ``open`` meshes). ``volume`` is the signed volume of the
    result (negative for a room). ``remaining`` lists the codes ``check``
    still reports (warnings and infos only; errors make the repair fail).
    """

    name: str
    mesh_class: str
    vertices_before: int
    vertices_after: int
    faces_before: int
    faces_after: int
    vertices_welded: int = 0
    unreferenced_vertices_removed: int = 0
    degenerate_faces_removed: int = 0
    degenerate_faces_flipped: int = 0
    duplicate_faces_removed: int = 0
    non_manifold_edges_cut: int = 0
    vertices_split: int = 0
    faces_flipped: int = 0
    parts_reoriented: int = 0
    holes_filled: int = 0
    faces_added: int = 0
    components_before: int = 0
    components_after: int = 0
    components_removed: int = 0
    hausdorff: float = 0.0
    hausdorff_relative: float = 0.0
    fill_distance: float = 0.0
    fill_distance_relative: float = 0.0
    volume: float = 0.0
    genus: int | None = None
    manifold_accepted: bool | None = None
    remaining: tuple[str, ...] = ()
    messages: tuple[str, ...] = ()

    @property
    def changed(self) -> bool:
        """True when the repair changed anything at all."""
        return bool(
            self.vertices_welded
            or self.unreferenced_vertices_removed
            or self.degenerate_faces_removed
            or self.degenerate_faces_flipped
            or self.duplicate_faces_removed
            or self.non_manifold_edges_cut
            or self.vertices_split
            or self.faces_flipped
            or self.parts_reoriented
            or self.holes_filled
            or self.faces_added
            or self.components_removed
        )

    def summary(self) -> str:
        """One line: what changed and how far the surface moved."""
        parts = []
        for n, verb, noun, tail in [
            (self.vertices_welded, "welded", "vertex", ""),
            (self.unreferenced_vertices_removed, "removed", "unused vertex", ""),
            (self.degenerate_faces_removed, "removed", "degenerate face", ""),
            (self.degenerate_faces_flipped, "flipped away", "degenerate face", ""),
            (self.duplicate_faces_removed, "removed", "duplicate face", ""),
            (self.non_manifold_edges_cut, "cut", "non-manifold edge", ""),
            (self.vertices_split, "split", "vertex", " into one per fan"),
            (self.faces_flipped, "flipped", "face", " for consistent winding"),
            (self.parts_reoriented, "reoriented", "part", ""),
            (self.components_removed, "removed", "part", " without area"),
        ]:
            if n:
                plural = noun[:-2] + "ices" if noun.endswith("vertex") else noun + "s"
                parts.append(f"{verb} {n:,} {noun if n == 1 else plural}{tail}")
        if self.holes_filled:
            parts.append(
                f"filled {_plural(self.holes_filled, 'hole')} "
                f"(+{_plural(self.faces_added, 'face')})"
            )
        if not parts:
            return f"already clean, nothing changed ({self.faces_after:,} faces)"
        text = (
            ", ".join(parts) + f"; {self.faces_before:,} -> {self.faces_after:,} faces, "
            f"surface moved {self.hausdorff:.3g} ({100 * self.hausdorff_relative:.3g}% of "
            "the bounding-box diagonal)"
        )
        if self.holes_filled:
            text += (
                f", fillings reach {self.fill_distance:.3g} "
                f"({100 * self.fill_distance_relative:.3g}%) from the old surface"
            )
        return text

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["remaining"] = list(self.remaining)
        d["messages"] = list(self.messages)
        d["changed"] = self.changed
        d["summary"] = self.summary()
        return d


# --------------------------------------------------------------------------


def repair_mesh(mesh: Mesh, options: RepairOptions | None = None) -> tuple[Mesh, RepairReport]:
    """Repair ``mesh`` into a closed polyhedron (see the module docstring for the steps).

    Returns the repaired mesh (a new :class:`Mesh` with the same name and
    metadata) and a :class:`RepairReport`.

    Raises
    ------
    InputError
        Non-finite coordinates or out-of-range indices.
    RepairError
        The mesh cannot be repaired within the options (holes too large, non-manifold
        edges, flat parts, too much deviation, parts lost, findings left).
    """
    options = options or RepairOptions()
    if options.mesh_class not in MESH_CLASSES:
        raise RepairError(
            f"mesh {mesh.name!r}: unknown mesh class {options.mesh_class!r}; "
            f"use one of {', '.join(MESH_CLASSES)}"
        )
    require_valid(mesh, what="mesh")
    cls = options.mesh_class
    if cls == "auto":
        cls = _auto_class(mesh, options.weld_tolerance)
    if mesh.n_faces == 0:
        report = RepairReport(
            mesh.name,
            cls,
            mesh.n_vertices,
            mesh.n_vertices,
            0,
            0,
            messages=("the mesh has no faces: nothing to repair",),
        )
        return mesh, report
    r = _Repair(mesh, options, cls)  # 2. weld
    r.remove_bad_faces()  # 3-5. repeated indices, duplicates, empty parts
    r.fix_winding_and_slivers()  # 5-6. consistent winding, needles and caps
    r.cut_non_manifold_edges()  # 7. non-manifold edges into sheets
    r.fill_holes()  # 8. holes
    r.split_bowties()  # 9. one vertex per fan
    r.orient_parts()  # 10. orientation of closed parts
    r.compact()  # unreferenced vertices; 11. manifold3d
    r.measure_deviation()  # 12. deviation
    out = r.keep_parts()  # 13. parts
    return out, r.checked_report(out)  # 14. the result must pass check


class _Repair:
    """The state of one :func:`repair_mesh` run, step by step (the numbers are the
    module docstring's)."""

    def __init__(self, mesh: Mesh, options: RepairOptions, cls: str) -> None:
        self.mesh, self.options, self.cls = mesh, options, cls
        self.name = mesh.name
        self.closed_class = cls != "open"
        self.messages: list[str] = []
        self.counts: dict[str, int] = {}
        self.diag = bbox_diagonal(mesh.vertices)
        self.area_limit = _CHECK_DEFAULTS.area_tolerance * self.diag * self.diag
        w = weld(mesh.vertices, mesh.faces, options.weld_tolerance)
        self.v, self.f = w.vertices, w.faces
        self.n = len(self.v)
        self.counts["vertices_welded"] = mesh.n_vertices - self.n
        # bookkeeping for parts and for the deviation measure, per source face
        _, self.areas0 = face_normals(self.v, self.f)
        self.repeated = repeated_index(self.f)
        self.n_comp_before, self.comp0 = connected_components(self.f, self.n)
        self.manifold_accepted: bool | None = None
        self.genus: int | None = None
        self.topo: EdgeTopology | None = None
        self.fins = np.zeros(0, np.int64)  # faces left alone on a cut edge (kept in order)

    def remove_bad_faces(self) -> None:
        """Faces with a repeated index, duplicates (and opposite pairs in a closed
        class), parts left without area."""
        f, n, repeated = self.f, self.n, self.repeated
        f_kept = f[~repeated]
        self.counts["degenerate_faces_removed"] = int(repeated.sum())
        f_kept, n_dup, cancelled_kept = remove_duplicate_faces(
            f_kept, n, cancel_opposite=self.closed_class
        )
        self.counts["duplicate_faces_removed"] = n_dup
        cancelled = np.zeros(len(f), bool)
        cancelled[np.flatnonzero(~repeated)[cancelled_kept]] = True
        if cancelled.any():
            self.messages.append(
                f"removed {_plural(int(cancelled.sum()) // 2, 'pair')} of "
                "opposite faces (internal walls between touching parts)"
            )
        # parts that have no area at all are removed on purpose (and reported)
        self.nothing = nothing = repeated | cancelled | (self.areas0 <= self.area_limit)
        has_area = np.bincount(
            self.comp0, weights=(~nothing).astype(np.float64), minlength=self.n_comp_before
        )
        self.comp_removed = int(np.count_nonzero(has_area == 0))
        if self.comp_removed:
            self.messages.append(
                f"removed {_plural(self.comp_removed, 'part')} that had no "
                "area (all faces degenerate or cancelled)"
            )
        self.f_kept = f_kept

    def fix_winding_and_slivers(self) -> None:
        """One winding for all faces, then needles and caps (the edge flip needs
        consistent winding)."""
        self.f_kept, n_flip, self.n_bad = _consistent_winding(self.f_kept, self.n)
        self.counts["faces_flipped"] = n_flip
        collapse_len = 2.0 * self.options.weld_tolerance * self.diag
        self.f_kept, n_deg_removed, n_deg_flipped, n_deg_left = _fix_degenerate(
            self.v, self.f_kept, self.area_limit, collapse_len
        )
        self.counts["degenerate_faces_removed"] += n_deg_removed
        self.counts["degenerate_faces_flipped"] = n_deg_flipped
        if n_deg_left:
            self.messages.append(
                f"{_plural(n_deg_left, 'degenerate face')} could not be flipped or collapsed"
            )
        if len(self.f_kept) == 0:
            raise RepairError(
                f"mesh {self.name!r}: nothing is left after removing degenerate "
                "and duplicate faces (every face has zero area)"
            )

    def cut_non_manifold_edges(self) -> None:
        """Edges of 3+ faces paired into manifold folds; their vertices split per fold."""
        self.topo = edge_topology(self.f_kept, self.n)  # valid while f_kept is unchanged
        h1, h2, ends, self.fins = _pair_non_manifold(self.v, self.f_kept, self.n, self.topo)
        n_alone = len(self.fins)
        n_cut = len(ends) // 2
        self.counts["non_manifold_edges_cut"] = n_cut
        self.counts["vertices_split"] = 0
        if not n_cut:
            return
        self.topo = None
        where = np.zeros(self.n, bool)
        where[ends] = True
        self._split(h1, h2, where)
        if n_alone:
            self.messages.append(
                f"{_plural(n_alone, 'face')} on non-manifold edges had no partner "
                "and keep the edge as a border (a fin, or the rim of a hole)"
            )

    def split_bowties(self) -> None:
        """Every vertex that still joins several fans, split into one copy per fan."""
        topo = edge_topology(self.f_kept, self.n) if self.topo is None else self.topo
        if not np.any(topo.face_count > 2) and not len(bowtie_vertices(self.f_kept, topo, self.n)):
            return  # check's own test (fast on a closed mesh): nothing to split
        none = np.zeros(0, np.int64)
        self._split(none, none, np.ones(self.n, bool))

    def _split(self, h1: np.ndarray, h2: np.ndarray, where: np.ndarray) -> None:
        gap = max(_SPLIT_GAP, 4.0 * self.options.weld_tolerance) * self.diag
        self.v, self.f_kept, n_split = _split_fans(self.v, self.f_kept, h1, h2, where, gap)
        self.n = len(self.v)
        self.counts["vertices_split"] = self.counts.get("vertices_split", 0) + n_split

    def fill_holes(self) -> None:
        """Holes filled (closed classes); any left, or a non-orientable surface, fail."""
        options, n, name = self.options, self.n, self.name
        self.faces_before_fill = len(self.f_kept)
        loops_before = _boundary_loops(self.f_kept, n, self.topo)
        self.counts["holes_filled"] = 0
        if self.closed_class and options.fill_holes and loops_before:
            self.f_kept = _fill_holes(self.v, self.f_kept, loops_before, options.max_hole_edges)
            self.topo = None
            # hole fillings are appended; later steps keep the order of the faces
            loops_after = _boundary_loops(self.f_kept, n)
            self.counts["holes_filled"] = len(loops_before) - len(loops_after)
        else:
            loops_after = loops_before
        self.counts["faces_added"] = len(self.f_kept) - self.faces_before_fill
        if self.closed_class and loops_after:
            sizes = np.sort(np.array([len(lp) for lp in loops_after]))[::-1]
            raise RepairError(_open_message(name, self.f_kept, n, sizes, options, self.fins))
        if self.n_bad:
            raise RepairError(
                f"mesh {name!r}: {self.n_bad:,} edges join faces whose winding "
                "cannot be made consistent: the surface is non-orientable (a "
                "Moebius strip or Klein bottle); fix it in the modelling tool"
            )

    def orient_parts(self) -> None:
        """Closed parts turned to face out (in, for a room)."""
        self.counts["parts_reoriented"] = 0
        if self.closed_class:
            self.f_kept, self.counts["parts_reoriented"] = _orient_parts(
                self.name, self.v, self.f_kept, self.n, room=(self.cls == "room"), diag=self.diag
            )

    def compact(self) -> None:
        """Unreferenced vertices dropped (order kept); then manifold3d's guarantee that
        a closed class is an oriented 2-manifold. Its own output is not used: its
        cleanup collapses edges it deems unnecessary, which can move the surface and
        pinch it (seen on Crytek Sponza pieces)."""
        self.v_out, self.f_out = drop_unused(self.v, self.f_kept)
        self.counts["unreferenced_vertices_removed"] = int(self.n - len(self.v_out))
        self.is_fill = np.arange(len(self.f_out)) >= self.faces_before_fill
        if self.closed_class:
            _manifold_guarantee(self.name, self.v_out, self.f_out, room=(self.cls == "room"))
            self.manifold_accepted = True

    def measure_deviation(self) -> None:
        """The input surface (faces with area; cancelled walls aside) against the
        result; hole fillings are new surface, measured on their own. Sampling at half
        the limit decides within ~30 % of it (1-Lipschitz distance)."""
        mesh, options, diag = self.mesh, self.options, self.diag
        dev, fill_dev = surface_deviation(
            mesh.vertices,
            mesh.faces[~self.nothing],
            self.v_out,
            self.f_out,
            step=max(options.max_deviation / 2, 1e-3) * diag,
            new_b=self.is_fill,
        )
        self.dev, self.fill_dev = dev, fill_dev
        self.rel = dev / diag if diag > 0 else 0.0
        self.fill_rel = fill_dev / diag if diag > 0 else 0.0
        if self.rel > options.max_deviation:
            raise RepairError(
                f"mesh {self.name!r}: the repair would move the surface by {dev:.4g} "
                f"({self.rel:.4g} of the bounding-box diagonal), more than --max-deviation "
                f"{options.max_deviation:g}; lower --weld-tolerance (now "
                f"{options.weld_tolerance:g}) if welding merged vertices that should stay "
                "apart, or raise --max-deviation to accept it"
            )

    def keep_parts(self) -> Mesh:
        """The repaired mesh, refused if it lost a part that had area."""
        self.n_comp_after, _ = connected_components(self.f_out, len(self.v_out))
        kept = self.n_comp_before - self.comp_removed
        if self.n_comp_after < kept:
            lost = kept - self.n_comp_after
            raise RepairError(
                f"mesh {self.name!r}: the repair lost {lost:,} of "
                f"{self.n_comp_before:,} parts; refusing to drop parts silently"
            )
        return self.mesh.replace(vertices=self.v_out, faces=self.f_out)

    def checked_report(self, out: Mesh) -> RepairReport:
        """``check_mesh`` of the result (an error fails the repair), and the report."""
        options, cls, counts = self.options, self.cls, self.counts
        rep = check_mesh(out, CheckOptions(mesh_class=cls, weld_tolerance=options.weld_tolerance))
        errors = [fd for fd in rep.findings if fd.severity is Severity.ERROR]
        if errors:
            split = (
                "the copies of a split vertex weld back together where the faces at it "
                "are shorter than a few weld tolerances: lower --weld-tolerance, or "
                "separate the parts in the modelling tool"
            )
            hints = {"OB002": split, "OB003": split}
            raise RepairError(
                f"mesh {self.name!r}: the repaired mesh still fails check: "
                + "; ".join(
                    f"{fd.code} {fd.message}" + (f" ({hints[fd.code]})" if fd.code in hints else "")
                    for fd in errors
                )
            )
        v_out, f_out = self.v_out, self.f_out
        volume = float(signed_volumes(v_out, f_out, np.zeros(len(f_out), np.int64), 1)[0])
        if self.closed_class:
            euler = len(v_out) - len(edge_topology(f_out, len(v_out)).edges) + len(f_out)
            self.genus = (2 * self.n_comp_after - euler) // 2
        mesh = self.mesh
        report = RepairReport(
            name=self.name,
            mesh_class=cls,
            vertices_before=mesh.n_vertices,
            vertices_after=len(v_out),
            faces_before=mesh.n_faces,
            faces_after=len(f_out),
            vertices_welded=counts["vertices_welded"],
            unreferenced_vertices_removed=counts["unreferenced_vertices_removed"],
            degenerate_faces_removed=counts["degenerate_faces_removed"],
            degenerate_faces_flipped=counts["degenerate_faces_flipped"],
            duplicate_faces_removed=counts["duplicate_faces_removed"],
            non_manifold_edges_cut=counts["non_manifold_edges_cut"],
            vertices_split=counts["vertices_split"],
            faces_flipped=counts["faces_flipped"],
            parts_reoriented=counts["parts_reoriented"],
            holes_filled=counts["holes_filled"],
            faces_added=counts["faces_added"],
            components_before=self.n_comp_before,
            components_after=self.n_comp_after,
            components_removed=self.comp_removed,
            hausdorff=float(self.dev),
            hausdorff_relative=float(self.rel),
            fill_distance=float(self.fill_dev),
            fill_distance_relative=float(self.fill_rel),
            volume=volume,
            genus=self.genus,
            manifold_accepted=self.manifold_accepted,
            remaining=tuple(fd.code for fd in rep.findings),
            messages=tuple(self.messages),
        )
        log.debug("repaired %s: %s", self.name, counts)
        return report


# --------------------------------------------------------------------------
# steps


def _plural(n: int, word: str) -> str:
    return f"{n:,} {word}" + ("" if n == 1 else "s")


#: how far the copies of a split vertex are pulled into their fans, in bbox diagonals
_SPLIT_GAP = 1e-4
#: faces around a non-manifold edge closer than this in angle (radians) are coplanar
_ANGLE_TIE = 1e-7


def _end_corner(m: int) -> np.ndarray:
    """The corner at the end of each half-edge ``3 f + k`` (corner ``k + 1`` of face ``f``)."""
    return np.arange(3 * m, dtype=np.int64).reshape(-1, 3)[:, [1, 2, 0]].reshape(-1)


def _pair_non_manifold(
    v: np.ndarray, f: np.ndarray, n: int, topo: EdgeTopology
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pairs of half-edges that cut every edge of 3+ faces into manifold folds.

    Around an edge ``a -> b`` the faces are sorted by the angle of their third
    vertex about the edge. A face that runs ``a -> b`` has its front towards
    larger angles, one that runs ``b -> a`` towards smaller ones, so a face of
    the second kind and the next face of the first kind enclose the wedge
    between them with their backs: such neighbours are paired, faces of one
    edge-connected part first, then any; pairs are always neighbours among
    the faces still unpaired, so the folds never cross. Faces that all run
    one way (or one face too many) stay alone. Coplanar faces (two solids
    touching at a face) are ordered so that their fronts face each other, and
    then by half-edge index: deterministic.

    Returns the paired half-edges ``h1``, ``h2`` (as in
    :meth:`~.mesh.EdgeTopology.manifold_pairs`), the two vertices of every
    non-manifold edge (flat) and the faces left alone on them.
    """
    empty = np.zeros(0, np.int64)
    nm = np.flatnonzero(topo.face_count > 2)
    if nm.size == 0:
        return empty, empty, empty, empty
    fa, fb, _, _ = _face_adjacency(f, n)
    _, comp = _edge_components(len(f), fa, fb)
    cnt = topo.face_count[nm]
    edge_of = np.repeat(np.arange(nm.size), cnt)
    first = np.repeat(topo.start[nm], cnt)
    h = topo.order[first + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
    flat = f.reshape(-1)
    a, b = topo.edges[nm, 0][edge_of], topo.edges[nm, 1][edge_of]
    c = flat[h - h % 3 + (h % 3 + 2) % 3]  # the corner before the half-edge's start
    t = v[b] - v[a]
    u = v[c] - v[a]
    tt = np.einsum("ij,ij->i", t, t)
    u = u - (np.einsum("ij,ij->i", u, t) / np.where(tt > 0, tt, 1.0))[:, None] * t
    u0 = u[np.cumsum(cnt) - cnt][edge_of]  # the first face's direction: angle 0
    tn = t / np.sqrt(np.where(tt > 0, tt, 1.0))[:, None]
    ang = np.arctan2(np.einsum("ij,ij->i", np.cross(u0, u), tn), np.einsum("ij,ij->i", u0, u))
    # faces within 1e-7 rad of each other are coplanar: the one that runs a -> b first,
    # so that two solids touching at a face keep their fronts to each other
    ang = np.where(ang < _ANGLE_TIE - np.pi, ang + 2 * np.pi, ang)
    forward = flat[h] == a
    order = np.lexsort((h, ~forward, np.round(ang / _ANGLE_TIE), edge_of))
    h, forward = h[order], forward[order]
    part = comp[h // 3]
    p1: list[int] = []
    p2: list[int] = []
    alone: list[int] = []
    bounds = np.concatenate([[0], np.cumsum(cnt)]).tolist()
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        done = _pair_fold(forward[lo:hi].tolist(), part[lo:hi].tolist())
        for i, j in done:
            p1.append(int(h[lo + i]))
            p2.append(int(h[lo + j]))
        paired = {x for pair in done for x in pair}
        alone += [int(h[lo + i]) // 3 for i in range(hi - lo) if i not in paired]
    ends = topo.edges[nm].reshape(-1)
    fins = np.unique(np.array(alone, np.int64))
    return np.array(p1, np.int64), np.array(p2, np.int64), ends, fins


def _pair_fold(forward: list[bool], part: list[int]) -> list[tuple[int, int]]:
    """Pairs (i, j) of neighbours in a cyclic list, ``j`` forward and ``i`` not (their
    backs face each other), one part first; see :func:`_pair_non_manifold`."""
    alive = list(range(len(forward)))
    out: list[tuple[int, int]] = []
    while len(alive) >= 2:
        found = None
        for same_part in (True, False):
            for k in range(len(alive)):
                i, j = alive[k], alive[(k + 1) % len(alive)]
                if not forward[i] and forward[j] and (part[i] == part[j] or not same_part):
                    found = k
                    break
            if found is not None:
                break
        if found is None:
            break
        i, j = alive[found], alive[(found + 1) % len(alive)]
        out.append((i, j))
        alive = [x for x in alive if x != i and x != j]
    return out


def _split_fans(
    v: np.ndarray, f: np.ndarray, h1: np.ndarray, h2: np.ndarray, where: np.ndarray, gap: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """One vertex per fan, for the vertices in ``where`` that have several.

    Corners are joined across every manifold edge and across the extra
    half-edge pairs ``h1``, ``h2`` (the cut of :func:`_pair_non_manifold`);
    the corner groups at a vertex are its fans. The fan with the lowest corner
    keeps the vertex's index, the others get new vertices appended in order of
    (vertex, lowest corner). Every copy is moved by ``gap`` (at most a quarter
    of the shortest edge of the fan at it) along the mean direction of the
    fan's edges at it (along the fan's normal where those cancel), so the
    copies stay apart when welded. Returns vertices, faces and the number of
    vertices split.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    m, n = len(f), len(v)
    if m == 0:
        return v, f, 0
    corner_vertex = f.reshape(-1)
    end = _end_corner(m)
    _, m1, m2 = edge_topology(f, n).manifold_pairs()
    s1, s2 = np.concatenate([m1, h1]), np.concatenate([m2, h2])
    same = corner_vertex[s1] == corner_vertex[s2]
    x = np.concatenate([s1, end[s1]])
    y = np.concatenate([np.where(same, s2, end[s2]), np.where(same, end[s2], s2)])
    graph = sp.coo_matrix((np.ones(len(x), np.int8), (x, y)), shape=(3 * m, 3 * m)).tocsr()
    n_lab, label = cc(graph, directed=False)
    lab_vertex = np.zeros(n_lab, np.int64)
    lab_vertex[label] = corner_vertex
    split = (np.bincount(lab_vertex, minlength=n) > 1) & where
    if not split.any():
        return v, f, 0
    lab_min = np.full(n_lab, 3 * m, np.int64)
    np.minimum.at(lab_min, label, np.arange(3 * m))
    order = np.lexsort((lab_min, lab_vertex))
    lead = np.ones(n_lab, bool)
    lead[order[1:]] = lab_vertex[order[1:]] != lab_vertex[order[:-1]]
    extra = order[~lead[order] & split[lab_vertex[order]]]
    new_id = lab_vertex.copy()
    new_id[extra] = n + np.arange(len(extra))
    out_v = np.concatenate([v, v[lab_vertex[extra]]])
    moved = np.flatnonzero(split[lab_vertex])
    out_v[new_id[moved]] += _fan_offsets(v, f, label, moved, n_lab, gap)
    return out_v, new_id[label].reshape(m, 3), int(split.sum())


def _fan_offsets(
    v: np.ndarray, f: np.ndarray, label: np.ndarray, fans: np.ndarray, n_lab: int, gap: float
) -> np.ndarray:
    """How far each of ``fans`` (corner-group labels) moves its vertex copy into the fan."""
    corners = np.flatnonzero(np.isin(label, fans))
    flat = f.reshape(-1)
    base = corners - corners % 3
    p = v[flat[corners]]
    e1 = v[flat[base + (corners % 3 + 1) % 3]] - p
    e2 = v[flat[base + (corners % 3 + 2) % 3]] - p
    l1, l2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)
    unit = e1 / np.where(l1 > 0, l1, 1.0)[:, None] + e2 / np.where(l2 > 0, l2, 1.0)[:, None]
    lab = label[corners]
    direction = np.zeros((n_lab, 3))
    normal = np.zeros((n_lab, 3))
    np.add.at(direction, lab, unit)
    np.add.at(normal, lab, np.cross(e1, e2))
    shortest = np.full(n_lab, np.inf)
    np.minimum.at(shortest, lab, np.minimum(l1, l2))
    size = np.bincount(lab, minlength=n_lab).astype(np.float64)
    d, nrm = direction[fans], normal[fans]
    dl, nl = np.linalg.norm(d, axis=1), np.linalg.norm(nrm, axis=1)
    weak = dl < 1e-3 * size[fans]  # a flat full fan: its edge directions cancel
    d = np.where(
        weak[:, None],
        -nrm / np.where(nl > 0, nl, 1.0)[:, None],
        d / np.where(dl > 0, dl, 1.0)[:, None],
    )
    dist = np.minimum(gap, 0.25 * shortest[fans])
    dist = np.where(np.isfinite(dist), dist, 0.0)
    return d * dist[:, None]


def _face_adjacency(f: np.ndarray, n: int):
    """Pairs of faces across manifold edges, and whether they traverse it the same way."""
    topo = edge_topology(f, n)
    _, h1, h2 = topo.manifold_pairs()
    flat = f.reshape(-1)
    return h1 // 3, h2 // 3, flat[h1] == flat[h2], topo


def _edge_components(m: int, fa: np.ndarray, fb: np.ndarray) -> tuple[int, np.ndarray]:
    """Components of faces joined across manifold edges, numbered by first face."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    g = sp.coo_matrix((np.ones(len(fa), np.int8), (fa, fb)), shape=(m, m)).tocsr()
    _, lab = cc(g, directed=False)
    _, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return len(first), rank[inv.reshape(-1)].astype(np.int64)


def _consistent_winding(f: np.ndarray, n: int) -> tuple[np.ndarray, int, int]:
    """Flip the minority of faces in each edge-connected part so neighbours agree.

    Returns the faces, the number flipped and the number of manifold edges still
    inconsistent afterwards (non-zero only for a non-orientable surface).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order

    m = len(f)
    fa, fb, same, _ = _face_adjacency(f, n)
    if not same.any():
        return f, 0, 0
    ncomp, lab = _edge_components(m, fa, fb)
    # one spanning forest: a virtual root (node m) joined to the first face of every part
    lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
    _, uniq = np.unique(lo * m + hi, return_index=True)
    lo, hi, rel = lo[uniq], hi[uniq], same[uniq].astype(np.int8)
    roots = np.unique(lab, return_index=True)[1]
    rows = np.concatenate([lo, np.full(ncomp, m)])
    cols = np.concatenate([hi, roots])
    data = np.concatenate([rel + 1, np.ones(ncomp, np.int8)])  # 1: keep, 2: flip (no zeros)
    g = sp.coo_matrix((data, (rows, cols)), shape=(m + 1, m + 1)).tocsr()
    g = (g + g.T).tocsr()
    _, pred = breadth_first_order(g, m, directed=False, return_predecessors=True)
    pred = pred.astype(np.int64)
    pred[m] = m
    nodes = np.arange(m)
    x = np.zeros(m + 1, np.int8)
    x[:m] = np.asarray(g[nodes, pred[:m]]).reshape(-1) - 1
    x[roots] = 0
    p = pred.copy()
    # pointer jumping: x[u] becomes the parity of the path from u to the root
    while np.any(p[:m] != m):
        x = x ^ x[p]
        p = p[p]
    flip = x[:m].astype(bool)
    n_flipped = np.bincount(lab, weights=flip.astype(np.float64), minlength=ncomp)
    size = np.bincount(lab, minlength=ncomp)
    flip ^= (2 * n_flipped > size)[lab]
    out = f.copy()
    out[flip] = out[flip][:, [0, 2, 1]]
    _, _, still, _ = _face_adjacency(out, n)
    return out, int(flip.sum()), int(still.sum())


def _fix_degenerate(
    v: np.ndarray, f: np.ndarray, area_limit: float, collapse_len: float, max_passes: int = 16
) -> tuple[np.ndarray, int, int, int]:
    """Collapse needles and flip caps away (in passes); returns faces, removed, flipped, left."""
    removed = flipped = 0
    f = f.copy()
    n = len(v)
    deg = np.zeros(0, np.int64)
    for _ in range(max_passes):
        if len(f) == 0:
            break
        _, areas = face_normals(v, f)
        deg = np.flatnonzero(areas <= area_limit)
        if deg.size == 0:
            break
        tri = v[f[deg]]
        lengths = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)  # edge k: corner k -> k+1
        k = np.arange(len(deg))
        short = lengths.argmin(axis=1)
        needle = lengths[k, short] <= collapse_len
        if needle.any():
            a = f[deg[needle], short[needle]]
            b = f[deg[needle], (short[needle] + 1) % 3]
            target = np.arange(n)
            busy = np.zeros(n, bool)
            for s, t in zip(np.maximum(a, b).tolist(), np.minimum(a, b).tolist()):
                if not busy[s] and not busy[t]:
                    target[s] = t
                    busy[s] = busy[t] = True
            f = target[f]
            rep = repeated_index(f)
            removed += int(rep.sum())
            f = f[~rep]
            continue
        longest = lengths.argmax(axis=1)
        topo = edge_topology(f, n)
        he = 3 * deg + longest
        e = topo.halfedge_edge[he]
        cnt = topo.face_count[e]
        flat = f.reshape(-1)
        is_deg = np.zeros(len(f), bool)
        is_deg[deg] = True
        used = np.zeros(len(f), bool)
        drop = np.zeros(len(f), bool)
        progress = False
        for i in range(len(deg)):
            face, h = int(deg[i]), int(he[i])
            if cnt[i] == 1:  # a cap on a hole's rim: it only narrows the hole
                drop[face] = True
                progress = True
                continue
            if cnt[i] != 2 or used[face]:
                continue
            s = topo.start[e[i]]
            h1, h2 = int(topo.order[s]), int(topo.order[s + 1])
            twin = h2 if h1 == h else h1
            g = twin // 3
            p, r = flat[h], flat[3 * face + (h % 3 + 1) % 3]
            q = flat[3 * face + (h % 3 + 2) % 3]
            d = flat[3 * g + (twin % 3 + 2) % 3]
            if used[g] or is_deg[g] or flat[twin] != r or d == q:
                continue
            # cap p->r->q, neighbour r->p->d: the quad r, q, p, d split along q-d
            f[face] = (q, p, d)
            f[g] = (r, q, d)
            used[face] = used[g] = True
            flipped += 1
            progress = True
        if drop.any():
            removed += int(drop.sum())
            f = f[~drop]
        if not progress:
            break
    else:
        _, areas = face_normals(v, f)
        deg = np.flatnonzero(areas <= area_limit)
    return f, removed, flipped, int(len(deg)) if len(f) else 0


@dataclass(frozen=True, eq=False)
class _Loop:
    """One hole: ``vertices[i] -> vertices[i+1]`` is the filling's edge along the rim,
    and ``faces[i]`` the existing face on the other side of that edge."""

    vertices: np.ndarray
    faces: np.ndarray

    def __len__(self) -> int:
        return len(self.vertices)


def _boundary_loops(f: np.ndarray, n: int, topo: EdgeTopology | None = None) -> list[_Loop]:
    """Every hole, as its rim in the order a consistent filling traverses it.

    The rim is followed from edge to edge around each vertex through its fan of
    faces; a walk that passes a vertex twice (holes touching at a bow-tie
    vertex; pymeshlab's filler mixes those up and leaves non-manifold edges) is
    split there into simple loops. Deterministic: loops come in the order of
    their first rim half-edge.
    """
    if len(f) == 0:
        return []
    topo = edge_topology(f, n) if topo is None else topo
    bnd = np.flatnonzero(topo.face_count[topo.halfedge_edge] == 1)
    if bnd.size == 0:
        return []
    twin = np.full(3 * len(f), -1, np.int64)
    _, h1, h2 = topo.manifold_pairs()
    twin[h1], twin[h2] = h2, h1
    prev = lambda h: h - h % 3 + (h % 3 + 2) % 3  # noqa: E731  half-edge ending where h starts
    cur = prev(bnd)
    for _ in range(3 * len(f)):
        active = twin[cur] >= 0
        if not active.any():
            break
        cur[active] = prev(twin[cur[active]])
    # link[i]: the rim half-edge that ends where rim half-edge i starts; the filling
    # runs from start(i) to start(link[i]), against the face of link[i]
    pos = np.full(3 * len(f), -1, np.int64)
    pos[bnd] = np.arange(bnd.size)
    link = pos[cur].tolist()
    start = f.reshape(-1)[bnd].tolist()
    face = (bnd // 3).tolist()
    seen = np.zeros(bnd.size, bool)
    loops: list[_Loop] = []
    for i in range(bnd.size):
        if seen[i]:
            continue
        walk, j = [], i
        while j >= 0 and not seen[j]:
            seen[j] = True
            walk.append(j)
            j = link[j]
        edges = [(start[a], start[b], face[b]) for a, b in zip(walk, walk[1:] + walk[:1])]
        loops.extend(_split_at_repeats(edges))
    return loops


def _split_at_repeats(edges: list[tuple[int, int, int]]) -> list[_Loop]:
    """Split a rim walk that passes a vertex twice (holes touching there) into simple loops."""
    stack: list[tuple[int, int, int]] = []
    where: dict[int, int] = {}
    out = []
    for e in edges:
        where[e[0]] = len(stack)
        stack.append(e)
        if e[1] in where:
            j = where[e[1]]
            loop = stack[j:]
            del stack[j:]
            for a, _, _ in loop:
                del where[a]
            out.append(
                _Loop(
                    np.array([a for a, _, _ in loop], np.int64),
                    np.array([c for _, _, c in loop], np.int64),
                )
            )
    if stack:  # an open walk (only on a non-manifold rim): keep what there is
        out.append(
            _Loop(
                np.array([a for a, _, _ in stack], np.int64),
                np.array([c for _, _, c in stack], np.int64),
            )
        )
    return out


#: holes up to this many edges are triangulated optimally (O(k^3)); larger ones by ear clipping
_OPTIMAL_HOLE_EDGES = 300


def _fill_holes(v: np.ndarray, f: np.ndarray, loops: list[_Loop], max_edges: int) -> np.ndarray:
    """Faces with every hole of at most ``max_edges`` edges closed flat.

    Holes are left open where closing them would repeat an existing edge or
    face (a lone triangle, whose hole is its own outline, stays open).
    """
    todo = [lp for lp in loops if len(lp) <= max_edges]
    if not todo:
        return f
    rim = np.unique(np.concatenate([lp.vertices for lp in todo]))
    a, b = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    near = np.isin(a, rim) & np.isin(b, rim)
    adj: dict[int, set[int]] = {}  # existing edges between rim vertices
    for x, y in zip(a[near].tolist(), b[near].tolist()):
        adj.setdefault(x, set()).add(y)
        adj.setdefault(y, set()).add(x)
    tris = set(tuple(sorted(t)) for t in f[np.isin(f, rim).all(axis=1)].tolist())
    normals, _ = face_normals(v, f)
    new: list[tuple[int, int, int]] = []
    for loop in todo:
        if len(loop) <= _OPTIMAL_HOLE_EDGES:
            faces = _triangulate_optimal(v, loop, normals[loop.faces], adj, tris)
        else:
            faces = _clip_ears(v, loop.vertices, adj, tris)
        if faces is None:
            continue
        for t in faces:
            for x, y in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                adj.setdefault(x, set()).add(y)
                adj.setdefault(y, set()).add(x)
            tris.add(tuple(sorted(t)))
        new.extend(faces)
    if not new:
        return f
    return np.concatenate([f, np.array(new, np.int64)])


def _triangulate_optimal(
    v: np.ndarray, loop: _Loop, rim_normals: np.ndarray, adj: dict[int, set[int]], tris: set
) -> list[tuple[int, int, int]] | None:
    """The triangulation of one hole with the least weight (dynamic programming).

    Weight of a triangle: its area, plus 1 % of its squared edge lengths (among
    equal areas, short diagonals: well-shaped triangles), plus penalties for a
    zero-area triangle and for one that folds back onto the face across a rim
    edge (both taken only when nothing else closes the hole). A diagonal that
    exists already in the mesh is forbidden. Positions are scaled to the hole.
    Returns None when no allowed triangulation exists.
    """
    ids = loop.vertices
    k = len(ids)
    if k < 3:
        return None
    x = v[ids]
    x = x - x.mean(axis=0)
    scale = float(np.abs(x).max())
    if scale == 0:
        return None
    x = x / scale
    fold, flat, forbid = 1e3, 1e2, 1e9
    # a diagonal (i, j), j - i >= 2, that is an edge already is forbidden ((0, k-1) is
    # the rim edge k-1, and (i, i+1) rim edges: those exist and are fine)
    w = np.zeros((k, k))
    at = {u: t for t, u in enumerate(ids.tolist())}
    for t, u in enumerate(ids.tolist()):
        for y in adj.get(u, ()):
            r = at.get(y)
            if r is not None and r - t >= 2 and not (t == 0 and r == k - 1):
                w[t, r] = forbid
    best = np.zeros((k, k), np.int64)
    for d in range(2, k):
        i = np.arange(k - d)[:, None]
        m = i + np.arange(1, d)[None, :]
        j = i + d
        pi, pm, pj = x[i], x[m], x[np.broadcast_to(j, m.shape)]
        pi = np.broadcast_to(pi, pm.shape)
        cr = np.cross(pm - pi, pj - pi)
        area = 0.5 * np.sqrt(np.einsum("...c,...c->...", cr, cr))
        sq = (
            np.einsum("...c,...c->...", pm - pi, pm - pi)
            + np.einsum("...c,...c->...", pj - pm, pj - pm)
            + np.einsum("...c,...c->...", pi - pj, pi - pj)
        )
        cost = area + 0.01 * sq + np.where(area < 1e-9, flat, 0.0)
        # folds: the triangle against the face across each rim edge it contains
        nrm = np.divide(cr, 2 * area[..., None], out=np.zeros_like(cr), where=area[..., None] > 0)
        on_rim = [(m == i + 1, rim_normals[i[:, 0]][:, None, :])]
        on_rim.append((j == m + 1, rim_normals[np.minimum(m, k - 1)]))
        if d == k - 1:
            on_rim.append((np.ones_like(m, bool), rim_normals[k - 1][None, None, :]))
        for mask, n_rim in on_rim:
            back = np.einsum("...c,...c->...", nrm, np.broadcast_to(n_rim, nrm.shape)) < -0.9
            cost = cost + np.where(mask & back, fold, 0.0)
        total = w[i, m] + w[m, j] + cost
        arg = np.argmin(total, axis=1)
        rows = np.arange(k - d)
        w[rows, rows + d] += total[rows, arg]
        best[rows, rows + d] = m[rows, arg]
    if w[0, k - 1] >= forbid:
        return None
    out: list[tuple[int, int, int]] = []
    stack = [(0, k - 1)]
    while stack:
        i0, j0 = stack.pop()
        if j0 - i0 < 2:
            continue
        m0 = int(best[i0, j0])
        out.append((int(ids[i0]), int(ids[m0]), int(ids[j0])))
        stack.append((i0, m0))
        stack.append((m0, j0))
    if any(tuple(sorted(t)) in tris for t in out):
        return None
    return out


def _clip_ears(
    v: np.ndarray, loop: np.ndarray, adj: dict[int, set[int]], tris: set
) -> list[tuple[int, int, int]] | None:
    """Triangulate one (large) hole: repeatedly cut off the ear with the smallest angle.

    Angles are measured around the hole's Newell normal; an ear whose new edge
    exists already is skipped. Returns None when the hole cannot be closed.
    """
    import heapq
    import math

    ids = loop.tolist()
    k = len(ids)
    if k < 3:
        return None
    x = v[loop] - v[loop].mean(axis=0)
    nrm = np.cross(x, np.roll(x, -1, axis=0)).sum(axis=0)
    length = float(np.linalg.norm(nrm))
    nx, ny, nz = (nrm / length).tolist() if length > 0 else (0.0, 0.0, 0.0)
    pts = x.tolist()
    nxt = list(range(1, k)) + [0]
    prv = [k - 1] + list(range(k - 1))
    alive = [True] * k
    version = [0] * k

    def angle(i: int) -> float:
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = pts[prv[i]], pts[i], pts[nxt[i]]
        e1x, e1y, e1z = bx - ax, by - ay, bz - az
        e2x, e2y, e2z = cx - bx, cy - by, cz - bz
        crs = (
            (e1y * e2z - e1z * e2y) * nx
            + (e1z * e2x - e1x * e2z) * ny
            + (e1x * e2y - e1y * e2x) * nz
        )
        return math.pi - math.atan2(crs, e1x * e2x + e1y * e2y + e1z * e2z)

    heap = [(angle(i), i, 0) for i in range(k)]
    heapq.heapify(heap)
    out: list[tuple[int, int, int]] = []
    left = k
    while left > 3:
        if not heap:
            return None
        _, i, ver = heapq.heappop(heap)
        if not alive[i] or ver != version[i]:
            continue
        p, q = prv[i], nxt[i]
        a, b, c = ids[p], ids[i], ids[q]
        if a == c or c in adj.get(a, ()) or len({a, b, c}) < 3 or tuple(sorted((a, b, c))) in tris:
            continue  # blocked until a neighbour changes (which pushes it again)
        out.append((a, b, c))
        adj.setdefault(a, set()).add(c)
        adj.setdefault(c, set()).add(a)
        alive[i] = False
        nxt[p], prv[q] = q, p
        left -= 1
        for j in (p, q):
            version[j] += 1
            heapq.heappush(heap, (angle(j), j, version[j]))
    i = alive.index(True)
    last = (ids[prv[i]], ids[i], ids[nxt[i]])
    if len(set(last)) < 3 or tuple(sorted(last)) in tris:
        return None
    out.append(last)
    return out


def _open_message(
    name: str, f: np.ndarray, n: int, loops: np.ndarray, options: RepairOptions, fins: np.ndarray
) -> str:
    total = int(loops.sum())
    if not options.fill_holes:
        why = "hole filling is off (--no-fill-holes)"
    else:
        why = (
            f"the largest has {int(loops[0]):,} edges (--max-hole-edges {options.max_hole_edges:,})"
            if loops[0] > options.max_hole_edges
            else "closing them would repeat an existing edge or face"
        )
    msg = (
        f"mesh {name!r}: {_plural(total, 'boundary edge')} remain open in "
        f"{_plural(len(loops), 'hole')}; {why}"
    )
    fa, fb, _, topo = _face_adjacency(f, n)
    ncomp, lab = _edge_components(len(f), fa, fb)
    edge_face = np.empty(len(topo.edges), np.int64)
    edge_face[topo.halfedge_edge] = np.repeat(np.arange(len(f)), 3)
    open_parts = np.unique(lab[edge_face[topo.face_count == 1]])
    sheets = np.bincount(lab, minlength=ncomp)[open_parts]
    msg += f"; {len(open_parts):,} of {_plural(ncomp, 'part')} still open"
    n_fins = int(np.isin(open_parts, lab[fins]).sum())
    if n_fins:
        msg += (
            f" ({n_fins:,} of them cut off a non-manifold edge: "
            f"{'a fin' if n_fins == 1 else 'fins'} without thickness)"
        )
    if np.all(sheets <= 2):
        msg += (
            ": a part made of a single triangle or a flat sheet has no inside to close; "
            "model it as a solid, or mark the mesh as open (--class open)"
        )
    return msg


def _auto_class(mesh: Mesh, weld_tolerance: float) -> str:
    """'room' when the mesh's largest part encloses negative volume, else 'object'."""
    from .mesh import signed_volumes

    w = weld(mesh.vertices, mesh.faces, weld_tolerance)
    n, labels = connected_components(w.faces, len(w.vertices))
    if n == 0:
        return "object"
    vols = signed_volumes(w.vertices, w.faces, labels, n)
    return "room" if vols[np.argmax(np.abs(vols))] < 0 else "object"


def _orient_parts(
    name: str, v: np.ndarray, f: np.ndarray, n: int, *, room: bool, diag: float
) -> tuple[np.ndarray, int]:
    """Flip closed parts that face the wrong way; refuse parts without volume."""
    fa, fb, _, _ = _face_adjacency(f, n)
    ncomp, lab = _edge_components(len(f), fa, fb)
    vol = signed_volumes(v, f, lab, ncomp)
    flat = np.abs(vol) <= _CHECK_DEFAULTS.volume_tolerance * diag**3
    if flat.any():
        raise RepairError(
            f"mesh {name!r}: {int(flat.sum()):,} of {ncomp:,} closed parts enclose no volume "
            "(flat or folded onto themselves, e.g. a sheet closed by its own back faces); "
            "give them thickness, or mark the mesh as open (--class open)"
        )
    wrong = (vol > 0) if room else (vol < 0)
    if not wrong.any():
        return f, 0
    out = f.copy()
    sel = wrong[lab]
    out[sel] = out[sel][:, [0, 2, 1]]
    return out, int(wrong.sum())


def _manifold_guarantee(name: str, v: np.ndarray, f: np.ndarray, *, room: bool) -> None:
    """RepairError unless manifold3d accepts the mesh as an oriented 2-manifold."""
    manifold3d = _import("manifold3d")
    tri = f[:, ::-1] if room else f  # manifold3d wants outward faces
    # fresh writable C arrays: the bindings refuse read-only or strided ones
    mesh = manifold3d.Mesh64(
        vert_properties=np.array(v, dtype=np.float64, order="C"),
        tri_verts=np.array(tri, dtype=np.uint64, order="C"),
    )
    man = manifold3d.Manifold(mesh)
    status = man.status()
    if status != manifold3d.Error.NoError:
        topo = edge_topology(f, len(v))
        n_open = int(np.count_nonzero(topo.face_count == 1))
        n_nm = int(np.count_nonzero(topo.face_count > 2))
        n_wind = int(np.count_nonzero((topo.face_count == 2) & (topo.winding != 0)))
        detail = (
            f"{n_open:,} edges still open: holes larger than --max-hole-edges?"
            if n_open
            else f"{n_nm:,} non-manifold edges"
            if n_nm
            else f"{n_wind:,} inconsistently wound edges"
            if n_wind
            else "no open, non-manifold or flipped edges found"
        )
        raise RepairError(
            f"mesh {name!r}: manifold3d rejects the result: "
            f"{getattr(status, 'name', status)} ({detail})"
        )
    if man.is_empty():
        raise RepairError(
            f"mesh {name!r}: manifold3d reduces the result to nothing (every part is degenerate)"
        )


def _row_ids(rows: np.ndarray) -> np.ndarray:
    """Group id of every row of a 2-d array (equal rows, equal ids); lexsort, no np.unique."""
    if len(rows) == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort(rows.T[::-1])
    srt = rows[order]
    new = np.empty(len(rows), bool)
    new[0] = True
    np.any(srt[1:] != srt[:-1], axis=1, out=new[1:])
    ids = np.empty(len(rows), np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids


# --------------------------------------------------------------------------
# deviation


def surface_deviation(
    va: np.ndarray,
    fa: np.ndarray,
    vb: np.ndarray,
    fb: np.ndarray,
    *,
    step: float,
    new_b: np.ndarray | None = None,
    max_points: int = 500_000,
) -> tuple[float, float]:
    """Symmetric Hausdorff distance between two triangle surfaces (deterministic).

    Triangles present in both meshes (same three positions, either winding)
    contribute nothing; the others are sampled on a barycentric grid of spacing
    about ``step`` (at most 64 subdivisions per edge, ``max_points`` in all, plus
    each face's edge midpoints, centroid and incentre) and the exact point-to-surface distance
    is taken with pymeshlab, so the result is a lower bound within about
    ``step`` of the true distance, and exactly 0.0 for equal surfaces.

    ``new_b`` marks faces of ``b`` that are new surface (hole fillings): they
    are targets for the distance from ``a`` but are measured on their own
    (sampled twice as fine, a fifth of ``max_points``).

    Returns
    -------
    moved : float
        Largest distance from a point of ``a`` to ``b``, or from a point of ``b``
        outside ``new_b`` to ``a``.
    new : float
        Largest distance from a point of the ``new_b`` faces to ``a`` (0.0 if none).
    """
    va, vb = np.asarray(va, np.float64), np.asarray(vb, np.float64)
    fa, fb = np.asarray(fa, np.int64), np.asarray(fb, np.int64)
    new = np.zeros(len(fb), bool) if new_b is None else np.asarray(new_b, bool)
    only_a, only_b = _unshared_faces(va, fa, vb, fb)
    only_b &= ~new
    if not only_a.any() and not only_b.any() and not new.any():
        return 0.0, 0.0
    if len(fa) == 0 or len(fb) == 0:
        return float("inf"), float("inf") if new.any() else 0.0
    lo = np.minimum(va.min(axis=0), vb.min(axis=0))
    hi = np.maximum(va.max(axis=0), vb.max(axis=0))
    centre = (lo + hi) * 0.5
    va, vb = va - centre, vb - centre
    reach = float(np.linalg.norm(hi - lo)) * 2 + 1.0
    moved = added = 0.0
    if only_a.any():
        moved = _distance_to(_sample(va, fa[only_a], step, max_points), vb, fb, reach)
    if only_b.any():
        moved = max(moved, _distance_to(_sample(vb, fb[only_b], step, max_points), va, fa, reach))
    if new.any():  # sampled twice as fine: the number is reported as it is
        added = _distance_to(_sample(vb, fb[new], step / 2, max_points // 5), va, fa, reach)
    return moved, added


def _unshared_faces(
    va: np.ndarray, fa: np.ndarray, vb: np.ndarray, fb: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the faces of each mesh whose three positions are not a face of the other."""
    if len(fa) == 0 or len(fb) == 0:
        return np.ones(len(fa), bool), np.ones(len(fb), bool)
    pid = _row_ids(np.concatenate([va, vb]) + 0.0)
    pa = np.sort(pid[: len(va)][fa], axis=1)
    pb = np.sort(pid[len(va) :][fb], axis=1)
    fid = _row_ids(np.concatenate([pa, pb]))
    ia, ib = fid[: len(fa)], fid[len(fa) :]
    return ~np.isin(ia, ib), ~np.isin(ib, ia)


def _sample(v: np.ndarray, f: np.ndarray, step: float, max_points: int) -> np.ndarray:
    tri = v[f]
    longest = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2).max(axis=1)
    k = np.clip(np.ceil(longest / step) if step > 0 else 64, 1, 64).astype(np.int64)
    while int(((k + 1) * (k + 2) // 2).sum()) > max_points and k.max() > 1:
        k = np.maximum(1, k // 2)
    pts = []
    for kk in np.unique(k).tolist():
        i, j = np.meshgrid(np.arange(kk + 1), np.arange(kk + 1), indexing="ij")
        m = (i + j) <= kk
        w1, w2 = i[m] / kk, j[m] / kk
        w = np.stack([1 - w1 - w2, w1, w2], axis=1)  # (p, 3)
        t = tri[k == kk]
        pts.append(np.einsum("pc,tcx->tpx", w, t).reshape(-1, 3))
    # edge midpoints, the centroid and the incentre (where a filled hole is furthest
    # from its rim: the middle of a diagonal, the centre of a triangle)
    pts.append(((tri + tri[:, [1, 2, 0]]) * 0.5).reshape(-1, 3))
    pts.append(tri.mean(axis=1))
    opposite = np.linalg.norm(tri[:, [2, 0, 1]] - tri[:, [1, 2, 0]], axis=2)
    total = opposite.sum(axis=1, keepdims=True)
    wi = np.divide(opposite, total, out=np.full_like(opposite, 1 / 3), where=total > 0)
    pts.append(np.einsum("tc,tcx->tx", wi, tri))
    return np.concatenate(pts)


def _distance_to(points: np.ndarray, v: np.ndarray, f: np.ndarray, reach: float) -> float:
    pymeshlab = _import("pymeshlab")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(points)))
    ms.add_mesh(
        pymeshlab.Mesh(
            vertex_matrix=np.ascontiguousarray(v),
            face_matrix=np.ascontiguousarray(f, dtype=np.int32),
        )
    )
    ms.compute_scalar_by_distance_from_another_mesh_per_vertex(
        measuremesh=0, refmesh=1, signeddist=False, maxdist=pymeshlab.PureValue(reach)
    )
    d = np.asarray(ms.mesh(0).vertex_scalar_array(), dtype=np.float64)
    return float(np.abs(d).max()) if d.size else 0.0


def _import(module: str):
    try:
        return __import__(module)
    except ImportError as exc:  # pragma: no cover - both are hard dependencies
        raise MissingDependencyError(
            f"repair needs {module} (pip install {module}): {exc}"
        ) from None
