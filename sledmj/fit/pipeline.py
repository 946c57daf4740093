"""A case, end to end: template -> cold start -> NLopt fit -> result file (and cross-engine check).

:func:`fit_case` is what ``python -m sledmj.fit`` runs for each case:

1. the target (:class:`sledmj.fit.scores.Target`) from the committed templates;
2. **cold start** from Table-I defaults (with the case's bounds) through the periodic-orbit
   solver on the template's timing and duration, then a load-side pre-fit
   (:mod:`sledmj.fit.coldstart`);
3. the fit (:class:`sledmj.fit.fitter.Fitter`) in the case's mode; a MuJoCo (forward-mode) fit
   starts from the case's analytic result, fitting it first if there is none; a transition then
   hops between Delta k_swing basins (:func:`sledmj.fit.hop.hop`) and keeps the best optimum,
   and gets its Delta k_swing scans (:mod:`sledmj.fit.sensitivity`);
4. the result, written atomically to ``<results>/<case>.json`` (``<case>-mujoco.json`` for the
   MuJoCo engine) as a :class:`sledmj.io.solution.Solution` whose extra keys carry the scores, the
   engine and mode, the algorithm, evaluations, wall time, seed, code version and the
   re-simulation on the other engine (:mod:`sledmj.fit.crossengine`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from sledmj._version import __version__, git_commit
from sledmj.atomic import json_safe
from sledmj.engines import get_engine
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import RESULTS_DIR, ROOT, FitCase, case_ties
from sledmj.fit.checkpoint import Checkpoint
from sledmj.fit.coldstart import STEADY_FREE, cold_start, prefit, with_case_vary
from sledmj.fit.crossengine import cross_engine
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings
from sledmj.fit.hop import RELEASE_EVALUATIONS, hop, imposed_problem
from sledmj.fit.problem import FitProblem
from sledmj.fit.scores import Target
from sledmj.fit.sensitivity import sensitivity_scans
from sledmj.io.solution import Solution, load_solution
from sledmj.model import Model
from sledmj.model.parameters import delta_k_swing, delta_k_swing_next
from sledmj.data.templates import load_templates

# names of the pieces, importable from here as before
__all__ = ["CaseResult", "MUJOCO_OPTIMIZER", "RELEASE_EVALUATIONS", "STEADY_FREE", "build_target", "case_ties",
           "cold_start", "cross_engine", "fit_case", "hop", "imposed_problem", "mujoco_settings", "prefit",
           "rescan_sensitivity", "result_path", "sensitivity_scans"]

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
        start = Solution(Model(with_case_vary(start.model.params, case)), start.state0, start.n_strides,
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
        row["delta_k_swing"] = delta_k_swing(full)
        row["delta_k_swing_next"] = delta_k_swing_next(full)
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


def _extra_evaluations(info: dict[str, Any]) -> int:
    """Simulations of the pre-fit and the Delta k hops (the cold start's periodic solve not counted)."""
    return int((info.get("prefit") or {}).get("evaluations", 0) + (info.get("hops") or {}).get("evaluations", 0))
