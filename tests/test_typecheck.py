"""The type check of the core package: mypy, configured in pyproject.toml ([tool.mypy]).

Outside CI the test skips (with the reason) when mypy is not installed; under CI=true
(.ci/run installs the test extra) a missing mypy fails it.
"""

from __future__ import annotations

from conftest import ROOT, unavailable


def _mypy_api():
    try:
        from mypy import api
    except ImportError as exc:
        unavailable(f"mypy is not installed ({exc})", "pip install '.[test]' to type-check")
    return api


def test_core_type_checks(monkeypatch):
    """mypy finds no error in outlinebake/core (the files and strictness of
    [tool.mypy]); its report is the failure message."""
    api = _mypy_api()
    monkeypatch.chdir(ROOT)
    stdout, stderr, status = api.run(
        [
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--no-error-summary",
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
        ]
    )
    assert status == 0, stdout + stderr


def test_the_type_check_covers_the_core_package():
    """The configuration checks outlinebake/core, not an empty or stale file list."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    assert config["files"] == ["outlinebake/core"]
    assert config["check_untyped_defs"] is True
    assert (ROOT / "outlinebake" / "core" / "__init__.py").is_file()
