"""The shared model objects: named parameters, state, schedule, decision spaces."""

import numpy as np
import pytest

from sledmj.errors import ParameterError
from sledmj.model import (
    LEGS, STATE_NAMES, Model, Parameter, Parameters, Schedule, State, default_parameters, k_pre_name, k_swing_name,
)
from sledmj.model.decision import DecisionMap, pack, unpack
from sledmj.model.legs import ANAT_FROM_MODEL, MODEL_FROM_ANAT


def test_table_one_defaults_and_leg_stiffness():
    m = Model.default()
    p = m.params
    assert p["k"].value == 10 and p["J"].value == 1.1 and p["l_t"].value == 2 and p["theta_s"].value == 0.1
    assert not p["l_b"].vary and p["k"].vary
    m2 = Model.default(k=8.0, k_r=3.0)
    k_h, k_f = m2.leg_stiffness()
    assert k_h == pytest.approx(2 * 8 / (1 + 1 / 3)) and k_f == pytest.approx(2 * 8 / (1 + 3))
    assert (k_h + k_f) / 2 == pytest.approx(8.0) and k_h / k_f == pytest.approx(3.0)  # mean and ratio


def test_vector_roundtrip_respects_vary_and_scale():
    p = default_parameters(2).with_vary(["k", "mu", "k_swing_BR_1"], True)
    p = Parameters(q if q.name in ("k", "mu", "k_swing_BR_1") else Parameter(**{**q.__dict__, "vary": False}) for q in p.values())
    assert p.varying() == ("k", "mu", "k_swing_BR_1")
    x = p.as_vector(scaled=True)
    assert x == pytest.approx([10 / p["k"].scale, 0.1 / p["mu"].scale, 20 / p["k_swing_BR_1"].scale])
    q = p.update_from_vector(x * 1.1, scaled=True)
    assert q["k"].value == pytest.approx(11.0) and q["k_swing_BR_1"].value == pytest.approx(22.0)
    assert p["k"].value == 10.0  # the original is not mutated
    lo, hi = q.bounds()
    assert lo.shape == hi.shape == (3,) and np.all(lo < hi)


def test_parameter_errors_name_the_parameter():
    with pytest.raises(ParameterError, match="'k_t'"):
        Parameter("k_t", 100.0, 0.0, 50.0)
    with pytest.raises(ParameterError, match="unknown parameter 'kt'"):
        default_parameters()["kt"]
    with pytest.raises(ParameterError, match="3 entries but 1 parameters vary"):
        default_parameters().with_vary(default_parameters(), False).with_vary(["k"]).update_from_vector([1, 2, 3])
    with pytest.raises(ParameterError, match="outside its bounds"):
        default_parameters().set("mu", value=-1.0)


def test_stride_wise_swing_stiffness_chaining():
    vals = {k_pre_name(leg): 10 + j for j, leg in enumerate(LEGS)}
    vals.update({k_swing_name(leg, n): 20 + 10 * n + j for n in range(2) for j, leg in enumerate(LEGS)})
    m = Model(default_parameters(2, **vals))
    table = m.swing_stiffness(2)  # strides x [pre, post] x legs
    np.testing.assert_array_equal(table[0, 0], [10, 11, 12, 13])
    np.testing.assert_array_equal(table[0, 1], [20, 21, 22, 23])
    np.testing.assert_array_equal(table[1, 0], table[0, 1])  # stride n+1's k_pre is stride n's k_post
    np.testing.assert_array_equal(table[1, 1], [30, 31, 32, 33])
    from sledmj.model.parameters import swing_stiffness_table

    with pytest.raises(ParameterError, match="fewer than 3 strides"):
        swing_stiffness_table(m.params.valuesdict(), 3)
    np.testing.assert_array_equal(m.swing_stiffness(3)[2], [[30, 31, 32, 33]] * 2)  # a steady gait continued


def test_state_by_name_and_validation():
    s = State.from_mapping({n: float(i) for i, n in enumerate(STATE_NAMES)})
    assert s["dalpha_FR"] == 13.0 and s["x_load"] == 14.0
    assert s.replace(z=9.0)["z"] == 9.0 and s["z"] == 2.0
    with pytest.raises(ValueError, match="16 entries"):
        State(np.zeros(15))
    with pytest.raises(ValueError, match="not finite: pitch"):
        State(np.r_[0, 0, 0, 0, np.nan, np.zeros(11)])
    with pytest.raises(KeyError, match="unknown state entry"):
        s["alpha"]


def test_schedule_timing_vector_permutation():
    # model order BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO
    ev = np.array([0.1, 0.3, 0.5, 0.7, 0.2, 0.4, 0.6, 0.8]) * 2.0
    sch = Schedule(ev, [2.0])
    tv = sch.normalised_timing()[0]  # anatomical LH, LF, RF, RH
    np.testing.assert_allclose(tv, [0.1, 0.3, 0.5, 0.7, 0.6, 0.8, 0.2, 0.4])
    back = Schedule.from_normalised_timing(tv, [2.0])
    np.testing.assert_allclose(back.events, sch.events)
    assert sorted(ANAT_FROM_MODEL) == list(range(8)) and [ANAT_FROM_MODEL[i] for i in MODEL_FROM_ANAT] == list(range(8))
    wrapped = Schedule(np.r_[ev[:7], 2.5], [2.0]).wrapped()
    assert wrapped[0, 7] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="positive"):
        Schedule(ev, [0.0])


def test_decision_space_roundtrip_and_fast_map():
    m = Model.default()
    s = State(np.linspace(0.1, 1.6, 16))
    sch = Schedule(np.linspace(0.1, 1.2, 8), [1.5])
    space = pack(m, s, sch)
    assert "state.alpha_BL" in space.varying() and "state.x" not in space.varying() and "event.0.t_stride" in space.varying()
    x = space.as_vector(scaled=True) * 1.01
    m2, s2, sch2 = unpack(space.update_from_vector(x, scaled=True, clip=True), m, 1)
    values, y0, table = DecisionMap(space, 1).arrays(x)
    np.testing.assert_allclose(y0, s2.vector)
    np.testing.assert_allclose(table, sch2.as_array())
    assert values == m2.params.valuesdict()


def test_engines_share_one_interface():
    from sledmj.engines import Engine, get_engine

    eng = get_engine("analytic")
    assert isinstance(eng, Engine) and eng.name == "analytic"
    with pytest.raises(ValueError, match="unknown engine 'bullet'"):
        get_engine("bullet")
