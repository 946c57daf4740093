"""Basin hopping over Delta k_swing for transition fits (the ``[screen]`` table of a case).

Two-stride fits have several optima with different Delta k_swing patterns (the paper's Delta,
:func:`sledmj.model.parameters.delta_k_swing`); :func:`hop` imposes patterns
(:func:`imposed_problem`), fits each, and releases the best.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import FitCase, case_ties
from sledmj.fit.coldstart import with_case_vary
from sledmj.fit.fitter import Fitter, FitResult, OptimizerSettings, standing
from sledmj.fit.problem import FitProblem
from sledmj.fit.scores import Target
from sledmj.io.solution import Solution
from sledmj.model import LIMBS, Model
from sledmj.model.legs import LIMB_TO_LEG
from sledmj.model.parameters import delta_k_swing, k_pre_name, k_swing_name


def imposed_problem(sol: Solution, target: Target, case: FitCase, deltas: dict[str, float], *,
                    residual_weight: float = 1e6, engine=None) -> FitProblem:
    """The transition problem with ``Delta k_swing`` imposed for the limbs in ``deltas``.

    ``k_swing_<leg>_0`` is tied to ``k_pre_<leg> + Delta`` (``k_pre`` free). ``k_pre`` starts
    midway between the pair of ``sol``, clipped so that both stiffnesses stay within their bounds.
    """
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


#: Simulations the release of a Delta k hop may use (every Delta free again).
RELEASE_EVALUATIONS = 60000
#: How many of the best hops are released (every Delta free again), each whether or not it beat the free optimum.
RELEASES = 2
#: A hop is released only where its cost is at most this many times the free optimum's: the
#: releases that won (ind1-rotl-tranr's paper hop at 0.019 against 0.0225, ind1-rotl-tranl's at
#: 0.0172 against 0.0185, d067a8b) started within 1.2 times it; those that started tens to 10^5
#: times above it ended above the free optimum in every fit measured (docs/performance.md).
RELEASE_WITHIN = 2.0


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
    misreport the data. Where the local runs are Levenberg-Marquardt, a start that does not
    simulate is tried at half its pattern, and skipped if that does not simulate either (it
    cannot leave it; NLopt's derivative-free runs still try the whole pattern). Each row records
    the ``pattern`` asked for and the Delta ``imposed``. The best :data:`RELEASES` imposed optima,
    whether or not they beat the free one (but only those within :data:`RELEASE_WITHIN` times its
    cost), are released and fitted again with every Delta free (at
    most :data:`RELEASE_EVALUATIONS` simulations each); the best of the free optimum and the
    released fits is kept, ranked by ``|R|`` within the target ``tol`` first, then the cost (the
    fitter's :func:`~sledmj.fit.fitter.standing`). Returns the winning problem and fit, and a
    record of every hop (``releases``: each release; ``released``: the one kept, if any).
    Deterministic like the rest.
    """
    t0 = time.perf_counter()
    wr = st.penalties[-1]
    free_sol = problem.to_solution(fit.x, name=case.name)
    rows: list[dict[str, Any]] = []
    sub = replace(st, max_evaluations=case.screen_evaluations, max_run_evaluations=min(st.max_run_evaluations,
                  case.screen_evaluations // 3), restarts=2, max_time=None, project=True)
    ranked: list[tuple[tuple[bool, float], int, FitProblem, FitResult]] = []
    tol = st.tol  # the hops are projected (project=True below)
    starts: list[tuple[str, dict[str, float], OptimizerSettings]] = []
    for deltas in case.screen_starts:
        imposed = {limb: float(d) for limb, d in zip(LIMBS, deltas) if d != 0}
        if imposed:
            starts.append(("grid", imposed, sub))
    if case.screen_paper_evaluations:
        # the study's reported pattern as one more start, with the budget of a full fit's stage
        paper_sub = replace(st, max_evaluations=case.screen_paper_evaluations, max_time=None, project=True)
        starts.append(("paper", {k: float(v) for k, v in case.paper["delta_k_swing"].items()}, paper_sub))
    for k, (source, pattern, settings) in enumerate(starts):
        imposed = pattern
        prob = imposed_problem(free_sol, target, case, imposed, residual_weight=wr, engine=engine)
        fitter = Fitter(prob, settings, progress=False, label=f"{case.name} hop {k}")
        if fitter.local_method() == "lm":
            ev0 = prob.evaluate(prob.x0())
            if not ev0.success:
                # Levenberg-Marquardt cannot leave a start that does not simulate (every residual is
                # the failure constant, the Jacobian 0): the pattern at half its size instead, once
                # (from an optimum whose Delta is already large, +-20 on top of it often puts a
                # stance leg on the ground), and skipped if that does not simulate either
                half = {limb: 0.5 * d for limb, d in imposed.items()}
                prob_half = imposed_problem(free_sol, target, case, half, residual_weight=wr, engine=engine)
                ev_half = prob_half.evaluate(prob_half.x0())
                if ev_half.success:
                    imposed, prob = half, prob_half
                    fitter = Fitter(prob, settings, progress=False, label=f"{case.name} hop {k} (half)")
                else:
                    rows.append({"source": source, "pattern": pattern, "imposed": imposed, "cost": ev0.cost,
                                 "scores": ev0.scores.as_dict(),
                                 "delta_k_swing": delta_k_swing({**{n: q.value for n, q in prob.space.items()},
                                                                 **prob.decision_values(prob.x0())}),
                                 "evaluations": 2, "skipped": f"the imposed start does not simulate ({ev0.message}), "
                                                              "nor at half the pattern"})
                    continue
        res = fitter.run(prob.x0(), resume=False)
        full = {**{n: q.value for n, q in prob.space.items()}, **prob.decision_values(res.x)}
        rows.append({"source": source, "pattern": pattern, "imposed": imposed, "cost": res.evaluation.cost,
                     "scores": res.evaluation.scores.as_dict(), "delta_k_swing": delta_k_swing(full),
                     "evaluations": res.evaluations})
        if np.isfinite(res.evaluation.cost):
            ranked.append((standing(res.evaluation, tol), len(rows) - 1, prob, res))
    info: dict[str, Any] = {"free_cost": fit.evaluation.cost, "hops": rows, "released": None, "releases": [],
                            "evaluations": int(sum(r["evaluations"] for r in rows))}
    out_problem, out_fit = problem, fit
    # release the best RELEASES hops, whether or not they beat the free optimum: an imposed
    # pattern's optimum is held off its basin's floor by the imposed Delta, and the released fit
    # can end below the free optimum from a hop that stood above it (ind1-tranr-rotl)
    ranked.sort(key=lambda t: t[0], reverse=True)
    for _, k, prob, hres in ranked[:RELEASES]:
        if not hres.evaluation.cost <= RELEASE_WITHIN * fit.evaluation.cost:
            info["releases"].append({"from_hop": k, "cost": hres.evaluation.cost, "evaluations": 0,
                                     "skipped": f"the hop's cost is over {RELEASE_WITHIN:g} times the free optimum's"})
            continue
        hop_sol = prob.to_solution(hres.x, name=case.name)
        # release: the same decision space as the free fit, started at the imposed optimum
        released = FitProblem.from_solution(
            Solution(Model(with_case_vary(hop_sol.model.params, case), hop_sol.model.options), hop_sol.state0,
                     hop_sol.n_strides, hop_sol.schedule, name=case.name),
            target, replace(case.weights, residual=wr), kind=case.kind, mode=case.mode, engine=engine,
            free_state=case.free_state, ties=case_ties(case))
        res = Fitter(released, replace(st, max_evaluations=min(st.max_evaluations, RELEASE_EVALUATIONS), max_time=None),
                     progress=progress, label=f"{case.name} released {k}").run(released.x0(), resume=False)
        rec = {"from_hop": k, "cost": res.evaluation.cost, "scores": res.evaluation.scores.as_dict(),
               "evaluations": res.evaluations}
        info["releases"].append(rec)
        info["evaluations"] += res.evaluations
        if standing(res.evaluation, tol) > standing(out_fit.evaluation, tol):
            out_problem, out_fit = released, res
            info["released"] = rec
    info["seconds"] = time.perf_counter() - t0
    info["chosen"] = "free" if out_fit is fit else "released"
    return out_problem, out_fit, info
