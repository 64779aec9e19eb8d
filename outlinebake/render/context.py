"""A headless OpenGL context, with errors a user can act on."""

from __future__ import annotations

from ..errors import MissingDependencyError, OutlinebakeError

#: OpenGL 4.3 is the least that has compute shaders and indirect dispatch.
GL_REQUIRE = 430


class RenderError(OutlinebakeError, RuntimeError):
    """The renderer could not start or a shader failed to build."""


def create_context(backend: str | None = "egl"):
    """A standalone moderngl context (EGL by default: no window, no display).

    Raises :class:`RenderError` with the usual fixes when no context can be made.
    """
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise MissingDependencyError("moderngl is needed to render: pip install moderngl") from exc
    kwargs = {"require": GL_REQUIRE}
    if backend:
        kwargs["backend"] = backend
    try:
        return moderngl.create_standalone_context(**kwargs)
    except Exception as exc:  # noqa: BLE001 - glcontext raises plain Exceptions
        raise RenderError(
            f"cannot create a headless OpenGL {GL_REQUIRE // 100}.{GL_REQUIRE % 100 // 10} "
            f"context ({backend or 'default'} backend): {exc}. On Linux install Mesa's EGL "
            "(Debian/Ubuntu: libegl1 libgl1-mesa-dri); see docs/troubleshooting.md"
        ) from exc


def renderer_name(ctx) -> str:
    """``GL_RENDERER`` of a context (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)')."""
    return str(ctx.info.get("GL_RENDERER", "unknown"))


def is_software(ctx) -> bool:
    """True on CPU rasterisers, where GL timer queries mean nothing."""
    name = renderer_name(ctx).lower()
    return any(s in name for s in ("llvmpipe", "softpipe", "swiftshader", "swrast", "lavapipe"))
