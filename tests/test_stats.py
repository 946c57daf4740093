"""Gait statistics: occupancy, transitions, stance/swing, stride frequency; the stats CLI contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import synthetic

from sledmj.data import load_recording
from sledmj.cli.stats import main, summary_text
from sledmj.data.stats import compute_stats

IND1 = "Individual_1_GX010290_120_Hz.csv"
IND2 = "Individual_2_GX010293_125_Hz.csv"
CONTRACT = {"strides", "gaits", "transitions", "stance_s", "swing_s", "stride_frequency_hz"}


def test_synthetic_statistics_are_exact(tmp_path: Path) -> None:
    syn, path = synthetic.write_standard(tmp_path)
    stats = compute_stats(load_recording(path))
    assert stats.strides == 9
    assert stats.gaits == {"TranL": 1, "TranR": 3, "RotL": 4, "RotR": 1, "other": 0}
    expected = {("RotL", "RotL"): 2, ("RotL", "TranR"): 1, ("TranR", "TranR"): 1, ("TranR", "RotL"): 1,
                ("RotL", "TranL"): 1, ("TranL", "RotR"): 1, ("RotR", "TranR"): 1}
    for a, row in stats.transitions.items():
        for b, n in row.items():
            assert n == expected.get((a, b), 0), (a, b)
    assert stats.transition_percent["RotL"] == pytest.approx({"TranL": 25.0, "TranR": 25.0, "RotL": 50.0, "RotR": 0.0, "other": 0.0})
    assert stats.transition_percent["other"] == {g: 0.0 for g in stats.gaits}

    rate = 120.0
    stance = np.repeat([c.stance for c in syn.cycles], 4) / rate
    swing, freq = [], []
    for limb in synthetic.LIMBS:
        td = syn.touchdowns_abs(limb)
        for k, c in enumerate(syn.cycles):
            swing.append((td[k + 1] - td[k] - c.stance) / rate)
            if limb in ("LH", "RH"):
                freq.append(rate / (td[k + 1] - td[k]))
    assert stats.stance_s.mean == pytest.approx(stance.mean()) and stats.stance_s.sd == pytest.approx(stance.std(ddof=1))
    assert stats.stance_s.cv == pytest.approx(stance.std(ddof=1) / stance.mean())
    assert stats.swing_s.mean == pytest.approx(np.mean(swing)) and stats.swing_s.sd == pytest.approx(np.std(swing, ddof=1))
    assert stats.stride_frequency_hz == pytest.approx(np.mean(freq))
    assert sorted(stats.frequency.frequency_hz) == pytest.approx(sorted(freq))
    changes = [(k, a, b) for k, (a, b) in enumerate(zip(synthetic.SEQUENCE, synthetic.SEQUENCE[1:]), start=1) if a != b]
    starts = [a for a, _ in syn.stride_bounds()]
    times = [t for t, _, _ in stats.frequency.transitions]
    assert times == pytest.approx([np.round(starts[k] * 1000.0 / rate) / 1000.0 for k, _, _ in changes])  # epoch times
    assert [x[1:] for x in stats.frequency.transitions] == [c[1:] for c in changes]
    assert "9 labelled strides" in summary_text(stats)


def test_json_contract_one_and_several(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, path = synthetic.write_standard(tmp_path)
    assert main([str(path), "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert isinstance(one, dict) and CONTRACT <= set(one)
    assert isinstance(one["strides"], int) and one["strides"] == 9
    assert set(one["gaits"]) == {"TranL", "TranR", "RotL", "RotR", "other"}
    assert one["transitions"]["RotL"]["TranL"] == 1 and set(one["stance_s"]) == {"mean", "sd", "cv"}
    assert isinstance(one["stride_frequency_hz"], float)
    assert main([str(path), str(path), "--json"]) == 0
    several = json.loads(capsys.readouterr().out)["recordings"]  # --json prints one object
    assert isinstance(several, list) and len(several) == 2 and several[0] == one


def test_cli_subprocess_clean_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.csv"
    path.write_text("epoch,force,LH,LF,RF\n1,2,0,0,1\n")
    run = subprocess.run([sys.executable, "-m", "sledmj.stats", str(path), "--rate-hz", "100", "--mass-kg", "20", "--l0-m", "0.4"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().splitlines() == [f"error: {path}: missing column 'RH'; the header has epoch, force, LH, LF, RF"]


def test_unwritable_plot_folder_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, path = synthetic.write_standard(tmp_path)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    figs = blocker / "figs"
    assert main([str(path), "--plot", str(figs)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert captured.err.startswith(f"error: {figs}: cannot write (") and str(blocker) in captured.err


def test_no_data_is_one_sentence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("SLEDMJ_DATA", str(tmp_path))
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not found in" in err and "python -m sledmj.data fetch" in err


@pytest.fixture(scope="module")
def published_stats(data_dir: Path):
    return {name: compute_stats(load_recording(data_dir / name)) for name in (IND1, IND2)}


def test_published_statistics(published_stats) -> None:
    s1, s2 = published_stats[IND1], published_stats[IND2]
    assert (s1.strides, s2.strides) == (189, 211)
    t1 = s1.transitions
    assert (t1["RotL"]["RotL"], t1["RotL"]["TranR"], t1["RotL"]["TranL"]) == (95, 18, 6)
    assert (t1["TranR"]["TranR"], t1["TranR"]["RotL"], t1["TranR"]["TranL"]) == (22, 25, 3)
    assert (t1["TranL"]["TranR"], t1["TranL"]["RotR"], t1["RotR"]["TranR"], t1["RotR"]["RotR"]) == (3, 6, 6, 4)
    assert sum(n for row in t1.values() for n in row.values()) == 188
    assert (s2.transitions["TranR"]["TranR"], s2.transitions["TranR"]["RotL"], s2.transitions["RotL"]["TranR"]) == (207, 1, 1)
    # stance + swing = one limb cycle, whose inverse is the stride frequency
    for s in (s1, s2):
        assert 1.0 / (s.stance_s.mean + s.swing_s.mean) == pytest.approx(s.stride_frequency_hz, rel=0.02)
    assert s1.stance_s.mean == pytest.approx(0.0844, abs=5e-4) and s1.swing_s.mean == pytest.approx(0.2836, abs=5e-4)
    assert s2.stance_s.mean == pytest.approx(0.0876, abs=5e-4) and s2.swing_s.mean == pytest.approx(0.2689, abs=5e-4)
    assert s1.stride_frequency_hz == pytest.approx(2.735, abs=2e-3) and s2.stride_frequency_hz == pytest.approx(2.809, abs=2e-3)
    assert len(s1.frequency.transitions) == 67 and len(s2.frequency.transitions) == 2


def test_stats_all_uses_the_data_folder(data_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--all", "--data", str(data_dir), "--json"]) == 0
    both = json.loads(capsys.readouterr().out)["recordings"]
    assert [d["strides"] for d in both] == [189, 211]
    assert main([IND2, "--data", str(data_dir), "--json"]) == 0  # a bare published name is found in --data
    assert json.loads(capsys.readouterr().out)["gaits"]["TranR"] == 209
