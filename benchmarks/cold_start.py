"""Cold and warm start of the command line: the compiled-kernel cache empty, then full.

    python benchmarks/cold_start.py [--repeat 1] [--jobs N]

Runs, as subprocesses of the ``outlinebake`` on ``sys.path`` (run it from the
repository root, or against an install), each command first with an empty
``NUMBA_CACHE_DIR`` (a fresh install, a CI runner) and then again with the cache
that run left (warm):

* ``check`` of one mesh (examples/assets/spot.obj);
* ``check`` of a 327,680-face icosphere (above the size where check runs its
  compiled proof, so it compiles);
* the README's first command, ``bake examples/ -o OUT`` (with ``--jobs`` if given).

Prints wall times, cold / warm ratios, whether the cold run said it was compiling
(one line on stderr) and the load average (the two cores are shared: compare
runs taken with nothing else running). Goal (issue 12): cold ``check`` of one
mesh <= 2 s, cold README command <= 10 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(cmd: list[str], cache: Path, cwd: Path) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    t = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-m", "outlinebake", *cmd],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
    )
    dt = time.perf_counter() - t
    if res.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr}")
    return dt, res.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=1, help="cold/warm pairs per command")
    ap.add_argument("--jobs", type=int, default=None, help="bake's -j (default: its own)")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp(prefix="outlinebake-cold-"))
    try:
        import trimesh

        big = work / "icosphere7.ply"
        trimesh.creation.icosphere(subdivisions=7).export(big)
        shutil.copytree(ROOT / "examples", work / "examples")
        shutil.copy(ROOT / "pyproject.toml", work / "pyproject.toml")
        bake = ["bake", "examples/", "-o", str(work / "out"), "--force"]
        if args.jobs:
            bake += ["-j", str(args.jobs)]
        commands = {
            "check one mesh (spot.obj)": ["check", "examples/assets/spot.obj"],
            "check 327,680 faces": ["check", str(big)],
            "README: bake examples/": bake,
        }
        print(f"load average before: {os.getloadavg()[0]:.2f} (cores: {os.cpu_count()})")
        print(f"{'command':30s} {'cold s':>8s} {'warm s':>8s} {'cold/warm':>9s}  said")
        for name, cmd in commands.items():
            for _ in range(args.repeat):
                cache = work / f"cache-{time.monotonic_ns()}"
                cold, err = run(cmd, cache, work)
                warm, err2 = run(cmd, cache, work)
                said = "compiling numba kernels" in err
                again = "compiling numba kernels" in err2
                print(
                    f"{name:30s} {cold:8.2f} {warm:8.2f} {cold / warm:9.2f}  "
                    f"{'yes' if said else 'no'}{' (warm too!)' if again else ''}"
                )
        print(f"load average after: {os.getloadavg()[0]:.2f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
