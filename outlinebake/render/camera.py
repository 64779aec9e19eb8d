"""Cameras: a pinhole looking from ``eye`` at ``target``; views framed around a scene.

Matrices are float64, OpenGL conventions (view space looks down -z, column vectors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.mesh import Scene, signed_volumes, transform_points
from ..errors import InputError


@dataclass(frozen=True)
class Camera:
    """A perspective camera. ``fov`` is the vertical field of view in degrees."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    fov: float = 50.0
    name: str = "view"

    def __post_init__(self) -> None:
        eye, target, up = (np.asarray(x, np.float64) for x in (self.eye, self.target, self.up))
        if not (np.isfinite(eye).all() and np.isfinite(target).all() and np.isfinite(up).all()):
            raise InputError(f"camera {self.name!r}: eye, target and up must be finite")
        forward = target - eye
        if np.linalg.norm(forward) == 0:
            raise InputError(f"camera {self.name!r}: eye and target are the same point")
        if np.linalg.norm(np.cross(forward, up)) <= 1e-12 * np.linalg.norm(forward) * max(
            np.linalg.norm(up), 1e-300
        ):
            raise InputError(f"camera {self.name!r}: up is parallel to the view direction")
        if not 1.0 <= self.fov <= 170.0:
            raise InputError(f"camera {self.name!r}: fov must be in [1, 170] degrees")
        for attr in ("eye", "target", "up"):
            object.__setattr__(self, attr, tuple(float(x) for x in getattr(self, attr)))

    def view_matrix(self) -> np.ndarray:
        """World to view space (4x4 float64)."""
        eye = np.asarray(self.eye)
        f = np.asarray(self.target) - eye
        f /= np.linalg.norm(f)
        s = np.cross(f, np.asarray(self.up))
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def projection(self, aspect: float, near: float, far: float) -> np.ndarray:
        """OpenGL perspective projection (4x4 float64)."""
        t = 1.0 / math.tan(math.radians(self.fov) / 2)
        p = np.zeros((4, 4))
        p[0, 0], p[1, 1] = t / aspect, t
        p[2, 2] = (far + near) / (near - far)
        p[2, 3] = 2 * far * near / (near - far)
        p[3, 2] = -1.0
        return p

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "eye": list(self.eye),
            "target": list(self.target),
            "up": list(self.up),
            "fov": self.fov,
        }


def parse_camera(text: str, up_axis: str = "Y") -> Camera:
    """A camera from ``"EX,EY,EZ:TX,TY,TZ[:FOV]"`` (the ``--camera`` flag)."""
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        eye, target = (tuple(float(x) for x in p.split(",")) for p in parts[:2])
        if len(eye) != 3 or len(target) != 3:
            raise ValueError
        fov = float(parts[2]) if len(parts) == 3 else 50.0
    except ValueError:
        raise InputError(
            f"--camera {text!r}: expected EX,EY,EZ:TX,TY,TZ[:FOV], e.g. '4,3,6:0,0.5,0:45'"
        ) from None
    return Camera(eye, target, up=_up(up_axis), fov=fov, name="camera")


def _up(up_axis: str) -> tuple[float, float, float]:
    return (0.0, 0.0, 1.0) if up_axis.upper() == "Z" else (0.0, 1.0, 0.0)


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box from ``lo`` to ``hi``."""
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])],
        np.float64,
    )


def scene_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """World-space bounding box of every placed mesh (float64 min, max)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for node in scene.nodes:
        if node.mesh is None or not scene.meshes[node.mesh].n_vertices:
            continue
        m = scene.meshes[node.mesh]
        w = transform_points(
            box_corners(m.vertices.min(axis=0), m.vertices.max(axis=0)), node.transform
        )
        lo, hi = np.minimum(lo, w.min(axis=0)), np.maximum(hi, w.max(axis=0))
    if not np.isfinite(lo).all():
        raise InputError("the scene places no mesh: nothing to render")
    return lo, hi


def scene_is_room(scene: Scene) -> bool:
    """True when the largest placed mesh encloses negative volume (faces point inwards)."""
    best, sign = 0.0, 1.0
    for i, m in enumerate(scene.meshes):
        if not m.n_faces or not scene.nodes_of(i):
            continue
        vol = float(signed_volumes(m.vertices, m.faces, np.zeros(m.n_faces, np.int64), 1)[0])
        if abs(vol) > best:
            best, sign = abs(vol), math.copysign(1.0, vol)
    return sign < 0


def _open_spot(scene: Scene, lo: np.ndarray, hi: np.ndarray, ax: int) -> np.ndarray:
    """A point inside the room at 40 % of its height, as far from every surface as a
    5 x 5 grid over its middle allows (not inside a crate or a pillar)."""
    from scipy.spatial import cKDTree

    samples = []
    for node in scene.nodes:
        if node.mesh is None or not scene.meshes[node.mesh].n_faces:
            continue
        m = scene.meshes[node.mesh]
        samples.append(transform_points(m.vertices, node.transform))
        samples.append(transform_points(m.vertices[m.faces].mean(axis=1), node.transform))
        # the middle of each edge too, so large faces are not only seen at their corners
        for i, j in ((0, 1), (1, 2), (2, 0)):
            mid = (m.vertices[m.faces[:, i]] + m.vertices[m.faces[:, j]]) / 2
            samples.append(transform_points(mid, node.transform))
    tree = cKDTree(np.concatenate(samples))
    h = [i for i in range(3) if i != ax]
    best, best_d = None, -1.0
    for a in np.linspace(0.2, 0.8, 5):
        for b in np.linspace(0.2, 0.8, 5):
            p = lo + (hi - lo) * 0.5
            p[h[0]] = lo[h[0]] + a * (hi[h[0]] - lo[h[0]])
            p[h[1]] = lo[h[1]] + b * (hi[h[1]] - lo[h[1]])
            p[ax] = lo[ax] + 0.4 * (hi[ax] - lo[ax])
            d = float(tree.query(p)[0])
            # prefer the middle when spots are about as open
            d -= 1e-3 * float(np.linalg.norm(p - (lo + hi) / 2))
            if d > best_d:
                best, best_d = p, d
    return best


def _fit_distance(
    corners: np.ndarray,
    centre: np.ndarray,
    d: np.ndarray,
    up: np.ndarray,
    fov: float,
    aspect: float,
    far: float,
) -> float:
    """The least distance along ``d`` from which every corner is in the frustum (5 % margin)."""
    ty = math.tan(math.radians(fov) / 2) * 0.95
    tx = ty * aspect

    def fits(dist: float) -> bool:
        view = Camera(tuple(centre + d * dist), tuple(centre), tuple(up), fov=fov).view_matrix()
        p = corners @ view[:3, :3].T + view[:3, 3]
        z = -p[:, 2]
        return bool(
            (z > 0).all()
            and (np.abs(p[:, 0]) <= tx * z).all()
            and (np.abs(p[:, 1]) <= ty * z).all()
        )

    lo, hi = 0.0, far
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


def auto_views(
    scene: Scene, n: int = 1, *, room: bool | None = None, fov: float = 50.0, aspect: float = 1.5
) -> list[Camera]:
    """``n`` views framed around the scene; from inside it for a room.

    Object scenes are seen from 30 degrees above the horizon at azimuths spread
    evenly (the first at 35 degrees), as close as lets the bounding box fit an
    image of ``aspect`` (width / height) with a 5 % margin.
    Rooms (see :func:`scene_is_room`) are seen from the middle of the room,
    at 40 % of its height, looking slightly down at the walls.
    """
    if n < 1:
        raise InputError("views must be at least 1")
    lo, hi = scene_bounds(scene)
    centre, size = (lo + hi) / 2, hi - lo
    up = np.asarray(_up(scene.up_axis))
    if room is None:
        room = scene_is_room(scene)
    ax = 2 if scene.up_axis.upper() == "Z" else 1
    # two horizontal axes
    h1, h2 = [i for i in range(3) if i != ax]
    views = []
    for k in range(n):
        az = math.radians(35.0 + 360.0 * k / n)
        horiz = np.zeros(3)
        horiz[h1], horiz[h2] = math.cos(az), math.sin(az)
        if room:
            eye = _open_spot(scene, lo, hi, ax) if k == 0 or not views else np.asarray(views[0].eye)
            reach = 0.5 * math.hypot(size[h1], size[h2])
            target = eye + horiz * reach - up * 0.25 * reach
            views.append(
                Camera(
                    tuple(eye), tuple(target), tuple(up), fov=max(fov, 70.0), name=f"interior{k}"
                )
            )
        else:
            radius = 0.5 * float(np.linalg.norm(size)) or 1.0
            d = horiz * math.cos(math.radians(30)) + up * math.sin(math.radians(30))
            dist = _fit_distance(
                box_corners(lo, hi),
                centre,
                d,
                up,
                fov,
                aspect,
                radius / math.sin(math.radians(fov) / 2) * 1.02 / min(aspect, 1),
            )
            views.append(
                Camera(tuple(centre + d * dist), tuple(centre), tuple(up), fov=fov, name=f"view{k}")
            )
    return views


def _gltf_document(path) -> dict:
    import json
    import struct
    from pathlib import Path

    data = Path(path).read_bytes()
    if data[:4] == b"glTF":
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A:  # JSON
            return {}
        return json.loads(data[20 : 20 + length])
    return json.loads(data)


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T  # column-major
    t = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    t[:3, :3] = r * np.asarray(node.get("scale", (1.0, 1.0, 1.0)))
    t[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return t


def gltf_cameras(path) -> list[Camera]:
    """The perspective cameras of a glTF/GLB file, placed by its node hierarchy.

    Returns an empty list for other formats, files without cameras, or
    orthographic cameras only.
    """
    from pathlib import Path

    if Path(path).suffix.lower() not in (".gltf", ".glb"):
        return []
    try:
        doc = _gltf_document(path)
    except (OSError, ValueError):
        return []
    cams, nodes = doc.get("cameras", []), doc.get("nodes", [])
    if not cams:
        return []
    scenes = doc.get("scenes", [])
    roots = scenes[doc.get("scene", 0)].get("nodes", []) if scenes else range(len(nodes))
    out: list[Camera] = []
    stack = [(int(i), np.eye(4)) for i in roots]
    seen: set[int] = set()
    while stack:
        i, parent = stack.pop(0)
        if i in seen or not 0 <= i < len(nodes):
            continue
        seen.add(i)
        world = parent @ _node_matrix(nodes[i])
        c = nodes[i].get("camera")
        if c is not None and 0 <= c < len(cams) and cams[c].get("type") == "perspective":
            eye = world[:3, 3]
            fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
            up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
            fov = math.degrees(float(cams[c]["perspective"].get("yfov", 0.8)))
            up = up / (np.linalg.norm(up) or 1.0)
            name = nodes[i].get("name") or cams[c].get("name") or f"camera{c}"
            try:
                out.append(
                    Camera(
                        tuple(eye),
                        tuple(eye + fwd / np.linalg.norm(fwd)),
                        tuple(up),
                        fov=min(max(fov, 1.0), 170.0),
                        name=str(name),
                    )
                )
            except InputError:
                continue
        stack += [(int(ch), world) for ch in nodes[i].get("children", [])]
    return out
