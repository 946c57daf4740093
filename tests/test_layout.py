"""The layout module and the numpy kinematics: the names match the arrays, and the numpy
geometry equals the compiled kernels of the analytic engine."""

from pathlib import Path

import numpy as np
import pytest

from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic.residuals import stride_residuals as analytic_residuals
from sledmj.model import Model, RESIDUAL_NAMES, STATE_NAMES, Schedule
from sledmj.model import kinematics as K
from sledmj.model import layout as L
from sledmj.model.schedule import legs_in_stance_at_start


def _model() -> Model:
    return Model.default(1, l_b=0.43, k_r=1.3, H_L=0.12, l_t=0.9, k_t=40.0)


def _states(n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = rng.normal(0.0, 0.4, (n, L.N_STATE))
    s[:, L.Z] = rng.uniform(0.7, 1.1, n)
    s[:, L.X_LOAD] = s[:, L.X] - rng.uniform(0.5, 1.4, n)  # some lines slack, some taut
    return s


def test_layout_names_and_indices_agree():
    assert L.STATE_NAMES == STATE_NAMES and L.RESIDUAL_NAMES == RESIDUAL_NAMES
    for i, leg in enumerate(("BL", "FL", "BR", "FR")):
        assert STATE_NAMES[L.ALPHA[i]] == f"alpha_{leg}" and STATE_NAMES[L.DALPHA[i]] == f"dalpha_{leg}"
    assert [STATE_NAMES[j] for j in (L.X, L.DX, L.Z, L.DZ, L.PITCH, L.DPITCH, L.X_LOAD, L.DX_LOAD)] == [
        "x", "dx", "z", "dz", "pitch", "dpitch", "x_load", "dx_load"]


@pytest.mark.parametrize("leg", range(4))
def test_kinematics_equals_compiled_kernels(leg):
    model = _model()
    c = dyn.pack_constants(model)
    g = K.Geometry.of(model)
    s = _states()
    ref_h = np.array([dyn.attachment_height(y, c, leg) for y in s])
    ref_f = np.array([dyn.foot_height(y, c, leg) for y in s])
    ref_len = np.array([dyn.stance_length(y, c, leg) for y in s])
    ref_force = np.array([dyn.leg_force(y, c, leg) for y in s])
    np.testing.assert_allclose(K.attachment_height(s, g, leg), ref_h, rtol=0, atol=1e-14)
    np.testing.assert_allclose(K.foot_height(s, g, leg), ref_f, rtol=0, atol=1e-14)
    np.testing.assert_allclose(K.stance_length(s, g, leg), ref_len, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(K.leg_force(s, g, leg), ref_force, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(K.foot_heights(s, g)[:, leg], ref_f, rtol=0, atol=1e-14)
    # one state (1-D) gives one value
    assert np.ndim(K.foot_height(s[0], g, leg)) == 0
    x, z = K.attachment_point(s, g, leg)
    np.testing.assert_allclose(z, ref_h, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.hypot(x - s[:, L.X], z - s[:, L.Z]), abs(g.arm(leg)), rtol=1e-12)


def test_tension_equals_compiled_kernel_exactly():
    model = _model()
    c = dyn.pack_constants(model)
    g = K.Geometry.of(model)
    s = _states()
    ref = np.array([dyn.tug_tension(y, c)[0] for y in s])
    assert (ref == 0).any() and (ref > 0).any()
    np.testing.assert_array_equal(K.tug_tension(s, g), ref)


def test_geometry_from_constants_is_the_models():
    model = _model()
    assert dyn.geometry_from_constants(dyn.pack_constants(model)) == K.Geometry.of(model)


def test_stance_at_start():
    ev = np.array([[0.1, 0.3, 0.5, 0.2, 0.0, 0.9, 0.6, 0.7]])  # FL lifts off (0.2) before it lands (0.5)
    sch = Schedule(ev, [1.0])
    np.testing.assert_array_equal(sch.stance_at_start(), [[False, True, False, False]])
    assert legs_in_stance_at_start(sch) == ["FL"]
    assert legs_in_stance_at_start(None) == []


def _anchors(reference_dir: Path):
    from sledmj.io.anchor import read_anchor

    files = sorted((reference_dir / "anchor-solutions").glob("*.mat"))
    if not files:
        pytest.skip(f"no anchor solutions in {reference_dir / 'anchor-solutions'}")
    return [read_anchor(p).solution for p in files]


def test_stride_residuals_equal_the_analytic_engines_on_the_anchors(reference_dir):
    from sledmj.engines.analytic import AnalyticEngine

    engine = AnalyticEngine(rtol=1e-10, atol=1e-10)
    for sol in _anchors(reference_dir):
        traj = engine.simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
        assert traj.success, traj.message
        g = K.Geometry.of(sol.model)
        c = dyn.pack_constants(sol.model)
        ends = traj.sample(traj.stride_start + traj.events[:, L.T_STRIDE])
        starts = traj.sample(traj.stride_start)
        for k in range(traj.n_strides):
            feet = traj.residuals[k, L.FOOT_RESIDUALS][np.argsort(L.FOOT_EVENT)]
            r = K.stride_residuals(starts[k], ends[k], feet, g)
            np.testing.assert_allclose(r, traj.residuals[k], rtol=0, atol=1e-9)
            np.testing.assert_array_equal(r, analytic_residuals(starts[k], ends[k], feet, c))
