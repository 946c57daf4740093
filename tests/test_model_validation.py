"""Physical validation of a model (``Model.validate``), independent of the optimiser bounds."""

from __future__ import annotations

import json

import numpy as np

import pytest

from sledmj.errors import ParameterError
from sledmj.model import Model
from sledmj.model.system import PHYSICAL

#: One unphysical value per parameter class; every bound is widened first, so only physics refuses it.
UNPHYSICAL = [
    ("k", 0.0, "positive"), ("k", -3.0, "positive"),
    ("k_r", -1.0, "positive"),
    ("J", 0.0, "positive"),
    ("l", -0.5, "positive"),
    ("l_b", 1.2, r"in \[0, 1\]"), ("l_b", -0.1, r"in \[0, 1\]"),
    ("M_L", -0.1, "positive"), ("M_L", 0.0, "positive"),
    ("k_t", -1.0, "non-negative"),
    ("l_t", 0.0, "positive"),
    ("mu", -0.05, "non-negative"),
    ("theta_s", 2.0, r"in \(-1.5708, 1.5708\)"),
    ("k_pre_BL", -5.0, "positive"), ("k_swing_FR_0", 0.0, "positive"), ("k_swing_BR_1", -1.0, "positive"),
]


def _widened(name: str, value: float) -> Model:
    m = Model.default(2)
    return m.with_params(m.params.set(name, min=-1e9, max=1e9).set(name, value=value))


@pytest.mark.parametrize("name, value, rule", UNPHYSICAL)
def test_an_unphysical_value_is_refused_by_name_whatever_its_bounds(name, value, rule):
    with pytest.raises(ParameterError, match=rf"case: parameter '{name}' \(.*\) must be {rule}, got {value:g}"):
        _widened(name, value).validate("case")


@pytest.mark.parametrize("name, value", [("k_t", 0.0), ("mu", 0.0), ("l_b", 0.97), ("l_b", 0.0), ("H_L", -0.4),
                                         ("theta_s", -0.4)])
def test_physical_edge_values_pass(name, value):
    m = _widened(name, value)
    assert m.validate() is m


def test_the_defaults_and_every_committed_result_are_physical():
    from pathlib import Path

    from sledmj.io.solution import load_solution

    Model.default(3).validate()
    results = sorted((Path(__file__).resolve().parents[1] / "fitting" / "results").glob("*.json"))
    assert results
    for path in results:
        load_solution(path).model.validate(path.name)


def test_a_missing_parameter_is_named():
    from sledmj.model import Parameters

    m = Model.default(1)
    short = Model(Parameters([p for n, p in m.params.items() if n not in ("k", "M_L")]))
    with pytest.raises(ParameterError, match=r"missing parameter\(s\) k, M_L \(mean leg stiffness; load mass\)"):
        short.validate()


def test_every_table_parameter_has_a_rule():
    from sledmj.model.parameters import BODY_PARAMETERS

    assert set(PHYSICAL) == set(BODY_PARAMETERS)


def test_run_solution_refuses_an_unphysical_solution(tmp_path):
    from sledmj.io.run import run_solution
    from sledmj.io.solution import Solution
    from sledmj.model import State

    sol = Solution(_widened("M_L", -0.1), State.from_mapping({}, default=0.0), 1, name="neg")
    with pytest.raises(ParameterError, match="neg: parameter 'M_L' .* must be positive"):
        run_solution(sol, mode="forward")


def test_the_simulate_command_refuses_a_widened_negative_load_mass(tmp_path, capsys):
    from pathlib import Path

    from sledmj.cli.simulate import main

    src = Path(__file__).resolve().parents[1] / "fitting" / "results" / "ind1-rotl.json"
    d = json.loads(src.read_text())
    d["parameters"]["M_L"].update(value=-0.1, min=-1.0)
    bad = tmp_path / "neg.json"
    bad.write_text(json.dumps(d))
    assert main(["--solution", str(bad), "--out", str(tmp_path / "o.npz"), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "parameter 'M_L' (load mass) must be positive, got -0.1" in err[0]
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize("table, key", [("M_L = { min = -1.0, max = 2.0 }", "M_L.min"),
                                        ("k_swing_BL_0 = { min = -5.0 }", "k_swing_BL_0.min"),
                                        ("mu = { value = -0.1, min = -1.0 }", "mu.value"),
                                        ("l_b = { max = 1.5 }", "l_b.max")])
def test_a_case_whose_bounds_allow_an_unphysical_model_is_refused(tmp_path, table, key):
    from sledmj.fit.cases import CaseError, load_case

    path = tmp_path / "c.toml"
    path.write_text(f'[case]\nname = "c"\ntemplates = "fitting/templates/individual_1.json"\ngait = "RotL"\n'
                    f'[parameters]\n{table}\n')
    with pytest.raises(CaseError, match=rf"\[parameters\] {key}: .* is not physical"):
        load_case(path)


def test_every_committed_case_is_physical():
    from sledmj.fit.cases import CASES_DIR, list_cases, load_case

    assert [load_case(n, CASES_DIR).name for n in list_cases(CASES_DIR)]


def test_the_analytic_engine_refuses_an_unphysical_model_by_name():
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.errors import ParameterError
    from sledmj.model import Model, State

    model = Model.default()
    bad = model.with_params(model.params.set("M_L", min=-1.0, value=-0.1))
    with pytest.raises(ParameterError, match="M_L"):
        AnalyticEngine().simulate(bad, State(np.zeros(16)), 1)
