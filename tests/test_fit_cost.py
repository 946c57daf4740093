"""The cost and its scores on known solutions (the authors' anchors) and on a template target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sledmj.engines import get_engine
from sledmj.fit.cost import FAILED_ENTRY, CostWeights, FitProblem
from sledmj.model.parameters import delta_k_swing
from sledmj.fit.scores import Target, score

from fit_problems import quick_problem


@pytest.fixture(scope="module")
def rotl(reference_dir):
    from sledmj.io.anchor import read_anchor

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
    from sledmj.io.anchor import read_anchor

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    dk = delta_k_swing(a.solution.model.params.valuesdict())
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
    # the guess's legs lean beyond the feet's friction: the friction term (on by default) adds its share
    assert ev.terms["friction"] > 0
    assert ev.cost == pytest.approx(expected + ev.terms["friction"], rel=1e-10)
    r = problem.residuals(problem.x0())
    assert ev.terms["friction"] == pytest.approx(float(r[problem.layout.friction] @ r[problem.layout.friction]), rel=1e-12)


def test_a_failed_simulation_costs_a_fixed_penalty():
    from sledmj.engines.analytic import AnalyticEngine

    problem = quick_problem()
    short = FitProblem(problem.space, problem.model, problem.target, problem.weights, kind="gait", mode="forward",
                       engine=AnalyticEngine(max_stride_time=0.1))  # no stride ends that soon
    r = short.residuals(short.x0())
    # the forward mode has no sampled (admissibility, friction) terms: the prescribed vector less them
    assert np.all(r == FAILED_ENTRY) and r.size == short.layout.size
    assert short.n_friction == 0 and r.size == problem.residuals(problem.x0()).size - problem.n_friction
    ev = short.evaluate(short.x0())
    assert not ev.success and math.isnan(ev.scores.R2_T) and "stride" in ev.message


def test_admissibility_flags_a_foot_that_dips_before_its_touchdown(reference_dir):
    from sledmj.io.anchor import read_anchor
    from sledmj.engines.analytic.dynamics import pack_constants
    from sledmj.fit.cost import ADMISSIBILITY_SAMPLES, admissibility_violations

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_RL_TR_Individual_1.mat")
    sol = a.solution
    traj = get_engine("analytic").simulate(sol.model, sol.state0, 2, sol.schedule)
    v = admissibility_violations(traj, pack_constants(sol.model), 2).reshape(-1, 5)
    assert v.shape == (2 * ADMISSIBILITY_SAMPLES, 5)
    assert v[:, 0].max() > 0.05  # BL (LH) re-emerges ahead of the hip, then dips below ground
    assert np.all(v >= 0)
    # the term enters the cost with its weight, and only when asked for
    target = Target.from_anchor(a)
    on = FitProblem.from_solution(sol, target, CostWeights(admissibility=1e2), kind="transition")
    off = FitProblem.from_solution(sol, target, CostWeights(), kind="transition")
    ev_on, ev_off = on.evaluate(on.x0()), off.evaluate(off.x0())
    assert ev_on.terms["admissibility"] == pytest.approx(1e2 * float(v.ravel() @ v.ravel()), rel=1e-9)
    assert "admissibility" not in ev_off.terms
    assert ev_on.cost == pytest.approx(ev_off.cost + ev_on.terms["admissibility"], rel=1e-9)
    assert on.residuals(on.x0()).size == off.residuals(off.x0()).size + v.size


def test_a_fitted_single_stride_is_admissible():
    from sledmj.engines.analytic.dynamics import pack_constants
    from sledmj.fit.cases import RESULTS_DIR
    from sledmj.fit.cost import admissibility_violations
    from sledmj.io.solution import load_solution

    path = RESULTS_DIR / "ind1-rotl.json"
    if not path.is_file():
        pytest.skip("result not committed")
    sol = load_solution(path)
    traj = get_engine("analytic").simulate(sol.model, sol.state0, 1, sol.schedule)
    assert np.max(admissibility_violations(traj, pack_constants(sol.model), 1)) == 0.0


def test_order_term_penalises_a_swapped_touchdown_pair(reference_dir):
    from sledmj.io.anchor import read_anchor

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    target = Target.from_anchor(a)
    right = FitProblem.from_solution(a.solution, target, CostWeights(order=1e4), kind="transition")
    ev = right.evaluate(right.x0())
    assert ev.gaits == ("TranR", "RotL") and ev.terms["order"] == 0.0
    # the same solution scored against a target whose second stride is TranR again
    wrong_target = Target(np.vstack([target.timing[0], target.timing[0]]), target.durations, target.grids,
                          target.force, target.duration_points)
    wrong = FitProblem.from_solution(a.solution, wrong_target, CostWeights(order=1e4), kind="transition")
    assert wrong.evaluate(wrong.x0()).terms["order"] > 1.0
