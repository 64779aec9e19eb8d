"""The outline ladder: an outline for every mesh, whatever state it is in.

Real content is open, non-manifold and made of loose pieces. ``bake`` by
default gives every mesh an outline and says which rung of this ladder it
took and why (:class:`Rung`):

1. ``shell`` / ``slabs`` — the mesh is closed: its extruded shell, or crease
   slabs where it has concave creases (``concave="split"``), proven to enclose it.
2. ``repaired`` — the check finds errors, but :func:`~outlinebake.core.repair.repair_mesh`
   closes it within ``max-deviation`` and its hole fillings stay small (at most
   ``max-fill-area`` of the mesh's area: a border as large as the mesh is a
   sheet meant to be open, a curtain, a terrain tile or a decal, and is not
   capped): the repaired mesh's shell or slabs.
3. ``slabs`` for a mesh the configuration marks ``open`` (with ``concave="split"``),
   where they prove enclosure.
4. ``wrap`` — anything else, and any outline above that could not be proven:
   :func:`~outlinebake.core.wrap.wrap_outline`, closed and enclosing by
   construction, proven like the others.

``bake --strict`` does not use the ladder: a mesh that is not closed is an
error there (the asset fails with the check's findings), as ``check`` reports it.
Everything here is data: no printing, no files.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

from ..errors import OutlinebakeError
from .check import MeshReport, Severity
from .mesh import Mesh, surface_area, valid_part
from .normals import resolve_extent
from .outline_result import OutlineResult
from .wrap import WrapOptions, wrap_outline


class Rung(str, enum.Enum):
    """How a mesh got its outline."""

    SHELL = "shell"
    SLABS = "slabs"
    REPAIRED = "repaired"
    WRAP = "wrap"
    NONE = "none"

    def __str__(self) -> str:
        return self.value


@dataclass
class MeshOutcome:
    """The outline of one mesh and how it was made. ``outline`` is ``None`` only for
    a mesh without size (every vertex in one point), and then ``report`` too."""

    name: str
    rung: Rung
    reason: str
    outline: Mesh | None
    report: OutlineResult | None
    warnings: list[str] = field(default_factory=list)


def _errors(rep: MeshReport) -> list:
    return [f for f in rep.findings if f.severity is Severity.ERROR]


def fill_area_bound(mesh: Mesh, weld_tolerance: float) -> float:
    """A lower bound on the area any filling of the mesh's borders must add.

    A surface spanning a closed loop has at least the length of the loop's vector
    area (1/2 sum of p_i x p_i+1) as area; this sums it over the border loops
    (boundary edges of the welded mesh, grouped by connectivity). O(faces), and
    cheap next to repair's hole filling, so sheets meant to be open are told
    apart before any triangulation.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from .mesh import edge_topology, repeated_index, weld

    w = weld(mesh.vertices, mesh.faces, weld_tolerance)
    f = np.asarray(w.faces, np.int64)
    f = f[~repeated_index(f)]
    if not len(f):
        return 0.0
    v = np.asarray(w.vertices, np.float64)
    v = v - (v.min(axis=0) + v.max(axis=0)) * 0.5
    topo = edge_topology(f, len(v))
    border = np.flatnonzero(topo.face_count == 1)
    if not len(border):
        return 0.0
    h = topo.order[topo.start[border]]
    a = f[h // 3, h % 3]
    b = f[h // 3, (h % 3 + 1) % 3]
    n = len(v)
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    loop = label[a]
    cross = 0.5 * np.cross(v[a], v[b])
    vec = np.zeros((label.max() + 1, 3))
    np.add.at(vec, loop, cross)
    return float(np.linalg.norm(vec, axis=1).sum())


def _source_clearance(outline: Mesh, source: Mesh, extent: float, need: float) -> float:
    """The smallest clearance of the source's surface inside the outline, in extents,
    as far as :func:`~outlinebake.core.wrap.certify_clearance` certifies ``need``
    (x extent) for every point of it; ``-inf`` where it does not."""
    from .wrap import certify_clearance

    ok, low = certify_clearance(
        outline.vertices, outline.faces, source.vertices, source.faces, need * extent
    )
    return low / extent if ok else float("-inf")


def why_not_proven(orep: OutlineResult) -> str:
    """Why an outline result is not a proof of enclosure, in a few words."""
    if not orep.closed:
        codes = orep.check_codes
        return "the outline is not closed" + (f" ({', '.join(codes)})" if codes else "")
    if orep.min_clearance is not None:
        return f"smallest clearance {orep.min_clearance:.3f} x extent"
    n = orep.uncovered
    return f"{n} {'point' if n == 1 else 'points'} inside no slab"


def outline_ladder(
    mesh: Mesh,
    check: MeshReport,
    outline_options,
    concave_options,
    repair_options,
    wrap_options: WrapOptions | None = None,
    *,
    max_fill_area: float = 0.25,
    mesh_class: str | None = None,
) -> MeshOutcome:
    """An outline for ``mesh`` by the first rung of the ladder that proves it.

    ``check``: the mesh's check report (its errors decide whether it is closed).
    ``mesh_class``: the configured class (``open`` allows slabs without repair).
    ``max_fill_area``: the largest area repair may add in hole fillings, as a
    fraction of the mesh's own area. Never raises for a bad mesh.
    """
    from .regions import mesh_outline
    from .repair import repair_mesh

    wrap_options = wrap_options or WrapOptions()
    tried: list[str] = []
    warnings: list[str] = []
    mesh, dropped = valid_part(mesh)
    if dropped:
        warnings.append(
            f"mesh '{mesh.name}': {dropped:,} {'face' if dropped == 1 else 'faces'} "
            "with an index out of range or a non-finite vertex left out of the "
            "outline"
        )
    if mesh.n_faces == 0:
        return MeshOutcome(
            mesh.name,
            Rung.NONE,
            "no face with valid indices and finite vertices: no outline",
            None,
            None,
            warnings=warnings,
        )
    errors = _errors(check)
    split = concave_options.mode == "split"
    if not errors:
        shell, orep = mesh_outline(mesh, outline_options, concave_options)
        if orep.proven:
            rung = Rung.SLABS if orep.kind == "slabs" else Rung.SHELL
            return MeshOutcome(mesh.name, rung, "closed", shell, orep)
        tried.append(f"its {orep.kind} could not be proven ({why_not_proven(orep)})")
    else:
        codes = ", ".join(sorted({f.code for f in errors}))
        if mesh_class == "open" and split:
            shell, orep = mesh_outline(mesh, outline_options, concave_options)
            if orep.proven:
                return MeshOutcome(mesh.name, Rung.SLABS, f"open ({codes})", shell, orep)
            tried.append(f"its slabs could not be proven ({why_not_proven(orep)})")
        else:
            cls = mesh_class if mesh_class not in (None, "auto", "open") else "object"
            area = max(surface_area(mesh.vertices, mesh.faces), 1e-300)
            least = fill_area_bound(mesh, outline_options.weld_tolerance) / area
            fixed = None
            if least > max_fill_area:
                tried.append(
                    f"not closed ({codes}); capping its borders would add at least "
                    f"{100 * least:.3g}% to its area (limit "
                    f"{100 * max_fill_area:.3g}%): an open sheet"
                )
            else:
                try:
                    fixed, rrep = repair_mesh(
                        mesh, dataclasses.replace(repair_options, mesh_class=cls)
                    )
                except OutlinebakeError as exc:
                    tried.append(f"not closed ({codes}) and repair refused: {exc}")
            if fixed is not None:
                added = surface_area(fixed.vertices, fixed.faces) / area - 1.0
                if rrep.holes_filled and added > max_fill_area:
                    tried.append(
                        f"not closed ({codes}); capping its borders would add "
                        f"{100 * added:.3g}% to its area (limit {100 * max_fill_area:.3g}%): "
                        "an open sheet"
                    )
                else:
                    # one shell: proven against the repaired surface, and certified
                    # against the source's own faces (which repair may have welded,
                    # collapsed or dropped), every point of them; slabs, whose bottoms
                    # lie just under the surface, could not be
                    shell, orep = mesh_outline(
                        fixed, outline_options, dataclasses.replace(concave_options, mode="ignore")
                    )
                    low = (
                        _source_clearance(shell, mesh, orep.extent, wrap_options.min_clearance)
                        if orep.proven and orep.extent > 0
                        else float("nan")
                    )
                    if orep.proven and low >= wrap_options.min_clearance:
                        assert orep.min_clearance is not None  # a shell's
                        orep = orep.repaired(rrep, min(low, orep.min_clearance))
                        return MeshOutcome(
                            mesh.name,
                            Rung.REPAIRED,
                            f"not closed ({codes}); {rrep.summary()}",
                            shell,
                            orep,
                        )
                    if orep.proven:
                        tried.append(
                            f"repaired ({codes}), but the source's own faces are "
                            "not certified inside its shell"
                        )
                    else:
                        tried.append(
                            f"repaired ({codes}), but its {orep.kind} could not "
                            f"be proven ({why_not_proven(orep)})"
                        )
    extent = resolve_extent(mesh.vertices, outline_options.offset_options())
    if not extent > 0:
        return MeshOutcome(
            mesh.name,
            Rung.NONE,
            "the mesh has no size (all its vertices in one point): no outline",
            None,
            None,
            warnings=warnings,
        )
    shell, wrep = wrap_outline(
        mesh, extent, wrap_options, weld_tolerance=outline_options.weld_tolerance
    )
    warnings += [f"mesh '{mesh.name}': {m}" for m in wrep.messages]
    return MeshOutcome(
        mesh.name, Rung.WRAP, "; ".join(tried), shell, OutlineResult.from_wrap(wrep), warnings
    )
