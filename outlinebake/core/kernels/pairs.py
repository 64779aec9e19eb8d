"""The exact triangle-triangle distances of the wrap's certification
(:func:`outlinebake.core.wrap.certify_clearance`).

Exact triangle-triangle distances in float64, pair by pair: 0 where the
triangles cross, else the least of the six vertex-face distances (Ericson's
region test, :func:`.nearest.point_triangle`) and the nine edge-edge
distances (Ericson 5.1.9). The pair kernel first drops the pairs that cannot
come within ``need`` of each other (a ball test on their centroids, then a
plane test each way), as ``certify_clearance`` documents.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import inputs, njit
from .nearest import point_triangle

_TINY = 1e-300


@njit
def _segment_distance(p1, q1, p2, q2):
    """Distance between segments p1q1 and p2q2 (each a (3,) array)."""
    d10, d11, d12 = q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]
    d20, d21, d22 = q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2]
    r0, r1, r2 = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d10 * d10 + d11 * d11 + d12 * d12
    e = d20 * d20 + d21 * d21 + d22 * d22
    f = d20 * r0 + d21 * r1 + d22 * r2
    c = d10 * r0 + d11 * r1 + d12 * r2
    b = d10 * d20 + d11 * d21 + d12 * d22
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > _TINY else 0.0
    t = (b * s + f) / e if e > _TINY else 0.0
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0) if a > _TINY else 0.0
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0) if a > _TINY else 0.0
    if not (math.isfinite(s) and math.isfinite(t)):
        s = 0.0 if not math.isfinite(s) else s
        t = 0.0 if not math.isfinite(t) else t
    x0 = r0 + d10 * s - d20 * t
    x1 = r1 + d11 * s - d21 * t
    x2 = r2 + d12 * s - d22 * t
    return math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit
def _segment_crosses(p, q, tri):
    """Whether segment pq passes through triangle ``tri`` (3, 3), off its plane's edge
    cases (touching within the plane is a distance 0 the other tests find)."""
    a0, a1, a2 = tri[0, 0], tri[0, 1], tri[0, 2]
    e0, e1, e2 = tri[1, 0] - a0, tri[1, 1] - a1, tri[1, 2] - a2
    g0, g1, g2 = tri[2, 0] - a0, tri[2, 1] - a1, tri[2, 2] - a2
    n0, n1, n2 = e1 * g2 - e2 * g1, e2 * g0 - e0 * g2, e0 * g1 - e1 * g0
    dp = n0 * (p[0] - a0) + n1 * (p[1] - a1) + n2 * (p[2] - a2)
    dq = n0 * (q[0] - a0) + n1 * (q[1] - a1) + n2 * (q[2] - a2)
    if not (dp * dq <= 0.0 and dp != dq):
        return False
    t = dp / (dp - dq)
    x0, x1, x2 = p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t, p[2] + (q[2] - p[2]) * t
    pos = 0
    neg = 0
    for m in range(3):
        u = tri[m]
        w = tri[(m + 1) % 3]
        s0, s1, s2 = w[0] - u[0], w[1] - u[1], w[2] - u[2]
        y0, y1, y2 = x0 - u[0], x1 - u[1], x2 - u[2]
        c0, c1, c2 = s1 * y2 - s2 * y1, s2 * y0 - s0 * y2, s0 * y1 - s1 * y0
        side = c0 * n0 + c1 * n1 + c2 * n2
        if side >= 0.0:
            pos += 1
        if side <= 0.0:
            neg += 1
    return pos == 3 or neg == 3


@njit
def triangle_distance(t1, t2, q):
    """Exact distance between triangles ``t1`` and ``t2`` (each (3, 3)); ``q``: a (3,)
    scratch array."""
    best = np.inf
    for a, b in ((t1, t2), (t2, t1)):
        for n in range(3):
            d2, _ = point_triangle(
                a[n, 0],
                a[n, 1],
                a[n, 2],
                b[0, 0],
                b[0, 1],
                b[0, 2],
                b[1, 0],
                b[1, 1],
                b[1, 2],
                b[2, 0],
                b[2, 1],
                b[2, 2],
                q,
            )
            best = min(best, math.sqrt(d2))
    for m in range(3):
        for n in range(3):
            best = min(best, _segment_distance(t1[m], t1[(m + 1) % 3], t2[n], t2[(n + 1) % 3]))
    for a, b in ((t1, t2), (t2, t1)):
        for m in range(3):
            if _segment_crosses(a[m], a[(m + 1) % 3], b):
                return 0.0
    return best


@njit
def _plane_far(t, other, need):
    """Whether ``other`` lies wholly on one side of the plane of ``t``, farther than
    ``need`` with the ball test's slack (relative 1e-9: a pair exactly ``need`` apart
    is not dropped by rounding; False where ``t`` has no area)."""
    e0, e1, e2 = t[1, 0] - t[0, 0], t[1, 1] - t[0, 1], t[1, 2] - t[0, 2]
    g0, g1, g2 = t[2, 0] - t[0, 0], t[2, 1] - t[0, 1], t[2, 2] - t[0, 2]
    n0, n1, n2 = e1 * g2 - e2 * g1, e2 * g0 - e0 * g2, e0 * g1 - e1 * g0
    ln = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not ln > 0.0:
        return False
    lo = np.inf
    hi = -np.inf
    for k in range(3):
        h = (
            (other[k, 0] - t[0, 0]) * n0
            + (other[k, 1] - t[0, 1]) * n1
            + (other[k, 2] - t[0, 2]) * n2
        ) / ln
        lo = min(lo, h)
        hi = max(hi, h)
    far = need * (1 + 1e-9) + 1e-12
    return lo > far or hi < -far


@inputs("t1", "t2")
@njit
def triangle_distances(t1, t2, out):
    """``out[k]``: the exact distance between triangles ``t1[k]`` and ``t2[k]``
    ((k, 3, 3) each)."""
    q = np.empty(3)
    for k in range(t1.shape[0]):
        out[k] = triangle_distance(t1[k], t2[k], q)


@inputs(
    "t1",
    "t2",
    "c1",
    "r1",
    "c2",
    "r2",
    "lo",
    "radius",
    "cell",
    "dims",
    "cls_start",
    "keys",
    "starts",
    "members",
)
@njit
def near_min_grid(
    t1, t2, c1, r1, c2, r2, need, lo, radius, cell, dims, cls_start, keys, starts, members
):
    """The least exact distance between a triangle of ``t1`` and one of ``t2`` over the
    pairs that may come within ``need``: a pair whose centroids ``c`` lie farther apart
    than their radii ``r`` and ``need`` (relative slack 1e-9), or one triangle wholly
    on one side of the other's plane farther than ``need``, cannot, and is skipped
    (``inf`` where every pair is).

    The pairs are found through grids (a sweep along one axis, as this was first
    done, holds in its window every triangle of a band across the shell: quadratic
    on a large closed surface: 203 s of a 243 s bake of a 311k-face scan with a hole,
    benchmarks/large_open.py). ``t2``'s triangles are
    grouped by radius
    (:func:`outlinebake.core.wrap.pair_grid`); group ``g`` has the largest radius
    ``radius[g]`` and a grid of cubes of side ``cell[g]`` from corner ``lo[g]``
    (``dims[g]`` cubes per axis) whose occupied cubes are ``keys[cls_start[g]:
    cls_start[g + 1]]`` (ascending; key ``(i * ny + j) * nz + k``), the cube ``u``
    holding ``members[starts[u]:starts[u + 1]]``. A triangle of ``t1`` visits, per group,
    the cubes that meet the box of half-side its radius + ``radius[g]`` + ``need``
    around its centroid (every pair the ball test keeps: floor is monotone), or,
    where those outnumber the group's occupied cubes, each occupied cube in it."""
    q = np.empty(3)
    best = np.inf
    pair = (t1, t2, c1, r1, c2, r2, need)
    lo_i = np.empty(3, np.int64)
    hi_i = np.empty(3, np.int64)
    for a in range(t1.shape[0]):
        for g in range(radius.shape[0]):
            span = (r1[a] + radius[g] + need) * (1 + 1e-9) + 1e-12
            empty = False
            count = 1
            for ax in range(3):
                i0 = math.floor((c1[a, ax] - span - lo[g, ax]) / cell[g])
                i1 = math.floor((c1[a, ax] + span - lo[g, ax]) / cell[g])
                i0 = max(i0, 0)
                i1 = min(i1, dims[g, ax] - 1)
                if i0 > i1:
                    empty = True
                    break
                lo_i[ax] = i0
                hi_i[ax] = i1
                count *= i1 - i0 + 1
            if empty:
                continue
            k0, k1 = cls_start[g], cls_start[g + 1]
            ny, nz = dims[g, 1], dims[g, 2]
            if count > k1 - k0:
                for u in range(k0, k1):
                    key = keys[u]
                    i, rest = key // (ny * nz), key % (ny * nz)
                    j, k = rest // nz, rest % nz
                    if lo_i[0] <= i <= hi_i[0] and lo_i[1] <= j <= hi_i[1]:
                        if lo_i[2] <= k <= hi_i[2]:
                            best = _cube_min(pair, a, members[starts[u] : starts[u + 1]], best, q)
                continue
            for i in range(lo_i[0], hi_i[0] + 1):
                for j in range(lo_i[1], hi_i[1] + 1):
                    base = (i * ny + j) * nz
                    u = np.searchsorted(keys[k0:k1], base + lo_i[2]) + k0
                    while u < k1 and keys[u] <= base + hi_i[2]:
                        best = _cube_min(pair, a, members[starts[u] : starts[u + 1]], best, q)
                        u += 1
    return best


@njit
def _cube_min(pair, a, cube, best, q):
    """``best`` lowered by the pairs of triangle ``a`` of ``t1`` with the triangles
    ``cube`` of ``t2`` that pass :func:`near_min_grid`'s ball and plane tests (``pair``:
    that kernel's ``(t1, t2, c1, r1, c2, r2, need)``)."""
    t1, t2, c1, r1, c2, r2, need = pair
    for b in cube:
        x0, x1, x2 = c1[a, 0] - c2[b, 0], c1[a, 1] - c2[b, 1], c1[a, 2] - c2[b, 2]
        reach = (r1[a] + r2[b] + need) * (1 + 1e-9) + 1e-12
        if math.sqrt(x0 * x0 + x1 * x1 + x2 * x2) > reach:
            continue
        if _plane_far(t1[a], t2[b], need) or _plane_far(t2[b], t1[a], need):
            continue
        best = min(best, triangle_distance(t1[a], t2[b], q))
    return best
