"""Basin hopping over Delta k_swing (a tiny budget on the committed RotL->TranR result)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import RESULTS_DIR, case_ties, load_case
from sledmj.fit.fitter import Fitter, OptimizerSettings
from sledmj.fit.hop import RELEASES, hop
from sledmj.fit.pipeline import build_target, result_path
from sledmj.fit.problem import FitProblem
from sledmj.io.solution import load_solution

TINY = OptimizerSettings(penalties=(1e6,), restarts=0, max_evaluations=150, max_run_evaluations=150,
                         min_improvement=0.0, project=False, seed=1)


def test_hops_impose_the_grid_and_the_papers_pattern_and_choose_by_cost():
    case = load_case("ind1-rotl-tranr")
    path = result_path(case, RESULTS_DIR)  # the committed result
    if not path.is_file():
        pytest.skip(f"{path} not committed")
    case = replace(case, screen_starts=((20.0, 0.0, 0.0, -20.0),), screen_evaluations=120, screen_paper_evaluations=120)
    target = build_target(case)
    engine = AnalyticEngine(dense=True)
    problem = FitProblem.from_solution(load_solution(path), target, replace(case.weights, residual=1e6), kind="transition",
                                       engine=engine, free_state=case.free_state, ties=case_ties(case))
    fit = Fitter(problem, TINY, progress=False).run(problem.x0(), resume=False)
    out_problem, out_fit, info = hop(problem, fit, target, case, TINY, engine)
    assert [r["source"] for r in info["hops"]] == ["grid", "paper"]
    grid, paper = info["hops"]
    assert grid["pattern"] == {"LH": 20.0, "RH": -20.0}
    assert paper["pattern"] == case.paper["delta_k_swing"] == {"LH": 12.5, "RH": -17.7}
    for row in info["hops"]:  # the pattern, or half of it where the pattern's start does not simulate
        assert row["imposed"] in (row["pattern"], {k: 0.5 * v for k, v in row["pattern"].items()})
    for row in info["hops"]:  # the imposed Delta k are held exactly (ties), the others move freely
        for limb, dk in row["imposed"].items():
            assert row["delta_k_swing"][limb] == pytest.approx(dk, abs=1e-9)
    # at most RELEASES hops released, the best first; the choice is by cost alone
    assert 1 <= len(info["releases"]) <= RELEASES
    assert all(0 <= r["from_hop"] < len(info["hops"]) and "skipped" not in info["hops"][r["from_hop"]]
               for r in info["releases"])
    if info["chosen"] == "free":
        assert out_fit is fit and out_problem is problem
    else:
        assert out_fit.evaluation.cost < fit.evaluation.cost and info["released"]["cost"] == out_fit.evaluation.cost
