"""The same closed outline with fewer faces: coplanar faces merged.

An outline is drawn every frame (its faces are the count pass's work), and the
outlines the ladder builds carry their source's tessellation: a box room
tessellated into a grid gives a shell whose walls are grids too, though each wall
is one plane. :func:`merge_coplanar` removes what the solid does not need, and
nothing else: fast-simplification's lossless mode collapses an edge only where the
quadric error is zero, that is where every face around the moving vertex keeps its
plane (a vertex inside a flat region moves within it; one on a straight crease
moves along the crease; a corner does not move). The solid (the winding number
at every point off the surface), every clearance and every pixel's count stay the
same. Where slabs touch themselves they hold coincident faces facing apart, which
bound nothing; the collapses may move how far such a pair reaches, which changes
the surface's area but not the solid.

Because that argument rests on another library's arithmetic, the result is only
taken when checks show it is the same surface (:func:`surface_deviation`): the same
closed topology (every edge shared by two faces that run it opposite ways; the same
components and Euler characteristic; one closed manifold stays one), every
component's signed volume within rounding, the same winding number just off every
face of both, and every vertex of each surface within ``tolerance`` of the other.
Otherwise the outline is kept as it is. Everything here is data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import (
    Mesh,
    closed_clean,
    connected_components,
    drop_unused,
    edge_topology,
    face_normals,
    repeated_index,
    signed_volumes,
    surface_area,
)
from .topology import edges_closed

#: how far (of the bounding-box diagonal) a vertex of either surface may lie from the
#: other: fast-simplification's zero error is below DBL_EPSILON in squared distance
#: (1.5e-8 of a unit diagonal), so this leaves room for its rounding and no more
TOLERANCE = 1e-7

#: lossless passes at most per part (each after the last removed faces)
ROUNDS = 4

#: fewer faces than this are not worth a pass (a 12-triangle box is already its planes)
MIN_FACES = 16


def _euler(f: np.ndarray) -> int:
    """V - E + F of a closed surface (E = 3F / 2)."""
    return int(len(np.unique(f)) - 3 * len(f) // 2 + len(f))


#: how far off a face (of the part's diagonal) the winding numbers are compared
NEAR = 1e-4


def _probes(v: np.ndarray, f: np.ndarray, step: float) -> np.ndarray:
    """Points ``step`` off both sides of every face with area, at its centre."""
    n, area = face_normals(v, f)
    ok = area > 0
    centre = v[f[ok]].mean(axis=1)
    return np.concatenate([centre + step * n[ok], centre - step * n[ok]])


def _same_winding_near(v0: np.ndarray, f0: np.ndarray, v1: np.ndarray, f1: np.ndarray) -> bool:
    """Whether both surfaces give the same winding number just off every face of
    either: the solid is the same next to both (a pair of coincident faces facing
    apart, as slabs hold where they touch themselves, winds 0 on both sides, so how
    far such a pair reaches does not matter; a face reaching where the surface is
    not does)."""
    from .coverage import winding_numbers

    step = NEAR * float(np.linalg.norm(v0.max(axis=0) - v0.min(axis=0)))
    p = np.concatenate([_probes(v0, f0, step), _probes(v1, f1, step)])
    return bool(np.array_equal(winding_numbers(v0, f0, p), winding_numbers(v1, f1, p)))


@dataclass(frozen=True, eq=False)
class _Solid:
    """What the checks compare of the closed surface a merge must keep: whether it is
    one clean closed manifold, its parts, Euler characteristic, the parts' signed
    volumes (sorted) and its area."""

    clean: bool
    parts: int
    euler: int
    volumes: np.ndarray
    area: float


def _solid(v: np.ndarray, f: np.ndarray) -> _Solid:
    k, labels = connected_components(f, len(v))
    return _Solid(
        closed_clean(f, len(v)),
        k,
        _euler(f),
        np.sort(signed_volumes(v, f, labels, k)),
        surface_area(v, f),
    )


def surface_deviation(
    v0: np.ndarray,
    f0: np.ndarray,
    v1: np.ndarray,
    f1: np.ndarray,
    tolerance: float,
    reference: _Solid | None = None,
) -> float | None:
    """How far the vertices of each surface lie from the other (scene units) where the
    closed surface ``v1[f1]`` is ``v0[f0]`` re-triangulated by the checks of the module
    docstring, ``tolerance`` (scene units) the most allowed; None where it is not.
    ``reference``: ``_solid(v0, f0)``, when the caller compares several surfaces
    with one."""
    from .spatial import closest

    ref = reference or _solid(v0, f0)
    if not len(f1) or bool(repeated_index(f1).any()):
        return None
    if not edges_closed(edge_topology(f1, len(v1))):
        return None
    if ref.clean and not closed_clean(f1, len(v1)):
        return None
    k1, lab1 = connected_components(f1, len(v1))
    if k1 != ref.parts or _euler(f1) != ref.euler:
        return None
    # the same solid: each component's volume within what moving the surface by the
    # tolerance can change, and the same winding number just off every face of both
    if not _same_winding_near(v0, f0, v1, f1):
        return None
    vol1 = np.sort(signed_volumes(v1, f1, lab1, k1))
    if not np.all(np.abs(vol1 - ref.volumes) <= tolerance * ref.area + 1e-9 * np.abs(ref.volumes)):
        return None
    deviation = 0.0
    for va, fa, vb in ((v0, f0, v1), (v1, f1, v0)):  # each surface's vertices on the other
        d = closest(va, fa, vb, bound=np.full(len(vb), tolerance), distance_only=True)[0]
        if not np.all(np.isfinite(d)):
            return None
        deviation = max(deviation, float(d.max()))
    return deviation


def _merge_part(v0: np.ndarray, f0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """One connected closed part merged: vertices, faces and deviation, or None.

    The lossless mode stops while zero-error collapses are left (a collapse can make
    another possible), so it runs again, up to :data:`ROUNDS` times, while faces go;
    the last result shown to be the same solid as ``v0[f0]`` is kept."""
    import fast_simplification

    lo, hi = v0.min(axis=0), v0.max(axis=0)
    centre = (lo + hi) * 0.5
    scale = float(np.linalg.norm(hi - lo))
    if not scale > 0:
        return None
    reference = _solid(v0, f0)
    # at unit diagonal, so that "zero error" means the same at every scene scale
    pts = np.ascontiguousarray((v0 - centre) / scale, np.float64)
    tris = np.array(f0, np.int64, order="C")
    best = None
    for _ in range(ROUNDS):
        out_p, out_f = fast_simplification.simplify(pts, tris, lossless=True)
        f1 = np.asarray(out_f, np.int64).reshape(-1, 3)
        if len(f1) >= len(tris):
            break
        pts, tris = drop_unused(np.asarray(out_p, np.float64), f1)
        pts, tris = np.ascontiguousarray(pts), np.ascontiguousarray(tris)
        v1 = pts * scale + centre
        deviation = surface_deviation(v0, f0, v1, tris, TOLERANCE * scale, reference)
        if deviation is None:
            break
        best = (v1, tris, deviation)
    return best


def merge_coplanar(mesh: Mesh) -> tuple[Mesh, float] | None:
    """``mesh`` (a closed outline) with its coplanar faces merged, and the largest
    distance (scene units) of a vertex of either from the other (rounding: at most
    :data:`TOLERANCE` of a part's diagonal); None where no face goes.

    Each connected part is merged on its own and kept as it was where the result is
    not shown to be the same solid (:func:`surface_deviation`). The parts keep their
    order; the mesh's name and metadata are kept.
    """
    f0 = np.asarray(mesh.faces, np.int64).reshape(-1, 3)
    v0 = np.asarray(mesh.vertices, np.float64)
    if len(f0) < MIN_FACES or mesh.attributes or not np.all(np.isfinite(v0)):
        return None  # (per-vertex attributes would need merging too)
    if not edges_closed(edge_topology(f0, len(v0))):
        return None  # an open outline (strict, unproven): leave it as it is
    k, labels = connected_components(f0, len(v0))
    verts, faces = [], []
    deviation, base = 0.0, 0
    for c in range(k):
        vc, fc = drop_unused(v0, f0[labels == c])
        merged = _merge_part(vc, fc) if len(fc) >= MIN_FACES else None
        if merged is not None:
            vc, fc, t = merged
            deviation = max(deviation, t)
        verts.append(vc)
        faces.append(fc + base)
        base += len(vc)
    n_faces = sum(len(f) for f in faces)
    if n_faces == len(f0):
        return None
    out = Mesh(mesh.name, np.concatenate(verts), np.concatenate(faces), metadata=mesh.metadata)
    return out, deviation
