"""A branch that reaches a bound of its parameter ends there and says so (it read "solver failure")."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sledmj.continuation.arclength import Bound, Settings, continue_branch
from sledmj.continuation.branch import make_system, parameter_bounds, run_branch
from sledmj.continuation.gallop import continuation_parameter
from sledmj.io.solution import load_solution
from sledmj.model import layout as L

RESULTS = Path(__file__).resolve().parents[1] / "fitting" / "results"
#: The refitted Individual 1 RotL sits at its case's bound M_L = 2.0 (to 3e-7).
AT_BOUND = RESULTS / "ind1-rotl.json"
UPPER = "M_L reached its upper bound 2.0"


def refusing_parabola(top: float):
    """x^2 - lam = 0, undefined (NaN) beyond lam = top; records every lam it is evaluated at."""
    seen: list[float] = []

    def F(u):
        seen.append(float(u[1]))
        return np.array([np.nan if u[1] > top else u[0] ** 2 - u[1]])

    return F, (lambda u: np.array([[2 * u[0], -1.0]])), seen


def test_a_step_that_would_cross_the_bound_lands_on_it_and_nothing_beyond_is_evaluated():
    F, J, seen = refusing_parabola(1.2)
    br = continue_branch(F, J, np.array([1.0, 1.0]), lam_range=(0.0, 2.0), settings=Settings(ds=0.1),
                         bounds=(Bound(1.2, 1, "lam reached its upper bound 1.2"),))
    assert br.reason == "lam reached its upper bound 1.2"
    last = br.points[-1]
    assert last.lam == 1.2 and last.u[0] == pytest.approx(np.sqrt(1.2), abs=1e-10)
    assert last.ds < br.points[-2].ds * Settings().grow  # the step was shortened to land
    assert max(seen) <= 1.2
    # without the bound the same branch steps past it and ends as a solver failure
    F2, J2, _ = refusing_parabola(1.2)
    assert continue_branch(F2, J2, np.array([1.0, 1.0]), lam_range=(0.0, 2.0), settings=Settings(ds=0.1)).reason \
        == "solver failure"


def test_a_point_at_its_bound_ends_the_branch_before_a_step_is_tried():
    F, J, seen = refusing_parabola(1.2)
    br = continue_branch(F, J, np.array([np.sqrt(1.2), 1.2]), lam_range=(0.0, 2.0), direction=1.0,
                         bounds=(Bound(1.2, 1, "at the top"),))
    assert br.reason == "at the top" and len(br.points) == 1 and max(seen) <= 1.2
    # moving away from it, the bound is no obstacle; a lower bound past the fold is landed on too
    F, J, seen = refusing_parabola(1.2)
    down = continue_branch(F, J, np.array([np.sqrt(1.2), 1.2]), lam_range=(-1.0, 2.0), direction=-1.0,
                           settings=Settings(ds=0.1, max_points=200),
                           bounds=(Bound(1.2, 1, "top"), Bound(0.5, -1, "bottom")))
    assert down.reason == "bottom" and down.points[-1].lam == 0.5 and len(down.points) > 2


def test_the_limits_of_a_pair_difference_name_the_leg_parameter_that_binds():
    sol = load_solution(AT_BOUND)
    cp = continuation_parameter("k_swing_hind_diff", sol.model)
    params = sol.model.params
    for lam, side, why in cp.limits(sol.model):
        vals = cp.values(lam)
        at = [n for n, v in vals.items() if v == pytest.approx(params[n].max if side * cp.coefficients[n] > 0
                                                               else params[n].min, abs=1e-9)]
        assert at and f"({at[0]} at its " in why and why.startswith("k_swing_hind_diff reached its ")
    assert [b[2] for b in continuation_parameter("M_L", sol.model).limits(sol.model)] == \
        ["M_L reached its lower bound 0.02", UPPER]


def test_the_fit_at_its_bound_ends_its_branch_naming_the_bound(tmp_path):
    sol = load_solution(AT_BOUND)
    assert sol.model.params["M_L"].max == 2.0 and 2.0 - sol.model.params["M_L"].value < 1e-6
    system = make_system(sol, "M_L")
    # the model refuses values beyond the bound: that is why today's first step "failed"
    over = system.start()
    over[-1] = 2.001 / system.param.scale
    assert np.isnan(system.residual(over)).all()
    (hi,) = [b for b in parameter_bounds(system) if b.side > 0]
    assert np.isfinite(system.residual(np.append(system.start()[:-1], hi.lam))).all()  # the landing value works
    doc = run_branch(sol, "M_L", (0.02, 2.5), tmp_path, settings=Settings(ds=0.1, max_points=5))
    assert doc["reason"] == UPPER and len(doc["points"]) == 1
    assert json.loads((tmp_path / "branch.json").read_text())["reason"] == UPPER  # the checkpoint


def test_a_branch_coming_up_lands_on_the_bound_as_a_periodic_orbit(tmp_path):
    sol = load_solution(AT_BOUND)
    down = run_branch(sol, "M_L", (0.02, 2.5), tmp_path / "down", settings=Settings(ds=0.1, max_points=3),
                      direction=-1.0)
    below = load_solution(tmp_path / "down" / down["points"][-1]["solution"])
    up = run_branch(below, "M_L", (0.02, 2.5), tmp_path / "up", settings=Settings(ds=0.07, max_points=10))
    assert up["reason"] == UPPER and up["points"][-1]["value"] == pytest.approx(2.0, abs=1e-11)
    assert up["points"][-1]["ds"] < 1.5 * up["points"][-2]["ds"]  # the grown step, shortened to the bound
    end = load_solution(tmp_path / "up" / up["points"][-1]["solution"])
    from sledmj.engines.analytic import AnalyticEngine

    tr = AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12).simulate(end.model, end.state0, 1, end.schedule)
    assert np.linalg.norm(tr.residuals[0, L.SOLVER_RESIDUALS]) <= 1e-8  # periodic, independently re-simulated


def test_command_line_text_names_the_bound(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sledmj.continuation", "--solution", str(AT_BOUND), "--param", "M_L",
                        "--range", "0.02", "2.5", "--max-points", "3", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"ended: {UPPER};" in r.stdout and "solver failure" not in r.stdout


def test_a_solved_parameter_at_its_bound_is_named_in_the_solver_failure(tmp_path):
    """The energy parameter ``mu`` is solved, not continued (``mu cos(theta_s) = sin(theta_s)``), so a
    branch in the slope moves it; with its bounds narrowed to +-2e-3 around the fit the corrector
    fails at them, and the reason names ``mu`` (it read a bare "solver failure")."""
    import dataclasses

    sol = load_solution(AT_BOUND)
    mu = sol.model.params.value("mu")
    narrow = dataclasses.replace(sol, model=sol.model.with_params(sol.model.params.set("mu", min=mu - 2e-3, max=mu + 2e-3)))
    doc = run_branch(narrow, "theta_s", (0.0, 0.5), tmp_path / "b", settings=Settings(max_points=30))
    assert doc["reason"].startswith("solver failure (the predicted next point leaves a parameter's bounds: parameter 'mu'")
    last = load_solution(tmp_path / "b" / doc["points"][-1]["solution"]).model.params.value("mu")
    assert mu < last <= mu + 2e-3 and len(doc["points"]) < 30
