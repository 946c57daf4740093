"""Long windows (the grown start, a window's head), the survey's figures from committed results, and
the benchmark's CPU columns."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from tests.conftest import IND1_CSV, ROOT

W3 = ROOT / "fitting" / "survey" / "individual_1-w3"


@pytest.fixture(scope="module")
def ind1(data_dir):
    from sledmj.data import load_recording

    return load_recording(data_dir / IND1_CSV)


def test_head_is_the_window_of_the_first_strides(ind1):
    from sledmj.survey.windows import windows

    w = windows(ind1, 8, select=(118, 119)).windows[0]
    h = w.head(3)
    w3 = windows(ind1, 3, select=(118, 119)).windows[0]
    assert h.key == w3.key and h.gaits == w3.gaits and np.array_equal(h.timing, w3.timing)
    assert np.array_equal(h.force, w3.force) and np.array_equal(h.durations, w3.durations)
    with pytest.raises(ValueError, match="head of 9"):
        w.head(9)


def test_grow_start_takes_the_longest_shorter_fit(ind1, tmp_path):
    from sledmj.survey.chain import ChainError, grow_start
    from sledmj.survey.windows import windows

    if not (W3 / "individual_1-w3-s118.json").is_file():
        pytest.skip("committed three-stride results absent")
    w = windows(ind1, 8, select=(118, 119)).windows[0]
    with pytest.raises(ChainError, match="no shorter-window result for stride 118"):
        grow_start(w, tmp_path)
    (tmp_path / "individual_1-w2-s118.json").write_text(json.dumps({"key": "individual_1-w2-s118"}))
    with pytest.raises(ChainError, match="is not the result"):
        grow_start(w, tmp_path)
    shutil.copy(W3 / "individual_1-w3-s118.json", tmp_path)
    sol, how, path = grow_start(w, tmp_path)
    assert sol.n_strides == 3 and "individual_1-w3-s118" in how and path.endswith("individual_1-w3-s118.json")
    res = json.loads((W3 / "individual_1-w3-s118.json").read_text())
    want = res["solution"]["parameters"]["k_swing_BL_1"]["value"]
    assert sol.model.params["k_swing_BL_1"].value == pytest.approx(want)


def test_cli_grow_needs_its_folder(tmp_path, data_dir, capsys):
    from sledmj.cli.survey import main

    args = [IND1_CSV, "--data", str(data_dir), "--out", str(tmp_path / "o"), "--window", "8"]
    assert main(args + ["--start", "grow"]) == 2
    assert "--start grow and --grow-from DIR go together" in capsys.readouterr().err
    assert main(args + ["--start", "grow", "--grow-from", str(tmp_path / "missing")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_figures_from_committed_results(tmp_path):
    from sledmj.reports.survey_figures import dk_rows, load_profiles, load_results, param_rows, write
    from sledmj.survey.stats import usable

    if not W3.is_dir():
        pytest.skip("committed three-stride results absent")
    src = tmp_path / "src"
    src.mkdir()
    keys = ["individual_1-w3-s003", "individual_1-w3-s004", "individual_1-w3-s010", "individual_1-w3-s011"]
    for k in keys:
        shutil.copy(W3 / f"{k}.json", src)
    (src / "profiles").mkdir()
    shutil.copy(W3 / "profiles" / "individual_1-w3-s004-hind.json", src / "profiles")
    results = load_results(src)
    assert [r["key"] for r in results] == keys
    prof = load_profiles(src)
    assert list(prof) == [("individual_1-w3-s004", "hind")]
    rows = dk_rows(results, prof)
    good = [r for r in results if usable(r)[0]]
    assert len(rows["LH"]) == len(good) > 0
    for row, r in zip(rows["hind"], good):
        est = r["delta_k_swing_estimate"]
        assert row["value"] == pytest.approx(est["LH"] - est["RH"])
        assert row["type"] == r["transition"] and row["x"] == r["boundary_stride"]
    for row in rows["hind"]:
        assert row["profile"] == prof.get((row["key"], "hind"))
    assert any(row["profile"] is not None for row in rows["hind"]) == usable(results[1])[0]
    assert all(row["gait"] == r["gaits"][r["boundary"]] for row, r in zip(param_rows(results, "k"), good))
    paths = write(results, tmp_path / "out", profiles=prof, title="test")
    assert [p.name for p in paths] == ["delta_k_by_type.png", "parameters_along.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20000


def test_figure_command_refuses_bad_folders(tmp_path, capsys):
    from sledmj.reports.survey_figures import main

    assert main([str(tmp_path / "nope"), str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main([str(tmp_path), str(tmp_path / "o")]) == 2
    assert "no survey window results" in capsys.readouterr().err


def test_control_sample_draws_usable_same_gait_windows():
    from sledmj.survey.stats import usable
    from sledmj.survey.survey import control_sample

    def res(i, transition, r2w=0.95):
        a, b = transition.split("->")
        return {"key": f"w-s{i:03d}", "transition": transition, "change": a != b, "R2_w": r2w, "residual_norm": 1e-8}

    results = ([res(i, "RotL->RotL") for i in range(10)] + [res(10 + i, "TranR->TranR") for i in range(5)]
               + [res(20, "RotR->RotR"), res(21, "RotL->TranR"), res(22, "RotL->RotL", r2w=0.5)])
    a = control_sample(results, 6, seed=3)
    assert len(a) == 6 and a == control_sample(results, 6, seed=3)
    assert all(usable(r)[0] and not r["change"] and r["transition"] in ("RotL->RotL", "TranR->TranR") for r in a)
    assert len(control_sample(results, 100)) == 15 and control_sample(results, 0) == []


def test_extension_candidates_and_their_application(ind1):
    from sledmj.model import LEGS
    from sledmj.model.parameters import k_swing_name
    from sledmj.survey.chain import apply_candidate, extension_candidates, grow_start
    from sledmj.survey.start import catalog, extend
    from sledmj.survey.windows import windows

    if not (W3 / "individual_1-w3-s118.json").is_file():
        pytest.skip("committed three-stride results absent")
    w = windows(ind1, 5, select=(118, 119)).windows[0]
    cat = catalog(IND1_CSV, ROOT / "fitting" / "results")
    sol, _, _ = grow_start(w, W3)
    ext = extension_candidates(w, W3, cat, have=sol.n_strides)
    assert sorted(ext) == ["3", "4"]
    hows = [c["how"] for c in ext["3"]]
    assert hows[0] == "stride 1 of individual_1-w3-s120" and hows[1] == "stride 2 of individual_1-w3-s119"
    assert hows[-1].startswith(f"steady {w.gaits[3]} fit")
    base = extend(sol, 4)
    c = ext["3"][0]
    got = apply_candidate(base, 3, c)
    assert np.allclose(got.schedule.as_array()[3], c["row"]) and np.allclose(got.schedule.as_array()[:3],
                                                                            base.schedule.as_array()[:3])
    for leg in LEGS:
        assert got.model.params[k_swing_name(leg, 3)].value == pytest.approx(c["k_swing"][leg])
        assert got.model.params[k_swing_name(leg, 2)].value == base.model.params[k_swing_name(leg, 2)].value


def test_a_window_grown_only_part_way_is_not_usable():
    from sledmj.survey.stats import usable

    w = {"R2_w": 0.97, "residual_norm": 1e-9, "strides": list(range(8)), "strides_fitted": 4}
    ok, why = usable(w)
    assert not ok and "grown to 4 of its 8 strides" in why
    assert usable(dict(w, strides_fitted=8))[0] and usable({"R2_w": 0.97, "residual_norm": 1e-9})[0]


def test_long_windows_against_the_three_stride_windows(tmp_path):
    from sledmj.reports.survey_figures import agreement_rows, write_agreement

    w8 = ROOT / "fitting" / "survey" / "individual_1-w8" / "individual_1-w8-s020.json"
    if not w8.is_file() or not W3.is_dir():
        pytest.skip("committed long-window results absent")
    r = json.loads(w8.read_text())
    rows = agreement_rows([r], W3)
    assert rows and all(r["first_stride"] + 1 <= x["stride"] <= r["first_stride"] + 6 for x in rows)
    for x in rows:
        short = json.loads((W3 / f"individual_1-w3-s{x['stride'] - 1:03d}.json").read_text())
        assert x["type"] == short["transition"] and x["type"].split("->")[0] != x["type"].split("->")[1]
        assert x["short"] == pytest.approx(short["uncertainty"]["boundaries"][1]["pairs"][x["pair"]]["value"])
        assert x["long"] == pytest.approx(r["uncertainty"]["boundaries"][x["boundary"]]["pairs"][x["pair"]]["value"])
    (p,) = write_agreement([r], W3, tmp_path)
    assert p.name == "agreement.png" and p.read_bytes()[:4] == b"\x89PNG"
