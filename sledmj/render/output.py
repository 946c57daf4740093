"""Renders of a solution: its MuJoCo forward run drawn as a PNG strip of frames or as a video.

:func:`render` simulates the solution with the MuJoCo engine (forward mode), draws its states
with a :class:`~sledmj.render.painter.Painter` and writes a strip (:func:`write_strip`) or a
video (:func:`write_video`, MP4, or GIF without an encoder).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sledmj.model.layout import T_STRIDE
from sledmj.render.backend import select_gl_backend
from sledmj.render.painter import Painter, frames_at

if TYPE_CHECKING:  # pragma: no cover
    from sledmj.io.solution import Solution
    from sledmj.model import Trajectory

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
        from sledmj.io.run import extend_model

        model = extend_model(model, n)
    return MujocoEngine(sample_interval=sample_interval).simulate(model, solution.state0, n)


def strip_times(traj: "Trajectory", k: int) -> np.ndarray:
    """``k`` instants evenly across the simulated strides (start included, end excluded)."""
    t_end = traj.stride_start[-1] + (traj.events[-1, T_STRIDE] if np.isfinite(traj.events[-1, T_STRIDE]) else 0.0)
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
    fig.savefig(path, dpi=dpi, metadata={"Creator": "sledmj.render"})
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


@dataclass(frozen=True)
class Rendered:
    """What :func:`render` wrote: the file, the number of frames, and whether the simulation finished."""

    path: Path
    frames: int
    success: bool
    message: str = ""


def render(solution: "Solution", out: str | Path, *, strides: int | None = None, frames: int = 6, video: bool = False,
           width: int = 640, height: int = 360, fps: int = 30, time_per_frame: float = 0.02) -> Rendered:
    """Render ``solution`` to a PNG strip of ``frames`` frames, or (``video``) to an MP4/GIF.

    A simulation that fails is drawn up to its failure; :attr:`Rendered.success` says so.
    """
    select_gl_backend()  # before the engine imports MuJoCo, which reads MUJOCO_GL
    traj = simulate_for_render(solution, strides)
    done = (traj.success, "" if traj.success else str(traj.message))
    if not traj.success:
        print(f"warning: {traj.message}; rendering what was simulated", file=sys.stderr)
    with Painter(solution.model, width, height) as painter:
        if video:
            times = np.arange(0.0, float(traj.t[-1]), time_per_frame)
            path = write_video(frames_at(painter, traj, times), out, fps=fps)
            return Rendered(path, len(times), *done)
        times = strip_times(traj, frames)
        imgs = frames_at(painter, traj, times)
    T = traj.events[:, T_STRIDE]
    labels = []
    for t in times:
        n = int(np.searchsorted(traj.stride_start, t, side="right") - 1)
        frac = (t - traj.stride_start[n]) / T[n] if np.isfinite(T[n]) else np.nan
        labels.append(f"stride {n + 1}, t/T = {frac:.2f}" if traj.n_strides > 1 else f"t/T = {frac:.2f}")
    return Rendered(write_strip(imgs, out, labels), len(imgs), *done)
