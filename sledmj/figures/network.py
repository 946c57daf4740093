"""Gait-usage and transition network: four gallops, transverse above rotary, left beside right.

Node area is proportional to the gait's share of labelled strides; arrow width to the share of
all consecutive-stride pairs that make that transition; arrow labels give the row percentage
(of the strides of the source gait that have a successor, the share followed by the target).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sledmj.figures.style import GAIT_COLORS, new_axes
from sledmj.data.strides import GAITS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from sledmj.data.stats import RecordingStats

POSITIONS: dict[str, tuple[float, float]] = {
    "TranL": (-1.0, 1.0), "TranR": (1.0, 1.0), "RotL": (-1.0, -1.0), "RotR": (1.0, -1.0),
}
"""Node centre of each gallop (data units); each node's circle carries its gait as ``gid``."""
MAX_RADIUS = 0.42  # node radius (data units) of a gait used in 100 % of strides
MIN_RADIUS = 0.05
MAX_WIDTH = 14.0   # arrow line width (points) of a transition making 100 % of the pairs
MIN_WIDTH = 0.8


def _radius(share: float) -> float:
    return max(MIN_RADIUS, MAX_RADIUS * math.sqrt(share))  # area proportional to usage


def plot_network(stats: RecordingStats, *, ax: Axes | None = None, title: str | None = None) -> Axes:
    """Draw the transition network of one recording's statistics (gallops only)."""
    from matplotlib.patches import Circle

    ax = ax if ax is not None else new_axes(6.4, 5.0)
    total_strides = max(stats.strides, 1)
    pairs = sum(stats.transitions[a][b] for a in stats.transitions for b in stats.transitions[a])
    pct = stats.transition_percent
    radius = {g: _radius(stats.gaits[g] / total_strides) for g in GAITS}
    for g in GAITS:
        x, y = POSITIONS[g]
        share = 100.0 * stats.gaits[g] / total_strides
        used = stats.gaits[g] > 0
        ax.add_patch(Circle((x, y), radius[g], facecolor=GAIT_COLORS[g] if used else "none",
                            edgecolor=GAIT_COLORS[g] if used else "0.6", lw=1.2, alpha=0.9, zorder=3, gid=g))
        ty = y + (radius[g] + 0.2) * (1 if y > 0 else -1)
        ax.text(x, ty, f"{g}\n{share:.1f} % ({stats.gaits[g]})", ha="center", va="bottom" if y > 0 else "top",
                fontsize=10, fontweight="bold", color=GAIT_COLORS[g] if used else "0.5", zorder=5)
    for a in GAITS:
        for b in GAITS:
            n = stats.transitions[a][b]
            if n == 0:
                continue
            width = MIN_WIDTH + (MAX_WIDTH - MIN_WIDTH) * n / max(pairs, 1)
            color = GAIT_COLORS[a]
            label = f"{pct[a][b]:.1f} %"
            if a == b:
                _self_loop(ax, a, radius[a], width, color, label)
                continue
            (x0, y0), (x1, y1) = POSITIONS[a], POSITIONS[b]
            d = np.array([x1 - x0, y1 - y0])
            u = d / np.linalg.norm(d)
            perp = np.array([-u[1], u[0]])
            off = 0.09 * perp  # two directions of one pair side by side
            p0 = np.array([x0, y0]) + u * (radius[a] + 0.06) + off
            p1 = np.array([x1, y1]) - u * (radius[b] + 0.06) + off
            _arrow(ax, p0, p1, width, color)
            mid = p0 + 0.3 * (p1 - p0) + 0.13 * perp  # near the source: crossing diagonals stay apart
            angle = math.degrees(math.atan2(u[1], u[0]))
            if angle > 90 or angle < -90:
                angle -= 180
            ax.text(mid[0], mid[1], label, ha="center", va="center", fontsize=8.5, color=color, rotation=angle,
                    rotation_mode="anchor", zorder=4, bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
    ax.set_xlim(-2.9, 2.9)
    ax.set_ylim(-2.15, 2.15)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title if title is not None else f"{stats.recording}: gait usage and transitions ({stats.strides} strides)",
                 fontsize=11)
    ax.text(0.5, -0.01, "node area: share of strides;  arrow width: share of consecutive-stride pairs;\n"
            "arrow label: % of the source gait's strides followed by the target gait",
            transform=ax.transAxes, ha="center", va="top", fontsize=7, color="0.35")
    return ax


def _self_loop(ax: Axes, gait: str, r: float, width: float, color: str, label: str) -> None:
    """A teardrop loop on the node's outer side (left nodes left, right nodes right)."""
    x, y = POSITIONS[gait]
    out = math.copysign(1.0, x)
    c = np.array([x, y])
    rot = 0.0 if out > 0 else math.pi
    chord = 0.22 + 0.035 * width  # data units; a thick loop needs room for its head
    half = math.asin(min(0.85, 0.5 * chord / (r + 0.03)))
    p0 = c + (r + 0.03) * np.array([math.cos(rot + half), math.sin(rot + half)])
    p1 = c + (r + 0.03) * np.array([math.cos(rot - half), math.sin(rot - half)])
    _arrow(ax, p0, p1, width, color, rad=-2.4)
    lp = c + np.array([out * (r + 0.03 + 1.2 * 2 * (r + 0.03) * math.sin(half) + 0.08), 0.0])
    ax.text(lp[0], lp[1], label, ha="left" if out > 0 else "right", va="center", fontsize=8.5, color=color, zorder=4,
            bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))


def _arrow(ax: Axes, p0: np.ndarray, p1: np.ndarray, width: float, color: str, rad: float = 0.0) -> None:
    """A filled arrow of shaft width ``width`` points from ``p0`` to ``p1`` (no stroke, so heads stay sharp)."""
    from matplotlib.patches import FancyArrowPatch

    style = f"simple,head_length={1.1 * width + 7:.2f},head_width={1.6 * width + 7:.2f},tail_width={width:.2f}"
    ax.add_patch(FancyArrowPatch(tuple(p0), tuple(p1), arrowstyle=style, connectionstyle=f"arc3,rad={rad}",
                                 mutation_scale=1.0, lw=0, facecolor=color, alpha=0.85, zorder=2, shrinkA=0, shrinkB=0))
