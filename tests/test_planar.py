"""Coplanar faces of an outline merged (core/planar.py): the same surface, fewer faces.

The checks that gate the merge are tested against surfaces that are not the same
(a vertex moved out of its plane, a fold inside a plane, a hole), and the bake's
merged outlines against the source by the sampling test of test_ladder (winding
numbers and distances in plain NumPy, independent of the proof).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_ladder import assert_encloses, point_triangle_distance

from outlinebake.core.mesh import Mesh, Node, Scene, signed_volumes, surface_area
from outlinebake.core.outline import OutlineOptions
from outlinebake.core.planar import (
    TOLERANCE,
    _same_winding_near,
    merge_coplanar,
    surface_deviation,
)
from outlinebake.core.scene_outline import SceneOutlineOptions, outline_scene


def grid_box(n: int = 6, size=(1.0, 1.0, 1.0), centre=(0.0, 0.0, 0.0)) -> Mesh:
    """An axis-aligned box whose every face is an n x n grid of quads (outward)."""
    import trimesh

    box = trimesh.creation.box(extents=size)
    for _ in range(int(np.log2(n))):
        box = box.subdivide()
    v = np.asarray(box.vertices, np.float64) + np.asarray(centre, np.float64)
    return Mesh("grid_box", v, np.asarray(box.faces, np.int64))


def one_volume(m: Mesh) -> float:
    return float(signed_volumes(m.vertices, m.faces, np.zeros(m.n_faces, np.int64), 1)[0])


def test_a_tessellated_box_becomes_its_planes_with_the_same_solid():
    box = grid_box(8)
    merged, tol = merge_coplanar(box)
    assert box.n_faces == 768 and merged.n_faces < 40
    assert abs(one_volume(merged) - one_volume(box)) < 1e-12
    assert abs(surface_area(merged.vertices, merged.faces) - 6.0) < 1e-9
    # every point of either surface lies on the other (dense samples, not only vertices)
    rng = np.random.default_rng(0)
    for a, b in ((box, merged), (merged, box)):
        w = rng.dirichlet(np.ones(3), size=len(a.faces))
        pts = np.einsum("ij,ijk->ik", w, a.vertices[a.faces])
        assert point_triangle_distance(pts, b.vertices, b.faces).max() < 1e-9
    assert 0 <= tol <= TOLERANCE * np.sqrt(3)


@pytest.mark.parametrize("scale, offset", [(1e-6, 0.0), (1.0, 0.0), (1e4, 3e5)])
def test_the_merge_is_the_same_at_every_scale(scale, offset):
    ref, _ = merge_coplanar(grid_box(4))
    box = grid_box(4)
    moved = Mesh("b", box.vertices * scale + offset, box.faces)
    merged, deviation = merge_coplanar(moved)
    assert merged.n_faces == ref.n_faces
    assert deviation <= 1e-12 * scale  # rounding, at the mesh's own scale
    assert abs(one_volume(merged) - scale**3) <= 1e-9 * scale**3


def test_an_inward_room_stays_inward():
    box = grid_box(4)
    room = Mesh("room", box.vertices, box.faces[:, ::-1])
    merged, _ = merge_coplanar(room)
    assert merged.n_faces < room.n_faces
    assert one_volume(merged) == pytest.approx(-1.0, abs=1e-12)


def test_a_surface_without_coplanar_faces_is_left_alone():
    import trimesh

    s = trimesh.creation.icosphere(3)
    assert merge_coplanar(Mesh("s", s.vertices, s.faces)) is None


def test_an_open_mesh_is_left_alone():
    box = grid_box(4)
    assert merge_coplanar(Mesh("open", box.vertices, box.faces[:-2])) is None


def test_parts_merge_on_their_own_and_keep_their_order():
    a, b = grid_box(4), grid_box(4, centre=(3.0, 0.0, 0.0))
    v = np.concatenate([a.vertices, b.vertices])
    both = Mesh("two", v, np.concatenate([a.faces, b.faces + len(a.vertices)]))
    merged, _ = merge_coplanar(both)
    ma, _ = merge_coplanar(a)
    assert merged.n_faces == 2 * ma.n_faces
    first = merged.vertices[merged.faces[: ma.n_faces]]
    assert first[..., 0].max() <= 0.5 + 1e-12  # the first part is still the first box


def test_the_checks_refuse_a_surface_that_is_not_the_same():
    box = grid_box(4)
    merged, _ = merge_coplanar(box)
    v, f = merged.vertices, merged.faces
    tol = TOLERANCE * np.sqrt(3)

    def same_surface(*args):
        return surface_deviation(*args) is not None

    assert same_surface(box.vertices, box.faces, v, f, tol)
    # a vertex moved off its plane by ten times the tolerance
    bumped = v.copy()
    bumped[0] += 10 * tol * np.sign(bumped[0])
    assert not same_surface(box.vertices, box.faces, bumped, f, tol)
    # two faces gone: open
    assert not same_surface(box.vertices, box.faces, v, f[:-2], tol)
    # with a flap folded onto a face (a double face: the same volume, more area)
    folded_v = np.concatenate([v, v[f[0]]])
    n = len(v)
    flap = np.array([[n, n + 1, n + 2], [n, n + 2, n + 1]])  # a zero-volume double face
    assert not same_surface(box.vertices, box.faces, folded_v, np.concatenate([f, flap]), tol)


def test_bake_merges_and_the_outline_still_encloses_with_its_reported_clearance():
    box = grid_box(8)
    scene = Scene((box,), (Node("/box", np.eye(4), 0),), source="test")
    on = outline_scene(scene, SceneOutlineOptions(outline=OutlineOptions(extent=0.1)))
    off = outline_scene(
        scene, SceneOutlineOptions(outline=OutlineOptions(extent=0.1, merge_coplanar=False))
    )
    m_on, m_off = on.meshes[0], off.meshes[0]
    assert m_on.outline.n_faces < m_off.outline.n_faces
    assert m_on.report.faces_out == m_on.outline.n_faces
    assert m_on.report.merged_faces == m_off.outline.n_faces - m_on.outline.n_faces
    assert m_on.report.to_dict()["merged_faces"] == m_on.report.merged_faces
    assert m_off.report.merged_faces == 0
    assert m_on.report.proven
    # the same clearance, and it holds for the merged surface (sampled, plain NumPy)
    assert m_on.report.min_clearance == m_off.report.min_clearance
    assert 0 <= m_on.report.merge_deviation < 1e-12
    extent = m_on.report.extent
    tol = OutlineOptions().clearance_tolerance
    assert_encloses(m_on.outline, box, clearance=(m_on.report.min_clearance - tol) * extent)
    assert one_volume(m_on.outline) == pytest.approx(one_volume(m_off.outline), rel=1e-12)


def test_the_solid_is_compared_next_to_every_face():
    box = grid_box(4)
    merged, _ = merge_coplanar(box)
    v, f = merged.vertices, merged.faces
    assert _same_winding_near(box.vertices, box.faces, v, f)
    # a coincident pair of faces facing apart (slabs hold such where they touch
    # themselves) winds 0 on both sides: the same solid
    n = len(v)
    pair_v = np.concatenate([v, v[f[0]]])
    pair = np.array([[n, n + 1, n + 2], [n, n + 2, n + 1]])
    assert _same_winding_near(box.vertices, box.faces, pair_v, np.concatenate([f, pair]))
    # the same box moved by a tenth of its size: not the same solid
    assert not _same_winding_near(box.vertices, box.faces, v + 0.1, f)
    # turned inside out
    assert not _same_winding_near(box.vertices, box.faces, v, f[:, ::-1])
