"""What concave creases cost and find: --concave ignore, split and bake on interior scenes.

    python benchmarks/concave.py [--size 1080x720] [--repeat 5] [--scenes PATH ...]

For each scene and mode, in one run: the whole `bake` of the asset (check,
outlines, for `bake` also the ray-traced per-vertex AO, both side-cars) as
preprocessing time, the outline triangles placed, the counting and masked-AO
pass times (median over --repeat frames) and the mask's recall against
ray-traced AO of the scene (AO < 0.9) and against full AO, rendered with the
side-car the bake wrote (baked with the AO radius as extent, as the in-memory
outlines of preview and verify are). Goal (issue 6): split at least doubles the recall of
ignore on the corridor-like scene while its outline triangles stay <= 3x the
source's. The `bake` mode's mask is the single outline's; its own creases are
in the baked AO instead, which this table does not render.

Scenes: the procedural corridor and room with a crate (outlinebake.render.scenes),
examples/scenes/temple.glb and corridor.glb, and the Recast level from
../shared/assets when it is there.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from outlinebake.bake import bake, sidecar_stem
from outlinebake.core.outline import OutlineOptions
from outlinebake.core.regions import ConcaveOptions
from outlinebake.io import read_scene, write_scene
from outlinebake.io.sidecars import load_outlines
from outlinebake.render import RenderOptions
from outlinebake.render.camera import auto_views
from outlinebake.render.reference import has_embree
from outlinebake.render.scenes import box_room, corridor
from outlinebake.render.verify import VerifyOptions, ao_radius, verify

ROOT = Path(__file__).resolve().parents[1]


def placed(scene) -> int:
    return int(sum(scene.meshes[n.mesh].n_faces for n in scene.nodes if n.mesh is not None))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="1080x720")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--views", type=int, default=1)
    ap.add_argument("--scenes", nargs="*", default=None)
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    tmp = Path(tempfile.mkdtemp(prefix="concave-bench-"))
    sources = []
    for name, make in (
        ("corridor (procedural)", corridor),
        ("room with a crate", lambda: box_room(crate=True)),
    ):
        p = tmp / (name.split(" ")[0] + ("_crate" if "crate" in name else "") + ".glb")
        write_scene(p, make())
        sources.append((name, p))
    extra = (
        args.scenes
        if args.scenes is not None
        else [
            str(ROOT / "examples" / "scenes" / "temple.glb"),
            str(ROOT / "examples" / "scenes" / "corridor.glb"),
            str(ROOT.parent / "shared" / "assets" / "a_recast_nav_test" / "nav_test.obj"),
        ]
    )
    sources += [(Path(s).name, Path(s)) for s in extra if Path(s).exists()]
    render = RenderOptions(width=w, height=h)
    modes = ["ignore", "split", "bake"] if has_embree() else ["ignore", "split"]
    print(
        f"{w}x{h}, median of {args.repeat} frames; recall against ray-traced AO "
        f"{'(embreex)' if has_embree() else '(not installed: against full AO only)'}"
    )
    print(
        "| scene | mode | preprocessing s | triangles | outline triangles | x source | "
        "count ms | masked AO ms | full AO ms | recall RT | recall full AO | coverage |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    results = {}
    for name, src in sources:
        scene = read_scene(src)
        radius = ao_radius(scene, render)
        cams = auto_views(scene, args.views, aspect=w / h)
        ref_cache: dict = {}
        for mode in modes:
            out = tmp / f"out_{mode}"
            t0 = time.perf_counter()
            run = bake(
                [src],
                out_dir=out,
                cache_dir=tmp / f"cache_{mode}",
                force=True,
                mesh_class="auto",
                concave_options=ConcaveOptions(mode=mode),
                outline_options=OutlineOptions(extent=radius),
            )
            prep = time.perf_counter() - t0
            r = run.results[0]
            if r.status != "built":
                print(f"| {name} | {mode} | failed: {r.error} |")
                continue
            outlines = load_outlines(out / f"{sidecar_stem(src)}.outline.glb")
            rep = verify(
                scene,
                outlines,
                render=render,
                cameras=cams,
                options=VerifyOptions(
                    views=args.views,
                    repeat=args.repeat,
                    reference=has_embree(),
                    reference_samples=32,
                    geometric_samples=0,
                ),
                reference_cache=ref_cache,
            )
            o = rep.overall
            p = {
                k: np.median([v.passes[k]["ms"] for v in rep.views])
                for k in ("count", "masked_ao", "full_ao")
            }
            rt = o.get("reference", {}).get("mask", {}).get("recall", float("nan"))
            tri, otri = placed(scene), placed(outlines)
            results[(name, mode)] = (rt, o["mask"]["recall"], tri, otri)
            print(
                f"| {name} | {mode} | {prep:.2f} | {tri:,} | {otri:,} | {otri / tri:.2f} | "
                f"{p['count']:.2f} | {p['masked_ao']:.2f} | {p['full_ao']:.2f} | {rt:.3f} | "
                f"{o['mask']['recall']:.3f} | {o['mask']['coverage_pixels']:.1%} |",
                flush=True,
            )
    for name, _ in sources:
        if (name, "ignore") in results and (name, "split") in results:
            ri, rs = results[(name, "ignore")][0], results[(name, "split")][0]
            tri, otri = results[(name, "split")][2:]
            print(
                f"{name}: split/ignore recall {rs:.3f}/{ri:.3f} = "
                f"{rs / ri if ri > 0 else float('inf'):.2f}x; outline triangles "
                f"{otri / tri:.2f}x the source's"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
