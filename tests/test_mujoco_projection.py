"""Why the final projection stalls on MuJoCo (forward mode): the event rows it would zero are the
contact's penetration at each liftoff, a floor of the engine: the projection lowers it only by
giving up the fit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sledmj.engines.mujoco import MujocoEngine
from sledmj.fit.cases import RESULTS_DIR, load_case
from sledmj.fit.pipeline import build_target
from sledmj.fit.problem import FitProblem
from sledmj.fit.projection import project
from sledmj.io.solution import load_solution
from sledmj.model.layout import RESIDUAL_NAMES


def _problem(name: str, kind: str) -> FitProblem:
    path = RESULTS_DIR / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no committed result {path.name}")
    case = load_case(name.removesuffix("-mujoco"))
    return FitProblem.from_solution(load_solution(path), build_target(case), replace(case.weights, residual=1e2),
                                    kind=kind, mode="forward", engine=MujocoEngine(), free_state=case.free_state)


def test_the_mujoco_event_rows_are_the_liftoff_penetration():
    p = _problem("ind1-tranr-rotl-mujoco", "transition")
    x = p.x0()
    r = p.consistency(x).reshape(p.n_strides, -1)
    names = [RESIDUAL_NAMES[k] for k in p._cons_idx]
    lo = np.array([n.endswith("_LO") for n in names])
    td = np.array([n.endswith("_TD") for n in names])
    # every foot lifts off below the ground (sunk into the soft contact), every touchdown is located
    assert np.all(r[:, lo] < -5e-5) and np.all(r[:, lo] > -5e-4)
    # (a touchdown's row is the located crossing's error after one secant step, ~dt^2: < 8e-6 at
    # dt 1e-3, 2.7e-5 at the default 1.6e-3, a tenth of a liftoff's sink)
    assert np.abs(r[:, td]).max() < 4e-5
    assert np.linalg.norm(r[:, lo]) > 0.95 * np.linalg.norm(r)  # the liftoff rows are the whole |R|


@pytest.mark.slow
def test_the_projection_on_mujoco_stops_at_the_engines_floor():
    p = _problem("ind1-tranr-rotl-mujoco", "transition")
    x = p.x0()
    # |R| is the feet's sink at liftoff: the linearised step cannot take it far below itself, so the
    # projection names the engine's floor and stops near the fit (the fit at dt 1e-3 was moved by
    # three steps to 9 % less |R| at R2_w below 0; the refit at dt 1.6e-3 stops after two, |R|
    # 5.015e-4 -> 5.015e-4, R2_w 0.98744 -> 0.98727, its runs succeed)
    before = p.evaluate(x)
    res = project(p, x, max_iter=3)
    after = p.evaluate(res.x)
    assert "the engine's floor" in res.message and after.success
    assert 0.99 * res.norm_before < res.norm_after <= res.norm_before
    assert abs(after.scores.R2_w - before.scores.R2_w) < 1e-3
