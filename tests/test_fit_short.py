"""Short real fits: the cost must improve; fits are deterministic; stopping rules; the projection."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sledmj.fit.fitter import Fitter, OptimizerSettings, algorithm_id, project

from fit_problems import quick_problem

QUICK = OptimizerSettings(penalties=(1e2,), restarts=1, max_evaluations=800, max_run_evaluations=350,
                          min_improvement=0.0, project=False, seed=1)


def test_a_short_fit_improves_its_cost_and_is_deterministic():
    problem = quick_problem()
    x0 = problem.x0()
    c0 = quick_problem().cost(x0, residual_weight=1e2)  # (on another problem: each keeps its last simulation)
    a = Fitter(problem, QUICK, progress=False).run(x0)
    assert a.stop == "completed"
    assert a.evaluation.cost < 0.2 * c0
    assert a.evaluation.scores.R2_F > problem.evaluate(x0).scores.R2_F
    assert [r["cost"] for r in a.runs] == sorted([r["cost"] for r in a.runs], reverse=True)
    b = Fitter(quick_problem(), QUICK, progress=False).run(x0)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.evaluations == b.evaluations


@pytest.mark.parametrize("algorithm", ["LD_SLSQP", "LN_SBPLX", "LN_NELDERMEAD"])
def test_other_nlopt_algorithms_run(algorithm):
    problem = quick_problem()
    x0 = problem.x0()
    st = replace(QUICK, algorithm=algorithm, restarts=0, max_evaluations=400, max_run_evaluations=400)
    res = Fitter(problem, st, progress=False).run(x0)
    assert res.evaluation.cost < problem.cost(x0, residual_weight=1e2)
    assert res.evaluations <= 400 + problem.n + 2


def test_time_and_budget_limits_stop_cleanly():
    problem = quick_problem()
    # far more work than the time allows (31 local runs), so the time limit is what stops it on any machine
    st = replace(QUICK, restarts=30, max_evaluations=10**6, max_run_evaluations=10**5, max_time=0.3,
                 min_improvement=0.0)
    res = Fitter(problem, st, progress=False).run(problem.x0())
    assert res.stop == "max_time"  # how long past max_time it stops: python benchmarks/bench_fit.py
    assert res.evaluation.cost <= problem.cost(problem.x0(), residual_weight=1e2)
    res = Fitter(quick_problem(), replace(QUICK, max_evaluations=40), progress=False).run(problem.x0())
    assert res.stop == "max_evaluations" and res.evaluations <= 45


def test_settings_are_validated():
    with pytest.raises(ValueError, match="unknown NLopt algorithm"):
        OptimizerSettings(algorithm="LN_FAST")
    with pytest.raises(ValueError, match="local_algorithm"):
        OptimizerSettings(algorithm="AUGLAG")
    with pytest.raises(ValueError, match="penalties"):
        OptimizerSettings(penalties=())
    assert algorithm_id("ln_bobyqa") == algorithm_id("LN_BOBYQA")


def test_projection_makes_the_authors_stride_periodic(reference_dir):
    from sledmj.io.anchor import read_anchor
    from sledmj.fit.cost import CostWeights, FitProblem
    from sledmj.fit.scores import Target

    a = read_anchor(reference_dir / "anchor-solutions" / "P3_Individual_1_RL.mat")
    problem = FitProblem.from_solution(a.solution, Target.from_anchor(a), CostWeights(), kind="gait")
    x0 = problem.x0()
    assert problem.evaluate(x0).consistency_norm > 0.02
    pr = project(problem.precise(), x0, tol=3e-7)
    assert pr.success, pr.message
    ev = problem.evaluate(pr.x)
    assert ev.consistency_norm <= 1e-6
    assert ev.scores.R2_T > 0.98  # a small move: the stride keeps its timing


def test_a_short_forward_mode_fit_on_mujoco():
    from sledmj.engines import get_engine
    from sledmj.fit.cases import RESULTS_DIR
    from sledmj.fit.cost import FitProblem
    from sledmj.io.solution import load_solution
    from fit_problems import _start

    _, target, _ = _start()
    path = RESULTS_DIR / "ind1-rotl.json"
    if not path.is_file():
        pytest.skip("needs the committed analytic result of ind1-rotl as a start")
    sol = load_solution(path)
    p = sol.model.params.with_vary(list(sol.model.params), False).with_vary(["k_t", "H_L"], True)
    start = type(sol)(sol.model.with_params(p), sol.state0, 1, None)
    problem = FitProblem.from_solution(start, target, quick_problem().weights, kind="gait", mode="forward",
                                       engine=get_engine("mujoco"), free_state=("x_load",))
    assert problem.names == ("k_t", "H_L", "state.x_load")
    x0 = problem.x0()
    st = replace(QUICK, restarts=0, max_evaluations=40, max_run_evaluations=40, gradient_step=1e-3)
    res = Fitter(problem, st, progress=False).run(x0)
    assert res.evaluation.success and res.evaluation.cost <= problem.cost(x0, residual_weight=1e2)
    sol_out = problem.to_solution(res.x)
    assert sol_out.schedule is None  # forward mode: the events emerge


def test_the_default_is_levenberg_marquardt_on_exact_jacobians_and_the_derivative_free_path_is_kept():
    problem = quick_problem()
    x0 = problem.x0()
    c0 = problem.cost(x0, residual_weight=1e2)
    fitter = Fitter(problem, QUICK, progress=False)
    assert fitter.local_method() == "lm" and "exact" in fitter.describe()
    a = fitter.run(x0)
    assert a.stop == "completed" and a.evaluation.cost < 0.2 * c0
    assert problem.jacobian_evaluations > 0 and a.method.startswith("Levenberg-Marquardt (exact")
    b = Fitter(quick_problem(), QUICK, progress=False).run(x0)
    np.testing.assert_array_equal(a.x, b.x)  # deterministic, as the NLopt path
    fd = Fitter(quick_problem(), replace(QUICK, derivatives="fd"), progress=False)
    assert fd.local_method() == "nlopt" and fd.describe() == "LN_BOBYQA (finite-difference Jacobians)"
    with pytest.raises(ValueError, match="derivatives"):
        OptimizerSettings(derivatives="broyden")
    with pytest.raises(ValueError, match="method"):
        OptimizerSettings(method="newton")
