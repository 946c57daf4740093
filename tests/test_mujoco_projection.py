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
    assert np.abs(r[:, td]).max() < 2e-5
    assert np.linalg.norm(r[:, lo]) > 0.95 * np.linalg.norm(r)  # the liftoff rows are the whole |R|


@pytest.mark.slow
def test_the_projection_on_mujoco_trades_the_fit_for_the_floor():
    p = _problem("ind1-tranr-rotl-mujoco", "transition")
    x = p.x0()
    # the projection lowers |R| only by moving far from the fit: three steps take 9 % off |R| and
    # put R2_w from 0.985 below 0 (its runs succeed: a reused model no longer loses its contacts)
    before = p.evaluate(x)
    res = project(p, x, max_iter=3)
    after = p.evaluate(res.x)
    assert res.norm_after < res.norm_before and after.success
    assert after.scores.R2_w < before.scores.R2_w - 0.5
