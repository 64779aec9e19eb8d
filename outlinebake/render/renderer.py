"""The OdSSAO passes, as a small pass graph: nothing runs unless an output needs it.

Passes (in order; each needs the ones before it that its outputs name):

``gbuffer``      view-space position and normal of the source meshes, and depth
``count``        outline faces counted per pixel against the scene depth (zfail or
                 zpass), one two-sided draw of the merged outlines; first, where the
                 outlines carry a mesh's baked self-occlusion (``<mesh>_ao``, see
                 :mod:`outlinebake.core.bakeao`), that surface drawn over the depth
                 adds 2 where its own accessibility is below ``self-ao-below``
``classify``     which tiles hold a masked pixel (``strategy="compute"``: a flag per
                 quarter of a tile; when the masked blur follows, which quarters of
                 each tile each of its passes needs, from the flags around it; then
                 one work group compacts
                 them, in tile order, into the tile list and the blur's two lists
                 (below), with their indirect dispatch sizes; ``"depth"``: the mask
                 written into a depth buffer)
``masked_ao``    Alchemy AO on the masked pixels only (work skipped structurally);
                 one clear first sets its target and the masked blur's two to 1
``full_ao``      the same kernel over every pixel: the baseline
``blur_masked``  separable bilateral blur of masked AO, each pass on its own list
                 of half tiles: those that cover the quarter tiles within the blur
                 radius of a masked quarter in x (the horizontal pass), in y of those
                 (the vertical one); bit for bit the full-image blur of masked AO,
                 which is exactly 1 elsewhere
``blur_full``    the same blur of full AO over every pixel: the baseline
``standalone``   the mask itself as AO (paper, Section 5), blurred
``phong``        Lambert/Blinn-Phong shading without AO
``compose``      the same shading with the blurred masked AO applied

Every pass is timed with ``ctx.finish()`` and a wall clock (GL timer queries
mean nothing on llvmpipe); on a real GPU a timer query is recorded as well.
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from ..core.bakeao import AO_ATTRIBUTE, split_baked_ao
from ..core.mesh import (
    Scene,
    connected_components,
    edge_topology,
    face_normals,
    signed_volumes,
    weld,
)
from ..core.options import option
from ..core.topology import edges_closed
from ..errors import InputError
from .camera import Camera, box_corners, scene_bounds
from .context import create_context, is_software, renderer_name

#: What each pass needs before it.
PASS_NEEDS: dict[str, tuple[str, ...]] = {
    "gbuffer": (),
    "count": ("gbuffer",),
    "classify": ("count",),
    "masked_ao": ("classify",),
    "full_ao": ("gbuffer",),
    "blur_masked": ("masked_ao",),
    "blur_full": ("full_ao",),
    "standalone": ("count",),
    "phong": ("gbuffer",),
    "compose": ("blur_masked",),
}
PASS_ORDER = tuple(PASS_NEEDS)

#: Outputs a caller can ask for, the pass that makes each, and what it is.
OUTPUTS: dict[str, tuple[str, str]] = {
    "position": ("gbuffer", "view-space position (H, W, 3) float32"),
    "normal": ("gbuffer", "view-space unit normal (H, W, 3) float32"),
    "visible": ("gbuffer", "pixels that show a surface (H, W) bool"),
    "phong": ("phong", "shaded image without AO (H, W, 3) uint8"),
    "count": ("count", "outline count per pixel (H, W) float32"),
    "mask": ("count", "the corner mask: visible and count >= 2 (H, W) bool"),
    "self_count": ("count", "what baked self-occlusion added to the count (H, W) float32"),
    "tiles": ("classify", "tiles that hold a masked pixel (TH, TW) bool"),
    "masked_ao_raw": ("masked_ao", "AO on masked pixels, 1 elsewhere, before the blur"),
    "masked_ao": ("blur_masked", "masked AO after the bilateral blur (H, W) float32"),
    "full_ao_raw": ("full_ao", "AO on every pixel, before the blur (H, W) float32"),
    "full_ao": ("blur_full", "full AO after the bilateral blur (H, W) float32"),
    "standalone": ("standalone", "stand-alone AO: the mask, blurred (H, W) float32"),
    "composed": ("compose", "shaded image with the masked AO (H, W, 3) uint8"),
}

GL_DEPTH_CLAMP = 0x864F
MASK_THRESHOLD = 1.5  # counts are whole numbers in a float target: >= 2
#: Invocations of the one work group that compacts the tile lists: on a GPU many,
#: each with a short run of tiles; on a CPU rasteriser (one thread runs a work
#: group, a SIMD row at a time) one row, so the scan's barriers cost nothing
#: (classification 2.2 -> 1.8 ms at 1080x720 on llvmpipe)
COMPACT_GPU, COMPACT_CPU = 1024, 8


@dataclass(frozen=True)
class RenderOptions:
    """Options of the verification renderer (`outlinebake preview` / `verify`)."""

    width: int = option(1080, "Image width of each view.", "pixels")
    height: int = option(720, "Image height of each view.", "pixels")
    counting: str = option(
        "zfail",
        "How outline faces are counted: zfail counts the faces behind the surface "
        "(right with the camera inside an outline); zpass the faces in front (the paper's).",
        choices=("zfail", "zpass"),
    )
    strategy: str = option(
        "compute",
        "How masked AO skips unmasked work: compute dispatches one work group per "
        "masked tile from a compacted tile list (indirect dispatch); depth writes the mask into "
        "a depth buffer and lets the early depth test reject unmasked pixels.",
        choices=("compute", "depth"),
    )
    tile: int = option(
        8, "Tile edge for classification and the AO work groups.", "pixels", choices=(4, 8, 16)
    )
    radius: float | None = option(
        None,
        "AO radius in scene units (also the outline extent when outlines are baked in "
        "memory); unset, radius-rel of the scene's bounding-box diagonal.",
        "scene units",
    )
    radius_rel: float = option(0.02, "AO radius when radius is unset.", "bbox diagonal")
    samples: int = option(4, "AO samples per pixel (the paper uses 4).", "count")
    intensity: float = option(
        1.0, "Alchemy sigma, as a multiple of the radius (so scale does not change the look)."
    )
    beta: float = option(1e-4, "Alchemy depth bias beta.", "of depth")
    contrast: float = option(1.0, "Alchemy exponent k.")
    turns: float = option(1.75, "Turns of the sample spiral around each pixel.", "turns")
    merge_outlines: bool = option(
        True,
        "Draw every outline of the (static) scene from one buffer in world space, one "
        "draw call, instead of one draw per node (the same counts).",
    )
    skip_isolated: bool = option(
        True,
        "Leave out the outline of a placed mesh when it is one outward part whose box "
        "meets no other placed mesh's box: it can raise no pixel to count >= 2; its own "
        "surface counts 1 from the G-buffer instead (the same counts).",
    )
    box_outlines: bool = option(
        True,
        "Draw an outline that is an axis-aligned box however finely it is "
        "tessellated (one closed outward part, every vertex on its bounding box's faces, "
        "the box's volume) as the box's 12 triangles: the same solid, so the same counts.",
    )
    self_ao: bool = option(
        True,
        "Use the baked self-occlusion the outlines carry (a side-car's <mesh>_ao "
        "meshes): a surface whose own ray-traced accessibility is below self-ao-below "
        "counts 2 before the outlines are drawn, so it is masked.",
    )
    self_ao_below: float = option(
        0.9, "Baked accessibility below which a surface is masked as self-occluded.", "AO"
    )
    blur_radius: int = option(4, "Half-width of the bilateral blur; 0 turns it off.", "pixels")
    masked_blur: bool = option(
        True,
        "Blur masked AO only on the masked tiles and those within the blur radius of "
        "one (tile lists, indirect dispatch; compute strategy); elsewhere it is exactly 1. "
        "Off: over the whole image (the same bits).",
    )
    standalone_strength: float = option(
        0.5, "How dark a masked pixel is in stand-alone mode before the blur.", "fraction"
    )

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 8192 and 16 <= self.height <= 8192):
            raise InputError(
                f"image size {self.width}x{self.height}: each side must be in 16..8192 pixels"
            )
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"radius must be a positive distance; got {self.radius!r}")
        if not (math.isfinite(self.radius_rel) and self.radius_rel > 0):
            raise InputError(f"radius-rel must be positive; got {self.radius_rel!r}")
        if not 1 <= self.samples <= 64:
            raise InputError(f"samples must be in 1..64; got {self.samples}")
        if not (math.isfinite(self.self_ao_below) and 0.0 <= self.self_ao_below <= 1.0):
            raise InputError(f"self-ao-below must be in [0, 1]; got {self.self_ao_below!r}")
        if self.blur_radius < 0 or self.blur_radius > 32:
            raise InputError(f"blur-radius must be in 0..32; got {self.blur_radius}")


@dataclass
class PassTime:
    """One pass that ran: wall time with ``ctx.finish()`` around it, and a GPU timer
    query where the renderer is a real GPU (None on llvmpipe)."""

    name: str
    seconds: float
    gpu_seconds: float | None = None

    def to_dict(self) -> dict:
        d = {"pass": self.name, "ms": round(self.seconds * 1e3, 4)}
        if self.gpu_seconds is not None:
            d["gpu_ms"] = round(self.gpu_seconds * 1e3, 4)
        return d


@dataclass
class Frame:
    """What one view produced: the images asked for and the passes that ran."""

    camera: Camera
    width: int
    height: int
    renderer: str
    images: dict[str, np.ndarray] = field(default_factory=dict)
    passes: list[PassTime] = field(default_factory=list)
    masked_tiles: int | None = None
    blur_halves: int | None = None  #: half tiles the masked blur's vertical pass ran on
    total_tiles: int = 0

    def pass_seconds(self, name: str) -> float:
        return sum(p.seconds for p in self.passes if p.name == name)

    @property
    def ran(self) -> list[str]:
        return [p.name for p in self.passes]


def needed_passes(outputs) -> list[str]:
    """The passes the outputs need, in running order."""
    need: set[str] = set()

    def add(p: str) -> None:
        if p not in need:
            need.add(p)
            for q in PASS_NEEDS[p]:
                add(q)

    for out in outputs:
        if out not in OUTPUTS:
            raise InputError(f"unknown output {out!r}; known: {', '.join(OUTPUTS)}")
        add(OUTPUTS[out][0])
    return [p for p in PASS_ORDER if p in need]


def _shader(name: str, tile: int = 8, **defines: int) -> str:
    src = resources.files(__package__).joinpath("shaders", name).read_text("utf-8")
    lines = []
    for line in src.splitlines():
        if line.startswith("#include"):
            lines.append(_shader(line.split('"')[1], tile, **defines))
        else:
            lines.append(line)
        if line.startswith("#version"):
            lines.append(f"#define TILE {tile}")
            lines += [f"#define {k} {v}" for k, v in defines.items()]
    return "\n".join(lines) + "\n"


@dataclass
class _Draw:
    vao: object
    centre: np.ndarray
    transform: np.ndarray
    mirrored: bool
    inverted: int = 0  #: inward closed parts (in world space): each holds infinity
    closed: bool = False
    base: float = 0.0  #: count the G-buffer writes on this surface (its outline skipped)


def _set_uniforms(prog, values: dict) -> None:
    """Set the uniforms a program uses (the compiler drops those it does not)."""
    for k, v in values.items():
        if k in prog:
            prog[k].value = v


def _closed(mesh) -> bool:
    """Every (welded) edge shared by exactly two faces: back faces are never seen."""
    w = weld(mesh.vertices, mesh.faces)
    return edges_closed(edge_topology(w.faces, len(w.vertices)), wound=False)


def _world_box(mesh, transform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = box_corners(mesh.vertices.min(axis=0), mesh.vertices.max(axis=0))
    c = c @ transform[:3, :3].T + transform[:3, 3]
    return c.min(axis=0), c.max(axis=0)


def box_outline(mesh):
    """The 12-triangle box ``mesh`` is, or None: one closed outward part whose every
    vertex lies on a face of its bounding box and whose volume is the box's. Such a
    surface bounds a region inside the box (its vertices are) of the box's volume,
    so it bounds the box: the same solid, hence the same counts, in 12 triangles.
    A box of 12 triangles already, or a flat or degenerate one, gives None."""
    from .scenes import box_mesh

    if mesh.n_faces <= 12:
        return None
    v = mesh.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    size = hi - lo
    if not (size > 0).all():
        return None
    tol = 1e-7 * float(size.max())
    if not (np.minimum(np.abs(v - lo), np.abs(v - hi)) <= tol).any(axis=1).all():
        return None
    k, labels = connected_components(mesh.faces, mesh.n_vertices)
    if k != 1:
        return None
    if not edges_closed(edge_topology(mesh.faces, mesh.n_vertices), wound=False):
        return None
    vol = float(signed_volumes(v - (lo + hi) / 2, mesh.faces, labels, 1)[0])
    box = float(np.prod(size))
    if abs(vol - box) > 1e-6 * box:
        return None
    return box_mesh(mesh.name, lo, hi)


def isolated_outlines(scene: Scene, outlines: Scene) -> tuple[list[int], set[int]]:
    """Outline nodes that counting can leave out, and the scene nodes they belong to.

    The mask is ``count >= 2``, the count at a surface point the number of outline
    volumes holding it. An outline of one outward part whose (world) box meets the
    box of no other placed mesh holds no surface point but its own mesh's: elsewhere
    it adds nothing; on its own surface it adds exactly 1, which the G-buffer writes
    instead. So the counts stay the same. An outline node belongs to the scene node
    with its path and transform (what bake writes); one without such a node, or
    with several parts (slabs, which overlap each other at creases), is kept.
    """
    boxes = [
        (
            _world_box(scene.meshes[n.mesh], n.transform)
            if n.mesh is not None and scene.meshes[n.mesh].n_faces
            else None
        )
        for n in scene.nodes
    ]
    by_path: dict[str, list[int]] = {}
    for k, n in enumerate(scene.nodes):
        by_path.setdefault(n.path, []).append(k)
    parts: dict[int, tuple[int, bool]] = {}
    skipped, based = [], set()
    for i, node in enumerate(outlines.nodes):
        if node.mesh is None or not outlines.meshes[node.mesh].n_faces:
            continue
        own = [
            k
            for k in by_path.get(node.path, ())
            if boxes[k] is not None and np.allclose(scene.nodes[k].transform, node.transform)
        ]
        if len(own) != 1:
            continue
        m = outlines.meshes[node.mesh]
        if node.mesh not in parts:
            k_parts, labels = connected_components(m.faces, m.n_vertices)
            vol = signed_volumes(m.vertices - m.vertices.mean(axis=0), m.faces, labels, k_parts)
            parts[node.mesh] = (k_parts, bool(k_parts == 1 and vol[0] > 0))
        if not parts[node.mesh][1]:
            continue
        lo, hi = _world_box(m, node.transform)
        if any(
            k != own[0] and b is not None and (b[0] <= hi).all() and (lo <= b[1]).all()
            for k, b in enumerate(boxes)
        ):
            continue
        skipped.append(i)
        based.add(own[0])
    return skipped, based


class Renderer:
    """Draws one scene and its outlines with the OdSSAO passes, view after view.

    ``outlines`` is the outline side-car as a :class:`Scene` (its nodes place the
    outline meshes in world space); it may be None when no output needs counting.
    Use as a context manager, or call :meth:`release`.
    """

    def __init__(
        self,
        scene: Scene,
        outlines: Scene | None = None,
        options: RenderOptions | None = None,
        *,
        ctx=None,
    ) -> None:
        import moderngl

        self.mgl = moderngl
        self.options = options or RenderOptions()
        self_ao = None
        if outlines is not None:
            outlines, self_ao = split_baked_ao(outlines)
            if not self.options.self_ao:
                self_ao = None
        self.scene, self.outlines = scene, outlines
        self.ctx = ctx or create_context()
        self._own_ctx = ctx is None
        self.renderer = renderer_name(self.ctx)
        self.software = is_software(self.ctx)
        lo, hi = scene_bounds(scene)
        self.bounds = (lo, hi)
        if outlines is not None:
            olo, ohi = scene_bounds(outlines)
            self.bounds = (np.minimum(lo, olo), np.maximum(hi, ohi))
        diag = float(np.linalg.norm(hi - lo))
        o = self.options
        self.radius = float(o.radius) if o.radius is not None else o.radius_rel * diag
        self._buffers: list = []
        self._frames = 0
        self._blur_lists = self.options.masked_blur and self.options.blur_radius > 0
        self._build_programs()
        self.skipped: list[int] = []  #: outline nodes left out (skip_isolated)
        based: set[int] = set()
        if outlines is not None and self.options.skip_isolated:
            self.skipped, based = isolated_outlines(scene, outlines)
            if self.skipped:
                drop = set(self.skipped)
                outlines = Scene(
                    outlines.meshes,
                    tuple(n for i, n in enumerate(outlines.nodes) if i not in drop),
                    source=outlines.source,
                )
        self.boxed: list[int] = []  #: outline meshes drawn as 12-triangle boxes
        if outlines is not None and self.options.box_outlines:
            meshes = list(outlines.meshes)
            for i, m in enumerate(meshes):
                if outlines.nodes_of(i):
                    b = box_outline(m)
                    if b is not None:
                        meshes[i] = b
                        self.boxed.append(i)
            if self.boxed:
                outlines = outlines.replace_meshes(tuple(meshes))
        self._scene_draws = self._upload_scene(scene, based)
        self._outline_draws = self._upload_outlines(outlines) if outlines is not None else []
        #: the baked self-occlusion surfaces (``<mesh>_ao``), drawn before the outlines
        self._self_draws = self._upload_self_ao(self_ao) if self_ao is not None else []
        self._build_targets()

    # ------------------------------------------------------------------ setup

    def _build_programs(self) -> None:
        ctx, t = self.ctx, self.options.tile
        fs = _shader("fullscreen.vert")
        self.p_gbuffer = ctx.program(
            vertex_shader=_shader("gbuffer.vert"), fragment_shader=_shader("gbuffer.frag")
        )
        self.p_count = ctx.program(
            vertex_shader=_shader("count.vert"), fragment_shader=_shader("count.frag")
        )
        self.p_self = ctx.program(
            vertex_shader=_shader("self_ao.vert"), fragment_shader=_shader("self_ao.frag")
        )
        self.p_classify = ctx.compute_shader(_shader("classify.comp", t))
        group = COMPACT_CPU if self.software else COMPACT_GPU
        self.p_compact = ctx.compute_shader(_shader("compact.comp", t, LISTS=1, GROUP=group))
        self.p_compact_blur = ctx.compute_shader(_shader("compact.comp", t, LISTS=3, GROUP=group))
        # how the blur lists each tile, from the flags around it, in parallel, for the
        # compaction
        self.p_codes = ctx.compute_shader(_shader("compact.comp", t, LISTS=3, GROUP=64, CODES=1))
        self.p_ao = ctx.compute_shader(_shader("ao.comp", t))
        self.p_ao_frag = ctx.program(vertex_shader=fs, fragment_shader=_shader("ao.frag"))
        self.p_mask_depth = ctx.program(
            vertex_shader=fs, fragment_shader=_shader("mask_depth.frag")
        )
        self.p_blur = ctx.compute_shader(_shader("blur.comp", t))
        self.p_blur_halves = ctx.compute_shader(_shader("blur.comp", t, HALVES=t // 2))
        self.p_standalone = ctx.program(
            vertex_shader=fs, fragment_shader=_shader("standalone.frag")
        )
        self.p_compose = ctx.program(vertex_shader=fs, fragment_shader=_shader("compose.frag"))
        self._fullscreen = {
            id(p): ctx.vertex_array(p, [])
            for p in (self.p_ao_frag, self.p_mask_depth, self.p_standalone, self.p_compose)
        }

    def _upload(self, scene: Scene, build, based: set[int] = frozenset()) -> list[_Draw]:
        """One GPU copy per mesh (``build(mesh, centred vertices)`` -> ``(vao, facts)``),
        one draw per node: instancing kept, vertices relative to each mesh's centre."""
        cache: dict[int, tuple[object, np.ndarray, dict]] = {}
        draws = []
        for k, node in enumerate(scene.nodes):
            if node.mesh is None or not scene.meshes[node.mesh].n_faces:
                continue
            if node.mesh not in cache:
                m = scene.meshes[node.mesh]
                centre = (m.vertices.min(axis=0) + m.vertices.max(axis=0)) / 2
                vao, facts = build(m, m.vertices - centre)
                cache[node.mesh] = (vao, centre, facts)
            vao, centre, facts = cache[node.mesh]
            mirrored = bool(np.linalg.det(node.transform[:3, :3]) < 0)
            # a mirrored node is drawn with clockwise front faces: an outward part stays
            # outward in world space (and an inward one inward)
            draws.append(
                _Draw(
                    vao,
                    centre,
                    node.transform,
                    mirrored,
                    closed=facts.get("closed", False),
                    inverted=facts.get("inward", 0),
                    base=1.0 if k in based else 0.0,
                )
            )
        return draws

    def _upload_scene(self, scene: Scene, based: set[int] = frozenset()) -> list[_Draw]:
        def build(m, v):
            n, _ = face_normals(v, m.faces)
            data = np.empty((m.n_faces, 3, 6), np.float32)
            data[:, :, :3] = v[m.faces]
            data[:, :, 3:] = n[:, None, :]
            vbo = self.ctx.buffer(data.tobytes())
            self._buffers.append(vbo)
            vao = self.ctx.vertex_array(
                self.p_gbuffer, [(vbo, "3f 3f", "in_position", "in_normal")]
            )
            return vao, {"closed": _closed(m)}

        return self._upload(scene, build, based)

    def _upload_outlines(self, outlines: Scene) -> list[_Draw]:
        merged = self._merged_outlines(outlines) if self.options.merge_outlines else None
        if merged is not None:
            outlines = merged

        def build(m, v):
            # an inward part bounds an unbounded solid that holds infinity (a room's
            # single shell): under depth-fail counting each adds one everywhere
            k, labels = connected_components(m.faces, m.n_vertices)
            vols = signed_volumes(v, m.faces, labels, k)
            vbo = self.ctx.buffer(v.astype(np.float32).tobytes())
            ibo = self.ctx.buffer(m.faces.astype(np.int32).tobytes())
            self._buffers += [vbo, ibo]
            vao = self.ctx.vertex_array(
                self.p_count, [(vbo, "3f", "in_position")], index_buffer=ibo, index_element_size=4
            )
            return vao, {"inward": int((vols < 0).sum()), "outward": int((vols > 0).sum())}

        return self._upload(outlines, build)

    def _upload_self_ao(self, baked: Scene) -> list[_Draw]:
        def build(m, v):
            ao = np.asarray(m.attributes[AO_ATTRIBUTE], np.float32)[:, 0]
            data = np.empty((m.n_vertices, 4), np.float32)
            data[:, :3] = v
            data[:, 3] = ao
            vbo = self.ctx.buffer(data.tobytes())
            ibo = self.ctx.buffer(m.faces.astype(np.int32).tobytes())
            self._buffers += [vbo, ibo]
            vao = self.ctx.vertex_array(
                self.p_self,
                [(vbo, "3f 1f", "in_position", "in_ao")],
                index_buffer=ibo,
                index_element_size=4,
            )
            return vao, {}

        return self._upload(baked, build)

    def _merged_outlines(self, outlines: Scene) -> Scene | None:
        """Every placed outline in world space as one mesh (faces of mirrored nodes
        reversed), drawn in one call: the outlines of a static scene never move apart.
        None when there is nothing to merge, or when the scene is so much larger than
        the AO radius that float32 vertices relative to one centre would blur the mask
        (then every mesh keeps its own centre)."""
        from ..core.mesh import Mesh, Node

        placed = [
            (n, outlines.meshes[n.mesh])
            for n in outlines.nodes
            if n.mesh is not None and outlines.meshes[n.mesh].n_faces
        ]
        if len(placed) < 2:
            return None
        verts, faces, offset = [], [], 0
        for node, m in placed:
            t = node.transform
            verts.append(m.vertices @ t[:3, :3].T + t[:3, 3])
            f = m.faces if np.linalg.det(t[:3, :3]) >= 0 else m.faces[:, ::-1]
            faces.append(f + offset)
            offset += m.n_vertices
        v = np.vstack(verts)
        lo, hi = v.min(axis=0), v.max(axis=0)
        # float32 keeps ~2^-24 of the half-size; keep that under 1e-4 of the radius
        if float(np.abs(hi - lo).max()) * 2.0**-24 > 1e-4 * self.radius:
            return None
        mesh = Mesh("outlines_merged", v, np.vstack(faces).astype(np.int64))
        return Scene((mesh,), (Node("/outlines_merged", np.eye(4), 0),), source=outlines.source)

    def _build_targets(self) -> None:
        ctx, o = self.ctx, self.options
        size = (o.width, o.height)
        self.t_position = ctx.texture(size, 4, dtype="f4")
        self.t_normal = ctx.texture(size, 4, dtype="f4")
        self.t_depth = ctx.depth_texture(size)
        self.t_count = ctx.texture(size, 1, dtype="f4")
        # with outlines skipped, the G-buffer starts the count: the inward parts (zfail)
        # everywhere, and 1 more on a surface whose outline was skipped; else the count
        # pass clears its target to the inward parts
        self.f_gbuffer = ctx.framebuffer(
            [self.t_position, self.t_normal] + ([self.t_count] if self.skipped else []),
            self.t_depth,
        )
        self.f_count = ctx.framebuffer([self.t_count], self.t_depth)
        self.t_self = ctx.texture(size, 1, dtype="f4")
        self.f_self = ctx.framebuffer([self.t_count, self.t_self], self.t_depth)
        self.f_self_clear = ctx.framebuffer([self.t_self])
        self.t_ao = {k: ctx.texture(size, 1, dtype="f4") for k in ("masked", "full", "standalone")}
        self.t_blurred = {k: ctx.texture(size, 1, dtype="f4") for k in self.t_ao}
        self.t_blur_tmp = ctx.texture(size, 1, dtype="f4")
        # the masked blur's own intermediate image: cleared with masked AO's two
        # targets in one clear, before the masked AO (the full blur, which may run in
        # between, writes the other one)
        self.t_blur_tmp_masked = ctx.texture(size, 1, dtype="f4")
        self.f_blurred = {k: ctx.framebuffer([t]) for k, t in self.t_blurred.items()}
        self.f_ao = {k: ctx.framebuffer([t]) for k, t in self.t_ao.items()}
        self.f_masked_targets = ctx.framebuffer(
            [self.t_ao["masked"], self.t_blur_tmp_masked, self.t_blurred["masked"]]
        )
        self.t_mask_depth = ctx.depth_texture(size)
        self.f_ao_masked_depth = ctx.framebuffer([self.t_ao["masked"]], self.t_mask_depth)
        self.t_color = {k: ctx.texture(size, 4) for k in ("phong", "composed")}
        self.f_color = {k: ctx.framebuffer([t]) for k, t in self.t_color.items()}
        for t in (
            self.t_position,
            self.t_normal,
            self.t_count,
            self.t_self,
            self.t_blur_tmp,
            self.t_blur_tmp_masked,
            *self.t_color.values(),
            *self.t_ao.values(),
            *self.t_blurred.values(),
        ):
            t.filter = (self.mgl.NEAREST, self.mgl.NEAREST)
            t.repeat_x = t.repeat_y = False
        self.tiles_x = -(-o.width // o.tile)
        self.tiles_y = -(-o.height // o.tile)
        self.b_tiles = ctx.buffer(reserve=16 + 4 * self.tiles_x * self.tiles_y)
        self.b_flags = ctx.buffer(reserve=4 * self.tiles_x * self.tiles_y)
        # the masked blur's tile lists: the tiles within its reach of a masked tile in x
        # (its horizontal pass), and in x and y (its vertical pass)
        # per pass of the masked blur, the half tiles it runs on
        n = self.tiles_x * self.tiles_y
        self.b_blur_h, self.b_blur_v = (ctx.buffer(reserve=16 + 8 * n) for _ in range(2))
        self.b_codes = ctx.buffer(reserve=4 * n)
        # the blur's taps reach blur_radius pixels: that many quarter tiles (tile / 2
        # pixels square) around a masked one (1 for blur-radius 4 on 8-pixel tiles)
        self.blur_dilate = -(-o.blur_radius // (o.tile // 2))
        sigma = max(o.blur_radius / 2.0, 0.5)
        i = np.arange(33, dtype=np.float64)
        self._blur_weights = np.exp(-0.5 * i * i / (sigma * sigma)).astype(np.float32).tobytes()

    def release(self) -> None:
        """Free the GL objects (and the context, if this renderer made it)."""
        if self.ctx is None:
            return
        if self._own_ctx:
            self.ctx.release()
        else:  # a shared context lives on: free what this renderer made in it
            seen: set[int] = set()

            def free(obj) -> None:
                if isinstance(obj, dict):
                    obj = list(obj.values())
                if isinstance(obj, (list, tuple)):
                    for o in obj:
                        free(o)
                elif isinstance(obj, _Draw):
                    free(obj.vao)
                elif hasattr(obj, "release") and hasattr(obj, "mglo") and id(obj) not in seen:
                    seen.add(id(obj))
                    obj.release()

            free([v for k, v in vars(self).items() if k not in ("ctx", "mgl")])
        self.ctx = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    # ------------------------------------------------------------------ a frame

    def render(self, camera: Camera, outputs=("composed",), *, read: bool = True) -> Frame:
        """Render one view; only the passes the ``outputs`` need run.

        ``read=False`` runs and times the passes but reads no image back (frames
        rendered for their timings only).
        """
        passes = needed_passes(outputs)
        if "count" in passes and self.outlines is None:
            raise InputError(
                "outputs " + ", ".join(sorted(outputs)) + " need the outlines "
                "(bake them, or pass the side-car)"
            )
        o = self.options
        frame = Frame(
            camera, o.width, o.height, self.renderer, total_tiles=self.tiles_x * self.tiles_y
        )
        self._setup_view(camera)
        # masked and full AO read the same G-buffer: whichever runs second finds it in
        # the caches. Alternate their order frame by frame so that neither is favoured
        # in timings taken over several frames (their results do not depend on it);
        # the same for the two blurs.
        self._frames += 1
        #: classification compacts the masked blur's lists too
        self._blur_lists = "blur_masked" in passes and o.masked_blur and o.blur_radius > 0
        if self._frames % 2 == 0:
            for a, b in (("masked_ao", "full_ao"), ("blur_masked", "blur_full")):
                if a in passes and b in passes:
                    i, j = passes.index(a), passes.index(b)
                    passes[i], passes[j] = passes[j], passes[i]
        for name in passes:
            with self._timed(frame, name):
                getattr(self, f"_pass_{name}")()
        if "masked_ao" in passes and o.strategy == "compute":
            frame.masked_tiles = int(np.frombuffer(self.b_tiles.read(4), np.uint32)[0])
            if "blur_masked" in passes and o.masked_blur and o.blur_radius:
                # the count of halves is the list's fourth word (two per work group)
                frame.blur_halves = int(np.frombuffer(self.b_blur_v.read(4, 12), np.uint32)[0])
        if read:
            self._read_outputs(frame, outputs)
        return frame

    def to_world(self, view_points: np.ndarray, *, directions: bool = False) -> np.ndarray:
        """View-space points (or directions) of the last rendered view in world space
        (float64): e.g. the ``position`` and ``normal`` outputs."""
        inv = np.linalg.inv(self.view)
        x = np.asarray(view_points, np.float64)
        return x @ inv[:3, :3].T + (0.0 if directions else inv[:3, 3])

    @contextmanager
    def _timed(self, frame: Frame, name: str):
        ctx = self.ctx
        query = None if self.software else ctx.query(time=True)
        ctx.finish()
        t0 = time.perf_counter()
        if query is not None:
            with query:
                yield
        else:
            yield
        ctx.finish()
        dt = time.perf_counter() - t0
        frame.passes.append(PassTime(name, dt, query.elapsed * 1e-9 if query else None))

    def _setup_view(self, camera: Camera) -> None:
        o = self.options
        view = camera.view_matrix()
        lo, hi = self.bounds
        depth = -(box_corners(lo, hi) @ view[:3, :3].T + view[:3, 3])[:, 2]
        far = max(float(depth.max()) * 1.02, 1e-30)
        near = float(depth.min()) * 0.98
        if near < far * 1e-3:
            near = far * 1e-3
        self.near, self.far = near, far
        self.view = view
        self.proj = camera.projection(o.width / o.height, near, far)
        self.proj_scale = o.height / (2 * math.tan(math.radians(camera.fov) / 2))

    def _modelview(self, d: _Draw) -> np.ndarray:
        t = np.eye(4)
        t[:3, 3] = d.centre
        return self.view @ d.transform @ t  # float64 until here: camera-relative

    @staticmethod
    def _mat(m: np.ndarray) -> bytes:
        return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()  # column-major

    # ------------------------------------------------------------------ passes

    def _pass_gbuffer(self) -> None:
        ctx, mgl = self.ctx, self.mgl
        self.f_gbuffer.use()
        self.f_gbuffer.depth_mask = True
        self.f_gbuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        start = self._count_start()
        if self.skipped and start:  # the clear above started the count at 0
            self.f_count.clear(start, 0.0, 0.0, 0.0)
            self.f_gbuffer.use()
        ctx.disable(mgl.BLEND | mgl.CULL_FACE)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.depth_func = "<"
        self.p_gbuffer["u_proj"].write(self._mat(self.proj))
        for d in self._scene_draws:
            mv = self._modelview(d)
            self.p_gbuffer["u_modelview"].write(self._mat(mv))
            nm = np.linalg.inv(mv[:3, :3]).T
            self.p_gbuffer["u_normal_matrix"].write(self._mat(nm))
            self.p_gbuffer["u_count"].value = start + d.base
            ctx.front_face = "cw" if d.mirrored else "ccw"
            # closed meshes cull back faces (else a back face can win a depth tie on the
            # silhouette); open ones are drawn two-sided, facing the camera
            if d.closed:
                ctx.enable(mgl.CULL_FACE)
                ctx.cull_face = "back"
            else:
                ctx.disable(mgl.CULL_FACE)
            d.vao.render(mgl.TRIANGLES)
        ctx.front_face = "ccw"
        ctx.disable(mgl.CULL_FACE)

    def _pass_count(self) -> None:
        ctx, mgl, o = self.ctx, self.mgl, self.options
        zfail = o.counting == "zfail"
        self.f_count.use()
        self.f_count.depth_mask = False  # the clear below leaves the depth as it is
        if not self.skipped:  # else the G-buffer started the count (_pass_gbuffer)
            self.f_count.clear(self._count_start(), 0.0, 0.0, 0.0)
        ctx.enable(mgl.DEPTH_TEST | mgl.BLEND)
        ctx.disable(mgl.CULL_FACE)
        ctx.blend_func = mgl.ONE, mgl.ONE
        ctx.blend_equation = mgl.FUNC_ADD
        self._draw_self_ao()
        self.f_count.use()
        ctx.depth_func = ">" if zfail else "<"
        if zfail:
            ctx.enable_direct(GL_DEPTH_CLAMP)
        p = self.p_count
        p["u_proj"].write(self._mat(self.proj))
        # one two-sided draw per outline, the sign from the face's orientation:
        # zfail counts faces behind the surface, back faces +1 and front faces -1;
        # zpass faces in front of it, front faces +1 and back faces -1
        p["u_back_sign"].value = 1.0 if zfail else -1.0
        for d in self._outline_draws:
            p["u_modelview"].write(self._mat(self._modelview(d)))
            ctx.front_face = "cw" if d.mirrored else "ccw"
            d.vao.render(mgl.TRIANGLES)
        ctx.front_face = "ccw"
        if zfail:
            ctx.disable_direct(GL_DEPTH_CLAMP)
        ctx.disable(mgl.DEPTH_TEST | mgl.BLEND)
        self.f_count.depth_mask = True

    def _draw_self_ao(self) -> None:
        """The baked self-occlusion surfaces over the G-buffer's depth (a decal: the
        same triangles as the source, depth test <= pulled a little towards the
        camera, no depth writes): +2 to the count where the accessibility is low."""
        ctx = self.ctx
        if not self._self_draws:  # no work at all (the self_count output reads zeros)
            return
        self.f_self_clear.clear(0.0, 0.0, 0.0, 0.0)
        self.f_self.use()
        self.f_self.depth_mask = False
        ctx.depth_func = "<="
        ctx.polygon_offset = (-1.0, -4.0)
        p = self.p_self
        p["u_proj"].write(self._mat(self.proj))
        p["u_below"].value = self.options.self_ao_below
        # back faces culled: an open mesh's AO mesh holds each side as its own faces
        ctx.enable(self.mgl.CULL_FACE)
        ctx.cull_face = "back"
        for d in self._self_draws:
            p["u_modelview"].write(self._mat(self._modelview(d)))
            ctx.front_face = "cw" if d.mirrored else "ccw"
            d.vao.render(self.mgl.TRIANGLES)
        ctx.front_face = "ccw"
        ctx.disable(self.mgl.CULL_FACE)
        ctx.polygon_offset = (0.0, 0.0)
        self.f_self.depth_mask = True

    def _count_start(self) -> float:
        """The count before any outline face: the inward parts under zfail (each bounds
        an unbounded solid, which holds the far end of every ray)."""
        if self.options.counting != "zfail":
            return 0.0
        return float(sum(d.inverted for d in self._outline_draws))

    def _ao_uniforms(self, prog) -> None:
        o = self.options
        self.t_position.use(0)
        self.t_normal.use(1)
        self.t_count.use(2)
        values = {
            "u_position": 0,
            "u_normal": 1,
            "u_count": 2,
            "u_radius": self.radius,
            "u_proj_scale": self.proj_scale,
            "u_samples": o.samples,
            "u_intensity": o.intensity,
            "u_beta": o.beta,
            "u_k": o.contrast,
            "u_turns": o.turns,
            "u_size": (o.width, o.height),
            "u_threshold": MASK_THRESHOLD,
        }
        _set_uniforms(prog, values)

    def _pass_classify(self) -> None:
        ctx, mgl, o = self.ctx, self.mgl, self.options
        if o.strategy == "compute":
            self.t_count.use(2)
            p = self.p_classify
            p["u_count"].value = 2
            p["u_size"].value = (o.width, o.height)
            p["u_threshold"].value = MASK_THRESHOLD
            p["u_tiles_x"].value = self.tiles_x
            p["u_tiles"].value = self.tiles_x * self.tiles_y
            self.b_flags.bind_to_storage_buffer(1)
            p.run(-(-self.tiles_x * self.tiles_y // 64), 1, 1)
            ctx.memory_barrier()
            # with the masked blur to come, its four lists from the same compaction
            values = {
                "u_tiles": self.tiles_x * self.tiles_y,
                "u_tiles_x": self.tiles_x,
                "u_reach": self.blur_dilate,
            }
            for k, b in enumerate(
                (
                    self.b_tiles,
                    self.b_flags,
                    self.b_blur_h,
                    self.b_blur_v,
                    self.b_codes,
                )
            ):
                b.bind_to_storage_buffer(k)
            if self._blur_lists:
                _set_uniforms(self.p_codes, values)
                self.p_codes.run(-(-self.tiles_x * self.tiles_y // 64), 1, 1)
                ctx.memory_barrier()
            c = self.p_compact_blur if self._blur_lists else self.p_compact
            _set_uniforms(c, values)
            c.run(1, 1, 1)
            ctx.memory_barrier()
        else:
            f = self.f_ao_masked_depth
            f.use()
            f.depth_mask = True
            f.clear(1.0, 1.0, 1.0, 1.0, depth=0.0)
            ctx.enable(mgl.DEPTH_TEST)
            ctx.depth_func = "1"
            self.t_count.use(2)
            self.p_mask_depth["u_count"].value = 2
            self.p_mask_depth["u_threshold"].value = MASK_THRESHOLD
            self.p_mask_depth["u_depth"].value = 1.0
            self._fullscreen[id(self.p_mask_depth)].render(mgl.TRIANGLES, vertices=3)
            ctx.disable(mgl.DEPTH_TEST)

    def _run_ao(self, which: str) -> None:
        ctx, mgl, o = self.ctx, self.mgl, self.options
        masked = which == "masked"
        if o.strategy == "compute":
            if masked:  # tiles the list leaves out read as unoccluded
                # and, with the masked blur's lists to come, both its targets too:
                # one clear (one pass of the rasteriser) for the three
                f = self.f_masked_targets if self._blur_lists else self.f_ao["masked"]
                f.use()
                f.clear(1.0, 1.0, 1.0, 1.0)
            p = self.p_ao
            self._ao_uniforms(p)
            p["u_use_list"].value = int(masked)
            self.t_ao[which].bind_to_image(0, read=False, write=True)
            self.b_tiles.bind_to_storage_buffer(0)
            if masked:
                p.run_indirect(self.b_tiles, 0)
            else:
                p.run(self.tiles_x, self.tiles_y, 1)
            ctx.memory_barrier()
        else:
            p = self.p_ao_frag
            self._ao_uniforms(p)
            p["u_depth"].value = 0.0  # window depth 0.5: between cleared 0 and masked 1
            if masked:
                f = self.f_ao_masked_depth
                f.use()
                f.depth_mask = False
                ctx.enable(mgl.DEPTH_TEST)
                ctx.depth_func = "<"
            else:
                f = self.f_ao["full"]
                f.use()
            self._fullscreen[id(p)].render(mgl.TRIANGLES, vertices=3)
            ctx.disable(mgl.DEPTH_TEST)
            if masked:
                f.depth_mask = True

    def _pass_masked_ao(self) -> None:
        self._run_ao("masked")

    def _pass_full_ao(self) -> None:
        self._run_ao("full")

    def _blur(self, which: str, tiles: bool = False) -> None:
        """Blur ``t_ao[which]`` into ``t_blurred[which]``: over every tile, or (``tiles``,
        masked AO only) each pass over the tiles within its reach of a masked tile
        (classification's lists), the rest of the image set to 1: there every tap
        reads 1, and the blur of taps that are all 1 is exactly 1."""
        ctx, o = self.ctx, self.options
        if o.blur_radius == 0:
            self.f_blurred[which].use()
            ctx.copy_framebuffer(self.f_blurred[which], self.f_ao[which])
            return
        # with the lists, both targets hold 1 from the clear before masked AO
        p = self.p_blur_halves if tiles else self.p_blur
        tmp = self.t_blur_tmp_masked if tiles else self.t_blur_tmp
        self.t_position.use(0)
        values = {
            "u_position": 0,
            "u_input": 1,
            "u_blur_radius": o.blur_radius,
            "u_inv_depth_scale": 1.0 / (self.radius * 0.5),
            "u_size": (o.width, o.height),
        }
        _set_uniforms(p, values)
        p["u_spatial"].write(self._blur_weights)
        for src, dst, direction, listed in (
            (self.t_ao[which], tmp, (1, 0), self.b_blur_h),
            (tmp, self.t_blurred[which], (0, 1), self.b_blur_v),
        ):
            src.use(1)
            dst.bind_to_image(0, read=False, write=True)
            p["u_direction"].value = direction
            if tiles:
                listed.bind_to_storage_buffer(0)
                p.run_indirect(listed, 0)
            else:
                p.run(self.tiles_x, self.tiles_y, 1)
            ctx.memory_barrier()

    def _pass_blur_masked(self) -> None:
        self._blur("masked", tiles=self.options.masked_blur and self.options.strategy == "compute")

    def _pass_blur_full(self) -> None:
        self._blur("full")

    def _pass_standalone(self) -> None:
        p = self.p_standalone
        self.f_ao["standalone"].use()
        self.t_position.use(0)
        self.t_count.use(2)
        p["u_position"].value = 0
        p["u_count"].value = 2
        p["u_threshold"].value = MASK_THRESHOLD
        p["u_strength"].value = self.options.standalone_strength
        p["u_depth"].value = 0.0
        self._fullscreen[id(p)].render(self.mgl.TRIANGLES, vertices=3)
        self._blur("standalone")

    def _shade(self, use_ao: bool) -> None:
        p = self.p_compose
        self.f_color["composed" if use_ao else "phong"].use()
        self.t_position.use(0)
        self.t_normal.use(1)
        self.t_blurred["masked"].use(2)
        light = np.array([0.35, 0.6, 0.72])
        values = {
            "u_position": 0,
            "u_normal": 1,
            "u_ao": 2,
            "u_use_ao": int(use_ao),
            "u_light": tuple(light / np.linalg.norm(light)),
            "u_albedo": (0.78, 0.76, 0.72),
            "u_ambient": 0.35,
            "u_depth": 0.0,
        }
        _set_uniforms(p, values)
        self._fullscreen[id(p)].render(self.mgl.TRIANGLES, vertices=3)

    def _pass_phong(self) -> None:
        self._shade(False)

    def _pass_compose(self) -> None:
        self._shade(True)

    # ------------------------------------------------------------------ read back

    def _read(self, tex, components: int, dtype=np.float32) -> np.ndarray:
        o = self.options
        a = np.frombuffer(tex.read(), dtype).reshape(o.height, o.width, components)
        return np.ascontiguousarray(a[::-1])  # row 0 at the top

    def _read_outputs(self, frame: Frame, outputs) -> None:
        img = frame.images
        need = set(outputs)
        visible = None
        if need & {"position", "visible", "mask", "tiles"}:
            pos = self._read(self.t_position, 4)
            visible = pos[..., 3] != 0
            if "position" in need:
                img["position"] = pos[..., :3].copy()
            if "visible" in need:
                img["visible"] = visible
        if "normal" in need:
            img["normal"] = self._read(self.t_normal, 4)[..., :3].copy()
        if need & {"count", "mask", "tiles"}:
            count = self._read(self.t_count, 1)[..., 0]
            if "count" in need:
                img["count"] = count
            if need & {"mask", "tiles"}:
                mask = visible & (count >= MASK_THRESHOLD)
                if "mask" in need:
                    img["mask"] = mask
                if "tiles" in need:
                    img["tiles"] = self._tiles(mask)
        if "self_count" in need:
            img["self_count"] = (
                self._read(self.t_self, 1)[..., 0]
                if self._self_draws
                else np.zeros((self.options.height, self.options.width), np.float32)
            )
        for name, tex in (
            ("masked_ao_raw", self.t_ao["masked"]),
            ("full_ao_raw", self.t_ao["full"]),
            ("masked_ao", self.t_blurred["masked"]),
            ("full_ao", self.t_blurred["full"]),
            ("standalone", self.t_blurred["standalone"]),
        ):
            if name in need:
                img[name] = self._read(tex, 1)[..., 0]
        for name in ("phong", "composed"):
            if name in need:
                img[name] = self._read(self.t_color[name], 4, np.uint8)[..., :3].copy()

    def _tiles(self, mask: np.ndarray) -> np.ndarray:
        if self.options.strategy == "compute":
            n = int(np.frombuffer(self.b_tiles.read(4), np.uint32)[0])
            ids = np.frombuffer(self.b_tiles.read(4 * n, offset=16), np.uint32)
            tiles = np.zeros((self.tiles_y, self.tiles_x), bool)
            # GL rows count from the bottom
            tiles[self.tiles_y - 1 - (ids >> 16), ids & 0xFFFF] = True
            return tiles
        from .metrics import tile_mask

        # tiles are aligned at the GL origin (bottom left), rows of the mask at the top
        return tile_mask(mask[::-1], self.options.tile)[::-1]
