"""The outline of one mesh as every builder reports it: :class:`OutlineResult`.

:func:`~outlinebake.core.regions.mesh_outline` gives a closed shell
(:func:`~outlinebake.core.outline.outline_shell`) or crease slabs
(:func:`~outlinebake.core.regions.concave_outline`), the outline ladder a
repaired shell or a wrap (:func:`~outlinebake.core.wrap.wrap_outline`). Each
builder has its own report (:class:`~outlinebake.core.outline.OutlineReport`,
:class:`ConcaveReport`, :class:`~outlinebake.core.wrap.WrapReport`);
:class:`OutlineResult` holds the fields they share, typed, and the builder's
own report as its per-kind part. Data only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from .outline import OutlineReport
from .repair import RepairReport
from .wrap import WrapReport


@dataclass
class ConcaveReport:
    """What :func:`~outlinebake.core.regions.concave_outline` built. Data only."""

    name: str
    mode: str
    mesh_class: str
    extent: float
    components: list[dict] = field(default_factory=list)
    patches: int = 0
    crease_edges: int = 0
    slabs: int = 0
    shells: int = 0
    faces_in: int = 0
    faces_out: int = 0
    inside_all: bool = False
    min_count: int = 0
    uncovered: int = 0  #: source vertices and face centres inside no slab
    thinned_patches: int = 0  #: slabs rebuilt thinner because they folded over
    closed: bool = False

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class OutlineResult:
    """The outline of one mesh: what it is and whether it is proven. Data only.

    ``kind``: ``"shell"``, ``"slabs"`` or ``"wrap"``. ``mesh_class``: the class
    the builder found (``"object"``, ``"room"``, ``"open"``, ...; a wrap is
    ``"open"``). ``extent`` in scene units. ``closed`` and ``inside_all``
    together are the proof of enclosure. ``min_clearance``: the smallest
    clearance in extents (``None`` for slabs, which prove enclosure by counting:
    ``uncovered`` source points lie inside no slab). ``simplify_achieved``: the
    fraction of faces simplification removed (0 for slabs).
    ``self_intersections``: shell faces that cross another (``None`` where not
    checked: slabs and wraps). ``check_codes``: what ``check`` found in a
    shell. ``thinned_patches``: slabs rebuilt thinner. ``mode``: the concave
    mode the outline was built under (``None`` for a wrap). ``merged_faces``: the
    faces :func:`~outlinebake.core.planar.merge_coplanar` removed afterwards (the same
    surface; ``faces_out`` counts what is left), ``merge_deviation`` (extents) how far
    a vertex of the merged surface or of the one it replaced lies from the other.

    The per-kind part is exactly one of ``shell``, ``slabs`` and ``wrap``;
    ``repair`` is the repair a repaired shell was built from (the ladder's
    ``repaired`` rung), where ``min_clearance`` is the smaller of the shell's
    and the certified clearance of the source's own faces.
    """

    kind: str
    name: str
    mesh_class: str
    extent: float
    faces_in: int
    faces_out: int
    closed: bool
    inside_all: bool
    min_clearance: float | None
    simplify_achieved: float
    self_intersections: int | None
    mode: str | None = None
    uncovered: int = 0
    thinned_patches: int = 0
    check_codes: tuple[str, ...] = ()
    shell: OutlineReport | None = None
    slabs: ConcaveReport | None = None
    wrap: WrapReport | None = None
    repair: RepairReport | None = None
    merged_faces: int = 0
    merge_deviation: float = 0.0

    @classmethod
    def from_shell(cls, rep: OutlineReport, *, mode: str, mesh_class: str) -> OutlineResult:
        """A shell of :func:`~outlinebake.core.outline.outline_shell`, built under the
        concave ``mode``."""
        return cls(
            "shell",
            rep.name,
            mesh_class,
            rep.extent,
            rep.faces_in,
            rep.faces_out,
            rep.closed,
            rep.inside_all,
            rep.min_clearance,
            rep.simplify_achieved,
            rep.self_intersections,
            mode=mode,
            check_codes=tuple(rep.check_codes),
            shell=rep,
        )

    @classmethod
    def from_slabs(cls, rep: ConcaveReport) -> OutlineResult:
        """Crease slabs of :func:`~outlinebake.core.regions.concave_outline`."""
        return cls(
            "slabs",
            rep.name,
            rep.mesh_class,
            rep.extent,
            rep.faces_in,
            rep.faces_out,
            rep.closed,
            rep.inside_all,
            None,
            0.0,
            None,
            mode=rep.mode,
            uncovered=rep.uncovered,
            thinned_patches=rep.thinned_patches,
            slabs=rep,
        )

    @classmethod
    def from_wrap(cls, rep: WrapReport) -> OutlineResult:
        """A wrap of :func:`~outlinebake.core.wrap.wrap_outline` (class ``open``)."""
        return cls(
            "wrap",
            rep.name,
            "open",
            rep.extent,
            rep.faces_in,
            rep.faces_out,
            rep.closed,
            rep.inside_all,
            rep.min_clearance,
            rep.simplify_achieved,
            None,
            wrap=rep,
        )

    def repaired(self, repair: RepairReport, min_clearance: float) -> OutlineResult:
        """This outline, built from the repaired mesh ``repair`` made, with the
        clearance it has around the source's own faces."""
        return dataclasses.replace(self, repair=repair, min_clearance=min_clearance)

    def merged(self, faces_out: int, deviation: float) -> OutlineResult:
        """This outline with its coplanar faces merged down to ``faces_out`` faces, no
        vertex of either surface farther than ``deviation`` (scene units) from the other:
        rounding, far below the clearance's own tolerance, so the clearance stands."""
        return dataclasses.replace(
            self,
            faces_out=int(faces_out),
            merged_faces=self.merged_faces + self.faces_out - int(faces_out),
            merge_deviation=float(deviation / self.extent) if self.extent > 0 else 0.0,
        )

    @property
    def proven(self) -> bool:
        """Closed, and every source point inside: the outline encloses its mesh."""
        return bool(self.closed and self.inside_all)

    def to_dict(self) -> dict[str, Any]:
        """The builder's own report with ``kind`` and the shared keys (the report's
        JSON and the side-cars' metadata read it)."""
        d: dict[str, Any]
        if self.shell is not None:
            d = self.shell.to_dict()
            d.update(kind="shell", mode=self.mode, mesh_class=self.mesh_class)
        elif self.slabs is not None:
            d = self.slabs.to_dict()
            d.update(
                kind="slabs", min_clearance=None, simplify_achieved=0.0, self_intersections=None
            )
        elif self.wrap is not None:
            d = {
                **self.wrap.to_dict(),
                "kind": "wrap",
                "self_intersections": None,
                "mesh_class": "open",
            }
        else:
            raise ValueError("an outline result has a shell, slabs or a wrap")
        d["min_clearance"] = self.min_clearance
        d["faces_out"] = self.faces_out
        d["merged_faces"] = self.merged_faces
        d["merge_deviation"] = self.merge_deviation
        if self.repair is not None:
            d["repair"] = self.repair.to_dict()
        return d
