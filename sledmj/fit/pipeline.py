"""A case, end to end: template -> cold start -> NLopt fit -> result file (and cross-engine check).

:func:`fit_case` is what ``python -m sledmj.fit`` runs for each case:

1. the target (:class:`sledmj.fit.scores.Target`) from the committed templates;
2. **cold start** from Table-I defaults (with the case's bounds) through the periodic-orbit
   solver on the template's timing and duration, then a load-side pre-fit
   (:mod:`sledmj.fit.coldstart`); or, with ``start=FILE`` (``--start FILE``), a **warm start**
   from that solution's parameters, state and schedule (:func:`sledmj.fit.coldstart.warm_start`;
   no cold start, no pre-fit; ``cold_start: {"from": FILE, "cost", "gradient_norm",
   "gradient_largest"}`` in the result's meta: the start's cost and projected gradient,
   :func:`sledmj.fit.coldstart.start_gradient`);
3. the fit (:class:`sledmj.fit.fitter.Fitter`) in the case's mode; a MuJoCo (forward-mode) fit
   starts from the case's analytic result, fitting it first if there is none; a cold-started
   transition is fitted again from the cold fits of its two gaits and keeps the best fit
   (:func:`sledmj.fit.coldstart.other_starts`), then
   hops between Delta k_swing basins (:func:`sledmj.fit.hop.hop`) and keeps the best optimum,
   and gets its Delta k_swing scans (:mod:`sledmj.fit.sensitivity`);
4. the result, written atomically to ``<results>/<case>.json`` (``<case>-mujoco.json`` for the
   MuJoCo engine) as a :class:`sledmj.io.solution.Solution` whose extra keys carry the scores, the
   engine and mode, the algorithm, evaluations, wall time, seed, code version and the
   re-simulation on the other engine (:mod:`sledmj.fit.crossengine`).

What is written where, and when (:mod:`sledmj.fit.output`): a finished fit writes
``<case>.json``; a fit stopped early (Ctrl-C, the time limit) writes ``<case>.partial.json`` and
replaces ``<case>.json`` only when it is better (residual within the case's tolerance first,
then the higher R2_w). The default results folder is the git-ignored ``fitting/runs``
(:func:`sledmj.config.runs_dir`); ``results_dir=fitting/results`` regenerates the committed
results. A fit holds ``<case>.lock`` while it runs, so a second fit of the same result is
refused; a resumed checkpoint is announced (``note``).
"""

from __future__ import annotations

import hashlib
import sys
import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from sledmj._version import __version__, git_commit
from sledmj.atomic import json_safe
from sledmj.engines import get_engine
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import RESULTS_DIR, RUNS_DIR, FitCase, case_ties
from sledmj.fit.checkpoint import Checkpoint, CheckpointError
from sledmj.fit.coldstart import (STEADY_FREE, cold_start, other_starts, prefit, start_gradient, warm_start,
                                  with_case_vary)
from sledmj.fit.crossengine import cross_engine
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings
from sledmj.fit.hop import RELEASE_EVALUATIONS, hop, imposed_problem
from sledmj.fit.runcontrol import _BudgetBar, _Interrupts, _resume_note, _shown, _stderr_note, check_max_time
from sledmj.fit.output import FINISHED, ResultLock, better, describe, existing_scores, partial_path, tolerance
from sledmj.fit.problem import FitProblem
from sledmj.fit.scores import Target
from sledmj.fit.sensitivity import sensitivity_scans
from sledmj.errors import SolutionFileError
from sledmj.io.solution import Solution, load_solution
from sledmj.model import Model
from sledmj.model.parameters import delta_k_swing, delta_k_swing_next
from sledmj.data.templates import load_templates

# names of the pieces, importable from here as before
__all__ = ["CaseResult", "MUJOCO_OPTIMIZER", "RELEASE_EVALUATIONS", "STEADY_FREE", "build_target", "case_ties",
           "cold_start", "cross_engine", "fit_case", "hop", "imposed_problem", "mujoco_settings", "prefit",
           "rescan_sensitivity", "result_path", "sensitivity_scans", "targets_line"]

#: Optimiser settings a MuJoCo fit uses unless the case's ``[optimizer.mujoco]`` says otherwise:
#: a forward-mode stride costs ~30 ms there, so the budget is in hundreds, and the finite
#: differences need steps above the engine's event-location noise.
MUJOCO_OPTIMIZER = dict(penalties=(1e2, 1e4), restarts=1, max_evaluations=2500, max_run_evaluations=1000,
                        gradient_step=1e-3, initial_step=0.1, tol=1e-6, min_improvement=1e-2)


@dataclass(frozen=True)
class CaseResult:
    """What one fitted case produced.

    ``path``: the file that holds this fit's result (``<case>.json``, or ``<case>.partial.json``
    when a stopped fit did not replace the result there); ``stop``: why the fit ended
    (``completed``, ``max_evaluations``, ``max_time``, ``interrupted``); ``written``: the files
    written; ``message``: what happened to them, in words (empty for a finished fit).
    """

    case: FitCase
    solution: Solution
    fit: FitResult
    row: dict[str, Any]
    path: Path
    stop: str = "completed"
    written: tuple[Path, ...] = ()
    message: str = ""

    @property
    def finished(self) -> bool:
        return self.stop in FINISHED


def result_path(case: FitCase, results_dir: str | Path = RUNS_DIR) -> Path:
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


def fit_case(case: FitCase, *, results_dir: str | Path = RUNS_DIR, max_time: float | None = None,
             progress: bool = True, resume: bool = True, seed: int | None = None, write: bool = True,
             settings: OptimizerSettings | None = None, cross_check: bool = True,
             note: Callable[[str], None] | None = None, start: str | Path | None = None) -> CaseResult:
    """Fit one case and write its result file (see the module docstring and :mod:`sledmj.fit.output`).

    ``max_time``: the optimiser's wall-time limit in seconds, overriding the case's ``[optimizer]
    max_time`` (0: the optimiser stops at once, after the cold start and pre-fit that build its
    start, and a partial result is written; NaN or negative:
    ``ValueError``). ``note(text)`` receives the notes (resumed checkpoint, stale lock, what a
    stopped fit wrote); default: stderr. With ``write`` the result's lock is held throughout
    (:class:`sledmj.fit.output.ResultLock`). ``start``: a solution file to start from instead of
    the cold start (and the pre-fit), its parameters clipped into the case's bounds
    (:func:`sledmj.fit.coldstart.warm_start`; a file that is not of the case's kind or strides:
    :class:`sledmj.errors.SolutionFileError`); a fit that would write over it is refused.
    """
    check_max_time(max_time)
    note = note or _stderr_note
    path = result_path(case, results_dir)
    warm = None
    if start is not None:
        if write and Path(start).resolve() == path.resolve():
            raise SolutionFileError(f"{start}: the fit's start is the result it would write; give another --results-dir")
        warm = warm_start(case, start, note)  # checked before the lock is taken and any work done
        warm_info = {"from": _shown(Path(start)), **start_identity(Path(start))}
    with (ResultLock(path, note=note) if write else nullcontext()), _Interrupts() as intr:
        return _fit_case(case, path, intr, results_dir=results_dir, max_time=max_time, progress=progress,
                         resume=resume, seed=seed, write=write, settings=settings, cross_check=cross_check, note=note,
                         warm=None if warm is None else (warm, warm_info))


def start_identity(path: Path) -> dict[str, Any]:
    """What identifies a warm start's file after it is overwritten (a result refitted from itself):
    the SHA-256 of its bytes, and the ``git_commit`` and ``|R|`` its meta records, where it has them
    (the file was read and checked by :func:`warm_start` already)."""
    ident: dict[str, Any] = {"sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    meta = load_solution(path).meta
    if meta.get("git_commit"):
        ident["git_commit"] = meta["git_commit"]
    rn = (meta.get("scores") or {}).get("residual_norm")
    if rn is not None:
        ident["residual_norm"] = rn
    return ident


def _fit_case(case: FitCase, path: Path, intr: _Interrupts, *, results_dir: str | Path, max_time: float | None,
              progress: bool, resume: bool, seed: int | None, write: bool, settings: OptimizerSettings | None,
              cross_check: bool, note: Callable[[str], None],
              warm: tuple[Solution, dict[str, Any]] | None = None) -> CaseResult:
    t0 = time.perf_counter()
    commit = git_commit()  # the code this fit runs, read before it starts (the tree may change meanwhile)
    target = build_target(case)
    st = settings or (case.optimizer if case.engine == "analytic" else mujoco_settings(case, case.mujoco_optimizer))
    if seed is not None:
        st = replace(st, seed=seed)

    def phase(text: str) -> None:
        if progress:
            print(f"{case.name}: {text}", file=sys.stderr, flush=True)

    start_info: dict[str, Any]
    if warm is not None:
        phase(f"warm start from {warm[1]['from']} (no cold start, no pre-fit)")
        start, start_info = warm[0], dict(warm[1])
        engine = get_engine(case.engine, **case.engine_settings) if case.engine == "mujoco" else AnalyticEngine(dense=True)
    elif case.engine == "analytic" and case.mode == "prescribed":
        phase("cold start (Table-I defaults, periodic-orbit solve on the template's timing)")
        start, start_info = cold_start(case, target)
        engine = AnalyticEngine(dense=True)
    else:
        analytic = replace(case, engine="analytic", mode="prescribed")
        base = result_path(analytic, results_dir)
        committed = result_path(analytic, RESULTS_DIR)
        if not base.is_file() and committed.is_file():
            base = committed  # the committed analytic result of the same case
        if base.is_file():
            start = load_solution(base)
            start_info = {"from": _shown(base)}
        else:
            phase("no analytic result to start from: fitting the analytic case first")
            start = fit_case(analytic, results_dir=results_dir, progress=progress, seed=seed, write=write,
                             cross_check=False, note=note).solution
            if intr.seen:
                raise KeyboardInterrupt  # the analytic fit was stopped (and wrote its partial result)
            start_info = {"from": "analytic fit of the same case (run first)"}
        start = Solution(Model(with_case_vary(start.model.params, case)), start.state0, start.n_strides,
                         start.schedule, name=case.name)
        engine = get_engine(case.engine, **case.engine_settings) if case.engine == "mujoco" else AnalyticEngine(dense=True)
    prefit_info = None
    if case.mode == "prescribed" and case.prefit and warm is None:
        phase(f"load-side pre-fit (up to {case.prefit_evaluations} simulations)")
        start, prefit_info = prefit(start, target, case, st, engine)
        start_info["prefit"] = prefit_info
        if intr.seen:
            raise KeyboardInterrupt  # stopped before the fit proper: nothing worth writing yet
    problem = FitProblem.from_solution(start, target, replace(case.weights, residual=st.penalties[-1]),
                                       kind=case.kind, mode=case.mode, engine=engine, free_state=case.free_state,
                                       ties=case_ties(case))
    ckpt = Checkpoint(path.with_suffix(".ckpt.json")) if write else None
    limit = max_time if max_time is not None else st.max_time
    x0 = problem.x0()
    if warm is not None:  # is the start stationary for this problem? (one exact Jacobian)
        start_info.update(start_gradient(problem, x0))
    spent = 0.0
    bars: list[_BudgetBar] = []
    fitter = Fitter(problem, st, progress=False, checkpoint=ckpt, max_time=max_time, label=case.name,
                    callback=lambda evals, cost: bars[0].callback(evals, cost) if bars else None)
    if ckpt is not None:
        _resume_note(ckpt, fitter, x0, resume, limit, case.name, note)
        if resume:
            try:
                got = ckpt.load()
                spent = got.seconds if got is not None else 0.0
            except CheckpointError:
                pass
    phase(f"fit: {len(st.penalties)} penalty stages x {st.restarts + 1} runs, up to {st.max_evaluations} simulations"
          + (f", time limit {limit:g} s" if limit is not None else ", no time limit"))
    bar = _BudgetBar(progress, case.name, limit, spent, problem)
    bars.append(bar)
    try:
        fit = fitter.run(x0, resume=resume)
    finally:
        bar.close()
    if (warm is None and case.kind == "transition" and case.engine == "analytic" and case.mode == "prescribed"
            and fit.stop in FINISHED and not intr.seen):
        phase("free fit again from the cold fits of the two gaits' single-stride cases; the best kept")
        try:
            problem, fit, start_info["other_starts"] = other_starts(problem, fit, target, case, st, engine)
        except KeyboardInterrupt:  # keep the first start's optimum: it is written as a partial result
            intr.seen = True
    if case.mode == "prescribed" and case.screen_starts and fit.stop in FINISHED and not intr.seen:
        phase(f"basin hopping over {len(case.screen_starts) + bool(case.screen_paper_evaluations)} Delta k_swing "
              "patterns (no time limit)")
        try:
            problem, fit, start_info["hops"] = hop(problem, fit, target, case, st, engine, progress=False)
        except KeyboardInterrupt:  # keep the free optimum: it is written as a partial result
            intr.seen = True
    stop = "interrupted" if intr.seen else fit.stop
    finished = stop in FINISHED
    seconds = time.perf_counter() - t0
    ev = fit.evaluation
    scores = ev.scores.as_dict()
    tol = tolerance(case.targets)
    partial = partial_path(path)
    old, why = existing_scores(path, case=case.name, engine=case.engine, mode=case.mode) if write else (None, "")
    replaces = write and (finished or (old is not None and better(scores, old, tol)))
    holder = path if (replaces or not write) else partial
    row: dict[str, Any] = {"case": case.name, "engine": case.engine,
                           **{k: scores[k] for k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm")},
                           "evaluations": fit.evaluations + _extra_evaluations(start_info), "seconds": round(seconds, 2),
                           "result_path": _shown(holder), "stop": stop}
    values = problem.decision_values(fit.x)
    full = {**{n: p.value for n, p in problem.space.items()}, **values}
    if case.kind == "transition":
        row["delta_k_swing"] = delta_k_swing(full)
        row["delta_k_swing_next"] = delta_k_swing_next(full)
    met = case.check(scores)
    meta: dict[str, Any] = {
        "case": case.name, "case_file": _shown(case.path),
        "description": case.description, "kind": case.kind, "template": case.template_name,
        "occurrence": "mean" if case.occurrence is None else case.occurrence,
        "engine": case.engine, "mode": case.mode, "steady": case.steady,
        "scores": {k: scores[k] for k in ("R2_T", "R2_F", "R2_D", "R2_w", "residual_norm")},
        "residual_definition": ("norm of the 25 active periodicity residuals (docs/model.md section 6)" if case.kind == "gait"
                                else "norm of each stride's 9 event-consistency residuals (feet on the ground at "
                                     "their events, dz = 0 at the apex); the start-minus-end entries measure the gait change"),
        "cost": ev.cost, "cost_terms": ev.terms, "gaits": list(ev.gaits),
        "before_projection": {"scores": fit.before_projection.scores.as_dict(), "cost": fit.before_projection.cost},
        "projection": None if fit.projection is None else {
            "norm_before": fit.projection.norm_before, "norm_after": fit.projection.norm_after,
            "iterations": fit.projection.iterations, "evaluations": fit.projection.evaluations,
            "message": fit.projection.message},
        "targets": case.targets, "targets_met": met, "paper": case.paper,
        "algorithm": fit.method or st.algorithm, "optimizer": st.as_dict(), "weights": {**vars(case.weights), "residual": st.penalties[-1]},
        "evaluations": row["evaluations"], "fit_evaluations": fit.evaluations, "seconds": seconds, "stop": stop,
        "partial": not finished,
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
    # the scans and the other engine's check are for a result that stands (not after Ctrl-C)
    extras = stop != "interrupted" and (replaces or not write)
    try:
        if case.kind == "transition" and extras:
            phase("Delta k_swing sensitivity scans")
            meta["sensitivity"] = sensitivity_scans(problem, fit.x)
        meta = json_safe(meta)
        sol = problem.to_solution(fit.x, name=case.name, meta=meta)
        if cross_check and extras:
            phase("cross-engine check")
            try:
                meta["cross_engine"] = cross_engine(sol, target, case)
            except Exception as exc:  # the other engine is a check, never a reason to lose a fit
                meta["cross_engine"] = {"error": f"{type(exc).__name__}: {exc}"}
            meta = json_safe(meta)
            sol = Solution(sol.model, sol.state0, sol.n_strides, sol.schedule, name=sol.name, meta=meta)
    except KeyboardInterrupt:  # Ctrl-C during the checks: the fit is kept, as a stopped one
        intr.seen = True
    if intr.seen and stop != "interrupted":
        stop, finished = "interrupted", False
        replaces = write and old is not None and better(scores, old, tol)
        holder = path if (replaces or not write) else partial
        row["stop"], row["result_path"] = stop, _shown(holder)
        meta.update(stop=stop, partial=True)
        meta = json_safe(meta)
        sol = problem.to_solution(fit.x, name=case.name, meta=meta)
    written: list[Path] = []
    message = ""
    if write:
        if finished:
            if old is not None and better(old, scores, tol):
                note(f"{case.name}: this finished fit ({describe(scores)}) replaces a better result "
                     f"({describe(old)}) in {_shown(path)}")
            sol.save(path)
            written.append(path)
            partial.unlink(missing_ok=True)  # superseded by the finished fit
            if ckpt is not None:
                ckpt.clear()
        else:
            sol.save(partial)
            written.append(partial)
            reason = {"max_time": "time limit reached", "interrupted": "interrupted (Ctrl-C)"}.get(stop, fit.stop_message)
            message = (f"{case.name}: stopped early ({reason}) after {row['evaluations']} simulations; "
                       f"its best point ({describe(scores)}) is in {_shown(partial)}")
            if replaces:
                sol.save(path)
                written.append(path)
                message += (f", and it replaces {_shown(path)} ({describe(old)}), which it beats" if old is not None
                            else f", and in {_shown(path)}")
            elif old is not None:
                message += f"; {_shown(path)} is kept ({describe(old)}, better)"
            else:
                message += f"; {_shown(path)} is not written ({why})"
            if ckpt is not None and ckpt.path.is_file():
                message += f"; a rerun resumes from {_shown(ckpt.path)} (--fresh starts over)"
    row["written"] = [_shown(w) for w in written]
    row["targets"] = dict(case.targets)
    row["targets_met"] = met
    return CaseResult(case, sol, fit, row, holder, stop, tuple(written), message)


def targets_line(res: CaseResult) -> str:
    """One line: which of the case's floors (the paper's, ``[targets]``) the fit met, score against floor."""
    scores = res.solution.meta.get("scores", {})
    met = res.row.get("targets_met", {})
    parts = []
    for k, floor in res.case.targets.items():
        v = scores.get(k)
        shown = "n/a" if v is None else (f"{v:.1e}" if k == "residual_norm" else f"{v:.4f}")
        bound = f"{floor:g}" if k == "residual_norm" else f"{floor:.2f}"
        if k == "residual_norm":
            parts.append(f"|R| {shown} {'<=' if met.get(k) else '>'} {bound} {'met' if met.get(k) else 'MISSED'}")
        else:
            parts.append(f"{k} {shown} {'>=' if met.get(k) else '<'} {bound} {'met' if met.get(k) else 'MISSED'}")
    if not parts:
        return f"{res.case.name}: no targets in its case file"
    n_met = sum(bool(v) for v in met.values())
    head = f"{res.case.name}: targets (the paper's floors) met {n_met} of {len(met)}"
    if not res.finished:
        head += f" (partial result: {res.stop})"
    return head + ": " + "; ".join(parts)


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
    with ResultLock(path):  # no fit may write this result meanwhile
        scans = sensitivity_scans(problem, problem.x0())
        meta = dict(sol.meta)
        meta["sensitivity"] = scans
        Solution(sol.model, sol.state0, sol.n_strides, sol.schedule, name=sol.name, meta=meta).save(path)
    return scans


def _extra_evaluations(info: dict[str, Any]) -> int:
    """Simulations of the pre-fit, the other starts' fits and the Delta k hops (the periodic solves not counted)."""
    return int((info.get("prefit") or {}).get("evaluations", 0) + (info.get("hops") or {}).get("evaluations", 0)
               + (info.get("other_starts") or {}).get("evaluations", 0))
