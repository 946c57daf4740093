"""Continue a periodic gallop in one parameter: ``python -m sledmj.continuation``.

::

    python -m sledmj.continuation --solution F.json --param NAME --range A B [--max-points N]
        [--direction up|down] [--pin t_stride|speed] [--ds DS] --out DIR [--json]

``NAME``: a model parameter (``mu``, ``theta_s``, ``M_L``, ``k_t``, ...), ``k_swing_<limb>``
(a leg's steady swing stiffness), ``k_swing_hind_diff`` / ``k_swing_hind_sum`` (LH and RH) or
``k_swing_fore_diff`` / ``k_swing_fore_sum`` (LF and RF). Every point is written to
``DIR/point_NNN.json`` (a solution file) and the branch to ``DIR/branch.json`` after every point;
a rerun resumes an interrupted branch and returns a finished one as it is. ``--json`` prints
``points`` (each: ``value``, ``solution``, ``residual_norm``, ``spectral_radius``, ``stable``,
``gait``), ``events`` (each: ``kind`` -- ``fold``, ``multiplier_plus_one``, ``period_doubling``,
``neimark_sacker`` -- ``value``, ``multipliers``), ``reason`` (why the branch ended) and
``seconds_per_point``. The mathematics: ``docs/continuation.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sledmj.cli import common

_POINT_KEYS = ("value", "solution", "residual_norm", "spectral_radius", "stable", "gait")


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.continuation", "Follow a periodic gallop as one parameter changes.")
    common.add_solution_source(p)
    p.add_argument("--param", required=True, metavar="NAME", help="the continuation parameter (see --help text above)")
    p.add_argument("--range", required=True, nargs=2, type=float, metavar=("A", "B"), help="the parameter's range")
    p.add_argument("--max-points", type=int, default=60, metavar="N", help="points at most (default 60)")
    p.add_argument("--direction", choices=("up", "down"), default="up", help="initial sense along the parameter")
    p.add_argument("--pin", choices=("t_stride", "speed"), default="t_stride",
                   help="what picks one orbit of the family: the stride time (default) or the mean speed")
    p.add_argument("--ds", type=float, default=0.1, help="initial arclength step, scaled units (default 0.1)")
    p.add_argument("--out", required=True, metavar="DIR")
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
    settings = Settings(ds=args.ds, max_points=args.max_points)
    doc = run_branch(sol, args.param, (a, b), args.out, settings=settings, pin=args.pin,
                     direction=1.0 if args.direction == "up" else -1.0,
                     log=(lambda s: None) if args.json else (lambda s: print(s, file=sys.stderr)))
    out = {"solution": sol.name, "param": args.param, "pin": args.pin,
           "points": [{k: p[k] for k in _POINT_KEYS} for p in doc["points"]],
           "events": doc["events"], "reason": doc["reason"], "seconds_per_point": doc["seconds_per_point"],
           "out": str(args.out)}
    if args.json:
        common.print_json(out)
    else:
        vals = [p["value"] for p in doc["points"]]
        print(f"{sol.name}: {len(vals)} points, {args.param} {min(vals):.6g} .. {max(vals):.6g}, "
              f"ended: {doc['reason']}; {len(doc['events'])} special point(s) -> {args.out}")
        for e in doc["events"]:
            print(f"  {e['kind']} at {args.param} = {e['value']:.6g}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
