"""Figures of a fit: experiment against simulation, and the sensitivity of a transition fit.

* :func:`plot_footfall_comparison` -- per limb, the template's mean stance (light bar, SD
  whiskers at touchdown and liftoff) above the simulated stance (solid bar);
* :func:`plot_tension_comparison` -- simulated tugline tension against the experimental mean
  with its SD band;
* :func:`plot_swing_rates` -- each leg's angular velocity while it swings;
* :func:`plot_sensitivity` -- cost change against each leg's perturbed Delta k_swing;
* :func:`fit_figure` -- the first three, stacked, for one case.

Time is in stride fractions (stride ``n`` spans ``[n, n + 1]``). Every ``plot_*`` helper takes
``ax=None``, draws into it (a new Agg axes when None) and returns it; the ``*_figure`` functions
take ``fig=None`` the same way and return the figure. Nothing here imports pyplot or shows a
window. Limb colours are :data:`sledmj.figures.style.LIMB_COLORS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from sledmj.figures.style import LIMB_COLORS, LIMB_ORDER, new_axes, new_figure
from sledmj.model import LEG_TO_LIMB, LEGS, Trajectory
from sledmj.model import layout as L

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sledmj.fit.scores import Target



def _strip_spines(ax: "Axes", keep_left: bool = True) -> None:
    for side in ("top", "right") if keep_left else ("top", "right", "left"):
        ax.spines[side].set_visible(False)


def _stride_lines(ax: "Axes", n: int) -> None:
    for k in range(1, n):
        ax.axvline(k, color="0.55", lw=0.8, ls=":")


def _spans(td: float, lo: float, offset: float) -> list[tuple[float, float]]:
    """Stance spans of one leg inside its stride ``[offset, offset + 1]`` (a wrapped stance splits)."""
    td, lo = td % 1.0, lo % 1.0
    if lo >= td:
        return [(offset + td, lo - td)]
    return [(offset + td, 1.0 - td), (offset, lo)]


def plot_footfall_comparison(target: "Target", traj: Trajectory, *, timing_sd: np.ndarray | None = None,
                             ax: "Axes | None" = None) -> "Axes":
    """Template stance (light, SD whiskers) above the simulated stance (solid), per limb."""
    ax = ax if ax is not None else new_axes(7.0, 2.6)
    n = target.n_strides
    sim = traj.schedule.normalised_timing()[:n]
    sd = timing_sd if timing_sd is not None else target.timing_sd
    sd = None if sd is None else np.atleast_2d(sd).reshape(n, 8)
    for row, limb in enumerate(LIMB_ORDER):
        y = len(LIMB_ORDER) - 1 - row
        c = LIMB_COLORS[limb]
        for s in range(n):
            td, lo = target.timing[s, 2 * row], target.timing[s, 2 * row + 1]
            ax.broken_barh(_spans(td, lo, s), (y + 0.02, 0.36), facecolors=c, alpha=0.35, edgecolor=c, lw=0.6)
            if sd is not None:
                ax.errorbar([s + td % 1.0, s + lo % 1.0], [y + 0.2, y + 0.2], xerr=[sd[s, 2 * row], sd[s, 2 * row + 1]],
                            fmt="none", ecolor="0.15", elinewidth=0.9, capsize=2.5)
            ax.broken_barh(_spans(sim[s, 2 * row], sim[s, 2 * row + 1], s), (y - 0.38, 0.36), facecolors=c,
                           edgecolor="none")
    _stride_lines(ax, n)
    ax.set_yticks(range(4), list(reversed(LIMB_ORDER)))
    for label in ax.get_yticklabels():
        label.set_color(LIMB_COLORS[label.get_text()])
        label.set_fontweight("bold")
    ax.set_xlim(0.0, float(n))
    ax.set_ylim(-0.55, 3.55)
    ax.tick_params(axis="y", length=0)
    ax.set_xlabel("stride fraction")
    ax.set_title("footfalls: experiment (light, mean ± SD) above simulation (solid)", fontsize=9, loc="left")
    _strip_spines(ax, keep_left=False)
    return ax


def _sim_tension(traj: Trajectory, target: "Target", points: int = 201) -> tuple[np.ndarray, np.ndarray]:
    xs, fs = [], []
    for s in range(target.n_strides):
        u = np.linspace(0.0, 1.0, points)
        t = traj.stride_start[s] + u * traj.events[s, L.T_STRIDE]
        xs.append(s + u)
        fs.append(traj.tension_at(t))
    return np.concatenate(xs), np.concatenate(fs)


def plot_tension_comparison(target: "Target", traj: Trajectory, *, ax: "Axes | None" = None,
                            label: str = "simulation") -> "Axes":
    """Experimental mean tension with its SD band against the simulated tension."""
    ax = ax if ax is not None else new_axes(7.0, 2.4)
    n = target.n_strides
    for s in range(n):
        g = np.asarray(target.grids[s]) + s
        f = np.asarray(target.force[s])
        ax.plot(g, f, color="0.2", lw=1.4, label="experiment (mean ± SD)" if s == 0 else None)
        if target.force_sd is not None:
            sd = np.asarray(target.force_sd[s])
            ax.fill_between(g, f - sd, f + sd, color="0.6", alpha=0.35, lw=0)
    x, f = _sim_tension(traj, target)
    ax.plot(x, f, color="#CC3311", lw=1.5, label=label)
    ax.axhline(0.0, color="0.7", lw=0.6)
    _stride_lines(ax, n)
    ax.set_xlim(0.0, float(n))
    ax.set_ylabel("tension (m g)")
    ax.set_xlabel("stride fraction")
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    _strip_spines(ax)
    return ax


def plot_swing_rates(traj: Trajectory, *, n_strides: int | None = None, ax: "Axes | None" = None,
                     points: int = 600) -> "Axes":
    """Angular velocity of each leg while it swings (stance masked), against stride fraction."""
    ax = ax if ax is not None else new_axes(7.0, 2.4)
    n = n_strides or traj.n_strides
    for s in range(n):
        u = np.linspace(0.0, 1.0, points // n)
        t = traj.stride_start[s] + u * traj.events[s, L.T_STRIDE]
        if traj.dense is not None and hasattr(traj.dense, "stance"):
            y = traj.dense(t)
            st = traj.dense.stance(t)
        else:
            y = traj.sample(t)
            k = np.clip(np.searchsorted(traj.t, t), 0, traj.t.size - 1)
            st = traj.stance[k]
        for j, leg in enumerate(LEGS):
            w = np.where(st[:, j], np.nan, y[:, L.DALPHA[j]])
            ax.plot(s + u, w, color=LIMB_COLORS[LEG_TO_LIMB[leg]], lw=1.3, label=LEG_TO_LIMB[leg] if s == 0 else None)
    _stride_lines(ax, n)
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_xlim(0.0, float(n))
    ax.set_ylabel("swing rate dα/dt (√(g/l0))")
    ax.set_xlabel("stride fraction")
    handles, labels = ax.get_legend_handles_labels()
    order = [labels.index(l) for l in LIMB_ORDER if l in labels]
    ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=8, ncol=4, frameon=False,
              loc="lower left", bbox_to_anchor=(0.0, 0.98), borderaxespad=0.0, handlelength=1.5)
    _strip_spines(ax)
    return ax


def fit_figure(target: "Target", traj: Trajectory, *, title: str = "", timing_sd: np.ndarray | None = None,
               scores: Mapping[str, float] | None = None, fig: "Figure | None" = None) -> "Figure":
    """Footfalls, tension and swing rates of one fitted case, stacked in ``fig`` (a new figure when None)."""
    n = target.n_strides
    grid = {"sharex": True, "gridspec_kw": {"height_ratios": [1.15, 1.0, 1.0]}}
    if fig is None:
        fig, axes = new_figure(6.4 if n == 1 else 8.0, 6.6, 3, 1, **grid)
    else:
        axes = fig.subplots(3, 1, **grid)
    plot_footfall_comparison(target, traj, timing_sd=timing_sd, ax=axes[0])
    plot_tension_comparison(target, traj, ax=axes[1])
    plot_swing_rates(traj, n_strides=n, ax=axes[2])
    for ax in axes[:2]:
        ax.set_xlabel("")
    if scores:
        title = f"{title}   R²_T {scores['R2_T']:.3f}  R²_F {scores['R2_F']:.3f}  R²_D {scores['R2_D']:.3f}"
    fig.suptitle(title, fontsize=10)
    return fig


def plot_sensitivity(sens: Mapping[str, Any], *, relative: bool = False, ax: "Axes | None" = None) -> "Axes":
    """Cost change against the perturbation of each leg's Delta k_swing (``sens``: a sensitivity dict).

    ``sens`` holds ``percent`` (the perturbations, %) and per limb ``cost_change`` (absolute) and
    ``relative_change`` (fraction of the fitted cost) under ``legs[limb]``; ``None`` entries
    (points of a consistent scan that could not be projected) are gaps.
    """
    ax = ax if ax is not None else new_axes(4.0, 2.8)
    p = np.asarray(sens["percent"], dtype=float)
    key = "relative_change" if relative else "cost_change"
    for limb in LIMB_ORDER:
        leg = sens["legs"].get(limb)
        if leg is None:
            continue
        y = np.array([np.nan if v is None else v for v in leg[key]], dtype=float) * (100.0 if relative else 1.0)
        ax.plot(p, y, color=LIMB_COLORS[limb], lw=1.6, marker="o", ms=2.2, label=f"{limb} (Δk {leg['delta']:+.1f})")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.axvline(0.0, color="0.7", lw=0.6)
    ax.set_xlabel("perturbation of Δk_swing (%)")
    ax.set_ylabel("cost change (%)" if relative else "cost change")
    ax.set_yscale("symlog", linthresh=1e-4 if not relative else 1e-2)
    lows = [np.nanmin(np.array([np.nan if v is None else v for v in sens["legs"][l][key]], dtype=float))
            for l in sens["legs"]]
    if lows and min(lows) >= 0.0:  # a minimum: every change is a rise
        ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=7.5, frameon=False)
    _strip_spines(ax)
    return ax


def sensitivity_figure(sens: Mapping[str, Any], *, title: str = "", fig: "Figure | None" = None) -> "Figure":
    """Absolute and relative cost change side by side, in ``fig`` (a new figure when None)."""
    if fig is None:
        fig, axes = new_figure(8.0, 3.0, 1, 2)
    else:
        axes = fig.subplots(1, 2)
    plot_sensitivity(sens, relative=False, ax=axes[0])
    plot_sensitivity(sens, relative=True, ax=axes[1])
    axes[0].set_title("absolute", fontsize=9, loc="left")
    axes[1].set_title("relative to the fitted cost", fontsize=9, loc="left")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


__all__ = ["fit_figure", "plot_footfall_comparison", "plot_sensitivity", "plot_swing_rates",
           "plot_tension_comparison", "sensitivity_figure"]
