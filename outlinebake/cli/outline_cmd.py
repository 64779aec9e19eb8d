"""``outlinebake outline IN -o OUT.glb``: the closed outline shell of each mesh."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..core.outline import OutlineOptions
from ..core.regions import ConcaveOptions, mesh_outline
from ..io.registry import write_scene
from ._common import (EXIT_FINDINGS, EXIT_OK, add_common, add_option_flags, emit,
                      mesh_command_inputs)

DESCRIPTION = """\
Build the OdSSAO outline of each mesh: the welded mesh with every vertex moved
by its integrated-normal offset (miter: every face exactly --extent away;
paper: along the unit normal), optionally simplified. Then prove it: the shell
is closed, and every source vertex and face centre lies inside it with a
clearance of at least --min-clearance x extent (a simplified shell grows its
extent until that holds). Self-intersections of the shell (deep concavities)
are counted and located. Exit code 1 when a shell does not enclose its mesh.
"""

EPILOG = """\
examples:
  outlinebake outline crate.glb -o crate.outline.glb --extent 0.25
  outlinebake outline statue.obj -o statue.outline.glb --simplify 0.5
  outlinebake outline --offset paper --extent-rel 0.02 box.stl -o box.outline.glb
"""


def register(sub) -> None:
    p = sub.add_parser("outline", help="write the closed outline shell of a mesh",
                       description=DESCRIPTION, epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", type=Path, metavar="IN", help="mesh file (closed meshes)")
    p.add_argument("-o", "--output", type=Path, metavar="OUT", required=True,
                   help="output file, e.g. NAME.outline.glb")
    p.add_argument("--json", action="store_true", help="print the outline reports as JSON")
    names = add_option_flags(p, OutlineOptions, title="outline options (also "
                             "[tool.outlinebake.outline] in the config)")
    concave_names = add_option_flags(p, ConcaveOptions, title="concave creases, rooms and open "
                                     "surfaces (also [tool.outlinebake.concave])")
    add_common(p)
    p.set_defaults(run=run, option_names=names, concave_names=concave_names)


def run(args: argparse.Namespace) -> int:
    from ._common import apply_flags

    options, scene, config = mesh_command_inputs(args, "outline")
    concave = apply_flags(config.options("concave"), args, args.concave_names)
    shells, reports = [], []
    for mesh in scene.meshes:
        shell, rep = mesh_outline(mesh, options, concave)
        shells.append(shell)
        reports.append({"mesh": mesh.name, **rep})
    write_scene(args.output, scene.replace_meshes(shells))
    ok = all(r["inside_all"] and r["closed"] for r in reports)
    if args.json:
        emit(json.dumps({"input": str(args.input), "output": str(args.output), "ok": ok,
                         "meshes": reports}, indent=2), None)
    elif not args.quiet:
        for r in reports:
            state = "encloses" if r["inside_all"] else "DOES NOT enclose"
            if r["kind"] == "slabs":
                detail = (f"{r['slabs']} slabs and {r['shells']} shells over {r['patches']} "
                          f"patches split at {r['crease_edges']} concave crease edges")
            else:
                detail = (f"min clearance {r['min_clearance']:.2f} x extent, "
                          f"{r['self_intersections']} self-intersecting faces")
            sys.stdout.write(
                f"{args.input}: mesh '{r['mesh']}' ({r['mesh_class']}): {r['faces_in']:,} -> "
                f"{r['faces_out']:,} faces, extent {r['extent']:.4g}, {state} its mesh "
                f"({detail})\n")
        sys.stdout.write(f"wrote {args.output}\n")
    return EXIT_OK if ok else EXIT_FINDINGS
