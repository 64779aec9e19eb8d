"""Generate the three example scenes in examples/scenes/, playing the roles of the paper's.

The paper (Park & Baek 2021, Table 1) measured three scenes that cannot be
copied here; these procedural stand-ins have the same character:

* ``desert_city.glb`` - "Small Desert City": outdoor alleys of flat-walled
  buildings (boxes, L-shaped blocks, stepped roofs, low walls) on a ground slab.
  Corners are between objects and inside the L-shaped blocks.
* ``temple.glb`` - "Cartoon Temple Building": an interior filled with
  rectangular blocks: a hall (a room: its faces point inwards), pillars,
  stepped platforms, an altar and stacked blocks.
* ``corridor.glb`` - "Corridor": a science-fiction corridor whose room mesh the
  paper's authors did not prepare: one inward mesh that carries the ribs of the
  walls and ceiling and a raised walkway (its own creases, which one outline
  cannot see), with wall panels, a pipe and crates as separate meshes.

Meshes are shared between nodes (instancing) wherever the same block repeats.
The output is deterministic: a test regenerates the files and compares bytes.

Run:  python examples/make_scenes.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import outlinebake as ob
from outlinebake.render.scenes import box_mesh, l_block, translation

OUT = Path(__file__).resolve().parent / "scenes"


def _tessellate(mesh: ob.Mesh, levels: int) -> ob.Mesh:
    """Midpoint subdivision (flat stays flat): real assets have far more triangles than
    a box needs, and the counting pass pays for every one."""
    import trimesh

    v, f = mesh.vertices, mesh.faces
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    return mesh.replace(vertices=np.asarray(v, np.float64), faces=np.asarray(f, np.int64))


def _room(name: str, lo, hi) -> ob.Mesh:
    b = box_mesh(name, lo, hi)
    return b.replace(faces=b.faces[:, ::-1])


def desert_city(seed: int = 7) -> ob.Scene:
    rng = np.random.default_rng(seed)
    ground = _tessellate(box_mesh("ground", (-18.0, -0.5, -18.0), (18.0, 0.0, 18.0)), 5)
    stepped = box_mesh("roof_step", (-0.6, 0.0, -0.6), (0.6, 0.6, 0.6))
    wall = box_mesh("low_wall", (-2.0, 0.0, -0.15), (2.0, 0.9, 0.15))
    meshes = [ground, stepped, wall]
    nodes = [ob.Node("/ground", np.eye(4), 0)]
    # a 5 x 5 grid of blocks with alleys between them; each house its own mesh (no
    # scaled instances: an outline scaled unevenly would not keep its extent)
    for i in range(5):
        for j in range(5):
            x, z = (i - 2) * 6.5, (j - 2) * 6.5
            sx, sz = round(float(rng.uniform(1.4, 2.4)), 2), round(float(rng.uniform(1.4, 2.4)), 2)
            h = float(rng.choice([2.5, 3.0, 4.0, 5.5]))
            if (i + 2 * j) % 5 == 0:  # L-shaped houses: their own concave crease
                house = l_block(f"house_{i}_{j}", lo=(-sx, 0.0, -sz), size=sx)
                house = house.replace(vertices=house.vertices * np.array([1.0, h / sx, 1.0]))
            else:
                house = box_mesh(f"house_{i}_{j}", (-sx, 0.0, -sz), (sx, h, sz))
            meshes.append(_tessellate(house, 3))
            nodes.append(
                ob.Node(f"/block_{i}_{j}/house", translation((x, 0.0, z)), len(meshes) - 1)
            )
            if h >= 4.0:  # a smaller storey on the roof (one shared mesh)
                nodes.append(ob.Node(f"/block_{i}_{j}/roof", translation((x + 0.3, h, z - 0.2)), 1))
            if (i + j) % 3 == 0:  # a low wall along the alley, touching the house
                nodes.append(
                    ob.Node(f"/block_{i}_{j}/wall", translation((x, 0.0, z + sz + 0.15)), 2)
                )
    return ob.Scene(tuple(meshes), tuple(nodes), source="desert_city")


def temple() -> ob.Scene:
    hall = _tessellate(_room("hall", (-10.0, 0.0, -7.0), (10.0, 8.0, 7.0)), 5)
    pillar = _tessellate(box_mesh("pillar", (-0.5, 0.0, -0.5), (0.5, 8.0, 0.5)), 3)
    steps = [
        box_mesh(
            f"step{k}", (-4.0 + 0.8 * k, 0.0, -3.0 + 0.6 * k), (4.0 - 0.8 * k, 0.4, 3.0 - 0.6 * k)
        )
        for k in range(3)
    ]
    altar = box_mesh("altar", (-1.2, 0.0, -0.8), (1.2, 1.1, 0.8))
    block = box_mesh("block", (-0.5, 0.0, -0.5), (0.5, 1.0, 0.5))
    meshes = (hall, pillar, *steps, altar, block)
    nodes = [ob.Node("/hall", np.eye(4), 0)]
    for k, x in enumerate((-7.5, -2.5, 2.5, 7.5)):
        for side, z in (("n", -5.0), ("s", 5.0)):
            nodes.append(ob.Node(f"/pillars/{side}{k}", translation((x, 0.0, z)), 1))
    # a stepped platform: each step on the one below, smaller
    for k in range(3):
        nodes.append(ob.Node(f"/platform/step{k}", translation((0.0, 0.4 * k, 0.0)), 2 + k))
    nodes.append(ob.Node("/platform/altar", translation((0.0, 1.2, 0.0)), 5))
    # blocks stacked against the back wall and in a corner
    spots = [
        (-9.5, 0.0, -2.0),
        (-9.5, 0.0, -1.0),
        (-9.5, 1.0, -1.5),
        (8.5, 0.0, 6.5),
        (9.5, 0.0, 6.5),
        (9.5, 1.0, 6.5),
        (-4.0, 0.0, 6.5),
        (4.0, 0.0, -6.5),
    ]
    for k, p in enumerate(spots):
        nodes.append(ob.Node(f"/blocks/b{k}", translation(p), 6))
    return ob.Scene(meshes, tuple(nodes), source="temple")


def _manifold_mesh(name: str, solid) -> ob.Mesh:
    m = solid.to_mesh()
    return ob.Mesh(
        name, np.asarray(m.vert_properties, np.float64)[:, :3], np.asarray(m.tri_verts, np.int64)
    )


def corridor() -> ob.Scene:
    """The room mesh carries the corridor's structure itself: ribs framing the walls
    and ceiling are cut out of one inward mesh (the space inside minus the ribs),
    as a modelled sci-fi corridor would be. One outline of it sees none of that."""
    import manifold3d as m3

    length, width, height = 24.0, 4.0, 3.2
    space = m3.Manifold.cube([length, height, width]).translate([-length / 2, 0.0, -width / 2])
    ribs = []
    for x in np.arange(-length / 2 + 2.0, length / 2 - 1.0, 3.0):
        for z0 in (-width / 2 - 0.1, width / 2 - 0.35):  # wall ribs, 0.25 into the corridor
            ribs.append(m3.Manifold.cube([0.4, height + 0.2, 0.45]).translate([x - 0.2, -0.1, z0]))
        ribs.append(
            m3.Manifold.cube([0.4, 0.45, width + 0.2]).translate(  # ceiling beam
                [x - 0.2, height - 0.3, -width / 2 - 0.1]
            )
        )
    # a raised walkway edge along one wall
    ribs.append(
        m3.Manifold.cube([length + 0.2, 0.25, 0.6]).translate(
            [-length / 2 - 0.1, -0.1, width / 2 - 0.5]
        )
    )
    interior = space - m3.Manifold.batch_boolean(ribs, m3.OpType.Add)
    room = _manifold_mesh("corridor", interior)
    room = _tessellate(room.replace(faces=room.faces[:, ::-1]), 2)  # inward: a room
    panel = _tessellate(box_mesh("wall_panel", (-0.9, 0.4, -0.08), (0.9, 2.2, 0.08)), 2)
    pipe = box_mesh("pipe", (-length / 2, -0.12, -0.12), (length / 2, 0.12, 0.12))
    crate = box_mesh("crate", (-0.45, 0.0, -0.45), (0.45, 0.9, 0.45))
    meshes = (room, panel, pipe, crate)
    nodes = [ob.Node("/corridor", np.eye(4), 0)]
    for k, x in enumerate(np.arange(-length / 2 + 3.5, length / 2 - 1.0, 6.0)):
        nodes.append(ob.Node(f"/panels/n{k}", translation((x, 0.0, -width / 2 + 0.08)), 1))
    nodes.append(ob.Node("/pipes/a", translation((0.0, height - 0.42, -1.2)), 2))
    for k, (x, z) in enumerate([(-6.5, 0.3), (-5.6, 0.3), (3.5, -1.0), (8.0, 0.0)]):
        nodes.append(ob.Node(f"/crates/c{k}", translation((x, 0.0, z)), 3))
    return ob.Scene(meshes, tuple(nodes), source="corridor")


SCENES = {"desert_city": desert_city, "temple": temple, "corridor": corridor}


def main(out: Path | None = None) -> list[Path]:
    out = out or OUT
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, make in SCENES.items():
        path = out / f"{name}.glb"
        scene = make()
        ob.write_scene(path, scene)
        written.append(path)
        print(
            f"wrote {path}: {len(scene.nodes)} nodes, {len(scene.meshes)} meshes, "
            f"{sum(scene.meshes[n.mesh].n_faces for n in scene.nodes if n.mesh is not None)} "
            "triangles placed"
        )
    return written


if __name__ == "__main__":
    main()
