"""Kernels of the self-intersection test of a triangle mesh
(:func:`outlinebake.core.spatial.self_intersections`).

The face-face test of pymeshlab's ``compute_selection_by_self_intersections_per_face``
(VCG ``Clean::TestFaceFaceIntersection``, as pymeshlab 2025.7 behaves), in
float64 and without its absolute epsilons: faces sharing an edge (or all three
vertices: duplicates are ``check``'s OB007) never cross; faces sharing one vertex
cross where the segment between the midpoints of one face's two edges at that
vertex pierces the other face's interior, strictly (either way round); faces
sharing nothing cross where no plane separates them even weakly (a
separating-axis test: touching and coplanar faces do not cross).
"""

from __future__ import annotations

import numba
import numpy as np

from .._jit import njit
from .parallel import CHUNKS_PER_THREAD, chunk, deal, dispatch, rows_of, scratch


@njit
def _orient(a0, a1, a2, b0, b1, b2, c0, c1, c2, p0, p1, p2):
    """``((b - a) x (c - a)) . (p - a)``: positive where ``p`` is in front of ``abc``."""
    u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
    w0, w1, w2 = c0 - a0, c1 - a1, c2 - a2
    return (
        (u1 * w2 - u2 * w1) * (p0 - a0)
        + (u2 * w0 - u0 * w2) * (p1 - a1)
        + (u0 * w1 - u1 * w0) * (p2 - a2)
    )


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
            d = (
                (V[q + k, 0] - V[o, 0]) * n0
                + (V[q + k, 1] - V[o, 1]) * n1
                + (V[q + k, 2] - V[o, 2]) * n2
            )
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
def faces_cross(fv, s, t, ta, tb, tc, V, E):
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
        if _pierces(
            0.5 * V[j1, 0] + 0.5 * V[sh, 0],
            0.5 * V[j1, 1] + 0.5 * V[sh, 1],
            0.5 * V[j1, 2] + 0.5 * V[sh, 2],
            0.5 * V[j2, 0] + 0.5 * V[sh, 0],
            0.5 * V[j2, 1] + 0.5 * V[sh, 1],
            0.5 * V[j2, 2] + 0.5 * V[sh, 2],
            V[q, 0],
            V[q, 1],
            V[q, 2],
            V[q + 1, 0],
            V[q + 1, 1],
            V[q + 1, 2],
            V[q + 2, 0],
            V[q + 2, 1],
            V[q + 2, 2],
        ):
            return True
    return False


def _self_hits_scratch(args, par):
    m = args[5].shape[1]
    if not par:
        return (np.empty((m, 6)),)
    return (
        scratch("box", 6 * m, np.float64).reshape(m, 6),
        scratch("own", m * numba.get_num_threads(), np.bool_).reshape(-1, m),
    )


@njit
def _self_hits_serial(la, lb, leaf_rows, lo, hi, ta, tb, tc, fv, span, hit, box):
    m = ta.shape[1]
    for i in range(m):  # per-triangle boxes, one row each (one cache line)
        for k in range(3):
            box[i, k] = lo[k, i]
            box[i, 3 + k] = hi[k, i]
    _self_hits_range(la, lb, leaf_rows, box, ta, tb, tc, fv, span, hit, 0, la.shape[0])


@njit(parallel=True)
def _self_hits_par(la, lb, leaf_rows, lo, hi, ta, tb, tc, fv, span, hit, box, own, nthreads):
    """Chunks of pairs dealt to the threads; each thread marks its own row of ``own``
    (scratch, at least (nthreads, m)), or-ed into ``hit`` at the end (a set: the same
    whatever the split)."""
    m = ta.shape[1]
    for i in numba.prange(m):
        for k in range(3):
            box[i, k] = lo[k, i]
            box[i, 3 + k] = hi[k, i]
    per = CHUNKS_PER_THREAD
    nchunks = per * nthreads
    for i in numba.prange(m):  # get_thread_id() < get_num_threads()
        for t in range(nthreads):
            own[t, i] = False
    n = la.shape[0]
    for j in numba.prange(nchunks):
        r0, r1 = chunk(deal(j, per, nthreads), nchunks, n)
        _self_hits_range(
            la, lb, leaf_rows, box, ta, tb, tc, fv, span, own[numba.get_thread_id()], r0, r1
        )
    for i in numba.prange(m):
        h = hit[i]
        for t in range(nthreads):
            h = h or own[t, i]
        hit[i] = h


self_hits_leaves = dispatch(
    _self_hits_serial,
    _self_hits_par,
    "self_hits_leaves",
    size=rows_of(0),
    threads=True,
    extra=_self_hits_scratch,
    doc="""The face-face test over the triangles of the leaf pairs ``(la, lb)`` (each
    unordered triangle pair once; a triangle's box against the other leaf's box, then
    the two triangles' boxes); ``hit[s]`` set for every face that crosses another
    (triangles in curve order).""",
)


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
            if not (
                (s0 <= b3)
                and (b0 <= s3)
                and (s1 <= b4)
                and (b1 <= s4)
                and (s2 <= b5)
                and (b2 <= s5)
            ):
                continue
            y0 = x + 1 if A == B else 0
            for y in range(y0, span):
                t = B * span + y
                if t >= m:
                    break
                if not (
                    (s0 <= box[t, 3])
                    and (box[t, 0] <= s3)
                    and (s1 <= box[t, 4])
                    and (box[t, 1] <= s4)
                    and (s2 <= box[t, 5])
                    and (box[t, 2] <= s5)
                ):
                    continue
                if hit[s] and hit[t]:
                    continue
                if faces_cross(fv, s, t, ta, tb, tc, V, E):
                    hit[s] = True
                    hit[t] = True
