"""How many outline volumes hold a point: the count the renderer's depth-fail
pass must produce there, computed geometrically (exact winding numbers).

:func:`coverage` is the oracle of the mask: `verify` samples visible pixels and
compares the rendered count with it, the tests of the outline builders check
their volumes with it. It reads outlines as they are given (a side-car, or
outlines baked in memory) and depends on none of the builders.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .mesh import Scene, connected_components, signed_volumes, transform_points


def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of a closed triangle mesh around each point (int64, exact sign
    tests in float64 relative to the mesh's centre)."""
    from .spatial import winding

    v = np.asarray(vertices, np.float64)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(p) == 0 or len(faces) == 0:
        return np.zeros(len(p), np.int64)
    centre = (v.min(axis=0) + v.max(axis=0)) / 2
    return np.asarray(winding(v - centre, np.asarray(faces, np.int64), p - centre), np.int64)


def coverage(scene: Scene, outlines: Scene, points: np.ndarray) -> np.ndarray:
    """How many outline volumes contain each world-space point: the count the
    renderer must produce there (a point counts 2 or more in a corner).

    ``outlines`` places outline meshes with its nodes (a side-car, or
    :func:`~outlinebake.outlines.bake_outlines`). A closed inward
    component (a room's single shell) bounds the unbounded solid outside it,
    so it adds its winding number plus one. A node that mirrors its mesh counts
    as the mesh does in its own space, as the renderer draws it (front faces
    turned with the handedness). ``scene`` is accepted for symmetry
    with the renderer and to check that the two belong together.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if not np.isfinite(p).all():
        raise InputError("points must be finite")
    del scene
    total = np.zeros(len(p), np.int64)
    inward: dict[int, int] = {}  # closed inward parts of each mesh
    for node in outlines.nodes:
        if node.mesh is None or not outlines.meshes[node.mesh].n_faces:
            continue
        m = outlines.meshes[node.mesh]
        if node.mesh not in inward:
            n, labels = connected_components(m.faces, m.n_vertices)
            inward[node.mesh] = int((signed_volumes(m.vertices, m.faces, labels, n) < 0).sum())
        # in the mesh's own space: a mirrored node is drawn with its front faces turned
        # (glTF's rule, and the renderer's), so its outward parts stay outward and the
        # count there is the one of the mesh as authored
        local = transform_points(p, np.linalg.inv(node.transform))
        total += winding_numbers(m.vertices, m.faces, local) + inward[node.mesh]
    return total
