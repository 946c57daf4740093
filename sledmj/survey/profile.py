"""Profile likelihood of a window's hind (``LH - RH``) or fore (``LF - RF``) ``Delta k_swing`` contrast.

For each value ``c`` on a grid the window's fit is rerun from its optimum with the contrast held
at ``c`` by one more residual row, ``sqrt(w) (contrast(x) - c)`` with ``w = 1e6`` (what
``FitProblem``'s ties, one source plus an offset, cannot express: the contrast is a difference of
four swing stiffnesses, so this module wraps the problem instead of changing it). The profile is
``D(c) = (C(c) - C_min) / (f s^2)`` with the window's residual variance ``s^2`` and AR(1)
inflation ``f`` (:mod:`sledmj.survey.uncertainty`): ``-2 log`` of the likelihood ratio, whose 95 %
interval is ``D <= 3.84``. A profile that stays under 3.84 over the grid says the data do not
bound the contrast there.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from sledmj.fit.problem import FitProblem
from sledmj.model import LEGS
from sledmj.model.legs import LIMB_TO_LEG
from sledmj.survey.uncertainty import boundary_definitions

PAIRS = {"hind": ("LH", "RH"), "fore": ("LF", "RF")}
HOLD_WEIGHT = 1e6
CHI2_95 = 3.841458820694124


class HeldContrast(FitProblem):
    """A :class:`FitProblem` with one more residual row holding a pair contrast at ``value``."""

    def __init__(self, base: FitProblem, gradient: np.ndarray, value: float, weight: float = HOLD_WEIGHT):
        super().__init__(base.space, base.model, base.target, base.weights, kind=base.kind, mode=base.mode,
                         engine=base.engine, ties=dict(base.ties), derivatives=base.derivatives)
        self.g = np.asarray(gradient, dtype=float)
        self.c0 = float(value)
        self.w = float(weight)
        self.offset = 0.0  # contrast(x) = g . x + offset (set by :func:`profile`)

    def _held(self, x: np.ndarray) -> float:
        return math.sqrt(self.w) * (float(self.g @ np.asarray(x, dtype=float)) + self.offset - self.c0)

    def residuals(self, x, *, residual_weight=None):
        return np.append(super().residuals(x, residual_weight=residual_weight), self._held(x))

    def evaluate(self, x, *, residual_weight=None):
        ev = super().evaluate(x, residual_weight=residual_weight)
        h = self._held(x)
        return replace(ev, cost=ev.cost + h * h)

    def jacobian(self, x, r0=None, *, residual_weight=None, step=1e-6, consistency_only=False):
        if consistency_only:
            return super().jacobian(x, r0, residual_weight=residual_weight, step=step, consistency_only=True)
        r, J = super().jacobian(x, None, residual_weight=residual_weight, step=step)
        if r.size == self.layout.size + 1:  # differenced through :meth:`residuals`: the row is already in
            return r, J
        return np.append(r, self._held(x)), np.vstack([J, math.sqrt(self.w) * self.g])

    def with_engine(self, engine):
        p = HeldContrast(super().with_engine(engine), self.g, self.c0, self.w)
        p.offset = self.offset
        return p


def contrast_gradient(problem: FitProblem, pair: str, boundary: int) -> tuple[np.ndarray, float]:
    """``(g, offset)`` with ``contrast(x) = g . x + offset`` in the scaled decision vector."""
    after, before = boundary_definitions(problem.n_strides)[boundary]
    p, q = PAIRS[pair]
    idx = {n: i for i, n in enumerate(problem.names)}
    g = np.zeros(problem.n)
    offset = 0.0
    for limb, sign in ((p, 1.0), (q, -1.0)):
        leg = LIMB_TO_LEG[limb]
        for name, s2 in ((after(leg), 1.0), (before(leg), -1.0)):
            if name in idx:
                g[idx[name]] += sign * s2 * problem.scale[idx[name]]
            else:
                offset += sign * s2 * problem.space[name].value
    assert set(LEGS) >= {LIMB_TO_LEG[p], LIMB_TO_LEG[q]}
    return g, offset


def profile(problem: FitProblem, x: np.ndarray, pair: str, boundary: int, *, s2: float, inflation: float,
            offsets: np.ndarray | None = None, settings=None) -> dict[str, Any]:
    """The profile of ``pair``'s contrast at ``boundary`` around the optimum ``x`` (module docstring).

    ``offsets``: the grid, relative to the optimum's contrast (default -20 .. +20 in steps of 5);
    ``settings``: the refits' :class:`~sledmj.fit.fitter.OptimizerSettings` (default: one stage
    at the problem's residual weight, 15 Levenberg-Marquardt iterations, no projection).
    """
    from sledmj.fit.fitter import Fitter, OptimizerSettings

    x = np.asarray(x, dtype=float)
    g, off = contrast_gradient(problem, pair, boundary)
    c_hat = float(g @ x) + off
    c_min = problem.cost(x)
    grid = np.arange(-20.0, 20.1, 5.0) if offsets is None else np.asarray(offsets, dtype=float)
    st = settings or OptimizerSettings(penalties=(problem.weights.residual,), restarts=0, lm_restarts=0,
                                       lm_iterations=15, max_evaluations=1500, max_run_evaluations=1500,
                                       project=False, method="lm")
    rows = []
    for d in grid:
        held = HeldContrast(problem, g, c_hat + d)
        held.offset = off
        res = Fitter(held, st, progress=False).run(x, resume=False)
        xc = res.x
        cost = problem.cost(xc)
        reached = float(g @ xc) + off
        rows.append({"offset": float(d), "contrast": reached, "cost": cost,
                     "D": (cost - c_min) / (inflation * s2), "R2_w": res.evaluation.scores.R2_w})
    # the refits may go below the survey's optimum (its runs stop at an iteration limit): the
    # profile's minimum is the lowest cost found
    c_low = min([c_min] + [r["cost"] for r in rows])
    for r in rows:
        r["D"] = (r["cost"] - c_low) / (inflation * s2)
    inside = [r["contrast"] for r in rows if r["D"] <= CHI2_95]
    bounded = bool(rows) and rows[0]["D"] > CHI2_95 and rows[-1]["D"] > CHI2_95
    return {"pair": pair, "boundary": boundary, "estimate": c_hat, "cost_min": c_low, "cost_fit": c_min, "rows": rows,
            "interval": [min(inside), max(inside)] if inside and bounded else None, "bounded_by_grid": bounded,
            "rule": f"D = (C - C_min) / (f s^2) <= {CHI2_95:.2f} (95 %); interval null unless both grid ends exceed it"}


#: The first hind and first fore foot down of each gallop (docs/model.md section 2).
FIRST_DOWN = {"TranL": ("RH", "RF"), "TranR": ("LH", "LF"), "RotL": ("RH", "LF"), "RotR": ("LH", "RF")}

#: Offsets of the profile grid from the estimate (swing-stiffness units).
OFFSETS = (-10.0, -5.0, -2.5, 0.0, 2.5, 5.0, 10.0)


def swapped_pairs(transition: str) -> list[str]:
    """The pairs whose touchdown order swaps at ``"A->B"`` (``["hind"]``, ``["fore"]``, both or none)."""
    a, b = transition.split("->")
    return [pair for k, pair in enumerate(("hind", "fore")) if FIRST_DOWN[a][k] != FIRST_DOWN[b][k]]


def profile_task(window: dict[str, Any], start: dict[str, Any], settings: dict[str, Any], seed: int) -> dict[str, Any]:
    """A Dask task (:func:`sledmj.survey.run.run_survey`'s signature): the profile of
    ``start["pair"]`` for the fitted window ``start["result"]`` (a window's result dict)."""
    import time

    from sledmj.atomic import json_safe
    from sledmj.fit.terms import CostWeights
    from sledmj.survey.task import SurveySettings, _solution_from_json
    from sledmj.survey.windows import Window

    t0 = time.perf_counter()
    res, pair = start["result"], start["pair"]
    w = Window.from_json(window)
    st = SurveySettings.from_dict(res["settings"])
    sol = _solution_from_json(res["solution"])
    weights = CostWeights(timing=st.timing, force=st.force, duration=st.duration, residual=st.penalties[-1],
                          admissibility=st.admissibility, order=st.order)
    p = FitProblem.from_solution(sol, w.target(), weights, kind="transition")
    u = res["uncertainty"]
    pr = profile(p, p.x0(), pair, int(res["boundary"]), s2=u["s2"], inflation=u["inflation"],
                 offsets=np.asarray(settings.get("offsets", OFFSETS), dtype=float))
    return json_safe({"key": start["key"], "window": res["key"], "transition": res["transition"],
                      "recording": res["recording"], "boundary_stride": res["boundary_stride"], **pr,
                      "seconds": time.perf_counter() - t0})
