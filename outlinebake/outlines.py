"""The outlines a render needs when no side-car is given: baked in memory.

``verify``, ``preview`` and ``bench`` draw a scene with its outlines. The
renderer (:mod:`outlinebake.render`) only draws the outlines it is given; this
module bakes them when there are none, by
:func:`~outlinebake.core.scene_outline.outline_scene` with the AO radius as the
one extent of every mesh, and then calls the renderer's
:func:`~outlinebake.render.verify.verify` or
:func:`~outlinebake.render.preview.preview`. Side-cars are read by
:func:`~outlinebake.io.sidecars.load_outlines`.
"""

from __future__ import annotations

from .core.bakeao import BakeAOOptions, scene_self_ao, with_baked_ao
from .core.check import CheckOptions
from .core.mesh import Scene
from .core.outline import OutlineOptions
from .core.regions import ConcaveOptions
from .core.repair import RepairOptions
from .core.scene_outline import SceneOutlineOptions, outline_scene
from .core.wrap import WrapOptions
from .render import preview as _preview
from .render import verify as _verify
from .render.renderer import RenderOptions
from .render.verify import VerifyReport, ao_radius


def bake_outlines(
    scene: Scene,
    extent: float,
    options: OutlineOptions | None = None,
    concave: ConcaveOptions | None = None,
    *,
    check: CheckOptions | None = None,
    repair: RepairOptions | None = None,
    wrap: WrapOptions | None = None,
    bakeao: BakeAOOptions | None = None,
) -> Scene:
    """The outline of every placed mesh, in memory, with ``extent`` in scene units.

    Every mesh takes the first rung of the outline ladder that proves its outline
    (:func:`~outlinebake.core.scene_outline.outline_scene`: closed shell, crease
    slabs, repaired shell, wrap), so open and non-manifold meshes (real levels) get
    one too; one ``extent`` serves all meshes. ``concave`` picks how a mesh's own
    concave creases are outlined (default ``split``: slabs; see
    :mod:`outlinebake.core.regions`). ``check`` (default: class ``auto``, so closed
    inward parts are rooms), ``repair`` and ``wrap`` are the ladder's options.
    Returns a scene with the same nodes whose meshes are the outlines (a mesh no
    node draws, or without size, gets an empty one); never raises for a bad mesh.
    As ``bake`` does, wraps that occlude themselves carry their own baked AO as
    ``<mesh>_ao`` meshes (``bakeao``: ``self-ao``; with Embree, see
    :func:`~outlinebake.core.bakeao.scene_self_ao`), which the renderer masks.
    """
    opts = SceneOutlineOptions(
        outline=options or OutlineOptions(),
        concave=concave or ConcaveOptions(),
        repair=repair or RepairOptions(),
        wrap=wrap or WrapOptions(),
        check=check or CheckOptions(mesh_class="auto"),
        extent=float(extent),
    )
    result = outline_scene(scene, opts)
    from .render.reference import has_embree, raytraced_ao

    if not has_embree():
        return result.outlines
    baked = scene_self_ao(
        scene, result.meshes, raytraced_ao, bakeao, weld_tolerance=opts.outline.weld_tolerance
    )
    return with_baked_ao(scene, result.outlines, baked)


def render_outlines(
    scene: Scene,
    render: RenderOptions | None = None,
    options: OutlineOptions | None = None,
    concave: ConcaveOptions | None = None,
) -> Scene:
    """:func:`bake_outlines` with the AO radius ``render`` gives ``scene`` as extent."""
    return bake_outlines(scene, ao_radius(scene, render or RenderOptions()), options, concave)


def verify(
    scene: Scene,
    outlines: Scene | None = None,
    *,
    render: RenderOptions | None = None,
    outline_options: OutlineOptions | None = None,
    concave: ConcaveOptions | None = None,
    **kwargs,
) -> VerifyReport:
    """:func:`outlinebake.render.verify.verify`, the outlines baked in memory with the
    AO radius as extent when ``outlines`` is None (the report says so)."""
    render = render or RenderOptions()
    if outlines is None:
        outlines = render_outlines(scene, render, outline_options, concave)
        return _verify.verify(scene, outlines, render=render, baked=True, **kwargs)
    return _verify.verify(scene, outlines, render=render, **kwargs)


def preview(
    scene: Scene,
    outlines: Scene | None = None,
    *,
    render: RenderOptions | None = None,
    panels=_preview.DEFAULT_PANELS,
    outline_options: OutlineOptions | None = None,
    concave: ConcaveOptions | None = None,
    **kwargs,
):
    """:func:`outlinebake.render.preview.preview`, the outlines baked in memory with the
    AO radius as extent when ``outlines`` is None and a panel needs them."""
    render = render or RenderOptions()
    panels = tuple(panels)
    if outlines is None and _preview.needs_outlines(panels):
        outlines = render_outlines(scene, render, outline_options, concave)
    return _preview.preview(scene, outlines, render=render, panels=panels, **kwargs)
