"""Offscreen MuJoCo renders of solutions: strips and videos (``python -m sledmj.render``).

* :mod:`sledmj.render.backend` -- OpenGL back-end probing (:func:`select_gl_backend`);
* :mod:`sledmj.render.painter` -- model states drawn into frames (:class:`Painter`);
* :mod:`sledmj.render.output` -- the forward run drawn as a PNG strip or a video (:func:`render`).
"""

from sledmj.render.backend import RenderError, select_gl_backend
from sledmj.render.output import Rendered, render

__all__ = ["RenderError", "Rendered", "render", "select_gl_backend"]
