"""Rooms, concave creases and open surfaces: classification, slabs, the geometric oracle.

The oracle is :func:`coverage`: how many outline volumes hold a point. On a
surface point it is what the renderer must count; it is checked against the
renderer here and in ``verify`` (``geometric``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import asset, cube_mesh

from outlinebake.core.check import check_mesh
from outlinebake.core.coverage import coverage
from outlinebake.core.mesh import Mesh, Node, Scene, edge_topology, face_normals, signed_volumes
from outlinebake.core.outline import OutlineOptions
from outlinebake.core.regions import (
    ConcaveOptions,
    classify_components,
    concave_outline,
    crease_patches,
    mesh_class,
    mesh_outline,
    patch_slab,
)
from outlinebake.errors import ConfigError
from outlinebake.render.scenes import box_room, corridor, l_block, l_block_on_floor

R = 0.1


def closed_and_outward(v, f) -> bool:
    topo = edge_topology(f, len(v))
    vol = signed_volumes(v, f, np.zeros(len(f), np.int64), 1)[0]
    return bool((topo.face_count == 2).all() and (topo.winding == 0).all() and vol > 0)


def single(mesh: Mesh, outline: Mesh) -> tuple[Scene, Scene]:
    return Scene.single(mesh), Scene.single(outline)


def min_face_distance(v, f, points) -> float:
    """Exact smallest distance from points to the triangles (brute force, small inputs)."""
    a, b, c = (v[f[:, i]][None] for i in range(3))
    p = np.asarray(points, float)[:, None]
    ab, ac, ap = b - a, c - a, p - a
    n = np.cross(ab, ac)
    nn = np.einsum("...i,...i", n, n)
    # inside the triangle's prism: distance to the plane
    u = np.einsum("...i,...i", np.cross(ap, ac), n) / nn
    w = np.einsum("...i,...i", np.cross(ab, ap), n) / nn
    plane = np.abs(np.einsum("...i,...i", ap, n)) / np.sqrt(nn)
    inside = (u >= 0) & (w >= 0) & (u + w <= 1)

    def seg(x, y):
        d = y - x
        t = np.clip(np.einsum("...i,...i", p - x, d) / np.einsum("...i,...i", d, d), 0, 1)
        q = x + t[..., None] * d
        return np.linalg.norm(p - q, axis=-1)

    edge = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return float(np.where(inside, np.minimum(plane, edge), edge).min())


# ------------------------------------------------------------------ classification


def test_classification_of_objects_rooms_and_open_surfaces():
    cube = cube_mesh()
    _, comps = classify_components(cube.vertices, cube.faces)
    assert [c.mesh_class for c in comps] == ["object"]
    room = cube.replace(faces=cube.faces[:, ::-1])
    _, comps = classify_components(room.vertices, room.faces)
    assert [c.mesh_class for c in comps] == ["room"] and comps[0].volume < 0
    _, comps = classify_components(cube.vertices, cube.faces[2:])
    assert comps[0].mesh_class == "open" and not comps[0].closed
    both = Mesh(
        "m",
        np.vstack([cube.vertices, cube.vertices + 3]),
        np.vstack([cube.faces, cube.faces[2:] + 8]),
    )
    labels, comps = classify_components(both.vertices, both.faces)
    assert [c.mesh_class for c in comps] == ["object", "open"] and mesh_class(comps) == "open"


def test_options_are_validated():
    with pytest.raises(ConfigError):
        ConcaveOptions(crease_angle=0)
    with pytest.raises(ConfigError):
        ConcaveOptions(slab_epsilon=1.5)


# ------------------------------------------------------------------ patches and slabs


def test_a_convex_mesh_keeps_its_ordinary_shell():
    out, rep = mesh_outline(cube_mesh(), OutlineOptions(extent=R))
    assert rep.kind == "shell" and rep.inside_all and rep.mesh_class == "object"
    assert out.n_faces == 12


def test_l_block_crease_counts_two_and_convex_edges_once():
    L = l_block()
    n, labels, creases = crease_patches(L.vertices, L.faces)
    assert creases >= 1 and n >= 2
    out, rep = concave_outline(L, OutlineOptions(extent=R))
    assert rep.inside_all and rep.closed and rep.slabs == n
    sc, ol = single(L, out)
    pts = np.array(
        [
            [1.03, 0.5, 1.0],
            [1.0, 0.5, 1.03],  # on either wall, next to the inner crease
            [1.0, 0.5, 1.5],
            [1.5, 0.5, 1.0],  # the same walls, far from it
            [2.0, 0.5, 0.97],
            [1.97, 0.5, 1.0],  # either side of a convex vertical edge
            [2.0, 0.97, 0.5],
            [1.97, 1.0, 0.5],  # either side of a convex top edge
            [0.5, 1.0, 0.5],
            [1.5, 0.0, 0.5],  # the middle of the top and the bottom
            [2.0, 1.0, 1.0],
            [1.0, 1.0, 1.0],  # a convex corner, the top of the crease
        ]
    )
    count = coverage(sc, ol, pts)
    np.testing.assert_array_equal(count, [2, 2, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2])
    # no surface point lies on an outline face (no coplanar faces, no z-fighting)
    src = np.vstack([L.vertices, L.vertices[L.faces].mean(axis=1)])
    assert min_face_distance(out.vertices, out.faces, src) > 1e-3 * R


def test_a_mirrored_node_counts_as_its_mesh_does():
    """The renderer draws a mirrored node with its front faces turned (glTF's rule), so
    an outward outline stays outward and a room's inward shell inward: the oracle counts
    a mirrored point as the mesh counts it in its own space (it once negated the winding
    and counted every outward part as inverted: the virtual city's 26 mirrored nodes
    added 26 to every pixel's count, and verify's count agreement read 0 %)."""
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirror[0, 3] = 7.0
    L = l_block()
    shell, _ = mesh_outline(L, OutlineOptions(extent=R), ConcaveOptions(mode="ignore"))
    room = box_room((6.0, 3.0, 4.0)).meshes[0]
    walls, _ = mesh_outline(room, OutlineOptions(extent=R), ConcaveOptions(mode="ignore"))
    rng = np.random.default_rng(5)
    for outline, lo, hi in ((shell, -0.5, 2.5), (walls, -3.5, 3.5)):
        pts = rng.uniform(lo, hi, (400, 3))
        plain = coverage(Scene.single(outline), Scene.single(outline), pts)
        placed = Scene((outline,), (Node("/m", mirror, 0),))
        seen = coverage(placed, placed, pts @ mirror[:3, :3].T + mirror[:3, 3])
        np.testing.assert_array_equal(seen, plain)
        assert set(np.unique(plain)) >= {0, 1}


def test_ignore_keeps_the_papers_single_outline():
    L = l_block()
    out, rep = mesh_outline(L, OutlineOptions(extent=R), ConcaveOptions(mode="ignore"))
    assert rep.kind == "shell"
    sc, ol = single(L, out)
    assert coverage(sc, ol, np.array([[1.03, 0.5, 1.0]]))[0] == 1  # the crease is lost


def test_a_room_splits_into_its_walls_and_counts_its_corners():
    scene = box_room((6.0, 3.0, 4.0))
    room = scene.meshes[0]
    out, rep = mesh_outline(room, OutlineOptions(extent=R))
    assert rep.kind == "slabs" and rep.mesh_class == "room"
    assert rep.slabs is not None and rep.slabs.patches == 6
    assert rep.inside_all and rep.closed
    sc, ol = single(room, out)
    pts = np.array(
        [
            [0.0, 0.0, 0.0],
            [0.0, 1.5, -2.0],
            [3.0, 1.5, 0.0],  # floor, wall centres
            [2.95, 0.0, 0.0],
            [3.0, 0.05, 0.0],
            [2.97, 1.5, -1.97],  # near creases
            [3.0, 0.0, 2.0],
        ]
    )  # a corner of three walls
    np.testing.assert_array_equal(coverage(sc, ol, pts), [1, 1, 1, 2, 2, 2, 3])
    # every slab is a bounded solid: the camera inside the room is inside none
    assert coverage(sc, ol, np.array([[0.0, 1.5, 0.0]]))[0] == 0
    # the paper's single inward shell: one everywhere on the walls (its corners lost),
    # and the room's interior is outside its solid
    shell, srep = mesh_outline(room, OutlineOptions(extent=R), ConcaveOptions(mode="ignore"))
    sc, ol = single(room, shell)
    np.testing.assert_array_equal(coverage(sc, ol, pts), [1] * len(pts))
    assert coverage(sc, ol, np.array([[0.0, 1.5, 0.0]]))[0] == 0


def _open_plate_with_hole() -> Mesh:
    # a 3 x 3 grid of unit squares in the xz-plane facing +y, the middle square left out
    v = np.array([[x, 0.0, z] for z in range(4) for x in range(4)], np.float64)
    faces = []
    for i in range(3):
        for j in range(3):
            if (i, j) == (1, 1):
                continue
            a = i * 4 + j
            faces += [[a, a + 4, a + 5], [a, a + 5, a + 1]]
    return Mesh("plate", v, np.array(faces))


@pytest.mark.parametrize("case", ["hole", "one_triangle", "bowtie"])
def test_hard_patches_give_closed_non_degenerate_slabs(case):
    if case == "hole":
        mesh = _open_plate_with_hole()
    elif case == "one_triangle":
        mesh = Mesh(
            "tri", np.array([[0, 0, 0], [1, 0, 0], [0, 0, -1]], float), np.array([[0, 1, 2]])
        )
    else:  # two triangles that share only a vertex: the boundary touches itself
        mesh = Mesh(
            "bowtie",
            np.array([[0, 0, 0], [1, 0, 0], [1, 0, -1], [-1, 0, 0], [-1, 0, 1]], float),
            np.array([[0, 1, 2], [0, 3, 4]]),
        )
    n, _ = face_normals(mesh.vertices, mesh.faces)
    assert (n[:, 1] > 0.99).all()
    out, rep = mesh_outline(mesh, OutlineOptions(extent=R))
    assert rep.kind == "slabs" and rep.mesh_class == "open"
    assert rep.inside_all and rep.closed
    # every slab component closed, outward, without zero-area faces
    from outlinebake.core.mesh import connected_components

    k, labels = connected_components(out.faces, out.n_vertices)
    for c in range(k):
        f = out.faces[labels == c]
        assert closed_and_outward(out.vertices, f)
    assert face_normals(out.vertices, out.faces)[1].min() > 1e-6 * R * R
    assert not [
        f
        for f in check_mesh(out).findings
        if f.code in ("OB001", "OB002", "OB004", "OB005", "OB006")
    ]
    src = np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)])
    sc, ol = single(mesh, out)
    count = coverage(sc, ol, src)
    assert (count >= 1).all()
    # every point once, but the vertex where two fans touch: both slabs hold it
    assert (count[1:] == 1).all() and count[0] == (2 if case == "bowtie" else 1)
    assert min_face_distance(out.vertices, out.faces, src) > 1e-3 * R
    if case == "hole":  # the hole is not covered: a point in its middle counts 0
        assert coverage(sc, ol, np.array([[1.5, 0.0, 1.5]]))[0] == 0


def test_patch_slab_of_a_closed_patch_is_its_offset_surface():
    cube = cube_mesh()
    v, f, is_slab = patch_slab(cube.vertices, cube.faces, R, 0.05 * R)
    assert not is_slab and len(f) == 12
    np.testing.assert_allclose(np.abs(v).max(axis=0), 0.5 + R)


def test_slabs_are_deterministic_and_do_not_depend_on_face_order():
    L = l_block()
    a, _ = concave_outline(L, OutlineOptions(extent=R))
    b, _ = concave_outline(L, OutlineOptions(extent=R))
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    perm = np.random.default_rng(3).permutation(L.n_faces)
    c, rep = concave_outline(L.replace(faces=L.faces[perm]), OutlineOptions(extent=R))
    assert rep.inside_all
    pts = np.array([[1.03, 0.5, 1.0], [1.5, 0.5, 1.0], [2.0, 0.5, 0.97]])
    sc = Scene.single(L)
    np.testing.assert_array_equal(
        coverage(sc, Scene.single(a), pts), coverage(sc, Scene.single(c), pts)
    )


@pytest.mark.parametrize(
    "rel",
    [
        "a_recast_nav_test/nav_test.obj",
        "c_spot_cow/spot.obj",
        "c_khronos_duck/Duck.gltf",
        "e_usdwg_chess_knight_usdc/Knight_geom.usd",
    ],
)
def test_real_meshes_are_enclosed_by_their_slabs(rel):
    from outlinebake.io import read_scene

    scene = read_scene(asset(rel))
    for mesh in scene.meshes[:2]:
        out, rep = mesh_outline(mesh, OutlineOptions(extent_rel=0.02))
        assert rep.inside_all and rep.closed, rep


# ------------------------------------------------------------------ the renderer agrees

SCENES = {
    "l_block_on_floor": l_block_on_floor,
    "box_room": box_room,
    "room_with_crate": lambda: box_room(crate=True),
    "corridor": corridor,
}


@pytest.mark.parametrize("name", list(SCENES))
def test_split_masks_creases_and_contacts_against_ray_traced_ao(name):
    """Acceptance: with split, recall >= 0.95 against ray-traced AO (AO < 0.9) while the
    open floor and wall centres stay out of the mask; ignore shows the paper's recall."""
    pytest.importorskip("embreex")
    from outlinebake.outlines import verify
    from outlinebake.render import RenderOptions
    from outlinebake.render.verify import VerifyOptions

    scene = SCENES[name]()
    opts = VerifyOptions(views=2, repeat=1, reference=True, reference_samples=32)
    render = RenderOptions(width=200, height=136, radius=0.3)
    split = verify(scene, render=render, options=opts).overall
    ignore = verify(
        scene, render=render, options=opts, concave=ConcaveOptions(mode="ignore")
    ).overall
    assert split["reference"]["mask"]["recall"] >= 0.95
    assert split["mask"]["coverage_pixels"] < 0.4
    assert split["geometric"]["agreement"] >= 0.995
    assert split["mask"]["outside_outlines"] == 0.0
    if name != "l_block_on_floor":  # rooms: one outline cannot see their corners
        assert ignore["reference"]["mask"]["recall"] < 0.8
    assert ignore["reference"]["mask"]["recall"] <= split["reference"]["mask"]["recall"]


def test_split_on_the_real_interior_scene():
    pytest.importorskip("embreex")
    from outlinebake.io import read_scene
    from outlinebake.outlines import verify
    from outlinebake.render import RenderOptions
    from outlinebake.render.verify import VerifyOptions

    scene = read_scene(asset("a_recast_nav_test/nav_test.obj"))
    rep = verify(
        scene,
        render=RenderOptions(width=240, height=160),
        options=VerifyOptions(views=2, repeat=1, reference=True, reference_samples=32),
    ).overall
    assert rep["reference"]["mask"]["recall"] >= 0.95
    assert rep["mask"]["coverage_pixels"] < 0.5 and rep["geometric"]["agreement"] >= 0.99


# ------------------------------------------------------------------ bake


def test_open_meshes_marked_open_bake_to_slabs_and_load_back(tmp_path):
    from outlinebake.bake import BakeOptions, bake, sidecar_stem
    from outlinebake.io import read_scene, write_scene

    src = tmp_path / "plate.glb"
    write_scene(src, Scene.single(_open_plate_with_hole()))
    run = bake([src], out_dir=tmp_path / "out", cache_dir=tmp_path / "c", mesh_class="open")
    (r,) = run.results
    assert r.status == "built", r.error
    assert r.meshes[0]["kind"] == "slabs" and r.meshes[0]["class"] == "open"
    back = read_scene(tmp_path / "out" / f"{sidecar_stem(src)}.outline.glb")
    mesh = read_scene(src).meshes[0]
    pts = np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)])
    assert (coverage(read_scene(src), back, pts) >= 1).all()
    # without the class, an open mesh fails a strict bake (the lint) ...
    strict = BakeOptions(strict=True)
    run = bake([src], out_dir=tmp_path / "out2", cache_dir=tmp_path / "c2", bake_options=strict)
    assert run.results[0].status == "failed" and "not closed" in run.results[0].error
    # ... and by default gets an outline all the same
    run = bake([src], out_dir=tmp_path / "out4", cache_dir=tmp_path / "c4")
    assert run.results[0].status == "built" and run.results[0].meshes[0]["rung"] == "wrap"
    # the paper's single outline refuses open meshes with a clear reason
    run = bake(
        [src],
        out_dir=tmp_path / "out3",
        cache_dir=tmp_path / "c3",
        mesh_class="open",
        concave_options=ConcaveOptions(mode="ignore"),
        bake_options=strict,
    )
    assert run.results[0].status == "failed" and "--concave split" in run.results[0].error


def test_rooms_bake_to_slabs_that_enclose_them(tmp_path):
    from outlinebake.bake import bake, sidecar_stem
    from outlinebake.io import read_scene, write_scene

    src = tmp_path / "room.glb"
    write_scene(src, box_room(crate=True))
    # a room and a crate in one file: each closed part is what its orientation says
    run = bake([src], out_dir=tmp_path / "out", cache_dir=tmp_path / "c", mesh_class="auto")
    (r,) = run.results
    assert r.status == "built", r.error
    kinds = {m["name"]: (m["kind"], m["class"]) for m in r.meshes}
    assert kinds == {"room": ("slabs", "room"), "crate": ("shell", "object")}
    back = read_scene(tmp_path / "out" / f"{sidecar_stem(src)}.outline.glb")
    scene = read_scene(src)
    for i, mesh in enumerate(scene.meshes):
        t = scene.nodes_of(i)[0].transform
        pts = np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)])
        pts = pts @ t[:3, :3].T + t[:3, 3]
        assert (coverage(scene, back, pts) >= 1).all()


def test_auto_class_accepts_rooms_and_objects_in_one_file():
    from outlinebake.core.check import CheckOptions, check_scene

    scene = box_room(crate=True)
    codes = {f.code for rep in check_scene(scene) for f in rep.findings}
    assert "OB005" in codes  # the default class: objects face outward, the room does not
    codes = {
        f.code for rep in check_scene(scene, CheckOptions(mesh_class="auto")) for f in rep.findings
    }
    assert "OB005" not in codes


def _inverted(mesh: Mesh) -> Mesh:
    return Mesh(mesh.name + "_in", mesh.vertices, mesh.faces[:, ::-1])


@pytest.mark.parametrize("mode", ["split", "ignore"])
def test_the_compiled_closed_mesh_path_agrees_with_the_general_one(mode):
    # regions._closed_class (one clean closed piece, no concave crease, compiled)
    # against concave_edges + _classify_welded (edge table, per-edge arrays)
    import trimesh

    from outlinebake.core.mesh import weld
    from outlinebake.core.regions import _classify_welded, _closed_class, concave_edges, mesh_class

    opts = ConcaveOptions(mode=mode)
    ico = trimesh.creation.icosphere(3)
    star = trimesh.creation.annulus(0.5, 1.0, 1.0)  # inner wall: concave, no crease
    cases = [
        cube_mesh(),
        _inverted(cube_mesh()),
        l_block(),
        box_room().flattened(),
        Mesh("ico", ico.vertices, ico.faces),
        Mesh("annulus", star.vertices, star.faces),
        _inverted(l_block()),
    ]
    for mesh in cases:
        w = weld(mesh.vertices, mesh.faces, 1e-6)
        topo = edge_topology(w.faces, len(w.vertices))
        closed = bool((topo.face_count == 2).all() and (topo.winding == 0).all())
        crease = concave_edges(w.vertices, w.faces, opts.crease_angle, topo=topo)[2].any()
        cls = _closed_class(w.vertices, w.faces, opts)
        general = mesh_class(_classify_welded(w.vertices, w.faces, topo)[1])
        if mode == "split" and (crease or not closed):
            assert cls is None, mesh.name
        elif cls is not None:
            assert cls == general, mesh.name
        if closed and mode == "ignore" and mesh.name in ("cube", "ico", "L"):
            assert cls == "object", mesh.name
    # and the fast path is taken where it should be
    assert _closed_class(*_welded(l_block()), ConcaveOptions(mode="split")) is None
    # a room's edges are all concave creases: split mode slabs them
    assert _closed_class(*_welded(_inverted(cube_mesh())), opts) == (
        None if mode == "split" else "room"
    )
    assert _closed_class(*_welded(cube_mesh()), opts) == "object"


def _welded(mesh: Mesh):
    from outlinebake.core.mesh import weld

    w = weld(mesh.vertices, mesh.faces, 1e-6)
    return w.vertices, w.faces


def test_is_closed_agrees_with_the_edge_table(small_mesh_path):
    from outlinebake.core.mesh import weld
    from outlinebake.core.topology import edges_closed, is_closed

    cube = cube_mesh()
    two = Mesh(
        "two",
        np.concatenate([cube.vertices, cube.vertices + 3.0]),
        np.concatenate([cube.faces, cube.faces + 8]),
    )  # closed, two pieces
    cases = [
        cube,
        _inverted(cube),
        two,
        l_block(),
        Mesh("open", cube.vertices, cube.faces[1:]),
        Mesh("flip", cube.vertices, np.concatenate([cube.faces[:1, ::-1], cube.faces[1:]])),
    ]
    got = [is_closed(m.vertices, m.faces) for m in cases]
    want = []
    for m in cases:
        w = weld(m.vertices, m.faces, 1e-6)
        want.append(edges_closed(edge_topology(w.faces, len(w.vertices))))
    assert got == want == [True, True, True, True, False, False]
