"""Speed of the analytic engine: seconds per stride, RHS evaluations, periodic-orbit solves.

Run: ``python benchmarks/bench_analytic.py [--reference ../shared/reference] [--repeat 50] [--jitter 0]``

Prints, for every anchor solution (prescribed mode at the conformance tolerance 1e-10), the
median wall time per stride and the RHS evaluations per stride; the same stride integrated by
``scipy.integrate.solve_ivp(method="DOP853")`` calling the same compiled right-hand side (the
Python-loop baseline); forward (event-driven) mode; and the periodic-orbit solve of each
gallop of both dogs' committed templates from the built guess (:data:`BUILT_GUESS` says what that
means), the default ``method="consistent"`` (no homotopy: the guess's swing made consistent,
Newton with transversal touchdowns, a short polish) beside the homotopy with exact Jacobians
(``method="broyden"``, the default before), finite differences (``jacobian="fd"``, the path of
before that), ``method="trf"``, the direct exact Newton solve and ``method="sqp"`` (the orbit nearest
the template by constrained Gauss-Newton), in the same run, CPU and wall time,
and whether each orbit is admissible (:func:`sledmj.validation.inadmissible`)
(``--periodic exact,fd`` picks variants; ``--periodic-only`` skips the anchors; ``--compare-sqp`` compares
the homotopy's orbits with ``method="sqp"``'s: timing, parameters, spectral radii).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from _timing import median_time  # benchmarks/_timing.py (the script folder is on sys.path)
from sledmj.io.anchor import read_anchor
from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic import dynamics as dyn
from sledmj.model import Model, State
from sledmj.solvers.periodic import initial_guess, solve_periodic
from sledmj.data.templates import load_templates
from sledmj.validation import inadmissible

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


#: periodic-solve variants: ``solve_periodic`` keyword arguments (``direct``: see :func:`direct_newton`)
VARIANTS: dict[str, dict] = {
    "exact": {"method": "broyden"},  # the homotopy with exact Jacobians, Broyden-updated between rebuilds
    "exact-fresh": {"method": "broyden", "refresh": True},  # a fresh exact Jacobian at every iterate
    "fd": {"jacobian": "fd"},  # finite differences (the path of before; sledmj.validate's)
    "trf": {"method": "trf"},  # scipy's trust-region homotopy, exact Jacobians (the fits' cold start)
    "trf-fd": {"method": "trf", "jacobian": "fd"},
    "direct": {},
    "sqp": {"method": "sqp"},  # the homotopy, then the orbit nearest the template (sledmj.solvers.nearest)
    "consistent": {},  # the default (method="consistent"): no homotopy: consistent swing, transversal Newton, polish (solvers.consistent)
    "consistent-10": {"method": "consistent", "polish_steps": 10},  # the same, 10 polish steps instead of 6
}

BUILT_GUESS = ("'from the built guess': Table-I default parameters (Model.default()), the apex state and event\n"
               "times built by sledmj.solvers.periodic.initial_guess from the template's mean timing, mean stride\n"
               "time and mean tugline force alone (no fitted values, no jitter); numba kernels compiled and warmed\n"
               "before timing; CPU = time.process_time of the whole solve_periodic call, wall beside it")


def direct_newton(g, fm: float):
    """Exact minimum-norm Newton on the residuals alone from the built guess (no template pull,
    no homotopy, DEFAULT_FREE): what the direct solve gives. Returns (|R|, timing rms, gait,
    strides simulated, exact Jacobians, message)."""
    from sledmj.solvers.periodic import DEFAULT_FREE, gait_of_timing, periodic_functions, periodic_residuals
    from sledmj.model import LIMBS
    from sledmj.model.layout import TIMING_LO, TIMING_TD
    from sledmj.solvers.steps import newton_min_norm

    pf = periodic_functions(Model.default(), g.timing_mean, g.duration_mean, free_params=DEFAULT_FREE, force_mean=fm)
    nw = newton_min_norm(pf.resid, pf.x0, pf.lo, pf.hi, tol=0.3e-9, max_iter=40, jac=pf.jac)
    m, s, sch = pf.split(nw.x)
    tv = sch.normalised_timing()[0]
    rms = float(np.sqrt(np.mean(((tv - g.timing_mean + 0.5) % 1.0 - 0.5) ** 2)))
    rn = float(np.linalg.norm(periodic_residuals(m, s, sch, pf.engine)))
    duty = np.mod(tv[list(TIMING_LO)] - tv[list(TIMING_TD)], 1.0)  # solve_periodic_once's degenerate-stance test
    duty_t = np.mod(g.timing_mean[list(TIMING_LO)] - g.timing_mean[list(TIMING_TD)], 1.0)
    short = [LIMBS[j] for j in range(4) if duty[j] < 0.5 * duty_t[j]]
    msg = nw.message + (f", degenerate stance of {', '.join(short)} (duty {duty.min():.3f})" if short else "")
    return rn, rms, gait_of_timing(tv), pf.count[0], pf.jac_count[0], msg


def periodic_section(variants, radius: bool = False, repeat: int = 1) -> None:
    """Every gallop of both dogs' committed templates, each variant in turn, CPU and wall time
    (``radius``: also each orbit's spectral radius, :func:`sledmj.stability.floquet.floquet`,
    computed outside the timed call)."""
    g0 = load_templates(ROOT / "fitting" / "templates" / "individual_1.json").gaits["RotR"]
    for kw in ({}, {"jacobian": "fd"}):  # warm-up: compile/load every kernel the solves call
        solve_periodic(Model.default(), g0.timing_mean, g0.duration_mean, free_params=("mu",), max_newton=1,
                       stage_iterations=2, **kw)
    print("\nperiodic-orbit solve of every gallop from the built guess, variants in the same run:")
    print(BUILT_GUESS)
    print("(exact: the homotopy (method='broyden'), exact Jacobians Broyden-updated in between; fd: the same with finite\n"
          " differences; trf: the fits' cold start; direct: exact Newton on R alone, no template pull; sqp: the homotopy, then from its orbit the\n"
          " constrained least squares min |timing - template|^2 + 0.01^2 |x - guess|^2 s.t. R = 0 (the SQP's CPU\n"
          " in the last run); consistent: the default, no homotopy, the guess's swing legs made consistent, exact Newton with\n"
          " transversal touchdowns, 6 polish steps towards the nearest orbit (consistent-10: 10); timing rms: distance of the orbit's\n"
          " events to the template's, stride fractions; strides: simulated; jac: exact Jacobians; runs: attempts;\n"
          " failed: CPU s of attempts that did not converge: a schedule retried, or a refinement given up;\n"
          " adm: admissible as sledmj.validation.inadmissible says, checked after the timing)")
    print(f"  {'gallop':11s} {'variant':11s} {'CPU s':>6s} {'wall s':>6s} {'|R|':>8s} {'gait':5s} {'timing rms':>10s} "
          f"{'strides':>7s} {'jac':>4s} {'runs':>4s} {'failed':>6s} {'adm':>3s}  message")
    for ind in (1, 2):
        tpi = load_templates(ROOT / "fitting" / "templates" / f"individual_{ind}.json")
        for gait, g in tpi.gaits.items():
            fm = float(np.mean(g.force_mean))
            for label in variants:
                cpus, walls = [], []
                c0, w0 = time.process_time(), time.perf_counter()
                if label == "direct":
                    rn, rms, got, nsim, njac, msg = direct_newton(g, fm)
                    runs, lost, sol = 1, 0.0, None
                else:
                    for _ in range(repeat - 1):  # timed repeats (the same deterministic solve); the last one is reported
                        c1, w1 = time.process_time(), time.perf_counter()
                        solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=fm, **VARIANTS[label])
                        cpus.append(time.process_time() - c1)
                        walls.append(time.perf_counter() - w1)
                    c0, w0 = time.process_time(), time.perf_counter()
                    r = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=fm, **VARIANTS[label])
                    rn, rms, got, nsim, njac, runs, msg = (r.residual_norm, r.timing_rms, r.gait, r.evaluations,
                                                           r.jacobians, r.attempts, r.message)
                    lost = sum(run["cpu_s"] for run in r.runs if not run["success"])
                    sol = r.solution
                    if label == "sqp" and r.runs and r.runs[-1]["weights"] == ():
                        msg += f" (SQP {r.runs[-1]['cpu_s']:.2f} s)"
                cpus.append(time.process_time() - c0)
                walls.append(time.perf_counter() - w0)
                cpu, wall = statistics.median(cpus), statistics.median(walls)
                adm = "-" if sol is None else ("yes" if not inadmissible(sol) else "no")
                if radius and sol is not None:
                    from sledmj.stability.floquet import floquet

                    msg = f"rho {floquet(sol.model, sol.state0).spectral_radius:.2f}; {msg}"
                print(f"  ind{ind} {gait:6s} {label:11s} {cpu:6.3f} {wall:6.3f} {rn:8.1e} {got:5s} {rms:10.4f} "
                      f"{nsim:7d} {njac:4d} {runs:4d} {lost:6.2f} {adm:>3s}  {msg}", flush=True)


def sqp_comparison() -> None:
    """The default's orbit against method="sqp"'s, every gallop: timing rms, the largest change of
    an event phase and of a freed parameter (relative), the spectral radius of each orbit
    (sledmj.stability.floquet, exact), and the singular values of the template terms' Jacobian
    restricted to the tangent space of R = 0 at the default's orbit (A Z, Z = null(J)) with the
    gradient of |t|^2 / 2 along it (|Z^T A^T t|: 0 at a minimiser of the timing distance alone)."""
    import scipy.linalg

    from sledmj.solvers.periodic import DEFAULT_FREE, periodic_functions
    from sledmj.stability.floquet import floquet

    print("\nhomotopy orbit -> method='sqp' orbit, every gallop from the built guess:")
    for ind in (1, 2):
        tpi = load_templates(ROOT / "fitting" / "templates" / f"individual_{ind}.json")
        for gait, g in tpi.gaits.items():
            fm = float(np.mean(g.force_mean))
            a = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=fm, method="broyden")
            b = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=fm, method="sqp")
            rho = [floquet(r.solution.model, r.solution.state0).spectral_radius for r in (a, b)]
            pa, pb = a.solution.model.params, b.solution.model.params
            rel = {n: abs(pb.value(n) - pa.value(n)) / abs(pa.value(n)) for n in DEFAULT_FREE}
            worst = max(rel, key=rel.get)
            ta, tb = (r.solution.schedule.normalised_timing()[0] for r in (a, b))
            sol = a.solution
            pf = periodic_functions(sol.model, g.timing_mean, g.duration_mean, guess=(sol.state0, sol.schedule))
            Z = scipy.linalg.null_space(pf.jac(pf.x0))
            A = pf.template_jac(pf.x0, 1.0)
            sv = np.linalg.svd(A @ Z, compute_uv=False)
            gz = float(np.linalg.norm(Z.T @ (A.T @ pf.template_terms(pf.x0, 1.0))))  # |t|^2 / 2's gradient along R = 0
            print(f"  ind{ind} {gait:6s} rms {a.timing_rms:.4f} -> {b.timing_rms:.4f}  rho {rho[0]:.2f} -> {rho[1]:.2f}  "
                  f"max |d phase| {np.max(np.abs((tb - ta + 0.5) % 1.0 - 0.5)):.4f}  max rel d param {rel[worst]:.2f} ({worst})  "
                  f"sv(A Z) {' '.join(f'{v:.1e}' for v in sv[-3:])} of max {sv[0]:.1e}  |Z^T A^T t| {gz:.1e}\n"
                  f"    sqp: {b.message}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", type=Path, default=ROOT.parent / "shared" / "reference")
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--jitter", type=int, default=6, metavar="N",
                    help="periodic solves from N starts: the built guess with its state scaled by 1 + 1e-6 N(0, 1)")
    ap.add_argument("--periodic", default="exact,fd,trf,direct,sqp,consistent,consistent-10", metavar="V,V",
                    help=f"periodic-solve variants, in the same run (of {', '.join(VARIANTS)}; empty: none)")
    ap.add_argument("--periodic-only", action="store_true", help="skip the anchor strides")
    ap.add_argument("--jitter-variant", default="exact", metavar="V",
                    help="the periodic-solve variant of the jittered starts (default: exact, the default method)")
    ap.add_argument("--periodic-repeat", type=int, default=1, metavar="N",
                    help="solve each gallop N times per variant and print the median CPU and wall seconds")
    ap.add_argument("--radius", action="store_true",
                    help="print each periodic orbit's spectral radius (sledmj.stability.floquet, not timed)")
    ap.add_argument("--compare-sqp", action="store_true",
                    help="also compare the default's orbits with method='sqp''s (timing, parameters, spectral radius)")
    args = ap.parse_args()
    args.periodic = [v for v in args.periodic.split(",") if v]
    bad = [v for v in args.periodic if v not in VARIANTS]
    if args.jitter_variant not in VARIANTS or args.jitter_variant == "direct":
        bad.append(args.jitter_variant)
    if bad:
        ap.error(f"--periodic: unknown variant(s) {', '.join(bad)} (choose from {', '.join(VARIANTS)})")
    eng = AnalyticEngine(rtol=1e-10, atol=1e-10)
    eng_nodense = AnalyticEngine(rtol=1e-10, atol=1e-10, dense=False)
    files = [] if args.periodic_only else sorted((args.reference / "anchor-solutions").glob("*.mat"))
    if files:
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
    if per:
        print(f"median over files: {1e3 * statistics.median(per):.3f} ms per stride (prescribed, rtol=atol=1e-10, dense output)")
    if args.periodic:
        periodic_section(args.periodic, args.radius, max(1, args.periodic_repeat))
    if args.compare_sqp:
        sqp_comparison()
    tp = load_templates(ROOT / "fitting" / "templates" / "individual_1.json")
    if args.jitter:
        print(f"\nperiodic solve ({args.jitter_variant}) from {args.jitter} jittered starts per Individual 1 gallop "
              f"(the built guess's state times 1 + 1e-6 N(0, 1), seeds 0..{args.jitter - 1}; CPU s):")
        for gait, g in tp.gaits.items():
            fm = float(np.mean(g.force_mean))
            model = Model.default()
            state, sched = initial_guess(model, g.timing_mean, g.duration_mean, force_mean=fm)
            times, ok, fell = [], 0, 0
            if not args.periodic:  # numba kernels loaded before timing (the periodic section's warm-up)
                solve_periodic(model, g.timing_mean, g.duration_mean, force_mean=fm, **VARIANTS[args.jitter_variant])
            for seed in range(args.jitter):
                noise = 1.0 + 1e-6 * np.random.default_rng(seed).standard_normal(16)
                c0 = time.process_time()
                r = solve_periodic(model, g.timing_mean, g.duration_mean, force_mean=fm,
                                   guess=(State(np.asarray(state.vector) * noise), sched), **VARIANTS[args.jitter_variant])
                times.append(time.process_time() - c0)
                ok += r.success
                fell += "method='consistent' did not" in r.message
            print(f"  {gait:6s} converged {ok}/{args.jitter} (default's levels after consistent failed: {fell})  "
                  f"median {statistics.median(times):.2f} s  "
                  f"max {max(times):.2f} s  over 2 s: {sum(t > 2.0 for t in times)}")


if __name__ == "__main__":
    main()
