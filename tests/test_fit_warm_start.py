"""``python -m sledmj.fit CASE --start FILE``: the warm start from a solution file and its errors.

The fits here stop at once (``--max-time 0``): what is checked is where they start, not where
they end.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sledmj.cli.fit import main
from sledmj.errors import SolutionFileError
from sledmj.fit.cases import case_parameters, load_case
from sledmj.fit.coldstart import warm_start
from sledmj.io.solution import load_solution

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "fitting/results/ind1-rotl.json"
#: fitting/results/ind1-rotl.json as committed at a93316a (before its refit)
STUDY = Path(__file__).resolve().parent / "data" / "ind1-rotl-a93316a.json"
TRANSITION = ROOT / "fitting/results/ind1-rotl-tranr.json"


def _copy(tmp_path: Path, src: Path, name: str, edit) -> Path:
    doc = json.loads(src.read_text())
    edit(doc)
    out = tmp_path / name
    out.write_text(json.dumps(doc))
    return out


def test_warm_start_takes_the_files_point_with_the_cases_flags():
    case = load_case("ind1-rotl")
    sol = load_solution(RESULT)
    start = warm_start(case, RESULT)
    ref = case_parameters(case)
    assert list(start.model.params) == list(ref)
    for n, p in ref.items():
        got = start.model.params[n]
        assert got.value == sol.model.params[n].value  # the committed result lies inside the case's bounds
        assert (got.vary, got.min, got.max) == (p.vary, p.min, p.max)
    assert start.state0.as_dict() == sol.state0.as_dict()
    assert (start.schedule.as_array() == sol.schedule.as_array()).all()
    assert start.model.options == sol.model.options


def test_a_start_outside_the_bounds_is_clipped_with_a_note(tmp_path):
    case = load_case("ind1-rotl")
    ref = case_parameters(case)
    name = next(n for n, p in ref.items() if p.vary and p.max < 1e6)
    beyond = ref[name].max * 1.5 + 1.0

    def edit(doc):
        doc["parameters"][name].update(value=beyond, max=beyond)

    path = _copy(tmp_path, RESULT, "outside.json", edit)
    notes: list[str] = []
    start = warm_start(case, path, notes.append)
    assert start.model.params[name].value == ref[name].max
    assert len(notes) == 1 and name in notes[0] and str(path) in notes[0]
    assert warm_start(case, RESULT, notes.append) and len(notes) == 1  # inside: no note


def test_wrong_files_are_one_line_errors_naming_the_file(tmp_path, capsys):
    gait = load_case("ind1-rotl")
    with pytest.raises(SolutionFileError, match="transition solution, but case ind1-rotl is a gait"):
        warm_start(gait, TRANSITION)
    with pytest.raises(SolutionFileError, match="gait solution, but case ind1-rotl-tranr is a transition"):
        warm_start(load_case("ind1-rotl-tranr"), RESULT)
    # no kind in the file: the number of strides decides
    no_kind = _copy(tmp_path, TRANSITION, "two.json", lambda d: d.pop("kind"))
    with pytest.raises(SolutionFileError, match=r"two\.json: 2 stride\(s\), but case ind1-rotl \(gait\) fits 1"):
        warm_start(gait, no_kind)
    no_schedule = _copy(tmp_path, RESULT, "nosched.json", lambda d: d.update(schedule=None))
    with pytest.raises(SolutionFileError, match=r"nosched\.json: no schedule"):
        warm_start(gait, no_schedule)
    missing = _copy(tmp_path, RESULT, "missing.json", lambda d: d["parameters"].pop("k_t"))
    with pytest.raises(SolutionFileError):
        warm_start(gait, missing)
    # the command line: exit 2, one error line naming the file, nothing written
    results = tmp_path / "results"
    for bad, words in [(tmp_path / "none.json", "none.json"), (TRANSITION, "ind1-rotl-tranr.json"),
                       (no_kind, "two.json"), (no_schedule, "nosched.json")]:
        assert main(["ind1-rotl", "--start", str(bad), "--results-dir", str(tmp_path), "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    assert not results.exists()
    # one case only; a fit that would write over its own start is refused
    for argv in (["--all"], ["ind1-rotl", "ind1-tranr"], ["--no-fit", "--report", str(tmp_path / "r")]):
        assert main(argv + ["--start", str(RESULT)]) == 2
        assert "--start FILE starts one fit" in capsys.readouterr().err
    assert main(["ind1-rotl", "--start", str(RESULT), "--results-dir", str(RESULT.parent), "--quiet"]) == 2
    assert "the fit's start is the result it would write" in capsys.readouterr().err


def test_a_warm_fit_starts_at_the_file_and_records_it(tmp_path, capsys):
    results = tmp_path / "results"
    results.mkdir()
    rc = main(["ind1-rotl", "--start", str(RESULT), "--results-dir", str(results), "--max-time", "0", "--json",
               "--quiet"])
    captured = capsys.readouterr()
    assert rc in (0, 1), captured.err
    row = json.loads(captured.out)
    assert row["stop"] == "max_time"
    sol = load_solution(results / "ind1-rotl.partial.json")
    info = sol.meta["cold_start"]
    assert info["from"] == str(RESULT.relative_to(ROOT)) and "prefit" not in info  # no cold start, no pre-fit
    # the start's cost is the result's (stopped at once), its gradient a positive norm
    assert info["cost"] == pytest.approx(sol.meta["cost"], rel=1e-9)
    assert info["gradient_norm"] > 0 and info["gradient_largest"] in _problem().names
    committed = load_solution(RESULT).meta["scores"]
    for k in ("R2_T", "R2_F", "R2_D", "R2_w"):
        assert row[k] == pytest.approx(committed[k], abs=1e-9), k  # stopped at once: the start's scores
    assert row["evaluations"] < 10  # the cold start and its pre-fit took thousands


def _problem():
    from dataclasses import replace

    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.fit.cases import case_ties
    from sledmj.fit.pipeline import build_target
    from sledmj.fit.problem import FitProblem

    case = load_case("ind1-rotl")
    return FitProblem.from_solution(warm_start(case, STUDY), build_target(case),
                                    replace(case.weights, residual=case.optimizer.penalties[-1]), kind=case.kind,
                                    engine=AnalyticEngine(dense=True), free_state=case.free_state, ties=case_ties(case))


def test_the_starts_gradient_matches_differences_of_the_cost():
    """``start_gradient``'s norm is the cost's slope along the gradient: central differences of the
    cost along it (steps 1e-7, 1e-8; larger ones cross the kinks of the one-sided terms).

    A derivative check, on a start of its own (:data:`STUDY`, no bound active): the refitted
    ind1-rotl has J at its upper bound and a stiff direction (the first-order slope along the
    gradient -25 at a step of 1e-6, 0.92 at 1e-9, against 0.94), where no difference reaches 2 %."""
    import numpy as np

    from sledmj.fit.coldstart import start_gradient

    p = _problem()
    x = p.x0()
    got = start_gradient(p, x)
    assert got["cost"] == pytest.approx(p.cost(x), rel=1e-12)
    r, J = p.jacobian(x)
    g = 2.0 * J.T @ r
    assert not ((x <= p.lower) | (x >= p.upper)).any()  # no bound active here: the norm is the plain one
    assert got["gradient_norm"] == pytest.approx(np.linalg.norm(g), rel=1e-12)
    d = g / np.linalg.norm(g)
    for h in (1e-7, 1e-8):
        fd = (p.cost(x + h * d) - p.cost(x - h * d)) / (2 * h)
        assert fd == pytest.approx(got["gradient_norm"], rel=2e-2), h
