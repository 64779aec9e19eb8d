"""The real assets beside the project: each broken one flagged with its code, each closed
one clean."""

from __future__ import annotations

import pytest
from conftest import asset

from outlinebake.batch import check_file, discover
from outlinebake.config import Config
from outlinebake.core.check import Severity

#: (asset, codes that must be reported at error level) -- from ../shared/assets/SOURCES.md
BROKEN = [
    ("d_trimesh_soup/soup.stl", {"OB001"}),
    ("d_trimesh_joined_tetrahedra/joined_tetrahedra.obj", {"OB002"}),
    ("d_assimp_sphere_with_hole/sphereWithHole.stl", {"OB001"}),
    ("b_trimesh_3storybuilding_noindices/no_indices_3storybuilding.glb", {"OB002"}),
    ("a_cornell_box_tinyobj/cornell_box.obj", {"OB001", "OB002"}),
    ("e_usdwg_roughness_test_usdz/RoughnessTest.usdz", {"OB001"}),
    ("e_usdwg_teapot_component/Teapot.usd", {"OB001"}),
]

CLOSED = [
    "c_khronos_box/Box.gltf",
    "c_khronos_duck/Duck.gltf",
    "c_spot_cow/spot.obj",
    "d_assimp_box_bad_normals/BoxBadNormals.glb",
    "a_recast_nav_test/nav_test.obj",
    "e_openusd_lefthanded_mesh/lefthandedMesh.usda",
    "e_usdwg_chess_knight_usdc/Knight_geom.usd",
    "e_usdwg_teapot_component/geo/FancyTeapot.usd",
]


def _errors(report) -> set[str]:
    return {f.code for f in report.findings if f.severity is Severity.ERROR}


@pytest.mark.parametrize("rel,expected", BROKEN, ids=[b[0].split("/")[0] for b in BROKEN])
def test_broken_assets_are_flagged(rel, expected):
    report = check_file(asset(rel), Config())
    assert report.error is None
    assert expected <= _errors(report)


@pytest.mark.parametrize("rel", CLOSED, ids=[c.split("/")[0] for c in CLOSED])
def test_closed_assets_are_clean(rel):
    report = check_file(asset(rel), Config())
    assert report.error is None
    assert _errors(report) == set(), [f.message for f in report.findings]


def test_left_handed_mesh_is_clean_only_because_orientation_is_honoured():
    from outlinebake.io import read_scene

    scene = read_scene(asset("e_openusd_lefthanded_mesh/lefthandedMesh.usda"))
    assert scene.meshes[0].metadata["orientation"] == "leftHanded"


def test_sponza_matches_the_published_closedness():
    """SOURCES.md: 26 of the 381 Sponza pieces are watertight after merging by position."""
    folder = asset("a_sponza_crytek_split/models")
    files, problems = discover([folder])
    assert not problems and len(files) == 381
    clean = 0
    for f in files:
        report = check_file(f, Config())
        assert report.error is None, report.error
        codes = _errors(report)
        clean += not ({"OB001", "OB002"} & codes)
    assert clean == 26


def test_virtual_city_reads_and_flags_open_parts():
    report = check_file(asset("b_virtualcity/VC.gltf"), Config())
    assert report.error is None
    assert len(report.meshes) == 167
    closed = sum(not ({"OB001", "OB002"} & _errors(m)) for m in report.meshes)
    assert closed >= 17


def test_asset_folder_discovery_finds_every_format():
    files, _ = discover([asset(".")])  # the whole folder; skipped like every asset test
    suffixes = {f.suffix.lower() for f in files}
    assert {".obj", ".stl", ".glb", ".gltf", ".usd", ".usda", ".usdz"} <= suffixes
