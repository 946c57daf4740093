"""The command line: parser, errors, one tiny real fit through ``python -m sledmj.fit --json``, the report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sledmj.cli.fit import build_parser, main

ROOT = Path(__file__).resolve().parents[1]

TINY = """
[case]
name = "tiny-rotl"
templates = "{templates}"
gait = "RotL"

[weights]
timing = 4.5
force = 2.0

[prefit]
evaluations = 300

[optimizer]
penalties = [1e2, 1e4]
restarts = 0
max_evaluations = 1500
max_run_evaluations = 600
seed = 2

[targets]
R2_T = 0.5

[paper]
R2_T = 0.99
"""


def test_parser_defaults():
    args = build_parser().parse_args([])
    assert args.cases == [] and not args.all and args.engine is None and args.report is None
    args = build_parser().parse_args(["ind1-rotl", "ind1-tranr", "--engine", "mujoco", "--max-time", "60", "--json"])
    assert args.cases == ["ind1-rotl", "ind1-tranr"] and args.engine == "mujoco" and args.max_time == 60.0


def test_errors_exit_with_2(capsys, tmp_path):
    assert main(["no-such-case", "--results", str(tmp_path)]) == 2
    assert "no such case file" in capsys.readouterr().err
    assert main(["--no-fit"]) == 2
    assert main(["ind1-rotl-tranr", "--sensitivity"]) == 2  # a fit computes the scans itself
    assert "--no-fit" in capsys.readouterr().err


def test_tiny_fit_json_and_report(tmp_path):
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "tiny-rotl.toml").write_text(TINY.format(templates=ROOT / "fitting/templates/individual_1.json"))
    results = tmp_path / "results"
    results.mkdir()
    stale = results / "tiny-rotl.partial.json"  # of an earlier stopped run: a finished fit supersedes it
    stale.write_text("{}")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-m", "sledmj.fit", "tiny-rotl", "--cases-dir", str(cases), "--results",
                          str(results), "--json", "--quiet"], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=300)
    assert out.returncode in (0, 1), out.stderr
    row = json.loads(out.stdout)
    assert set(row) >= {"case", "engine", "R2_T", "R2_F", "R2_D", "R2_w", "residual_norm", "evaluations", "seconds",
                        "result_path"}
    assert row["case"] == "tiny-rotl" and row["engine"] == "analytic"
    path = results / "tiny-rotl.json"
    assert path.is_file() and not (results / "tiny-rotl.ckpt.json").exists()
    assert row["stop"] in ("completed", "max_evaluations") and row["written"] == [str(path)]
    assert row["result_path"] == str(path) and not stale.exists() and not (results / "tiny-rotl.lock").exists()
    assert row["targets"] == {"R2_T": 0.5} and set(row["targets_met"]) == {"R2_T"}
    from sledmj.io.solution import load_solution

    sol = load_solution(path)
    for key in ("scores", "engine", "mode", "algorithm", "evaluations", "seconds", "seed", "git_commit", "cross_engine"):
        assert key in sol.meta, key
    assert json.loads(path.read_text())["code_version"]
    assert sol.meta["scores"]["R2_T"] == pytest.approx(row["R2_T"])
    # the result re-simulates through the simulate command line
    npz = tmp_path / "sim.npz"
    sim = subprocess.run([sys.executable, "-m", "sledmj.simulate", "--solution", str(path), "--out", str(npz), "--json"],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert sim.returncode in (0, 1), sim.stderr
    assert npz.is_file()
    # the report from these results
    from sledmj.fit.report import write_report

    md = write_report(tmp_path / "report", results_dir=results, cases_dir=cases, render=False)
    text = md.read_text()
    assert "| tiny-rotl | RotL |" in text and "fit_tiny-rotl.png" in text
    assert (tmp_path / "report" / "fit_tiny-rotl.png").is_file()
