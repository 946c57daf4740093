"""The periodic orbit nearest a template: ``min |timing - template|^2 + prox^2 |x - x_ref|^2  s.t.  R = 0``.

``method="sqp"`` of :func:`sledmj.solvers.periodic.solve_periodic_once`, on the functions of
:func:`sledmj.solvers.periodic.periodic_functions` (exact Jacobians), solved by
:func:`sledmj.solvers.sqp.nearest_on_manifold`:

* the objective is the homotopy's template terms (weight 1: event times as stride fractions,
  the stride time relative to the template's) and a proximal term ``prox (x - x_ref)`` in the
  scaled decision vector, ``x_ref`` the built guess by default. Without it the minimiser is not
  isolated: the template terms restricted to the periodic manifold have a direction they do not
  see at all and two they barely see (singular values ~1e-3 against ~3e-2 on the homotopy's
  orbits, docs/performance.md), so Gauss-Newton creeps along them and the end point depends on
  the path. ``prox`` (default 1e-2) makes it unique near the template;
* every leg's stance must keep at least ``duty_floor`` (default 0.5) of the template's duty
  factor, the same floor :func:`~sledmj.solvers.periodic.solve_periodic_once` judges a
  degenerate stance by: without it, descents from the direct Newton point collapse a stance;
* the start is the direct exact Newton point (minimum-norm steps on ``R`` from ``pf.x0``)
  unless ``start`` is given (e.g. the homotopy's orbit).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from sledmj.model.layout import LO, N_EVENTS, T_STRIDE, TD
from sledmj.model.legs import MODEL_FROM_ANAT, SCHEDULE_COLUMNS
from sledmj.solvers.sqp import SqpResult, nearest_on_manifold
from sledmj.solvers.steps import newton_min_norm


def stance_floor(pf, target: Sequence[float], duration: float, duty_floor: float):
    """``ineq(x) -> (c, C)``: each leg's stance time less ``duty_floor`` times the template's duty
    factor times the stride time, over the template's stride time (>= 0 is allowed), and its
    Jacobian in the scaled decision vector of ``pf``."""
    target = np.asarray(target, dtype=float)
    duty = np.array([np.mod(target[MODEL_FROM_ANAT[LO[i]]] - target[MODEL_FROM_ANAT[TD[i]]], 1.0) for i in range(4)])
    names = list(pf.dmap.names)
    col = {}
    for k in (*TD, *LO, T_STRIDE):
        key = f"event.0.{SCHEDULE_COLUMNS[k]}"
        col[k] = names.index(key) if key in names else None
    scale = np.asarray(pf.dmap.scale, dtype=float)
    lower, upper = np.asarray(pf.dmap.lower), np.asarray(pf.dmap.upper)
    assert N_EVENTS == 8

    def ineq(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        row = pf.dmap.arrays(x)[2][0]
        T = row[T_STRIDE]
        inside = ((np.asarray(x) * scale >= lower) & (np.asarray(x) * scale <= upper)).astype(float)
        c = np.empty(4)
        C = np.zeros((4, x.size))
        for i in range(4):
            gap = row[LO[i]] - row[TD[i]]
            c[i] = (np.mod(gap, T) - duty_floor * duty[i] * T) / duration
            for k, d in ((LO[i], 1.0), (TD[i], -1.0), (T_STRIDE, -np.floor(gap / T) - duty_floor * duty[i])):
                if col[k] is not None:
                    C[i, col[k]] += d * scale[col[k]] * inside[col[k]] / duration
        return c, C

    return ineq


def sqp_periodic(pf, target: Sequence[float], duration: float, *, tol: float, max_iter: int = 30,
                 prox: float = 1e-2, x_ref: np.ndarray | None = None, start: np.ndarray | None = None,
                 duty_floor: float = 0.5) -> tuple[np.ndarray, list[float], SqpResult]:
    """The orbit nearest the template on the functions ``pf`` (module doc). Returns the point, the
    history of ``|R|`` (after the start, after the SQP) and the SQP's result."""
    if pf.jac is None:
        raise ValueError("method='sqp' needs exact Jacobians (jacobian='exact' and an engine with derivatives)")
    if start is None:
        nw = newton_min_norm(pf.resid, pf.x0, pf.lo, pf.hi, tol=0.3 * tol, max_iter=40, jac=pf.jac)
        x0, f0 = nw.x, nw.fun
    else:
        x0, f0 = np.asarray(start, dtype=float), None
    ref = np.array(pf.x0 if x_ref is None else x_ref, dtype=float)
    eye = prox * np.eye(ref.size)

    def obj(z: np.ndarray) -> np.ndarray:
        return np.concatenate([pf.template_terms(z, 1.0), prox * (z - ref)])

    def obj_jac(z: np.ndarray) -> np.ndarray:
        return np.vstack([pf.template_jac(z, 1.0), eye])

    history = [float(np.linalg.norm(f0))] if f0 is not None else []
    res = nearest_on_manifold(pf.resid, pf.jac, obj, obj_jac, x0, pf.lo, pf.hi, tol=0.3 * tol, max_iter=max_iter,
                              f0=f0, ineq=stance_floor(pf, target, duration, duty_floor))
    history.append(float(np.linalg.norm(res.fun)))
    return res.x, history, res
