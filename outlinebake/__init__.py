"""outlinebake: prepare meshes for Outline-dependent Screen-Space Ambient Occlusion.

The library under the ``outlinebake`` command::

    import outlinebake as ob
    scene = ob.read_scene("props/crate.glb")
    for report in ob.check_scene(scene):
        for finding in report.findings:
            print(finding.code, finding.message)
    fixed, report = ob.repair_mesh(scene.meshes[0])
"""

from ._version import __version__
from .config import Config, load_config
from .core.check import (RULES, CheckOptions, FileReport, Finding, Location, MeshReport, Rule,
                         Severity, check_mesh, check_scene)
from .core.mesh import Mesh, Node, Scene, weld
from .core.repair import RepairOptions, RepairReport, repair_mesh
from .errors import (ConfigError, InputError, MissingDependencyError, OutlinebakeError,
                     ReadError, RepairError, UnknownFormatError, WriteError)
from .io import formats, read_scene, write_scene

__all__ = [
    "__version__", "Config", "load_config", "RULES", "CheckOptions", "FileReport", "Finding",
    "Location", "MeshReport", "Rule", "Severity", "check_mesh", "check_scene", "Mesh", "Node",
    "Scene", "weld", "RepairOptions", "RepairReport", "repair_mesh", "ConfigError",
    "InputError", "MissingDependencyError", "OutlinebakeError", "ReadError", "RepairError",
    "UnknownFormatError", "WriteError", "formats", "read_scene", "write_scene",
]
