"""The outline ladder and the wrap: every mesh gets an outline that encloses it.

Enclosure is checked here independently of the project's proof: points sampled
on the source faces (not only vertices and centres), a generalized winding
number from solid angles (Van Oosterom & Strackee) in plain numpy, and
distances from trimesh's closest-point query.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import asset, cube_mesh

from outlinebake.bake import bake
from outlinebake.core.check import CheckOptions, check_mesh
from outlinebake.core.ladder import Rung, outline_ladder
from outlinebake.core.mesh import Mesh, Node, Scene
from outlinebake.core.outline import OutlineOptions
from outlinebake.core.regions import ConcaveOptions
from outlinebake.core.repair import RepairOptions
from outlinebake.core.wrap import WrapOptions, has_cgal, hull_wrap, method_for, wrap_outline
from outlinebake.errors import ConfigError
from outlinebake.io import read_scene, write_scene


def solid_angle_winding(v: np.ndarray, f: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Generalized winding number of a closed triangle mesh at each point."""
    out = np.zeros(len(p))
    tri = v[f]
    for s in range(0, len(p), 256):
        q = p[s : s + 256, None, None, :]
        r = tri[None] - q  # (k, m, 3, 3)
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = np.einsum("kmi,kmi->km", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("kmi,kmi->km", a, b) * lc
            + np.einsum("kmi,kmi->km", b, c) * la
            + np.einsum("kmi,kmi->km", c, a) * lb
        )
        out[s : s + 256] = (2 * np.arctan2(num, den)).sum(axis=1) / (4 * np.pi)
    return out


def point_triangle_distance(p: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Smallest distance from each point to the triangles, brute force (Ericson's
    closest point on a triangle, region by region)."""
    best = np.full(len(p), np.inf)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    for s in range(0, len(p), 128):
        q = p[s : s + 128, None, :]
        ab, ac, ap = b - a, c - a, q - a
        d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
        bp = q - b
        d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
        cp = q - c
        d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
        va = d3 * d6 - d5 * d4
        vb = d5 * d2 - d1 * d6
        vc = d1 * d4 - d3 * d2
        with np.errstate(divide="ignore", invalid="ignore"):
            denom = 1.0 / (va + vb + vc)
            v_ = vb * denom
            w_ = vc * denom
            x = a + ab * v_[..., None] + ac * w_[..., None]  # inside the face
            t_ab = np.clip(d1 / (d1 - d3), 0, 1)
            t_ac = np.clip(d2 / (d2 - d6), 0, 1)
            t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
        e_ab = a + ab * np.nan_to_num(t_ab)[..., None]
        e_ac = a + ac * np.nan_to_num(t_ac)[..., None]
        e_bc = b + (c - b) * np.nan_to_num(t_bc)[..., None]
        cands = [a + 0 * q, b + 0 * q, c + 0 * q, e_ab, e_ac, e_bc]
        dist = np.min([np.linalg.norm(q - y, axis=-1) for y in cands], axis=0)
        inside = (va >= 0) & (vb >= 0) & (vc >= 0) & np.isfinite(denom)
        dface = np.where(inside, np.linalg.norm(q - np.nan_to_num(x), axis=-1), np.inf)
        best[s : s + 128] = np.minimum(dist, dface).min(axis=1)
    return best


def sample_surface(mesh: Mesh, n: int, seed: int = 0, cap: int = 2000) -> np.ndarray:
    """Vertices, face centres (at most ``cap`` of each, picked at random) and ``n``
    uniform random points on the faces."""
    rng = np.random.default_rng(seed)
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    if not len(f):
        return v
    u = rng.random((n, 2))
    flip = u.sum(axis=1) > 1
    u[flip] = 1 - u[flip]
    pick = rng.integers(0, len(f), n)
    t = v[f[pick]]
    pts = t[:, 0] + u[:, :1] * (t[:, 1] - t[:, 0]) + u[:, 1:] * (t[:, 2] - t[:, 0])
    used, centres = v[np.unique(f)], v[f].mean(axis=1)
    if len(used) > cap:
        used = used[rng.choice(len(used), cap, replace=False)]
    if len(centres) > cap:
        centres = centres[rng.choice(len(centres), cap, replace=False)]
    return np.concatenate([used, centres, pts])


def assert_encloses(
    outline: Mesh, source: Mesh, *, clearance: float = 0.0, n: int = 400, cap: int = 2000
) -> None:
    """Every sampled source point lies inside ``outline`` (winding ~1) and at least
    ``clearance`` away from it."""
    w = Mesh("w", outline.vertices, outline.faces)
    pts = sample_surface(source, n, cap=cap)
    wn = solid_angle_winding(np.asarray(w.vertices, float), np.asarray(w.faces), pts)
    assert wn.min() > 0.5, f"{(wn <= 0.5).sum()} of {len(pts)} samples outside"
    if clearance > 0:
        d = point_triangle_distance(pts, np.asarray(w.vertices, float), np.asarray(w.faces))
        assert d.min() >= clearance * (1 - 1e-6), f"nearest sample {d.min()} < {clearance}"


def quad() -> Mesh:
    return Mesh(
        "quad",
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float),
        np.array([[0, 1, 2], [0, 2, 3]]),
    )


def soup(n: int = 30, seed: int = 3) -> Mesh:
    rng = np.random.default_rng(seed)
    return Mesh("soup", rng.random((3 * n, 3)), np.arange(3 * n).reshape(n, 3))


def curtain() -> Mesh:
    """A wavy open sheet (a curtain): one border around the whole mesh."""
    x, y = np.meshgrid(np.linspace(0, 2, 21), np.linspace(0, 3, 31))
    z = 0.15 * np.sin(4 * x)
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], 1)
    idx = np.arange(v.shape[0]).reshape(x.shape)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    f = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    return Mesh("curtain", v, f)


def bowtie_and_fin() -> Mesh:
    """Two cubes sharing one vertex (a bow-tie) plus a fin on a non-manifold edge."""
    a, b = cube_mesh(), cube_mesh()
    v = np.concatenate([a.vertices, b.vertices + 1.0, [[0.5, 0.5, 1.5]]])
    f = np.concatenate([a.faces, b.faces + 8, [[7, 3, 16]]])
    return Mesh("bowtie", v, f)


def ladder(mesh: Mesh, **kw) -> object:
    rep = check_mesh(mesh, CheckOptions())
    return outline_ladder(
        mesh, rep, OutlineOptions(), ConcaveOptions(), RepairOptions(), WrapOptions(), **kw
    )


needs_cgal = pytest.mark.skipif(not has_cgal(), reason="CGAL (pip package cgal) not installed")


@pytest.mark.parametrize(
    "method",
    ["union", pytest.param("alpha", marks=needs_cgal), pytest.param("auto", marks=needs_cgal)],
)
@pytest.mark.parametrize("make", [quad, soup, curtain, bowtie_and_fin])
def test_wrap_is_closed_and_encloses_with_clearance(make, method):
    mesh = make()
    extent = 0.02 * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    options = WrapOptions(method=method)
    out, rep = wrap_outline(mesh, extent, options)
    # auto: the union up to union-faces faces (soup 30, the bow-tie 25), the alpha wrap
    # above (the curtain's 1,200)
    chosen = method_for(options, mesh.n_faces)
    if method == "auto":
        assert chosen == ("alpha" if make is curtain else "union")
    built = {"union": "offset-union", "alpha": "alpha-wrap"}[chosen]
    assert rep.method == ("hull" if make is quad else built)
    assert rep.inside_all and rep.closed
    assert check_mesh(out, CheckOptions()).is_closed
    assert rep.min_clearance >= WrapOptions().min_clearance
    assert_encloses(out, mesh, clearance=0.25 * extent * 0.99)


def test_hull_fallback_encloses_by_construction(monkeypatch):
    import outlinebake.core.wrap as wrap

    monkeypatch.setattr(wrap, "has_cgal", lambda: False)
    mesh = soup()
    out, rep = wrap.wrap_outline(mesh, 0.05, WrapOptions(method="alpha"))
    assert rep.method == "hull" and rep.closed and rep.inside_all
    assert rep.min_clearance >= 1.0 - 1e-9
    assert any("CGAL" in m for m in rep.messages)
    assert_encloses(out, mesh, clearance=0.05 * 0.999)


def test_without_cgal_auto_takes_the_union_at_any_size(monkeypatch):
    import outlinebake.core.wrap as wrap

    monkeypatch.setattr(wrap, "has_cgal", lambda: False)
    mesh = curtain()  # above union-faces
    assert mesh.n_faces > WrapOptions().union_faces
    extent = 0.02 * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    out, rep = wrap.wrap_outline(mesh, extent)
    assert rep.method == "offset-union" and rep.closed and not rep.messages
    assert_encloses(out, mesh, clearance=0.25 * extent * 0.99)


def test_wrap_options_refuse_an_unknown_method():
    with pytest.raises(ConfigError, match="method"):
        WrapOptions(method="voxels")


def test_a_convex_piece_gets_its_grown_hull():
    out, rep = wrap_outline(quad(), 0.05)
    assert rep.method == "hull" and rep.faces_out <= 20 and rep.min_clearance >= 1 - 1e-9
    assert_encloses(out, quad(), clearance=0.05 * 0.999)


def test_hull_of_a_single_point_is_a_cube_around_it():
    v, f = hull_wrap(np.array([[1.0, 2.0, 3.0]]), 0.5)
    assert len(f) == 12 and np.allclose(v.min(axis=0), [0.5, 1.5, 2.5])
    assert check_mesh(Mesh("h", v, f), CheckOptions()).is_closed


@needs_cgal
def test_wrap_of_points_without_area():
    line = Mesh("line", np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float), np.array([[0, 1, 2]]))
    out, rep = wrap_outline(line, 0.05)
    assert rep.inside_all and rep.closed
    assert_encloses(out, Mesh("pts", line.vertices, np.zeros((0, 3), np.int64)))


@needs_cgal
def test_ladder_rungs():
    closed = ladder(cube_mesh())
    assert closed.rung is Rung.SHELL and closed.reason == "closed"
    sphere = trimesh.creation.icosphere(subdivisions=2)
    holed = Mesh("holed", sphere.vertices, sphere.faces[1:])
    rep = ladder(holed)
    assert rep.rung is Rung.REPAIRED and "filled" in rep.reason
    assert_encloses(rep.outline, holed)
    for make in (quad, curtain, bowtie_and_fin, soup):
        mesh = make()
        out = ladder(mesh)
        assert out.rung is Rung.WRAP, (make.__name__, out.rung, out.reason)
        assert out.reason
        assert_encloses(out.outline, mesh)


@needs_cgal
def test_an_open_sheet_is_not_capped():
    out = ladder(curtain())
    assert out.rung is Rung.WRAP
    assert "open sheet" in out.reason or "refused" in out.reason
    # with a generous reach the same border is capped
    capped = ladder(curtain(), max_fill_area=10.0)
    assert capped.rung in (Rung.REPAIRED, Rung.WRAP)


def test_a_mesh_without_size_gets_no_outline_and_says_why():
    point = Mesh("point", np.zeros((3, 3)), np.array([[0, 1, 2]]))
    out = ladder(point)
    assert out.rung is Rung.NONE and out.outline is None and "no size" in out.reason


@needs_cgal
def test_bake_default_builds_open_meshes_and_strict_gates(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    meshes = (cube_mesh("box"), quad(), curtain())
    write_scene(
        src / "level.glb",
        Scene(meshes, tuple(Node(f"/{m.name}", np.eye(4), i) for i, m in enumerate(meshes))),
    )
    out = tmp_path / "out"
    run = bake([src], out_dir=out, workers=1)
    (r,) = run.results
    assert r.status == "built", r.error
    rungs = {m["name"]: m["rung"] for m in r.meshes}
    assert rungs == {"box": "shell", "quad": "wrap", "curtain": "wrap"}
    assert any("OB001" in w for w in r.warnings)
    side = read_scene(out / "level.outline.glb")
    by_name = {m.name: m for m in side.meshes}
    for m in (quad(), curtain()):
        assert_encloses(by_name[f"{m.name}_outline"], m)
    from outlinebake.bake import BakeOptions

    strict = bake(
        [src],
        out_dir=tmp_path / "strict",
        workers=1,
        force=True,
        bake_options=BakeOptions(strict=True),
    )
    assert strict.results[0].status == "failed"
    assert "OB001" in strict.results[0].error


def test_bake_report_says_the_rung_in_json(tmp_path):
    from outlinebake.cli import main

    src = tmp_path / "src"
    src.mkdir()
    write_scene(src / "box.glb", Scene.single(cube_mesh("box")))
    rc = main(
        ["bake", str(src), "-o", str(tmp_path / "out"), "--report", str(tmp_path / "r.json"), "-q"]
    )
    assert rc == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["assets"][0]["meshes"][0]["rung"] == "shell"


# ------------------------------------------------------------------ real content


def _corpus_files():
    from conftest import ASSETS

    if not ASSETS.exists():
        return []
    from outlinebake.bake import discover_sources

    return [p for p, _ in discover_sources([ASSETS])[0]]


@needs_cgal
def test_every_real_asset_builds_by_default_and_every_outline_encloses(tmp_path):
    """The whole corpus (Sponza's 381 parts, the city, rooms, broken meshes), default
    settings: every readable file builds, every drawn mesh has an outline, and
    sampled points of every mesh lie inside it; the outlines, drawn every frame, hold at
    most 3x the source's faces (issue 13)."""
    root = asset("")
    run = bake([root], out_dir=tmp_path / "out", workers=2)
    failed = [(r.source, r.error) for r in run.results if r.status != "built"]
    assert not failed, failed[:5]
    faces_in = sum(r.faces_in for r in run.results)
    faces_out = sum(r.faces_out for r in run.results)
    assert faces_out <= 3 * faces_in, (faces_out, faces_in)
    checked = 0
    for r in run.results:
        src = read_scene(r.source)
        outs = {m["name"]: m for m in r.meshes}
        side_path = [p for p in r.outputs if p.endswith(".glb")]
        side = {m.name: m for m in read_scene(side_path[0]).meshes} if side_path else {}
        for i, m in enumerate(src.meshes):
            if not src.nodes_of(i) or m.name not in outs:
                continue
            assert outs[m.name]["rung"] in ("shell", "slabs", "repaired", "wrap", "none")
            if outs[m.name]["rung"] == "none":
                continue
            o = side[f"{m.name}_outline"]
            try:  # slabs: the union of closed slabs, so the winding count is >= 1 inside
                assert_encloses(o, m, n=60, cap=60)
            except AssertionError as exc:
                raise AssertionError(
                    f"{r.source} mesh {m.name!r} ({outs[m.name]['rung']}, "
                    f"{outs[m.name]['kind']}): {exc}"
                ) from None
            checked += 1
    assert checked > 300


# ------------------------------------------------------------------ the proof's search


def test_nearest_triangle_search_with_repeated_points():
    """Repeated query points (a face centre on a vertex, unwelded copies) once lost a
    point in the nearest-triangle search; every copy now gets the exact distance."""
    from outlinebake.core.spatial import closest

    s = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(s.vertices, float), np.asarray(s.faces, np.int64)
    rng = np.random.default_rng(5)
    p = rng.normal(size=(60, 3)) * 0.7
    p = np.concatenate([p, p[:25], p[:10], v[:8], v[:8]])
    d = closest(v, f, p)[0]
    assert np.allclose(d, point_triangle_distance(p, v, f), rtol=1e-9, atol=1e-12)
    bound = np.full(len(p), 0.3)
    bound[60:85] = 0.01  # copies with a smaller bound than their first
    db = closest(v, f, p, bound=bound)[0]
    exact = point_triangle_distance(p, v, f)
    assert np.all((db == exact) | (~np.isfinite(db) & (exact > bound)))
    assert np.allclose(db[np.isfinite(db)], exact[np.isfinite(db)])


@needs_cgal
def test_wrap_of_the_sponza_part_that_lost_a_point():
    path = asset("a_sponza_crytek_split/models/sponza_208.obj")
    mesh = read_scene(path).meshes[0]
    extent = 0.01 * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    out, rep = wrap_outline(mesh, extent, WrapOptions(alpha=3.0))
    assert rep.inside_all and rep.closed
    assert_encloses(out, mesh, n=200)


# ------------------------------------------------------------------ the outline command


def test_outline_command_wraps_an_open_quad_and_says_so(tmp_path, capsys):
    from outlinebake.cli import main

    src = tmp_path / "quad.glb"
    write_scene(src, Scene.single(quad()))
    assert main(["outline", str(src), "-o", str(tmp_path / "q.glb"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    (m,) = rep["meshes"]
    assert rep["ok"] and rep["written"] and m["rung"] == "wrap" and "open sheet" in m["reason"]
    assert_encloses(read_scene(tmp_path / "q.glb").meshes[0], quad())


def test_outline_command_strict_writes_nothing_when_a_shell_does_not_enclose(tmp_path, capsys):
    from conftest import tetra_mesh

    from outlinebake.cli import main

    src = tmp_path / "tetra.glb"
    write_scene(src, Scene.single(tetra_mesh()))
    out = tmp_path / "t.glb"
    assert main(["outline", str(src), "-o", str(out), "--offset", "paper", "--strict"]) == 1
    assert not out.exists() and "nothing written" in capsys.readouterr().out
    # without --strict the mesh takes the wrap
    assert main(["outline", str(src), "-o", str(out), "--offset", "paper"]) == 0
    assert "[wrap:" in capsys.readouterr().out and out.exists()


def test_outline_command_takes_a_class(tmp_path, capsys):
    from outlinebake.cli import main

    src = tmp_path / "quad.glb"
    write_scene(src, Scene.single(quad()))
    assert (
        main(["outline", str(src), "-o", str(tmp_path / "q.glb"), "--class", "open", "--json"]) == 0
    )
    (m,) = json.loads(capsys.readouterr().out)["meshes"]
    assert m["rung"] == "slabs" and m["mesh_class"] == "open"


def test_repair_refuses_a_flat_quad_and_a_stacked_triangle_instead_of_slivers():
    from outlinebake.core.repair import repair_mesh
    from outlinebake.errors import RepairError

    with pytest.raises(RepairError, match="no volume"):
        repair_mesh(quad())
    stacked = Mesh(
        "stack", np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.tile([[0, 1, 2]], (16, 1))
    )
    with pytest.raises(RepairError):
        repair_mesh(stacked)
    # the ladder gives both a wrap around the one triangle they are
    out = ladder(stacked)
    assert out.rung is Rung.WRAP
    assert_encloses(out.outline, stacked)


def test_a_failed_asset_lists_no_outputs(tmp_path):
    (tmp_path / "junk.glb").write_bytes(b"junk" * 10)
    (r,) = bake([tmp_path / "junk.glb"]).results
    assert r.status == "failed" and r.outputs == []


def test_strict_messages_say_what_is_wrong_and_advise_what_helps():
    from outlinebake.bake import _not_proven
    from outlinebake.core.ladder import why_not_proven
    from outlinebake.core.outline_result import OutlineResult

    def result(kind, closed, inside_all, min_clearance, uncovered=0):
        return OutlineResult(
            kind,
            "m",
            "object",
            1.0,
            12,
            12,
            closed,
            inside_all,
            min_clearance,
            0.0,
            None,
            uncovered=uncovered,
        )

    open_slabs = result("slabs", False, True, None)
    msg = _not_proven("spider", open_slabs, OutlineOptions())
    assert "not closed" in msg and "simplify" not in msg and "0 points" not in msg
    one = result("slabs", True, False, None, uncovered=1)
    assert why_not_proven(one) == "1 point inside no slab"
    shell = result("shell", True, False, -0.01)
    assert "lower --extent" in _not_proven("m", shell, OutlineOptions())
    assert "--simplify" in _not_proven("m", shell, OutlineOptions(simplify=0.5))


def test_nearest_triangle_search_keeps_points_of_coplanar_blocks():
    """A Sponza part's wrap (sponza_164) and its source points, many of them in a few
    planes: the pruned search once lost points there ("lost a point"); every
    distance now equals brute force."""
    from conftest import ROOT

    from outlinebake.core.spatial import closest

    data = np.load(ROOT / "tests" / "data" / "closest_lost_point.npz")
    v, f, p = data["v"], data["f"].astype(np.int64), data["p"]
    assert np.array_equal(closest(v, f, p)[0], point_triangle_distance(p, v, f)) or np.allclose(
        closest(v, f, p)[0], point_triangle_distance(p, v, f), rtol=1e-12
    )


def dented_box() -> Mesh:
    """The box [-1, 11] x [-1, 11] x [-1, 1] whose top is a fan around a dent at
    (7, 1.5, -0.5), below the plane z = 0."""
    lo, hi = -1.0, 11.0
    v = np.array(
        [
            [lo, lo, -1],
            [hi, lo, -1],
            [hi, hi, -1],
            [lo, hi, -1],
            [lo, lo, 1],
            [hi, lo, 1],
            [hi, hi, 1],
            [lo, hi, 1],
            [7, 1.5, -0.5],
        ]
    )
    f = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],  # bottom
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],  # sides
            [4, 5, 8],
            [5, 6, 8],
            [6, 7, 8],
            [7, 4, 8],
        ]
    )  # top fan
    return Mesh("dented", v, f)


def test_certification_finds_a_dip_between_vertices_and_centres():
    """A shell that holds every vertex and the centre of a large face, but dips
    through the face between them: vertices and centres alone would pass it."""
    from outlinebake.core.wrap import certify_clearance, proven_clearance, source_points

    tri = Mesh("tri", np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], float), np.array([[0, 1, 2]]))
    shell = dented_box()
    assert check_mesh(shell, CheckOptions()).is_closed
    assert (
        proven_clearance(shell.vertices, shell.faces, source_points(tri.vertices, tri.faces)) > 0.1
    )
    ok, low = certify_clearance(shell.vertices, shell.faces, tri.vertices, tri.faces, 0.01)
    assert not ok and low < 0.01
    with pytest.raises(AssertionError, match="outside"):
        assert_encloses(shell, tri, n=4000)
    # the same box without the dent certifies
    box = Mesh(
        "box", shell.vertices[:8], np.concatenate([shell.faces[:10], [[4, 5, 6], [4, 6, 7]]])
    )
    ok, low = certify_clearance(box.vertices, box.faces, tri.vertices, tri.faces, 0.5)
    assert ok and low >= 0.5


def test_certified_clearance_is_a_lower_bound_of_every_pair():
    """What certify_clearance reports is never more than the true smallest
    triangle-triangle distance between the source and the shell (all pairs, brute
    force), and is the limit itself when the shell certifies: on a bumpy shell the
    pairs it skips (a triangle wholly beyond the other's plane) may come nearer than
    the nearest pair it examined (a Sponza wrap reported 1.27 extents where its
    source came within 0.47)."""
    import trimesh

    from outlinebake.core.wrap import _triangle_distances, certify_clearance

    rng = np.random.default_rng(5)
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
    for trial in range(12):
        # a closed star-shaped shell of radius 1.95-4.05 around chords of radius 1.2
        sv = (
            sphere.vertices * (3.0 * (1 + 0.35 * rng.uniform(-1, 1, len(sphere.vertices))))[:, None]
        )
        src_v = rng.normal(size=(8, 3))
        src_v *= 1.2 / np.linalg.norm(src_v, axis=1, keepdims=True)
        src_f = np.array([[0, 1, 2], [3, 4, 5], [5, 6, 7], [1, 3, 6]])
        a = np.repeat(src_v[src_f], len(sphere.faces), axis=0)
        b = np.tile(sv[sphere.faces], (len(src_f), 1, 1))
        true_min = float(_triangle_distances(a, b).min())
        for need in (0.3 * true_min, 0.9 * true_min, 1.1 * true_min):
            ok, low = certify_clearance(sv, sphere.faces, src_v, src_f, need)
            assert ok == (true_min >= need), (trial, need, true_min)
            assert low <= true_min + 1e-12, (trial, need, low, true_min)
            if ok:
                assert low == need
            else:
                assert low == pytest.approx(true_min, abs=1e-12)


def test_the_pair_grid_finds_every_pair_within_reach():
    """The certification's pairs are found through grids of the shell's centroids,
    grouped by radius (core/wrap.py: pair_grid). Against every pair, brute force, on
    soups whose triangles range from specks to one spanning the whole shell (the
    case a single grid sized by the largest triangle would serve slowly, and one
    sized by the smallest would miss): whatever comes within ``need`` is found,
    exactly; nothing nearer than the result is left out."""
    from outlinebake.core.kernels import pairs as wk
    from outlinebake.core.wrap import _triangle_distances, pair_grid

    rng = np.random.default_rng(23)
    for trial in range(10):
        n1, n2 = 60, 300
        c1 = rng.uniform(-10, 10, (n1, 1, 3))
        t1 = c1 + rng.normal(0, 0.5, (n1, 3, 3)) * rng.uniform(0.01, 1, (n1, 1, 1))
        c2 = rng.uniform(-10, 10, (n2, 1, 3))
        scale = 10.0 ** rng.uniform(-3, 0.5, (n2, 1, 1))
        t2 = c2 + rng.normal(0, 1.0, (n2, 3, 3)) * scale
        t2[0] = [[-12, -12, -12], [12, -12, 12], [0, 12, 0]]  # one across everything
        a = np.repeat(t1, n2, axis=0)
        b = np.tile(t2, (n1, 1, 1))
        true_min = float(_triangle_distances(a, b).min())
        cen1, cen2 = t1.mean(axis=1), t2.mean(axis=1)
        r1 = np.linalg.norm(t1 - cen1[:, None], axis=2).max(axis=1)
        r2 = np.linalg.norm(t2 - cen2[:, None], axis=2).max(axis=1)
        for need in (0.5 * true_min, true_min, 2 * true_min + 0.1, 3.0):
            low = wk.near_min_grid(t1, t2, cen1, r1, cen2, r2, need, *pair_grid(cen2, r2, need))
            if true_min <= need:
                assert low == true_min, (trial, need)
            else:
                assert low > need and low >= true_min, (trial, need)


def test_triangle_distances_match_dense_sampling():
    """The exact triangle-triangle distance of the certification against dense
    point sampling (which can only be larger) on random pairs, crossing ones too."""
    from outlinebake.core.wrap import _triangle_distances

    rng = np.random.default_rng(11)
    t1 = rng.normal(size=(40, 3, 3))
    t2 = rng.normal(size=(40, 3, 3)) + rng.normal(size=(40, 1, 3)) * 1.5
    d = _triangle_distances(t1, t2)
    g = np.linspace(0, 1, 41)
    u, w = np.meshgrid(g, g)
    keep = (u + w) <= 1
    u, w = u[keep], w[keep]
    for k in range(len(t1)):
        a = t1[k, 0] + u[:, None] * (t1[k, 1] - t1[k, 0]) + w[:, None] * (t1[k, 2] - t1[k, 0])
        exact_to_2 = point_triangle_distance(a, t2[k], np.array([[0, 1, 2]]))
        sampled = exact_to_2.min()
        assert d[k] <= sampled + 1e-12
        # every point of t1 is within a grid step of a sample: the sampled minimum
        # is at most that far above the true one
        step = np.linalg.norm(t1[k] - t1[k].mean(axis=0), axis=1).max() * 2 / 40
        assert sampled - d[k] <= step + 1e-9
    assert (d == 0).any() and (d > 0).any()


def test_faces_with_bad_indices_or_non_finite_vertices_are_left_out():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [np.nan, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 263], [0, 4, 1]])
    mesh = Mesh("bad", v, f)
    rep = check_mesh(mesh, CheckOptions())
    out = outline_ladder(mesh, rep, OutlineOptions(), ConcaveOptions(), RepairOptions())
    assert out.outline is not None and any("2 faces" in w for w in out.warnings)
    assert_encloses(out.outline, quad())
    nothing = Mesh("none", v[:3], np.array([[0, 1, 7]]))
    out = outline_ladder(
        nothing,
        check_mesh(nothing, CheckOptions()),
        OutlineOptions(),
        ConcaveOptions(),
        RepairOptions(),
    )
    assert out.rung is Rung.NONE and out.outline is None
