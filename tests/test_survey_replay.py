"""sledmj.survey.replay: why a window's forward re-simulation is not the recorded gait sequence."""

import json
from pathlib import Path

import numpy as np
import pytest

from sledmj.model.layout import TIMING_TD
from sledmj.survey.replay import grazing, main, replay, swaps_against
from sledmj.survey.start import solution_from_json

W3 = Path(__file__).resolve().parents[1] / "fitting" / "survey" / "individual_1-w3"


def _timing(td: dict[str, float]) -> np.ndarray:
    t = np.zeros(8)
    for j, limb in enumerate(("LH", "LF", "RF", "RH")):
        t[TIMING_TD[j]] = td[limb]
        t[TIMING_TD[j] + 1] = td[limb] + 0.3
    return t


def test_swaps_against_names_the_pair_out_of_the_recorded_order():
    tranr = {"LH": 0.09, "RH": 0.26, "LF": 0.48, "RF": 0.67}  # TranR: LH, RH, LF, RF
    assert swaps_against("TranR", _timing(tranr)) == ()
    rotl_hind = dict(tranr, LH=0.18, RH=0.13)  # the hind pair the other way round (RotL's order)
    (s,) = swaps_against("TranR", _timing(rotl_hind), stride=2)
    assert (s.stride, s.first, s.second) == (2, "LH", "RH") and s.gap == pytest.approx(-0.05)
    both = dict(rotl_hind, LF=0.70, RF=0.67)
    assert [(s.first, s.second) for s in swaps_against("TranR", _timing(both))] == [("LH", "RH"), ("LF", "RF")]
    assert swaps_against("other", _timing(tranr)) == ()


def _result(name):
    p = W3 / f"individual_1-w3-{name}.json"
    if not p.is_file():
        pytest.skip(f"{p} not in the tree")
    return json.loads(p.read_text())


def test_a_fit_in_another_gait_is_replayed_forward_as_fitted():
    # s004: recorded TranR-RotL-TranR; the fit keeps the start's RotL hind order in stride 0
    r = replay(_result("s004"))
    assert r.verdict == "fit_in_another_gait" and r.stride == 0
    assert r.prescribed == r.forward == ("RotL", "RotL", "TranR")
    assert [(s.first, s.second) for s in r.swaps] == [("LH", "RH")] and r.swaps[0].gap < -0.02
    assert r.event_error < 1e-6 and r.departure is None and r.cause == ""


def test_a_grazing_foot_the_fit_samples_miss_departs_forward():
    # s013: the LF foot passes ahead of its hip 2e-3 above the ground for ~8 ms, dips 7e-3 below
    # it, then swings on to its touchdown; the forward run touches it down early
    res = _result("s013")
    r = replay(res)
    assert r.verdict == "forward_departs" and r.prescribed == tuple(res["gaits"])
    assert r.departure["stride"] == 1 and r.departure["event"] == "LF_TD"
    assert r.departure["forward"] < r.departure["scheduled"] - 0.2
    assert "below the ground" in r.cause
    (g,) = grazing(solution_from_json(res["solution"]))
    assert g["limb"] == "LF" and g["stride"] == 1 and not g["fit_armed"]
    assert g["armed_for"] < 0.0165 and g["height_armed"] > 0 and g["depth"] > 1e-3


def test_reproduced_window():
    r = replay(_result("s001"), with_cause=False)
    assert r.verdict == "reproduced" and r.stride is None and r.swaps == ()


def test_cli_refuses_a_folder_without_results(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
