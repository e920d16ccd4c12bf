"""Offscreen MuJoCo rendering, headless (EGL or OSMesa): the GL context and the render target."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import mujoco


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


@dataclass
class OffscreenTarget:
    """What rendering a model offscreen needs: a current GL context, a MuJoCo scene, visual options, a
    render context drawing into the offscreen buffer, and the viewport. Call `free` when done."""

    gl: Any
    scene: mujoco.MjvScene
    option: mujoco.MjvOption
    context: mujoco.MjrContext
    rect: mujoco.MjrRect

    def free(self) -> None:
        self.gl.make_current()
        self.context.free()
        self.gl.free()


def offscreen_target(model: mujoco.MjModel, width: int, height: int) -> OffscreenTarget:
    """An offscreen target of `width` x `height` pixels for `model` (its offscreen buffer grown to fit).
    Raises OffscreenGLError when no backend works."""
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    gl = offscreen_gl_context(width, height)
    scene = mujoco.MjvScene(model, maxgeom=10_000)
    context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
    return OffscreenTarget(gl, scene, mujoco.MjvOption(), context, mujoco.MjrRect(0, 0, width, height))
