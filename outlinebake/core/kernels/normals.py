"""Numba kernels of :mod:`outlinebake.core.normals` (Algorithm 2, the miter).

Each kernel is one or a few sequential passes over the faces or the vertices;
they do in compiled loops exactly what the NumPy reference in ``normals.py``
does with array operations, in the same order of floating-point operations
wherever that order is fixed (sums in face order, clusters in leader order),
so the two agree to rounding and each is bitwise deterministic.

Importing this module compiles nothing: each kernel compiles on its first
call (seconds) and its machine code is cached on disk (where: see
:mod:`outlinebake.core._jit`), so later processes load it in milliseconds.
``normals.py`` imports this module only when a kernel is first needed.

The kernels write into arrays the caller allocates with NumPy: NumPy asks the
kernel for transparent huge pages for large arrays, numba's allocator does not,
and first-touch page faults on 4 KiB pages cost more than the kernels' arithmetic.
Arrays passed in are read-only views where they are inputs (one compiled
signature per kernel).

Dot products and squared lengths are summed as ``(x0 y0 + x2 y2) + x1 y1``,
the order ``np.einsum("ij,ij->i", ...)`` uses on the machines this was written
on, so that thresholds (the dedup angle, the single-cluster test) decide the
same way as in the NumPy reference.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from .weld import take_rows


@njit
def _dot(a0, a1, a2, b0, b1, b2):
    """``a . b`` in the order of ``np.einsum("ij,ij->i")`` (see the module docstring)."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@njit
def scale_take_rows(a, scale, index, out):
    """``a *= scale`` in place, then ``out = a[index]``."""
    for i in range(a.shape[0]):
        a[i, 0] *= scale
        a[i, 1] *= scale
        a[i, 2] *= scale
    take_rows(a, index, out)


# --------------------------------------------------------------------------
# integrated normals


@njit
def _before(i, j, d, key):
    """Corner ``i`` sorts strictly before ``j``: larger dot, then smaller key."""
    return d[i] > d[j] or (d[i] == d[j] and key[i] < key[j])


@njit
def _stable_sort(order, n, d, key, tmp):
    """Sort ``order[:n]`` (indices into ``d``, ``key``) stably by ``_before``: insertion
    sort for the usual few corners, bottom-up merge sort through ``tmp`` above 24."""
    if n <= 24:
        for i in range(1, n):
            x = order[i]
            j = i - 1
            while j >= 0 and _before(x, order[j], d, key):
                order[j + 1] = order[j]
                j -= 1
            order[j + 1] = x
        return
    width = 1
    while width < n:
        lo = 0
        while lo < n:
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            a, b = lo, mid
            for o in range(lo, hi):
                # take from the right run only where it sorts strictly first: stable
                if b < hi and (a >= mid or _before(order[b], order[a], d, key)):
                    tmp[o] = order[b]
                    b += 1
                else:
                    tmp[o] = order[a]
                    a += 1
            lo = hi
        for o in range(n):
            order[o] = tmp[o]
        width *= 2


@njit
def _face_normal(wv, wf, i, c0, c1, c2, area_limit, height_limit):
    """Corners, unit normal and whether face ``i`` has one (not degenerate), as
    ``mesh.face_cross`` and ``normals._normalise`` compute them (relative to ``c``).

    Degenerate: a repeated index, an area at most ``area_limit``, or a height
    (twice the area over the longest edge) at most ``height_limit``."""
    a, b, c = wf[i, 0], wf[i, 1], wf[i, 2]
    p0, p1, p2 = wv[a, 0] - c0, wv[a, 1] - c1, wv[a, 2] - c2
    e0, e1, e2 = (wv[b, 0] - c0) - p0, (wv[b, 1] - c1) - p1, (wv[b, 2] - c2) - p2
    g0, g1, g2 = (wv[c, 0] - c0) - p0, (wv[c, 1] - c1) - p1, (wv[c, 2] - c2) - p2
    x = e1 * g2 - e2 * g1
    y = e2 * g0 - e0 * g2
    z = e0 * g1 - e1 * g0
    length = np.sqrt(_dot(x, y, z, x, y, z))
    if length > 0:
        x, y, z = x / length, y / length, z / length
    else:
        x, y, z = 0.0, 0.0, 0.0
    longest = max(
        _dot(e0, e1, e2, e0, e1, e2),
        _dot(g0, g1, g2, g0, g1, g2),
        _dot(g0 - e0, g1 - e1, g2 - e2, g0 - e0, g1 - e1, g2 - e2),
    )
    good = not (
        a == b
        or b == c
        or c == a
        or 0.5 * length <= area_limit
        or length <= height_limit * np.sqrt(longest)
    )
    return a, b, c, x, y, z, good


@njit
def corner_means(
    wv, wf, centre, area_limit, height_limit, cos_half, fn, acc, count, total, start, degenerate
):
    """First part of ``normals.integrated_normals``: face normals, the mean normal of
    each vertex and whether its corner normals all lie within half the dedup angle
    of it (then it is the vertex's one unique normal).

    Writes ``fn`` (unit face normals), ``acc[:, :3]`` (the normalised means; ``acc``
    must be zero), ``acc[:, 3]`` (the smallest dot of a corner normal with the
    mean), ``total`` and ``count`` of the one-cluster vertices (``count`` of the
    others: their number of corners, and ``start``: where their corners will go),
    ``degenerate[:d]``. Returns ``(d, vertices to cluster, their corners, the most
    corners at one of them)``.
    """
    k = wv.shape[0]
    m = wf.shape[0]
    c0, c1, c2 = centre[0], centre[1], centre[2]
    n_degenerate = 0
    for i in range(m):
        a, b, c, x, y, z, good = _face_normal(wv, wf, i, c0, c1, c2, area_limit, height_limit)
        fn[i, 0], fn[i, 1], fn[i, 2] = x, y, z
        if not good:
            degenerate[n_degenerate] = i
            n_degenerate += 1
            continue
        for q in (a, b, c):  # sums in face order, as np.bincount
            acc[q, 0] += x
            acc[q, 1] += y
            acc[q, 2] += z
            acc[q, 3] += 1.0
    for q in range(k):
        count[q] = np.int64(acc[q, 3])
        x, y, z = acc[q, 0], acc[q, 1], acc[q, 2]
        length = np.sqrt(_dot(x, y, z, x, y, z))
        if length > 0:
            acc[q, 0], acc[q, 1], acc[q, 2] = x / length, y / length, z / length
        else:
            acc[q, 0], acc[q, 1], acc[q, 2] = 0.0, 0.0, 0.0
        acc[q, 3] = np.inf
    j = 0
    for i in range(m):
        if j < n_degenerate and degenerate[j] == i:
            j += 1
            continue
        x, y, z = fn[i, 0], fn[i, 1], fn[i, 2]
        for q in (wf[i, 0], wf[i, 1], wf[i, 2]):
            d = _dot(x, y, z, acc[q, 0], acc[q, 1], acc[q, 2])
            if d < acc[q, 3]:
                acc[q, 3] = d
    n_multi = 0
    n_corners = 0
    max_corners = 0
    for q in range(k):
        if count[q] > 0 and acc[q, 3] >= cos_half:  # one cluster: the mean
            total[q, 0], total[q, 1], total[q, 2] = acc[q, 0], acc[q, 1], acc[q, 2]
            count[q] = 1
        else:
            total[q, 0], total[q, 1], total[q, 2] = 0.0, 0.0, 0.0
            if count[q] > 0:
                start[q] = n_corners
                n_corners += count[q]
                n_multi += 1
                max_corners = max(max_corners, count[q])
    return n_degenerate, n_multi, n_corners, max_corners


@njit
def cluster(
    wf,
    fn,
    degenerate,
    cos_dedup,
    cos_half,
    sort_key,
    acc,
    count,
    total,
    start,
    fill,
    cn,
    gram,
    gram_vertices,
):
    """Second part: leader clustering at the vertices that ``corner_means`` left with
    their number of corners in ``count`` (``acc[q, 3] < cos_half``).

    Writes their ``total`` and ``count``, ``gram[:g]`` and ``gram_vertices[:g]``;
    ``fill`` and ``cn`` (one row per corner) are scratch. Returns ``g``.
    """
    k = acc.shape[0]
    m = wf.shape[0]
    # the normals around each vertex that needs clustering, in face order
    for q in range(k):
        if count[q] > 0 and not acc[q, 3] >= cos_half:
            fill[q] = start[q]
    j = 0
    for i in range(m):
        if j < degenerate.shape[0] and degenerate[j] == i:
            j += 1
            continue
        for q in (wf[i, 0], wf[i, 1], wf[i, 2]):
            if not acc[q, 3] >= cos_half:
                r = fill[q]
                cn[r, 0], cn[r, 1], cn[r, 2] = fn[i, 0], fn[i, 1], fn[i, 2]
                fill[q] = r + 1
    max_corners = 0
    for q in range(k):
        if count[q] > 0 and not acc[q, 3] >= cos_half:
            max_corners = max(max_corners, count[q])
    d = np.empty(max_corners)
    key = np.empty(max_corners)
    order = np.empty(max_corners, np.int64)
    tmp = np.empty(max_corners, np.int64)
    member = np.empty(max_corners, np.int64)
    reps = np.empty((max_corners, 3))
    k0, k1, k2 = sort_key[0], sort_key[1], sort_key[2]
    n_gram = 0
    for q in range(k):
        if count[q] == 0 or acc[q, 3] >= cos_half:
            continue
        s = start[q]
        nc = count[q]
        m0, m1, m2 = acc[q, 0], acc[q, 1], acc[q, 2]
        for j in range(nc):
            x, y, z = cn[s + j, 0], cn[s + j, 1], cn[s + j, 2]
            d[j] = _dot(x, y, z, m0, m1, m2)
            key[j] = (x * k0 + y * k1) + z * k2
            order[j] = j
            member[j] = -1
        # closest to the mean first, ties by the projection on sort_key, then face order
        _stable_sort(order, nc, d, key, tmp)
        # leader clustering: the first unassigned corner takes every unassigned corner
        # within the dedup angle of it
        n_cl = 0
        for a in range(nc):
            ia = order[a]
            if member[ia] >= 0:
                continue
            member[ia] = n_cl
            l0, l1, l2 = cn[s + ia, 0], cn[s + ia, 1], cn[s + ia, 2]
            for b in range(a + 1, nc):
                ib = order[b]
                if (
                    member[ib] < 0
                    and _dot(cn[s + ib, 0], cn[s + ib, 1], cn[s + ib, 2], l0, l1, l2) >= cos_dedup
                ):
                    member[ib] = n_cl
            n_cl += 1
        for c in range(n_cl):
            reps[c, 0], reps[c, 1], reps[c, 2] = 0.0, 0.0, 0.0
        for a in range(nc):  # member sums in sorted order
            ia = order[a]
            c = member[ia]
            reps[c, 0] += cn[s + ia, 0]
            reps[c, 1] += cn[s + ia, 1]
            reps[c, 2] += cn[s + ia, 2]
        t0, t1, t2 = 0.0, 0.0, 0.0
        for c in range(n_cl):  # unique normals and their sum, in leader order
            x, y, z = reps[c, 0], reps[c, 1], reps[c, 2]
            length = np.sqrt(_dot(x, y, z, x, y, z))
            if length > 0:
                x, y, z = x / length, y / length, z / length
            else:
                x, y, z = 0.0, 0.0, 0.0
            reps[c, 0], reps[c, 1], reps[c, 2] = x, y, z
            t0 += x
            t1 += y
            t2 += z
        total[q, 0], total[q, 1], total[q, 2] = t0, t1, t2
        count[q] = n_cl
        if n_cl >= 3:
            gram_vertices[n_gram] = q
            for r in range(3):
                for t in range(3):
                    g = 0.0
                    for c in range(n_cl):
                        g += reps[c, r] * reps[c, t]
                    gram[n_gram, r, t] = g
            n_gram += 1
    return n_gram


@njit
def finish(total, count, inverse, normals, valid, fallback, src_normals, src_valid, src_count):
    """Last part: unit normals, validity, the vertices whose unique normals cancel
    (``fallback[:j]``, their normals still to be replaced) and the per-source
    arrays through ``inverse``. Returns ``j``."""
    n_fallback = 0
    for q in range(total.shape[0]):
        x, y, z = total[q, 0], total[q, 1], total[q, 2]
        length = np.sqrt(_dot(x, y, z, x, y, z))
        if length > 0:
            normals[q, 0], normals[q, 1], normals[q, 2] = x / length, y / length, z / length
        else:
            normals[q, 0], normals[q, 1], normals[q, 2] = 0.0, 0.0, 0.0
        ok = count[q] > 0
        if ok and length <= 1e-9 * count[q]:
            ok = False
            fallback[n_fallback] = q
            n_fallback += 1
        valid[q] = ok
    take_rows(normals, inverse, src_normals)
    for i in range(inverse.shape[0]):
        src_valid[i] = valid[inverse[i]]
        src_count[i] = count[inverse[i]]
    return n_fallback


# --------------------------------------------------------------------------
# miter


@njit
def miter(count, total, gram, gram_vertices, fallback, welded_normals, miter_limit, x, clamped):
    """Miter directions into ``x`` (zero on entry) and the clamped vertices into
    ``clamped[:c]`` (see ``normals.miter_directions``). Returns ``c``."""
    k = count.shape[0]
    for q in range(k):
        c = count[q]
        if c == 1:
            x[q, 0], x[q, 1], x[q, 2] = total[q, 0], total[q, 1], total[q, 2]
        elif c == 2:
            # u1 + u2 = total; 1 + u1 . u2 = |total|^2 / 2 (no cancellation near -1)
            t0, t1, t2 = total[q, 0], total[q, 1], total[q, 2]
            denom = 0.5 * _dot(t0, t1, t2, t0, t1, t2)
            if denom > 0:
                x[q, 0], x[q, 1], x[q, 2] = t0 / denom, t1 / denom, t2 / denom
    inv = np.empty(3)
    proj = np.empty(3)
    for s in range(gram_vertices.shape[0]):
        # pinv(gram) total by the eigen-decomposition (LAPACK, as np.linalg.eigh)
        q = gram_vertices[s]
        vals, vecs = np.linalg.eigh(gram[s])
        cut = 1e-10 * vals[2]
        for j in range(3):
            if vals[j] > cut:
                inv[j] = 1.0 / (vals[j] if vals[j] > 0 else 1.0)
            else:
                inv[j] = 0.0
        for j in range(3):
            proj[j] = (
                vecs[0, j] * total[q, 0] + vecs[1, j] * total[q, 1] + vecs[2, j] * total[q, 2]
            ) * inv[j]
        for r in range(3):
            x[q, r] = vecs[r, 0] * proj[0] + vecs[r, 1] * proj[1] + vecs[r, 2] * proj[2]
    for q in fallback:  # where the normals cancelled: the fallback direction
        x[q, 0], x[q, 1], x[q, 2] = (
            welded_normals[q, 0],
            welded_normals[q, 1],
            welded_normals[q, 2],
        )
    n_clamped = 0
    for q in range(k):
        length = np.sqrt(_dot(x[q, 0], x[q, 1], x[q, 2], x[q, 0], x[q, 1], x[q, 2]))
        if length > miter_limit:
            f = miter_limit / length
            x[q, 0] *= f
            x[q, 1] *= f
            x[q, 2] *= f
            clamped[n_clamped] = q
            n_clamped += 1
    return n_clamped
