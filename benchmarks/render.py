"""What masking saves: masked / full AO time against tile coverage, and on real scenes.

    python benchmarks/render.py [--size 1080x720] [--repeat 15] [--strategy both]
                                [--scenes PATH ...] [--json FILE]

Part 1, the coverage sweep: a floor seen from straight above fills the image;
an extra outline box covers a chosen share of it, so exactly those pixels count
2 (5, 15, 30, 60 and 100 % of the image). Per point: the measured tile
coverage, masked AO / full AO time (median of --repeat frames, same process,
same run) and the whole OdSSAO frame (counting + classification + masked AO)
over full AO. Goal (issue 5): masked / full <= tile coverage + 0.10 at every
point and <= 1.10 at 100 %.

Part 2, scenes: the procedural boxes-on-a-floor scene and the real assets
given with --scenes (default: the closed ones in ../shared/assets that exist),
with outlines baked in memory (extent = AO radius). Goal: the OdSSAO frame
cheaper than full AO wherever coverage is under 50 %.

Timings: ctx.finish() and a wall clock around each pass (GL timer queries mean
nothing on llvmpipe); on a real GPU the timer query is printed too.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from outlinebake.core.mesh import Node, Scene
from outlinebake.render import Camera, RenderOptions, Renderer, auto_views
from outlinebake.render.context import create_context
from outlinebake.render.scenes import box_mesh, boxes_on_floor
from outlinebake.render.verify import ao_radius, bake_outlines

ROOT = Path(__file__).resolve().parents[1]
REAL = ["a_recast_nav_test/nav_test.obj", "c_spot_cow/spot.obj", "c_khronos_duck/Duck.gltf",
        "e_usdwg_chess_knight_usdc/Knight_geom.usd"]
PASSES = ("count", "classify", "masked_ao", "full_ao")


def median_passes(renderer, cam, repeat: int) -> dict[str, float]:
    outputs = ("masked_ao_raw", "full_ao_raw")
    renderer.render(cam, outputs=outputs, read=False)  # warm-up: llvmpipe compiles first
    frames = [renderer.render(cam, outputs=outputs, read=False) for _ in range(repeat)]
    out = {p: float(np.median([f.pass_seconds(p) for f in frames])) for p in PASSES}
    gpu = [q.gpu_seconds for f in frames for q in f.passes if q.name == "full_ao"
           and q.gpu_seconds is not None]
    out["gpu_full_ao"] = float(np.median(gpu)) if gpu else None
    out["masked_tiles"] = frames[-1].masked_tiles
    out["total_tiles"] = frames[-1].total_tiles
    return out


def coverage_scene(fraction: float, width: int, height: int, fov: float = 50.0):
    """(scene, outlines, camera): a floor filling the view, an outline over ``fraction`` of it."""
    floor = box_mesh("floor", (-50, -1, -50), (50, 0, 50))
    scene = Scene((floor,), (Node("/floor", np.eye(4), 0),), source="coverage")
    h = 10.0
    half_w = h * math.tan(math.radians(fov) / 2) * width / height
    x_edge = -half_w + 2 * half_w * fraction if fraction < 1 else 60.0
    outlines = bake_outlines(scene, 0.5)
    cover = box_mesh("cover", (-60, -2, -60), (x_edge, 2, 60))
    both = Scene((outlines.meshes[0], cover), (Node("/floor", np.eye(4), 0),
                                                Node("/cover", np.eye(4), 1)))
    cam = Camera((0.0, h, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), fov=fov, name="top")
    return scene, both, cam


def run_sweep(ctx, size, repeat, strategies) -> list[dict]:
    rows = []
    for strategy in strategies:
        for frac in (0.05, 0.15, 0.30, 0.60, 1.00):
            scene, outlines, cam = coverage_scene(frac, *size)
            opts = RenderOptions(width=size[0], height=size[1], radius=0.5, strategy=strategy)
            with Renderer(scene, outlines, opts, ctx=ctx) as r:
                t = median_passes(r, cam, repeat)
                tiles = r.render(cam, outputs=("tiles",)).images["tiles"].mean()
            rows.append({"strategy": strategy, "target": frac, "tile_coverage": float(tiles),
                         **t})
            report_row(rows[-1])
    return rows


def run_scenes(ctx, size, repeat, strategies, paths) -> list[dict]:
    from outlinebake.io import read_scene
    from outlinebake.render.metrics import tile_mask

    rows = []
    scenes = [("boxes_on_floor", boxes_on_floor())]
    for p in paths:
        try:
            scenes.append((Path(p).name, read_scene(p)))
        except Exception as exc:  # noqa: BLE001 - a benchmark reports and goes on
            print(f"  skipped {p}: {exc}", file=sys.stderr)
    for name, scene in scenes:
        opts0 = RenderOptions(width=size[0], height=size[1])
        try:
            outlines = bake_outlines(scene, ao_radius(scene, opts0))
        except Exception as exc:  # noqa: BLE001
            print(f"  skipped {name}: {exc}", file=sys.stderr)
            continue
        cam = auto_views(scene, 1, aspect=size[0] / size[1])[0]
        for strategy in strategies:
            opts = RenderOptions(width=size[0], height=size[1], strategy=strategy)
            with Renderer(scene, outlines, opts, ctx=ctx) as r:
                t = median_passes(r, cam, repeat)
                img = r.render(cam, outputs=("mask", "visible")).images
            vis = img["visible"]
            cov = float(img["mask"].sum() / max(vis.sum(), 1))
            vt = tile_mask(vis, opts.tile)
            tcov = float(tile_mask(img["mask"], opts.tile).sum() / max(vt.sum(), 1))
            rows.append({"scene": name, "strategy": strategy, "coverage": cov,
                         "tile_coverage": tcov, "triangles": scene.n_faces,
                         "outline_triangles": outlines.n_faces, **t})
            report_row(rows[-1])
    return rows


def ratios(t: dict) -> tuple[float, float]:
    full = t["full_ao"]
    return t["masked_ao"] / full, (t["count"] + t["classify"] + t["masked_ao"]) / full


def report_row(t: dict) -> None:
    masked, frame = ratios(t)
    label = t.get("scene") or f"coverage {t['target']:.0%}"
    goal = ""
    if "target" in t:
        limit = 1.10 if t["target"] >= 1 else t["tile_coverage"] + 0.10
        goal = f"  goal <= {limit:.2f}: {'met' if masked <= limit else 'NOT met'}"
    elif t["coverage"] < 0.5:
        goal = f"  frame < full: {'met' if frame < 1 else 'NOT met'}"
    print(f"  {label:<22} {t['strategy']:<8} tiles {t['tile_coverage']:6.1%}  full AO "
          f"{t['full_ao'] * 1e3:7.2f} ms  masked {t['masked_ao'] * 1e3:7.2f} ms  "
          f"masked/full {masked:5.2f}  (count+classify+masked)/full {frame:5.2f}{goal}",
          flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="1080x720")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--strategy", choices=("compute", "depth", "both"), default="both")
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    size = tuple(int(x) for x in args.size.lower().split("x"))
    strategies = ("compute", "depth") if args.strategy == "both" else (args.strategy,)
    ctx = create_context()
    print(f"GL_RENDERER: {ctx.info['GL_RENDERER']}; {size[0]}x{size[1]}; median of "
          f"{args.repeat} frames")
    print("coverage sweep (a floor from above; an outline box over part of it):")
    sweep = run_sweep(ctx, size, args.repeat, strategies)
    if args.scenes is None:
        base = ROOT.parent / "shared" / "assets"
        args.scenes = [str(base / r) for r in REAL if (base / r).exists()]
    print("scenes (outlines baked in memory, extent = AO radius, one auto view):")
    scenes = run_scenes(ctx, size, args.repeat, strategies, args.scenes)
    if args.json:
        args.json.write_text(json.dumps({"renderer": ctx.info["GL_RENDERER"], "size": size,
                                         "sweep": sweep, "scenes": scenes}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
