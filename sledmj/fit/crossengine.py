"""The cross-engine check of a fit: its solution re-simulated forward on both engines."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sledmj.engines import get_engine
from sledmj.engines.analytic import AnalyticEngine
from sledmj.fit.cases import FitCase
from sledmj.fit.problem import consistency_residuals
from sledmj.fit.scores import Target, score
from sledmj.io.solution import Solution
from sledmj.model.layout import N_EVENTS, T_STRIDE


def cross_engine(sol: Solution, target: Target, case: FitCase) -> dict[str, Any]:
    """Re-simulate ``sol`` in the forward mode on both engines: scores, |R| and event differences.

    The reference is the fitted sequence itself: the analytic prescribed-mode trajectory for an
    analytic fit, the fitting engine's forward run for a forward-mode fit. Differences are the
    largest event-time difference (stride fractions) and the largest relative stride-time
    difference against it.
    """
    out: dict[str, Any] = {}
    runs: dict[str, Any] = {}
    for name in ("analytic", "mujoco"):
        t0 = time.perf_counter()
        eng = get_engine(name, **(case.engine_settings if name == case.engine == "mujoco" else {})) \
            if name == "mujoco" else AnalyticEngine(dense=True)
        runs[name] = (eng.simulate(sol.model, sol.state0, sol.n_strides), time.perf_counter() - t0)
    if sol.schedule is not None:
        ref = AnalyticEngine(dense=True).simulate(sol.model, sol.state0, sol.n_strides, sol.schedule)
        out["reference"] = "analytic, prescribed"
    else:
        ref = runs[case.engine][0]
        out["reference"] = f"{case.engine}, forward"
    for name, (tr, secs) in runs.items():
        entry: dict[str, Any] = {"mode": "forward", "success": bool(tr.success), "message": tr.message, "seconds": secs}
        if tr.success and tr.n_strides >= sol.n_strides:
            sc = score(tr, target)
            entry["scores"] = {k: v for k, v in sc.as_dict().items() if k in ("R2_T", "R2_F", "R2_D", "R2_w")}
            entry["residual_norm"] = float(np.linalg.norm(tr.residuals[: sol.n_strides][:, consistency_residuals(case.kind)]))
            if ref.success and ref.n_strides >= sol.n_strides:
                T = ref.events[: sol.n_strides, T_STRIDE:T_STRIDE + 1]
                d = (tr.events[: sol.n_strides, :N_EVENTS] - ref.events[: sol.n_strides, :N_EVENTS]) / T
                d = (d + 0.5) % 1.0 - 0.5
                entry["max_event_difference"] = float(np.max(np.abs(d)))
                entry["max_duration_difference"] = float(
                    np.max(np.abs(tr.events[: sol.n_strides, T_STRIDE] - ref.events[: sol.n_strides, T_STRIDE]) / T[:, 0]))
        out[name] = entry
    return out
