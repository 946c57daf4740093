"""The decision vector: names, scaling, bounds and the way back to a solution."""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.fit.cost import FitProblem
from sledmj.model.parameters import delta_k_swing, delta_k_swing_next
from sledmj.model import LEGS, default_parameters
from sledmj.model.decision import DEFAULT_FREE_STATE

from fit_problems import _start, quick_problem


def test_vector_holds_the_varying_entries_scaled():
    problem = quick_problem(free_events=True)
    names = problem.names
    assert names[:6] == ("k", "M_L", "k_t", "l_t", "mu", "H_L")
    assert "state.x_load" in names and "event.0.t_stride" in names and "state.x" not in names
    x0 = problem.x0()
    values = problem.decision_values(x0)
    for name in names:
        assert values[name] == pytest.approx(problem.space[name].value)
        assert x0[names.index(name)] == pytest.approx(problem.space[name].value / problem.space[name].scale)
    lo, hi = problem.space.bounds(scaled=True)
    np.testing.assert_allclose(problem.lower, lo)
    np.testing.assert_allclose(problem.upper, hi)


def test_round_trip_to_a_solution():
    problem = quick_problem(free_events=True)
    x = problem.x0().copy()
    j = problem.names.index("k_t")
    x[j] = 7.5 / problem.scale[j]
    e = problem.names.index("event.0.FL_TD")
    x[e] += 0.2
    sol = problem.to_solution(x, name="rt")
    assert sol.model.params["k_t"].value == pytest.approx(7.5)
    assert sol.schedule.events[0, 2] == pytest.approx(problem.space["event.0.FL_TD"].value + 0.2 * problem.scale[e])
    again = FitProblem.from_solution(sol, problem.target, problem.weights, kind="gait")
    assert again.names == problem.names
    np.testing.assert_allclose(again.x0(), x, rtol=0, atol=1e-12)
    # out-of-bounds entries are clipped, never passed to the engine
    x[j] = 1e6
    assert problem.to_solution(x).model.params["k_t"].value == problem.space["k_t"].max


def test_forward_mode_has_no_event_times():
    _, target, sol = _start()
    problem = FitProblem.from_solution(sol, target, quick_problem().weights, kind="gait", mode="forward")
    assert not any(n.startswith("event.") for n in problem.names)
    assert {n[6:] for n in problem.names if n.startswith("state.")} == set(DEFAULT_FREE_STATE)
    from sledmj.engines.mujoco import MujocoEngine
    from sledmj.errors import UnsupportedError

    with pytest.raises(UnsupportedError, match="mujoco engine does not support the prescribed mode"):
        FitProblem(problem.space, problem.model, target, problem.weights, kind="gait", mode="prescribed",
                   engine=MujocoEngine())
    with pytest.raises(TypeError, match="not an engine"):
        FitProblem(problem.space, problem.model, target, problem.weights, kind="gait", mode="forward",
                   engine=object())


def test_delta_k_swing_keys_and_definitions():
    values = default_parameters(2).valuesdict()
    for j, leg in enumerate(LEGS):  # BL, FL, BR, FR = LH, LF, RH, RF
        values[f"k_pre_{leg}"] = 10.0
        values[f"k_swing_{leg}_0"] = 10.0 + (j + 1)
        values[f"k_swing_{leg}_1"] = 10.0 + 10 * (j + 1)
    assert delta_k_swing(values) == {"LH": 1.0, "LF": 2.0, "RF": 4.0, "RH": 3.0}  # the paper's
    assert delta_k_swing_next(values) == {"LH": 9.0, "LF": 18.0, "RF": 36.0, "RH": 27.0}
    assert list(delta_k_swing(values)) == ["LH", "LF", "RF", "RH"]


def test_steady_ties_make_k_pre_follow_k_post():
    from sledmj.fit.cases import case_ties, load_case
    from dataclasses import replace as dc_replace

    case = dc_replace(load_case("ind1-rotl"), steady=True)
    ties = case_ties(case)
    assert ties == {f"k_pre_{leg}": f"k_swing_{leg}_0" for leg in LEGS}
    _, target, sol = _start()
    p = sol.model.params.with_vary(list(sol.model.params), False).with_vary(["k_swing_BL_0", "k_t"], True)
    start = type(sol)(sol.model.with_params(p), sol.state0, 1, sol.schedule)
    problem = FitProblem.from_solution(start, target, quick_problem().weights, kind="gait", ties=ties)
    assert "k_pre_BL" not in problem.names
    x = problem.x0().copy()
    j = problem.names.index("k_swing_BL_0")
    x[j] = 31.0 / problem.scale[j]
    out = problem.to_solution(x).model.params
    assert out["k_pre_BL"].value == pytest.approx(31.0) == out["k_swing_BL_0"].value
    assert problem.decision_values(x)["k_pre_BL"] == pytest.approx(31.0)
    assert problem.simulate(x).success
    with pytest.raises(ValueError, match="cannot vary"):
        FitProblem(problem.space.set("k_pre_BL", vary=True), problem.model, target, problem.weights, kind="gait",
                   ties=ties)
