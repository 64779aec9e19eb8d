"""Where a level's mask covers what ray-traced AO says is not occluded, and whose outline it is.

    python benchmarks/sponza_coverage.py [--outlines DIR [--report BAKE.json]] [--size 1080x720]
                                         [--samples-per-view N] [CAMERA ...]

Renders the level (default: the Crytek Sponza folder in ../shared/assets) with its
outlines (a bake's output folder, the rungs read from its ``--report``; or baked in
memory by the ladder with the radius as extent, self-occlusion included) and takes
``N`` evenly spaced visible pixels per view. At each it ray-traces AO (64 rays, as
``verify --reference``), finds the pixel's own part with a primary ray, counts the
outline volumes that hold its surface point (exact winding numbers, per outline)
and measures its distance to every other part within 3 extents.

A *false* pixel is masked (count >= 2) where the reference AO is >= 0.9. Each is
attributed to
- ``self_ao``: only the baked self-occlusion put it in the mask;
- ``near``: a part other than its own lies within ``extent`` of it (the outline
  criterion itself: an exact offset-by-extent outline masks it too, but the AO of
  the point is still >= 0.9);
- ``far``: the outline volumes that hold it belong to parts all farther than
  ``extent``: the outline is thicker than the AO radius there. Split by the rung
  of the nearest such outline's part (wrap / repaired / slabs / shell) and by
  that part's distance in extents.
- ``own``: only the pixel's own outline (a count of 2 from one volume: an outline
  that holds its own surface twice).
Also printed: the coverage and recall that exact offset-by-extent outlines would
give at the same pixels (a point is masked where another part lies within the
extent, or the baked self-occlusion masks it), the outline pairs (owner part,
responsible outline) holding the most false pixels, and the parts whose outlines
hold the most ``far`` pixels. One JSON line per view.
Cameras: EYE:TARGET[:FOV] as for --camera (default: the two atrium views of
docs/real-content.md).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np
from _levels import level_and_outlines

from outlinebake.core.bakeao import is_baked_ao
from outlinebake.core.coverage import winding_numbers
from outlinebake.core.mesh import connected_components, signed_volumes, transform_points
from outlinebake.core.spatial import closest
from outlinebake.render.camera import parse_camera
from outlinebake.render.reference import raytraced_ao
from outlinebake.render.renderer import Renderer, RenderOptions

ROOT = Path(__file__).resolve().parents[1]
SPONZA = ROOT.parent / "shared" / "assets" / "a_sponza_crytek_split" / "models"
CAMERAS = ["-120,18,-4:100,12,4:60", "95,22,0:-100,8,-4:60"]
DIST_BINS = (1.0, 1.25, 1.5, 2.0, 3.0)  #: distance bins of ``far`` pixels, in extents


def _rungs_from_report(path: str | None) -> dict[str, str]:
    """mesh name -> rung, from a bake report (``bake --report``)."""
    if not path:
        return {}
    rep = json.loads(Path(path).read_text(encoding="utf-8"))
    return {
        m["name"]: str(m.get("rung")) for a in rep.get("assets", []) for m in a.get("meshes", [])
    }


def _parts(scene):
    """The level's parts in world space: (path, vertices, faces) per drawn mesh."""
    out = []
    for node in scene.nodes:
        if node.mesh is None or not scene.meshes[node.mesh].n_faces:
            continue
        m = scene.meshes[node.mesh]
        out.append(
            (
                node.path,
                transform_points(m.vertices, node.transform),
                np.asarray(m.faces, np.int64),
                m.name,
            )
        )
    return out


def _outline_volumes(outlines, rungs: dict[str, str]):
    """The outline volumes in world space: (path, vertices, faces, inverted, rung)."""
    out = []
    for node in outlines.nodes:
        if node.mesh is None or not outlines.meshes[node.mesh].n_faces:
            continue
        m = outlines.meshes[node.mesh]
        if is_baked_ao(m):
            continue
        v = transform_points(m.vertices, node.transform)
        f = np.asarray(m.faces, np.int64)
        if np.linalg.det(node.transform[:3, :3]) < 0:
            f = f[:, ::-1]
        n, labels = connected_components(f, len(v))
        inverted = int((signed_volumes(v, f, labels, n) < 0).sum())
        source = m.name.removesuffix("_outline")
        rung = str(m.metadata.get("rung") or rungs.get(source, "?"))
        out.append((node.path, v, f, inverted, rung))
    return out


def _membership(volumes, p: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Count of outline volumes holding each point, and per volume the points it holds
    (a volume with an inward component holds everything outside it too)."""
    total = np.zeros(len(p), np.int64)
    held = []
    for _, v, f, inverted, _ in volumes:
        lo, hi = v.min(axis=0), v.max(axis=0)
        if inverted:
            sel = np.arange(len(p))
        else:
            sel = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
        w = np.zeros(len(p), np.int64)
        if inverted:
            w += inverted
        if len(sel):
            w[sel] += winding_numbers(v, f, p[sel])
        total += w
        held.append(np.flatnonzero(w > 0))
    return total, held


def _part_distances(parts, p: np.ndarray, reach: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per part, the points within ``reach`` of its box and their exact distances."""
    out = {}
    for q, (_, v, f, _) in enumerate(parts):
        lo, hi = v.min(axis=0) - reach, v.max(axis=0) + reach
        sel = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
        if not len(sel):
            continue
        d = closest(v, f, p[sel], np.full(len(sel), reach), distance_only=True)[0]
        out[q] = (sel, d)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cameras", nargs="*", default=CAMERAS)
    ap.add_argument("--level", default=str(SPONZA))
    ap.add_argument("--outlines", default=None, help="a bake's output folder (default: in memory)")
    ap.add_argument("--report", default=None, help="that bake's --report (for the rungs)")
    ap.add_argument("--radius", type=float, default=5.0)
    ap.add_argument("--size", default="1080x720")
    ap.add_argument("--samples", type=int, default=64, help="AO rays per pixel")
    ap.add_argument(
        "--samples-per-view",
        type=int,
        default=40_000,
        help="visible pixels examined per view (evenly spaced)",
    )
    args = ap.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    radius, dark_at = args.radius, 0.9
    scene, outlines = level_and_outlines(args.level, args.outlines, radius)
    parts = _parts(scene)
    part_of_path = {path: q for q, (path, *_rest) in enumerate(parts)}
    volumes = _outline_volumes(outlines, _rungs_from_report(args.report))
    v_all = np.concatenate([v for _, v, _, _ in parts])
    offs = np.cumsum([0] + [len(v) for _, v, _, _ in parts])
    f_all = np.concatenate([f + o for (_, _, f, _), o in zip(parts, offs)])
    owner = np.concatenate([np.full(len(f), q) for q, (_, _, f, _) in enumerate(parts)])
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    rays = RayMeshIntersector(trimesh.Trimesh(v_all, f_all, process=False))
    render = RenderOptions(width=w, height=h, radius=radius, skip_isolated=False)
    with Renderer(scene, outlines, render) as r:
        for text in args.cameras:
            t0 = time.perf_counter()
            cam = parse_camera(text, scene.up_axis)
            img = r.render(
                cam, outputs=("visible", "mask", "position", "normal", "count", "self_count")
            ).images
            vis = np.flatnonzero(img["visible"].reshape(-1))
            pick = vis[
                np.linspace(0, len(vis) - 1, min(args.samples_per_view, len(vis))).astype(np.int64)
            ]
            p = r.to_world(img["position"].reshape(-1, 3)[pick])
            n = r.to_world(img["normal"].reshape(-1, 3)[pick], directions=True)
            mask = img["mask"].reshape(-1)[pick]
            selfc = img["self_count"].reshape(-1)[pick] > 0
            ref = raytraced_ao(v_all, f_all, p, n, radius=radius, samples=args.samples, seed=0)
            eye = np.asarray(cam.eye, np.float64)
            d = p - eye
            d /= np.linalg.norm(d, axis=1)[:, None]
            tri = rays.intersects_first(np.repeat(eye[None], len(p), 0), d)
            own = np.where(tri >= 0, owner[np.maximum(tri, 0)], -1)
            count, held = _membership(volumes, p)
            dist = _part_distances(parts, p, 3.0 * radius)
            # nearest other part, in extents
            near_other = np.full(len(p), np.inf)
            for q, (sel, dq) in dist.items():
                other = own[sel] != q
                near_other[sel[other]] = np.minimum(near_other[sel[other]], dq[other] / radius)
            dark = ref < dark_at
            false = mask & ~dark
            geo_mask = (count >= 2) | selfc
            # per false pixel: the other outlines holding it and their parts' distances
            resp_rung = np.full(len(p), "", dtype=object)
            resp_dist = np.full(len(p), np.inf)
            resp_part = np.full(len(p), -1)
            only_own = np.zeros(len(p), bool)
            dist_lookup = {q: dict(zip(sel.tolist(), dq.tolist())) for q, (sel, dq) in dist.items()}
            holders: dict[int, list[int]] = {}
            for k, idx in enumerate(held):
                for i in idx[false[idx]].tolist():
                    holders.setdefault(i, []).append(k)
            for i, ks in holders.items():
                others = [k for k in ks if part_of_path.get(volumes[k][0], -2) != own[i]]
                if not others:
                    only_own[i] = True
                    continue
                best = None
                for k in others:
                    q = part_of_path.get(volumes[k][0], -1)
                    dq = dist_lookup.get(q, {}).get(i, np.inf) / radius
                    if best is None or dq < best[0]:
                        best = (dq, k, q)
                resp_dist[i], resp_rung[i], resp_part[i] = best[0], volumes[best[1]][4], best[2]
            cat = np.full(len(p), "", dtype=object)
            f_idx = np.flatnonzero(false)
            for i in f_idx.tolist():
                if count[i] < 2 and selfc[i]:
                    cat[i] = "self_ao"
                elif near_other[i] <= 1.0:
                    cat[i] = "near"
                elif only_own[i]:
                    cat[i] = "own"
                elif np.isfinite(resp_dist[i]) or resp_part[i] >= 0:
                    cat[i] = "far"
                else:
                    cat[i] = "unexplained"  # the rendered mask and the geometry disagree
            n_vis, n_dark = len(p), max(int(dark.sum()), 1)
            far = f_idx[cat[f_idx] == "far"]
            bins = np.digitize(resp_dist[far], DIST_BINS)
            labels = [f"{a}-{b}" for a, b in zip((0,) + DIST_BINS, DIST_BINS)] + [
                f">{DIST_BINS[-1]}"
            ]
            ideal = (near_other <= 1.0) | selfc
            pairs_c = Counter(
                (
                    parts[own[i]][3] if own[i] >= 0 else "-",
                    parts[resp_part[i]][3] if resp_part[i] >= 0 else "-",
                )
                for i in f_idx.tolist()
                if cat[i] in ("near", "far")
            )

            def share(x, n=n_vis) -> float:  # of the view's examined visible pixels
                return round(float(x) / n, 4)

            print(
                json.dumps(
                    {
                        "camera": text,
                        "pixels": n_vis,
                        "occluded_share": share(dark.sum()),
                        "coverage": share(mask.sum()),
                        "limit": round(2 * float(dark.mean()) + 0.05, 4),
                        "recall": round(float((dark & mask).sum()) / n_dark, 4),
                        "false": share(false.sum()),
                        "false_by_cause": {
                            c: share((cat[f_idx] == c).sum())
                            for c in ("near", "far", "self_ao", "own", "unexplained")
                        },
                        "far_by_rung": {
                            k: share(v) for k, v in Counter(resp_rung[far].tolist()).most_common()
                        },
                        "far_by_distance": {
                            labels[b]: share(c) for b, c in sorted(Counter(bins.tolist()).items())
                        },
                        "geometry_agrees": round(float(np.mean(geo_mask == mask)), 4),
                        "exact_offset_outlines": {
                            "coverage": share(ideal.sum()),
                            "recall": round(float((dark & ideal).sum()) / n_dark, 4),
                        },
                        "false_pairs_most": [
                            [a, b, share(c)] for (a, b), c in pairs_c.most_common(8)
                        ],
                        "far_outlines_most": [
                            [parts[q][3], share(c)]
                            for q, c in Counter(resp_part[far].tolist()).most_common(8)
                        ],
                        "seconds": round(time.perf_counter() - t0, 1),
                    }
                ),
                flush=True,
            )


if __name__ == "__main__":
    main()
