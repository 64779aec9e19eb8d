"""repair_mesh: one good shape broken in one way each comes back closed, with exact counts.

Every successful repair is checked for the strongest invariants we can state:
``check_mesh`` finds no error, manifold3d accepted it, the enclosed volume and
the genus are those of the unbroken shape, and the counts in the report are exact.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import asset  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st

from outlinebake.core.check import CheckOptions, Severity, check_mesh
from outlinebake.core.mesh import Mesh, connected_components, weld
from outlinebake.core.options import describe, from_mapping
from outlinebake.core.repair import RepairOptions, RepairReport, repair_mesh, surface_deviation
from outlinebake.errors import InputError, RepairError

# --------------------------------------------------------------------------
# helpers


def box(extents=(1.0, 1.0, 1.0)) -> Mesh:
    t = trimesh.creation.box(extents=extents)
    return Mesh("box", t.vertices, t.faces)


def icosphere(subdivisions: int = 2) -> Mesh:
    t = trimesh.creation.icosphere(subdivisions=subdivisions)
    return Mesh("ico", t.vertices, t.faces)


def volume(mesh: Mesh) -> float:
    return float(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).volume)


def load(rel: str) -> Mesh:
    path = asset(rel)
    try:
        t = trimesh.load(path, process=False, force="mesh")
    except ImportError:  # force="mesh" copies OBJ materials, which needs Pillow
        t = trimesh.load(path, process=False)
        if isinstance(t, trimesh.Scene):
            t = t.to_mesh()
    return Mesh(path.name, np.asarray(t.vertices), np.asarray(t.faces))


def assert_closed(mesh: Mesh, report: RepairReport, mesh_class: str = "object") -> None:
    """No error finding, manifold3d accepted it, the report agrees with the mesh."""
    rep = check_mesh(mesh, CheckOptions(mesh_class=mesh_class))
    assert [f.code for f in rep.findings if f.severity is Severity.ERROR] == []
    assert report.manifold_accepted is True
    assert report.remaining == tuple(f.code for f in rep.findings)
    assert report.faces_after == mesh.n_faces
    assert report.vertices_after == mesh.n_vertices
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    assert report.volume == pytest.approx(volume(mesh), rel=1e-9, abs=1e-12)


def changes(report: RepairReport) -> dict[str, int]:
    """The non-zero change counters of a report."""
    keys = (
        "vertices_welded",
        "unreferenced_vertices_removed",
        "degenerate_faces_removed",
        "degenerate_faces_flipped",
        "duplicate_faces_removed",
        "faces_flipped",
        "parts_reoriented",
        "holes_filled",
        "faces_added",
        "components_removed",
    )
    return {k: getattr(report, k) for k in keys if getattr(report, k)}


def same_faces(a: Mesh, b: Mesh) -> bool:
    """Same oriented triangles by position, in any order and any rotation."""

    def canon(m: Mesh) -> list:
        rows = []
        for t in m.vertices[m.faces].round(12).tolist():
            k = min(range(3), key=lambda i: t[i])
            rows.append(tuple(map(tuple, t[k:] + t[:k])))
        return sorted(rows)

    return canon(a) == canon(b)


def shared_edge(mesh: Mesh) -> tuple[int, int, int, int, int, int]:
    """An edge a->c of face f1 = (a, c, x) whose neighbour is f2 = (c, a, y)."""
    f = mesh.faces
    for i, row in enumerate(f):
        for k in range(3):
            a, c, x = row[k], row[(k + 1) % 3], row[(k + 2) % 3]
            for j, other in enumerate(f):
                for kk in range(3):
                    if other[kk] == c and other[(kk + 1) % 3] == a:
                        return i, j, int(a), int(c), int(x), int(other[(kk + 2) % 3])
    raise AssertionError("no shared edge")


# --------------------------------------------------------------------------
# clean input


@pytest.mark.parametrize("make", [box, icosphere], ids=["box", "icosphere"])
def test_clean_mesh_comes_back_unchanged(make):
    mesh = make()
    out, report = repair_mesh(mesh)
    np.testing.assert_array_equal(out.vertices, mesh.vertices)
    np.testing.assert_array_equal(out.faces, mesh.faces)
    assert not report.changed and changes(report) == {}
    assert report.summary().startswith("already clean")
    assert report.hausdorff == 0.0 and report.hausdorff_relative == 0.0
    assert report.genus == 0
    assert report.components_before == report.components_after == 1
    assert_closed(out, report)


def test_input_is_not_modified():
    mesh = Mesh("soup", box().vertices[box().faces].reshape(-1, 3), np.arange(36).reshape(-1, 3))
    v, f = mesh.vertices.copy(), mesh.faces.copy()
    out, _ = repair_mesh(mesh)
    assert out is not mesh
    np.testing.assert_array_equal(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, f)


def test_name_and_metadata_are_kept():
    mesh = box().replace(name="crate", metadata={"material": "wood"})
    out, report = repair_mesh(mesh.replace(faces=mesh.faces[:, ::-1]))
    assert out.name == "crate" and dict(out.metadata) == {"material": "wood"}
    assert report.name == "crate"


# --------------------------------------------------------------------------
# one defect each


def test_triangle_soup_is_welded_to_eight_vertices():
    b = box()
    soup = Mesh("soup", b.vertices[b.faces].reshape(-1, 3), np.arange(36).reshape(-1, 3))
    out, report = repair_mesh(soup)
    assert (out.n_vertices, out.n_faces) == (8, 12)
    assert changes(report) == {"vertices_welded": 28}
    assert report.vertices_before == 36 and report.components_before == 1
    assert report.volume == pytest.approx(1.0, rel=1e-12)
    assert report.genus == 0 and report.hausdorff == 0.0
    assert same_faces(out, b)
    assert_closed(out, report)


def test_removed_face_is_filled_back():
    b = box()
    broken = b.replace(faces=b.faces[1:])
    out, report = repair_mesh(broken)
    assert out.n_faces == 12
    assert changes(report) == {"holes_filled": 1, "faces_added": 1}
    assert report.volume == pytest.approx(1.0, rel=1e-12)
    assert report.genus == 0
    # the new face is the missing one: exactly the original box
    assert same_faces(out, b)
    # nothing that was there moved; the filling reaches its inradius (1 - 1/sqrt(2))
    assert report.hausdorff == 0.0
    assert report.fill_distance == pytest.approx(1 - np.sqrt(0.5), rel=1e-6)
    assert report.fill_distance_relative == pytest.approx((1 - np.sqrt(0.5)) / np.sqrt(3))
    assert "fillings reach 0.293" in report.summary()
    assert_closed(out, report)


def test_hexagonal_hole_in_a_sphere_is_filled():
    ico = icosphere(3)
    fan = np.flatnonzero(np.any(ico.faces == 12, axis=1))  # the 5 or 6 faces around vertex 12
    out, report = repair_mesh(ico.replace(faces=np.delete(ico.faces, fan, axis=0)))
    assert report.holes_filled == 1 and report.faces_added == len(fan) - 2
    assert out.n_faces == ico.n_faces - 2
    assert report.unreferenced_vertices_removed == 1  # the centre of the fan
    assert volume(out) == pytest.approx(volume(ico), rel=1e-3)
    assert volume(out) < volume(ico)  # a flat patch cuts a little off
    assert report.genus == 0
    assert_closed(out, report)


def test_two_missing_sides_of_a_cube_are_rebuilt_flat():
    """A skew six-edge hole round a corner: the least-area filling is the two squares."""
    b = box()
    n = trimesh.Trimesh(b.vertices, b.faces, process=False).face_normals
    gone = (n[:, 0] > 0.9) | (n[:, 1] > 0.9)
    out, report = repair_mesh(b.replace(faces=b.faces[~gone]))
    assert report.holes_filled == 1 and report.faces_added == 4
    assert out.n_faces == 12 and report.hausdorff == 0.0
    assert report.volume == pytest.approx(1.0, rel=1e-12)
    assert report.fill_distance == pytest.approx(0.5)
    assert check_mesh(out).findings == ()
    assert_closed(out, report)


def test_very_large_hole_is_closed_by_ear_clipping():
    cyl = trimesh.creation.cylinder(radius=1.0, height=0.5, sections=400)
    top = cyl.face_normals[:, 2] > 0.9
    broken = Mesh("cyl", cyl.vertices, cyl.faces[~top])
    with pytest.raises(RepairError, match="400 boundary edges .*--max-hole-edges 399"):
        repair_mesh(broken, RepairOptions(max_hole_edges=399))
    out, report = repair_mesh(broken)
    assert report.holes_filled == 1 and report.faces_added == 398
    assert report.unreferenced_vertices_removed == int(top.sum() == 400)  # the cap's centre
    assert report.volume == pytest.approx(volume(Mesh("c", cyl.vertices, cyl.faces)), rel=1e-9)
    # the middle of the new lid is nearer the bottom (0.5 below) than the rim (1 away)
    assert report.fill_distance == pytest.approx(0.5, rel=1e-3)
    assert_closed(out, report)


def test_torus_keeps_its_genus():
    t = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    torus = Mesh("torus", t.vertices, t.faces)
    out, report = repair_mesh(torus.replace(faces=torus.faces[:, ::-1]))
    assert report.genus == 1 and report.parts_reoriented == 1
    assert report.volume == pytest.approx(volume(torus), rel=1e-12)
    assert_closed(out, report)


def test_flipped_faces_are_flipped_back():
    ico = icosphere(3)
    rng = np.random.default_rng(7)
    flip = rng.random(ico.n_faces) < 0.3
    f = ico.faces.copy()
    f[flip] = f[flip][:, ::-1]
    out, report = repair_mesh(ico.replace(faces=f))
    assert changes(report) == {"faces_flipped": int(flip.sum())}
    assert report.parts_reoriented == 0
    assert same_faces(out, ico)
    assert report.volume == pytest.approx(volume(ico), rel=1e-12)
    assert_closed(out, report)


def test_majority_inward_is_flipped_to_outward():
    ico = icosphere(2)
    f = ico.faces[:, ::-1].copy()
    f[:10] = ico.faces[:10]  # 10 outward faces in an inward mesh
    out, report = repair_mesh(ico.replace(faces=f))
    assert report.faces_flipped == 10 and report.parts_reoriented == 1
    assert same_faces(out, ico)
    assert_closed(out, report)


def test_inverted_mesh_is_turned_outward():
    b = box()
    out, report = repair_mesh(b.replace(faces=b.faces[:, ::-1]))
    assert changes(report) == {"parts_reoriented": 1}
    assert report.volume == pytest.approx(1.0)
    assert same_faces(out, b)
    assert_closed(out, report)


def test_only_the_inverted_part_is_reoriented():
    b = box()
    v = np.concatenate([b.vertices, b.vertices + [3.0, 0, 0]])
    f = np.concatenate([b.faces, b.faces[:, ::-1] + 8])
    out, report = repair_mesh(Mesh("two", v, f))
    assert changes(report) == {"parts_reoriented": 1}
    assert report.components_before == report.components_after == 2
    assert report.volume == pytest.approx(2.0)
    assert report.genus == 0  # two spheres
    assert "OB012" in report.remaining  # two parts is info, not an error
    assert_closed(out, report)


def test_room_stays_inward():
    b = box()
    room = b.replace(faces=b.faces[:, ::-1])
    out, report = repair_mesh(room, RepairOptions(mesh_class="room"))
    np.testing.assert_array_equal(out.faces, room.faces)
    assert not report.changed
    assert report.volume == pytest.approx(-1.0)
    assert report.genus == 0
    assert_closed(out, report, "room")


def test_outward_room_is_turned_inward_and_its_hole_filled():
    b = box()
    out, report = repair_mesh(b.replace(faces=b.faces[2:]), RepairOptions(mesh_class="room"))
    assert changes(report) == {"holes_filled": 1, "faces_added": 2, "parts_reoriented": 1}
    assert report.volume == pytest.approx(-1.0)
    assert_closed(out, report, "room")


def test_duplicate_faces_are_removed():
    b = box()
    out, report = repair_mesh(b.replace(faces=np.concatenate([b.faces, b.faces[[0, 0, 5]]])))
    assert changes(report) == {"duplicate_faces_removed": 3}
    np.testing.assert_array_equal(out.faces, b.faces)
    assert_closed(out, report)


def test_internal_wall_between_two_solids_is_removed():
    """Two tetrahedra sharing a face: the pair of opposite copies cancels."""
    m = load("d_trimesh_joined_tetrahedra/joined_tetrahedra.obj")
    before = check_mesh(m)
    assert {f.code for f in before.findings} >= {"OB002"}
    out, report = repair_mesh(m)
    assert (out.n_vertices, out.n_faces) == (5, 6)  # a triangular bipyramid
    assert report.duplicate_faces_removed == 2
    assert report.volume == pytest.approx(before.stats["volume"], rel=1e-9)
    assert report.genus == 0 and report.hausdorff == 0.0
    assert any("opposite faces" in msg for msg in report.messages)
    assert_closed(out, report)


def test_degenerate_faces_with_a_repeated_index_are_removed():
    b = box()
    f = np.concatenate([b.faces, [[0, 0, 1], [2, 3, 3], [4, 4, 4]]])
    out, report = repair_mesh(b.replace(faces=f))
    assert changes(report) == {"degenerate_faces_removed": 3}
    np.testing.assert_array_equal(out.faces, b.faces)
    assert_closed(out, report)


def test_cap_face_is_flipped_away_keeping_the_surface():
    """A T-junction closed by a zero-area cap: the edge flip removes the sliver exactly."""
    b = box()
    f1, _, a, c, x, _ = shared_edge(b)
    mid = (b.vertices[a] + b.vertices[c]) / 2
    v = np.concatenate([b.vertices, [mid]])
    m = 8
    faces = np.concatenate([np.delete(b.faces, f1, axis=0), [[a, m, x], [m, c, x], [a, c, m]]])
    broken = Mesh("t", v, faces)
    assert {f.code: f.count for f in check_mesh(broken).findings} == {"OB006": 1}
    out, report = repair_mesh(broken)
    assert changes(report) == {"degenerate_faces_flipped": 1}
    assert out.n_faces == 14 and out.n_vertices == 9
    assert check_mesh(out).findings == ()  # not even the OB006 warning is left
    assert report.volume == pytest.approx(1.0, rel=1e-12)
    assert report.hausdorff_relative < 1e-12
    assert_closed(out, report)


def test_needle_face_is_collapsed():
    """A vertex just outside the weld grid cell of its neighbour: a needle, collapsed."""
    b = box()
    f1, _, a, c, x, _ = shared_edge(b)
    direction = b.vertices[c] - b.vertices[a]
    for t in np.linspace(1e-9, 1.5e-6, 400):  # a point weld() keeps apart from a
        p = b.vertices[a] + t * direction
        if len(weld(np.concatenate([b.vertices, [p]]), b.faces).vertices) == 9:
            break
    else:
        raise AssertionError("the setup needs a point that weld() keeps apart from vertex a")
    v = np.concatenate([b.vertices, [p]])
    faces = np.concatenate([np.delete(b.faces, f1, axis=0), [[a, 8, x], [8, c, x], [a, c, 8]]])
    out, report = repair_mesh(Mesh("needle", v, faces))
    assert (out.n_vertices, out.n_faces) == (8, 12)
    assert changes(report) == {"degenerate_faces_removed": 2, "unreferenced_vertices_removed": 1}
    assert report.volume == pytest.approx(1.0, rel=1e-9)
    assert report.hausdorff_relative < 1e-5
    assert_closed(out, report)


def test_unreferenced_vertices_are_dropped():
    b = box()
    v = np.concatenate([[[9.0, 9, 9]], b.vertices, [[5.0, 5, 5]]])
    out, report = repair_mesh(Mesh("u", v, b.faces + 1))
    assert changes(report) == {"unreferenced_vertices_removed": 2}
    np.testing.assert_array_equal(out.vertices, b.vertices)
    np.testing.assert_array_equal(out.faces, b.faces)


def test_part_without_area_is_removed_and_reported():
    b = box()
    v = np.concatenate([b.vertices, [[5.0, 0, 0], [6.0, 0, 0], [7.0, 0, 0]]])
    f = np.concatenate([b.faces, [[8, 9, 10]]])  # a flat sliver far away
    out, report = repair_mesh(Mesh("s", v, f))
    assert report.components_before == 2 and report.components_after == 1
    assert report.components_removed == 1 and report.degenerate_faces_removed == 1
    assert any("no area" in msg for msg in report.messages)
    np.testing.assert_array_equal(out.faces, b.faces)
    assert_closed(out, report)


def test_several_defects_at_once():
    """Soup + flipped faces + duplicate + inverted + a hole: all repaired together."""
    b = box()
    soup = b.vertices[b.faces].reshape(-1, 3)
    f = np.arange(36).reshape(-1, 3)[:, ::-1].copy()  # inverted
    f[3] = f[3][::-1]  # one face the other way
    f = np.concatenate([f[1:], f[[4]]])  # face 0 missing, face 4 twice
    out, report = repair_mesh(Mesh("mess", soup, f))
    assert (out.n_vertices, out.n_faces) == (8, 12)
    assert report.vertices_welded == 28
    assert report.duplicate_faces_removed == 1
    assert report.faces_flipped == 1 and report.parts_reoriented == 1
    assert report.holes_filled == 1 and report.faces_added == 1
    assert same_faces(out, b)
    assert report.volume == pytest.approx(1.0)
    assert_closed(out, report)


# --------------------------------------------------------------------------
# refusals


def test_weld_that_moves_the_surface_too_far_is_refused():
    ico = icosphere(4)
    with pytest.raises(
        RepairError,
        match=r"moves? the surface by .*--max-deviation 0\.01.*"
        r"--weld-tolerance",
    ):
        repair_mesh(ico, RepairOptions(weld_tolerance=0.05))
    # a coarser weld that moves it less than the limit is accepted, and says so
    out, report = repair_mesh(ico, RepairOptions(weld_tolerance=0.02))
    assert report.vertices_welded == 240 and report.degenerate_faces_removed == 480
    assert 0 < report.hausdorff_relative < 0.01
    assert_closed(out, report)


def test_tiny_max_deviation_refuses_a_small_move():
    with pytest.raises(RepairError, match="max-deviation 0.0001"):
        repair_mesh(icosphere(4), RepairOptions(weld_tolerance=0.02, max_deviation=1e-4))


def test_whole_side_of_an_elongated_box_is_filled_and_its_reach_reported():
    e = trimesh.creation.box(extents=(1, 1, 10))
    end_cap = e.face_normals[:, 2] > 0.9
    out, report = repair_mesh(Mesh("long", e.vertices, e.faces[~end_cap]))
    assert report.holes_filled == 1 and report.faces_added == 2
    assert report.hausdorff == 0.0
    assert report.fill_distance == pytest.approx(0.5)  # centre of the 1x1 cap to its rim
    assert report.fill_distance_relative == pytest.approx(0.5 / np.linalg.norm([1, 1, 10]))
    assert report.volume == pytest.approx(10.0)
    assert_closed(out, report)


def test_hole_larger_than_max_hole_edges_is_refused():
    ico = icosphere(3)
    centre = ico.vertices[ico.faces].mean(axis=1)
    cap = centre[:, 2] > 0.7
    broken = ico.replace(faces=ico.faces[~cap])
    with pytest.raises(
        RepairError,
        match=r"(\d+) boundary edges remain open in 1 hole; the "
        r"largest has \1 edges \(--max-hole-edges 10\)",
    ):
        repair_mesh(broken, RepairOptions(max_hole_edges=10))
    out, report = repair_mesh(broken)
    assert report.holes_filled == 1 and report.hausdorff == 0.0
    assert 0.05 < report.fill_distance_relative < 0.3
    assert_closed(out, report)


def test_fill_holes_off_is_refused_for_an_object():
    b = box()
    with pytest.raises(RepairError, match="hole filling is off"):
        repair_mesh(b.replace(faces=b.faces[1:]), RepairOptions(fill_holes=False))


def test_open_mesh_keeps_its_border():
    b = box()
    opened = b.replace(faces=b.faces[2:])
    out, report = repair_mesh(opened, RepairOptions(mesh_class="open"))
    np.testing.assert_array_equal(out.faces, opened.faces)
    assert not report.changed and report.manifold_accepted is None and report.genus is None
    assert [f.code for f in check_mesh(out, CheckOptions(mesh_class="open")).findings] == []


def test_open_mesh_winding_is_made_consistent():
    b = box()
    f = b.faces[2:].copy()
    f[0] = f[0][::-1]
    out, report = repair_mesh(b.replace(faces=f), RepairOptions(mesh_class="open"))
    assert changes(report) == {"faces_flipped": 1}
    np.testing.assert_array_equal(np.sort(out.faces, axis=1), np.sort(f, axis=1))
    assert check_mesh(out, CheckOptions(mesh_class="open")).findings == ()


def test_flat_sheet_is_refused():
    """Two triangles of a square: closing the border makes a part without volume."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    sheet = Mesh("sheet", v, np.array([[0, 1, 2], [0, 2, 3]]))
    with pytest.raises(RepairError, match="enclose no volume"):
        repair_mesh(sheet)


@pytest.mark.parametrize("bad", ["nan", "inf", "index"])
def test_broken_data_raises_input_error(bad):
    b = box()
    v, f = b.vertices.copy(), b.faces.copy()
    if bad == "index":
        f[3, 1] = 8
    else:
        v[2, 1] = np.nan if bad == "nan" else np.inf
    with pytest.raises(InputError, match="non-finite|index past"):
        repair_mesh(Mesh("bad", v, f))


def test_unknown_mesh_class_is_refused():
    with pytest.raises(RepairError, match="unknown mesh class"):
        repair_mesh(box(), RepairOptions(mesh_class="tent"))


def test_empty_mesh_comes_back_as_is():
    empty = Mesh("empty", np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    out, report = repair_mesh(empty)
    assert out is empty and report.faces_after == 0 and not report.changed


def test_all_degenerate_mesh_is_refused():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    with pytest.raises(RepairError, match="nothing is left"):
        repair_mesh(Mesh("line", v, np.array([[0, 1, 2], [0, 0, 1]])))


# --------------------------------------------------------------------------
# real assets


def test_sphere_with_hole_asset_is_closed():
    m = load("d_assimp_sphere_with_hole/sphereWithHole.stl")
    assert {"OB001", "OB003"} <= {f.code for f in check_mesh(m).findings}
    # three missing triangles that touch at two vertices (bow-ties): three holes
    out, report = repair_mesh(m)
    assert report.holes_filled == 3 and report.faces_added == 3
    assert out.n_faces == 288 and out.n_vertices == 146
    assert report.vertices_welded == 855 - 146
    assert report.genus == 0 and report.components_after == 1
    assert report.hausdorff == 0.0
    assert 0.01 < report.fill_distance_relative < 0.03  # a coarse sphere: big triangles
    assert report.volume > 0
    assert_closed(out, report)


def test_soup_asset_is_refused_not_garbage():
    """100 disjoint random triangles have no inside: refused, naming why."""
    m = load("d_trimesh_soup/soup.stl")
    with pytest.raises(RepairError, match=r"300 boundary edges .*100 holes.*single triangle"):
        repair_mesh(m)
    # as an open surface it is fine and keeps every one of its 100 parts
    out, report = repair_mesh(m, RepairOptions(mesh_class="open"))
    assert report.components_before == report.components_after == 100
    assert out.n_faces == 100 and report.manifold_accepted is None
    assert connected_components(out.faces, out.n_vertices)[0] == 100


def test_spot_asset_keeps_its_faces():
    m = load("c_spot_cow/spot.obj")
    out, report = repair_mesh(m)
    assert out.n_faces == m.n_faces == 5856
    assert changes(report) == {"vertices_welded": 295}  # UV seams only
    assert report.hausdorff == 0.0 and report.genus == 0
    welded = weld(m.vertices, m.faces)
    np.testing.assert_array_equal(out.vertices, welded.vertices)
    np.testing.assert_array_equal(out.faces, welded.faces)
    assert report.volume == pytest.approx(volume(m), rel=1e-12)
    assert_closed(out, report)


# --------------------------------------------------------------------------
# determinism, report, options, deviation


def test_repair_is_deterministic():
    m = load("d_assimp_sphere_with_hole/sphereWithHole.stl")
    a, ra = repair_mesh(m)
    b, rb = repair_mesh(m)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    assert ra == rb


def test_report_to_dict_is_json():
    b = box()
    _, report = repair_mesh(b.replace(faces=b.faces[:, ::-1]))
    d = json.loads(json.dumps(report.to_dict()))
    assert d["parts_reoriented"] == 1 and d["changed"] is True
    assert d["summary"] == report.summary() and "reoriented 1 part" in d["summary"]
    assert d["manifold_accepted"] is True and d["remaining"] == []


def test_options_are_documented_and_configurable():
    infos = list(describe(RepairOptions))
    assert [i.key for i in infos] == [
        "weld-tolerance",
        "fill-holes",
        "max-hole-edges",
        "max-deviation",
        "mesh-class",
    ]
    assert all(i.help for i in infos)
    assert {i.key: i.unit for i in infos if i.unit} == {
        "weld-tolerance": "bbox diagonal",
        "max-hole-edges": "edges",
        "max-deviation": "bbox diagonal",
    }
    opts = from_mapping(RepairOptions, {"max-hole-edges": 12, "mesh_class": "room"}, "test")
    assert opts.max_hole_edges == 12 and opts.mesh_class == "room"


def test_surface_deviation_is_symmetric_and_exact_for_shared_faces():
    b = box()
    assert surface_deviation(b.vertices, b.faces, b.vertices, b.faces[:, ::-1], step=0.01) == (
        0.0,
        0.0,
    )
    moved = b.vertices + [0, 0, 0.25]
    d1 = surface_deviation(b.vertices, b.faces, moved, b.faces, step=0.01)
    d2 = surface_deviation(moved, b.faces, b.vertices, b.faces, step=0.01)
    assert d1[0] == d2[0] == pytest.approx(0.25) and d1[1] == d2[1] == 0.0
    # a face marked new is measured on its own, and still counts as a target
    new = np.zeros(12, bool)
    new[0] = True
    moved, added = surface_deviation(
        b.vertices, b.faces[1:], b.vertices, b.faces, step=0.01, new_b=new
    )
    assert moved == 0.0 and added == pytest.approx(1 - np.sqrt(0.5), rel=1e-6)


@settings(max_examples=15, deadline=None)
@given(
    degrees=st.tuples(*[st.integers(-180, 180)] * 3),
    offset=st.tuples(*[st.integers(-(10**6), 10**6)] * 3),
    scale=st.sampled_from([1e-2, 0.3, 1.0, 7.0, 1e2]),
)
def test_repaired_soup_keeps_volume_under_any_placement(degrees, offset, scale):
    b = box((1.0, 2.0, 3.0))
    rot = trimesh.transformations.euler_matrix(*np.radians(degrees))[:3, :3]
    offset = np.asarray(offset) / 1e3
    v = (b.vertices @ rot.T) * scale + np.asarray(offset)
    soup = v[b.faces].reshape(-1, 3)
    f = np.arange(36).reshape(-1, 3)[:, ::-1]  # inverted too
    out, report = repair_mesh(Mesh("p", soup, f))
    assert (out.n_vertices, out.n_faces) == (8, 12)
    assert report.parts_reoriented == 1 and report.genus == 0
    assert report.volume == pytest.approx(6.0 * scale**3, rel=1e-6)
    assert_closed(out, report)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 60),
    edges=st.lists(st.tuples(*[st.integers(0, 59)] * 3), max_size=80),
)
def test_small_meshes_components_agree_with_scipy(n, edges):
    """Below _SMALL_GRAPH_FACES faces the components are found by hooking roots with
    NumPy instead of scipy's graph search: the same count and the same labels (numbered
    in order of first face) on any faces, repeated, degenerate or scattered."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    from outlinebake.core import mesh as core_mesh

    f = np.array([(a % n, b % n, c % n) for a, b, c in edges], np.int64).reshape(-1, 3)
    assert len(f) < core_mesh._SMALL_GRAPH_FACES
    count, labels = connected_components(f, n)
    if not len(f):
        assert count == 0 and len(labels) == 0
        return
    rows, cols = np.r_[f[:, 0], f[:, 1]], np.r_[f[:, 1], f[:, 2]]
    g = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsr()
    ref = cc(g, directed=False)[1][f[:, 0]]
    # the same partition of the faces, numbered by first appearance
    _, first, inv = np.unique(ref, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first, kind="stable"), kind="stable")
    assert count == len(first)
    np.testing.assert_array_equal(labels, rank[inv.reshape(-1)])
