"""Sensitivity scans of Delta k_swing on a known two-stride solution."""

from __future__ import annotations

import numpy as np
import pytest

from sledmj.fit.cost import CostWeights, FitProblem
from sledmj.fit.sensitivity import DEFAULT_PERCENT, sensitivity
from sledmj.fit.scores import Target


def test_scan_of_the_authors_transition(reference_dir):
    from sledmj.io.anchor import read_anchor

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    problem = FitProblem.from_solution(a.solution, Target.from_anchor(a), CostWeights(residual=1e2), kind="transition")
    x = problem.x0()
    sens = sensitivity(problem, x)
    assert len(sens["percent"]) == len(DEFAULT_PERCENT) >= 41
    assert sens["percent"][0] == -5.0 and sens["percent"][-1] == 5.0
    assert sorted(sens["ranking"]) == ["LF", "LH", "RF", "RH"]
    c0 = problem.evaluate(x).cost
    for limb, leg in sens["legs"].items():
        assert len(leg["cost"]) == 41
        assert leg["cost"][20] == pytest.approx(c0)  # the unperturbed point
        np.testing.assert_allclose(leg["cost_change"], np.asarray(leg["cost"]) - c0)
        np.testing.assert_allclose(leg["relative_change"], np.asarray(leg["cost_change"]) / c0)
        assert isinstance(leg["local_minimum"], bool)
    assert sens["legs"]["LH"]["delta"] == pytest.approx(-23.8, abs=0.01)
    ends = [sens["legs"][l]["end_change"] for l in sens["ranking"]]
    assert ends == sorted(ends, reverse=True)
    # the authors' point is not a minimum of this cost: along some leg the cost falls
    assert not all(leg["local_minimum"] for leg in sens["legs"].values())


def test_scan_needs_the_unperturbed_point(reference_dir):
    from sledmj.io.anchor import read_anchor

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    problem = FitProblem.from_solution(a.solution, Target.from_anchor(a), CostWeights(), kind="transition")
    with pytest.raises(ValueError, match="including 0"):
        sensitivity(problem, problem.x0(), percent=[-1.0, 1.0, 2.0])


def test_consistent_scan_re_solves_the_events(reference_dir):
    from sledmj.io.anchor import read_anchor
    from sledmj.fit.sensitivity import consistent_sensitivity

    a = read_anchor(reference_dir / "anchor-solutions" / "P4_TR_RL_Individual_1.mat")
    problem = FitProblem.from_solution(a.solution, Target.from_anchor(a), CostWeights(residual=1e2), kind="transition")
    x = problem.x0()
    pct = [-5.0, 0.0, 5.0]
    held = sensitivity(problem, x, percent=pct)
    cons = consistent_sensitivity(problem, x, percent=pct, limbs=("LH", "RH"))
    assert sorted(cons["legs"]) == ["LH", "RH"] and sorted(cons["ranking"]) == ["LH", "RH"]
    for limb, leg in cons["legs"].items():
        assert all(leg["projected"]), limb
        assert max(leg["residual_norm"]) <= 1e-6  # every point is a consistent sequence again
        assert leg["cost"][1] == cons["template_cost0"]
        np.testing.assert_allclose(leg["cost_change"], np.asarray(leg["cost"]) - cons["template_cost0"])
        assert leg["delta"] == pytest.approx(held["legs"][limb]["delta"])
        # with the events re-solved the template fit changes by a fraction of what the held scan's
        # residual penalty reports
        assert max(abs(v) for v in leg["cost_change"]) < 0.1 * max(abs(v) for v in held["legs"][limb]["cost_change"])
