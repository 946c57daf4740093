"""``python -m sledmj.simulate --jacobian``: the file's contract, checked against finite differences of
``simulate`` runs at the tolerances ``--rtol/--atol`` set (as a user would make their own check)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sledmj.cli.simulate import main
from sledmj.io.solution import Solution, load_solution
from sledmj.model import STATE_NAMES

RESULTS = Path(__file__).resolve().parents[1] / "fitting" / "results"


def _end_state(sol: Solution, tmp: Path, mode: str) -> np.ndarray:
    sol.save(tmp / "s.json")
    assert main(["--solution", str(tmp / "s.json"), "--mode", mode, "--out", str(tmp / "o.npz"),
                 "--rtol", "1e-12", "--atol", "1e-12"]) == 0
    d = np.load(tmp / "o.npz")
    y = d["state"][-1].copy()  # x, x_load measured from the stride start: add it back
    return y


@pytest.mark.parametrize("mode", ["prescribed", "forward"])
def test_jacobian_file_matches_finite_differences_of_simulate(tmp_path, mode):
    sol = load_solution(RESULTS / "ind1-rotl.json")
    J = tmp_path / "J.npz"
    assert main(["--solution", str(RESULTS / "ind1-rotl.json"), "--mode", mode, "--out", str(tmp_path / "t.npz"),
                 "--jacobian", str(J), "--rtol", "1e-12", "--atol", "1e-12"]) == 0
    d = np.load(J)
    assert list(d["state_names"]) == list(STATE_NAMES)
    assert d["dy_end_dy0"].shape == (16, 16) and d["dy_end_dp"].shape == (16, len(d["param_names"]))
    assert d["dres_dy0"].shape == (27, 16) and int(d["status"]) == 0
    if mode == "prescribed":
        assert d["dy_end_dtau"].shape == (16, 9) and len(d["event_names"]) == 9
    else:
        assert d["devents_dy0"].shape == (1, 9, 16)
    # central differences of the end state (x and x_load left out: the file measures them from the
    # stride start); a step study over 1e-4 and 1e-5 (below that the adaptive steps and located
    # events of the perturbed runs add noise of order 1e-10 / h), the better one kept
    keep = [k for k in range(16) if STATE_NAMES[k] not in ("x", "x_load")]
    for name in ("dx", "dpitch", "dalpha_FL", "dx_load"):
        j = STATE_NAMES.index(name)
        exact = d["dy_end_dy0"][:, j]
        errs = []
        for h in (1e-4, 1e-5):
            ends = []
            for sgn in (1, -1):
                y = sol.state0.vector.copy()
                y[j] += sgn * h
                ends.append(_end_state(Solution(sol.model, type(sol.state0)(y), 1, sol.schedule, name="p"), tmp_path, mode))
            fd = (ends[0] - ends[1]) / (2 * h)
            errs.append(np.abs(exact[keep] - fd[keep]).max() / max(1.0, np.abs(exact[keep]).max()))
        assert min(errs) < 1e-5, (name, errs)


def test_jacobian_is_refused_where_it_cannot_be_had(tmp_path, capsys):
    out = ["--out", str(tmp_path / "t.npz")]
    sol = str(RESULTS / "ind1-rotl.json")
    assert main(["--solution", sol, "--mode", "forward", "--engine", "mujoco", "--jacobian", str(tmp_path / "J.npz"), *out]) == 2
    assert "does not support derivatives" in capsys.readouterr().err
    assert main(["--solution", sol, "--jacobian", sol, *out]) == 2
    assert main(["--solution", sol, "--rtol", "0", *out]) == 2
    assert main(["--solution", sol, "--engine", "mujoco", "--mode", "forward", "--rtol", "1e-9", *out]) == 2
    assert not (tmp_path / "J.npz").exists()
