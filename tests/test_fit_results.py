"""The committed fit results: they re-simulate to their stored scores and meet their targets."""

from __future__ import annotations

import pytest

from sledmj.engines import get_engine
from sledmj.fit.cases import RESULTS_DIR, list_cases, load_case
from sledmj.fit.pipeline import build_target, result_path
from sledmj.fit.scores import score
from sledmj.io.solution import load_solution

CASES = list_cases()


@pytest.mark.parametrize("name", CASES)
def test_committed_result_resimulates_to_its_scores(name):
    case = load_case(name)
    path = result_path(case)
    if not path.is_file():
        pytest.skip(f"{path} not committed")
    sol = load_solution(path)
    assert sol.meta["case"] == name and sol.meta["engine"] == "analytic" and sol.meta["mode"] == "prescribed"
    traj = get_engine("analytic").simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
    assert traj.success
    sc = score(traj, build_target(case))
    stored = sol.meta["scores"]
    for k in ("R2_T", "R2_F", "R2_D"):
        assert sc.as_dict()[k] == pytest.approx(stored[k], abs=1e-6), k
    assert stored["residual_norm"] <= 1e-6
    if case.kind == "gait":  # a true periodic orbit
        assert traj.residual_norm() <= 1e-6
        if sol.meta.get("steady"):  # one swing stiffness per leg: the stride repeats as it is
            two = get_engine("analytic").simulate(sol.model, sol.state0, 2)
            assert two.success and two.residual_norm() <= 1e-5
    else:
        assert set(sol.meta["delta_k_swing"]) == {"LH", "LF", "RF", "RH"}
        assert len(sol.meta["sensitivity"]["percent"]) >= 41
        cons = sol.meta["sensitivity"]["consistent"]  # the scan with the events re-solved
        assert len(cons["percent"]) >= 41 and sorted(cons["ranking"]) == ["LF", "LH", "RF", "RH"]
        assert all(all(leg["projected"]) for leg in cons["legs"].values())
    assert all(sol.meta["targets_met"].values()), sol.meta["targets_met"]
    # the event-driven mode reproduces the fitted sequence (no foot dips before its touchdown, ...)
    fwd = sol.meta["cross_engine"]["analytic"]
    assert fwd["success"] and fwd["max_event_difference"] < 1e-3, fwd
    assert sol.meta["gaits"] == list(build_target(case).gait_sequence)


def test_mujoco_results_if_committed():
    for name in ("ind1-rotl", "ind1-tranr"):
        path = RESULTS_DIR / f"{name}-mujoco.json"
        if not path.is_file():
            continue
        sol = load_solution(path)
        assert sol.schedule is None and sol.meta["mode"] == "forward" and sol.meta["engine"] == "mujoco"
        met = sol.meta["targets_met"]
        assert met["R2_T"] and met["R2_F"] and met["R2_D"]


@pytest.mark.slow
def test_default_case_from_a_cold_start_meets_its_floors(tmp_path):
    from sledmj.fit.pipeline import fit_case

    res = fit_case(load_case("ind1-rotl"), results_dir=tmp_path, progress=False)
    assert all(res.solution.meta["targets_met"].values()), res.row
    # its wall time: python benchmarks/bench_fit.py --fit ind1-rotl
