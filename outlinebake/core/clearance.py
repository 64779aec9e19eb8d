"""The proof that an outline shell encloses its surface: the signed clearance of
points inside a shell.

Clearance (:func:`measure_clearance`) is signed: positive inside.

- Inside is where the shell's *winding number* is 1 or more: the count the
  renderer makes (front faces +1, back faces -1), counted exactly along a ray
  (:func:`.spatial.winding`).
- The distance is the exact float64 point-triangle distance (no sampling,
  :func:`.spatial.closest`) to the nearest face that *bounds* the inside:
  winding 0 in front of it (:func:`boundary_faces`). Where the shell crosses
  itself (deep concavities, slots narrower than twice the extent) the sheets
  inside it are left out, found with one ray per face from its centroid; faces
  that cross other faces are kept whatever their front (so near them the
  clearance is a lower bound).
- ``sign="pseudonormal"`` instead takes the side of the nearest feature's
  angle-weighted pseudo-normal (Baerentzen & Aanaes 2005) and the distance to
  the nearest face: the same on a closed shell that does not cross itself,
  wrong near self-intersections (a point nearest to the other wall of a slot
  is still inside), so it is only a cross-check.

:func:`outline_shell <outlinebake.core.outline.outline_shell>` measures its
shells with :func:`assess` (every point, each to a bound) and :func:`prove` (a
closed shell that crosses itself nowhere: the smallest distance and one winding
number per piece of the source), on the source points of a :class:`Source`.

Notes
-----
pymeshlab's point-to-mesh distance was the first choice: it returns
single-precision distances (about 1e-7 relative: not enough for an exact test on
a cube), its sign comes from the nearest face's normal, and it took 24 s for 2 M
points against a 655 k-face sphere shell.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import InputError
from .mesh import Mesh, edge_topology, require_valid, signed_volumes, weld
from .spatial import (
    Points,
    Triangles,
    abs_max,
    centred,
    closest,
    ray_winding,
    self_intersections,
    unit_rows,
    winding,
)
from .topology import check_verdict, proved_clean

log = logging.getLogger(__name__)


class ShellOptions(Protocol):
    """What :func:`prove` and :func:`assess` read of their options (an
    :class:`~outlinebake.core.outline.OutlineOptions`)."""

    @property
    def weld_tolerance(self) -> float: ...

    @property
    def check_self_intersections(self) -> bool: ...


@dataclass
class Attempt:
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
    #: for :func:`measure_min`
    boundary_tris: Any = None
    #: the smallest clearance is measured already (:func:`prove`)
    measured_min: bool = False

    @property
    def min(self) -> float:
        return float(self.clearance.min()) if self.clearance.size else 0.0


#: points from which the source tree is built beside fast-simplification
_BACKGROUND_POINTS = 1 << 16


class Source:
    """The source points (vertices and face centres) around a fixed centre, in a tree.

    With ``background`` (and enough points) the tree is built by one serial kernel
    call in a thread of its own, started here: fast-simplification, which the
    caller runs next, holds Python's lock for its whole run and uses one core, so
    the other one builds the tree meanwhile. ``tree`` waits for it (and so does
    ``pieces``, see :meth:`set_pieces`).
    """

    def __init__(self, points: np.ndarray, centre: np.ndarray, background: bool = False) -> None:
        self.centre = centre
        self._p: np.ndarray | None = None
        self._tree: Points | None = None
        self._pieces: Pieces | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._make_pieces: Any = None
        self._started: threading.Event | None = None
        if not (background and len(points) >= _BACKGROUND_POINTS):
            self._p = points - centre
            self._tree = Points(self._p)
            return
        started = threading.Event()

        def build() -> None:
            try:
                self._p = points - centre  # NumPy lets go of the lock for this
                self._tree = Points(self._p, started=started)
                make = self._make_pieces  # set by then, or built when first asked for
                if make is not None:
                    self._pieces = make()
            except BaseException as exc:  # pragma: no cover - re-raised by .tree
                self._error = exc
                started.set()

        self._thread = threading.Thread(target=build, name="outlinebake-source-tree", daemon=True)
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
    def tree(self) -> Points:
        self._join()
        assert self._tree is not None
        return self._tree

    def set_pieces(self, make: Any) -> None:
        """How to build :attr:`pieces`: the tree's thread does after the tree, if it
        has this by then; else the first :attr:`pieces` does."""
        self._make_pieces = make

    @property
    def pieces(self) -> Pieces:
        """The :class:`Pieces` that ``pieces()`` built (after the tree, in its thread)."""
        self._join()
        if self._pieces is None and self._make_pieces is not None:
            self._pieces = self._make_pieces()
        assert self._pieces is not None
        return self._pieces


class Pieces:
    """The connected pieces of the source surface, for :func:`prove`.

    Faces join through shared welded vertices (pieces that only the weld joins
    are bridged by segments shorter than ``sqrt(3)`` weld cells). ``label``:
    the piece of each source point (vertices, then face centres); ``reps``: one
    point per piece; ``margin``: no point of the surface, nor of a bridge, is
    farther than this from a source point (the largest distance from a face
    centre to its corners, or a weld cell's diagonal).
    """

    def __init__(
        self,
        v: np.ndarray,
        f: np.ndarray,
        wf: np.ndarray,
        n_welded: int,
        inverse: np.ndarray,
        used_idx: np.ndarray,
        cell: float,
    ) -> None:
        from .kernels.topology import first_of_each, source_components

        roots = np.empty(n_welded, np.int64)
        reach = source_components(
            np.ascontiguousarray(v, np.float64),
            np.ascontiguousarray(f, np.int64),
            np.ascontiguousarray(wf, np.int64),
            n_welded,
            roots,
        )
        self.label = np.concatenate([roots[inverse[used_idx]], roots[wf[:, 0]]])
        first = np.empty(len(self.label), np.int64)
        self.reps = first[: first_of_each(self.label, n_welded, first)].copy()
        self.margin = max(reach, math.sqrt(3.0) * cell)


def prove(
    v: np.ndarray,
    f: np.ndarray,
    src: Source,
    pieces: Pieces,
    options: ShellOptions,
    folds: bool,
    inward: bool,
    clearance: float,
    topology: bool | None = None,
    tolerance: float = 0.0,
) -> tuple[Attempt | None, tuple]:
    """A simplified shell proved to clear every source point by ``min_clearance x
    extent`` without measuring each point: the exact smallest distance ``d`` from a
    point to the shell, then one winding number per piece of the source surface.
    ``clearance``: what every point needs (scene units); ``topology``: what
    :func:`.kernels.topology.closed_clean_topology` said of the faces, if known;
    ``tolerance``: of the smallest distance (``closest``'s ``"min"``).

    Where ``d`` exceeds the pieces' margin no piece meets the shell (the distance to
    it is 1-Lipschitz), so every point of a piece has the winding number of its
    representative: all are inside, by ``d`` or more. Only for a shell that is
    closed exactly (:func:`proved_clean`) and crosses and folds nowhere (every face
    bounds the inside); anything else returns ``None`` with what was computed
    (``closed, codes, tree, self-hits``) for :func:`assess`.
    """
    vc = v - src.centre
    closed = proved_clean(v, f, options.weld_tolerance, inward, topology)
    codes: tuple[str, ...] = ()
    if not closed:
        closed, codes = check_verdict(v, f, options.weld_tolerance, inward)
        return None, (closed, codes, None, None)
    tris = Triangles(vc, f)
    hits = self_intersections(tris, f) if options.check_self_intersections else None
    pre = (closed, codes, tris, hits)
    if folds or (hits is not None and len(hits)):
        return None, pre
    d = closest(
        vc, f, src.p, bound="min", tris=tris, pts=src.tree, distance_only=True, tolerance=tolerance
    )[0]
    low = float(d.min()) - tolerance  # no point is nearer than this
    scale = float(abs_max(vc) + abs_max(src.p)) + 1.0
    need = max(pieces.margin * (1.0 + 1e-9) + 1e-12 * scale, clearance)
    if not low > need:
        return None, pre
    wn = ray_winding(tris, src.p[pieces.reps])
    if not np.all(wn >= inside_from(inward)):
        return None, pre
    hits = None if hits is None else np.zeros(0, np.int64)
    return Attempt(
        v, f, 0.0, 0.0, d, True, (), hits, np.ones(len(f), bool), tris, measured_min=True
    ), pre


def assess(
    v: np.ndarray,
    f: np.ndarray,
    src: Source,
    bound: np.ndarray | float,
    options: ShellOptions,
    folded: np.ndarray | None = None,
    folds: bool = False,
    inward: bool = False,
    pre: tuple | None = None,
) -> Attempt:
    """Closedness, self-overlaps and clearance (exact up to ``bound``) of one shell.

    ``folded``: faces known to be folded over (normal against their source
    face); ``folds``: the shell may overlap itself without crossing (its
    unsimplified shell had folded faces), so which faces bound the inside is
    always worked out face by face. ``pre``: ``(closed, codes, tree, self-hits)``
    as :func:`prove` left them (a ``None`` is computed here).
    """
    closed, codes, tris, hits = pre or (None, None, None, None)
    if closed is None:
        closed, codes = check_verdict(v, f, options.weld_tolerance, inward)
    overlap = None
    vc = v - src.centre
    tris = tris or Triangles(vc, f)
    if options.check_self_intersections:
        hits = self_intersections(tris, f) if hits is None else hits
        fold = np.zeros(0, np.int64) if folded is None else folded
        boundary = boundary_faces(vc, f, hits, closed and not folds and len(fold) == 0, inward)
        overlap = np.union1d(np.union1d(hits, fold), np.flatnonzero(~boundary))
    else:
        boundary = np.ones(len(f), bool)
    inside = winding(vc, f, src.p, tris=tris, pts=src.tree) >= inside_from(inward)
    every = bool(boundary.all())
    fb = f if every else f[boundary]
    tb = tris if every else Triangles(vc, fb)
    d = closest(
        vc,
        fb,
        src.p,
        bound=np.broadcast_to(np.asarray(bound, np.float64), (len(src.p),)),
        tris=tb,
        pts=src.tree,
        distance_only=True,
    )[0]
    out = ~inside & ~np.isfinite(d)
    if out.any():  # how far outside: measured to the end
        d[out] = closest(vc, fb, src.p[out], tris=tb, distance_only=True)[0]
    return Attempt(v, f, 0.0, 0.0, np.where(inside, d, -d), closed, codes, overlap, boundary, tb)


def measure_min(att: Attempt, src: Source, tolerance: float = 0.0) -> np.ndarray:
    """Clearances of an attempt with the smallest one measured: exact at its point,
    and no point's clearance more than ``tolerance`` below it (others may stay
    bounds)."""
    c = att.clearance
    if not np.all(c > 0):
        return c  # the outside points are exact already, and smallest
    vc = att.vertices - src.centre
    d = closest(
        vc,
        att.faces[att.boundary],
        src.p,
        bound="min",
        tris=att.boundary_tris,
        pts=src.tree,
        distance_only=True,
        tolerance=tolerance,
    )[0]
    return np.where(np.isfinite(d), d, c)


def inside_from(inward: bool) -> int:
    """Smallest winding number inside a shell: 1 for an object's, 0 for a room's.

    A room's shell faces inward and bounds an unbounded solid: the winding
    number is -1 inside the small box it draws and 0 everywhere else, which
    is where the room's own surface lies (depth-fail counting adds one for
    such an outline for the same reason).
    """
    return 0 if inward else 1


# --- the clearance of any shell ----------------------------------------------


def measure_clearance(
    shell_vertices: np.ndarray,
    shell_faces: np.ndarray,
    points: np.ndarray,
    *,
    sign: str = "winding",
    inward: bool | None = None,
) -> np.ndarray:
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
    vc, pc, _ = centred(v, p)
    if sign == "pseudonormal":
        d, tri, region, q = closest(vc, f, pc)
        normal = _pseudo_normals(vc, f)[tri, region]
        return np.where(np.einsum("ij,ij->i", pc - q, normal) < 0, d, -d)
    if inward is None:
        inward = bool(signed_volumes(v, f, np.zeros(len(f), np.int64), 1)[0] < 0)
    tris = Triangles(vc, f)
    inside = winding(vc, f, pc, tris=tris) >= inside_from(inward)
    boundary = boundary_faces(vc, f, self_intersections(tris, f), inward=inward)
    d = closest(vc, f[boundary], pc, tris=tris if boundary.all() else None, distance_only=True)[0]
    return np.where(inside, d, -d)


def boundary_faces(
    v: np.ndarray,
    f: np.ndarray,
    self_hits: np.ndarray | None,
    simple: bool = False,
    inward: bool = False,
) -> np.ndarray:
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
    n = unit_rows(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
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
        tris = Triangles(v[:, perm], f)  # a cyclic permutation keeps the orientation
        w = ray_winding(tris, centroid[sel][:, perm], exclude=sel)
        front[sel] = w - (n[sel, ax] < 0)
    keep[todo] = front[todo] == (-1 if inward else 0)
    if not keep.any():
        keep[:] = True  # nothing bounds an inside (an inverted shell): nearest sheet
    log.debug("boundary faces: %d of %d (%d cross others)", int(keep.sum()), m, len(self_hits))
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
    n = unit_rows(np.cross(b - a, c - a))
    corners = []
    for p0, p1, p2 in ((a, b, c), (b, c, a), (c, a, b)):
        e1, e2 = p1 - p0, p2 - p0
        corners.append(
            np.arctan2(np.linalg.norm(np.cross(e1, e2), axis=1), np.einsum("ij,ij->i", e1, e2))
        )
    angle = np.stack(corners, axis=1)  # (m, 3)
    vn = np.zeros_like(wv)
    for k in range(3):
        np.add.at(vn, wf[:, k], n * angle[:, k : k + 1])
    topo = edge_topology(wf, len(wv))
    en = np.zeros((len(topo), 3))
    np.add.at(en, topo.halfedge_edge, np.repeat(n, 3, axis=0))
    he = topo.halfedge_edge.reshape(-1, 3)
    return np.stack(
        [n, vn[wf[:, 0]], vn[wf[:, 1]], vn[wf[:, 2]], en[he[:, 0]], en[he[:, 1]], en[he[:, 2]]],
        axis=1,
    )
