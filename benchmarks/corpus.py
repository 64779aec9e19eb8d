"""`bake` on real content: every asset of ../shared/assets with default settings.

    python benchmarks/corpus.py [--assets ../shared/assets] [--jobs 1,2] [--json out.json]

Baseline, measured in the same run: reading every file and running
fast-simplification (50 %) on each of its meshes, which is the least a baker
must do. Then ``bake`` of the same files, no cache, once per ``--jobs`` value.
Prints per setting the time and the ratio to the baseline (goal: <= 4), the
meshes by rung of the outline ladder (shell, repaired, slabs, wrap, none),
the outline faces over the source faces (goal: <= 3), the smallest clearance
and the assets over 1 s per 10k faces (goal: none; from the -j 1 run).

The -j 1 run also times the steps of the bake (reading, the check, the rungs'
steps: shell or slabs, the border bound, repair, the certification of
repaired shells and wraps, the wrap's convex test, offset union, alpha wrap, extrusion,
simplification and closed check; merging coplanar faces; the self-AO bake; writing), each step's own
time without the steps it calls, with timers put around those functions for
the run (``--no-steps``: without them).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from outlinebake.bake import bake, discover_sources
from outlinebake.io import read_scene

#: (module, function, step name): the functions the -j 1 run times
STEPS = (
    ("outlinebake.bake", "read_scene", "read"),
    ("outlinebake.bake", "check_scene", "check"),
    ("outlinebake.core.regions", "mesh_outline", "shell or slabs"),
    ("outlinebake.core.ladder", "fill_area_bound", "border bound"),
    ("outlinebake.core.repair", "repair_mesh", "repair"),
    ("outlinebake.core.wrap", "_convex", "wrap: convex test"),
    ("outlinebake.core.wrap", "hull_wrap", "wrap: hull"),
    ("outlinebake.core.wrap", "_hull_clearance", "wrap: hull"),
    ("outlinebake.core.wrap", "_alpha_wrap", "wrap: alpha wrap (CGAL)"),
    ("outlinebake.core.offset_union", "offset_union", "wrap: offset union (manifold3d)"),
    ("outlinebake.core.wrap", "_extrude", "wrap: extrude"),
    ("outlinebake.core.wrap", "source_surface", "certify (wrap, repaired)"),
    ("outlinebake.core.wrap", "certify_clearance", "certify (wrap, repaired)"),
    ("outlinebake.core.outline", "simplify_shell", "simplify (any rung)"),
    ("outlinebake.core.topology", "check_verdict", "closed check (any rung)"),
    ("outlinebake.core.scene_outline", "merge_coplanar", "merge coplanar faces (any rung)"),
    ("outlinebake.bake", "mesh_self_ao", "self-ao bake"),
    ("outlinebake.bake", "_write_outputs", "write"),
)


class StepTimer:
    """Timers around the functions of :data:`STEPS` (in this process), each step's
    own time: a step called inside another is taken off the caller's."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = collections.defaultdict(float)
        self.calls: collections.Counter = collections.Counter()
        self._stack: list[list[float]] = []
        self._undo: list[tuple[object, str, object]] = []

    def start(self) -> None:
        import importlib

        for mod_name, fn_name, step in STEPS:
            mod = importlib.import_module(mod_name)
            fn = getattr(mod, fn_name)
            self._undo.append((mod, fn_name, fn))
            setattr(mod, fn_name, self._timed(fn, step))

    def stop(self) -> None:
        for mod, fn_name, fn in reversed(self._undo):
            setattr(mod, fn_name, fn)

    def _timed(self, fn, step: str):
        def timed(*args, **kwargs):
            self._stack.append([0.0])
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                s = time.perf_counter() - t
                inner = self._stack.pop()[0]
                self.seconds[step] += s - inner
                self.calls[step] += 1
                if self._stack:
                    self._stack[-1][0] += s

        return timed


def baseline(files: list[Path]) -> tuple[float, int]:
    import fast_simplification

    t = time.perf_counter()
    faces = 0
    for f in files:
        for m in read_scene(f).meshes:
            faces += m.n_faces
            if m.n_faces >= 4:
                fast_simplification.simplify(
                    np.array(m.vertices, np.float64, order="C"),
                    np.array(m.faces, np.int64, order="C"),
                    target_reduction=0.5,
                )
    return time.perf_counter() - t, faces


def main() -> int:
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--assets", type=Path, default=here.parent.parent / "shared" / "assets")
    ap.add_argument("--jobs", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--json", type=Path, help="write every figure here")
    ap.add_argument("--no-steps", action="store_true", help="no step timers in the -j 1 run")
    args = ap.parse_args()
    if not args.assets.is_dir():
        print(f"no assets at {args.assets}", file=sys.stderr)
        return 2
    # one small bake first: the compiled kernels load (or compile) once per process,
    # which the first asset of a run would otherwise carry
    with tempfile.TemporaryDirectory(prefix="outlinebake-warm-") as warm:
        warm_src = Path(warm) / "quad.obj"
        warm_src.write_text(
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"
            "v 0 0 1\nv 1 0 1\nv 0 1 1\nv 0 0 2\n"
            "f 5 7 6\nf 5 6 8\nf 5 8 7\nf 6 7 8\n"
        )
        bake([warm_src], out_dir=Path(warm) / "out", force=True)
    pairs, problems = discover_sources([args.assets])
    files = [p for p, _ in pairs]
    print(f"{len(files)} files under {args.assets} ({len(problems)} not readable)")
    base_s, faces = baseline(files)
    print(f"baseline (read + fast-simplification): {base_s:.2f} s for {faces:,} faces")
    figures: dict = {"files": len(files), "faces": faces, "baseline_s": base_s, "runs": {}}
    for jobs in [int(j) for j in args.jobs.split(",")]:
        timer = StepTimer()
        with tempfile.TemporaryDirectory(prefix="outlinebake-corpus-") as out:
            if jobs == 1 and not args.no_steps:
                timer.start()
            try:
                t = time.perf_counter()
                run = bake(
                    [args.assets],
                    out_dir=out,
                    workers=jobs,
                    force=True,
                    cache_dir=Path(out) / "cache",
                )
                s = time.perf_counter() - t
            finally:
                timer.stop()
        rungs = collections.Counter(
            m.get("rung", m.get("kind")) for r in run.results for m in r.meshes
        )
        faces_in = sum(r.faces_in for r in run.results)
        faces_out = sum(r.faces_out for r in run.results)
        merged = sum(m.get("merged_faces", 0) for r in run.results for m in r.meshes)
        clear = [
            m["clearance"] for r in run.results for m in r.meshes if m.get("clearance") is not None
        ]
        slow = sorted(
            (
                (r.seconds / max(r.faces_in, 1) * 1e4, r.source, r.seconds, r.faces_in)
                for r in run.results
                if r.status == "built"
            ),
            reverse=True,
        )
        over = [x for x in slow if x[0] > 1.0 and x[2] > 0.2]
        built = sum(r.status == "built" for r in run.results)
        print(
            f"\n-j {jobs}: {s:.2f} s, {s / base_s:.2f}x the baseline; files built {built} "
            f"of {len(run.results)}; meshes {sum(rungs.values())}: "
            + ", ".join(f"{k} {v}" for k, v in sorted(rungs.items()))
        )
        print(
            f"  outline faces {faces_out:,} / source {faces_in:,} = "
            f"{faces_out / max(faces_in, 1):.2f}x ({(faces_out + merged) / max(faces_in, 1):.2f}x "
            f"before merging coplanar faces); smallest clearance "
            f"{min(clear) if clear else float('nan'):.3f} x extent, "
            f"{sum(c < 0.25 for c in clear)} meshes under 0.25"
        )
        by_rung: dict = collections.defaultdict(lambda: [0, 0.0, 0])
        for r in run.results:
            for m in r.meshes:
                b = by_rung[m.get("rung", m.get("kind"))]
                b[0] += 1
                b[1] += m.get("seconds", 0.0)
                b[2] += m.get("faces_in", 0)
        if jobs == 1:
            print(
                "  outline time by rung (s, meshes, faces): "
                + ", ".join(
                    f"{k} {v[1]:.1f} s / {v[0]} / {v[2]:,}" for k, v in sorted(by_rung.items())
                )
            )
            if timer.seconds:
                total = sum(timer.seconds.values())
                print(f"  steps (own time, s; {total:.1f} s of {s:.1f} s timed):")
                for step, sec in sorted(timer.seconds.items(), key=lambda x: -x[1]):
                    print(f"    {sec:7.2f} s  {timer.calls[step]:6,} calls  {step}")
            print(
                f"  assets over 1 s per 10k faces: {sum(x[0] > 1.0 for x in slow)}; "
                f"of them over 0.2 s: {len(over)}"
            )
            for per, src, sec, n in slow[:5]:
                print(f"    {per:6.2f} s/10k  {sec:6.2f} s  {n:7,} faces  {Path(src).name}")
            print("  slowest assets:")
            for per, src, sec, n in sorted(slow, key=lambda x: -x[2])[:5]:
                print(f"    {sec:6.2f} s  {per:6.2f} s/10k  {n:7,} faces  {Path(src).name}")
        for r in run.results:
            if r.status == "failed":
                print(f"  FAILED {r.source}: {r.error}")
        figures["runs"][str(jobs)] = {
            "seconds": s,
            "ratio": s / base_s,
            "built": built,
            "assets": len(run.results),
            "rungs": dict(rungs),
            "faces_in": faces_in,
            "faces_out": faces_out,
            "min_clearance": min(clear) if clear else None,
            "by_rung": {
                k: {"meshes": v[0], "seconds": v[1], "faces": v[2]} for k, v in by_rung.items()
            },
            "steps": {k: {"seconds": v, "calls": timer.calls[k]} for k, v in timer.seconds.items()},
            "per_asset": [
                {"s_per_10k": a, "source": b, "seconds": c, "faces": d} for a, b, c, d in slow
            ],
        }
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
