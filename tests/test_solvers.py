"""The Broyden-updated solvers on problems with closed-form answers."""

import numpy as np
import pytest

from sledmj.solvers.steps import _broyden, fd_jacobian, levenberg_marquardt, newton_min_norm

INF = np.full(2, np.inf)


def rosenbrock(x):
    return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])


def test_broyden_update_satisfies_the_secant_condition():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(3, 4))
    dx, df = rng.normal(size=4), rng.normal(size=3)
    J0 = J.copy()
    _broyden(J, dx, df)
    np.testing.assert_allclose(J @ dx, df, atol=1e-12)
    # least change: directions orthogonal to dx are untouched
    v = np.linalg.svd(dx[None, :])[2][1]
    np.testing.assert_allclose(J @ v, J0 @ v, atol=1e-12)


def test_forward_differences_step_inside_the_upper_bound():
    calls = []

    def f(x):
        calls.append(x.copy())
        return np.array([x[0] ** 2, 3.0 * x[1]])

    x = np.array([1.0, 2.0])
    J = fd_jacobian(f, x, f(x), np.zeros(2), np.array([1.0, 5.0]), 1e-7)
    np.testing.assert_allclose(J, [[2.0, 0.0], [0.0, 3.0]], atol=1e-5)
    assert all(c[0] <= 1.0 for c in calls)  # x0 is at its upper bound: differenced backwards


def test_levenberg_marquardt_finds_the_rosenbrock_minimum_with_few_jacobians():
    res = levenberg_marquardt(rosenbrock, np.array([-1.2, 1.0]), -10 * np.ones(2), 10 * np.ones(2),
                              max_iter=200, max_jac=30, ftol=0.0, xtol=1e-14)
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-6)
    assert res.cost < 1e-12
    assert res.njev < 30 and res.nfev < 30 * 3 + 200  # Broyden steps in between rebuilds


def test_levenberg_marquardt_stops_on_an_active_bound():
    # unconstrained minimum (1, 1); with x0 <= 0.5 the constrained one is x0 = 0.5, x1 = 0.25
    res = levenberg_marquardt(rosenbrock, np.array([-1.2, 1.0]), np.array([-10.0, -10.0]), np.array([0.5, 10.0]),
                              max_iter=300, max_jac=40, ftol=0.0, xtol=1e-14)
    np.testing.assert_allclose(res.x, [0.5, 0.25], atol=1e-6)


def test_levenberg_marquardt_with_a_cheap_extra_residual():
    # min (x0 - 1)^2 + (x1 - 2)^2 [expensive] + 4 (x0 - x1)^2 [cheap]: closed form below
    def fun(x):
        return np.array([x[0] - 1.0, x[1] - 2.0])

    def extra(x):
        return np.array([2.0 * (x[0] - x[1])])

    res = levenberg_marquardt(fun, np.zeros(2), -INF, INF, extra=extra, ftol=0.0, xtol=1e-14, max_iter=100)
    A = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, -2.0]])
    b = np.array([1.0, 2.0, 0.0])
    np.testing.assert_allclose(res.x, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-8)
    assert res.njev == 1  # a linear residual: the first Jacobian is exact, Broyden keeps it


def test_newton_min_norm_moves_to_the_nearest_solution():
    # underdetermined linear system: the minimum-norm step from x0 is x0 - pinv(A) (A x0 - b)
    A = np.array([[1.0, 2.0, -1.0]])
    b = np.array([3.0])
    x0 = np.array([0.3, -0.2, 0.5])
    res = newton_min_norm(lambda x: A @ x - b, x0, -np.full(3, np.inf), np.full(3, np.inf), tol=1e-12)
    assert res.success
    np.testing.assert_allclose(res.x, x0 - np.linalg.pinv(A) @ (A @ x0 - b), atol=1e-9)
    # nonlinear: the unit circle from (2, 1) is reached at the nearest point, (2, 1)/sqrt(5)
    res = newton_min_norm(lambda x: np.array([x @ x - 1.0]), np.array([2.0, 1.0]), -INF, INF, tol=1e-13)
    assert res.success
    np.testing.assert_allclose(res.x, np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-6)


def test_newton_min_norm_respects_bounds():
    # x0 + x1 = 3 from (0, 0) with x0 <= 1: the step puts x0 on its bound and x1 = 2
    res = newton_min_norm(lambda x: np.array([x[0] + x[1] - 3.0]), np.zeros(2), -INF, np.array([1.0, np.inf]), tol=1e-12)
    assert res.success
    np.testing.assert_allclose(res.x, [1.0, 2.0], atol=1e-9)


@pytest.mark.parametrize("solver", ["lm", "newton"])
def test_evaluation_counts_include_finite_differences(solver):
    n = [0]

    def f(x):
        n[0] += 1
        return np.array([x[0] - 1.0, x[1] + 1.0])

    if solver == "lm":
        res = levenberg_marquardt(f, np.zeros(2), -INF, INF)
    else:
        res = newton_min_norm(f, np.zeros(2), -INF, INF, tol=1e-12)
    assert res.nfev == n[0] and res.njev >= 1


def rosenbrock_jac(x):
    return np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])


@pytest.mark.parametrize("refresh", [True, False])
def test_exact_jacobians_replace_the_finite_differences(refresh):
    calls = []

    def fun(x):
        calls.append(1)
        return rosenbrock(x)

    res = levenberg_marquardt(fun, np.array([-1.2, 1.0]), -10 * np.ones(2), 10 * np.ones(2), max_iter=200,
                              ftol=0.0, xtol=1e-14, jac=rosenbrock_jac, refresh=refresh)
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-6)
    assert res.nfev == len(calls) and res.nfev < 200  # no simulation spent on differences
    if refresh:  # a fresh Jacobian at every accepted iterate: no Broyden updates needed
        assert res.njev >= 5

    def lin(x):
        return np.array([x[0] + 2.0 * x[1] - 3.0 + 0.1 * x[0] ** 2])

    nw = newton_min_norm(lin, np.zeros(2), -INF, INF, tol=1e-12,
                         jac=lambda x: np.array([[1.0 + 0.2 * x[0], 2.0]]), refresh=refresh)
    assert nw.success and abs(lin(nw.x)[0]) <= 1e-12 and nw.nfev < 10


def test_sqp_finds_the_nearest_point_of_the_sphere_and_its_kkt_conditions():
    """min |x - p|^2 s.t. |x|^2 = 1: x = p / |p|, multiplier nu = (|p| - 1) / 2 (stationarity
    (x - p) + 2 nu x = 0), from an infeasible start; the returned multipliers satisfy it.
    Gauss-Newton leaves out the constraint's curvature 2 nu I against A^T A = I, so it converges
    linearly at a rate ~2 nu: |p| = 1.2 here (nu = 0.1)."""
    from sledmj.solvers.sqp import nearest_on_manifold

    p = 1.2 * np.array([2.0, 1.0, -0.5]) / np.linalg.norm([2.0, 1.0, -0.5])
    res = nearest_on_manifold(lambda x: np.array([x @ x - 1.0]), lambda x: 2.0 * x[None, :],
                              lambda x: x - p, lambda x: np.eye(3), np.array([0.2, 0.9, 0.4]),
                              -np.full(3, np.inf), np.full(3, np.inf), tol=1e-12, gtol=1e-10)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, p / np.linalg.norm(p), atol=1e-6)
    assert abs(res.fun[0]) <= 1e-12
    assert np.max(np.abs((res.x - p) + 2.0 * res.nu[0] * res.x)) <= 1e-6
    np.testing.assert_allclose(res.nu[0], (np.linalg.norm(p) - 1.0) / 2.0, rtol=1e-5)
    assert res.njev < 40


def test_sqp_holds_a_variable_on_its_bound():
    """The nearest point of the unit circle to (2, 1) with x0 <= 0.6: on the bound, x1 = 0.8."""
    from sledmj.solvers.sqp import nearest_on_manifold

    p = np.array([2.0, 1.0])
    res = nearest_on_manifold(lambda x: np.array([x @ x - 1.0]), lambda x: 2.0 * x[None, :],
                              lambda x: x - p, lambda x: np.eye(2), np.array([0.0, 1.0]),
                              -INF, np.array([0.6, np.inf]), tol=1e-12, gtol=1e-10)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, [0.6, 0.8], atol=1e-9)


def test_kkt_step_solves_the_equality_constrained_quadratic():
    from sledmj.solvers.sqp import kkt_step

    rng = np.random.default_rng(1)
    B = rng.normal(size=(6, 5))
    H, g = B.T @ B + 0.1 * np.eye(5), rng.normal(size=5)
    J, r = rng.normal(size=(2, 5)), rng.normal(size=2)
    s, nu, free, extra, held = kkt_step(H, g, J, r, np.zeros(5), -np.full(5, np.inf), np.full(5, np.inf))
    assert free.all() and not held.size and not extra.any()
    np.testing.assert_allclose(J @ s, -r, atol=1e-12)
    np.testing.assert_allclose(H @ s + g + J.T @ nu, 0.0, atol=1e-12)


def test_sqp_keeps_a_general_inequality():
    """The nearest point of the unit circle to (2, 1) with x1 >= 0.6 (an inequality, not a
    bound): (0.8, 0.6), from the feasible (0, 1); without it (2, 1) / sqrt(5)."""
    from sledmj.solvers.sqp import nearest_on_manifold

    p = np.array([2.0, 1.0])
    args = (lambda x: np.array([x @ x - 1.0]), lambda x: 2.0 * x[None, :], lambda x: x - p, lambda x: np.eye(2),
            np.array([0.0, 1.0]), -INF, INF)
    res = nearest_on_manifold(*args, tol=1e-12, gtol=1e-10, ineq=lambda x: (np.array([x[1] - 0.6]), np.array([[0.0, 1.0]])))
    assert res.success, res.message
    np.testing.assert_allclose(res.x, [0.8, 0.6], atol=1e-6)
    free = nearest_on_manifold(*args, tol=1e-12, gtol=1e-10)
    assert free.success, free.message
    np.testing.assert_allclose(free.x, p / np.sqrt(5.0), atol=1e-6)
