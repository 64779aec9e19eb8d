"""The architecture holds: the import contracts of pyproject.toml, no import cycle, and
no function in outlinebake/ over the line budget (``FUNCTION_LINES``, docstrings left out)
unless ``LONG_FUNCTIONS`` names it as one straight pipeline, with the reason.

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

from conftest import ROOT, unavailable

#: cycles known and owned elsewhere: each must still exist (else delete it here)
KNOWN_CYCLES: dict[frozenset[str], str] = {}


def _need(module: str):
    try:
        return __import__(module)
    except ImportError:
        unavailable(f"{module} is not installed", "pip install '.[test]' to check the architecture")


def test_import_contracts_are_kept():
    _need("importlinter")
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from importlinter.cli import lint_imports_command; lint_imports_command()",
            "--no-cache",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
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


#: the line budget of one function, its docstring left out, in lines that start a
#: statement (issue 15: a long function is cut into named steps unless it is one
#: straight pipeline)
FUNCTION_LINES = 80

#: functions over the budget, each one straight pipeline (``path:qualname`` -> why); an
#: entry that is no longer over the budget, or no longer exists, fails the test
LONG_FUNCTIONS: dict[str, str] = {
    "outlinebake/cli/html_report.py:mesh_geometry": (
        "one short block per drawn rule code (OB001..OB012), in order, over one weld"
    ),
    "outlinebake/core/kernels/normals.py:cluster": (
        "one compiled (numba) loop nest over the vertices; its steps share the loop's state"
    ),
    "outlinebake/core/kernels/trees.py:triangle_rows": (
        "one compiled (numba) loop over the triangles filling the tree's rows"
    ),
}


def _function_lengths(base: Path = ROOT, package: str = "outlinebake") -> dict[str, int]:
    """``path:qualname`` -> lines of every function in ``base/package``: the lines on
    which one of its statements starts (its ``def`` line included, its docstring left
    out), so a call or a literal the formatter spreads over several lines counts once
    and the budget does not move with the formatting."""
    import ast

    def length(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
        body = fn.body
        if (
            body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            body = body[1:]
        starts = {fn.lineno}
        for stmt in body:
            starts.update(n.lineno for n in ast.walk(stmt) if isinstance(n, ast.stmt))
        return len(starts)

    out: dict[str, int] = {}
    for path in sorted((base / package).rglob("*.py")):
        rel = path.relative_to(base).as_posix()

        def visit(node: ast.AST, prefix: str, rel: str = rel) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = prefix + child.name
                    if not isinstance(child, ast.ClassDef):
                        out[f"{rel}:{name}"] = length(child)
                    visit(child, name + ".")

        visit(ast.parse(path.read_text(encoding="utf-8")), "")
    return out


def test_no_function_over_the_line_budget():
    lengths = _function_lengths()
    over = {k: n for k, n in lengths.items() if n > FUNCTION_LINES and k not in LONG_FUNCTIONS}
    assert not over, (
        f"functions over {FUNCTION_LINES} lines (docstring left out): cut them "
        f"into named steps, or list a straight pipeline in LONG_FUNCTIONS: {over}"
    )
    stale = {k for k in LONG_FUNCTIONS if lengths.get(k, 0) <= FUNCTION_LINES}
    assert not stale, f"LONG_FUNCTIONS entries within the budget or gone; delete them: {stale}"


def test_the_line_budget_counts_what_it_should(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text(
        'def f():\n    """doc\n    doc"""\n    def g():\n        return 1\n    return g\n\n\n'
        "class C:\n    def h(self):\n        x = call(\n            1,\n            2,\n"
        "        )\n        return x\n"
    )
    assert _function_lengths(tmp_path, "pkg") == {
        "pkg/m.py:f": 4,
        "pkg/m.py:f.g": 2,
        "pkg/m.py:C.h": 3,
    }
