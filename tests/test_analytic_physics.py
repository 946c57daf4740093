"""Physics checks of the analytic engine against independent computations."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic import dynamics as dyn
from sledmj.model import Model, ModelOptions, Schedule, State
from sledmj.model import layout as L
from sledmj.model.legs import IS_HIND
from sledmj.solvers.periodic import solve_periodic
from sledmj.data.templates import load_templates

from conftest import ROOT

ENGINE = AnalyticEngine(rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def rotl_orbit():
    """A periodic RotL stride of Individual 1's template with all swing stiffnesses equal (20)."""
    g = load_templates(ROOT / "fitting/templates/individual_1.json").gaits["RotL"]
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, free_params=("mu", "k", "k_r", "J", "l"))
    assert res.success, res.message
    return res.solution


def energy(model: Model, traj) -> np.ndarray:
    """Total mechanical energy along a trajectory plus the work done against load friction."""
    p = model.params.valuesdict()
    c = dyn.pack_constants(model)
    y = traj.states
    ths = p["theta_s"]
    kin = 0.5 * (y[:, L.DX] ** 2 + y[:, L.DZ] ** 2) + 0.5 * p["J"] * y[:, L.DPITCH] ** 2 + 0.5 * p["M_L"] * y[:, L.DX_LOAD] ** 2
    grav = y[:, L.Z] * math.cos(ths) - y[:, L.X] * math.sin(ths)
    k_h, k_f = model.leg_stiffness()
    legs = np.zeros(len(y))
    for m in range(len(y)):
        for i in range(4):
            if traj.stance[m, i]:
                k = k_h if IS_HIND[i] else k_f
                legs[m] += 0.5 * k * (p["l"] - dyn.stance_length(y[m], c, i)) ** 2
    d = np.hypot(y[:, L.X] - y[:, L.X_LOAD], y[:, L.Z] - p["H_L"])
    tug = 0.5 * p["k_t"] * np.clip(d - p["l_t"], 0, None) ** 2
    friction_work = model.load_friction() * (y[:, L.X_LOAD] - y[0, L.X_LOAD])
    return kin + grav + legs + tug + friction_work


def _conservative(sol) -> Model:
    return sol.model.with_params(sol.model.params.with_values({"theta_s": 0.0, "mu": 0.0, "l_t": 6.0}))


def test_energy_conserved_without_slope_friction_tugline_forward_and_prescribed(rotl_orbit):
    model = _conservative(rotl_orbit)
    fwd = ENGINE.simulate(model, rotl_orbit.state0, 1)
    assert fwd.success, fwd.message
    assert np.all(fwd.tug_force == 0)
    e = energy(model, fwd)
    assert np.ptp(e) <= 1e-8
    # the forward run's own events, prescribed, conserve energy too (feet touch exactly at the ground)
    pre = ENGINE.simulate(model, rotl_orbit.state0, 1, fwd.schedule)
    assert np.ptp(energy(model, pre)) <= 1e-8
    assert np.max(np.abs(pre.residuals[0, L.FOOT_RESIDUALS])) <= 1e-9


def test_energy_balance_closes_with_slope_friction_and_taut_tugline(rotl_orbit):
    fwd = ENGINE.simulate(rotl_orbit.model, rotl_orbit.state0, 2)
    assert fwd.success and fwd.tug_force.max() > 0.05  # the line is taut part of the time
    assert np.ptp(energy(rotl_orbit.model, fwd)) <= 1e-8


def test_prescribed_touchdown_off_the_ground_jumps_the_spring_energy(rotl_orbit):
    """A touchdown 1 % early starts the stance stretched: the energy jumps by exactly k delta^2 / 2."""
    model = _conservative(rotl_orbit)
    fwd = ENGINE.simulate(model, rotl_orbit.state0, 1)
    ev = fwd.schedule.events.copy()
    ev[0, L.TD[0]] -= 0.01  # BL touches down early, foot above the ground
    pre = ENGINE.simulate(model, rotl_orbit.state0, 1, Schedule(ev, fwd.schedule.durations))
    e = energy(model, pre)
    k = np.flatnonzero(pre.t == ev[0, L.TD[0]])[1]  # the event instant's second sample: after the reset
    c = dyn.pack_constants(model)
    delta = model.params.value("l") - dyn.stance_length(pre.states[k], c, 0)
    assert delta < 0  # stretched: the leg pulls
    k_h, _ = model.leg_stiffness()
    assert e[k] - e[k - 1] == pytest.approx(0.5 * k_h * delta**2, rel=1e-6)


def test_slack_tugline_load_slides_under_friction_alone(rotl_orbit):
    model = rotl_orbit.model.with_params(rotl_orbit.model.params.with_values({"l_t": 6.0}))
    s0 = rotl_orbit.state0
    traj = ENGINE.simulate(model, s0, 1, rotl_orbit.schedule)
    assert np.all(traj.tug_force == 0)
    t = traj.t
    a = -model.load_friction() / model.params.value("M_L")
    np.testing.assert_allclose(traj.column("x_load"), s0["x_load"] + s0["dx_load"] * t + 0.5 * a * t**2, atol=1e-10)
    np.testing.assert_allclose(traj.column("dx_load"), s0["dx_load"] + a * t, atol=1e-10)
    scaled = Model(model.params, ModelOptions(friction="scaled"))
    assert scaled.load_friction() == pytest.approx(model.load_friction() * model.params.value("M_L"))


def test_forward_events_agree_with_prescribed_on_a_periodic_orbit(rotl_orbit):
    fwd = ENGINE.simulate(rotl_orbit.model, rotl_orbit.state0, 1)
    assert fwd.success
    np.testing.assert_allclose(fwd.events, rotl_orbit.schedule.as_array(), atol=1e-9, rtol=0)
    pre = ENGINE.simulate(rotl_orbit.model, rotl_orbit.state0, 1, rotl_orbit.schedule)
    probe = np.linspace(0, fwd.events[0, L.T_STRIDE], 57)
    np.testing.assert_allclose(fwd.sample(probe), pre.sample(probe), atol=1e-8, rtol=0)
    # event functions are zero at the located events: feet on the ground, legs at rest length
    assert np.max(np.abs(fwd.residuals[0, L.FOOT_RESIDUALS])) <= 1e-10
    assert abs(fwd.final_state()["dz"]) <= 1e-10


def test_forward_mode_chains_strides_and_stays_near_the_orbit(rotl_orbit):
    two = ENGINE.simulate(rotl_orbit.model, rotl_orbit.state0, 2)
    assert two.success and two.n_strides == 2
    np.testing.assert_allclose(two.events[1], two.events[0], atol=1e-6)
    assert set(np.unique(two.stride)) == {0, 1}


def test_wrapped_events_and_stance_at_the_start(rotl_orbit):
    """Start the periodic orbit mid-stance of a leg: the stride is the same orbit, shifted in time."""
    sol = rotl_orbit
    pre = ENGINE.simulate(sol.model, sol.state0, 1, sol.schedule)
    ev, T = sol.schedule.events[0], sol.schedule.durations[0]
    br = 2  # BR
    t_s = 0.5 * (ev[L.TD[br]] + ev[L.LO[br]])  # middle of BR's stance
    y_s = pre.dense(np.array([t_s]), "right")
    shifted = Schedule(ev - t_s, [T])  # some events negative: wrapped modulo T
    assert np.any(shifted.events < 0)
    traj = ENGINE.simulate(sol.model, State(y_s[0]), 1, shifted)
    w = shifted.wrapped()[0]
    expected = [w[L.LO[i]] < w[L.TD[i]] for i in range(4)]  # liftoff before touchdown: in stance at 0
    assert expected[br] and list(traj.stance[0]) == expected == list(shifted.stance_at_start()[0])
    # periodic orbit: the shifted stride ends where it began (x and the load advance together)
    np.testing.assert_allclose(traj.residuals[0, L.PERIODIC_RESIDUALS], 0, atol=1e-8)
    np.testing.assert_allclose(np.abs(traj.residuals[0, L.FOOT_RESIDUALS]).max(), 0, atol=1e-8)


def test_l_b_clamp_of_the_authors():
    m = Model.default().with_params(Model.default().params.set("l_b", min=0.0, max=1.0, value=0.97))
    assert m.l_b() == 0.9
    assert dyn.pack_constants(m)[dyn.C_LB] == 0.9


def test_swing_options_differ_only_through_the_tugline(rotl_orbit):
    fast = AnalyticEngine()
    base = fast.simulate(rotl_orbit.model, rotl_orbit.state0, 1)
    cons = fast.simulate(Model(rotl_orbit.model.params, ModelOptions(swing="consistent")), rotl_orbit.state0, 1)
    assert base.success and cons.success
    assert 1e-6 < np.max(np.abs(cons.events - base.events)) < 0.05
    slack = rotl_orbit.model.params.with_values({"l_t": 6.0})
    a = fast.simulate(Model(slack), rotl_orbit.state0, 1)
    b = fast.simulate(Model(slack, ModelOptions(swing="consistent")), rotl_orbit.state0, 1)
    np.testing.assert_allclose(a.events, b.events, atol=1e-12)  # no tension, no difference


def test_integrator_matches_scipy_dop853_on_a_stance_segment(rotl_orbit):
    sol = rotl_orbit
    c = dyn.pack_constants(sol.model)
    stance = np.array([1, 0, 1, 0])
    ksw = np.full(4, 20.0)
    y0 = np.array(sol.state0.vector)
    y0[L.DALPHA[0]] = dyn.stance_rate(y0, c, 0)
    y0[L.DALPHA[2]] = dyn.stance_rate(y0, c, 2)

    def f(t, y):
        out = np.empty(L.N_STATE)
        dyn.rhs(y, c, stance, ksw, out)
        return out

    ref = solve_ivp(f, (0, 0.15), y0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    ev = np.array([-1.0, 0.2, 0.5, 0.6, -1.0, 0.2, 0.5, 0.6])  # BL, BR in stance until 0.2
    traj = ENGINE.simulate(sol.model, State(y0), 1, Schedule(ev, [0.7]))
    np.testing.assert_allclose(traj.sample([0.15])[0], ref, atol=1e-10, rtol=0)


def test_convergence_with_tolerance(reference_dir):
    from sledmj.io.anchor import read_anchor

    sol = read_anchor(reference_dir / "anchor-solutions" / "P3_Individual_1_RL.mat").solution
    ends = {tol: AnalyticEngine(rtol=tol, atol=tol).simulate(sol.model, sol.state0, 1, sol.schedule).states[-1]
            for tol in (1e-6, 1e-8, 1e-10, 1e-13)}
    errs = [np.abs(ends[tol] - ends[1e-13]).max() for tol in (1e-6, 1e-8, 1e-10)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-8


def test_multi_stride_chaining_is_continuous_and_uses_stride_wise_stiffness(reference_dir):
    """A two-stride run equals stride 0, then stride 1 started from stride 0's end with k_pre = k_post(0)."""
    from sledmj.io.anchor import read_anchor

    sol = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat").solution
    both = ENGINE.simulate(sol.model, sol.state0, 2, sol.schedule)
    first = ENGINE.simulate(sol.model, sol.state0, 1, Schedule(sol.schedule.events[:1], sol.schedule.durations[:1]))
    # stride 1 alone: its k_pre is stride 0's k_post, its k_post is k_swing_<leg>_1
    vals = sol.model.params.valuesdict()
    one = {f"k_pre_{leg}": vals[f"k_swing_{leg}_0"] for leg in ("BL", "FL", "BR", "FR")}
    one.update({f"k_swing_{leg}_0": vals[f"k_swing_{leg}_1"] for leg in ("BL", "FL", "BR", "FR")})
    m1 = Model(one_stride_parameters(sol.model.params, one))
    second = ENGINE.simulate(m1, first.final_state(), 1, Schedule(sol.schedule.events[1:], sol.schedule.durations[1:]))
    np.testing.assert_allclose(both.states[-1], second.states[-1], atol=1e-9)
    np.testing.assert_allclose(both.residuals[1], second.residuals[0], atol=1e-9)
    # continuity at the boundary: the two samples at the stride end are the same state
    k = np.flatnonzero(np.diff(both.stride))[0]
    np.testing.assert_array_equal(both.states[k], both.states[k + 1])


def one_stride_parameters(params, swing: dict):
    """A one-stride parameter set: ``params``' body values with the given swing stiffnesses."""
    from sledmj.model import default_parameters

    base = default_parameters(1)
    vals = {n: params.value(n) for n in base if n in params and not n.startswith(("k_pre_", "k_swing_"))}
    vals.update(swing)
    out = base
    for n, v in vals.items():
        p = out[n]
        out = out.set(n, min=min(p.min, v), max=max(p.max, v), value=v)
    return out


def test_failed_run_reports_and_keeps_its_samples_consistent(rotl_orbit):
    bad = rotl_orbit.model.with_params(rotl_orbit.model.params.with_values({"k": 1.0}))  # legs far too soft
    traj = AnalyticEngine(max_stride_time=3.0).simulate(bad, rotl_orbit.state0, 2)
    assert not traj.success and traj.message.startswith("stride 0")
    rel = traj.stride_relative_states()  # must not fail on a partial run
    assert rel.shape == traj.states.shape
