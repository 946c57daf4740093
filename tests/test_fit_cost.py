"""The cost and its scores on known solutions (the authors' anchors) and on a template target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sledmj.engines import get_engine
from sledmj.fit.cost import FAILED_ENTRY, CostWeights, FitProblem
from sledmj.fit.pipeline import transition_delta
from sledmj.scores import Target, score

from test_fit_helpers import quick_problem


@pytest.fixture(scope="module")
def rotl(reference_dir):
    from sledmj.anchor import read_anchor

    return read_anchor(reference_dir / "anchor-solutions" / "P3_Individual_1_RL.mat")


def test_scores_of_the_authors_rotl_solution(rotl):
    sol = rotl.solution
    target = Target.from_anchor(rotl)
    problem = FitProblem.from_solution(sol, target, CostWeights(timing=2.0, force=1.0, duration=3.0, residual=10.0),
                                       kind="gait")
    ev = problem.evaluate(problem.x0())
    assert ev.success
    assert ev.scores.R2_T == pytest.approx(0.9928, abs=5e-5)
    assert ev.scores.R2_D == pytest.approx(0.9267, abs=5e-5)
    ref = score(get_engine("analytic").simulate(sol.model, sol.state0, 1, sol.schedule), target)
    assert ev.scores.R2_F == pytest.approx(ref.R2_F, abs=1e-9)
    assert ev.scores.R2_w == pytest.approx((ref.R2_T + ref.R2_F + ref.R2_D) / 3, abs=1e-9)  # equal weights
    # the authors' solution is not periodic: |R| is their R9 norm, 0.0229
    assert ev.consistency_norm == pytest.approx(0.0229, abs=5e-5)
    # each template term is its weight times 1 - R2; the consistency term is w_r |R|^2
    assert ev.terms["timing"] == pytest.approx(2.0 * (1 - ev.scores.R2_T), rel=1e-9)
    assert ev.terms["force"] == pytest.approx(1.0 * (1 - ev.scores.R2_F), rel=1e-9)
    assert ev.terms["duration"] == pytest.approx(3.0 * (1 - ev.scores.R2_D), rel=1e-9)
    assert ev.terms["residual"] == pytest.approx(10.0 * ev.consistency_norm**2, rel=1e-9)
    assert ev.cost == pytest.approx(sum(ev.terms.values()), rel=1e-12)
    r = problem.residuals(problem.x0())
    assert float(r @ r) == pytest.approx(ev.cost, rel=1e-12)


def test_transition_anchor_gives_the_papers_delta_k(reference_dir):
    from sledmj.anchor import read_anchor

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    dk = transition_delta(a.solution.model.params.valuesdict())
    assert dk["LH"] == pytest.approx(-23.8, abs=0.01) and dk["RH"] == pytest.approx(23.11, abs=0.01)
    problem = FitProblem.from_solution(a.solution, Target.from_anchor(a), CostWeights(), kind="transition")
    ev = problem.evaluate(problem.x0())
    assert ev.consistency_norm == pytest.approx(0.0228, abs=5e-5)  # the 9 event residuals of both strides
    assert ev.scores.extras["residual_norm_all"] > 1.0  # the start-minus-end entries: the gait changed
    assert ev.gaits == ("TranR", "RotL")


def test_template_cost_matches_the_scores():
    problem = quick_problem()
    ev = problem.evaluate(problem.x0())
    w = problem.weights
    expected = (w.timing * (1 - ev.scores.R2_T) + w.force * (1 - ev.scores.R2_F) + w.duration * (1 - ev.scores.R2_D)
                + w.residual * ev.consistency_norm**2)
    assert ev.cost == pytest.approx(expected, rel=1e-10)


def test_a_failed_simulation_costs_a_fixed_penalty():
    from sledmj.engines.analytic import AnalyticEngine

    problem = quick_problem()
    short = FitProblem(problem.space, problem.model, problem.target, problem.weights, kind="gait", mode="forward",
                       engine=AnalyticEngine(max_stride_time=0.1))  # no stride ends that soon
    r = short.residuals(short.x0())
    assert np.all(r == FAILED_ENTRY) and r.size == problem.residuals(problem.x0()).size
    ev = short.evaluate(short.x0())
    assert not ev.success and math.isnan(ev.scores.R2_T) and "stride" in ev.message
