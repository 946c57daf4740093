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
    path = result_path(case, RESULTS_DIR)  # the committed results (fits write to fitting/runs by default)
    # every case has a committed result: a missing one is a failure, not a pass
    assert path.is_file(), f"{path} is missing: fit it with python -m sledmj.fit {name} and commit the result"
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


@pytest.mark.parametrize("name", ["ind1-rotl", "ind1-tranr"])
def test_committed_mujoco_result(name):
    path = RESULTS_DIR / f"{name}-mujoco.json"
    assert path.is_file(), f"{path} is missing: fit it with python -m sledmj.fit {name} --engine mujoco and commit it"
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
