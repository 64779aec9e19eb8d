"""Numba kernels of :mod:`outlinebake.core.outline` (the tree descent, the exact
point-triangle distance, the ray crossings of the winding number).

They do in compiled loops what the NumPy code in ``outline.py`` did with array
operations, with the same floating-point operations in the same order (dot
products summed ``x0 y0 + x1 y1 + x2 y2`` left to right, as ``_dot3``), so the
distances, bounds and crossings are bitwise the same; only the chunked NumPy
temporaries are gone.

Importing this module compiles nothing: ``numba.njit`` compiles on the first
call and caches the machine code next to this file (``cache=True``), as in
:mod:`outlinebake.core._kernels`. ``outline.py`` imports this module only when
a kernel is first needed. Output arrays are allocated by the caller with NumPy.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy", boundscheck=False)

#: keep modes of :func:`dual_expand`
MODE_BOUND = 0   # lb2(P, T) <= P[8]^2
MODE_SLACK = 1   # lb2(P, T) <= slack2
MODE_RAY = 2     # a +z ray from the block's box can meet the node's box


@numba.njit(**_JIT)
def _mx(x, y):
    """``np.maximum`` of two non-NaN floats."""
    return x if x >= y else y


@numba.njit(**_JIT)
def _lb2(P, b, T, t, box):
    """Squared lower bound of the distance between point block ``P[:, b]`` and triangle
    node ``T[:, t]`` (their boxes, or with ``box`` False their bounding spheres)."""
    n0, n1, n2 = T[3, t], T[4, t], T[5, t]
    c0, c1, c2 = P[0, b], P[1, b], P[2, b]
    cos = abs(n0 * P[3, b] + n1 * P[4, b] + n2 * P[5, b])
    ext = P[6, b] * math.sqrt(_mx(1.0 - cos * cos, 0.0)) + P[7, b] * cos
    a = n0 * c0 + n1 * c1 + n2 * c2
    sd = _mx(_mx(T[7, t] - a - ext, a - ext - T[8, t]), 0.0)
    q0, q1, q2 = c0 - T[0, t], c1 - T[1, t], c2 - T[2, t]
    qn = n0 * q0 + n1 * q1 + n2 * q2
    td = _mx(math.sqrt(_mx((q0 * q0 + q1 * q1 + q2 * q2) - qn * qn, 0.0)) - T[6, t] - P[6, b],
             0.0)
    lb2 = sd * sd + td * td
    if not box:
        return lb2
    g0 = _mx(_mx(T[9, t] - P[12, b], P[9, b] - T[12, t]), 0.0)
    g1 = _mx(_mx(T[10, t] - P[13, b], P[10, b] - T[13, t]), 0.0)
    g2 = _mx(_mx(T[11, t] - P[14, b], P[11, b] - T[14, t]), 0.0)
    return _mx(g0 * g0 + g1 * g1 + g2 * g2, lb2)


@numba.njit(**_JIT)
def _ray(P, b, T, t):
    """Whether a +z ray from some point of block ``P[:, b]`` can cross node ``T[:, t]``."""
    return ((P[9, b] <= T[12, t]) and (T[9, t] <= P[12, b]) and (P[10, b] <= T[13, t])
            and (T[10, t] <= P[13, b]) and (P[11, b] <= T[14, t]))


@numba.njit(**_JIT)
def dual_expand(P, T, bi, ti, fb, ft, mode, slack2, out_b, out_t):
    """One step of ``_dual``: the children pairs (``fb`` x ``ft``) of the pairs
    ``(bi, ti)`` that the keep test cannot rule out, in the order the NumPy code
    made them. Returns how many were written to ``out_b``, ``out_t``."""
    nb, nt = P.shape[1], T.shape[1]
    k = 0
    for i in range(bi.shape[0]):
        b0, t0 = bi[i], ti[i]
        for j in range(fb):
            b = b0 * fb + j if fb > 1 else b0
            if b >= nb:
                continue
            for jj in range(ft):
                t = t0 * ft + jj if ft > 1 else t0
                if t >= nt:
                    continue
                if mode == 0:
                    ok = _lb2(P, b, T, t, True) <= P[8, b] * P[8, b]
                elif mode == 1:
                    ok = _lb2(P, b, T, t, True) <= slack2
                else:
                    ok = _ray(P, b, T, t)
                if ok:
                    out_b[k] = b
                    out_t[k] = t
                    k += 1
    return k


@numba.njit(**_JIT)
def _clip01(t):
    if t < 0.0:
        return 0.0
    if t > 1.0:
        return 1.0
    return t


@numba.njit(**_JIT)
def point_triangle(p0, p1, p2, a0, a1, a2, b0, b1, b2, c0, c1, c2, q):
    """Squared distance from a point to a triangle (Ericson's region test): returns
    (d2, region: 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca) and writes the nearest
    point to ``q`` (3,)."""
    ab0, ab1, ab2 = b0 - a0, b1 - a1, b2 - a2
    ac0, ac1, ac2 = c0 - a0, c1 - a1, c2 - a2
    ap0, ap1, ap2 = p0 - a0, p1 - a1, p2 - a2
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    bp0, bp1, bp2 = p0 - b0, p1 - b1, p2 - b2
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    cp0, cp1, cp2 = p0 - c0, p1 - c1, p2 - c2
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    if d1 <= 0 and d2 <= 0:
        region = 1
    elif d3 >= 0 and d4 <= d3:
        region = 2
    elif vc <= 0 and d1 >= 0 and d3 <= 0:
        region = 4
    elif d6 >= 0 and d5 <= d6:
        region = 3
    elif vb <= 0 and d2 >= 0 and d6 <= 0:
        region = 6
    elif va <= 0 and d4 - d3 >= 0 and d5 - d6 >= 0:
        region = 5
    else:
        region = 0
    denom = va + vb + vc
    if region == 1:
        q[0], q[1], q[2] = a0, a1, a2
    elif region == 2:
        q[0], q[1], q[2] = b0, b1, b2
    elif region == 3:
        q[0], q[1], q[2] = c0, c1, c2
    elif region == 4:
        den = d1 - d3
        t = _clip01(d1 / den if den > 0 else 0.0)
        q[0], q[1], q[2] = a0 + t * ab0, a1 + t * ab1, a2 + t * ab2
    elif region == 6:
        den = d2 - d6
        t = _clip01(d2 / den if den > 0 else 0.0)
        q[0], q[1], q[2] = a0 + t * ac0, a1 + t * ac1, a2 + t * ac2
    elif region == 5:
        num = d4 - d3
        den = (d4 - d3) + (d5 - d6)
        t = _clip01(num / den if den > 0 else 0.0)
        q[0], q[1], q[2] = b0 + t * (c0 - b0), b1 + t * (c1 - b1), b2 + t * (c2 - b2)
    elif denom > 0:
        inv = 1.0 / denom
        s, u = vb * inv, vc * inv
        q[0], q[1], q[2] = a0 + s * ab0 + u * ac0, a1 + s * ab1 + u * ac1, a2 + s * ab2 + u * ac2
    else:  # a degenerate triangle: its three edges
        best = np.inf
        for code in range(4, 7):
            if code == 4:
                s0, s1, s2, e0, e1, e2 = a0, a1, a2, b0 - a0, b1 - a1, b2 - a2
            elif code == 5:
                s0, s1, s2, e0, e1, e2 = b0, b1, b2, c0 - b0, c1 - b1, c2 - b2
            else:
                s0, s1, s2, e0, e1, e2 = c0, c1, c2, a0 - c0, a1 - c1, a2 - c2
            ee = e0 * e0 + e1 * e1 + e2 * e2
            t = _clip01(((p0 - s0) * e0 + (p1 - s1) * e1 + (p2 - s2) * e2) / ee
                        if ee > 0 else 0.0)
            x0, x1, x2 = s0 + t * e0, s1 + t * e1, s2 + t * e2
            r0, r1, r2 = p0 - x0, p1 - x1, p2 - x2
            dd = r0 * r0 + r1 * r1 + r2 * r2
            if dd < best:
                best = dd
                q[0], q[1], q[2] = x0, x1, x2
                region = code
    r0, r1, r2 = p0 - q[0], p1 - q[1], p2 - q[2]
    return r0 * r0 + r1 * r1 + r2 * r2, region


@numba.njit(**_JIT)
def point_triangle_many(p, a, b, c, d2, region, q):
    """:func:`point_triangle` over (3, k) columns."""
    qq = np.empty(3)
    for i in range(p.shape[1]):
        dd, r = point_triangle(p[0, i], p[1, i], p[2, i], a[0, i], a[1, i], a[2, i],
                               b[0, i], b[1, i], b[2, i], c[0, i], c[1, i], c[2, i], qq)
        d2[i] = dd
        region[i] = r
        q[0, i], q[1, i], q[2, i] = qq[0], qq[1], qq[2]


@numba.njit(**_JIT)
def closest_leaves(bi, ti, upper, lower, own, ta, tb, tc, normal, centroid, radius,
                   pp, ub, tspan, pspan, fan, skip, best_d2, best_t, best_r, best_q):
    """The exact stage of ``_closest``: every (point, triangle) of the (block, leaf)
    pairs that the block/triangle and point/triangle bounds keep, measured exactly;
    the nearest per point (ties to the lower curve rank) in ``best_*``."""
    m = ta.shape[1]
    k = pp.shape[1]
    nlower = lower.shape[1]
    qq = np.empty(3)
    for i in range(bi.shape[0]):
        bu = bi[i]
        for jt in range(tspan):
            tid = ti[i] * tspan + jt
            if tid >= m:
                break
            if skip:
                if not _lb2(upper, bu, own, tid, False) <= upper[8, bu] * upper[8, bu]:
                    continue
            for jb in range(fan):
                bb = bu * fan + jb if skip else bu
                if bb >= nlower:
                    break
                if not _lb2(lower, bb, own, tid, False) <= lower[8, bb] * lower[8, bb]:
                    continue
                n0, n1, n2 = normal[0, tid], normal[1, tid], normal[2, tid]
                for jp in range(pspan):
                    pid = bb * pspan + jp
                    if pid >= k:
                        break
                    p0, p1, p2 = pp[0, pid], pp[1, pid], pp[2, pid]
                    plane = n0 * (p0 - ta[0, tid]) + n1 * (p1 - ta[1, tid]) \
                        + n2 * (p2 - ta[2, tid])
                    q0 = p0 - centroid[0, tid]
                    q1 = p1 - centroid[1, tid]
                    q2 = p2 - centroid[2, tid]
                    qn = n0 * q0 + n1 * q1 + n2 * q2
                    td = _mx(math.sqrt(_mx((q0 * q0 + q1 * q1 + q2 * q2) - qn * qn, 0.0))
                             - radius[tid], 0.0)
                    u = ub[pid]
                    if not plane * plane + td * td <= u * u:
                        continue
                    dd, r = point_triangle(p0, p1, p2, ta[0, tid], ta[1, tid], ta[2, tid],
                                           tb[0, tid], tb[1, tid], tb[2, tid],
                                           tc[0, tid], tc[1, tid], tc[2, tid], qq)
                    cur = best_d2[pid]
                    if dd < cur or (dd == cur and tid < best_t[pid]):
                        best_d2[pid] = dd
                        best_t[pid] = tid
                        best_r[pid] = r
                        best_q[0, pid], best_q[1, pid], best_q[2, pid] = qq[0], qq[1], qq[2]


@numba.njit(**_JIT)
def _edge_sign(s0x, s0y, s0z, s1x, s1y, s1z, px, py, out, j):
    """Sign and value of one edge function (``_ray_winding``); value into ``out[j]``."""
    swap = (s1x < s0x) or ((s1x == s0x) and ((s1y < s0y) or ((s1y == s0y) and (s1z < s0z))))
    if swap:
        e0x, e0y, e1x, e1y = s1x, s1y, s0x, s0y
        flip = -1.0
    else:
        e0x, e0y, e1x, e1y = s0x, s0y, s1x, s1y
        flip = 1.0
    dx, dy = e1x - e0x, e1y - e0y
    val = dx * (py - e0y) - dy * (px - e0x)
    if val != 0:
        sg = 1.0 if val > 0 else -1.0
    elif dy != 0:
        sg = -1.0 if dy > 0 else 1.0
    else:
        sg = 1.0 if dx > 0 else (-1.0 if dx < 0 else 0.0)
    out[j] = val * flip
    return sg * flip


@numba.njit(**_JIT)
def ray_winding_pairs(bi, ti, leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder,
                      exclude, use_exclude, pspan, tspan, wn):
    """The crossings of ``_ray_winding`` over the (block, leaf) pairs, added to ``wn``
    (points in curve order)."""
    m = ta.shape[1]
    k = pp.shape[1]
    vals = np.empty(3)
    for i in range(bi.shape[0]):
        leaf = ti[i]
        for jp in range(pspan):
            pid = bi[i] * pspan + jp
            if pid >= k:
                break
            px, py, pz = pp[0, pid], pp[1, pid], pp[2, pid]
            if not ((leaf_rows[9, leaf] <= px) and (px <= leaf_rows[12, leaf])
                    and (leaf_rows[10, leaf] <= py) and (py <= leaf_rows[13, leaf])
                    and (pz <= leaf_rows[14, leaf])):
                continue
            for jt in range(tspan):
                tid = leaf * tspan + jt
                if tid >= m:
                    break
                if not ((lo[0, tid] <= px) and (px <= hi[0, tid]) and (lo[1, tid] <= py)
                        and (py <= hi[1, tid]) and (pz <= hi[2, tid])):
                    continue
                if use_exclude and torder[tid] == exclude[porder[pid]]:
                    continue
                ax, ay, az = ta[0, tid], ta[1, tid], ta[2, tid]
                bx, by, bz = tb[0, tid], tb[1, tid], tb[2, tid]
                cx, cy, cz = tc[0, tid], tc[1, tid], tc[2, tid]
                s0 = _edge_sign(ax, ay, az, bx, by, bz, px, py, vals, 0)
                s1 = _edge_sign(bx, by, bz, cx, cy, cz, px, py, vals, 1)
                s2 = _edge_sign(cx, cy, cz, ax, ay, az, px, py, vals, 2)
                if not ((s0 > 0 and s1 > 0 and s2 > 0) or (s0 < 0 and s1 < 0 and s2 < 0)):
                    continue
                tot = (vals[0] + vals[1]) + vals[2]
                if tot != 0:
                    z = ((vals[1] * az + vals[2] * bz) + vals[0] * cz) / tot
                else:
                    z = _mx(_mx(az, bz), cz)
                if z > pz:
                    wn[pid] += 1 if s0 > 0 else -1


@numba.njit(**_JIT)
def _spread(x):
    x = x & np.uint64(0x1FFFFF)
    x = (x | (x << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x1249249249249249)
    return x


@numba.njit(**_JIT)
def hilbert_codes(x, lo, span, bits, code):
    """The Hilbert keys of ``_curve_order`` (Skilling's transpose), one row at a time."""
    top = (1 << bits) - 1
    X = np.empty(3, np.int64)
    for r in range(x.shape[0]):
        for i in range(3):
            v = np.int64((x[r, i] - lo[i]) / span[i] * top)
            if v < 0:
                v = 0
            elif v > top:
                v = top
            X[i] = v
        q = np.int64(1) << (bits - 1)
        while q > 1:
            low = q - 1
            for i in range(3):
                if (X[i] & q) != 0:
                    X[0] ^= low
                elif i:
                    t = (X[0] ^ X[i]) & low
                    X[0] ^= t
                    X[i] ^= t
            q >>= 1
        X[1] ^= X[0]
        X[2] ^= X[1]
        t = np.int64(0)
        q = np.int64(1) << (bits - 1)
        while q > 1:
            if (X[2] & q) != 0:
                t ^= q - 1
            q >>= 1
        code[r] = ((_spread(np.uint64(X[0] ^ t)) << np.uint64(2))
                   | (_spread(np.uint64(X[1] ^ t)) << np.uint64(1))
                   | _spread(np.uint64(X[2] ^ t)))


@numba.njit(**_JIT)
def block_rows(p, s, rows, cov):
    """Rows 9-14 (lo, hi), 0-2 (box centre), 6 (radius) of the blocks of ``s``
    consecutive points of ``p`` (3, n), and each block's scatter matrix around
    its centre into ``cov`` (nblocks, 3, 3), as ``_Points`` computes them."""
    n = p.shape[1]
    nb = rows.shape[1]
    for blk in range(nb):
        i0 = blk * s
        i1 = min(i0 + s, n)
        for j in range(3):
            lo = p[j, i0]
            hi = p[j, i0]
            for i in range(i0 + 1, i1):
                x = p[j, i]
                if x < lo:
                    lo = x
                if x > hi:
                    hi = x
            rows[9 + j, blk] = lo
            rows[12 + j, blk] = hi
            rows[j, blk] = (lo + hi) * 0.5
        c0, c1, c2 = rows[0, blk], rows[1, blk], rows[2, blk]
        r2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for i in range(i0, i1):
            d0, d1, d2 = p[0, i] - c0, p[1, i] - c1, p[2, i] - c2
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd > r2:
                r2 = dd
            s00 += d0 * d0
            s01 += d0 * d1
            s02 += d0 * d2
            s11 += d1 * d1
            s12 += d1 * d2
            s22 += d2 * d2
        rows[6, blk] = math.sqrt(r2)
        cov[blk, 0, 0] = s00
        cov[blk, 0, 1] = s01
        cov[blk, 1, 0] = s01
        cov[blk, 0, 2] = s02
        cov[blk, 2, 0] = s02
        cov[blk, 1, 1] = s11
        cov[blk, 1, 2] = s12
        cov[blk, 2, 1] = s12
        cov[blk, 2, 2] = s22


@numba.njit(**_JIT)
def block_thickness(p, s, rows):
    """Row 7 of the blocks: the largest ``|(x - centre) . normal|`` of their points."""
    n = p.shape[1]
    for blk in range(rows.shape[1]):
        i0 = blk * s
        i1 = min(i0 + s, n)
        c0, c1, c2 = rows[0, blk], rows[1, blk], rows[2, blk]
        n0, n1, n2 = rows[3, blk], rows[4, blk], rows[5, blk]
        t = 0.0
        for i in range(i0, i1):
            x = abs((p[0, i] - c0) * n0 + (p[1, i] - c1) * n1 + (p[2, i] - c2) * n2)
            if x > t:
                t = x
        rows[7, blk] = t


@numba.njit(**_JIT)
def _unit3(x0, x1, x2):
    """``_unit_cols`` of one column."""
    length = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if length > 0:
        return x0 / length, x1 / length, x2 / length
    return 0.0, 0.0, 0.0


@numba.njit(**_JIT)
def triangle_rows(tri, a, b, c, cross, normal, centroid, radius, lo, hi, own, s, leaf, nsum):
    """The per-triangle arrays of ``_Triangles`` from ``tri`` (m, 3, 3) in curve order,
    the rows of every triangle as a node of its own (``own``) and the leaves of ``s``
    triangles (``leaf``, with their summed cross products ``nsum``), with the
    operations of the NumPy code."""
    m = tri.shape[0]
    for i in range(m):
        for j in range(3):
            a[j, i] = tri[i, 0, j]
            b[j, i] = tri[i, 1, j]
            c[j, i] = tri[i, 2, j]
        u0, u1, u2 = b[0, i] - a[0, i], b[1, i] - a[1, i], b[2, i] - a[2, i]
        w0, w1, w2 = c[0, i] - a[0, i], c[1, i] - a[1, i], c[2, i] - a[2, i]
        x0 = u1 * w2 - u2 * w1
        x1 = u2 * w0 - u0 * w2
        x2 = u0 * w1 - u1 * w0
        cross[0, i], cross[1, i], cross[2, i] = x0, x1, x2
        n0, n1, n2 = _unit3(x0, x1, x2)
        normal[0, i], normal[1, i], normal[2, i] = n0, n1, n2
        r2 = 0.0
        q2 = 0.0
        pmin = np.inf
        pmax = -np.inf
        for j in range(3):
            centroid[j, i] = (a[j, i] + b[j, i] + c[j, i]) / 3.0
            lo[j, i] = min(min(a[j, i], b[j, i]), c[j, i])
            hi[j, i] = max(max(a[j, i], b[j, i]), c[j, i])
            own[9 + j, i] = lo[j, i]
            own[12 + j, i] = hi[j, i]
            own[j, i] = (lo[j, i] + hi[j, i]) * 0.5
            own[3 + j, i] = normal[j, i]
        for k in range(3):
            if k == 0:
                y0, y1, y2 = a[0, i], a[1, i], a[2, i]
            elif k == 1:
                y0, y1, y2 = b[0, i], b[1, i], b[2, i]
            else:
                y0, y1, y2 = c[0, i], c[1, i], c[2, i]
            d0, d1, d2 = y0 - centroid[0, i], y1 - centroid[1, i], y2 - centroid[2, i]
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if k == 0 or dd > r2:
                r2 = dd
            e0, e1, e2 = y0 - own[0, i], y1 - own[1, i], y2 - own[2, i]
            ee = e0 * e0 + e1 * e1 + e2 * e2
            if k == 0 or ee > q2:
                q2 = ee
            pr = y0 * n0 + y1 * n1 + y2 * n2
            if pr < pmin:
                pmin = pr
            if pr > pmax:
                pmax = pr
        radius[i] = math.sqrt(r2)
        own[6, i] = math.sqrt(q2)
        own[7, i] = pmin
        own[8, i] = pmax
    for L in range(leaf.shape[1]):
        i0 = L * s
        i1 = min(i0 + s, m)
        for j in range(3):
            lmin = lo[j, i0]
            lmax = hi[j, i0]
            t = cross[j, i0]
            for i in range(i0 + 1, i1):
                if lo[j, i] < lmin:
                    lmin = lo[j, i]
                if hi[j, i] > lmax:
                    lmax = hi[j, i]
                t += cross[j, i]
            leaf[9 + j, L] = lmin
            leaf[12 + j, L] = lmax
            leaf[j, L] = (lmin + lmax) * 0.5
            nsum[j, L] = t
        n0, n1, n2 = _unit3(nsum[0, L], nsum[1, L], nsum[2, L])
        leaf[3, L], leaf[4, L], leaf[5, L] = n0, n1, n2
        r2 = 0.0
        pmin = np.inf
        pmax = -np.inf
        for i in range(i0, i1):
            for k in range(3):
                if k == 0:
                    y0, y1, y2 = a[0, i], a[1, i], a[2, i]
                elif k == 1:
                    y0, y1, y2 = b[0, i], b[1, i], b[2, i]
                else:
                    y0, y1, y2 = c[0, i], c[1, i], c[2, i]
                d0, d1, d2 = y0 - leaf[0, L], y1 - leaf[1, L], y2 - leaf[2, L]
                dd = d0 * d0 + d1 * d1 + d2 * d2
                if dd > r2:
                    r2 = dd
                pr = y0 * n0 + y1 * n1 + y2 * n2
                if pr < pmin:
                    pmin = pr
                if pr > pmax:
                    pmax = pr
        leaf[6, L] = math.sqrt(r2)
        leaf[7, L] = pmin
        leaf[8, L] = pmax
