"""Speed of the fitting layer: cost evaluations, Jacobians, and whole fits from a cold start.

Run: ``python benchmarks/bench_fit.py [--fit ind1-rotl] [--transition ind1-tranr-rotl] [--mujoco]
[--max-time 0.5] [--repeat 200] [--compare] [--json]``

Prints the median time of one cost evaluation (prescribed analytic stride with dense tension on
the template grid), of one residual vector Jacobian (exact, from the engine's sensitivities, and
by finite differences over the decision vector, in the same run), of NLopt's own overhead per evaluation (``LN_BOBYQA`` on the whitened problem, timed
against the same evaluations alone), optionally of a MuJoCo forward-mode evaluation, and the
CPU and wall time of the named fits from a cold start, the cold start included (written to a
temporary results folder, never to ``fitting/results``; without the cross-engine check; the
scores' ``seconds`` is the fit's own wall time), each with the default (exact Jacobians,
Levenberg-Marquardt) and, with ``--compare``, the derivative-free path of before
(``derivatives="fd"``: the case's NLopt algorithm on finite-difference Jacobians) in the same run,
and how long a fit with a wall-time limit (``max_time``) takes to stop.
The machine is shared: report the load (``uptime``) beside the numbers.

Wall times are measured here, not asserted in unit tests. The limits the tests used to assert:
``ind1-rotl`` from a cold start in under 240 s (``--fit ind1-rotl``), and a fit with
``max_time=0.5`` stopping with ``stop == "max_time"`` within 5 s (``max_time_stop``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from _timing import median_time  # benchmarks/_timing.py (the script folder is on sys.path)
from sledmj.fit.cases import load_case
from sledmj.fit.cost import FitProblem
from sledmj.fit.fitter import Fitter, OptimizerSettings
from sledmj.fit.pipeline import build_target, cold_start, fit_case


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="ind1-rotl", help="case whose cold start is timed (default ind1-rotl)")
    ap.add_argument("--fit", nargs="*", default=[], help="cases to fit from a cold start and time")
    ap.add_argument("--transition", default=None, help="a transition case to fit and time")
    ap.add_argument("--mujoco", action="store_true", help="also time a MuJoCo forward-mode evaluation")
    ap.add_argument("--max-time", type=float, default=0.5, help="wall-time limit of the stopping check, s (0: skip)")
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--compare", action="store_true", help="also fit each case the derivative-free way (derivatives='fd')")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict[str, object] = {"load_average": os.getloadavg()}
    case = load_case(args.case)
    target = build_target(case)
    t0 = time.perf_counter()
    start, info = cold_start(case, target)
    out["cold_start_s"] = time.perf_counter() - t0
    problem = FitProblem.from_solution(start, target, case.weights, kind=case.kind)
    x = problem.x0()
    rng = np.random.default_rng(0)
    out["decision_vector"] = problem.n
    out["evaluation_ms"] = 1e3 * median_time(lambda: problem.residuals(x + 1e-6 * rng.normal(size=x.size)), args.repeat)
    out["jacobian_exact_ms"] = 1e3 * median_time(lambda: problem.jacobian(x), max(3, args.repeat // 40))
    out["jacobian_fd_ms"] = 1e3 * median_time(lambda: problem.fd_jacobian(x), max(3, args.repeat // 40))
    st = OptimizerSettings(penalties=(1e2,), restarts=0, max_evaluations=3000, max_run_evaluations=3000, project=False,
                           derivatives="fd")
    p2 = FitProblem.from_solution(start, target, case.weights, kind=case.kind)
    t0 = time.perf_counter()
    res = Fitter(p2, st, progress=False).run(p2.x0())
    wall = time.perf_counter() - t0
    out["bobyqa_ms_per_evaluation"] = 1e3 * wall / res.evaluations
    out["nlopt_overhead_ms_per_evaluation"] = out["bobyqa_ms_per_evaluation"] - out["evaluation_ms"]
    if args.max_time > 0:
        st = OptimizerSettings(penalties=(1e2,), restarts=5, max_evaluations=10**6, max_run_evaluations=10**5,
                               project=False, max_time=args.max_time, derivatives="fd")
        p3 = FitProblem.from_solution(start, target, case.weights, kind=case.kind)
        res = Fitter(p3, st, progress=False).run(p3.x0())
        out["max_time_stop"] = {"max_time_s": args.max_time, "seconds": res.seconds, "stop": res.stop,
                                "evaluations": res.evaluations}
    if args.mujoco:
        from sledmj.engines import get_engine

        mp = FitProblem.from_solution(start, target, case.weights, kind=case.kind, mode="forward",
                                      engine=get_engine("mujoco"))
        out["mujoco_evaluation_ms"] = 1e3 * median_time(lambda: mp.residuals(mp.x0()), 10)
    if args.transition:
        out["transition_jacobian"] = _sampled_jacobian_times(args.transition, max(3, args.repeat // 40))
    print(f"before the fits: {out}", file=sys.stderr, flush=True)
    fits = {}
    names = list(args.fit) + ([args.transition] if args.transition else [])
    plans = [(name, label) for label in ("exact", "fd")[: 2 if args.compare else 1] for name in names]
    with tempfile.TemporaryDirectory() as tmp:
        for name, label in plans:  # every exact fit first, then the derivative-free ones (the slow half)
            c = load_case(name)
            st = c.optimizer if label == "exact" else replace(c.optimizer, derivatives="fd")
            c0, w0 = time.process_time(), time.perf_counter()
            r = fit_case(c, results_dir=tmp, progress=False, settings=st, cross_check=False, write=False)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            fits[f"{name} {label}"] = {**{k: r.row[k] for k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm",
                                                                "evaluations", "seconds") if k in r.row},
                                       "cpu_s": round(cpu, 2), "wall_s": round(wall, 2), "method": r.fit.method}
            print(f"{name} {label}: {fits[f'{name} {label}']}", file=sys.stderr, flush=True)  # as each ends
    out["fits"] = fits
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


def _sampled_jacobian_times(name: str, repeat: int) -> dict[str, object]:
    """CPU ms of a transition's full Jacobian (exact) and of its admissibility and friction rows,
    exact against forward-difference columns, at the committed result perturbed (by 0.02 in the
    scaled decision vector, seed 1) so that samples violate."""
    from sledmj.fit.cases import RESULTS_DIR, case_ties
    from sledmj.fit.sampled import sampled_differences
    from sledmj.io.solution import load_solution

    c = load_case(name)
    sol = load_solution(RESULTS_DIR / f"{name}.json")
    p = FitProblem.from_solution(sol, build_target(c), c.weights, kind=c.kind, free_state=c.free_state,
                                 ties=dict(case_ties(c)))
    x = np.clip(p.x0() + 0.02 * np.random.default_rng(1).normal(size=p.n), p.lower, p.upper)
    sim = p._simulate(x)
    values, y0, table = p._arrays(x)
    _, J = p.jacobian(x)
    chain = p._chain
    return {"case": name, "decision_vector": p.n, "active_entries": int(np.count_nonzero(sim.adm_kinds))
            + int(np.count_nonzero(sim.fric_kinds)),
            "jacobian_exact_cpu_ms": 1e3 * median_time(lambda: p.jacobian(x), repeat, time.process_time),
            "sampled_rows_exact_cpu_ms": 1e3 * median_time(lambda: p._sampled_jacobian(x, sim, values, y0, table, chain),
                                                           repeat, time.process_time),
            "sampled_rows_fd_cpu_ms": 1e3 * median_time(lambda: sampled_differences(p, x, sim), repeat, time.process_time)}


if __name__ == "__main__":
    raise SystemExit(main())
