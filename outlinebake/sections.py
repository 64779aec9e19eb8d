"""The options sections of the configuration, by name: ``[tool.outlinebake.<name>]``.

Each section is one options dataclass (:func:`~outlinebake.core.options.option`
fields: the config keys, the CLI flags and docs/configuration.md come from it).
The configuration (:mod:`outlinebake.config`) reads the tables named here; the
pipeline modules that use a section import its class, never the configuration's
registry, so no layer needs to import the one above it to be configured.
"""

from __future__ import annotations

from .bake_options import BakeOptions
from .core.bakeao import BakeAOOptions
from .core.check import CheckOptions
from .core.outline import OutlineOptions
from .core.regions import ConcaveOptions
from .core.repair import RepairOptions
from .core.wrap import WrapOptions
from .render.renderer import RenderOptions
from .render.verify import VerifyOptions

#: section name -> options dataclass, in the order docs/configuration.md lists them
SECTIONS: dict[str, type] = {
    "check": CheckOptions,
    "repair": RepairOptions,
    "outline": OutlineOptions,
    "concave": ConcaveOptions,
    "bakeao": BakeAOOptions,
    "wrap": WrapOptions,
    "bake": BakeOptions,
    "render": RenderOptions,
    "verify": VerifyOptions,
}
