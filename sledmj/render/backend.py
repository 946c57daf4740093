"""OpenGL back-ends for offscreen MuJoCo renders: probe them, choose one, point MuJoCo at it.

:func:`select_gl_backend`: each back-end is probed in a subprocess before MuJoCo is imported
(MuJoCo reads ``MUJOCO_GL`` once, at import): first ``MUJOCO_GL`` if the user set it, then EGL,
then OSMesa. A set ``MUJOCO_GL`` that does not work (an invalid value, a broken driver) is not
fatal: a one-line note on stderr says why, and the first working fallback is used. If none
works, :class:`RenderError` says in one sentence what failed and what to install.
"""

from __future__ import annotations

import os
import subprocess
import sys

from sledmj.errors import SledmjError

#: Back-ends tried in order (after ``MUJOCO_GL``, when the user set it).
GL_BACKENDS = ("egl", "osmesa")
#: What a Debian/Ubuntu machine needs for each back-end.
GL_PACKAGES = {"egl": "libegl1 libopengl0 libgl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}
class RenderError(SledmjError, RuntimeError):
    """Offscreen rendering is not possible here; the message says how to fix it."""


#: ``PYOPENGL_PLATFORM`` that goes with a ``MUJOCO_GL`` value (others leave it as it is).
_PYOPENGL = {"egl": "egl", "osmesa": "osmesa"}


def _probe(backend: str) -> str | None:
    """``None`` if MuJoCo opens an offscreen GL context with ``MUJOCO_GL=backend`` (tried in a
    subprocess: MuJoCo reads the variable at import), else the last line of its error."""
    code = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend.lower() in _PYOPENGL:
        env["PYOPENGL_PLATFORM"] = _PYOPENGL[backend.lower()]
    try:
        res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "no GL context within 60 s"
    except OSError as exc:
        return str(exc)
    if res.returncode == 0:
        return None
    lines = [ln.strip() for ln in res.stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {res.returncode}"


#: Back-end chosen for each requested ``MUJOCO_GL`` value ("" = not set), once probed.
_CHOSEN: dict[str, str] = {}


def _install(backend: str) -> None:
    """Point an already-imported MuJoCo at ``backend`` for the renderers made from now on."""
    import importlib

    name = backend.lower()
    if name not in ("egl", "osmesa", "glfw", "cgl"):
        return  # the values MuJoCo maps to its default (GLFW) context
    module = importlib.import_module(f"mujoco.{name}")
    try:
        gl_context = importlib.import_module("mujoco.rendering.classic.gl_context")
    except ImportError:  # MuJoCo before the rendering package
        gl_context = importlib.import_module("mujoco.gl_context")
    gl_context.GLContext = module.GLContext
    import mujoco

    mujoco.GLContext = module.GLContext


def _use(backend: str) -> None:
    os.environ["MUJOCO_GL"] = backend
    if backend.lower() in _PYOPENGL:
        os.environ["PYOPENGL_PLATFORM"] = _PYOPENGL[backend.lower()]
    if "mujoco" in sys.modules:
        try:
            _install(backend)
        except Exception as exc:  # import errors of the GL bindings come in several types
            raise RenderError(f"MuJoCo is already imported and could not switch to MUJOCO_GL={backend} ({exc})") from None


def select_gl_backend() -> str:
    """Choose a working OpenGL back-end and set ``MUJOCO_GL`` to it; returns its name.

    Probed in turn, each in a subprocess: ``MUJOCO_GL`` if set, then EGL, then OSMesa. A set
    value that fails gives a one-line note on stderr and the first working fallback; if none
    works, :class:`RenderError` (one sentence: what failed, what to install). Best called before
    MuJoCo is imported (``python -m sledmj.render`` does); if MuJoCo is already in the process,
    the working back-end is installed into it.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip()
    if requested in _CHOSEN:
        return _CHOSEN[requested]
    order = ([requested] if requested else []) + [b for b in GL_BACKENDS if b != requested.lower()]
    failures: list[tuple[str, str]] = []
    for backend in order:
        why = _probe(backend)
        if why is None:
            if failures:
                print(f"note: MUJOCO_GL={failures[0][0]} does not work here ({failures[0][1]}); "
                      f"rendering with MUJOCO_GL={backend} instead", file=sys.stderr)
            _use(backend)
            _CHOSEN[requested] = backend
            return backend
        failures.append((backend, why))
    raise RenderError(
        "no offscreen OpenGL (" + "; ".join(f"MUJOCO_GL={b}: {w}" for b, w in failures) + "): install the EGL (Mesa) "
        f"libraries, e.g. `apt-get install {GL_PACKAGES['egl']}`, or OSMesa: `apt-get install {GL_PACKAGES['osmesa']}`"
    )
