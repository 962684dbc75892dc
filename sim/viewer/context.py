"""The one place GL contexts are created: EGL offscreen and the glfw window.

Both paths fail with a one-line ``ViewerError`` saying what is missing ("no EGL: ...",
"no display: ...") so the CLI can exit 2 without a traceback.
"""

from __future__ import annotations

import os
from typing import Any

from sim.errors import ViewerError

#: The renderer reads poses from shader storage buffers (GL 4.3).
GL_REQUIRE = 430

NO_DISPLAY_HINT = "use crowdface run --render mp4 for offscreen video"


def create_offscreen(require: int = GL_REQUIRE) -> Any:
    """A standalone moderngl context through EGL (no display needed).

    Raises
    ------
    ViewerError
        "no EGL: ..." when libEGL is missing, has no usable driver or is too old.
    """
    import moderngl

    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=require)
    except Exception as exc:  # glcontext raises bare Exceptions with the EGL reason
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ViewerError(
            f"no EGL: cannot create an OpenGL {require // 100}.{require % 100 // 10} "
            f"context through EGL ({reason}); install Mesa's EGL "
            "(libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from None
    return ctx


def release_offscreen(ctx: Any) -> None:
    """Release a ``create_offscreen`` context and leave no EGL context current.

    A released context that is still current lingers on the thread, and libglvnd then
    refuses to make a GLX (window) context current: an X ``BadAccess`` error on which
    Xlib exits the whole process.
    """
    ctx.release()
    unbind_egl()


def unbind_egl() -> None:
    """Make no EGL context current on this thread (a no-op without libEGL)."""
    import ctypes

    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentContext.restype = ctypes.c_void_p
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    if egl.eglGetCurrentContext():
        egl.eglMakeCurrent(egl.eglGetCurrentDisplay(), None, None, None)


def check_offscreen(require: int = GL_REQUIRE) -> None:
    """Raise the "no EGL: ..." ``ViewerError`` now rather than after a long run."""
    release_offscreen(create_offscreen(require))


def check_display() -> None:
    """Raise ``ViewerError`` when no X11/Wayland display is named in the environment."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ViewerError(f"no display: DISPLAY is not set; {NO_DISPLAY_HINT}")


def connect_display() -> Any:
    """Check the environment and connect glfw to the display; return the glfw module.

    Raises
    ------
    ViewerError
        "no display: ..." when no display is named or glfw cannot connect to it.
    """
    check_display()
    try:
        import glfw
    except ImportError as exc:  # the wheel bundles libglfw; a broken install lands here
        raise ViewerError(f"no glfw: {exc}; {NO_DISPLAY_HINT}") from None
    errors: list[str] = []
    glfw.set_error_callback(lambda code, msg: errors.append(_text(msg)))
    if not glfw.init():
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise ViewerError(
            f"no display: cannot open display {where!r} "
            f"({'; '.join(errors) or 'glfw.init failed'}); {NO_DISPLAY_HINT}"
        )
    return glfw


def open_window(
    width: int, height: int, title: str, *, visible: bool = True, require: int = GL_REQUIRE
) -> tuple[Any, Any]:
    """Open a glfw window with a core-profile context; return ``(window, ctx)``.

    Raises
    ------
    ViewerError
        "no display: ..." when there is no display or glfw cannot connect to it,
        "no OpenGL 4.3 window ..." when the display has no such context to offer.
    """
    glfw = connect_display()  # glfw.init again is a no-op
    import moderngl

    unbind_egl()  # an offscreen context left current would make GLX fail (see above)

    errors: list[str] = []
    glfw.set_error_callback(lambda code, msg: errors.append(_text(msg)))
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, require // 100)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, require % 100 // 10)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.VISIBLE, visible)
    window = glfw.create_window(width, height, title, None, None)
    if not window:
        glfw.terminate()
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise ViewerError(
            f"no OpenGL {require // 100}.{require % 100 // 10} window on display {where!r} "
            f"({'; '.join(errors) or 'glfw.create_window failed'}); {NO_DISPLAY_HINT}"
        )
    glfw.make_context_current(window)
    glfw.swap_interval(1)
    return window, moderngl.create_context(require=require)


def close_window(window: Any) -> None:
    """Destroy the window and shut glfw down (safe to call twice)."""
    import glfw

    if window:
        glfw.destroy_window(window)
    glfw.terminate()


def _text(msg: Any) -> str:
    return msg.decode(errors="replace") if isinstance(msg, bytes) else str(msg)
