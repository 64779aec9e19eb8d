"""The output formats of ``outlinebake check``: text, JSON, SARIF, JUnit, GitHub."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from importlib.resources import files
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import trimesh

from outlinebake._version import __version__
from outlinebake.cli import report_formats as rf
from outlinebake.cli.report_formats import (
    FORMATS,
    render,
    render_github,
    render_json,
    render_junit,
    render_sarif,
    render_text,
    reports_from_json,
)
from outlinebake.core.check import (
    RULES,
    FileReport,
    Finding,
    Location,
    MeshReport,
    Severity,
    check_mesh,
)
from outlinebake.core.mesh import Mesh

DATA = Path(__file__).parent / "data"


# ----------------------------------------------------------------------------- fixtures


def _finding(
    code: str,
    severity: Severity | None = None,
    message: str = "something is off",
    count: int = 1,
    locations: tuple[Location, ...] = (),
) -> Finding:
    return Finding(code, severity or RULES[code].severity, message, count, locations)


@pytest.fixture
def root(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture
def reports(root: Path) -> list[FileReport]:
    """A mix: a hole found by check_mesh, hand-made findings, a clean file, an unreadable one."""
    box = trimesh.creation.box()
    holed = Mesh("Crate", np.asarray(box.vertices), np.asarray(box.faces)[1:])
    crate = check_mesh(holed, node="/Root/Crate")
    assert [f.code for f in crate.findings] == ["OB001"]

    props = MeshReport(
        "Lamp, tall: 100%",
        ("/Root/Lamp", "/Root/Hall/Lamp"),
        "object",
        120,
        200,
        (
            _finding(
                "OB006",
                message="2 faces with zero area\nor a repeated vertex",
                count=2,
                locations=(Location((1.0, 2.0, 0.5), face=7), Location((0.0, 0.0, 0.0), face=9)),
            ),
            _finding("OB010", Severity.OFF, "switched off"),
            _finding(
                "OB012",
                message="3 separate parts",
                count=3,
                locations=(Location((1.0, 2.0, 0.5), vertex=12),),
            ),
        ),
    )
    room = MeshReport(
        "Hall",
        ("/Root/Hall",),
        "room",
        8,
        12,
        (
            _finding(
                "OB005",
                message="1 closed part faces outward",
                locations=(Location((-1.25, 0.0, 3.0)),),
            ),
        ),
    )
    clean = MeshReport("Chair", (), "object", 8, 12, ())
    return [
        FileReport(str(root / "assets" / "crate.glb"), (crate,)),
        FileReport(str(root / "assets" / "hall.usda"), (props, room)),
        FileReport(str(root / "assets" / "chair.obj"), (clean,)),
        FileReport(
            str(root / "assets" / "broken.obj"), (), "truncated file: expected 12 faces, got 3"
        ),
    ]


def _json_schema() -> dict:
    text = files("outlinebake").joinpath("schemas/check-report.schema.json").read_text("utf-8")
    return json.loads(text)


def _sarif_schema() -> dict:
    return json.loads((DATA / "sarif-schema-2.1.0.json").read_text("utf-8"))


# ----------------------------------------------------------------------------- all formats


@pytest.mark.parametrize("fmt", FORMATS)
def test_render_is_deterministic(fmt, reports, root):
    a = render(fmt, reports, root=root)
    b = render(fmt, list(reports), root=root)
    assert a == b
    assert a.endswith("\n")


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_shows_unreadable_files(fmt, root):
    reports = [FileReport(str(root / "bad.glb"), (), "not a glTF file (magic b'PK')")]
    out = render(fmt, reports, root=root)
    assert "bad.glb" in out
    assert "not a glTF file" in out


@pytest.mark.parametrize("fmt", FORMATS)
def test_off_findings_never_appear(fmt, reports, root):
    assert "OB010" not in render(fmt, reports, root=root).replace('"id": "OB010"', "")


def test_render_dispatches_and_rejects_unknown_format(reports, root):
    assert render("text", reports, root=root) == render_text(reports, root=root)
    assert render("json", reports, root=root) == render_json(reports, root=root)
    assert render("sarif", reports, root=root) == render_sarif(reports, root=root)
    assert render("junit", reports, root=root, fail_on=Severity.INFO) == render_junit(
        reports, root=root, fail_on=Severity.INFO
    )
    assert render("github", reports, root=root) == render_github(reports, root=root)
    with pytest.raises(ValueError, match="unknown output format 'xml'"):
        render("xml", reports, root=root)


def test_paths_relative_to_root_with_posix_separators(reports, root, tmp_path_factory):
    out = render_json(reports, root=root)
    paths = [f["path"] for f in json.loads(out)["files"]]
    assert paths == [
        "assets/crate.glb",
        "assets/hall.usda",
        "assets/chair.obj",
        "assets/broken.obj",
    ]
    other = tmp_path_factory.mktemp("elsewhere")
    outside = json.loads(render_json(reports, root=other))["files"][0]["path"]
    assert Path(outside).is_absolute() and "\\" not in outside


def test_default_root_is_cwd(reports, root, monkeypatch):
    monkeypatch.chdir(root)
    assert "assets/crate.glb" in render_text(reports)
    rel = [FileReport("assets/crate.glb", reports[0].meshes)]
    assert "assets/crate.glb" in render_text(rel)


# ----------------------------------------------------------------------------- text


def test_text_lists_findings_and_summary(reports, root):
    out = render_text(reports, root=root)
    lines = out.splitlines()
    assert "assets/crate.glb  mesh 'Crate' (/Root/Crate)" in lines
    assert any(
        line.startswith("  error   OB001 open-boundary-edge: 3 open boundary edges")
        and "at vertex 0 (-0.50, -0.50, -0.50)" in line
        for line in lines
    )
    # the message's line break is flattened: one finding, one line
    assert any(
        "warning OB006 degenerate-face: 2 faces with zero area or a repeated vertex "
        "at face 7 (1.00, 2.00, 0.50)" in line
        for line in lines
    )
    assert any(
        "info    OB012 disconnected-components" in line
        and "at vertex 12 (1.00, 2.00, 0.50)" in line
        for line in lines
    )
    assert any(
        "OB005 wrong-orientation" in line and "at (-1.25, 0.00, 3.00)" in line for line in lines
    )
    assert "assets/chair.obj  ok (1 mesh)" in lines
    assert "assets/broken.obj: error: truncated file: expected 12 faces, got 3" in lines
    assert lines[-1] == ("4 files, 4 meshes: 2 errors, 1 warning, 1 info; 1 file could not be read")
    assert "\x1b[" not in out


def test_text_colour_only_when_asked(reports, root):
    plain = render_text(reports, root=root)
    coloured = render_text(reports, root=root, color=True)
    assert "\x1b[" in coloured and "\x1b[" not in plain
    import re

    assert re.sub(r"\x1b\[[0-9;]*m", "", coloured) == plain


def test_text_clean_run(root):
    out = render_text(
        [FileReport(str(root / "a.glb"), (MeshReport("A", (), "object", 8, 12, ()),))], root=root
    )
    assert out == "a.glb  ok (1 mesh)\n1 file, 1 mesh: 0 errors, 0 warnings, 0 info\n"


# ----------------------------------------------------------------------------- json


def test_json_validates_against_schema(reports, root):
    schema = _json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    doc = json.loads(render_json(reports, root=root))
    jsonschema.Draft202012Validator(schema).validate(doc)


def test_json_structure(reports, root):
    doc = json.loads(render_json(reports, root=root))
    assert list(doc) == ["version", "tool", "files", "summary"]
    assert doc["version"] == rf.JSON_SCHEMA_VERSION == 1
    assert doc["tool"] == {"name": "outlinebake", "version": __version__}
    crate, hall, chair, broken = doc["files"]
    assert crate["error"] is None and broken["error"].startswith("truncated file")
    assert broken["meshes"] == []
    mesh = crate["meshes"][0]
    assert list(mesh) == ["name", "nodes", "class", "vertices", "faces", "findings"]
    assert (mesh["name"], mesh["nodes"], mesh["class"], mesh["vertices"], mesh["faces"]) == (
        "Crate",
        ["/Root/Crate"],
        "object",
        8,
        11,
    )
    f = mesh["findings"][0]
    assert list(f) == ["code", "rule", "severity", "message", "count", "locations"]
    assert (f["code"], f["rule"], f["severity"], f["count"]) == (
        "OB001",
        "open-boundary-edge",
        "error",
        3,
    )
    assert f["locations"][0] == {"vertex": 0, "position": [-0.5, -0.5, -0.5]}
    lamp = hall["meshes"][0]
    assert [x["code"] for x in lamp["findings"]] == ["OB006", "OB012"]  # OB010 is off
    assert lamp["findings"][0]["locations"][0] == {"face": 7, "position": [1.0, 2.0, 0.5]}
    assert hall["meshes"][1]["findings"][0]["locations"] == [{"position": [-1.25, 0.0, 3.0]}]
    assert chair["meshes"][0]["findings"] == []
    assert doc["summary"] == {
        "files": 4,
        "unreadable": 1,
        "meshes": 4,
        "error": 2,
        "warning": 1,
        "info": 1,
    }


def test_json_round_trips(reports, root, monkeypatch):
    text = render_json(reports, root=root)
    doc = json.loads(text)
    assert json.dumps(doc, indent=2, ensure_ascii=False) + "\n" == text
    back = reports_from_json(text)  # paths come back relative: read them from root
    monkeypatch.chdir(root)
    assert render_json(back) == text
    assert back[3].error == reports[3].error
    assert back[1].meshes[0].nodes == ("/Root/Lamp", "/Root/Hall/Lamp")


def test_json_rejects_other_versions(reports, root):
    doc = json.loads(render_json(reports, root=root))
    doc["version"] = 2
    with pytest.raises(ValueError, match="version 2"):
        reports_from_json(doc)


def test_json_schema_rejects_unknown_fields_and_bad_values(reports, root):
    validator = jsonschema.Draft202012Validator(_json_schema())
    doc = json.loads(render_json(reports, root=root))
    doc["files"][0]["meshes"][0]["extra"] = 1
    assert not validator.is_valid(doc)
    doc = json.loads(render_json(reports, root=root))
    doc["files"][0]["meshes"][0]["findings"][0]["severity"] = "off"
    assert not validator.is_valid(doc)


def test_json_non_finite_positions_are_written_as_zero(root):
    mesh = MeshReport(
        "M",
        (),
        "object",
        1,
        0,
        (_finding("OB008", locations=(Location((float("nan"), float("inf"), 1.0), vertex=0),)),),
    )
    doc = json.loads(render_json([FileReport(str(root / "m.obj"), (mesh,))], root=root))
    assert doc["files"][0]["meshes"][0]["findings"][0]["locations"][0]["position"] == [
        0.0,
        0.0,
        1.0,
    ]


# ----------------------------------------------------------------------------- sarif


def test_sarif_validates_against_official_schema(reports, root):
    schema = _sarif_schema()
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    log = json.loads(render_sarif(reports, root=root))
    cls(schema, format_checker=cls.FORMAT_CHECKER).validate(log)


def test_sarif_driver_and_rules(reports, root):
    log = json.loads(render_sarif(reports, root=root))
    assert log["$schema"] == "https://json.schemastore.org/sarif-2.1.0.json"
    assert log["version"] == "2.1.0"
    (run,) = log["runs"]
    driver = run["tool"]["driver"]
    assert driver["name"] == "outlinebake" and driver["version"] == __version__
    assert driver["informationUri"].startswith("https://")
    rules = driver["rules"]
    assert [r["id"] for r in rules] == [*RULES, "OB000"]
    by_id = {r["id"]: r for r in rules}
    assert by_id["OB001"]["name"] == "open-boundary-edge"
    assert by_id["OB001"]["shortDescription"]["text"] == RULES["OB001"].summary
    assert by_id["OB001"]["defaultConfiguration"]["level"] == "error"
    assert by_id["OB006"]["defaultConfiguration"]["level"] == "warning"
    assert by_id["OB012"]["defaultConfiguration"]["level"] == "note"
    assert by_id["OB000"]["name"] == "unreadable-file"
    assert by_id["OB007"]["helpUri"].endswith("docs/rules.md#ob007")


def test_sarif_results(reports, root):
    run = json.loads(render_sarif(reports, root=root))["runs"][0]
    rules = run["tool"]["driver"]["rules"]
    results = run["results"]
    assert [r["ruleId"] for r in results] == ["OB001", "OB006", "OB012", "OB005", "OB000"]
    for r in results:
        assert rules[r["ruleIndex"]]["id"] == r["ruleId"]
        phys = r["locations"][0]["physicalLocation"]
        assert phys["artifactLocation"]["uriBaseId"] == "%SRCROOT%"
        assert phys["region"] == {"startLine": 1}
        assert r["partialFingerprints"]
    hole, degenerate, parts, orient, broken = results
    assert hole["level"] == "error" and degenerate["level"] == "warning"
    assert parts["level"] == "note"
    assert hole["message"]["text"].startswith("mesh 'Crate' (/Root/Crate): 3 open boundary")
    assert hole["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "assets/crate.glb"
    assert hole["locations"][0]["logicalLocations"] == [
        {"name": "Crate", "fullyQualifiedName": "/Root/Crate", "kind": "object"}
    ]
    assert hole["properties"]["count"] == 3
    assert hole["properties"]["locations"][0] == {"vertex": 0, "position": [-0.5, -0.5, -0.5]}
    assert [
        loc["fullyQualifiedName"] for loc in degenerate["locations"][0]["logicalLocations"]
    ] == ["/Root/Lamp", "/Root/Hall/Lamp"]
    assert broken["level"] == "error"
    assert "truncated file" in broken["message"]["text"]
    assert (
        broken["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "assets/broken.obj"
    )


def test_sarif_fingerprints_are_stable_and_distinct(reports, root, tmp_path_factory):
    def fp(rs, r):
        return [
            x["partialFingerprints"]
            for x in json.loads(render_sarif(rs, root=r))["runs"][0]["results"]
        ]

    first = fp(reports, root)
    assert len({json.dumps(x) for x in first}) == len(first)
    # the same findings in a checkout somewhere else, with other counts/messages
    other = tmp_path_factory.mktemp("checkout")
    moved = [
        FileReport(
            str(other / Path(r.path).relative_to(root)),
            tuple(
                MeshReport(
                    m.name,
                    m.nodes,
                    m.mesh_class,
                    m.n_vertices,
                    m.n_faces,
                    tuple(
                        Finding(f.code, f.severity, "reworded", f.count + 1, ()) for f in m.findings
                    ),
                )
                for m in r.meshes
            ),
            r.error,
        )
        for r in reports
    ]
    assert fp(moved, other) == first


def test_sarif_uri_is_percent_encoded(root):
    reports = [FileReport(str(root / "my assets" / "a#1.glb"), (), "gone")]
    log = json.loads(render_sarif(reports, root=root))
    uri = log["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["artifactLocation"][
        "uri"
    ]
    assert uri == "my%20assets/a%231.glb"


def test_sarif_outside_root_uses_file_uri(root, tmp_path_factory):
    other = tmp_path_factory.mktemp("other")
    log = json.loads(render_sarif([FileReport(str(root / "a.glb"), (), "gone")], root=other))
    loc = log["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["artifactLocation"]
    assert loc["uri"].startswith("file:///") and "uriBaseId" not in loc


# ----------------------------------------------------------------------------- junit


def test_junit_counts_and_cases(reports, root):
    out = render_junit(reports, root=root)
    assert out.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    top = ET.fromstring(out.split("\n", 1)[1])
    assert top.tag == "testsuites"
    (suite,) = top.findall("testsuite")
    assert suite.get("name") == "outlinebake check"
    cases = suite.findall("testcase")
    assert [(c.get("classname"), c.get("name")) for c in cases] == [
        ("assets/crate.glb", "Crate"),
        ("assets/hall.usda", "Lamp, tall: 100%"),
        ("assets/hall.usda", "Hall"),
        ("assets/chair.obj", "Chair"),
        ("assets/broken.obj", "(file)"),
    ]
    for el in (top, suite):
        assert (el.get("tests"), el.get("failures"), el.get("errors")) == ("5", "2", "1")
    crate, lamp, hall, chair, broken = cases
    (fail,) = crate.findall("failure")
    assert fail.get("type") == "OB001"
    assert fail.get("message").startswith("OB001 open-boundary-edge: 3 open boundary edges")
    assert "at vertex 0 (-0.50, -0.50, -0.50)" in fail.text
    # below fail_on=error: into system-out, not a failure
    assert lamp.findall("failure") == []
    out_text = lamp.find("system-out").text
    assert "OB006 degenerate-face" in out_text and "OB012" in out_text and "OB010" not in out_text
    assert hall.find("failure").get("type") == "OB005"
    assert list(chair) == []
    (err,) = broken.findall("error")
    assert err.get("type") == "OB000" and err.get("message").startswith("truncated file")


def test_junit_fail_on_lower_threshold(reports, root):
    top = ET.fromstring(render_junit(reports, root=root, fail_on=Severity.INFO))
    assert (top.get("tests"), top.get("failures"), top.get("errors")) == ("5", "3", "1")
    lamp = top.find("testsuite").findall("testcase")[1]
    assert [f.get("type") for f in lamp.findall("failure")] == ["OB006", "OB012"]
    assert lamp.find("system-out") is None
    top = ET.fromstring(render_junit(reports, root=root, fail_on=Severity.WARNING))
    lamp = top.find("testsuite").findall("testcase")[1]
    assert [f.get("type") for f in lamp.findall("failure")] == ["OB006"]
    assert "OB012" in lamp.find("system-out").text


def test_junit_survives_awkward_text(root):
    mesh = MeshReport(
        'a<b>&"c"\x01',
        (),
        "object",
        3,
        1,
        (_finding("OB001", message='quote " and <tag> & \x07bell'),),
    )
    top = ET.fromstring(render_junit([FileReport(str(root / "x.obj"), (mesh,))], root=root))
    case = top.find("testsuite/testcase")
    assert case.get("name").startswith('a<b>&"c"')
    assert "<tag>" in case.find("failure").get("message")


def test_junit_empty_file_is_a_passing_case(root):
    top = ET.fromstring(render_junit([FileReport(str(root / "empty.glb"))], root=root))
    assert (top.get("tests"), top.get("failures"), top.get("errors")) == ("1", "0", "0")


# ----------------------------------------------------------------------------- github


def test_github_commands(reports, root):
    lines = render_github(reports, root=root).splitlines()
    assert lines[0].startswith(
        "::error file=assets/crate.glb,title=OB001 open-boundary-edge::"
        "mesh 'Crate': 3 open boundary edges (holes or open borders)"
    )
    assert lines[1].startswith("::warning file=assets/hall.usda,title=OB006 degenerate-face::")
    assert lines[2].startswith(
        "::notice file=assets/hall.usda,title=OB012 disconnected-components::"
    )
    assert lines[3].startswith("::error file=assets/hall.usda,title=OB005 wrong-orientation::")
    assert lines[4] == (
        "::error file=assets/broken.obj,title=OB000 unreadable-file::"
        "truncated file: expected 12 faces, got 3"
    )
    assert len(lines) == 5


def test_github_escaping(root):
    # a message with %, CR and LF; a path with , and :
    mesh = MeshReport(
        "50%", (), "object", 3, 1, (_finding("OB001", message="line one\r\nline two: 100%"),)
    )
    out = render_github([FileReport(str(root / "a,b:c%.obj"), (mesh,))], root=root)
    assert out == (
        "::error file=a%2Cb%3Ac%25.obj,title=OB001 open-boundary-edge::"
        "mesh '50%25': line one%0D%0Aline two: 100%25\n"
    )
    assert rf.escape_property("a:b,c%\n") == "a%3Ab%2Cc%25%0A"
    assert rf.escape_data("a:b,c%\r") == "a:b,c%25%0D"


def test_github_nothing_to_say(root):
    clean = [FileReport(str(root / "a.glb"), (MeshReport("A", (), "object", 8, 12, ()),))]
    assert render_github(clean, root=root) == ""


def test_sarif_schema_is_strict_enough_to_catch_mistakes(reports, root):
    schema = _sarif_schema()
    cls = jsonschema.validators.validator_for(schema)
    assert cls is jsonschema.Draft4Validator  # the OASIS errata01 schema
    log = json.loads(render_sarif(reports, root=root))
    log["runs"][0]["results"][0]["level"] = "fatal"
    assert not cls(schema).is_valid(log)
    log = json.loads(render_sarif(reports, root=root))
    log["runs"][0]["results"][0]["locations"][0]["physicalLocation"]["region"]["startLine"] = 0
    assert not cls(schema).is_valid(log)


def test_docs_example_matches_schema():
    import re

    doc = Path(__file__).parents[1] / "docs" / "json-format.md"
    example = re.search(r"```json\n(.*?)```", doc.read_text("utf-8"), re.S).group(1)
    jsonschema.Draft202012Validator(_json_schema()).validate(json.loads(example))
