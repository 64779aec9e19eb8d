"""Run the code examples of the documentation that are marked to run.

Convention (in any ``docs/*.md``): an HTML comment on the line right before a
fenced ``bash`` block marks it runnable; the comment does not show on the site.

    <!-- run -->
    ```bash
    outlinebake check examples/
    ```

    <!-- run: exit=1 -->
    ```bash
    outlinebake check --no-config examples/assets/rooms/hall.obj
    ```

    <!-- run: exit=1 timeout=120 -->

``exit=N`` is the exit status the block must end with (default 0);
``timeout=S`` its time limit in seconds (default 60). Each block runs as one
``bash -e -o pipefail`` script: it stops at the first command that fails, so
a command expected to fail goes last in its block.

The blocks of one page run in order, in one fresh temporary folder that holds
a copy of the repository's ``examples/`` and its ``pyproject.toml`` (the
``[tool.outlinebake]`` configuration that marks the bundled room as a room), so
paths like ``examples/assets/Box.gltf`` work and a later block sees what an
earlier one wrote (``build/outlines/...``). ``outlinebake`` and ``python``
are the ones of the interpreter running this script. Nothing is written to
the repository.

Mark only cheap examples (seconds, small ``--width``/``--height``) that need
neither ``../shared/assets`` nor a GPU.

Run:  python tools/doc_examples.py              (every page in docs/)
      python tools/doc_examples.py docs/getting-started.md
      python tools/doc_examples.py --list       (show the marked blocks, run nothing)
      python tools/doc_examples.py --keep       (keep the temporary folders)
      python tools/doc_examples.py -j 2         (two pages at a time)
Exit status: 0 when every block ended as expected, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
DEFAULT_TIMEOUT = 60.0

MARK = re.compile(r"^\s*<!--\s*run\s*(?::(?P<args>[^>]*?))?\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent>\s*)(?P<ticks>`{3,}|~{3,})\s*(?P<lang>[\w+-]*)")


@dataclass
class Example:
    path: Path
    line: int  # 1-based line of the opening fence
    code: str
    exit: int = 0
    timeout: float = DEFAULT_TIMEOUT

    @property
    def where(self) -> str:
        try:
            rel = self.path.resolve().relative_to(ROOT)
        except ValueError:
            rel = self.path
        return f"{rel}:{self.line}"


def _parse_args(text: str, where: str) -> dict:
    out: dict = {}
    for item in (text or "").split():
        key, sep, value = item.partition("=")
        if not sep or key not in ("exit", "timeout"):
            raise ValueError(f"{where}: unknown run option {item!r} (known: exit=N, timeout=S)")
        out[key] = int(value) if key == "exit" else float(value)
    return out


def extract(path: Path) -> list[Example]:
    """The marked ``bash`` blocks of one Markdown file, in order.

    Markers inside a fenced block (a page showing the convention) are text.
    """
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    examples: list[Example] = []
    i = 0
    while i < len(lines):
        f = FENCE.match(lines[i])
        if f:  # a fenced block: find its end; it is an example if a marker precedes it
            ticks, indent = f.group("ticks"), len(f.group("indent"))
            j = i + 1
            while j < len(lines) and not (
                lines[j].strip().startswith(ticks) and lines[j].strip().strip(ticks[0]) == ""
            ):
                j += 1
            if j >= len(lines):
                raise ValueError(f"{path}:{i + 1}: the fenced block is never closed")
            m = MARK.match(lines[i - 1]) if i > 0 else None
            if m:
                where = f"{path}:{i}"
                if f.group("lang") not in ("bash", "sh", "shell"):
                    raise ValueError(
                        f"{where}: a run marker precedes a "
                        f"{f.group('lang') or 'plain'!r} block; only bash blocks run"
                    )
                body = [ln[indent:] if ln[:indent].strip() == "" else ln for ln in lines[i + 1 : j]]
                examples.append(
                    Example(
                        Path(path),
                        i + 1,
                        "\n".join(body) + "\n",
                        **_parse_args(m.group("args"), where),
                    )
                )
            i = j + 1
            continue
        if MARK.match(lines[i]) and not (i + 1 < len(lines) and FENCE.match(lines[i + 1])):
            raise ValueError(
                f"{path}:{i + 1}: a run marker must be followed directly by a ```bash fence"
            )
        i += 1
    return examples


def _copy_if_there(src, dst):
    """shutil.copy2, except that a file removed meanwhile (a temp file) is skipped."""
    try:
        return shutil.copy2(src, dst)
    except FileNotFoundError:
        return dst


def workdir() -> Path:
    """A fresh folder with a copy of ``examples/`` and the repository's config."""
    d = Path(tempfile.mkdtemp(prefix="outlinebake-doc-examples-"))
    # the sources only: not side-cars, caches or temp files a run in the clone left there
    shutil.copytree(
        ROOT / "examples",
        d / "examples",
        copy_function=_copy_if_there,
        ignore=shutil.ignore_patterns(
            "__pycache__", ".outlinebake-cache", ".outlinebake-tmp-*", "*.outline.*", "build"
        ),
    )
    for name in ("pyproject.toml", "outlinebake.toml"):
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, d / name)
    return d


def environment() -> dict:
    env = dict(os.environ)
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    env.setdefault("PYTHONHASHSEED", "0")
    env["NO_COLOR"] = "1"
    return env


def run(example: Example, cwd: Path, env: dict) -> tuple[bool, str, float]:
    """Run one block; returns (as expected, what it printed, seconds)."""
    t0 = time.perf_counter()
    # a session of its own, so that a timeout ends the block's whole process group
    proc = subprocess.Popen(
        ["bash", "-e", "-o", "pipefail", "-c", example.code],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=example.timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        out, _ = proc.communicate()
        return False, f"timed out after {example.timeout:g} s\n{out}", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if proc.returncode != example.exit:
        return False, f"exit status {proc.returncode}, expected {example.exit}\n{out}", dt
    return True, out, dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", type=Path, help="Markdown files (default: docs/*.md)")
    ap.add_argument("--list", action="store_true", help="list the marked blocks and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folders")
    ap.add_argument(
        "-j",
        "--jobs",
        type=int,
        default=1,
        help="pages run at a time (default 1; blocks of a page always run in order)",
    )
    ap.add_argument("-v", "--verbose", action="store_true", help="print every block's output")
    args = ap.parse_args(argv)

    files = args.files or sorted(DOCS.glob("*.md"))
    try:
        pages = [(p, extract(p)) for p in files]
    except (OSError, ValueError) as exc:
        print(f"doc_examples: {exc}", file=sys.stderr)
        return 1
    total = sum(len(ex) for _, ex in pages)
    if args.list:
        for _, examples in pages:
            for ex in examples:
                first = ex.code.strip().splitlines()[0] if ex.code.strip() else ""
                print(f"{ex.where}  exit={ex.exit}  {first}")
        print(f"{total} runnable example(s)")
        return 0

    env = environment()
    t_all = time.perf_counter()
    jobs = [(path, examples) for path, examples in pages if examples]
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(run_page, examples, env, args.keep) for _, examples in jobs]
        failed: list[str] = []
        for (_path, examples), fut in zip(jobs, futures):
            results, cwd = fut.result()
            for ex, (ok, out, dt) in zip(examples, results):
                print(f"{'ok  ' if ok else 'FAIL'} {ex.where} ({dt:.1f} s)", flush=True)
                if not ok or args.verbose:
                    print("    " + ex.code.rstrip().replace("\n", "\n    "))
                    print("    --- output:\n    " + out.rstrip().replace("\n", "\n    "))
                if not ok:
                    failed.append(ex.where)
            if args.keep:
                print(f"     kept {cwd}")
    print(
        f"{total - len(failed)} of {total} example(s) ran as expected "
        f"in {time.perf_counter() - t_all:.1f} s"
        + (f"; failed: {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0


def run_page(examples: list[Example], env: dict, keep: bool = False):
    """Run the blocks of one page in order, in one fresh folder (all, also after a failure)."""
    cwd = workdir()
    try:
        return [run(ex, cwd, env) for ex in examples], cwd
    finally:
        if not keep:
            shutil.rmtree(cwd, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
