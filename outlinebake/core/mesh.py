"""Mesh and scene data, the mesh contract, and the array helpers every rule shares.

A :class:`Mesh` is a triangle mesh: ``vertices : (n, 3) float64`` and
``faces : (m, 3) int64``. A :class:`Scene` is a list of :class:`Node` objects
(name path, 4x4 world transform, index of the mesh they draw) and the meshes
they use; a mesh drawn by several nodes (instancing) is held once.

Readers build meshes without judging them, so that ``check`` can report NaN
coordinates or bad indices as findings; operations that compute geometry call
:func:`require_valid` first, which raises :class:`~outlinebake.errors.InputError`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError

log = logging.getLogger(__name__)

MeshClass = str  #: "object" (closed, outward), "room" (closed, inward) or "open"
MESH_CLASSES = ("object", "room", "open", "auto")


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh.

    Attributes
    ----------
    name : str
        Name of the mesh as the source file spells it.
    vertices : (n, 3) float64, read-only
        Positions in the mesh's own (object) space. May hold non-finite
        values when read from a broken file; see :func:`require_valid`.
    faces : (m, 3) int64, read-only
        Vertex indices of each triangle, counter-clockwise seen from outside
        (right-handed). May be out of range when read from a broken file.
    metadata : mapping
        Free-form, JSON-serialisable facts about the mesh (provenance, class).
    attributes : mapping of str to (n, k) arrays, read-only
        Extra per-vertex data written by the glTF/USD writers, keyed by glTF
        attribute name: ``NORMAL`` (unit), ``COLOR_0``, or custom names that
        start with an underscore (``_OUTLINE_OFFSET``).
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    metadata: Mapping[str, Any] = field(default_factory=dict)
    attributes: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3:
            raise InputError(f"mesh {self.name!r}: vertices must have shape (n, 3), got {v.shape}")
        if f.size == 0:
            f = f.reshape(0, 3)
        if f.ndim != 2 or f.shape[1] != 3:
            raise InputError(f"mesh {self.name!r}: faces must have shape (m, 3), got {f.shape}")
        if not np.issubdtype(f.dtype, np.integer):
            if f.size and (not np.all(np.isfinite(f)) or np.any(np.mod(f, 1) != 0)):
                raise InputError(f"mesh {self.name!r}: face indices must be integers")
        object.__setattr__(self, "vertices", _readonly(v))
        object.__setattr__(self, "faces", _readonly(f.astype(np.int64, copy=False)))
        attrs = {}
        for key, value in dict(self.attributes).items():
            a = np.asarray(value)
            a = a.reshape(-1, 1) if a.ndim == 1 else a
            if a.ndim != 2 or len(a) != len(v):
                raise InputError(
                    f"mesh {self.name!r}: attribute {key!r} must have one row per "
                    f"vertex ({len(v)}), got shape {a.shape}"
                )
            attrs[key] = _readonly(a)
        object.__setattr__(self, "attributes", attrs)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def replace(self, **changes: Any) -> Mesh:
        """A copy with some fields changed (the mesh itself is never modified).

        Per-vertex attributes are kept only while the vertex count stays the same.
        """
        kw: dict[str, Any] = {
            "name": self.name,
            "vertices": self.vertices,
            "faces": self.faces,
            "metadata": self.metadata,
            "attributes": self.attributes,
        }
        kw.update(changes)
        if "attributes" not in changes and len(kw["vertices"]) != self.n_vertices:
            kw["attributes"] = {}
        return Mesh(**kw)


def invalid_data(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Rows that break the contract.

    Returns
    -------
    bad_vertices : (k,) int64
        Indices of vertices with a non-finite coordinate.
    bad_faces : (j,) int64
        Indices of faces with an index outside ``[0, n)``.
    """
    v, f, n = mesh.vertices, mesh.faces, mesh.n_vertices
    empty = np.zeros(0, np.int64)
    # one cheap reduction each for the common, valid case
    bad_v = empty if np.isfinite(v.sum()) else np.flatnonzero(~np.all(np.isfinite(v), axis=1))
    if f.size and (f.min() < 0 or f.max() >= n):
        bad_f = np.flatnonzero(np.any((f < 0) | (f >= n), axis=1))
    else:
        bad_f = empty
    return bad_v, bad_f


def valid_part(mesh: Mesh) -> tuple[Mesh, int]:
    """The mesh without the faces that index past its vertices or use a non-finite
    one (:func:`invalid_data`; the check reports them as OB009 and OB008), and how
    many were dropped: ``mesh`` itself when there are none."""
    bad_v, bad_f = invalid_data(mesh)
    if not len(bad_v) and not len(bad_f):
        return mesh, 0
    f = np.asarray(mesh.faces, np.int64)
    ok = np.ones(len(f), bool)
    ok[bad_f] = False
    finite = np.ones(mesh.n_vertices, bool)
    finite[bad_v] = False
    ok[ok] = finite[f[ok]].all(axis=1)
    v, f = drop_unused(np.asarray(mesh.vertices, np.float64), f[ok])
    return Mesh(mesh.name, v, f), int((~ok).sum())


def require_valid(mesh: Mesh, *, what: str = "mesh") -> None:
    """Raise :class:`InputError` unless every coordinate is finite and every index in range."""
    bad_v, bad_f = invalid_data(mesh)
    if bad_v.size:
        raise InputError(
            f"{what} {mesh.name!r}: {bad_v.size} vertices have non-finite coordinates "
            f"(first: vertex {int(bad_v[0])}); fix the source or run 'outlinebake check'"
        )
    if bad_f.size:
        raise InputError(
            f"{what} {mesh.name!r}: {bad_f.size} faces index past the {mesh.n_vertices} vertices "
            f"(first: face {int(bad_f[0])})"
        )


@dataclass(frozen=True, eq=False)
class Node:
    """One placed instance of a mesh, or a pure transform node (``mesh is None``).

    Attributes
    ----------
    path : str
        Slash-separated name path from the root, e.g. ``"/city/house_01/walls"``.
    transform : (4, 4) float64
        World transform (column vectors: ``world = T @ [x, y, z, 1]``).
    mesh : int or None
        Index into :attr:`Scene.meshes`.
    """

    path: str
    transform: np.ndarray
    mesh: int | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.transform, dtype=np.float64)
        if t.shape != (4, 4):
            raise InputError(f"node {self.path!r}: transform must be 4x4, got {t.shape}")
        object.__setattr__(self, "transform", _readonly(t))

    @property
    def name(self) -> str:
        return self.path.rsplit("/", 1)[-1]

    @property
    def parent_path(self) -> str:
        return self.path.rsplit("/", 1)[0]


@dataclass(frozen=True, eq=False)
class Scene:
    """Meshes and the nodes that place them.

    ``up_axis`` and ``meters_per_unit`` are recorded from the source (USD
    ``upAxis`` / ``metersPerUnit``; glTF is Y-up metres by definition).
    """

    meshes: tuple[Mesh, ...]
    nodes: tuple[Node, ...]
    source: str = ""
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "meshes", tuple(self.meshes))
        object.__setattr__(self, "nodes", tuple(self.nodes))
        for node in self.nodes:
            if node.mesh is not None and not 0 <= node.mesh < len(self.meshes):
                raise InputError(
                    f"node {node.path!r} refers to mesh {node.mesh}, "
                    f"but the scene holds {len(self.meshes)}"
                )

    @classmethod
    def single(cls, mesh: Mesh, source: str = "") -> Scene:
        """A scene of one mesh at the origin."""
        return cls(
            meshes=(mesh,), nodes=(Node("/" + (mesh.name or "mesh"), np.eye(4), 0),), source=source
        )

    def replace(self, **changes: Any) -> Scene:
        """A copy with some fields changed (meshes, nodes, ...), the others kept: its
        source, up axis, units and metadata unless given."""
        return dataclasses.replace(self, **changes)

    def replace_meshes(self, meshes) -> Scene:
        """The same nodes and facts with each mesh replaced (one new mesh per old one)."""
        meshes = tuple(meshes)
        if len(meshes) != len(self.meshes):
            raise InputError(f"replace_meshes: {len(meshes)} meshes for {len(self.meshes)}")
        return self.replace(meshes=meshes)

    def nodes_of(self, mesh_index: int) -> list[Node]:
        """The nodes that draw mesh ``mesh_index`` (in scene order)."""
        return [n for n in self.nodes if n.mesh == mesh_index]

    @property
    def n_faces(self) -> int:
        return sum(m.n_faces for m in self.meshes)

    def flattened(self) -> Mesh:
        """All placed meshes concatenated in world space (for single-mesh formats)."""
        verts, faces, offset = [], [], 0
        for node in self.nodes:
            if node.mesh is None:
                continue
            m = self.meshes[node.mesh]
            v = transform_points(m.vertices, node.transform)
            f = m.faces
            if np.linalg.det(node.transform[:3, :3]) < 0:
                f = f[:, ::-1]
            verts.append(v)
            faces.append(f + offset)
            offset += len(v)
        name = self.meshes[0].name if len(self.meshes) == 1 else "scene"
        if not verts:
            return Mesh(name, np.zeros((0, 3)), np.zeros((0, 3), np.int64))
        return Mesh(name, np.concatenate(verts), np.concatenate(faces))


def transform_points(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Apply a 4x4 (column-vector) transform to ``(n, 3)`` points; returns float64."""
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(transform, dtype=np.float64)
    return p @ t[:3, :3].T + t[:3, 3]


# --------------------------------------------------------------------------
# array helpers shared by check, repair and the outline code


def bounding_box(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max corner over the finite rows; zeros for an empty or all-NaN array."""
    v = np.asarray(vertices, dtype=np.float64)
    finite = v[np.all(np.isfinite(v), axis=1)] if v.size else v
    if finite.size == 0:
        return np.zeros(3), np.zeros(3)
    return finite.min(axis=0), finite.max(axis=0)


def bbox_diagonal(vertices: np.ndarray) -> float:
    """Length of the bounding-box diagonal (the unit of every relative tolerance)."""
    lo, hi = bounding_box(vertices)
    return float(np.linalg.norm(hi - lo))


@dataclass(frozen=True, eq=False)
class Welded:
    """Result of :func:`weld`.

    Attributes
    ----------
    vertices : (k, 3) float64
        One position per welded vertex: the first source vertex of the group.
    faces : (m, 3) int64
        Faces re-indexed to welded vertices (same order as the source faces).
    inverse : (n,) int64
        Welded index of each source vertex.
    first : (k,) int64
        Lowest source index of each welded vertex.
    """

    vertices: np.ndarray
    faces: np.ndarray
    inverse: np.ndarray
    first: np.ndarray


def weld(
    vertices: np.ndarray, faces: np.ndarray, tolerance: float = 1e-6, *, compiled: bool = False
) -> Welded:
    """Merge coincident positions: the one weld of outlinebake.

    Positions are snapped to a grid of cell ``tolerance * diagonal`` around the
    bounding-box centre and vertices in the same cell are merged (``tolerance
    = 0`` merges bit-identical positions only). Deterministic, independent of
    vertex order up to which member represents a group (always the lowest
    index). Two points closer than the tolerance that fall into neighbouring
    cells stay apart; the grid keeps the result transitive and fast.

    Parameters
    ----------
    vertices : (n, 3) float
        Must be finite.
    faces : (m, 3) int
        Must index ``vertices``.
    tolerance : float
        Relative to the bounding-box diagonal.
    compiled : bool
        Group the cells with a compiled hash table (one pass; compiled on first
        use) instead of NumPy's sort: the same result, faster on large meshes
        (from :data:`COMPILED_MIN_FACES` faces; smaller meshes are sorted).
        Where nothing merges, the result's vertices and faces are then read-only
        views of the inputs (no copies); the NumPy path always copies.
    """
    return weld_with_bounds(vertices, faces, tolerance, compiled=compiled)[0]


#: meshes with fewer faces take the NumPy code where a compiled kernel is only a
#: faster way to the same result (the weld's hash table, the one-pass proof that
#: faces form one clean closed surface): a few milliseconds there, where the
#: kernels would cost their compile (seconds, once per machine) on a cold start,
#: as in the README's first bake or a CI runner
COMPILED_MIN_FACES = 20_000


def use_compiled(n_faces: int) -> bool:
    """Whether a mesh of ``n_faces`` takes the compiled fast paths
    (:data:`COMPILED_MIN_FACES`)."""
    return n_faces >= COMPILED_MIN_FACES


def weld_with_bounds(
    vertices: np.ndarray, faces: np.ndarray, tolerance: float = 1e-6, *, compiled: bool = False
) -> tuple[Welded, np.ndarray, np.ndarray]:
    """:func:`weld`, and the bounding box of the welded vertices (zeros where there
    are none). ``compiled`` applies from :data:`COMPILED_MIN_FACES` faces."""
    if compiled and use_compiled(len(faces)) and 0 < len(vertices) < 2**31:
        done = _weld_compiled(vertices, faces, tolerance)
        if done is not None:
            return done
    w = _weld_sorted(vertices, faces, tolerance)
    lo, hi = column_bounds(w.vertices) if len(w.vertices) else (np.zeros(3), np.zeros(3))
    return w, lo, hi


def column_bounds(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``v.min(axis=0), v.max(axis=0)`` of a non-empty (n, c) array, column by column (the
    same values; NumPy reduces one column ~20 times faster than (n, 3) along axis 0)."""
    cols = range(v.shape[1])
    return np.array([v[:, j].min() for j in cols]), np.array([v[:, j].max() for j in cols])


def _input_view(a: np.ndarray, dtype: Any = None) -> np.ndarray:
    """A read-only, C-contiguous view (so every kernel is compiled for one signature)."""
    a = np.ascontiguousarray(a, dtype=dtype).view()
    a.flags.writeable = False
    return a


def _weld_compiled(
    v: np.ndarray, f: np.ndarray, tolerance: float
) -> tuple[Welded, np.ndarray, np.ndarray] | None:
    """The weld by the kernels of :mod:`.kernels.weld`: the grid exactly as
    :func:`_weld_sorted` computes it (min and max are exact: the same box), the cells
    grouped by a hash table in order of first appearance. None where a cell index
    does not fit an int64 (the sorted weld copes)."""
    from .kernels.weld import bbox, take_faces, take_rows, weld_groups, weld_keys

    n = len(v)
    v = _input_view(v, np.float64)
    lo, hi = np.empty(3), np.empty(3)
    bbox(v, lo, hi)
    centre = (lo + hi) * 0.5
    cell = tolerance * float(np.linalg.norm(hi - lo))
    keys = np.empty((n, 3), np.int64)
    if not weld_keys(v, _input_view(centre), float(cell), keys):
        return None
    size = 1 << max(int(2 * n - 1).bit_length(), 1)  # >= 2 n slots
    inverse, first = np.empty(n, np.int64), np.empty(n, np.int64)
    groups = weld_groups(
        _input_view(keys), np.full(size, -1, np.int32), np.empty(n, np.int64), inverse, first
    )
    del keys
    f = _input_view(f, np.int64).reshape(-1, 3)
    if groups == n:  # nothing merged
        return Welded(v, f, inverse, first), lo, hi
    first = first[:groups].copy()
    wv, wf = np.empty((groups, 3)), np.empty(f.shape, np.int64)
    take_rows(v, _input_view(first), wv)
    take_faces(f, _input_view(inverse), wf)
    bbox(wv, lo, hi)
    return Welded(wv, wf, inverse, first), lo, hi


def _weld_sorted(vertices: np.ndarray, faces: np.ndarray, tolerance: float) -> Welded:
    """The weld by NumPy's sort (``np.unique`` of the grid cells)."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    if n == 0:
        empty = np.zeros(0, np.int64)
        return Welded(v.reshape(0, 3), f.reshape(0, 3), empty, empty)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = (lo + hi) * 0.5
    diag = float(np.linalg.norm(hi - lo))
    cell = tolerance * diag
    if cell > 0:
        q = np.floor((v - centre) / cell + 0.5).astype(np.int64)
        span = int(np.abs(q).max()) if q.size else 0
        if span < (1 << 20):
            q += 1 << 20
            key = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
            _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        else:
            _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    else:
        rows = np.ascontiguousarray(v + 0.0)  # +0.0 folds -0.0 into 0.0
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1).astype(np.int64)
    # np.unique orders groups by key; renumber in order of first appearance so the
    # welded mesh keeps the source's vertex order (nicer for diffs and locations).
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    first = first[order].astype(np.int64)
    inverse = rank[inverse]
    return Welded(v[first], inverse[f] if f.size else f.reshape(0, 3), inverse, first)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (n, 3) arrays (faster than np.cross for this shape)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-face cross products, relative to the bounding-box centre (float64).

    Returns
    -------
    cross : (m, 3) float64
        ``(v1 - v0) x (v2 - v0)``: twice the area times the unit normal.
    v0 : (m, 3) float64
        First corner of each face, centred (``v0 . cross / 6`` is the face's
        contribution to the enclosed volume).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    lo, hi = v.min(axis=0), v.max(axis=0)
    v = v - (lo + hi) * 0.5
    v0 = v[f[:, 0]]
    return _cross(v[f[:, 1]] - v0, v[f[:, 2]] - v0), v0


def drop_unused(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices some face uses, in their order, and ``faces`` re-indexed to them."""
    used = np.zeros(len(vertices), bool)
    used[faces.reshape(-1)] = True
    return vertices[used], (np.cumsum(used) - 1)[faces]


def repeated_index(faces: np.ndarray) -> np.ndarray:
    """Mask of the faces that name one vertex twice (a point or a line, no triangle)."""
    f = faces
    return (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])


def remove_duplicate_faces(
    f: np.ndarray, n: int, *, cancel_opposite: bool
) -> tuple[np.ndarray, int, np.ndarray]:
    """Keep one face per vertex set, in the winding most copies have.

    Copies of a face are counted +1 (same winding as the first) or -1; with
    ``cancel_opposite`` a set whose count is 0 (an opposite pair: an internal
    wall) is removed entirely. Returns the faces kept (in order), the number
    removed and the indices (into ``f``) of the faces that cancelled.
    """
    if len(f) == 0:
        return f, 0, np.zeros(0, np.int64)
    first, inv, counts = unique_rows(np.sort(f, axis=1), n)
    if np.all(counts == 1):
        return f, 0, np.zeros(0, np.int64)
    sign = np.where(_is_even_rotation(f), 1, -1)
    net = np.bincount(inv, weights=sign, minlength=len(first)).astype(np.int64)
    ref_sign = sign[first]  # winding of the first copy
    want = np.where(net != 0, np.sign(net), ref_sign if not cancel_opposite else 0)
    candidate = sign == want[inv]
    idx = np.flatnonzero(candidate)
    _, pick = np.unique(inv[idx], return_index=True)
    keep = np.zeros(len(f), bool)
    keep[idx[pick]] = True
    cancelled = np.flatnonzero(want[inv] == 0)
    return f[keep], int(len(f) - keep.sum()), cancelled


def _is_even_rotation(f: np.ndarray) -> np.ndarray:
    """True where face ``(a, b, c)`` is a rotation of its sorted vertices."""
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    return ((a < b) & (b < c)) | ((b < c) & (c < a)) | ((c < a) & (a < b))


def surface_area(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Total area of the faces, float64; faces with an index out of range or a
    non-finite vertex count nothing."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    f = f[np.all((f >= 0) & (f < len(v)), axis=1)]
    t = v[f]
    a = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    return float(a[np.isfinite(a)].sum())


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas of triangles, computed relative to the vertices' centre.

    Returns
    -------
    normals : (m, 3) float64
        Unit normal of each face; ``0`` for a face of zero area.
    areas : (m,) float64
        Area of each face.
    """
    cross, _ = face_cross(vertices, faces)
    length = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    normals = np.zeros_like(cross)
    nz = length > 0
    normals[nz] = cross[nz] / length[nz, None]
    return normals, 0.5 * length


@dataclass(frozen=True, eq=False)
class EdgeTopology:
    """Undirected edges of a triangle mesh and how faces use them.

    Attributes
    ----------
    edges : (e, 2) int64
        Unique undirected edges, each row sorted ascending.
    face_count : (e,) int64
        Number of faces using each edge (1: boundary, 2: manifold, 3+: non-manifold).
    winding : (e,) int64
        Sum over the faces of +1 when the face traverses the edge low->high and
        -1 otherwise: 0 on every manifold edge of a consistently wound mesh.
    halfedge_edge : (3m,) int64
        Edge of each half-edge; half-edge ``3*f + k`` runs from corner ``k``
        to corner ``k+1`` of face ``f``.
    order : (3m,) int64
        Half-edges grouped by edge: those of edge ``e`` are
        ``order[start[e]:start[e] + face_count[e]]``, in face order.
    start : (e,) int64
        Offset of each edge's group in ``order``.
    """

    keys: np.ndarray  #: (e,) int64, ``low * n_vertices + high`` of each edge, ascending
    n_vertices: int
    face_count: np.ndarray
    winding: np.ndarray
    halfedge_edge: np.ndarray
    order: np.ndarray
    start: np.ndarray

    @functools.cached_property
    def edges(self) -> np.ndarray:
        n = np.int64(max(self.n_vertices, 1))
        return np.stack([self.keys // n, self.keys % n], axis=1)

    def __len__(self) -> int:
        return len(self.keys)

    def manifold_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For every edge used by exactly two faces: the edge and its two half-edges."""
        two = np.flatnonzero(self.face_count == 2)
        return two, self.order[self.start[two]], self.order[self.start[two] + 1]


def edge_topology(faces: np.ndarray, n_vertices: int) -> EdgeTopology:
    """Build :class:`EdgeTopology` with one sort over the half-edges."""
    f = np.asarray(faces, dtype=np.int64)
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    n = np.int64(max(n_vertices, 1))
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")  # timsort: fast on the runs meshes have
    sk = key[order]
    new = np.empty(len(sk), bool)
    new[:1] = True
    np.not_equal(sk[1:], sk[:-1], out=new[1:])
    start = np.flatnonzero(new)
    counts = np.diff(np.append(start, len(sk)))
    inverse = np.empty(len(sk), np.int64)
    inverse[order] = np.cumsum(new) - 1
    sign = np.where(a < b, 1, -1)
    winding = np.bincount(inverse, weights=sign, minlength=len(start)).astype(np.int64)
    return EdgeTopology(
        sk[start],
        int(n_vertices),
        counts.astype(np.int64),
        winding,
        inverse,
        order,
        start.astype(np.int64),
    )


def unique_rows(rows: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group equal rows of an ``(m, 3)`` int array with entries in ``[0, n)``.

    Returns ``first`` (index of the first row of each group), ``inverse``
    (group of each row) and ``counts``, like ``np.unique(axis=0)`` but with a
    packed integer key where it fits (much faster).
    """
    r = np.asarray(rows, np.int64)
    if n < (1 << 21):
        key = (r[:, 0] << 42) | (r[:, 1] << 21) | r[:, 2]
        _, first, inverse, counts = np.unique(
            key, return_index=True, return_inverse=True, return_counts=True
        )
    else:
        _, first, inverse, counts = np.unique(
            r, axis=0, return_index=True, return_inverse=True, return_counts=True
        )
    return first, inverse.reshape(-1), counts


#: below this many faces :func:`connected_components` hooks roots with NumPy (about
#: 0.03 ms for a box against scipy's 0.17 ms of sparse-matrix set-up, which a level of
#: a thousand props pays several times per mesh); from it, scipy's graph search
_SMALL_GRAPH_FACES = 4096


def _vertex_roots(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """A label per vertex of ``0..n-1``, the same for two vertices exactly when edges
    ``a[k] - b[k]`` connect them: each vertex's root, the smallest vertex of its
    component. Rounds of hooking the larger root of every edge whose ends have
    different roots onto the smaller, each followed by pointer jumping until every
    vertex points at a root (a root's parent only ever decreases: no cycle)."""
    parent = np.arange(n)
    while True:
        ra, rb = parent[a], parent[b]
        apart = ra != rb
        if not apart.any():
            return parent
        ra, rb = ra[apart], rb[apart]
        np.minimum.at(parent, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up


def connected_components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Components of faces connected through shared vertices.

    Returns
    -------
    count : int
        Number of components with at least one face.
    face_labels : (m,) int64
        Component of each face, numbered ``0..count-1`` in order of first face.
    """
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0:
        return 0, np.zeros(0, np.int64)
    rows = np.concatenate([f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 1], f[:, 2]])
    if len(f) < _SMALL_GRAPH_FACES:
        vlabels = _vertex_roots(rows, cols, n_vertices)
    else:
        import scipy.sparse as sp
        from scipy.sparse.csgraph import connected_components as cc

        graph = sp.coo_matrix(
            (np.ones(len(rows), np.int8), (rows, cols)), shape=(n_vertices, n_vertices)
        ).tocsr()
        vlabels = cc(graph, directed=False)[1]
    flabels = vlabels[f[:, 0]]
    uniq, first, inv = np.unique(flabels, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return len(uniq), rank[inv.reshape(-1)].astype(np.int64)


def closed_clean(f: np.ndarray, n: int) -> bool:
    """Whether faces ``f`` (m, 3, int64, C order) on ``n`` vertices form one closed,
    consistently wound, edge- and vertex-manifold surface: the predicate of
    :func:`.kernels.topology.closed_clean_topology` (see there), which decides it
    from :data:`COMPILED_MIN_FACES` faces; smaller meshes are decided by
    :func:`_closed_clean_numpy` (integers only: the same answer, without the
    kernel's compile on a cold start)."""
    if not use_compiled(len(f)):
        return _closed_clean_numpy(f, n)
    from .kernels.topology import closed_clean_topology

    return bool(closed_clean_topology(f, n))


def _closed_clean_numpy(faces: np.ndarray, n: int) -> bool:
    """:func:`closed_clean` by NumPy: every face has three distinct vertices in
    ``[0, n)``; each half-edge ``a -> b`` is the only one from ``a`` to ``b`` and its
    twin ``b -> a`` exists; around every used vertex ``a`` the map from a face's
    half-edge ``a -> b`` to the half-edge ``a -> c`` (``c``: that face's third
    corner) is one cycle (one fan: the kernel walks it); all faces are connected
    through their vertices."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    m = len(f)
    if m == 0 or n <= 0:
        return False
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    if int(f.min()) < 0 or int(f.max()) >= n or bool(((a == b) | (b == c) | (c == a)).any()):
        return False
    src = f.reshape(-1)  # half-edge 3 i + k: corner k to corner k + 1 of face i
    dst = f[:, [1, 2, 0]].reshape(-1)
    key = src * np.int64(n) + dst
    order = np.argsort(key, kind="stable")
    sk = key[order]
    if bool((sk[1:] == sk[:-1]).any()):
        return False  # a repeated half-edge
    pos = np.minimum(np.searchsorted(sk, dst * np.int64(n) + src), len(sk) - 1)
    if not bool((sk[pos] == dst * np.int64(n) + src).all()):
        return False  # a half-edge without its twin
    twin = order[pos]
    h = np.arange(3 * m)
    nxt = twin[h - h % 3 + (h + 2) % 3]  # a -> b, then the twin of c -> a: a -> c
    # the fans: the smallest half-edge of each cycle of nxt (pointer doubling); one
    # cycle per used vertex
    label, step = h, nxt
    reach = 1
    longest = int(np.bincount(src).max())
    while reach < longest:
        label = np.minimum(label, label[step])
        step = step[step]
        reach *= 2
    if len(np.unique(label)) != len(np.unique(src)):
        return False
    return connected_components(f, n)[0] == 1


def signed_volumes(
    vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, count: int
) -> np.ndarray:
    """Signed volume enclosed by each labelled group of faces (divergence theorem).

    Computed relative to the bounding-box centre in float64, so a mesh far from
    the origin loses no precision. Positive for outward (counter-clockwise)
    winding. Only meaningful for closed groups.
    """
    cross, v0 = face_cross(vertices, faces)
    return volumes_from_cross(cross, v0, labels, count)


def volumes_from_cross(
    cross: np.ndarray, v0: np.ndarray, labels: np.ndarray, count: int
) -> np.ndarray:
    """:func:`signed_volumes` from the output of :func:`face_cross` (no second pass)."""
    per_face = np.einsum("ij,ij->i", v0, cross) / 6.0
    return np.bincount(labels, weights=per_face, minlength=count)
