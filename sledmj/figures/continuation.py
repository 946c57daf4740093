"""A continued branch: the spectral radius along the parameter, with its special points."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from sledmj.figures.style import GAIT_COLORS, new_axes

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Marker of each kind of special point.
MARKERS = {"fold": ("D", "black"), "multiplier_plus_one": ("^", "C3"), "period_doubling": ("v", "C0"),
           "neimark_sacker": ("o", "C2")}


def branch_plot(branches: Sequence[Mapping[str, Any]], *, ax: "Axes | None" = None, title: str = "") -> "Axes":
    """Draw ``branches`` (``branch.json`` documents, :func:`sledmj.continuation.branch.run_branch`)
    as spectral radius per stride against the parameter, in the gait's colour (dashed: an n-stride
    branch, :func:`sledmj.continuation.switch.run_doubled`, drawn with its map's radius to the
    power 1/n, so that it meets its one-stride branch at the period doubling), the special points marked,
    the unit radius as the stability line and each branch's end reason at its last point."""
    ax = ax if ax is not None else new_axes(7.0, 4.5)
    seen: set[str] = set()
    for b in branches:
        pts = b["points"]
        lam = np.array([p["value"] for p in pts], dtype=float)
        rho = np.array([np.nan if p["spectral_radius"] is None else p["spectral_radius"] for p in pts], dtype=float)
        n = int(b.get("strides", 1))
        rho = rho ** (1.0 / n)  # per stride: an n-stride map's radius is the n-th power of a stride's growth
        key = f"{b['gait']}x{n}"
        ax.plot(lam, rho, "-" if n == 1 else "--", color=GAIT_COLORS.get(b["gait"], "0.3"), lw=1.5,
                label=None if key in seen else f"{b['gait']} branch" + ("" if n == 1 else f" ({n} strides)"))
        seen.add(key)
        for e in b["events"]:
            marker, colour = MARKERS.get(e["kind"], ("x", "0.3"))
            k = int(np.argmin(np.abs(lam - e["value"])))
            ax.scatter([e["value"]], [rho[k]], marker=marker, color=colour, s=36, zorder=3,
                       label=None if e["kind"] in seen else e["kind"].replace("_", " "))
            seen.add(e["kind"])
        if pts:
            reason = b["reason"].split(":")[0] if b["reason"].startswith("not admissible") else b["reason"]
            ax.annotate(reason, (lam[-1], rho[-1]), fontsize="x-small", xytext=(4, 4), textcoords="offset points")
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--", label="spectral radius 1")
    ax.set_xlabel(branches[0]["param"] if branches else "parameter")
    ax.set_ylabel("spectral radius per stride")
    ax.legend(fontsize="small", frameon=False)
    if title:
        ax.set_title(title)
    return ax
