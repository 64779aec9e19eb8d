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

import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from ..errors import ConfigError, InputError
from .mesh import Mesh, face_cross, require_valid, weld
from .options import option

__all__ = ["AO_ATTRIBUTE", "AO_SUFFIX", "BakeAOOptions", "BakedAO", "Tracer", "ao_samples",
           "bake_mesh_ao"]

AO_SUFFIX = "_ao"            #: appended to the source mesh's name to name the AO mesh
AO_ATTRIBUTE = "COLOR_0"     #: the AO mesh's attribute holding the grey AO (RGB)


@dataclass(frozen=True)
class BakeAOOptions:
    """How ``--concave bake`` ray-traces a mesh's own AO (``[tool.outlinebake.bakeao]``)."""

    samples: int = option(64, "Cosine-weighted rays per vertex.", "rays")
    seed: int = option(0, "Seed of the per-vertex rotation of the ray pattern (same seed, "
                       "same bytes).")

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) \
                or self.samples < 1:
            raise ConfigError(f"samples must be a positive integer; got {self.samples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative integer; got {self.seed!r}")


class Tracer(Protocol):
    """Ray-traced accessibility of ``points`` on the mesh ``(vertices, faces)``.

    :func:`outlinebake.render.reference.raytraced_ao` has this signature.
    Returns one value in [0, 1] per point (1 = unoccluded).
    """

    def __call__(self, vertices: np.ndarray, faces: np.ndarray, points: np.ndarray,
                 normals: np.ndarray, *, radius: float, samples: int, seed: int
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
    """

    source: str
    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    ao: np.ndarray
    radius: float
    samples: int
    seed: int

    def provenance(self) -> dict[str, Any]:
        """What the AO mesh's ``extras`` / ``customData`` record."""
        return {"source_mesh": self.source,
                "baked_ao": {"samples": self.samples, "seed": self.seed,
                             "radius": self.radius}}

    def stats(self) -> dict[str, Any]:
        """``{"min", "mean", "vertices"}`` for the bake report."""
        if len(self.ao) == 0:
            return {"min": None, "mean": None, "vertices": 0}
        return {"min": round(float(self.ao.min()), 6),
                "mean": round(float(self.ao.astype(np.float64).mean()), 6),
                "vertices": int(len(self.ao))}

    def mesh(self, name: str | None = None) -> Mesh:
        """The AO as a mesh: ``COLOR_0`` grey RGB and ``NORMAL`` on the welded geometry.

        A vertex without a normal gets ``(0, 0, 1)`` there (glTF wants unit
        normals); its accessibility is 1.
        """
        n = self.normals.copy()
        n[~np.any(n != 0.0, axis=1)] = (0.0, 0.0, 1.0)
        grey = np.repeat(self.ao.astype(np.float32)[:, None], 3, axis=1)
        return Mesh(name or f"{self.source}{AO_SUFFIX}", self.vertices, self.faces,
                    metadata={"extras": {"outlinebake": self.provenance()}},
                    attributes={AO_ATTRIBUTE: grey, "NORMAL": n})


def ao_samples(mesh: Mesh, weld_tolerance: float = 1e-6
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
    cross, _ = face_cross(vertices, faces)          # twice the area times the unit normal
    acc = np.zeros((len(vertices), 3))
    for k in range(3):                              # fixed order: bit-identical sums
        np.add.at(acc, faces[:, k], cross)
    length = np.sqrt(np.einsum("ij,ij->i", acc, acc))
    scale = np.abs(cross).max() if cross.size else 0.0
    ok = length > 1e-12 * max(scale, np.finfo(float).tiny)
    normals = np.zeros_like(acc)
    normals[ok] = acc[ok] / length[ok, None]
    return vertices, faces, normals


def bake_mesh_ao(mesh: Mesh, radius: float, trace: Tracer | Callable[..., np.ndarray],
                 options: BakeAOOptions | None = None, *, weld_tolerance: float = 1e-6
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
    if len(vertices):
        ao = np.asarray(trace(vertices, faces, vertices, normals, radius=radius,
                              samples=options.samples, seed=options.seed), np.float64)
    else:
        ao = np.ones(0)
    ao = ao.reshape(-1)
    if len(ao) != len(vertices):
        raise InputError(f"the AO tracer returned {len(ao)} values for {len(vertices)} vertices")
    if len(ao) and not (np.all(np.isfinite(ao)) and ao.min() >= 0.0 and ao.max() <= 1.0):
        raise InputError("the AO tracer returned values outside [0, 1]")
    return BakedAO(mesh.name, vertices, faces, normals, ao.astype(np.float32), radius,
                   options.samples, options.seed)
