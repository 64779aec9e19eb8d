"""The outlines of a whole scene, in memory: the outline ladder on every placed mesh.

``bake`` runs the ladder per mesh of a file and writes side-cars;
:func:`outline_scene` does the same for a scene held in memory (what ``verify``,
``preview`` and ``bench`` draw when no side-car is given, a level of many files
included), with one extent in scene units for every mesh. Each mesh is checked
(:func:`~outlinebake.core.check.check_mesh`) and takes the first rung of
:func:`~outlinebake.core.ladder.outline_ladder` that proves its outline, so an
open or non-manifold mesh gets a repaired shell or a wrap instead of an error.
Everything here is data: no printing, no files.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from .check import CheckOptions, MeshReport, check_mesh
from .ladder import Rung, outline_ladder
from .mesh import Mesh, Scene
from .outline import OutlineOptions
from .regions import ConcaveOptions
from .repair import RepairOptions
from .wrap import WrapOptions

#: the suffix of an outline mesh's name (what ``bake`` writes and ``load_outlines`` keeps)
OUTLINE_SUFFIX = "_outline"


@dataclass
class MeshOutline:
    """How mesh ``index`` of the scene got its outline.

    ``rung`` is ``None`` for a mesh no node draws or without faces (nothing to
    outline); ``outline`` is ``None`` then and for the ``none`` rung (a mesh
    without size). ``report`` is the outline's report (the keys bake records:
    ``kind``, ``extent``, ``min_clearance``, ``faces_out``, ...), ``check`` the
    mesh's check report (its findings decided the rung).
    """

    index: int
    name: str
    rung: Rung | None
    reason: str
    outline: Mesh | None
    report: dict[str, Any] = field(default_factory=dict)
    check: MeshReport | None = None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        r = self.report
        return {"index": self.index, "name": self.name,
                "rung": None if self.rung is None else str(self.rung), "reason": self.reason,
                "kind": r.get("kind"), "extent": r.get("extent"),
                "clearance": r.get("min_clearance"),
                "faces_in": None if self.check is None else self.check.n_faces,
                "faces_out": 0 if self.outline is None else self.outline.n_faces,
                "findings": [] if self.check is None else sorted({f.code for f in
                                                                  self.check.findings})}


@dataclass
class SceneOutline:
    """The outlines of a scene: one :class:`MeshOutline` per mesh (in scene order) and
    ``outlines``, a scene with the source's nodes whose meshes are the outlines (a mesh
    without an outline has an empty one)."""

    meshes: list[MeshOutline]
    outlines: Scene
    extent: float

    def rungs(self) -> dict[str, int]:
        """Meshes per rung (``shell``, ``slabs``, ``repaired``, ``wrap``, ``none``)."""
        return dict(Counter(str(m.rung) for m in self.meshes if m.rung is not None))

    @property
    def warnings(self) -> list[str]:
        return [w for m in self.meshes for w in m.warnings]

    def to_dict(self) -> dict[str, Any]:
        return {"extent": self.extent, "rungs": self.rungs(),
                "meshes": [m.to_dict() for m in self.meshes]}


def outline_scene(scene: Scene, outline_options: OutlineOptions | None = None,
                  concave_options: ConcaveOptions | None = None,
                  repair_options: RepairOptions | None = None,
                  wrap_options: WrapOptions | None = None,
                  check_options: CheckOptions | None = None, *,
                  extent: float | None = None, max_fill_area: float = 0.25,
                  progress=None) -> SceneOutline:
    """An outline for every placed mesh of ``scene`` by the outline ladder.

    ``extent`` (scene units) overrides ``outline_options.extent`` for every mesh: a
    scene (a level of many files) needs one AO radius, and so one extent; without
    either, each mesh gets ``extent_rel`` of its own diagonal. ``check_options``
    decide which meshes are closed (its ``mesh_class`` is the ladder's class:
    ``open`` allows slabs without repair; ``auto`` takes closed inward parts as
    rooms). ``max_fill_area``: as ``bake --max-fill-area``. ``progress(i, n, name)``
    is called after each mesh. Never raises for a bad mesh: the wrap serves anything
    the other rungs cannot prove.
    """
    outline_options = outline_options or OutlineOptions()
    if extent is not None:
        outline_options = dataclasses.replace(outline_options, extent=float(extent))
    concave_options = concave_options or ConcaveOptions()
    repair_options = repair_options or RepairOptions()
    check_options = check_options or CheckOptions()
    results: list[MeshOutline] = []
    shells: list[Mesh] = []
    n = len(scene.meshes)
    for i, mesh in enumerate(scene.meshes):
        nodes = scene.nodes_of(i)
        if not nodes or not mesh.n_faces:
            results.append(MeshOutline(i, mesh.name, None, "not drawn" if not nodes
                                       else "no faces", None))
            shells.append(_empty(mesh))
        else:
            rep = check_mesh(mesh, check_options, transform=nodes[0].transform,
                             file=scene.source, node=nodes[0].path,
                             nodes=tuple(nd.path for nd in nodes))
            out = outline_ladder(mesh, rep, outline_options, concave_options, repair_options,
                                 wrap_options, max_fill_area=max_fill_area,
                                 mesh_class=check_options.mesh_class)
            warnings = list(out.warnings)
            if out.outline is None:
                warnings.append(f"mesh '{mesh.name}': {out.reason}")
                shells.append(_empty(mesh))
            else:
                meta = {"source_mesh": mesh.name, "rung": str(out.rung), "reason": out.reason,
                        "kind": out.report.get("kind"), "extent": out.report.get("extent")}
                shells.append(out.outline.replace(name=f"{mesh.name}{OUTLINE_SUFFIX}",
                                                  metadata={"extras": {"outlinebake": meta}}))
            results.append(MeshOutline(i, mesh.name, out.rung, out.reason, out.outline,
                                       out.report, rep, warnings))
        if progress:
            progress(i + 1, n, mesh.name)
    ext = outline_options.extent
    return SceneOutline(results, scene.replace_meshes(shells),
                        float(ext) if ext is not None else float("nan"))


def _empty(mesh: Mesh) -> Mesh:
    return Mesh(f"{mesh.name}{OUTLINE_SUFFIX}", mesh.vertices[:0], mesh.faces[:0])
