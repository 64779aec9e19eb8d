"""Ray-traced ambient occlusion: the ground truth a screen-space AO is judged by.

:func:`raytraced_ao` casts cosine-weighted hemisphere rays from surface points
and counts how many hit the mesh within a radius. Rays go through Embree
(``embreex``, a dependency since the baked self-occlusion of every bake needs
it; ``outlinebake[raytrace]`` still names it), each bounded: Embree
stops a ray a little past the radius (its ``tfar``) instead of finding its first
hit however far away, which is most of the work on a mesh much larger than the
radius (an open terrain, a level). Without Embree, ``allow_slow`` takes
trimesh's pure-Python :class:`trimesh.ray.ray_triangle.RayMeshIntersector`.

Sampling
--------
Each point uses the same ``samples``-point rank-1 (Fibonacci) lattice on the
unit square, ``u_k = ((k + 0.5) / S, frac(k * phi))``, toroidally shifted by a
per-point random offset (a Cranley-Patterson rotation) drawn from
``numpy.random.default_rng(seed)`` in point order, and mapped to a
cosine-weighted hemisphere around the point's normal. Every point's directions
therefore depend only on ``seed`` and its index (never on ``chunk``), each
point's estimate is unbiased, and the stratification keeps its variance well
below that of independent samples.

Precision
---------
Embree works in float32 and trimesh hands it the ray origins as float32, so
everything (mesh and points) is first centred on the mesh's bounding-box
centre in float64: a scene 1e5 units from the origin gives the same answer as
the same scene at the origin. Hit distances are recomputed in float64 from
the hit triangle's plane. The bound Embree is given is the radius plus a margin
far above float32's error there (``_TFAR_SLACK``), so every ray whose first hit
is within the radius in float64 is still found, and the result is the one
unbounded rays give.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..errors import InputError, MissingDependencyError

__all__ = ["has_embree", "raytraced_ao"]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0  # frac(phi): the Fibonacci lattice generator
#: Embree's ray bound: radius x (1 + this) + this x the mesh's diagonal (float32's
#: relative error is about 6e-8: the margin keeps every hit within the radius)
_TFAR_SLACK = 1e-4


def has_embree() -> bool:
    """Whether the Embree ray engine (``embreex``) can be imported.

    Returns
    -------
    bool
        True when ``import embreex`` succeeds.
    """
    try:
        import embreex  # noqa: F401
    except (ImportError, OSError):  # OSError: the wheel's shared library failed to load
        return False
    return True


class _EmbreeFirstHit:
    """The first triangle each ray hits within a bound (Embree's ``tfar``), or -1, in
    float32: the mesh moved to its lowest corner and scaled to a diagonal of 100, as
    trimesh's Embree intersector does (so that no scale strays near float32's limits,
    and a ray hits what it hit through trimesh). A committed Embree scene answers
    queries from several threads at once."""

    threadsafe = True

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, diagonal: float) -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.origin = vertices.min(axis=0)
        self.scale = 100.0 / diagonal
        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=self.scene,
            vertices=np.ascontiguousarray((vertices - self.origin) * self.scale, np.float32),
            indices=np.ascontiguousarray(faces, np.int32),
        )

    def __call__(self, origins: np.ndarray, directions: np.ndarray, bound: float) -> np.ndarray:
        from trimesh.util import unitize

        # the rays rounded as trimesh rounds them: origins to float32, then moved and
        # scaled; directions to float32, then made unit again
        o32 = np.asarray(origins, np.float32).astype(np.float64)
        o = np.ascontiguousarray((o32 - self.origin) * self.scale, np.float32)
        d = np.ascontiguousarray(unitize(np.asarray(directions, np.float32)), np.float32)
        tfar = np.full(len(o), bound * self.scale, np.float32)
        return np.asarray(self.scene.run(o, d, dists=tfar), np.int64)


class _TrimeshFirstHit:
    """The same through trimesh's pure-Python intersector (unbounded rays: the
    caller's float64 distance test applies the bound); one thread at a time."""

    threadsafe = False

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, diagonal: float) -> None:
        import trimesh
        from trimesh.ray.ray_triangle import RayMeshIntersector

        mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
        self.intersector = RayMeshIntersector(mesh)

    def __call__(self, origins: np.ndarray, directions: np.ndarray, bound: float) -> np.ndarray:
        return np.asarray(self.intersector.intersects_first(origins, directions), np.int64)


def _ray_threads(chunks: int) -> int:
    """Threads for ``chunks`` chunks of rays: Embree and NumPy's array work let go of
    the GIL, so the cores trace in parallel; one where the project's parallel kernels
    may not run (bake's pool workers already use the cores,
    :func:`outlinebake.core.kernels.parallel.parallel_ok`)."""
    import numba

    from ..core.kernels.parallel import parallel_ok

    if chunks < 2 or not parallel_ok():
        return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(chunks, cpus, numba.config.NUMBA_NUM_THREADS))


def _intersector_class(allow_slow: bool) -> Any:
    """The first-hit tracer to use: Embree, or trimesh's pure-Python one if allowed."""
    if has_embree():
        return _EmbreeFirstHit
    if not allow_slow:
        raise MissingDependencyError(
            "ray-traced AO needs Embree: pip install 'outlinebake[raytrace]' "
            "(or pass allow_slow=True for trimesh's much slower pure-Python ray tracer)"
        )
    try:
        import rtree  # noqa: F401  (trimesh's ray_triangle needs its R-tree)
    except (ImportError, OSError) as exc:
        raise MissingDependencyError(
            "ray-traced AO needs Embree: pip install 'outlinebake[raytrace]'; the slow "
            f"fallback (allow_slow=True) needs rtree instead (pip install rtree): {exc}"
        ) from exc
    return _TrimeshFirstHit


def _array(x: object, name: str, cols: int, *, integer: bool = False) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 2 or a.shape[1] != cols:
        raise InputError(f"{name} must have shape (N, {cols}), got {a.shape}")
    if integer:
        if a.size and not np.issubdtype(a.dtype, np.integer):
            raise InputError(f"{name} must hold integers, got dtype {a.dtype}")
        return a.astype(np.int64, copy=False)
    if a.size and not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"{name} must be numeric, got dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def _positive_int(x: object, name: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 1:
        raise InputError(f"{name} must be a positive integer, got {x!r}")
    return int(x)


def _onb(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents completing unit normals ``n`` (M, 3) to a right-handed frame.

    Duff et al. 2017, "Building an Orthonormal Basis, Revisited" (branch-free).
    """
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    s = np.copysign(1.0, z)
    a = -1.0 / (s + z)  # |s + z| >= 1
    b = x * y * a
    t = np.stack([1.0 + s * x * x * a, s * b, -s * x], axis=1)
    u = np.stack([b, s + y * y * a, -y], axis=1)
    return t, u


def raytraced_ao(
    vertices: np.ndarray,
    faces: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    *,
    radius: float,
    samples: int = 64,
    seed: int = 0,
    bias: float | None = None,
    chunk: int = 200_000,
    allow_slow: bool = False,
) -> np.ndarray:
    """Ray-traced ambient accessibility of surface points.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3), float
        Mesh positions (world space), finite.
    faces : ndarray, shape (F, 3), int
        Triangle vertex indices into ``vertices``. Winding does not matter:
        back faces occlude too.
    points : ndarray, shape (N, 3), float
        World-space points to evaluate, finite.
    normals : ndarray, shape (N, 3), float
        Their normals (normalised here). A zero or non-finite normal gives
        accessibility 1.0 for that point.
    radius : float
        Occlusion radius: a hit farther than this along the ray does not
        count. Positive and finite.
    samples : int
        Rays per point (>= 1).
    seed : int
        Seed of :func:`numpy.random.default_rng` for the per-point rotation of
        the sample pattern (see the module docstring).
    bias : float, optional
        How far each ray origin is pushed along the normal, to step off the
        surface it sits on. Default ``1e-4 * radius + 1e-6 * diagonal`` where
        ``diagonal`` is the mesh's bounding-box diagonal. Finite, >= 0.
    chunk : int
        Rays per intersector call (``max(1, chunk // samples)`` points at a
        time); bounds memory, never changes the result.
    allow_slow : bool
        Without Embree, use trimesh's pure-Python ray tracer (which needs
        ``rtree``) instead of raising.

    Returns
    -------
    ndarray, shape (N,), float32
        Accessibility ``1 - occluded / samples`` in [0, 1] (1 = unoccluded).

    Raises
    ------
    InputError
        A shape, dtype, index or parameter is invalid, or a vertex or point is
        not finite.
    MissingDependencyError
        ``embreex`` is not importable (``pip install 'outlinebake[raytrace]'``)
        and ``allow_slow`` is false, or the slow fallback's ``rtree`` is
        missing too.
    """
    v, f, p, n = _checked_arrays(vertices, faces, points, normals)
    radius = _checked_radius(radius)
    samples = _positive_int(samples, "samples")
    chunk = _positive_int(chunk, "chunk")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    bias = _checked_bias(bias)

    intersector_cls = _intersector_class(allow_slow)

    count = len(p)
    out = np.ones(count, dtype=np.float64)
    if count == 0:
        return out.astype(np.float32)

    # Per-point toroidal shifts, drawn in point order: chunk-independent.
    shifts = np.random.default_rng(int(seed)).random((count, 2))

    if len(v):
        lo, hi = v.min(axis=0), v.max(axis=0)
        centre = 0.5 * (lo + hi)
        diagonal = float(np.linalg.norm(hi - lo))
    else:
        centre, diagonal = np.zeros(3), 0.0
    if len(f) == 0 or diagonal == 0.0:
        return out.astype(np.float32)  # nothing with any extent to occlude
    if bias is None:
        bias = 1e-4 * radius + 1e-6 * diagonal

    vc = v - centre
    pc = p - centre
    idx, unit = _unit_normals(n)
    if idx.size == 0:
        return out.astype(np.float32)

    first_hit = intersector_cls(vc, f, diagonal)
    bound = radius * (1.0 + _TFAR_SLACK) + _TFAR_SLACK * diagonal
    planes = _Planes(vc[f])

    k = np.arange(samples, dtype=np.float64)
    base = np.stack([(k + 0.5) / samples, np.mod(k * _GOLDEN, 1.0)], axis=1)  # (S, 2)

    per_chunk = max(1, chunk // samples)

    def trace(start: int) -> None:
        sel = idx[start : start + per_chunk]
        nrm = unit[start : start + per_chunk]  # (M, 3)
        m = len(sel)
        dirs = _hemisphere_directions(base, shifts[sel], nrm)
        origins = np.repeat(pc[sel] + bias * nrm, samples, axis=0)

        with np.errstate(all="ignore"):  # third-party internals; our own math is guarded
            hit_tri = first_hit(origins, dirs, bound)
        hit = hit_tri >= 0
        occluded = np.zeros(m * samples, dtype=bool)
        if hit.any():
            occluded[hit] = planes.distance(hit_tri[hit], origins[hit], dirs[hit]) <= radius
        blocked = occluded.reshape(m, samples).sum(axis=1)
        out[sel] = 1.0 - blocked / samples

    # each chunk writes its own points: the same values in any order, on any thread
    starts = range(0, idx.size, per_chunk)
    threads = _ray_threads(len(starts)) if first_hit.threadsafe else 1
    if threads > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads, thread_name_prefix="outlinebake-rays") as pool:
            for _ in pool.map(trace, starts):
                pass
    else:
        for start in starts:
            trace(start)

    return out.astype(np.float32)


def _checked_arrays(
    vertices: object, faces: object, points: object, normals: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`raytraced_ao`'s arrays as float64 / int64, their shapes, finiteness and
    indices checked."""
    v = _array(vertices, "vertices", 3)
    f = _array(faces, "faces", 3, integer=True)
    p = _array(points, "points", 3)
    n = _array(normals, "normals", 3)
    if n.shape != p.shape:
        raise InputError(f"normals has shape {n.shape}, points has {p.shape}")
    if not np.isfinite(v).all():
        raise InputError("vertices hold NaN or infinite coordinates")
    if not np.isfinite(p).all():
        raise InputError("points hold NaN or infinite coordinates")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise InputError(f"faces index outside 0..{len(v) - 1}")
    return v, f, p, n


def _checked_radius(radius: Any) -> float:
    try:
        r = float(radius)
    except (TypeError, ValueError) as exc:
        raise InputError(f"radius must be a number, got {radius!r}") from exc
    if not (np.isfinite(r) and r > 0):
        raise InputError(f"radius must be positive and finite, got {r!r}")
    return r


def _checked_bias(bias: Any) -> float | None:
    if bias is None:
        return None
    try:
        b = float(bias)
    except (TypeError, ValueError) as exc:
        raise InputError(f"bias must be a number, got {bias!r}") from exc
    if not (np.isfinite(b) and b >= 0):
        raise InputError(f"bias must be finite and >= 0, got {b!r}")
    return b


def _unit_normals(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The indices of the usable normals (finite, not zero) and those normals made unit,
    without overflow: divided by their largest component first."""
    finite = np.isfinite(n).all(axis=1)
    peak = np.zeros(len(n))
    peak[finite] = np.abs(n[finite]).max(axis=1)
    idx = np.flatnonzero(peak > 0)
    unit = n[idx] / peak[idx, None]
    unit /= np.sqrt(np.einsum("ij,ij->i", unit, unit))[:, None]  # length in [1, sqrt 3]
    return idx, unit


def _hemisphere_directions(base: np.ndarray, shifts: np.ndarray, nrm: np.ndarray) -> np.ndarray:
    """The (M * S, 3) cosine-weighted ray directions of M points: the lattice ``base``
    (S, 2) rotated by each point's ``shifts`` (M, 2), around its unit normal ``nrm``."""
    m, samples = len(nrm), len(base)
    u = np.mod(base[None, :, :] + shifts[:, None, :], 1.0)  # (M, S, 2)
    r = np.sqrt(u[..., 0])
    phi = 2.0 * np.pi * u[..., 1]
    lx, ly = r * np.cos(phi), r * np.sin(phi)
    lz = np.sqrt(np.maximum(1.0 - u[..., 0], 0.0))
    t_axis, b_axis = _onb(nrm)
    return (
        lx[..., None] * t_axis[:, None, :]
        + ly[..., None] * b_axis[:, None, :]
        + lz[..., None] * nrm[:, None, :]
    ).reshape(m * samples, 3)


class _Planes:
    """The triangles' planes, for hit distances in float64 (Embree's are float32)."""

    def __init__(self, tri: np.ndarray) -> None:
        self.v0 = tri[:, 0]  # tri: (F, 3, 3)
        e1 = tri[:, 1] - self.v0
        e2 = tri[:, 2] - self.v0
        self.normal = np.cross(e1, e2)  # unnormalised
        self.length = np.sqrt(np.einsum("ij,ij->i", self.normal, self.normal))
        self.centroid = tri.mean(axis=1)

    def distance(self, ht: np.ndarray, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Distance along each ray (origin ``o``, direction ``d``) to its hit triangle ``ht``."""
        pn = self.normal[ht]
        denom = np.einsum("ij,ij->i", d, pn)
        num = np.einsum("ij,ij->i", self.v0[ht] - o, pn)
        flat = np.abs(denom) > 1e-12 * self.length[ht]
        dist = np.empty(len(ht))
        dist[flat] = num[flat] / denom[flat]
        # Edge-on or degenerate triangle: distance to its centroid along the ray.
        dist[~flat] = np.einsum("ij,ij->i", self.centroid[ht[~flat]] - o[~flat], d[~flat])
        return dist
