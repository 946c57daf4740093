"""A transition's default cold-start fit: its first gait's steady orbit and both gaits' fits as starts.

The slow checks fit ``ind1-rotl-tranl`` and ``ind1-tranr-rotl`` from their cold starts with the
cases' defaults (about 50-60 s CPU each) and ask for R2_w above a margin: ``ind1-rotl-tranl``
0.99 (the Table II floor is 0.96; before the second-gait start and the two releases the default
cold fit ended at 0.9792, with them at 0.9944, with the gait-fit starts instead at 0.9945),
``ind1-tranr-rotl`` 0.9935 (0.9888 before the gait-fit starts, 0.9941 with them; committed
0.99380): docs/performance.md, "Cold transition fits". The fast checks test the mechanism: which
single-stride case a gait-fit start comes from, and what that start is.
"""

from __future__ import annotations

import pytest

import shutil

from sledmj.fit.cases import case_parameters, load_case
from sledmj.fit.coldstart import OTHER_START_SETTINGS, cold_start, gait_case, gait_fit_start
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.pipeline import build_target, fit_case
from sledmj.model.parameters import k_pre_name, k_swing_name
from sledmj.model import LEGS


def test_the_cold_start_from_the_second_stride_is_that_strides_steady_gait_twice():
    case = load_case("ind1-rotl-tranl")
    target = build_target(case)
    sol, info = cold_start(case, target, stride=1)
    assert info["stride"] == 1 and info["gait"] == "TranL"  # the second stride's gait, not the first's
    assert sol.n_strides == 2
    rows = sol.schedule.as_array()
    assert (rows[0] == rows[1]).all()
    p = sol.model.params
    for leg in LEGS:  # steady: every swing stiffness the same, so the stride repeats exactly
        assert p[k_swing_name(leg, 0)].value == p[k_pre_name(leg)].value == p[k_swing_name(leg, 1)].value
    with pytest.raises(ValueError, match="stride 2"):
        cold_start(case, target, stride=2)


def test_a_gait_fit_start_comes_from_the_gaits_single_stride_case_beside_the_transition(tmp_path):
    case = load_case("ind1-rotl-tranr")
    assert gait_case(case, "RotL").name == "ind1-rotl" and gait_case(case, "TranR").name == "ind1-tranr"
    assert gait_case(case, "RotR").name == "ind1-rotr"  # any gait with a case there, of the same templates
    shutil.copy(case.path, tmp_path / case.path.name)  # a folder without the single-stride cases
    alone = load_case(tmp_path / case.path.name)
    assert gait_case(alone, "TranR") is None
    assert OTHER_START_SETTINGS["lm_iterations"] > load_case("ind1-rotl-tranr").optimizer.lm_iterations


def test_a_gait_fit_start_is_that_gaits_cold_fit_twice_within_the_transitions_bounds():
    case = load_case("ind1-tranr-rotl")
    sol, info = gait_fit_start(case, gait_case(case, "TranR"), AnalyticEngine(dense=True))
    assert info["gait_case"] == "ind1-tranr" and info["gait_scores"]["residual_norm"] <= 1e-6
    assert info["gait_scores"]["R2_w"] > 0.98  # the gait's fit, not its cold start
    assert sol.n_strides == 2
    rows = sol.schedule.as_array()
    assert (rows[0] == rows[1]).all()
    p, ref = sol.model.params, case_parameters(case)
    for leg in LEGS:  # the gait fit is steady, and its stride is repeated
        assert p[k_swing_name(leg, 0)].value == p[k_pre_name(leg)].value == p[k_swing_name(leg, 1)].value
    for n in ref:
        assert ref[n].min <= p[n].value <= ref[n].max and p[n].vary == ref[n].vary
    # the gait fit is what python -m sledmj.fit fits for the gait's case
    gait = fit_case(load_case("ind1-tranr"), write=False, cross_check=False, progress=False).solution
    assert info["gait_scores"] == pytest.approx(gait.meta["scores"], rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name, floor", [("ind1-rotl-tranl", 0.99), ("ind1-tranr-rotl", 0.9935)])
def test_the_default_cold_transition_fit_reaches_its_floor_with_margin(name, floor):
    case = load_case(name)
    res = fit_case(case, write=False, cross_check=False, progress=False)
    scores = res.solution.meta["scores"]
    assert res.finished
    assert scores["R2_w"] >= floor > case.targets["R2_w"]
    assert scores["residual_norm"] <= case.targets["residual_norm"]
    terms = res.solution.meta["cost_terms"]
    assert terms["admissibility"] == 0.0 and terms["friction"] == 0.0
    starts = res.solution.meta["cold_start"]["other_starts"]["starts"]
    gaits = [f"gait {gait_case(case, g).name}" for g in case.transition.split("->")]
    assert [s["start"] for s in starts] == ["stride 0", *gaits]
    releases = res.solution.meta["cold_start"]["hops"]["releases"]
    free = res.solution.meta["cold_start"]["hops"]["free_cost"]
    assert all(r["cost"] > 2.0 * free for r in releases if "skipped" in r)
