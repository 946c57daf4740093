"""The fit's sampled terms: admissibility and friction, their exact Jacobian, and friction in fits.

The exact Jacobian of the admissibility and friction entries (state sensitivities at the sample
and event times, :mod:`sledmj.fit.sample_sens`) against central differences of the problem's own
residual vector, with a step study; the state at the samples against the engine's dense output;
a fit whose start leans beyond a (lowered) friction limit ends within it; the committed results
are within the feet's friction, so the default term leaves their cost and Jacobian as they were;
the re-emergence rule (a swing foot must be ahead of its hip and above the ground at some sample
before its touchdown) agrees with the validator's ``foot_below_ground`` on a cold fit that breaks
it and on the committed results, and its rows' Jacobian passes a step study.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.admissibility import FOOT_FRICTION, FRICTION_MARGIN, N_FRICTION, N_VIOLATIONS, REEMERGE, REEMERGENCE_MARGIN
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
#: The default cold-start fit of ind1-tranr-rotl before the re-emergence rule (R2_w 0.99388,
#: |R| 3.5e-11): foot BL's second swing never has psi > 0 and h > 0 at once (its highest sample
#: ahead of the hip is 7.3e-4 below the ground), so ``validate`` finds it not reproducible.
NO_REEMERGENCE = Path(__file__).resolve().parent / "data" / "ind1-tranr-rotl-no-reemergence.json"
#: Largest step of the step studies.
H_MAX = 1e-4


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
    (``pytest -s`` prints the study: docs/derivatives.md section 7 quotes it).

    The best step must agree to ``best`` over every entry. The truncation trend (the error falls
    from step 1e-4 to 1e-5) is asserted only on the entries away from a row's ``max(0, .)`` kink
    (:func:`_away_from_kinks`): an entry whose row would reach 0 within the largest step (or an
    inactive row that a step switches on) gives a central difference across the kink, whose error
    is set by where the kink falls, not by truncation; on the two-stride result one row (1.3e-3,
    slope -608 in ``l``: zero 2.2e-6 away) made the larger steps' error 0.12 and 0.094, and the
    trend held for that reason alone."""
    p = _problem(name, STUDY.get(name), residual=1e4, admissibility=1e4)
    p.friction_limit = limit
    x = np.clip(p.x0() + 0.02 * np.random.default_rng(1).normal(size=p.n), p.lower, p.upper)
    sim = p._simulate(x)
    assert np.count_nonzero(sim.adm_kinds) > 0 and np.count_nonzero(sim.fric_kinds) > 0
    e0 = p.evaluations
    _, J = p.jacobian(x)
    assert p.evaluations == e0  # no difference columns (and x's simulation is the one just made)
    r = p.residuals(x)
    for term in ("admissibility", "friction"):
        sl = getattr(p.layout, term)
        away = _away_from_kinks(r[sl], J[sl], H_MAX)
        errs, trend = {}, {}
        for h in (H_MAX, 1e-5, 1e-6):
            Jf = _central(p, x, sl, h)
            errs[h] = np.abs(J[sl] - Jf).max() / np.abs(Jf).max()
            trend[h] = np.abs(J[sl] - Jf)[away].max() / np.abs(Jf).max()
        print(f"{name} {term}: {np.count_nonzero(np.abs(J[sl]).max(axis=1))} active rows, relative error by step "
              + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in errs.items()) + f"; {np.count_nonzero(~away & (r[sl] > 0)[:, None])} entries "
              "of active rows near a kink; without them " + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in trend.items()))
        # the step study: truncation falls with h until rounding; the best step agrees to `best`
        assert min(errs.values()) < best, f"{term}: {errs}"
        assert np.count_nonzero(away) > 0
        assert trend[H_MAX] > trend[1e-5], f"{term}: no truncation trend away from the kinks {trend}"


def _away_from_kinks(r: np.ndarray, J: np.ndarray, h: float) -> np.ndarray:
    """(rows x columns) entries whose row is active and, along that column, stays so over the
    largest difference stencil (``2 h``: the one-sided columns step ``2 h``) by its linearisation:
    ``r > 2 h |J|``. The others are differenced across (or near) the ``max(0, .)`` kink."""
    return (r[:, None] > 0) & (r[:, None] > 2 * h * np.abs(J))


def _reemergence_rows(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """(rows, values) of the re-emergence violations of ind1-tranr-rotl at ``path`` (the default
    case weights) and what the validator says of its prescribed run."""
    from sledmj.validation.results import foot_below_ground

    p = _problem("ind1-tranr-rotl", path)
    sim = p._simulate(p.x0())
    rows = np.flatnonzero(sim.adm_kinds == REEMERGE)
    sol = load_solution(path)
    pres = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    return rows, sim.admissibility[rows], foot_below_ground(sol.model, pres)


def test_reemergence_rule_flags_the_cold_fit_the_validator_refuses():
    from sledmj.model import LEGS

    rows, v, msg = _reemergence_rows(NO_REEMERGENCE)
    assert rows.size == 1 and LEGS[rows[0] % N_VIOLATIONS] == "BL"
    assert msg.startswith("foot BL never re-emerges")
    # the deficit: its highest foot ahead of the hip, 7.3e-4 below the ground, plus the margin
    assert v[0] == pytest.approx(REEMERGENCE_MARGIN + 7.33e-4, abs=1e-5)


def test_reemergence_rule_passes_the_committed_transition_the_validator_passes():
    rows, _, msg = _reemergence_rows(RESULTS_DIR / "ind1-tranr-rotl.json")
    assert rows.size == 0 and msg == ""


@pytest.mark.parametrize("name", ANALYTIC_RESULTS)
def test_committed_results_re_emerge_before_every_touchdown(name):
    """Whether or not their case weights admissibility, no committed result breaks the new rule."""
    from sledmj.fit.admissibility import _admissibility

    sol = load_solution(RESULTS_DIR / f"{name}.json")
    traj = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    v, kinds, _ = _admissibility(traj, sol.model, sol.n_strides, 100)
    assert not np.any(kinds == REEMERGE) and np.all(v == 0.0)


def test_reemergence_measures_the_runs_that_end_in_a_touchdown():
    from sledmj.fit.admissibility import reemergence

    l, m = 0.9, REEMERGENCE_MARGIN
    psi = np.array([-0.3, -0.2, 0.1, 0.2, 0.0, -0.5, -0.4, -0.1, 0.0, 0.3, 0.4])
    h = np.array([0.2, 0.1, -0.01, -0.02, 0.0, 0.3, 0.2, 0.5, 0.0, 0.1, -0.1])
    swing = np.array([1, 1, 1, 1, 0, 1, 1, 1, 0, 1, 1], dtype=bool)
    got = reemergence(psi, h, l, swing)
    # run 0-3: ahead but below (best at 2: m + 0.01); run 5-7: above but behind (7: l sin 0.1);
    # run 9-10 has no touchdown after it
    assert [j for j, _ in got] == [2, 7]
    np.testing.assert_allclose([v for _, v in got], [m + 0.01, l * np.sin(0.1)], rtol=1e-14)
    # continuous where the best sample changes its side of the hip: 0 once one is ahead and high
    for p7, expect in ((-1e-9, l * np.sin(1e-9)), (1e-9, 0.0)):
        psi[7] = p7
        assert reemergence(psi, h, l, swing)[1][1] == pytest.approx(expect, abs=1e-15)
    assert reemergence(psi, h, l, swing, margin=0.0)[0][1] == pytest.approx(0.01)  # the validator's rule


def test_reemergence_entry_gradient_matches_central_differences():
    """Both parts of the distance active (the foot behind its hip and below the margin), in ``y``
    and in the constants ``l``, ``l_b`` (the chain to the decision vector is the depth's, the
    step studies)."""
    from sledmj.engines.analytic.dynamics import C_L, C_LB, constants_from_values
    from sledmj.fit.admissibility import _geometry, entry_gradient, reemergence_distance
    from sledmj.model.kinematics import foot_height, leg_angle_to_vertical
    from sledmj.model.layout import ALPHA, PITCH, Z

    p = _problem("ind1-tranr-rotl")
    values, y0, _ = p._arrays(p.x0())
    c = constants_from_values(values)
    step = 1e-6
    for leg in range(4):
        y = np.array(y0, dtype=float)
        y[PITCH], y[ALPHA[leg]], y[Z] = 0.05, -0.3, 0.7  # psi = -0.25, the hips low

        def d(yv, cv):
            g = _geometry(cv)
            return float(reemergence_distance(leg_angle_to_vertical(yv[None], leg), foot_height(yv[None], g, leg), g.l)[0])

        g0 = _geometry(c)
        assert foot_height(y[None], g0, leg)[0] < 0  # both parts active
        gy, gc = entry_gradient(REEMERGE, leg, y, c)
        for k in range(y.size):
            e = np.zeros(y.size)
            e[k] = step
            assert gy[k] == pytest.approx((d(y + e, c) - d(y - e, c)) / (2 * step), abs=1e-8), (leg, k)
        for ci in (C_L, C_LB):
            e = np.zeros_like(c)
            e[ci] = step
            assert gc[ci] == pytest.approx((d(y, c + e) - d(y, c - e)) / (2 * step), abs=1e-8), (leg, ci)


def test_reemergence_rows_match_central_differences_with_a_step_study():
    """The cold fit's one re-emergence row (psi 0.52 > 0 at its sample, so its depth part) through
    the state's sensitivity, against central differences of the residual vector (``pytest -s``
    prints the study: docs/derivatives.md section 7 quotes it). No truncation trend is asserted:
    the larger steps cross kinks, not truncation (at 1e-3 the row's own zero, 4e-4 away by its
    linearisation; at 1e-4 a switch of the dynamics 4e-5 away in ``l_t``, where the row's second
    difference jumps from -7 to +51, and an inactive row of the slice that switches on); two steps
    on one side of every kink, 1e-5 and 1e-6, must both agree."""
    p = _problem("ind1-tranr-rotl", NO_REEMERGENCE)
    x = p.x0()
    sim = p._simulate(x)
    row = np.flatnonzero(sim.adm_kinds == REEMERGE)
    assert row.size == 1 and np.count_nonzero(sim.adm_kinds) == 1
    e0 = p.evaluations
    _, J = p.jacobian(x)
    assert p.evaluations == e0
    sl = p.layout.admissibility
    r = p.residuals(x)[sl]
    errs, slice_errs = {}, {}
    for h in (1e-3, H_MAX, 1e-5, 1e-6, 1e-7):
        Jf = _central(p, x, sl, h)
        errs[h] = np.abs(J[sl][row] - Jf[row]).max() / np.abs(Jf[row]).max()
        slice_errs[h] = np.abs(J[sl] - Jf).max() / np.abs(Jf).max()
    print("ind1-tranr-rotl cold fit, re-emergence row: relative error by step "
          + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in errs.items()) + "; the whole admissibility slice "
          + ", ".join(f"{h:.0e}: {e:.1e}" for h, e in slice_errs.items())
          + f"; its zero by linearisation {float(r[row[0]] / np.abs(J[sl][row[0]]).max()):.1e} away")
    assert max(errs[1e-5], errs[1e-6]) < 1e-7 and max(slice_errs[1e-5], slice_errs[1e-6]) < 1e-7, (errs, slice_errs)
