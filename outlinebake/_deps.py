"""The versions of the third-party libraries that shape outlinebake's output.

The bake cache key includes them (:func:`outlinebake.bake._cache_key`): a side-car
built under one version of manifold3d (or numba, trimesh, ...) is rebuilt after an
upgrade, since the outlines may differ. Libraries that only display or time things
(rich, moderngl, matplotlib) are not among them.
"""

from __future__ import annotations

import functools
from importlib import metadata

#: distributions whose version can change a side-car's bytes
OUTPUT_LIBRARIES = (
    "numpy",
    "scipy",
    "numba",
    "trimesh",
    "manifold3d",
    "fast-simplification",
    "pymeshlab",
    "usd-core",
    "embreex",
    "cgal",
)


@functools.cache
def _installed() -> tuple[tuple[str, str | None], ...]:
    out = []
    for name in OUTPUT_LIBRARIES:
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, None))
    return tuple(out)


def output_versions() -> dict[str, str | None]:
    """``{distribution: version or None}`` for :data:`OUTPUT_LIBRARIES` (None: absent)."""
    return dict(_installed())
