"""Cross-validation of the MuJoCo engine against the analytic engine (issue targets, fast settings)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sledmj import validate
from sledmj.validate import EVENT_TARGET, FORCE_R2_TARGET, pinned_gallop, run_case

GALLOPS = ["individual_2_RotL", "individual_1_RotR"]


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
    assert validate.r2(ref, ref) == 1.0
    assert validate.r2(ref + 0.1, ref) < 1.0


def test_json_contract(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(validate, "convergence", lambda case, **kw: [
        {"foot_mass": 1e-3, "timestep": 5e-4, "event_error_max": 1e-3, "force_r2": 0.999}])
    code = validate.main(["--json", "--pinned", "--reference", str(tmp_path), "--plot", str(tmp_path / "c.png")])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(out) >= {"cases", "convergence"}
    assert len(out["cases"]) == 2 * len(validate.PINNED_GALLOPS)
    for c in out["cases"]:
        assert isinstance(c["name"], str) and c["strides"] in (1, 2)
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


@pytest.mark.slow
def test_full_validation_meets_every_target():
    report = validate.validate(with_convergence=False)
    assert report.cases
    bad = [c for c in report.cases if not c.meets_targets()]
    assert not bad, bad
