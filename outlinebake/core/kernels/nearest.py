"""Kernels of the exact nearest-triangle search (:func:`outlinebake.core.spatial.closest`):
the float64 point-triangle distance and the exact stage over the (block, leaf)
pairs a tree descent kept.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import njit
from .parallel import (
    CHUNKS_PER_THREAD,
    chunk,
    deal,
    dispatch,
    group,
    group_scratch,
    rows_of,
)
from .trees import lower_bound2
from .vec import fmax


@njit
def _clip01(t):
    if t < 0.0:
        return 0.0
    if t > 1.0:
        return 1.0
    return t


@njit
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
            t = _clip01(((p0 - s0) * e0 + (p1 - s1) * e1 + (p2 - s2) * e2) / ee if ee > 0 else 0.0)
            x0, x1, x2 = s0 + t * e0, s1 + t * e1, s2 + t * e2
            r0, r1, r2 = p0 - x0, p1 - x1, p2 - x2
            dd = r0 * r0 + r1 * r1 + r2 * r2
            if dd < best:
                best = dd
                q[0], q[1], q[2] = x0, x1, x2
                region = code
    r0, r1, r2 = p0 - q[0], p1 - q[1], p2 - q[2]
    return r0 * r0 + r1 * r1 + r2 * r2, region


@njit
def point_triangle_many(p, a, b, c, d2, region, q):
    """:func:`point_triangle` over (3, k) columns."""
    qq = np.empty(3)
    for i in range(p.shape[1]):
        dd, r = point_triangle(
            p[0, i],
            p[1, i],
            p[2, i],
            a[0, i],
            a[1, i],
            a[2, i],
            b[0, i],
            b[1, i],
            b[2, i],
            c[0, i],
            c[1, i],
            c[2, i],
            qq,
        )
        d2[i] = dd
        region[i] = r
        q[0, i], q[1, i], q[2, i] = qq[0], qq[1], qq[2]


@njit
def _closest_serial(
    bi,
    ti,
    upper,
    lower,
    own,
    ta,
    tb,
    tc,
    normal,
    centroid,
    radius,
    pp,
    ub,
    tspan,
    pspan,
    fan,
    skip,
    best_d2,
    best_t,
    best_r,
    best_q,
):
    m = ta.shape[1]
    k = pp.shape[1]
    nlower = lower.shape[1]
    qq = np.empty(3)
    for i in range(bi.shape[0]):
        bu = bi[i]
        tleaf = ti[i]
        for jt in range(tspan):
            tid = tleaf * tspan + jt
            if tid >= m:
                break
            if skip:
                if not lower_bound2(upper, bu, own, tid, False) <= upper[8, bu] * upper[8, bu]:
                    continue
            for jb in range(fan):
                bb = bu * fan + jb if skip else bu
                if bb >= nlower:
                    break
                if not lower_bound2(lower, bb, own, tid, False) <= lower[8, bb] * lower[8, bb]:
                    continue
                n0, n1, n2 = normal[0, tid], normal[1, tid], normal[2, tid]
                for jp in range(pspan):
                    pid = bb * pspan + jp
                    if pid >= k:
                        break
                    p0, p1, p2 = pp[0, pid], pp[1, pid], pp[2, pid]
                    plane = n0 * (p0 - ta[0, tid]) + n1 * (p1 - ta[1, tid]) + n2 * (p2 - ta[2, tid])
                    q0 = p0 - centroid[0, tid]
                    q1 = p1 - centroid[1, tid]
                    q2 = p2 - centroid[2, tid]
                    qn = n0 * q0 + n1 * q1 + n2 * q2
                    td = fmax(
                        math.sqrt(fmax((q0 * q0 + q1 * q1 + q2 * q2) - qn * qn, 0.0)) - radius[tid],
                        0.0,
                    )
                    u = ub[pid]
                    if not plane * plane + td * td <= u * u:
                        continue
                    dd, r = point_triangle(
                        p0,
                        p1,
                        p2,
                        ta[0, tid],
                        ta[1, tid],
                        ta[2, tid],
                        tb[0, tid],
                        tb[1, tid],
                        tb[2, tid],
                        tc[0, tid],
                        tc[1, tid],
                        tc[2, tid],
                        qq,
                    )
                    cur = best_d2[pid]
                    if dd < cur or (dd == cur and tid < best_t[pid]):
                        best_d2[pid] = dd
                        best_t[pid] = tid
                        best_r[pid] = r
                        best_q[0, pid], best_q[1, pid], best_q[2, pid] = qq[0], qq[1], qq[2]


@njit(parallel=True)
def _closest_par(
    bi,
    ti,
    upper,
    lower,
    own,
    ta,
    tb,
    tc,
    normal,
    centroid,
    radius,
    pp,
    ub,
    tspan,
    pspan,
    fan,
    skip,
    best_d2,
    best_t,
    best_r,
    best_q,
    start,
    fill,
    idx,
    nthreads,
):
    """Pairs grouped by point block, each block's pairs in one thread (in their order)."""
    nu = upper.shape[1]
    group(bi, nu, start, fill, idx)
    m = ta.shape[1]
    k = pp.shape[1]
    nlower = lower.shape[1]
    per = CHUNKS_PER_THREAD
    nchunks = per * nthreads
    for j in numba.prange(nchunks):
        g0, g1 = chunk(deal(j, per, nthreads), nchunks, nu)
        qq = np.empty(3)
        for bu in range(g0, g1):
            for r in range(start[bu], start[bu + 1]):
                tleaf = ti[idx[r]]
                for jt in range(tspan):
                    tid = tleaf * tspan + jt
                    if tid >= m:
                        break
                    if skip:
                        if (
                            not lower_bound2(upper, bu, own, tid, False)
                            <= upper[8, bu] * upper[8, bu]
                        ):
                            continue
                    for jb in range(fan):
                        bb = bu * fan + jb if skip else bu
                        if bb >= nlower:
                            break
                        if (
                            not lower_bound2(lower, bb, own, tid, False)
                            <= lower[8, bb] * lower[8, bb]
                        ):
                            continue
                        n0, n1, n2 = normal[0, tid], normal[1, tid], normal[2, tid]
                        for jp in range(pspan):
                            pid = bb * pspan + jp
                            if pid >= k:
                                break
                            p0, p1, p2 = pp[0, pid], pp[1, pid], pp[2, pid]
                            plane = (
                                n0 * (p0 - ta[0, tid])
                                + n1 * (p1 - ta[1, tid])
                                + n2 * (p2 - ta[2, tid])
                            )
                            q0 = p0 - centroid[0, tid]
                            q1 = p1 - centroid[1, tid]
                            q2 = p2 - centroid[2, tid]
                            qn = n0 * q0 + n1 * q1 + n2 * q2
                            td = fmax(
                                math.sqrt(fmax((q0 * q0 + q1 * q1 + q2 * q2) - qn * qn, 0.0))
                                - radius[tid],
                                0.0,
                            )
                            u = ub[pid]
                            if not plane * plane + td * td <= u * u:
                                continue
                            dd, r = point_triangle(
                                p0,
                                p1,
                                p2,
                                ta[0, tid],
                                ta[1, tid],
                                ta[2, tid],
                                tb[0, tid],
                                tb[1, tid],
                                tb[2, tid],
                                tc[0, tid],
                                tc[1, tid],
                                tc[2, tid],
                                qq,
                            )
                            cur = best_d2[pid]
                            if dd < cur or (dd == cur and tid < best_t[pid]):
                                best_d2[pid] = dd
                                best_t[pid] = tid
                                best_r[pid] = r
                                best_q[0, pid], best_q[1, pid], best_q[2, pid] = qq[0], qq[1], qq[2]


closest_leaves = dispatch(
    _closest_serial,
    _closest_par,
    "closest_leaves",
    size=rows_of(0),
    threads=True,
    extra=lambda a, par: group_scratch(a[0].shape[0], a[2].shape[1]) if par else (),
    doc="""The exact stage of :func:`~outlinebake.core.spatial.closest`: every (point,
    triangle) of the (block, leaf) pairs that the block/triangle and point/triangle
    bounds keep, measured exactly; the nearest per point (ties to the lower curve rank:
    the result does not depend on the order the pairs are visited in) in ``best_*``.""",
)
