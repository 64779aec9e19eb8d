"""Integrated normals (Algorithm 2) and outline offsets: each hard case a named test.

Every test states the strongest invariant that the documented behaviour gives:
exact values where the geometry makes them exact (cube corners, cone tips with
unique normals), equality to a tolerance derived from the geometry otherwise,
and for every input: finite output, unit (or documented zero) normals, offsets
no longer than the miter limit. The autouse fixture in conftest turns any
floating-point warning into an error, so "finite" also means "computed without
an overflow, a division by zero or an invalid operation".

Known limitations of the current algorithm are pinned as ``xfail(strict=True)``
tests with the measured numbers in their reason: they turn into failures (and
must be promoted to plain tests) once the behaviour is fixed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from conftest import cube_mesh, tetra_mesh
from hypothesis import given, settings
from hypothesis import strategies as st

from outlinebake.core.normals import (
    IntegratedNormals,
    NormalsOptions,
    OffsetOptions,
    Offsets,
    integrated_normals,
    miter_directions,
    vertex_offsets,
)
from outlinebake.errors import InputError

SQRT3 = math.sqrt(3.0)
#: deterministic hypothesis runs: the same examples on every machine and in CI
PROPERTY = settings(max_examples=40, deadline=None, derandomize=True, database=None)


# --------------------------------------------------------------------------
# helpers


def run(
    v, f, normals_options: NormalsOptions | None = None, **offset_kw
) -> tuple[IntegratedNormals, Offsets]:
    """Normals and offsets of one mesh, with the invariants every result must satisfy."""
    v = np.asarray(v, np.float64)
    f = np.asarray(f, np.int64).reshape(-1, 3)
    opts = OffsetOptions(**offset_kw)
    res = integrated_normals(v, f, normals_options)
    off = vertex_offsets(v, f, opts, normals_options, normals=res)
    assert_well_formed(v, f, res, off, opts)
    return res, off


def assert_well_formed(v, f, res: IntegratedNormals, off: Offsets, opts: OffsetOptions) -> None:
    n, k = len(v), len(res.welded.vertices)
    assert res.normals.shape == (n, 3) and res.welded_normals.shape == (k, 3)
    for a in (
        res.normals,
        res.welded_normals,
        res.total,
        res.gram,
        off.offsets,
        off.welded_offsets,
    ):
        assert np.all(np.isfinite(a))
    length = np.linalg.norm(res.normals, axis=1)
    # unit normals, or exactly zero (unused vertices; symmetric fallbacks)
    assert np.all((np.abs(length - 1) < 1e-12) | (length == 0))
    assert np.all(length[res.valid] > 0.5)
    assert np.all(res.count >= 0)
    assert not res.valid[res.count == 0].any()
    assert np.all(res.normals[res.count == 0] == 0)
    assert np.all(off.offsets[res.count == 0] == 0)
    assert not res.welded_valid[res.fallback].any()
    assert np.all(res.welded_count[res.gram_vertices] >= 3)
    # split copies of a vertex get the same result (no cracks)
    assert np.array_equal(res.normals, res.welded_normals[res.welded.inverse])
    assert np.array_equal(off.offsets, off.welded_offsets[res.welded.inverse])
    # faces with a repeated index are always degenerate
    wf = res.welded.faces
    repeated = np.flatnonzero(
        (wf[:, 0] == wf[:, 1]) | (wf[:, 1] == wf[:, 2]) | (wf[:, 2] == wf[:, 0])
    )
    assert set(repeated.tolist()) <= set(res.degenerate_faces.tolist())
    # offsets: never longer than the limit (miter) or than extent (paper)
    olen = np.linalg.norm(off.welded_offsets, axis=1)
    limit = opts.miter_limit if opts.offset == "miter" else 1.0
    assert np.all(olen <= limit * off.extent * (1 + 1e-12) + 1e-300)
    assert np.all((off.clamped >= 0) & (off.clamped < k))
    assert np.allclose(olen[off.clamped], opts.miter_limit * off.extent, rtol=1e-12, atol=0)


def unit(a) -> np.ndarray:
    a = np.asarray(a, np.float64)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def face_unit_normals(v, f) -> np.ndarray:
    v, f = np.asarray(v, float), np.asarray(f)
    return unit(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]))


def angle_deg(a, b) -> float:
    a, b = unit(a), unit(b)
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def quad_triangles(a, b, c, d, kind: str, verts: list) -> list:
    """Triangles of the planar quad ``a b c d`` (counter-clockwise); may append a centre."""
    if kind == "ac":
        return [[a, b, c], [a, c, d]]
    if kind == "bd":
        return [[a, b, d], [b, c, d]]
    if kind == "centre":
        m = len(verts)
        verts.append(np.mean([verts[a], verts[b], verts[c], verts[d]], axis=0))
        return [[a, b, m], [b, c, m], [c, d, m], [d, a, m]]
    raise ValueError(kind)


def split_vertices(v, f, mode: str):
    """``shared``: as given; ``per_triangle``: every triangle its own 3 vertices (glTF
    hard-normal exports); ``per_face`` is done by the builders themselves."""
    v, f = np.asarray(v, float), np.asarray(f, np.int64)
    if mode == "per_triangle":
        return v[f].reshape(-1, 3), np.arange(3 * len(f)).reshape(-1, 3)
    return v, f


#: the cube of conftest.cube_mesh as quads (counter-clockwise from outside)
CUBE_CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
CUBE_QUADS = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def cube_variant(kinds, mode: str = "shared", extents=(1.0, 1.0, 1.0)):
    """A box triangulated face by face: ``kinds[i]`` in ``ac``, ``bd``, ``centre``, or
    ``grid<n>`` (an n x n grid with alternating diagonals). ``mode``: ``shared``,
    ``per_face`` (each square its own vertices) or ``per_triangle``."""
    corners = CUBE_CORNERS * np.asarray(extents, float)
    verts = [] if mode == "per_face" else [p for p in corners]
    faces: list = []
    for quad, kind in zip(CUBE_QUADS, kinds):
        if mode == "per_face":
            base = len(verts)
            verts.extend(corners[list(quad)])
            quad = tuple(range(base, base + 4))
        if kind.startswith("grid"):
            n = int(kind[4:])
            a, b, c, d = (verts[i] for i in quad)
            index = {}
            for i in range(n + 1):
                for j in range(n + 1):
                    corner = {(0, 0): quad[0], (n, 0): quad[1], (n, n): quad[2], (0, n): quad[3]}
                    if (i, j) in corner:
                        index[i, j] = corner[i, j]
                        continue
                    s, t = i / n, j / n
                    index[i, j] = len(verts)
                    verts.append(
                        (1 - s) * (1 - t) * a + s * (1 - t) * b + s * t * c + (1 - s) * t * d
                    )
            for i in range(n):
                for j in range(n):
                    q = (index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1])
                    faces += quad_triangles(*q, "ac" if (i + j) % 2 else "bd", verts)
        else:
            faces += quad_triangles(*quad, kind, verts)
    v, f = np.array(verts), np.array(faces)
    if mode == "shared":
        # grid points on a shared edge are computed from both faces: merge them
        _, first, inv = np.unique(np.round(v, 9), axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        v, f = v[first], inv[f]
    return split_vertices(v, f, mode)


def cone(n: int, half_angle_deg: float, height: float = 1.0):
    """Closed cone: apex (vertex 0) on +z, ``n`` rim vertices, base centre last."""
    r = height * math.tan(math.radians(half_angle_deg))
    phi = np.arange(n) * 2 * np.pi / n
    v = np.vstack([[0, 0, height], np.c_[r * np.cos(phi), r * np.sin(phi), np.zeros(n)], [0, 0, 0]])
    i = np.arange(n)
    side = np.c_[np.zeros(n, int), 1 + i, 1 + (i + 1) % n]
    base = np.c_[np.full(n, n + 1), 1 + (i + 1) % n, 1 + i]
    return v, np.vstack([side, base])


def fold(dev_rad: float):
    """Two triangles on the edge (0, 1) along x whose normals are ``180 deg - dev`` apart;
    both lie on the +y side of the edge, so outward at the edge is -y."""
    t = dev_rad / 2
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [0.5, math.cos(t), math.sin(t)], [0.5, math.cos(t), -math.sin(t)]]
    )
    return v, np.array([[0, 1, 2], [1, 0, 3]])


def wedge(dev_rad: float, length: float = 1.0):
    """Closed thin wedge: knife edge on the x axis (vertices 0 and 3), opening to +y,
    the two long faces ``180 deg - dev`` apart, flat caps at x = 0 and x = length."""
    t = dev_rad / 2
    p = np.array([[0, 0, 0], [0, math.cos(t), math.sin(t)], [0, math.cos(t), -math.sin(t)]])
    v = np.vstack([p, p + [length, 0, 0]])
    f = np.array(
        [
            [0, 1, 2],
            [3, 5, 4],  # caps: -x, +x
            [0, 4, 1],
            [0, 3, 4],  # upper long face
            [0, 2, 5],
            [0, 5, 3],  # lower long face
            [1, 5, 2],
            [1, 4, 5],
        ]
    )  # back, y = cos t
    return v, f


def prism(
    angles,
    radii=(1.0, 1.0),
    height: float = 1.0,
    cap: str = "fan0",
    diagonals=None,
    mode: str = "shared",
):
    """Convex prism over the polygon of ``angles`` on an ellipse; caps triangulated as a
    fan from vertex ``fan<j>`` or ``centre``; side quads split along ``diagonals``."""
    k = len(angles)
    p = np.c_[radii[0] * np.cos(angles), radii[1] * np.sin(angles)]
    verts = [np.r_[q, 0.0] for q in p] + [np.r_[q, height] for q in p]
    faces: list = []

    def cap_tris(ids, flip):
        if cap == "centre":
            c = len(verts)
            verts.append(np.mean([verts[i] for i in ids], axis=0))
            tris = [[c, ids[i], ids[(i + 1) % k]] for i in range(k)]
        else:
            j = int(cap[3:]) % k
            r = ids[j:] + ids[:j]
            tris = [[r[0], r[i], r[i + 1]] for i in range(1, k - 1)]
        return [t[::-1] for t in tris] if flip else tris

    top, bottom = list(range(k, 2 * k)), list(range(k))
    faces += cap_tris(top, False) + cap_tris(bottom, True)
    diagonals = diagonals or ["ac"] * k
    for i in range(k):
        j = (i + 1) % k
        faces += quad_triangles(i, j, k + j, k + i, diagonals[i], verts)
    v, f = np.array(verts), np.array(faces)
    return split_vertices(v, f, mode)


def double_sided(v, f):
    f = np.asarray(f)
    return np.asarray(v, float), np.vstack([f, f[:, ::-1]])


def grid_plane(n: int):
    """An n x n grid of unit squares in z = 0, normal +z."""
    xs = np.arange(n + 1, dtype=float)
    v = np.array([[x, y, 0.0] for y in xs for x in xs])
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    f = []
    for j in range(n):
        for i in range(n):
            f += [
                [idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)],
                [idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)],
            ]
    return v, np.array(f)


def rotation(q) -> np.ndarray:
    w, x, y, z = unit(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def random_hull(seed: int, n: int = 24):
    """Convex hull of random points: every face its own plane, outward winding."""
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * rng.uniform(0.3, 3.0, size=3)
    hull = trimesh.convex.convex_hull(pts)
    return np.array(hull.vertices), np.array(hull.faces)


# --------------------------------------------------------------------------
# the cube: everything exact


def test_cube_integrated_normals_are_exact_diagonals(cube):
    res, _ = run(cube.vertices, cube.faces)
    expected = np.sign(cube.vertices) / SQRT3
    assert np.abs(res.normals - expected).max() <= 1e-15
    assert res.count.tolist() == [3] * 8
    assert res.valid.all()
    assert len(res.fallback) == 0 and len(res.degenerate_faces) == 0
    assert res.gram_vertices.tolist() == list(range(8))
    assert np.abs(res.gram - np.eye(3)).max() <= 1e-15  # three orthonormal normals
    assert np.abs(res.total - np.sign(cube.vertices)).max() <= 1e-15


@pytest.mark.parametrize("extent", [0.25, 1e-3, 7.0])
def test_cube_miter_offsets_keep_every_face_at_extent(cube, extent):
    _, off = run(cube.vertices, cube.faces, extent=extent)
    assert off.extent == extent
    assert np.abs(off.offsets - np.sign(cube.vertices) * extent).max() <= 1e-15 * max(extent, 1)
    assert len(off.clamped) == 0
    # each face's plane moves out by exactly extent at each of its corners
    fn = face_unit_normals(cube.vertices, cube.faces)
    for face, n in zip(cube.faces, fn):
        assert np.allclose(off.offsets[face] @ n, extent, rtol=1e-15, atol=0)


def test_cube_paper_offsets_are_the_normal_times_extent(cube):
    res, off = run(cube.vertices, cube.faces, extent=0.3, offset="paper")
    assert np.abs(off.offsets - res.normals * 0.3).max() <= 1e-16
    # a corner moved along its unit normal is only extent / sqrt(3) from each face plane
    fn = face_unit_normals(cube.vertices, cube.faces)
    for face, n in zip(cube.faces, fn):
        assert np.allclose(off.offsets[face] @ n, 0.3 / SQRT3, rtol=1e-15, atol=0)


def test_cube_default_extent_is_relative_to_the_diagonal():
    cube = cube_mesh(size=2.0)
    _, off = run(cube.vertices, cube.faces)  # extent_rel = 0.01
    assert off.extent == pytest.approx(0.01 * 2 * SQRT3, rel=1e-15)
    assert np.abs(off.offsets - np.sign(cube.vertices) * off.extent).max() <= 1e-15


# --------------------------------------------------------------------------
# one cube, many triangulations and vertex splits: the same corner normals


CUBE_VARIANTS = {
    "all-ac": ["ac"] * 6,
    "all-bd": ["bd"] * 6,
    "mixed": ["ac", "bd", "bd", "ac", "ac", "bd"],
    "centres": ["centre"] * 6,
    "centre-and-diagonals": ["centre", "ac", "bd", "centre", "bd", "ac"],
    "grids": ["grid2", "grid3", "ac", "grid4", "centre", "bd"],
}


@pytest.mark.parametrize("mode", ["shared", "per_face", "per_triangle"])
@pytest.mark.parametrize("variant", list(CUBE_VARIANTS))
def test_cube_retriangulated_and_split_has_the_same_corner_normals(variant, mode):
    v, f = cube_variant(CUBE_VARIANTS[variant], mode)
    res, off = run(v, f, extent=0.1)
    for p in CUBE_CORNERS:
        copies = np.flatnonzero(np.all(v == p, axis=1))
        assert len(copies) >= 1
        if mode != "shared":
            assert len(copies) >= 3  # really split
        # all copies: the exact diagonal, one unique normal per square, one miter
        assert np.abs(res.normals[copies] - np.sign(p) / SQRT3).max() <= 1e-12
        assert np.all(res.count[copies] == 3)
        assert np.abs(off.offsets[copies] - np.sign(p) * 0.1).max() <= 1e-12
        assert len(np.unique(res.normals[copies], axis=0)) == 1  # no cracks, bitwise
    # every vertex (face centres, grid points on edges, T-junctions): the normalised sum of
    # the distinct square normals around its position, exactly
    _, pos = np.unique(np.round(v, 9), axis=0, return_inverse=True)
    pos = pos.reshape(-1)
    fn = np.rint(face_unit_normals(v, f)).astype(int)
    for group in np.unique(pos):
        members = np.flatnonzero(pos == group)
        around = {tuple(fn[i]) for i in np.flatnonzero(np.isin(f, members).any(axis=1))}
        expected = unit(np.sum(list(around), axis=0))
        assert np.abs(res.normals[members] - expected).max() <= 1e-12
        assert np.all(res.count[members] == len(around))
    assert res.valid.all() and len(res.degenerate_faces) == 0


# --------------------------------------------------------------------------
# cone tip of valence 1000


def _side_normals(v, f, n):
    return face_unit_normals(v, f[:n])


def _exact_tip_miter(v, f, n) -> float:
    """|x| at the tip: every side normal makes the same angle with the axis, so
    x = axis / cos(angle) (the polygon's faces are a little steeper than the cone's)."""
    cz = _side_normals(v, f, n)[:, 2]
    assert np.ptp(cz) < 1e-13
    return 1.0 / cz.mean()


#: below this half angle the exact miter (1 / sin(half angle)) exceeds miter_limit = 4
CLAMP_HALF_ANGLE = math.degrees(math.asin(1 / 4.0))  # 14.48 degrees
#: a dedup angle below the spacing of the side normals: all 1000 are unique
UNIQUE = NormalsOptions(dedup_angle=0.05)


def test_cone_tip_valence_1000_blunt_unique_normals_is_exact():
    v, f = cone(1000, 60.0)
    res, off = run(v, f, UNIQUE, extent=0.5)
    assert res.count[0] == 1000 and res.valid[0]
    assert np.abs(res.normals[0] - [0, 0, 1]).max() <= 1e-12  # along the axis
    # the miter keeps every side face exactly extent away: u_i . x = 1
    x = off.offsets[0] / 0.5
    assert np.abs(_side_normals(v, f, 1000) @ x - 1).max() <= 1e-9
    assert np.abs(x - [0, 0, _exact_tip_miter(v, f, 1000)]).max() <= 1e-12
    assert 0 not in off.clamped.tolist()


@pytest.mark.parametrize("half", [CLAMP_HALF_ANGLE - 0.5, 5.0, 1.0])
def test_cone_tip_valence_1000_needle_is_clamped_along_the_axis(half):
    v, f = cone(1000, half)
    res, off = run(v, f, UNIQUE, extent=0.5)
    assert res.count[0] == 1000
    assert np.abs(res.normals[0] - [0, 0, 1]).max() <= 1e-12
    # unclamped the tip would move ~1 / sin(half) > 4 extents; clamped: 4, same direction
    assert _exact_tip_miter(v, f, 1000) > 4
    assert 0 in off.clamped.tolist()
    assert np.abs(off.offsets[0] - [0, 0, 4 * 0.5]).max() <= 1e-9
    # so the side faces end up only 4 / |x| extents away at the tip
    d = _side_normals(v, f, 1000) @ off.offsets[0]
    assert np.allclose(d, 4 / _exact_tip_miter(v, f, 1000) * 0.5, rtol=1e-9)


def test_cone_miter_limit_threshold():
    """Just above the threshold half angle the tip is not clamped, just below it is."""
    _, above = run(*cone(1000, CLAMP_HALF_ANGLE + 0.5), UNIQUE, extent=1.0)
    _, below = run(*cone(1000, CLAMP_HALF_ANGLE - 0.5), UNIQUE, extent=1.0)
    assert 0 not in above.clamped.tolist() and 0 in below.clamped.tolist()
    assert np.linalg.norm(above.offsets[0]) == pytest.approx(
        _exact_tip_miter(*cone(1000, CLAMP_HALF_ANGLE + 0.5), 1000), rel=1e-12
    )
    # a higher limit lets the needle through
    v, f = cone(1000, 5.0)
    _, free = run(v, f, UNIQUE, extent=1.0, miter_limit=20.0)
    assert 0 not in free.clamped.tolist()
    assert np.abs(_side_normals(v, f, 1000) @ free.offsets[0] - 1).max() <= 1e-9


#: measured: at most 5e-4 deg (60 deg cone)
MITER_AXIS_DEG = 0.005


@pytest.mark.parametrize("half", [60.0, 30.0, 5.0])
def test_cone_tip_valence_1000_default_dedup(half):
    """With the default 2 degree dedup the side normals form clusters: the result is still
    finite and unit, the rim is a clean two-normal edge, and the tip's miter (which
    solves for all clusters at once) stays close to the axis."""
    v, f = cone(1000, half)
    res, off = run(v, f, extent=1.0)
    assert 1 < res.count[0] < 1000 and res.valid[0]
    assert angle_deg(off.offsets[0], [0, 0, 1]) < MITER_AXIS_DEG
    if half > CLAMP_HALF_ANGLE:
        # measured 6.5e-5 (see the xfail below)
        assert np.abs(_side_normals(v, f, 1000) @ off.offsets[0] - 1).max() <= 2e-4
    else:
        assert 0 in off.clamped.tolist()
    rim = np.arange(1, 1001)
    assert np.all(res.count[rim] == 2) and res.valid[rim].all()
    assert res.normals[-1] == pytest.approx([0, 0, -1], abs=1e-15)  # base centre


@pytest.mark.xfail(
    strict=True,
    reason=(
        "leader clustering of 1000 side normals spread around a circle gives uneven clusters, "
        "and their normalised sum is off the axis: 0.6 deg for a 60 deg cone, 19 deg for a "
        "1 deg needle (measured); only exact with a dedup angle below the normals' spacing"
    ),
)
@pytest.mark.parametrize("half", [60.0, 1.0])
def test_cone_tip_default_dedup_normal_is_along_the_axis(half):
    res, _ = run(*cone(1000, half))
    assert angle_deg(res.normals[0], [0, 0, 1]) < 1e-6


@pytest.mark.xfail(
    strict=True,
    reason=(
        "a cluster's unique normal is the normalised mean of its members, which lies on a "
        "narrower cone than the faces, so the miter misses u_i . x = 1 by ~6e-5 (measured) "
        "for a 60 deg cone; the paper's 'one among them' (a member as the representative) "
        "would make it exact"
    ),
)
def test_cone_tip_default_dedup_miter_keeps_side_faces_at_extent():
    v, f = cone(1000, 60.0)
    _, off = run(v, f, extent=1.0)
    assert np.abs(_side_normals(v, f, 1000) @ off.offsets[0] - 1).max() <= 1e-6


# --------------------------------------------------------------------------
# knife edges


KNIFE = NormalsOptions(weld_tolerance=0.0)  # the two sides are distinct surfaces


@pytest.mark.parametrize("dihedral", [179.0, 179.9, 179.99, 179.999, 179.9999, 179.99999])
def test_knife_edge_fold_two_faces(dihedral):
    """Two faces whose normals are ``dihedral`` degrees apart: the edge moves out along
    the bisector, clamped at miter_limit (the exact miter is 1 / sin(dev / 2))."""
    dev = math.radians(180.0 - dihedral)
    v, f = fold(dev)
    res, off = run(v, f, KNIFE, extent=0.5)
    edge = [0, 1]
    assert np.all(res.count[edge] == 2) and res.valid[edge].all()
    assert np.abs(res.normals[edge] - [0, -1, 0]).max() <= 1e-9  # outward, unit
    assert set(edge) <= set(off.clamped.tolist())
    assert np.abs(off.offsets[edge] - [0, -4 * 0.5, 0]).max() <= 1e-9


def test_knife_edge_fold_at_default_weld_tolerance():
    res, off = run(*fold(math.radians(0.1)), extent=0.5)
    assert np.abs(res.normals[[0, 1]] - [0, -1, 0]).max() <= 1e-9
    assert {0, 1} <= set(off.clamped.tolist())


@pytest.mark.parametrize("dihedral", [179.0, 179.9, 179.99])
def test_knife_edge_closed_wedge(dihedral):
    """The knife's end vertices have three unique normals (two long faces and a cap):
    the normal points out of the cap and out of the edge; the miter is clamped."""
    dev = math.radians(180.0 - dihedral)
    v, f = wedge(dev)
    res, off = run(v, f, KNIFE, extent=0.5)
    assert res.valid.all() and len(res.fallback) == 0
    for i, cap in ((0, -1.0), (3, 1.0)):
        n = res.normals[i]
        assert res.count[i] == 3
        assert n[0] * cap > 0.99 and n[1] < 0  # out of the cap and of the edge
        assert i in off.clamped.tolist()
        x = off.offsets[i] / 0.5
        assert np.linalg.norm(x) == pytest.approx(4.0, rel=1e-12)
        assert x[1] < -3.99 and x[0] * cap > 0  # mostly out of the edge
    # the back of the wedge: cube-like corners, exact
    assert np.all(res.count[[1, 2, 4, 5]] == 3)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "miter_directions drops gram eigenvalues below 1e-10 of the largest, so at a knife "
        "sharper than ~179.998 deg the knife direction is lost: the end vertex moves along "
        "the cap normal only (x = (+-1, 0, 0)), the long faces do not move there, and the "
        "vertex is not reported in 'clamped'"
    ),
)
@pytest.mark.parametrize("dihedral", [179.999, 179.9999])
def test_knife_edge_closed_wedge_sharper_than_the_gram_cutoff(dihedral):
    v, f = wedge(math.radians(180.0 - dihedral))
    _, off = run(v, f, KNIFE, extent=0.5)
    assert 0 in off.clamped.tolist()


# --------------------------------------------------------------------------
# thin sheets


def test_sheet_box_1e6_thick_moves_every_vertex_outward():
    t = trimesh.creation.box(extents=(0.1, 0.1, 1e-6))
    v, f = np.array(t.vertices), np.array(t.faces)
    res, off = run(v, f, extent=0.01)
    assert len(res.welded.vertices) == 8  # not welded through the sheet
    assert res.valid.all() and np.all(res.count == 3) and len(res.degenerate_faces) == 0
    assert np.all(np.sign(off.offsets) == np.sign(v))  # top up, bottom down, sides out
    assert np.abs(off.offsets - np.sign(v) * 0.01).max() <= 1e-15
    assert np.abs(res.normals - np.sign(v) / SQRT3).max() <= 1e-15


def test_sheet_thinner_than_the_weld_tolerance_collapses_to_a_fallback():
    """1e-7 is below weld_tolerance (1e-6 of the diagonal): top and bottom weld into one
    double-sided square, the sides are degenerate, the rim falls back to moving outward
    in the plane; nothing is NaN and nothing stays put."""
    t = trimesh.creation.box(extents=(1.0, 1.0, 1e-7))
    v, f = np.array(t.vertices), np.array(t.faces)
    res, off = run(v, f, extent=0.01)
    assert len(res.welded.vertices) == 4
    assert len(res.degenerate_faces) == 8  # the four sides
    assert sorted(res.fallback.tolist()) == [0, 1, 2, 3]
    assert not res.valid.any()
    out = unit(np.c_[np.sign(v[:, :2]), np.zeros(len(v))])
    assert np.abs(res.normals - out).max() <= 1e-9
    assert np.abs(off.offsets - out * 0.01).max() <= 1e-11


def test_sheet_survives_with_a_tighter_weld():
    t = trimesh.creation.box(extents=(1.0, 1.0, 1e-7))
    v, f = np.array(t.vertices), np.array(t.faces)
    res, off = run(v, f, NormalsOptions(weld_tolerance=1e-9), extent=0.01)
    assert res.valid.all() and np.all(np.sign(off.offsets) == np.sign(v))


def test_double_sided_quad_uses_the_documented_fallback():
    v, f = double_sided([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    res, off = run(v, f, extent=0.1)
    assert not res.valid.any()
    assert sorted(res.fallback.tolist()) == [0, 1, 2, 3]
    assert np.all(res.count == 2)  # +z and -z, cancelling
    # fallback: from the mean of the neighbours to the vertex, i.e. outward in the plane
    out = unit(v - [0.5, 0.5, 0.0])
    assert np.abs(res.normals - out).max() <= 1e-15
    for mode in ("miter", "paper"):
        _, o = run(v, f, extent=0.1, offset=mode)
        assert np.abs(o.offsets - out * 0.1).max() <= 1e-15


def test_double_sided_grid_interior_vertex_stays_put():
    """Inside a double-sided plane the neighbours surround the vertex: the fallback
    direction is zero and the vertex does not move (``_fallback_normals``)."""
    v, f = double_sided(*grid_plane(2))
    res, off = run(v, f, extent=0.1)
    centre = 4
    assert not res.valid.any() and len(res.fallback) == 9
    assert np.all(res.normals[centre] == 0) and np.all(off.offsets[centre] == 0)
    rim = [i for i in range(9) if i != centre]
    assert np.all(np.abs(np.linalg.norm(res.normals[rim], axis=1) - 1) < 1e-15)
    assert np.all(res.normals[rim, 2] == 0)
    assert np.all(np.einsum("ij,ij->i", res.normals[rim], v[rim] - [1, 1, 0]) > 0)


# --------------------------------------------------------------------------
# needles, slivers, zero-area faces


def test_needle_tetrahedron():
    """Equilateral base of side 1e-2 under an apex 1e2 away (aspect 1e4)."""
    s, h = 1e-2, 1e2
    r = s / SQRT3
    phi = np.array([0, 2, 4]) * np.pi / 3
    v = np.vstack([np.c_[r * np.cos(phi), r * np.sin(phi), np.zeros(3)], [0, 0, h]])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    res, off = run(v, f, extent=0.05)
    assert len(res.degenerate_faces) == 0 and res.valid.all()
    assert np.all(res.count == 3)
    assert np.abs(res.normals[3] - [0, 0, 1]).max() <= 1e-9  # the tip points along it
    assert 3 in off.clamped.tolist()
    assert np.abs(off.offsets[3] - [0, 0, 4 * 0.05]).max() <= 1e-9
    # base corners: out of the base and away from the axis
    assert np.all(res.normals[:3, 2] < 0)
    assert np.all(np.einsum("ij,ij->i", res.normals[:3, :2], v[:3, :2]) > 0)


def test_zero_area_faces_are_excluded_and_reported(tetra):
    v = np.vstack([tetra.vertices, [[0.5, 0, 0], [0.25, 0.25, 0.25]]])
    extra = np.array(
        [
            [0, 4, 1],  # three collinear points
            [2, 2, 3],  # a repeated index
            [4, 4, 4],  # a point
            [1, 5, 1],
        ]
    )  # repeated index with an otherwise unused vertex
    f = np.vstack([tetra.faces, extra])
    res, off = run(v, f, extent=0.1)
    assert res.degenerate_faces.tolist() == [4, 5, 6, 7]
    clean, clean_off = run(tetra.vertices, tetra.faces, extent=0.1)
    # same bounding box: the degenerate faces change nothing, bit for bit
    assert np.array_equal(res.normals[:4], clean.normals)
    assert np.array_equal(off.offsets[:4], clean_off.offsets)
    assert np.array_equal(res.count[:4], clean.count)
    for i in (4, 5):  # used only by degenerate faces
        assert res.count[i] == 0 and not res.valid[i] and np.all(res.normals[i] == 0)


def test_face_below_the_area_tolerance_is_degenerate(cube):
    tiny = np.array([[0, 0, 0], [1e-7, 0, 0], [0, 1e-7, 0]])  # area 5e-15 < 1e-12 * 3
    v = np.vstack([cube.vertices, tiny])
    f = np.vstack([cube.faces, [[8, 9, 10]]])
    res, _ = run(v, f, NormalsOptions(weld_tolerance=0.0))
    assert res.degenerate_faces.tolist() == [12]
    assert np.all(res.count[8:] == 0)
    assert np.abs(res.normals[:8] - np.sign(cube.vertices) / SQRT3).max() <= 1e-15


def test_flat_sliver_tetrahedron():
    """A tetrahedron 1e-7 high: the base rim is a knife edge (normals 180 - 1e-5 deg
    apart) that must move outward, clamped, never stay put."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.3, 0.3, 1e-7]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    res, off = run(v, f, extent=0.1)
    assert len(res.degenerate_faces) == 0 and res.valid.all()
    rim = [0, 1, 2]
    centroid = v[rim].mean(axis=0)
    assert np.all(np.abs(res.normals[rim, 2]) < 1e-6)  # in the plane
    assert np.all(np.einsum("ij,ij->i", res.normals[rim], v[rim] - centroid) > 0)
    assert set(rim) <= set(off.clamped.tolist())
    assert np.all(np.einsum("ij,ij->i", off.offsets[rim], v[rim] - centroid) > 0)
    assert res.normals[3] == pytest.approx([0, 0, 1], abs=1e-6)


def test_sliver_triangles_inside_a_face(cube):
    """A rotated cube whose +z square is fanned from a point 1e-9 off its corner: long
    slivers whose normals carry rounding of ~1e-7; the corners are still the cube's."""
    rot = rotation([1.0, 2.0, 3.0, 4.0])
    v = np.vstack([cube.vertices, [[0.5 - 1e-9, 0.5 - 1e-9, 0.5]]]) @ rot.T
    plus_z = [i for i, fc in enumerate(cube.faces) if np.all(cube.vertices[fc, 2] == 0.5)]
    keep = np.delete(cube.faces, plus_z, axis=0)
    ring = [1, 5, 7, 3]  # the +z square, counter-clockwise
    fan = [[8, ring[i], ring[(i + 1) % 4]] for i in range(4)]
    res, off = run(v, np.vstack([keep, fan]), NormalsOptions(weld_tolerance=0.0), extent=0.1)
    assert res.valid.all() and len(res.degenerate_faces) == 0
    corners = np.sign(cube.vertices) @ rot.T
    assert np.abs(res.normals[:8] - corners / SQRT3).max() <= 1e-6
    assert np.abs(off.offsets[:8] - corners * 0.1).max() <= 1e-6
    assert res.count[8] == 1


# --------------------------------------------------------------------------
# far from the origin, tiny and huge


def _grid_hull(seed: int):
    """A hull whose coordinates are multiples of 2**-10: translations stay exact."""
    v, f = random_hull(seed)
    return np.round(v * 1024) / 1024, f


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_translation_by_1e7_is_exact_for_exact_input(seed):
    v, f = _grid_hull(seed)
    base, base_off = run(v, f, extent=0.05)
    far, far_off = run(v + [1e7, -3e7, 2e7], f, extent=0.05)
    # the translated input is exact and everything is computed relative to the mesh:
    # bit for bit the same
    assert np.array_equal(far.normals, base.normals)
    assert np.array_equal(far_off.offsets, base_off.offsets)
    assert np.array_equal(far.count, base.count)


def test_translation_by_1e7_float_mesh():
    """icosphere(1) (edges ~0.6): translating it rounds the input by ~1e-9, no more."""
    s = trimesh.creation.icosphere(subdivisions=1)
    v, f = np.array(s.vertices), np.array(s.faces)
    base, base_off = run(v, f, extent=0.05)
    far, far_off = run(v + 1e7, f, extent=0.05)
    assert np.abs(far.normals - base.normals).max() <= 1e-8
    assert np.abs(far_off.offsets - base_off.offsets).max() <= 1e-9
    assert np.array_equal(far.count, base.count)


def test_fallback_normals_are_relative_to_the_mesh_too():
    """The knife-edge fallback must not lose precision far from the origin either: a
    double-sided fan on a 2**-12 grid, translated by 2**40 (still exact input, but sums
    of a few absolute coordinates there round to 2**-10)."""
    ring = (
        np.array([[1, 0], [0.75, 0.5], [0, 1], [-0.5, 0.75], [-1, 0], [-0.25, -0.75], [0.5, -0.5]])
        + 2.0**-12 * np.array([[1, 3, 5, 7, 1, 3, 5]]).T
    )
    v = np.vstack([[0.125, 0.0625, 0], np.c_[ring, np.zeros(len(ring))]])
    k = len(ring)
    v, f = double_sided(v, [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    far_v = v + [2.0**40, 0, 0]
    assert np.array_equal(far_v - [2.0**40, 0, 0], v)
    base, _ = run(v, f)
    far, _ = run(far_v, f)
    assert not base.valid.any() and not far.valid.any()
    assert np.abs(far.normals - base.normals).max() <= 1e-12


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_scaled_mesh_has_identical_normals_and_scaled_offsets(scale):
    v, f = cube_variant(CUBE_VARIANTS["grids"])
    hv, hf = random_hull(3)  # something less regular as well
    v, f = np.vstack([v, hv * 0.3 + 2.0]), np.vstack([f, hf + len(v)])
    base, base_off = run(v, f)  # extent from extent_rel
    small, small_off = run(v * scale, f)
    assert np.abs(small.normals - base.normals).max() <= 1e-12
    assert np.array_equal(small.count, base.count)
    assert small_off.extent == pytest.approx(base_off.extent * scale, rel=1e-15)
    # (the miter of an ill-conditioned corner amplifies the rounding of the scaling)
    assert np.allclose(
        small_off.offsets, base_off.offsets * scale, rtol=0, atol=1e-10 * base_off.extent * scale
    )
    assert np.array_equal(small_off.clamped, base_off.clamped)


# --------------------------------------------------------------------------
# bad input and unused vertices


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vertices_raise_a_clear_input_error(bad):
    v = np.array(tetra_mesh().vertices)
    v[2, 1] = bad
    f = tetra_mesh().faces
    for call in (lambda: integrated_normals(v, f), lambda: vertex_offsets(v, f)):
        with pytest.raises(
            InputError,
            match=r"1 vertices have non-finite coordinates "
            r"\(first: vertex 2\)",
        ):
            call()


def test_bad_indices_and_options_raise_input_errors(tetra):
    with pytest.raises(InputError, match="index past"):
        integrated_normals(tetra.vertices, tetra.faces + 1)
    with pytest.raises(InputError, match="shape"):
        integrated_normals(tetra.vertices[:, :2], tetra.faces)
    with pytest.raises(InputError, match="offset must be"):
        vertex_offsets(tetra.vertices, tetra.faces, OffsetOptions(offset="round"))
    with pytest.raises(InputError, match="extent must be"):
        vertex_offsets(tetra.vertices, tetra.faces, OffsetOptions(extent=-1.0))
    with pytest.raises(InputError, match="extent must be"):
        vertex_offsets(tetra.vertices, tetra.faces, OffsetOptions(extent=float("nan")))


@pytest.mark.parametrize("offset", ["miter", "paper"])
def test_vertices_used_by_no_face(tetra, offset):
    v = np.vstack([tetra.vertices, [[0.2, 0.2, 0.2], [0.9, 0.05, 0.05]]])  # inside the bbox
    res, off = run(v, tetra.faces, extent=0.1, offset=offset)
    clean, clean_off = run(tetra.vertices, tetra.faces, extent=0.1, offset=offset)
    assert res.count[4:].tolist() == [0, 0]
    assert not res.valid[4:].any()
    assert np.all(res.normals[4:] == 0) and np.all(off.offsets[4:] == 0)
    assert np.array_equal(res.normals[:4], clean.normals)
    assert np.array_equal(off.offsets[:4], clean_off.offsets)


def test_empty_inputs():
    res, off = run(np.zeros((0, 3)), np.zeros((0, 3), np.int64), extent=1.0)
    assert res.normals.shape == (0, 3) and off.offsets.shape == (0, 3)
    res, off = run(np.eye(3), np.zeros((0, 3), np.int64))
    assert np.all(res.normals == 0) and np.all(res.count == 0) and not res.valid.any()


def test_miter_directions_directly(cube):
    res = integrated_normals(cube.vertices, cube.faces)
    x, clamped = miter_directions(res, 1.5)  # sqrt(3) > 1.5: every corner clamped
    assert sorted(clamped.tolist()) == list(range(8))
    assert np.abs(x - np.sign(res.welded.vertices) * 1.5 / SQRT3).max() <= 1e-15


# --------------------------------------------------------------------------
# near-duplicate normals: the clustering must not depend on the order of anything


def tilted_fan(tilts_deg, azimuths_deg):
    """A vertex at the origin with one triangle per (tilt, azimuth): each triangle's
    normal is +z tilted by ``tilt`` towards ``azimuth``; closed below by a cone."""
    k = len(tilts_deg)
    ring = []
    # triangle i spans ring points 2i and 2i+1, placed so that its plane has the normal
    for i, (t, a) in enumerate(zip(np.radians(tilts_deg), np.radians(azimuths_deg))):
        n = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
        for phi in (2 * np.pi * i / k, 2 * np.pi * (i + 0.8) / k):
            d = np.array([math.cos(phi), math.sin(phi), 0.0])
            ring.append(d - (d @ n) / n[2] * np.array([0, 0, 1.0]))  # in the plane of n
    v = np.vstack([[0, 0, 0], ring, [0, 0, -1]])
    m = len(ring)
    f = [[0, 1 + 2 * i, 2 + 2 * i] for i in range(k)]  # the tilted fan
    f += [[0, 2 + 2 * i, 1 + (2 * i + 2) % m] for i in range(k)]  # gap fillers
    f += [[m + 1, 1 + (j + 1) % m, 1 + j] for j in range(m)]  # closing cone
    return v, np.array(f)


NEAR_DEDUP = [
    # tilts around half and the whole dedup angle (2 deg), several azimuths
    ([0.9, 1.0, 1.1, 1.0, 0.95, 1.05], [0, 60, 120, 180, 240, 300]),
    ([0.0, 1.99, 2.0, 2.01, 3.98, 4.0, 1.0, 3.0], [0, 0, 90, 180, 0, 90, 45, 270]),
    ([1.0] * 8, list(range(0, 360, 45))),  # exactly the half angle
    ([2.0, 2.0, 0.0, 2.0, 2.0], [0, 180, 0, 90, 270]),
]


@pytest.mark.parametrize("tilts,azimuths", NEAR_DEDUP, ids=["half", "whole", "ring", "cross"])
def test_near_duplicate_normals_do_not_depend_on_face_or_vertex_order(tilts, azimuths):
    v, f = tilted_fan(tilts, azimuths)
    res, off = run(v, f, extent=1.0)
    rng = np.random.default_rng(7)
    for _ in range(40):
        fp = rng.permutation(len(f))
        vp = rng.permutation(len(v))
        inv = np.argsort(vp)
        v2, f2 = v[vp], inv[f[fp]]  # vertex i of the original is inv[i] now
        r2, o2 = run(v2, f2, extent=1.0)
        assert np.array_equal(r2.count[inv], res.count)
        assert np.array_equal(r2.valid[inv], res.valid)
        assert np.abs(r2.normals[inv] - res.normals).max() <= 1e-15
        assert np.abs(o2.offsets[inv] - off.offsets).max() <= 1e-14


def test_face_order_alone_is_bitwise_invariant_where_clusters_form():
    """Where a vertex has several clusters the result is summed in cluster order, which
    does not depend on the face order: bit for bit the same."""
    v, f = tilted_fan(*NEAR_DEDUP[1])
    res = integrated_normals(v, f)
    assert res.count[0] > 1
    rng = np.random.default_rng(3)
    for _ in range(20):
        r2 = integrated_normals(v, f[rng.permutation(len(f))])
        assert np.array_equal(r2.normals[0], res.normals[0])
        assert np.array_equal(r2.count, res.count)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "two flat regions within the dedup angle at a vertex form one cluster whose mean is "
        "weighted by how many triangles each region has there: a ridge between planes 1 deg "
        "apart gets 0.17 deg or 0.39 deg of tilt for 1:2 or 1:8 triangles (measured), so "
        "'a flat region contributes one normal however it is triangulated' does not hold "
        "below the dedup angle"
    ),
)
def test_near_duplicate_flat_regions_do_not_depend_on_triangulation():
    def roof(k):
        h = -math.tan(math.radians(0.5))
        v = [[-1, 0, h], [0, 0, 0], [0, 1, 0], [-1, 1, h]]
        f = [[0, 1, 2], [0, 2, 3]]  # region A: 1 triangle at v1
        pts = [
            [2 * i / k, 1, h * 2 * i / k] if i <= k / 2 else [1, 2 - 2 * i / k, h]
            for i in range(1, k + 1)
        ]  # region B: a fan of k
        ids = [2] + list(range(4, 4 + k))
        return np.array(v + pts), np.array(f + [[1, b, a] for a, b in zip(ids, ids[1:])])

    two = integrated_normals(*roof(2)).normals[1]
    eight = integrated_normals(*roof(8)).normals[1]
    assert angle_deg(two, eight) < 1e-9


#: the 24 rotations of the cube group: exact in floating point, so any change under them
#: comes from the algorithm, not from rounding
CUBE_ROTATIONS = [
    np.diag(s) @ np.eye(3)[list(p)]
    for p in [(0, 1, 2), (1, 2, 0), (2, 0, 1), (1, 0, 2), (0, 2, 1), (2, 1, 0)]
    for s in [
        (1, 1, 1),
        (1, -1, -1),
        (-1, 1, -1),
        (-1, -1, 1),
        (-1, -1, -1),
        (-1, 1, 1),
        (1, -1, 1),
        (1, 1, -1),
    ]
    if np.linalg.det(np.diag(s) @ np.eye(3)[list(p)]) > 0
]


# random_hull(2) vertex 2 has face normals 1.09, 1.37 and 2.04 deg apart: a chain
# around the dedup angle. Leaders are taken in order of closeness to the vertex's
# mean normal, which rotates with the mesh, so the clusters do not change.
def test_rotation_does_not_change_a_chain_of_near_duplicates():
    v, f = random_hull(2)
    assert len(CUBE_ROTATIONS) == 24
    res = integrated_normals(v, f)
    for rot in CUBE_ROTATIONS:
        moved = integrated_normals(v @ rot.T, f)
        assert np.array_equal(moved.count, res.count)
        assert np.abs(moved.normals - res.normals @ rot.T).max() <= 1e-12


# --------------------------------------------------------------------------
# properties


@st.composite
def boxes_and_prisms(draw):
    """A box or a convex prism, triangulated at random, with its canonical version and
    the indices of its corners in both."""
    mode = draw(st.sampled_from(["shared", "per_face", "per_triangle"]))
    if draw(st.booleans()):
        extents = draw(st.tuples(*[st.floats(0.05, 20.0)] * 3))
        kinds = draw(
            st.lists(
                st.sampled_from(["ac", "bd", "centre", "grid2", "grid3"]), min_size=6, max_size=6
            )
        )
        v, f = cube_variant(kinds, mode, extents)
        ref, ref_f = cube_variant(["ac"] * 6, "shared", extents)
        return v, f, ref, ref_f
    k = draw(st.integers(3, 12))
    # angle gaps of at least 10 deg (sides more than the dedup angle apart), convex
    gaps = np.array(draw(st.lists(st.floats(1.0, 3.0), min_size=k, max_size=k)))
    gaps = gaps / gaps.sum() * 2 * np.pi
    angles = np.cumsum(gaps) - gaps[0] + draw(st.floats(0, 2 * np.pi))
    radii = draw(st.tuples(st.floats(0.2, 5.0), st.floats(0.2, 5.0)))

    # adjacent sides at least 5 deg apart (distinct regions, see the xfail above), convex
    def min_turn(angles, radii):
        p = np.c_[radii[0] * np.cos(angles), radii[1] * np.sin(angles)]
        e = np.roll(p, -1, axis=0) - p
        e2 = np.roll(e, -1, axis=0)
        return np.degrees(
            np.arctan2(e[:, 0] * e2[:, 1] - e[:, 1] * e2[:, 0], np.einsum("ij,ij->i", e, e2))
        ).min()

    if min_turn(angles, radii) < 5.0:
        angles = np.arange(k) * 2 * np.pi / k
        # evenly spaced points on a long ellipse still turn by less than the dedup
        # angle near its ends (found by Hypothesis: radii 5 : 0.2 with 12 sides)
        if min_turn(angles, radii) < 5.0:
            radii = (radii[0], radii[0])
    height = draw(st.floats(0.01, 10.0))
    cap = draw(st.sampled_from(["centre"] + [f"fan{j}" for j in range(k)]))
    diagonals = draw(st.lists(st.sampled_from(["ac", "bd", "centre"]), min_size=k, max_size=k))
    v, f = prism(angles, radii, height, cap, diagonals, mode)
    ref, ref_f = prism(angles, radii, height)
    return v, f, ref, ref_f


@PROPERTY
@given(boxes_and_prisms())
def test_property_retriangulation_does_not_change_corner_normals(case):
    v, f, ref, ref_f = case
    res, off = run(v, f, extent=0.1)
    base, base_off = run(ref, ref_f, extent=0.1)
    for i, p in enumerate(ref):
        copies = np.flatnonzero(np.all(np.abs(v - p) <= 1e-12 * np.abs(p).max(), axis=1))
        assert len(copies)
        assert np.abs(res.normals[copies] - base.normals[i]).max() <= 1e-12
        assert base.count[i] == 3 and np.all(res.count[copies] == 3)
        assert np.abs(off.offsets[copies] - base_off.offsets[i]).max() <= 1e-12
        # the exact miter of three planes: every adjacent face plane moves by extent
    # the exact miter of three planes: every adjacent face plane moves by extent,
    # except at corners sharp enough to be clamped
    fn = face_unit_normals(ref, ref_f)
    free = ~np.isin(np.arange(len(ref)), base_off.clamped)
    for face, n in zip(ref_f, fn):
        d = base_off.offsets[face] @ n
        assert np.allclose(d[free[face]], 0.1, rtol=1e-9)
        assert np.all(d[~free[face]] < 0.1)


@st.composite
def separated_meshes(draw):
    """Meshes whose distinct face normals at any vertex are more than twice the dedup
    angle apart (see test_rotation_does_not_change_a_chain_of_near_duplicates):
    boxes and prisms triangulated at random, icosphere(1) scaled by up to 2 per axis."""
    if draw(st.booleans()):
        v, f, _, _ = draw(boxes_and_prisms())
        return v, f
    s = trimesh.creation.icosphere(subdivisions=1)
    scale = draw(st.tuples(*[st.floats(0.5, 2.0)] * 3))
    return np.array(s.vertices) * scale, np.array(s.faces)


@PROPERTY
@given(
    separated_meshes(),
    st.tuples(*[st.floats(-1, 1).map(lambda c: c if abs(c) > 1e-6 else 0.0)] * 4).filter(
        lambda q: sum(c * c for c in q) > 0.01
    ),
    st.tuples(*[st.floats(-1e3, 1e3)] * 3),
)
def test_property_rigid_motion_rotates_normals_and_offsets(mesh, q, shift):
    v, f = mesh
    rot = rotation(q)
    res, off = run(v, f, extent=0.1)
    moved, moved_off = run(v @ rot.T + shift, f, extent=0.1)
    assert np.array_equal(moved.count, res.count)
    assert np.abs(moved.normals - res.normals @ rot.T).max() <= 1e-9
    assert np.abs(moved_off.offsets - off.offsets @ rot.T).max() <= 1e-9 * 4 * 0.1
    assert np.array_equal(np.sort(moved_off.clamped), np.sort(off.clamped))


@PROPERTY
@given(st.integers(0, 10_000), st.floats(-6, 6), st.sampled_from(["miter", "paper"]))
def test_property_uniform_scale(seed, log_scale, mode):
    v, f = random_hull(seed)
    s = 10.0**log_scale
    res, off = run(v, f, offset=mode)
    scaled, scaled_off = run(v * s, f, offset=mode)
    assert np.array_equal(scaled.count, res.count)
    assert np.abs(scaled.normals - res.normals).max() <= 1e-12
    assert scaled_off.extent == pytest.approx(off.extent * s, rel=1e-14)
    assert np.abs(scaled_off.offsets - off.offsets * s).max() <= 1e-11 * off.extent * s


@st.composite
def messy_meshes(draw):
    """A hull plus exact duplicates of some vertices, unused vertices and degenerate faces."""
    v, f = random_hull(draw(st.integers(0, 10_000)), n=draw(st.integers(5, 30)))
    dup = draw(st.lists(st.integers(0, len(v) - 1), max_size=5))
    v = np.vstack([v, v[dup]])
    # re-point some corners to their duplicates (a split vertex)
    for j, src in enumerate(dup):
        hits = np.argwhere(f == src)
        if len(hits):
            r, c = hits[draw(st.integers(0, len(hits) - 1))]
            f[r, c] = len(v) - len(dup) + j
    extra = draw(st.lists(st.tuples(*[st.integers(0, len(v) - 1)] * 3), max_size=4))
    extra = [(a, a, b) for a, b, _ in extra]  # repeated index: degenerate
    if extra:
        f = np.vstack([f, extra])
    return v, f


@PROPERTY
@given(messy_meshes(), st.integers(0, 2**32 - 1))
def test_property_face_and_vertex_permutations(mesh, seed):
    v, f = mesh
    rng = np.random.default_rng(seed)
    fp, vp = rng.permutation(len(f)), rng.permutation(len(v))
    inv = np.argsort(vp)
    res, off = run(v, f, extent=0.1)
    r2, o2 = run(v[vp], inv[f[fp]], extent=0.1)
    assert np.array_equal(r2.count[inv], res.count)
    assert np.array_equal(r2.valid[inv], res.valid)
    assert np.abs(r2.normals[inv] - res.normals).max() <= 1e-14
    assert np.abs(o2.offsets[inv] - off.offsets).max() <= 1e-14
    assert sorted(fp[r2.degenerate_faces].tolist()) == sorted(res.degenerate_faces.tolist())


coordinate = st.one_of(
    st.integers(-3, 3).map(float),  # coincident, collinear
    st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False).map(
        lambda x: x if abs(x) > 1e-9 else 0.0
    ),
)


@st.composite
def any_mesh(draw):
    n = draw(st.integers(1, 24))
    v = np.array(
        draw(st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=n, max_size=n)), float
    )
    if draw(st.booleans()):
        v = np.vstack([v, v[draw(st.lists(st.integers(0, n - 1), max_size=6))]])
    m = draw(st.integers(0, 40))
    f = np.array(
        draw(st.lists(st.tuples(*[st.integers(0, len(v) - 1)] * 3), min_size=m, max_size=m)),
        np.int64,
    ).reshape(-1, 3)
    opts = NormalsOptions(
        weld_tolerance=draw(st.sampled_from([0.0, 1e-6, 1e-3])),
        dedup_angle=draw(st.sampled_from([0.0, 2.0, 30.0])),
    )
    return v, f, opts


@PROPERTY
@given(any_mesh(), st.sampled_from(["miter", "paper"]), st.floats(1.0, 100.0))
def test_property_finite_output_for_any_finite_input(mesh, mode, limit):
    v, f, opts = mesh
    for extent in (None, 0.5):
        run(v, f, opts, extent=extent, offset=mode, miter_limit=limit)  # asserts inside


@PROPERTY
@given(any_mesh())
def test_property_repeated_runs_are_bitwise_identical(mesh):
    v, f, opts = mesh
    a = integrated_normals(v.copy(), f.copy(), opts)
    b = integrated_normals(v.copy(), f.copy(), opts)
    for name in (
        "normals",
        "valid",
        "count",
        "welded_normals",
        "gram",
        "gram_vertices",
        "total",
        "degenerate_faces",
        "fallback",
    ):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    oa, ob = vertex_offsets(v, f, normals=a), vertex_offsets(v, f, normals=b)
    assert np.array_equal(oa.offsets, ob.offsets)
    assert np.array_equal(oa.clamped, ob.clamped)


@PROPERTY
@given(
    st.lists(st.floats(0.0, 4.0).map(lambda t: t if t > 1e-6 else 0.0), min_size=3, max_size=10),
    st.integers(0, 2**32 - 1),
)
def test_property_near_dedup_fans_under_permutation(tilts, seed):
    rng = np.random.default_rng(seed)
    az = rng.uniform(0, 360, len(tilts))
    v, f = tilted_fan(tilts, az)
    res, off = run(v, f, extent=1.0)
    fp = rng.permutation(len(f))
    r2, o2 = run(v, f[fp], extent=1.0)
    assert np.array_equal(r2.count, res.count)
    assert np.abs(r2.normals - res.normals).max() <= 1e-15
    assert np.abs(o2.offsets - off.offsets).max() <= 1e-14
