"""What `preview` and `verify` share: the scene, its outlines, the cameras, the options."""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

from ..io.level import one_extent
from ..render.renderer import RenderOptions
from ._common import add_option_flags, apply_flags

log = logging.getLogger(__name__)


def add_render_arguments(p: argparse.ArgumentParser) -> list[str]:
    p.add_argument(
        "scenes",
        type=Path,
        nargs="+",
        metavar="SCENE",
        help="the scene (any readable format); several files or a folder "
        "(recursively) are one scene, a level",
    )
    p.add_argument(
        "--outlines",
        type=Path,
        metavar="SIDECAR",
        help="the scene's outline side-car (NAME.outline.glb from 'outlinebake "
        "bake'), or for a level the bake's output folder (-o DIR); without "
        "it the outlines are baked in memory with the AO radius as extent",
    )
    p.add_argument(
        "--camera",
        action="append",
        metavar="EYE:TARGET[:FOV]",
        default=[],
        help="a view: 'EX,EY,EZ:TX,TY,TZ[:FOV]' in scene units, FOV vertical in "
        "degrees (repeatable); default: the glTF's cameras, else --views "
        "views framed around the scene (from inside, for a room)",
    )
    names = add_option_flags(
        p, RenderOptions, title="render options (also [tool.outlinebake.render] in the config)"
    )
    from ..core.regions import ConcaveOptions

    p.set_defaults(
        concave_names=add_option_flags(
            p,
            ConcaveOptions,
            title="outlines baked in memory: concave creases, rooms, open "
            "surfaces (also [tool.outlinebake.concave])",
        )
    )
    return names


def concave_options(args: argparse.Namespace, config):
    """The concave options of the config with the flags given applied."""
    return apply_flags(config.options("concave"), args, args.concave_names)


def load_inputs(args: argparse.Namespace, config, render_names: list[str], views: int):
    """``(render options, scene, outlines or None, cameras)`` under ``config``."""
    from ..render.camera import auto_views, gltf_cameras, parse_camera
    from ._level import display_path, load_inputs_outlines, read_inputs

    render = apply_flags(config.options("render"), args, render_names)
    scene, level = read_inputs(args.scenes)  # level: its (file, base) pairs, else None
    args.scene = display_path(args.scenes)
    records: list = []
    outlines = (
        load_inputs_outlines(args.outlines, args.scenes, level, records) if args.outlines else None
    )
    if outlines is not None and render.radius is None:
        # no radius asked for: the one the side-cars were baked for, when they record one
        baked = one_extent(records)
        if baked is not None:
            render = dataclasses.replace(render, radius=baked)
            log.info("AO radius %.4g: the extent the side-cars were baked with", baked)
    if args.camera:
        cameras = [parse_camera(c, scene.up_axis) for c in args.camera]
    else:
        cameras = (gltf_cameras(args.scene) if level is None else []) or auto_views(
            scene, views, aspect=render.width / render.height
        )
    return render, scene, outlines, cameras
