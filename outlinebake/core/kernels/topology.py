"""Kernels of the topology scans: whether faces form one closed, consistently
wound, manifold surface (with the concave creases in the same pass), and the
connected pieces of a surface.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import njit
from .parallel import both, rows_of
from .vec import unit_cross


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
        if a == b or b == c or c == a or a < 0 or b < 0 or c < 0 or a >= n or b >= n or c >= n:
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


@both(rows_of(1), inputs=("v", "f", "centre"))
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
    na0, na1, na2 = unit_cross(v, f, i, centre)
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
        nb0, nb1, nb2 = unit_cross(v, f, j, centre)
        if nb0 == 0.0 and nb1 == 0.0 and nb2 == 0.0:
            continue
        cos = na0 * nb0 + na1 * nb1 + na2 * nb2
        if not cos < cos_limit:
            continue
        far_a = f[i, (k + 2) % 3]
        far_b = f[j, (kk + 2) % 3]
        e0, e1, e2 = v[a, 0] - centre[0], v[a, 1] - centre[1], v[a, 2] - centre[2]
        sa = (
            na0 * ((v[far_b, 0] - centre[0]) - e0)
            + na1 * ((v[far_b, 1] - centre[1]) - e1)
            + na2 * ((v[far_b, 2] - centre[2]) - e2)
        )
        sb = (
            nb0 * ((v[far_a, 0] - centre[0]) - e0)
            + nb1 * ((v[far_a, 1] - centre[1]) - e1)
            + nb2 * ((v[far_a, 2] - centre[2]) - e2)
        )
        if sa + sb > 0:
            return True
    return False
