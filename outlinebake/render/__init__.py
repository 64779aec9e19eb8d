"""The OdSSAO verification renderer (moderngl, headless).

``render`` sits above ``core`` and ``io``: it draws a :class:`~outlinebake.core.mesh.Scene`
and its outline side-car with OpenGL 4.3+ through EGL (Mesa llvmpipe on a CPU,
a real GPU where there is one), computes AO only where the outline mask says,
and measures how good the mask is.
"""

from .camera import Camera, auto_views, parse_camera
from .renderer import OUTPUTS, Frame, PassTime, Renderer, RenderOptions

__all__ = [
    "Camera",
    "auto_views",
    "parse_camera",
    "OUTPUTS",
    "Frame",
    "PassTime",
    "RenderOptions",
    "Renderer",
]
