"""The architecture holds: the import contracts of pyproject.toml, and no import cycle.

The contracts (``[tool.importlinter]``): the layers core <- io <- render <- pipeline
<- cli, render importing no outline builder, the format registry importing its
backends and not the reverse, the commands independent of one another. Both
checks read the import graph grimp builds from the source; it holds every import
statement, those inside functions (lazy imports) included, so a cycle closed by a
lazy import counts too.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: cycles known and owned elsewhere: each must still exist (else delete it here)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def _need(module: str):
    try:
        return __import__(module)
    except ImportError:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"{module} is not installed (pip install -e '.[test]'): the "
                        "architecture is not checked")
        pytest.skip(f"{module} is not installed")


def test_import_contracts_are_kept():
    _need("importlinter")
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-c", "from importlinter.cli import "
                          "lint_imports_command; lint_imports_command()", "--no-cache"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


def _cycles(graph) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[frozenset[str]] = []
    for start in sorted(graph.modules):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.find_modules_directly_imported_by(start))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.find_modules_directly_imported_by(w)))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.add(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(frozenset(comp))
    return found


def _graph():
    grimp = _need("grimp")
    sys.path.insert(0, str(ROOT))
    try:
        return grimp.build_graph("outlinebake", cache_dir=None)
    finally:
        sys.path.remove(str(ROOT))


def test_the_cycle_finder_finds_a_cycle():
    class Graph:  # a -> b -> c -> a, c -> d
        modules = {"a", "b", "c", "d"}
        edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}

        def find_modules_directly_imported_by(self, m):
            return self.edges[m]

    assert _cycles(Graph()) == [frozenset({"a", "b", "c"})]


def test_no_import_cycle_among_outlinebake_modules():
    graph = _graph()
    assert "outlinebake.bake" in graph.modules and len(graph.modules) > 40
    cycles = _cycles(graph)
    new = [sorted(c) for c in cycles if c not in KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in cycles]
    assert not gone, f"these known cycles are gone, delete them from KNOWN_CYCLES: {gone}"
