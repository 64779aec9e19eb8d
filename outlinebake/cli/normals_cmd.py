"""``outlinebake normals IN -o OUT``: write integrated normals for vertex-shader outlines."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..core.normals import vertex_offsets
from ..core.outline import OutlineOptions
from ..io.registry import write_scene
from ._common import add_common, add_option_flags, emit, mesh_command_inputs

DESCRIPTION = """\
Compute the deduplicated integrated normals of the paper's Algorithm 2 and
write the mesh with them as its NORMAL attribute, for engines that extrude
outlines in a vertex shader (position + NORMAL * extent). The mesh keeps its
vertex layout; split vertices (UV seams, hard edges) get the same normal, so
the extruded outline has no cracks. With --offset miter (the default) the
exact corner-correct offset direction is written too, as the custom glTF
attribute _OUTLINE_OFFSET (position + _OUTLINE_OFFSET * extent keeps every
face exactly extent away).
"""

EPILOG = """\
examples:
  outlinebake normals crate.glb -o crate.normals.glb
  outlinebake normals --dedup-angle 5 --offset paper hall.obj -o hall.normals.glb
"""


def register(sub) -> None:
    p = sub.add_parser(
        "normals",
        help="write integrated normals (NORMAL) for vertex-shader outlines",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", type=Path, metavar="IN", help="mesh file")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUT",
        required=True,
        help="output file (.glb or .gltf keep every attribute)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    names = add_option_flags(
        p,
        OutlineOptions,
        title="normal options (also [tool.outlinebake.outline] in the config)",
        only=("weld_tolerance", "dedup_angle", "extent", "extent_rel", "offset", "miter_limit"),
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names)


def run(args: argparse.Namespace) -> int:
    options, scene, _ = mesh_command_inputs(args, "outline")
    meshes, rows = [], []
    for mesh in scene.meshes:
        off = vertex_offsets(
            mesh.vertices, mesh.faces, options.offset_options(), options.normals_options()
        )
        n = off.normals.normals.copy()
        unused = off.normals.count == 0
        n[unused] = (0.0, 0.0, 1.0)  # glTF wants unit normals; these vertices draw nothing
        attrs = {"NORMAL": n}
        if options.offset == "miter":
            attrs["_OUTLINE_OFFSET"] = off.offsets / off.extent if off.extent > 0 else n
        meshes.append(mesh.replace(attributes=attrs))
        rows.append(
            {
                "mesh": mesh.name,
                "vertices": mesh.n_vertices,
                "welded_vertices": len(off.normals.welded.vertices),
                "multi_normal_vertices": int(np.sum(off.normals.welded_count > 1)),
                "fallback_vertices": len(off.normals.fallback),
                "clamped_vertices": len(off.clamped),
                "degenerate_faces": len(off.normals.degenerate_faces),
                "extent": off.extent,
            }
        )
    out = scene.replace_meshes(meshes)
    write_scene(args.output, out)
    if args.json:
        emit(
            json.dumps(
                {"input": str(args.input), "output": str(args.output), "meshes": rows}, indent=2
            ),
            None,
        )
    elif not args.quiet:
        for r in rows:
            sys.stdout.write(
                f"{args.input}: mesh '{r['mesh']}': {r['vertices']:,} vertices, "
                f"{r['multi_normal_vertices']:,} on creases, "
                f"{r['fallback_vertices']} fallbacks, {r['clamped_vertices']} "
                "clamped\n"
            )
        sys.stdout.write(f"wrote {args.output}\n")
    return 0
