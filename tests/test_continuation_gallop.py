"""Continuation of a fitted gallop: every point periodic, a fold confirmed by brute force."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from sledmj.continuation.arclength import Settings
from sledmj.continuation.branch import multiplier_tests, run_branch
from sledmj.continuation.gallop import GallopSystem, continuation_parameter
from sledmj.io.solution import load_solution

RESULTS = Path(__file__).resolve().parents[1] / "fitting" / "results"


def _engine():
    from sledmj.engines.analytic import AnalyticEngine

    return AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)


#: A gallop whose k_swing_hind_diff branch folds within 14 points (at lam 0.0828, 0.004 from its
#: start): fitting/results/ind1-rotl.json as committed at a93316a. The fold test checks the
#: continuation against brute force and needs a fold; the refitted ind1-rotl's branch has none
#: (ds 0.1, 60 points: it ends after 28 at a footfall-order change, lam 1.25; docs/continuation.md).
FOLDING = Path(__file__).resolve().parent / "data" / "ind1-rotl-a93316a.json"


@pytest.fixture(scope="module")
def hind_branch(tmp_path_factory):
    out = tmp_path_factory.mktemp("branch")
    sol = load_solution(FOLDING)
    doc = run_branch(sol, "k_swing_hind_diff", (-40.0, 40.0), out, settings=Settings(ds=0.1, max_points=14))
    return sol, doc, out


def test_continuation_parameters_map_onto_the_model():
    sol = load_solution(RESULTS / "ind1-rotl.json")
    v = sol.model.params.valuesdict()
    d = continuation_parameter("k_swing_hind_diff", sol.model)
    assert d.lam0 == pytest.approx(v["k_swing_BL_0"] - v["k_swing_BR_0"])
    moved = d.values(d.lam0 + 2.0)
    assert moved["k_swing_BL_0"] - moved["k_swing_BR_0"] == pytest.approx(d.lam0 + 2.0)
    assert moved["k_swing_BL_0"] + moved["k_swing_BR_0"] == pytest.approx(v["k_swing_BL_0"] + v["k_swing_BR_0"])
    assert moved["k_pre_BL"] - moved["k_swing_BL_0"] == pytest.approx(v["k_pre_BL"] - v["k_swing_BL_0"])
    s = continuation_parameter("k_swing_fore_sum", sol.model)
    assert s.lam0 == pytest.approx(v["k_swing_FL_0"] + v["k_swing_FR_0"])
    assert continuation_parameter("M_L", sol.model).coefficients == {"M_L": 1.0}
    with pytest.raises(ValueError, match="unknown continuation parameter"):
        continuation_parameter("nope", sol.model)


def test_every_point_is_a_periodic_stride_on_re_simulation(hind_branch):
    sol, doc, out = hind_branch
    assert len(doc["points"]) >= 5
    eng = _engine()
    for p in doc["points"]:
        s = load_solution(out / p["solution"])
        tr = eng.simulate(s.model, s.state0, 1, s.schedule)
        from sledmj.model import layout as L

        assert np.linalg.norm(tr.residuals[0, L.SOLVER_RESIDUALS]) <= 1e-8
        assert s.schedule.durations[0] == pytest.approx(sol.schedule.durations[0], abs=1e-12)  # pinned
        # independently, the event-driven run from the point's apex state comes back to it
        fwd = eng.simulate(s.model, s.state0, 1)
        from sledmj.stability.floquet import to_section

        assert np.linalg.norm(to_section(fwd.states[-1]) - to_section(s.state0.vector)) <= 1e-8
        np.testing.assert_allclose(fwd.events[0], s.schedule.as_array()[0], atol=1e-8)


def test_the_fold_is_where_brute_force_finds_the_orbits_end(hind_branch):
    sol, doc, out = hind_branch
    folds = [e for e in doc["events"] if e["kind"] == "fold"]
    assert folds, doc["reason"]
    lam_f = folds[0]["value"]
    S = GallopSystem(sol, continuation_parameter("k_swing_hind_diff", sol.model), _engine())
    k = int(np.argmin([abs(p["value"] - lam_f) for p in doc["points"]]))
    u_near = np.array(doc["points"][k]["u"])

    def best_residual(lam: float) -> float:
        fun = lambda x: np.nan_to_num(S.residual(np.append(x, lam / S.param.scale)), nan=1e3)
        return float(np.linalg.norm(least_squares(fun, u_near[:-1], method="lm", xtol=1e-14, ftol=1e-14,
                                                  max_nfev=2000).fun))

    # on the side of the fold the branch came from, a periodic orbit exists; past it, none nearby
    side = np.sign(lam_f - doc["points"][0]["value"])
    assert best_residual(lam_f - side * 0.002) < 1e-9
    assert best_residual(lam_f + side * 0.01) > 1e-5


def test_a_finished_branch_is_not_recomputed(hind_branch, capsys):
    sol, doc, out = hind_branch
    said = []
    again = run_branch(sol, "k_swing_hind_diff", (-40.0, 40.0), out, settings=Settings(ds=0.1, max_points=14),
                       log=said.append)
    assert again["points"] == json.loads((out / "branch.json").read_text())["points"]
    assert any("already complete" in s for s in said)


def test_an_interrupted_branch_resumes_from_its_last_point(tmp_path):
    sol = load_solution(RESULTS / "ind1-rotl.json")
    st = Settings(ds=0.1, max_points=4)
    # down in M_L: the fit sits at its case's bound 2.0, which its solution file keeps, and the
    # model refuses a value beyond it (up, the branch ends at once: "M_L reached its upper bound 2.0")
    first = run_branch(sol, "M_L", (0.0, 2.0), tmp_path, settings=st, direction=-1.0)
    doc = json.loads((tmp_path / "branch.json").read_text())
    doc["reason"] = ""  # as a run stopped after its last checkpoint
    doc["points"] = doc["points"][:2]
    (tmp_path / "branch.json").write_text(json.dumps(doc))
    said = []
    resumed = run_branch(sol, "M_L", (0.0, 2.0), tmp_path, settings=st, direction=-1.0, log=said.append)
    assert any("resuming from point 1" in s for s in said)
    np.testing.assert_allclose([p["value"] for p in resumed["points"]], [p["value"] for p in first["points"]], atol=1e-9)


def test_multiplier_test_functions_change_sign_at_their_crossings():
    base = np.array([2.0, 0.5, 0.3 + 0.2j, 0.3 - 0.2j, 1.0])
    t0 = multiplier_tests(base, 4)
    t1 = multiplier_tests(np.array([0.9, 0.5, 0.3 + 0.2j, 0.3 - 0.2j, 1.0]), 4)  # 2.0 -> 0.9 crosses +1
    assert t0["multiplier_plus_one"] * t1["multiplier_plus_one"] < 0
    t2 = multiplier_tests(np.array([2.0, -1.5, 0.3 + 0.2j, 0.3 - 0.2j, 1.0]), 4)  # 0.5 -> -1.5 crosses -1
    assert t0["period_doubling"] * t2["period_doubling"] < 0
    t3 = multiplier_tests(np.array([2.0, 0.5, 0.9 + 0.9j, 0.9 - 0.9j, 1.0]), 4)  # the pair leaves the circle
    assert t0["neimark_sacker"] * t3["neimark_sacker"] < 0


def test_command_line_json(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sledmj.continuation", "--solution", str(RESULTS / "ind1-tranr.json"),
                        "--param", "M_L", "--range", "1.5", "2.5", "--max-points", "3", "--direction", "down",
                        "--out", str(tmp_path), "--json"],  # (down: the fit's M_L is at its bound 2.0)
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert len(d["points"]) == 3 and d["reason"] == "max_points"
    for p in d["points"]:
        assert set(p) == {"value", "solution", "residual_norm", "spectral_radius", "stable", "gait"}
        assert (tmp_path / p["solution"]).is_file() and p["gait"] == "TranR"
    assert "events" in d and d["seconds_per_point"] > 0
    bad = subprocess.run([sys.executable, "-m", "sledmj.continuation", "--solution", str(RESULTS / "ind1-tranr.json"),
                          "--param", "M_L", "--range", "0.1", "0.2", "--out", str(tmp_path / "b")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "outside the range" in bad.stderr and "Traceback" not in bad.stderr


def test_a_period_doubling_is_where_finite_differences_see_a_multiplier_pass_minus_one(tmp_path):
    """Individual 2 TranR in the leg stiffness k: the branch (exact multipliers) reports a period
    doubling; the finite-difference return maps of the two points around it, computed independently,
    have no real multiplier below -1 before it and one after it."""
    from sledmj.stability import floquet

    sol = load_solution(RESULTS / "ind2-tranr.json")
    doc = run_branch(sol, "k", (3.0, 60.0), tmp_path, settings=Settings(ds=0.1, max_points=7))
    pds = [e for e in doc["events"] if e["kind"] == "period_doubling"]
    assert pds, [e["kind"] for e in doc["events"]]
    i, j = pds[0]["between"]
    assert doc["points"][i]["value"] < pds[0]["value"] < doc["points"][j]["value"]
    lowest = []
    for k in (i, j):
        s = load_solution(tmp_path / doc["points"][k]["solution"])
        z = floquet(s.model, s.state0, method="fd").multipliers
        lowest.append(z[np.abs(z.imag) < 1e-9].real.min())
    assert lowest[0] > -1.0 > lowest[1], lowest
    refined = min(m[0] for m in pds[0]["multipliers"] if abs(m[1]) < 1e-9)
    assert refined == pytest.approx(-1.0, abs=2e-3)  # located to the test functions' band of 1e-3


def test_a_two_parameter_map_holds_the_outer_branch_and_its_inner_branches(tmp_path):
    from sledmj.continuation.plane import run_map
    from sledmj.reports.swing_map import pair_changes

    sol = load_solution(RESULTS / "ind1-rotl.json")
    doc = run_map(sol, "k_swing_fore_diff", (-40.0, 40.0), "k_swing_hind_diff", (-40.0, 40.0), tmp_path, every=2,
                  settings=Settings(ds=0.1, max_points=3))
    assert doc["gait"] == "RotL" and len(doc["inner_branches"]) >= 2
    v = sol.model.params.valuesdict()
    fore0 = v["k_swing_FL_0"] - v["k_swing_FR_0"]
    hind0 = v["k_swing_BL_0"] - v["k_swing_BR_0"]
    pts = doc["points"]
    # the inner branches through the start keep its fore difference and move the hind one
    through = [p for p in pts if abs(p["k_swing_fore_diff"] - fore0) < 1e-12]
    assert len({round(p["k_swing_hind_diff"], 9) for p in through}) > 1
    assert any(abs(p["k_swing_hind_diff"] - hind0) < 1e-12 for p in through)
    assert all(p["gait"] == "RotL" and p["spectral_radius"] > 1.0 for p in pts)
    assert pair_changes({"LH": 3.0, "RH": -1.0, "LF": 0.5, "RF": 2.0}) == (4.0, -1.5)
