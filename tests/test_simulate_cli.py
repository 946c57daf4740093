"""The ``python -m sledmj.simulate`` contract."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sledmj.model import STATE_NAMES
from sledmj.cli.simulate import build_parser, main


def test_parser_defaults():
    a = build_parser().parse_args(["--solution", "x.json", "--out", "o.npz"])
    assert a.engine == "analytic" and a.mode is None and a.repeat == 0 and not a.json


def test_anchor_solution_to_npz(reference_dir, tmp_path, capsys):
    out = tmp_path / "rl.npz"
    rc = main(["--anchor-solution", str(reference_dir / "anchor-solutions/P4_TR_RL_Individual_1.mat"),
               "--out", str(out), "--repeat", "3", "--json"])
    assert rc == 0
    info = json.loads(capsys.readouterr().out)
    assert info["seconds_per_stride"] > 0 and info["rhs_evaluations_per_stride"] > 100
    z = np.load(out)
    assert list(z["state_names"]) == list(STATE_NAMES)
    n = z["t"].size
    assert z["state"].shape == (n, 16) and z["leg_force"].shape == (n, 4) and z["tug_force"].shape == (n,)
    assert z["events"].shape == (2, 9) and z["residuals"].shape == (2, 27)
    assert set(np.unique(z["stride"])) == {0, 1}
    ref = np.load(reference_dir / "octave-runs/P4_TR_RL_Individual_1.npz")
    np.testing.assert_allclose(z["residuals"].ravel(), ref["R"], atol=1e-6)
    # x restarts at each stride start, as in the authors' runs
    first = np.flatnonzero(np.diff(z["stride"]))[0] + 1
    assert z["state"][first, 0] == pytest.approx(0.0, abs=1e-12)


def test_solution_json_roundtrip_forward_mode(tmp_path):
    from sledmj.model import Model
    from sledmj.solvers.periodic import solve_periodic
    from sledmj.data.templates import load_templates
    from conftest import ROOT

    g = load_templates(ROOT / "fitting/templates/individual_1.json").gaits["RotR"]
    res = solve_periodic(Model.default(), g.timing_mean, g.duration_mean, force_mean=float(np.mean(g.force_mean)))
    assert res.success, res.message
    sol = res.solution
    path = sol.save(tmp_path / "rotr.json")
    out = tmp_path / "rotr.npz"
    assert main(["--solution", str(path), "--mode", "forward", "--strides", "2", "--out", str(out)]) == 0
    z = np.load(out)
    np.testing.assert_allclose(z["events"][0], sol.schedule.as_array()[0], atol=1e-8)


def test_bad_input_is_one_clear_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "sledmj.simulate", "--solution", str(bad), "--out", str(tmp_path / "o.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "bad.json" in r.stderr and "Traceback" not in r.stderr


def test_json_names_the_two_kinds_of_residual(reference_dir, tmp_path, capsys):
    """A transition's start-minus-end residuals are its change of gait, reported apart from the
    event consistency (the solution's error), each by name."""
    from sledmj.model.layout import ACTIVE_RESIDUALS, EVENT_CONSISTENCY

    out = tmp_path / "tr.npz"
    assert main(["--anchor-solution", str(reference_dir / "anchor-solutions/P4_TR_RL_Individual_1.mat"),
                 "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    r = np.load(out)["residuals"]
    periodic = [k for k in ACTIVE_RESIDUALS if k not in EVENT_CONSISTENCY]
    assert info["event_consistency_norm"] == pytest.approx(np.linalg.norm(r[:, EVENT_CONSISTENCY]))
    assert info["periodicity_norm"] == pytest.approx(np.linalg.norm(r[:, periodic]))
    assert info["residual_norm"] == pytest.approx(np.linalg.norm(r))
    assert info["event_consistency_norm"] < info["periodicity_norm"]  # the gait change dominates
    assert "change of gait" in info["residuals"] and "not an error" in info["residuals"]


def test_out_equal_to_the_solution_is_refused_and_the_solution_kept(tmp_path, capsys):
    from sledmj.model import Model, State
    from sledmj.io.solution import Solution

    path = tmp_path / "s.json"
    Solution(Model.default(1), State.from_mapping({}, default=0.0), 1, name="s").save(path)
    before = path.read_bytes()
    for argv in (["--out", str(path)], ["--out", str(tmp_path / "." / "s.json")], ["--strides", "0", "--out", "o.npz"],
                 ["--strides", "-2", "--out", "o.npz"], ["--repeat", "-1", "--out", "o.npz"]):
        assert main(["--solution", str(path), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ")
    assert path.read_bytes() == before
