"""Output formats of ``outlinebake check``: pure functions from reports to strings.

Every renderer takes the :class:`~outlinebake.core.check.FileReport` objects of
one run and returns the whole document as one string (ending in a newline
where the format has lines). Nothing here prints, reads files or looks at the
clock, so the same reports always give the same string.

Formats
-------
``text``
    A readable summary per file and mesh, optionally coloured with ANSI codes.
``json``
    A schema-versioned document, described by
    ``outlinebake/schemas/check-report.schema.json`` and ``docs/json-format.md``.
``sarif``
    SARIF 2.1.0 for GitHub code scanning and other SARIF viewers.
``junit``
    JUnit XML: one test case per mesh, for CI test-report widgets.
``github``
    GitHub Actions workflow commands (``::error file=...::...``): annotations.

Findings whose severity is ``off`` never appear in any format. A file that
could not be read (``FileReport.error``) appears in every format. Paths are
shown relative to ``root`` (default: the current directory) when they lie
inside it, always with ``/`` separators.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path, PurePath
from urllib.parse import quote

from .._version import __version__
from ..core.check import RULES, FileReport, Finding, Location, MeshReport, Rule, Severity
from ._report_common import _counts, _findings, display_path

__all__ = [
    "FORMATS",
    "JSON_SCHEMA_VERSION",
    "render",
    "render_text",
    "render_json",
    "render_sarif",
    "render_junit",
    "render_github",
    "reports_from_json",
    "UNREADABLE_CODE",
    "UNREADABLE_NAME",
]

FORMATS = ("text", "json", "sarif", "junit", "github", "html")

#: version of the JSON document's schema; bumped only for breaking changes
JSON_SCHEMA_VERSION = 1

TOOL_NAME = "outlinebake"
#: project home page, used for SARIF ``informationUri`` and rule ``helpUri``
INFORMATION_URI = "https://github.com/outlinebake/outlinebake"
RULES_DOC_URI = f"{INFORMATION_URI}/blob/main/docs/rules.md"

SARIF_SCHEMA_URI = "https://json.schemastore.org/sarif-2.1.0.json"
SARIF_VERSION = "2.1.0"
SARIF_SRCROOT = "%SRCROOT%"
#: key of our entry in SARIF ``partialFingerprints``
FINGERPRINT_KEY = "outlinebake/v1"

#: pseudo-rule of a file that could not be read (SARIF, JUnit, GitHub)
UNREADABLE_CODE = "OB000"
UNREADABLE_NAME = "unreadable-file"
_UNREADABLE_RULE = Rule(
    UNREADABLE_CODE,
    UNREADABLE_NAME,
    Severity.ERROR,
    "The file could not be read: missing, truncated, corrupt or of an unsupported format.",
)

_SARIF_LEVEL = {
    Severity.ERROR: "error",
    Severity.WARNING: "warning",
    Severity.INFO: "note",
    Severity.OFF: "none",
}
_GITHUB_COMMAND = {Severity.ERROR: "error", Severity.WARNING: "warning", Severity.INFO: "notice"}
_ANSI = {Severity.ERROR: "\x1b[1;31m", Severity.WARNING: "\x1b[33m", Severity.INFO: "\x1b[36m"}
_ANSI_OK, _ANSI_BOLD, _ANSI_RESET = "\x1b[32m", "\x1b[1m", "\x1b[0m"


# ----------------------------------------------------------------------------- helpers


def _num(x: float) -> float:
    """A JSON-safe float (non-finite values become 0.0, as :mod:`check` does)."""
    x = float(x)
    return x if math.isfinite(x) else 0.0


def _location_dict(loc: Location) -> dict:
    d: dict = {}
    if loc.vertex is not None:
        d["vertex"] = int(loc.vertex)
    if loc.face is not None:
        d["face"] = int(loc.face)
    d["position"] = [_num(x) for x in loc.position]
    return d


def _location_text(loc: Location) -> str:
    pos = "(" + ", ".join(f"{_num(x):.2f}" for x in loc.position) + ")"
    if loc.vertex is not None:
        return f"at vertex {loc.vertex} {pos}"
    if loc.face is not None:
        return f"at face {loc.face} {pos}"
    return f"at {pos}"


def _one_line(s: str) -> str:
    """``s`` with line breaks turned into spaces (for line-based formats)."""
    return " ".join(s.splitlines()) if ("\n" in s or "\r" in s) else s


def _mesh_label(mesh: MeshReport) -> str:
    label = f"mesh {mesh.name!r}"
    if mesh.nodes:
        label += " (" + ", ".join(mesh.nodes) + ")"
    return label


def _plural(n: int, word: str, plural: str | None = None) -> str:
    return f"{n} " + (word if n == 1 else plural or word + "s")


# ----------------------------------------------------------------------------- text


def render_text(
    reports: Sequence[FileReport], *, color: bool = False, root: Path | None = None
) -> str:
    """A readable summary: per mesh one header and one line per finding, then totals.

    ``color`` adds ANSI colour codes (severity words, ``ok``); without it the
    text is plain.
    """

    def paint(s: str, code: str) -> str:
        return f"{code}{s}{_ANSI_RESET}" if color else s

    lines: list[str] = []
    for r in reports:
        path = _one_line(display_path(r.path, root))
        if r.error is not None:
            lines.append(f"{path}: {paint('error', _ANSI[Severity.ERROR])}: {_one_line(r.error)}")
            continue
        dirty = [(m, _findings(m)) for m in r.meshes]
        dirty = [(m, fs) for m, fs in dirty if fs]
        if not dirty:
            what = _plural(len(r.meshes), "mesh", "meshes")
            lines.append(f"{path}  {paint('ok', _ANSI_OK)} ({what})")
            continue
        for m, fs in dirty:
            lines.append(f"{paint(path, _ANSI_BOLD)}  {_one_line(_mesh_label(m))}")
            for f in fs:
                sev = paint(f"{f.severity.value:<7}", _ANSI[f.severity])
                line = f"  {sev} {f.code} {f.rule.name}: {_one_line(f.message)}"
                if f.locations:
                    line += " " + _location_text(f.locations[0])
                lines.append(line)
    c = _counts(reports)
    summary = (
        f"{_plural(c['files'], 'file')}, {_plural(c['meshes'], 'mesh', 'meshes')}: "
        f"{_plural(c['error'], 'error')}, {_plural(c['warning'], 'warning')}, "
        f"{c['info']} info"
    )
    if c["unreadable"]:
        summary += f"; {_plural(c['unreadable'], 'file')} could not be read"
    lines.append(summary)
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- json


def report_document(reports: Sequence[FileReport], *, root: Path | None = None) -> dict:
    """The JSON document as Python data (see ``docs/json-format.md``)."""
    files = []
    for r in reports:
        meshes = []
        for m in r.meshes:
            meshes.append(
                {
                    "name": m.name,
                    "nodes": list(m.nodes),
                    "class": m.mesh_class,
                    "vertices": int(m.n_vertices),
                    "faces": int(m.n_faces),
                    "findings": [
                        {
                            "code": f.code,
                            "rule": f.rule.name,
                            "severity": f.severity.value,
                            "message": f.message,
                            "count": int(f.count),
                            "locations": [_location_dict(loc) for loc in f.locations],
                        }
                        for f in _findings(m)
                    ],
                }
            )
        files.append({"path": display_path(r.path, root), "error": r.error, "meshes": meshes})
    return {
        "version": JSON_SCHEMA_VERSION,
        "tool": {"name": TOOL_NAME, "version": __version__},
        "files": files,
        "summary": _counts(reports),
    }


def render_json(reports: Sequence[FileReport], *, root: Path | None = None) -> str:
    """The schema-versioned JSON document, indented by 2."""
    return (
        json.dumps(
            report_document(reports, root=root), indent=2, ensure_ascii=False, allow_nan=False
        )
        + "\n"
    )


def reports_from_json(text: str | dict) -> list[FileReport]:
    """Read a JSON document written by :func:`render_json` back into reports.

    What the document does not hold (mesh statistics, findings of severity
    ``off``) is not recovered; rendering the result as JSON again gives the
    same document.
    """
    doc = json.loads(text) if isinstance(text, str) else text
    version = doc.get("version")
    if version != JSON_SCHEMA_VERSION:
        raise ValueError(
            f"unsupported check report version {version!r} "
            f"(this outlinebake reads version {JSON_SCHEMA_VERSION})"
        )
    out = []
    for fd in doc["files"]:
        meshes = []
        for md in fd["meshes"]:
            nodes = tuple(md["nodes"])
            findings = tuple(
                Finding(
                    fi["code"],
                    Severity(fi["severity"]),
                    fi["message"],
                    int(fi["count"]),
                    tuple(
                        Location(
                            tuple(float(x) for x in loc["position"]),  # type: ignore[arg-type]
                            vertex=loc.get("vertex"),
                            face=loc.get("face"),
                        )
                        for loc in fi["locations"]
                    ),
                    fd["path"],
                    nodes[0] if nodes else "",
                    md["name"],
                )
                for fi in md["findings"]
            )
            meshes.append(
                MeshReport(
                    md["name"], nodes, md["class"], int(md["vertices"]), int(md["faces"]), findings
                )
            )
        out.append(FileReport(fd["path"], tuple(meshes), fd["error"]))
    return out


# ----------------------------------------------------------------------------- sarif


def _sarif_rule(rule: Rule) -> dict:
    d: dict = {
        "id": rule.code,
        "name": rule.name,
        "shortDescription": {"text": rule.summary},
        "helpUri": f"{RULES_DOC_URI}#{rule.code.lower()}",
        "defaultConfiguration": {"level": _SARIF_LEVEL[rule.severity]},
    }
    if rule.severity is Severity.OFF:
        d["defaultConfiguration"]["enabled"] = False
    d["properties"] = {"tags": ["invalid-data" if rule.invalid_data else "topology"]}
    return d


def _artifact_location(path: str, root: Path | None) -> dict:
    shown = display_path(path, root)
    if PurePath(shown).is_absolute():
        return {"uri": Path(shown).as_uri()}
    return {"uri": quote(shown, safe="/"), "uriBaseId": SARIF_SRCROOT}


def _fingerprint(*parts: str) -> str:
    h = hashlib.sha256("\x00".join(parts).encode("utf-8"))
    return h.hexdigest()[:32]


def render_sarif(reports: Sequence[FileReport], *, root: Path | None = None) -> str:
    """A SARIF 2.1.0 log with one run; one result per finding and per unreadable file.

    Meshes are not text, so each result points at line 1 of its file
    (``region.startLine``, which GitHub code scanning requires) and names the
    mesh and its nodes as logical locations; ``properties`` carry the count
    and the example positions. ``partialFingerprints`` hash (path, mesh, code)
    so code scanning can follow a finding from run to run.
    """
    rules = [*RULES.values(), _UNREADABLE_RULE]
    index = {r.code: i for i, r in enumerate(rules)}
    results: list[dict] = []
    for r in reports:
        shown = display_path(r.path, root)
        physical = {
            "artifactLocation": _artifact_location(r.path, root),
            "region": {"startLine": 1},
        }
        if r.error is not None:
            results.append(
                {
                    "ruleId": UNREADABLE_CODE,
                    "ruleIndex": index[UNREADABLE_CODE],
                    "level": "error",
                    "message": {"text": f"{shown} could not be read: {r.error}"},
                    "locations": [{"physicalLocation": physical}],
                    "partialFingerprints": {
                        FINGERPRINT_KEY: _fingerprint(shown, "", UNREADABLE_CODE)
                    },
                }
            )
        for m in r.meshes:
            logical = [
                {"name": m.name, "fullyQualifiedName": node, "kind": "object"} for node in m.nodes
            ] or [{"name": m.name, "kind": "object"}]
            for f in _findings(m):
                results.append(
                    {
                        "ruleId": f.code,
                        "ruleIndex": index[f.code],
                        "level": _SARIF_LEVEL[f.severity],
                        "message": {"text": f"{_mesh_label(m)}: {f.message}"},
                        "locations": [{"physicalLocation": physical, "logicalLocations": logical}],
                        "partialFingerprints": {
                            FINGERPRINT_KEY: _fingerprint(shown, m.name, f.code)
                        },
                        "properties": {
                            "mesh": m.name,
                            "nodes": list(m.nodes),
                            "meshClass": m.mesh_class,
                            "count": int(f.count),
                            "locations": [_location_dict(loc) for loc in f.locations],
                        },
                    }
                )
    log = {
        "$schema": SARIF_SCHEMA_URI,
        "version": SARIF_VERSION,
        "runs": [
            {
                "tool": {
                    "driver": {
                        "name": TOOL_NAME,
                        "version": __version__,
                        "semanticVersion": __version__,
                        "informationUri": INFORMATION_URI,
                        "rules": [_sarif_rule(rule) for rule in rules],
                    }
                },
                "columnKind": "unicodeCodePoints",
                "results": results,
            }
        ],
    }
    return json.dumps(log, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


# ----------------------------------------------------------------------------- junit

_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _xml(s: str) -> str:
    """Drop characters XML 1.0 cannot hold at all."""
    return _XML_BAD.sub("\ufffd", s)


def _finding_detail(f: Finding) -> str:
    lines = [f"{f.severity.value} {f.code} {f.rule.name}: {f.message} (count {f.count})"]
    lines += [f"  {_location_text(loc)}" for loc in f.locations]
    return "\n".join(lines)


def render_junit(
    reports: Sequence[FileReport], *, fail_on: Severity = Severity.ERROR, root: Path | None = None
) -> str:
    """JUnit XML: one ``<testcase>`` per mesh (classname = file, name = mesh).

    Each finding at or above ``fail_on`` is a ``<failure type="CODE">``;
    findings below it go to the test case's ``<system-out>``. An unreadable
    file is a test case named ``(file)`` with an ``<error type="OB000">``; a
    readable file without meshes is a passing ``(file)`` test case. The
    ``failures`` and ``errors`` attributes count test cases.
    """
    threshold = Severity(fail_on).rank
    cases: list[ET.Element] = []
    n_fail = n_err = 0
    for r in reports:
        path = _xml(display_path(r.path, root))
        if r.error is not None or not r.meshes:
            case = ET.Element("testcase", {"classname": path, "name": "(file)"})
            if r.error is not None:
                err = ET.SubElement(
                    case, "error", {"message": _xml(r.error), "type": UNREADABLE_CODE}
                )
                err.text = _xml(f"{UNREADABLE_CODE} {UNREADABLE_NAME}: {r.error}")
                n_err += 1
            cases.append(case)
        for m in r.meshes:
            case = ET.Element("testcase", {"classname": path, "name": _xml(m.name)})
            out: list[str] = []
            failed = False
            for f in _findings(m):
                if f.severity.rank >= threshold:
                    fail = ET.SubElement(
                        case,
                        "failure",
                        {"message": _xml(f"{f.code} {f.rule.name}: {f.message}"), "type": f.code},
                    )
                    fail.text = _xml(_finding_detail(f))
                    failed = True
                else:
                    out.append(_finding_detail(f))
            if out:
                ET.SubElement(case, "system-out").text = _xml("\n".join(out))
            n_fail += int(failed)
            cases.append(case)
    counts = {
        "tests": str(len(cases)),
        "failures": str(n_fail),
        "errors": str(n_err),
        "skipped": "0",
    }
    suites = ET.Element("testsuites", {"name": "outlinebake check", **counts})
    suite = ET.SubElement(suites, "testsuite", {"name": "outlinebake check", **counts})
    suite.extend(cases)
    ET.indent(suites)
    body = ET.tostring(suites, encoding="unicode")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + body + "\n"


# ----------------------------------------------------------------------------- github


def escape_data(s: str) -> str:
    """Escape a workflow command's message (``%``, CR, LF)."""
    return s.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def escape_property(s: str) -> str:
    """Escape a workflow command property value (also ``:`` and ``,``)."""
    return escape_data(s).replace(":", "%3A").replace(",", "%2C")


def _command(name: str, props: dict[str, str], message: str) -> str:
    p = ",".join(f"{k}={escape_property(v)}" for k, v in props.items())
    return f"::{name} {p}::{escape_data(message)}"


def render_github(reports: Sequence[FileReport], *, root: Path | None = None) -> str:
    """GitHub Actions annotations: ``::error``/``::warning`` per finding, info as ``::notice``."""
    lines: list[str] = []
    for r in reports:
        path = display_path(r.path, root)
        if r.error is not None:
            lines.append(
                _command(
                    "error",
                    {"file": path, "title": f"{UNREADABLE_CODE} {UNREADABLE_NAME}"},
                    r.error,
                )
            )
        for m in r.meshes:
            for f in _findings(m):
                msg = f"mesh {m.name!r}: {f.message}"
                if f.locations:
                    msg += ", first " + _location_text(f.locations[0])
                lines.append(
                    _command(
                        _GITHUB_COMMAND[f.severity],
                        {"file": path, "title": f"{f.code} {f.rule.name}"},
                        msg,
                    )
                )
    return "".join(line + "\n" for line in lines)


# ----------------------------------------------------------------------------- dispatch


def render(
    fmt: str,
    reports: Sequence[FileReport],
    *,
    color: bool = False,
    fail_on: Severity = Severity.ERROR,
    root: Path | None = None,
    geometry=None,
) -> str:
    """Render ``reports`` in format ``fmt`` (one of :data:`FORMATS`).

    ``color`` only affects ``text``; ``fail_on`` only affects ``junit`` (which
    findings are failures); ``geometry`` (from :func:`.html_report.report_geometry`)
    only ``html``, the page with a 3D view.
    """
    reports = list(reports)
    renderers: dict[str, Callable[[], str]] = {
        "text": lambda: render_text(reports, color=color, root=root),
        "json": lambda: render_json(reports, root=root),
        "sarif": lambda: render_sarif(reports, root=root),
        "junit": lambda: render_junit(reports, fail_on=fail_on, root=root),
        "github": lambda: render_github(reports, root=root),
        "html": lambda: _render_html(reports, geometry, root=root, fail_on=fail_on),
    }
    try:
        fn = renderers[fmt]
    except KeyError:
        raise ValueError(
            f"unknown output format {fmt!r}; choose one of {', '.join(FORMATS)}"
        ) from None
    return fn()


def _render_html(reports, geometry, **kw) -> str:
    from .html_report import render_html  # the page and its web assets, only when asked

    return render_html(reports, geometry, **kw)
