"""Why the final projection stalls on MuJoCo (forward mode): the event rows it would zero are the
contact's penetration at each liftoff, a floor of the engine that no parameter removes."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_mujoco_fd_jacobian import _problem  # noqa: E402

from sledmj.fit.projection import project  # noqa: E402
from sledmj.model.layout import RESIDUAL_NAMES  # noqa: E402


def test_the_mujoco_event_rows_are_the_liftoff_penetration_and_the_projection_names_the_floor():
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
    res = project(p, x, max_iter=2)
    assert not res.success and res.norm_after <= res.norm_before
    assert "the engine's floor" in res.message, res.message
