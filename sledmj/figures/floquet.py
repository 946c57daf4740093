"""Floquet multipliers in the complex plane against the unit circle."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from sledmj.figures.style import GAIT_COLORS, new_axes

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def multipliers_plot(multipliers: Mapping[str, Sequence[complex]], *, neutral: Mapping[str, int] | None = None,
                     ax: "Axes | None" = None, title: str = "") -> "Axes":
    """Draw each named set of multipliers (e.g. one per gallop) with the unit circle; returns ``ax``.

    A name that is a gait label takes that gait's colour. ``neutral`` marks, per name, the index
    of the multiplier taken as the neutral family direction (drawn hollow).
    """
    ax = ax if ax is not None else new_axes(6.0, 6.0)
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    ax.plot(np.cos(th), np.sin(th), color="0.4", lw=1.0, label="unit circle")
    ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    ax.axvline(0.0, color="0.85", lw=0.6, zorder=0)
    radius = 1.0
    marked = False
    for k, (name, mult) in enumerate(multipliers.items()):
        z = np.asarray(mult, dtype=complex)
        colour = next((c for g, c in GAIT_COLORS.items() if g in name), f"C{k}")
        mask = np.ones(z.size, dtype=bool)
        n = (neutral or {}).get(name, -1)
        if n >= 0:
            mask[n] = False
            ax.scatter(z[n].real, z[n].imag, s=60, facecolors="none", edgecolors=colour, zorder=3,
                       label=None if marked else "hollow: the neutral +1 (a family of orbits)")
            marked = True
        rho = float(np.abs(z[mask]).max()) if mask.any() else 0.0
        ax.scatter(z[mask].real, z[mask].imag, s=24, color=colour, zorder=3, label=f"{name} (rho {rho:.2f})")
        radius = max(radius, float(np.abs(z).max()))
    lim = 1.1 * radius
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.legend(loc="upper left", fontsize="small", frameon=False)
    if title:
        ax.set_title(title)
    return ax


def tradeoff_plot(curves: Mapping[str, Mapping[str, Sequence[tuple[float, float]]]], *, ax: "Axes | None" = None,
                  score: str = "R2_w", title: str = "") -> "Axes":
    """The score of periodic fits against their spectral radius, one colour per gallop; returns ``ax``.

    ``curves[gallop][kind]`` is a list of ``(rho, score)``: kind ``"committed"`` (a star),
    ``"margin"`` (the stability-margin runs, filled dots joined in order) and ``"optima"`` (refits
    without the margin, hollow). The unit radius, where a gallop would become stable, is a dashed line.
    """
    ax = ax if ax is not None else new_axes(7.0, 5.0)
    for k, (name, kinds) in enumerate(curves.items()):
        colour = f"C{k}"
        for kind, pts in kinds.items():
            if not pts:
                continue
            r, s = np.asarray(pts, dtype=float).T
            if kind == "committed":
                ax.scatter(r, s, marker="*", s=160, color=colour, zorder=4, label=f"{name} (committed)")
            elif kind == "margin":
                ax.plot(r, s, "o-", ms=4, lw=0.8, color=colour, zorder=3, label=f"{name}: with the margin")
            else:
                ax.scatter(r, s, s=30, facecolors="none", edgecolors=colour, zorder=2, label=None)
    ax.axvline(1.0, color="0.3", ls="--", lw=1.0, label="rho = 1 (stable to the left)")
    ax.set_xlabel("spectral radius of the apex return map")
    ax.set_ylabel(score)
    ax.legend(loc="lower right", fontsize="x-small", frameon=False)
    if title:
        ax.set_title(title)
    return ax
