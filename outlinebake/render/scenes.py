"""Small procedural scenes with known answers, for tests, benchmarks and examples."""

from __future__ import annotations

import numpy as np

from ..core.mesh import Mesh, Node, Scene


def box_mesh(name: str, lo, hi) -> Mesh:
    """A closed, outward box from corner ``lo`` to ``hi`` (12 triangles)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    v = lo + c * (hi - lo)
    f = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ],
        np.int64,
    )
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
            out.append(
                (m.vertices.min(0) + n.transform[:3, 3], m.vertices.max(0) + n.transform[:3, 3])
            )
    return out


def l_block(name: str = "L", lo=(0.0, 0.0, 0.0), size: float = 1.0) -> Mesh:
    """An L-shaped closed block (two unit-high boxes fused): one concave vertical crease."""
    s = float(size)
    lo = np.asarray(lo, np.float64)
    # outline of the L in the xz-plane, counter-clockwise seen from +y
    ring = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], np.float64) * s
    n = len(ring)
    bottom = np.c_[ring[:, 0], np.zeros(n), ring[:, 1]] + lo
    top = bottom + np.array([0.0, s, 0.0])
    v = np.concatenate([bottom, top])
    faces = []
    # caps: the L split into two rectangles (0,1,2,3 and 0,3,4,5)
    for quad in ((0, 1, 2, 3), (0, 3, 4, 5)):
        a, b, c, d = quad
        faces += [[n + a, n + c, n + b], [n + a, n + d, n + c]]  # top faces +y
        faces += [[a, b, c], [a, c, d]]  # bottom faces -y
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, n + j, j], [i, n + i, n + j]]
    return Mesh(name, v, np.array(faces, np.int64))


def box_room(size=(6.0, 3.0, 4.0), crate: bool = False, name: str = "room") -> Scene:
    """A closed room facing inwards (negative volume), optionally with a crate on its floor."""
    sx, sy, sz = size
    outer = box_mesh(name, (-sx / 2, 0.0, -sz / 2), (sx / 2, sy, sz / 2))
    room = outer.replace(faces=outer.faces[:, ::-1])
    meshes, nodes = [room], [Node(f"/{name}", np.eye(4), 0)]
    if crate:
        meshes.append(box_mesh("crate", (-0.5, 0.0, -0.5), (0.5, 1.0, 0.5)))
        nodes.append(Node("/crate", translation((0.8, 0.0, 0.3)), 1))
    return Scene(tuple(meshes), tuple(nodes), source=f"{name}{'_with_crate' if crate else ''}")


def corridor(length: float = 12.0) -> Scene:
    """A science-fiction corridor: a long inward room, pillars along both walls, a crate.

    The paper's third scene, whose room mesh its authors did not prepare.
    """
    hall = box_room((length, 3.0, 3.0), name="corridor")
    room = hall.meshes[0]
    pillar = box_mesh("pillar", (-0.2, 0.0, -0.2), (0.2, 3.0, 0.2))
    crate = box_mesh("crate", (-0.4, 0.0, -0.4), (0.4, 0.8, 0.4))
    nodes = [Node("/corridor", np.eye(4), 0)]
    for i, x in enumerate(np.linspace(-length / 2 + 1.5, length / 2 - 1.5, 4)):
        for side, z in (("n", -1.3), ("s", 1.3)):
            nodes.append(Node(f"/pillar_{side}{i}", translation((x, 0.0, z)), 1))
    nodes.append(Node("/crate", translation((1.0, 0.0, 0.2)), 2))
    return Scene((room, pillar, crate), tuple(nodes), source="corridor")


def l_block_on_floor() -> Scene:
    """The L-shaped block standing on a floor slab (its own crease and the floor contact)."""
    floor = box_mesh("floor", (-3.0, -0.4, -3.0), (3.0, 0.0, 3.0))
    block = l_block()
    return Scene(
        (floor, block),
        (Node("/floor", np.eye(4), 0), Node("/L", translation((-1.0, 0.0, -1.0)), 1)),
        source="l_block_on_floor",
    )
