"""The fitter ranks a point by whether its ``|R|`` meets the target before its cost.

ind2-tranr's warm refit from its committed result (|R| 2.1e-10) ended after the penalty stages at
|R| 1.0e-5 with the cost 0.06962 against the start's 0.06970; its projection onto R = 0 cost more
than the start and was rejected, and the fitter returned the unprojected point: lower cost, |R|
missing the case's 1e-6, where the start met it. Here the same situation on the quick problem:
a start that meets the target (``tol`` set just above its |R|), a fit whose penalty stage lowers
the cost by leaving R = 0, and a projection that does not get back (stalled: no step taken).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import sledmj.fit.fitter as fitter_module
from sledmj.fit.fitter import Fitter, OptimizerSettings, standing
from sledmj.fit.projection import project

from fit_problems import quick_problem

LM = OptimizerSettings(penalties=(1e2,), method="lm", restarts=0, lm_restarts=0, lm_iterations=30,
                       max_evaluations=400, project=True, seed=1)


def start_on_target():
    """The quick problem's start projected as far as it goes onto R = 0 (it stalls at |R| ~ 0.31),
    and a target ``tol`` that this start meets."""
    p = quick_problem()
    x0 = project(p.precise(), p.x0(), tol=1e-9).x
    r0 = p.evaluate(x0).scores.residual_norm
    return x0, 1.1 * r0


def test_a_fit_that_misses_the_target_returns_the_start_that_met_it(monkeypatch):
    x0, tol = start_on_target()
    st = replace(LM, tol=tol)
    # the set-up: unprojected, the fit's best point costs less than the start and misses the target
    free = Fitter(quick_problem(), replace(st, project=False), progress=False).run(x0)
    start = quick_problem().evaluate(x0)
    assert free.evaluation.cost < start.cost
    assert free.evaluation.scores.residual_norm > tol >= start.scores.residual_norm
    monkeypatch.setattr(fitter_module, "project", lambda prob, x, tol: project(prob, x, tol=tol, max_iter=0))
    fit = Fitter(quick_problem(), st, progress=False).run(x0)
    assert fit.evaluation.scores.residual_norm <= tol  # before the fix: the fit's point, |R| ~ 0.58
    np.testing.assert_array_equal(fit.x, x0)
    assert not fit.projection.success and "ranks above the start" in fit.projection.message


def test_a_projection_that_meets_the_target_is_kept_when_it_ranks_above_the_start():
    """The real projection from the fit's point gets |R| back under the target (it stalls near 0.30,
    below ``tol``) at a cost below the start's: the projected point is returned."""
    x0, tol = start_on_target()
    fit = Fitter(quick_problem(), replace(LM, tol=tol), progress=False).run(x0)
    start = quick_problem().evaluate(x0)
    assert fit.evaluation.scores.residual_norm <= tol
    assert fit.evaluation.cost < start.cost
    assert not np.array_equal(fit.x, x0)


def test_standing_orders_the_target_before_the_cost():
    ev = quick_problem().evaluate(quick_problem().x0())  # |R| 5.4
    assert standing(ev, None) == (True, -ev.cost)
    assert standing(ev, 1.0) == (False, -ev.cost)
    assert standing(ev, 1.0) < (True, -1e12)
