"""An offscreen OpenGL context for MuJoCo rendering, headless: EGL or OSMesa."""

from __future__ import annotations

import os
from typing import Any


class OffscreenGLError(RuntimeError):
    """No offscreen OpenGL backend works on this machine."""


def offscreen_gl_context(width: int, height: int) -> Any:
    """A current GL context: MUJOCO_GL's backend if it names egl / osmesa, else EGL, then OSMesa."""
    wanted = os.environ.get("MUJOCO_GL", "").lower()
    order = ["osmesa", "egl"] if wanted == "osmesa" else ["egl", "osmesa"]
    errors = []
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx
        except Exception as exc:  # backends fail with ImportError, OSError, RuntimeError or GL errors
            errors.append(f"{backend}: {type(exc).__name__}: {exc}")
    raise OffscreenGLError("no offscreen OpenGL backend works (" + "; ".join(errors) + ")")
