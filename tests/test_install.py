"""Installs: the pinned known-good environment, the dependency versions in the bake
cache key, a read-only install, and what a cold start says."""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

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
        assert r.specifier.contains(p[name], prereleases=True), (
            f"{name}=={p[name]} does not satisfy {line}"
        )
        checked += 1
    assert checked >= 10
    assert "outlinebake" not in p  # the project itself is what gets installed


def test_geometry_dependencies_have_upper_bounds():
    """The libraries whose output outlinebake relies on are bounded above (below the
    next untested major) and the pinned, tested version lies inside."""
    bounded = {
        "manifold3d",
        "pymeshlab",
        "trimesh",
        "fast-simplification",
        "usd-core",
        "moderngl",
        "numba",
        "cgal",
    }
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
    written = {
        canonicalize_name(ln.split("==")[0])
        for ln in out.read_text().splitlines()
        if ln and not ln.startswith("#")
    }
    assert "numpy" in written and "manifold3d" in written and "outlinebake" not in written
    assert fc.main(["--check", "-o", str(out)]) == 0


def test_docs_say_how_to_use_the_constraints_file():
    assert CONSTRAINTS.is_file()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "pip install -c constraints/known-good.txt" in readme
    assert "python tools/freeze_constraints.py" in readme


# --------------------------------------------------------------------------
# the bake cache knows the dependency versions


def test_cache_key_records_the_output_libraries():
    from outlinebake import _deps

    v = _deps.output_versions()
    assert {
        "manifold3d",
        "numba",
        "trimesh",
        "fast-simplification",
        "pymeshlab",
        "usd-core",
        "numpy",
    } <= set(v)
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
    monkeypatch.setattr(_deps, "output_versions", lambda: {**recorded, "manifold3d": "3.5.5"})
    assert bake([src]).results[0].status == "built"
    assert bake([src]).results[0].status == "cached"
    assert (tmp_path / "c.outline.glb").read_bytes() == first
    monkeypatch.setattr(_deps, "output_versions", lambda: {**recorded, "numba": "0.69.0"})
    assert bake([src]).results[0].status == "built"


# --------------------------------------------------------------------------
# read-only installs: where the compiled kernels are cached


def _block_writes(package: Path) -> None:
    """Make a copy of the package unwritable: read-only modes, and (for root, whom
    modes do not stop) a file where each ``__pycache__`` folder would go."""
    import os

    for d in [package, *[p for p in package.rglob("*") if p.is_dir()]]:
        cache = d / "__pycache__"
        if cache.is_dir():
            shutil.rmtree(cache)
        if os.geteuid() == 0:
            cache.write_text("not a folder: this install is read-only\n")
    for p in [package, *package.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.stat().st_size for p in folder.rglob("*")}


def test_the_cli_runs_from_a_read_only_install_and_caches_in_the_user_folder(tmp_path):
    """A copy of the package made read-only (a container image, a system package):
    `normals` (which compiles kernels) runs without errors or warnings, writes
    nothing beside the package, caches the kernels in the user cache folder, says
    once that it compiles, and a second run loads them instead (and says nothing)."""
    import os
    import subprocess

    from conftest import tetra_mesh

    from outlinebake.core.mesh import Scene
    from outlinebake.io import write_scene

    site = tmp_path / "site"
    shutil.copytree(
        ROOT / "outlinebake",
        site / "outlinebake",
        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"),
    )
    _block_writes(site / "outlinebake")
    before = _tree(site)
    src = write_scene(tmp_path / "t.glb", Scene.single(tetra_mesh()))
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_CACHE_DIR", "PYTHONPATH"))
    }
    env.pop("PYTHONWARNINGS", None)  # what a user sees: numba's cache warnings would show
    env.update(
        PYTHONPATH=str(site), XDG_CACHE_HOME=str(tmp_path / "cache"), HOME=str(tmp_path / "home")
    )

    def run(out):
        return subprocess.run(
            [sys.executable, "-m", "outlinebake", "normals", str(src), "-o", str(tmp_path / out)],
            cwd=tmp_path / "site",
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )

    cold = run("n1.glb")
    assert cold.returncode == 0, cold.stderr
    lines = [ln for ln in cold.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "compiling numba kernels" in lines[0], cold.stderr
    # the user cache folder: $XDG_CACHE_HOME/outlinebake/numba on Linux, under HOME elsewhere
    user = [tmp_path / "cache" / "outlinebake" / "numba", tmp_path / "home"]
    assert any(str(u) in lines[0] for u in user), lines[0]
    assert "warning" not in cold.stderr.lower()
    cached = [p for u in user for p in u.rglob("*.nbi")]
    assert cached, "nothing cached in the user cache folder"
    assert _tree(site) == before  # nothing written beside the package
    warm = run("n2.glb")
    assert warm.returncode == 0 and warm.stderr.strip() == "", warm.stderr
    assert (tmp_path / "n1.glb").read_bytes() == (tmp_path / "n2.glb").read_bytes()


def _kernel_module(folder: Path, name: str):
    """A one-kernel module in ``folder``, imported, decorated by outlinebake's njit."""
    import importlib.util

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    path.write_text(
        "from outlinebake.core._jit import njit\n\n\n@njit\ndef twice(x):\n    return 2 * x\n"
    )
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_numba_cache_dir_is_honoured(tmp_path, monkeypatch):
    import numba

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "shared-cache"))
    mod = _kernel_module(tmp_path / "pkg", "k_env")
    assert mod.twice._cache._cache_path.startswith(str(tmp_path / "shared-cache"))
    assert mod.twice(21) == 42
    assert list((tmp_path / "shared-cache").rglob("*.nbi"))
    assert not (tmp_path / "pkg" / "__pycache__").exists() or not list(
        (tmp_path / "pkg" / "__pycache__").glob("*.nbi")
    )


def test_beside_the_package_when_writable_else_the_user_folder_else_uncached(
    tmp_path, monkeypatch, recwarn
):
    import numba

    from outlinebake.core import _jit

    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(_jit, "user_cache_dir", lambda: str(tmp_path / "xdg" / "ob"))
    mod = _kernel_module(tmp_path / "writable", "k_tree")
    assert mod.twice._cache._cache_path == str(tmp_path / "writable" / "__pycache__")
    # not writable beside the package: the user cache folder
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro" / "__pycache__").write_text("a file, not a folder")
    mod = _kernel_module(tmp_path / "ro", "k_user")
    assert mod.twice._cache._cache_path.startswith(str(tmp_path / "xdg" / "ob"))
    # nowhere writable: compiled in every process, no error, no warning
    (tmp_path / "blocked").write_text("a file, not a folder")
    monkeypatch.setattr(_jit, "user_cache_dir", lambda: str(tmp_path / "blocked" / "ob"))
    mod = _kernel_module(tmp_path / "ro", "k_none")
    assert type(mod.twice._cache).__name__ == "NullCache"
    assert mod.twice(4) == 8
    assert not [
        w for w in recwarn if "numba" in str(w.message).lower() or "cache" in str(w.message).lower()
    ]


# --------------------------------------------------------------------------
# a cold start shared out over the pool's workers


def test_a_cold_pool_bake_shares_the_record_and_then_nothing_compiles(tmp_path):
    """On an empty numba cache, every recorded kernel resolves and its types parse;
    a bake with two workers first has them compile the record between them (every
    recorded kernel is on disk afterwards, though the three small assets baked need
    only some of them); then a default bake of all the bundled examples compiles
    nothing more (the record covers it: when this fails, run
    ``python tools/record_kernels.py``), and gives the pool's side-car bytes."""
    import json
    import os
    import subprocess

    entries = json.loads(
        (ROOT / "outlinebake" / "core" / "kernel_signatures.json").read_text(encoding="utf-8")
    )["kernels"]
    assert entries
    script = f"""
import sys
from pathlib import Path
from numba.core import event
from outlinebake import bake as B
from outlinebake.core import _jit
n = len(_jit.recorded())
assert n == {len(entries)}, ("resolved", n)
assert _jit.cold_shares(2), "a cold cache has shares"
shared = []
real = B._share_cold_compile
B._share_cold_compile = lambda pool, w: (shared.append(_jit.cold_shares(w)), real(pool, w))
out = Path({str(tmp_path)!r})
run = B.bake([{str(ROOT / "examples" / "assets")!r}], out_dir=out / "pool", workers=2)
assert not run.failed and shared and shared[0], shared
assert _jit.cold_shares(2) == [], "every recorded kernel is on disk"
B._pool_worker_start()
late = []
class Late(event.Listener):
    def on_start(self, ev):
        late.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Late())
run = B.bake([{str(ROOT / "examples")!r}], out_dir=out / "one", workers=1)
assert not run.failed
print("late:", sorted(set(late)))
"""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    res = subprocess.run(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "late: []" in res.stdout, res.stdout + res.stderr[-2000:]
    pool = sorted(
        p.relative_to(tmp_path / "pool") for p in (tmp_path / "pool").rglob("*.outline.*")
    )
    assert pool
    for rel in pool:
        one = tmp_path / "one" / "assets" / rel
        assert one.read_bytes() == (tmp_path / "pool" / rel).read_bytes(), rel
