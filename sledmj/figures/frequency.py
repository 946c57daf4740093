"""Stride frequency over time, with the gait of every stride and its transitions marked."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sledmj.figures.style import GAIT_COLORS, LIMB_COLORS, new_axes

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from sledmj.data.stats import RecordingStats
    from sledmj.data.strides import Segmentation


def plot_stride_frequency(stats: RecordingStats, segmentation: Segmentation, *, ax: Axes | None = None) -> Axes:
    """Hind-limb stride frequency (points per limb) over time; a gait ribbon on top, each gait change a
    tick under it (a recording can change gait 67 times: lines across the data would hide it)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.transforms import blended_transform_factory

    ax = ax if ax is not None else new_axes(11.0, 3.6)
    series = stats.frequency
    for limb in ("LH", "RH"):
        m = series.limb == limb
        ax.plot(series.time_s[m], series.frequency_hz[m], "o", ms=2.8, color=LIMB_COLORS[limb], alpha=0.8, label=limb)
    order = np.argsort(series.time_s)
    if order.size >= 9:
        smooth = np.convolve(series.frequency_hz[order], np.ones(9) / 9, mode="valid")
        ax.plot(series.time_s[order][4:-4], smooth, color="0.1", lw=1.0, label="running mean (9 intervals)")
    lo, hi = (series.frequency_hz.min(), series.frequency_hz.max()) if series.frequency_hz.size else (0.0, 1.0)
    pad = 0.15 * (hi - lo)
    ax.set_ylim(lo - pad, hi + 2.2 * pad)
    strip = blended_transform_factory(ax.transData, ax.transAxes)
    strides = segmentation.strides
    for s, nxt in zip(strides, (*strides[1:], None)):
        width = (nxt.start_s - s.start_s) if nxt is not None else s.duration_s  # epoch times jitter
        ax.add_patch(_rect(s.start_s, width, GAIT_COLORS[s.gait], strip))
    changes = np.array([t for t, _, _ in series.transitions], dtype=float)
    if changes.size:  # one small tick under the gait band per change, not a line across the data
        ax.plot(changes, np.full(changes.size, 0.905), ls="none", marker="v", ms=4.0, color="0.2",
                transform=strip, clip_on=False, zorder=3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("stride frequency (Hz)")
    if segmentation.strides:
        ax.set_xlim(segmentation.strides[0].start_s, segmentation.strides[-1].end_s)
    used = [g for g in GAIT_COLORS if stats.gaits.get(g)]
    handles = [Line2D([], [], ls="none", marker="o", color=LIMB_COLORS[l], label=f"{l} touchdown interval") for l in ("LH", "RH")]
    handles.append(Line2D([], [], color="0.1", lw=1.0, label="running mean of 9"))
    handles += [Patch(color=GAIT_COLORS[g], label=g) for g in used]
    handles.append(Line2D([], [], ls="none", marker="v", ms=4.0, color="0.2",
                          label=f"gait change ({len(series.transitions)}), under the band"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax.set_title(f"{stats.recording}: stride frequency {stats.stride_frequency_hz:.2f} ± "
                 f"{stats.stride_frequency_sd_hz:.2f} Hz; gait of each stride in the top band", fontsize=10)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return ax


def _rect(x: float, w: float, color: str, transform):
    from matplotlib.patches import Rectangle

    return Rectangle((x, 0.93), w, 0.07, transform=transform, facecolor=color, edgecolor="none", zorder=1)
