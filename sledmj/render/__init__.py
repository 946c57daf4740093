"""Offscreen MuJoCo renders of solutions: stills, strips and videos (``python -m sledmj.render``)."""

from sledmj.render.core import RenderError, render, select_gl_backend

__all__ = ["RenderError", "render", "select_gl_backend"]
