"""A transition's default cold-start fit: both strides' gaits as starts, the Delta k hops released.

The slow check fits ``ind1-rotl-tranl`` from its cold start with the case's defaults (about 35 s
CPU) and asks for R2_w >= 0.99: the Table II floor is 0.96; before the second-gait start and the
two releases the default cold fit ended at 0.9792 (its first gait's start, its hops not
released), and with them at 0.9943 (docs/performance.md, "Fits"), so the margin sits between
the two.
"""

from __future__ import annotations

import pytest

from sledmj.fit.cases import load_case
from sledmj.fit.coldstart import cold_start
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


@pytest.mark.slow
def test_the_default_cold_transition_fit_reaches_its_floor_with_margin():
    case = load_case("ind1-rotl-tranl")
    res = fit_case(case, write=False, cross_check=False, progress=False)
    scores = res.solution.meta["scores"]
    assert res.finished
    assert scores["R2_w"] >= 0.99 > case.targets["R2_w"]
    assert scores["residual_norm"] <= case.targets["residual_norm"]
    terms = res.solution.meta["cost_terms"]
    assert terms["admissibility"] == 0.0 and terms["friction"] == 0.0
    starts = res.solution.meta["cold_start"]["other_starts"]["starts"]
    assert [s["stride"] for s in starts] == [0, 1]
