"""`bake` on large assets that are not clean closed meshes, each against reading it and
running fast-simplification on it, in the same run.

    python benchmarks/large_open.py [--only NAME,...] [--repeat 1] [--json out.json]

The corpus (``benchmarks/corpus.py``) holds few large meshes, and those are closed;
assets a studio sends are also large scans with holes, open terrain, foliage cards,
triangle soup, meshes whose closed parts cross each other, and files of a thousand
small props. This generates one of each (seeded, into a temporary folder) and bakes
each alone with default settings, one worker, no cache, the kernels loaded by a warm
bake first. Per asset it prints the outline rung, the bake's seconds, the baseline's,
their ratio and the seconds per 10k faces (issue 13's goal: no asset over 1 s per 10k
faces), and the bake's own time by step (as ``corpus.py`` times them).

The assets:

* ``scan``: an icosphere of 327k faces with its top cut off (one hole, 2k border edges):
  repair closes it, and the repaired shell is certified against the open source;
* ``terrain``: a 500 x 500 height field (498k faces), open: a wrap;
* ``soup``: 20k small random triangles (no two share a vertex): a wrap;
* ``foliage``: 5,000 loose quads (10k faces) in one mesh: a wrap;
* ``crossing``: two closed icospheres of 82k faces each in one mesh, overlapping;
* ``stacked``: a closed torus of 120k faces with 3,000 faces stacked twice: repair;
* ``props``: one glTF file of 1,500 boxes (a third without their top), 17k faces.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from outlinebake.bake import bake
from outlinebake.io import read_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
from corpus import StepTimer, baseline  # noqa: E402


def _grid(n: int, size: float, rng) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    z = 3 * np.sin(x / 7) * np.cos(y / 9) + rng.normal(0, 0.05, x.shape)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return np.c_[x.ravel(), y.ravel(), z.ravel()], np.r_[np.c_[a, b, d], np.c_[a, d, c]]


def make_assets(folder: Path) -> dict[str, Path]:
    """Write the module docstring's assets into ``folder``; their paths by name."""
    import trimesh

    rng = np.random.default_rng(13)
    out: dict[str, Path] = {}

    def save(name: str, mesh_or_scene, ext: str = "ply") -> None:
        out[name] = folder / f"{name}.{ext}"
        mesh_or_scene.export(out[name])

    s = trimesh.creation.icosphere(7)
    top = s.triangles_center[:, 2] >= 0.9
    save("scan", trimesh.Trimesh(s.vertices, s.faces[~top], process=False))
    v, f = _grid(500, 100.0, rng)
    save("terrain", trimesh.Trimesh(v, f, process=False))
    t = rng.random((20000, 3, 3)) * 10
    t = t[:, :1] + (t - t[:, :1]) * 0.05
    save("soup", trimesh.Trimesh(t.reshape(-1, 3), np.arange(60000).reshape(-1, 3), process=False))
    n = 5000
    c = rng.uniform(0, 20, (n, 3))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    w = np.cross(u, rng.normal(size=(n, 3)))
    w /= np.linalg.norm(w, axis=1)[:, None]
    q = np.stack([c - 0.3 * u - 0.3 * w, c + 0.3 * u - 0.3 * w, c + 0.3 * u + 0.3 * w,
                  c - 0.3 * u + 0.3 * w], 1).reshape(-1, 3)  # fmt: skip
    i = np.arange(n)[:, None] * 4
    cards = np.concatenate([i + [0, 1, 2], i + [0, 2, 3]])
    save("foliage", trimesh.Trimesh(q, cards, process=False))
    a = trimesh.creation.icosphere(6)
    b = a.copy()
    b.apply_translation([1.2, 0, 0])
    save("crossing", trimesh.util.concatenate([a, b]))
    tor = trimesh.creation.torus(
        major_radius=5, minor_radius=1.5, major_sections=300, minor_sections=200
    )
    save(
        "stacked",
        trimesh.Trimesh(tor.vertices, np.concatenate([tor.faces, tor.faces[:3000]]), process=False),
    )
    scene = trimesh.Scene()
    for k in range(1500):
        box = trimesh.creation.box(extents=rng.uniform(1, 5, 3))
        if k % 3 == 0:
            box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)
        box.apply_translation(rng.uniform(0, 300, 3) * [1, 1, 0])
        scene.add_geometry(box, node_name=f"prop{k}", geom_name=f"prop{k}")
    save("props", scene, "glb")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", help="comma-separated asset names (default: all)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each (medians are printed)")
    ap.add_argument("--json", type=Path, help="write every figure here")
    args = ap.parse_args()
    figures: dict = {}
    with tempfile.TemporaryDirectory(prefix="outlinebake-large-") as tmp:
        folder = Path(tmp)
        assets = make_assets(folder)
        if args.only:
            wanted = args.only.split(",")
            unknown = sorted(set(wanted) - set(assets))
            if unknown:
                print(f"unknown assets {unknown}; there are {sorted(assets)}", file=sys.stderr)
                return 2
            assets = {k: v for k, v in assets.items() if k in wanted}
        # the kernels load (or compile) once per process: a warm bake of every asset kind
        # would take as long as the run, so one small wrapped and one repaired mesh
        warm = folder / "warm.obj"
        warm.write_text(
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
            "f 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\nf 5 6 7\n"
        )
        bake([warm], out_dir=folder / "warm-out", force=True, workers=1)
        print(
            f"{'asset':<10} {'faces':>8} {'meshes':>6}  {'rungs':<24} {'bake s':>7} "
            f"{'base s':>7} {'ratio':>6} {'s/10k':>6}"
        )
        for name, path in assets.items():
            base_s, bake_s, steps = [], [], StepTimer()
            for _ in range(args.repeat):
                base_s.append(baseline([path])[0])
                steps.start()
                try:
                    t = time.perf_counter()
                    run = bake(
                        [path],
                        out_dir=folder / f"{name}-out",
                        force=True,
                        workers=1,
                        cache_dir=folder / "cache",
                    )
                    bake_s.append(time.perf_counter() - t)
                finally:
                    steps.stop()
            res = run.results[0]
            rungs: dict[str, int] = {}
            for m in res.meshes:
                key = str(m.get("rung", m.get("kind")))
                rungs[key] = rungs.get(key, 0) + 1
            b, s = statistics.median(base_s), statistics.median(bake_s)
            faces = res.faces_in
            n_meshes = len(read_scene(path).meshes)
            rung_text = ", ".join(f"{k} {v}" for k, v in sorted(rungs.items()))
            print(
                f"{name:<10} {faces:>8,} {n_meshes:>6}  {rung_text:<24} {s:>7.2f} {b:>7.2f} "
                f"{s / b:>6.1f} {s / max(faces, 1) * 1e4:>6.2f}   ({res.status})"
            )
            top = sorted(steps.seconds.items(), key=lambda x: -x[1])[:4]
            print("           steps: " + ", ".join(f"{k} {v / args.repeat:.2f} s" for k, v in top))
            figures[name] = {
                "faces": faces,
                "meshes": n_meshes,
                "rungs": rungs,
                "status": res.status,
                "bake_s": s,
                "baseline_s": b,
                "ratio": s / b,
                "s_per_10k": s / max(faces, 1) * 1e4,
                "steps": {k: v / args.repeat for k, v in steps.seconds.items()},
            }
    over = [k for k, v in figures.items() if v["s_per_10k"] > 1.0]
    print(f"over 1 s per 10k faces: {', '.join(over) if over else 'none'}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
