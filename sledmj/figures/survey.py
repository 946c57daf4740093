"""Figures of the survey (pure plotting: axes in, axes out; the data come as plain rows).

- :func:`delta_k_by_type`: per boundary type (each gait change type, then the same-gait
  controls), every occurrence's ``Delta k_swing`` of one limb or pair contrast with its 95 %
  interval (Laplace where the window determines it; where it does not, a hollow marker and no
  bar; a profile interval, where one was computed, as a thick grey bar behind it).
- :func:`along_recording`: a fitted parameter of every window along the recording, with its
  Laplace interval where identifiable, coloured by the gait its fit started from.
- :func:`gait_ribbon`: the recorded gait of every stride as a coloured band.

Rows (:mod:`sledmj.reports.survey_figures` builds them from the result files) are dicts with
``x`` (boundary stride), ``type`` (``"A->B"``), ``value``, ``ci`` (``[lo, hi]`` or None) and,
for contrasts, ``profile`` (``[lo, hi]`` or None).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sledmj.figures.style import GAIT_COLORS


def type_order(types: Sequence[str]) -> list[str]:
    """Gait changes first (by count, most frequent first), then the same-gait controls."""
    from collections import Counter

    c = Counter(types)
    changes = sorted((t for t in c if t.split("->")[0] != t.split("->")[1]), key=lambda t: (-c[t], t))
    controls = sorted((t for t in c if t.split("->")[0] == t.split("->")[1]), key=lambda t: (-c[t], t))
    return changes + controls


def delta_k_by_type(ax, rows: Sequence[dict[str, Any]], *, label: str, order: Sequence[str] | None = None,
                    ylim: tuple[float, float] | None = None, seed: int = 0):
    """One panel: ``rows`` grouped by ``type`` along x (jittered), each with its interval."""
    order = list(order) if order is not None else type_order([r["type"] for r in rows])
    pos = {t: i for i, t in enumerate(order)}
    rng = np.random.default_rng(seed)
    for r in rows:
        if r["type"] not in pos or r["value"] is None:
            continue
        a, b = r["type"].split("->")
        change = a != b
        x = pos[r["type"]] + rng.uniform(-0.28, 0.28)
        colour = GAIT_COLORS.get(b, "0.4") if change else "0.55"
        prof = r.get("profile")
        if prof is not None:
            lo, hi = prof
            ax.plot([x, x], [lo, hi], color="0.75", lw=3.0, solid_capstyle="butt", zorder=1)
        if r.get("ci") is not None:
            lo, hi = r["ci"]
            ax.plot([x, x], [lo, hi], color=colour, lw=0.7, alpha=0.45, zorder=2)
            ax.plot([x], [r["value"]], "o", ms=3.5, color=colour, zorder=3)
        else:
            ax.plot([x], [r["value"]], "o", ms=3.5, mfc="none", mec=colour, mew=0.8, zorder=2)
    for t, i in pos.items():
        vals = [r["value"] for r in rows if r["type"] == t and r["value"] is not None]
        if vals:
            m = float(np.median(vals))
            ax.plot([i - 0.38, i + 0.38], [m, m], color="k", lw=1.4, zorder=4)
    n_split = sum(1 for t in order if t.split("->")[0] != t.split("->")[1])
    if 0 < n_split < len(order):
        ax.axvline(n_split - 0.5, color="0.3", lw=0.8, ls="--")
    ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)
    ax.set_xticks(range(len(order)))
    counts = {t: sum(1 for r in rows if r["type"] == t and r["value"] is not None) for t in order}
    ax.set_xticklabels([f"{t}\n({counts[t]})" for t in order], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel(label)
    if ylim is not None:
        ax.set_ylim(*ylim)
    return ax


def along_recording(ax, rows: Sequence[dict[str, Any]], *, label: str, changes: Sequence[float] = ()):
    """One panel: ``value`` (and ``ci`` where given) against ``x``; a row's ``gait`` (the gait its
    fit started from) colours its marker; ``changes``: the x of the gait changes."""
    for x in changes:
        ax.axvline(x + 0.5, color="0.9", lw=0.8, zorder=0)
    xs = np.array([r["x"] for r in rows], dtype=float)
    vs = np.array([np.nan if r["value"] is None else r["value"] for r in rows], dtype=float)
    ax.plot(xs, vs, "-", color="0.75", lw=0.6, zorder=1)
    for r in rows:
        if r["value"] is None:
            continue
        c = GAIT_COLORS.get(r.get("gait", ""), "0.3")
        if r.get("ci") is not None:
            lo, hi = r["ci"]
            ax.plot([r["x"], r["x"]], [lo, hi], color=c, lw=0.6, alpha=0.6, zorder=2)
            ax.plot([r["x"]], [r["value"]], "o", ms=3.0, color=c, zorder=3)
        else:
            ax.plot([r["x"]], [r["value"]], "o", ms=3.0, mfc="none", mec=c, mew=0.7, zorder=3)
    finite = vs[np.isfinite(vs)]
    if finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        pad = 0.25 * max(hi - lo, 1e-3 * max(abs(hi), 1.0))
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel(label)
    return ax


def gait_ribbon(ax, strides: Sequence[tuple[int, str]]):
    """The recorded gait of each ``(stride index, gait)`` as a band (one colour per gait)."""
    for i, g in strides:
        ax.axvspan(i - 0.5, i + 0.5, color=GAIT_COLORS.get(g, "0.6"), lw=0)
    ax.set_yticks([])
    from matplotlib.patches import Patch

    seen = sorted({g for _, g in strides})
    ax.legend(handles=[Patch(color=GAIT_COLORS.get(g, "0.6"), label=g) for g in seen], ncol=1,
              loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=7, frameon=False)
    ax.set_ylabel("gait", rotation=0, ha="right", va="center")
    return ax
