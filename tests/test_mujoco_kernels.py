"""The MuJoCo run's compiled per-block helpers (sledmj.engines.mujoco.kernels) against the numpy
expressions they replaced, and the engine's cost cuts that must not change a run: the drawing
geoms left out of the engine's model, collision detection off while no foot can touch."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sledmj.engines.mujoco import MujocoEngine, compile_model
from sledmj.engines.mujoco.kernels import (CHECK_FELL, CHECK_LIMIT, CHECK_NONFINITE, CHECK_OK, check_rows, foot_pull,
                                           row_signals, sample_rows)
from sledmj.engines.mujoco.run import _Run
from sledmj.model import Model
from sledmj.validation import pinned_gallop


@pytest.fixture(scope="module")
def run():
    case = pinned_gallop("individual_1_RotR")
    model = case.model_for(1)
    eng = MujocoEngine()
    return _Run(model, eng.compile(model), eng.settings, 1, eng.sample_interval, eng.block_steps, eng.max_stride_time)


def test_row_signals_equal_the_numpy_signals(run):
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(20, run.nstate)) * 0.3
    i = run.idx
    sig = run.signals(rows)
    h, s = np.empty(4), np.empty(4)
    for k, row in enumerate(rows):
        dz = row_signals(row, run.q0 + i.q_z, run.q0 + i.q_pitch, run._q_swing, run._q_spring, run.v0 + i.v_z,
                         run.offsets, run.l, h, s)
        np.testing.assert_allclose(h, sig.height[k], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(s, sig.spring[k])
        assert dz == sig.dz[k]


def test_check_rows_names_each_failure(run):
    i = run.idx
    rows = np.zeros((6, run.nstate))
    rows[:, run.q0 + i.q_z] = 0.9
    args = (run.q0 + i.q_z, run._spring_cols, 0.1, -0.75)
    assert check_rows(rows, 5, *args) == CHECK_OK
    low = rows.copy()
    low[3, run.q0 + i.q_z] = 0.05
    assert check_rows(low, 5, *args) == CHECK_FELL and check_rows(low, 2, *args) == CHECK_OK
    limit = rows.copy()
    limit[4, run.spring_cols[2]] = -0.8
    assert check_rows(limit, 5, *args) == CHECK_LIMIT and check_rows(limit, 3, *args) == CHECK_OK
    bad = rows.copy()
    bad[5, 7] = np.nan
    assert check_rows(bad, 5, *args) == CHECK_NONFINITE and check_rows(bad, 4, *args) == CHECK_OK


def test_sample_rows_are_the_first_past_each_multiple():
    t = np.array([0.0091, 0.0099, 0.0101, 0.0150, 0.0200, 0.0299, 0.0301, 0.0655])
    rows = t[:, None] * np.ones((1, 3))
    out = np.empty(len(t), dtype=np.int64)
    n = sample_rows(rows, len(t), 0.0085, 0.01, out)
    # the numpy expression the engine used before
    bins = np.floor(t / 0.01 + 1e-9)
    prev = np.concatenate([[math.floor(0.0085 / 0.01 + 1e-9)], bins[:-1]])
    np.testing.assert_array_equal(out[:n], np.flatnonzero(bins > prev))
    assert list(out[:n]) == [2, 4, 6, 7]


def test_foot_pull_equals_the_numpy_expression_bit_for_bit():
    r0, r1, r2 = np.array([2.3, 0.15]), np.array([0.4, -0.2]), np.array([-0.3, 0.9])
    dt, n, k_t, l_t, m_f = 1e-3, 57, 10.0, 2.0, 1e-4
    cols = np.array([18, 30], dtype=np.int64)
    ctrl = np.zeros((n, 40))
    foot_pull(*r0, *r1, *r2, dt, n, k_t, l_t, m_f, cols, ctrl)
    tk = dt * np.arange(n)[:, None]
    r = r0 + r1 * tk + 0.5 * r2 * tk * tk
    dist = np.sqrt(np.sum(r * r, axis=1))
    f = m_f * (-k_t * np.maximum(dist - l_t, 0.0) / dist)[:, None] * r
    for c in cols:
        np.testing.assert_array_equal(ctrl[:, c], f[:, 0])
        np.testing.assert_array_equal(ctrl[:, c + 2], f[:, 1])
    assert np.abs(f).max() > 0  # the tugline is taut here


def test_the_engine_model_leaves_out_only_the_drawing_geoms():
    model = Model.default()
    full, bare = compile_model(model), MujocoEngine().compile(model)
    assert {bare.geom(g).name for g in range(bare.ngeom)} == {"ground", "BL_foot", "FL_foot", "BR_foot", "FR_foot"}
    for field in ("body_mass", "body_inertia", "body_ipos", "jnt_stiffness", "dof_damping"):
        np.testing.assert_array_equal(getattr(bare, field), getattr(full, field), err_msg=field)


def test_leaving_out_drawing_geoms_and_idle_collision_changes_no_number(monkeypatch):
    """The same run with the full model and collision detection never switched off, bit for bit."""
    from sledmj.engines.mujoco import engine as E
    from sledmj.engines.mujoco import run as R

    case = pinned_gallop("individual_2_RotL")
    model = case.model_for(1)
    fast = MujocoEngine().simulate(model, case.state0, 1)
    seen = []

    def set_contact(self, leg, on):
        self.m.geom_contype[self.idx.g_foot[leg]] = self.idx.foot_contype if on else 0
        seen.append(self.m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT))

    monkeypatch.setattr(R._Run, "set_contact", set_contact)
    monkeypatch.setattr(E.MujocoEngine, "compile", lambda self, m: compile_model(m, self.settings))
    slow = MujocoEngine().simulate(model, case.state0, 1)
    assert not any(seen)
    assert fast.success and slow.success
    np.testing.assert_array_equal(fast.events, slow.events)
    np.testing.assert_array_equal(fast.states, slow.states)
    np.testing.assert_array_equal(fast.residuals, slow.residuals)


def test_collision_detection_is_off_exactly_while_no_foot_contact_is_on(run):
    flag = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for leg in range(4):
        run.set_contact(leg, False)
    assert run.m.opt.disableflags & flag
    run.set_contact(1, True)
    assert not run.m.opt.disableflags & flag
    run.set_contact(3, True)
    run.set_contact(1, False)
    assert not run.m.opt.disableflags & flag
    run.set_contact(3, False)
    assert run.m.opt.disableflags & flag


# -- the "fast" preset (dt 2e-3, 20 PGS sweeps, liftoff armed past 1e-3 l) ------------------------

def test_the_liftoff_arm_keeps_a_rebounding_foot_in_stance():
    """ind2-rotl at dt 2e-3: FR's foot rebounds in the softer contact two steps after its touchdown
    (peak compression below 6e-4 l); armed at the default 1e-5 l that is a liftoff and the stride
    fails, armed at 1e-3 l (the preset) the stance goes on and the stride is the analytic one's."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import PRESETS
    from sledmj.fit.cases import RESULTS_DIR
    from sledmj.io.solution import load_solution
    from sledmj.validation import compare

    sol = load_solution(RESULTS_DIR / "ind2-rotl.json")
    rebound = MujocoEngine(timestep=2e-3, iterations=20).simulate(sol.model, sol.state0, 1)
    assert not rebound.success and "no apex after the last liftoff" in rebound.message
    fast = MujocoEngine.preset("fast").simulate(sol.model, sol.state0, 1)
    assert fast.success, fast.message
    c = compare(AnalyticEngine().simulate(sol.model, sol.state0, 1), fast, sol.model)
    assert c.event_error_max < 5e-3 and c.force_r2 > 0.99
    assert PRESETS["fast"]["timestep"] == 2e-3


def test_the_liftoff_arm_changes_nothing_at_the_default_step():
    case = pinned_gallop("individual_2_TranR")
    model = case.model_for(1)
    a = MujocoEngine().simulate(model, case.state0, 1)
    b = MujocoEngine(liftoff_arm=1e-3).simulate(model, case.state0, 1)
    np.testing.assert_array_equal(a.events, b.events)
    np.testing.assert_array_equal(a.states, b.states)


def test_an_unknown_preset_is_named():
    from sledmj.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown MuJoCo preset 'quick' \\(have: fast\\)"):
        MujocoEngine.preset("quick")
    assert MujocoEngine.preset("fast", timestep=1.5e-3).settings.timestep == 1.5e-3
