"""The renderer of this checkout against the renderer of another commit, in one process.

    python benchmarks/render_ab.py REV [--scenes PATH ...] [--views 3] [--repeat 9]

``REV`` (a commit, branch or tag) is extracted with ``git archive`` into a
temporary folder as the package ``outlinebake_ab``, so that both renderers live
in one process and share one GL context. Per scene (default: the example
scenes), outlines are baked in memory once (extent = AO radius) and both
renderers draw the same automatic views; frames alternate between them (and
which goes first), ``--repeat`` frames each after two untimed ones. Printed per
view and renderer: the medians of every pass (ms), masked / full blur, and the
median over the frames of (count + classify + masked AO + masked blur) / (full
AO + full blur) (issue 16's ratio) and of the masked path's milliseconds (its
numerator), with whether the two give the same bits of blurred masked AO; then
the least masked path and the least full AO + full blur over the frames, and
their ratio (bursts of other work on a shared machine inflate medians of 9
frames; the least of them is the cost without it). On a shared machine this
is the comparison to trust: both versions see the same load.
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _ab import ROOT, alternate, example_scenes, ratio, work

from outlinebake.io import read_scene
from outlinebake.outlines import bake_outlines
from outlinebake.render import Renderer, RenderOptions, auto_views
from outlinebake.render.context import create_context
from outlinebake.render.verify import ao_radius

PASSES = ("count", "classify", "masked_ao", "full_ao", "blur_masked", "blur_full")


def load_other(rev: str, into: Path):
    """The package ``outlinebake`` of ``rev``, imported as ``outlinebake_ab`` (its
    imports are relative, so the copy is self-contained)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "outlinebake"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "outlinebake").rename(into / "outlinebake_ab")
    sys.path.insert(0, str(into))
    return importlib.import_module("outlinebake_ab.render")


def compare(scene, outlines, other, ctx, views: int, repeat: int) -> None:
    size = RenderOptions()
    cams = auto_views(scene, views, aspect=size.width / size.height)
    with (
        Renderer(scene, outlines, RenderOptions(), ctx=ctx) as here,
        other.Renderer(scene, outlines, other.RenderOptions(), ctx=ctx) as there,
    ):
        both = {"this": here, "other": there}
        for cam in cams:
            tiles = here.render(cam, outputs=("tiles",)).images["tiles"].mean()
            a, b = (
                r.render(cam, outputs=("masked_ao",)).images["masked_ao"] for r in both.values()
            )
            same = np.array_equal(a.view(np.uint32), b.view(np.uint32))
            frames = alternate(both, cam, repeat)
            print(f"  {cam.name}: tiles {tiles:.3f} (of the image), same bits {same}")
            for name, fs in frames.items():
                med = {p: float(np.median([f.pass_seconds(p) for f in fs])) * 1e3 for p in PASSES}
                low = {  # the least each took: what bursts of load on a shared machine miss
                    "work": min(work(f) for f in fs),
                    "full": min(
                        f.pass_seconds("full_ao") + f.pass_seconds("blur_full") for f in fs
                    ),
                }
                print(
                    f"    {name:<5} "
                    + " ".join(f"{p} {v:6.1f}" for p, v in med.items())
                    + f" | blur masked/full {med['blur_masked'] / med['blur_full']:.3f}"
                    f" | with blur {np.median([ratio(f) for f in fs]):.3f}"
                    f" | masked path {np.median([work(f) for f in fs]) * 1e3:.1f} ms"
                    f" | fastest: masked path {low['work'] * 1e3:.1f} ms, with blur"
                    f" {low['work'] / low['full']:.3f}",
                    flush=True,
                )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rev", help="the commit to compare against (e.g. main, HEAD~1)")
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args(argv)
    paths = args.scenes or example_scenes()
    ctx = create_context()
    print(f"GL_RENDERER: {ctx.info['GL_RENDERER']}; this checkout against {args.rev}")
    with tempfile.TemporaryDirectory() as tmp:
        other = load_other(args.rev, Path(tmp))
        for p in paths:
            scene = read_scene(p)
            outlines = bake_outlines(scene, ao_radius(scene, RenderOptions()))
            print(f"{Path(p).name}:")
            compare(scene, outlines, other, ctx, args.views, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
