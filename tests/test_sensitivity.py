"""Exact derivatives of the analytic engine (sledmj.engines.analytic.jacobians / sensitivity)
against independent central finite differences."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic import jacobians as jac
from sledmj.engines.analytic.sensitivity import stride_jacobians
from sledmj.model import Model, Schedule, State

ROOT = Path(__file__).resolve().parents[1]
ANCHORS = ROOT.parent / "shared" / "reference" / "anchor-solutions"
NAMES = [
    "P3_Individual_1_RL", "P3_Individual_1_RR", "P3_Individual_1_TL", "P3_Individual_1_TR",
    "P3_Individual_2_RL", "P3_Individual_2_TR", "P4_RL_TL_Individual_1", "P4_RL_TR_Individual_1",
    "P4_TR_RL_Individual_1", "P4_TR_RL_Individual_1_identical", "P4_TR_TL_Individual_1",
]
#: anchors whose tugline never goes slack: the derivatives are those of the discrete map, FD agrees to ~1e-8
TAUT = {"P3_Individual_1_RR", "P4_RL_TL_Individual_1"}
FD_ENGINE = AnalyticEngine(rtol=1e-13, atol=1e-13, dense=False)
STEPS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)


def _read_anchor(name):
    if not ANCHORS.is_dir():
        pytest.skip(f"authors' anchor solutions not found in {ANCHORS}")
    try:
        from sledmj.io.anchor import read_anchor
    except ImportError:  # before the move to sledmj/io
        from sledmj.anchor import read_anchor
    return read_anchor(ANCHORS / f"{name}.mat").solution


def _periodic_gallop():
    try:
        from sledmj.io.solution import load_solution
    except ImportError:
        from sledmj.solution import load_solution
    path = ROOT / "fitting" / "results" / "ind1-rotl.json"
    if not path.is_file():
        pytest.skip(f"{path} not found")
    return load_solution(path)


# (a) the right-hand side's Jacobians ------------------------------------------------------------

def _rhs(y, c, st, k):
    out = np.empty(16)
    dyn.rhs(y, c, st, k, out)
    return out


@pytest.mark.parametrize("swing", ["authors", "consistent"])
@pytest.mark.parametrize("taut", [True, False])
def test_rhs_jacobians_match_central_differences_in_all_stance_configurations(swing, taut):
    rng = np.random.default_rng(1)
    c = dyn.constants_from_values(Model.default().params.valuesdict(), swing=swing)
    for st in itertools.product([0, 1], repeat=4):
        st = np.array(st, dtype=np.int64)
        y = rng.normal(size=16) * 0.3
        y[2] = 0.9
        y[14] = y[0] - (2.5 if taut else 1.5)
        ksw = rng.uniform(10, 30, 4)
        J = np.empty((16, jac.NZ))
        Jk = np.empty((16, 4))
        jac.rhs_jac(y, c, st, ksw, J, Jk)
        h = 1e-6
        for j in range(jac.NZ):
            if j == jac.OFF_C + dyn.C_CONSISTENT:
                assert np.all(J[:, j] == 0)
                continue
            zp = np.concatenate([y, c])
            zm = zp.copy()
            zp[j] += h
            zm[j] -= h
            fd = (_rhs(zp[:16], zp[16:], st, ksw) - _rhs(zm[:16], zm[16:], st, ksw)) / (2 * h)
            np.testing.assert_allclose(J[:, j], fd, rtol=0, atol=1e-7 * max(1.0, np.abs(fd).max()),
                                       err_msg=f"stance {st}, column {j}")
        for i in range(4):
            kp, km = ksw.copy(), ksw.copy()
            kp[i] += h
            km[i] -= h
            fd = (_rhs(y, c, st, kp) - _rhs(y, c, st, km)) / (2 * h)
            np.testing.assert_allclose(Jk[:, i], fd, rtol=0, atol=1e-8)


def test_event_and_reset_gradients_match_central_differences():
    rng = np.random.default_rng(2)
    c = dyn.pack_constants(Model.default())
    y = rng.normal(size=16) * 0.3
    y[2] = 0.9
    y[14] = y[0] - 2.4
    g = np.empty(jac.NZ)
    h = 1e-6
    funcs = [
        (lambda yy, cc, i: dyn.foot_height(yy, cc, i), jac.foot_height_grad),
        (lambda yy, cc, i: cc[dyn.C_L] - dyn.stance_length(yy, cc, i), jac.liftoff_grad),
        (lambda yy, cc, i: dyn.stance_rate(yy, cc, i), jac.stance_rate_grad),
        (lambda yy, cc, i: dyn.tug_tension(yy, cc)[0], lambda yy, cc, i, gg: jac.tension_grad(yy, cc, gg)),
    ]
    for val, grad in funcs:
        for i in range(4):
            grad(y, c, i, g)
            for j in range(jac.NZ - 1):
                zp = np.concatenate([y, c])
                zm = zp.copy()
                zp[j] += h
                zm[j] -= h
                fd = (val(zp[:16], zp[16:], i) - val(zm[:16], zm[16:], i)) / (2 * h)
                assert abs(fd - g[j]) <= 1e-7 * max(1.0, abs(fd)), (val, i, j, fd, g[j])


def test_slack_tugline_has_zero_tension_derivative():
    c = dyn.pack_constants(Model.default())
    y = np.zeros(16)
    y[2] = 0.9
    y[14] = -1.0  # closer than l_t = 2
    g = np.empty(jac.NZ)
    assert jac.tension_grad(y, c, g) == 0.0 and np.all(g == 0)


# (b) prescribed-mode stride Jacobians against finite differences of full simulations -------------

def _fd_study(sol, J, columns):
    """Best (over STEPS) relative error of each requested column of [y0 | p | tau] -> [y_end, residuals]."""
    y0 = np.array(sol.state0.vector)
    table = sol.schedule.as_array()[: sol.n_strides]
    P = len(J.param_names)

    def out(model=sol.model, y=y0, tab=table):
        tr = FD_ENGINE.simulate(model, State(y), sol.n_strides, Schedule.from_array(tab))
        assert tr.success
        return np.concatenate([tr.states[-1], tr.residuals.ravel()])


    Jall = np.vstack([np.hstack([J.dy_end_dy0, J.dy_end_dp, J.dy_end_dtau]),
                      np.hstack([J.dres_dy0, J.dres_dp, J.dres_dtau])])
    def central(j, h):
        if j < 16:
            yp, ym = y0.copy(), y0.copy()
            yp[j] += h
            ym[j] -= h
            return (out(y=yp) - out(y=ym)) / (2 * h)
        if j < 16 + P:
            name = J.param_names[j - 16]
            v = sol.model.params[name].value
            hh = h * max(1.0, abs(v))
            mp = sol.model.with_params(sol.model.params.set(name, value=v + hh, min=-np.inf, max=np.inf))
            mm = sol.model.with_params(sol.model.params.set(name, value=v - hh, min=-np.inf, max=np.inf))
            return (out(model=mp) - out(model=mm)) / (2 * hh)
        tp, tm = table.copy(), table.copy()
        tp.flat[j - 16 - P] += h
        tm.flat[j - 16 - P] -= h
        return (out(tab=tp) - out(tab=tm)) / (2 * h)

    best = {}
    for j in columns:
        errs, used = [], []
        for h in STEPS:
            d1, d2 = central(j, h), central(j, h / 2)
            for fd, label in ((d1, f"{h:g}"), ((4 * d2 - d1) / 3, f"{h:g} Richardson")):
                errs.append(np.abs(fd - Jall[:, j]).max() / max(1.0, np.abs(fd).max()))
                used.append(label)
        k = int(np.argmin(errs))
        best[j] = (errs[k], used[k])
    return best


def _check(name, sol, columns, tol):
    J = stride_jacobians(sol.model, sol.state0, sol.n_strides, sol.schedule)
    assert J.ok, J.message
    labels = J.state_names + J.param_names + J.event_names
    cols = range(len(labels)) if columns is None else columns
    best = _fd_study(sol, J, cols)
    worst = max(best, key=lambda j: best[j][0])
    print(f"{name}: worst column {labels[worst]} {best[worst][0]:.1e} (h={best[worst][1]}); "
          f"median {np.median([e for e, _ in best.values()]):.1e}")
    bad = {labels[j]: f"{e:.1e} (h={h})" for j, (e, h) in best.items() if e > tol}
    assert not bad, f"{name}: FD disagreement above {tol:g}: {bad}"


@pytest.mark.parametrize("name", sorted(TAUT))
def test_prescribed_jacobian_matches_fd_on_taut_anchors(name):
    _check(name, _read_anchor(name), None, 1e-6)


@pytest.mark.parametrize("name", ["P3_Individual_1_RL"])
def test_prescribed_jacobian_matches_fd_across_slack_tugline(name):
    # the tugline goes slack and taut again: the state derivatives across the kink are integrated
    # on each smooth branch, but the FD itself is limited there (the start is ~1e-5 from the kink:
    # truncation 8e-6 at h = 1e-6, noise 3e-5 at h = 1e-7), so the check is at 5e-5
    _check(name, _read_anchor(name), None, 5e-5)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(NAMES) - TAUT))
def test_prescribed_jacobian_matches_fd_on_every_anchor(name):
    _check(name, _read_anchor(name), None, 1e-4)


def test_prescribed_jacobian_of_a_periodic_gallop():
    sol = _periodic_gallop()
    J = stride_jacobians(sol.model, sol.state0, sol.n_strides, sol.schedule)
    assert J.ok, J.message
    # the periodic orbit: residuals ~0, and a subset of columns (state, body parameters, schedule)
    assert np.abs(J.residuals).max() < 1e-6
    P = len(J.param_names)
    cols = [1, 3, 5, 7, 16, 17, 18, 16 + J.param_names.index("mu"), 16 + P, 16 + P + 8]
    _check("ind1-rotl", sol, cols, 2e-4)


# (e) the residuals are the engine's --------------------------------------------------------------

@pytest.mark.parametrize("name", ["P3_Individual_1_RL", "P4_TR_RL_Individual_1"])
def test_residuals_equal_the_engines(name):
    sol = _read_anchor(name)
    J = stride_jacobians(sol.model, sol.state0, sol.n_strides, sol.schedule)
    tr = AnalyticEngine().simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    np.testing.assert_allclose(J.residuals, tr.residuals.ravel(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(J.y_end, tr.states[-1], rtol=0, atol=1e-12)
    assert J.event_names[:9] == ("BL_TD_0", "BL_LO_0", "FL_TD_0", "FL_LO_0", "BR_TD_0", "BR_LO_0", "FR_TD_0",
                                 "FR_LO_0", "t_stride_0")
    d = J.to_npz_dict()
    assert {"y_end", "dy_end_dy0", "dy_end_dp", "dy_end_dtau", "residuals", "dres_dy0", "dres_dp",
            "dres_dtau", "param_names", "event_names", "state_names", "status", "message"} <= set(d)
    assert d["dres_dp"].shape == (27 * sol.n_strides, len(sol.model.params))


def test_tension_on_a_grid_and_its_derivative():
    sol = _read_anchor("P3_Individual_1_RR")
    T = sol.schedule.as_array()[0, 8]
    grid = np.linspace(0.0, T, 7)
    J = stride_jacobians(sol.model, sol.state0, 1, sol.schedule, grid=grid)
    tr = AnalyticEngine().simulate(sol.model, sol.state0, 1, sol.schedule)
    np.testing.assert_allclose(J.tension, tr.dense_tension(grid), rtol=0, atol=1e-9)
    y0 = np.array(sol.state0.vector)
    h = 1e-6
    for j in (1, 3, 5):
        yp, ym = y0.copy(), y0.copy()
        yp[j] += h
        ym[j] -= h
        fp = FD_ENGINE.simulate(sol.model, State(yp), 1, sol.schedule)
        fm = FD_ENGINE.simulate(sol.model, State(ym), 1, sol.schedule)
        e = AnalyticEngine(rtol=1e-13, atol=1e-13)
        fd = (e.simulate(sol.model, State(yp), 1, sol.schedule).dense_tension(grid)
              - e.simulate(sol.model, State(ym), 1, sol.schedule).dense_tension(grid)) / (2 * h)
        del fp, fm
        np.testing.assert_allclose(J.dtension_dy0[:, j], fd, rtol=0, atol=1e-6 * max(1, np.abs(fd).max()))


def test_states_on_a_grid_are_the_engines_with_their_derivatives():
    """``states_on_grid``: the state at the grid times (an event time included: its left limit)
    equals the engine's dense output, its rate the dense output's central difference in time, the
    tension's derivative follows from the state's, and ``d state/d(y0, p, tau)`` at fixed time
    matches central differences of the engine's dense output with a step study."""
    sol = _read_anchor("P3_Individual_1_RR")
    table = sol.schedule.as_array()[:1]
    T = table[0, 8]
    grid = np.concatenate([np.linspace(0.03, 0.97, 9) * T, [np.mod(table[0, 2], T)]])
    J = stride_jacobians(sol.model, sol.state0, 1, sol.schedule, grid=grid, states_on_grid=True)
    assert J.ok and J.grid_state.shape == (grid.size, 16)
    e = AnalyticEngine(rtol=1e-13, atol=1e-13)
    tr = AnalyticEngine().simulate(sol.model, sol.state0, 1, sol.schedule)
    np.testing.assert_allclose(J.grid_state, tr.dense(grid), rtol=0, atol=1e-12)
    ht = 1e-5
    rate_fd = (tr.dense(grid[:9] + ht) - tr.dense(grid[:9] - ht)) / (2 * ht)
    np.testing.assert_allclose(J.grid_rate[:9], rate_fd, rtol=0, atol=1e-6 * np.abs(rate_fd).max())
    g = np.empty(jac.NZ)
    for i in range(grid.size):
        assert jac.tension_grad(np.ascontiguousarray(J.grid_state[i]), J.constants, g) == J.tension[i]
        dp = g[:16] @ J.dgrid_state_dp[i] + g[16:] @ J.dconstants_dp
        np.testing.assert_allclose(dp, J.dtension_dp[i], rtol=0, atol=1e-12 * max(1.0, np.abs(dp).max()))
    names = tuple(sol.model.params)
    y0 = np.array(sol.state0.vector)

    def dense_at(y=y0, values=None, tab=table):
        model = sol.model if values is None else Model(sol.model.params.with_values(values), sol.model.options)
        return e.simulate(model, State(y), 1, Schedule.from_array(tab)).dense(grid)

    v0 = sol.model.params.valuesdict()
    cases = [(J.dgrid_state_dy0[:, :, j], lambda h, j=j: dense_at(y=y0 + h * np.eye(16)[j])) for j in (1, 5, 9)]
    for name in ("k", "k_t", "M_L"):
        cases.append((J.dgrid_state_dp[:, :, names.index(name)],
                      lambda h, name=name: dense_at(values={**v0, name: v0[name] + h})))
    cases.append((J.dgrid_state_dtau[:, :, 1], lambda h: dense_at(tab=table + h * np.eye(9)[1])))
    for exact, run in cases:
        errs = [np.abs((run(h) - run(-h)) / (2 * h) - exact).max() / max(1.0, np.abs(exact).max())
                for h in (1e-4, 1e-5, 1e-6)]
        assert min(errs) < 1e-6, errs
    # forward mode: the states are the forward run's, d state/d y0 at fixed times between events by FD
    Jf = stride_jacobians(sol.model, sol.state0, 1, None, grid=grid[:9], states_on_grid=True)
    assert Jf.ok and Jf.dgrid_state_dtau is None
    fwd = lambda y: e.simulate(sol.model, State(y), 1, None).dense(grid[:9])  # noqa: E731
    np.testing.assert_allclose(Jf.grid_state, AnalyticEngine().simulate(sol.model, sol.state0, 1, None).dense(grid[:9]),
                               rtol=0, atol=1e-12)
    away = np.min(np.abs(grid[:9, None] - Jf.events[0, None, :8]), axis=1) > 1e-3
    for j in (1, 5):
        h, dj = 1e-6, np.eye(16)[j]
        fd = (fwd(y0 + h * dj) - fwd(y0 - h * dj)) / (2 * h)
        err = np.abs(fd[away] - Jf.dgrid_state_dy0[away, :, j]).max() / max(1.0, np.abs(fd).max())
        assert err < 1e-6, err


# (c, d) forward mode ------------------------------------------------------------------------------

FWD_FD = AnalyticEngine(rtol=1e-13, atol=1e-13, event_tol=1e-14, dense=False)


def _forward_out(model, y):
    tr = FWD_FD.simulate(model, State(y), 1, None)
    assert tr.success, tr.message
    return np.concatenate([tr.states[-1], tr.events.ravel()]), np.argsort(tr.events[0, :8])


def _forward_fd_check(model, y0, J, columns, tol):
    an = np.vstack([np.hstack([J.dy_end_dy0, J.dy_end_dp]),
                    np.hstack([J.devents_dy0[0], J.devents_dp[0]])])
    order0 = np.argsort(J.events[0, :8])
    P = len(J.param_names)
    worst = 0.0
    for j in columns:
        errs = []
        for h in (1e-4, 1e-5, 1e-6):
            if j < 16:
                yp, ym = y0.copy(), y0.copy()
                yp[j] += h
                ym[j] -= h
                (op, sp), (om, sm) = _forward_out(model, yp), _forward_out(model, ym)
                d = 2 * h
            else:
                name = J.param_names[j - 16]
                v = model.params[name].value
                hh = h * max(1.0, abs(v))
                mp = model.with_params(model.params.set(name, value=v + hh, min=-np.inf, max=np.inf))
                mm = model.with_params(model.params.set(name, value=v - hh, min=-np.inf, max=np.inf))
                (op, sp), (om, sm) = _forward_out(mp, y0), _forward_out(mm, y0)
                d = 2 * hh
            if not (np.array_equal(sp, order0) and np.array_equal(sm, order0)):
                continue  # the perturbation changed the event order: not a valid FD
            fd = (op - om) / d
            errs.append(np.abs(fd - an[:, j]).max() / max(1.0, np.abs(fd).max()))
        assert errs, f"column {j}: every perturbation changed the event order"
        worst = max(worst, min(errs))
    assert worst <= tol, f"forward-mode FD disagreement {worst:.1e}"
    return worst


@pytest.mark.parametrize("full", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_forward_mode_saltation_matches_fd_of_forward_runs(full):
    sol = _read_anchor("P3_Individual_1_RR")
    J = stride_jacobians(sol.model, sol.state0, 1, None)
    tr = AnalyticEngine().simulate(sol.model, sol.state0, 1, None)
    assert J.ok and J.mode == "forward", J.message
    np.testing.assert_array_equal(J.events, tr.events)
    np.testing.assert_allclose(J.residuals, tr.residuals.ravel(), rtol=0, atol=1e-12)
    P = len(J.param_names)
    if full:
        cols = list(range(16)) + [16 + j for j in range(P)]
    else:
        names = ("k", "k_r", "J", "mu", "H_L", "k_pre_FR", "k_swing_BL_0")
        cols = [1, 2, 3, 5, 6, 9, 14] + [16 + J.param_names.index(n) for n in names]
    worst = _forward_fd_check(sol.model, np.array(sol.state0.vector), J, cols, 1e-6)
    print(f"forward mode, P3_Individual_1_RR: worst column {worst:.1e}")


def test_forward_mode_two_strides_chain():
    # stride 2 starts from stride 1's end: with one swing stiffness per leg throughout, the two-stride
    # Jacobian is the product of the one-stride ones (up to the different step sequences)
    sol = _read_anchor("P3_Individual_1_RR")
    p = sol.model.params
    model = sol.model.with_params(p.with_values({f"k_pre_{leg}": p[f"k_swing_{leg}_0"].value
                                                 for leg in ("BL", "FL", "BR", "FR")}))
    J1 = stride_jacobians(model, sol.state0, 1, None)
    J2 = stride_jacobians(model, sol.state0, 2, None)
    J2b = stride_jacobians(model, State(J1.y_end), 1, None)
    if not J2.ok:
        pytest.skip(f"second forward stride: {J2.message}")
    np.testing.assert_allclose(J2.y_end, J2b.y_end, rtol=0, atol=1e-8)
    prod = J2b.dy_end_dy0 @ J1.dy_end_dy0
    assert np.abs(J2.dy_end_dy0 - prod).max() <= 1e-6 * np.abs(prod).max()
    np.testing.assert_allclose(J2.events[1], J2b.events[0], rtol=0, atol=1e-8)


def test_simultaneous_touchdowns_commute_and_match_fd():
    # both hind legs identical (same hip, same angle, rate and swing stiffness): they touch down
    # and lift off at exactly the same instants. The saltations commute (a forward touchdown is at
    # rest length, so the new leg's force starts at 0), and the derivative matches FD of runs in
    # which the perturbation splits the pair (in either order).
    sol = _read_anchor("P3_Individual_1_RR")
    y0 = np.array(sol.state0.vector)
    y0[10], y0[11] = y0[6], y0[7]
    model = sol.model.with_params(sol.model.params.with_values({"k_pre_BR": sol.model.params["k_pre_BL"].value}))
    J = stride_jacobians(model, State(y0), 1, None)
    assert J.ok, J.message
    assert "simultaneous" in J.message
    assert J.events[0, 0] == J.events[0, 4] and J.events[0, 1] == J.events[0, 5]
    an = np.vstack([J.dy_end_dy0, J.devents_dy0[0]])
    for j in (3, 6, 7, 10):
        h = 1e-5
        yp, ym = y0.copy(), y0.copy()
        yp[j] += h
        ym[j] -= h
        fd = (np.concatenate([FWD_FD.simulate(model, State(yp), 1, None).states[-1],
                              FWD_FD.simulate(model, State(yp), 1, None).events[0]])
              - np.concatenate([FWD_FD.simulate(model, State(ym), 1, None).states[-1],
                                FWD_FD.simulate(model, State(ym), 1, None).events[0]])) / (2 * h)
        assert np.abs(fd - an[:, j]).max() <= 1e-6 * max(1.0, np.abs(fd).max()), j


def test_coincident_prescribed_events_are_reported():
    sol = _read_anchor("P3_Individual_1_RR")
    table = sol.schedule.as_array()[:1].copy()
    table[0, 4] = table[0, 0]  # BR touches down with BL
    J = stride_jacobians(sol.model, sol.state0, 1, Schedule.from_array(table))
    assert J.status == 7 and "not differentiable" in J.message


def test_the_engine_applies_simultaneous_touchdowns_like_its_sensitivities():
    """Both hind legs identical: the engine's forward mode takes both touchdowns and liftoffs at
    the same instants (it used to miss the second foot's event and fail) and ends where the
    sensitivity loop's identical stride ends."""
    sol = _read_anchor("P3_Individual_1_RR")
    y0 = np.array(sol.state0.vector)
    y0[10], y0[11] = y0[6], y0[7]
    model = sol.model.with_params(sol.model.params.with_values({"k_pre_BR": sol.model.params["k_pre_BL"].value}))
    tr = AnalyticEngine().simulate(model, State(y0), 1)
    assert tr.success, tr.message
    assert tr.events[0, 0] == tr.events[0, 4] and tr.events[0, 1] == tr.events[0, 5]
    J = stride_jacobians(model, State(y0), 1, None)
    np.testing.assert_allclose(tr.states[-1], J.y_end, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr.events[0], J.events[0])


def test_a_runners_jacobians_forward_states_on_grid():
    """``Runner.jacobians(..., states_on_grid=True)`` (the engine interface) gives the same grid
    states and derivatives as the module function at the engine's tolerances."""
    sol = _read_anchor("P3_Individual_1_RR")
    table = sol.schedule.as_array()[:1]
    grid = np.linspace(0.05, 0.95, 5) * table[0, 8]
    engine = AnalyticEngine()
    runner = engine.prepare(sol.model)
    got = runner.jacobians(None, np.array(sol.state0.vector), 1, table, grid=grid, states_on_grid=True)
    ref = stride_jacobians(sol.model, sol.state0, 1, sol.schedule, grid=grid, states_on_grid=True, rtol=engine.rtol,
                           atol=engine.atol, max_step=engine.max_step)
    assert got.ok and got.grid_state is not None
    np.testing.assert_array_equal(got.grid_state, ref.grid_state)
    np.testing.assert_array_equal(got.dgrid_state_dp, ref.dgrid_state_dp)
    assert runner.jacobians(None, np.array(sol.state0.vector), 1, table, grid=grid).grid_state is None
