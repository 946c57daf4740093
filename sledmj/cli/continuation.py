"""Continue a periodic gallop in one parameter: ``python -m sledmj.continuation``.

::

    python -m sledmj.continuation --solution F.json --param NAME --range A B [--max-points N]
        [--direction up|down|both] [--pin t_stride|speed] [--ds DS] [--switch] --out DIR [--plot F.png] [--json]

``NAME``: a model parameter (``mu``, ``theta_s``, ``M_L``, ``k_t``, ...), ``k_swing_<limb>``
(a leg's steady swing stiffness), ``k_swing_hind_diff`` / ``k_swing_hind_sum`` (LH and RH) or
``k_swing_fore_diff`` / ``k_swing_fore_sum`` (LF and RF). Every point is written to
``DIR/point_NNN.json`` (a solution file) and the branch to ``DIR/branch.json`` after every point;
a rerun resumes an interrupted branch and returns a finished one as it is. ``--json`` prints
``points`` (each: ``value``, ``solution``, ``residual_norm``, ``spectral_radius``, ``stable``,
``gait``), ``events`` (each: ``kind`` -- ``fold``, ``multiplier_plus_one``, ``period_doubling``,
``neimark_sacker`` -- ``value``, ``multipliers``), ``reason`` (why the branch ended) and
``seconds_per_point``; ``--direction both`` runs both senses into ``DIR/up`` and ``DIR/down`` and
prints ``branches`` (one such object each). ``--plot`` draws the spectral radius along the
branch(es) with the special points. ``--switch``: at every period doubling the two-stride branch
born there is continued too (same range and point budget), into ``DIR/doubled_<i>`` (``i`` the
event's index), and each branch object gains ``doubled`` (one object per period doubling, with
``strides: 2``, ``origin`` -- the refined period doubling -- and its ``points``, each with
``strides: 2`` and ``amplitude``, the scaled distance between the two strides' apex states).
The mathematics: ``docs/continuation.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from collections.abc import Sequence

from sledmj.cli import common

_POINT_KEYS = ("value", "solution", "residual_norm", "spectral_radius", "stable", "gait")
_DOUBLED_KEYS = _POINT_KEYS + ("strides", "amplitude", "stride_times")


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.continuation", "Follow a periodic gallop as one parameter changes.")
    common.add_solution_source(p)
    p.add_argument("--param", required=True, metavar="NAME", help="the continuation parameter (see --help text above)")
    p.add_argument("--range", required=True, nargs=2, type=float, metavar=("A", "B"), help="the parameter's range")
    p.add_argument("--max-points", type=int, default=60, metavar="N", help="points at most (default 60)")
    p.add_argument("--direction", choices=("up", "down", "both"), default="up", help="initial sense along the parameter")
    p.add_argument("--pin", choices=("t_stride", "speed"), default="t_stride",
                   help="what picks one orbit of the family: the stride time (default) or the mean speed")
    p.add_argument("--ds", type=float, default=0.1, help="initial arclength step, scaled units (default 0.1)")
    p.add_argument("--switch", action="store_true",
                   help="at each period doubling, continue the period-doubled (two-stride) branch too, into DIR/doubled_<i>")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--plot", metavar="F.png", default=None, help="draw the spectral radius along the branch")
    common.add_json(p, "the branch")
    p.set_defaults(runner=run)
    return p


def run(args: argparse.Namespace) -> int:
    from sledmj.continuation.arclength import Settings
    from sledmj.continuation.branch import run_branch

    sol = common.load_solution_source(args)
    if args.max_points < 1:
        raise common.UsageError(f"--max-points must be >= 1, got {args.max_points}")
    if not args.ds > 0:
        raise common.UsageError(f"--ds must be positive, got {args.ds}")
    a, b = args.range
    if not a < b:
        raise common.UsageError(f"--range A B needs A < B, got {a:g} {b:g}")
    if args.switch and args.pin != "t_stride":
        raise common.UsageError("--switch continues the two-stride branch with the period pinned: use it with --pin t_stride")
    settings = Settings(ds=args.ds, max_points=args.max_points)
    senses = {"up": 1.0, "down": -1.0} if args.direction == "both" else {args.direction: 1.0 if args.direction == "up" else -1.0}
    log = (lambda s: None) if args.json else (lambda s: print(s, file=sys.stderr))
    docs, outs = [], []
    for name, sense in senses.items():
        where = Path(args.out) / name if args.direction == "both" else Path(args.out)
        doc = run_branch(sol, args.param, (a, b), where, settings=settings, pin=args.pin, direction=sense, log=log)
        docs.append(doc)
        outs.append({"solution": sol.name, "param": args.param, "pin": args.pin, "direction": name,
                     "points": [{k: p[k] for k in _POINT_KEYS} for p in doc["points"]],
                     "events": doc["events"], "reason": doc["reason"], "seconds_per_point": doc["seconds_per_point"],
                     "out": str(where)})
        if args.switch:
            pairs = _switch(sol, args, (a, b), doc, where, settings, log)
            outs[-1]["doubled"] = [o for o, _ in pairs]
            docs += [d for _, d in pairs]
    if args.plot:
        _plot(docs, f"{sol.name}: {args.param}", args.plot)
    if args.json:
        common.print_json(outs[0] if len(outs) == 1 else {"branches": outs})
    else:
        for o in outs:
            vals = [p["value"] for p in o["points"]]
            print(f"{sol.name} ({o['direction']}): {len(vals)} points, {args.param} {min(vals):.6g} .. {max(vals):.6g}, "
                  f"ended: {o['reason']}; {len(o['events'])} special point(s) -> {o['out']}")
            for e in o["events"]:
                print(f"  {e['kind']} at {args.param} = {e['value']:.6g}")
            for d in o.get("doubled", []):
                vals = [p["value"] for p in d["points"]] or [float("nan")]
                amp = [p["amplitude"] for p in d["points"]] or [float("nan")]
                print(f"  doubled branch from {args.param} = {d['origin']['value']:.9g}: {len(d['points'])} two-stride points, "
                      f"{args.param} {min(vals):.6g} .. {max(vals):.6g}, amplitude up to {max(amp):.3g}, ended: {d['reason']} -> {d['out']}")
    return 0


def _switch(sol, args, lam_range, doc, where: Path, settings, log) -> list[tuple[dict, dict]]:
    """(summary for --json, branch document) of the two-stride branch of every period doubling of ``doc``."""
    from dataclasses import replace

    from sledmj.continuation.switch import run_doubled

    out = []
    for i, e in enumerate(doc["events"]):
        if e["kind"] != "period_doubling":
            continue
        d = run_doubled(sol, args.param, lam_range, doc, i, where / f"doubled_{i}", settings=replace(settings), log=log)
        out.append(({"solution": sol.name, "param": args.param, "strides": 2,
                    "origin": {k: d["origin"][k] for k in ("value", "multiplier", "eigenvector_alignment")},
                    "points": [{k: p[k] for k in _DOUBLED_KEYS} for p in d["points"]], "events": d["events"],
                    "reason": d["reason"], "seconds_per_point": d["seconds_per_point"], "out": str(where / f"doubled_{i}")}, d))
    return out


def _plot(docs, title: str, path: str) -> None:
    from sledmj.figures.continuation import branch_plot
    from sledmj.figures.style import new_axes

    ax = branch_plot(docs, ax=new_axes(8.0, 5.0), title=title)
    common.save_figure(ax.figure, path)


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
