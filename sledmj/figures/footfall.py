"""Hildebrand footfall diagrams: a stretch of strides with its tugline force, and gait templates."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sledmj.figures.style import GAIT_COLORS, LIMB_COLORS, LIMB_ORDER, figure_axes, new_axes
from sledmj.model.layout import TIMING_LO, TIMING_TD

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sledmj.data.recording import Recording
    from sledmj.data.strides import Segmentation
    from sledmj.data.templates import GaitTemplate, TemplateSet


def pick_stretch(segmentation: Segmentation, n_strides: int = 8) -> int:
    """First stride of the ``n_strides`` window showing the most distinct gaits (earliest wins)."""
    gaits = segmentation.gaits
    n_strides = min(n_strides, len(gaits))
    scores = [(len(set(gaits[k : k + n_strides])), -k) for k in range(len(gaits) - n_strides + 1)]
    return -max(scores)[1]


def _stance_bouts(column: np.ndarray) -> list[tuple[int, int]]:
    """``(first stance sample, first swing sample)`` of each stance bout in a 0/1 column."""
    padded = np.concatenate([[0], column.astype(np.int8), [0]])
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def plot_footfall(
    recording: Recording, segmentation: Segmentation, *, first_stride: int = 0, n_strides: int = 8, ax: Axes | None = None
) -> Axes:
    """Stance bars of each limb over strides ``first_stride ..`` (time in s), gait labels on top."""
    ax = ax if ax is not None else new_axes(9.0, 2.6)
    strides = segmentation.strides[first_stride : first_stride + n_strides]
    a, b = strides[0].start, strides[-1].end + 1
    t = recording.time_s
    t_end = t[min(b, len(t) - 1)]
    for row, limb in enumerate(LIMB_ORDER):
        y = len(LIMB_ORDER) - 1 - row
        bouts = _stance_bouts(recording.stance[a:b, row])
        spans = [(t[a + s], t[min(a + e, len(t) - 1)] - t[a + s]) for s, e in bouts]
        ax.broken_barh(spans, (y - 0.35, 0.7), facecolors=LIMB_COLORS[limb], edgecolor="none")
    for s in strides:
        ax.axvline(s.start_s, color="0.35", lw=0.8, ls=":")
        ax.text(0.5 * (s.start_s + t[min(s.end + 1, len(t) - 1)]), 3.62, s.gait, ha="center", va="bottom",
                fontsize=9, color=GAIT_COLORS[s.gait], fontweight="bold")
    ax.axvline(t_end, color="0.35", lw=0.8, ls=":")
    ax.set_yticks(range(4), list(reversed(LIMB_ORDER)))
    for label in ax.get_yticklabels():
        label.set_color(LIMB_COLORS[label.get_text()])
        label.set_fontweight("bold")
    ax.set_ylim(-0.6, 4.05)
    ax.set_xlim(strides[0].start_s, t_end)
    ax.tick_params(axis="y", length=0)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    return ax


def plot_force_stretch(
    recording: Recording, segmentation: Segmentation, *, first_stride: int = 0, n_strides: int = 8, ax: Axes | None = None
) -> Axes:
    """Tugline tension (m g) over the same stretch as :func:`plot_footfall`, stride starts dotted."""
    ax = ax if ax is not None else new_axes(9.0, 2.0)
    strides = segmentation.strides[first_stride : first_stride + n_strides]
    a, b = strides[0].start, min(strides[-1].end + 1, recording.n_samples - 1)
    t = recording.time_s
    ax.plot(t[a : b + 1], recording.tension[a : b + 1], color="0.15", lw=1.2)
    ax.axhline(0.0, color="0.6", lw=0.6)
    for s in strides:
        ax.axvline(s.start_s, color="0.35", lw=0.8, ls=":")
    ax.set_xlim(t[a], t[b])
    ax.set_ylabel("tugline tension (m g)")
    ax.set_xlabel("time (s)")
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return ax


def footfall_force_figure(
    recording: Recording, segmentation: Segmentation, *, first_stride: int | None = None, n_strides: int = 8,
    fig: Figure | None = None,
) -> Figure:
    """Footfall diagram of a stretch of strides with the synchronised tugline force beneath, in
    ``fig`` (a new figure when None)."""
    if first_stride is None:
        first_stride = pick_stretch(segmentation, n_strides)
    fig, (top, bottom) = figure_axes(fig, 9.0, 4.2, 2, 1, sharex=True, gridspec_kw={"height_ratios": [1.4, 1.0]})
    plot_footfall(recording, segmentation, first_stride=first_stride, n_strides=n_strides, ax=top)
    plot_force_stretch(recording, segmentation, first_stride=first_stride, n_strides=n_strides, ax=bottom)
    top.tick_params(axis="x", labelbottom=False)
    last = min(first_stride + n_strides, len(segmentation.strides)) - 1
    fig.suptitle(f"{recording.name}: footfalls and tugline tension, strides {first_stride}-{last}", fontsize=11)
    return fig


def plot_template_footfall(template: GaitTemplate, *, ax: Axes | None = None) -> Axes:
    """Mean stance bar of each limb over the normalised stride, SD whiskers at touchdown and liftoff."""
    ax = ax if ax is not None else new_axes(4.5, 2.4)
    mean, sd = np.asarray(template.timing_mean), np.asarray(template.timing_sd)
    td, lo = mean[list(TIMING_TD)], mean[list(TIMING_LO)]
    td_sd, lo_sd = sd[list(TIMING_TD)], sd[list(TIMING_LO)]
    for row, limb in enumerate(LIMB_ORDER):
        y = len(LIMB_ORDER) - 1 - row
        start, length = td[row] % 1.0, (lo[row] - td[row]) % 1.0
        spans = [(start, min(length, 1.0 - start))]
        if start + length > 1.0:  # stance wraps around the stride boundary
            spans.append((0.0, start + length - 1.0))
        ax.broken_barh(spans, (y - 0.3, 0.6), facecolors=LIMB_COLORS[limb], edgecolor="none")
        ax.errorbar([td[row] % 1.0, lo[row] % 1.0], [y, y], xerr=[td_sd[row], lo_sd[row]], fmt="none",
                    ecolor="0.1", elinewidth=1.0, capsize=3)
    ax.set_yticks(range(4), list(reversed(LIMB_ORDER)))
    for label in ax.get_yticklabels():
        label.set_color(LIMB_COLORS[label.get_text()])
        label.set_fontweight("bold")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(-0.6, 3.6)
    ax.set_xlabel("normalised stride time")
    ax.set_title(f"{template.gait}  (n = {template.n}, T = {template.duration_mean_s * 1000:.0f} ms)",
                 color=GAIT_COLORS[template.gait], fontsize=10, fontweight="bold")
    ax.tick_params(axis="y", length=0)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    return ax


def template_footfall_figure(templates: TemplateSet, *, fig: Figure | None = None) -> Figure:
    """One template footfall panel per gait present (up to 2 x 2), in ``fig`` (a new figure when None)."""
    gaits = list(templates.gaits.values())
    ncols = 2 if len(gaits) > 1 else 1
    nrows = (len(gaits) + 1) // 2 if len(gaits) > 1 else 1
    fig, axes = figure_axes(fig, 4.6 * ncols, 2.5 * nrows + 0.4, nrows, ncols, squeeze=False)
    flat = list(np.asarray(axes).ravel())
    for ax, template in zip(flat, gaits):
        plot_template_footfall(template, ax=ax)
    for ax in flat[len(gaits) :]:
        ax.set_visible(False)
    fig.suptitle(f"{templates.recording}: gait templates (mean stance, SD whiskers)", fontsize=11)
    return fig
