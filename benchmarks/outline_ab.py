"""Two sets of outlines drawn by one renderer, in one process: what a bake option
does to the frame.

    python benchmarks/outline_ab.py KEY=VALUE [KEY=VALUE ...] [--scenes PATH ...]
        [--views 3] [--repeat 9]

Per scene (default: the example scenes), outlines are baked in memory twice at
the AO radius as ``verify`` and ``bench`` bake them: with the defaults
("default") and with the ``[outline]`` options given ("changed", e.g.
``merge_coplanar=false`` or ``simplify=0.5``). One GL
context draws both on the same automatic views; frames alternate between them
(and which goes first), ``--repeat`` frames each after two untimed ones. Printed
per view and set: the outline triangles, the medians of the count pass and of
the masked path, issue 16's ratio with blur ((count + classify + masked AO +
masked blur) / (full AO + full blur), median over the frames), and how many
pixels' mask differs between the two sets. On a shared machine this is the
comparison to trust: both sets see the same load.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _ab import alternate, example_scenes, ratio, work

from outlinebake.bench import parse_sweep, sweepable
from outlinebake.core.outline import OutlineOptions
from outlinebake.errors import InputError
from outlinebake.io import read_scene
from outlinebake.outlines import bake_outlines
from outlinebake.render import Renderer, RenderOptions, auto_views
from outlinebake.render.context import create_context
from outlinebake.render.verify import ao_radius


def parse_setting(text: str) -> tuple[str, object]:
    """``key=value`` (as ``bench --sweep`` reads it, one value) as an
    :class:`OutlineOptions` field and its value."""
    try:
        key, values = parse_sweep(text)
    except InputError as exc:
        raise SystemExit(str(exc)) from None
    section, info = sweepable()[key]
    if section != "outline" or len(values) != 1:
        raise SystemExit(f"not one [outline] option setting: {text!r}")
    return info.name, values[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("settings", nargs="+", help="[outline] options of the changed set")
    ap.add_argument("--scenes", nargs="*", default=None)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args(argv)
    changed = dict(parse_setting(s) for s in args.settings)
    paths = args.scenes or example_scenes()
    ctx = create_context()
    options = RenderOptions()
    print(f"GL_RENDERER: {ctx.info['GL_RENDERER']}; default outlines against {changed}")
    for p in paths:
        scene = read_scene(p)
        extent = ao_radius(scene, options)
        sets = {  # as verify, preview and bench bake them (class auto, self-AO)
            name: bake_outlines(scene, extent, OutlineOptions(**kw))
            for name, kw in (("default", {}), ("changed", changed))
        }
        cams = auto_views(scene, args.views, aspect=options.width / options.height)
        print(f"{Path(p).name}:")
        with (
            Renderer(scene, sets["default"], options, ctx=ctx) as a,
            Renderer(scene, sets["changed"], options, ctx=ctx) as b,
        ):
            both = {"default": a, "changed": b}
            for cam in cams:
                masks = [r.render(cam, outputs=("mask",)).images["mask"] for r in both.values()]
                differ = int(np.count_nonzero(masks[0] != masks[1]))
                frames = alternate(both, cam, args.repeat)
                print(f"  {cam.name}: mask pixels that differ {differ}")
                for name, fs in frames.items():
                    tris = sum(
                        sets[name].meshes[n.mesh].n_faces
                        for n in sets[name].nodes
                        if n.mesh is not None
                    )
                    count = np.median([f.pass_seconds("count") for f in fs]) * 1e3
                    masked = np.median([work(f) for f in fs]) * 1e3
                    print(
                        f"    {name:<7} outline triangles {tris:>7,} | count {count:6.2f} ms"
                        f" | masked path {masked:6.1f} ms"
                        f" | with blur {np.median([ratio(f) for f in fs]):.3f}",
                        flush=True,
                    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
