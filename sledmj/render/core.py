"""Offscreen renders of the MuJoCo model: a PNG strip of frames across a stride, or a video.

``python -m sledmj.render (--anchor-solution FILE.mat | --solution FILE.json) [--strides N]
[--frames K | --video] --out PATH [--width W --height H]``

The solution is simulated with the MuJoCo engine (forward mode) and its states are drawn with
the camera ``side`` of ``models/quad_load.xml``: side-on, following the torso, rolled by the
slope angle so that the true horizontal is level and the ground shows its slope. The tugline is
the drawn tendon; feet carry the limb colours of the footfall figures
(:data:`sledmj.figures.style.LIMB_COLORS`), left legs are drawn nearer the camera.

OpenGL (:func:`select_gl_backend`): each back-end is probed in a subprocess before MuJoCo is
imported here (MuJoCo reads ``MUJOCO_GL`` once, at import): first ``MUJOCO_GL`` if the user set
it, then EGL, then OSMesa. A set ``MUJOCO_GL`` that does not work (an invalid value, a broken
driver) is not fatal: a one-line note on stderr says why, and the first working fallback is used.
If none works, :class:`RenderError` says in one sentence what failed and what to install; the
command line prints it as ``error: ...`` and exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from sledmj.errors import SledmjError

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.model import Model, Trajectory
    from sledmj.io.solution import Solution

#: Back-ends tried in order (after ``MUJOCO_GL``, when the user set it).
GL_BACKENDS = ("egl", "osmesa")
#: What a Debian/Ubuntu machine needs for each back-end.
GL_PACKAGES = {"egl": "libegl1 libopengl0 libgl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}
#: Colour of the torso (a neutral dark grey, distinct from every limb colour).
TORSO_RGBA = (0.30, 0.32, 0.36, 1.0)
LIMB_RGBA = (0.62, 0.62, 0.65, 1.0)
#: Sideways offset of the left (toward the camera) and right legs, for the drawing only.
LEG_SPREAD = 0.12

_FALLBACK_LIMB_COLORS = {"LH": "#0072B2", "LF": "#56B4E9", "RF": "#E69F00", "RH": "#D55E00"}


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


def limb_rgba() -> dict[str, tuple[float, float, float, float]]:
    """RGBA of each leg's foot (model leg names), from the figures' limb palette."""
    from sledmj.model import LEG_TO_LIMB

    try:
        from sledmj.figures.style import LIMB_COLORS
    except ImportError:  # the figures package is optional here
        LIMB_COLORS = _FALLBACK_LIMB_COLORS
    out = {}
    for leg, limb in LEG_TO_LIMB.items():
        h = LIMB_COLORS[limb].lstrip("#")
        out[leg] = (*(int(h[i: i + 2], 16) / 255.0 for i in (0, 2, 4)), 1.0)
    return out


def render_model(model: "Model", settings=None):
    """The MuJoCo model used for drawing: the engine's, recoloured, legs spread sideways."""
    from sledmj.engines.mujoco import PhysicsSettings, build_spec
    from sledmj.model import LEGS

    spec = build_spec(model, settings or PhysicsSettings())
    colors = limb_rgba()
    spec.geom("torso").rgba = list(TORSO_RGBA)
    spec.geom("head").rgba = list(TORSO_RGBA)
    for leg in LEGS:
        body = spec.body(f"{leg}_leg")
        left = leg[1] == "L"
        body.pos = [body.pos[0], -LEG_SPREAD if left else LEG_SPREAD, 0.0]
        spec.geom(f"{leg}_paw").rgba = list(colors[leg])
        spec.geom(f"{leg}_limb").rgba = list(LIMB_RGBA)
    spec.tendon("tugline").width = 0.012
    return spec.compile()


class Painter:
    """Draws model states into RGB frames (``width`` x ``height``) with the ``side`` camera."""

    def __init__(self, model: "Model", width: int = 640, height: int = 360):
        backend = select_gl_backend()
        try:
            import mujoco

            from sledmj.engines.mujoco import ModelIndex
        except (ImportError, RuntimeError) as exc:  # MuJoCo's rendering reads MUJOCO_GL at import
            raise RenderError(f"could not import MuJoCo with MUJOCO_GL={backend} ({exc})") from None

        self.model = model
        self.m = render_model(model)
        self.m.vis.global_.offwidth = max(self.m.vis.global_.offwidth, width)
        self.m.vis.global_.offheight = max(self.m.vis.global_.offheight, height)
        self.d = mujoco.MjData(self.m)
        self.idx = ModelIndex(self.m)
        k_h, k_f = model.leg_stiffness()
        self.k_leg = np.array([k_h, k_f, k_h, k_f])
        try:
            self.renderer = mujoco.Renderer(self.m, height, width)
        except Exception as exc:  # GL errors come in several types
            raise RenderError(f"could not open a {width}x{height} offscreen renderer ({exc}); "
                              f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}") from None
        self.scene_option = mujoco.MjvOption()
        self.scene_option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = True

    def pose(self, state: np.ndarray, leg_force: np.ndarray | None = None) -> None:
        """Set the drawing model to a model state; stance legs shortened by their force."""
        import mujoco

        qpos, qvel = self.idx.from_state(state)
        if leg_force is not None:
            qpos[self.idx.q_spring] = -np.asarray(leg_force) / self.k_leg
        self.d.qpos[:], self.d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.m, self.d)

    def frame(self, state: np.ndarray, leg_force: np.ndarray | None = None, *, segmentation: bool = False) -> np.ndarray:
        """One RGB frame (height x width x 3, uint8), or (with ``segmentation``) object ids (h x w x 2)."""
        self.pose(state, leg_force)
        if segmentation:
            self.renderer.enable_segmentation_rendering()
        self.renderer.update_scene(self.d, camera="side", scene_option=self.scene_option)
        img = self.renderer.render().copy()
        if segmentation:
            self.renderer.disable_segmentation_rendering()
        return img

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> "Painter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def simulate_for_render(solution: "Solution", strides: int | None = None, *, sample_interval: float = 0.01) -> "Trajectory":
    """The MuJoCo forward run of a solution (its own number of strides unless ``strides``).

    Every leg starts in swing: a solution whose schedule has a stance spanning the start apex
    raises :class:`~sledmj.engines.mujoco.StanceAtStartError` naming the leg.
    """
    from sledmj.engines.mujoco import MujocoEngine, check_start

    check_start(solution.schedule, solution.name)
    n = strides or solution.n_strides
    model = solution.model
    if model.n_strides < n:
        from sledmj.validation.validate import Case

        model = Case(solution.name, model, solution.state0, 1).model_for(n)
    return MujocoEngine(sample_interval=sample_interval).simulate(model, solution.state0, n)


def frames_at(painter: Painter, traj: "Trajectory", times: Sequence[float]) -> list[np.ndarray]:
    """Frames of ``traj`` at ``times`` (states and leg forces interpolated linearly)."""
    states = traj.sample(np.asarray(times, dtype=float))
    forces = np.column_stack([np.interp(times, traj.t, traj.leg_force[:, j]) for j in range(4)])
    return [painter.frame(s, f) for s, f in zip(states, forces)]


def strip_times(traj: "Trajectory", k: int) -> np.ndarray:
    """``k`` instants evenly across the simulated strides (start included, end excluded)."""
    t_end = traj.stride_start[-1] + (traj.events[-1, 8] if np.isfinite(traj.events[-1, 8]) else 0.0)
    t_end = t_end if t_end > 0 else float(traj.t[-1])
    return np.linspace(0.0, t_end, k, endpoint=False)


def write_strip(frames: Sequence[np.ndarray], path: str | Path, labels: Sequence[str] | None = None, *, columns: int = 6) -> Path:
    """Frames side by side (rows of ``columns``), with a label under each, as one PNG."""
    from matplotlib.figure import Figure

    n = len(frames)
    cols = min(columns, n)
    rows = int(np.ceil(n / cols))
    h, w = frames[0].shape[:2]
    label_px = 22 if labels else 0
    dpi = 100
    fig = Figure(figsize=(cols * w / dpi, rows * (h + label_px) / dpi), dpi=dpi)
    cell_h = 1.0 / rows
    for i, img in enumerate(frames):
        r, c = divmod(i, cols)
        bottom = 1.0 - (r + 1) * cell_h + cell_h * label_px / (h + label_px)
        ax = fig.add_axes((c / cols, bottom, 1.0 / cols, cell_h * h / (h + label_px)))
        ax.imshow(img, interpolation="nearest")
        ax.set_axis_off()
        if labels:
            fig.text((c + 0.5) / cols, bottom - 0.5 * cell_h * label_px / (h + label_px), labels[i],
                     ha="center", va="center", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Creator": "sledmj.render.core"})
    return path


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 30) -> Path:
    """An MP4 (H.264 via imageio-ffmpeg), or a GIF where no encoder is available."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() != ".gif":
        try:
            with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=2) as w:
                for f in frames:
                    w.append_data(f)
            return path
        except Exception as exc:  # no ffmpeg backend: fall back to a GIF beside it
            print(f"no MP4 encoder ({exc}); writing a GIF instead", file=sys.stderr)
            path = path.with_suffix(".gif")
    imageio.mimsave(path, list(frames), duration=1.0 / fps, loop=0)
    return path


def load(anchor_solution: str | None, solution: str | None) -> "Solution":
    if anchor_solution:
        from sledmj.io.anchor import load_anchor

        return load_anchor(anchor_solution)
    from sledmj.io.solution import load_solution

    return load_solution(solution)


def render(solution: "Solution", out: str | Path, *, strides: int | None = None, frames: int = 6, video: bool = False,
           width: int = 640, height: int = 360, fps: int = 30, time_per_frame: float = 0.02) -> Path:
    """Render ``solution`` to a PNG strip of ``frames`` frames, or (``video``) to an MP4/GIF."""
    select_gl_backend()  # before the engine imports MuJoCo, which reads MUJOCO_GL
    traj = simulate_for_render(solution, strides)
    if not traj.success:
        print(f"warning: {traj.message}; rendering what was simulated", file=sys.stderr)
    with Painter(solution.model, width, height) as painter:
        if video:
            times = np.arange(0.0, float(traj.t[-1]), time_per_frame)
            return write_video(frames_at(painter, traj, times), out, fps=fps)
        times = strip_times(traj, frames)
        imgs = frames_at(painter, traj, times)
    T = traj.events[:, 8]
    labels = []
    for t in times:
        n = int(np.searchsorted(traj.stride_start, t, side="right") - 1)
        frac = (t - traj.stride_start[n]) / T[n] if np.isfinite(T[n]) else np.nan
        labels.append(f"stride {n + 1}, t/T = {frac:.2f}" if traj.n_strides > 1 else f"t/T = {frac:.2f}")
    return write_strip(imgs, out, labels)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sledmj.render", description="Offscreen renders of the MuJoCo model.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--anchor-solution", metavar="FILE.mat", help="one of the authors' solution files")
    src.add_argument("--solution", metavar="FILE.json", help="a sledmj solution file")
    p.add_argument("--strides", type=int, default=None, help="strides to simulate (default: the solution's)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--frames", type=int, default=6, help="frames in the PNG strip (default 6)")
    what.add_argument("--video", action="store_true", help="write an MP4 (or GIF) of the strides instead")
    p.add_argument("--out", required=True, type=Path, help="output PNG (strip) or MP4/GIF (video)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--fps", type=int, default=30, help="video frame rate (one frame per 0.02 model time units)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        select_gl_backend()
        sol = load(args.anchor_solution, args.solution)
        path = render(sol, args.out, strides=args.strides, frames=args.frames, video=args.video,
                      width=args.width, height=args.height, fps=args.fps)
    except SledmjError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
