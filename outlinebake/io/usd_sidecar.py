"""USD outline side-cars (``NAME.outline.usda`` / ``NAME.outline.usdc``).

:func:`write_usd_sidecar` writes the closed outline shells (and baked AO) of a
scene's meshes: for a non-USD source a stand-alone stage mirroring its node
hierarchy (:func:`_author_hierarchy`), for a USD source an override layer that
composes over the source's own prim paths (:func:`_author_overrides`). The
layout, the instancing and variant rules and the limits are described in
``docs/sidecars.md`` (section "USD").
"""

from __future__ import annotations

import json
import logging
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.bakeao import AO_ATTRIBUTE
from ..core.bakeao import AO_SUFFIX as _AO_SUFFIX
from ..core.mesh import Mesh, Node, Scene, require_valid
from ..errors import WriteError
from .usd import AO_PRIMVAR as _AO_PRIMVAR
from .usd import (
    _col,
    _diagnostics,
    _local,
    _mesh_arrays,
    _pxr_reason,
    _safe_name,
    _usd_matrix,
    node_prim_paths,
)

log = logging.getLogger(__name__)

__all__ = [
    "write_usd_sidecar",
    "usd_dict_value",
    "PROTOTYPE_ROOT",
    "OUTLINE_SUFFIX",
    "AO_SUFFIX",
    "AO_PRIMVAR",
]

PROTOTYPE_ROOT = "_outline_prototypes"  #: root ``class`` prim holding shared outline geometry
OUTLINE_SUFFIX = "_outline"  #: appended to the mesh name to name its outline prim
AO_SUFFIX = _AO_SUFFIX  #: appended to the mesh name to name its baked-AO prim
AO_PRIMVAR = _AO_PRIMVAR  #: the baked AO's primvar (``primvars:ambientOcclusion``)
CUSTOM_KEY = "outlinebake"  #: key in customLayerData / customData

# properties whose opinions inside a variant make the variant part of a mesh's geometry
_GEOMETRY_PROPS = (
    "points",
    "faceVertexCounts",
    "faceVertexIndices",
    "holeIndices",
    "orientation",
    "xformOpOrder",
)


# --------------------------------------------------------------------------
# provenance -> VtDictionary values


def usd_dict_value(value: Any) -> Any:
    """A JSON-like value as something a ``VtDictionary`` holds (see docs/sidecars.md).

    Returns ``None`` for ``None`` (the caller drops it).
    """
    from pxr import Vt

    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        v = int(value)
        return v if -(1 << 63) <= v < (1 << 63) else str(v)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return utf8_text(value)
    if isinstance(value, Path):
        return utf8_text(str(value))
    if isinstance(value, Mapping):
        out = {}
        for k in sorted(value, key=str):
            v = usd_dict_value(value[k])
            if v is not None:
                out[utf8_text(str(k))] = v
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        items = [v.item() if isinstance(v, np.generic) else v for v in value]
        if not items:
            return Vt.StringArray()
        if all(isinstance(v, bool) for v in items):
            return Vt.BoolArray(items)
        if all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            if all(-(1 << 31) <= v < (1 << 31) for v in items):
                return Vt.IntArray(items)
            if all(-(1 << 63) <= v < (1 << 63) for v in items):
                return Vt.Int64Array(items)
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            return Vt.DoubleArray([float(v) for v in items])
        if all(isinstance(v, str) for v in items):
            return Vt.StringArray([utf8_text(v) for v in items])
        return json.dumps(_jsonable(items), sort_keys=True, separators=(",", ":"))
    return str(value)


def utf8_text(text: str) -> str:
    """``text`` as valid UTF-8 for USD: bytes of a non-UTF-8 file name (which Python
    keeps as lone surrogates) are written as ``\\xNN`` escapes."""
    try:
        text.encode("utf-8")
        return text
    except UnicodeEncodeError:
        return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


# --------------------------------------------------------------------------
# Sdf authoring helpers (the side-car is built spec by spec: a USD stage would
# turn the ``over`` ancestors into ``def`` and cannot author inside variants)


def _schema_attr(spec: Any, name: str, value: Any) -> None:
    """Author ``name`` on ``spec`` with the type and variability the Mesh schema declares."""
    from pxr import Sdf, Usd

    definition = Usd.SchemaRegistry().FindConcretePrimDefinition("Mesh")
    prop = definition.GetAttributeDefinition(name)
    attr = Sdf.AttributeSpec(spec, name, prop.GetTypeName(), prop.GetVariability())
    attr.default = value


def _author_transform(spec: Any, matrix: np.ndarray, reset: bool = False) -> None:
    """One ``xformOp:transform`` (column-vector ``matrix``), optionally resetting the stack."""
    from pxr import Sdf, Vt

    op = Sdf.AttributeSpec(spec, "xformOp:transform", Sdf.ValueTypeNames.Matrix4d)
    op.default = _usd_matrix(matrix)
    order = ["!resetXformStack!", "xformOp:transform"] if reset else ["xformOp:transform"]
    _schema_attr(spec, "xformOpOrder", Vt.TokenArray(order))


def _author_geometry(spec: Any, mesh: Mesh, info: Any) -> None:
    """The outline's geometry and provenance on a Mesh prim spec."""
    points, counts, indices, extent = _mesh_arrays(mesh)
    _schema_attr(spec, "points", points)
    _schema_attr(spec, "faceVertexCounts", counts)
    _schema_attr(spec, "faceVertexIndices", indices)
    _schema_attr(spec, "extent", extent)
    _schema_attr(spec, "subdivisionScheme", "none")
    _schema_attr(spec, "orientation", "rightHanded")
    _schema_attr(spec, "doubleSided", False)
    if info:
        spec.customData = {CUSTOM_KEY: info}


def _author_ao(spec: Any, mesh: Mesh, info: Any) -> None:
    """The baked AO's geometry, ``primvars:ambientOcclusion`` and provenance on a Mesh spec."""
    from pxr import Sdf, UsdGeom, Vt

    _author_geometry(spec, mesh, info)
    _schema_attr(spec, "purpose", UsdGeom.Tokens.guide)
    values = np.ascontiguousarray(np.asarray(mesh.attributes[AO_ATTRIBUTE])[:, 0], dtype=np.float32)
    attr = Sdf.AttributeSpec(spec, "primvars:" + AO_PRIMVAR, Sdf.ValueTypeNames.FloatArray)
    attr.default = Vt.FloatArray.FromNumpy(values)
    attr.SetInfo(UsdGeom.Tokens.interpolation, UsdGeom.Tokens.vertex)


def _ao_info(mesh: Mesh) -> Any:
    """The AO mesh's provenance (its ``extras["outlinebake"]``) as a VtDictionary value."""
    extras = (mesh.metadata or {}).get("extras") or {}
    data = extras.get(CUSTOM_KEY) if isinstance(extras, Mapping) else None
    return usd_dict_value(data) if data else None


def _def_prim(layer: Any, path: Any, type_name: str) -> Any:
    """A ``def`` prim spec at ``path``; missing ancestors become ``def Xform``."""
    from pxr import Sdf

    spec = layer.GetPrimAtPath(path)
    if spec:
        return spec
    parent_path = path.GetParentPath()
    if parent_path == Sdf.Path.absoluteRootPath:
        parent = layer.pseudoRoot
    else:
        parent = _def_prim(layer, parent_path, "Xform")
    return Sdf.PrimSpec(parent, path.name, Sdf.SpecifierDef, type_name)


class _Prototypes:
    """Outline geometry shared by several prims: stored once under a root ``class`` prim."""

    def __init__(self, layer: Any, taken_roots: set[str]) -> None:
        self.layer = layer
        name, n = PROTOTYPE_ROOT, 1
        while name in taken_roots:
            name, n = f"{PROTOTYPE_ROOT}_{n}", n + 1
        self.root_name = name
        self.paths: dict[tuple[str, int], Any] = {}
        self.names: set[str] = set()

    def path(self, index: int, mesh: Mesh, info: Any, kind: str = "outline") -> Any:
        from pxr import Sdf

        if (kind, index) in self.paths:
            return self.paths[(kind, index)]
        root = self.layer.GetPrimAtPath("/" + self.root_name)
        if not root:
            root = Sdf.PrimSpec(self.layer.pseudoRoot, self.root_name, Sdf.SpecifierClass)
        # an AO mesh is already named <source>_ao
        base = _safe_name(mesh.name or "mesh") + (OUTLINE_SUFFIX if kind == "outline" else "")
        name, n = base, 1
        while name in self.names:
            name, n = f"{base}_{n}", n + 1
        self.names.add(name)
        spec = Sdf.PrimSpec(root, name, Sdf.SpecifierDef, "Mesh")
        (_author_geometry if kind == "outline" else _author_ao)(spec, mesh, info)
        self.paths[(kind, index)] = spec.path
        return spec.path


def _author_outline(
    spec: Any,
    index: int,
    mesh: Mesh,
    info: Any,
    shared: bool,
    prototypes: _Prototypes,
    kind: str = "outline",
) -> None:
    """Geometry in place, or an instanceable reference to the stored prototype.

    ``kind`` is ``"outline"`` (an outline shell) or ``"ao"`` (a baked-AO mesh).
    """
    from pxr import Sdf

    if shared:
        spec.instanceable = True
        spec.referenceList.Prepend(Sdf.Reference(primPath=prototypes.path(index, mesh, info, kind)))
    elif kind == "outline":
        _author_geometry(spec, mesh, info)
    else:
        _author_ao(spec, mesh, info)


# --------------------------------------------------------------------------
# the writer


def write_usd_sidecar(
    path: Path,
    scene: Scene,
    outlines: Sequence[Mesh | None],
    *,
    provenance: dict,
    mesh_provenance: Sequence[dict | None],
    source_layer: str | None = None,
    ao: Sequence[Mesh | None] | None = None,
) -> None:
    """Write the outline side-car of ``scene`` at exactly ``path`` (see docs/sidecars.md).

    Parameters
    ----------
    path : Path
        Target file; ``.usda`` is text, ``.usdc`` (or ``.usd``) crate. May be
        a temporary name: nothing in the file is derived from it.
    scene : Scene
        The source scene as :func:`~outlinebake.io.read_scene` read it.
    outlines : sequence of Mesh or None
        ``outlines[i]`` is the closed outline of ``scene.meshes[i]`` in the same
        local space; ``None`` writes nothing for that mesh.
    provenance : dict
        JSON-like facts (tool version, options, source name and hash) for
        ``customLayerData["outlinebake"]``.
    mesh_provenance : sequence of dict or None
        Per mesh, for the outline prim's ``customData["outlinebake"]``.
    source_layer : str, optional
        For a USD source: the source file (as the caller names it; it is
        opened to place the overrides). ``None`` for any other format.
    ao : sequence of Mesh or None, optional
        Per mesh, its baked AO (``--concave bake``): the welded source
        geometry with the accessibility as grey ``COLOR_0``
        (:meth:`~outlinebake.core.bakeao.BakedAO.mesh`), written as
        ``<mesh name>_ao`` beside the outline; ``None`` writes none. An AO
        mesh is only written for a mesh that also has an outline.

    Raises
    ------
    ValueError
        When ``outlines`` or ``mesh_provenance`` do not hold one entry per mesh.
    InputError
        When an outline has non-finite points or out-of-range faces.
    WriteError
        When the suffix is not a USD layer suffix, the scene's up axis is not
        Y or Z, the USD source cannot be opened, or the file cannot be written.
    """
    from pxr import Tf

    path = Path(path)
    ao, suffix, up = _checked_inputs(path, scene, outlines, mesh_provenance, ao)
    with _diagnostics():
        try:
            layer = _sidecar_layer(
                path, scene, outlines, provenance, mesh_provenance, source_layer, ao
            )
            _export(layer, path, scene, suffix, up)
        except Tf.ErrorException as exc:
            raise WriteError(
                path, f"USD could not write the side-car: {_pxr_reason(exc)}"
            ) from None
        except ValueError as exc:
            raise WriteError(path, f"USD could not write the side-car: {exc}") from None


def _checked_inputs(
    path: Path,
    scene: Scene,
    outlines: Sequence[Mesh | None],
    mesh_provenance: Sequence[dict | None],
    ao: Sequence[Mesh | None] | None,
) -> tuple[list[Mesh | None], str, str]:
    """Validate :func:`write_usd_sidecar`'s inputs: the AO list (one per mesh), the
    lower-case suffix and the up axis."""
    n = len(scene.meshes)
    if len(outlines) != n or len(mesh_provenance) != n:
        raise ValueError(
            f"write_usd_sidecar: {len(outlines)} outlines and "
            f"{len(mesh_provenance)} mesh provenance entries for {n} meshes"
        )
    ao = list(ao) if ao is not None else [None] * n
    if len(ao) != n:
        raise ValueError(f"write_usd_sidecar: {len(ao)} AO meshes for {n} meshes")
    suffix = path.suffix.lower()
    if suffix not in (".usda", ".usdc", ".usd"):
        raise WriteError(path, f"a USD side-car is .usda or .usdc, not {suffix or '(none)'}")
    up = str(scene.up_axis).upper()
    if up not in ("Y", "Z"):
        raise WriteError(path, f"USD supports upAxis Y or Z, the scene has {scene.up_axis!r}")
    for outline in outlines:
        if outline is not None:
            require_valid(outline, what="outline")
    for a in ao:
        if a is not None:
            require_valid(a, what="AO mesh")
            col = a.attributes.get(AO_ATTRIBUTE)
            if col is None or len(col) != a.n_vertices:
                raise ValueError(f"write_usd_sidecar: AO mesh {a.name!r} has no {AO_ATTRIBUTE}")
    return ao, suffix, up


def _sidecar_layer(
    path: Path,
    scene: Scene,
    outlines: Sequence[Mesh | None],
    provenance: dict,
    mesh_provenance: Sequence[dict | None],
    source_layer: str | None,
    ao: Sequence[Mesh | None],
) -> Any:
    """The side-car as an anonymous layer: the prims, the provenance, the default prim."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    infos = [usd_dict_value(p) if p else None for p in mesh_provenance]
    if source_layer is None:
        default, skipped = _author_hierarchy(layer, scene, outlines, infos, path, ao)
    else:
        source = _open_source(scene, source_layer, path)
        default, skipped = _author_overrides(layer, scene, source, outlines, infos, path, ao)
    data = usd_dict_value(dict(provenance or {})) or {}
    if skipped:
        data["skipped"] = usd_dict_value(sorted(set(skipped)))
    layer.customLayerData = {CUSTOM_KEY: data}
    layer.documentation = _documentation(source_layer)
    if default:
        layer.defaultPrim = default
    return layer


def _export(layer: Any, path: Path, scene: Scene, suffix: str, up: str) -> None:
    """Stage metrics (up axis, metres per unit) on ``layer``, then write it at ``path``."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, float(scene.meters_per_unit))
    args = {"format": "usdc"} if suffix == ".usd" else {}
    if not layer.Export(str(path), args=args):
        raise WriteError(path, "USD could not write the layer")


def _documentation(source_layer: str | None) -> str:
    if source_layer is None:
        return "OdSSAO outline side-car written by outlinebake."
    name = utf8_text(Path(str(source_layer)).name)
    return (
        f"OdSSAO outline side-car written by outlinebake: overrides for {name}. "
        f"Compose it over the source, e.g. a root layer with "
        f"subLayers = [@<this file>@, @{name}@]."
    )


def _outline_name(base: str, taken: set[str]) -> str:
    name, n = base, 1
    while name in taken:
        name, n = f"{base}_{n}", n + 1
    taken.add(name)
    return name


# -- non-USD sources -------------------------------------------------------


def _author_hierarchy(
    layer: Any,
    scene: Scene,
    outlines: Sequence[Mesh | None],
    infos: Sequence[Any],
    where: Path,
    ao: Sequence[Mesh | None] | None = None,
) -> tuple[str | None, list[str]]:
    """The source's node hierarchy as Xforms, an outline Mesh (and AO Mesh) under each
    mesh node."""
    from pxr import Sdf

    prim_paths = node_prim_paths(scene.nodes, where=where)
    by_path: dict[str, Node] = {}
    for node in scene.nodes:
        by_path.setdefault(node.path, node)
    taken: set[str] = set()  # every prim path the hierarchy uses
    for safe in prim_paths:
        parts = safe.strip("/").split("/")
        taken.update("/" + "/".join(parts[:i]) for i in range(1, len(parts) + 1))
    children: dict[str, set[str]] = {}
    for p in taken:
        parent, _, name = p.rpartition("/")
        children.setdefault(parent or "/", set()).add(name)
    roots = children.get("/", set())
    drawn = Counter(
        node.mesh
        for node in scene.nodes
        if node.mesh is not None and outlines[node.mesh] is not None
    )
    prototypes = _Prototypes(layer, roots)

    default: str | None = None
    for node, safe in zip(scene.nodes, prim_paths):
        spec = _def_prim(layer, Sdf.Path(safe), "Xform")
        spec.typeName = "Xform"
        default = default or safe.strip("/").split("/")[0]
        local = _local(node, by_path)
        if not np.array_equal(local, np.eye(4)):
            _author_transform(spec, local)
        if node.mesh is None or outlines[node.mesh] is None:
            continue
        mesh = scene.meshes[node.mesh]
        name = _outline_name(
            _safe_name(mesh.name or "mesh") + OUTLINE_SUFFIX, children.setdefault(safe, set())
        )
        child = Sdf.PrimSpec(spec, name, Sdf.SpecifierDef, "Mesh")
        _author_outline(
            child,
            node.mesh,
            outlines[node.mesh],
            infos[node.mesh],
            drawn[node.mesh] > 1,
            prototypes,
        )
        if ao is not None and ao[node.mesh] is not None:
            ao_name = _outline_name(_safe_name(mesh.name or "mesh") + AO_SUFFIX, children[safe])
            ao_spec = Sdf.PrimSpec(spec, ao_name, Sdf.SpecifierDef, "Mesh")
            _author_outline(
                ao_spec,
                node.mesh,
                ao[node.mesh],
                _ao_info(ao[node.mesh]),
                drawn[node.mesh] > 1,
                prototypes,
                kind="ao",
            )
    return default, []


# -- USD sources -----------------------------------------------------------


@dataclass
class _Placement:
    """One outline prim of an override side-car."""

    target: str  # the source mesh prim the outline sits beside
    parent: Any  # Sdf.Path of its parent in the side-car (variant selections in)
    name: str
    transform: np.ndarray  # local transform (column vectors)
    reset: bool  # the source mesh resets the transform stack
    mesh: int
    copied: dict[str, Any]  # purpose / visibility values to copy
    ao_name: str | None = None  # the baked-AO sibling's name, when there is one


def _open_source(scene: Scene, source_layer: str, where: Path) -> Any:
    from pxr import Tf, Usd

    candidates = [Path(scene.source)] if scene.source else []
    candidates += [Path(source_layer), where.parent / source_layer]
    for cand in candidates:
        if cand.is_file():
            try:
                stage = Usd.Stage.Open(str(cand), Usd.Stage.LoadAll)
            except Tf.ErrorException as exc:
                raise WriteError(
                    where, f"cannot open the USD source {cand}: {_pxr_reason(exc)}"
                ) from None
            if stage is not None:
                return stage
    raise WriteError(
        where, f"cannot open the USD source {source_layer!r} to place the outline overrides"
    )


def _reachable(prim: Any) -> bool:
    """True for an ordinary (non-proxy, non-prototype) Mesh prim an ``over`` can reach."""
    from pxr import UsdGeom

    return (
        bool(prim)
        and prim.IsA(UsdGeom.Mesh)
        and not prim.IsInstanceProxy()
        and not prim.IsInPrototype()
        and not prim.IsPrototype()
    )


def _point_instancer_root(prim: Any) -> bool:
    """True when a ``PointInstancer`` above ``prim`` targets ``prim`` itself as a prototype."""
    from pxr import UsdGeom

    anc = prim.GetParent()
    while anc and not anc.IsPseudoRoot():
        if anc.IsA(UsdGeom.PointInstancer):
            if prim.GetPath() in UsdGeom.PointInstancer(anc).GetPrototypesRel().GetTargets():
                return True
        anc = anc.GetParent()
    return False


def _instance_origin(stage: Any, node_path: str) -> Any:
    """The ordinary Mesh prim a native instance's proxy ``node_path`` is composed from.

    An instance whose prototype comes from a prim of the stage's own layer
    stack (an internal reference, an inherited or specialized class, e.g.
    ``references = </Protos/Tree>`` or a ``class`` prim) composes an outline
    authored beside that prim's mesh, since the side-car joins that layer
    stack. Returns ``None`` when the prototype comes from another file (an
    override cannot reach it) or no such prim exists.
    """
    from pxr import Pcp, Sdf

    if not Sdf.Path.IsValidPathString(node_path):
        return None
    prim = stage.GetPrimAtPath(node_path)
    if not prim or not prim.IsInstanceProxy():
        return None
    inst = prim.GetParent()
    while inst and not inst.IsPseudoRoot() and not inst.IsInstance():
        inst = inst.GetParent()
    if not inst or inst.IsPseudoRoot():
        return None
    rel = prim.GetPath().MakeRelativePath(inst.GetPath())
    index = inst.ComputeExpandedPrimIndex()  # keep it alive: nodes point into it
    root_stack = index.rootNode.layerStack.identifier
    arcs = (Pcp.ArcTypeReference, Pcp.ArcTypeInherit, Pcp.ArcTypeSpecialize)
    found = []

    def visit(node: Any) -> None:
        if (
            node.arcType in arcs
            and not node.isInert
            and node.layerStack.identifier == root_stack
            and not node.path.ContainsPrimVariantSelection()
        ):
            found.append(node.path)
        for child in node.children:
            visit(child)

    visit(index.rootNode)
    del index
    for origin in found:  # strongest first
        cand = stage.GetPrimAtPath(origin.AppendPath(rel))
        if _reachable(cand):
            return cand
    return None


def _defines_geometry(node: Any) -> bool:
    """True when ``node`` or a node below it defines the prim or authors its geometry."""
    from pxr import Sdf

    if node.hasSpecs and not node.isInert:
        for layer in node.layerStack.layers:
            spec = layer.GetPrimAtPath(node.path)
            if not spec:
                continue
            if spec.specifier in (Sdf.SpecifierDef, Sdf.SpecifierClass):
                return True
            names = set(spec.attributes.keys())
            if any(p in names for p in _GEOMETRY_PROPS) or any(
                p.startswith("xformOp:") for p in names
            ):
                return True
    return any(_defines_geometry(c) for c in node.children)


def _variant_parent(prim: Any) -> Any:
    """The parent path of ``prim`` with the variant selections its geometry depends on.

    Walks the mesh prim's expanded prim index: every variant node whose
    subtree defines the mesh or authors its geometry contributes the
    selections on its path, mapped to the stage namespace, that sit on the
    parent or above it.
    """
    from pxr import Sdf

    parent = prim.GetPath().GetParentPath()
    found: dict[tuple[str, str], tuple[int, str]] = {}  # (site, set) -> (first seen, selection)
    seq = [0]

    def visit(node: Any) -> None:
        npath = node.path
        if npath.ContainsPrimVariantSelection() and _defines_geometry(node):
            for prefix in npath.GetPrefixes():
                if not prefix.IsPrimVariantSelectionPath():
                    continue
                vset, sel = prefix.GetVariantSelection()
                site = node.mapToRoot.MapSourceToTarget(
                    prefix.GetParentPath().StripAllVariantSelections()
                )
                if site.isEmpty or not parent.HasPrefix(site) or not vset:
                    continue
                key = (str(site), vset)
                if key not in found:
                    seq[0] += 1
                    found[key] = (seq[0], sel)
        for child in node.children:
            visit(child)

    index = prim.ComputeExpandedPrimIndex()  # keep it alive: nodes point into it
    visit(index.rootNode)
    del index
    by_site: dict[str, list[tuple[int, str, str]]] = {}
    for (site, vset), (order, sel) in found.items():
        by_site.setdefault(site, []).append((order, vset, sel))
    out = Sdf.Path.absoluteRootPath
    for name in [str(p.name) for p in parent.GetPrefixes()]:
        out = out.AppendChild(name)
        for _order, vset, sel in sorted(by_site.get(str(out.StripAllVariantSelections()), [])):
            out = out.AppendVariantSelection(vset, sel)
    return out


def _copied_opinions(prim: Any) -> dict[str, Any]:
    """Authored ``purpose`` / ``visibility`` of the source mesh at the default time."""
    from pxr import Usd

    out = {}
    for name in ("purpose", "visibility"):
        attr = prim.GetAttribute(name)
        if attr and attr.HasAuthoredValue():
            value = attr.Get(Usd.TimeCode.Default())
            if value is not None:
                out[name] = value
    return out


def _author_overrides(
    layer: Any,
    scene: Scene,
    stage: Any,
    outlines: Sequence[Mesh | None],
    infos: Sequence[Any],
    where: Path,
    ao: Sequence[Mesh | None] | None = None,
) -> tuple[str | None, list[str]]:
    """Over prims along each source mesh's path (``stage``: the source), outlines beside."""
    placements, skipped = _place_overrides(scene, stage, outlines, ao)
    if skipped:
        log.warning(
            "%s: no outline override for %d instanced node(s): no ordinary prim of "
            "the source's layer stack composes them (an instance of another file's "
            "prim, or a mesh that is itself a point-instancer prototype); skipped: "
            "%s",
            where,
            len(skipped),
            ", ".join(sorted(skipped)[:5]) + (" ..." if len(skipped) > 5 else ""),
        )
    drawn = Counter(p.mesh for p in placements)
    roots = {p.GetName() for p in stage.GetPseudoRoot().GetAllChildren()}
    prototypes = _Prototypes(layer, roots)
    for pl in sorted(placements, key=lambda p: (str(p.parent), p.name)):
        _author_placement(layer, pl, outlines, infos, ao, drawn[pl.mesh] > 1, prototypes)
    return _override_default_prim(layer, stage, prototypes), skipped


class _Placer:
    """Where each outline of an override side-car goes: one :class:`_Placement` per source
    mesh prim, its sibling names free among the composed parent's children."""

    def __init__(self, ao: Sequence[Mesh | None] | None) -> None:
        from pxr import UsdGeom

        self.ao = ao
        self.cache = UsdGeom.XformCache()
        self.placements: list[_Placement] = []
        self.names: dict[str, set[str]] = {}  # source parent path -> names taken
        self.placed: set[str] = set()  # source mesh prims that have their outline

    def world(self, prim: Any) -> np.ndarray:
        return _col(self.cache.GetLocalToWorldTransform(prim))

    def place(self, prim: Any, world: np.ndarray, mesh: int) -> None:
        from pxr import UsdGeom

        if str(prim.GetPath()) in self.placed:
            return
        self.placed.add(str(prim.GetPath()))
        parent = prim.GetParent()
        reset = bool(UsdGeom.Xformable(prim).GetResetXformStack())
        if reset or parent.IsPseudoRoot():
            local = world
        else:
            try:
                local = np.linalg.solve(self.world(parent), world)
            except np.linalg.LinAlgError:
                local, reset = world, True  # a singular parent: place in world space
        key = str(parent.GetPath())
        if key not in self.names:
            self.names[key] = set(parent.GetAllChildrenNames())
        name = _outline_name(_safe_name(prim.GetName()) + OUTLINE_SUFFIX, self.names[key])
        ao_name = (
            _outline_name(_safe_name(prim.GetName()) + AO_SUFFIX, self.names[key])
            if self.ao is not None and self.ao[mesh] is not None
            else None
        )
        self.placements.append(
            _Placement(
                str(prim.GetPath()),
                _variant_parent(prim),
                name,
                local,
                reset,
                mesh,
                _copied_opinions(prim),
                ao_name,
            )
        )


def _place_overrides(
    scene: Scene, stage: Any, outlines: Sequence[Mesh | None], ao: Sequence[Mesh | None] | None
) -> tuple[list[_Placement], list[str]]:
    """The placements of every drawn outline, and the node paths none of the rules reach:
    the node's own mesh prim, else its prototype's, else the prim its instance is composed
    from (see docs/sidecars.md)."""
    from pxr import Sdf

    placer = _Placer(ao)
    skipped: list[str] = []
    via_prototype: set[str] = set()
    for node in sorted(scene.nodes, key=lambda nd: nd.path):
        if node.mesh is None or outlines[node.mesh] is None:
            continue
        prim = stage.GetPrimAtPath(node.path) if Sdf.Path.IsValidPathString(node.path) else None
        if _reachable(prim):
            placer.place(prim, np.asarray(node.transform), node.mesh)
            continue
        proto_path = str(scene.meshes[node.mesh].metadata.get("prim_path") or "")
        if proto_path in via_prototype:
            continue
        proto = stage.GetPrimAtPath(proto_path) if Sdf.Path.IsValidPathString(proto_path) else None
        if _reachable(proto) and not _point_instancer_root(proto):
            via_prototype.add(proto_path)
            placer.place(proto, placer.world(proto), node.mesh)
            continue
        origin = _instance_origin(stage, node.path)
        if origin is not None:
            if str(origin.GetPath()) not in via_prototype:
                via_prototype.add(str(origin.GetPath()))
                placer.place(origin, placer.world(origin), node.mesh)
            continue
        skipped.append(node.path)
    return placer.placements, skipped


def _author_placement(
    layer: Any,
    pl: _Placement,
    outlines: Sequence[Mesh | None],
    infos: Sequence[Any],
    ao: Sequence[Mesh | None] | None,
    shared: bool,
    prototypes: _Prototypes,
) -> None:
    """The outline Mesh of one placement (and its baked-AO sibling, when it has one)."""
    from pxr import Sdf

    spec = Sdf.CreatePrimInLayer(layer, pl.parent.AppendChild(pl.name))
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = "Mesh"
    if pl.reset or not np.array_equal(pl.transform, np.eye(4)):
        _author_transform(spec, pl.transform, pl.reset)
    for name, value in sorted(pl.copied.items()):
        _schema_attr(spec, name, value)
    _author_outline(spec, pl.mesh, outlines[pl.mesh], infos[pl.mesh], shared, prototypes)
    if pl.ao_name is not None and ao is not None:
        ao_spec = Sdf.CreatePrimInLayer(layer, pl.parent.AppendChild(pl.ao_name))
        ao_spec.specifier = Sdf.SpecifierDef
        ao_spec.typeName = "Mesh"
        if pl.reset or not np.array_equal(pl.transform, np.eye(4)):
            _author_transform(ao_spec, pl.transform, pl.reset)
        if "visibility" in pl.copied:  # purpose stays "guide" (see docs/sidecars.md)
            _schema_attr(ao_spec, "visibility", pl.copied["visibility"])
        _author_outline(
            ao_spec, pl.mesh, ao[pl.mesh], _ao_info(ao[pl.mesh]), shared, prototypes, kind="ao"
        )


def _override_default_prim(layer: Any, stage: Any, prototypes: _Prototypes) -> str | None:
    """The source's default prim (an empty ``over`` when no outline sits under it), else the
    side-car's first root prim that is not the prototypes' ``class``."""
    from pxr import Sdf

    default_prim = stage.GetDefaultPrim()
    if default_prim:
        default = default_prim.GetName()
        if not layer.GetPrimAtPath("/" + default):
            Sdf.CreatePrimInLayer(layer, Sdf.Path("/" + default))  # an empty over
        return default
    tops = [p.name for p in layer.rootPrims if p.name != prototypes.root_name]
    return tops[0] if tops else None
