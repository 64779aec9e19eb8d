"""``preview --html``: the scene, its outlines and OdSSAO running live in WebGL2.

The page (``outlinebake/web/viewer.html`` + ``viewer.js``) is a second,
independent implementation of the renderer's passes (outlinebake/render): the
G-buffer, outline counting into a float target (depth-fail, depth clamp where
the browser has it), the ``count >= 2`` mask, Alchemy AO on the mask only (the
mask written into a depth buffer, the renderer's ``depth`` strategy), full AO
as the baseline, the bilateral blur and the shading. This module only packs
the geometry and the options: every mesh placed by its nodes, in world space
relative to the scene's centre (float32), mirrored placements rewound so
that front faces stay counter-clockwise; closed meshes are drawn with back
faces culled, open ones two-sided, as the renderer does. The baked
self-occlusion a side-car carries (``<mesh>_ao``) is not an outline: it is
drawn as the renderer draws it, a decal on the surface that adds 2 to the count
where its accessibility is below ``self-ao-below``.
"""

from __future__ import annotations

import numpy as np

from .._version import __version__
from ..core.bakeao import AO_ATTRIBUTE, split_baked_ao
from ..core.mesh import (
    Scene,
    connected_components,
    edge_topology,
    signed_volumes,
    transform_points,
    weld,
)
from ..render.camera import Camera, scene_bounds
from ..render.renderer import MASK_THRESHOLD, RenderOptions
from .html_page import b64, page

__all__ = ["viewer_html", "PANELS"]

#: panel -> caption (the PNG preview's panels, and the mask alone)
PANELS = {
    "phong": "Phong",
    "corners": "Highlighted corners (count >= 2)",
    "masked_ao": "OdSSAO: AO on the mask only",
    "full_ao": "Full AO (baseline)",
    "standalone": "Stand-alone: the mask as AO",
    "diff": "|masked - full| x 10, before blur",
    "composed": "Phong with OdSSAO",
    "count": "Outline count",
    "mask": "Mask (count >= 2)",
}


def _closed(mesh) -> bool:
    from ..core.topology import edges_closed

    w = weld(mesh.vertices, mesh.faces)
    return edges_closed(edge_topology(w.faces, len(w.vertices)), wound=False)


def _placed(scene: Scene, origin: np.ndarray, facts=None):
    """Per placement: world positions - origin, faces wound counter-clockwise in world
    space (a mirrored placement rewound, so its parts face as authored), and
    ``facts(mesh)``, once per mesh."""
    out = []
    cache: dict[int, object] = {}
    for node in scene.nodes:
        if node.mesh is None or not scene.meshes[node.mesh].n_faces:
            continue
        m = scene.meshes[node.mesh]
        pos = transform_points(np.asarray(m.vertices, np.float64), node.transform) - origin
        faces = np.asarray(m.faces, np.int64)
        if np.linalg.det(node.transform[:3, :3]) < 0:
            faces = faces[:, ::-1]
        if facts is not None and node.mesh not in cache:
            cache[node.mesh] = facts(m)
        out.append((pos, faces, cache.get(node.mesh)))
    return out


def _pack(parts):
    pos, tri, n = [], [], 0
    for p, f, _ in parts:
        pos.append(p)
        tri.append(f + n)
        n += len(p)
    if not pos:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return np.concatenate(pos).astype(np.float32), np.concatenate(tri).astype(np.uint32)


def _inward(mesh) -> int:
    """Closed parts that face inwards (as authored, and so once placed: :func:`_placed`):
    each holds infinity (zfail counting)."""
    k, labels = connected_components(mesh.faces, mesh.n_vertices)
    vols = signed_volumes(np.asarray(mesh.vertices, np.float64), mesh.faces, labels, k)
    return int((vols < 0).sum())


def _accessibility(mesh) -> np.ndarray:
    """A baked AO mesh's per-vertex accessibility (its grey ``COLOR_0``)."""
    return np.asarray(mesh.attributes[AO_ATTRIBUTE], np.float32)[:, 0]


def viewer_html(
    scene: Scene,
    outlines: Scene,
    render: RenderOptions | None = None,
    cameras: list[Camera] | None = None,
    *,
    title: str = "outlinebake preview",
    panel: str = "corners",
) -> str:
    """The whole viewer page as one string."""
    o = render or RenderOptions()
    outlines, baked = split_baked_ao(outlines)
    lo, hi = scene_bounds(scene)
    radius = (
        float(o.radius) if o.radius is not None else o.radius_rel * float(np.linalg.norm(hi - lo))
    )
    olo, ohi = scene_bounds(outlines)
    blo, bhi = np.minimum(lo, olo), np.maximum(hi, ohi)
    origin = (lo + hi) / 2

    scene_parts = _placed(scene, origin, _closed)
    closed = _pack([p for p in scene_parts if p[2]])
    open_ = _pack([p for p in scene_parts if not p[2]])
    outline_parts = _placed(outlines, origin, _inward)
    shell = _pack(outline_parts)
    inverted = sum(p[2] for p in outline_parts)
    ao_parts = _placed(baked, origin, _accessibility) if baked is not None and o.self_ao else []
    ao = _pack(ao_parts)
    ao_values = (
        np.concatenate([p[2] for p in ao_parts]).astype(np.float32)
        if ao_parts
        else np.zeros(0, np.float32)
    )

    def cam(c: Camera) -> dict:
        return {
            "name": c.name,
            "eye": [float(x) for x in np.asarray(c.eye) - origin],
            "target": [float(x) for x in np.asarray(c.target) - origin],
            "up": [float(x) for x in c.up],
            "fov": float(c.fov),
        }

    up = [0.0, 0.0, 1.0] if scene.up_axis.upper() == "Z" else [0.0, 1.0, 0.0]
    data = {
        "tool": f"outlinebake {__version__}",
        "title": title,
        "panels": PANELS,
        "panel": panel,
        "origin": [float(x) for x in origin],
        "up": up,
        "bounds": [float(x) for x in np.concatenate([blo - origin, bhi - origin])],
        "scene_bounds": [float(x) for x in np.concatenate([lo - origin, hi - origin])],
        "cameras": [cam(c) for c in (cameras or [])],
        "options": {
            "radius": radius,
            "samples": o.samples,
            "intensity": o.intensity,
            "beta": o.beta,
            "k": o.contrast,
            "turns": o.turns,
            "blur_radius": o.blur_radius,
            "standalone_strength": o.standalone_strength,
            "threshold": MASK_THRESHOLD,
            "self_ao_below": float(o.self_ao_below),
            "counting": o.counting,
        },
        "inverted": int(inverted),
        "counts": {
            "triangles": int(len(closed[1]) + len(open_[1])),
            "outline_triangles": int(len(shell[1])),
        },
        "buffers": {
            "closed_positions": b64(closed[0], np.float32),
            "closed_triangles": b64(closed[1], np.uint32),
            "open_positions": b64(open_[0], np.float32),
            "open_triangles": b64(open_[1], np.uint32),
            "outline_positions": b64(shell[0], np.float32),
            "outline_triangles": b64(shell[1], np.uint32),
            "ao_positions": b64(ao[0], np.float32),
            "ao_values": b64(ao_values, np.float32),
            "ao_triangles": b64(ao[1], np.uint32),
        },
    }
    return page(
        "viewer.html",
        title=title,
        data=data,
        scripts=["glmath.js", "orbit.js", "viewer.js"],
        styles=["style.css"],
    )
