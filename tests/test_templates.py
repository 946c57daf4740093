"""Gait and transition templates: exact values on synthetic data, storage, and the authors' templates."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import synthetic

from sledmj import __version__
from sledmj.data import load_recording
from sledmj.errors import SolutionFileError
from sledmj.data.strides import segment, segment_stance
from sledmj.cli.templates import main
from sledmj.data.templates import build_templates, issues_summary, load_templates, save_templates

ROOT = Path(__file__).resolve().parents[1]
IND1 = "Individual_1_GX010290_120_Hz.csv"
IND2 = "Individual_2_GX010293_125_Hz.csv"
# The authors' single-stride files, by the gait their timing vector shows (MODEL.md section 2).
AUTHORS = {
    IND1: {"RotL": "P3_Individual_1_RL", "RotR": "P3_Individual_1_RR", "TranL": "P3_Individual_1_TR", "TranR": "P3_Individual_1_TL"},
    IND2: {"RotL": "P3_Individual_2_RL", "TranR": "P3_Individual_2_TR"},
}


@pytest.fixture()
def synthetic_recording(tmp_path: Path):
    syn, path = synthetic.write_standard(tmp_path)
    return syn, load_recording(path)


def test_gait_templates_exact(synthetic_recording) -> None:
    syn, rec = synthetic_recording
    tpl = build_templates(rec)
    assert list(tpl.gaits) == ["TranL", "TranR", "RotL", "RotR"]
    rotl = tpl.gaits["RotL"]
    members = [k for k, g in enumerate(synthetic.SEQUENCE) if g == "RotL"]
    assert rotl.n == 4 and rotl.strides == tuple(members)
    timing = np.array([syn.timing(k) for k in members])
    np.testing.assert_allclose(rotl.timing_mean, timing.mean(0), atol=1e-15)
    np.testing.assert_allclose(rotl.timing_sd, timing.std(0, ddof=1), atol=1e-15)
    np.testing.assert_allclose(rotl.timing_min, timing.min(0), atol=0)
    bounds = syn.stride_bounds()
    n = np.array([bounds[k][1] - bounds[k][0] + 1 for k in members])
    assert rotl.duration_mean_s == pytest.approx(n.mean() / 120.0)
    assert rotl.duration_mean == pytest.approx(n.mean() / 120.0 / math.sqrt(0.5 / 9.81))
    assert rotl.duration_sd_s == pytest.approx(n.std(ddof=1) / 120.0)
    # force: 40 N per foot on the ground, in m g, interpolated over samples 0..n of each stride
    tension = 40.0 * syn.stance.sum(axis=1) / (30.0 * 9.81)
    grid = np.linspace(0, 1, 101)
    profiles = [np.interp(grid, np.arange(b - a + 2) / (b - a + 1), tension[a : b + 2]) for a, b in (bounds[k] for k in members)]
    np.testing.assert_allclose(rotl.force_mean, np.mean(profiles, axis=0), atol=1e-12)
    assert rotl.force_mean[0] == 0.0 and rotl.force_mean[-1] == 0.0  # mid-flight at both ends
    assert tpl.gaits["TranL"].n == 1 and np.all(tpl.gaits["TranL"].timing_sd == 0)


def test_transition_templates(synthetic_recording) -> None:
    syn, rec = synthetic_recording
    tpl = build_templates(rec, grid_points=51)
    assert {k: v.n for k, v in tpl.transitions.items()} == {
        "TranL->RotR": 1, "TranR->RotL": 1, "RotL->TranL": 1, "RotL->TranR": 1, "RotR->TranR": 1}
    t = tpl.transitions["RotL->TranR"]
    occ = t.occurrences[0]
    assert occ.first_stride == 2
    np.testing.assert_allclose(t.timing_mean, syn.timing(2) + [x + 1 for x in syn.timing(3)], atol=1e-15)
    assert t.force_mean.shape == (2, 51)
    (a2, b2), (a3, b3) = syn.stride_bounds()[2:4]
    tension = 40.0 * syn.stance.sum(axis=1) / (30.0 * 9.81)
    grid = np.linspace(0, 1, 51)
    np.testing.assert_allclose(occ.force[0], np.interp(grid, np.arange(b2 - a2 + 2) / (b2 - a2 + 1), tension[a2 : b2 + 2]))
    np.testing.assert_allclose(occ.force[1], np.interp(grid, np.arange(b3 - a3 + 2) / (b3 - a3 + 1), tension[a3 : b3 + 2]))
    np.testing.assert_allclose(occ.duration_s, [32 / 120.0, 28 / 120.0])
    with_self = build_templates(rec, include_self=True)
    assert with_self.transitions["RotL->RotL"].n == 2 and with_self.transitions["TranR->TranR"].n == 1


def test_save_load_round_trip(synthetic_recording, tmp_path: Path) -> None:
    _, rec = synthetic_recording
    tpl = build_templates(rec)
    path = save_templates(tpl, tmp_path / "out" / "t.json")
    back = load_templates(path)
    assert back.version == __version__ and back.recording == "Synthetic dog" and back.options["grid_points"] == 101
    assert back.git_commit == tpl.git_commit and back.issues == tpl.issues == ()
    for g, a in tpl.gaits.items():
        b = back.gaits[g]
        assert b.n == a.n and b.strides == a.strides
        np.testing.assert_allclose(b.timing_mean, a.timing_mean, rtol=1e-9)
        np.testing.assert_allclose(b.force_mean, a.force_mean, rtol=1e-9, atol=1e-12)
    for name, a in tpl.transitions.items():
        np.testing.assert_allclose(back.transitions[name].timing_mean, a.timing_mean, rtol=1e-9)


def test_load_templates_errors(tmp_path: Path) -> None:
    with pytest.raises(SolutionFileError, match="no such templates file"):
        load_templates(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SolutionFileError, match="bad.json: not a JSON templates file"):
        load_templates(bad)
    bad.write_text(json.dumps({"format": "sledmj-templates/1", "gaits": {}}))
    with pytest.raises(SolutionFileError, match="malformed templates file \\(missing key 'transitions'\\)"):
        load_templates(bad)


def test_cli_json_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, path = synthetic.write_standard(tmp_path)
    out = tmp_path / "tpl.json"
    assert main([str(path), "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert out.is_file() and load_templates(out).gaits["RotL"].n == 4
    for name, g in doc["gaits"].items():
        assert {"n", "timing_mean", "timing_sd", "duration_mean_s", "duration_mean", "force_mean", "force_sd", "grid"} <= set(g)
        assert len(g["timing_mean"]) == 8 and len(g["force_mean"]) == len(g["grid"]) == 101
    for name, t in doc["transitions"].items():
        assert "->" in name and {"n", "timing_mean", "force_mean", "duration_mean"} <= set(t)
        assert len(t["timing_mean"]) == 16 and len(t["force_mean"]) == 2 and len(t["duration_mean"]) == 2
    assert doc["version"] == __version__ and doc["options"]["event_convention"] == "model"
    assert "git_commit" in doc and doc["issues"] == []


def _git_head() -> str | None:
    if shutil.which("git") is None:
        return None
    run = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10)
    return run.stdout.strip() if run.returncode == 0 else None


def test_git_commit_is_recorded(synthetic_recording, monkeypatch: pytest.MonkeyPatch) -> None:
    _, rec = synthetic_recording
    head = _git_head()
    tpl = build_templates(rec)
    assert tpl.git_commit == head and tpl.to_json()["git_commit"] == head
    if head is not None:
        assert len(head) >= 7 and int(head, 16) >= 0
    monkeypatch.setattr("sledmj._version.git_commit", lambda: "")  # not a git checkout, or no git
    tpl = build_templates(rec)
    assert tpl.git_commit is None and tpl.to_json()["git_commit"] is None


def test_cli_reports_and_stores_issues(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cycles = [synthetic.Cycle("RotL"), synthetic.Cycle("RotL"), synthetic.Cycle("RotL", lag=0), synthetic.Cycle("other"),
              synthetic.Cycle("TranR")]
    syn = synthetic.Synthetic(cycles)
    path = syn.write(tmp_path / "odd.csv", sidecar=synthetic.SIDECAR)
    seg = segment(load_recording(path))
    assert list(seg.gaits) == ["RotL", "RotL", "other", "other", "TranR"] and len(seg.issues()) == 3
    out = tmp_path / "tpl.json"
    assert main([str(path), "--json", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["issues"] == seg.issues()
    assert load_templates(out).issues == tuple(seg.issues())
    assert doc["gaits"]["RotL"]["strides"] == [0, 1] and set(doc["gaits"]) == {"RotL", "TranR"}
    err = captured.err.splitlines()
    assert err[0] == ("Synthetic dog: 3 issue(s): 2 stride(s) labelled other left out of the templates "
                      "(1 with a tie, 1 with a non-gallop order)")
    assert err[1:4] == [f"  {line}" for line in seg.issues()] and err[4] == f"wrote {out}"
    assert "tie, LH and RH touch down on the same sample" in err[1] and "is not a gallop" in err[3]


def test_issues_summary_counts_disagreements_and_is_short() -> None:
    from test_strides import disagreement_stance

    seg = segment_stance(disagreement_stance(), rate_hz=120.0)
    text = issues_summary("Odd dog", seg).splitlines()
    assert text[0] == ("Odd dog: 1 issue(s): 1 stride(s) whose phase-lag signs disagree with the touchdown order "
                       "kept in that order's gait")
    assert text[1] == f"  {seg.issues()[0]}" and "say RotR" in text[1]
    many = segment_stance(synthetic.Synthetic([synthetic.Cycle("other") for _ in range(12)]).stance, rate_hz=120.0)
    text = issues_summary("Odd dog", many, max_lines=4).splitlines()
    assert len(text) == 6 and text[-1] == '  ... and 8 more (all under "issues" in the templates JSON)'
    assert issues_summary("Plain dog", segment_stance(synthetic.standard().stance, rate_hz=120.0)) == ""


def test_cli_unwritable_out_is_one_line(tmp_path: Path) -> None:
    _, path = synthetic.write_standard(tmp_path)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    out = blocker / "t.json"
    run = subprocess.run([sys.executable, "-m", "sledmj.templates", str(path), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "Traceback" not in run.stderr and run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: cannot write (")
    assert str(blocker) in lines[0]


@pytest.mark.parametrize("name, key", [(IND1, "individual_1"), (IND2, "individual_2")])
def test_committed_default_templates(name: str, key: str) -> None:
    tpl = load_templates(ROOT / "fitting" / "templates" / f"{key}.json")
    assert tpl.file == name and tpl.options["event_convention"] == "model" and tpl.options["grid_points"] == 101
    counts = {g: t.n for g, t in tpl.gaits.items()}
    assert counts == ({"TranL": 9, "TranR": 50, "RotL": 120, "RotR": 10} if key == "individual_1" else {"TranR": 209, "RotL": 2})


@pytest.mark.parametrize("name, key", [(IND1, "individual_1"), (IND2, "individual_2")])
def test_committed_templates_are_current(data_dir: Path, name: str, key: str) -> None:
    committed = load_templates(ROOT / "fitting" / "templates" / f"{key}.json")
    fresh = build_templates(load_recording(data_dir / name))
    for g, t in fresh.gaits.items():
        np.testing.assert_allclose(committed.gaits[g].timing_mean, t.timing_mean, rtol=1e-9)
        np.testing.assert_allclose(committed.gaits[g].force_mean, t.force_mean, rtol=1e-8, atol=1e-12)
    assert set(committed.transitions) == set(fresh.transitions)


@pytest.mark.parametrize("name", [IND1, IND2])
def test_against_the_authors_templates(data_dir: Path, reference_dir: Path, name: str) -> None:
    """Timing: identical under the authors' touchdown convention; force: same shape, their calibration."""
    from scipy.io import loadmat

    rec = load_recording(data_dir / name)
    model = build_templates(rec)
    authors = build_templates(rec, event_convention="authors")
    seg = segment(rec)
    for gait, stem in AUTHORS[name].items():
        ref = loadmat(reference_dir / "anchor-solutions" / f"{stem}.mat", squeeze_me=True, struct_as_record=False)["gait_data"]
        np.testing.assert_allclose(authors.gaits[gait].timing_mean, ref.ft_exp, atol=1e-12)
        np.testing.assert_allclose(authors.gaits[gait].timing_sd, ref.ft_std, atol=1e-12)
        np.testing.assert_allclose(authors.gaits[gait].timing_min, ref.ft_min, atol=1e-12)
        # MODEL.md's convention: touchdowns exactly one sample earlier, liftoffs identical
        inv_n = np.mean([1.0 / s.n_samples for s in seg.strides if s.gait == gait])
        np.testing.assert_allclose(ref.ft_exp[0::2] - model.gaits[gait].timing_mean[0::2], inv_n, atol=1e-12)
        np.testing.assert_allclose(ref.ft_exp[1::2], model.gaits[gait].timing_mean[1::2], atol=1e-12)
        # their stride length is the rounded mean number of samples
        assert len(ref.t_exp) == round(model.gaits[gait].duration_mean_s * rec.rate_hz)
        # force: their profile spans the stride's samples 0..n-1 on [0, 1]; compare on that mapping
        f = ref.loading_force_mean
        n_mean = model.gaits[gait].duration_mean_s * rec.rate_hz
        mine = np.interp(np.linspace(0, 1, f.size) * (n_mean - 1) / n_mean, model.gaits[gait].grid, model.gaits[gait].force_mean)
        assert np.corrcoef(mine, f)[0, 1] > 0.999
        scale, offset = np.polyfit(mine, f, 1)
        if name == IND1:  # their load-cell calibration is 2 % softer than the file's force column; same zero
            assert scale == pytest.approx(0.982, abs=0.003) and abs(offset) < 0.001
        else:  # same slope; their zero is 1.06 N (0.0046 m g) above our 5th-percentile slack level
            assert scale == pytest.approx(1.0, abs=0.005) and offset == pytest.approx(-0.0046, abs=0.001)


def test_out_equal_to_the_recording_is_refused_and_the_recording_kept(tmp_path, capsys):
    import synthetic

    from sledmj.cli.templates import main as templates_main

    _, path = synthetic.write_standard(tmp_path)
    sidecar = next(p for p in (path.with_suffix(".toml"), path.with_name(path.name + ".toml")) if p.exists())
    before = {p: p.read_bytes() for p in (path, sidecar)}
    for out in (path, tmp_path / "." / path.name, sidecar):
        assert templates_main([str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --out") and "would be overwritten" in err[0]
    assert {p: p.read_bytes() for p in before} == before
