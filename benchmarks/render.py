"""What masking saves: masked / full AO (and blur) time against tile coverage, and on scenes.

    python benchmarks/render.py [--size 1080x720] [--repeat 15] [--strategy both]
                                [--scenes PATH ...] [--json FILE] [--no-sweep]

Part 1, the coverage sweep: a floor seen from straight above fills the image;
an extra outline box covers a chosen share of it, so exactly those pixels count
2 (5, 15, 30, 60 and 100 % of the image). Per point: the measured tile
coverage, masked AO / full AO time (median of --repeat frames, same process,
same run), the whole OdSSAO AO work (counting + classification + masked AO)
over full AO, and the same with the blur of each (masked blur over the masked
tiles dilated by the blur radius; full blur over the image). Goal (issue 5):
masked / full <= tile coverage + 0.10 at every point and <= 1.10 at 100 %.

Part 2, scenes: the example scenes (examples/scenes/*.glb), the procedural
boxes-on-a-floor scene and the real assets given with --scenes (default: the
closed ones in ../shared/assets that exist), with outlines baked in memory
(extent = AO radius), one automatic view, timed and judged by ``verify``
(masked and full paths alternate which runs first, medians of the frames;
recall against ray-traced AO where embreex is installed). Goals (issue 16):
(count + classify + masked AO + masked blur) / (full AO + full blur) <= tile
coverage + 0.15 on every example scene and < 0.8 on the desert city, at
recall >= 0.95 against ray-traced AO.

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
from outlinebake.outlines import bake_outlines
from outlinebake.render import Camera, Renderer, RenderOptions, auto_views
from outlinebake.render.context import create_context
from outlinebake.render.scenes import box_mesh, boxes_on_floor
from outlinebake.render.verify import ao_radius

ROOT = Path(__file__).resolve().parents[1]
REAL = [
    "a_recast_nav_test/nav_test.obj",
    "c_spot_cow/spot.obj",
    "c_khronos_duck/Duck.gltf",
    "e_usdwg_chess_knight_usdc/Knight_geom.usd",
]
EXAMPLES = sorted((ROOT / "examples" / "scenes").glob("*.glb"))
PASSES = ("count", "classify", "masked_ao", "full_ao", "blur_masked", "blur_full")


def median_passes(renderer, cam, repeat: int) -> dict[str, float]:
    outputs = ("masked_ao", "full_ao")
    renderer.render(cam, outputs=outputs, read=False)  # warm-up: llvmpipe compiles first
    frames = [renderer.render(cam, outputs=outputs, read=False) for _ in range(repeat)]
    out = {p: float(np.median([f.pass_seconds(p) for f in frames])) for p in PASSES}
    gpu = [
        q.gpu_seconds
        for f in frames
        for q in f.passes
        if q.name == "full_ao" and q.gpu_seconds is not None
    ]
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
    both = Scene(
        (outlines.meshes[0], cover), (Node("/floor", np.eye(4), 0), Node("/cover", np.eye(4), 1))
    )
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
            rows.append({"strategy": strategy, "target": frac, "tile_coverage": float(tiles), **t})
            report_row(rows[-1])
    return rows


def run_scenes(ctx, size, repeat, strategies, paths) -> list[dict]:
    from outlinebake.io import read_scene
    from outlinebake.render.reference import has_embree
    from outlinebake.render.verify import VerifyOptions, verify

    rows = []
    scenes = []
    for p in paths:
        try:
            scenes.append((Path(p).name, read_scene(p)))
        except Exception as exc:  # noqa: BLE001 - a benchmark reports and goes on
            print(f"  skipped {p}: {exc}", file=sys.stderr)
    scenes.insert(
        sum(1 for p in paths if Path(p) in EXAMPLES), ("boxes_on_floor", boxes_on_floor())
    )
    reference = has_embree()
    for name, scene in scenes:
        opts0 = RenderOptions(width=size[0], height=size[1])
        try:
            outlines = bake_outlines(scene, ao_radius(scene, opts0))
        except Exception as exc:  # noqa: BLE001
            print(f"  skipped {name}: {exc}", file=sys.stderr)
            continue
        cam = auto_views(scene, 1, aspect=size[0] / size[1])[0]
        ref_cache: dict = {}
        for strategy in strategies:
            opts = RenderOptions(width=size[0], height=size[1], strategy=strategy)
            vopts = VerifyOptions(
                views=1,
                repeat=repeat,
                reference=reference,
                reference_samples=32,
                geometric_samples=0,
            )
            rep = verify(
                scene,
                outlines,
                render=opts,
                options=vopts,
                cameras=[cam],
                ctx=ctx,
                reference_cache=ref_cache,
            )
            v = rep.views[0]
            t = {p: v.passes[p]["ms"] * 1e-3 for p in PASSES if p in v.passes}
            gpu = v.passes.get("full_ao", {}).get("gpu_ms")
            t["gpu_full_ao"] = gpu * 1e-3 if gpu is not None else None
            m = v.metrics
            rows.append(
                {
                    "scene": name,
                    "strategy": strategy,
                    "example": name in {e.name for e in EXAMPLES},
                    "coverage": m["coverage_pixels"],
                    "tile_coverage": m["coverage_tiles"],
                    "triangles": scene.n_faces,
                    "outline_triangles": outlines.n_faces,
                    "recall": m["recall"],
                    "recall_rt": v.reference["mask"]["recall"] if v.reference else None,
                    "masked_tiles": v.masked_tiles,
                    "total_tiles": v.total_tiles,
                    **t,
                }
            )
            report_row(rows[-1])
    return rows


def ratios(t: dict) -> tuple[float, float, float]:
    """masked / full AO, (count + classify + masked AO) / full AO, and the same with
    each path's blur: (count + classify + masked AO + masked blur) / (full AO + full blur)."""
    full = t["full_ao"]
    work = t["count"] + t["classify"] + t["masked_ao"]
    blurred = (work + t["blur_masked"]) / (full + t["blur_full"])
    return t["masked_ao"] / full, work / full, blurred


def scene_goal(t: dict) -> tuple[float, bool]:
    """Issue 16's limit on the blur-included ratio of a scene, and whether it is met
    (with recall >= 0.95 against ray-traced AO, or full AO without embreex)."""
    limit = t["tile_coverage"] + 0.15
    if t["scene"].startswith("desert_city"):
        limit = min(limit, 0.8 - 1e-9)
    recall = t["recall_rt"] if t.get("recall_rt") is not None else t["recall"]
    return limit, ratios(t)[2] <= limit and recall >= 0.95


def report_row(t: dict) -> None:
    masked, frame, blurred = ratios(t)
    label = t.get("scene") or f"coverage {t['target']:.0%}"
    goal = ""
    if "target" in t:
        limit = 1.10 if t["target"] >= 1 else t["tile_coverage"] + 0.10
        goal = f"  goal <= {limit:.2f}: {'met' if masked <= limit else 'NOT met'}"
    elif t.get("example"):
        limit, ok = scene_goal(t)
        recall = t["recall_rt"] if t.get("recall_rt") is not None else t["recall"]
        goal = f"  recall {recall:.3f}; goal with blur <= {limit:.2f}: {'met' if ok else 'NOT met'}"
    elif t.get("recall") is not None:
        goal = f"  recall {t['recall']:.3f}"
    print(
        f"  {label:<22} {t['strategy']:<8} tiles {t['tile_coverage']:6.1%}  full AO "
        f"{t['full_ao'] * 1e3:6.2f} ms  masked {t['masked_ao'] * 1e3:6.2f} ms  blur full "
        f"{t['blur_full'] * 1e3:6.2f} masked {t['blur_masked'] * 1e3:6.2f} ms  "
        f"masked/full {masked:4.2f}  work/full {frame:4.2f}  with blur {blurred:4.2f}{goal}",
        flush=True,
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="1080x720")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--strategy", choices=("compute", "depth", "both"), default="both")
    ap.add_argument(
        "--scenes",
        nargs="*",
        default=None,
        help="scenes of part 2 (default: examples/scenes/*.glb and the closed "
        "real assets in ../shared/assets)",
    )
    ap.add_argument("--no-sweep", action="store_true", help="skip part 1")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    size = tuple(int(x) for x in args.size.lower().split("x"))
    strategies = ("compute", "depth") if args.strategy == "both" else (args.strategy,)
    ctx = create_context()
    print(
        f"GL_RENDERER: {ctx.info['GL_RENDERER']}; {size[0]}x{size[1]}; median of "
        f"{args.repeat} frames"
    )
    sweep = []
    if not args.no_sweep:
        print("coverage sweep (a floor from above; an outline box over part of it):")
        sweep = run_sweep(ctx, size, args.repeat, strategies)
    if args.scenes is None:
        base = ROOT.parent / "shared" / "assets"
        args.scenes = [str(p) for p in EXAMPLES] + [
            str(base / r) for r in REAL if (base / r).exists()
        ]
    print("scenes (outlines baked in memory, extent = AO radius, one auto view):")
    scenes = run_scenes(ctx, size, args.repeat, strategies, args.scenes)
    examples = [r for r in scenes if r.get("example") and r["strategy"] == "compute"]
    failed = [r["scene"] for r in examples if not scene_goal(r)[1]]
    if examples:
        print(
            "issue 16 goals (compute strategy, the default): "
            + ("met on every example scene" if not failed else "NOT met on " + ", ".join(failed))
        )
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "renderer": ctx.info["GL_RENDERER"],
                    "size": size,
                    "sweep": sweep,
                    "scenes": scenes,
                },
                indent=2,
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
