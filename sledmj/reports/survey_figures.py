"""The survey's figures from its result files: the per-type distributions of ``Delta k_swing`` with
their intervals, and the fitted parameters along the recording with the gait ribbon.

``python -m sledmj.reports.survey_figures RESULTS_DIR OUT_DIR [--against SHORTER_DIR]`` redraws
them from a finished survey folder (also written by ``python -m sledmj.survey ... --report DIR``);
only usable windows (:func:`sledmj.survey.stats.usable`) are drawn. ``--against`` adds, for long
windows, ``agreement.png``: each interior boundary's swapped-pair contrast against the shorter
survey's at the same boundary (every long window drawn, usable or not; its R2_w in the legend).
Files are written atomically.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sledmj.atomic import atomic_write

LIMBS = ("LH", "LF", "RF", "RH")
#: Interior boundaries of a long window drawn filled in ``agreement.png`` (the rest hollow).
EARLY = 3
#: Parameters drawn along the recording: (name, label).
ALONG = (("k", "leg stiffness k\n(m g / l0)"), ("k_r", "hind/fore\nratio k_r"), ("k_t", "tugline k_t\n(m g / l0)"),
         ("l_t", "tugline rest\nlength l_t (l0)"), ("M_L", "load mass\nM_L (m)"), ("mu", "load friction mu"))


def load_results(folder: str | Path) -> list[dict[str, Any]]:
    """Every window result in ``folder`` (not its ``profiles/``), sorted by first stride."""
    out = []
    for p in sorted(Path(folder).glob("*.json")):
        if p.name.endswith(".error.json"):
            continue
        try:
            r = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if str(r.get("format", "")).startswith("sledmj-survey-window"):
            out.append(r)
    return sorted(out, key=lambda r: r["first_stride"])


def load_profiles(folder: str | Path) -> dict[tuple[str, str], list[float] | None]:
    """``{(window key, pair): interval or None}`` of ``folder/profiles/*.json``."""
    out: dict[tuple[str, str], list[float] | None] = {}
    for p in sorted((Path(folder) / "profiles").glob("*.json")):
        try:
            r = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if "window" in r and "pair" in r:
            out[(r["window"], r["pair"])] = r.get("interval")
    return out


def dk_rows(results: Sequence[dict[str, Any]], profiles: dict | None = None) -> dict[str, list[dict[str, Any]]]:
    """Per limb and per pair (``hind``, ``fore``): one row per usable window at its tested boundary."""
    from sledmj.survey.stats import usable

    profiles = profiles or {}
    out: dict[str, list[dict[str, Any]]] = {k: [] for k in (*LIMBS, "hind", "fore")}
    for r in results:
        if not usable(r)[0]:
            continue
        bd = r["uncertainty"]["boundaries"][r["boundary"]]
        for k in LIMBS:
            q = bd["delta_k_swing"][k]
            out[k].append({"x": r["boundary_stride"], "type": r["transition"], "value": q["value"], "ci": q["ci"]})
        for pair in ("hind", "fore"):
            q = bd["pairs"][pair]
            out[pair].append({"key": r["key"], "x": r["boundary_stride"], "type": r["transition"], "value": q["value"],
                              "ci": q["ci"], "profile": profiles.get((r["key"], pair))})
    return out


def param_rows(results: Sequence[dict[str, Any]], name: str) -> list[dict[str, Any]]:
    from sledmj.survey.stats import usable

    rows = []
    for r in results:
        q = r["uncertainty"]["parameters"].get(name)
        if q is None or not usable(r)[0]:
            continue
        rows.append({"x": r["boundary_stride"], "type": r["transition"], "value": q["value"], "ci": q["ci"],
                     "gait": r["gaits"][r["boundary"]]})
    return rows


def _ylim(rows: Sequence[dict[str, Any]]) -> tuple[float, float]:
    v = np.array([r["value"] for r in rows if r["value"] is not None], dtype=float)
    if v.size == 0:
        return (-1.0, 1.0)
    lo, hi = np.percentile(v, [1, 99])
    pad = max(0.6 * (hi - lo), 2.0)
    return float(lo - pad), float(hi + pad)


def by_type_figure(results: Sequence[dict[str, Any]], profiles: dict | None = None, *, title: str = ""):
    """The per-type figure: four limb panels (Laplace intervals) and the two pair contrasts
    (Laplace, and the profile interval where one was computed)."""
    from sledmj.figures.style import new_figure
    from sledmj.figures.survey import delta_k_by_type, type_order

    rows = dk_rows(results, profiles)
    order = type_order([r["type"] for r in rows["LH"]])
    fig, axes = new_figure(14.0, 8.5, 2, 4)
    fig.get_layout_engine().set(h_pad=0.12)
    for ax, k in zip(axes[0], LIMBS):
        delta_k_by_type(ax, rows[k], label=f"Δk_swing {k}", order=order, ylim=_ylim(rows[k]))
    gs = axes[1, 0].get_gridspec()
    for ax in axes[1]:
        ax.remove()
    for j, pair in enumerate(("hind", "fore")):
        ax = fig.add_subplot(gs[1, 2 * j: 2 * j + 2])
        delta_k_by_type(ax, rows[pair], label=f"{pair} contrast {'LH - RH' if pair == 'hind' else 'LF - RF'}",
                        order=order, ylim=_ylim(rows[pair]))
    n = len(rows["LH"])
    ident = sum(1 for k in LIMBS for r in rows[k] if r["ci"] is not None)
    prof = sum(1 for p in ("hind", "fore") for r in rows[p] if r.get("profile") is not None)
    fig.suptitle(f"{title}: Δk_swing at each tested boundary, {n} usable windows (left of the dashed line: gait "
                 f"changes, coloured by the gait entered; right: same-gait controls; black line: median).\nFilled, "
                 f"with bar: 95 % Laplace interval ({ident} of {4 * n} limb values identifiable; bars leaving a panel "
                 f"are wider than it); hollow: not identifiable; thick grey bar: 95 % profile interval ({prof} "
                 f"windows' pair contrasts)", fontsize=8.5)
    return fig


def along_figure(results: Sequence[dict[str, Any]], *, title: str = ""):
    """The fitted parameters of every usable window along the recording, over the gait ribbon."""
    from sledmj.figures.style import new_figure
    from sledmj.figures.survey import along_recording, gait_ribbon

    fig, axes = new_figure(13.0, 1.55 * len(ALONG) + 1.2, len(ALONG) + 1, 1, sharex=True,
                           gridspec_kw={"height_ratios": [3] * len(ALONG) + [0.5]})
    for ax, (name, label) in zip(axes[:-1], ALONG):
        along_recording(ax, param_rows(results, name), label=label)
    strides = {}
    for r in results:
        for i, g in zip(r["strides"], r["gaits"]):
            strides.setdefault(i, g)
    gait_ribbon(axes[-1], sorted(strides.items()))
    axes[-1].set_xlabel("stride (a window is drawn at the stride before its tested boundary)")
    fig.suptitle(f"{title}: fitted parameters of each usable window, coloured by the gait whose fit it started "
                 f"from.\nFilled, with bar: 95 % Laplace interval (bars leaving a panel are wider than it); hollow: "
                 f"not identifiable (mostly: its 95 % interval is wider than the parameter's bounds)", fontsize=9)
    return fig


def agreement_rows(long_results: Sequence[dict[str, Any]], short_dir: str | Path) -> list[dict[str, Any]]:
    """Per interior boundary ``b >= 1`` of each long window, and each pair whose touchdown order
    swaps there: the long window's contrast against the shorter window's (``short_dir``, the
    window whose tested boundary is the same stride boundary)."""
    from sledmj.survey.chain import shorter_key
    from sledmj.survey.profile import swapped_pairs

    short_dir = Path(short_dir)
    rows = []
    for r in long_results:
        for bd in r["uncertainty"]["boundaries"][1:]:
            at = r["first_stride"] + bd["boundary"]
            found = None
            for m in range(len(r["strides"]) - 1, 2, -1):
                p = short_dir / f"{shorter_key(r['key'], at - 1, m)}.json"
                if p.is_file():
                    found = json.loads(p.read_text())
                    break
            if found is None:
                continue
            sb = found["uncertainty"]["boundaries"][found["boundary"]]
            for pair in swapped_pairs(found["transition"]):
                rows.append({"window": r["key"], "boundary": bd["boundary"], "stride": at, "type": found["transition"],
                             "pair": pair, "long": bd["pairs"][pair]["value"], "short": sb["pairs"][pair]["value"],
                             "long_R2_w": r["R2_w"], "short_R2_w": found["R2_w"]})
    return rows


def agreement_figure(rows: Sequence[dict[str, Any]], *, title: str = ""):
    """The long windows' swapped-pair contrasts against the shorter windows' at the same boundary."""
    from sledmj.figures.style import new_figure

    fig, ax = new_figure(6.5, 6.0)
    wins = sorted({r["window"] for r in rows})
    cmap = __import__("matplotlib").colormaps["tab10"]
    lim = max([8.0] + [min(abs(v), 40.0) for r in rows for v in (r["long"], r["short"])]) * 1.1
    ax.plot([-lim, lim], [-lim, lim], color="0.7", lw=0.8)
    ax.axhline(0, color="0.85", lw=0.8)
    ax.axvline(0, color="0.85", lw=0.8)
    for k, w in enumerate(wins):
        mine = [r for r in rows if r["window"] == w]
        c = cmap(k % 10)
        for early in (True, False):
            part = [r for r in mine if (r["boundary"] <= EARLY) == early]
            ax.plot([r["short"] for r in part], [np.clip(r["long"], -lim, lim) for r in part], "o", color=c, ms=5,
                    mfc=c if early else "none", label=f"{w} (R2_w {mine[0]['long_R2_w']:.2f})" if early else None)
        for r in mine:
            ax.annotate(f"{r['type']} {r['pair']}", (r["short"], float(np.clip(r["long"], -lim, lim))), fontsize=5.5,
                        xytext=(3, 2), textcoords="offset points", color=cmap(k % 10))
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("three-stride window: swapped-pair contrast of Δk_swing")
    ax.set_ylabel(f"long window, same boundary (clipped to the panel)\nfilled: its boundaries 1-{EARLY}; "
                  f"hollow: later ones")
    ax.legend(fontsize=6.5, loc="upper left")
    ax.set_title(title, fontsize=8.5)
    return fig


def write_agreement(long_results: Sequence[dict[str, Any]], short_dir: str | Path, folder: str | Path) -> list[Path]:
    """``agreement.png`` in ``folder`` (nothing when no boundary has a shorter window to compare)."""
    rows = agreement_rows(long_results, short_dir)
    if not rows:
        return []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    agree = sum(1 for r in rows if r["long"] * r["short"] > 0)
    fig = agreement_figure(rows, title=f"Long windows against {Path(short_dir).name} at the same boundaries: "
                                       f"same sign in {agree} of {len(rows)}")
    return [atomic_write(folder / "agreement.png", lambda p: fig.savefig(p, dpi=130, format="png"))]


def write(results: Sequence[dict[str, Any]], folder: str | Path, *, profiles: dict | None = None,
          title: str = "") -> list[Path]:
    """``delta_k_by_type.png`` and ``parameters_along.png`` in ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    if not results:
        return out
    for stem, fig in (("delta_k_by_type", by_type_figure(results, profiles, title=title)),
                      ("parameters_along", along_figure(results, title=title))):
        out.append(atomic_write(folder / f"{stem}.png", lambda p, f=fig: f.savefig(p, dpi=110, format="png")))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    against = None
    if len(args) == 4 and args[2] == "--against":
        against = Path(args[3])
        args = args[:2]
        if not against.is_dir():
            print(f"error: --against {against}: no such folder", file=sys.stderr)
            return 2
    if len(args) != 2:
        print("usage: python -m sledmj.reports.survey_figures RESULTS_DIR OUT_DIR [--against SHORTER_DIR]",
              file=sys.stderr)
        return 2
    src, dst = Path(args[0]), Path(args[1])
    if not src.is_dir():
        print(f"error: {src}: no such folder", file=sys.stderr)
        return 2
    results = load_results(src)
    if not results:
        print(f"error: {src}: no survey window results", file=sys.stderr)
        return 2
    paths = write(results, dst, profiles=load_profiles(src), title=f"{results[0]['recording']}, {src.name}")
    if against is not None:
        paths += write_agreement(results, against, dst)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
