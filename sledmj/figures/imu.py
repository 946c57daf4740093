"""Video vs IMU-inferred stance over a few strides, with the harness IMU traces beneath.

:func:`imu_stance_figure` draws, for each limb, the video stance bars (solid) above the
IMU-inferred ones (outlined), then the accelerometer and the gyroscope over the same stretch.
It takes the inferred stance as an array, so it needs no torch; :func:`write_imu_figure` runs a
saved model on a recording's held-out block (needs ``sledmj[imu]``) and writes the README figure::

    python -c "from sledmj.figures.imu import write_imu_figure; write_imu_figure(data='../shared/data/sled-dogs')"
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sledmj.figures.footfall import _stance_bouts
from sledmj.figures.style import GAIT_COLORS, LIMB_COLORS, LIMB_ORDER, figure_axes, new_axes, save

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sledmj.data.recording import Recording

AXIS_COLORS = ("#222222", "#CC79A7", "#009E73")
"""Colours of the x, y, z traces of each IMU sensor (Okabe-Ito, distinct from the limb colours)."""


def plot_stance_comparison(
    recording: Recording, inferred: np.ndarray, *, start: int, stop: int, ax: Axes | None = None
) -> Axes:
    """Per limb: video stance (solid, upper bar) and inferred stance (outlined, lower bar) over ``[start, stop)``."""
    ax = ax if ax is not None else new_axes(9.0, 2.8)
    t = recording.time_s
    last = min(stop, len(t) - 1)
    for row, limb in enumerate(LIMB_ORDER):
        y = len(LIMB_ORDER) - 1 - row
        colour = LIMB_COLORS[limb]
        for source, dy, style in ((recording.stance, 0.18, "video"), (inferred, -0.18, "imu")):
            spans = [(t[start + a], t[min(start + b, last)] - t[start + a])
                     for a, b in _stance_bouts(np.asarray(source)[start:stop, row])]
            if style == "video":
                ax.broken_barh(spans, (y + dy - 0.15, 0.3), facecolors=colour, edgecolor="none")
            else:
                ax.broken_barh(spans, (y + dy - 0.15, 0.3), facecolors="white", edgecolor=colour, linewidth=1.4,
                               hatch="////")
    ax.set_yticks(range(4), list(reversed(LIMB_ORDER)))
    for label in ax.get_yticklabels():
        label.set_color(LIMB_COLORS[label.get_text()])
        label.set_fontweight("bold")
    ax.set_ylim(-0.6, 3.75)
    ax.set_xlim(t[start], t[last])
    ax.tick_params(axis="y", length=0)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    return ax


def plot_imu_traces(recording: Recording, *, start: int, stop: int, sensor: str = "accel", ax: Axes | None = None) -> Axes:
    """Accelerometer (g) or gyroscope (deg/s) x, y, z over ``[start, stop)``."""
    ax = ax if ax is not None else new_axes(9.0, 1.8)
    data = recording.accel_g if sensor == "accel" else recording.gyro_dps
    if data is None:
        raise ValueError(f"{recording.path}: no IMU columns to plot")
    names = ("ax", "ay", "az") if sensor == "accel" else ("gx", "gy", "gz")
    t = recording.time_s[start:stop]
    for j, (name, colour) in enumerate(zip(names, AXIS_COLORS)):
        ax.plot(t, data[start:stop, j], color=colour, lw=0.9, label=name)
    ax.set_ylabel("acceleration (g)" if sensor == "accel" else "angular rate (deg/s)")
    ax.legend(loc="upper right", ncols=3, fontsize=7, frameon=False, handlelength=1.2)
    ax.set_xlim(t[0], t[-1])
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return ax


def imu_stance_figure(
    recording: Recording,
    inferred: np.ndarray,
    *,
    first_stride: int | None = None,
    n_strides: int = 4,
    within: tuple[int, int] | None = None,
    title: str | None = None,
    fig: Figure | None = None,
) -> Figure:
    """Stance comparison over ``n_strides`` video strides, accelerometer and gyroscope beneath, in
    ``fig`` (a new figure when None).

    Args:
        inferred: ``(n, 4)`` 0/1 inferred stance (``LH, LF, RF, RH``).
        first_stride: first video stride shown (default: the stretch inside ``within`` showing
            the most distinct gaits).
        within: ``(start, stop)`` samples the strides must lie in (e.g. the held-out block).
    """
    from sledmj.data.strides import segment

    seg = segment(recording)
    lo, hi = within if within is not None else (0, recording.n_samples)
    inside = [s.index for s in seg.strides if s.start >= lo and s.end < hi]
    if len(inside) < n_strides:
        raise ValueError(f"only {len(inside)} video strides lie in samples {lo}-{hi}; {n_strides} requested")
    if first_stride is None:
        gaits = [seg.strides[i].gait for i in inside]  # most distinct gaits, earliest wins (as pick_stretch)
        best = max(range(len(gaits) - n_strides + 1), key=lambda k: (len(set(gaits[k : k + n_strides])), -k))
        first_stride = inside[best]
    strides = seg.strides[first_stride : first_stride + n_strides]
    start, stop = strides[0].start, strides[-1].end + 1
    fig, (top, acc, gyr) = figure_axes(fig, 9.0, 5.6, 3, 1, sharex=True, gridspec_kw={"height_ratios": [1.5, 1.0, 1.0]})
    plot_stance_comparison(recording, inferred, start=start, stop=stop, ax=top)
    for s in strides:
        for ax in (top, acc, gyr):
            ax.axvline(s.start_s, color="0.35", lw=0.8, ls=":")
        mid = 0.5 * (s.start_s + recording.time_s[min(s.end + 1, recording.n_samples - 1)])
        top.text(mid, 3.45, s.gait, ha="center", va="bottom", fontsize=9, color=GAIT_COLORS[s.gait], fontweight="bold")
    plot_imu_traces(recording, start=start, stop=stop, sensor="accel", ax=acc)
    plot_imu_traces(recording, start=start, stop=stop, sensor="gyro", ax=gyr)
    gyr.set_xlabel("time (s)")
    for ax in (top, acc):
        ax.tick_params(axis="x", labelbottom=False)
    top.text(1.0, 1.0, "solid: video labels    hatched: inferred from IMU", transform=top.transAxes,
             ha="right", va="bottom", fontsize=8, color="0.3")
    fig.suptitle(title or f"{recording.name}: stance from video vs from the harness IMU, strides "
                 f"{first_stride}-{first_stride + n_strides - 1}", fontsize=11)
    return fig


def write_imu_figure(
    *,
    model: str | Path | None = None,
    data: str | Path | None = None,
    out_dir: str | Path = "docs/img",
    n_strides: int = 4,
    dpi: int = 100,
) -> list[Path]:
    """Run a saved model (default: the default model of ``predict``, ``models/imu/stance_both.pt``) on
    Individual 1's held-out block; write ``imu_stance.png``."""
    from sledmj.data.locate import published_paths
    from sledmj.data.recording import load_recording
    from sledmj.imu.model import StanceModel
    from sledmj.imu.predict import evaluation_block, predict

    root = Path(__file__).resolve().parents[2]
    path = Path(model) if model else root / "models" / "imu" / "stance_both.pt"
    net = StanceModel.load(path)
    rec = load_recording(published_paths(data)[0])
    block, why = evaluation_block(net, rec)
    pred = predict(net, rec, block=block)
    fig = imu_stance_figure(
        rec, pred.full_stance(rec.n_samples), n_strides=n_strides, within=(block.start, block.stop),
        title=f"{rec.name}, {why} (never seen in training): stance from video vs from the harness IMU ({path.name})",
    )
    return save(fig, out_dir, "imu_stance", ("png",), dpi=dpi)


def label_delay_figure(
    profiles: dict[str, dict[str, object]], *, held_out: dict[str, tuple[float, float]] | None = None, title: str | None = None,
    fig: Figure | None = None,
) -> Figure:
    """One panel per recording: label delay against the IMU per time segment (:mod:`sledmj.imu.alignment`),
    in ``fig`` (a new figure when None).

    Args:
        profiles: ``{recording name: {series name: DelayProfile}}`` -- e.g. the video labels and
            a model's inferred labels of each recording. Touchdowns are circles, liftoffs squares,
            with bootstrap standard errors as bars.
        held_out: ``{recording name: (start_s, stop_s)}`` a model's held-out block, shaded (only
            there are a model's inferred labels independent of the video labels).
    """
    fig, axes = figure_axes(fig, 10.0, 2.6 * len(profiles), len(profiles), 1, squeeze=False)
    axes = axes[:, 0]
    styles = ("#0072B2", "#D55E00", "#009E73", "#555555")
    for ax, (name, series) in zip(axes, profiles.items()):
        for k, (label, prof) in enumerate(series.items()):
            colour = styles[k % len(styles)]
            t = np.array([s.centre_s for s in prof.segments])
            for kind, marker, dx in (("touchdown", "o", -0.4), ("liftoff", "s", 0.4)):
                d = np.array([s.delay[kind] for s in prof.segments])
                se = np.array([s.delay_se[kind] for s in prof.segments])
                ax.errorbar(t + dx + 0.3 * k, d, yerr=np.where(np.isfinite(se), se, 0.0), fmt=marker, ms=4, color=colour,
                            mfc=colour if kind == "touchdown" else "white", lw=1, capsize=2,
                            label=f"{label}, {kind} ({prof.drift_ppm:+.0f} ppm)")
        ax.axhline(0.0, color="#999999", lw=0.8)
        if held_out and name in held_out:
            ax.axvspan(*held_out[name], color="#EEEEEE", zorder=0, label="model's held-out block")
        ax.set_ylabel("label delay (samples)")
        ax.set_title(name, fontsize=9, loc="left")
        # beside the panel, never over the points (each panel's drift rates differ, so one legend each)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, borderaxespad=0.0)
    axes[-1].set_xlabel("time in recording (s)")
    if title:
        fig.suptitle(title, fontsize=9)
    return fig
