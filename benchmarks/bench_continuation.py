"""Seconds per Floquet analysis and per continuation point, exact derivatives against finite
differences (same run).

    python benchmarks/bench_continuation.py [--points N] [--case ind1-rotl] [--param k_swing_hind_diff --range -40 40]

First the multipliers of the case's gallop (median of 5, after a warm-up that compiles the kernels),
then the branch:
Each method continues the same branch for N points (after a warm-up branch that compiles the
kernels) and prints the wall and CPU seconds per point, the residual and Jacobian evaluations,
and where the branch got to. CPU time is printed beside wall time because this machine is shared.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from sledmj.continuation.arclength import Settings
from sledmj.continuation.branch import run_branch
from sledmj.io.solution import load_solution

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="ind1-rotl")
    # the hind-pair swing-stiffness difference: the committed RotL's M_L sits at its bound 2.0, so a
    # branch in M_L up from the fit ends at its first point
    ap.add_argument("--param", default="k_swing_hind_diff")
    ap.add_argument("--range", nargs=2, type=float, default=(-40.0, 40.0))
    ap.add_argument("--points", type=int, default=20)
    args = ap.parse_args()
    sol = load_solution(ROOT / "fitting" / "results" / f"{args.case}.json")
    from _timing import median_time

    from sledmj.stability import floquet
    from sledmj.stability.floquet import forward_state_jacobian

    for method in ("exact", "fd"):
        jac = forward_state_jacobian if method == "exact" else None
        t = median_time(lambda: floquet(sol.model, sol.state0, method=method, jacobian=jac), 5)
        print(f"Floquet {method:5s}: {1e3 * t:7.1f} ms (spectral radius {floquet(sol.model, sol.state0, method=method, jacobian=jac).spectral_radius:.4f})")
    with tempfile.TemporaryDirectory() as tmp:
        run_branch(sol, args.param, tuple(args.range), Path(tmp) / "warm", settings=Settings(max_points=3))
        for method in ("exact", "fd"):
            w0, c0 = time.perf_counter(), time.process_time()
            b = run_branch(sol, args.param, tuple(args.range), Path(tmp) / method, method=method,
                           settings=Settings(max_points=args.points))
            n = len(b["points"])
            wall, cpu = (time.perf_counter() - w0) / n, (time.process_time() - c0) / n
            print(f"{method:5s}: {1e3 * wall:7.1f} ms wall, {1e3 * cpu:7.1f} ms CPU per point over {n} points; "
                  f"{b['evaluations']} residual evaluations; reached {args.param} = {b['points'][-1]['value']:.4g} "
                  f"({b['reason']})")


if __name__ == "__main__":
    main()
