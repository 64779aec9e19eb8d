"""outlinebake: prepare meshes for Outline-dependent Screen-Space Ambient Occlusion.

The library under the ``outlinebake`` command::

    import outlinebake as ob
    scene = ob.read_scene("props/crate.glb")
    for report in ob.check_scene(scene):
        for finding in report.findings:
            print(finding.code, finding.message)
    fixed, report = ob.repair_mesh(scene.meshes[0])
    shell, proof = ob.outline_shell(fixed, ob.OutlineOptions(extent=0.05))
    run = ob.bake_assets(["props/"], out_dir="build/outlines")
"""

from ._version import __version__
from .bake import AssetResult, AssetStatus, BakeOptions, BakeRun
from .bake import bake as bake_assets  # the module outlinebake.bake keeps its name
from .config import Config, load_config
from .core.check import (
    RULES,
    CheckOptions,
    FileReport,
    Finding,
    Location,
    MeshReport,
    Rule,
    Severity,
    check_mesh,
    check_scene,
)
from .core.clearance import measure_clearance
from .core.coverage import coverage
from .core.mesh import Mesh, Node, Scene, weld
from .core.normals import (
    IntegratedNormals,
    NormalsOptions,
    OffsetOptions,
    Offsets,
    integrated_normals,
    vertex_offsets,
)
from .core.outline import OutlineOptions, OutlineReport, outline_shell
from .core.repair import RepairOptions, RepairReport, repair_mesh
from .errors import (
    ConfigError,
    InputError,
    MissingDependencyError,
    OutlinebakeError,
    ReadError,
    RepairError,
    UnknownFormatError,
    WriteError,
)
from .io import formats, read_scene, write_scene

__all__ = [
    "__version__",
    "Config",
    "load_config",
    "RULES",
    "CheckOptions",
    "FileReport",
    "Finding",
    "Location",
    "MeshReport",
    "Rule",
    "Severity",
    "check_mesh",
    "check_scene",
    "Mesh",
    "Node",
    "Scene",
    "weld",
    "RepairOptions",
    "RepairReport",
    "repair_mesh",
    "ConfigError",
    "InputError",
    "MissingDependencyError",
    "OutlinebakeError",
    "ReadError",
    "RepairError",
    "UnknownFormatError",
    "WriteError",
    "formats",
    "read_scene",
    "write_scene",
    "IntegratedNormals",
    "NormalsOptions",
    "Offsets",
    "OffsetOptions",
    "integrated_normals",
    "vertex_offsets",
    "OutlineOptions",
    "OutlineReport",
    "measure_clearance",
    "coverage",
    "outline_shell",
    "AssetResult",
    "AssetStatus",
    "BakeOptions",
    "BakeRun",
    "bake_assets",
]
