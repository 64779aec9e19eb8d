"""The options of ``bake`` (``[tool.outlinebake.bake]``): what it writes and how strictly.

A module of its own so that the configuration (:mod:`outlinebake.sections`) can
name the section without importing the bake pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

from .core.options import option


@dataclass(frozen=True)
class BakeOptions:
    """Options of `bake` (what to write; the outline itself is [outline])."""

    strict: bool = option(
        False,
        "Gate like check: a mesh that is not closed fails its asset with the check's "
        "findings, and so does an outline that cannot be proven. Without it every mesh gets "
        "an outline: closed shell, repaired shell, crease slabs or a wrap (docs/bake.md).",
    )
    repair: bool = option(
        False,
        "With --strict: repair meshes that are not closed before "
        "baking instead of failing the asset (without --strict repair is "
        "always tried).",
    )
    max_fill_area: float = option(
        0.25,
        "Without --strict: repair may cap holes only when the fillings add at most this "
        "much to the mesh's area; a larger border (a curtain, a terrain tile, a decal) stays "
        "open and the mesh is wrapped.",
        "fraction of the area",
    )
    gltf: bool = option(True, "Write NAME.outline.glb.")
    usd: bool = option(True, "Write NAME.outline.usda (or .usdc).")
    usd_format: str = option("usda", "USD side-car encoding.", choices=("usda", "usdc"))
