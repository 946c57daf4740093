"""One window's fit: a pure function of its inputs (the window, its start, the settings, a seed).

:func:`fit_window` is what each Dask task runs. It builds the transition-kind fitting problem
(:class:`sledmj.fit.problem.FitProblem`: timing, tension and duration of the recorded strides,
each stride's 9 event-consistency residuals, admissibility and touchdown order) from the start
(:mod:`sledmj.survey.start`), fits it with the project's fitter (:class:`sledmj.fit.fitter.Fitter`:
Levenberg-Marquardt on the exact Jacobians, penalty stages, then the projection onto ``|R| <=
tol``), computes the intervals (:mod:`sledmj.survey.uncertainty`) and re-simulates the fit in the
event-driven mode for ``fitted_gaits``. It returns a JSON-ready dict; it reads and writes no
file (the caller writes the result, :mod:`sledmj.survey.run`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from sledmj.atomic import json_safe
from sledmj.survey.start import solution_from_json as _solution_from_json  # noqa: F401 (also profile's)

#: Version of the per-window result format.
FORMAT = "sledmj-survey-window/1"

LIMBS = ("LH", "LF", "RF", "RH")

#: Starts tried for an added stride of a grown window (``--start grow``) before giving up.
MAX_TRIES = 5


@dataclass(frozen=True)
class SurveySettings:
    """How every window is fitted (one setting for the whole survey, so windows compare).

    Weights: the template terms equally (``R2_w`` is their mean), admissibility and touchdown
    order as in the committed transition cases. Optimiser: penalty stages ``penalties``, each a
    Levenberg-Marquardt run of at most ``lm_iterations`` iterations (``lm_restarts`` perturbed
    restarts), then the projection to ``|R| <= tol``. ``max_time``: seconds per window (None:
    no limit). ``level``: of the confidence intervals.
    """

    timing: float = 1.0
    force: float = 1.0
    duration: float = 1.0
    admissibility: float = 1e4
    order: float = 1e2
    penalties: tuple[float, ...] = (1e2, 1e4, 1e6)
    lm_iterations: int = 30
    lm_restarts: int = 0
    lm_ftol: float = 1e-6
    max_evaluations: int = 4000
    max_time: float | None = 120.0
    tol: float = 1e-6
    project: bool = True
    level: float = 0.95

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["penalties"] = list(self.penalties)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SurveySettings":
        d = dict(d)
        if "penalties" in d:
            d["penalties"] = tuple(d["penalties"])
        return cls(**d)


def fit_window(window: dict[str, Any], start: dict[str, Any], settings: dict[str, Any], seed: int) -> dict[str, Any]:
    """Fit one window (all inputs plain JSON-ready data, so the task ships to any worker).

    Args:
        window: :meth:`sledmj.survey.windows.Window.to_json`.
        start: ``{"solution": <solution JSON dict>, "how": ..., "path": ...}``.
        settings: :meth:`SurveySettings.as_dict`.
        seed: seeds the fitter (restart perturbations, NLopt).

    Returns: the window's result (keys of the survey's ``--json`` ``windows`` entries, plus
    ``solution``, the fitted two-or-more-stride solution, and ``uncertainty``).
    """
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.fitter import Fitter, OptimizerSettings
    from sledmj.fit.problem import FitProblem
    from sledmj.fit.terms import CostWeights
    from sledmj.survey.uncertainty import laplace
    from sledmj.survey.windows import Window

    t0 = time.perf_counter()
    c0 = time.process_time()
    w = Window.from_json(window)
    st = SurveySettings.from_dict(settings)
    sol = _solution_from_json(start["solution"])
    weights = CostWeights(timing=st.timing, force=st.force, duration=st.duration, residual=st.penalties[-1],
                          admissibility=st.admissibility, order=st.order)
    engine = AnalyticEngine(dense=True)
    opt = OptimizerSettings(penalties=tuple(st.penalties), restarts=st.lm_restarts, lm_restarts=st.lm_restarts,
                            lm_iterations=st.lm_iterations, lm_ftol=st.lm_ftol, max_evaluations=st.max_evaluations,
                            max_run_evaluations=st.max_evaluations, max_time=st.max_time, tol=st.tol,
                            project=st.project, seed=int(seed), method="lm")
    # a start shorter than the window (--start grow): fit its strides, then add one stride at a
    # time (from the cheapest of several starts of that stride, sledmj.survey.chain) and refit
    stages, options, last_ok = [], [(sol, None)], None
    while True:
        k = min(options[0][0].n_strides, w.n_strides)
        target = w.head(k).target() if k < w.n_strides else w.target()
        # an added stride is fitted from each of its starts (at most MAX_TRIES) and the fit of
        # lowest cost among those that score is kept (the fitter never returns a point worse
        # than its start, so a poor start ends poor rather than failed: the first that scores
        # need not be the best)
        tries, best = [], None
        for sol, how in options[:MAX_TRIES]:
            cand = FitProblem.from_solution(sol, target, weights, kind="transition", engine=engine)
            got = Fitter(cand, opt, progress=False, label=w.key).run(cand.x0(), resume=False)
            tries.append({"start": how, "R2_w": got.evaluation.scores.R2_w, "stop": got.stop,
                          "evaluations": got.evaluations,
                          "cost": float(got.evaluation.cost) if np.isfinite(got.evaluation.cost) else None})
            if best is None or (_scored(got) and (not _scored(best[1]) or got.evaluation.cost < best[1].evaluation.cost)):
                best = (cand, got)
        problem, fit = best
        stages.append({"strides": k, "R2_w": fit.evaluation.scores.R2_w, "tries": tries,
                       "cpu_seconds": time.process_time() - c0})
        if not _scored(fit) and last_ok is not None:
            # no start of the added stride could be fitted: the window's result is the last
            # stage that was (``strides_fitted`` < the window's strides: not usable, stats.usable)
            problem, fit, target = last_ok
            break
        if k >= w.n_strides or not _scored(fit):
            break
        last_ok = (problem, fit, target)
        options = _added_stride(problem.to_solution(fit.x, name=w.key), w, weights, engine,
                                start.get("extend", {}).get(str(k), []))
    ev = fit.evaluation
    values = {**{n: p.value for n, p in problem.space.items()}, **problem.decision_values(fit.x)}
    unc = laplace(problem, fit.x, level=st.level)
    fitted = problem.to_solution(fit.x, name=w.key)
    fitted_gaits, forward = _forward_gaits(fitted, target)
    sc = ev.scores
    b = w.boundary
    bd = unc["boundaries"][b]
    dk = {k: bd["delta_k_swing"][k]["value"] for k in LIMBS}
    result = {
        "format": FORMAT, "key": w.key, "recording": w.recording, "file": w.file,
        "first_stride": w.first_stride, "strides": list(w.strides), "gaits": list(w.gaits),
        "boundary": b, "boundary_stride": w.first_stride + b, "transition": w.boundary_transition,
        "change": w.is_change, "start_s": w.start_s,
        "fitted_gaits": fitted_gaits, "prescribed_gaits": list(ev.gaits),
        "R2_T": sc.R2_T, "R2_F": sc.R2_F, "R2_D": sc.R2_D, "R2_w": sc.R2_w, "residual_norm": sc.residual_norm,
        # a Delta k the data do not determine is not reported as a number (its estimate stays below)
        "delta_k_swing": {k: (dk[k] if bd["delta_k_swing"][k]["identifiable"] else None) for k in LIMBS},
        "delta_k_swing_ci": {k: bd["delta_k_swing"][k]["ci"] for k in LIMBS},
        "delta_k_swing_estimate": dk,
        "delta_k_swing_definition": {k: bd["delta_k_swing"][k]["definition"] for k in LIMBS},
        "identifiable": {**{f"delta_k_swing_{k}": bd["delta_k_swing"][k]["identifiable"] for k in LIMBS},
                         **{f"{pair}_pair": bd["pairs"][pair]["identifiable"] for pair in ("hind", "fore")},
                         **{n: e["identifiable"] for n, e in unc["parameters"].items()}},
        "pairs": bd["pairs"],
        "parameters": {n: values[n] for n in unc["parameters"]},
        "uncertainty": unc,
        "cost": ev.cost, "cost_terms": ev.terms, "stop": fit.stop, "evaluations": fit.evaluations,
        "projection": None if fit.projection is None else {
            "norm_before": fit.projection.norm_before, "norm_after": fit.projection.norm_after,
            "success": fit.projection.success, "message": fit.projection.message},
        "forward": forward, "start": {"how": start.get("how", ""), "path": start.get("path", "")},
        "settings": st.as_dict(), "seed": int(seed), "algorithm": fit.method,
        "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
        "stages": stages if len(stages) > 1 else None,
        "strides_fitted": problem.n_strides,
        "solution": fitted.to_json_dict(),
    }
    return json_safe(result)


def _scored(fit) -> bool:
    """Whether a fit ended where its strides simulate (a failed simulation scores R2_w NaN or None)."""
    v = fit.evaluation.scores.R2_w
    return v is not None and bool(np.isfinite(v))


def _added_stride(fitted, w, weights, engine, candidates: list[dict[str, Any]]) -> list[tuple[Any, dict]]:
    """``fitted`` (``k`` strides) with stride ``k`` added, one solution per start of that stride:
    the repeat of the last stride and the ``candidates`` (:func:`sledmj.survey.chain.extension_candidates`),
    cheapest first by the cost of the ``k + 1``-stride window at the start (a start whose
    simulation fails costs the failure penalty); each with ``{"start": how, "cost": ...}``."""
    from sledmj.fit.problem import FitProblem
    from sledmj.survey.chain import apply_candidate
    from sledmj.survey.start import extend

    k = fitted.n_strides
    base = extend(fitted, k + 1)
    options = [(base, "repeat of the last stride")] + [(apply_candidate(base, k, c), c["how"]) for c in candidates]
    target = w.head(k + 1).target() if k + 1 < w.n_strides else w.target()
    out = []
    for sol, how in options:
        p = FitProblem.from_solution(sol, target, weights, kind="transition", engine=engine)
        ev = p.evaluate(p.x0())
        cost = float(ev.cost) if np.isfinite(ev.cost) else float("inf")
        out.append((cost, sol, how))
    out.sort(key=lambda t: t[0])
    return [(sol, f"{how} (start cost {cost:.4g})") for cost, sol, how in out]


def _forward_gaits(sol, target) -> tuple[list[str], dict[str, Any]]:
    """Gaits of the fitted solution re-simulated event-driven (no schedule), and that run's scores."""
    from sledmj.data.gaits import gait_of_timing
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.scores import score

    try:
        tr = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides)
    except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
        return [], {"success": False, "message": f"{type(exc).__name__}: {exc}"}
    if not tr.success or tr.n_strides < sol.n_strides:
        return [], {"success": False, "message": tr.message, "strides": int(tr.n_strides)}
    timing = tr.schedule.normalised_timing()[: sol.n_strides]
    sc = score(tr, target)
    return [gait_of_timing(t) for t in timing], {"success": True, "message": tr.message,
                                                  **{k: v for k, v in sc.as_dict().items() if k.startswith("R2_")}}
