"""Numba kernels of :mod:`outlinebake.core.outline` (the tree descent, the exact
point-triangle distance, the ray crossings of the winding number, the shells'
self-intersections and the proof that a shell is closed).

They do in compiled loops what the NumPy code in ``outline.py`` did with array
operations, with the same floating-point operations in the same order (dot
products summed ``x0 y0 + x1 y1 + x2 y2`` left to right, as ``_dot3``), so the
distances, bounds and crossings are bitwise the same; only the chunked NumPy
temporaries are gone. The later kernels (self-intersections, closedness, block
normals) replaced pymeshlab, ``check_mesh`` and ``np.linalg.eigh`` calls; their
own docstrings say how they relate to what they replaced.

Importing this module compiles nothing: each kernel compiles on its first
call and its machine code is cached on disk (where: see
:mod:`outlinebake.core._jit`), as in :mod:`outlinebake.core._kernels`.
``outline.py`` imports this module only when a kernel is first needed. Output
arrays are allocated by the caller with NumPy.

The tree builds, the descents, the exact distances, the ray crossings and the
self-intersection tests also have a multithreaded variant (``numba.prange``),
used for large inputs in the main thread of the main process only (see
:func:`parallel_ok`); both variants give the same bytes (see the comment at
``_SERIAL``).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
import types

import numba
import numpy as np

from ._jit import inputs, njit, readonly


# --- serial and parallel variants ----------------------------------------------
#
# The hot kernels exist twice: compiled serially and with ``parallel=True``
# (``numba.prange`` over independent items: points, triangles, blocks, pairs). Each
# output element is written by one iteration, or is a minimum under a total order,
# an integer count or a logical or, so both variants give the same bytes whatever
# the thread count. The parallel variants run only where numba's thread pool is
# safe (:func:`parallel_ok`): in the main thread of the process that imported this
# module, outside multiprocessing children and bake's pool workers (fork after the
# pool started can hang a child; the workqueue layer must not be entered from two
# threads at once). ``NUMBA_NUM_THREADS=1`` turns them off too.

#: set by :func:`serial_only` (bake's pool workers): never the parallel variants
_SERIAL = False
#: the process this module was imported in (a forked child has another pid)
_PID = os.getpid()
#: tests force one variant: None (decide), True (parallel where safe), False (serial)
_FORCE: bool | None = None


def serial_only() -> None:
    """Use only the serial variants in this process (bake's pool worker start-up)."""
    global _SERIAL
    _SERIAL = True


def parallel_ok() -> bool:
    """Whether the parallel variants may run here (see the comment above)."""
    if _SERIAL or _FORCE is False or numba.config.NUMBA_NUM_THREADS < 2:
        return False
    return (os.getpid() == _PID and threading.current_thread() is threading.main_thread()
            and multiprocessing.parent_process() is None)


_LAYER_CHOSEN = False


def _choose_layer() -> None:
    """Before numba's first parallel launch: its ``workqueue`` threading layer, unless
    ``NUMBA_THREADING_LAYER`` says otherwise. It is fork-safe (bake forks its pool
    workers; GNU OpenMP's pool is not), and is only entered from the main thread here;
    its threads sleep between kernels instead of spinning on the shared cores."""
    global _LAYER_CHOSEN
    if _LAYER_CHOSEN:
        return
    _LAYER_CHOSEN = True
    from numba.np.ufunc import parallel

    if "NUMBA_THREADING_LAYER" not in os.environ and not getattr(parallel, "_is_initialized",
                                                                 True):
        numba.config.THREADING_LAYER = "workqueue"


def _twin(fn, suffix):
    """A copy of ``fn`` under another name (numba caches per qualified name)."""
    g = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix,
                           fn.__defaults__, fn.__closure__)
    g.__qualname__ = fn.__qualname__ + suffix
    g.__doc__ = fn.__doc__
    return g


#: work below which a kernel runs serially anyway (waking the threads costs a few
#: microseconds, and milliseconds when other processes keep the cores busy):
#: items of the cheap per-item kernels, pairs of the pair kernels
_MIN_ITEMS = 1 << 18
_MIN_PAIRS = 1 << 15


#: scratch arrays of the parallel variants, reused from call to call (first touch of
#: fresh memory is what costs on some machines; numba's allocator also gets no huge
#: pages): only the main thread uses them (``parallel_ok``)
_BUFFERS: dict = {}


def _scratch(key: str, n: int, dtype=np.int64) -> np.ndarray:
    """A reusable scratch array of ``n`` elements (contents undefined)."""
    buf = _BUFFERS.get(key)
    if buf is None or buf.size < n or buf.dtype != dtype:
        old = 0 if buf is None else buf.size
        buf = _BUFFERS[key] = np.empty(max(n, old + old // 4), dtype)
    return buf[:n]


def release_scratch() -> None:
    """Free the scratch arrays (``outline_shell`` does at the end)."""
    _BUFFERS.clear()


def _dispatch(serial, parallel, name, doc, size, threads=False, extra=None, ro=()):
    """``serial(*args)`` or ``parallel(*args)``: parallel where :func:`parallel_ok` and
    the work (``size(args)``) is large enough. With ``threads``, ``parallel(*args,
    numba.get_num_threads())`` (called inside a kernel it would keep it out of the
    cache); ``extra(args, parallel)``: more arguments (scratch arrays) for either;
    ``ro``: positions of input arrays, passed read-only (one compiled signature
    whether the caller's arrays are writable or not: :func:`._jit.inputs`)."""
    def run(*args):
        if ro:
            args = tuple(readonly(a) if i in ro else a for i, a in enumerate(args))
        par = size(args) >= (_MIN_PAIRS if threads else _MIN_ITEMS) and parallel_ok()
        if par:
            _choose_layer()  # before anything starts numba's threads
        more = extra(args, par) if extra is not None else ()
        if not par:
            return serial(*args, *more)
        if threads:
            return parallel(*args, *more, numba.get_num_threads())
        return parallel(*args, *more)

    run.__name__ = run.__qualname__ = name
    run.__doc__ = doc
    run.serial = serial
    run.parallel = parallel
    return run


def _both(size, inputs=()):
    """Decorator: the kernel compiled serially and in parallel (its ``prange`` loops
    threaded); the returned function picks one per call (``_dispatch``). ``inputs``:
    names of the input arrays (passed read-only)."""
    def wrap(fn):
        params = fn.__code__.co_varnames[:fn.__code__.co_argcount]
        return _dispatch(njit(fn),
                         njit(parallel=True)(_twin(fn, "_par")),
                         fn.__name__, fn.__doc__, size,
                         ro=tuple(params.index(n) for n in inputs))
    return wrap


def _rows(i, axis=0):
    """Work size: ``args[i].shape[axis]``."""
    return lambda args: args[i].shape[axis]


#: chunks per thread of the chunked parallel loops (balance: chunks are dealt out
#: round-robin to the threads)
_CHUNKS_PER_THREAD = 64

#: keep modes of :func:`dual_expand`
MODE_BOUND = 0   # lb2(P, T) <= P[8]^2
MODE_SLACK = 1   # lb2(P, T) <= slack2
MODE_RAY = 2     # a +z ray from the block's box can meet the node's box


@njit
def _mx(x, y):
    """``np.maximum`` of two non-NaN floats."""
    return x if x >= y else y


@njit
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


@njit
def _ray(P, b, T, t):
    """Whether a +z ray from some point of block ``P[:, b]`` can cross node ``T[:, t]``."""
    return ((P[9, b] <= T[12, t]) and (T[9, t] <= P[12, b]) and (P[10, b] <= T[13, t])
            and (T[10, t] <= P[13, b]) and (P[11, b] <= T[14, t]))


@njit
def _dual_keep(P, T, b0, t0, fb, ft, mode, slack2):
    """Bit ``j * ft + jj`` set: child pair ``(j, jj)`` of ``(b0, t0)`` is kept
    (``dual_expand``); and how many are."""
    nb, nt = P.shape[1], T.shape[1]
    mask = np.int64(0)
    count = 0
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
                mask |= np.int64(1) << np.int64(j * ft + jj)
                count += 1
    return mask, count


@njit(parallel=True)
def _dual_expand_par(P, T, bi, ti, fb, ft, mode, slack2, out_b, out_t, mask, start,
                     nthreads):
    """``dual_expand`` in two passes (keep masks in parallel, offsets, writes in
    parallel): the same pairs in the same order. ``mask``, ``start``: scratch (n, n + 1)."""
    n = bi.shape[0]
    for i in numba.prange(n):
        mask[i], start[i + 1] = _dual_keep(P, T, bi[i], ti[i], fb, ft, mode, slack2)
    start[0] = 0
    for i in range(n):
        start[i + 1] += start[i]
    for i in numba.prange(n):
        k = start[i]
        mk = mask[i]
        for j in range(fb):
            for jj in range(ft):
                if (mk >> np.int64(j * ft + jj)) & 1:
                    out_b[k] = bi[i] * fb + j if fb > 1 else bi[i]
                    out_t[k] = ti[i] * ft + jj if ft > 1 else ti[i]
                    k += 1
    return start[n]


@njit
def _dual_expand_serial(P, T, bi, ti, fb, ft, mode, slack2, out_b, out_t):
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


def _mask_start(key):
    def extra(args, par):
        n = args[2].shape[0]
        if not par:
            return ()
        return _scratch(key + "mask", n), _scratch(key + "start", n + 1)
    return extra


dual_expand = _dispatch(_dual_expand_serial, _dual_expand_par, "dual_expand", size=_rows(2),
                        threads=True, extra=_mask_start("dual"), doc="""One step
    of ``_dual``: the children pairs (``fb`` x ``ft``, at most 63) of the pairs ``(bi, ti)``
    that the keep test cannot rule out, in the order the NumPy code made them. Returns
    how many were written to ``out_b``, ``out_t``.""")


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


@njit
def point_triangle_many(p, a, b, c, d2, region, q):
    """:func:`point_triangle` over (3, k) columns."""
    qq = np.empty(3)
    for i in range(p.shape[1]):
        dd, r = point_triangle(p[0, i], p[1, i], p[2, i], a[0, i], a[1, i], a[2, i],
                               b[0, i], b[1, i], b[2, i], c[0, i], c[1, i], c[2, i], qq)
        d2[i] = dd
        region[i] = r
        q[0, i], q[1, i], q[2, i] = qq[0], qq[1], qq[2]


@njit
def _closest_serial(bi, ti, upper, lower, own, ta, tb, tc, normal, centroid, radius,
                    pp, ub, tspan, pspan, fan, skip, best_d2, best_t, best_r, best_q):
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


@njit
def _group(keys, n, start, fill, idx):
    """Stable counting sort of the indices of ``keys`` (values in ``[0, n)``): the
    indices of key ``g`` are ``idx[start[g]:start[g + 1]]``, ascending (``start``
    (n + 1), ``fill`` (n), ``idx`` (len(keys)): scratch)."""
    for g in range(n + 1):
        start[g] = 0
    for i in range(keys.shape[0]):
        start[keys[i] + 1] += 1
    for g in range(n):
        start[g + 1] += start[g]
        fill[g] = start[g]
    for i in range(keys.shape[0]):
        g = keys[i]
        idx[fill[g]] = i
        fill[g] += 1


def _group_scratch(nkeys, ngroups):
    return (_scratch("gstart", ngroups + 1), _scratch("gfill", ngroups),
            _scratch("gidx", nkeys))


@njit
def _deal(j, per, nthreads):
    """Chunk of parallel iteration ``j`` (``per`` per thread): numba gives each thread
    a contiguous run of iterations, so chunks are dealt round-robin for balance."""
    return (j % per) * nthreads + j // per


@njit(parallel=True)
def _closest_par(bi, ti, upper, lower, own, ta, tb, tc, normal, centroid, radius,
                 pp, ub, tspan, pspan, fan, skip, best_d2, best_t, best_r, best_q, start, fill,
                 idx, nthreads):
    """Pairs grouped by point block, each block's pairs in one thread (in their order)."""
    nu = upper.shape[1]
    _group(bi, nu, start, fill, idx)
    m = ta.shape[1]
    k = pp.shape[1]
    nlower = lower.shape[1]
    per = _CHUNKS_PER_THREAD
    nchunks = per * nthreads
    for j in numba.prange(nchunks):
        g0, g1 = _chunk(_deal(j, per, nthreads), nchunks, nu)
        qq = np.empty(3)
        for bu in range(g0, g1):
            for r in range(start[bu], start[bu + 1]):
                tleaf = ti[idx[r]]
                for jt in range(tspan):
                    tid = tleaf * tspan + jt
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


closest_leaves = _dispatch(_closest_serial, _closest_par, "closest_leaves", size=_rows(0), threads=True,
    extra=lambda a, par: _group_scratch(a[0].shape[0], a[2].shape[1]) if par else (), doc="""The exact
    stage of ``_closest``: every (point, triangle) of the (block, leaf) pairs that the
    block/triangle and point/triangle bounds keep, measured exactly; the nearest per
    point (ties to the lower curve rank: the result does not depend on the order the
    pairs are visited in) in ``best_*``.""")


@njit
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


@njit
def _ray_serial(bi, ti, leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder,
                exclude, use_exclude, pspan, tspan, wn):
    vals = np.empty(3)
    for i in range(bi.shape[0]):
        _ray_pair(bi[i], ti[i], leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder, exclude,
                  use_exclude, pspan, tspan, wn, vals)


@njit(parallel=True)
def _ray_par(bi, ti, leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder,
             exclude, use_exclude, pspan, tspan, wn, start, fill, idx, nthreads):
    """Pairs grouped by point block, each block's pairs in one thread."""
    nb = -(-pp.shape[1] // pspan)
    _group(bi, nb, start, fill, idx)
    per = _CHUNKS_PER_THREAD
    nchunks = per * nthreads
    for j in numba.prange(nchunks):
        g0, g1 = _chunk(_deal(j, per, nthreads), nchunks, nb)
        vals = np.empty(3)
        for g in range(g0, g1):
            for r in range(start[g], start[g + 1]):
                _ray_pair(g, ti[idx[r]], leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder,
                          exclude, use_exclude, pspan, tspan, wn, vals)


ray_winding_pairs = _dispatch(_ray_serial, _ray_par, "ray_winding_pairs", size=_rows(0), threads=True,
    extra=lambda a, par: _group_scratch(a[0].shape[0], -(-a[9].shape[1] // a[13])) if par
    else (), doc="""The crossings
    of ``_ray_winding`` over the (block, leaf) pairs, added to ``wn`` (points in curve
    order; integer counts: the order of the pairs does not matter).""")


@njit(inline="always")
def _ray_pair(block, leaf, leaf_rows, lo, hi, ta, tb, tc, torder, pp, porder, exclude,
              use_exclude, pspan, tspan, wn, vals):
    """One (block, leaf) pair of ``ray_winding_pairs``."""
    m = ta.shape[1]
    k = pp.shape[1]
    for jp in range(pspan):
        pid = block * pspan + jp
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


@njit
def _spread(x):
    x = x & np.uint64(0x1FFFFF)
    x = (x | (x << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    x = (x | (x << np.uint64(2))) & np.uint64(0x1249249249249249)
    return x


@njit
def _chunk(j, nchunks, n):
    """Rows ``[r0, r1)`` of chunk ``j`` of ``nchunks`` over ``n`` rows."""
    return j * n // nchunks, (j + 1) * n // nchunks


@_both(_rows(0))
def hilbert_codes(x, lo, span, bits, code):
    """The Hilbert keys of ``_curve_order`` (Skilling's transpose), one row at a time."""
    n = x.shape[0]
    nchunks = min(n, 1024)
    for j in numba.prange(nchunks):
        r0, r1 = _chunk(j, nchunks, n)
        _hilbert_rows(x, lo, span, bits, code, r0, r1)


@njit
def _hilbert_rows(x, lo, span, bits, code, r0, r1):
    top = (1 << bits) - 1
    X = np.empty(3, np.int64)
    for r in range(r0, r1):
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


@njit
def _block_thick(p, s, rows, blk):
    n = p.shape[1]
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


@njit
def _unit3(x0, x1, x2):
    """``_unit_cols`` of one column."""
    length = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if length > 0:
        return x0 / length, x1 / length, x2 / length
    return 0.0, 0.0, 0.0


@njit
def _tri_cross(a, b, c, i):
    """The cross product ``(b - a) x (c - a)`` of triangle ``i``."""
    u0, u1, u2 = b[0, i] - a[0, i], b[1, i] - a[1, i], b[2, i] - a[2, i]
    w0, w1, w2 = c[0, i] - a[0, i], c[1, i] - a[1, i], c[2, i] - a[2, i]
    return u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0


@_both(_rows(2), inputs=("v", "f", "order"))
def triangle_rows(v, f, order, a, b, c, normal, centroid, radius, lo, hi, own, s, leaf, nsum):
    """The per-triangle arrays of ``_Triangles`` from the triangles ``v[f][order]``
    (in curve order), the rows 0-8 of every triangle as a node of its own (``own``)
    and the leaves of ``s`` triangles (``leaf``, with their summed cross products
    ``nsum``), with the operations of the NumPy code."""
    m = order.shape[0]
    for i in numba.prange(m):
        r = order[i]
        for j in range(3):
            a[j, i] = v[f[r, 0], j]
            b[j, i] = v[f[r, 1], j]
            c[j, i] = v[f[r, 2], j]
        x0, x1, x2 = _tri_cross(a, b, c, i)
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
    for L in numba.prange(leaf.shape[1]):
        i0 = L * s
        i1 = min(i0 + s, m)
        t0, t1, t2 = _tri_cross(a, b, c, i0)
        for i in range(i0 + 1, i1):
            x0, x1, x2 = _tri_cross(a, b, c, i)
            t0 += x0
            t1 += x1
            t2 += x2
        nsum[0, L], nsum[1, L], nsum[2, L] = t0, t1, t2
        for j in range(3):
            lmin = lo[j, i0]
            lmax = hi[j, i0]
            for i in range(i0 + 1, i1):
                if lo[j, i] < lmin:
                    lmin = lo[j, i]
                if hi[j, i] > lmax:
                    lmax = hi[j, i]
            leaf[9 + j, L] = lmin
            leaf[12 + j, L] = lmax
            leaf[j, L] = (lmin + lmax) * 0.5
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


# --- self-intersections -------------------------------------------------------
#
# The face-face test of pymeshlab's ``compute_selection_by_self_intersections_per_face``
# (VCG ``Clean::TestFaceFaceIntersection``, as pymeshlab 2025.7 behaves), in
# float64 and without its absolute epsilons: faces sharing an edge (or all three
# vertices: duplicates are ``check``'s OB007) never cross; faces sharing one vertex
# cross where the segment between the midpoints of one face's two edges at that
# vertex pierces the other face's interior, strictly (either way round); faces
# sharing nothing cross where no plane separates them even weakly (a
# separating-axis test: touching and coplanar faces do not cross).


@njit
def _boxes_meet(A, a, B, b):
    """Whether the boxes (rows 9-14) of nodes ``A[:, a]`` and ``B[:, b]`` meet (closed)."""
    return ((A[9, a] <= B[12, b]) and (B[9, b] <= A[12, a]) and (A[10, a] <= B[13, b])
            and (B[10, b] <= A[13, a]) and (A[11, a] <= B[14, b]) and (B[11, b] <= A[14, a]))


@njit
def _self_keep(T, a0, b0, ft):
    """Bit ``x * ft + y``: child pair ``(x, y)`` of ``(a0, b0)`` kept (``self_expand``)."""
    n = T.shape[1]
    mask = np.int64(0)
    count = 0
    for x in range(ft):
        ca = a0 * ft + x
        if ca >= n:
            break
        y0 = x if a0 == b0 else 0
        for y in range(y0, ft):
            cb = b0 * ft + y
            if cb >= n:
                break
            if _boxes_meet(T, ca, T, cb):
                mask |= np.int64(1) << np.int64(x * ft + y)
                count += 1
    return mask, count


@njit(parallel=True)
def _self_expand_par(T, ai, bi, ft, out_a, out_b, mask, start, nthreads):
    """``self_expand`` in two passes: the same pairs in the same order."""
    n = ai.shape[0]
    for i in numba.prange(n):
        mask[i], start[i + 1] = _self_keep(T, ai[i], bi[i], ft)
    start[0] = 0
    for i in range(n):
        start[i + 1] += start[i]
    for i in numba.prange(n):
        k = start[i]
        mk = mask[i]
        for x in range(ft):
            for y in range(ft):
                if (mk >> np.int64(x * ft + y)) & 1:
                    out_a[k] = ai[i] * ft + x
                    out_b[k] = bi[i] * ft + y
                    k += 1
    return start[n]


@njit
def _self_expand_serial(T, ai, bi, ft, out_a, out_b):
    n = T.shape[1]
    k = 0
    for i in range(ai.shape[0]):
        a0, b0 = ai[i], bi[i]
        for x in range(ft):
            ca = a0 * ft + x
            if ca >= n:
                break
            y0 = x if a0 == b0 else 0
            for y in range(y0, ft):
                cb = b0 * ft + y
                if cb >= n:
                    break
                if _boxes_meet(T, ca, T, cb):
                    out_a[k] = ca
                    out_b[k] = cb
                    k += 1
    return k


def _mask_start1(args, par):
    return _mask_start("self")((None, None, args[1]), par)


self_expand = _dispatch(_self_expand_serial, _self_expand_par, "self_expand", size=_rows(1),
                        threads=True, extra=_mask_start1, doc="""One step of
    the self-join of a triangle tree: the children pairs ``(ca, cb)``, ``ca <= cb``, of
    the node pairs ``(ai, bi)`` (``ai <= bi``) whose boxes meet (``ft`` at most 7).
    Returns how many were written.""")


@njit
def _orient(a0, a1, a2, b0, b1, b2, c0, c1, c2, p0, p1, p2):
    """``((b - a) x (c - a)) . (p - a)``: positive where ``p`` is in front of ``abc``."""
    u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
    w0, w1, w2 = c0 - a0, c1 - a1, c2 - a2
    return ((u1 * w2 - u2 * w1) * (p0 - a0) + (u2 * w0 - u0 * w2) * (p1 - a1)
            + (u0 * w1 - u1 * w0) * (p2 - a2))


@njit
def _separates(V, x0, x1, x2):
    """Whether axis ``x`` separates the projections of triangles ``V[0:3]`` and ``V[3:6]``
    at least weakly (projections that only touch are separated; a zero axis separates
    nothing). Projections relative to ``V[0]``."""
    if x0 == 0 and x1 == 0 and x2 == 0:
        return False
    lo_a = np.inf
    hi_a = -np.inf
    lo_b = np.inf
    hi_b = -np.inf
    for k in range(6):
        d = (V[k, 0] - V[0, 0]) * x0 + (V[k, 1] - V[0, 1]) * x1 + (V[k, 2] - V[0, 2]) * x2
        if k < 3:
            if d < lo_a:
                lo_a = d
            if d > hi_a:
                hi_a = d
        else:
            if d < lo_b:
                lo_b = d
            if d > hi_b:
                hi_b = d
    return hi_a <= lo_b or hi_b <= lo_a


@njit
def _triangles_cross(V, E):
    """Whether triangles ``V[0:3]`` and ``V[3:6]`` (rows: points) cross: no plane
    separates them even weakly (with both on its closed sides), so they still meet
    when either is moved a little in any direction. Triangles that only touch (a
    vertex or an edge on the other, coplanar overlaps) do not cross.

    The separating-axis theorem with the 17 axes of two triangles (the facet normals
    of their Minkowski difference): both normals, the 9 edge-edge cross products and
    each normal crossed with its own edges. ``E`` (6, 3): scratch for the edges.
    """
    for t in range(2):
        o = 3 * t
        for i in range(3):
            j = o + (i + 1) % 3
            E[o + i, 0] = V[j, 0] - V[o + i, 0]
            E[o + i, 1] = V[j, 1] - V[o + i, 1]
            E[o + i, 2] = V[j, 2] - V[o + i, 2]
    # the planes: all three corners of one triangle strictly on one side of the other
    for t in range(2):
        o, q = 3 * t, 3 - 3 * t
        n0 = E[o, 1] * (-E[o + 2, 2]) - E[o, 2] * (-E[o + 2, 1])
        n1 = E[o, 2] * (-E[o + 2, 0]) - E[o, 0] * (-E[o + 2, 2])
        n2 = E[o, 0] * (-E[o + 2, 1]) - E[o, 1] * (-E[o + 2, 0])
        pos = neg = 0
        for k in range(3):
            d = ((V[q + k, 0] - V[o, 0]) * n0 + (V[q + k, 1] - V[o, 1]) * n1
                 + (V[q + k, 2] - V[o, 2]) * n2)
            if d > 0:
                pos += 1
            elif d < 0:
                neg += 1
        if pos == 0 or neg == 0:
            return False
    for i in range(3):
        for j in range(3, 6):
            x0 = E[i, 1] * E[j, 2] - E[i, 2] * E[j, 1]
            x1 = E[i, 2] * E[j, 0] - E[i, 0] * E[j, 2]
            x2 = E[i, 0] * E[j, 1] - E[i, 1] * E[j, 0]
            if _separates(V, x0, x1, x2):
                return False
    for t in range(2):
        o = 3 * t
        n0 = E[o, 1] * (-E[o + 2, 2]) - E[o, 2] * (-E[o + 2, 1])
        n1 = E[o, 2] * (-E[o + 2, 0]) - E[o, 0] * (-E[o + 2, 2])
        n2 = E[o, 0] * (-E[o + 2, 1]) - E[o, 1] * (-E[o + 2, 0])
        for i in range(o, o + 3):
            x0 = n1 * E[i, 2] - n2 * E[i, 1]
            x1 = n2 * E[i, 0] - n0 * E[i, 2]
            x2 = n0 * E[i, 1] - n1 * E[i, 0]
            if _separates(V, x0, x1, x2):
                return False
    return True


@njit
def _pierces(p0, p1, p2, q0, q1, q2, a0, a1, a2, b0, b1, b2, c0, c1, c2):
    """Whether segment ``pq`` crosses the plane of triangle ``abc`` inside it, away from
    its edges (strictly: a segment that ends on the plane, or lies in it, does not)."""
    dp = _orient(a0, a1, a2, b0, b1, b2, c0, c1, c2, p0, p1, p2)
    dq = _orient(a0, a1, a2, b0, b1, b2, c0, c1, c2, q0, q1, q2)
    if not ((dp > 0 and dq < 0) or (dp < 0 and dq > 0)):
        return False
    # the line pq passes through the interior: the three edges are seen turning
    # the same way (strictly) along it
    s0 = _orient(p0, p1, p2, a0, a1, a2, b0, b1, b2, q0, q1, q2)
    s1 = _orient(p0, p1, p2, b0, b1, b2, c0, c1, c2, q0, q1, q2)
    s2 = _orient(p0, p1, p2, c0, c1, c2, a0, a1, a2, q0, q1, q2)
    return (s0 > 0 and s1 > 0 and s2 > 0) or (s0 < 0 and s1 < 0 and s2 < 0)


@njit
def _faces_cross(fv, s, t, ta, tb, tc, V, E):
    """The face-face test of faces ``s`` and ``t`` (vertex indices ``fv`` (m, 3),
    corners ``ta``, ``tb``, ``tc`` (3, m)); ``V``, ``E``: (6, 3) scratch."""
    sv = 0
    i0 = i1 = 0
    for i in range(3):
        for j in range(3):
            if fv[s, i] == fv[t, j]:
                sv += 1
                i0, i1 = i, j
    if sv >= 2:
        return False
    for k in range(3):
        V[0, k], V[1, k], V[2, k] = ta[k, s], tb[k, s], tc[k, s]
        V[3, k], V[4, k], V[5, k] = ta[k, t], tb[k, t], tc[k, t]
    if sv == 0:
        return _triangles_cross(V, E)
    # one shared vertex: V[i0] == V[3 + i1]; the midpoints of each face's two edges
    # at it, against the other face
    for side in range(2):
        o, q = (0, 3) if side == 0 else (3, 0)
        c = i0 if side == 0 else i1
        j1, j2 = o + (c + 1) % 3, o + (c + 2) % 3
        sh = o + c
        if _pierces(0.5 * V[j1, 0] + 0.5 * V[sh, 0], 0.5 * V[j1, 1] + 0.5 * V[sh, 1],
                    0.5 * V[j1, 2] + 0.5 * V[sh, 2],
                    0.5 * V[j2, 0] + 0.5 * V[sh, 0], 0.5 * V[j2, 1] + 0.5 * V[sh, 1],
                    0.5 * V[j2, 2] + 0.5 * V[sh, 2],
                    V[q, 0], V[q, 1], V[q, 2], V[q + 1, 0], V[q + 1, 1], V[q + 1, 2],
                    V[q + 2, 0], V[q + 2, 1], V[q + 2, 2]):
            return True
    return False


def _self_hits_scratch(args, par):
    m = args[5].shape[1]
    if not par:
        return (np.empty((m, 6)),)
    return (_scratch("box", 6 * m, np.float64).reshape(m, 6),
            _scratch("own", m * numba.get_num_threads(), np.bool_).reshape(-1, m))


@njit
def _self_hits_serial(la, lb, leaf_rows, lo, hi, ta, tb, tc, fv, span, hit, box):
    m = ta.shape[1]
    for i in range(m):  # per-triangle boxes, one row each (one cache line)
        for k in range(3):
            box[i, k] = lo[k, i]
            box[i, 3 + k] = hi[k, i]
    _self_hits_range(la, lb, leaf_rows, box, ta, tb, tc, fv, span, hit, 0, la.shape[0])


@njit(parallel=True)
def _self_hits_par(la, lb, leaf_rows, lo, hi, ta, tb, tc, fv, span, hit, box, own,
                   nthreads):
    """Chunks of pairs dealt to the threads; each thread marks its own row of ``own``
    (scratch, at least (nthreads, m)), or-ed into ``hit`` at the end (a set: the same
    whatever the split)."""
    m = ta.shape[1]
    for i in numba.prange(m):
        for k in range(3):
            box[i, k] = lo[k, i]
            box[i, 3 + k] = hi[k, i]
    per = _CHUNKS_PER_THREAD
    nchunks = per * nthreads
    for i in numba.prange(m):  # get_thread_id() < get_num_threads()
        for t in range(nthreads):
            own[t, i] = False
    n = la.shape[0]
    for j in numba.prange(nchunks):
        r0, r1 = _chunk(_deal(j, per, nthreads), nchunks, n)
        _self_hits_range(la, lb, leaf_rows, box, ta, tb, tc, fv, span,
                         own[numba.get_thread_id()], r0, r1)
    for i in numba.prange(m):
        h = hit[i]
        for t in range(nthreads):
            h = h or own[t, i]
        hit[i] = h


self_hits_leaves = _dispatch(_self_hits_serial, _self_hits_par, "self_hits_leaves", size=_rows(0), threads=True, extra=_self_hits_scratch, doc="""The
    face-face test over the triangles of the leaf pairs ``(la, lb)`` (each unordered
    triangle pair once; a triangle's box against the other leaf's box, then the two
    triangles' boxes); ``hit[s]`` set for every face that crosses another (triangles in
    curve order).""")


@njit
def _self_hits_range(la, lb, leaf_rows, box, ta, tb, tc, fv, span, hit, r0, r1):
    """Pairs ``r0:r1`` of ``self_hits_leaves`` (``box``: the triangles' boxes)."""
    m = ta.shape[1]
    V = np.empty((6, 3))
    E = np.empty((6, 3))
    for i in range(r0, r1):
        A, B = la[i], lb[i]
        b0, b1, b2 = leaf_rows[9, B], leaf_rows[10, B], leaf_rows[11, B]
        b3, b4, b5 = leaf_rows[12, B], leaf_rows[13, B], leaf_rows[14, B]
        for x in range(span):
            s = A * span + x
            if s >= m:
                break
            s0, s1, s2 = box[s, 0], box[s, 1], box[s, 2]
            s3, s4, s5 = box[s, 3], box[s, 4], box[s, 5]
            if not ((s0 <= b3) and (b0 <= s3) and (s1 <= b4) and (b1 <= s4) and (s2 <= b5)
                    and (b2 <= s5)):
                continue
            y0 = x + 1 if A == B else 0
            for y in range(y0, span):
                t = B * span + y
                if t >= m:
                    break
                if not ((s0 <= box[t, 3]) and (box[t, 0] <= s3) and (s1 <= box[t, 4])
                        and (box[t, 1] <= s4) and (s2 <= box[t, 5]) and (box[t, 2] <= s5)):
                    continue
                if hit[s] and hit[t]:
                    continue
                if _faces_cross(fv, s, t, ta, tb, tc, V, E):
                    hit[s] = True
                    hit[t] = True


# --- closedness ---------------------------------------------------------------


@njit
def _find_root(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


def closed_clean_topology(f, n):
    """Whether faces ``f`` (m, 3) on ``n`` vertices form one closed, consistently
    wound, edge- and vertex-manifold surface: every half-edge ``a -> b`` is the only
    one from ``a`` to ``b`` and has exactly one twin ``b -> a``, no face repeats a
    vertex, the faces around every used vertex form a single fan, and all faces are
    connected through their vertices. (Then ``check_mesh`` finds no open, non-manifold,
    bow-tie, winding or duplicate-face problem and one component.) Half-edge
    ``3 i + k`` runs from corner ``k`` to corner ``k + 1`` of face ``i``."""
    return clean_scan(_NO_V, f, n, _NO_C, 0.0, False) == 2


_NO_V = np.zeros((1, 3))
_NO_C = np.zeros(3)


@njit
def _half_edges(f, n):
    """The half-edges of ``f`` by origin: ``start[v]:start[v + 1]`` index ``out``
    (half-edge ``3 i + k``: corner ``k`` to ``k + 1`` of face ``i``) and ``dest``
    (its end vertex). ``ok`` False (and empty arrays) where a face repeats a
    vertex or an index is out of range."""
    m = f.shape[0]
    deg = np.zeros(n + 1, np.int64)
    for i in range(m):
        a, b, c = f[i, 0], f[i, 1], f[i, 2]
        if a == b or b == c or c == a or a < 0 or b < 0 or c < 0 or a >= n or b >= n \
                or c >= n:
            return False, deg, np.empty(0, np.int64), np.empty(0, np.int64)
        deg[a + 1] += 1
        deg[b + 1] += 1
        deg[c + 1] += 1
    for v in range(n):
        deg[v + 1] += deg[v]
    start = deg
    fill = start[:n].copy()
    out = np.empty(3 * m, np.int64)
    dest = np.empty(3 * m, np.int64)
    for i in range(m):
        for k in range(3):
            a = f[i, k]
            out[fill[a]] = 3 * i + k
            dest[fill[a]] = f[i, (k + 1) % 3]
            fill[a] += 1
    return True, start, out, dest


@njit
def _vertex_ok(a, f, start, out, dest):
    """At vertex ``a`` (on :func:`_half_edges`): each half-edge leaving it is the only
    one to its end vertex and has exactly one twin, and its faces form one fan."""
    for j in range(start[a], start[a + 1]):
        b = dest[j]
        for jj in range(start[a], start[a + 1]):
            if jj != j and dest[jj] == b:
                return False
        twins = 0
        for jj in range(start[b], start[b + 1]):
            if dest[jj] == a:
                twins += 1
        if twins != 1:
            return False
    # one fan: from a half-edge a -> b of face i, the next one around a is the twin of
    # the half-edge c -> a that ends there (c: face i's third corner)
    d = start[a + 1] - start[a]
    if d == 0:
        return True
    h0 = out[start[a]]
    h = h0
    steps = 0
    while True:
        i, k = h // 3, h % 3
        c = f[i, (k + 2) % 3]
        nxt = -1
        for jj in range(start[a], start[a + 1]):
            if dest[jj] == c:
                nxt = out[jj]
                break
        steps += 1
        if nxt < 0 or steps > d:
            return False
        h = nxt
        if h == h0:
            break
    return steps == d


@njit
def _join_faces(f, n):
    """Union-find parents of ``n`` vertices joined through the faces ``f`` (each root
    the lowest vertex of its set)."""
    parent = np.arange(n)
    for i in range(f.shape[0]):
        for k in range(2):
            ra = _find_root(parent, f[i, k])
            rb = _find_root(parent, f[i, k + 1])
            if ra != rb:
                if ra < rb:
                    parent[rb] = ra
                else:
                    parent[ra] = rb
    return parent


@njit
def _one_component(f, n):
    """All faces connected through their vertices (union-find)."""
    m = f.shape[0]
    parent = _join_faces(f, n)
    r0 = _find_root(parent, f[0, 0])
    for i in range(m):
        if _find_root(parent, f[i, 0]) != r0:
            return False
    return True


@inputs("v", "f", "centre")
@njit
def face_area_volume(v, f, centre, out):
    """Per face, relative to ``centre`` as ``mesh.face_cross`` computes it: twice the
    area squared into ``out[i]``; returns the enclosed volume (sum of ``v0 . cross / 6``
    in face order) and the sum of the terms' magnitudes (for a rounding bound)."""
    vol = 0.0
    mag = 0.0
    for i in range(f.shape[0]):
        a, b, c = f[i, 0], f[i, 1], f[i, 2]
        a0, a1, a2 = v[a, 0] - centre[0], v[a, 1] - centre[1], v[a, 2] - centre[2]
        u0 = (v[b, 0] - centre[0]) - a0
        u1 = (v[b, 1] - centre[1]) - a1
        u2 = (v[b, 2] - centre[2]) - a2
        w0 = (v[c, 0] - centre[0]) - a0
        w1 = (v[c, 1] - centre[1]) - a1
        w2 = (v[c, 2] - centre[2]) - a2
        x0 = u1 * w2 - u2 * w1
        x1 = u2 * w0 - u0 * w2
        x2 = u0 * w1 - u1 * w0
        out[i] = x0 * x0 + x1 * x1 + x2 * x2
        t = (a0 * x0 + a1 * x1 + a2 * x2) / 6.0
        vol += t
        mag += abs(t)
    return vol, mag


@njit
def _jacobi_normal(A, V, rows, blk):
    """Rows 3-5 of block ``blk`` from its scatter matrix in ``A`` (overwritten; ``V``:
    scratch)."""
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(12):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        diag = A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]
        if not off > 1e-30 * diag:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            apq = A[p, q]
            if apq == 0.0:
                continue
            theta = (A[q, q] - A[p, p]) / (2.0 * apq)
            t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # A <- J^T A J, V <- V J
                akp, akq = A[k, p], A[k, q]
                A[k, p] = c * akp - s * akq
                A[k, q] = s * akp + c * akq
            for k in range(3):
                apk, aqk = A[p, k], A[q, k]
                A[p, k] = c * apk - s * aqk
                A[q, k] = s * apk + c * aqk
            for k in range(3):
                vkp, vkq = V[k, p], V[k, q]
                V[k, p] = c * vkp - s * vkq
                V[k, q] = s * vkp + c * vkq
    best = 0
    if A[1, 1] < A[best, best]:
        best = 1
    if A[2, 2] < A[best, best]:
        best = 2
    x0, x1, x2 = _unit3(V[0, best], V[1, best], V[2, best])
    if x0 == 0.0 and x1 == 0.0 and x2 == 0.0:
        x0 = 1.0
    rows[3, blk], rows[4, blk], rows[5, blk] = x0, x1, x2


@njit
def _unit_cross(v, f, i, centre):
    """``mesh.face_normals`` of face ``i`` of ``v`` (relative to ``centre``)."""
    a, b, c = f[i, 0], f[i, 1], f[i, 2]
    a0, a1, a2 = v[a, 0] - centre[0], v[a, 1] - centre[1], v[a, 2] - centre[2]
    u0 = (v[b, 0] - centre[0]) - a0
    u1 = (v[b, 1] - centre[1]) - a1
    u2 = (v[b, 2] - centre[2]) - a2
    w0 = (v[c, 0] - centre[0]) - a0
    w1 = (v[c, 1] - centre[1]) - a1
    w2 = (v[c, 2] - centre[2]) - a2
    x0 = u1 * w2 - u2 * w1
    x1 = u2 * w0 - u0 * w2
    x2 = u0 * w1 - u1 * w0
    length = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if length > 0:
        return x0 / length, x1 / length, x2 / length
    return 0.0, 0.0, 0.0


@_both(_rows(4), inputs=("vs", "cs", "vt", "ct", "f"))
def folded_faces(vs, cs, vt, ct, f, out):
    """``out[i]``: the unit normal of face ``i`` on ``vt`` points against the one on
    ``vs`` (negative dot product; zero-area faces are not folded). ``cs``, ``ct``: the
    bounding-box centres the normals are computed around, as ``mesh.face_normals``."""
    for i in numba.prange(f.shape[0]):
        n0, n1, n2 = _unit_cross(vs, f, i, cs)
        m0, m1, m2 = _unit_cross(vt, f, i, ct)
        out[i] = n0 * m0 + n1 * m1 + n2 * m2 < 0


@_both(_rows(1), inputs=("v", "f"))
def face_centroids(v, f, out):
    """``v[f].mean(axis=1)`` (the corners summed in order, then divided by 3)."""
    for i in numba.prange(f.shape[0]):
        a, b, c = f[i, 0], f[i, 1], f[i, 2]
        for k in range(3):
            out[i, k] = ((v[a, k] + v[b, k]) + v[c, k]) / 3.0


@njit
def winding_reps(k, spans, hit, offsets, need, inverse):
    """The ray of each of ``k`` points (``_winding``): the first point of its coarsest
    block that touches no triangle (``hit[offsets[L] + block]`` False at level ``L``,
    block size ``spans[L]``, coarsest first), else the point itself. The rays are in
    ascending order (nested blocks), so ``need`` gets each once, as ``np.unique``
    would, and ``inverse`` the ray of each point. Returns how many rays."""
    count = 0
    last = -1
    for i in range(k):
        r = i
        for L in range(spans.shape[0]):
            b = i // spans[L]
            if not hit[offsets[L] + b]:
                r = b * spans[L]
                break
        if r != last:
            need[count] = r
            count += 1
            last = r
        inverse[i] = count - 1
    return count


@njit
def source_components(v, f, wf, n, labels):
    """Connected pieces of a source surface, and how far its faces reach from their
    centres. ``labels[w]`` (``n`` welded vertices): the root of welded vertex ``w``'s
    component (faces ``wf``, the welded twins of ``f``, joined through shared welded
    vertices; -1 where no face uses ``w``). Returns the largest distance from a face
    centre (``v[f].mean(axis=1)``, as :func:`face_centroids`) to one of its corners."""
    parent = _join_faces(wf, n)
    for w in range(n):
        labels[w] = -1
    for i in range(wf.shape[0]):
        for k in range(3):
            w = wf[i, k]
            labels[w] = _find_root(parent, w)
    reach2 = 0.0
    for i in range(f.shape[0]):
        a, b, c = f[i, 0], f[i, 1], f[i, 2]
        m0 = ((v[a, 0] + v[b, 0]) + v[c, 0]) / 3.0
        m1 = ((v[a, 1] + v[b, 1]) + v[c, 1]) / 3.0
        m2 = ((v[a, 2] + v[b, 2]) + v[c, 2]) / 3.0
        for k in range(3):
            x = f[i, k]
            d0, d1, d2 = v[x, 0] - m0, v[x, 1] - m1, v[x, 2] - m2
            d = d0 * d0 + d1 * d1 + d2 * d2
            if d > reach2:
                reach2 = d
    return math.sqrt(reach2)


@njit
def first_of_each(label, n, out):
    """The index of the first occurrence of each value of ``label`` (values in
    ``[0, n)``), ascending, into ``out``; returns how many values occur."""
    seen = np.zeros(n, np.bool_)
    count = 0
    for i in range(label.shape[0]):
        x = label[i]
        if not seen[x]:
            seen[x] = True
            out[count] = i
            count += 1
    return count


@_both(_rows(0, 1))
def point_blocks_moments(p, s, rows, mom):
    """Rows 0-7 and 9-14 of the blocks of ``s`` consecutive points of ``p`` (3, n):
    box, centroid, radius around it, a unit normal (a block of four points: that of
    its two diagonals; others: the smallest eigenvector of its covariance; any unit
    vector gives valid bounds) and the thickness along it; and per block its
    moments about its centroid into ``mom`` (10, nblocks): the point count, the
    sum of ``x - centre`` (1-3) and the scatter matrix (4-9: xx, xy, xz, yy, yz,
    zz), for :func:`point_blocks_up`."""
    n = rows.shape[1]
    nchunks = min(n, 1024)
    for j in numba.prange(nchunks):
        r0, r1 = _chunk(j, nchunks, n)
        _moments_range(p, s, rows, mom, r0, r1)


@njit
def _moments_range(p, s, rows, mom, r0, r1):
    """Blocks ``r0:r1`` of ``point_blocks_moments``. The centre (rows 0-2) is the
    block's centroid: the slab through it along the best-fit normal is the
    thinnest (around the box centre it is thicker by the centroid's offset)."""
    npts = p.shape[1]
    A = np.empty((3, 3))
    V = np.empty((3, 3))
    for blk in range(r0, r1):
        i0 = blk * s
        i1 = min(i0 + s, npts)
        cnt = i1 - i0
        for j in range(3):
            lo = p[j, i0]
            hi = p[j, i0]
            tot = 0.0
            for i in range(i0, i1):
                x = p[j, i]
                tot += x
                if x < lo:
                    lo = x
                if x > hi:
                    hi = x
            rows[9 + j, blk] = lo
            rows[12 + j, blk] = hi
            c = tot / cnt
            rows[j, blk] = min(max(c, lo), hi)
        c0, c1, c2 = rows[0, blk], rows[1, blk], rows[2, blk]
        r2 = 0.0
        m0 = m1 = m2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for i in range(i0, i1):
            d0, d1, d2 = p[0, i] - c0, p[1, i] - c1, p[2, i] - c2
            dd = d0 * d0 + d1 * d1 + d2 * d2
            if dd > r2:
                r2 = dd
            m0 += d0
            m1 += d1
            m2 += d2
            s00 += d0 * d0
            s01 += d0 * d1
            s02 += d0 * d2
            s11 += d1 * d1
            s12 += d1 * d2
            s22 += d2 * d2
        rows[6, blk] = math.sqrt(r2)
        x0 = x1 = x2 = 0.0
        if cnt == 4:  # four points: the normal of their two diagonals
            u0, u1, u2 = (p[0, i0 + 2] - p[0, i0], p[1, i0 + 2] - p[1, i0],
                          p[2, i0 + 2] - p[2, i0])
            w0, w1, w2 = (p[0, i0 + 3] - p[0, i0 + 1], p[1, i0 + 3] - p[1, i0 + 1],
                          p[2, i0 + 3] - p[2, i0 + 1])
            x0, x1, x2 = _unit3(u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0)
        if x0 != 0.0 or x1 != 0.0 or x2 != 0.0:
            rows[3, blk], rows[4, blk], rows[5, blk] = x0, x1, x2
        else:
            _centred_normal(A, V, rows, blk, cnt, m0, m1, m2, s00, s01, s02, s11, s12, s22)
        _block_thick(p, s, rows, blk)
        mom[0, blk] = cnt
        mom[1, blk], mom[2, blk], mom[3, blk] = m0, m1, m2
        mom[4, blk], mom[5, blk], mom[6, blk] = s00, s01, s02
        mom[7, blk], mom[8, blk], mom[9, blk] = s11, s12, s22


@njit
def _centred_normal(A, V, rows, blk, cnt, m0, m1, m2, s00, s01, s02, s11, s12, s22):
    """Rows 3-5 of block ``blk``: the best-fit plane's normal, from the scatter matrix
    ``s`` about the box centre and the sum ``m`` of offsets from it (``cnt`` points):
    the covariance about the centroid is ``s - m m^T / cnt`` (the scatter about the
    box centre alone tilts the normal wherever the centroid is off the box centre)."""
    w = 1.0 / cnt if cnt > 0 else 0.0
    A[0, 0], A[0, 1], A[0, 2] = s00 - m0 * m0 * w, s01 - m0 * m1 * w, s02 - m0 * m2 * w
    A[1, 0], A[1, 1], A[1, 2] = A[0, 1], s11 - m1 * m1 * w, s12 - m1 * m2 * w
    A[2, 0], A[2, 1], A[2, 2] = A[0, 2], A[1, 2], s22 - m2 * m2 * w
    _jacobi_normal(A, V, rows, blk)


@_both(_rows(2, 1))
def point_blocks_up(child, cmom, rows, mom, fan):
    """The blocks of ``fan`` consecutive child blocks (rows and moments as
    :func:`point_blocks_moments`): the box and the centroid exactly; the radius as the
    largest ``|c_i - C| + r_i``; the normal of the combined scatter matrix; the
    thickness along it from each child's ball and slab, ``|n . (c_i - C)| + t_i
    |cos| + r_i |sin|`` (as the triangle tree's)."""
    n = rows.shape[1]
    nchunks = min(n, 1024)
    for j in numba.prange(nchunks):
        r0, r1 = _chunk(j, nchunks, n)
        _up_range(child, cmom, rows, mom, fan, r0, r1)


@njit
def _up_range(child, cmom, rows, mom, fan, r0, r1):
    nc = child.shape[1]
    A = np.empty((3, 3))
    V = np.empty((3, 3))
    for blk in range(r0, r1):
        c0 = blk * fan
        c1 = min(c0 + fan, nc)
        for k in range(3):
            lo = child[9 + k, c0]
            hi = child[12 + k, c0]
            for c in range(c0 + 1, c1):
                if child[9 + k, c] < lo:
                    lo = child[9 + k, c]
                if child[12 + k, c] > hi:
                    hi = child[12 + k, c]
            rows[9 + k, blk] = lo
            rows[12 + k, blk] = hi
            tot = 0.0
            cnt = 0.0
            for c in range(c0, c1):
                tot += cmom[0, c] * child[k, c] + cmom[1 + k, c]
                cnt += cmom[0, c]
            x = tot / cnt if cnt > 0 else (lo + hi) * 0.5
            rows[k, blk] = min(max(x, lo), hi)  # the centroid
        C0, C1, C2 = rows[0, blk], rows[1, blk], rows[2, blk]
        r = 0.0
        cnt = 0.0
        M0 = M1 = M2 = 0.0
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for c in range(c0, c1):
            d0, d1, d2 = child[0, c] - C0, child[1, c] - C1, child[2, c] - C2
            x = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + child[6, c]
            if x > r:
                r = x
            w = cmom[0, c]
            m0, m1, m2 = cmom[1, c], cmom[2, c], cmom[3, c]
            cnt += w
            M0 += m0 + w * d0
            M1 += m1 + w * d1
            M2 += m2 + w * d2
            s00 += cmom[4, c] + 2.0 * m0 * d0 + w * d0 * d0
            s01 += cmom[5, c] + m0 * d1 + d0 * m1 + w * d0 * d1
            s02 += cmom[6, c] + m0 * d2 + d0 * m2 + w * d0 * d2
            s11 += cmom[7, c] + 2.0 * m1 * d1 + w * d1 * d1
            s12 += cmom[8, c] + m1 * d2 + d1 * m2 + w * d1 * d2
            s22 += cmom[9, c] + 2.0 * m2 * d2 + w * d2 * d2
        rows[6, blk] = r
        mom[0, blk] = cnt
        mom[1, blk], mom[2, blk], mom[3, blk] = M0, M1, M2
        mom[4, blk], mom[5, blk], mom[6, blk] = s00, s01, s02
        mom[7, blk], mom[8, blk], mom[9, blk] = s11, s12, s22
        _centred_normal(A, V, rows, blk, cnt, M0, M1, M2, s00, s01, s02, s11, s12, s22)
        n0, n1, n2 = rows[3, blk], rows[4, blk], rows[5, blk]
        t = 0.0
        for c in range(c0, c1):
            d0, d1, d2 = child[0, c] - C0, child[1, c] - C1, child[2, c] - C2
            cos = abs(n0 * child[3, c] + n1 * child[4, c] + n2 * child[5, c])
            x = abs(n0 * d0 + n1 * d1 + n2 * d2) + child[7, c] * cos \
                + child[6, c] * math.sqrt(_mx(1.0 - cos * cos, 0.0))
            if x > t:
                t = x
        rows[7, blk] = t


@njit
def point_tree(x, lo, span, bits, low, spans, exact, order, p, rows, mom, offsets):
    """The whole tree of :class:`outline._Points` in one serial call (it holds no
    lock: it can run beside fast-simplification, which holds Python's): the curve
    order of the rows of ``x`` (n, 3) (``hilbert_codes`` on the grid ``lo, span,
    bits``, sorted with the row index in the ``low`` low bits), the points in that
    order into ``p`` (3, n), and the blocks of every level, finest first (block
    sizes ``spans``; the ``exact`` finest from their points, the others from their
    children; row 8 zero). Level ``L`` has ``c = offsets[L + 1] - offsets[L]``
    blocks, its rows at ``rows[15 * offsets[L]:15 * offsets[L + 1]]`` as (15, c)
    and its moments at ``mom[10 * offsets[L]:...]`` as (10, c)."""
    n = x.shape[0]
    code = np.empty(n, np.uint64)
    _hilbert_rows(x, lo, span, bits, code, 0, n)
    for i in range(n):
        code[i] = (code[i] << np.uint64(low)) | np.uint64(i)
    code.sort()
    mask = np.uint64((1 << low) - 1)
    for i in range(n):
        j = np.int64(code[i] & mask)
        order[i] = j
        p[0, i], p[1, i], p[2, i] = x[j, 0], x[j, 1], x[j, 2]
    for L in range(spans.shape[0]):
        a, b = offsets[L], offsets[L + 1]
        R = rows[15 * a:15 * b].reshape((15, b - a))
        M = mom[10 * a:10 * b].reshape((10, b - a))
        if L < exact:
            _moments_range(p, spans[L], R, M, 0, b - a)
        else:
            c = offsets[L - 1]
            _up_range(rows[15 * c:15 * a].reshape((15, a - c)),
                      mom[10 * c:10 * a].reshape((10, a - c)), R, M,
                      spans[L] // spans[L - 1], 0, b - a)
        for j in range(b - a):
            R[8, j] = 0.0


@_both(_rows(1), inputs=("v", "f", "centre"))
def clean_scan(v, f, n, centre, cos_limit, creases):
    """Whether faces ``f`` (m, 3) on ``n`` vertices form one closed, consistently wound,
    edge- and vertex-manifold surface (:func:`closed_clean_topology`), and with
    ``creases`` whether an edge is a concave crease as
    :func:`outlinebake.core.regions.concave_edges` decides it (both faces have
    area, their unit normals (``mesh.face_normals``, around ``centre``) meet at a
    cosine below ``cos_limit`` and each face's far vertex lies in front of the
    other face's plane), on one half-edge table. Returns 0 (not one clean closed
    surface), 1 (clean, with a concave crease) or 2 (clean, none; or ``creases``
    False). The vertices and the faces are tested in parallel."""
    if f.shape[0] == 0:
        return 0
    ok, start, out, dest = _half_edges(f, n)
    if not ok:
        return 0
    bad = np.zeros(n, np.bool_)
    for a in numba.prange(n):
        bad[a] = not _vertex_ok(a, f, start, out, dest)
    for a in range(n):
        if bad[a]:
            return 0
    if not _one_component(f, n):
        return 0
    if creases:
        m = f.shape[0]
        hit = np.zeros(m, np.bool_)
        for i in numba.prange(m):
            hit[i] = _face_creased(v, f, centre, cos_limit, start, out, dest, i)
        for i in range(m):
            if hit[i]:
                return 1
    return 2


@njit
def _face_creased(v, f, centre, cos_limit, start, out, dest, i):
    """Whether an edge of face ``i`` (from its lower vertex) is a concave crease."""
    na0, na1, na2 = _unit_cross(v, f, i, centre)
    if na0 == 0.0 and na1 == 0.0 and na2 == 0.0:
        return False
    for k in range(3):
        a, b = f[i, k], f[i, (k + 1) % 3]
        if a > b:
            continue  # each edge once, from its lower vertex
        h2 = -1
        for jj in range(start[b], start[b + 1]):
            if dest[jj] == a:
                h2 = out[jj]
                break
        if h2 < 0:
            continue
        j, kk = h2 // 3, h2 % 3
        nb0, nb1, nb2 = _unit_cross(v, f, j, centre)
        if nb0 == 0.0 and nb1 == 0.0 and nb2 == 0.0:
            continue
        cos = na0 * nb0 + na1 * nb1 + na2 * nb2
        if not cos < cos_limit:
            continue
        far_a = f[i, (k + 2) % 3]
        far_b = f[j, (kk + 2) % 3]
        e0, e1, e2 = v[a, 0] - centre[0], v[a, 1] - centre[1], v[a, 2] - centre[2]
        sa = (na0 * ((v[far_b, 0] - centre[0]) - e0) + na1 * ((v[far_b, 1] - centre[1]) - e1)
              + na2 * ((v[far_b, 2] - centre[2]) - e2))
        sb = (nb0 * ((v[far_a, 0] - centre[0]) - e0) + nb1 * ((v[far_a, 1] - centre[1]) - e1)
              + nb2 * ((v[far_a, 2] - centre[2]) - e2))
        if sa + sb > 0:
            return True
    return False
