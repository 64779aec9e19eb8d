"""The outlines of a whole scene: one outline per placed mesh, and how each was made.

:func:`outline_scene` is the one loop over a scene's meshes that every command
uses: ``bake`` (which writes the result as side-cars), ``outline`` (one file's
shells), and ``verify``, ``preview`` and ``bench`` (which draw outlines baked in
memory when no side-car is given, a level of many files included, with one
extent in scene units for every mesh). Each mesh is checked
(:func:`~outlinebake.core.check.check_mesh`, unless the caller already has the
reports) and takes the first rung of :func:`~outlinebake.core.ladder.outline_ladder`
that proves its outline, so an open or non-manifold mesh gets a repaired shell or
a wrap instead of an error. With ``strict`` it takes no rung: a mesh that is not
closed gets no outline (``Rung.NONE``, :data:`NOT_CLOSED`) and the outline of a
closed one is reported whether or not it is proven (:attr:`MeshOutline.proven`).
Everything here is data: no printing, no files.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .check import CheckOptions, MeshReport, check_mesh
from .ladder import Rung, outline_ladder
from .mesh import Mesh, Node, Scene
from .outline import OutlineOptions
from .outline_result import OutlineResult
from .planar import merge_coplanar
from .regions import ConcaveOptions, mesh_outline
from .repair import RepairOptions
from .topology import is_closed
from .wrap import WrapOptions

#: the suffix of an outline mesh's name (what ``bake`` writes and ``load_outlines`` keeps)
OUTLINE_SUFFIX = "_outline"

#: the reason of a mesh that ``strict`` does not outline
NOT_CLOSED = "not closed"

#: a node whose least scale is under this times its largest flattens the mesh
_FLAT = 1e-9
#: node scales this near 1 are 1 (float noise of a rotation matrix)
_UNIT = 1e-9


@dataclass(frozen=True)
class SceneOutlineOptions:
    """How :func:`outline_scene` outlines each mesh.

    ``extent`` (scene units) overrides ``outline.extent`` for every mesh: a scene
    (a level of many files) needs one AO radius, and so one extent; without
    either, each mesh gets ``extent_rel`` of its own diagonal. An extent in scene
    units is taken into each mesh's own units through the nodes that draw it
    (:func:`node_scale`), so that a mesh under a scaled node (a glTF in
    centimetres under a 0.01 node, a quantized mesh) clears it in the world. ``check`` decides
    which meshes are closed (its ``mesh_class`` is the ladder's class: ``open``
    allows slabs without repair; ``auto`` takes closed inward parts as rooms).
    ``max_fill_area``: as ``bake --max-fill-area``. ``strict``: closed meshes only,
    no ladder (``bake --strict``, ``outline --strict``). ``undrawn``: also outline
    the meshes no node draws (``outline`` writes every mesh of its file).
    """

    outline: OutlineOptions = field(default_factory=OutlineOptions)
    concave: ConcaveOptions = field(default_factory=ConcaveOptions)
    repair: RepairOptions = field(default_factory=RepairOptions)
    wrap: WrapOptions = field(default_factory=WrapOptions)
    check: CheckOptions = field(default_factory=CheckOptions)
    max_fill_area: float = 0.25
    extent: float | None = None
    strict: bool = False
    undrawn: bool = False

    def outline_options(self) -> OutlineOptions:
        """``outline`` with :attr:`extent` in place of its own, where one is given."""
        if self.extent is None:
            return self.outline
        return dataclasses.replace(self.outline, extent=float(self.extent))


@dataclass
class MeshOutline:
    """How mesh ``index`` of the scene got its outline.

    ``rung`` is ``None`` for a mesh that was not outlined (no node draws it);
    ``outline`` is ``None`` then and for the ``none`` rung (a mesh without size or
    valid faces, or one ``strict`` refuses as :data:`NOT_CLOSED`). ``report`` is
    the outline's :class:`~outlinebake.core.outline_result.OutlineResult` (``None``
    where there is no outline), ``check`` the mesh's check report (its findings decided
    the rung), ``nodes`` how many nodes draw the mesh, ``seconds`` the time its
    outline took.
    """

    index: int
    name: str
    rung: Rung | None
    reason: str
    outline: Mesh | None
    report: OutlineResult | None = None
    check: MeshReport | None = None
    warnings: list[str] = field(default_factory=list)
    nodes: int = 0
    seconds: float = 0.0
    scale: float = 1.0

    @property
    def extent(self) -> float | None:
        """The extent the outline clears its mesh by, as a multiple of
        ``report.min_clearance``, in scene units (the report's own is in the mesh's
        units); ``None`` where there is no outline."""
        return None if self.report is None else self.report.extent * self.scale

    @property
    def proven(self) -> bool:
        """Whether the outline is closed and encloses its mesh (every ladder rung but
        ``none`` is; a ``strict`` outline may not be)."""
        return self.outline is not None and self.report is not None and self.report.proven

    def to_dict(self) -> dict[str, Any]:
        r = self.report
        return {
            "index": self.index,
            "name": self.name,
            "rung": None if self.rung is None else str(self.rung),
            "reason": self.reason,
            "kind": None if r is None else r.kind,
            "extent": self.extent,
            "clearance": None if r is None else r.min_clearance,
            "faces_in": None if self.check is None else self.check.n_faces,
            "faces_out": 0 if self.outline is None else self.outline.n_faces,
            "findings": [] if self.check is None else sorted({f.code for f in self.check.findings}),
        }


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
        return {
            "extent": self.extent,
            "rungs": self.rungs(),
            "meshes": [m.to_dict() for m in self.meshes],
        }


def node_scale(nodes: Sequence[Node]) -> float:
    """The least factor by which the transforms of ``nodes`` stretch a distance: the
    smallest singular value of their linear parts (1 for none, and for pure rotations
    and translations), so that a distance ``d`` in the mesh's own units is at least
    ``node_scale * d`` in the world wherever the mesh is drawn. Nodes that flatten the
    mesh (a zero or non-finite scale: nothing of it is seen there) are left out."""
    least = math.inf
    for node in nodes:
        linear = np.asarray(node.transform, np.float64)[:3, :3]
        if not np.all(np.isfinite(linear)):
            continue
        sv = np.linalg.svd(linear, compute_uv=False)
        if sv[-1] > _FLAT * sv[0]:
            least = min(least, float(sv[-1]))
    if not math.isfinite(least) or abs(least - 1.0) <= _UNIT:
        return 1.0
    return least


def outline_mesh(
    mesh: Mesh,
    check: MeshReport,
    options: SceneOutlineOptions,
    *,
    index: int = 0,
    nodes: int = 0,
    scale: float = 1.0,
) -> MeshOutline:
    """The outline of one mesh (its check report ``check``) as ``options`` ask:
    the ladder's first proven rung, or with ``strict`` its shell or slabs (proven
    or not) when it is closed. ``scale``: :func:`node_scale` of the nodes that draw
    it; an extent in scene units is divided by it. Never raises for a bad mesh."""
    outline = options.outline_options()
    if outline.extent is not None and scale != 1.0:
        outline = dataclasses.replace(outline, extent=outline.extent / scale)
    concave = options.concave
    t0 = time.perf_counter()
    if options.strict:
        if concave.mode != "split" and not is_closed(
            mesh.vertices, mesh.faces, outline.weld_tolerance
        ):
            return MeshOutline(
                index,
                mesh.name,
                Rung.NONE,
                NOT_CLOSED,
                None,
                None,
                check,
                nodes=nodes,
                seconds=_since(t0),
                scale=scale,
            )
        shell, rep = mesh_outline(mesh, outline, concave)
        shell, rep = _merged(shell, rep, outline)
        rung = Rung.SLABS if rep.kind == "slabs" else Rung.SHELL
        return MeshOutline(
            index,
            mesh.name,
            rung,
            "closed",
            shell,
            rep,
            check,
            nodes=nodes,
            seconds=_since(t0),
            scale=scale,
        )
    out = outline_ladder(
        mesh,
        check,
        outline,
        concave,
        options.repair,
        options.wrap,
        max_fill_area=options.max_fill_area,
        mesh_class=options.check.mesh_class,
    )
    warnings = list(out.warnings)
    if out.outline is None:
        warnings.append(f"mesh '{mesh.name}': {out.reason}")
    shell, rep = _merged(out.outline, out.report, outline)
    return MeshOutline(
        index,
        mesh.name,
        out.rung,
        out.reason,
        shell,
        rep,
        check,
        warnings,
        nodes=nodes,
        seconds=_since(t0),
        scale=scale,
    )


def _merged(
    shell: Mesh | None, rep: OutlineResult | None, options: OutlineOptions
) -> tuple[Any, Any]:
    """The outline with its coplanar faces merged (``options.merge_coplanar``) and its
    report saying so; as it was where nothing merges. Wraps are left out: they are
    simplified already, and on the corpus 207 of them lost 562 of 111,162 faces for
    60 % of the merge's time."""
    if shell is None or rep is None or not options.merge_coplanar or rep.kind == "wrap":
        return shell, rep
    merged = merge_coplanar(shell)
    if merged is None:
        return shell, rep
    out, deviation = merged
    return out, rep.merged(out.n_faces, deviation)


def iter_outlines(
    scene: Scene,
    options: SceneOutlineOptions | None = None,
    *,
    reports: Sequence[MeshReport] | None = None,
) -> Iterator[MeshOutline]:
    """:func:`outline_mesh` of every mesh of ``scene`` in order, one at a time (a caller
    may stop at the first it cannot use). ``reports``: the meshes' check reports, if the
    caller has them (else each outlined mesh is checked here, located in the world
    space of its first node). A mesh no node draws is not outlined (rung ``None``,
    reason ``not drawn``) unless ``options.undrawn``."""
    options = options or SceneOutlineOptions()
    for i, mesh in enumerate(scene.meshes):
        nodes = scene.nodes_of(i)
        if not nodes and not options.undrawn:
            yield MeshOutline(
                i, mesh.name, None, "not drawn", None, check=None if reports is None else reports[i]
            )
            continue
        if reports is not None:
            rep = reports[i]
        else:
            rep = check_mesh(
                mesh,
                options.check,
                transform=nodes[0].transform if nodes else None,
                file=scene.source,
                node=nodes[0].path if nodes else "",
                nodes=tuple(nd.path for nd in nodes),
            )
        yield outline_mesh(mesh, rep, options, index=i, nodes=len(nodes), scale=node_scale(nodes))


def outline_scene(
    scene: Scene,
    options: SceneOutlineOptions | None = None,
    *,
    reports: Sequence[MeshReport] | None = None,
    progress: Callable[[int, int, str], Any] | None = None,
) -> SceneOutline:
    """An outline for every placed mesh of ``scene`` (:func:`iter_outlines`).

    ``progress(i, n, name)`` is called after each mesh. Never raises for a bad
    mesh: the wrap serves anything the other rungs cannot prove.
    """
    options = options or SceneOutlineOptions()
    results: list[MeshOutline] = []
    n = len(scene.meshes)
    for res in iter_outlines(scene, options, reports=reports):
        results.append(res)
        if progress:
            progress(res.index + 1, n, res.name)
    ext = options.outline_options().extent
    return SceneOutline(
        results, outlines_scene(scene, results), float(ext) if ext is not None else float("nan")
    )


def outlines_scene(scene: Scene, results: Sequence[MeshOutline]) -> Scene:
    """``scene`` with each mesh replaced by its outline, named ``<mesh>_outline`` and
    carrying its rung in ``extras.outlinebake`` (an empty mesh where there is none)."""
    shells: list[Mesh] = []
    for mesh, res in zip(scene.meshes, results):
        if res.outline is None or res.report is None:
            shells.append(Mesh(f"{mesh.name}{OUTLINE_SUFFIX}", mesh.vertices[:0], mesh.faces[:0]))
            continue
        meta = {
            "source_mesh": mesh.name,
            "rung": str(res.rung),
            "reason": res.reason,
            "kind": res.report.kind,
            "extent": res.report.extent,
        }
        shells.append(
            res.outline.replace(
                name=f"{mesh.name}{OUTLINE_SUFFIX}", metadata={"extras": {"outlinebake": meta}}
            )
        )
    return scene.replace_meshes(shells)


def _since(t0: float) -> float:
    return round(time.perf_counter() - t0, 4)
