"""glTF 2.0 and GLB checked before trimesh sees them: a resource budget and plain messages.

trimesh trusts a file's declared sizes: an accessor ``count`` of 10^12
allocates, a ``byteOffset`` past its buffer fails an ``assert``, a GLB chunk
length that does not match the file sends it guessing a text encoding. Here
every declared count, offset, length and index is checked against the bytes
the file really holds *before* anything is allocated, and each fault becomes
one :class:`~outlinebake.errors.ReadError` of the shape
``PATH: what is wrong (where)``, ``where`` naming the glTF field
(``accessors[3].count``). What trimesh ignores or misreads is rewritten here,
so that the geometry read is the geometry the file describes: sparse accessors
are made dense, integer positions marked ``normalized`` (``KHR_mesh_quantization``)
are divided out to floats as the specification says, and the instances of
``EXT_mesh_gpu_instancing`` become one child node each. Draco-compressed meshes
(``KHR_draco_mesh_compression``) are decoded by trimesh with DracoPy, and a file
whose buffers are meshopt-compressed is refused with a plain message instead of
being read as zeros.

:func:`prepare_gltf` returns the bytes to hand to trimesh: the file itself,
or, when something was rewritten, the same document with the new data in one
more buffer.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import struct
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

from ..errors import ReadError
from .files import check_regular_file

#: deepest node hierarchy read (a chain deeper than this is refused, not walked)
MAX_NODE_DEPTH = 1000
#: bytes that accessors without a bufferView (zeros) may allocate, beyond the file's size
ZERO_ACCESSOR_BUDGET = 64 << 20

_GLB_MAGIC, _CHUNK_JSON, _CHUNK_BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
_COMPONENT = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_COMPONENT_DTYPE = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_TYPE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class _Fault(Exception):
    def __init__(self, what: str, where: str) -> None:
        super().__init__(what)
        self.what, self.where = what, where


def _int(value: Any, where: str, *, low: int = 0, default: int | None = None) -> int:
    if value is None and default is not None:
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value:
        raise _Fault(f"expected a whole number, got {_show(value)}", where)
    if isinstance(value, float):
        if not value.is_integer():
            raise _Fault(f"expected a whole number, got {_show(value)}", where)
        value = int(value)
    if value < low:
        raise _Fault(f"must be at least {low}, got {value}", where)
    return int(value)


def _show(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, (dict, list)) else type(value).__name__
    return text if len(text) <= 40 else text[:40] + "..."


def _list(doc: dict, key: str) -> list:
    value = doc.get(key, [])
    if not isinstance(value, list):
        raise _Fault(f"expected a list, got {_show(value)}", key)
    return value


def _obj(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise _Fault(f"expected an object, got {_show(value)}", where)
    return value


def _index(value: Any, n: int, where: str, what: str) -> int:
    i = _int(value, where)
    if i >= n:
        raise _Fault(f"{what} {i} does not exist (there are {n})", where)
    return i


def _numbers(value: Any, n: int, where: str) -> None:
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
    ):
        raise _Fault(f"expected {n} numbers", where)


def split_glb(path: Path, data: bytes) -> tuple[dict, bytes | None]:
    """The JSON document and the BIN chunk (or None) of a GLB, every length checked."""
    if len(data) < 20:
        raise ReadError(
            path, f"not a readable gltf file: {len(data)} bytes, shorter than a GLB header (header)"
        )
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC:
        raise ReadError(
            path, "not a readable gltf file: the first 4 bytes are not 'glTF' (header.magic)"
        )
    if version != 2:
        raise ReadError(path, f"GLB version {version} is not supported, only 2 (header.version)")
    if length > len(data):
        raise ReadError(
            path,
            f"truncated: the header says {length} bytes, the file has {len(data)} (header.length)",
        )
    chunks: list[tuple[int, bytes]] = []
    pos = 12
    while pos + 8 <= length:
        clen, ctype = struct.unpack_from("<II", data, pos)
        if pos + 8 + clen > length:
            raise ReadError(
                path,
                f"chunk {len(chunks)} says {clen} bytes but only "
                f"{length - pos - 8} follow (chunks[{len(chunks)}].chunkLength)",
            )
        chunks.append((ctype, data[pos + 8 : pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != _CHUNK_JSON:
        raise ReadError(path, "the first GLB chunk is not JSON (chunks[0].chunkType)")
    doc = _parse_json(path, chunks[0][1])
    binary = next((c for t, c in chunks[1:] if t == _CHUNK_BIN), None)
    return doc, binary


def _parse_json(path: Path, raw: bytes) -> dict:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ReadError(path, f"not a glTF JSON file: not UTF-8 text (byte {exc.start})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReadError(
            path, f"not a glTF JSON file: {exc.msg} (line {exc.lineno}, column {exc.colno})"
        ) from None
    except RecursionError:
        raise ReadError(path, "not a glTF JSON file: nested too deeply (JSON)") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict):
        raise ReadError(path, "not a glTF file: no 'asset' object (asset)")
    return doc


def _external(path: Path, uri: str, where: str) -> Path:
    """The file a relative URI names, refused when it leaves the glTF's folder."""
    low = uri.lower()
    if "://" in low or low.startswith(("//", "file:")) or os.path.isabs(unquote(uri)):
        raise _Fault(
            f"uri '{uri}' points to the network or an absolute location; refused "
            "(only files beside the glTF are read)",
            where,
        )
    folder = Path(os.path.realpath(path.parent))
    target = Path(os.path.realpath(folder / unquote(uri)))
    if target != folder and folder not in target.parents:
        raise _Fault(
            f"uri '{uri}' leaves the folder of the file; refused (no path traversal)", where
        )
    return target


def _data_uri(uri: str, where: str) -> bytes:
    head, sep, payload = uri.partition(",")
    if not sep or not head.endswith(";base64"):
        raise _Fault("a data: URI must be base64 ('data:...;base64,...')", where)
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise _Fault("the data: URI is not valid base64", where) from None


def check_uris(path: Path, doc: dict) -> None:
    """Refuse buffers and images whose URIs leave the file's folder or need the network."""
    try:
        for kind in ("buffers", "images"):
            for i, item in enumerate(_list(doc, kind)):
                uri = item.get("uri") if isinstance(item, dict) else None
                if not isinstance(uri, str) or not uri or uri.startswith("data:"):
                    continue
                target = _external(path, uri, f"{kind}[{i}].uri")
                if kind == "buffers" and not target.is_file():
                    raise _Fault(f"buffers[{i}] file '{uri}' is missing", f"{kind}[{i}].uri")
    except _Fault as f:
        raise ReadError(path, f"{f.what} ({f.where})") from None


def _buffers(path: Path, doc: dict, binary: bytes | None) -> list[int]:
    """Length in bytes each buffer really holds (checked against its byteLength)."""
    sizes = []
    for i, raw in enumerate(_list(doc, "buffers")):
        b = _obj(raw, f"buffers[{i}]")
        declared = _int(b.get("byteLength"), f"buffers[{i}].byteLength")
        uri = b.get("uri")
        if uri is None:
            if i != 0 or binary is None:
                raise _Fault(
                    "a buffer without uri must be the first, in a GLB with a BIN chunk",
                    f"buffers[{i}].uri",
                )
            have = len(binary)
        elif not isinstance(uri, str):
            raise _Fault(f"expected a string, got {_show(uri)}", f"buffers[{i}].uri")
        elif uri.startswith("data:"):
            have = len(_data_uri(uri, f"buffers[{i}].uri"))
        else:
            target = _external(path, uri, f"buffers[{i}].uri")
            try:
                have = check_regular_file(target).st_size
            except ReadError as exc:
                what = (
                    "is missing"
                    if exc.reason == "no such file"
                    else f"cannot be read: {exc.reason}"
                )
                raise _Fault(f"buffers[{i}] file '{uri}' {what}", f"buffers[{i}].uri") from None
        if declared > have:
            raise _Fault(
                f"byteLength is {declared} but the buffer holds {have} bytes",
                f"buffers[{i}].byteLength",
            )
        sizes.append(declared)
    return sizes


def _views(doc: dict, buffers: list[int]) -> list[tuple[int, int, int, int | None]]:
    out = []
    for i, raw in enumerate(_list(doc, "bufferViews")):
        v = _obj(raw, f"bufferViews[{i}]")
        b = _index(v.get("buffer"), len(buffers), f"bufferViews[{i}].buffer", "buffer")
        off = _int(v.get("byteOffset"), f"bufferViews[{i}].byteOffset", default=0)
        length = _int(v.get("byteLength"), f"bufferViews[{i}].byteLength")
        if off + length > buffers[b]:
            raise _Fault(
                f"bytes {off}..{off + length} lie past the end of buffer {b} ({buffers[b]} bytes)",
                f"bufferViews[{i}].byteOffset",
            )
        stride = v.get("byteStride")
        if stride is not None:
            stride = _int(stride, f"bufferViews[{i}].byteStride", low=4)
            if stride > 252:
                raise _Fault(f"must be at most 252, got {stride}", f"bufferViews[{i}].byteStride")
        out.append((b, off, length, stride))
    return out


def _accessor_span(
    a: dict, i: int, views: list, where: str, count: int, elem: int, comp: int
) -> None:
    """Check that an accessor's ``count`` elements fit its bufferView."""
    vi = _index(a.get("bufferView"), len(views), f"{where}.bufferView", "bufferView")
    off = _int(a.get("byteOffset"), f"{where}.byteOffset", default=0)
    stride = views[vi][3] or elem
    if off % comp:
        raise _Fault(
            f"byteOffset {off} is not a multiple of the component size {comp}",
            f"{where}.byteOffset",
        )
    need = off + (count - 1) * stride + elem if count else off
    if need > views[vi][2]:
        raise _Fault(
            f"count {count} needs {need} bytes but bufferView {vi} holds {views[vi][2]}",
            f"{where}.count",
        )


def _check_accessors(doc: dict, views: list, file_size: int) -> list[dict]:
    zeros = 0
    accessors = _list(doc, "accessors")
    for i, raw in enumerate(accessors):
        a = _obj(raw, f"accessors[{i}]")
        where = f"accessors[{i}]"
        ct = a.get("componentType")
        if ct not in _COMPONENT:
            raise _Fault(f"unknown componentType {_show(ct)}", f"{where}.componentType")
        if a.get("type") not in _TYPE:
            raise _Fault(f"unknown type {_show(a.get('type'))}", f"{where}.type")
        count = _int(a.get("count"), f"{where}.count")  # 0: lenient
        elem = _COMPONENT[ct] * _TYPE[a["type"]]
        if "bufferView" in a:
            _accessor_span(a, i, views, where, count, elem, _COMPONENT[ct])
        elif "sparse" not in a:
            zeros += count * elem
        if "sparse" in a:
            s = _obj(a["sparse"], f"{where}.sparse")
            n = _int(s.get("count"), f"{where}.sparse.count", low=1)
            if n > count:
                raise _Fault(f"{n} substitutions for {count} elements", f"{where}.sparse.count")
            if "bufferView" not in a:
                zeros += count * elem
            ix = _obj(s.get("indices"), f"{where}.sparse.indices")
            ict = ix.get("componentType")
            if ict not in (5121, 5123, 5125):
                raise _Fault(
                    f"unknown index componentType {_show(ict)}",
                    f"{where}.sparse.indices.componentType",
                )
            _accessor_span(
                ix, i, views, f"{where}.sparse.indices", n, _COMPONENT[ict], _COMPONENT[ict]
            )
            vals = _obj(s.get("values"), f"{where}.sparse.values")
            _accessor_span(vals, i, views, f"{where}.sparse.values", n, elem, _COMPONENT[ct])
        if zeros > ZERO_ACCESSOR_BUDGET + 16 * file_size:
            raise _Fault(
                f"accessors without data would take {zeros} bytes; refused (a "
                f"file of {file_size} bytes)",
                f"{where}.count",
            )
    return accessors


def _check_meshes(doc: dict, n_accessors: int) -> None:
    for i, raw in enumerate(_list(doc, "meshes")):
        m = _obj(raw, f"meshes[{i}]")
        prims = m.get("primitives")
        if not isinstance(prims, list):
            raise _Fault("expected a list of primitives", f"meshes[{i}].primitives")
        for j, rawp in enumerate(prims):
            p = _obj(rawp, f"meshes[{i}].primitives[{j}]")
            where = f"meshes[{i}].primitives[{j}]"
            attrs = _obj(p.get("attributes", {}), f"{where}.attributes")
            for name, acc in attrs.items():
                _index(acc, n_accessors, f"{where}.attributes.{name}", "accessor")
            if "indices" in p:
                _index(p["indices"], n_accessors, f"{where}.indices", "accessor")
            mode = _int(p.get("mode"), f"{where}.mode", default=4)
            if mode > 6:
                raise _Fault(f"unknown primitive mode {mode}", f"{where}.mode")
            if "extensions" in p and not isinstance(p["extensions"], dict):
                raise _Fault("expected an object", f"{where}.extensions")


def _check_nodes(doc: dict) -> None:
    nodes = _list(doc, "nodes")
    n_meshes = len(_list(doc, "meshes"))
    n_cameras = len(_list(doc, "cameras"))
    children: list[list[int]] = []
    for i, raw in enumerate(nodes):
        n = _obj(raw, f"nodes[{i}]")
        kids = n.get("children", [])
        if not isinstance(kids, list):
            raise _Fault("expected a list", f"nodes[{i}].children")
        children.append([_index(c, len(nodes), f"nodes[{i}].children", "node") for c in kids])
        if "mesh" in n:
            _index(n["mesh"], n_meshes, f"nodes[{i}].mesh", "mesh")
        if "camera" in n:
            _index(n["camera"], n_cameras, f"nodes[{i}].camera", "camera")
        for key, size in (("matrix", 16), ("translation", 3), ("rotation", 4), ("scale", 3)):
            if key in n:
                _numbers(n[key], size, f"nodes[{i}].{key}")
        if "name" in n and not isinstance(n["name"], str):
            raise _Fault(f"expected a string, got {_show(n['name'])}", f"nodes[{i}].name")
    scenes = _list(doc, "scenes")
    roots: list[int] = []
    for i, raw in enumerate(scenes):
        sc = _obj(raw, f"scenes[{i}]")
        sn = sc.get("nodes", [])
        if not isinstance(sn, list):
            raise _Fault("expected a list", f"scenes[{i}].nodes")
        roots += [_index(r, len(nodes), f"scenes[{i}].nodes", "node") for r in sn]
    if "scene" in doc:
        _index(doc["scene"], len(scenes), "scene", "scene")
    # depth of the hierarchy, walked iteratively (each node once: a cycle or a
    # node with two parents cannot make the walk loop or blow up)
    depth = {r: 1 for r in roots}
    stack = list(dict.fromkeys(roots))
    seen = set(stack)
    while stack:
        i = stack.pop()
        for c in children[i]:
            if c in seen:
                continue
            seen.add(c)
            depth[c] = depth[i] + 1
            if depth[c] > MAX_NODE_DEPTH:
                raise _Fault(
                    f"the node hierarchy is deeper than {MAX_NODE_DEPTH} levels; refused",
                    f"nodes[{c}]",
                )
            stack.append(c)


def _strided(
    acc: dict, n: int, dt: np.dtype, per: int, views: list, blobs: list[bytes]
) -> np.ndarray:
    """``n`` elements of ``per`` components of type ``dt`` from the bufferView and
    byteOffset of ``acc`` (an accessor, or a sparse accessor's indices or values)."""
    if not n:
        return np.zeros((0, per), dt)
    b, off, _, stride = views[int(acc["bufferView"])]
    start = off + int(acc.get("byteOffset", 0))
    item = dt.itemsize * per
    stride = stride or item
    raw = np.frombuffer(blobs[b], np.uint8, count=(n - 1) * stride + item, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (n, item), (stride, 1))
    return np.ascontiguousarray(rows).view(dt).reshape(n, per)


def _read(a: dict, views: list, blobs: list[bytes]) -> np.ndarray:
    """Accessor ``a`` as an ``(count, components)`` array of its component type: its
    bufferView's data (zeros without one) with its sparse substitutions applied."""
    ct, elem_n = a["componentType"], _TYPE[a["type"]]
    dtype = np.dtype(_COMPONENT_DTYPE[ct])
    count = int(a["count"])
    if "bufferView" in a:
        base = _strided(a, count, dtype, elem_n, views, blobs)
    else:
        base = np.zeros((count, elem_n), dtype)
    if "sparse" not in a:
        return base
    base = base.copy()
    s = a["sparse"]
    n = int(s["count"])
    ix = s["indices"]
    idx = (
        _strided(ix, n, np.dtype(_COMPONENT_DTYPE[ix["componentType"]]), 1, views, blobs)
        .reshape(-1)
        .astype(np.int64)
    )
    if idx.size and (idx.min() < 0 or idx.max() >= count):
        raise _Fault(
            f"a sparse index is {int(idx.max())} but the accessor has {count} elements",
            "sparse.indices",
        )
    base[idx] = _strided(s["values"], n, dtype, elem_n, views, blobs)
    return base


def _buffer_bytes(path: Path, doc: dict, binary: bytes | None) -> list[bytes]:
    out = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            out.append(binary or b"")
        elif uri.startswith("data:"):
            out.append(_data_uri(uri, f"buffers[{i}].uri"))
        else:
            from .files import read_bytes

            out.append(read_bytes(_external(path, uri, f"buffers[{i}].uri")))
    return out


#: buffer compressions trimesh cannot decode (their fallback buffers hold no data)
_MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
#: the largest value of each integer component type, for ``normalized`` accessors
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


def _check_extensions(doc: dict) -> None:
    """Refuse what would be read as zeros: meshopt-compressed buffers, and Draco
    without DracoPy (trimesh decodes Draco with it)."""
    required = doc.get("extensionsRequired", [])
    required = required if isinstance(required, list) else []
    for ext in _MESHOPT:
        if ext in required:
            raise _Fault(
                f"its buffers are compressed with {ext}, which outlinebake cannot "
                "decode; export or convert it without that compression (gltfpack and "
                "gltf-transform both can)",
                "extensionsRequired",
            )
    draco = "KHR_draco_mesh_compression" in required or any(
        isinstance(p, dict) and "KHR_draco_mesh_compression" in (p.get("extensions") or {})
        for m in _list(doc, "meshes")
        if isinstance(m, dict)
        for p in (m.get("primitives") or [])
    )
    if draco:
        try:
            import DracoPy  # noqa: F401
        except ImportError:
            raise _Fault(
                "its meshes are Draco-compressed (KHR_draco_mesh_compression) and "
                "DracoPy, which decodes them, is not installed: pip install DracoPy",
                "extensionsRequired",
            ) from None


def _as_float(a: dict, views: list, blobs: list[bytes]) -> np.ndarray:
    """Accessor ``a``'s values as float64, ``normalized`` integers divided out (signed
    ones clamped at -1, as glTF says)."""
    x = _read(a, views, blobs).astype(np.float64)
    if a.get("normalized") and a["componentType"] in _NORM:
        x = x / _NORM[a["componentType"]]
        if a["componentType"] in (5120, 5122):
            x = np.maximum(x, -1.0)
    return x


def _positions(doc: dict) -> set[int]:
    """The accessors that hold some primitive's POSITION (or a morph target's)."""
    out = set()
    for m in _list(doc, "meshes"):
        for p in m.get("primitives") or []:
            attrs = [p.get("attributes") or {}] + list(p.get("targets") or [])
            out |= {t["POSITION"] for t in attrs if isinstance(t, dict) and "POSITION" in t}
    return out


def _instances(doc: dict, views: list, blobs: list[bytes]) -> bool:
    """Expand ``EXT_mesh_gpu_instancing``: a node drawing its mesh once per instance
    (TRANSLATION, ROTATION, SCALE attributes) gets one child node per instance with
    that mesh and transform, and draws nothing itself; True if any node had it."""
    nodes = doc.get("nodes") or []
    accessors = doc.get("accessors") or []
    changed = False
    for i, n in enumerate(list(nodes)):
        ext = (n.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
        if not isinstance(ext, dict) or "mesh" not in n:
            continue
        where = f"nodes[{i}].extensions.EXT_mesh_gpu_instancing.attributes"
        attrs = _obj(ext.get("attributes", {}), where)
        cols: dict[str, np.ndarray] = {}
        for key, width in (("TRANSLATION", 3), ("ROTATION", 4), ("SCALE", 3)):
            if key in attrs:
                a = accessors[_index(attrs[key], len(accessors), f"{where}.{key}", "accessor")]
                x = _as_float(a, views, blobs)
                if x.shape[1] != width or not np.all(np.isfinite(x)):
                    raise _Fault(f"expected finite {width}-vectors", f"{where}.{key}")
                cols[key] = x
        if not cols:
            continue
        counts = {len(x) for x in cols.values()}
        if len(counts) != 1:
            raise _Fault("the instance attributes differ in count", where)
        count = counts.pop()
        if len(nodes) + count > ZERO_ACCESSOR_BUDGET:
            raise _Fault(f"{count} instances; refused", where)
        kids = list(n.get("children", []))
        name = n.get("name") or f"node{i}"
        for k in range(count):
            child: dict[str, Any] = {"name": f"{name}_instance{k}", "mesh": n["mesh"]}
            for key, field in (
                ("TRANSLATION", "translation"),
                ("ROTATION", "rotation"),
                ("SCALE", "scale"),
            ):
                if key in cols:
                    child[field] = [float(c) for c in cols[key][k]]
            kids.append(len(nodes))
            nodes.append(child)
        node = {k: v for k, v in n.items() if k != "mesh"}
        node["children"] = kids
        rest = dict(n.get("extensions") or {})
        rest.pop("EXT_mesh_gpu_instancing")
        if rest:
            node["extensions"] = rest
        else:
            node.pop("extensions", None)
        nodes[i] = node
        changed = True
    if changed:
        doc["nodes"] = nodes
    return changed


def _rewrite(path: Path, doc: dict, binary: bytes | None, views: list) -> bool:
    """Make every sparse accessor dense and every ``normalized`` integer POSITION a
    float one, in a new data: buffer, and expand GPU instances into nodes; True if
    anything changed."""
    accessors = doc.get("accessors", [])
    sparse = [i for i, a in enumerate(accessors) if "sparse" in a]
    normalized = sorted(
        i
        for i in _positions(doc)
        if accessors[i].get("normalized") and accessors[i]["componentType"] in _NORM
    )
    instanced = any(
        "EXT_mesh_gpu_instancing" in ((n.get("extensions") or {}) if isinstance(n, dict) else {})
        for n in _list(doc, "nodes")
    )
    if not (sparse or normalized or instanced):
        return False
    blobs = _buffer_bytes(path, doc, binary)
    changed = _instances(doc, views, blobs) if instanced else False
    new = bytearray()
    for i in dict.fromkeys(normalized + sparse):
        a = doc["accessors"][i]
        try:
            if i in normalized:
                x = _as_float(a, views, blobs).astype(np.float32)
                data = x.tobytes()
                extra = {
                    "componentType": 5126,
                    "min": [float(c) for c in x.min(axis=0)] if len(x) else a.get("min"),
                    "max": [float(c) for c in x.max(axis=0)] if len(x) else a.get("max"),
                }
            else:
                data, extra = _read(a, views, blobs).tobytes(), {}
        except _Fault as f:
            raise _Fault(f.what, f"accessors[{i}].{f.where}") from None
        while len(new) % 4:
            new.append(0)
        view = {"buffer": len(doc["buffers"]), "byteOffset": len(new), "byteLength": len(data)}
        new += data
        doc["bufferViews"] = list(doc.get("bufferViews", [])) + [view]
        drop = {"sparse", "byteOffset"} | ({"normalized"} if i in normalized else set())
        a = {k: v for k, v in a.items() if k not in drop}
        a.update({k: v for k, v in extra.items() if v is not None})
        a["bufferView"] = len(doc["bufferViews"]) - 1
        doc["accessors"][i] = a
    if new:
        doc["buffers"] = list(doc["buffers"]) + [
            {
                "byteLength": len(new),
                "uri": "data:application/octet-stream;base64,"
                + base64.b64encode(bytes(new)).decode(),
            }
        ]
    return changed or bool(new)


def _glb(doc: dict, binary: bytes | None) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), _CHUNK_JSON) + text
    if binary is not None:
        pad = binary + b"\0" * (-len(binary) % 4)
        chunks += struct.pack("<II", len(pad), _CHUNK_BIN) + pad
    return struct.pack("<III", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks


def prepare_gltf(path: Path, data: bytes) -> bytes:
    """Check a ``.gltf`` or ``.glb`` (``data``: its bytes); the bytes for trimesh.

    Raises
    ------
    ReadError
        ``PATH: what is wrong (field)`` for anything trimesh would assert on,
        allocate without bound for, or silently misread.
    """
    glb = path.suffix.lower() == ".glb"
    doc, binary = split_glb(path, data) if glb else (_parse_json(path, data), None)
    try:
        version = str(doc["asset"].get("version", ""))
        if not version.startswith("2"):
            raise _Fault(
                f"glTF version {_show(doc['asset'].get('version'))} is not supported, only 2.0",
                "asset.version",
            )
        _check_extensions(doc)
        buffers = _buffers(path, doc, binary)
        views = _views(doc, buffers)
        accessors = _check_accessors(doc, views, len(data))
        _check_meshes(doc, len(accessors))
        _check_nodes(doc)
        for i, im in enumerate(_list(doc, "images")):
            uri = im.get("uri") if isinstance(im, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                _external(path, uri, f"images[{i}].uri")
        changed = _rewrite(path, doc, binary, views)
    except _Fault as f:
        raise ReadError(path, f"{f.what} ({f.where})") from None
    if not changed:
        return data
    return _glb(doc, binary) if glb else json.dumps(doc).encode("utf-8")
