"""Numba kernels of the weld (:func:`outlinebake.core.mesh.weld` with ``compiled=True``):
the grid cell of every vertex and the groups of equal cells by a hash table, in
one pass each instead of NumPy's sort; the same result as the NumPy grid weld.
"""

from __future__ import annotations

import numpy as np

from .._jit import inputs, njit

_EMPTY = -1
#: floats of larger magnitude do not convert to int64 exactly (the weld falls back)
_INT_LIMIT = 4.0e18


@njit
def _hash(a, b, c, mask):
    """Slot of the key ``(a, b, c)`` in a table of ``mask + 1`` slots (a 64-bit mix)."""
    h = a * np.int64(-7046029254386353131) + b * np.int64(-4658895280553007687)
    h = (h ^ (h >> 31)) + c * np.int64(-6939452855193903323)
    h ^= h >> 29
    h *= np.int64(-4265267296055464877)
    h ^= h >> 32
    return h & mask


@inputs("v")
@njit
def bbox(v, lo, hi):
    """``lo, hi = v.min(axis=0), v.max(axis=0)`` of a non-empty, finite (n, 3) array."""
    for j in range(3):
        lo[j] = v[0, j]
        hi[j] = v[0, j]
    for i in range(1, v.shape[0]):
        for j in range(3):
            x = v[i, j]
            if x < lo[j]:
                lo[j] = x
            if x > hi[j]:
                hi[j] = x


@njit
def weld_keys(v, centre, cell, keys):
    """The grid cell of each vertex (``cell > 0``) or its bits (otherwise, with -0.0
    folded into 0.0), as ``mesh.weld`` computes them. Returns False where a cell index
    does not fit an int64 (the caller falls back to ``mesh.weld``)."""
    n = v.shape[0]
    if cell > 0:
        for i in range(n):
            for j in range(3):
                s = np.floor((v[i, j] - centre[j]) / cell + 0.5)
                if not -_INT_LIMIT < s < _INT_LIMIT:
                    return False
                keys[i, j] = np.int64(s)
    else:
        bits = v.view(np.int64)
        for i in range(n):
            for j in range(3):
                keys[i, j] = 0 if v[i, j] == 0.0 else bits[i, j]
    return True


@njit
def weld_groups(keys, table, slots, inverse, first):
    """Group equal rows of ``keys`` (from ``weld_keys``) with a hash table.

    ``table``: int32, a power of two at least twice the vertex count, all -1;
    ``slots``: scratch, one per vertex. Writes ``inverse`` (group of each vertex)
    and ``first[:k]`` (lowest member of each group) and returns ``k``. Groups are
    numbered in order of first appearance: the same result as ``mesh.weld``, by
    one pass instead of a sort.
    """
    n = keys.shape[0]
    mask = np.int64(table.shape[0] - 1)
    for i in range(n):  # all slots first: the probes below overlap in memory
        slots[i] = _hash(keys[i, 0], keys[i, 1], keys[i, 2], mask)
    k = np.int32(0)
    for i in range(n):
        h = slots[i]
        while True:
            g = table[h]
            if g == _EMPTY:
                table[h] = k
                first[k] = i
                inverse[i] = k
                k += np.int32(1)
                break
            r = first[g]
            if keys[r, 0] == keys[i, 0] and keys[r, 1] == keys[i, 1] and keys[r, 2] == keys[i, 2]:
                inverse[i] = g
                break
            h = (h + 1) & mask
    return k


@njit
def take_faces(faces, inverse, out):
    """``out = inverse[faces]``."""
    for i in range(faces.shape[0]):
        out[i, 0] = inverse[faces[i, 0]]
        out[i, 1] = inverse[faces[i, 1]]
        out[i, 2] = inverse[faces[i, 2]]


@njit
def take_rows(a, index, out):
    """``out = a[index]`` for (., 3) float arrays."""
    for i in range(index.shape[0]):
        r = index[i]
        out[i, 0] = a[r, 0]
        out[i, 1] = a[r, 1]
        out[i, 2] = a[r, 2]
