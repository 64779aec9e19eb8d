"""``outlinebake repair IN -o OUT``: make meshes closed polyhedra (manifold3d as the guarantee)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
from pathlib import Path

from ..core.mesh import MESH_CLASSES
from ..core.repair import RepairOptions, repair_mesh
from ..errors import RepairError
from ..io.registry import atomic_path, format_for, read_scene, write_scene
from ._common import (
    EXIT_FINDINGS,
    EXIT_OK,
    UsageError,
    add_common,
    add_option_flags,
    apply_flags,
    args_config,
    emit,
)

DESCRIPTION = """\
Repair meshes so that they pass 'outlinebake check': weld coincident vertices,
drop degenerate and duplicate faces, make the winding consistent and the
orientation outward (inward for rooms), fill holes, and pass the result
through manifold3d as the guarantee of a manifold. Reports what changed and
how far the surface moved (Hausdorff distance); refuses a repair that moves
it more than --max-deviation. The source file is never changed unless
--in-place is given (a backup IN.bak is kept then). Writes are atomic.
"""

EPILOG = """\
examples:
  outlinebake repair broken.obj -o fixed.obj
  outlinebake repair scan.stl -o scan.glb --max-deviation 0.002
  outlinebake repair --class room hall.glb -o hall_fixed.glb
  outlinebake repair --in-place prop.glb        # keeps prop.glb.bak
"""


def register(sub) -> None:
    p = sub.add_parser(
        "repair",
        help="repair meshes into closed polyhedra",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("input", type=Path, metavar="IN", help="mesh file to repair")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUT",
        help="where to write the repaired mesh (format from its suffix)",
    )
    p.add_argument(
        "--in-place", action="store_true", help="overwrite IN (after copying it to IN.bak)"
    )
    p.add_argument(
        "--class",
        dest="class_",
        choices=MESH_CLASSES,
        help="object (closed, outward), room (closed, inward) or open; default: "
        "object, or the config's overrides",
    )
    p.add_argument("--json", action="store_true", help="print the repair report as JSON")
    names = add_option_flags(
        p,
        RepairOptions,
        skip=("mesh_class",),
        title="repair options (also [tool.outlinebake.repair] in the config)",
    )
    add_common(p)
    p.set_defaults(run=run, option_names=names)


def run(args: argparse.Namespace) -> int:
    if args.in_place == bool(args.output):
        raise UsageError("give exactly one of -o OUT or --in-place")
    src: Path = args.input
    out: Path = src if args.in_place else args.output
    format_for(src)
    format_for(out, write=True)
    config = args_config(args)
    options = apply_flags(config.options("repair"), args, args.option_names)
    cls = args.class_ or config.mesh_class_for(src) or options.mesh_class
    options = dataclasses.replace(options, mesh_class=cls)

    scene = read_scene(src)
    meshes, reports, failures = [], [], []
    for mesh in scene.meshes:
        try:
            fixed, rep = repair_mesh(mesh, options)
        except RepairError as exc:
            failures.append({"mesh": mesh.name, "error": str(exc)})
            continue
        meshes.append(fixed)
        reports.append({"mesh": mesh.name, **rep.to_dict()})
    result = {
        "input": str(src),
        "output": str(out),
        "class": cls,
        "meshes": reports,
        "failures": failures,
        "written": not failures,
    }
    if not failures:
        repaired = scene.replace_meshes(meshes)
        if args.in_place:
            backup = src.with_name(src.name + ".bak")
            with atomic_path(backup) as tmp:
                shutil.copy2(src, tmp)
            result["backup"] = str(backup)
        write_scene(out, repaired)
    if args.json:
        emit(json.dumps(result, indent=2), None)
    elif not args.quiet:
        _print_text(result)
    return EXIT_OK if not failures else EXIT_FINDINGS


def _print_text(result: dict) -> None:
    w = sys.stdout.write
    for r in result["meshes"]:
        w(f"{result['input']}: mesh '{r['mesh']}': " + r.get("summary", "repaired") + "\n")
    for f in result["failures"]:
        w(f"{result['input']}: mesh '{f['mesh']}': not repaired: {f['error']}\n")
    if result["written"]:
        extra = f" (backup {result['backup']})" if "backup" in result else ""
        w(f"wrote {result['output']}{extra}\n")
    else:
        w(
            f"nothing written: {len(result['failures'])} of "
            f"{len(result['failures']) + len(result['meshes'])} meshes could not be repaired\n"
        )
