"""The MuJoCo engine: contact gating and event location, and the trajectory it returns."""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.engines import get_engine
from sledmj.engines.mujoco import MujocoEngine
from sledmj.engines.mujoco.events import ARMED, GATED, STANCE, GaitTracker, Signals, crossing
from sledmj.engines.mujoco.measures import foot_heights, tug_tension
from sledmj.engines.mujoco.spec import ModelIndex
from sledmj.model import RESIDUAL_NAMES, STATE_INDEX, Model, ModelOptions, Schedule, State
from sledmj.model.layout import FOOT_RESIDUALS, LO, N_EVENT_COLUMNS, R_APEX_DZ, T_STRIDE, TD
from sledmj.model.legs import IS_HIND
from sledmj.errors import UnsupportedError
from sledmj.validation import pinned_gallop


# -- the event logic, on synthetic signals -----------------------------------------------------

def _signals(psi, height, spring=None, dz=None) -> Signals:
    psi = np.asarray(psi, dtype=float)
    n = psi.shape[0]
    return Signals(psi, np.asarray(height, dtype=float),
                   np.zeros((n, 4)) if spring is None else np.asarray(spring, dtype=float),
                   np.ones(n) if dz is None else np.asarray(dz, dtype=float))


def _one_leg(values, leg=0, fill=-1.0):
    out = np.full((len(values), 4), fill)
    out[:, leg] = values
    return out


class TestGaitTracker:
    def test_mid_swing_dip_is_ignored_and_re_emergence_switches_contact_on(self):
        g = GaitTracker()
        # behind the hip going below ground, crossing psi = 0 below ground, re-emerging ahead
        psi = _one_leg([-0.5, -0.2, 0.1, 0.3, 0.4])
        h = _one_leg([0.05, -0.10, -0.12, -0.01, 0.02])
        prev = _signals(psi[:1], h[:1])
        events = g.scan(prev, _signals(psi[1:], h[1:]))
        assert [(e.kind, e.leg, e.row) for e in events] == [("ON", 0, 3)]

    def test_touchdown_fraction_inside_the_step(self):
        g = GaitTracker()
        g.enable(0)
        h = _one_leg([0.03, 0.01, -0.03], fill=0.5)
        psi = _one_leg([0.3, 0.3, 0.3], fill=-0.5)
        events = g.scan(_signals(psi[:1], h[:1]), _signals(psi[1:], h[1:]))
        (ev,) = events
        assert (ev.kind, ev.leg, ev.row) == ("TD", 0, 1)
        assert ev.fraction == pytest.approx(0.25)

    def test_liftoff_needs_compression_first(self):
        g = GaitTracker()
        g.phase[2] = STANCE
        q = _one_leg([0.0, 0.0, -0.01, -0.02, -0.005, 0.001], leg=2, fill=0.0)
        psi = np.zeros((6, 4))
        h = np.full((6, 4), -1.0)
        (ev,) = g.scan(_signals(psi[:1], h[:1], q[:1]), _signals(psi[1:], h[1:], q[1:]))
        assert (ev.kind, ev.leg, ev.row) == ("LO", 2, 4)
        assert ev.fraction == pytest.approx(0.005 / 0.006)

    def test_apex_only_once_every_leg_stepped(self):
        g = GaitTracker()
        psi, h = np.full((3, 4), -1.0), np.full((3, 4), -1.0)
        dz = [0.1, 0.05, -0.05]
        assert g.scan(_signals(psi[:1], h[:1], dz=dz[:1]), _signals(psi[1:], h[1:], dz=dz[1:])) == []
        g.touchdowns[:] = 1
        g.liftoffs[:] = 1
        (ev,) = g.scan(_signals(psi[:1], h[:1], dz=dz[:1]), _signals(psi[1:], h[1:], dz=dz[1:]))
        assert ev.kind == "APEX" and ev.fraction == pytest.approx(0.5)

    def test_a_foot_lifting_off_ahead_of_the_hip_stays_gated_until_it_leaves(self):
        g = GaitTracker()
        g.phase[0] = STANCE
        g.liftoff(0)
        assert g.phase[0] == GATED and g.blocked[0]
        psi = _one_leg([0.2, 0.2, -0.1, 0.2])
        h = _one_leg([0.01, 0.02, 0.02, 0.02])
        (ev,) = g.scan(_signals(psi[:1], h[:1]), _signals(psi[1:], h[1:]))
        assert (ev.kind, ev.row) == ("ON", 2)
        g.enable(0)
        assert g.phase[0] == ARMED

    def test_crossing_is_clipped(self):
        assert crossing(1.0, -1.0) == 0.5
        assert crossing(0.0, 0.0) == 1.0
        assert 0.0 <= crossing(-1e-12, -1.0) <= 1.0


# -- the engine ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def gallop():
    return pinned_gallop("individual_2_RotL")


@pytest.fixture(scope="module")
def two_strides(gallop):
    model, state0 = gallop.model_for(2), gallop.state0
    return model, state0, MujocoEngine().simulate(model, state0, 2)


class TestTrajectory:
    def test_engine_registry(self):
        assert isinstance(get_engine("mujoco"), MujocoEngine)
        assert get_engine("mujoco", foot_mass=1e-4).settings.foot_mass == 1e-4

    def test_fields(self, two_strides):
        model, state0, tr = two_strides
        assert tr.success, tr.message
        assert tr.engine == "mujoco" and tr.mode == "forward"
        n = tr.t.size
        assert tr.states.shape == (n, 16)
        assert tr.tug_force.shape == (n,) and tr.leg_force.shape == (n, 4) and tr.grf.shape == (n, 4, 2)
        assert tr.stance.shape == (n, 4) and tr.stance.dtype == bool
        assert tr.events.shape == (2, 9) and tr.residuals.shape == (2, len(RESIDUAL_NAMES))
        assert np.all(np.isfinite(tr.events)) and np.all(np.isfinite(tr.residuals))
        assert np.all(np.diff(tr.t) >= 0)
        np.testing.assert_allclose(tr.states[0], state0.vector)
        assert list(np.unique(tr.stride)) == [0, 1]
        assert tr.stride_start[0] == 0.0
        assert tr.stride_start[1] == pytest.approx(tr.events[0, T_STRIDE])
        assert tr.rhs_evaluations > 1000

    def test_x_is_continuous_and_stride_relative_view_restarts(self, two_strides):
        _, _, tr = two_strides
        x = tr.column("x")
        assert np.all(np.diff(x) >= -1e-9)  # running forward
        rel = tr.stride_relative_states()
        k = int(np.flatnonzero(tr.stride == 1)[0])  # the first sample of stride 1: its start apex
        assert tr.t[k] == tr.stride_start[1]
        assert rel[k, STATE_INDEX["x"]] == pytest.approx(0.0, abs=1e-12)

    def test_every_event_is_a_sample_twice_with_the_stance_flag_switching(self, two_strides):
        _, _, tr = two_strides
        for n in range(2):
            for leg in range(4):
                for col, before, after in ((TD[leg], False, True), (LO[leg], True, False)):
                    t_ev = tr.stride_start[n] + tr.events[n, col]
                    k = np.flatnonzero(np.isclose(tr.t, t_ev, rtol=0, atol=1e-12))
                    assert k.size >= 2, (n, leg, col)
                    assert tr.stance[k[0], leg] == before and tr.stance[k[-1], leg] == after

    def test_events_are_physical(self, two_strides):
        model, _, tr = two_strides
        r = tr.residuals
        assert np.abs(r[:, FOOT_RESIDUALS]).max() < 2e-3  # foot on the ground at its touchdown and liftoff
        assert np.abs(r[:, R_APEX_DZ]).max() < 1e-9  # dz = 0 at the stride-end apex
        # legs are loaded only in stance, and the ground pushes up
        assert np.all(tr.leg_force[~tr.stance] == 0.0)
        assert tr.grf[..., 1][tr.stance].min() > -1e-3
        assert np.allclose(tr.grf[~tr.stance], 0.0)
        # ground reaction ~ the leg force along the leg (the foot is nearly massless)
        np.testing.assert_allclose(np.hypot(tr.grf[..., 0], tr.grf[..., 1])[tr.stance], tr.leg_force[tr.stance], atol=0.02)
        # tension from the tendon equals the model's formula on the states
        np.testing.assert_allclose(tr.tug_force, tug_tension(model, tr.states), atol=1e-9)
        assert tr.tug_force.min() >= 0.0

    def test_feet_above_ground_at_touchdown_only_after_reemergence(self, two_strides):
        """Mid-swing dips below the ground do not count as touchdowns (MODEL.md section 5)."""
        model, _, tr = two_strides
        h = foot_heights(model, tr.states)
        for n in range(2):
            for leg in range(4):
                t_td = tr.stride_start[n] + tr.events[n, TD[leg]]
                before = (tr.t < t_td) & (tr.t > t_td - 0.05) & ~tr.stance[:, leg]
                assert np.all(h[before, leg] > -1e-9)

    def test_schedule_is_refused(self, gallop):
        model = gallop.model_for(1)
        with pytest.raises(UnsupportedError, match="mujoco engine does not support the prescribed mode.*forward"):
            MujocoEngine().simulate(model, gallop.state0, 1, Schedule.from_array(np.ones((1, 9))))
        with pytest.raises(UnsupportedError, match="prescribed"):
            MujocoEngine().prepare(model).simulate(None, gallop.state0.vector, 1, np.ones((1, 9)))

    def test_failure_is_reported(self):
        state = State.from_mapping({"z": 0.5, "dx": 0.0}, default=0.0)
        tr = MujocoEngine(max_stride_time=2.0).simulate(Model.default(), state, 1)
        assert not tr.success
        assert "stride 0" in tr.message
        assert tr.events.shape == (1, 9)


class TestSwingStiffnessSwitching:
    def test_next_swing_stiffness_acts_only_after_that_liftoff(self, gallop):
        """k_swing_BL_1 (the swing starting in stride 1) cannot change anything before BL lifts off in stride 1."""
        model = gallop.model_for(2)
        base = MujocoEngine().simulate(model, gallop.state0, 2)
        stiffer = MujocoEngine().simulate(model.with_params(model.params.with_values({"k_swing_BL_1": 60.0})), gallop.state0, 2)
        t_lo = base.stride_start[1] + base.events[1, LO[0]]  # BL's liftoff in stride 1
        early = base.t < t_lo
        np.testing.assert_array_equal(base.states[early], stiffer.states[: early.sum()])
        np.testing.assert_array_equal(base.events[0], stiffer.events[0])

    def test_this_swing_stiffness_changes_the_next_touchdown(self, gallop):
        model = gallop.model_for(2)
        base = MujocoEngine().simulate(model, gallop.state0, 2)
        other = MujocoEngine().simulate(model.with_params(model.params.with_values({"k_swing_BL_0": 25.0})), gallop.state0, 2)
        t_lo = base.events[0, LO[0]]
        early = base.t < t_lo
        np.testing.assert_array_equal(base.states[early], other.states[: early.sum()])
        assert abs(other.events[1, TD[0]] - base.events[1, TD[0]]) > 1e-3  # BL's touchdown in stride 1 moved


def test_runner_reuses_its_compiled_model_only_while_the_geometry_holds(gallop, two_strides):
    """A swing stiffness is set at each run's start: the compiled model is kept, the trajectory
    is that of a fresh simulation; a geometric parameter (the leg length) compiles anew."""
    model, state0, base = two_strides
    runner = MujocoEngine().prepare(model)
    values = model.params.valuesdict()
    first = runner.simulate(values, state0.vector, 2)
    compiled = runner._compiled
    np.testing.assert_array_equal(first.states, base.states)
    stiffer = {**values, "k_swing_BL_0": 25.0}
    again = runner.simulate(stiffer, state0.vector, 2)
    assert runner._compiled is compiled
    fresh = MujocoEngine().simulate(model.with_params(model.params.with_values({"k_swing_BL_0": 25.0})), state0, 2)
    np.testing.assert_array_equal(again.states, fresh.states)
    np.testing.assert_array_equal(again.events, fresh.events)
    longer = {**values, "l": values["l"] * 1.01}
    other = runner.simulate(longer, state0.vector, 1)
    assert runner._compiled is not compiled
    ref = MujocoEngine().simulate(model.with_params(model.params.with_values({"l": values["l"] * 1.01})), state0, 1)
    np.testing.assert_array_equal(other.events, ref.events)
    # back to the first geometry: the same trajectory as at first
    np.testing.assert_array_equal(runner.simulate(values, state0.vector, 2).states, base.states)


# -- against the authors' own Octave run (MODEL.md section 9) ----------------------------------

def _model_from_x_accum(x: np.ndarray) -> tuple[Model, State]:
    """P3 single stride from the authors' X_accum (layout: ../shared/reference/README.md)."""
    from sledmj.model import LEGS as legs
    from sledmj.model import default_parameters

    k = np.abs(x[22:36])
    values = {"k": k[0], "J": k[9], "l": k[10], "l_b": k[12], "k_r": k[13], "H_L": x[38], "M_L": x[39], "mu": x[40],
              "l_t": x[41], "k_t": x[42], "theta_s": x[43]}
    for i, leg in enumerate(legs):
        values[f"k_pre_{leg}"] = k[1 + i]
        values[f"k_swing_{leg}_0"] = k[5 + i]
    params = default_parameters(1)
    for name, v in values.items():
        p = params[name]
        params = params.set(name, min=min(p.min, v), max=max(p.max, v)).set(name, value=v)
    s = x[0:13]
    state = {"x": 0.0, "dx": s[0], "z": s[1], "dz": s[2], "pitch": s[3], "dpitch": s[4], "x_load": x[36], "dx_load": x[37]}
    for i, leg in enumerate(legs):
        state[f"alpha_{leg}"], state[f"dalpha_{leg}"] = s[5 + 2 * i], s[6 + 2 * i]
    return Model(params), State.from_mapping(state)


def test_against_the_authors_octave_run(reference_dir):
    """P3_Individual_2_TR: every event as the authors' run with their swing option; fore legs late without it.

    The authors' swing equation leaves the tugline's pull on the hip out; a real foot feels it.
    With ``swing="authors"`` (the model's default options) the engine gives each foot the
    tugline's acceleration of the torso, so the feet swing as in the authors' equation; with
    ``swing="consistent"`` the fore legs are late (MODEL.md section 9: 1.5-3.7e-3 of a stride).
    """
    from scipy.io import loadmat

    x = np.asarray(loadmat(reference_dir / "anchor-solutions" / "P3_Individual_2_TR.mat", squeeze_me=True)["X_accum"], float)
    model, state0 = _model_from_x_accum(x)
    octave = np.load(reference_dir / "octave-runs" / "P3_Individual_2_TR.npz")
    ref = octave["P"][0, :N_EVENT_COLUMNS]
    np.testing.assert_allclose(octave["Y"][0, [1, 2, 3, 4, 5]], state0.vector[[1, 2, 3, 4, 5]])
    assert model.options.swing == "authors"
    tr = MujocoEngine().simulate(model, state0, 1)
    assert tr.success, tr.message
    err = (tr.events[0] - ref) / ref[T_STRIDE]
    assert np.abs(err).max() < 1e-3
    hind = [c for i in range(4) if IS_HIND[i] for c in (TD[i], LO[i])]  # BL_TD, BL_LO, BR_TD, BR_LO
    fore = [c for i in range(4) if not IS_HIND[i] for c in (TD[i], LO[i])]
    physical = Model(model.params, ModelOptions(swing="consistent", friction=model.options.friction))
    tr = MujocoEngine().simulate(physical, state0, 1)
    err = (tr.events[0] - ref) / ref[T_STRIDE]
    assert np.abs(err[hind]).max() < 1e-3
    assert np.all(err[fore] > 0.0) and err[fore].max() < 5e-3


def test_a_reused_model_whose_last_run_ended_with_a_foot_off_gives_the_fresh_trajectory():
    """A prepared runner reuses its compiled model; a run that ends with the BL foot's contact
    switched off used to leave the next run's 'contact on' at that contype (0): no foot ever
    touched the ground again on that model (the torso fell), so every later run with the same
    geometry failed -- the failed trial after a MuJoCo projection, and garbage difference columns
    of the runtime parameters."""
    from sledmj.validation import pinned_gallop

    g = pinned_gallop("individual_2_RotL")
    model, s0 = g.model_for(2), g.state0
    fresh = MujocoEngine().simulate(model, s0, 2)
    runner = MujocoEngine().prepare(model)
    runner.simulate(None, s0.vector, 2)
    idx = ModelIndex(runner._compiled)
    runner._compiled.geom_contype[idx.g_foot] = 0  # as a run ends with every foot in the air
    again = runner.simulate(None, s0.vector, 2)
    assert again.success, again.message
    np.testing.assert_array_equal(again.events, fresh.events)


def _fields(tr):
    return [tr.t, tr.states, tr.tug_force, tr.leg_force, tr.stance, tr.stride, tr.events, tr.residuals, tr.stride_start]


def test_simulate_reuses_a_compiled_model_and_gives_a_fresh_models_trajectory(gallop):
    """engine.simulate keeps compiled models (engine.take_model): a run after runs of other models
    and parameters on the cached model equals the run on a freshly compiled one, number for number;
    a runtime parameter (a swing stiffness) reuses the model, a geometric one (k) does not."""
    from sledmj.engines.mujoco import engine as E

    model = gallop.model_for(2)
    stiffer = model.with_params(model.params.with_values({"k_swing_BL_0": 25.0}))
    other = model.with_params(model.params.with_values({"k": model.params.value("k") * 1.01}))
    E._MODELS.clear()
    eng = MujocoEngine()
    first = eng.simulate(model, gallop.state0, 2)
    assert len(E._MODELS) == 1
    eng.simulate(stiffer, gallop.state0, 2)
    assert len(E._MODELS) == 1  # the swing stiffness is set at the run's start: the same compiled model
    eng.simulate(other, gallop.state0, 2)
    assert len(E._MODELS) == 2
    again = eng.simulate(model, gallop.state0, 2)
    fresh = eng._simulate(model, gallop.state0, 2, None)  # compiled for this run alone
    for a, b, c in zip(_fields(first), _fields(again), _fields(fresh)):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    assert MujocoEngine(timestep=1e-3).simulate(model, gallop.state0, 1).success
    assert len(E._MODELS) == 3  # other settings: another compiled model
