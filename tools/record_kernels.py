"""Record the numba kernels a default bake compiles, with their signatures.

    python tools/record_kernels.py [--check]

Writes ``outlinebake/core/kernel_signatures.json``: the kernels called from Python
(not those only called from other kernels, which compile with their callers), in
the order a cold bake first compiles them, each with the numba types of its
arguments. A bake with several workers uses it on a cold start to share the
compile out over its workers (``core/_jit.py``: ``cold_shares``, ``precompile``).

What it bakes, in a child process with an empty ``NUMBA_CACHE_DIR`` and the pool
workers' serial kernels: the bundled examples (closed shells, slabs), and small
synthetic meshes for the ladder's other rungs (a box with a missing face: repair;
a folded open sheet: the wrap). ``--check`` compares instead of writing (exit 1
when the file is out of date).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "outlinebake" / "core" / "kernel_signatures.json"


def _synthetic(folder: Path) -> None:
    """An open box (a cube without one side: repair closes it) and a zig-zag sheet
    (open, no volume: the wrap), as OBJ files in ``folder``."""
    import numpy as np
    import trimesh

    box = trimesh.creation.box()
    box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)
    x = np.repeat(np.arange(9) * 0.5, 2)
    v = np.column_stack([x, np.tile([0.0, 2.0], 9), np.repeat(0.4 * (np.arange(9) % 2), 2)])
    i = 2 * np.arange(8)[:, None]
    f = np.vstack([np.hstack([i, i + 2, i + 1]), np.hstack([i + 1, i + 2, i + 3])])
    box.export(folder / "open_box.obj")
    trimesh.Trimesh(v, f, process=False).export(folder / "sheet.obj")


def _child(out: str) -> None:
    """Runs in the child: bake with a listener on numba's compile events."""
    from numba.core import event

    from outlinebake.bake import _pool_worker_start, bake

    entries, depth = [], [0]

    class Listener(event.Listener):
        def on_start(self, ev):
            depth[0] += 1
            d = ev.data["dispatcher"]
            mod = getattr(d.py_func, "__module__", "")
            if depth[0] == 1 and mod.startswith("outlinebake."):
                entries.append(
                    {
                        "module": mod,
                        "kernel": d.py_func.__qualname__,
                        "args": [repr(t) for t in ev.data["args"]],
                    }
                )

        def on_end(self, ev):
            depth[0] -= 1

    event.register("numba:compile", Listener())
    _pool_worker_start()  # the serial kernels, as in a bake's pool worker
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "synthetic"
        folder.mkdir()
        _synthetic(folder)
        for source in (ROOT / "examples", folder):
            bake([source], out_dir=Path(tmp) / "out", workers=1, force=True)
    seen, unique = set(), []
    for e in entries:
        key = (e["module"], e["kernel"], tuple(e["args"]))
        if key not in seen:
            seen.add(key)
            unique.append(e)
    with open(out, "w", encoding="utf-8") as fh:
        json.dump({"kernels": unique}, fh, indent=1)
        fh.write("\n")


def record() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "kernels.json")
        env = dict(
            os.environ,
            NUMBA_CACHE_DIR=os.path.join(tmp, "numba"),
            PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        )
        subprocess.run([sys.executable, __file__, "--child", out], check=True, env=env, cwd=ROOT)
        return Path(out).read_text(encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare, do not write")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        _child(a.child)
        return 0
    text = record()
    if a.check:
        same = OUT.exists() and OUT.read_text(encoding="utf-8") == text
        print(f"{OUT.relative_to(ROOT)} is {'up to date' if same else 'out of date'}")
        return 0 if same else 1
    OUT.write_text(text, encoding="utf-8")
    n = len(json.loads(text)["kernels"])
    print(f"wrote {OUT.relative_to(ROOT)}: {n} kernels")
    return 0


if __name__ == "__main__":
    sys.exit(main())
