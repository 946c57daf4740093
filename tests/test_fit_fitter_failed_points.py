"""The fitter never returns a point whose strides do not simulate from a start that does.

A failed simulation fills the residual vector with FAILED_ENTRY (cost = the vector's length, 243
here), which is below the start's cost at any penalty weight (21286 at ``w_r`` = 1e2): before
the fix the first Levenberg-Marquardt step into a failing region was accepted and recorded as the
best point, and the fit returned it as "completed" (the survey's Individual 1 window s069, fifth
stride). Here the simulation is made to fail beyond a bound on one variable that the step crosses.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import sledmj.fit.fitter as fitter_module
from sledmj.fit.fitter import Fitter, OptimizerSettings
from sledmj.fit.problem import _Sim
from sledmj.fit.projection import ProjectionResult, project, simulates

from fit_problems import quick_problem

LM = OptimizerSettings(penalties=(1e2, 1e4), method="lm", restarts=0, lm_restarts=0, lm_iterations=30,
                       max_evaluations=400, project=False, seed=1)


def failing(problem, name: str, bound: float):
    """``problem`` with its simulation failing where the scaled ``name`` exceeds ``bound``."""
    j = problem.names.index(name)
    ok = problem._simulate_new

    def simulate(x):
        if x[j] > bound:
            problem.evaluations += 1
            return _Sim(None, None, None, None)
        return ok(x)

    problem._simulate_new = simulate
    problem._last = None
    return problem


def start_cost(x0, wr=None) -> float:
    return quick_problem().evaluate(x0, residual_weight=wr).cost


def assert_no_worse_than_start(fit, problem, x0):
    assert fit.evaluation.success, fit.evaluation.message
    assert simulates(problem, fit.x)
    assert np.isfinite(fit.evaluation.scores.R2_w)
    assert fit.evaluation.cost <= start_cost(x0)


def test_the_failure_region_is_where_the_unconstrained_fit_goes():
    """The set-up: the fit without a failing region moves ``k`` from 1 to ~2.8, and a failed
    point's (finite) cost is below the start's."""
    problem = quick_problem()
    x0 = problem.x0()
    fit = Fitter(problem, LM, progress=False).run(x0)
    assert fit.x[problem.names.index("k")] > 1.5
    bad = failing(quick_problem(), "k", 1.5)
    assert not simulates(bad, np.where(np.arange(x0.size) == 0, 2.0, x0))
    assert bad.cost(np.where(np.arange(x0.size) == 0, 2.0, x0)) < start_cost(x0)


@pytest.mark.parametrize("penalties", [(1e2, 1e4), (1e6,)])
def test_levenberg_marquardt_rejects_steps_into_a_failing_region(penalties):
    problem = failing(quick_problem(), "k", 1.5)
    x0 = problem.x0()
    fit = Fitter(problem, replace(LM, penalties=penalties), progress=False).run(x0)
    assert_no_worse_than_start(fit, problem, x0)
    assert fit.stop == "completed"
    assert fit.x[problem.names.index("k")] <= 1.5
    assert all(np.isfinite(c) and c < 1e3 * start_cost(x0, 1e2) for _, c in fit.history)


@pytest.mark.parametrize("algorithm,bound", [("LN_BOBYQA", 1.2), ("LN_SBPLX", 1.5), ("LD_SLSQP", 1.5)])
def test_nlopt_runs_do_not_record_failed_points(algorithm, bound):
    """(Before the fix each of these returned a failed point; SLSQP's at k = 0.52, a point whose
    strides fail without the patched region.)"""
    problem = failing(quick_problem(), "k", bound)
    x0 = problem.x0()
    st = replace(LM, method="nlopt", algorithm=algorithm, penalties=(1e2,), max_evaluations=300,
                 max_run_evaluations=300)
    fit = Fitter(problem, st, progress=False).run(x0)
    assert_no_worse_than_start(fit, problem, x0)
    assert fit.x[problem.names.index("k")] <= bound


def test_the_projection_does_not_step_onto_a_failed_point():
    """From the start |R| = 5.4 > sqrt(25) = 5, the norm of a failed point's FAILED_ENTRY-filled R:
    the old line search took the failed point as a decrease. Fail where the first step goes."""
    clean = quick_problem()
    x0 = clean.x0()
    first = project(clean, x0, max_iter=1)
    assert first.norm_before > 5.0 and first.norm_after < first.norm_before
    j = int(np.argmax(first.x - x0))  # the variable the first full step raises most
    problem = failing(quick_problem(), clean.names[j], float(x0[j] + 0.5 * (first.x[j] - x0[j])))
    proj = project(problem, x0, max_iter=5)
    assert simulates(problem, proj.x)
    assert proj.norm_after <= proj.norm_before
    assert proj.norm_after == pytest.approx(float(np.linalg.norm(problem.consistency(proj.x))))


def test_a_projection_that_lands_on_a_failed_point_is_rejected(monkeypatch):
    problem = failing(quick_problem(), "k", 1.5)
    x0 = problem.x0()
    monkeypatch.setattr(problem, "precise", lambda: problem)

    def bad_projection(p, x, *, tol=1e-6, max_iter=40):
        y = np.array(x, dtype=float)
        y[p.names.index("k")] = 2.0
        return ProjectionResult(y, 1.0, 0.0, 1, 0, True, "converged")

    monkeypatch.setattr(fitter_module, "project", bad_projection)
    fit = Fitter(problem, replace(LM, project=True), progress=False).run(x0)
    assert_no_worse_than_start(fit, problem, x0)
    np.testing.assert_array_equal(fit.x, fit.projection.x)
    assert not fit.projection.success and "rejected" in fit.projection.message
    assert fit.evaluation.cost == fit.before_projection.cost


def test_nothing_simulates_the_stop_says_so():
    problem = failing(quick_problem(), "k", -np.inf)
    x0 = problem.x0()
    fit = Fitter(problem, replace(LM, project=True), progress=False).run(x0)
    assert fit.stop == "failed" and "could be simulated" in fit.stop_message
    assert not fit.evaluation.success
    np.testing.assert_array_equal(fit.x, x0)


def test_a_fit_never_returns_more_than_its_start_costs():
    """Stages at w_r = 1e6 (R bought with the template) then 1e2 (the problem's own weight), and
    the projection: whatever they do, the result costs at most what the start does."""
    problem = failing(quick_problem(), "k", 1.5)
    x0 = problem.x0()
    fit = Fitter(problem, replace(LM, penalties=(1e6, 1e2), project=True), progress=False).run(x0)
    assert_no_worse_than_start(fit, problem, x0)
