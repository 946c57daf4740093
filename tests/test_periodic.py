"""Periodic gallops from Table-I defaults and the committed templates, with no hand-made guess."""

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.model import Model
from sledmj.solvers.periodic import SOLVER_RESIDUALS, default_method, gait_of_timing, initial_guess, solve_periodic
from sledmj.data.templates import load_templates

from conftest import ROOT

TEMPLATES = load_templates(ROOT / "fitting/templates/individual_1.json")
TEMPLATES_2 = load_templates(ROOT / "fitting/templates/individual_2.json")
GALLOPS = [(1, "TranL"), (1, "TranR"), (1, "RotL"), (1, "RotR"), (2, "TranR"), (2, "RotL")]


@pytest.mark.parametrize("individual,gait", GALLOPS)
def test_periodic_orbit_for_each_gallop_of_both_dogs(individual, gait):
    """The default (exact Jacobians) finds every gallop of both dogs from the built guess."""
    g = (TEMPLATES if individual == 1 else TEMPLATES_2).gaits[gait]
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=float(np.mean(g.force_mean)))
    assert res.success, res.message
    assert res.residual_norm <= 1e-9
    assert res.gait == gait == gait_of_timing(g.timing_mean)
    assert res.timing_rms < 0.03 and abs(res.duration_error) < 0.05 * g.duration_mean
    # independent check: re-simulate the returned solution and recompute every residual
    sol = res.solution
    traj = AnalyticEngine(rtol=1e-12, atol=1e-12).simulate(sol.model, sol.state0, 1, sol.schedule)
    assert np.linalg.norm(traj.residuals) <= 1e-9
    # forward (event-driven) mode finds the same events to 1e-9
    fwd = AnalyticEngine(rtol=1e-12, atol=1e-12).simulate(sol.model, sol.state0, 1)
    np.testing.assert_allclose(fwd.events, sol.schedule.as_array(), atol=1e-9, rtol=0)


def test_initial_guess_is_built_from_template_and_defaults_only():
    g = TEMPLATES.gaits["RotL"]
    s, sch = initial_guess(Model.default(), g.timing_mean, g.duration_mean)
    np.testing.assert_allclose(sch.normalised_timing()[0], g.timing_mean, atol=1e-12)
    assert s["dz"] == 0 and s["x"] == 0 and 0.5 < s["z"] < 1.2 and 1.0 < s["dx"] < 8.0
    assert s["x_load"] < 0 and s["dx_load"] == s["dx"]


def test_gait_of_timing_follows_model_md_table():
    # anatomical order LH_TD, LH_LO, LF_TD, LF_LO, RF_TD, RF_LO, RH_TD, RH_LO
    def tv(lh, lf, rf, rh):
        return [lh, lh + 0.2, lf, lf + 0.2, rf, rf + 0.2, rh, rh + 0.2]

    assert gait_of_timing(tv(0.2, 0.6, 0.4, 0.1)) == "TranL"  # RH, LH, RF, LF
    assert gait_of_timing(tv(0.1, 0.4, 0.6, 0.2)) == "TranR"  # LH, RH, LF, RF
    assert gait_of_timing(tv(0.2, 0.4, 0.6, 0.1)) == "RotL"  # RH, LH, LF, RF
    assert gait_of_timing(tv(0.1, 0.6, 0.4, 0.2)) == "RotR"  # LH, RH, RF, LF
    assert gait_of_timing(tv(0.1, 0.2, 0.4, 0.6)) == "other"
    assert gait_of_timing(tv(0.1, 0.4, 0.6, 0.1)) == "other"  # tie


def test_trust_region_method_finds_the_same_kind_of_orbit():
    from sledmj.solvers.periodic import solve_periodic_once

    g = TEMPLATES.gaits["RotR"]
    free = ("mu", "k", "k_r", "J", "l")
    a = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, free_params=free, method="trf")
    b = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, free_params=free)
    assert a.success and b.success and a.gait == b.gait == "RotR"
    # with finite differences, trf's fresh Jacobian every iteration costs more simulations
    a = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, free_params=free, method="trf", jacobian="fd")
    b = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, free_params=free, jacobian="fd")
    assert a.success and b.success and a.gait == b.gait == "RotR"
    assert a.evaluations > b.evaluations
    with pytest.raises(ValueError, match="method"):
        solve_periodic_once(Model.default(), g.timing_mean, g.duration_mean, method="newton")


def test_exact_jacobian_of_the_solver_residual_matches_finite_differences():
    """The chain rule (engine sensitivities -> scaled, bounded decision vector) against central
    differences of the solver's own residual and template terms, at a gallop and off it."""
    from sledmj.solvers.periodic import DEFAULT_FREE, periodic_functions

    g = TEMPLATES.gaits["RotL"]
    pf = periodic_functions(Model.default(), g.timing_mean, g.duration_mean, free_params=DEFAULT_FREE,
                            force_mean=float(np.mean(g.force_mean)), jacobian_tol=1e-12)
    assert pf.jac is not None
    rng = np.random.default_rng(3)
    for x in (pf.x0, np.clip(pf.x0 + 1e-3 * rng.standard_normal(pf.x0.size), pf.lo, pf.hi)):
        J = pf.jac(x)
        Jt = pf.template_jac(x, 0.7)
        Jf = np.empty_like(J)
        Jtf = np.empty_like(Jt)
        for j in range(x.size):
            h = 1e-4  # scaled units: smaller steps meet the noise of the tugline's unlocated slack/taut switches
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            Jf[:, j] = (pf.resid(xp) - pf.resid(xm)) / (2 * h)
            Jtf[:, j] = (pf.template_terms(xp, 0.7) - pf.template_terms(xm, 0.7)) / (2 * h)
        assert J.shape == (SOLVER_RESIDUALS.size, x.size)
        np.testing.assert_allclose(J, Jf, atol=1e-5 * np.abs(Jf).max())
        np.testing.assert_allclose(Jt, Jtf, atol=1e-7)


def test_finite_difference_path_is_kept_and_finds_the_same_gallop():
    g = TEMPLATES.gaits["TranR"]
    kw = dict(force_mean=float(np.mean(g.force_mean)))
    a = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, jacobian="fd", **kw)  # the homotopy (default_method)
    b = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, method="broyden", **kw)
    assert default_method("fd") == "broyden" and default_method() == "consistent"
    assert a.success and b.success and a.gait == b.gait == "TranR"
    assert a.residual_norm <= 1e-9 and b.residual_norm <= 1e-9
    # the counters the benchmark prints: exact Jacobians only on the exact path, differences as strides
    assert b.jacobians > 0 and a.jacobians == 0
    assert a.evaluations > b.evaluations and a.attempts >= 2 and b.attempts >= 2  # steady level, then the refinement
    for r in (a, b):  # one entry per run, adding up to the totals
        assert len(r.runs) == r.attempts and sum(run["strides"] for run in r.runs) == r.evaluations
        assert sum(run["jacobians"] for run in r.runs) == r.jacobians and r.runs[-1]["success"]
    with pytest.raises(ValueError, match="jacobian"):
        solve_periodic(Model.default(), g.timing_mean, g.duration_mean, jacobian="broyden")
    c = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, **kw)  # the default: one consistent solve
    assert c.success and c.gait == "TranR" and c.attempts == 1 and c.runs[0]["weights"] == ()
    assert c.evaluations < b.evaluations



def test_sqp_orbit_meets_the_kkt_conditions_of_the_nearest_orbit_problem():
    """method="sqp" (the homotopy, then min |t|^2 + 0.01^2 |x - guess|^2 s.t. R = 0 by SQP,
    sledmj.solvers.nearest) on Individual 1 TranL, where the SQP ends stationary. Checked
    independently of the solver: R = 0 by re-simulation; stationarity with multipliers fitted
    here by least squares (|A^T t + J^T nu|_inf <= 1e-7, against |A^T t|_inf > 1e-4: the
    constraint is active); and by brute force, no point of R = 0 near it along 13 tangent
    directions (steps +-0.05 scaled, brought back onto R = 0 by Newton) has a smaller objective."""
    import scipy.linalg

    from sledmj.model.decision import DEFAULT_FREE_STATE, pack
    from sledmj.solvers.periodic import DEFAULT_FREE, periodic_functions, solve_periodic_once
    from sledmj.solvers.steps import newton_min_norm

    g = TEMPLATES.gaits["TranL"]
    fm = float(np.mean(g.force_mean))
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=fm, method="sqp")
    assert res.success and "SQP: converged (feasible, stationary)" in res.message, res.message
    assert res.residual_norm <= 1e-9 and res.gait == "TranL" and res.timing_rms < 0.0093  # the default's: 0.0093
    sol = res.solution
    traj = AnalyticEngine(rtol=1e-12, atol=1e-12).simulate(sol.model, sol.state0, 1, sol.schedule)
    assert np.linalg.norm(traj.residuals) <= 1e-9
    pf = periodic_functions(Model.default(), g.timing_mean, g.duration_mean, free_params=DEFAULT_FREE, force_mean=fm)
    space = pack(sol.model.with_params(sol.model.params.with_vary(sol.model.params, False).with_vary(DEFAULT_FREE, True)),
                 sol.state0, sol.schedule, free_state=DEFAULT_FREE_STATE)
    x = space.as_vector(scaled=False) / np.array([space[n].scale for n in space.varying()])
    assert np.all((x > pf.lo) & (x < pf.hi))  # no bound active: stationarity over every variable

    def objective(z):
        t = np.concatenate([pf.template_terms(z, 1.0), 1e-2 * (z - pf.x0)])
        return 0.5 * float(t @ t)

    t = np.concatenate([pf.template_terms(x, 1.0), 1e-2 * (x - pf.x0)])
    A = np.vstack([pf.template_jac(x, 1.0), 1e-2 * np.eye(x.size)])
    J = pf.jac(x)
    grad = A.T @ t
    nu = np.linalg.lstsq(J.T, -grad, rcond=None)[0]
    assert np.max(np.abs(grad)) > 1e-4
    assert np.max(np.abs(grad + J.T @ nu)) <= 1e-7
    f0 = objective(x)
    Z = scipy.linalg.null_space(J)
    assert Z.shape[1] == x.size - J.shape[0]
    for k in range(Z.shape[1]):
        for h in (0.05, -0.05):
            back = newton_min_norm(pf.resid, x + h * Z[:, k], pf.lo, pf.hi, tol=1e-10, max_iter=10, jac=pf.jac)
            assert back.success
            assert objective(back.x) >= f0 - 1e-9, (k, h)
    with pytest.raises(ValueError, match="exact Jacobians"):
        solve_periodic_once(Model.default(), g.timing_mean, g.duration_mean, method="sqp", jacobian="fd",
                            free_params=("mu",), stage_iterations=2, max_newton=1)
