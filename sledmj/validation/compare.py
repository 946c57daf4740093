"""Measures of a MuJoCo run against the analytic run of the same case.

* ``event_error_max``: the largest difference of a touchdown or liftoff instant (from the
  sequence start), as a fraction of that stride's analytic duration;
* ``duration_error_max``: the largest relative difference of a stride's duration (apex to apex);
* ``force_r2``: R^2 of the MuJoCo tugline tension against the analytic one on a uniform grid;
* ``state_rms``: RMS difference of the 16 stride-relative state entries at each stride end (max).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from sledmj.fit.scores import r2
from sledmj.model import Model, ModelOptions, Trajectory
from sledmj.model.kinematics import Geometry, tug_tension
from sledmj.model.layout import N_EVENTS, N_STATE, T_STRIDE, X, X_LOAD

#: The targets of the cross-validation: event error (fraction of a stride) and tugline R^2.
EVENT_TARGET = 5e-3
FORCE_R2_TARGET = 0.99

@dataclass(frozen=True)
class Comparison:
    name: str
    strides: int
    event_error_max: float
    duration_error_max: float
    force_r2: float
    force_error_max: float
    state_rms: float
    ms_per_stride: float
    success: bool = True
    message: str = ""

    def meets_targets(self) -> bool:
        return self.success and self.event_error_max <= EVENT_TARGET and self.force_r2 >= FORCE_R2_TARGET


def compare(ref: Trajectory, test: Trajectory, model: Model, *, seconds: float = float("nan"), name: str = "") -> Comparison:
    """Measures of ``test`` (MuJoCo) against ``ref`` (analytic) over their common strides."""

    done_ref = int(np.sum(np.isfinite(ref.events[:, T_STRIDE])))
    done_test = int(np.sum(np.isfinite(test.events[:, T_STRIDE])))
    n = min(done_ref, done_test)
    message = ""
    if not (ref.success and test.success):
        why = "; ".join(f"{who}: {tr.message}" for who, tr in (("analytic", ref), ("mujoco", test)) if not tr.success)
        agree = not ref.success and not test.success and done_ref == done_test and n >= 1
        if not agree:
            return Comparison(name, n, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, False, why)
        # both engines stop in the same stride: compare the strides both completed
        message = f"both engines stop in stride {n} ({why})"
    T = ref.events[:n, T_STRIDE]
    abs_ref = ref.events[:n, :N_EVENTS] + ref.stride_start[:n, None]
    abs_test = test.events[:n, :N_EVENTS] + test.stride_start[:n, None]
    event_err = float(np.max(np.abs(abs_test - abs_ref) / T[:, None]))
    dur_err = float(np.max(np.abs(test.events[:n, T_STRIDE] - T) / T))
    t_end = min(ref.stride_start[n - 1] + T[-1], test.stride_start[n - 1] + test.events[n - 1, T_STRIDE])
    grid = np.linspace(0.0, t_end, 200 * n)
    f_ref = tug_tension(ref.sample(grid), Geometry.of(model))
    f_test = np.interp(grid, test.t, test.tug_force)
    ends_ref = _stride_end_states(ref, n)
    ends_test = _stride_end_states(test, n)
    rms = float(np.max(np.sqrt(np.mean((ends_test - ends_ref) ** 2, axis=1))))
    return Comparison(name, n, event_err, dur_err, r2(f_ref, f_test), float(np.max(np.abs(f_test - f_ref))), rms,
                      seconds * 1e3 / max(n, 1), True, message)


def _stride_end_states(tr: Trajectory, n: int) -> np.ndarray:
    """(n x 16) states at each stride's end apex, ``x`` and ``x_load`` from that stride's start."""
    ix, il = X, X_LOAD
    out = np.empty((n, N_STATE))
    for k in range(n):
        t0, t1 = tr.stride_start[k], tr.stride_start[k] + tr.events[k, T_STRIDE]
        start = tr.states[int(np.argmin(np.abs(tr.t - t0)))]
        end = tr.states[int(np.flatnonzero(np.abs(tr.t - t1) < 1e-12)[0])]
        out[k] = end
        out[k, [ix, il]] -= start[ix]
    return out


def run_case(case: Any, *, mujoco_settings: dict[str, Any] | None = None, analytic=None) -> Comparison:
    """Both engines on ``case`` (a :class:`~sledmj.validation.cases.Case`), MuJoCo timed."""
    from sledmj.engines.analytic import AnalyticEngine
    from sledmj.engines.mujoco import MujocoEngine

    model = case.model_for(case.strides)
    ref = (analytic or AnalyticEngine()).simulate(model, case.state0, case.strides)
    engine = MujocoEngine(**(mujoco_settings or {}))
    t0 = time.perf_counter()
    test = engine.simulate(model, case.state0, case.strides)
    seconds = time.perf_counter() - t0
    return compare(ref, test, model, seconds=seconds, name=case.name)


def swing_option_gap(case: Any) -> dict[str, float | str]:
    """How far the analytic ``"authors"`` swing option is from ``"consistent"`` on ``case`` (a ``Case``)."""
    from sledmj.engines.analytic import AnalyticEngine

    model = case.model_for(case.strides)
    eng = AnalyticEngine()
    cons = eng.simulate(model, case.state0, case.strides)
    auth = eng.simulate(Model(model.params, ModelOptions(swing="authors", friction=model.options.friction)), case.state0, case.strides)
    c = compare(cons, auth, model, name=case.name)
    return {"name": case.name, "strides": case.strides, "event_gap_max": c.event_error_max,
            "duration_gap_max": c.duration_error_max, "force_r2": c.force_r2}
