"""Cost of integrated normals + miter offsets against trimesh's vertex normals, in one run.

    python benchmarks/normals.py [--subdivisions 8] [--repeat 3] [--asset PATH]

Meshes: trimesh.creation.icosphere(subdivisions=8) (1,310,720 faces), and the real
asset with the most triangles under ../shared/assets that outlinebake.io.read_scene
reads (found by scanning them all; --asset names one instead), as one mesh from
Scene.flattened(). Ours: vertex_offsets(v, f, OffsetOptions(extent=...)) with extent
1% of the bounding-box diagonal: the weld, the deduplicated integrated normals
(Algorithm 2) and the miter offsets. Baseline: `vertex_normals` of a fresh
trimesh.Trimesh(v, f, process=False) (trimesh caches, so every repeat builds a new
one). Prints medians, the ratio ours / baseline and the peak memory that numpy
allocated during ours (tracemalloc). Goal: ratio <= 0.25, peak <= 1.5 GiB.
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc
from pathlib import Path

import numpy as np
import trimesh

from outlinebake.core.mesh import Mesh, bbox_diagonal
from outlinebake.core.normals import OffsetOptions, vertex_offsets
from outlinebake.errors import OutlinebakeError
from outlinebake.io import is_mesh_file, read_scene

ASSETS = Path(__file__).resolve().parents[2] / "shared" / "assets"


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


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


def bench(name: str, v: np.ndarray, f: np.ndarray, repeat: int) -> None:
    extent = 0.01 * bbox_diagonal(v)
    options = OffsetOptions(extent=extent)
    print(f"mesh: {name}, {len(f):,} faces, {len(v):,} vertices (extent {extent:.4g})")

    def ours():
        return vertex_offsets(v, f, options)

    def baseline():
        return trimesh.Trimesh(v, f, process=False).vertex_normals

    ours()  # warm up (imports, first-touch allocations)
    base_t, normals = timed(baseline, repeat)
    ours_t, off = timed(ours, repeat)
    assert np.all(np.isfinite(off.offsets)) and len(normals) == len(v)

    tracemalloc.start()
    ours()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    n = off.normals
    print(f"  trimesh vertex_normals:                 {base_t:8.3f} s")
    print(f"  outlinebake normals + miter offsets:    {ours_t:8.3f} s")
    print(f"  ratio ours / trimesh:                   {ours_t / base_t:8.2f}  (goal <= 0.25)")
    print(f"  peak memory of ours (tracemalloc):      {peak / 2**30:8.3f} GiB  (goal <= 1.5)")
    print(f"  welded vertices {len(n.welded.vertices):,}; several unique normals at "
          f"{int((n.welded_count > 1).sum()):,}; fallbacks {len(n.fallback):,}; "
          f"degenerate faces {len(n.degenerate_faces):,}; clamped {len(off.clamped):,}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--asset", type=Path, default=None,
                    help="a mesh file instead of the largest one under ../shared/assets")
    args = ap.parse_args()

    sphere = trimesh.creation.icosphere(subdivisions=args.subdivisions)
    bench(f"icosphere({args.subdivisions})", np.array(sphere.vertices),
          np.array(sphere.faces), args.repeat)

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
