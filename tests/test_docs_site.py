"""The documentation site builds (MkDocs, strict) and its marked code examples run.

The examples convention is described in tools/doc_examples.py and at the end of
docs/commands.md: a ```bash block right after an ``<!-- run -->`` comment.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import warnings

import pytest
from conftest import ROOT

DOCS = ROOT / "docs"
HAVE_MKDOCS = importlib.util.find_spec("mkdocs") is not None
needs_mkdocs = pytest.mark.skipif(
    not HAVE_MKDOCS, reason='mkdocs is not installed (pip install ".[docs]" or ".[test]")'
)


def nav_files() -> list[str]:
    """Every page named in mkdocs.yml's nav, in order."""
    import yaml  # a dependency of mkdocs

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    out: list[str] = []

    def walk(item):
        if isinstance(item, str):
            out.append(item)
        elif isinstance(item, list):
            for x in item:
                walk(x)
        elif isinstance(item, dict):
            for x in item.values():
                walk(x)

    walk(config["nav"])
    return [p for p in out if not re.match(r"^[a-z]+://", p)]


@needs_mkdocs
def test_mkdocs_build_strict(tmp_path):
    """`mkdocs build --strict`: every nav page exists, every link and anchor resolves.

    While a page in the nav is still being written by someone else (missing),
    the build runs without --strict, must still succeed, may warn only about
    the missing pages, and the test warns which ones they are.
    """
    missing = [p for p in nav_files() if not (DOCS / p).is_file()]
    cmd = [
        sys.executable,
        "-m",
        "mkdocs",
        "build",
        "-f",
        str(ROOT / "mkdocs.yml"),
        "-d",
        str(tmp_path / "site"),
    ]
    if not missing:
        cmd.append("--strict")
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    log = res.stdout + res.stderr
    assert res.returncode == 0, log
    assert (tmp_path / "site" / "index.html").is_file()
    if missing:
        other = [
            ln
            for ln in log.splitlines()
            if ln.startswith("WARNING") and not any(m in ln for m in missing)
        ]
        assert not other, "\n".join(other)
        warnings.warn(
            f"mkdocs.yml's nav names pages that do not exist yet: {', '.join(missing)}; "
            "built without --strict (no other warnings)",
            stacklevel=1,
        )


@needs_mkdocs
def test_every_page_is_in_the_nav():
    in_nav = set(nav_files())
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert not pages - in_nav, f"pages missing from mkdocs.yml's nav: {sorted(pages - in_nav)}"


def test_marked_doc_examples_run():
    """tools/doc_examples.py: every ```bash block marked <!-- run --> ends as expected."""
    res = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "doc_examples.py"), "-j", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stdout[-20000:] + res.stderr[-5000:]
    assert re.search(r"^(\d+) of \1 example\(s\) ran as expected", res.stdout, re.M), res.stdout


def test_doc_examples_parser(tmp_path):
    """The marker convention: exit codes, markers shown inside code are text."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import doc_examples
    finally:
        sys.path.pop(0)
    page = tmp_path / "page.md"
    page.write_text(
        "````markdown\n<!-- run -->\n```bash\nfalse\n```\n````\n\n"
        "<!-- run -->\n```bash\necho one\n```\n\n"
        "<!-- run: exit=3 timeout=5 -->\n```bash\nexit 3\n```\n\n"
        "```bash\nnot marked\n```\n"
    )
    examples = doc_examples.extract(page)
    assert [(e.code, e.exit, e.timeout) for e in examples] == [
        ("echo one\n", 0, 60.0),
        ("exit 3\n", 3, 5.0),
    ]
    bad = tmp_path / "bad.md"
    bad.write_text("<!-- run -->\n\n```bash\necho\n```\n")
    with pytest.raises(ValueError, match="followed directly"):
        doc_examples.extract(bad)


def _subcommands() -> dict[str, set[str]]:
    from outlinebake.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return {
        name: {s for a in p._actions for s in a.option_strings} for name, p in sub.choices.items()
    }


def test_commands_page_covers_every_subcommand_with_real_flags():
    """docs/commands.md has a section per subcommand, and names only flags it has."""
    text = (DOCS / "commands.md").read_text()
    sections = dict(re.findall(r"^## (\S+)\n(.*?)(?=^## |\Z)", text, re.M | re.S))
    commands = _subcommands()
    assert not set(commands) - set(sections), f"undocumented: {set(commands) - set(sections)}"
    for name, flags in commands.items():
        named = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", sections[name]))
        assert not named - flags, f"{name}: docs name flags it does not have: {named - flags}"


def test_getting_started_matches_the_readme_quick_start():
    readme = (ROOT / "README.md").read_text()
    page = (DOCS / "getting-started.md").read_text()
    for cmd in (
        "outlinebake bake examples/ -o build/outlines",
        "outlinebake preview examples/scenes/temple.glb -o preview.png",
    ):
        assert cmd in readme and cmd in page, cmd


def test_figures_exist_and_are_small():
    """docs/img/ holds what tools/doc_figures.py writes, each under 300 KB, all referenced."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import doc_figures
    finally:
        sys.path.pop(0)
    text = "".join(p.read_text() for p in DOCS.glob("*.md"))
    for name in doc_figures.FIGURES:
        path = DOCS / "img" / name
        assert path.is_file(), f"{name}: run python tools/doc_figures.py"
        assert path.stat().st_size < 300 * 1024, name
        assert f"img/{name}" in text, f"{name} is referenced by no page"
