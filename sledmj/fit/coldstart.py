"""Where a fit starts: the cold start from Table-I defaults, the load-side pre-fit, a case's vary flags.

:func:`cold_start` runs the periodic-orbit solver on the (first) template stride from Table-I
defaults (with the case's bounds): no hand-made guess enters anywhere. For a transition the
solver finds a steady orbit of the first stride's gait (every swing stiffness at its Table-I
value, so that the stride repeats exactly) and the sequence starts as that stride twice:
consistent from the first evaluation, with the fit moving the second stride to the new gait.
:func:`prefit` then fits the load side alone. :func:`warm_start` instead starts from a solution
file (``python -m sledmj.fit CASE --start FILE``): its parameters, state and schedule, with the
case's vary flags and bounds.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sledmj.fit.cases import CaseError, FitCase, case_parameters, case_ties, load_case
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings, standing
from sledmj.fit.problem import FitProblem
from sledmj.fit.scores import Target
from sledmj.errors import SolutionFileError
from sledmj.data.templates import load_templates
from sledmj.io.solution import Solution, load_solution
from sledmj.model import LEGS, Model, Parameters, Schedule
from sledmj.model.parameters import k_swing_name
from sledmj.solvers.periodic import DEFAULT_FREE, solve_periodic

#: Parameters the steady first-gait orbit of a transition's cold start frees (no swing stiffness:
#: all stay at the Table-I value, so the stride repeats exactly).
STEADY_FREE: tuple[str, ...] = ("mu", "k", "k_r", "J", "l")


def cold_start(case: FitCase, target: Target, stride: int = 0) -> tuple[Solution, dict[str, Any]]:
    """Table-I defaults (case bounds) through the periodic-orbit solver on template stride ``stride``
    (the first by default; a transition may start from its later stride's gait instead:
    :func:`other_starts`)."""
    params = case_parameters(case)
    one = Parameters(p for n, p in params.items() if not n.endswith("_1") or not n.startswith("k_swing_"))
    # a transition starts from a steady orbit of its first gait (one swing stiffness per leg, the
    # Table-I value), repeated: a two-stride sequence that is consistent from the first evaluation
    steady = case.kind == "transition" or case.steady
    free = [n for n in (STEADY_FREE if steady else DEFAULT_FREE) if one[n].vary]
    if not 0 <= stride < case.n_strides:
        raise ValueError(f"{case.path}: cold start from stride {stride}, but case {case.name} fits {case.n_strides}")
    force_mean = float(np.mean(target.force[stride]))
    t0 = time.perf_counter()
    # the trust-region homotopy (method="trf"): its stages end nearer their minima, and the
    # transition fits are sensitive to where their start lands; with the exact Jacobians (the
    # default) it is as fast as the Broyden homotopy (benchmarks/bench_analytic.py)
    res = solve_periodic(Model(one), target.timing[stride], float(target.durations[stride]), free_params=free,
                         force_mean=force_mean, name=case.name, method="trf")
    info = {"stride": stride, "periodic_solver": res.message, "residual_norm": res.residual_norm, "gait": res.gait,
            "evaluations": res.evaluations, "seconds": time.perf_counter() - t0}
    values = res.solution.model.params.valuesdict()
    if case.kind == "gait":
        p = params.with_values({n: values[n] for n in one})
        return Solution(Model(p), res.solution.state0, 1, res.solution.schedule, name=case.name), info
    # transition: the steady stride twice; the fit moves the other stride towards the template
    vals = {n: values[n] for n in one}
    for leg in LEGS:
        n1 = k_swing_name(leg, 1)
        vals[n1] = float(np.clip(values[k_swing_name(leg, 0)], params[n1].min, params[n1].max))
    p = params.with_values(vals)
    row0 = res.solution.schedule.as_array()[0]
    table = np.vstack([row0, row0])
    return Solution(Model(p), res.solution.state0, 2, Schedule.from_array(table), name=case.name), info


def prefit(start: Solution, target: Target, case: FitCase, st: OptimizerSettings, engine) -> tuple[Solution, dict[str, Any]]:
    """Fit the load side alone first (``case.prefit``: tugline, load and their apex state).

    From Table-I values the load (``M_L = 0.1`` on a ``k_t = 10`` line) oscillates at its own
    frequency, about 2.6 times a stride, and the tension is a train of spikes unrelated to the
    template; the full fit started there can settle in a basin where the line is slack most of
    the stride. Fitting the load-side variables alone first (the body held) puts the tension on
    the template's profile; the full fit starts from there.
    """
    t0 = time.perf_counter()
    names = [n for n in case.prefit if not n.startswith("state.")]
    states = [n[6:] for n in case.prefit if n.startswith("state.")]
    params = start.model.params.with_vary(list(start.model.params), False).with_vary(
        [n for n in names if start.model.params[n].vary], True)
    sub = Solution(Model(params, start.model.options), start.state0, start.n_strides, start.schedule, name=start.name)
    prob = FitProblem.from_solution(sub, target, replace(case.weights, residual=case.prefit_penalty), kind=case.kind,
                                    mode="prescribed", engine=engine, free_state=[s for s in states if s in case.free_state],
                                    ties=case_ties(case))
    sub_st = replace(st, penalties=(case.prefit_penalty,), restarts=st.restarts, max_evaluations=case.prefit_evaluations,
                     max_run_evaluations=case.prefit_evaluations, max_time=None, project=False)
    res = Fitter(prob, sub_st, progress=False, label=f"{case.name} prefit").run(prob.x0(), resume=False)
    fitted = prob.to_solution(res.x, name=start.name)
    values = fitted.model.params.valuesdict()
    out = Solution(Model(start.model.params.with_values({n: values[n] for n in names}), start.model.options),
                   fitted.state0, start.n_strides, start.schedule, name=start.name)
    info = {"variables": list(prob.names), "evaluations": res.evaluations, "seconds": time.perf_counter() - t0,
            "scores": res.evaluation.scores.as_dict()}
    return out, info


#: Optimizer settings the gait-fit starts of a transition are fitted with (over the case's):
#: longer Levenberg-Marquardt runs to a tighter tolerance. From these starts the case's runs (40
#: iterations, ``lm_ftol`` 1e-6) stop on a slope of the cost; measured in docs/performance.md
#: ("Cold transition fits: gait-fit starts, longer runs").
OTHER_START_SETTINGS: dict[str, Any] = {"lm_iterations": 200, "lm_ftol": 1e-9}


def gait_case(case: FitCase, gait: str) -> FitCase | None:
    """The single-stride case of ``gait`` beside ``case`` (its folder, the same templates, engine
    and mode), or None where there is none."""
    for path in sorted(Path(case.path).parent.glob("*.toml")):
        if path.resolve() == Path(case.path).resolve():
            continue
        try:
            other = load_case(path)
        except CaseError:
            continue
        if (other.kind == "gait" and other.gait == gait and other.engine == case.engine and other.mode == case.mode
                and Path(other.templates).resolve() == Path(case.templates).resolve()):
            return other
    return None


def gait_fit_start(case: FitCase, gait: FitCase, engine) -> tuple[Solution, dict[str, Any]]:
    """A transition start from the cold fit of one of its gaits: ``gait`` (a single-stride case)
    fitted as ``python -m sledmj.fit`` fits it (cold start, pre-fit, its own optimizer settings;
    no result read or written), its stride twice, each ``k_swing_<leg>_1`` the stride's swing
    stiffness, every value clipped into ``case``'s bounds. The gait fit puts the body and load
    on that gait's data (``M_L``, ``l``, ``H_L`` near the committed transitions', far from the
    Table-I values the cold start's steady orbit keeps), so no pre-fit follows."""
    t0 = time.perf_counter()
    ts = load_templates(gait.templates)
    target = Target.from_gait(ts.gaits[gait.gait], rate_hz=ts.rate_hz, name=gait.name)
    st = gait.optimizer
    start, _ = cold_start(gait, target)
    if gait.prefit:
        start, _ = prefit(start, target, gait, st, engine)
    prob = FitProblem.from_solution(start, target, replace(gait.weights, residual=st.penalties[-1]), kind=gait.kind,
                                    mode=gait.mode, engine=engine, free_state=gait.free_state, ties=case_ties(gait))
    res = Fitter(prob, replace(st, max_time=None), progress=False, label=f"{case.name} gait {gait.name}").run(
        prob.x0(), resume=False)
    sol = prob.to_solution(res.x, name=gait.name)
    ref = case_parameters(case)
    got = sol.model.params.valuesdict()
    vals = {n: float(np.clip(got[n] if n in got else got[k_swing_name(n[len("k_swing_"):-2], 0)], p.min, p.max))
            for n, p in ref.items()}
    row = sol.schedule.as_array()[0]
    info = {"gait_case": gait.name, "gait_scores": res.evaluation.scores.as_dict(), "gait_stop": res.stop,
            "gait_evaluations": res.evaluations, "gait_seconds": time.perf_counter() - t0}
    return Solution(Model(ref.with_values(vals)), sol.state0, 2, Schedule.from_array(np.vstack([row, row])),
                    name=case.name), info


def other_starts(problem: FitProblem, fit: FitResult, target: Target, case: FitCase, st: OptimizerSettings,
                 engine) -> tuple[FitProblem, FitResult, dict[str, Any]]:
    """A transition's free fit again from the cold fits of its two gaits; the best fit kept.

    :func:`cold_start` builds a transition's start from its first stride's gait (a steady orbit
    of it at Table-I body and load values, twice) and the fit moves the second stride to the new
    gait; the optimum it reaches depends on that start. The other starts are the cold fits of
    the transition's two gaits' single-stride cases (:func:`gait_case`, :func:`gait_fit_start`;
    skipped where the case folder has none), each fitted with ``st`` and
    :data:`OTHER_START_SETTINGS` over it; the best of all fits is returned, ranked like every
    fit (``|R|`` within ``st.tol`` first, then the cost: :func:`~sledmj.fit.fitter.standing`).
    The steady orbit of the second stride's gait at Table-I values (``cold_start(case, target,
    1)``, the other start of d067a8b) is no longer tried: it ended above the gait-fit start of
    the same gait in all three transitions (docs/performance.md, "Cold transition fits: gait-fit
    starts, longer runs"). Returns the winning problem and fit and a record of each start
    (``start``: ``"stride 0"`` the given fit, ``"gait <case>"``).
    """
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = [{"start": "stride 0", "stride": 0, "cost": fit.evaluation.cost,
                                   "scores": fit.evaluation.scores.as_dict(), "evaluations": fit.evaluations}]
    out_problem, out_fit, chosen = problem, fit, rows[0]["start"]
    other_st = replace(st, max_time=None, **OTHER_START_SETTINGS)
    for g in (case.transition or "").split("->"):
        gc = gait_case(case, g)
        if gc is None:
            rows.append({"start": f"gait {g}", "skipped": f"no single-stride case of {g} beside {case.path}",
                         "evaluations": 0})
            continue
        s0 = time.perf_counter()
        start, info = gait_fit_start(case, gc, engine)
        row = {"start": f"gait {gc.name}", **{k: info[k] for k in ("gait_case", "gait_scores", "gait_evaluations")}}
        prob = FitProblem.from_solution(start, target, replace(case.weights, residual=st.penalties[-1]), kind=case.kind,
                                        mode=case.mode, engine=engine, free_state=case.free_state, ties=case_ties(case))
        if not prob.evaluate(prob.x0()).success:
            rows.append({**row, "skipped": "the start does not simulate", "evaluations": info["gait_evaluations"] + 1})
            continue
        res = Fitter(prob, other_st, progress=False, label=f"{case.name} {row['start']}").run(prob.x0(), resume=False)
        rows.append({**row, "cost": res.evaluation.cost, "scores": res.evaluation.scores.as_dict(),
                     "evaluations": info["gait_evaluations"] + res.evaluations, "seconds": time.perf_counter() - s0})
        if standing(res.evaluation, st.tol) > standing(out_fit.evaluation, st.tol):
            out_problem, out_fit, chosen = prob, res, row["start"]
    return out_problem, out_fit, {"starts": rows, "chosen": chosen, "settings": dict(OTHER_START_SETTINGS),
                                  "seconds": time.perf_counter() - t0,
                                  "evaluations": int(sum(r["evaluations"] for r in rows[1:]))}


def with_case_vary(params: Parameters, case: FitCase) -> Parameters:
    """``params`` with the case's vary flags, its bounds widened to hold each current value."""
    ref = case_parameters(case)
    out = params
    for n in params:
        if n in ref:
            out = out.set(n, vary=ref[n].vary, min=min(ref[n].min, params[n].value), max=max(ref[n].max, params[n].value))
    return out


def warm_start(case: FitCase, path: str | Path, note: Callable[[str], None] | None = None) -> Solution:
    """The start a solution file gives ``case``: its parameter values, initial state and schedule,
    with the case's parameters (vary flags, bounds, scales) and the file's model options.

    A value outside the case's bounds is clipped into them, and ``note`` says which. A file that
    is not a solution of this case's kind (``meta["kind"]`` where the file has one), of another
    number of strides, without the schedule a prescribed-mode fit needs, or missing one of the
    case's parameters is a :class:`SolutionFileError` naming the file.
    """
    path = Path(path)
    sol = load_solution(path)  # unreadable or malformed: SolutionFileError naming the file
    kind = sol.meta.get("kind")
    if kind is not None and kind != case.kind:
        raise SolutionFileError(f"{path}: a {kind} solution, but case {case.name} is a {case.kind} fit: "
                                "--start needs a solution of the case's kind")
    if sol.n_strides != case.n_strides:
        raise SolutionFileError(f"{path}: {sol.n_strides} stride(s), but case {case.name} ({case.kind}) fits "
                                f"{case.n_strides}: --start needs a solution of the case's strides")
    if case.mode == "prescribed" and sol.schedule is None:
        raise SolutionFileError(f"{path}: no schedule, which case {case.name}'s prescribed-mode fit needs")
    ref = case_parameters(case)
    missing = [n for n in ref if n not in sol.model.params]
    if missing:
        raise SolutionFileError(f"{path}: no parameter {', '.join(missing)} of case {case.name}")
    sol.model.validate(str(path))
    values: dict[str, float] = {}
    clipped: list[str] = []
    for n, p in ref.items():
        v = sol.model.params[n].value
        values[n] = min(max(v, p.min), p.max)
        if values[n] != v:
            clipped.append(f"{n} {v:.6g} -> {values[n]:.6g}")
    if clipped and note is not None:
        note(f"{case.name}: the start {path} lies outside the case's bounds; clipped into them: {'; '.join(clipped)}")
    return Solution(Model(ref.with_values(values), sol.model.options), sol.state0, sol.n_strides, sol.schedule,
                    name=case.name)


def start_gradient(problem: FitProblem, x: np.ndarray) -> dict[str, Any]:
    """Whether a (warm) start is a stationary point of ``problem``'s cost: the cost ``r.r`` at
    ``x``, the norm of its exact gradient ``2 J^T r`` (scaled decision coordinates) with the
    components that push out of an active bound dropped, and the decision variable of the
    largest one. Empty where the problem has no exact Jacobian (no finite differences spent)."""
    if not problem.has_exact_jacobian:
        return {}
    r, J = problem.jacobian(x)
    g = 2.0 * (J.T @ r)
    g[((x <= problem.lower) & (g > 0)) | ((x >= problem.upper) & (g < 0))] = 0.0
    k = int(np.argmax(np.abs(g)))
    return {"cost": float(r @ r), "gradient_norm": float(np.linalg.norm(g)), "gradient_largest": problem.names[k]}
