"""``check --format html``: one self-contained page with the findings and a WebGL2 view.

Two steps, so that the writer stays a pure function like the other formats:

:func:`report_geometry`
    reads each checked file again and returns, per mesh, its triangles in world
    space (placed by the first node that draws it, as the check's locations are)
    and the *where* of every finding: the open-border, non-manifold and
    wrongly wound edges as line segments, bow-tie vertices and degenerate faces
    as points, the faces of wrongly oriented, flat, duplicated or inconsistently
    wound parts as a list of faces to tint. The report itself keeps only a few
    example locations per finding; the page shows all of them.
:func:`render_html`
    the page: ``outlinebake/web/report.html`` with ``report.js`` and its data
    (base64 float32 / uint32 arrays) inlined.

The finding geometry is recomputed here from the same core functions the
check uses (weld, edge topology, components, volumes) with the same options,
and only for the rules the report holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..core.check import FileReport, MeshReport, Severity
from ..core.mesh import (
    Mesh,
    connected_components,
    edge_topology,
    face_cross,
    transform_points,
    volumes_from_cross,
    weld,
)
from ._report_common import _counts, _findings, display_path
from .html_page import b64, page

__all__ = ["MeshGeometry", "ReportGeometry", "report_geometry", "mesh_geometry", "render_html"]

#: how each rule's locations are drawn
DRAWN_AS = {
    "OB001": "lines",
    "OB002": "lines",
    "OB003": "points",
    "OB004": "faces",
    "OB005": "faces",
    "OB006": "points",
    "OB007": "faces",
    "OB009": "points",
    "OB010": "faces",
    "OB011": "faces",
    "OB012": "points",
}

#: the colour each rule's locations are drawn in (RGB)
COLORS = {
    "OB001": (255, 70, 40),
    "OB002": (230, 40, 230),
    "OB003": (255, 220, 0),
    "OB004": (0, 200, 230),
    "OB005": (150, 80, 255),
    "OB006": (255, 255, 255),
    "OB007": (60, 220, 90),
    "OB009": (255, 0, 0),
    "OB010": (255, 140, 0),
    "OB011": (60, 120, 255),
    "OB012": (170, 255, 120),
}


@dataclass
class Shape:
    """Where one finding is: segments (n, 2, 3), points (n, 3), faces (indices)."""

    lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    faces: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


@dataclass
class MeshGeometry:
    """One mesh in world space: positions (n, 3) float64, faces (m, 3) (invalid faces
    are (0, 0, 0)), and a :class:`Shape` per finding code."""

    positions: np.ndarray
    faces: np.ndarray
    shapes: dict[str, Shape]


@dataclass
class ReportGeometry:
    """Per file path, per mesh (in report order) its geometry, or None when the
    file could not be read again."""

    meshes: dict[str, list[MeshGeometry | None]]


def report_geometry(reports: Sequence[FileReport], config) -> ReportGeometry:
    """Read every checked file again and compute where its findings are."""
    from ..errors import OutlinebakeError
    from ..io.registry import read_scene

    out: dict[str, list[MeshGeometry | None]] = {}
    for rep in reports:
        if rep.error is not None:
            continue
        try:
            scene = read_scene(Path(rep.path))
        except OutlinebakeError:
            out[rep.path] = [None] * len(rep.meshes)
            continue
        options = config.check_options_for(Path(rep.path))
        meshes: list[MeshGeometry | None] = []
        for i, mrep in enumerate(rep.meshes):
            if i >= len(scene.meshes):
                meshes.append(None)
                continue
            nodes = scene.nodes_of(i)
            transform = nodes[0].transform if nodes else np.eye(4)
            meshes.append(
                mesh_geometry(
                    scene.meshes[i],
                    mrep,
                    transform,
                    weld_tolerance=options.weld_tolerance,
                    area_tolerance=options.area_tolerance,
                    volume_tolerance=options.volume_tolerance,
                )
            )
        out[rep.path] = meshes
    return ReportGeometry(out)


def _components_parity(fk: np.ndarray, topo) -> np.ndarray:
    """A face's side in a 2-colouring of its part where faces across a consistently
    wound edge share a side and faces across a flipped edge do not: the faces
    wound against the rest of their part are the smaller side."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    m = len(fk)
    _, h1, h2 = topo.manifold_pairs()
    a, b = fk.reshape(-1), fk[:, [1, 2, 0]].reshape(-1)
    same_dir = (a[h1] < b[h1]) == (a[h2] < b[h2])  # both run low->high: opposite windings
    f1, f2 = h1 // 3, h2 // 3
    # nodes (face, side): side 0 at f, side 1 at f + m
    rows = np.concatenate([f1, f1 + m])
    cols = np.concatenate([np.where(same_dir, f2 + m, f2), np.where(same_dir, f2, f2 + m)])
    g = sp.coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(2 * m, 2 * m))
    _, lab = cc(g.tocsr(), directed=False)
    return lab[:m] <= lab[m:]


def mesh_geometry(
    mesh: Mesh,
    report: MeshReport,
    transform: np.ndarray,
    *,
    weld_tolerance: float = 1e-6,
    area_tolerance: float = 1e-12,
    volume_tolerance: float = 1e-9,
) -> MeshGeometry:
    """World-space triangles of ``mesh`` and where each of ``report``'s findings is."""
    v = np.asarray(mesh.vertices, np.float64)
    f = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    finite_v = np.all(np.isfinite(v), axis=1)
    ok_f = np.all((f >= 0) & (f < len(v)), axis=1)
    ok_f[ok_f] = np.all(finite_v[f[ok_f]], axis=1)
    world = transform_points(np.where(finite_v[:, None], v, 0.0), transform)
    drawn = np.where(ok_f[:, None], f, 0)
    codes = {x.code for x in _findings(report)}
    shapes: dict[str, Shape] = {}
    wanted = codes & set(DRAWN_AS)
    if not wanted:
        return MeshGeometry(world, drawn, shapes)

    def centroids(face_ids: np.ndarray) -> np.ndarray:
        return world[drawn[face_ids]].mean(axis=1) if len(face_ids) else np.zeros((0, 3))

    if "OB009" in wanted:  # faces with an index past the vertices: their valid corners
        bad = np.flatnonzero(~np.all((f >= 0) & (f < len(v)), axis=1))
        pts = []
        for j in bad:
            idx = f[j][(f[j] >= 0) & (f[j] < len(v))]
            idx = idx[finite_v[idx]]
            pts.append(world[idx].mean(axis=0) if len(idx) else np.zeros(3))
        shapes["OB009"] = Shape(points=np.array(pts).reshape(-1, 3))
    if not ok_f.all() or not finite_v.all() or not len(f):
        return MeshGeometry(world, drawn, shapes)  # the check skipped the geometric rules

    w = weld(v, f, weld_tolerance)
    wv = transform_points(w.vertices, transform)
    wf = w.faces
    diag = float(np.linalg.norm(w.vertices.max(axis=0) - w.vertices.min(axis=0)))
    repeated = (wf[:, 0] == wf[:, 1]) | (wf[:, 1] == wf[:, 2]) | (wf[:, 2] == wf[:, 0])
    cross, v0 = face_cross(w.vertices, wf)
    tiny = np.einsum("ij,ij->i", cross, cross) <= (2.0 * area_tolerance * diag * diag) ** 2
    if "OB006" in wanted:
        shapes["OB006"] = Shape(points=centroids(np.flatnonzero(repeated | tiny)))
    face_ids = np.flatnonzero(~repeated)
    fk = wf[face_ids]
    if not len(fk):
        return MeshGeometry(world, drawn, shapes)
    topo = edge_topology(fk, len(w.vertices))
    count = topo.face_count
    segs = lambda sel: wv[topo.edges[sel]]  # noqa: E731
    if "OB001" in wanted:
        shapes["OB001"] = Shape(lines=segs(count == 1))
    if "OB002" in wanted:
        shapes["OB002"] = Shape(lines=segs(count > 2))
    flipped = (count == 2) & (topo.winding != 0)
    if "OB004" in wanted:
        side = _components_parity(fk, topo)
        n_comp, labels = connected_components(fk, len(w.vertices))
        ones = np.bincount(labels, weights=side, minlength=n_comp)
        sizes = np.bincount(labels, minlength=n_comp)
        minority = (ones < sizes - ones)[labels]  # per part: the smaller side is wrong
        wrong = np.where(minority, side, ~side)
        # only parts that hold a flipped edge
        bad_part = np.zeros(n_comp, bool)
        edge_face = np.empty(len(topo), np.int64)
        edge_face[topo.halfedge_edge] = np.repeat(np.arange(len(fk)), 3)
        bad_part[labels[edge_face[flipped]]] = True
        shapes["OB004"] = Shape(lines=segs(flipped), faces=face_ids[wrong & bad_part[labels]])
    if "OB003" in wanted:
        from ..core.check import bowtie_vertices

        shapes["OB003"] = Shape(points=wv[bowtie_vertices(fk, topo, len(w.vertices))])
    if wanted & {"OB005", "OB011", "OB012", "OB007"}:
        n_comp, labels = connected_components(fk, len(w.vertices))
        if "OB012" in wanted:
            sums = np.zeros((n_comp, 3))
            np.add.at(sums, labels, world[drawn[face_ids]].mean(axis=1))
            shapes["OB012"] = Shape(points=sums / np.bincount(labels, minlength=n_comp)[:, None])
        edge_face = np.empty(len(topo), np.int64)
        edge_face[topo.halfedge_edge] = np.repeat(np.arange(len(fk)), 3)
        open_comp = np.zeros(n_comp, bool)
        open_comp[labels[edge_face[(count != 2) | flipped]]] = True
        volumes = volumes_from_cross(cross[face_ids], v0[face_ids], labels, n_comp)
        closed = ~open_comp
        flat = closed & (np.abs(volumes) <= volume_tolerance * diag**3)
        if "OB011" in wanted:
            shapes["OB011"] = Shape(faces=face_ids[flat[labels]])
        if "OB005" in wanted:
            room = report.mesh_class == "room"
            wrong = closed & ~flat & ((volumes > 0) if room else (volumes < 0))
            shapes["OB005"] = Shape(faces=face_ids[wrong[labels]])
        if "OB007" in wanted:
            key = np.sort(fk, axis=1)
            _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
            inv = inv.reshape(-1)
            dup = first[inv] != np.arange(len(fk))
            shapes["OB007"] = Shape(faces=face_ids[dup])
    if "OB010" in wanted:
        from ..core.check import self_intersecting_faces

        shapes["OB010"] = Shape(faces=face_ids[self_intersecting_faces(w.vertices, fk)])
    return MeshGeometry(world, drawn, shapes)


# ----------------------------------------------------------------------------- page

#: above this many triangles the page also carries a simplified copy of the
#: surfaces, drawn while the camera moves (the findings are always exact)
PROXY_ABOVE = 100_000
PROXY_TRIANGLES = 40_000


def _proxy(positions: np.ndarray, faces: np.ndarray, keep: float) -> tuple[np.ndarray, np.ndarray]:
    """``positions, faces`` simplified to about ``keep`` of the faces (welded first, so
    that UV seams are no borders to the simplifier); small meshes stay as they are."""
    if len(faces) < 64 or keep >= 1.0:
        return positions, faces
    import fast_simplification

    w = weld(positions, faces)
    good = (
        (w.faces[:, 0] != w.faces[:, 1])
        & (w.faces[:, 1] != w.faces[:, 2])
        & (w.faces[:, 2] != w.faces[:, 0])
    )
    lo, hi = w.vertices.min(axis=0), w.vertices.max(axis=0)
    centre = (lo + hi) / 2
    try:
        pts, tris = fast_simplification.simplify(
            np.ascontiguousarray(w.vertices - centre, np.float64),
            np.array(w.faces[good], np.int64, order="C"),
            target_reduction=float(1.0 - keep),
        )
    except Exception:  # noqa: BLE001 - a proxy is only a convenience: keep the mesh
        return positions, faces
    return np.asarray(pts, np.float64) + centre, np.asarray(tris, np.int64).reshape(-1, 3)


def _bounds(points: np.ndarray) -> list[float] | None:
    p = np.asarray(points, np.float64).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if not len(p):
        return None
    return [float(x) for x in np.concatenate([p.min(axis=0), p.max(axis=0)])]


class _Buffers:
    """The page's float32 / uint32 arrays, filled mesh by mesh and finding by finding
    (positions relative to ``origin``), with the ranges each entry points at."""

    def __init__(self, origin: np.ndarray, keep: float) -> None:
        self.origin, self.keep = origin, keep  # keep < 1: also a simplified proxy copy
        self.positions: list[np.ndarray] = []
        self.triangles: list[np.ndarray] = []
        self.lines: list[np.ndarray] = []
        self.points: list[np.ndarray] = []
        self.tints: list[np.ndarray] = []
        self.proxy_pos: list[np.ndarray] = []
        self.proxy_tri: list[np.ndarray] = []
        self.n_vert = self.n_tri = self.n_line = self.n_point = self.n_tint = 0
        self.n_pvert = self.n_ptri = 0

    def add_mesh(self, g: MeshGeometry, me: dict) -> None:
        """The triangles of one mesh (and their proxy); its range and bounds into ``me``."""
        self.positions.append(g.positions - self.origin)
        self.triangles.append(g.faces + self.n_vert)
        me["tris"] = [self.n_tri, len(g.faces)]
        me["bounds"] = _bounds(g.positions - self.origin)
        if self.keep < 1.0:
            pp, pt = _proxy(g.positions - self.origin, g.faces, self.keep)
            self.proxy_pos.append(pp)
            self.proxy_tri.append(pt + self.n_pvert)
            self.n_pvert += len(pp)
            self.n_ptri += len(pt)
        self.n_vert += len(g.positions)
        self.n_tri += len(g.faces)

    def finding_entry(
        self, fnd: Any, g: MeshGeometry | None, mesh_bounds: list[float] | None
    ) -> dict:
        """The page entry of one finding, its drawn shape added to the buffers (``g``: the
        mesh last added with :meth:`add_mesh`, or ``None`` when it has no geometry)."""
        origin = self.origin
        fe: dict = {
            "code": fnd.code,
            "rule": fnd.rule.name,
            "severity": fnd.severity.value,
            "message": fnd.message,
            "count": fnd.count,
            "locations": [
                [float(x) for x in (np.asarray(loc.position) - origin)] for loc in fnd.locations
            ],
            "drawn": DRAWN_AS.get(fnd.code),
        }
        s = g.shapes.get(fnd.code) if g is not None else None
        pts_for_bounds = [np.asarray(fe["locations"]).reshape(-1, 3)]
        if s is not None and g is not None:
            if len(s.lines):
                seg = s.lines.reshape(-1, 3) - origin
                self.lines.append(seg)
                fe["lines"] = [self.n_line, len(seg)]
                self.n_line += len(seg)
                pts_for_bounds.append(seg)
            if len(s.points):
                p = s.points.reshape(-1, 3) - origin
                self.points.append(p)
                fe["points"] = [self.n_point, len(p)]
                self.n_point += len(p)
                pts_for_bounds.append(p)
            if len(s.faces):
                tf = g.faces[s.faces] + (self.n_vert - len(g.positions))
                self.tints.append(tf)
                fe["tints"] = [self.n_tint, len(tf)]
                self.n_tint += len(tf)
                pts_for_bounds.append(g.positions[g.faces[s.faces]].reshape(-1, 3) - origin)
        fe["bounds"] = _bounds(np.concatenate(pts_for_bounds)) or mesh_bounds
        return fe

    def encoded(self) -> dict[str, str]:
        def cat(parts: list[np.ndarray], dtype: Any) -> np.ndarray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros((0, 3), dtype)

        f32, u32 = np.float32, np.uint32
        return {
            "positions": b64(cat(self.positions, f32), f32),
            "triangles": b64(cat(self.triangles, u32), u32),
            "lines": b64(cat(self.lines, f32), f32),
            "points": b64(cat(self.points, f32), f32),
            "tints": b64(cat(self.tints, u32), u32),
            "proxy_positions": b64(cat(self.proxy_pos, f32), f32),
            "proxy_triangles": b64(cat(self.proxy_tri, u32), u32),
        }


def render_html(
    reports: Sequence[FileReport],
    geometry: ReportGeometry | None = None,
    *,
    root: Path | None = None,
    fail_on: Severity = Severity.ERROR,
    title: str = "outlinebake check",
    notes: dict[str, str] | None = None,
) -> str:
    """The whole page as one string: the findings list and the WebGL2 view.

    Without ``geometry`` the page lists the findings and has nothing to draw.
    ``notes`` adds a line under a file (by its report path), e.g. what bake did.
    """
    notes = notes or {}
    geometry = geometry or ReportGeometry({})
    all_pos = [g.positions for gs in geometry.meshes.values() for g in gs if g is not None]
    lo = (
        np.min([p.min(axis=0) for p in all_pos if len(p)], axis=0)
        if any(len(p) for p in all_pos)
        else np.zeros(3)
    )
    hi = (
        np.max([p.max(axis=0) for p in all_pos if len(p)], axis=0)
        if any(len(p) for p in all_pos)
        else np.zeros(3)
    )
    origin = (lo + hi) / 2  # float32 arrays are relative to it: precision far from 0

    total = sum(len(g.faces) for gs in geometry.meshes.values() for g in gs if g is not None)
    buf = _Buffers(origin, PROXY_TRIANGLES / total if total > PROXY_ABOVE else 1.0)
    files = []
    for rep in reports:
        entry: dict = {
            "path": display_path(rep.path, root),
            "error": rep.error,
            "meshes": [],
            "note": notes.get(rep.path),
        }
        geoms = geometry.meshes.get(rep.path, [])
        tri0, ptri0 = buf.n_tri, buf.n_ptri
        for i, m in enumerate(rep.meshes):
            g = geoms[i] if i < len(geoms) else None
            me: dict = {
                "name": m.name,
                "nodes": list(m.nodes),
                "class": m.mesh_class,
                "vertices": m.n_vertices,
                "faces": m.n_faces,
                "findings": [],
            }
            if g is not None:
                buf.add_mesh(g, me)
            for fnd in _findings(m):
                me["findings"].append(buf.finding_entry(fnd, g, me.get("bounds")))
            entry["meshes"].append(me)
        entry["tris"] = [tri0, buf.n_tri - tri0]
        entry["proxy"] = [ptri0, buf.n_ptri - ptri0]
        files.append(entry)

    c = _counts(reports)
    data = {
        "tool": f"outlinebake {__version__}",
        "title": title,
        "fail_on": fail_on.value,
        "counts": c,
        "origin": [float(x) for x in origin],
        "bounds": [float(x) for x in np.concatenate([lo - origin, hi - origin])],
        "files": files,
        # only the rules shown: a rule that is off appears nowhere in the page
        "colors": {
            code: list(COLORS[code])
            for code in sorted(
                {x["code"] for f in files for m in f["meshes"] for x in m["findings"]}
            )
            if code in COLORS
        },
        "buffers": buf.encoded(),
    }
    return page(
        "report.html",
        title=title,
        data=data,
        scripts=["glmath.js", "orbit.js", "report.js"],
        styles=["style.css"],
    )


def sources_report_html(
    paths: Sequence[str],
    config,
    *,
    mesh_class: str | None = None,
    root: Path | None = None,
    title: str = "outlinebake bake",
    notes: dict[str, str] | None = None,
) -> str:
    """Check ``paths`` under ``config`` (``mesh_class`` over every override, as the
    commands' ``--class``) and return the HTML report of them (``bake --report-html``)."""
    import dataclasses

    from ..batch import check_files

    if mesh_class:
        check = dataclasses.replace(config.options("check"), mesh_class=mesh_class)
        config = dataclasses.replace(
            config,
            sections={**config.sections, "check": check},
            overrides=tuple(dataclasses.replace(o, mesh_class=None) for o in config.overrides),
        )
    reports = sorted(check_files([Path(p) for p in paths], config), key=lambda r: r.path)
    return render_html(
        reports,
        report_geometry(reports, config),
        root=root,
        fail_on=config.fail_on,
        title=title,
        notes=notes,
    )
