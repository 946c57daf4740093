"""Speed of the analytic engine: seconds per stride, RHS evaluations, periodic-orbit solves.

Run: ``python benchmarks/bench_analytic.py [--reference ../shared/reference] [--repeat 50]``

Prints, for every anchor solution (prescribed mode at the conformance tolerance 1e-10), the
median wall time per stride and the RHS evaluations per stride; the same stride integrated by
``scipy.integrate.solve_ivp(method="DOP853")`` calling the same compiled right-hand side (the
Python-loop baseline); forward (event-driven) mode; and the periodic-orbit solve of each
gallop of both dogs' committed templates, with exact Jacobians (the default) beside finite
differences (``jacobian="fd"``, the path of before) and ``method="trf"``, in the same run.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np

from _timing import median_time  # benchmarks/_timing.py (the script folder is on sys.path)
from sledmj.io.anchor import read_anchor
from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic import dynamics as dyn
from sledmj.model import Model, State
from sledmj.solvers.periodic import initial_guess, solve_periodic
from sledmj.data.templates import load_templates

ROOT = Path(__file__).resolve().parents[1]


def scipy_stride(sol, rtol: float) -> None:
    """One prescribed stride with solve_ivp between events (the same physics, a Python loop)."""
    from scipy.integrate import solve_ivp

    c = dyn.pack_constants(sol.model)
    ksw = sol.model.swing_stiffness(1)[0]
    T = sol.schedule.durations[0]
    ev = np.mod(sol.schedule.events[0], T)
    stance = np.array([1 if ev[2 * i + 1] < ev[2 * i] else 0 for i in range(4)], dtype=np.int64)
    k = ksw[0].copy()
    y = np.array(sol.state0.vector)
    t = 0.0
    out = np.empty(16)

    def f(_t, yy):
        dyn.rhs(yy, c, stance, k, out)
        return out.copy()

    for e in np.argsort(ev, kind="mergesort"):
        if ev[e] > t:
            y = solve_ivp(f, (t, ev[e]), y, method="DOP853", rtol=rtol, atol=rtol).y[:, -1]
            t = ev[e]
        i = e // 2
        if e % 2 == 0:
            stance[i] = 1
            y[7 + 2 * i] = dyn.stance_rate(y, c, i)
        else:
            stance[i] = 0
            k[i] = ksw[1, i]
    solve_ivp(f, (t, T), y, method="DOP853", rtol=rtol, atol=rtol)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", type=Path, default=ROOT.parent / "shared" / "reference")
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--jitter", type=int, default=6, metavar="N",
                    help="periodic solves from N starts: the built guess with its state scaled by 1 + 1e-6 N(0, 1)")
    args = ap.parse_args()
    eng = AnalyticEngine(rtol=1e-10, atol=1e-10)
    eng_nodense = AnalyticEngine(rtol=1e-10, atol=1e-10, dense=False)
    files = sorted((args.reference / "anchor-solutions").glob("*.mat"))
    print(f"{'solution':34s} {'ms/stride':>9s} {'no dense':>9s} {'RHS/stride':>10s} {'scipy ms':>9s} {'forward ms':>10s}")
    per = []
    for f in files:
        sol = read_anchor(f).solution
        n = sol.n_strides
        t_pre = median_time(lambda: eng.simulate(sol.model, sol.state0, n, sol.schedule), args.repeat) / n
        t_nd = median_time(lambda: eng_nodense.simulate(sol.model, sol.state0, n, sol.schedule), args.repeat) / n
        nfev = eng.simulate(sol.model, sol.state0, n, sol.schedule).rhs_evaluations / n
        t_sp = median_time(lambda: scipy_stride(sol, 1e-10), 3) if n == 1 else float("nan")
        t_fw = median_time(lambda: eng.simulate(sol.model, sol.state0, 1), max(3, args.repeat // 5))
        per.append(t_pre)
        print(f"{f.stem:34s} {1e3 * t_pre:9.3f} {1e3 * t_nd:9.3f} {nfev:10.0f} {1e3 * t_sp:9.1f} {1e3 * t_fw:10.3f}")
    print(f"median over files: {1e3 * statistics.median(per):.3f} ms per stride (prescribed, rtol=atol=1e-10, dense output)")
    print("\nperiodic-orbit solve from the built guess (s): exact Jacobians (default, Broyden-updated between")
    print("exact rebuilds), exact at every iteration (refresh=True), finite differences (jacobian='fd', before),")
    print("and method='trf' with exact and with FD Jacobians:")
    variants = (("exact", {}), ("exact-fresh", {"refresh": True}), ("fd", {"jacobian": "fd"}),
                ("trf", {"method": "trf"}), ("trf-fd", {"method": "trf", "jacobian": "fd"}))
    for ind in (1, 2):
        tpi = load_templates(ROOT / "fitting" / "templates" / f"individual_{ind}.json")
        for gait, g in tpi.gaits.items():
            for label, kw in variants:
                r = solve_periodic(Model.default(), g.timing_mean, g.duration_mean,
                                   force_mean=float(np.mean(g.force_mean)), **kw)
                print(f"  ind{ind} {gait:6s} {label:11s} {r.seconds:6.2f} s  |R| = {r.residual_norm:.1e}  gait {r.gait:5s} "
                      f"strides simulated {r.evaluations:5d}  {r.message}", flush=True)
    tp = load_templates(ROOT / "fitting" / "templates" / "individual_1.json")
    if args.jitter:
        print(f"\nperiodic solve (default method) from {args.jitter} jittered starts per gallop (seeds 0..{args.jitter - 1}):")
        for gait, g in tp.gaits.items():
            fm = float(np.mean(g.force_mean))
            model = Model.default()
            state, sched = initial_guess(model, g.timing_mean, g.duration_mean, force_mean=fm)
            times, ok = [], 0
            for seed in range(args.jitter):  # default method (exact Jacobians)
                noise = 1.0 + 1e-6 * np.random.default_rng(seed).standard_normal(16)
                r = solve_periodic(model, g.timing_mean, g.duration_mean, force_mean=fm,
                                   guess=(State(np.asarray(state.vector) * noise), sched))
                times.append(r.seconds)
                ok += r.success
            print(f"  {gait:6s} converged {ok}/{args.jitter}  median {statistics.median(times):.2f} s  "
                  f"max {max(times):.2f} s  over 2 s: {sum(t > 2.0 for t in times)}")


if __name__ == "__main__":
    main()
