"""Universal Scene Description (``.usd``, ``.usda``, ``.usdc``, ``.usdz``) through usd-core.

Reading composes the stage (payloads loaded, default variants) and turns
every ``UsdGeom.Mesh`` into a triangle :class:`~outlinebake.core.mesh.Mesh`:

* polygons are triangulated in their own plane with an ear clipper, so
  concave quads and n-gons come out with the polygon's exact area and no
  flipped triangle (:func:`triangulate`);
* ``orientation = "leftHanded"`` is honoured: the winding is reversed so the
  triangles are counter-clockwise (right-handed) like every other reader's;
* native instances (``instanceable``) and ``UsdGeom.PointInstancer`` keep
  their geometry once: each prototype mesh is read a single time and every
  instance is a :class:`~outlinebake.core.mesh.Node` pointing at it.

USD matrices use row vectors (translation in the last row); outlinebake's
are column vectors, so every matrix crossing the boundary is transposed.

Writing produces plain, deterministic layers: one ``Mesh`` (triangles,
``subdivisionScheme = "none"``, right-handed) per placed node, ancestors as
``Xform`` prims, and one ``xformOp:transform`` per node holding its local
matrix. ``.usdz`` is a package around a single crate layer.

``pxr`` is imported inside the functions: it is heavy and only needed here.
"""

from __future__ import annotations

import contextlib
import logging
import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.bakeao import AO_ATTRIBUTE
from ..core.mesh import Mesh, Node, Scene
from ..errors import ReadError, WriteError
from .format import Format

log = logging.getLogger(__name__)

#: the primvar that holds a side-car's baked AO, per vertex (``primvars:ambientOcclusion``)
AO_PRIMVAR = "ambientOcclusion"


def _baked_ao(prim: Any, n_points: int) -> dict[str, np.ndarray] | None:
    """The baked accessibility a side-car's ``<mesh>_ao`` prim carries, as the grey
    ``COLOR_0`` the glTF side-car has (so both read back alike); None without one."""
    attr = prim.GetAttribute("primvars:" + AO_PRIMVAR)
    raw = _get(attr) if attr and attr.IsValid() else None
    if raw is None:
        return None
    values = np.asarray(raw, np.float32).reshape(-1)
    if len(values) != n_points or not np.all(np.isfinite(values)):
        return None
    return {AO_ATTRIBUTE: np.repeat(values[:, None], 3, axis=1)}


__all__ = ["read_usd", "write_usd", "triangulate", "ear_clip", "usd_safe_path", "node_prim_paths"]


# --------------------------------------------------------------------------
# triangulation


def triangulate(
    points: np.ndarray, counts: np.ndarray, indices: np.ndarray, holes: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Triangulate USD-style polygons, keeping each polygon's winding.

    Correct for concave polygons. Triangles pass through; quads get the
    diagonal through their reflex vertex when they have one; convex n-gons
    are fanned; concave n-gons (five or more corners) are projected onto
    their plane (Newell normal) and ear-clipped, the only per-polygon Python
    loop. Everything else is vectorised per polygon size. A polygon whose
    corners cannot be projected (an index out of range, a non-finite
    coordinate, zero area) is fan-triangulated instead, so broken input is
    kept for ``check`` to report rather than crashing here.

    Parameters
    ----------
    points : (n, 3) float
        Vertex positions.
    counts : (f,) int
        Number of vertices of each polygon (``faceVertexCounts``).
    indices : (sum(counts),) int
        Vertex index of each polygon corner (``faceVertexIndices``); may be
        out of range, such indices are kept in the output.
    holes : (h,) int, optional
        Polygons to leave out (``holeIndices``); out-of-range entries are ignored.

    Returns
    -------
    faces : (m, 3) int64
        Triangles in polygon order, wound like their polygon.
    skipped : int
        Number of polygons with fewer than three vertices (left out).

    Raises
    ------
    ValueError
        When ``counts`` holds a negative entry or does not sum to ``len(indices)``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cnt = np.asarray(counts, dtype=np.int64).reshape(-1)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if cnt.size and cnt.min() < 0:
        raise ValueError(f"faceVertexCounts holds a negative count ({int(cnt.min())})")
    total = int(cnt.sum())
    if total != idx.size:
        raise ValueError(
            f"faceVertexCounts sum to {total} but faceVertexIndices holds {idx.size} indices"
        )
    keep = cnt >= 3
    hole = np.zeros(cnt.size, bool)
    if holes is not None and len(holes):
        h = np.asarray(holes, dtype=np.int64).reshape(-1)
        hole[h[(h >= 0) & (h < cnt.size)]] = True
    skipped = int(np.count_nonzero(~keep & ~hole))
    keep &= ~hole

    start = np.cumsum(cnt) - cnt  # first corner of each polygon
    ntri = np.where(keep, cnt - 2, 0)
    tri_start = np.cumsum(ntri) - ntri  # first output triangle of each polygon
    faces = np.empty((int(ntri.sum()), 3), np.int64)

    tri = np.flatnonzero(keep & (cnt == 3))
    if tri.size:
        faces[tri_start[tri]] = idx[start[tri, None] + np.arange(3)]

    for size in np.unique(cnt[keep & (cnt >= 4)]).tolist():
        sel = np.flatnonzero(keep & (cnt == size))
        corners = idx[start[sel, None] + np.arange(size)]  # (k, size)
        local = _triangulate_same_size(pts, corners)  # (k, size-2, 3)
        rows = np.arange(len(sel))[:, None, None]
        faces[tri_start[sel, None] + np.arange(size - 2)] = corners[rows, local]
    return faces, skipped


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (``(..., 3)``), without ``np.cross``'s overhead."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _fan(n: int) -> np.ndarray:
    """Fan triangles ``(0, i, i+1)`` of an ``n``-gon: ``(n-2, 3)`` int64."""
    i = np.arange(1, n - 1)
    return np.stack([np.zeros_like(i), i, i + 1], axis=1)


def _triangulate_same_size(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Triangulate ``k`` polygons of ``c >= 4`` corners each.

    Every polygon is measured in its own plane (Newell normal): the turn at
    each corner is the cross product of its incoming and outgoing edges
    along the normal (negative at a reflex corner). Quads are split along
    the diagonal through their reflex (or straight) corner, else 0-2;
    strictly convex polygons are fanned; the rest are projected to 2-D and
    ear-clipped one by one (the only Python loop). Polygons with an index
    out of range, a non-finite corner or no area are fanned.

    Parameters
    ----------
    points : (n, 3) float64
    corners : (k, c) int64
        Vertex indices of each polygon, in order (may be out of range).

    Returns
    -------
    local : (k, c - 2, 3) int64
        Triangles as corner positions ``0..c-1`` within each row of ``corners``.
    """
    k, c = corners.shape
    local = np.broadcast_to(_fan(c), (k, c - 2, 3)).copy()
    ok = np.all((corners >= 0) & (corners < len(points)), axis=1)
    if not ok.any():
        return local
    p = points[np.where(ok[:, None], corners, 0)]  # (k, c, 3)
    with np.errstate(all="ignore"):  # NaN/inf rows are expected
        d = p - p.mean(axis=1, keepdims=True)
        normal = _cross3(d, np.roll(d, -1, axis=1)).sum(axis=1)  # Newell, (k, 3)
        e_out = np.roll(p, -1, axis=1) - p  # corner i -> i+1
        turn = np.einsum("kci,ki->kc", _cross3(p - np.roll(p, 1, axis=1), e_out), normal)
        length = np.sqrt(np.einsum("ki,ki->k", normal, normal))
        tol = 1e-12 * np.einsum("kci,kci->kc", e_out, e_out).max(axis=1) * length
        valid = ok & np.all(np.isfinite(turn), axis=1) & np.isfinite(length) & (length > 0)
        bent = valid & np.any(turn <= tol[:, None], axis=1)  # a reflex or straight corner
    if c == 4:
        kmin = np.argmin(np.where(bent[:, None], turn, 0.0), axis=1)
        at = np.where(bent, kmin, 0)
        order = (np.arange(4) + at[:, None]) % 4
        return np.stack([order[:, [0, 1, 2]], order[:, [0, 2, 3]]], axis=1)
    rows = np.flatnonzero(bent)
    if rows.size:
        with np.errstate(all="ignore"):
            unit = normal[rows] / length[rows, None]
            axis = np.zeros_like(unit)
            axis[np.arange(len(rows)), np.argmin(np.abs(unit), axis=1)] = 1.0
            u = _cross3(axis, unit)
            u /= np.sqrt(np.einsum("ki,ki->k", u, u))[:, None]
            v = _cross3(unit, u)  # (u, v, normal) right-handed
            xy = np.stack(
                [np.einsum("kci,ki->kc", d[rows], u), np.einsum("kci,ki->kc", d[rows], v)], axis=-1
            )  # counter-clockwise
        for r, poly in zip(rows.tolist(), xy):
            local[r] = _clip(poly)
    return local


#: concave polygons with more corners than this go to manifold3d's triangulator
#: (O(n log n)); the Python ear clipper below is quadratic in the corner count
EAR_CLIP_MAX = 64


def _clip(xy: np.ndarray) -> Any:
    """Triangles of one concave counter-clockwise polygon: ear clipping when it is small,
    manifold3d's sweep-line triangulator when it is large (a 40,000-corner polygon takes
    a fraction of a second, not hours); a fan when neither gives ``n - 2`` triangles."""
    n = len(xy)
    if n <= EAR_CLIP_MAX:
        return ear_clip(xy)
    try:
        import manifold3d

        tris = np.asarray(
            manifold3d.triangulate([np.ascontiguousarray(xy, np.float64)]), np.int64
        ).reshape(-1, 3)
    except Exception:  # noqa: BLE001 - not installed, or it refused the polygon
        tris = np.zeros((0, 3), np.int64)
    if len(tris) == n - 2 and (tris.size == 0 or (tris.min() >= 0 and tris.max() < n)):
        return tris
    log.debug("a concave polygon of %d corners could not be triangulated in its plane; fanned", n)
    return _fan(n)


def ear_clip(xy: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clip a simple counter-clockwise polygon.

    Parameters
    ----------
    xy : (n, 2) float
        Corners in order, counter-clockwise (positive signed area); may be
        concave and may hold collinear corners.

    Returns
    -------
    list of (i, j, k)
        ``n - 2`` counter-clockwise triangles indexing ``xy``. When no proper
        ear exists (a self-intersecting or degenerate polygon) the most convex
        corner is clipped anyway, so the count is always ``n - 2``.
    """
    n = len(xy)
    if n < 3:
        return []
    x = [float(a) for a in xy[:, 0]]
    y = [float(b) for b in xy[:, 1]]
    span = max(max(x) - min(x), max(y) - min(y))
    eps = 1e-12 * span * span  # area tolerance

    def cross(a: int, b: int, c: int) -> float:
        return (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])

    nxt = list(range(1, n)) + [0]
    prv = [n - 1] + list(range(n - 1))
    alive = n
    tris: list[tuple[int, int, int]] = []

    def is_ear(b: int) -> bool:
        a, c = prv[b], nxt[b]
        if cross(a, b, c) <= eps:
            return False
        pa, pb, pc = (x[a], y[a]), (x[b], y[b]), (x[c], y[c])
        p = nxt[c]
        while p != a:
            pp = (x[p], y[p])
            # only non-convex corners can lie inside an ear of a simple polygon;
            # a corner coinciding with the ear's own corners (a bridge) does not block it
            if (
                cross(prv[p], p, nxt[p]) <= eps
                and pp != pa
                and pp != pb
                and pp != pc
                and cross(a, b, p) >= -eps
                and cross(b, c, p) >= -eps
                and cross(c, a, p) >= -eps
            ):
                return False
            p = nxt[p]
        return True

    def clip(b: int) -> None:
        nonlocal alive
        a, c = prv[b], nxt[b]
        tris.append((a, b, c))
        nxt[a], prv[c] = c, a
        alive -= 1

    b, misses = 0, 0
    while alive > 3:
        if is_ear(b):
            nb = nxt[b]
            clip(b)
            b, misses = nb, 0
            continue
        b = nxt[b]
        misses += 1
        if misses >= alive:  # no ear: clip the most convex corner
            best, best_c, p = b, -np.inf, b
            for _ in range(alive):
                cp = cross(prv[p], p, nxt[p])
                if cp > best_c:
                    best, best_c = p, cp
                p = nxt[p]
            b = nxt[best]
            clip(best)
            misses = 0
    tris.append((prv[b], b, nxt[b]))
    return tris


# --------------------------------------------------------------------------
# pxr helpers


_PXR_NS = re.compile(r"pxrInternal_v\d+_\d+(?:_\d+)?__pxrReserved__::")
_PXR_ERR = re.compile(
    r"Error in '[^']*' at line \d+ in file [^\n]*? : '(.*?)'(?=\n\s*Error in|\s*$)", re.S
)


def _pxr_reason(exc: BaseException) -> str:
    """The first (root-cause) message of a ``Tf.ErrorException``, without pxr's decoration."""
    text = str(exc)
    found = _PXR_ERR.findall(text)
    msg = found[0] if found else text
    msg = _PXR_NS.sub("", " ".join(msg.split()))
    return msg or type(exc).__name__


@contextlib.contextmanager
def _diagnostics() -> Iterator[None]:
    """Capture pxr's warnings/status messages into this module's log instead of stderr."""
    from pxr import UsdUtils

    delegate = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        yield
    finally:
        for diag in delegate.TakeUncoalescedDiagnostics():
            log.info("usd: %s", _PXR_NS.sub("", " ".join(str(diag.commentary).split())))
        del delegate


def _col(m: Any) -> np.ndarray:
    """A USD (row-vector) matrix as a column-vector ``(4, 4)`` float64 array."""
    return np.array(m, dtype=np.float64).reshape(4, 4).T


def _get(attr: Any) -> Any:
    """An attribute's default value, else its earliest time sample, else None."""
    from pxr import Usd

    if not attr or not attr.HasValue():
        return None
    value = attr.Get(Usd.TimeCode.Default())
    if value is None and attr.GetNumTimeSamples():
        value = attr.Get(Usd.TimeCode.EarliestTime())
    return value


# --------------------------------------------------------------------------
# reading


@dataclass
class _Entry:
    """One placed mesh, relative to the frame it was collected in."""

    path: str  # node path relative to the frame root ("" for the root itself)
    transform: np.ndarray  # (4, 4) column-vector transform relative to the frame
    mesh: int


class _Reader:
    """State of one :func:`read_usd` call: the stage, the meshes read, per-prototype templates."""

    def __init__(self, path: Path, stage: Any) -> None:
        from pxr import Usd, UsdGeom

        self.path = path
        self.stage = stage
        self.time = Usd.TimeCode.Default()
        self.xforms = UsdGeom.XformCache(self.time)
        self.meshes: list[Mesh] = []
        self.mesh_index: dict[str, int] = {}  # geometry prim path -> mesh index
        self.templates: dict[tuple[str, bool], list[_Entry]] = {}
        self._building: set[tuple[str, bool]] = set()  # templates being collected (cycles)

    # -- geometry ----------------------------------------------------------

    def mesh(self, prim: Any, key: str | None = None) -> int:
        """Index of the mesh held by ``prim`` (a ``UsdGeom.Mesh``), reading it on first use.

        ``key`` identifies the geometry (default: the prim path). Instanceable
        Mesh prims pass their prototype's path, so every instance uses the mesh
        read from the first one (per-instance overrides of the mesh's own
        attributes on an instance prim are not seen).
        """
        key = key or str(prim.GetPath())
        if key in self.mesh_index:
            return self.mesh_index[key]
        from pxr import UsdGeom

        geom = UsdGeom.Mesh(prim)
        where = str(prim.GetPath())
        raw = _get(geom.GetPointsAttr())
        points = (
            np.asarray(raw, dtype=np.float64).reshape(-1, 3)
            if raw is not None
            else np.zeros((0, 3))
        )
        raw = _get(geom.GetFaceVertexCountsAttr())
        counts = (
            np.asarray(raw, dtype=np.int64).reshape(-1)
            if raw is not None
            else np.zeros(0, np.int64)
        )
        raw = _get(geom.GetFaceVertexIndicesAttr())
        indices = (
            np.asarray(raw, dtype=np.int64).reshape(-1)
            if raw is not None
            else np.zeros(0, np.int64)
        )
        raw = _get(geom.GetHoleIndicesAttr())
        holes = np.asarray(raw, dtype=np.int64).reshape(-1) if raw is not None else None
        orientation = str(geom.GetOrientationAttr().Get() or UsdGeom.Tokens.rightHanded)
        try:
            faces, skipped = triangulate(points, counts, indices, holes)
        except ValueError as exc:
            raise ReadError(self.path, f"mesh {where}: {exc}") from None
        if orientation == UsdGeom.Tokens.leftHanded:
            faces = faces[:, [0, 2, 1]]
        if skipped:
            log.warning(
                "%s: mesh %s: skipped %d polygon(s) with fewer than 3 vertices",
                self.path,
                where,
                skipped,
            )
        mesh = Mesh(
            prim.GetName(),
            points,
            faces,
            metadata={"prim_path": where, "orientation": orientation, "skipped_polygons": skipped},
            attributes=_baked_ao(prim, len(points)) or {},
        )
        self.mesh_index[key] = len(self.meshes)
        self.meshes.append(mesh)
        return self.mesh_index[key]

    # -- traversal ---------------------------------------------------------

    def collect(self, root: Any | None, include_root: bool = True) -> list[_Entry]:
        """Placed meshes below ``root`` (the whole stage when ``None``).

        For the stage, entries hold prim paths and world transforms. For a
        prototype root, paths are relative to the root (``""`` for the root
        itself) and transforms relative to the root's own frame, so that an
        instance places them with one matrix product. ``include_root=False``
        leaves the root prim itself out (the root of a native prototype is
        represented by the instance prim).
        """
        from pxr import Usd, UsdGeom

        entries: list[_Entry] = []
        if root is None:
            prims = iter(Usd.PrimRange.Stage(self.stage))
            root_path = ""
        else:
            prims = iter(Usd.PrimRange(root))
            root_path = str(root.GetPath())
        for prim in prims:
            if root is not None and prim == root and not include_root:
                continue
            is_pi = prim.IsA(UsdGeom.PointInstancer)
            is_mesh = not is_pi and prim.IsA(UsdGeom.Mesh)
            is_instance = prim.IsInstance()
            if not (is_pi or is_mesh or is_instance):
                continue
            path, xf = self._place(prim, root, root_path)
            if is_pi:
                entries += self._point_instancer(prim, path, xf)
                prims.PruneChildren()  # prototypes are drawn by the instancer
                continue
            if is_instance:
                proto = prim.GetPrototype()
                if is_mesh:
                    # an instanceable Mesh holds its attributes itself (the prototype
                    # root is typeless and empty); instances of one prototype share
                    # their composition arcs, so they share one mesh
                    entries.append(_Entry(path, xf, self.mesh(prim, key=str(proto.GetPath()))))
                entries += _placed(self.template(proto, include_root=False), path, xf[None])
            elif is_mesh:
                entries.append(_Entry(path, xf, self.mesh(prim)))
        return entries

    def _place(self, prim: Any, root: Any | None, root_path: str) -> tuple[str, np.ndarray]:
        """Node path and transform of ``prim`` in the frame of ``root`` (``None``: world)."""
        if root is None:
            return str(prim.GetPath()), _col(self.xforms.GetLocalToWorldTransform(prim))
        path = str(prim.GetPath())[len(root_path) :]
        if prim == root:
            return path, np.eye(4)
        rel, _resets = self.xforms.ComputeRelativeTransform(prim, root)
        return path, _col(rel)

    def template(self, root: Any, include_root: bool) -> list[_Entry]:
        """:meth:`collect` of a prototype, computed once per prototype."""
        key = (str(root.GetPath()), include_root)
        if key not in self.templates:
            if key in self._building:
                log.warning(
                    "%s: prototype %s instances itself; the cycle is cut", self.path, key[0]
                )
                return []
            self._building.add(key)
            try:
                self.templates[key] = self.collect(root, include_root)
            finally:
                self._building.discard(key)
        return self.templates[key]

    def _point_instancer(self, prim: Any, path: str, xf: np.ndarray) -> list[_Entry]:
        """Entries of every visible instance of a ``UsdGeom.PointInstancer``.

        Instance ``i`` of prototype ``P`` places the meshes of ``P`` (its root
        included) at ``xf @ instance_transform[i] @ mesh-relative-to-P``; the
        instance transform includes ``P``'s own transform. Nodes are named
        ``<instancer>/instance_<i><mesh path relative to P>``.
        """
        from pxr import UsdGeom

        pi = UsdGeom.PointInstancer(prim)
        targets = pi.GetPrototypesRel().GetTargets()
        raw = _get(pi.GetProtoIndicesAttr())
        proto_index = (
            np.asarray(raw, np.int64).reshape(-1) if raw is not None else np.zeros(0, np.int64)
        )
        if proto_index.size == 0:
            return []
        mats = pi.ComputeInstanceTransformsAtTime(
            self.time,
            self.time,
            UsdGeom.PointInstancer.IncludeProtoXform,
            UsdGeom.PointInstancer.IgnoreMask,
        )
        if len(mats) != proto_index.size:
            log.warning(
                "%s: point instancer %s: could not compute its %d instance transforms; skipped",
                self.path,
                path,
                proto_index.size,
            )
            return []
        inst = np.asarray(mats, np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)  # column form
        world = xf @ inst  # (k, 4, 4)
        visible = np.ones(proto_index.size, bool)
        mask = pi.ComputeMaskAtTime(self.time)
        if len(mask) == proto_index.size:
            visible = np.asarray(mask, bool)
        bad = (proto_index < 0) | (proto_index >= len(targets))
        if bad.any():
            log.warning(
                "%s: point instancer %s: %d instance(s) name a prototype that does "
                "not exist; skipped",
                self.path,
                path,
                int(bad.sum()),
            )
        templates: list[list[_Entry]] = []
        placed: list[np.ndarray] = []  # per prototype: (k, t, 4, 4) worlds
        for j, target in enumerate(targets):
            proto = self.stage.GetPrimAtPath(target)
            templates.append(self.template(proto, include_root=True) if proto else [])
            if templates[-1]:
                rel = np.stack([e.transform for e in templates[-1]])  # (t, 4, 4)
                placed.append(world[proto_index == j][:, None] @ rel[None])
            else:
                placed.append(np.zeros((0, 0, 4, 4)))
        # row of each instance within its prototype's block
        rank = np.zeros(proto_index.size, np.int64)
        for j in range(len(targets)):
            rows = np.flatnonzero(proto_index == j)
            rank[rows] = np.arange(rows.size)
        out: list[_Entry] = []
        for i in np.flatnonzero(visible & ~bad).tolist():
            j = int(proto_index[i])
            block = placed[j][rank[i]] if templates[j] else ()
            out += [
                _Entry(f"{path}/instance_{i}{e.path}", w, e.mesh)
                for e, w in zip(templates[j], block)
            ]
        return out

    # -- scene -------------------------------------------------------------

    def scene(self) -> Scene:
        from pxr import UsdGeom

        nodes = [Node(e.path, e.transform, e.mesh) for e in self.collect(None)]
        default = self.stage.GetDefaultPrim()
        return Scene(
            meshes=tuple(self.meshes),
            nodes=tuple(nodes),
            source=str(self.path),
            up_axis=str(UsdGeom.GetStageUpAxis(self.stage)),
            meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(self.stage)),
            metadata={"format": "usd", "default_prim": str(default.GetPath()) if default else None},
        )


def _placed(template: list[_Entry], base_path: str, base: np.ndarray) -> list[_Entry]:
    """``template`` placed under ``base_path`` with transform ``base`` (``(1, 4, 4)``)."""
    if not template:
        return []
    rel = np.stack([e.transform for e in template])  # (t, 4, 4)
    world = base @ rel  # broadcast (t, 4, 4)
    return [_Entry(base_path + e.path, w, e.mesh) for e, w in zip(template, world)]


def read_usd(path: Path) -> Scene:
    """Read a USD stage (any of ``.usd``, ``.usda``, ``.usdc``, ``.usdz``) into a :class:`Scene`.

    The stage is opened with payloads loaded and default variant selections;
    each ``UsdGeom.Mesh`` becomes one :class:`Mesh` (local points, float64;
    triangles counter-clockwise) and each placement of it one :class:`Node`
    with its world transform. Shared prototypes (native instancing, point
    instancers) are read once and referenced by several nodes.

    Raises
    ------
    ReadError
        When the file is empty, cannot be opened or parsed, or a mesh's
        ``faceVertexCounts`` do not match its ``faceVertexIndices``.
    """
    from pxr import Tf, Usd

    path = Path(path)
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise ReadError(
            path,
            "the file name is not valid UTF-8, and USD opens only UTF-8 paths; rename the file",
        ) from None
    try:
        if path.stat().st_size == 0:
            raise ReadError(path, "file is empty")
    except OSError as exc:
        if isinstance(exc, ReadError):
            raise
        raise ReadError(path, exc.strerror or str(exc)) from None
    with _diagnostics():
        try:
            stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
        except Tf.ErrorException as exc:
            raise ReadError(path, f"not a readable USD file: {_pxr_reason(exc)}") from None
        if stage is None:
            raise ReadError(path, "not a readable USD file: USD could not open it")
        try:
            return _Reader(path, stage).scene()
        except (ReadError, MemoryError):
            raise
        except Tf.ErrorException as exc:
            raise ReadError(path, f"corrupt USD data: {_pxr_reason(exc)}") from None
        except Exception as exc:  # noqa: BLE001 - mistyped attributes, bad shapes
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ReadError(path, f"unusable USD data: {reason}") from exc


# --------------------------------------------------------------------------
# writing


_INVALID = re.compile(r"[^A-Za-z0-9_]")


def _safe_name(name: str) -> str:
    """A prim name made a valid USD identifier (ASCII alphanumerics and ``_``, no leading digit)."""
    safe = _INVALID.sub("_", name) or "_"
    return "_" + safe if safe[0].isdigit() else safe


def usd_safe_path(path: str) -> str:
    """A node path made a valid absolute USD prim path.

    Every component is sanitised: characters other than ASCII letters,
    digits and ``_`` become ``_`` and a leading digit gets a ``_`` prefix;
    empty components (``//``, a trailing ``/``) are dropped.

    >>> usd_safe_path("/city/house 01/3d-walls")
    '/city/house_01/_3d_walls'
    """
    parts = [_safe_name(p) for p in str(path).split("/") if p]
    return "/" + "/".join(parts) if parts else "/_"


def node_prim_paths(nodes: Any, *, where: object = "") -> list[str]:
    """The USD prim path of each node: :func:`usd_safe_path`, made unique.

    A node whose sanitised path is already taken (two nodes with one path,
    or names that differ only in characters USD does not allow) gets the
    first free ``_1``, ``_2``... suffix, with a logged warning naming ``where``.
    """
    used: set[str] = set()
    out: list[str] = []
    for node in nodes:
        safe = usd_safe_path(node.path)
        if safe in used:  # two nodes, one prim path: rename
            n = 1
            while f"{safe}_{n}" in used:
                n += 1
            log.warning(
                "%s: node path %s is used twice (as USD %s); writing the second as %s_%d",
                where,
                node.path,
                safe,
                safe,
                n,
            )
            safe = f"{safe}_{n}"
        used.add(safe)
        out.append(safe)
    return out


def _usd_matrix(m: np.ndarray) -> Any:
    """A column-vector ``(4, 4)`` matrix as a USD (row-vector) ``Gf.Matrix4d``."""
    from pxr import Gf

    return Gf.Matrix4d(np.asarray(m, np.float64).T.tolist())


def _nearest_ancestor(path: str, by_path: dict[str, Node]) -> Node | None:
    """The node whose path is the longest proper ancestor of ``path``, if any."""
    parent = path.rsplit("/", 1)[0]
    while parent:
        if parent in by_path:
            return by_path[parent]
        parent = parent.rsplit("/", 1)[0]
    return None


def _local(node: Node, by_path: dict[str, Node]) -> np.ndarray:
    """``inverse(parent world) @ node world``, parent = nearest ancestor node (identity if none)."""
    parent = _nearest_ancestor(node.path, by_path)
    if parent is None:
        return np.asarray(node.transform)
    try:
        inv = np.linalg.inv(parent.transform)
    except np.linalg.LinAlgError:
        log.warning(
            "node %s: the transform of its parent %s is singular; using a pseudo-inverse",
            node.path,
            parent.path,
        )
        inv = np.linalg.pinv(parent.transform)
    return inv @ node.transform


def _define_ancestors(stage: Any, safe: str) -> None:
    """Define an ``Xform`` for every not yet defined ancestor of prim path ``safe``."""
    from pxr import UsdGeom

    parts = safe.strip("/").split("/")[:-1]
    for i in range(1, len(parts) + 1):
        anc = "/" + "/".join(parts[:i])
        prim = stage.GetPrimAtPath(anc)
        if not prim or not prim.IsDefined():
            UsdGeom.Xform.Define(stage, anc)


def _mesh_arrays(mesh: Mesh) -> tuple[Any, Any, Any, Any]:
    """Points, counts, indices and extent of ``mesh`` as Vt arrays (float32 / int32)."""
    from pxr import Gf, Vt

    with np.errstate(over="ignore", invalid="ignore"):  # huge values become inf, as in USD
        pts = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    i32 = np.iinfo(np.int32)
    if faces.size and (faces.min() < i32.min or faces.max() > i32.max):
        raise ValueError(f"mesh {mesh.name!r}: face indices do not fit USD's int32")
    finite = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = (finite.min(axis=0), finite.max(axis=0)) if len(finite) else (np.zeros(3),) * 2
    extent = Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
    return (
        Vt.Vec3fArray.FromNumpy(pts.reshape(-1, 3)),
        Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)),
        Vt.IntArray.FromNumpy(faces.astype(np.int32).reshape(-1)),
        extent,
    )


def write_usd(path: Path, scene: Scene) -> None:
    """Write ``scene`` as USD at exactly ``path``; the suffix picks the encoding.

    ``.usda`` is text, ``.usdc`` and ``.usd`` are crate binary, ``.usdz`` a
    package holding one crate layer. Each node becomes a prim at
    :func:`usd_safe_path` of its path: a triangle ``Mesh`` when it draws a
    mesh (a shared mesh is written at each of its nodes), else an ``Xform``;
    missing ancestors are ``Xform`` prims without transform. A node's
    ``xformOp:transform`` is its world transform relative to the nearest
    ancestor node. The output is deterministic: the same scene gives the
    same bytes.

    Raises
    ------
    WriteError
        When the scene cannot be expressed in USD or the file cannot be written.
    """
    from pxr import Sdf, Tf, Usd, UsdGeom

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".usd", ".usda", ".usdc", ".usdz"):
        raise WriteError(path, f"not a USD suffix: {suffix or '(none)'}")
    up = str(scene.up_axis).upper()
    if up not in ("Y", "Z"):
        raise WriteError(path, f"USD supports upAxis Y or Z, the scene has {scene.up_axis!r}")

    with _diagnostics():
        try:
            layer = Sdf.Layer.CreateAnonymous(".usda")
            stage = Usd.Stage.Open(layer)
            UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
            UsdGeom.SetStageMetersPerUnit(stage, float(scene.meters_per_unit))

            by_path: dict[str, Node] = {}
            for node in scene.nodes:
                by_path.setdefault(node.path, node)
            arrays: dict[int, tuple[Any, Any, Any, Any]] = {}
            root: str | None = None
            for node, safe in zip(scene.nodes, node_prim_paths(scene.nodes, where=path)):
                root = root or "/" + safe.strip("/").split("/")[0]
                _define_ancestors(stage, safe)
                if node.mesh is None:
                    xformable = UsdGeom.Xform.Define(stage, safe)
                else:
                    geom = UsdGeom.Mesh.Define(stage, safe)
                    if node.mesh not in arrays:
                        arrays[node.mesh] = _mesh_arrays(scene.meshes[node.mesh])
                    points, counts, indices, extent = arrays[node.mesh]
                    geom.CreatePointsAttr(points)
                    geom.CreateFaceVertexCountsAttr(counts)
                    geom.CreateFaceVertexIndicesAttr(indices)
                    geom.CreateExtentAttr(extent)
                    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
                    geom.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
                    xformable = geom
                xformable.AddTransformOp().Set(_usd_matrix(_local(node, by_path)))
            if root is not None:
                stage.SetDefaultPrim(stage.GetPrimAtPath(root))

            if suffix == ".usdz":
                _export_usdz(layer, path)
            else:
                fmt = "usda" if suffix == ".usda" else "usdc"
                if not layer.Export(str(path), args={"format": fmt} if suffix == ".usd" else {}):
                    raise WriteError(path, "USD could not write the layer")
        except (Tf.ErrorException, ValueError) as exc:
            reason = _pxr_reason(exc) if isinstance(exc, Tf.ErrorException) else str(exc)
            raise WriteError(path, f"USD could not write the scene: {reason}") from None


def _export_usdz(layer: Any, path: Path) -> None:
    """Package ``layer`` as ``path`` (a ``.usdz``) through a temporary crate file.

    The packaged root layer is always named ``scene.usdc``: writes go through
    temporary file names, and the bytes must not depend on them.
    """
    from pxr import Sdf, UsdUtils

    stem = "scene"
    with tempfile.TemporaryDirectory(prefix="outlinebake-usdz-") as tmp:
        inner = Path(tmp) / f"{stem}.usdc"
        if not layer.Export(str(inner)):
            raise WriteError(path, "USD could not write the packaged layer")
        if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(inner)), str(path)):
            raise WriteError(path, "USD could not create the .usdz package")


#: the formats this backend reads and writes (:mod:`outlinebake.io.registry` registers them)
FORMATS = (
    Format(
        "usd",
        (".usd", ".usda", ".usdc", ".usdz"),
        "Universal Scene Description (usd-core)",
        reader=read_usd,
        writer=write_usd,
    ),
)
