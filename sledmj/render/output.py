"""Renders of a solution: its MuJoCo forward run drawn as a PNG strip of frames or as a video.

:func:`render` simulates the solution with the MuJoCo engine (forward mode), draws its states
with a :class:`~sledmj.render.painter.Painter` and writes a strip (:func:`write_strip`) or a
video (:func:`write_video`, MP4, or GIF without an encoder).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sledmj.atomic import atomic_write
from sledmj.errors import SledmjError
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

    from sledmj.io.run import stride_count

    solution.model.validate(solution.name)
    check_start(solution.schedule, solution.name)
    n = stride_count(solution, strides)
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


#: Suffixes of a strip (matplotlib's raster and vector formats) and of a video.
STRIP_SUFFIXES: tuple[str, ...] = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp", ".pdf", ".svg")
VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".mov", ".mkv", ".gif")
LEGEND_PX = 26


def check_output(path: str | Path, *, video: bool) -> Path:
    """Refuse, before anything is simulated, an output whose suffix is not a strip's (or, with
    ``video``, a video's) or whose folder cannot be written; creates the folder.

    Raises:
        SledmjError: the suffix (with the ones that work) or the folder and the system's reason.
    """
    path = Path(path)
    allowed = VIDEO_SUFFIXES if video else STRIP_SUFFIXES
    if path.suffix.lower() not in allowed:
        what = "a video" if video else "a strip of frames (or use --video for a video)"
        raise SledmjError(f"{path}: {path.suffix or 'no suffix'} is not a file type for {what}: use one of {', '.join(allowed)}")
    if path.is_dir():
        raise SledmjError(f"{path}: cannot write (it is a folder)")
    blocker = next((p for p in path.parents if p.is_file()), None)
    if blocker is not None:
        raise SledmjError(f"{path}: cannot write ({blocker} is a file, not a folder)")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SledmjError(f"{path}: cannot write ({exc.strerror or exc}: {exc.filename or path.parent})") from None
    try:  # the real test: a file can be created there (permission bits say nothing to root, /proc, ...)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=path.parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise SledmjError(f"{path}: cannot write ({exc.strerror or exc}: {path.parent})") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise SledmjError(f"{path}: cannot write (permission denied)")
    return path


def _legend(fig, bottom: float, height: float) -> None:
    """One row under the frames: each limb's foot colour and name (:data:`sledmj.figures.style.LIMB_COLORS`)."""
    from sledmj.figures.style import LIMB_COLORS

    names = {"LH": "left hind", "LF": "left fore", "RF": "right fore", "RH": "right hind"}
    width_px = fig.get_figwidth() * fig.dpi
    ax = fig.add_axes((0.0, bottom, 1.0, height))
    ax.set_axis_off()
    ax.set_xlim(0, width_px)
    ax.set_ylim(0, 1)
    wide = width_px >= 50 + 4 * 130
    step = 130 if wide else (width_px - 40) / 4  # a narrow strip gets the limb names only
    ax.text(8, 0.5, "feet:" if wide else "", ha="left", va="center", fontsize=9)
    for i, (limb, color) in enumerate(LIMB_COLORS.items()):
        x = (50 if wide else 12) + step * i
        ax.plot([x], [0.5], "o", color=color, markersize=9 if wide else 7, clip_on=False)
        ax.text(x + 9, 0.5, f"{limb} ({names[limb]})" if wide else limb, ha="left", va="center", fontsize=9 if wide else 8)
    if width_px >= 50 + 4 * 130 + 230:
        ax.text(width_px - 8, 0.5, "left legs drawn nearer the camera", ha="right", va="center", fontsize=8, color="0.35")


def write_strip(frames: Sequence[np.ndarray], path: str | Path, labels: Sequence[str] | None = None, *, columns: int = 6,
                legend: bool = True) -> Path:
    """Frames side by side (rows of ``columns``), with a label under each and (``legend``) a key
    to the feet's limb colours along the bottom, as one image (written atomically)."""
    from matplotlib.figure import Figure

    n = len(frames)
    if n < 1:
        raise SledmjError(f"{path}: a strip needs at least one frame")
    cols = min(columns, n)
    rows = int(np.ceil(n / cols))
    h, w = frames[0].shape[:2]
    label_px = 22 if labels else 0
    legend_px = LEGEND_PX if legend else 0
    dpi = 100
    total_h = rows * (h + label_px) + legend_px
    fig = Figure(figsize=(cols * w / dpi, total_h / dpi), dpi=dpi)
    cell = (h + label_px) / total_h  # one row of frames and labels, as a fraction of the figure
    base = legend_px / total_h
    for i, img in enumerate(frames):
        r, c = divmod(i, cols)
        bottom = base + (rows - 1 - r) * cell + label_px / total_h
        ax = fig.add_axes((c / cols, bottom, 1.0 / cols, h / total_h))
        ax.imshow(img, interpolation="nearest")
        ax.set_axis_off()
        if labels:
            fig.text((c + 0.5) / cols, bottom - 0.5 * label_px / total_h, labels[i],
                     ha="center", va="center", fontsize=9)
    if legend:
        _legend(fig, 0.0, base)
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format=fmt,
                                                      metadata={"Creator": "sledmj.render"} if fmt == "png" else None))


def mp4_encoder() -> str | None:
    """Why no MP4 can be written here (no ffmpeg executable for imageio), or None when one can."""
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # ImportError, RuntimeError("No ffmpeg exe could be found"), ...
        return str(exc) or type(exc).__name__
    return None


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: int = 30) -> Path:
    """An MP4 (H.264 via imageio-ffmpeg), or a GIF where no encoder is available.

    Only a missing encoder falls back to the GIF; a file that cannot be written is an error.
    """
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() != ".gif":
        missing = mp4_encoder()
        if missing is None:
            try:
                with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=2) as w:
                    for f in frames:
                        w.append_data(f)
            except (OSError, RuntimeError) as exc:  # ffmpeg reports a refused output as a broken pipe
                raise SledmjError(f"{path}: cannot write the video ({str(exc).splitlines()[0] if str(exc) else exc})") from None
            if not path.is_file() or path.stat().st_size == 0:  # ffmpeg may fail after taking every frame
                raise SledmjError(f"{path}: cannot write the video (ffmpeg wrote no file there)")
            return path
        print(f"no MP4 encoder ({missing}); writing a GIF instead", file=sys.stderr)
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
    for name, value in (("frames", frames), ("width", width), ("height", height), ("fps", fps)):
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise SledmjError(f"render: {name} must be a whole number >= 1, got {value!r}")
    check_output(out, video=video)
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
