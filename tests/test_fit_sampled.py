"""The fit's sampled terms: admissibility and friction, their exact Jacobian, and friction in fits.

The exact Jacobian of the admissibility and friction entries (state sensitivities at the sample
and event times, :mod:`sledmj.fit.sample_sens`) against central differences of the problem's own
residual vector, with a step study; the state at the samples against the engine's dense output;
a fit whose start leans beyond a (lowered) friction limit ends within it; the committed results
are within the feet's friction, so the default term leaves their cost and Jacobian as they were.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.admissibility import FOOT_FRICTION, FRICTION_MARGIN, N_FRICTION
from sledmj.fit.cases import RESULTS_DIR, case_ties, load_case
from sledmj.fit.fitter import Fitter, OptimizerSettings
from sledmj.fit.pipeline import build_target
from sledmj.fit.problem import FitProblem
from sledmj.fit.sample_sens import sample_states
from sledmj.io.solution import load_solution

from fit_problems import quick_problem

ANALYTIC_RESULTS = ("ind1-rotl", "ind1-rotr", "ind1-tranl", "ind1-tranr", "ind2-rotl", "ind2-tranr",
                    "ind1-rotl-tranr", "ind1-rotl-tranl", "ind1-tranr-rotl")


#: Solutions of the step study (a derivative check, not a check of a result): the ind1-rotl fit as
#: committed at a93316a, where the study reaches 1e-8. On the refitted result (J at its upper
#: bound, M_L and l_t within 4e-5 of theirs) the admissibility rows bottom out at 1.2e-6 (steps
#: 1e-4, 1e-5, 1e-6: 5.9e-5, 1.2e-6, 1.5e-5: truncation as h^2, then rounding).
STUDY = {"ind1-rotl": Path(__file__).resolve().parent / "data" / "ind1-rotl-a93316a.json"}


def _problem(name: str, solution: Path | None = None, **weights) -> FitProblem:
    case = load_case(name)
    sol = load_solution(solution or RESULTS_DIR / f"{name}.json")
    return FitProblem.from_solution(sol, build_target(case), replace(case.weights, **weights), kind=case.kind,
                                    engine=AnalyticEngine(dense=True, rtol=1e-12, atol=1e-12),
                                    free_state=case.free_state, ties=dict(case_ties(case)))


def _central(problem: FitProblem, x: np.ndarray, sl: slice, h: float) -> np.ndarray:
    """Central differences of ``residuals[sl]``; within ``h`` of a bound (clipping holds x there) the
    second-order one-sided difference inwards, ``(-3 r(x) + 4 r(x + h) - r(x + 2h)) / 2h``, so that
    every column's truncation falls as ``h^2`` (the refitted ind1-rotl has J, M_L and l_t at or
    within 4e-5 of their bounds: a first-order one-sided column stopped the study at 2e-5)."""
    cols = []
    r0 = problem.residuals(x)[sl]

    def at(j: int, step: float) -> np.ndarray:
        xs = x.copy()
        xs[j] += step
        return problem.residuals(xs)[sl]

    for j in range(x.size):
        up, down = x[j] + 2 * h <= problem.upper[j], x[j] - 2 * h >= problem.lower[j]
        if up and down:
            cols.append((at(j, h) - at(j, -h)) / (2 * h))
        elif up:
            cols.append((-3 * r0 + 4 * at(j, h) - at(j, 2 * h)) / (2 * h))
        else:
            cols.append((3 * r0 - 4 * at(j, -h) + at(j, -2 * h)) / (2 * h))
    return np.array(cols).T


def test_sample_states_are_the_engines_states_and_give_its_tension_derivative():
    p = _problem("ind1-tranr-rotl")
    values, y0, table = p._arrays(p.x0())
    n = p.n_strides
    T = table[:n, 8]
    starts = np.concatenate([[0.0], np.cumsum(T)[:-1]])
    times = np.concatenate([starts[k] + np.linspace(0.01, 0.99, 11) * T[k] for k in range(n)])
    ss = sample_states(p.model, values, y0, n, table, times, rtol=1e-12, atol=1e-12)
    assert ss.status == 0
    traj = p.runner.simulate(values, y0, n, table)
    np.testing.assert_allclose(ss.y, traj.dense(times), rtol=0, atol=1e-12)
    from sledmj.engines.analytic import jacobians as jac

    jj = p.runner.jacobians(values, y0, n, table, grid=times)
    g = np.empty(jac.NZ)
    P = len(ss.param_names)
    for i in range(times.size):  # the tension's derivative from the state's equals the engine's
        jac.tension_grad(np.ascontiguousarray(ss.y[i]), ss.c, g)
        d = g[:16] @ ss.dy[i]
        d[16:16 + P] += g[16:] @ ss.dc_dp
        ref = np.concatenate([jj.dtension_dy0[i], jj.dtension_dp[i], jj.dtension_dtau[i]])
        np.testing.assert_allclose(d, ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("name,limit,best", [
    ("ind1-rotl", 0.3, 1e-8),
    # two strides: the differences themselves are limited by the tugline's slack/taut switches
    pytest.param("ind1-tranr-rotl", 0.3, 2e-5, marks=pytest.mark.slow),
])
def test_sampled_jacobian_matches_central_differences_with_a_step_study(name, limit, best):
    """Perturbed off the committed point so that feet dip and legs lean past a lowered limit
    (``pytest -s`` prints the study: docs/derivatives.md section 7 quotes it)."""
    p = _problem(name, STUDY.get(name), residual=1e4, admissibility=1e4)
    p.friction_limit = limit
    x = np.clip(p.x0() + 0.02 * np.random.default_rng(1).normal(size=p.n), p.lower, p.upper)
    sim = p._simulate(x)
    assert np.count_nonzero(sim.adm_kinds) > 0 and np.count_nonzero(sim.fric_kinds) > 0
    e0 = p.evaluations
    _, J = p.jacobian(x)
    assert p.evaluations == e0  # no difference columns (and x's simulation is the one just made)
    for term in ("admissibility", "friction"):
        sl = getattr(p.layout, term)
        errs = {}
        for h in (1e-4, 1e-5, 1e-6):
            Jf = _central(p, x, sl, h)
            errs[h] = np.abs(J[sl] - Jf).max() / np.abs(Jf).max()
        print(f"{name} {term}: {np.count_nonzero(np.abs(J[sl]).max(axis=1))} active rows, relative error by step "
              + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in errs.items()))
        # the step study: truncation falls with h until rounding; the best step agrees to `best`
        assert min(errs.values()) < best, f"{term}: {errs}"
        assert errs[1e-4] > errs[1e-5], f"{term}: no truncation trend {errs}"


def test_friction_constant_is_the_mujoco_feet():
    xml = (Path(__file__).parents[1] / "models" / "quad_load.xml").read_text()
    assert re.search(r'friction="2 0 0"', xml) and FOOT_FRICTION == 2.0
    spec = pytest.importorskip("sledmj.engines.mujoco.spec")
    assert spec.PhysicsSettings.friction == FOOT_FRICTION


def test_a_fit_cannot_land_beyond_friction():
    """Where the fit without the term leans to ``lean``, the fit with a limit ``lean - 0.1`` ends within it."""
    st = OptimizerSettings(penalties=(1e2,), restarts=1, max_evaluations=800, max_run_evaluations=350,
                           min_improvement=0.0, project=False, seed=1)
    q = quick_problem()
    free = FitProblem(q.space, q.model, q.target, replace(q.weights, friction=0.0), kind="gait")
    assert free.n_friction == 0
    x0 = free.x0()
    res0 = Fitter(free, st, progress=False).run(x0)
    problem = quick_problem()
    assert problem.n_friction == N_FRICTION
    lean = _max_lean(problem, res0.x)
    problem.friction_limit = lean - 0.1
    assert _max_lean(problem, x0) > problem.friction_limit  # the start leans beyond it too
    res = Fitter(problem, st, progress=False).run(x0)
    assert res.evaluation.success
    assert _max_lean(problem, res.x) <= problem.friction_limit + 2e-3


def _max_lean(problem: FitProblem, x: np.ndarray) -> float:
    from sledmj.fit.admissibility import _friction

    sim = problem._simulate(x)
    return float(_friction(sim.traj, problem.n_strides, 100, 0.0)[0].max())  # finer than the term's samples


@pytest.mark.parametrize("name", ANALYTIC_RESULTS)
def test_committed_results_are_within_friction_so_the_default_term_leaves_them_unchanged(name):
    case = load_case(name)
    sol = load_solution(RESULTS_DIR / f"{name}.json")
    on = FitProblem.from_solution(sol, build_target(case), case.weights, kind=case.kind,
                                  free_state=case.free_state, ties=dict(case_ties(case)))
    assert on.weights.friction > 0 and on.friction_limit == FOOT_FRICTION - FRICTION_MARGIN
    x = on.x0()
    r = on.residuals(x)
    assert np.all(r[on.layout.friction] == 0.0)
    off = FitProblem.from_solution(sol, build_target(case), replace(case.weights, friction=0.0), kind=case.kind,
                                   free_state=case.free_state, ties=dict(case_ties(case)))
    np.testing.assert_array_equal(r[: off.layout.size], off.residuals(x))
