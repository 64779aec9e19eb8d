"""Closedness of triangle meshes: one predicate per question.

- :func:`proved_clean`: a sufficient O(faces) test that ``check_mesh`` finds
  nothing in a mesh and the weld merges none of its vertices.
- :func:`check_verdict`: ``check_mesh``'s verdict (closed, and every code it
  reports), with :func:`proved_clean` as its fast path.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh
from .normals import _bbox


def check_verdict(v: np.ndarray, f: np.ndarray, weld_tolerance: float,
                  inward: bool = False) -> tuple[bool, tuple[str, ...]]:
    """``check_mesh``'s verdict on a shell: closed (no error), and every code it reports.

    A shell that :func:`proved_clean` proves clean gets ``(True, ())`` without
    running the rule set; any other shell is checked in full.
    """
    if proved_clean(v, f, weld_tolerance, inward):
        return True, ()
    from .check import CheckOptions, check_mesh

    rep = check_mesh(Mesh("shell", v, f), CheckOptions(weld_tolerance=weld_tolerance,
                                                       mesh_class="room" if inward
                                                       else "object"))
    return rep.is_closed, tuple(fd.code for fd in rep.findings)


def proved_clean(v: np.ndarray, f: np.ndarray, weld_tolerance: float,
                 inward: bool = False, topology: bool | None = None) -> bool:
    """Whether ``check_mesh`` (default rules, this weld tolerance, ``mesh_class`` room
    when ``inward``, else object) certainly finds nothing at all in the mesh, and
    the weld merges none of its vertices (so the faces themselves, not only their
    welded twins, form a closed surface).

    A sufficient test in O(faces): :func:`.check.clean_welded_stats` (one closed,
    wound, manifold piece; areas and volume clearly above the thresholds, with
    the class's sign). False means "not proven": the caller runs the rule set.
    ``topology``: the verdict of ``closed_clean_topology`` on ``f``, where the
    caller has it.
    """
    from .check import CheckOptions, clean_welded_stats
    from .normals import _weld_numba

    v = np.asarray(v, np.float64)
    f = np.ascontiguousarray(f, np.int64)
    if len(f) < 4 or f.ndim != 2 or f.shape[1] != 3 or not np.all(np.isfinite(v)):
        return False
    lo, hi = _bbox(v)
    if not weld_tolerance * float(np.linalg.norm(hi - lo)) > 0:
        return False  # no weld grid
    w, lo, hi = _weld_numba(v, f, weld_tolerance)
    if len(w.vertices) != len(v):
        return False  # the weld merges vertices: topology changes
    opts = CheckOptions(weld_tolerance=weld_tolerance, mesh_class="room" if inward else "object")
    return clean_welded_stats(v, f, lo, hi, opts, topology) is not None
