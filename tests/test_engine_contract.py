"""The engine contract (:class:`sledmj.engines.Engine`), the same tests over every engine.

Like scipy's ``integrate/_ivp/tests/test_ivp.py`` over its methods: each test runs on both
engines; what an engine does not support it refuses with the documented
:class:`~sledmj.errors.UnsupportedError`, which the tests expect.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sledmj.engines import MODES, Capabilities, Engine, Runner, get_engine, require
from sledmj.errors import UnsupportedError
from sledmj.fit.cases import RESULTS_DIR
from sledmj.fit.scores import r2
from sledmj.io.solution import load_solution
from sledmj.model import Model, State
from sledmj.model.layout import LO, N_EVENT_COLUMNS, N_RESIDUALS, N_STATE, R_APEX_DZ, T_STRIDE, TD
from sledmj.validation import pinned_gallop

ENGINES = ["analytic", "mujoco"]
#: The committed single-stride result the engines are compared on (forward mode).
CROSS_RESULT = "ind2-tranr"
#: The agreed tolerance between the engines: events and stride time within 0.5 % of the stride,
#: tugline tension R^2 >= 0.99 on the stride's normalised time.
EVENT_TOLERANCE = 5e-3
TENSION_R2 = 0.99


@pytest.fixture(scope="module")
def gallop():
    return pinned_gallop("individual_2_RotL")


@pytest.fixture(scope="module")
def runs(gallop):
    """Two forward strides of a pinned gallop on each engine."""
    model, state0 = gallop.model_for(2), gallop.state0
    return {name: (model, state0, get_engine(name).simulate(model, state0, 2)) for name in ENGINES}


@pytest.mark.parametrize("engine", ENGINES)
def test_engine_declares_its_capabilities(engine):
    eng = get_engine(engine)
    assert isinstance(eng, Engine)
    caps = eng.capabilities
    assert isinstance(caps, Capabilities) and caps is type(eng).capabilities
    assert caps.modes and set(caps.modes) <= set(MODES)
    assert isinstance(caps.derivatives, bool) and isinstance(caps.dense_output, bool)
    with pytest.raises(dataclasses.FrozenInstanceError):
        caps.derivatives = True  # type: ignore[misc]
    assert eng.name == engine


@pytest.mark.parametrize("engine", ENGINES)
def test_trajectory_shapes_and_units(engine, runs):
    model, state0, tr = runs[engine]
    assert tr.success, tr.message
    assert tr.engine == engine and tr.mode == "forward"
    n = tr.t.size
    assert n > 10 and tr.t[0] == 0.0 and np.all(np.diff(tr.t) >= 0.0) and tr.t[-1] > tr.t[0]
    assert tr.states.shape == (n, N_STATE)
    np.testing.assert_allclose(tr.states[0], state0.vector, rtol=0, atol=1e-12)
    assert tr.tug_force.shape == (n,) and tr.tug_force.min() >= 0.0
    assert tr.leg_force.shape == (n, 4) and tr.grf.shape == (n, 4, 2)
    assert tr.stance.shape == (n, 4) and tr.stance.dtype == bool
    assert tr.events.shape == (2, N_EVENT_COLUMNS) and tr.residuals.shape == (2, N_RESIDUALS)
    assert np.all(np.isfinite(tr.events)) and np.all(np.isfinite(tr.residuals))
    # events are times from each stride's start, inside it; the stride time is positive
    T = tr.events[:, T_STRIDE]
    assert np.all(T > 0) and np.all(tr.events[:, :T_STRIDE] >= 0) and np.all(tr.events[:, :T_STRIDE] <= T[:, None])
    # stride indices: 0, then 1, in order; each stride starts where the previous ended
    assert tr.stride.shape == (n,) and list(np.unique(tr.stride)) == [0, 1] and np.all(np.diff(tr.stride) >= 0)
    assert tr.stride_start.shape == (2,) and tr.stride_start[0] == 0.0
    assert tr.stride_start[1] == pytest.approx(T[0], abs=1e-12)
    assert tr.t[-1] == pytest.approx(T.sum(), abs=1e-12)
    # legs are loaded only in stance; the stride-end apex has dz = 0
    assert np.all(tr.leg_force[~tr.stance] == 0.0)
    assert np.abs(tr.residuals[:, R_APEX_DZ]).max() < 1e-9
    assert tr.sample(np.array([0.0, tr.t[-1]])).shape == (2, N_STATE)


@pytest.mark.parametrize("engine", ENGINES)
def test_every_event_instant_is_sampled_before_and_after_its_reset(engine, runs):
    _, _, tr = runs[engine]
    for n in range(tr.n_strides):
        for leg in range(4):
            for col, before, after in ((TD[leg], False, True), (LO[leg], True, False)):
                t_ev = tr.stride_start[n] + tr.events[n, col]
                k = np.flatnonzero(np.isclose(tr.t, t_ev, rtol=0, atol=1e-12))
                assert k.size >= 2, (engine, n, leg, col)
                assert tr.stance[k[0], leg] == before and tr.stance[k[-1], leg] == after, (engine, n, leg, col)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_diverging_start_is_a_failure_with_a_message_not_an_exception(engine):
    state = State.from_mapping({"z": 0.5, "dx": 0.0}, default=0.0)  # no speed, low: it falls
    tr = get_engine(engine, max_stride_time=2.0).simulate(Model.default(), state, 1)
    assert not tr.success
    assert tr.message and "stride 0" in tr.message
    assert tr.events.shape == (1, N_EVENT_COLUMNS) and tr.residuals.shape == (1, N_RESIDUALS)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("mode", MODES)
def test_each_mode_runs_or_is_refused_with_the_documented_error(engine, mode, gallop, runs):
    eng = get_engine(engine)
    model, state0 = gallop.model_for(1), gallop.state0
    schedule = runs["analytic"][2].schedule if mode == "prescribed" else None
    if mode in eng.capabilities.modes:
        tr = eng.simulate(model, state0, 1, schedule)
        assert tr.success and tr.mode == mode
        tr = eng.prepare(model).simulate(None, state0.vector, 1, None if schedule is None else schedule.as_array())
        assert tr.success and tr.mode == mode
        return
    with pytest.raises(UnsupportedError, match=f"{engine} engine does not support the {mode} mode") as info:
        eng.simulate(model, state0, 1, schedule)
    assert ", ".join(eng.capabilities.modes) in str(info.value)  # says what it supports
    with pytest.raises(UnsupportedError, match=mode):
        eng.prepare(model).simulate(None, state0.vector, 1, None if schedule is None else schedule.as_array())


@pytest.mark.parametrize("engine", ENGINES)
def test_unsupported_derivatives_are_refused_by_name(engine):
    eng = get_engine(engine)
    if eng.capabilities.derivatives:
        require(eng, derivatives=True)
        return
    with pytest.raises(UnsupportedError, match=f"{engine} engine does not support derivatives"):
        require(eng, derivatives=True)


@pytest.mark.parametrize("engine", ENGINES)
def test_runner_jacobians_or_the_documented_refusal(engine, gallop):
    """An engine with derivatives gives its runner's exact stride derivatives through
    ``sledmj.engines.base.jacobians``; one without refuses them with UnsupportedError."""
    from sledmj.engines.base import jacobians

    eng = get_engine(engine)
    model, state0 = gallop.model_for(1), gallop.state0
    runner = eng.prepare(model)
    if not eng.capabilities.derivatives:
        assert engine == "mujoco"
        with pytest.raises(UnsupportedError, match=f"{engine} engine does not support derivatives"):
            jacobians(runner, None, state0.vector, 1, None)
        return
    assert engine == "analytic"
    # prescribed mode over the events the forward mode finds
    table = eng.simulate(model, state0, 1).events
    ref = eng.simulate(model, state0, 1, _schedule(table))
    grid = np.linspace(0.0, table[0, T_STRIDE], 7)
    J = jacobians(runner, None, state0.vector, 1, table, grid=grid)
    assert J.ok and J.mode == "prescribed" and J.param_names == tuple(model.params)
    np.testing.assert_allclose(J.residuals, ref.residuals[0], atol=1e-12)
    np.testing.assert_allclose(J.tension, ref.tension_at(grid), rtol=1e-9, atol=1e-9)
    assert J.dres_dy0.shape == (N_RESIDUALS, N_STATE) and J.dres_dtau.shape == (N_RESIDUALS, N_EVENT_COLUMNS)
    # the same numbers as stride_jacobians of the equivalent objects
    from sledmj.engines.analytic.sensitivity import stride_jacobians

    K = stride_jacobians(model, state0, 1, _schedule(table))
    np.testing.assert_array_equal(J.dres_dp, K.dres_dp)
    # other values: the derivatives of the model with those values
    other = {**model.params.valuesdict(), "k": model.params.value("k") * 1.01}
    J2 = jacobians(runner, other, state0.vector, 1, table)
    K2 = stride_jacobians(model.with_params(model.params.with_values(other)), state0, 1, _schedule(table))
    np.testing.assert_array_equal(J2.dres_dy0, K2.dres_dy0)


def _schedule(table):
    from sledmj.model import Schedule

    return Schedule.from_array(np.asarray(table))


@pytest.mark.parametrize("engine", ENGINES)
def test_bad_input_raises(engine, gallop):
    eng = get_engine(engine)
    with pytest.raises(ValueError, match="strides"):
        eng.simulate(gallop.model_for(1), gallop.state0, 0)


@pytest.mark.parametrize("engine", ENGINES)
def test_prepared_runner_gives_the_trajectory_of_simulate(engine, runs):
    model, state0, ref = runs[engine]
    runner = get_engine(engine).prepare(model)
    assert isinstance(runner, Runner) and runner.model is model
    values = model.params.valuesdict()
    for v in (values, None, np.array(list(values.values()))):  # a dict, the model's own, a vector
        tr = runner.simulate(v, state0.vector, 2)
        np.testing.assert_array_equal(tr.t, ref.t)
        np.testing.assert_array_equal(tr.states, ref.states)
        np.testing.assert_array_equal(tr.events, ref.events)
        np.testing.assert_array_equal(tr.residuals, ref.residuals)
        np.testing.assert_array_equal(tr.tug_force, ref.tug_force)
    # other values: the trajectory of the model with those values
    other = {**values, "k_swing_FL_0": values["k_swing_FL_0"] * 1.05}
    tr = runner.simulate(other, state0.vector, 2)
    fresh = get_engine(engine).simulate(model.with_params(model.params.with_values(other)), state0, 2)
    np.testing.assert_array_equal(tr.events, fresh.events)
    assert not np.array_equal(tr.events, ref.events)
    with pytest.raises(ValueError, match="value vector"):
        runner.simulate(np.ones(3), state0.vector, 1)


def test_the_same_stride_agrees_between_the_engines():
    """A committed single-stride fit, forward mode on both engines, within the agreed tolerance."""
    path = RESULTS_DIR / f"{CROSS_RESULT}.json"
    assert path.is_file(), f"{path} is missing (a committed result)"
    sol = load_solution(path)
    a, m = (get_engine(name).simulate(sol.model, sol.state0, 1) for name in ENGINES)
    assert a.success and m.success, (a.message, m.message)
    T = a.events[0, T_STRIDE]
    d = (m.events[0, :T_STRIDE] - a.events[0, :T_STRIDE]) / T
    d = (d + 0.5) % 1.0 - 0.5
    assert np.abs(d).max() < EVENT_TOLERANCE
    assert abs(m.events[0, T_STRIDE] - T) / T < EVENT_TOLERANCE
    u = np.linspace(0.0, 1.0, 101)
    assert r2(a.tension_at(u * T), m.tension_at(u * m.events[0, T_STRIDE])) >= TENSION_R2


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("name, value, rule", [("M_L", -0.1, "positive"), ("k", 0.0, "positive"),
                                               ("l_b", 1.2, r"in \[0, 1\]"), ("k_swing_FR_0", -2.0, "positive")])
def test_an_unphysical_model_is_refused_by_name_in_one_line(engine, gallop, name, value, rule):
    """Both engines run ``Model.validate`` before simulating: a bad parameter (its bounds widened,
    so only physics refuses it) is a one-line :class:`ParameterError` naming it, not a traceback
    from the integrator or MuJoCo's compiler."""
    from sledmj.errors import ParameterError

    model = gallop.model_for(1)
    bad = model.with_params(model.params.set(name, min=-1e9, max=1e9).set(name, value=value))
    with pytest.raises(ParameterError, match=rf"parameter '{name}' \(.*\) must be {rule}, got {value:g}") as info:
        get_engine(engine).simulate(bad, gallop.state0, 1)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_simulate_command_refuses_an_unphysical_model_in_one_line_on_each_engine(engine, tmp_path, capsys):
    import json

    from sledmj.cli.simulate import main

    d = json.loads((RESULTS_DIR / f"{CROSS_RESULT}.json").read_text())
    d["parameters"]["k_t"].update(value=-1.0, min=-5.0)
    bad = tmp_path / "neg.json"
    bad.write_text(json.dumps(d))
    out = tmp_path / "o.npz"
    assert main(["--solution", str(bad), "--engine", engine, "--mode", "forward", "--out", str(out), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parameter 'k_t' (tugline stiffness) must be non-negative, got -1" in err[0], err
    assert not out.exists()
