"""What the level benchmarks share: a level's scene and its outlines, read from a
bake's output folder or baked in memory as ``bake`` would (the ladder with class
``auto``, the wraps' own baked AO where Embree is installed)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from outlinebake.cli._level import load_inputs_outlines, read_inputs
from outlinebake.core.bakeao import scene_self_ao, with_baked_ao
from outlinebake.core.check import CheckOptions
from outlinebake.core.mesh import Scene
from outlinebake.core.scene_outline import SceneOutlineOptions, outline_scene
from outlinebake.render.reference import raytraced_ao


def level_and_outlines(level: str, outlines: str | None, extent: float) -> tuple[Scene, Scene]:
    """The scene of ``level`` (a file or a folder) and its outlines: those of the bake
    in ``outlines``, or (None) baked in memory with ``extent``, printing one JSON
    line (rungs, outline faces, seconds)."""
    inputs = [level]
    scene, pairs = read_inputs(inputs)
    if outlines:
        return scene, load_inputs_outlines(Path(outlines), inputs, pairs)
    t0 = time.perf_counter()
    res = outline_scene(
        scene, SceneOutlineOptions(check=CheckOptions(mesh_class="auto"), extent=extent)
    )
    # the wraps' own baked AO, as bake writes it (self-ao = auto)
    baked = with_baked_ao(scene, res.outlines, scene_self_ao(scene, res.meshes, raytraced_ao))
    summary = {
        "rungs": res.rungs(),
        "outline_faces": baked.n_faces,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary), flush=True)
    return scene, baked
