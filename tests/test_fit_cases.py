"""Case files: every shipped case loads; malformed ones fail naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from sledmj.fit.cases import CaseError, case_parameters, list_cases, load_case, parse_case

STUDY_CASES = {"ind1-tranl", "ind1-tranr", "ind1-rotl", "ind1-rotr", "ind2-tranr", "ind2-rotl",
               "ind1-tranr-rotl", "ind1-rotl-tranr", "ind1-rotl-tranl"}

GOOD = {
    "case": {"name": "t", "templates": "fitting/templates/individual_1.json", "gait": "RotL"},
    "parameters": {"l_b": {"vary": False}, "H_L": {"min": 0.0, "max": 1.5}},
    "optimizer": {"algorithm": "LN_SBPLX", "penalties": [1e2, 1e4]},
    "targets": {"R2_T": 0.99},
}


def test_the_study_cases_are_shipped_and_valid():
    assert set(list_cases()) == STUDY_CASES
    for name in STUDY_CASES:
        case = load_case(name)
        assert case.name == name and case.templates.is_file()
        assert case.kind == ("transition" if name.count("-") == 2 else "gait")
        p = case_parameters(case)
        assert not p["l_b"].vary and p["k"].vary  # l_b fixed by default, the rest varies
        assert case.targets, name


def test_defaults_and_overrides():
    case = parse_case(GOOD, Path("t.toml"))
    assert case.optimizer.algorithm == "LN_SBPLX" and case.optimizer.penalties == (1e2, 1e4)
    assert case.mode == "prescribed" and case.n_strides == 1
    p = case_parameters(case)
    assert p["H_L"].max == 1.5
    assert case.with_engine("mujoco").mode == "forward"


@pytest.mark.parametrize("patch, key", [
    ({"case": {"name": "t", "templates": "x.json", "gait": "Trot"}}, "[case] gait"),
    ({"case": {"name": "t", "templates": "x.json", "gait": "RotL", "transition": "RotL->TranR"}}, "[case] gait/transition"),
    ({"case": {"name": "t", "templates": "x.json", "transition": "RotL-TranR"}}, "[case] transition"),
    ({"case": {"name": "t", "templates": "x.json", "gait": "RotL", "engine": "bullet"}}, "[case] engine"),
    ({"case": {"name": "t", "templates": "x.json", "transition": "RotL->TranR", "steady": True}}, "[case] steady"),
    ({"case": {"name": "t", "templates": "x.json", "gait": "RotL", "engine": "mujoco", "mode": "prescribed"}}, "[case] mode"),
    ({"parameters": {"k_x": 1.0}}, "[parameters] k_x"),
    ({"parameters": {"k": {"min": 5.0, "max": 2.0}}}, "[parameters] k"),
    ({"parameters": {"k": {"value": 99.0}}}, "[parameters] k.value"),
    ({"parameters": {"k": {"vary": "yes"}}}, "[parameters] k.vary"),
    ({"optimizer": {"algorithm": "LN_NOPE"}}, "[optimizer]"),
    ({"optimizer": {"restarts": 1.5}}, "[optimizer] restarts"),
    ({"optimizer": {"speed": 3}}, "[optimizer] speed"),
    ({"weights": {"timing": -1.0}}, "[weights]"),
    ({"targets": {"R2_X": 0.9}}, "[targets] R2_X"),
    ({"extra": {}}, "[extra]"),
    ({"screen": {"delta_starts": [[0, 0, 0, 0]]}}, "[screen]"),
    ({"case": {"name": "t", "templates": "x.json", "transition": "RotL->TranR"},
      "screen": {"delta_starts": [[0, 0, 0]]}}, "[screen] delta_starts[0]"),
    ({"case": {"name": "t", "templates": "x.json", "transition": "RotL->TranR"},
      "screen": {"paper_evaluations": 1000}}, "[screen] paper_evaluations"),  # no [paper] delta_k_swing
    ({"case": {"name": "t", "templates": "x.json", "transition": "RotL->TranR"},
      "screen": {"paper_evaluations": -1}}, "[screen] paper_evaluations"),
])
def test_errors_name_the_file_and_the_key(patch, key):
    doc = {k: dict(v) for k, v in GOOD.items()}
    doc.update(patch)
    with pytest.raises(CaseError) as err:
        parse_case(doc, Path("bad.toml"))
    assert "bad.toml" in str(err.value) and key in str(err.value)


def test_missing_case_lists_the_known_ones(tmp_path):
    with pytest.raises(CaseError, match="ind1-rotl"):
        load_case("no-such-case")
    bad = tmp_path / "broken.toml"
    bad.write_text("[case\nname=", encoding="utf-8")
    with pytest.raises(CaseError, match="broken.toml"):
        load_case(bad)
