"""The pseudo-arclength algorithm on problems whose branches are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.continuation.arclength import Inspection, Settings, continue_branch, tangent


def parabola():
    """x^2 - lam = 0: one fold at (0, 0)."""
    F = lambda u: np.array([u[0] ** 2 - u[1]])
    J = lambda u: np.array([[2 * u[0], -1.0]])
    return F, J


def test_tangent_is_the_unit_null_vector_and_keeps_its_sense():
    J = np.array([[2.0, -1.0]])
    t = tangent(J)
    assert abs(J @ t).max() < 1e-14 and np.linalg.norm(t) == pytest.approx(1.0)
    assert t @ tangent(J, -t) < 0


def test_passes_a_fold_and_locates_it():
    F, J = parabola()
    br = continue_branch(F, J, np.array([1.0, 1.0]), lam_range=(-0.5, 1.5), direction=-1.0,
                         settings=Settings(ds=0.1, max_points=200))
    assert br.reason == "boundary"
    xs = np.array([p.u[0] for p in br.points])
    assert xs.min() < -1.0  # came out on the other half of the parabola
    folds = [sp for sp in br.special if sp.kind == "fold"]
    assert len(folds) == 1
    assert abs(folds[0].u[0]) < 1e-5 and abs(folds[0].lam) < 1e-9
    for p in br.points:
        assert abs(F(p.u)[0]) < 1e-9


def test_a_closed_branch_meets_itself_with_two_folds():
    F = lambda u: np.array([u[0] ** 2 + u[1] ** 2 - 1.0])
    J = lambda u: np.array([[2 * u[0], 2 * u[1]]])
    br = continue_branch(F, J, np.array([1.0, 0.0]), lam_range=(-2, 2), settings=Settings(ds=0.05, ds_max=0.2, max_points=500))
    assert br.reason == "closed"
    folds = sorted(sp.lam for sp in br.special if sp.kind == "fold")
    assert len(folds) == 2 and folds[0] == pytest.approx(-1.0, abs=1e-9) and folds[1] == pytest.approx(1.0, abs=1e-9)


def test_forward_and_backward_runs_trace_the_same_branch():
    F = lambda u: np.array([u[0] ** 3 - u[0] - u[1]])  # an S-curve: two folds at lam = -+2/(3 sqrt 3)
    J = lambda u: np.array([[3 * u[0] ** 2 - 1.0, -1.0]])
    fwd = continue_branch(F, J, np.array([-1.5, -1.875]), lam_range=(-2, 2), direction=1.0, settings=Settings(ds=0.05, max_points=400))
    end = fwd.points[-2].u  # the last point inside the range
    back = continue_branch(F, J, end, lam_range=(-2, 2), direction=-1.0, settings=Settings(ds=0.05, max_points=400))
    assert fwd.reason == back.reason == "boundary"
    lf = sorted(round(sp.lam, 6) for sp in fwd.special if sp.kind == "fold")
    lb = sorted(round(sp.lam, 6) for sp in back.special if sp.kind == "fold")
    a = 2 / (3 * np.sqrt(3))
    assert lf == lb == [round(-a, 6), round(a, 6)]
    # every backward point lies on the forward branch
    xs_f = np.array([p.u for p in fwd.points])
    for p in back.points:
        assert abs(F(p.u)[0]) < 1e-9
        assert np.min(np.linalg.norm(xs_f - p.u, axis=1)) <= Settings().ds_max


def test_a_test_function_crossing_is_refined():
    F, J = parabola()
    inspect = lambda u: Inspection(tests={"period_doubling": u[1] - 0.3})  # crosses 0 at lam = 0.3
    br = continue_branch(F, J, np.array([1.0, 1.0]), lam_range=(0.0, 1.5), direction=-1.0,
                         settings=Settings(ds=0.1), inspect=inspect)
    pd = [sp for sp in br.special if sp.kind == "period_doubling"]
    # once on each side of the fold at lam = 0: x = +-sqrt(0.3)
    assert len(pd) == 2 and all(sp.lam == pytest.approx(0.3, abs=1e-5) for sp in pd)
    assert sorted(np.sign(sp.u[0]) for sp in pd) == [-1.0, 1.0]


def test_an_inspection_can_end_the_branch_with_its_reason():
    F, J = parabola()
    inspect = lambda u: Inspection(stop="footfall order changed" if u[1] < 0.5 else "")
    br = continue_branch(F, J, np.array([1.0, 1.0]), lam_range=(-1, 2), direction=-1.0, inspect=inspect)
    assert br.reason == "footfall order changed"
    assert all(p.lam >= 0.5 for p in br.points)


def test_a_singular_problem_ends_as_a_solver_failure():
    F = lambda u: np.array([np.nan if u[1] < 0.5 else u[0] ** 2 - u[1]])
    J = lambda u: np.array([[2 * u[0], -1.0]])
    br = continue_branch(F, J, np.array([1.0, 1.0]), lam_range=(-1, 2), direction=-1.0)
    assert br.reason == "solver failure"
