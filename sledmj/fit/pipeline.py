"""A case, end to end: template -> cold start -> NLopt fit -> result file (and cross-engine check).

:func:`fit_case` is what ``python -m sledmj.fit`` runs for each case:

1. the target (:class:`sledmj.fit.scores.Target`) from the committed templates;
2. **cold start** from Table-I defaults (with the case's bounds) through the periodic-orbit
   solver on the template's timing and duration. For a transition the solver finds a steady
   orbit of the first stride's gait (every swing stiffness at its Table-I value, so that the
   stride repeats exactly) and the sequence starts as that stride twice: consistent from the
   first evaluation, with the fit moving the second stride to the new gait. No hand-made guess
   enters anywhere; then a load-side pre-fit (:func:`prefit`);
3. the fit (:class:`sledmj.fit.fitter.Fitter`) in the case's mode; a MuJoCo (forward-mode) fit
   starts from the case's analytic result, fitting it first if there is none; a transition then
   hops between Delta k_swing basins (:func:`hop`) and keeps the best optimum;
4. the result, written atomically to ``<results>/<case>.json`` (``<case>-mujoco.json`` for the
   MuJoCo engine) as a :class:`sledmj.io.solution.Solution` whose extra keys carry the scores, the
   engine and mode, the algorithm, evaluations, wall time, seed, code version and the
   re-simulation on the other engine.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sledmj._version import __version__, git_commit
from sledmj.atomic import json_safe
from sledmj.engines import get_engine
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import RESULTS_DIR, ROOT, FitCase, case_parameters, case_ties
from sledmj.fit.checkpoint import Checkpoint
from sledmj.fit.cost import FitProblem, delta_k_swing
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings
from sledmj.model import LEGS, Model, Parameters, Schedule
from sledmj.model.parameters import k_pre_name, k_swing_name
from sledmj.solvers.periodic import DEFAULT_FREE, solve_periodic
from sledmj.fit.scores import Target, score
from sledmj.io.solution import Solution, load_solution
from sledmj.data.templates import load_templates

#: Parameters the steady first-gait orbit of a transition's cold start frees (no swing stiffness:
#: all stay at the Table-I value, so the stride repeats exactly).
STEADY_FREE: tuple[str, ...] = ("mu", "k", "k_r", "J", "l")

#: Optimiser settings a MuJoCo fit uses unless the case's ``[optimizer.mujoco]`` says otherwise:
#: a forward-mode stride costs ~30 ms there, so the budget is in hundreds, and the finite
#: differences need steps above the engine's event-location noise.
MUJOCO_OPTIMIZER = dict(penalties=(1e2, 1e4), restarts=1, max_evaluations=2500, max_run_evaluations=1000,
                        gradient_step=1e-3, initial_step=0.1, tol=1e-6, min_improvement=1e-2)


@dataclass(frozen=True)
class CaseResult:
    """What one fitted case produced."""

    case: FitCase
    solution: Solution
    fit: FitResult
    row: dict[str, Any]
    path: Path


def result_path(case: FitCase, results_dir: str | Path = RESULTS_DIR) -> Path:
    suffix = "" if case.engine == "analytic" else f"-{case.engine}"
    return Path(results_dir) / f"{case.name}{suffix}.json"


def build_target(case: FitCase) -> Target:
    """The case's target from its templates file."""
    ts = load_templates(case.templates)
    if case.kind == "gait":
        if case.gait not in ts.gaits:
            raise ValueError(f"{case.path}: [case] gait: {case.gait!r} has no template in {case.templates}")
        return Target.from_gait(ts.gaits[case.gait], rate_hz=ts.rate_hz, name=case.name)
    if case.transition not in ts.transitions:
        raise ValueError(f"{case.path}: [case] transition: {case.transition!r} has no template in {case.templates}")
    tpl = ts.transitions[case.transition]
    if case.occurrence is not None and case.occurrence >= tpl.n:
        raise ValueError(f"{case.path}: [case] occurrence: {case.occurrence} but {case.transition} has {tpl.n}")
    return Target.from_transition(tpl, rate_hz=ts.rate_hz, occurrence=case.occurrence, name=case.name)


def cold_start(case: FitCase, target: Target) -> tuple[Solution, dict[str, Any]]:
    """Table-I defaults (case bounds) through the periodic-orbit solver on the (first) template stride."""
    params = case_parameters(case)
    one = Parameters(p for n, p in params.items() if not n.endswith("_1") or not n.startswith("k_swing_"))
    # a transition starts from a steady orbit of its first gait (one swing stiffness per leg, the
    # Table-I value), repeated: a two-stride sequence that is consistent from the first evaluation
    steady = case.kind == "transition" or case.steady
    free = [n for n in (STEADY_FREE if steady else DEFAULT_FREE) if one[n].vary]
    force_mean = float(np.mean(target.force[0]))
    t0 = time.perf_counter()
    # the trust-region homotopy (method="trf"): slower than the default, but its stages end nearer
    # their minima, and the transition fits are sensitive to where their start lands
    res = solve_periodic(Model(one), target.timing[0], float(target.durations[0]), free_params=free,
                         force_mean=force_mean, name=case.name, method="trf")
    info = {"periodic_solver": res.message, "residual_norm": res.residual_norm, "gait": res.gait,
            "evaluations": res.evaluations, "seconds": time.perf_counter() - t0}
    values = res.solution.model.params.valuesdict()
    if case.kind == "gait":
        p = params.with_values({n: values[n] for n in one})
        return Solution(Model(p), res.solution.state0, 1, res.solution.schedule, name=case.name), info
    # transition: the steady first-gait stride twice; the fit moves the second towards the template
    vals = {n: values[n] for n in one}
    for leg in LEGS:
        n1 = k_swing_name(leg, 1)
        vals[n1] = float(np.clip(values[k_swing_name(leg, 0)], params[n1].min, params[n1].max))
    p = params.with_values(vals)
    row0 = res.solution.schedule.as_array()[0]
    table = np.vstack([row0, row0])
    return Solution(Model(p), res.solution.state0, 2, Schedule.from_array(table), name=case.name), info


def mujoco_settings(case: FitCase, doc_overrides: dict[str, Any] | None = None) -> OptimizerSettings:
    over = dict(MUJOCO_OPTIMIZER)
    over.update(doc_overrides or {})
    return replace(case.optimizer, **over)


def fit_case(case: FitCase, *, results_dir: str | Path = RESULTS_DIR, max_time: float | None = None,
             progress: bool = True, resume: bool = True, seed: int | None = None, write: bool = True,
             settings: OptimizerSettings | None = None, cross_check: bool = True) -> CaseResult:
    """Fit one case and write its result file (see the module docstring)."""
    t0 = time.perf_counter()
    commit = git_commit()  # the code this fit runs, read before it starts (the tree may change meanwhile)
    target = build_target(case)
    st = settings or (case.optimizer if case.engine == "analytic" else mujoco_settings(case, case.mujoco_optimizer))
    if seed is not None:
        st = replace(st, seed=seed)
    path = result_path(case, results_dir)
    start_info: dict[str, Any]
    if case.engine == "analytic" and case.mode == "prescribed":
        start, start_info = cold_start(case, target)
        engine = AnalyticEngine(dense=True)
    else:
        base = result_path(replace(case, engine="analytic", mode="prescribed"), results_dir)
        if base.is_file():
            start = load_solution(base)
            start_info = {"from": str(base.relative_to(ROOT) if base.is_relative_to(ROOT) else base)}
        else:
            start = fit_case(replace(case, engine="analytic", mode="prescribed"), results_dir=results_dir,
                             progress=progress, seed=seed, write=write, cross_check=False).solution
            start_info = {"from": "analytic fit of the same case (run first)"}
        start = Solution(Model(_with_case_vary(start.model.params, case)), start.state0, start.n_strides,
                         start.schedule, name=case.name)
        engine = get_engine(case.engine, **case.engine_settings) if case.engine == "mujoco" else AnalyticEngine(dense=True)
    prefit_info = None
    if case.mode == "prescribed" and case.prefit:
        start, prefit_info = prefit(start, target, case, st, engine)
        start_info["prefit"] = prefit_info
    problem = FitProblem.from_solution(start, target, replace(case.weights, residual=st.penalties[-1]),
                                       kind=case.kind, mode=case.mode, engine=engine, free_state=case.free_state,
                                       ties=case_ties(case))
    ckpt = Checkpoint(path.with_suffix(".ckpt.json")) if write else None
    fitter = Fitter(problem, st, progress=progress, checkpoint=ckpt, max_time=max_time, label=case.name)
    fit = fitter.run(problem.x0(), resume=resume)
    if case.mode == "prescribed" and case.screen_starts and fit.stop in ("completed", "max_evaluations"):
        problem, fit, start_info["hops"] = hop(problem, fit, target, case, st, engine, progress=progress)
    seconds = time.perf_counter() - t0
    ev = fit.evaluation
    scores = ev.scores.as_dict()
    row: dict[str, Any] = {"case": case.name, "engine": case.engine,
                           **{k: scores[k] for k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm")},
                           "evaluations": fit.evaluations + _extra_evaluations(start_info), "seconds": round(seconds, 2),
                           "result_path": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)}
    values = problem.decision_values(fit.x)
    full = {**{n: p.value for n, p in problem.space.items()}, **values}
    if case.kind == "transition":
        row["delta_k_swing"] = transition_delta(full)
        row["delta_k_swing_next"] = delta_k_swing(full)
    meta: dict[str, Any] = {
        "case": case.name, "case_file": str(case.path.relative_to(ROOT) if case.path.is_relative_to(ROOT) else case.path),
        "description": case.description, "kind": case.kind, "template": case.template_name,
        "occurrence": "mean" if case.occurrence is None else case.occurrence,
        "engine": case.engine, "mode": case.mode, "steady": case.steady,
        "scores": {k: scores[k] for k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm")},
        "residual_definition": ("norm of the 25 active periodicity residuals (MODEL.md section 6)" if case.kind == "gait"
                                else "norm of each stride's 9 event-consistency residuals (feet on the ground at "
                                     "their events, dz = 0 at the apex); the start-minus-end entries measure the gait change"),
        "cost": ev.cost, "cost_terms": ev.terms, "gaits": list(ev.gaits),
        "before_projection": {"scores": fit.before_projection.scores.as_dict(), "cost": fit.before_projection.cost},
        "projection": None if fit.projection is None else {
            "norm_before": fit.projection.norm_before, "norm_after": fit.projection.norm_after,
            "iterations": fit.projection.iterations, "evaluations": fit.projection.evaluations,
            "message": fit.projection.message},
        "targets": case.targets, "targets_met": case.check(scores), "paper": case.paper,
        "algorithm": st.algorithm, "optimizer": st.as_dict(), "weights": {**vars(case.weights), "residual": st.penalties[-1]},
        "evaluations": row["evaluations"], "fit_evaluations": fit.evaluations, "seconds": seconds, "stop": fit.stop,
        "seed": st.seed,
        "runs": fit.runs, "cold_start": start_info, "code_version": __version__, "git_commit": commit,
    }
    if case.kind == "transition":
        meta["delta_k_swing"] = row["delta_k_swing"]
        meta["delta_k_swing_next"] = row["delta_k_swing_next"]
        meta["delta_k_swing_definition"] = (
            "delta_k_swing: k_swing_<leg>_0 - k_pre_<leg>, the swing that starts in the first stride (and sets the "
            "second stride's touchdowns) against the swing that ended in the first stride's touchdown; this is the "
            "definition behind the paper's values (it reproduces them from the authors' transition files to 0.01). "
            "delta_k_swing_next: k_swing_<leg>_1 - k_swing_<leg>_0 (the swing starting in the second stride, which "
            "only acts after its liftoffs)")
    if case.kind == "transition":
        meta["sensitivity"] = sensitivity_scans(problem, fit.x)
    meta = json_safe(meta)
    sol = problem.to_solution(fit.x, name=case.name, meta=meta)
    if cross_check:
        try:
            meta["cross_engine"] = cross_engine(sol, target, case)
        except Exception as exc:  # the other engine is a check, never a reason to lose a fit
            meta["cross_engine"] = {"error": f"{type(exc).__name__}: {exc}"}
        meta = json_safe(meta)
        sol = Solution(sol.model, sol.state0, sol.n_strides, sol.schedule, name=sol.name, meta=meta)
    if write:
        sol.save(path)
        if ckpt is not None and fit.stop in ("completed", "max_evaluations"):
            ckpt.clear()  # kept only where a resume can go on: after Ctrl-C or a time limit
    return CaseResult(case, sol, fit, row, path)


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


def sensitivity_scans(problem: FitProblem, x: np.ndarray) -> dict[str, Any]:
    """Both Delta k_swing scans of a transition fit (:mod:`sledmj.fit.sensitivity`), JSON-ready.

    The held-events scan at the top level, the scan with re-solved events under ``consistent``;
    a scan that fails is recorded as ``{"error": ...}`` (it must not lose the fit).
    """
    from sledmj.fit.sensitivity import consistent_sensitivity, sensitivity

    try:
        out = sensitivity(problem, x)
    except Exception as exc:
        out = {"error": f"{type(exc).__name__}: {exc}"}
    try:
        out["consistent"] = consistent_sensitivity(problem, x)
    except Exception as exc:
        out["consistent"] = {"error": f"{type(exc).__name__}: {exc}"}
    return json_safe(out)


def rescan_sensitivity(case: FitCase, *, results_dir: str | Path = RESULTS_DIR) -> dict[str, Any]:
    """Recompute the sensitivity scans of a committed transition result and store them in it."""
    if case.kind != "transition":
        raise ValueError(f"{case.name}: the Delta k_swing scans are for transitions")
    path = result_path(case, results_dir)
    sol = load_solution(path)
    wr = float(sol.meta.get("weights", {}).get("residual", case.optimizer.penalties[-1]))
    problem = FitProblem.from_solution(sol, build_target(case), replace(case.weights, residual=wr), kind=case.kind,
                                       engine=AnalyticEngine(dense=True), free_state=case.free_state,
                                       ties=case_ties(case))
    scans = sensitivity_scans(problem, problem.x0())
    meta = dict(sol.meta)
    meta["sensitivity"] = scans
    Solution(sol.model, sol.state0, sol.n_strides, sol.schedule, name=sol.name, meta=meta).save(path)
    return scans


def imposed_problem(sol: Solution, target: Target, case: FitCase, deltas: dict[str, float], *,
                    residual_weight: float = 1e6, engine=None) -> FitProblem:
    """The transition problem with ``Delta k_swing`` imposed for the limbs in ``deltas``.

    ``k_swing_<leg>_0`` is tied to ``k_pre_<leg> + Delta`` (``k_pre`` free). ``k_pre`` starts
    midway between the pair of ``sol``, clipped so that both stiffnesses stay within their bounds.
    """
    from sledmj.model.legs import LIMB_TO_LEG

    params = sol.model.params
    ties: dict[str, tuple[str, float]] = {}
    for limb, dk in deltas.items():
        leg = LIMB_TO_LEG[limb]
        pre, post = k_pre_name(leg), k_swing_name(leg, 0)
        lo = max(params[pre].min, params[post].min - dk)
        hi = min(params[pre].max, params[post].max - dk)
        kpre = float(np.clip(0.5 * (params[pre].value + params[post].value - dk), lo, hi))
        params = params.set(pre, value=kpre, vary=True, min=lo, max=hi).set(post, value=kpre + dk, vary=False)
        ties[post] = (pre, float(dk))
    start = Solution(Model(params, sol.model.options), sol.state0, sol.n_strides, sol.schedule, name=sol.name)
    return FitProblem.from_solution(start, target, replace(case.weights, residual=residual_weight), kind=case.kind,
                                    free_state=case.free_state, ties=ties,
                                    engine=engine if engine is not None else AnalyticEngine(dense=True))


#: Simulations the release of the best Delta k hop may use (every Delta free again).
RELEASE_EVALUATIONS = 60000


def hop(problem: FitProblem, fit: FitResult, target: Target, case: FitCase, st: OptimizerSettings, engine, *,
        progress: bool = False) -> tuple[FitProblem, FitResult, dict[str, Any]]:
    """Basin hopping over Delta k_swing for a transition fit (``[screen]`` of its case).

    Two-stride fits have several optima with different Delta k patterns. From the free optimum,
    each pattern of ``screen.delta_starts`` (limbs ``LH, LF, RF, RH``; a generic grid; zeros are
    left free) is imposed (:func:`imposed_problem`) and fitted for ``screen.evaluations``
    simulations and projected onto ``R = 0``, so that the hops compare with the free optimum on
    the same footing. With ``screen.paper_evaluations`` the study's reported pattern (``[paper]
    delta_k_swing``, its other limbs free) is one more start, with that budget: the generic grid
    can miss a narrow basin, and a fit that ignored a better optimum the paper points to would
    misreport the data. The best imposed optimum, if it beats the free one, is released and
    fitted again with every Delta free (at most :data:`RELEASE_EVALUATIONS` simulations); the
    choice is by cost alone. Returns the winning problem and fit, and a record of every hop.
    Deterministic like the rest.
    """
    t0 = time.perf_counter()
    wr = st.penalties[-1]
    free_sol = problem.to_solution(fit.x, name=case.name)
    rows: list[dict[str, Any]] = []
    sub = replace(st, max_evaluations=case.screen_evaluations, max_run_evaluations=min(st.max_run_evaluations,
                  case.screen_evaluations // 3), restarts=2, max_time=None, project=True)
    best: tuple[float, FitProblem, FitResult] | None = None
    starts: list[tuple[str, dict[str, float], OptimizerSettings]] = []
    for deltas in case.screen_starts:
        imposed = {limb: float(d) for limb, d in zip(("LH", "LF", "RF", "RH"), deltas) if d != 0}
        if imposed:
            starts.append(("grid", imposed, sub))
    if case.screen_paper_evaluations:
        # the study's reported pattern as one more start, with the budget of a full fit's stage
        paper_sub = replace(st, max_evaluations=case.screen_paper_evaluations, max_time=None, project=True)
        starts.append(("paper", {k: float(v) for k, v in case.paper["delta_k_swing"].items()}, paper_sub))
    for k, (source, imposed, settings) in enumerate(starts):
        prob = imposed_problem(free_sol, target, case, imposed, residual_weight=wr, engine=engine)
        res = Fitter(prob, settings, progress=False, label=f"{case.name} hop {k}").run(prob.x0(), resume=False)
        full = {**{n: q.value for n, q in prob.space.items()}, **prob.decision_values(res.x)}
        rows.append({"source": source, "imposed": imposed, "cost": res.evaluation.cost,
                     "scores": res.evaluation.scores.as_dict(), "delta_k_swing": transition_delta(full),
                     "evaluations": res.evaluations})
        c = res.evaluation.cost
        if np.isfinite(c) and (best is None or c < best[0]):
            best = (c, prob, res)
    info: dict[str, Any] = {"free_cost": fit.evaluation.cost, "hops": rows, "released": None,
                            "evaluations": int(sum(r["evaluations"] for r in rows))}
    out_problem, out_fit = problem, fit
    if best is not None and best[0] < fit.evaluation.cost:
        hop_sol = best[1].to_solution(best[2].x, name=case.name)
        # release: the same decision space as the free fit, started at the best imposed optimum
        released = FitProblem.from_solution(
            Solution(Model(_with_case_vary(hop_sol.model.params, case), hop_sol.model.options), hop_sol.state0,
                     hop_sol.n_strides, hop_sol.schedule, name=case.name),
            target, replace(case.weights, residual=wr), kind=case.kind, mode=case.mode, engine=engine,
            free_state=case.free_state, ties=case_ties(case))
        res = Fitter(released, replace(st, max_evaluations=min(st.max_evaluations, RELEASE_EVALUATIONS), max_time=None),
                     progress=progress, label=f"{case.name} released").run(released.x0(), resume=False)
        info["released"] = {"from_hop": int(np.argmin([r["cost"] for r in rows])), "cost": res.evaluation.cost,
                            "scores": res.evaluation.scores.as_dict(), "evaluations": res.evaluations}
        info["evaluations"] += res.evaluations
        if res.evaluation.cost < fit.evaluation.cost:
            out_problem, out_fit = released, res
    info["seconds"] = time.perf_counter() - t0
    info["chosen"] = "free" if out_fit is fit else "released"
    return out_problem, out_fit, info


def transition_delta(values: dict[str, float]) -> dict[str, float]:
    """The paper's Delta k_swing per limb: ``k_swing_<leg>_0 - k_pre_<leg>`` (see the result's definition)."""
    from sledmj.model.legs import LEG_TO_LIMB

    out = {LEG_TO_LIMB[leg]: float(values[k_swing_name(leg, 0)] - values[k_pre_name(leg)]) for leg in LEGS}
    return {limb: out[limb] for limb in ("LH", "LF", "RF", "RH")}


def _extra_evaluations(info: dict[str, Any]) -> int:
    """Simulations of the pre-fit and the Delta k hops (the cold start's periodic solve not counted)."""
    return int((info.get("prefit") or {}).get("evaluations", 0) + (info.get("hops") or {}).get("evaluations", 0))


def _with_case_vary(params: Parameters, case: FitCase) -> Parameters:
    ref = case_parameters(case)
    out = params
    for n in params:
        if n in ref:
            out = out.set(n, vary=ref[n].vary, min=min(ref[n].min, params[n].value), max=max(ref[n].max, params[n].value))
    return out


def cross_engine(sol: Solution, target: Target, case: FitCase) -> dict[str, Any]:
    """Re-simulate ``sol`` in the forward mode on both engines: scores, |R| and event differences.

    The reference is the fitted sequence itself: the analytic prescribed-mode trajectory for an
    analytic fit, the fitting engine's forward run for a forward-mode fit. Differences are the
    largest event-time difference (stride fractions) and the largest relative stride-time
    difference against it.
    """
    out: dict[str, Any] = {}
    runs: dict[str, Any] = {}
    for name in ("analytic", "mujoco"):
        t0 = time.perf_counter()
        eng = get_engine(name, **(case.engine_settings if name == case.engine == "mujoco" else {})) \
            if name == "mujoco" else AnalyticEngine(dense=True)
        runs[name] = (eng.simulate(sol.model, sol.state0, sol.n_strides), time.perf_counter() - t0)
    if sol.schedule is not None:
        ref = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
        out["reference"] = "analytic, prescribed"
    else:
        ref = runs[case.engine][0]
        out["reference"] = f"{case.engine}, forward"
    for name, (tr, secs) in runs.items():
        entry: dict[str, Any] = {"mode": "forward", "success": bool(tr.success), "message": tr.message, "seconds": secs}
        if tr.success and tr.n_strides >= sol.n_strides:
            sc = score(tr, target)
            entry["scores"] = {k: v for k, v in sc.as_dict().items() if k in ("R2_T", "R2_F", "R2_D", "R2_w")}
            entry["residual_norm"] = float(np.linalg.norm(tr.residuals[: sol.n_strides][:, _cons_index(case)]))
            if ref.success and ref.n_strides >= sol.n_strides:
                T = ref.events[: sol.n_strides, 8:9]
                d = (tr.events[: sol.n_strides, :8] - ref.events[: sol.n_strides, :8]) / T
                d = (d + 0.5) % 1.0 - 0.5
                entry["max_event_difference"] = float(np.max(np.abs(d)))
                entry["max_duration_difference"] = float(
                    np.max(np.abs(tr.events[: sol.n_strides, 8] - ref.events[: sol.n_strides, 8]) / T[:, 0]))
        out[name] = entry
    return out


def _cons_index(case: FitCase) -> np.ndarray:
    from sledmj.fit.cost import EVENT_RESIDUALS
    from sledmj.solvers.periodic import ACTIVE_RESIDUALS

    return ACTIVE_RESIDUALS if case.kind == "gait" else EVENT_RESIDUALS
