"""Cross-validation of the MuJoCo engine against the analytic engine (issue targets, fast settings)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sledmj import config
from sledmj.cli.validate import main as validate_main
from sledmj.fit.scores import r2
from sledmj.validation import EVENT_TARGET, FORCE_R2_TARGET, pinned_gallop, run_case
from sledmj.validation import admissibility
from sledmj.validation import cases as validation_cases
from sledmj.validation import report as validate  # the module whose convergence/solved_gallops the tests replace

GALLOPS = ["individual_2_RotL", "individual_1_RotR", "individual_2_TranR"]


@pytest.mark.parametrize("name", GALLOPS)
@pytest.mark.parametrize("strides", [1, 2])
def test_gallop_meets_the_targets(name, strides):
    """Touchdowns and liftoffs within 0.5 % of the stride, tugline R2 >= 0.99, also in the second stride."""
    c = run_case(pinned_gallop(name).with_strides(strides))
    assert c.success, c.message
    assert c.strides == strides
    assert c.event_error_max <= EVENT_TARGET
    assert c.force_r2 >= FORCE_R2_TARGET
    assert c.duration_error_max <= EVENT_TARGET
    assert c.state_rms < 0.05


def test_first_stride_is_much_tighter_than_the_target():
    c = run_case(pinned_gallop("individual_1_RotR"))
    assert c.event_error_max < 1.5e-3 and c.force_r2 > 0.9995


def test_converges_with_foot_mass():
    """Heavier feet move the events (linearly in the foot mass); light ones agree with the analytic model."""
    rows = validate.convergence(pinned_gallop("individual_1_RotR"), foot_masses=(1e-2, 1e-3, 1e-4), timesteps=(5e-4,))
    err = [r["event_error_max"] for r in sorted(rows, key=lambda r: -r["foot_mass"])]
    r2 = [r["force_r2"] for r in sorted(rows, key=lambda r: -r["foot_mass"])]
    assert err[0] > 3 * err[1] > 3 * 0.5 * err[2]
    assert err[0] > EVENT_TARGET  # 1e-2 is too heavy, as MODEL.md says
    assert r2[2] > r2[0]


def test_authors_swing_option_gap_is_reported():
    gap = validate.swing_option_gap(pinned_gallop("individual_1_RotR").with_strides(2))
    assert gap["event_gap_max"] > 1e-3  # the authors' omission of the tugline moves events
    assert 0.9 < gap["force_r2"] <= 1.0


def test_r2():
    ref = np.sin(np.linspace(0, 3, 50))
    assert r2(ref, ref) == 1.0
    assert r2(ref + 0.1, ref) < 1.0


def test_json_contract(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(validate, "convergence", lambda case, **kw: [
        {"foot_mass": 1e-3, "timestep": 5e-4, "event_error_max": 1e-3, "force_r2": 0.999}])
    (tmp_path / "results").mkdir()  # no results: the committed ones are tests/test_mujoco_results.py's
    code = validate_main(["--json", "--pinned", "--no-reference", "--results", str(tmp_path / "results"),
                          "--plot", str(tmp_path / "c.png")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(out) >= {"cases", "convergence"}
    # the pinned gallops, one and two strides, then every result of --results (sledmj.validation.results)
    assert out["summary"]["results"] == 0
    assert len(out["cases"]) == 2 * len(validate.PINNED_GALLOPS) + out["summary"]["results"]
    assert out["summary"]["gallop_cases"] == 2 * len(validate.PINNED_GALLOPS) and out["summary"]["failing"] == []
    for c in out["cases"]:
        assert isinstance(c["name"], str) and c["strides"] in (1, 2, 3)
        for key in ("event_error_max", "force_r2", "state_rms"):
            assert isinstance(c[key], float)
    for r in out["convergence"]:
        assert set(r) >= {"foot_mass", "timestep", "event_error_max", "force_r2"}
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_transition_anchors(reference_dir):
    """The authors' two-stride transitions, forward from their start state (when the files are present)."""
    cases = validate.transition_cases(reference_dir)
    assert len(cases) == 5
    c = run_case(next(c for c in cases if c.name == "P4_TR_TL_Individual_1"))
    assert c.success and c.strides == 2
    assert c.event_error_max <= EVENT_TARGET and c.force_r2 >= FORCE_R2_TARGET


def test_an_unsolved_template_is_a_failing_case(tmp_path, monkeypatch):
    """A template without an admissible gallop is reported (one and two strides), never skipped."""
    monkeypatch.setattr(validate, "solved_gallops", lambda *a, **k: [
        pinned_gallop("individual_1_RotR"), validate.Unsolved("individual_9_TranL", "from the built guess: nothing")])
    (tmp_path / "t.json").write_text("{}")  # a templates directory that is not empty
    report = validate.validate(templates_dir=tmp_path, reference_dir=tmp_path, with_convergence=False,
                               with_results=False)
    names = [c.name for c in report.cases]
    assert names == ["individual_1_RotR x1", "individual_9_TranL x1", "individual_1_RotR x2", "individual_9_TranL x2"]
    bad = [c for c in report.cases if not c.meets_targets()]
    assert [c.name for c in bad] == ["individual_9_TranL x1", "individual_9_TranL x2"]
    assert all(not c.success and "no admissible periodic gallop" in c.message for c in bad)
    assert not report.ok()
    assert report.summary()["failing"] == ["individual_9_TranL x1", "individual_9_TranL x2"]
    json.dumps(report.to_json(), allow_nan=False)


def test_unknown_convergence_case_is_an_error(capsys, tmp_path):
    assert validate_main(["--pinned", "--no-reference", "--convergence-case", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no gallop 'nope'") and "individual_1_RotR" in err


def test_slipping_feet_make_an_orbit_inadmissible():
    """individual_2_TranR's stance legs lean to |tan psi| = 1.96: held by the MuJoCo feet's friction 2, not by 1.5."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.model import Schedule
    from sledmj.io.solution import Solution

    case = pinned_gallop("individual_2_TranR")
    need = admissibility.foot_friction_needed(case.model, case.state0)
    assert 1.9 < need < 2.0
    fwd = AnalyticEngine().simulate(case.model, case.state0, 1)
    sol = Solution(case.model, case.state0, 1, Schedule.from_array(fwd.events))
    assert admissibility.inadmissible(sol) == ""
    assert "foot friction coefficient of 1.96" in admissibility.inadmissible(sol, friction=1.5)
    moved = Solution(case.model, case.state0, 1, Schedule.from_array(fwd.events + np.r_[np.zeros(6), 0.05, 0, 0]))
    assert admissibility.inadmissible(moved) == "the forward run takes other events"


def test_starts_are_matched_by_gallop_not_file_name(reference_dir):
    """The authors' Individual-1 'TR' file holds a TranL stride (MODEL.md section 2)."""
    starts = validation_cases._anchor_starts(reference_dir, "individual_1", "TranL")
    assert [who for who, _ in starts] == ["the authors' P3_Individual_1_TR"]
    assert [who for who, _ in validation_cases._anchor_starts(reference_dir, "individual_2", "TranR")] == [
        "the authors' P3_Individual_2_TR"]
    fits = validation_cases._fit_starts(config.results_dir(), config.templates_dir() / "individual_2.json", "TranR")
    assert [who for who, _ in fits] == ["the fit fitting/results/ind2-tranr.json"]


def _single_stride_templates() -> list[str]:
    from sledmj.data.templates import load_templates

    return [f"{p.stem}_{g}" for p in sorted(config.templates_dir().glob("*.json")) for g in load_templates(p).gaits]


@pytest.mark.slow
def test_full_validation_meets_every_target():
    """Every single-stride template's gallop, over one and two strides, and the transitions: all on target."""
    report = validate.validate(with_convergence=False)
    templates = _single_stride_templates()
    assert len(templates) == 6
    gallops = [c for c in report.cases if c.name.endswith((" x1", " x2"))]
    assert sorted(c.name for c in gallops) == sorted(f"{t} x{n}" for t in templates for n in (1, 2))
    for c in gallops:
        assert c.success, (c.name, c.message)
        assert c.strides == int(c.name[-1])  # both strides compared
        assert c.event_error_max <= EVENT_TARGET, c  # every event, the second stride's included
        assert c.force_r2 >= FORCE_R2_TARGET, c
    bad = [c for c in report.cases if not c.meets_targets()]
    assert not bad, bad
    assert report.ok()
    assert report.settings["unsolved_templates"] == []


def test_missing_folders_are_errors_never_fewer_cases(tmp_path, monkeypatch, capsys):
    """Without its templates or reference folder validate fails naming it (before any work);
    --no-reference asks for the cases that need none."""
    monkeypatch.setattr(validate, "validate", lambda **kw: pytest.fail("ran with a missing folder"))
    monkeypatch.delenv("SLEDMJ_REFERENCE", raising=False)
    monkeypatch.delenv("SLEDMJ_TEMPLATES", raising=False)
    empty = tmp_path / "empty"
    empty.mkdir()
    runs = {
        ("--reference", str(tmp_path / "nope")): "nope: no such reference folder (given by --reference)",
        ("--reference", str(empty)): "no anchor-solutions/ in it",
        ("--templates", str(tmp_path / "nope")): "nope: no such templates folder (given by --templates)",
        ("--templates", str(empty)): "no template files (*.json) in it",
        ("--reference", str(tmp_path), "--no-reference"): "not allowed with argument",
    }
    for argv, says in runs.items():
        assert validate_main(list(argv)) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and says in err[0], (argv, err)
    monkeypatch.setattr(config, "_default", lambda kind: tmp_path / "no-shared" / kind)  # a checkout without ../shared
    assert validate_main(["--templates", str(config.checkout_root() / "fitting" / "templates")]) == 2
    err = capsys.readouterr().err
    assert "no-shared/reference: no such folder" in err and "--no-reference" in err


def test_no_reference_leaves_out_only_the_reference_cases(monkeypatch):
    seen = {}

    def fake_solved(templates_dir, **kw):
        seen.update(kw)
        return [pinned_gallop("individual_1_RotR")]

    class Stop(Exception):
        pass

    def stop(case, **kw):
        raise Stop(case.name)

    monkeypatch.setattr(validate, "solved_gallops", fake_solved)
    monkeypatch.setattr(validate, "transition_cases", lambda *a: pytest.fail("transitions without reference files"))
    monkeypatch.setattr(validate, "run_case", stop)  # the case list is built: stop before the MuJoCo runs
    with pytest.raises(Stop, match="individual_1_RotR x1"):
        validate.validate(templates_dir=config.templates_dir(), with_reference=False, with_convergence=False)
    assert seen["with_reference"] is False


def test_plot_or_table_may_not_overwrite_an_input(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(validate, "validate", lambda **kw: pytest.fail("ran"))
    tpl = tmp_path / "templates"
    tpl.mkdir()
    (tpl / "individual_1.json").write_text("{}")
    before = (tpl / "individual_1.json").read_bytes()
    for flag in ("--plot", "--table"):
        assert validate_main(["--templates", str(tpl), "--no-reference", flag, str(tpl / "individual_1.json")]) == 2
        assert "would be overwritten" in capsys.readouterr().err
    assert (tpl / "individual_1.json").read_bytes() == before


def test_a_preset_reaches_the_engine_and_an_unknown_one_is_an_error(monkeypatch, capsys):
    import sledmj.validation as validation
    from sledmj.engines.mujoco import PRESETS

    seen = {}

    class Stop(Exception):
        pass

    def fake_validate(**kw):
        seen.update(kw["mujoco_settings"])
        raise Stop

    monkeypatch.setattr(validation, "validate", fake_validate)
    with pytest.raises(Stop):
        validate_main(["--pinned", "--no-reference", "--no-convergence", "--preset", "fast", "--timestep", "1.5e-3"])
    assert seen == {**PRESETS["fast"], "timestep": 1.5e-3}  # the preset's values, the explicit flag wins
    assert validate_main(["--pinned", "--no-reference", "--preset", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --preset: unknown MuJoCo preset 'nope'") and "fast" in err
