"""``outlinebake outline IN -o OUT.glb``: the closed outline shell of each mesh."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from ..core.mesh import MESH_CLASSES
from ..core.outline import OutlineOptions
from ..core.regions import ConcaveOptions
from ..io.registry import write_scene
from ._common import EXIT_FINDINGS, EXIT_OK, add_common, add_option_flags, emit, mesh_command_inputs

DESCRIPTION = """\
Build the OdSSAO outline of each mesh: the welded mesh with every vertex moved
by its integrated-normal offset (miter: every face exactly --extent away;
paper: along the unit normal), optionally simplified. Then prove it: the shell
is closed, and every source vertex and face centre lies inside it with a
clearance of at least --min-clearance x extent (a simplified shell grows its
extent until that holds). Self-intersections of the shell (deep concavities)
are counted and located.

A mesh that is not closed takes the next rung of the outline ladder, as in
bake: repaired and then its shell, crease slabs (--class open), or a wrap that
encloses any triangle soup (docs/real-content.md); each mesh says which.
With --strict only closed meshes are outlined: exit code 1 and nothing written
when a mesh is not closed or its shell does not enclose it.
"""

EPILOG = """\
examples:
  outlinebake outline crate.glb -o crate.outline.glb --extent 0.25
  outlinebake outline statue.obj -o statue.outline.glb --simplify 0.5
  outlinebake outline --offset paper --extent-rel 0.02 box.stl -o box.outline.glb
"""


def register(sub) -> None:
    p = sub.add_parser(
        "outline",
        help="write the closed outline shell of a mesh",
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
        help="output file, e.g. NAME.outline.glb",
    )
    p.add_argument("--json", action="store_true", help="print the outline reports as JSON")
    p.add_argument(
        "--class",
        dest="mesh_class",
        choices=MESH_CLASSES,
        help="treat every mesh as an object, a room or an open surface "
        "(default: object, or the config's overrides)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="outline closed meshes only; exit 1 and write nothing otherwise",
    )
    names = add_option_flags(
        p, OutlineOptions, title="outline options (also [tool.outlinebake.outline] in the config)"
    )
    concave_names = add_option_flags(
        p,
        ConcaveOptions,
        title="concave creases, rooms and open surfaces (also [tool.outlinebake.concave])",
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names, concave_names=concave_names)


def run(args: argparse.Namespace) -> int:
    from ..core.scene_outline import SceneOutlineOptions, iter_outlines
    from ..core.wrap import WrapOptions
    from ._common import apply_flags

    options, scene, config = mesh_command_inputs(args, "outline")
    concave = apply_flags(config.options("concave"), args, args.concave_names)
    check_options = config.check_options_for(args.input)
    if args.mesh_class:
        check_options = dataclasses.replace(check_options, mesh_class=args.mesh_class)
    cls = check_options.mesh_class
    opts = SceneOutlineOptions(
        outline=options,
        concave=concave,
        repair=config.options("repair"),
        wrap=config.options("wrap", WrapOptions),
        check=check_options,
        strict=args.strict,
        undrawn=True,
    )
    shells, reports = [], []
    for mesh, out in zip(scene.meshes, iter_outlines(scene, opts)):
        found = {} if out.report is None else out.report.to_dict()
        if args.strict and out.outline is not None:
            rep = {**found, "rung": str(out.rung)}
        else:
            rep = {
                "kind": "none",
                "inside_all": False,
                "closed": False,
                "extent": 0.0,
                "faces_in": mesh.n_faces,
                "faces_out": 0,
                "mesh_class": cls,
                **found,
                "rung": str(out.rung),
                "reason": out.reason,
            }
        shells.append(
            out.outline if out.outline is not None else mesh.replace(faces=mesh.faces[:0])
        )
        reports.append({"mesh": mesh.name, **rep})
    ok = all(r["inside_all"] and r["closed"] for r in reports if r["rung"] != "none")
    written = ok or not args.strict
    if written:
        write_scene(args.output, scene.replace_meshes(shells))
    if args.json:
        emit(
            json.dumps(
                {
                    "input": str(args.input),
                    "output": str(args.output),
                    "ok": ok,
                    "written": written,
                    "meshes": reports,
                },
                indent=2,
            ),
            None,
        )
    elif not args.quiet:
        for r in reports:
            state = "encloses" if r["inside_all"] else "DOES NOT enclose"
            if r["kind"] == "slabs":
                detail = (
                    f"{r['slabs']} slabs and {r['shells']} shells over {r['patches']} "
                    f"patches split at {r['crease_edges']} concave crease edges"
                )
            elif r["kind"] == "wrap":
                detail = f"min clearance {r['min_clearance']:.2f} x extent, {r['method']}"
            elif r["kind"] == "none":
                detail = r.get("reason", "")
            else:
                detail = (
                    f"min clearance {r['min_clearance']:.2f} x extent, "
                    f"{r['self_intersections']} self-intersecting faces"
                )
            why = (
                f" [{r['rung']}: {r['reason']}]" if r.get("reason") not in (None, "closed") else ""
            )
            sys.stdout.write(
                f"{args.input}: mesh '{r['mesh']}' ({r['mesh_class']}): {r['faces_in']:,} -> "
                f"{r['faces_out']:,} faces, extent {r['extent']:.4g}, {state} its mesh "
                f"({detail}){why}\n"
            )
        sys.stdout.write(
            f"wrote {args.output}\n"
            if written
            else f"nothing written to {args.output}: an outline does not enclose its mesh\n"
        )
    return EXIT_OK if ok else EXIT_FINDINGS
