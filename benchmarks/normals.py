"""Cost of integrated normals + miter offsets against trimesh's vertex normals, in one run.

    python benchmarks/normals.py [--subdivisions 8] [--repeat 3] [--asset PATH] [--cold]
    python benchmarks/normals.py --outline [--subdivisions 8] [--repeat 3] [--stages]

Meshes: trimesh.creation.icosphere(subdivisions=8) (1,310,720 faces), and the real
asset with the most triangles under ../shared/assets that outlinebake.io.read_scene
reads (found by scanning them all; --asset names one instead), as one mesh from
Scene.flattened(). Ours: vertex_offsets(v, f, OffsetOptions(extent=...)) with extent
1% of the bounding-box diagonal: the weld, the deduplicated integrated normals
(Algorithm 2) and the miter offsets. Baseline: `vertex_normals` of a fresh
trimesh.Trimesh(v, f, process=False) (trimesh caches, so every repeat builds a new
one). The NumPy reference (backend="numpy", the implementation before the numba
kernels) is timed in the same run; the three are run in turn, `--repeat` times, so
that a noisy machine slows them alike. Prints medians, the ratio ours / baseline and
the peak memory of ours: what NumPy allocated (tracemalloc; the kernels write into
NumPy arrays, only their small scratch is numba's) and, in a fresh process, the
growth of the resident set (everything). Goal: ratio <= 0.25, peak <= 1.5 GiB.

The kernels are compiled on first use and cached on disk beside outlinebake/core/
kernels/normals.py; the first call below is timed on its own and says whether it compiled or
loaded them from the cache. --cold compiles from scratch (into a temporary cache).

--outline instead times outline_shell(mesh, OutlineOptions(simplify=0.5)) on the
icosphere against fast_simplification.simplify(v, f, target_reduction=0.5) alone (the
two in turn, --repeat times, after one warm-up outline of a small sphere; medians).
The outline is also timed with its kernels forced serial (what bake's pool workers
run), in the same turns; the two must give the same shell and report (asserted). Goal:
ratio <= 3. --stages adds the time of the main steps inside one outline_shell
call (wall clock around the functions of core/outline.py, clearance.py, spatial.py and
topology.py; nested steps count in their
callers too).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

if __name__ == "__main__" and "--cold" in sys.argv:  # before anything imports numba
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="outlinebake-numba-")

import numba
import numpy as np
import trimesh

from outlinebake.core.mesh import Mesh, bbox_diagonal
from outlinebake.core.normals import OffsetOptions, vertex_offsets
from outlinebake.errors import OutlinebakeError
from outlinebake.io import is_mesh_file, read_scene

ASSETS = Path(__file__).resolve().parents[2] / "shared" / "assets"


def timed(fns, repeat: int) -> list[tuple[float, object]]:
    """Median time and last result of each function, running them in turn."""
    times: list[list[float]] = [[] for _ in fns]
    outs: list[object] = [None] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            outs[i] = fn()
            times[i].append(time.perf_counter() - t)
    return [(statistics.median(t), out) for t, out in zip(times, outs)]


def largest_asset(root: Path) -> tuple[Path, Mesh, int]:
    """The file under ``root`` whose flattened scene has the most triangles."""
    best, scanned = None, 0
    for path in sorted(root.rglob("*")):
        if not path.is_file() or not is_mesh_file(path):
            continue
        try:
            mesh = read_scene(path).flattened()
        except OutlinebakeError:
            continue
        scanned += 1
        if best is None or mesh.n_faces > best[1].n_faces:
            best = (path, mesh)
    if best is None:
        raise SystemExit(f"no readable mesh under {root}")
    return best[0], best[1], scanned


def kernel_stats() -> tuple[int, int]:
    """How many kernel signatures were compiled and how many loaded from the disk cache."""
    from outlinebake.core.kernels import normals, weld

    hits = misses = 0
    kernels = {id(k): k for mod in (weld, normals) for k in vars(mod).values()}
    for kernel in kernels.values():
        stats = getattr(kernel, "stats", None)
        if stats is not None and hasattr(stats, "cache_hits"):
            hits += sum(stats.cache_hits.values())
            misses += sum(stats.cache_misses.values())
    return misses, hits


def _rss_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise KeyError(field)


def _rss_child(v: np.ndarray, f: np.ndarray, extent: float, queue) -> None:
    small = trimesh.creation.icosphere(subdivisions=1)  # load the kernels first
    vertex_offsets(np.array(small.vertices), np.array(small.faces), OffsetOptions(extent=0.1))
    Path("/proc/self/clear_refs").write_text("5")  # reset the high-water mark
    before = _rss_kib("VmRSS")
    vertex_offsets(v, f, OffsetOptions(extent=extent))
    queue.put((_rss_kib("VmHWM") - before) * 1024)


def rss_growth(v: np.ndarray, f: np.ndarray, extent: float) -> float | None:
    """Peak growth of the resident set during one call of ours, in a fresh process."""
    if not Path("/proc/self/clear_refs").exists():
        return None
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    p = ctx.Process(target=_rss_child, args=(v, f, extent, queue))
    p.start()
    try:
        return queue.get(timeout=600)
    except Exception:
        return None
    finally:
        p.join()


def bench(name: str, v: np.ndarray, f: np.ndarray, repeat: int) -> None:
    extent = 0.01 * bbox_diagonal(v)
    options = OffsetOptions(extent=extent)
    print(f"mesh: {name}, {len(f):,} faces, {len(v):,} vertices (extent {extent:.4g})")

    def ours():
        return vertex_offsets(v, f, options)

    def reference():
        return vertex_offsets(v, f, options, backend="numpy")

    def baseline():
        return trimesh.Trimesh(v, f, process=False).vertex_normals

    t = time.perf_counter()
    ours()  # warm up (JIT compile or cache load, imports, first-touch allocations)
    first = time.perf_counter() - t
    compiled, loaded = kernel_stats()
    reference()
    (base_t, normals), (ours_t, off), (ref_t, ref) = timed([baseline, ours, reference], repeat)
    assert np.all(np.isfinite(off.offsets)) and len(normals) == len(v)
    diff = float(np.abs(off.offsets - ref.offsets).max(initial=0.0)) / extent

    tracemalloc.start()
    ours()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = rss_growth(v, f, extent)

    n = off.normals
    print(
        f"  first call (so far {compiled} kernels compiled, {loaded} loaded from the cache): "
        f"{first:.3f} s"
    )
    print(f"  trimesh vertex_normals:                 {base_t:8.3f} s")
    print(f"  NumPy reference (backend='numpy'):      {ref_t:8.3f} s  (ratio {ref_t / base_t:.2f})")
    print(f"  outlinebake normals + miter offsets:    {ours_t:8.3f} s")
    print(f"  ratio ours / trimesh:                   {ours_t / base_t:8.2f}  (goal <= 0.25)")
    print(
        f"  speed-up over the NumPy reference:      {ref_t / ours_t:8.2f}x  "
        f"(max offset difference {diff:.1e} extent)"
    )
    print(f"  peak memory of ours (tracemalloc):      {peak / 2**30:8.3f} GiB  (goal <= 1.5)")
    if rss is not None:
        print(f"  peak RSS growth of ours (fresh process):{rss / 2**30:8.3f} GiB")
    print(
        f"  welded vertices {len(n.welded.vertices):,}; several unique normals at "
        f"{int((n.welded_count > 1).sum()):,}; fallbacks {len(n.fallback):,}; "
        f"degenerate faces {len(n.degenerate_faces):,}; clamped {len(off.clamped):,}"
    )


#: steps of an outline timed by --stages (nested ones are inside their callers), wrapped
#: in every module of STAGE_MODULES that holds them
STAGES = (
    "vertex_offsets",
    "Source",
    "simplify_shell",
    "prove",
    "assess",
    "check_verdict",
    "Triangles",
    "self_intersections",
    "winding",
    "closest",
    "ray_winding",
    "boundary_faces",
    "measure_min",
)
STAGE_MODULES = ("outline", "clearance", "spatial", "topology")


def bench_outline(subdivisions: int, repeat: int, stages: bool) -> None:
    import importlib

    import fast_simplification

    from outlinebake.core.outline import OutlineOptions, outline_shell

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh = Mesh(f"icosphere({subdivisions})", np.array(sphere.vertices), np.array(sphere.faces))
    small = trimesh.creation.icosphere(subdivisions=3)
    options = OutlineOptions(simplify=0.5)
    t = time.perf_counter()
    outline_shell(Mesh("warm-up", np.array(small.vertices), np.array(small.faces)), options)
    first = time.perf_counter() - t
    print(
        f"mesh: {mesh.name}, {mesh.n_faces:,} faces; warm-up outline of icosphere(3) "
        f"(kernels compiled or loaded): {first:.3f} s"
    )

    def baseline():
        return fast_simplification.simplify(
            np.array(mesh.vertices), np.array(mesh.faces), target_reduction=0.5
        )

    from outlinebake.core.kernels import parallel as gk

    def ours():
        return outline_shell(mesh, options)

    def serial():
        gk._FORCE = False
        try:
            return outline_shell(mesh, options)
        finally:
            gk._FORCE = None

    serial()  # the serial variants' first use (cache load) out of the timings
    (base_t, _), (ours_t, (shell, rep)), (ser_t, (shell1, rep1)) = timed(
        [baseline, ours, serial], repeat
    )
    assert (
        rep1 == rep
        and np.array_equal(shell1.vertices, shell.vertices)
        and np.array_equal(shell1.faces, shell.faces)
    ), "serial and parallel kernels differ"
    threads = numba.get_num_threads() if gk.parallel_ok() else 1
    print(f"  fast-simplification alone (0.5):        {base_t:8.3f} s")
    print(
        f"  outline_shell(simplify=0.5):            {ours_t:8.3f} s  "
        f"({threads} threads; {rep.faces_out:,} faces, {rep.attempts} shells measured, min "
        f"clearance {rep.min_clearance:.6f} x extent, closed {rep.closed}, "
        f"self-intersections {rep.self_intersections})"
    )
    print(f"  the same, kernels serial:               {ser_t:8.3f} s  (same shell and report)")
    print(
        f"  ratio ours / fast-simplification:       {ours_t / base_t:8.2f}  (goal <= 3; "
        f"serial {ser_t / base_t:.2f})"
    )
    if not stages:
        return
    spent: dict[str, list[float]] = {}
    modules = [importlib.import_module(f"outlinebake.core.{m}") for m in STAGE_MODULES]
    saved = [
        (mod, name, getattr(mod, name)) for mod in modules for name in STAGES if hasattr(mod, name)
    ]

    def wrap(name, fn):
        def timed_fn(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent.setdefault(name, []).append(time.perf_counter() - t0)

        return timed_fn

    for mod, name, fn in saved:
        setattr(mod, name, wrap(name, fn))
    try:
        t = time.perf_counter()
        outline_shell(mesh, options)
        total = time.perf_counter() - t
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)
    print(f"  stages of one more call ({total:.3f} s in all):")
    for name in STAGES:
        if name in spent:
            calls = spent[name]
            print(
                f"    {name:22s} {sum(calls):7.3f} s  ({len(calls)} calls: "
                + ", ".join(f"{x:.3f}" for x in calls)
                + ")"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--asset",
        type=Path,
        default=None,
        help="a mesh file instead of the largest one under ../shared/assets",
    )
    ap.add_argument(
        "--cold",
        action="store_true",
        help="compile the kernels from scratch (into a temporary numba cache) "
        "instead of loading them from the cache",
    )
    ap.add_argument(
        "--outline",
        action="store_true",
        help="time outline_shell (50 %% simplification) against fast-simplification alone instead",
    )
    ap.add_argument(
        "--stages",
        action="store_true",
        help="with --outline: also time the steps inside one outline_shell call",
    )
    args = ap.parse_args()

    if args.outline:
        bench_outline(args.subdivisions, args.repeat, args.stages)
        return
    sphere = trimesh.creation.icosphere(subdivisions=args.subdivisions)
    bench(
        f"icosphere({args.subdivisions})",
        np.array(sphere.vertices),
        np.array(sphere.faces),
        args.repeat,
    )

    if args.asset is not None:
        path, mesh, scanned = args.asset, read_scene(args.asset).flattened(), 1
    elif ASSETS.is_dir():
        path, mesh, scanned = largest_asset(ASSETS)
    else:
        print(f"no assets beside the project ({ASSETS}); skipping the real mesh")
        return
    label = path.relative_to(ASSETS) if path.is_relative_to(ASSETS) else path
    print(f"largest of {scanned} readable asset files: {label}")
    bench(str(label), np.array(mesh.vertices), np.array(mesh.faces), args.repeat)


if __name__ == "__main__":
    main()
