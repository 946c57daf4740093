"""The gallops in the plane of the hind-pair swing-stiffness difference and a second parameter.

``python -m sledmj.reports.swing_map [CASE ...] [--outer NAME --outer-range A B] --out DIR
[--plot F.png] [--json]`` maps each committed single-stride gallop (default: Individual 1's four)
with :func:`sledmj.continuation.plane.run_map` (outer: by default the fore-pair difference
``k_LF - k_RF``, or any continuation parameter such as the slope ``theta_s``; inner: the hind-pair
difference ``k_LH - k_RH``; stride time pinned) and draws two panels: the points of every gallop
coloured by their spectral radius, and a wide view with the committed transition fits' changes
of the two differences drawn from the gallop they start in (that panel only for the fore-pair map).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.cli import common

DEFAULT_CASES = ("ind1-rotl", "ind1-rotr", "ind1-tranl", "ind1-tranr")
TRANSITIONS = ("ind1-rotl-tranr", "ind1-tranr-rotl", "ind1-rotl-tranl")
OUTER, INNER = "k_swing_fore_diff", "k_swing_hind_diff"


def pair_changes(delta: dict[str, float]) -> tuple[float, float]:
    """(hind, fore) change of the pair differences from a transition's per-limb Delta k_swing."""
    return delta["LH"] - delta["RH"], delta["LF"] - delta["RF"]


LABELS = {"k_swing_fore_diff": "fore-pair difference k_LF - k_RF", "k_swing_hind_diff": "hind-pair difference k_LH - k_RH",
          "theta_s": "slope theta_s [rad]", "mu": "load friction mu", "M_L": "load mass M_L"}


def map_figure(maps: Sequence[dict[str, Any]], transitions: Sequence[dict[str, Any]] = (), *, fig=None,
               outer: str = OUTER):
    """The map coloured by spectral radius, and (with ``transitions``) a wide view of their changes;
    returns the figure."""
    from sledmj.figures.style import GAIT_COLORS, new_figure

    panels = 2 if transitions else 1
    if fig is None:
        fig, axes = new_figure(6.5 * panels, 6.0, 1, panels)
    else:
        axes = fig.subplots(1, panels)
    zoom, wide = (axes[0], axes[1]) if panels == 2 else (axes, None)
    rho_all = np.concatenate([[p["spectral_radius"] for p in m["points"]] for m in maps]) if maps else np.ones(1)
    vmin, vmax = float(np.nanmin(rho_all)), float(np.nanmax(rho_all))
    start = {}
    for m in maps:
        h = np.array([p[INNER] for p in m["points"]])
        f = np.array([p[outer] for p in m["points"]])
        r = np.array([p["spectral_radius"] for p in m["points"]], dtype=float)
        sc = zoom.scatter(h, f, c=r, cmap="viridis", vmin=vmin, vmax=vmax, s=8, marker="o")
        zoom.scatter(h, f, s=40, facecolors="none", edgecolors=GAIT_COLORS.get(m["gait"], "0.3"), linewidths=0.3)
        start[m["gait"]] = (m["start"][INNER], m["start"][outer])
        zoom.scatter(*start[m["gait"]], marker="*", s=160, color=GAIT_COLORS.get(m["gait"], "0.3"), edgecolors="black",
                     zorder=4, label=f"{m['source']} fit ({m['gait']})")
        if wide is not None:
            wide.scatter(h, f, s=6, color=GAIT_COLORS.get(m["gait"], "0.3"), label=f"{m['gait']} (exists)")
    zoom.set_xlabel(LABELS[INNER])
    zoom.set_ylabel(LABELS.get(outer, outer))
    zoom.set_title("where each gallop exists (stride time pinned); colour: spectral radius")
    fig.colorbar(sc, ax=zoom, label="spectral radius (all > 1: unstable)")
    zoom.legend(fontsize="x-small", frameon=False, loc="upper right")
    if wide is None:
        return fig
    ends = [(0.0, 0.0)]
    for t in transitions:
        g0, g1 = t["gaits"][0], t["gaits"][1]
        x0, y0 = start.get(g0, (0.0, 0.0))
        dh, df = t["change"]
        ends += [(x0, y0), (x0 + dh, y0 + df)]
        wide.annotate("", xy=(x0 + dh, y0 + df), xytext=(x0, y0),
                      arrowprops={"arrowstyle": "->", "color": GAIT_COLORS.get(g1, "0.3"), "lw": 1.5})
        wide.annotate(f"{g0}->{g1} fit ({dh:+.1f}, {df:+.1f})", (x0 + dh, y0 + df), fontsize="small")
    xs, ys = zip(*ends)
    pad = 2.0
    wide.set_xlim(min(xs) - pad, max(xs) + 4 * pad)
    wide.set_ylim(min(ys) - pad, max(ys) + pad)
    wide.set_xlabel("hind-pair difference k_LH - k_RH")
    wide.set_ylabel("fore-pair difference k_LF - k_RF")
    wide.set_title("the committed transition fits' change of the two differences")
    wide.legend(fontsize="small", frameon=False)
    return fig


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.reports.swing_map", "Map gallops in the plane of the pair swing-stiffness differences.")
    p.add_argument("cases", nargs="*", default=list(DEFAULT_CASES), help="committed single-stride results")
    p.add_argument("--results-dir", default=None, help="the committed results (default: fitting/results)")
    p.add_argument("--outer", default=OUTER, help="the second parameter (default: k_swing_fore_diff)")
    p.add_argument("--outer-range", nargs=2, type=float, default=(-40.0, 40.0), metavar=("A", "B"))
    p.add_argument("--every", type=common.positive_int, default=4, help="an inner branch from every N-th outer point")
    p.add_argument("--max-points", type=common.positive_int, default=40, help="points per branch at most")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--plot", default=None, metavar="F.png")
    common.add_json(p, "the map's summary")
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj import config
    from sledmj.continuation.arclength import Settings
    from sledmj.continuation.plane import run_map
    from sledmj.io.solution import load_solution

    results = config.results_dir(args.results_dir)
    log = (lambda s: None) if args.json else (lambda s: print(s, file=sys.stderr))
    maps, summary = [], []
    for case in args.cases:
        sol = common.load_solution_file(solution=results / f"{case}.json")
        m = run_map(sol, args.outer, tuple(args.outer_range), INNER, (-40.0, 40.0), Path(args.out) / case, every=args.every,
                    settings=Settings(ds=0.1, max_points=args.max_points), log=log)
        maps.append(m)
        r = [p["spectral_radius"] for p in m["points"]]
        h = [p[INNER] for p in m["points"]]
        f = [p[args.outer] for p in m["points"]]
        summary.append({"case": case, "gait": m["gait"], "points": len(r), "hind_range": [min(h), max(h)],
                        "outer": args.outer, "outer_range_covered": [min(f), max(f)], "spectral_radius_range": [min(r), max(r)],
                        "stable_points": int(sum(1 for p in m["points"] if p["stable"])), "outer_reasons": m["outer_reasons"]})
    transitions = []
    for case in (TRANSITIONS if args.outer == OUTER else ()):
        path = results / f"{case}.json"
        if path.is_file():
            sol = load_solution(path)
            transitions.append({"case": case, "gaits": sol.meta.get("gaits", ["?", "?"]),
                                "change": pair_changes(sol.meta["delta_k_swing"])})
    if args.plot:
        common.save_figure(map_figure(maps, transitions, outer=args.outer), args.plot, dpi=150)
    doc = {"maps": summary, "transitions": transitions, "out": str(args.out)}
    if args.json:
        common.print_json(doc)
    else:
        for s in summary:
            print(f"{s['case']} ({s['gait']}): {s['points']} points, hind {s['hind_range'][0]:.3g}..{s['hind_range'][1]:.3g}, "
                  f"{s['outer']} {s['outer_range_covered'][0]:.3g}..{s['outer_range_covered'][1]:.3g}, spectral radius "
                  f"{s['spectral_radius_range'][0]:.3g}..{s['spectral_radius_range'][1]:.3g}, stable points {s['stable_points']}")
        for t in transitions:
            print(f"{t['case']}: change of the hind difference {t['change'][0]:+.2f}, of the fore difference {t['change'][1]:+.2f}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
