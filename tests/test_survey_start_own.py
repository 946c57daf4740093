"""``--start own`` (docs/survey.md 5.9): stride 0 in its own recorded gait's touchdown order."""

from __future__ import annotations

import numpy as np

from sledmj.data.gaits import gait_of_timing
from sledmj.survey.start import catalog, own_order, start_for
from tests.conftest import IND1_CSV, ROOT

RESULTS = ROOT / "fitting" / "results"


def _same(a, b) -> bool:
    return (a.model.params.valuesdict() == b.model.params.valuesdict()
            and np.array_equal(a.state0.vector, b.state0.vector)
            and np.array_equal(a.schedule.as_array(), b.schedule.as_array())
            and all(a.model.params[n] == b.model.params[n] for n in a.model.params))


def test_a_window_without_a_change_at_stride_0_gets_the_gait_start():
    cat = catalog(IND1_CSV, RESULTS)
    for gaits in [("RotL", "RotL", "TranR"), ("TranR", "TranR", "TranR"), ("RotL", "RotL", "RotL", "RotL")]:
        g, how_g, path_g = start_for(gaits, cat, 1, policy="gait")
        o, how_o, path_o = start_for(gaits, cat, 1, policy="own")
        assert _same(g, o) and (how_g, path_g) == (how_o, path_o)
    # a two-stride window's stride 0 is its tested boundary's first gait: nothing to change
    g, _, _ = start_for(("TranR", "RotL"), cat, 0, policy="gait")
    o, _, _ = start_for(("TranR", "RotL"), cat, 0, policy="own")
    assert _same(g, o)


def test_stride_0_takes_its_own_gaits_touchdown_order_and_nothing_else():
    from sledmj.engines.analytic import AnalyticEngine

    cat = catalog(IND1_CSV, RESULTS)
    gaits = ("TranR", "RotL", "RotL")
    g, _, _ = start_for(gaits, cat, 1, policy="gait")
    o, how, path = start_for(gaits, cat, 1, policy="own")
    assert gait_of_timing(g.schedule.normalised_timing()[0]) == "RotL"
    assert gait_of_timing(o.schedule.normalised_timing()[0]) == "TranR", how
    assert "touchdown order of gait TranR" in how and path == str(cat.gaits["RotL"])
    # the parameters (so the tested Delta k_swing = k_swing_1 - k_swing_0 = 0), the initial state,
    # and the later strides are the gait start's
    assert o.model.params.valuesdict() == g.model.params.valuesdict()
    v = o.model.params.valuesdict()
    assert all(v[f"k_swing_{leg}_1"] == v[f"k_swing_{leg}_0"] for leg in ("BL", "FL", "BR", "FR"))
    assert np.array_equal(o.state0.vector, g.state0.vector)
    a, b = o.schedule.as_array(), g.schedule.as_array()
    assert np.array_equal(a[1:], b[1:])
    # in stride 0 only the hind pair's touchdowns (RotL and TranR differ in the hind pair) moved, exchanged
    from sledmj.model.layout import LO, T_STRIDE, TD

    bl, fl, br, fr = TD
    assert (a[0, bl], a[0, br]) == (b[0, br], b[0, bl]) and (a[0, fl], a[0, fr]) == (b[0, fl], b[0, fr])
    assert np.array_equal(a[0, list(LO) + [T_STRIDE]], b[0, list(LO) + [T_STRIDE]])
    tr = AnalyticEngine(dense=True).simulate(o.model, o.state0, o.n_strides, o.schedule)
    assert tr.success and tr.n_strides == 3


def test_own_order_of_a_fit_with_the_same_order_changes_nothing():
    from sledmj.io.solution import load_solution
    from sledmj.survey.start import extend

    cat = catalog(IND1_CSV, RESULTS)
    sol = extend(load_solution(cat.gaits["RotL"]), 3)
    assert _same(own_order(sol, load_solution(cat.gaits["RotL"])), sol)
    # TranL differs from RotL in the fore pair only
    got = own_order(sol, load_solution(cat.gaits["TranL"]))
    assert gait_of_timing(got.schedule.normalised_timing()[0]) == "TranL"


def test_a_reordered_start_that_does_not_simulate_keeps_the_gait_start():
    # RotL's order in a TranR start breaks its prescribed run (docs/survey.md 5.9): the gait start is kept
    cat = catalog(IND1_CSV, RESULTS)
    g, _, _ = start_for(("RotL", "TranR", "TranR"), cat, 1, policy="gait")
    o, how, _ = start_for(("RotL", "TranR", "TranR"), cat, 1, policy="own")
    assert _same(g, o) and "does not simulate: gait start kept" in how
