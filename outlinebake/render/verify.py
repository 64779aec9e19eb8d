"""`verify`: how good are a scene's outlines? Numbers from the render, per view.

The mask is judged against what full AO darkens (and, with a reference, against
ray-traced AO); masked AO against full AO; and every pass is timed in the same
run, so masked / full AO is a ratio measured on one machine at one moment.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..core.mesh import Scene
from ..core.options import option
from ..errors import InputError
from .camera import Camera, auto_views, scene_bounds
from .renderer import Frame, Renderer, RenderOptions


@dataclass(frozen=True)
class VerifyOptions:
    """Options of `outlinebake verify` (and the views of `preview`)."""

    views: int = option(3, "Views framed automatically when no camera is given.", "count")
    dark_threshold: float = option(
        0.9, "A pixel counts as occluded where the reference AO is below this.", "AO"
    )
    min_recall: float = option(
        0.95,
        "verify fails (exit 1) when the mask holds less than this share of the occluded pixels.",
        "fraction",
    )
    max_missed: float | None = option(
        None,
        "verify fails when more than this share of the AO darkness lies outside the mask "
        "(unset: not checked).",
        "fraction",
    )
    max_outside: float = option(
        0.01,
        "verify fails when more than this share of the visible pixels lies inside no "
        "outline at all (count 0: outlines that do not enclose their surface).",
        "fraction",
    )
    repeat: int = option(3, "Frames timed per view; each pass reports its median.", "frames")
    reference: bool = option(
        False,
        "Also ray-trace AO from the G-buffer (embreex) and "
        "compare every AO image and the mask with it.",
    )
    reference_samples: int = option(64, "Rays per pixel of the ray-traced reference.", "rays")
    geometric_samples: int = option(
        2000,
        "Visible pixels per view whose mask is checked against the geometric count "
        "(winding numbers of the outlines at the pixel's surface point; 0: off).",
        "pixels",
    )
    seed: int = option(0, "Seed of the reference's ray directions.")

    def __post_init__(self) -> None:
        if self.views < 1 or self.repeat < 1:
            raise InputError("views and repeat must be at least 1")
        for name in ("dark_threshold", "min_recall"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"{name.replace('_', '-')} must be in [0, 1]; got {v!r}")


def ao_radius(scene: Scene, options: RenderOptions) -> float:
    """The AO radius the renderer will use for ``scene``."""
    if options.radius is not None:
        return float(options.radius)
    lo, hi = scene_bounds(scene)
    return options.radius_rel * float(np.linalg.norm(hi - lo))


def _median_passes(frames: list[Frame]) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for name in frames[0].ran:
        t = np.array([f.pass_seconds(name) for f in frames]) * 1e3
        out[name] = {
            "ms": round(float(np.median(t)), 4),
            "min_ms": round(float(t.min()), 4),
            "max_ms": round(float(t.max()), 4),
        }
        gpu = [
            p.gpu_seconds
            for f in frames
            for p in f.passes
            if p.name == name and p.gpu_seconds is not None
        ]
        if gpu:
            out[name]["gpu_ms"] = round(float(np.median(gpu)) * 1e3, 4)
    return out


#: the passes of each per-frame total (:func:`_frame_totals`)
FRAME_TOTALS = {
    "full": ("full_ao",),
    "odssao": ("count", "classify", "masked_ao"),
    "full_blurred": ("full_ao", "blur_full"),
    "odssao_blurred": ("count", "classify", "masked_ao", "blur_masked"),
    "standalone": ("count", "standalone"),
}


def _frame_totals(frames: list[Frame]) -> dict[str, list[float]]:
    """Per frame, in ms: full AO (its pass), the OdSSAO AO work (count + classify +
    masked AO; the G-buffer, blur and lighting left out, as in the paper's Table 1),
    and both with their blur (``full_blurred``, ``odssao_blurred``: what a frame
    pays). Stand-alone (count + the mask blurred) is compared, as in the paper's
    Section 5, with full AO and its blur."""

    def ms(f: Frame, names) -> float:
        return round(sum(f.pass_seconds(n) for n in names) * 1e3, 4)

    return {k: [ms(f, names) for f in frames] for k, names in FRAME_TOTALS.items()}


def _ratio(a: float, b: float) -> float | None:
    return round(a / b, 4) if b > 0 else None


@dataclass(frozen=True)
class Timing:
    """The ratios of one view's median pass times (``None`` where the denominator did not
    run): masked / full AO, the OdSSAO AO work / full AO (count + classify + masked AO),
    the blurs, both with their blur, and stand-alone (count + its blur) / full AO + blur."""

    masked_over_full: float | None
    odssao_frame_over_full: float | None
    blur_masked_over_full: float | None
    odssao_blurred_over_full_blurred: float | None
    standalone_over_full: float | None

    def to_dict(self) -> dict[str, float | None]:
        return dataclasses.asdict(self)


#: the ratios of :class:`Timing`, in report order
TIMING_RATIOS = tuple(f.name for f in dataclasses.fields(Timing))


@dataclass(frozen=True)
class GeometricAgreement:
    """The rendered mask and count against the geometric count of outline volumes at
    ``samples`` surface points (shares in [0, 1])."""

    samples: int
    agreement: float  #: the mask agrees with "count >= 2 or self-occluded"
    count_agreement: float  #: the rendered count (less baked self-occlusion) is the count

    def to_dict(self) -> dict[str, int | float]:
        return dataclasses.asdict(self)


@dataclass
class ViewReport:
    camera: Camera
    metrics: dict
    error: dict
    standalone_error: dict
    passes: dict
    masked_tiles: int | None
    total_tiles: int
    reference: dict | None = None
    geometric: GeometricAgreement | None = None
    frame_ms: dict | None = None  #: per frame: full AO, OdSSAO, stand-alone (ms)

    def timing(self) -> Timing:
        p = self.passes

        def ms(name: str) -> float:
            return p.get(name, {}).get("ms", 0.0)

        full, masked = ms("full_ao"), ms("masked_ao")
        frame = sum(ms(k) for k in ("count", "classify", "masked_ao"))
        blur_m, blur_f = ms("blur_masked"), ms("blur_full")
        return Timing(
            masked_over_full=_ratio(masked, full),
            odssao_frame_over_full=_ratio(frame, full),
            blur_masked_over_full=_ratio(blur_m, blur_f),
            odssao_blurred_over_full_blurred=_ratio(frame + blur_m, full + blur_f),
            standalone_over_full=_ratio(ms("count") + ms("standalone"), full + blur_f),
        )

    def to_dict(self) -> dict:
        d = {
            "camera": self.camera.to_dict(),
            "mask": self.metrics,
            "masked_vs_full": self.error,
            "standalone_vs_full": self.standalone_error,
            "tiles": {"masked": self.masked_tiles, "total": self.total_tiles},
            "passes": self.passes,
            "timing": self.timing().to_dict(),
        }
        if self.reference is not None:
            d["reference"] = self.reference
        if self.geometric is not None:
            d["geometric"] = self.geometric.to_dict()
        if self.frame_ms is not None:
            d["frame_ms"] = self.frame_ms
        return d


@dataclass
class VerifyReport:
    """What `verify` measured: per view, overall, and whether the gates passed."""

    source: str
    renderer: str
    width: int
    height: int
    radius: float
    counting: str
    strategy: str
    views: list[ViewReport] = field(default_factory=list)
    overall: dict = field(default_factory=dict)
    passed: bool = True
    reasons: list[str] = field(default_factory=list)
    outlines: str = "baked in memory"

    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "outlines": self.outlines,
            "renderer": self.renderer,
            "resolution": [self.width, self.height],
            "radius": self.radius,
            "counting": self.counting,
            "strategy": self.strategy,
            "passed": self.passed,
            "reasons": self.reasons,
            "overall": self.overall,
            "views": [v.to_dict() for v in self.views],
        }


VERIFY_OUTPUTS = (
    "visible",
    "mask",
    "count",
    "self_count",
    "position",
    "masked_ao_raw",
    "full_ao_raw",
    "masked_ao",
    "full_ao",
    "standalone",
)


def verify(
    scene: Scene,
    outlines: Scene,
    *,
    render: RenderOptions | None = None,
    options: VerifyOptions | None = None,
    cameras: list[Camera] | None = None,
    ctx=None,
    progress=None,
    reference_cache: dict | None = None,
    baked: bool = False,
) -> VerifyReport:
    """Render ``scene`` with its outlines from each camera and measure the mask.

    ``baked``: the outlines were baked in memory and proven to enclose their meshes
    (:func:`outlinebake.outlines.verify` bakes them when no side-car is given); given
    outlines are all drawn, isolated or not, for the "inside no outline" gate.
    ``progress(i, n, camera)`` is called after each view. ``reference_cache``
    (a dict) keeps ray-traced reference images between calls on the same scene:
    they depend on the camera, radius and size only, not on the outlines.
    """
    render = render or RenderOptions()
    options = options or VerifyOptions()
    radius = ao_radius(scene, render)
    if not baked and render.skip_isolated:
        # a skipped outline's surface counts 1 whether or not the outline encloses it:
        # the "inside no outline" gate needs a given side-car's outlines all drawn
        # (those baked here were proven to enclose their meshes)
        render = dataclasses.replace(render, skip_isolated=False)
    cameras = cameras or auto_views(scene, options.views)
    report = VerifyReport(
        scene.source,
        "",
        render.width,
        render.height,
        radius,
        render.counting,
        render.strategy,
        outlines="baked in memory" if baked else (outlines.source or "given"),
    )
    stacks = _Stacks()
    with Renderer(scene, outlines, render, ctx=ctx) as renderer:
        report.renderer = renderer.renderer
        # one untimed frame first: llvmpipe compiles shaders on first use
        renderer.render(cameras[0], outputs=VERIFY_OUTPUTS, read=False)
        reference = _References(scene, radius, render, options, reference_cache)
        for i, cam in enumerate(cameras):
            report.views.append(_measure_view(renderer, cam, render, options, stacks, reference))
            if progress:
                progress(i + 1, len(cameras), cam)
    report.overall = _overall(report, stacks, render, options)
    _gate(report, options)
    return report


@dataclass
class _Stacks:
    """The images of every view, concatenated for the overall figures."""

    mask: list[np.ndarray] = field(default_factory=list)
    visible: list[np.ndarray] = field(default_factory=list)
    full: list[np.ndarray] = field(default_factory=list)  #: full AO (raw)
    masked: list[np.ndarray] = field(default_factory=list)  #: masked AO (raw)
    ref: list[np.ndarray] = field(default_factory=list)  #: ray-traced AO
    outside: list[np.ndarray] = field(default_factory=list)  #: visible, count 0


class _References:
    """Ray-traced AO images per camera, from ``cache`` when it holds one (they depend on
    the camera, radius, size and sampling only, not on the outlines)."""

    def __init__(
        self,
        scene: Scene,
        radius: float,
        render: RenderOptions,
        options: VerifyOptions,
        cache: dict | None,
    ) -> None:
        self.scene, self.radius, self.render, self.options = scene, radius, render, options
        self.cache = cache
        self.flat: Scene | None = None

    def image(self, cam: Camera, renderer: Renderer, img: dict) -> np.ndarray:
        key = (
            cam,
            self.radius,
            self.render.width,
            self.render.height,
            self.options.reference_samples,
            self.options.seed,
        )
        if self.cache is not None and key in self.cache:
            return self.cache[key]
        self.flat = self.flat or self.scene.flattened()
        ref = _reference_image(self.flat, renderer, img, self.radius, self.options)
        if self.cache is not None:
            self.cache[key] = ref
        return ref


def _measure_view(
    renderer: Renderer,
    cam: Camera,
    render: RenderOptions,
    options: VerifyOptions,
    stacks: _Stacks,
    reference: _References,
) -> ViewReport:
    """Render one view ``options.repeat`` times (the last frame read back), measure its
    mask, AO error and pass times, and add its images to ``stacks``."""
    from .metrics import ao_error, mask_metrics

    want = VERIFY_OUTPUTS + (("normal",) if options.reference else ())
    frames = [renderer.render(cam, outputs=want, read=False) for _ in range(options.repeat - 1)]
    frames.append(renderer.render(cam, outputs=want))
    img = frames[-1].images
    full, vis = img["full_ao_raw"], img["visible"]
    m = mask_metrics(
        img["mask"], vis, full, tile=render.tile, dark_threshold=options.dark_threshold
    )
    outside_px = (img["count"] < 0.5) & vis
    n_vis = int(vis.sum())
    outside = round(float(outside_px.sum()) / n_vis, 6) if n_vis else 0.0
    err = ao_error(img["masked_ao_raw"], full, vis)
    serr = ao_error(img["standalone"], img["full_ao"], vis)
    view = ViewReport(
        cam,
        {**m.to_dict(), "outside_outlines": outside},
        err.to_dict(),
        serr.to_dict(),
        _median_passes(frames),
        frames[-1].masked_tiles,
        frames[-1].total_tiles,
    )
    view.frame_ms = _frame_totals(frames)
    stacks.outside.append(outside_px)
    stacks.mask.append(img["mask"])
    stacks.visible.append(vis)
    stacks.full.append(full)
    stacks.masked.append(img["masked_ao_raw"])
    if options.reference:
        ref = reference.image(cam, renderer, img)
        stacks.ref.append(ref)
        view.reference = {
            "mask": mask_metrics(
                img["mask"], vis, ref, tile=render.tile, dark_threshold=options.dark_threshold
            ).to_dict(),
            "full_ao": ao_error(img["full_ao"], ref, vis).to_dict(),
            "masked_ao": ao_error(img["masked_ao"], ref, vis).to_dict(),
            "standalone": ao_error(img["standalone"], ref, vis).to_dict(),
        }
    if options.geometric_samples:
        view.geometric = _geometric_agreement(
            renderer.outlines, renderer, img, options.geometric_samples
        )
    return view


def _geometric_agreement(
    outlines: Scene, renderer: Renderer, img: dict, n: int
) -> GeometricAgreement:
    """The rendered mask against the count of outline volumes holding each sampled
    surface point (:func:`~outlinebake.core.coverage.coverage`), on evenly spaced
    visible pixels; what baked self-occlusion added to the count is taken out."""
    from ..core.coverage import coverage

    vis = np.flatnonzero(img["visible"].reshape(-1))
    if not len(vis):
        return GeometricAgreement(0, 1.0, 1.0)
    pick = vis[np.linspace(0, len(vis) - 1, min(n, len(vis))).astype(np.int64)]
    world = renderer.to_world(img["position"].reshape(-1, 3)[pick])
    count = coverage(renderer.scene, outlines, world)
    mask = img["mask"].reshape(-1)[pick]
    # baked self-occlusion adds to the rendered count: the outlines' share is the rest
    own = img["self_count"].reshape(-1)[pick]
    rendered = img["count"].reshape(-1)[pick] - own
    return GeometricAgreement(
        samples=int(len(pick)),
        agreement=round(float(np.mean(((count >= 2) | (own > 0)) == mask)), 6),
        count_agreement=round(float(np.mean(np.rint(rendered) == count)), 6),
    )


def _reference_image(
    flat, renderer: Renderer, img: dict, radius: float, options: VerifyOptions
) -> np.ndarray:
    """Ray-traced AO at the visible pixels of the frame just rendered; ``flat`` is the
    scene as one world-space mesh."""
    from .reference import raytraced_ao

    vis = img["visible"]
    world_p = renderer.to_world(img["position"][vis])
    world_n = renderer.to_world(img["normal"][vis], directions=True)
    ao = raytraced_ao(
        flat.vertices,
        flat.faces,
        world_p,
        world_n,
        radius=radius,
        samples=options.reference_samples,
        seed=options.seed,
    )
    ref = np.ones(vis.shape, np.float32)
    ref[vis] = ao
    return ref


def _overall(
    report: VerifyReport, stacks: _Stacks, render: RenderOptions, options: VerifyOptions
) -> dict:
    from .metrics import ao_error, mask_metrics

    mask, vis = np.concatenate(stacks.mask), np.concatenate(stacks.visible)
    full, masked = np.concatenate(stacks.full), np.concatenate(stacks.masked)
    m = mask_metrics(
        mask, vis, full, tile=render.tile, dark_threshold=options.dark_threshold
    ).to_dict()
    n_vis = int(vis.sum())
    m["outside_outlines"] = (
        round(float(np.concatenate(stacks.outside).sum()) / n_vis, 6) if n_vis else 0.0
    )
    m["coverage_tiles"] = round(
        float(np.mean([v.metrics["coverage_tiles"] for v in report.views])), 6
    )
    out = {"mask": m, "masked_vs_full": ao_error(masked, full, vis).to_dict()}
    geo = [v.geometric for v in report.views if v.geometric and v.geometric.samples]
    if geo:
        total = sum(g.samples for g in geo)
        out["geometric"] = {
            "samples": total,
            **{
                k: round(sum(getattr(g, k) * g.samples for g in geo) / total, 6)
                for k in ("agreement", "count_agreement")
            },
        }
    timings = [v.timing() for v in report.views]
    for key in TIMING_RATIOS:
        vals = [getattr(t, key) for t in timings if getattr(t, key) is not None]
        out[key] = round(float(np.median(vals)), 4) if vals else None
    if stacks.ref:
        ref = np.concatenate(stacks.ref)
        out["reference"] = {
            "mask": mask_metrics(
                mask, vis, ref, tile=render.tile, dark_threshold=options.dark_threshold
            ).to_dict(),
            "full_ao": ao_error(full, ref, vis).to_dict(),
        }
    return out


def _gate(report: VerifyReport, options: VerifyOptions) -> None:
    m = report.overall["mask"]
    if m["recall"] < options.min_recall:
        report.reasons.append(
            f"mask recall {m['recall']:.3f} is below --min-recall {options.min_recall:g}"
        )
    if m["outside_outlines"] > options.max_outside:
        report.reasons.append(
            f"{m['outside_outlines']:.1%} of the visible surface lies inside "
            f"no outline (above --max-outside {options.max_outside:g}): the "
            "outlines do not enclose their meshes"
        )
    if options.max_missed is not None and m["missed_occlusion"] > options.max_missed:
        report.reasons.append(
            f"missed occlusion {m['missed_occlusion']:.3f} is above "
            f"--max-missed {options.max_missed:g}"
        )
    report.passed = not report.reasons
