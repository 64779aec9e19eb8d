"""``--concave bake``: a mesh's own ambient occlusion, baked per vertex into the side-car.

The paper's other remedy for a mesh's own concave creases (Section 6): one
outline shell per mesh sees the corners *between* meshes, and the occlusion a
mesh casts on itself (the inside of an L-shaped block, the corners of a room)
is ray-traced offline and shipped with the asset instead.

:func:`bake_mesh_ao` sets the sampling up and leaves the rays to a ``trace``
callable, so that this layer stays free of the ray engine (the batch layer
passes :func:`outlinebake.render.reference.raytraced_ao`):

* the mesh alone, in its own (object) space: instances share one bake;
* welded vertices (``weld_tolerance`` as the outline uses it), so split
  vertices (UV seams, hard edges) get one value and the AO has no cracks;
  vertices no face uses are dropped;
* one sample point per welded vertex, on the vertex, with the area-weighted
  vertex normal (the sum of the adjacent faces' cross products); a vertex
  whose faces cancel out gets normal 0 and accessibility 1;
* cosine-weighted rays bounded by ``radius``, the outline's extent: what the
  outline cannot show is occlusion closer than that.

The result, :class:`BakedAO`, turns into a :class:`~outlinebake.core.mesh.Mesh`
named ``<source>_ao`` holding the welded source geometry with the AO as a grey
``COLOR_0`` (float RGB, ``r = g = b = accessibility``, 1 = unoccluded) and the
normals used as ``NORMAL``; the glTF and USD side-car writers store it as is
(glTF ``COLOR_0``, USD ``primvars:ambientOcclusion``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import ConfigError, InputError
from .mesh import (
    Mesh,
    Node,
    Scene,
    edge_topology,
    face_cross,
    require_valid,
    valid_part,
    weld,
)
from .options import option
from .topology import edges_closed

__all__ = [
    "AO_ATTRIBUTE",
    "AO_SUFFIX",
    "SELF_AO_KINDS",
    "BakeAOOptions",
    "BakedAO",
    "Tracer",
    "ao_samples",
    "bake_mesh_ao",
    "is_baked_ao",
    "self_occluded",
    "split_baked_ao",
    "scene_self_ao",
    "wants_self_ao",
    "with_baked_ao",
]

AO_SUFFIX = "_ao"  #: appended to the source mesh's name to name the AO mesh
AO_ATTRIBUTE = "COLOR_0"  #: the AO mesh's attribute holding the grey AO (RGB)
#: outline kinds whose single volume cannot show the mesh's own folds: ``self-ao = auto``
#: traces only these; ``all`` (the default) also the other kinds, for the smooth folds no
#: crease marks, on their fine faces (:data:`FINE_FACE`)
SELF_AO_KINDS = ("wrap",)
#: ``self-ao = all`` keeps the bake of a mesh of another kind on its faces whose longest
#: edge is at most this x the extent: a per-vertex value spreads across its faces, so a
#: six-face room's corners (all self-occluded) would mask its walls whole
FINE_FACE = 2.0


@dataclass(frozen=True)
class BakeAOOptions:
    """How ``--concave bake`` ray-traces a mesh's own AO (``[tool.outlinebake.bakeao]``)."""

    samples: int = option(64, "Cosine-weighted rays per vertex.", "rays")
    seed: int = option(
        0, "Seed of the per-vertex rotation of the ray pattern (same seed, same bytes)."
    )
    self_ao: str = option(
        "all",
        "Which meshes get their own AO baked into the side-car (the <mesh>_ao mesh) "
        "without --concave bake: all every mesh that darkens at least one vertex below "
        "self-ao-below (a shell or its slabs count no smooth fold without a crease: the "
        "duck's neck, the cow's legs), a wrap on every face, another mesh on its faces no "
        "longer than twice the extent (a value at a corner spreads across its faces); auto "
        "only the wraps; off none. --concave bake bakes every mesh.",
        choices=("auto", "all", "off"),
    )
    self_ao_below: float = option(
        0.9,
        "Accessibility below which a vertex is self-occluded (the renderer's "
        "self-ao-below, verify's dark-threshold): a mesh's bake is kept only when a "
        "vertex is below it.",
        "AO",
    )

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise ConfigError(f"samples must be a positive integer; got {self.samples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative integer; got {self.seed!r}")
        if self.self_ao not in ("auto", "all", "off"):
            raise ConfigError(f"self-ao must be auto, all or off; got {self.self_ao!r}")
        if not (
            isinstance(self.self_ao_below, (int, float))
            and math.isfinite(self.self_ao_below)
            and 0.0 <= self.self_ao_below <= 1.0
        ):
            raise ConfigError(f"self-ao-below must be in [0, 1]; got {self.self_ao_below!r}")


class Tracer(Protocol):
    """Ray-traced accessibility of ``points`` on the mesh ``(vertices, faces)``.

    :func:`outlinebake.render.reference.raytraced_ao` has this signature.
    Returns one value in [0, 1] per point (1 = unoccluded).
    """

    def __call__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        points: np.ndarray,
        normals: np.ndarray,
        *,
        radius: float,
        samples: int,
        seed: int,
    ) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class BakedAO:
    """The baked AO of one mesh.

    Attributes
    ----------
    source : str
        Name of the source mesh.
    vertices : (k, 3) float64
        Welded vertices that faces use, in the source's order of first use.
    faces : (m, 3) int64
        The source's faces (same order), re-indexed to ``vertices``.
    normals : (k, 3) float64
        Unit area-weighted vertex normals; 0 where the faces cancel out.
    ao : (k,) float32
        Accessibility in [0, 1] (1 = unoccluded).
    radius, samples, seed
        How it was traced.
    back : (k,) float32 or None
        For an open mesh (drawn two-sided), the accessibility on the other side
        (rays about ``-normal``); None for a closed one.
    """

    source: str
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    ao: np.ndarray
    radius: float
    samples: int
    seed: int
    back: np.ndarray | None = None

    def provenance(self) -> dict[str, Any]:
        """What the AO mesh's ``extras`` / ``customData`` record."""
        baked: dict[str, Any] = {"samples": self.samples, "seed": self.seed, "radius": self.radius}
        if self.back is not None:
            baked["two_sided"] = True
        return {"source_mesh": self.source, "baked_ao": baked}

    @property
    def values(self) -> np.ndarray:
        """Every baked accessibility (both sides of an open mesh)."""
        return self.ao if self.back is None else np.concatenate([self.ao, self.back])

    def stats(self) -> dict[str, Any]:
        """``{"min", "mean", "vertices"}`` for the bake report."""
        values = self.values
        if len(values) == 0:
            return {"min": None, "mean": None, "vertices": 0}
        return {
            "min": round(float(values.min()), 6),
            "mean": round(float(values.astype(np.float64).mean()), 6),
            "vertices": int(len(values)),
        }

    def fine_faces(self, limit: float) -> BakedAO:
        """The bake on the faces whose longest edge is at most ``limit`` (and the vertices
        they use): where a face is longer than the AO radius, the values at its corners,
        interpolated across it, would mask or leave it whole."""
        keep = _longest_edges(self.vertices, self.faces) <= limit
        faces = self.faces[keep]
        used = np.zeros(len(self.vertices), bool)
        used[faces.reshape(-1)] = True
        remap = np.cumsum(used) - 1
        return dataclasses.replace(
            self,
            vertices=self.vertices[used],
            faces=remap[faces].astype(np.int64).reshape(-1, 3),
            normals=self.normals[used],
            ao=self.ao[used],
            back=None if self.back is None else self.back[used],
        )

    def mesh(self, name: str | None = None) -> Mesh:
        """The AO as a mesh: ``COLOR_0`` grey RGB and ``NORMAL`` on the welded geometry.

        A vertex without a normal gets ``(0, 0, 1)`` there (glTF wants unit
        normals); its accessibility is 1. An open mesh's AO mesh holds both sides:
        the welded surface as it is, then a copy with every face reversed, its
        normals negated and its back accessibility, so that with back faces culled
        each side of the sheet shows its own.
        """
        n = self.normals.copy()
        n[~np.any(n != 0.0, axis=1)] = (0.0, 0.0, 1.0)
        v, f, ao = self.vertices, self.faces, self.ao
        if self.back is not None:
            k = len(v)
            v = np.concatenate([v, v])
            f = np.concatenate([f, f[:, ::-1] + k])
            n = np.concatenate([n, -n])
            ao = np.concatenate([ao, self.back])
        grey = np.repeat(ao.astype(np.float32)[:, None], 3, axis=1)
        return Mesh(
            name or f"{self.source}{AO_SUFFIX}",
            v,
            f,
            metadata={"extras": {"outlinebake": self.provenance()}},
            attributes={AO_ATTRIBUTE: grey, "NORMAL": n},
        )


def ao_samples(
    mesh: Mesh, weld_tolerance: float = 1e-6
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Welded, compacted geometry and area-weighted unit vertex normals of ``mesh``.

    Returns ``(vertices, faces, normals)`` (see :class:`BakedAO`).
    """
    require_valid(mesh)
    w = weld(mesh.vertices, mesh.faces, weld_tolerance)
    faces = np.asarray(w.faces, np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return np.zeros((0, 3)), faces, np.zeros((0, 3))
    # keep the vertices faces use, in order of first use by index (stable, deterministic)
    used = np.zeros(len(w.vertices), bool)
    used[faces.reshape(-1)] = True
    keep = np.flatnonzero(used)
    remap = np.full(len(w.vertices), -1, np.int64)
    remap[keep] = np.arange(len(keep))
    vertices = np.asarray(w.vertices, np.float64)[keep]
    faces = remap[faces]
    cross, _ = face_cross(vertices, faces)  # twice the area times the unit normal
    acc = np.zeros((len(vertices), 3))
    for k in range(3):  # fixed order: bit-identical sums
        np.add.at(acc, faces[:, k], cross)
    length = np.sqrt(np.einsum("ij,ij->i", acc, acc))
    scale = np.abs(cross).max() if cross.size else 0.0
    ok = length > 1e-12 * max(scale, np.finfo(float).tiny)
    normals = np.zeros_like(acc)
    normals[ok] = acc[ok] / length[ok, None]
    return vertices, faces, normals


def bake_mesh_ao(
    mesh: Mesh,
    radius: float,
    trace: Tracer | Callable[..., np.ndarray],
    options: BakeAOOptions | None = None,
    *,
    weld_tolerance: float = 1e-6,
) -> BakedAO:
    """Ray-trace the AO ``mesh`` casts on itself, per welded vertex (see the module notes).

    Parameters
    ----------
    mesh : Mesh
        The source mesh, in its own space.
    radius : float
        Occlusion radius (the outline's extent), positive and finite.
    trace : callable
        ``trace(vertices, faces, points, normals, *, radius, samples, seed)``
        returning one accessibility per point, e.g.
        :func:`outlinebake.render.reference.raytraced_ao`.
    options : BakeAOOptions, optional
        Rays per vertex and seed.
    weld_tolerance : float
        Relative weld tolerance (the outline's).

    Raises
    ------
    InputError
        The mesh is invalid, the radius is not positive and finite, or the
        tracer returns the wrong number of values or values outside [0, 1].
    """
    options = options or BakeAOOptions()
    radius = float(radius)
    if not (math.isfinite(radius) and radius > 0):
        raise InputError(f"the AO radius must be positive and finite, got {radius!r}")
    vertices, faces, normals = ao_samples(mesh, weld_tolerance)

    def side(normals: np.ndarray) -> np.ndarray:
        if len(vertices):
            ao = np.asarray(
                trace(
                    vertices,
                    faces,
                    vertices,
                    normals,
                    radius=radius,
                    samples=options.samples,
                    seed=options.seed,
                ),
                np.float64,
            )
        else:
            ao = np.ones(0)
        ao = ao.reshape(-1)
        if len(ao) != len(vertices):
            raise InputError(
                f"the AO tracer returned {len(ao)} values for {len(vertices)} vertices"
            )
        if len(ao) and not (np.all(np.isfinite(ao)) and ao.min() >= 0.0 and ao.max() <= 1.0):
            raise InputError("the AO tracer returned values outside [0, 1]")
        return ao.astype(np.float32)

    ao = side(normals)
    # an open surface is seen from both sides (the renderer draws it two-sided)
    closed = bool(len(faces)) and edges_closed(edge_topology(faces, len(vertices)), wound=False)
    back = side(-normals) if len(faces) and not closed else None
    return BakedAO(
        mesh.name, vertices, faces, normals, ao, radius, options.samples, options.seed, back
    )


def wants_self_ao(kind: str, options: BakeAOOptions | None = None) -> bool:
    """Whether ``self-ao`` traces a mesh whose outline is of ``kind`` (``all``: any)."""
    options = options or BakeAOOptions()
    return options.self_ao == "all" or (options.self_ao == "auto" and kind in SELF_AO_KINDS)


def self_occluded(ao: BakedAO, options: BakeAOOptions | None = None) -> bool:
    """Whether the bake darkens a vertex below ``self-ao-below`` (else there is nothing
    for the renderer to mask, and the side-car ships no AO mesh)."""
    options = options or BakeAOOptions()
    values = ao.values
    return bool(len(values) and float(values.min()) < options.self_ao_below)


def is_baked_ao(mesh: Mesh) -> bool:
    """A ``<source>_ao`` mesh with its grey accessibility (not an outline)."""
    return mesh.name.endswith(AO_SUFFIX) and AO_ATTRIBUTE in mesh.attributes


def split_baked_ao(outlines: Scene) -> tuple[Scene, Scene | None]:
    """``outlines`` without its baked AO meshes, and those as a scene of their own (None
    when it holds none). Nodes keep their world transforms; meshes keep their indices."""
    ao_nodes = [
        n for n in outlines.nodes if n.mesh is not None and is_baked_ao(outlines.meshes[n.mesh])
    ]
    if not ao_nodes:
        return outlines, None
    keep = tuple(n for n in outlines.nodes if n not in ao_nodes)
    meta: dict[str, Any] = {
        "source": outlines.source,
        "up_axis": outlines.up_axis,
        "meters_per_unit": outlines.meters_per_unit,
    }
    return (
        Scene(outlines.meshes, keep, metadata=outlines.metadata, **meta),
        Scene(outlines.meshes, tuple(ao_nodes), **meta),
    )


def with_baked_ao(scene: Scene, outlines: Scene, baked: dict[int, BakedAO]) -> Scene:
    """``outlines`` (one outline mesh per mesh of ``scene``, same nodes) with the AO of
    the meshes in ``baked`` (scene mesh index -> bake) added: one ``<source>_ao`` mesh
    each, drawn by a node at every node of ``scene`` that draws the source."""
    if not baked:
        return outlines
    meshes = list(outlines.meshes)
    nodes = list(outlines.nodes)
    for i in sorted(baked):
        k = len(meshes)
        meshes.append(baked[i].mesh())
        nodes += [
            Node(f"{n.path}/{scene.meshes[i].name}{AO_SUFFIX}", n.transform, k)
            for n in scene.nodes_of(i)
        ]
    return outlines.replace(meshes=tuple(meshes), nodes=tuple(nodes))


def scene_self_ao(
    scene: Scene,
    meshes,
    trace: Tracer | Callable[..., np.ndarray],
    options: BakeAOOptions | None = None,
    *,
    weld_tolerance: float = 1e-6,
) -> dict[int, BakedAO]:
    """``self-ao`` over a scene outlined in memory: the bake of every mesh whose
    outline kind wants it and that is self-occluded. ``meshes`` are the
    :class:`~outlinebake.core.scene_outline.MeshOutline` records (index, report)."""
    out: dict[int, BakedAO] = {}
    for m in meshes:
        if m.outline is None or m.report is None:
            continue
        ao, keep = mesh_self_ao(
            scene.meshes[m.index],
            m.report.kind,
            float(m.report.extent),
            trace,
            options,
            weld_tolerance=weld_tolerance,
        )
        if keep and ao is not None:
            out[m.index] = ao
    return out


def mesh_self_ao(
    mesh: Mesh,
    kind: str,
    extent: float,
    trace: Tracer | Callable[..., np.ndarray],
    options: BakeAOOptions | None = None,
    *,
    weld_tolerance: float = 1e-6,
    every: bool = False,
) -> tuple[BakedAO | None, bool]:
    """The baked AO of one mesh whose outline is of ``kind`` and whether its side-car
    keeps it: ``(None, False)`` where ``self-ao`` does not trace that kind; else the
    bake, kept when it darkens a vertex below ``self-ao-below``. ``every``
    (``--concave bake``): every mesh is baked and kept."""
    options = options or BakeAOOptions()
    if not (every or wants_self_ao(kind, options)):
        return None, False
    # the faces the ladder outlined: those past the vertices or through a non-finite
    # one are left out of the bake too, not refused
    mesh = valid_part(mesh)[0]
    if not mesh.n_faces:
        return None, False
    whole = every or kind in SELF_AO_KINDS
    limit = FINE_FACE * float(extent)
    if not whole and not np.any(_longest_edges(mesh.vertices, mesh.faces) <= limit):
        return None, False  # nothing fine enough to carry a value: no rays
    ao = bake_mesh_ao(mesh, extent, trace, options, weld_tolerance=weld_tolerance)
    if not whole:
        ao = ao.fine_faces(limit)
    return ao, every or self_occluded(ao, options)


def _longest_edges(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The longest edge of each face (float64)."""
    v = np.asarray(vertices, np.float64)
    t = v[np.asarray(faces, np.int64).reshape(-1, 3)]
    return np.max(np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2), axis=1)
