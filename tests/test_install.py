"""Installs: the pinned known-good environment, the dependency versions in the bake
cache key, a read-only install, and what a cold start says."""

from __future__ import annotations

import re
import sys

import pytest
from conftest import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

CONSTRAINTS = ROOT / "constraints" / "known-good.txt"


def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def pins() -> dict[str, Version]:
    out = {}
    for line in CONSTRAINTS.read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = Requirement(line)
        spec = list(m.specifier)
        assert len(spec) == 1 and spec[0].operator == "==", f"not an exact pin: {line}"
        assert not m.extras and m.marker is None and m.url is None, line
        name = canonicalize_name(m.name)
        assert name not in out, f"pinned twice: {name}"
        out[name] = Version(spec[0].version)
    return out


# --------------------------------------------------------------------------
# the known-good constraints file


def test_constraints_pin_every_requirement_of_pyproject_within_its_bounds():
    """Every requirement of the package and of its test extra (where its marker
    applies to the Python the pins were taken on) is pinned, inside the bounds."""
    p = pins()
    head = CONSTRAINTS.read_text(encoding="utf-8").splitlines()[1]
    py = re.search(r"Python (\d+\.\d+)", head).group(1)
    env = {"python_version": py, "python_full_version": py + ".0", "extra": "test"}
    reqs = project()["dependencies"] + project()["optional-dependencies"]["test"]
    checked = 0
    for line in reqs:
        r = Requirement(line)
        if r.marker is not None and not r.marker.evaluate(env):
            continue
        name = canonicalize_name(r.name)
        assert name in p, f"{r.name} is required but not pinned in {CONSTRAINTS.name}"
        assert r.specifier.contains(p[name], prereleases=True), \
            f"{name}=={p[name]} does not satisfy {line}"
        checked += 1
    assert checked >= 10
    assert "outlinebake" not in p  # the project itself is what gets installed


def test_geometry_dependencies_have_upper_bounds():
    """The libraries whose output outlinebake relies on are bounded above (below the
    next untested major) and the pinned, tested version lies inside."""
    bounded = {"manifold3d", "pymeshlab", "trimesh", "fast-simplification", "usd-core",
               "moderngl", "numba"}
    p = pins()
    for line in project()["dependencies"]:
        r = Requirement(line)
        name = canonicalize_name(r.name)
        if name in bounded:
            assert any(s.operator == "<" for s in r.specifier), f"{line}: no upper bound"
            assert any(s.operator == ">=" for s in r.specifier), f"{line}: no lower bound"
            assert r.specifier.contains(p[name])
            bounded.discard(name)
    assert not bounded, f"not declared: {bounded}"


def test_constraints_file_is_what_the_freeze_script_writes_for_its_pins(tmp_path):
    """The script's format: the header says how to install and regenerate it, names
    are normalized and sorted, no installer or build tool is pinned."""
    text = CONSTRAINTS.read_text(encoding="utf-8")
    assert 'pip install -c constraints/known-good.txt ".[test]"' in text
    assert "python tools/freeze_constraints.py" in text
    names = list(pins())
    assert names == sorted(names)
    assert not {"pip", "setuptools", "wheel"} & set(names)
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import freeze_constraints as fc
    finally:
        sys.path.pop(0)
    out = tmp_path / "c.txt"
    assert fc.main(["-o", str(out)]) == 0
    written = {canonicalize_name(ln.split("==")[0]) for ln in out.read_text().splitlines()
               if ln and not ln.startswith("#")}
    assert "numpy" in written and "manifold3d" in written and "outlinebake" not in written
    assert fc.main(["--check", "-o", str(out)]) == 0


@pytest.mark.skipif(not CONSTRAINTS.is_file(), reason="no constraints file")
def test_docs_say_how_to_use_the_constraints_file():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "pip install -c constraints/known-good.txt" in readme
    assert "python tools/freeze_constraints.py" in readme


# --------------------------------------------------------------------------
# the bake cache knows the dependency versions


def test_cache_key_records_the_output_libraries():
    from outlinebake import _deps

    v = _deps.output_versions()
    assert {"manifold3d", "numba", "trimesh", "fast-simplification", "pymeshlab",
            "usd-core", "numpy"} <= set(v)
    from importlib import metadata
    assert v["manifold3d"] == metadata.version("manifold3d")


def test_a_changed_library_version_rebuilds_the_asset(tmp_path, monkeypatch):
    """A side-car cached under one manifold3d is rebuilt under another (and cached
    again under that one); the side-car bytes do not record the versions."""
    from conftest import cube_mesh

    from outlinebake import _deps
    from outlinebake.bake import bake
    from outlinebake.core.mesh import Scene
    from outlinebake.io import write_scene

    monkeypatch.chdir(tmp_path)  # the default cache folder
    src = tmp_path / "c.glb"
    write_scene(src, Scene.single(cube_mesh("c")))
    assert bake([src]).results[0].status == "built"
    first = (tmp_path / "c.outline.glb").read_bytes()
    assert bake([src]).results[0].status == "cached"
    recorded = _deps.output_versions()
    monkeypatch.setattr(_deps, "output_versions",
                        lambda: {**recorded, "manifold3d": "3.5.5"})
    assert bake([src]).results[0].status == "built"
    assert bake([src]).results[0].status == "cached"
    assert (tmp_path / "c.outline.glb").read_bytes() == first
    monkeypatch.setattr(_deps, "output_versions", lambda: {**recorded, "numba": "0.69.0"})
    assert bake([src]).results[0].status == "built"
