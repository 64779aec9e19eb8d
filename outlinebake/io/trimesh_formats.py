"""glTF 2.0, OBJ, PLY, STL and OFF through trimesh, with no silent processing.

trimesh is always called with ``process=False``: nothing is merged, dropped
or re-ordered behind the user's back (``check`` must see the file as it is).
A ``.gltf`` whose buffers or images point outside its folder, or to the
network, is refused before anything is loaded.
"""

from __future__ import annotations

import io
import logging
import re
import struct
from pathlib import Path

import numpy as np

from ..core.mesh import Mesh, Node, Scene
from ..errors import ReadError
from .files import read_bytes
from .format import Format
from .gltf_check import _parse_json, check_uris, prepare_gltf, split_glb
from .gltf_write import write_gltf

log = logging.getLogger(__name__)


def _check_gltf_uris(path: Path) -> None:
    """Refuse external references that leave the file's folder or need the network."""
    data = read_bytes(path)
    doc = split_glb(path, data)[0] if path.suffix.lower() == ".glb" else _parse_json(path, data)
    check_uris(path, doc)


#: the longest a node path may get in characters, all nodes together (paths are
#: kept whole for every node, so a deep hierarchy costs depth x nodes)
MAX_PATH_CHARS = 64 << 20


def _text_bytes(path: Path, data: bytes, what: str) -> bytes:
    """``data`` as UTF-8 text for trimesh's text parsers (which otherwise guess the
    encoding with an optional module): UTF-8 as is, anything else read as Latin-1."""
    zero = data.find(b"\0", 0, 4096)
    if zero >= 0:
        raise ReadError(
            path, f"not a readable {what} file: binary data in a text format (byte {zero})"
        )
    try:
        data.decode("utf-8")
        return data
    except UnicodeDecodeError:
        return data.decode("latin-1").encode("utf-8")


def _check_stl(path: Path, data: bytes) -> bytes:
    """Binary STL: the triangle count in the header must match the file's length."""
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):
            return data
    head = data[:1024].lstrip()
    if head[:5].lower() == b"solid" and b"\0" not in data[:4096]:
        return _text_bytes(path, data, "stl")
    if len(data) < 84:
        raise ReadError(
            path,
            f"not a readable stl file: {len(data)} bytes, shorter than a "
            "binary STL header and not ASCII STL ('solid ...') (header)",
        )
    raise ReadError(
        path,
        f"not a readable stl file: the binary header says {count} triangles "
        f"({84 + 50 * count} bytes) but the file has {len(data)} bytes, and it is "
        "not ASCII STL (header.face_count)",
    )


_PLY_SIZES = {
    "char": 1,
    "uchar": 1,
    "int8": 1,
    "uint8": 1,
    "short": 2,
    "ushort": 2,
    "int16": 2,
    "uint16": 2,
    "int": 4,
    "uint": 4,
    "int32": 4,
    "uint32": 4,
    "float": 4,
    "float32": 4,
    "double": 8,
    "float64": 8,
}


def _check_ply(path: Path, data: bytes) -> bytes:
    """PLY: the header's element counts must fit the bytes after it (before any allocation)."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ReadError(path, "not a readable ply file: no 'ply' ... 'end_header' header (header)")
    try:
        header = data[:end].decode("ascii")
    except UnicodeDecodeError:
        raise ReadError(
            path, "not a readable ply file: the header is not ASCII text (header)"
        ) from None
    body = len(data) - end - len("end_header")
    fmt, least = "", 0
    element, count = None, 0
    for line in header.splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "format" and len(words) > 1:
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise ReadError(
                    path,
                    f"PLY element line {line.strip()!r} is not "
                    "'element NAME COUNT' (header.element)",
                )
            element, count = words[1], int(words[2])
        elif words[0] == "property" and element is not None:
            if len(words) >= 5 and words[1] == "list":
                size = _PLY_SIZES.get(words[2], 1)  # at least the list's length
            else:
                size = _PLY_SIZES.get(words[1], 1) if len(words) >= 2 else 1
            least += count * (size if fmt.startswith("binary") else 2)
    if least > body:
        raise ReadError(
            path,
            f"truncated or corrupt: the header's element counts need at "
            f"least {least} bytes but {body} follow it (header.element)",
        )
    return data


def _check_off(path: Path, data: bytes) -> bytes:
    text = _text_bytes(path, data, "off")
    words = text[:4096].split()
    if words and words[0].upper().endswith(b"OFF"):
        words = words[1:]
    nums = []
    for w in words:
        if w.startswith(b"#"):
            break
        nums.append(w)
        if len(nums) == 3:
            break
    if len(nums) == 3 and all(n.isdigit() for n in nums):
        nv, nf = int(nums[0]), int(nums[1])
        if 2 * (3 * nv + 4 * nf) > len(text) + 16:
            raise ReadError(
                path,
                f"truncated or corrupt: the header says {nv} vertices and "
                f"{nf} faces, more than {len(text)} bytes can hold (header)",
            )
    return text


def _walk(graph) -> list[tuple[str, str, np.ndarray, str | None]]:
    """Every frame below the base frame, parents first: ``(frame, path, world, geometry)``.

    One pass from the root: each world transform is its parent's times the
    edge's matrix, each path its parent's plus a name, so a chain of nested
    nodes costs linear time (trimesh's ``graph.get`` walks from the root for
    every node). Frames not connected to the root are left out.
    """
    base = graph.base_frame
    edges = graph.transforms.edge_data
    node_data = graph.transforms.node_data  # where graph.get() finds the geometry
    children: dict[str, list[str]] = {}
    for u, v in edges:
        children.setdefault(u, []).append(v)
    out = []
    stack = [(base, "", np.eye(4))]
    seen = {base}
    chars = 0
    while stack:
        frame, path, world = stack.pop()
        for child in children.get(frame, ()):
            if child in seen:
                continue
            seen.add(child)
            data = edges[(frame, child)]
            matrix = np.asarray(data.get("matrix", np.eye(4)), np.float64)
            w = matrix if frame == base else world @ matrix
            p = f"{path}/{str(child).replace('/', '_')}"
            chars += len(p)
            if chars > MAX_PATH_CHARS:
                raise ValueError(
                    f"node paths longer than {MAX_PATH_CHARS} characters in "
                    "all (the hierarchy is too deep)"
                )
            out.append((child, p, w, node_data.get(child, {}).get("geometry")))
            stack.append((child, p, w))
    return out


def read_trimesh(path: Path) -> Scene:
    """Read a file trimesh understands into a :class:`Scene` (instancing kept)."""
    import trimesh

    suffix = path.suffix.lower()
    file_type = suffix.lstrip(".")
    data = read_bytes(path)
    try:
        if suffix in (".gltf", ".glb"):
            data = prepare_gltf(path, data)  # budget, plain messages, sparse made dense
            doc = split_glb(path, data)[0] if suffix == ".glb" else _parse_json(path, data)
            check_uris(path, doc)
        elif suffix == ".stl":
            data = _check_stl(path, data)
        elif suffix == ".ply":
            data = _check_ply(path, data)
        elif suffix == ".off":
            data = _check_off(path, data)
        elif suffix == ".obj":
            data = _text_bytes(path, data, "obj")
    except ReadError as exc:
        if exc.reason.startswith(("not a", "truncated")):
            raise
        name = "gltf" if suffix in (".gltf", ".glb") else file_type
        raise ReadError(path, f"not a readable {name} file: {exc.reason}") from None
    loaded = trimesh.load_scene(
        io.BytesIO(data),
        file_type=file_type,
        process=False,
        resolver=_SafeResolver(path) if suffix in (".gltf", ".glb", ".obj") else None,
    )
    meshes: list[Mesh] = []
    index: dict[str, int] = {}
    skipped = []
    for name, geom in loaded.geometry.items():
        if not isinstance(geom, trimesh.Trimesh):
            skipped.append(name)
            continue
        faces = np.asarray(geom.faces)
        index[name] = len(meshes)
        meshes.append(
            Mesh(
                str(name),
                np.asarray(geom.vertices, np.float64),
                faces.astype(np.int64).reshape(-1, 3),
            )
        )
    nodes = []
    graph = loaded.graph
    # trimesh adds a frame for a glTF camera, named after the camera or, when it has
    # no name, "camera_" and random letters: it is not a node of the source (the
    # source's camera node is left out by trimesh), and must not make two runs differ
    camera = loaded.camera.name if getattr(loaded, "has_camera", False) else None
    # every node of the hierarchy, also those that only carry a transform, so
    # that writers can reproduce names and local transforms exactly
    for frame, node_path, transform, geom_name in _walk(graph):
        if camera is not None and frame == camera:
            continue
        if geom_name is not None and geom_name not in index:
            geom_name = None  # a point cloud or path: keep the node, drop the geometry
        nodes.append(
            Node(node_path, transform, index.get(geom_name) if geom_name is not None else None)
        )
    nodes.sort(key=lambda n: _natural_key(n.path))
    meta = {"format": file_type}
    if skipped:
        meta["skipped_geometry"] = skipped
        log.debug("%s: skipped %d non-triangle geometries", path, len(skipped))
    return Scene(
        tuple(meshes),
        tuple(nodes),
        source=str(path),
        up_axis="Y",
        meters_per_unit=1.0,
        metadata=meta,
    )


class _SafeResolver:
    """trimesh's file resolver for a file's folder, that reads only regular files inside it."""

    def __init__(self, path: Path) -> None:
        import trimesh

        self.path = path
        self._inner = trimesh.resolvers.FilePathResolver(str(path))

    def get(self, name: str) -> bytes:
        target = _external_target(self.path, name)
        return read_bytes(target)

    def __getitem__(self, name: str) -> bytes:
        return self.get(name)

    def __getattr__(self, attr: str):
        return getattr(self._inner, attr)


def _external_target(path: Path, name: str) -> Path:
    from .gltf_check import _external, _Fault

    try:
        return _external(path, name, "uri")
    except _Fault as f:
        raise ReadError(path, f"{f.what} ({f.where})") from None


def _natural_key(s: str) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(s))]


def write_single(path: Path, scene: Scene) -> None:
    """Write a single-mesh format: all nodes concatenated in world space."""
    import trimesh

    mesh = scene.flattened()
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    file_type = path.suffix.lower().lstrip(".")
    kwargs = {"include_normals": False, "include_texture": False} if file_type == "obj" else {}
    data = tm.export(file_type=file_type, **kwargs)
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)


#: the formats this backend reads and writes (:mod:`outlinebake.io.registry` registers them)
FORMATS = tuple(
    Format(name, suffixes, desc, reader=read_trimesh, writer=writer)
    for name, suffixes, desc, writer in [
        (
            "gltf",
            (".gltf", ".glb"),
            "glTF 2.0, JSON + buffers or binary (trimesh reads, outlinebake writes)",
            write_gltf,
        ),
        ("obj", (".obj",), "Wavefront OBJ (trimesh)", write_single),
        ("ply", (".ply",), "Stanford PLY, ASCII or binary (trimesh)", write_single),
        ("stl", (".stl",), "STL, ASCII or binary (trimesh)", write_single),
        ("off", (".off",), "Object File Format (trimesh)", write_single),
    ]
)
