"""Sensitivity of a transition fit to each leg's Delta k_swing (docs/model.md section 7).

For each leg, ``Delta k_swing`` (the paper's: ``k_swing_<leg>_0 - k_pre_<leg>``, see
:func:`sledmj.model.parameters.delta_k_swing`) is scaled by ``1 + p`` for ``p`` from -5 % to
+5 % (41 points by default) by moving ``k_swing_<leg>_0``, everything else held at the fit. At
each point the fit's own cost is evaluated (the objective it minimised: template terms plus
``w_r |R|^2``), together with its template part and ``|R|``. Reported per leg: the absolute
and relative cost change, whether the fitted point is the lowest of the scan (a local minimum
along that direction; also checked at +-0.1 %), and the ranking of the legs by the largest
cost change at the ends of the scan.

Held event times make that scan dominated by ``w_r |R|^2``: a 5 % change of a swing stiffness
moves the foot off its prescribed touchdown, so the cost rises by orders of magnitude whatever
the leg. :func:`consistent_sensitivity` asks the physical question instead: with that leg's
Delta k_swing changed, and the event times of both strides re-solved so that the sequence is
consistent again (``|R| <= 1e-6``, a projection on the event times alone: 18 unknowns for the
18 event residuals), how much worse does the motion fit the template (the template terms of
the cost, without the residual penalty)?
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from sledmj.atomic import json_safe
from sledmj.fit.problem import FitProblem
from sledmj.fit.fitter import project
from sledmj.model import LEGS
from sledmj.model.legs import LEG_TO_LIMB
from sledmj.model.parameters import k_pre_name, k_swing_name

DEFAULT_PERCENT = tuple(np.linspace(-5.0, 5.0, 41))
#: Points of the consistent scan (each needs a projection, ~100 simulations).
CONSISTENT_PERCENT = tuple(np.linspace(-5.0, 5.0, 41))
FINE_PERCENT = 0.1


def _swing_changes(problem: FitProblem, values: dict[str, float], limbs: Sequence[str]):
    """``(limb, k_swing_<leg>_0 name, k_pre, Delta k_swing)`` of each limb whose swing stiffness varies."""
    limb_leg = {LEG_TO_LIMB[leg]: leg for leg in LEGS}
    for limb in limbs:
        leg = limb_leg[limb]
        name = k_swing_name(leg, 0)
        if name in problem.names:
            kpre = values[k_pre_name(leg)]
            yield limb, name, kpre, values[name] - kpre


def sensitivity(problem: FitProblem, x: np.ndarray, *, percent: Sequence[float] = DEFAULT_PERCENT,
                limbs: Sequence[str] = ("LH", "LF", "RF", "RH")) -> dict[str, Any]:
    """The scan described in the module docstring, as a JSON-ready dict.

    Keys: ``percent``; ``cost0`` (the fitted cost), ``template_cost0``; ``legs[limb]`` with
    ``delta``, ``cost``, ``template_cost``, ``residual_norm``, ``cost_change``,
    ``relative_change``, ``local_minimum``, ``end_change`` (largest |cost change| at +-5 %);
    ``ranking`` (limbs, most sensitive first).
    """
    x = np.asarray(x, dtype=float)
    pct = np.asarray(percent, dtype=float)
    if pct.size < 3 or not np.any(pct == 0.0):
        raise ValueError("percent needs at least 3 points including 0")
    values = {**{n: p.value for n, p in problem.space.items()}, **problem.decision_values(x)}
    ev0 = problem.evaluate(x)
    c0 = ev0.cost
    t0 = c0 - ev0.terms.get("residual", 0.0)
    out: dict[str, Any] = {"percent": pct.tolist(), "cost0": c0, "template_cost0": t0, "legs": {},
                           "definition": "Delta k_swing = k_swing_<leg>_0 - k_pre_<leg>, scaled by 1 + p; "
                                         "cost = the fit's objective (template terms + w_r |R|^2), all else held"}
    for limb, name, kpre, delta in _swing_changes(problem, values, limbs):
        j = problem.names.index(name)
        costs, tcosts, rnorms = [], [], []

        def at(p: float) -> tuple[float, float, float]:
            xp = x.copy()
            xp[j] = (kpre + delta * (1.0 + p / 100.0)) / problem.scale[j]
            ev = problem.evaluate(xp)
            return ev.cost, ev.cost - ev.terms.get("residual", 0.0), ev.consistency_norm

        for p in pct:
            c, tc, rn = (c0, t0, ev0.consistency_norm) if p == 0.0 else at(float(p))
            costs.append(c)
            tcosts.append(tc)
            rnorms.append(rn)
        costs_a = np.asarray(costs)
        fine = [at(-FINE_PERCENT)[0], at(FINE_PERCENT)[0]]
        local = bool(np.all(costs_a >= c0 - 1e-12 * abs(c0)) and min(fine) >= c0 - 1e-12 * abs(c0))
        change = costs_a - c0
        out["legs"][limb] = {
            "parameter": name, "k_pre": kpre, "delta": delta, "cost": costs, "template_cost": tcosts,
            "residual_norm": rnorms, "cost_change": change.tolist(),
            "relative_change": (change / c0 if c0 > 0 else change).tolist(),
            "local_minimum": local, "fine_cost": fine,
            "end_change": float(max(abs(change[0]), abs(change[-1]))),
        }
    out["ranking"] = sorted(out["legs"], key=lambda l: -out["legs"][l]["end_change"])
    return out


def consistent_sensitivity(problem: FitProblem, x: np.ndarray, *, percent: Sequence[float] = CONSISTENT_PERCENT,
                           limbs: Sequence[str] = ("LH", "LF", "RF", "RH"), tol: float = 1e-6) -> dict[str, Any]:
    """The scan of :func:`sensitivity` with the event times re-solved at every point (module docstring).

    Keys as :func:`sensitivity` (``cost`` is the template cost here), plus per leg
    ``projected`` (whether each point reached ``|R| <= tol``); points that did not are ``None``
    and left out of the minimum check and the ranking.
    """
    x = np.asarray(x, dtype=float)
    pct = np.asarray(percent, dtype=float)
    if pct.size < 3 or not np.any(pct == 0.0):
        raise ValueError("percent needs at least 3 points including 0")
    values = {**{n: p.value for n, p in problem.space.items()}, **problem.decision_values(x)}
    events = [n for n in problem.space if n.startswith("event.")]

    def template_cost(vals: dict[str, float]) -> tuple[float | None, float]:
        space = problem.space.with_values(vals).with_vary(list(problem.space), False).with_vary(events, True)
        sub = FitProblem(space, problem.model, problem.target, problem.weights, kind=problem.kind, mode=problem.mode,
                         engine=problem.engine, ties=problem.ties)
        pr = project(sub, sub.x0(), tol=tol)
        ev = sub.evaluate(pr.x)
        ok = pr.norm_after <= tol and np.isfinite(ev.cost)
        return (ev.cost - ev.terms.get("residual", 0.0)) if ok else None, pr.norm_after

    c0, _ = template_cost(values)
    out: dict[str, Any] = {"percent": pct.tolist(), "template_cost0": c0, "legs": {},
                           "definition": "Delta k_swing = k_swing_<leg>_0 - k_pre_<leg>, scaled by 1 + p; event times "
                                         "of both strides re-solved to |R| <= 1e-6; cost = the template terms"}
    if c0 is None:
        out["message"] = "the fitted point itself could not be projected"
        return out
    for limb, name, kpre, delta in _swing_changes(problem, values, limbs):
        costs: list[float | None] = []
        norms: list[float] = []
        for p in pct:
            if p == 0.0:
                costs.append(c0)
                norms.append(0.0)
                continue
            c, rn = template_cost({**values, name: kpre + delta * (1.0 + p / 100.0)})
            costs.append(c)
            norms.append(rn)
        ok = np.array([c is not None for c in costs])
        ca = np.array([c if c is not None else np.nan for c in costs])
        change = ca - c0
        ends = [v for v in (change[0], change[-1]) if np.isfinite(v)]
        out["legs"][limb] = {
            "parameter": name, "k_pre": kpre, "delta": delta, "cost": costs, "residual_norm": norms,
            "projected": ok.tolist(),
            "cost_change": [float(v) if np.isfinite(v) else None for v in change],
            "relative_change": [float(v / c0) if np.isfinite(v) and c0 > 0 else None for v in change],
            "local_minimum": bool(np.all(ca[ok] >= c0 - 1e-12 * abs(c0))),
            "end_change": float(max(abs(v) for v in ends)) if ends else None,
        }
    ranked = [l for l in out["legs"] if out["legs"][l]["end_change"] is not None]
    out["ranking"] = sorted(ranked, key=lambda l: -out["legs"][l]["end_change"])
    return out


def sensitivity_scans(problem: FitProblem, x: np.ndarray) -> dict[str, Any]:
    """Both Delta k_swing scans of a transition fit (:mod:`sledmj.fit.sensitivity`), JSON-ready.

    The held-events scan at the top level, the scan with re-solved events under ``consistent``;
    a scan that fails is recorded as ``{"error": ...}`` (it must not lose the fit).
    """
    try:
        out = sensitivity(problem, x)
    except Exception as exc:
        out = {"error": f"{type(exc).__name__}: {exc}"}
    try:
        out["consistent"] = consistent_sensitivity(problem, x)
    except Exception as exc:
        out["consistent"] = {"error": f"{type(exc).__name__}: {exc}"}
    return json_safe(out)
