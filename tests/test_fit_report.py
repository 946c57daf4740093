"""The fit report's sections (from the committed results, no simulation) and the fit figures' ax/fig contract."""

from __future__ import annotations

import inspect
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from sledmj.reports import fit as report

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "fitting" / "results"
CASES = ROOT / "fitting" / "cases"
TRANSITION = "ind1-rotl-tranr"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    if not (RESULTS / f"{TRANSITION}.json").is_file():
        pytest.skip(f"no committed result {TRANSITION}.json in {RESULTS}")
    return report.ReportInputs.load(tmp_path_factory.mktemp("report"), RESULTS, CASES, figures=False, render=False)


def test_scores_section_has_one_row_per_case(inputs):
    lines = report.scores_section(inputs)
    assert lines[0] == "## Scores against the paper (Table II is the floor)"
    rows = [l for l in lines if l.startswith("| ") and not l.startswith("| case ")]
    assert [r.split(" | ")[0][2:] for r in rows] == [c.name for c in inputs.cases]
    assert lines[-1] == ""


def test_delta_k_and_sensitivity_sections_of_a_transition(inputs):
    lines = report.delta_k_section(inputs)
    assert any(l.startswith(f"| {TRANSITION} | ") for l in lines)
    d = inputs.results[TRANSITION]
    table = report.sensitivity_table(d["sensitivity"])
    assert table[-2] == f"Ranking (most sensitive first): {', '.join(d['sensitivity']['ranking'])}."
    assert sum(l.startswith("| ") and l[2:4] in ("LH", "LF", "RF", "RH") for l in table) == 4


def test_sections_without_their_subject_are_empty(inputs):
    cases = [c for c in inputs.cases if c.kind != "transition"]
    single = report.ReportInputs(cases, inputs.results, {c.name: None for c in cases}, RESULTS, inputs.out,
                                 figures=False, render=False)
    assert report.delta_k_section(single) == []
    assert report.mujoco_fits_section(single) == []
    assert report.hops_table({"cold_start": {}}) == []


def test_report_functions_are_small():
    long = {name: n for name, fn in inspect.getmembers(report, inspect.isfunction)
            if fn.__module__ == report.__name__ and (n := len(inspect.getsource(fn).splitlines())) > 50}
    assert not long, long


def test_fit_figures_draw_into_the_given_axes_and_figure():
    from matplotlib.figure import Figure

    from sledmj.figures.fit import plot_sensitivity, sensitivity_figure

    path = RESULTS / f"{TRANSITION}.json"
    if not path.is_file():
        pytest.skip(f"no committed result {path.name}")
    sens = json.loads(path.read_text(encoding="utf-8"))["sensitivity"]
    fig = Figure()
    assert sensitivity_figure(sens, title="t", fig=fig) is fig and len(fig.axes) == 2
    ax = Figure().subplots()
    assert plot_sensitivity(sens, ax=ax) is ax and ax.get_lines()
    assert len(sensitivity_figure(sens).axes) == 2  # a new figure when none is given


def test_figures_never_import_pyplot():
    code = ("import sys, json; from pathlib import Path; from sledmj.figures.fit import sensitivity_figure; "
            f"s = json.loads(Path({str(RESULTS / (TRANSITION + '.json'))!r}).read_text())['sensitivity']; "
            "sensitivity_figure(s); print('matplotlib.pyplot' in sys.modules)")
    if not (RESULTS / f"{TRANSITION}.json").is_file():
        pytest.skip("no committed transition result")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def _summary_start(d: dict) -> str:
    """The start's sentence of a case's paragraph (between the algorithm's and the projection's)."""
    text = report.case_summary(d)
    return text.split(f"algorithm {d['algorithm']}. ", 1)[1].split(". Projection:", 1)[0]


def test_a_warm_started_fit_says_what_it_started_from():
    """A result fitted with ``--start FILE`` has no cold start: its paragraph names the file and the
    start's cost and projected gradient norm as the meta records them (it read "Cold start:  (|R| -)")."""
    path = RESULTS / f"{TRANSITION}.json"
    if not path.is_file():
        pytest.skip(f"no committed result {path.name}")
    d = json.loads(path.read_text(encoding="utf-8"))
    start = d["cold_start"]
    if "cost" not in start:
        pytest.skip(f"{path.name} is not a warm-started result")
    said = _summary_start(d)
    assert said == (f"Warm start from {start['from']} (cost {start['cost']:.4g}, projected gradient norm "
                    f"{start['gradient_norm']:.3g} (largest along {start['gradient_largest']}))")
    assert "Cold start" not in report.case_summary(d) and "–" not in said


def test_the_start_sentence_of_each_kind_of_start():
    base = json.loads((RESULTS / "ind1-rotl.json").read_text(encoding="utf-8"))
    assert _summary_start(base) == f"Cold start: converged (|R| {base['cold_start']['residual_norm']:.1e})"
    # a MuJoCo fit from a file: no exact Jacobian, so no cost or gradient recorded
    mujoco = dict(base, cold_start={"from": "fitting/results/ind1-rotl.json"})
    assert _summary_start(mujoco) == "Warm start from fitting/results/ind1-rotl.json (its cost and gradient not recorded)"
    assert _summary_start(dict(base, cold_start={})) == "Start: not recorded"
    # a warm start made by today's fitter also records what identifies its file once it is overwritten
    ident = dict(start_file="x", sha256="0123456789abcdef" * 4, git_commit="abcdef0123456789", residual_norm=2.5e-11)
    said = _summary_start(dict(base, cold_start={"from": "fitting/results/ind1-rotl.json", "cost": 0.0176, **ident}))
    assert said == ("Warm start from fitting/results/ind1-rotl.json (made at abcdef0) (|R| 2.5e-11, cost 0.0176, "
                    "sha256 0123456789ab)")


@pytest.mark.slow
def test_the_report_of_a_fit_run_with_start(tmp_path):
    """End to end: ``python -m sledmj.fit ind1-rotl --start FILE`` (about 4 s of CPU), then its paragraph."""
    src = RESULTS / "ind1-rotl.json"
    done = subprocess.run([sys.executable, "-m", "sledmj.fit", "ind1-rotl", "--start", str(src),
                           "--results-dir", str(tmp_path)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    d = json.loads((tmp_path / "ind1-rotl.json").read_text(encoding="utf-8"))
    said = _summary_start(d)
    start = d["cold_start"]
    assert start["sha256"] == hashlib.sha256(src.read_bytes()).hexdigest()  # the start file as it was read
    assert start["git_commit"] == json.loads(src.read_text(encoding="utf-8"))["git_commit"]
    assert said.startswith("Warm start from ") and "ind1-rotl.json (made at " in said and "cost " in said, said
    assert f"projected gradient norm {d['cold_start']['gradient_norm']:.3g}" in said
