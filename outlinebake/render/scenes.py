"""Small procedural scenes with known answers, for tests, benchmarks and examples."""

from __future__ import annotations

import numpy as np

from ..core.mesh import Mesh, Node, Scene


def box_mesh(name: str, lo, hi) -> Mesh:
    """A closed, outward box from corner ``lo`` to ``hi`` (12 triangles)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    v = lo + c * (hi - lo)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int64)
    return Mesh(name, v, f)


def translation(offset) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = offset
    return t


def boxes_on_floor(offset=(0.0, 0.0, 0.0), scale: float = 1.0) -> Scene:
    """A 10 x 10 floor slab (top at y = 0) with three unit boxes standing on it.

    One box mesh is drawn by three nodes (instancing). ``offset`` moves and
    ``scale`` scales the whole scene (for precision tests).
    """
    s = float(scale)
    floor = box_mesh("floor", np.array([-5, -0.5, -5]) * s, np.array([5, 0, 5]) * s)
    box = box_mesh("box", np.array([-0.5, 0, -0.5]) * s, np.array([0.5, 1, 0.5]) * s)
    o = np.asarray(offset, np.float64)
    nodes = [Node("/floor", translation(o), 0)]
    for i, (x, z) in enumerate([(-2.0, -1.5), (1.5, -2.0), (0.5, 2.0)]):
        nodes.append(Node(f"/box{i}", translation(o + np.array([x, 0, z]) * s), 1))
    return Scene((floor, box), tuple(nodes), source="boxes_on_floor")


def box_positions(scene: Scene) -> list[np.ndarray]:
    """World-space (lo, hi) of every box node of :func:`boxes_on_floor`."""
    out = []
    for n in scene.nodes:
        if n.mesh == 1:
            m = scene.meshes[1]
            out.append((m.vertices.min(0) + n.transform[:3, 3], m.vertices.max(0) + n.transform[:3, 3]))
    return out
