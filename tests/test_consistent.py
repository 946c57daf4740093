"""``method="consistent"`` of the periodic solver (sledmj.solvers.consistent): every gallop of both
dogs from the built guess, checked by forward runs; the touchdown states' derivatives against
central differences."""

import numpy as np
import pytest

from sledmj.data.templates import load_templates
from sledmj.engines.analytic import AnalyticEngine
from sledmj.model import Model
from sledmj.model.layout import PERIODIC_STATE, RESIDUAL_NAMES, SOLVER_RESIDUALS
from sledmj.solvers.consistent import consistent_swing, touchdown_states
from sledmj.solvers.periodic import DEFAULT_FREE, periodic_functions, solve_periodic, solve_periodic_once
from sledmj.solvers.steps import newton_min_norm
from sledmj.validation import inadmissible

from conftest import ROOT

TEMPLATES = {i: load_templates(ROOT / f"fitting/templates/individual_{i}.json") for i in (1, 2)}
GALLOPS = [(1, "TranL"), (1, "TranR"), (1, "RotL"), (1, "RotR"), (2, "TranR"), (2, "RotL")]


def _functions(individual, gait, free=DEFAULT_FREE):
    g = TEMPLATES[individual].gaits[gait]
    pf = periodic_functions(Model.default(), g.timing_mean, g.duration_mean, free_params=free,
                            force_mean=float(np.mean(g.force_mean)))
    return g, pf


@pytest.mark.parametrize("individual,gait", GALLOPS)
def test_consistent_method_finds_every_gallop_from_the_built_guess(individual, gait):
    g = TEMPLATES[individual].gaits[gait]
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=float(np.mean(g.force_mean)),
                         method="consistent")
    assert res.success, res.message
    assert res.attempts == 1 and "homotopy" not in res.message  # no fallback to the default's levels
    assert res.residual_norm <= 1e-9 and res.gait == gait
    assert res.timing_rms < 0.02 and abs(res.duration_error) < 0.05 * g.duration_mean
    assert res.jacobians <= 30  # the budget the method is built for (~3.5 ms each)
    sol = res.solution
    # independent: the forward (event-driven) run from the orbit's start takes the solved events
    # and returns to its start (every periodic coordinate), and the orbit is admissible
    fwd = AnalyticEngine(rtol=1e-12, atol=1e-12).simulate(sol.model, sol.state0, 1)
    assert fwd.success
    np.testing.assert_allclose(fwd.events, sol.schedule.as_array(), atol=1e-8, rtol=0)
    np.testing.assert_allclose(fwd.states[-1, PERIODIC_STATE], np.asarray(sol.state0.vector)[PERIODIC_STATE],
                               atol=1e-8, rtol=0)
    assert inadmissible(sol) == ""
    # every stance keeps at least half the template's duty factor (solve_periodic_once's test)
    duty = np.array([(sol.schedule.events[0, 2 * i + 1] - sol.schedule.events[0, 2 * i]) % sol.schedule.durations[0]
                     for i in range(4)]) / sol.schedule.durations[0]
    assert duty.min() > 0.2


def test_touchdown_states_match_central_differences():
    """psi and the foot's vertical velocity at each touchdown, and their derivatives, against
    central differences of the same function (a step study: the error falls with the step
    until rounding)."""
    g, pf = _functions(1, "TranL", DEFAULT_FREE + ("l_b",))
    x = pf.x0
    psi, dpsi, v, dv, J = touchdown_states(pf, x)
    # the velocity is the foot residual's derivative by its own event time (the engine's jump term)
    names = list(pf.dmap.names)
    rows = [RESIDUAL_NAMES[k] for k in SOLVER_RESIDUALS]
    for i, leg in enumerate(("BL", "FL", "BR", "FR")):
        c = names.index(f"event.0.{leg}_TD")
        assert abs(J[rows.index(f"foot_{leg}_TD"), c] / pf.dmap.scale[c] - v[i]) < 1e-9
    errs = []
    for h in (1e-3, 1e-4):
        D = np.empty_like(dv)
        P = np.empty_like(dpsi)
        for j in range(x.size):
            e = np.zeros_like(x)
            e[j] = h
            a, b = touchdown_states(pf, x + e), touchdown_states(pf, x - e)
            D[:, j] = (a[2] - b[2]) / (2 * h)
            P[:, j] = (a[0] - b[0]) / (2 * h)
        errs.append((np.max(np.abs(D - dv)) / np.max(np.abs(dv)), np.max(np.abs(P - dpsi)) / np.max(np.abs(dpsi))))
    assert errs[1][0] < 1e-5 and errs[1][1] < 1e-6
    assert errs[1][0] < errs[0][0]


def test_without_the_touchdown_bound_newton_lands_on_a_rising_foot():
    """Why step 2 bounds the touchdowns: plain minimum-norm Newton from the consistent guess zeroes R
    with a fore foot that touches down rising from below the ground; the forward run disagrees."""
    g, pf = _functions(1, "TranL")
    x, r = consistent_swing(pf, pf.x0, pf.resid(pf.x0))
    nw = newton_min_norm(pf.resid, x, pf.lo, pf.hi, tol=3e-10, f0=r, max_iter=25, jac=pf.jac)
    assert nw.success
    v = touchdown_states(pf, nw.x)[2]
    assert v.max() > 0.1
    m, s, sch = pf.split(nw.x)
    fwd = AnalyticEngine(rtol=1e-12, atol=1e-12).simulate(m, s, 1)
    assert not (fwd.success and np.allclose(fwd.events, sch.as_array(), atol=1e-6))


def test_consistent_method_needs_exact_jacobians():
    g = TEMPLATES[1].gaits["RotR"]
    with pytest.raises(ValueError, match="consistent"):
        solve_periodic_once(Model.default(), g.timing_mean, g.duration_mean, method="consistent", jacobian="fd")


def test_the_polish_moves_the_orbit_towards_the_template():
    """The polish lowers the timing distance (both orbits periodic, admissible, same gallop)."""
    g = TEMPLATES[1].gaits["RotR"]
    kw = dict(force_mean=float(np.mean(g.force_mean)), method="consistent")
    raw = solve_periodic_once(Model.default(), g.timing_mean, g.duration_mean, polish_steps=0, **kw)
    done = solve_periodic_once(Model.default(), g.timing_mean, g.duration_mean, **kw)
    assert raw.success and done.success and raw.gait == done.gait == "RotR"
    assert done.timing_rms < 0.6 * raw.timing_rms
    assert inadmissible(raw.solution) == "" and inadmissible(done.solution) == ""


def test_solve_periodic_falls_back_to_the_default_levels(monkeypatch):
    """When the consistent solve fails, solve_periodic runs the default's levels and says so."""
    import sledmj.solvers.periodic as periodic
    from sledmj.solvers.consistent import ConsistentResult

    def failing(pf, target, duration, **kw):  # stays at the built guess, |R| ~4
        return ConsistentResult(x=pf.x0, fun=pf.resid(pf.x0), history=[], message="forced failure", polish_steps=0,
                                timing=(0.0, 0.0))

    monkeypatch.setattr(periodic, "consistent_periodic", failing)
    g = TEMPLATES[1].gaits["RotR"]
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=float(np.mean(g.force_mean)),
                         method="consistent")
    assert res.success and res.gait == "RotR"
    assert "method='consistent' did not" in res.message and "forced failure" in res.message
    assert res.attempts >= 3 and res.runs[0]["success"] is False
