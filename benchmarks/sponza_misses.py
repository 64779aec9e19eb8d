"""Where the mask misses ray-traced AO on a level: one part's own occlusion, or contact.

    python benchmarks/sponza_misses.py [--outlines DIR] [--size 1080x720] [CAMERA ...]

Renders the level (default: the Crytek Sponza folder in ../shared/assets) with its
outlines (a bake's output folder, or baked in memory by the ladder with the radius
as extent), ray-traces AO (64 rays, radius 5, embreex) at every visible pixel as
`verify --reference` does, finds each pixel's part with a primary ray, and traces
the occluded pixels the mask misses (AO < 0.9) again against their own part alone.
A miss whose own part occludes it (AO < 0.9 against the part alone) is
self-occlusion, the rest contact between parts. Prints one JSON line per view:
occluded share, coverage, recall, misses split into self and contact, the recall
if self-occluded pixels were masked too, and the parts holding the most misses.
Cameras: EYE:TARGET[:FOV] as for --camera (default: the two atrium views of
docs/real-content.md).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
from _levels import level_and_outlines

from outlinebake.core.mesh import transform_points
from outlinebake.render.camera import parse_camera
from outlinebake.render.reference import raytraced_ao
from outlinebake.render.renderer import Renderer, RenderOptions

ROOT = Path(__file__).resolve().parents[1]
SPONZA = ROOT.parent / "shared" / "assets" / "a_sponza_crytek_split" / "models"
CAMERAS = ["-120,18,-4:100,12,4:60", "95,22,0:-100,8,-4:60"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cameras", nargs="*", default=CAMERAS)
    ap.add_argument("--level", default=str(SPONZA))
    ap.add_argument("--outlines", default=None, help="a bake's output folder (default: in memory)")
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--size", default="1080x720")
    ap.add_argument("--samples", type=int, default=64)
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    radius, dark_at = args.radius, 0.9
    scene, outlines = level_and_outlines(args.level, args.outlines, radius)
    parts, verts, faces, owner, offset = [], [], [], [], 0
    for node in scene.nodes:
        if node.mesh is None or not scene.meshes[node.mesh].n_faces:
            continue
        m = scene.meshes[node.mesh]
        v = transform_points(m.vertices, node.transform)
        parts.append((node.path, v, m.faces))
        verts.append(v)
        faces.append(m.faces + offset)
        owner.append(np.full(len(m.faces), len(parts) - 1))
        offset += len(v)
    v_all, f_all, owner = np.concatenate(verts), np.concatenate(faces), np.concatenate(owner)
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    rays = RayMeshIntersector(trimesh.Trimesh(v_all, f_all, process=False))
    render = RenderOptions(width=w, height=h, radius=radius, skip_isolated=False)
    with Renderer(scene, outlines, render) as r:
        for text in args.cameras:
            cam = parse_camera(text, scene.up_axis)
            img = r.render(cam, outputs=("visible", "mask", "position", "normal")).images
            vis = img["visible"]
            p = r.to_world(img["position"][vis])
            n = r.to_world(img["normal"][vis], directions=True)
            mask = img["mask"][vis]
            ref = raytraced_ao(v_all, f_all, p, n, radius=radius, samples=args.samples, seed=0)
            eye = np.asarray(cam.eye, np.float64)
            d = p - eye
            d /= np.linalg.norm(d, axis=1)[:, None]
            tri = rays.intersects_first(np.repeat(eye[None], len(p), 0), d)
            part = np.where(tri >= 0, owner[np.maximum(tri, 0)], -1)
            dark = ref < dark_at
            miss = dark & ~mask
            own = np.ones(len(p))
            idx = np.flatnonzero(miss & (part >= 0))
            for q in np.unique(part[idx]):
                sel = idx[part[idx] == q]
                _, pv, pf = parts[q]
                own[sel] = raytraced_ao(
                    pv, pf, p[sel], n[sel], radius=radius, samples=args.samples, seed=0
                )
            self_miss = miss & (own < dark_at)
            n_dark = max(int(dark.sum()), 1)
            print(
                json.dumps(
                    {
                        "camera": text,
                        "occluded_share": round(float(dark.mean()), 4),
                        "coverage": round(float(mask.mean()), 4),
                        "recall": round(float((dark & mask).sum()) / n_dark, 4),
                        "missed": int(miss.sum()),
                        "missed_self": int(self_miss.sum()),
                        "missed_contact": int(miss.sum() - self_miss.sum()),
                        "recall_if_self_masked": round(
                            float((dark & (mask | (own < dark_at))).sum()) / n_dark, 4
                        ),
                        "parts_most_missed": Counter(parts[q][0] for q in part[idx]).most_common(6),
                    }
                ),
                flush=True,
            )


if __name__ == "__main__":
    main()
