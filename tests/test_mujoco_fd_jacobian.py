"""The finite-difference Jacobian of a fit on MuJoCo with its perturbed strides in one batch
(:mod:`sledmj.fit.batched`, ``MujocoRunner.simulate_batch``) with the columns of the one-by-one
differences; the analytic engine (no batch) keeps the one-by-one path."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sledmj.engines.mujoco import MujocoEngine
from sledmj.fit.batched import Prefetched, batched_fd_jacobian, fd_points
from sledmj.fit.cases import RESULTS_DIR, load_case
from sledmj.fit.pipeline import build_target
from sledmj.fit.problem import FitProblem
from sledmj.io.solution import load_solution
from sledmj.solvers.steps import fd_jacobian


def _problem(name: str, kind: str, engine=None) -> FitProblem:
    path = RESULTS_DIR / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no committed result {path.name}")
    case = load_case(name.removesuffix("-mujoco"))
    sol = load_solution(path)
    return FitProblem.from_solution(sol, build_target(case), replace(case.weights, residual=1e2), kind=kind,
                                    mode="forward", engine=engine or MujocoEngine(), free_state=case.free_state)


def test_the_batched_jacobian_equals_the_one_by_one_differences():
    p = _problem("ind1-rotl-mujoco", "gait")
    x = p.x0()
    x[0] = p.upper[0]  # an entry at its upper bound: the step goes backwards there
    f = lambda z: p.residuals(z)
    r_serial = f(x)
    J_serial = fd_jacobian(f, x, r_serial, p.lower, p.upper, 1e-6)
    before = p.evaluations
    r, J = batched_fd_jacobian(p, f, x, None, 1e-6)
    assert p.evaluations - before == x.size + 1
    assert getattr(p, "batched_simulations", 0) == x.size + 1  # every point came from the batch
    assert isinstance(p.runner, type(MujocoEngine().prepare(p.model)))  # the runner is put back
    np.testing.assert_array_equal(r, r_serial)
    np.testing.assert_array_equal(J, J_serial)  # a batched run equals the run alone, number for number
    assert np.abs(J).max() > 0 and np.count_nonzero(np.abs(J).max(axis=0) > 0) > x.size // 2


def test_the_consistency_jacobian_of_a_transition_is_batched_too():
    p = _problem("ind1-tranr-rotl-mujoco", "transition")
    x = p.x0()
    r0 = p.consistency(x)
    _, J = batched_fd_jacobian(p, p.consistency, x, r0, 1e-6)
    assert getattr(p, "batched_simulations", 0) == x.size  # r0 given: only the perturbed points
    J_serial = fd_jacobian(p.consistency, x, r0, p.lower, p.upper, 1e-6)
    np.testing.assert_array_equal(J, J_serial)
    assert np.abs(J).max() > 0


def test_the_analytic_engine_has_no_batch():
    from sledmj.engines.analytic import AnalyticEngine

    p = _problem("ind1-rotl", "gait", engine=AnalyticEngine(dense=True))
    assert batched_fd_jacobian(p, p.residuals, p.x0(), None, 1e-6) is None  # the caller differences one by one
    assert not hasattr(p, "batched_simulations")


def test_steps_and_prefetched_runner():
    x, up = np.array([0.0, 2.0, 1.0]), np.array([1.0, 2.0, 5.0])
    h, X = fd_points(x, up, 1e-6)
    np.testing.assert_allclose(h, [1e-6, -2e-6, 1e-6])
    np.testing.assert_allclose(X - x, np.diag(h))

    class Runner:
        calls = 0

        def simulate(self, values, state0, strides=1, table=None):
            Runner.calls += 1
            return "fresh"

    from sledmj.fit.batched import _key

    pre = Prefetched(Runner(), {_key({"k": 1.0}, np.zeros(2), 1): "batched"})
    assert pre.simulate({"k": 1.0}, np.zeros(2), 1) == "batched"
    assert pre.simulate({"k": 1.0}, np.zeros(2), 1) == "fresh"  # each answer is used once
    assert (pre.hits, pre.misses, Runner.calls) == (1, 1, 1)


def test_the_fit_problem_differences_through_the_batch_on_mujoco():
    """``FitProblem.fd_jacobian`` (what the fitter calls on MuJoCo) takes the batch, same numbers."""
    p = _problem("ind1-rotl-mujoco", "gait")
    x = p.x0()
    r, J = p.fd_jacobian(x)
    assert getattr(p, "batched_simulations", 0) == x.size + 1
    np.testing.assert_array_equal(J, fd_jacobian(p.residuals, x, r, p.lower, p.upper, 1e-6))
