"""Cost of `check` against trimesh's own closedness test, on the same mesh, in one run.

    python benchmarks/check.py [--subdivisions 8] [--repeat 3]

Mesh: trimesh.creation.icosphere(subdivisions=8) (1,310,720 faces). Baseline:
a fresh trimesh.Trimesh(process=False) and `is_watertight` +
`is_winding_consistent` (trimesh caches, so every repeat builds a new one).
Prints medians, the ratio check / baseline, the peak memory that numpy
allocated during check (tracemalloc), and the opt-in self-intersection rule
measured separately. Goal (issue 2): ratio <= 1.5, peak < 2 GiB.
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc

import numpy as np
import trimesh

from outlinebake.core.check import CheckOptions, check_mesh
from outlinebake.core.mesh import Mesh


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    sphere = trimesh.creation.icosphere(subdivisions=args.subdivisions)
    v, f = np.array(sphere.vertices), np.array(sphere.faces)
    mesh = Mesh("icosphere", v, f)
    print(f"mesh: icosphere({args.subdivisions}), {len(f):,} faces, {len(v):,} vertices")

    def baseline():
        t = trimesh.Trimesh(v, f, process=False)
        return t.is_watertight and t.is_winding_consistent

    check_mesh(mesh)  # warm up imports (scipy.sparse)
    base_t, ok = timed(baseline, args.repeat)
    check_t, report = timed(lambda: check_mesh(mesh), args.repeat)
    assert ok and report.findings == (), report.findings

    tracemalloc.start()
    check_mesh(mesh)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    si_t, si_report = timed(lambda: check_mesh(mesh, CheckOptions(self_intersections=True)), 1)
    print(f"trimesh is_watertight + is_winding_consistent: {base_t:8.3f} s")
    print(f"outlinebake check (default rules):            {check_t:8.3f} s")
    print(f"ratio check / trimesh:                        {check_t / base_t:8.2f}  (goal <= 1.5)")
    print(f"peak memory of check (tracemalloc):           {peak / 2**30:8.2f} GiB  (goal < 2)")
    print(
        f"check with --self-intersections:              {si_t:8.3f} s "
        f"(ratio {si_t / base_t:.2f}; findings: {[x.code for x in si_report.findings]})"
    )


if __name__ == "__main__":
    main()
