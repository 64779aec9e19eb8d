"""Throughput of `bake`: 200 small assets with 1 and 2 workers and a cached rerun, and one
1 M-face asset against loading it plus fast-simplification alone, all in one run.

    python benchmarks/bake.py [--assets 200] [--big-subdivisions 8] [--big-repeat 3]

Assets are generated (icospheres and boxes of a few thousand faces, written
as .glb) into a temporary folder. Goals (issue 4): -j 2 at least 1.7x faster
than -j 1; the cached rerun under 5 % of the first run; the 1 M-face asset
(check, normals, shell, 50 % simplification, both side-cars) under 4x the time
of loading it and running fast-simplification alone. The 1 M-face asset is baked
in-process (-j 1), where the outline kernels use numba's threads
(core/kernels/parallel.parallel_ok), and once more with them forced serial, as in a
pool worker (-j 2 and more); the baseline and the two bakes run in turn,
--big-repeat times, and the medians are compared.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
import trimesh

from outlinebake.bake import bake
from outlinebake.core.mesh import Mesh, Scene
from outlinebake.core.outline import OutlineOptions
from outlinebake.io import read_scene, write_scene


def make_assets(folder: Path, n: int) -> int:
    rng = np.random.default_rng(7)
    faces = 0
    for i in range(n):
        if i % 2:
            m = trimesh.creation.icosphere(subdivisions=int(rng.integers(3, 5)))
        else:
            m = trimesh.creation.capsule(
                height=float(rng.uniform(0.5, 2)), radius=0.4, count=[int(rng.integers(24, 48))] * 2
            )
        v = np.asarray(m.vertices) * rng.uniform(0.5, 3) + rng.uniform(-50, 50, 3)
        mesh = Mesh(f"asset_{i:03d}", v, np.asarray(m.faces))
        faces += mesh.n_faces
        write_scene(folder / f"asset_{i:03d}.glb", Scene.single(mesh))
    return faces


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--assets", type=int, default=200)
    ap.add_argument("--big-subdivisions", type=int, default=8)
    ap.add_argument(
        "--big-repeat", type=int, default=3, help="runs of the 1 M-face comparison (medians)"
    )
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.assets:  # --assets 0: only the 1 M-face comparison
            src = tmp / "src"
            src.mkdir()
            faces = make_assets(src, args.assets)
            print(f"{args.assets} assets, {faces:,} faces in all ({faces // args.assets:,} each)")
            t1, r1 = timed(lambda: bake([src], out_dir=tmp / "j1", workers=1))
            t2, r2 = timed(lambda: bake([src], out_dir=tmp / "j2", workers=2))
            tc, rc = timed(lambda: bake([src], out_dir=tmp / "j1", workers=1))
            assert not r1.failed and not r2.failed, [r.error for r in r1.failed + r2.failed]
            assert {r.status for r in rc.results} == {"cached"}
            print(f"bake -j 1:          {t1:8.2f} s")
            print(f"bake -j 2:          {t2:8.2f} s   speed-up {t1 / t2:.2f}x  (goal >= 1.7)")
            print(
                f"cached rerun -j 1:  {tc:8.2f} s   {100 * tc / t1:.1f} % of the first run "
                "(goal < 5 %)"
            )

        big = trimesh.creation.icosphere(subdivisions=args.big_subdivisions)
        big_path = tmp / "big" / "big.glb"
        big_path.parent.mkdir()
        write_scene(big_path, Scene.single(Mesh("big", big.vertices, big.faces)))
        import fast_simplification

        def load_and_simplify():
            m = read_scene(big_path).meshes[0]
            return fast_simplification.simplify(
                m.vertices.astype(np.float32), m.faces.astype(np.int32), target_reduction=0.5
            )

        from outlinebake.core.kernels import parallel as gk

        def bake_big(out: str, serial: bool):
            gk._FORCE = False if serial else None
            try:
                return bake(
                    [big_path],
                    out_dir=tmp / out,
                    workers=1,
                    force=True,
                    outline_options=OutlineOptions(simplify=0.5),
                )
            finally:
                gk._FORCE = None

        # the three in turn, --big-repeat times (medians), so that a noisy machine
        # slows them alike
        times: dict[str, list[float]] = {"base": [], "bake": [], "serial": []}
        for _ in range(args.big_repeat):
            times["base"].append(timed(load_and_simplify)[0])
            t, rb = timed(lambda: bake_big("bigout", False))
            assert not rb.failed, rb.failed[0].error
            times["bake"].append(t)
            t, rs = timed(lambda: bake_big("bigser", True))
            assert not rs.failed, rs.failed[0].error
            times["serial"].append(t)
        tb_base, tb, ts = (statistics.median(times[k]) for k in ("base", "bake", "serial"))
        print(
            "  runs: "
            + "; ".join(f"{k} " + " ".join(f"{t:.2f}" for t in v) for k, v in times.items())
        )
        m = rb.results[0].meshes[0]
        print(f"1 M-face asset ({m['faces_in']:,} -> {m['faces_out']:,} faces):")
        print(f"  load + fast-simplification alone: {tb_base:8.2f} s")
        threads = numba.get_num_threads() if gk.parallel_ok() else 1
        print(
            f"  bake (check, normals, shell, 50 % simplify, glb + usda): {tb:8.2f} s   "
            f"ratio {tb / tb_base:.2f}  (goal < 4; outline kernels on {threads} threads)"
        )
        print(
            f"  the same, outline kernels serial:                       {ts:8.2f} s   "
            f"ratio {ts / tb_base:.2f}"
        )


if __name__ == "__main__":
    main()
