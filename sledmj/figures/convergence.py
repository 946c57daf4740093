"""The MuJoCo convergence study: event and force error against foot mass, one line per timestep."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes


def plot_convergence(rows: Sequence[dict[str, float]], axes: "Sequence[Axes] | None" = None, *,
                     event_target: float | None = None, force_r2_target: float | None = None,
                     title: str = "") -> "Sequence[Axes]":
    """Draw the rows of :func:`sledmj.validation.report.convergence` into two axes (new ones on
    an Agg-canvas figure when None): the largest event error (fraction of a stride) and 1 - R^2
    of the tugline tension, log-log against the foot mass; dashed lines at the targets if given.
    Returns the axes."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    if axes is None:
        fig = Figure(figsize=(9.0, 3.6), layout="constrained")
        axes = fig.subplots(1, 2)
    fig = axes[0].figure
    dts = sorted({r["timestep"] for r in rows}, reverse=True)
    colors = colormaps["viridis"](np.linspace(0.0, 0.85, len(dts)))
    for dt, col in zip(dts, colors):
        sel = sorted((r for r in rows if r["timestep"] == dt), key=lambda r: r["foot_mass"])
        mf = [r["foot_mass"] for r in sel]
        axes[0].loglog(mf, [r["event_error_max"] for r in sel], "o-", color=col, label=f"dt = {dt:g}")
        axes[1].loglog(mf, [1.0 - r["force_r2"] for r in sel], "o-", color=col, label=f"dt = {dt:g}")
    targets = []
    if event_target is not None:
        targets.append((axes[0], event_target, f"target {100 * event_target:g} %"))
    if force_r2_target is not None:
        targets.append((axes[1], 1.0 - force_r2_target, f"target R$^2$ = {force_r2_target:g}"))
    for ax, y, label in targets:
        ax.axhline(y, color="0.4", ls="--", lw=1)
        ax.text(1.1e-4, y * 1.1, label, color="0.3", fontsize=8)
        ax.set_ylim(top=max(ax.get_ylim()[1], 2.5 * y))  # room for the target label
    axes[0].set_ylabel("max touchdown/liftoff error [stride]")
    axes[1].set_ylabel("1 - R$^2$ of tugline tension")
    for ax in axes:
        ax.set_xlabel("foot mass [torso mass]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return axes
