"""`bench`: what accuracy costs in time, measured on your scenes.

A sweep changes bake and render options one key at a time (or as a grid) and,
for every point, bakes the outlines (cached between points that share bake
options), renders every view ``repeat`` times and measures: preprocessing time,
outline triangles, the time of every pass, masked / full AO, the OdSSAO frame
against full AO with and without each path's blur, mask coverage, recall,
missed occlusion, RMSE / SSIM against full AO and against ray-traced AO
(embreex, cached per view). Full AO, masked AO, stand-alone and ray-traced AO
are in every point: they are the baselines. Results are data
(:class:`BenchRun`); :func:`write_results` writes CSV, JSON, Markdown and the
accuracy-vs-time plot.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .core.mesh import Scene
from .core.options import describe
from .core.outline import OutlineOptions
from .core.regions import ConcaveOptions
from .errors import InputError
from .render.renderer import RenderOptions

#: sweepable keys: key -> (section, options class, field name)
SECTIONS: dict[str, type] = {
    "render": RenderOptions,
    "outline": OutlineOptions,
    "concave": ConcaveOptions,
}
SKIP = {("outline", "extent"), ("outline", "extent_rel"), ("render", "width"), ("render", "height")}
EXTRA_KEYS = {"extent": "Outline extent in scene units (default: the AO radius)."}


def sweepable() -> dict[str, tuple[str, Any]]:
    """Every option a sweep may change: ``key -> (section, OptionInfo or None)``."""
    keys: dict[str, tuple[str, Any]] = {"extent": ("bake", None)}
    for section, cls in SECTIONS.items():
        for info in describe(cls):
            if (section, info.name) in SKIP:
                continue
            keys.setdefault(info.key, (section, info))
    return keys


def _coerce(key: str, text: str) -> Any:
    section, info = sweepable()[key]
    if info is None:
        return float(text)
    t = info.type
    if typing.get_origin(t) is not None:  # Optional[...]
        t = next(a for a in typing.get_args(t) if a is not type(None))
    try:
        if t is bool:
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            value: Any = text.lower() in ("true", "1", "yes")
        elif t is int:
            value = int(text)
        elif t is float:
            value = float(text)
        else:
            value = text
    except ValueError:
        raise InputError(f"--sweep {key}: {text!r} is not a {t.__name__}") from None
    if info.choices and value not in info.choices:
        raise InputError(
            f"--sweep {key}: {value!r} is not one of {', '.join(map(str, info.choices))}"
        )
    return value


def parse_sweep(text: str) -> tuple[str, list[Any]]:
    """``"offset=paper,miter"`` -> ``("offset", ["paper", "miter"])``."""
    if "=" not in text:
        raise InputError(f"--sweep {text!r}: expected KEY=V1,V2,...")
    key, values = text.split("=", 1)
    key = key.strip().replace("_", "-")
    if key not in sweepable():
        raise InputError(
            f"--sweep: unknown key {key!r}; sweepable: {', '.join(sorted(sweepable()))}"
        )
    vals = [_coerce(key, v.strip()) for v in values.split(",") if v.strip()]
    if not vals:
        raise InputError(f"--sweep {key}: no values")
    return key, vals


def plan_points(sweeps: list[tuple[str, list[Any]]], grid: bool = False) -> list[dict]:
    """The points of a sweep: the defaults first, then one key at a time (or the grid)."""
    if not sweeps:
        return [{}]
    if grid:
        keys = [k for k, _ in sweeps]
        return [dict(zip(keys, combo)) for combo in itertools.product(*[v for _, v in sweeps])]
    points: list[dict] = [{}]
    for key, values in sweeps:
        for v in values:
            p = {key: v}
            if p not in points:
                points.append(p)
    return points


@dataclass(frozen=True)
class BenchOptions:
    """Options of `outlinebake bench` (sizes come from the render options)."""

    repeat: int = 5
    views: int = 1
    grid: bool = False
    reference: bool = True
    reference_samples: int = 32
    min_recall: float = 0.95


@dataclass
class BenchRun:
    rows: list[dict] = field(default_factory=list)
    renderer: str = ""
    seconds: float = 0.0
    keys: list[str] = field(default_factory=list)


def _label(point: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items()) or "defaults"


def _split(point: dict, render: RenderOptions, outline: OutlineOptions, concave: ConcaveOptions):
    changes: dict[str, dict] = {"render": {}, "outline": {}, "concave": {}}
    extent = None
    for key, value in point.items():
        section, info = sweepable()[key]
        if info is None:
            extent = float(value)
        else:
            changes[section][info.name] = value
    return (
        dataclasses.replace(render, **changes["render"]),
        dataclasses.replace(outline, **changes["outline"]),
        dataclasses.replace(concave, **changes["concave"]),
        extent,
    )


def run_bench(
    scenes: list[tuple[str, Scene]],
    sweeps: list[tuple[str, list[Any]]],
    *,
    render: RenderOptions | None = None,
    outline: OutlineOptions | None = None,
    concave: ConcaveOptions | None = None,
    options: BenchOptions | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> BenchRun:
    """Measure every point of the sweep on every scene (see the module docstring)."""
    from .outlines import bake_outlines
    from .render.camera import auto_views
    from .render.context import create_context
    from .render.reference import has_embree
    from .render.verify import VerifyOptions, ao_radius, verify

    render = render or RenderOptions()
    outline = outline or OutlineOptions()
    concave = concave or ConcaveOptions()
    options = options or BenchOptions()
    points = plan_points(sweeps, options.grid)
    reference = options.reference and has_embree()
    run = BenchRun(keys=[k for k, _ in sweeps])
    t_start = time.perf_counter()
    ctx = create_context()
    run.renderer = str(ctx.info["GL_RENDERER"])
    total, done = len(scenes) * len(points), 0
    try:
        for name, scene in scenes:
            cameras = auto_views(scene, options.views, aspect=render.width / render.height)
            ref_cache: dict = {}
            bake_cache: dict = {}
            seen: set = set()
            for point in points:
                r_opts, o_opts, c_opts, extent = _split(point, render, outline, concave)
                ident = (r_opts, o_opts, c_opts, extent)
                if ident in seen:  # a swept value equal to the default: measured already
                    done += 1
                    if progress:
                        progress(done, total, f"{name}: {_label(point)} (same as before)")
                    continue
                seen.add(ident)
                radius = ao_radius(scene, r_opts)
                extent = radius if extent is None else extent
                key = (extent, o_opts, c_opts)
                cached = key in bake_cache
                if not cached:
                    t0 = time.perf_counter()
                    outlines = bake_outlines(scene, extent, o_opts, c_opts)
                    bake_cache[key] = (outlines, time.perf_counter() - t0)
                outlines, prep = bake_cache[key]
                vopts = VerifyOptions(
                    views=options.views,
                    repeat=options.repeat,
                    reference=reference,
                    reference_samples=options.reference_samples,
                    geometric_samples=0,
                    min_recall=options.min_recall,
                )
                rep = verify(
                    scene,
                    outlines,
                    render=r_opts,
                    options=vopts,
                    cameras=cameras,
                    ctx=ctx,
                    reference_cache=ref_cache,
                )
                run.rows.append(
                    _row(name, scene, outlines, point, prep, cached, rep, radius, extent)
                )
                done += 1
                if progress:
                    progress(done, total, f"{name}: {_label(point)}")
    finally:
        ctx.release()
    run.seconds = time.perf_counter() - t_start
    return run


def _row(name, scene, outlines, point, prep, cached, rep, radius, extent) -> dict:
    o = rep.overall
    frames = {
        k: [x for v in rep.views for x in v.frame_ms[k]]
        for k in ("full", "odssao", "standalone", "full_blurred", "odssao_blurred")
    }
    passes: dict[str, list[float]] = {}
    for v in rep.views:
        for k, p in v.passes.items():
            passes.setdefault(k, []).append(p["ms"])
    row = {
        "scene": name,
        "point": _label(point),
        **{f"sweep.{k}": v for k, v in point.items()},
        "renderer": rep.renderer,
        "width": rep.width,
        "height": rep.height,
        "views": len(rep.views),
        "radius": radius,
        "extent": extent,
        "counting": rep.counting,
        "strategy": rep.strategy,
        "triangles": _placed(scene),
        "outline_triangles": _placed(outlines),
        "preprocess_s": round(prep, 4),
        "preprocess_cached": cached,
        "full_avg_ms": _mean(frames["full"]),
        "full_worst_ms": _max(frames["full"]),
        "odssao_avg_ms": _mean(frames["odssao"]),
        "odssao_worst_ms": _max(frames["odssao"]),
        "standalone_avg_ms": _mean(frames["standalone"]),
        "full_blurred_avg_ms": _mean(frames["full_blurred"]),
        "full_blurred_worst_ms": _max(frames["full_blurred"]),
        "odssao_blurred_avg_ms": _mean(frames["odssao_blurred"]),
        "odssao_blurred_worst_ms": _max(frames["odssao_blurred"]),
        "masked_over_full": o["masked_over_full"],
        "odssao_over_full": o["odssao_frame_over_full"],
        "blur_masked_over_full": o["blur_masked_over_full"],
        "odssao_blurred_over_full_blurred": o["odssao_blurred_over_full_blurred"],
        "coverage_pixels": o["mask"]["coverage_pixels"],
        "coverage_tiles": o["mask"]["coverage_tiles"],
        "recall": o["mask"]["recall"],
        "precision": o["mask"]["precision"],
        "missed_occlusion": o["mask"]["missed_occlusion"],
        "rmse_vs_full": o["masked_vs_full"]["rmse"],
        "ssim_vs_full": o["masked_vs_full"]["ssim"],
    }
    for k, vals in passes.items():
        row[f"pass.{k}_ms"] = round(float(np.median(vals)), 4)
    if "reference" in o:
        rv = [v.reference for v in rep.views]

        def pooled(kind: str, metric: str) -> float:
            return round(float(np.mean([r[kind][metric] for r in rv])), 6)

        row.update(
            {
                "recall_rt": o["reference"]["mask"]["recall"],
                "missed_rt": o["reference"]["mask"]["missed_occlusion"],
                "rmse_full_vs_rt": pooled("full_ao", "rmse"),
                "rmse_masked_vs_rt": pooled("masked_ao", "rmse"),
                "rmse_standalone_vs_rt": pooled("standalone", "rmse"),
                "ssim_full_vs_rt": pooled("full_ao", "ssim"),
                "ssim_masked_vs_rt": pooled("masked_ao", "ssim"),
                "ssim_standalone_vs_rt": pooled("standalone", "ssim"),
            }
        )
    return row


def _placed(scene: Scene) -> int:
    """Triangles drawn: every node's mesh, instances counted each time (Table 1's)."""
    return int(sum(scene.meshes[n.mesh].n_faces for n in scene.nodes if n.mesh is not None))


def _mean(x) -> float:
    return round(float(np.mean(x)), 4) if len(x) else 0.0


def _max(x) -> float:
    return round(float(np.max(x)), 4) if len(x) else 0.0


# ---------------------------------------------------------------------------- results


def pareto_front(times: np.ndarray, accuracy: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both time (lower) and accuracy
    (higher), sorted by time."""
    order = np.lexsort((-accuracy, times))
    front, best = [], -np.inf
    for i in order:
        if accuracy[i] > best:
            front.append(int(i))
            best = accuracy[i]
    return np.array(front, np.int64)


def best_settings(
    run: BenchRun, min_recall: float = 0.95, key: str = "odssao_over_full"
) -> dict[str, dict | None]:
    """Per scene: the point with recall >= ``min_recall`` (against ray-traced AO where
    measured) whose ``key`` is least: by default OdSSAO over full AO, the blur left
    out as in the paper; ``odssao_blurred_over_full_blurred`` with each path's blur.
    A ratio of the same frames, not a time: the points are measured one after the
    other, and on a shared machine the load between them moves times more than a
    setting does."""
    out: dict[str, dict | None] = {}
    for scene in dict.fromkeys(r["scene"] for r in run.rows):
        rows = [r for r in run.rows if r["scene"] == scene]
        ok = [r for r in rows if r.get("recall_rt", r["recall"]) >= min_recall]
        out[scene] = min(ok, key=lambda r: _or_inf(r.get(key))) if ok else None
    return out


def _or_inf(x) -> float:
    """``x`` as a float to rank by; a missing or not finite value ranks last."""
    return float(x) if x is not None and math.isfinite(x) else math.inf


def results_markdown(run: BenchRun, min_recall: float = 0.95) -> str:
    """The paper's Table 1 (triangles, average and worst time of full AO and OdSSAO,
    the blur left out as in the paper), beside it the same with each path's blur
    (what a frame pays), and the accuracy columns it lacks, per scene and point."""
    rt = any("recall_rt" in r for r in run.rows)
    head = [
        "scene",
        "point",
        "triangles",
        "with outlines",
        "full AO avg ms",
        "full AO worst ms",
        "OdSSAO avg ms",
        "OdSSAO worst ms",
        "full AO + blur avg ms",
        "full AO + blur worst ms",
        "OdSSAO + blur avg ms",
        "OdSSAO + blur worst ms",
        "masked/full",
        "frame/full",
        "frame/full with blur",
        "coverage",
        "tiles",
        "recall (full AO)",
        "missed",
        "RMSE vs full",
    ]
    if rt:
        head += [
            "recall (ray-traced)",
            "RMSE masked vs RT",
            "RMSE full vs RT",
            "RMSE stand-alone vs RT",
            "SSIM masked vs RT",
        ]
    lines = [
        f"GL_RENDERER: {run.renderer}; {run.rows[0]['width']}x{run.rows[0]['height']}"
        if run.rows
        else "no results",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in run.rows:
        cells = [
            r["scene"],
            r["point"],
            f"{r['triangles']:,}",
            f"{r['triangles'] + r['outline_triangles']:,}",
            f"{r['full_avg_ms']:.2f}",
            f"{r['full_worst_ms']:.2f}",
            f"{r['odssao_avg_ms']:.2f}",
            f"{r['odssao_worst_ms']:.2f}",
            f"{r['full_blurred_avg_ms']:.2f}",
            f"{r['full_blurred_worst_ms']:.2f}",
            f"{r['odssao_blurred_avg_ms']:.2f}",
            f"{r['odssao_blurred_worst_ms']:.2f}",
            _fmt(r["masked_over_full"]),
            _fmt(r["odssao_over_full"]),
            _fmt(r["odssao_blurred_over_full_blurred"]),
            f"{r['coverage_pixels']:.1%}",
            f"{r['coverage_tiles']:.1%}",
            f"{r['recall']:.3f}",
            f"{r['missed_occlusion']:.1%}",
            f"{r['rmse_vs_full']:.4f}",
        ]
        if rt:
            cells += [
                f"{r.get('recall_rt', float('nan')):.3f}",
                f"{r.get('rmse_masked_vs_rt', float('nan')):.4f}",
                f"{r.get('rmse_full_vs_rt', float('nan')):.4f}",
                f"{r.get('rmse_standalone_vs_rt', float('nan')):.4f}",
                f"{r.get('ssim_masked_vs_rt', float('nan')):.3f}",
            ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    blurred = best_settings(run, min_recall, "odssao_blurred_over_full_blurred")
    for scene, best in best_settings(run, min_recall).items():
        if best is None:
            lines.append(f"- {scene}: no point reaches recall {min_recall:g}")
            continue
        with_blur = blurred[scene]
        assert with_blur is not None  # the same rows qualify
        lines.append(
            f"- {scene}: least OdSSAO time at recall >= {min_recall:g}: "
            f"{best['point']} ({best['odssao_over_full']:.3f} of full AO in the same "
            f"frames, {best['odssao_avg_ms']:.2f} ms against {best['full_avg_ms']:.2f} ms); "
            f"with the blur: {with_blur['point']} "
            f"({with_blur['odssao_blurred_over_full_blurred']:.3f} of full AO + blur)"
        )
    lines.append(
        f"\nTimes: ctx.finish() and a wall clock around each pass, mean and worst "
        f"of the frames. OdSSAO = count + classify + masked AO, full AO its pass: "
        f"G-buffer, blur and lighting left out, as in the paper's Table 1; the "
        f"'+ blur' columns add each path's blur (masked blur: the masked tiles and "
        f"those within the blur radius; full blur: every tile); frame/full are the "
        f"medians of the per-view ratios; tiles: masked share of the tiles that "
        f"show a surface. Total run: {run.seconds:.1f} s."
    )
    return "\n".join(lines) + "\n"


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def results_csv(run: BenchRun) -> str:
    cols: list[str] = []
    for r in run.rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in run.rows:
        w.writerow(r)
    return buf.getvalue()


def plot_pareto(run: BenchRun, path: Path) -> None:
    """Accuracy against time per scene, the Pareto front marked, the baselines labelled."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - a declared dependency
        from .errors import MissingDependencyError

        raise MissingDependencyError("matplotlib draws pareto.png: pip install matplotlib") from exc

    scenes = list(dict.fromkeys(r["scene"] for r in run.rows))
    rt = all("recall_rt" in r for r in run.rows)
    fig, axes = plt.subplots(1, len(scenes), figsize=(5.2 * len(scenes), 4.2), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        rows = [r for r in run.rows if r["scene"] == scene]
        t = np.array([r["odssao_avg_ms"] for r in rows])
        acc = np.array([r["recall_rt"] if rt else r["recall"] for r in rows])
        ax.scatter(t, acc, color="tab:blue", label="OdSSAO points", zorder=3)
        for r, x, y in zip(rows, t, acc):
            ax.annotate(r["point"], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
        front = pareto_front(t, acc)
        ax.plot(
            t[front],
            acc[front],
            color="tab:orange",
            lw=1.5,
            marker="o",
            mfc="none",
            ms=11,
            label="Pareto front",
            zorder=2,
        )
        full = float(np.mean([r["full_avg_ms"] for r in rows]))
        ax.axvline(full, color="tab:red", ls="--", label=f"full AO ({full:.1f} ms)")
        sa = float(np.mean([r["standalone_avg_ms"] for r in rows]))
        fb = float(np.mean([r["full_blurred_avg_ms"] for r in rows]))
        ax.axvline(
            sa,
            color="tab:green",
            ls=":",
            label=f"stand-alone incl. blur ({sa:.1f} ms; full AO + blur {fb:.1f} ms)",
        )
        ax.axhline(0.95, color="grey", lw=0.8)
        ax.set_title(scene)
        ax.set_xlabel("OdSSAO AO time per frame (ms): count + classify + masked AO")
        ax.set_ylabel("mask recall vs " + ("ray-traced AO" if rt else "full AO"))
        ax.set_ylim(-0.02, 1.05)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"accuracy vs time on {run.renderer}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def write_results(run: BenchRun, out_dir: Path, min_recall: float = 0.95) -> list[Path]:
    """results.csv, results.json, results.md and pareto.png under ``out_dir``."""
    from .io.registry import atomic_path

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {
        "results.csv": results_csv(run),
        "results.json": json.dumps(
            {
                "renderer": run.renderer,
                "seconds": run.seconds,
                "keys": run.keys,
                "rows": run.rows,
                "best": best_settings(run, min_recall),
                "best_with_blur": best_settings(
                    run, min_recall, "odssao_blurred_over_full_blurred"
                ),
            },
            indent=2,
        ),
        "results.md": results_markdown(run, min_recall),
    }
    written = []
    for name, text in files.items():
        with atomic_path(out_dir / name) as tmp:
            tmp.write_text(text, encoding="utf-8")
        written.append(out_dir / name)
    with atomic_path(out_dir / "pareto.png") as tmp:
        plot_pareto(run, tmp)
    written.append(out_dir / "pareto.png")
    return written
