"""The chain rule from an engine's exact stride derivatives to a scaled decision vector.

An engine's ``Jacobians`` (:func:`sledmj.engines.base.jacobians`) differentiate with respect to
the initial state (16 columns), every named model parameter (``param_names``) and, in
prescribed mode, every schedule entry (``event_names``: 9 per stride). A solver's unknowns are a
subset of those, named as in :mod:`sledmj.model.decision` (``k``, ``state.dx``,
``event.0.BL_TD``), divided by their scales, and clipped into their bounds
(:meth:`~sledmj.model.decision.DecisionMap.arrays`). :class:`DecisionChain` is the constant
matrix ``G`` with ``d(.)/dx = [d/dy0 | d/dp | d/dtau] G``:

* column ``j`` of ``G`` holds ``scale_j`` in the row of its own name;
* a tied parameter (``dep = src + offset``, :class:`sledmj.fit.problem.FitProblem`) adds its
  row to the column of ``src``;
* an entry outside its bounds is clipped, so its column is 0 there (:meth:`mask`; on a bound
  the derivative is the one from inside).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from sledmj.engines.analytic import sensitivity_core as _sc
from sledmj.model.legs import SCHEDULE_COLUMNS
from sledmj.model.state import STATE_NAMES

N_STATE = 16

#: Sensitivity statuses (STEP_TOO_SMALL, NO_EVENT, DEGENERATE of
#: :mod:`sledmj.engines.analytic.sensitivity_core`) of a stride that did not complete: its numbers
#: are no derivatives (callers difference that point instead). The others (a simultaneous or
#: grazing event, a liftoff at the apex) give a one-sided derivative, which the solvers use.
FAILED_STATUS = (_sc.STEP_TOO_SMALL, _sc.NO_EVENT, _sc.DEGENERATE)


class DecisionChain:
    """``G`` ((16 + P + 9 strides) x n): exact stride derivatives -> scaled decision columns.

    ``names``, ``scale``: the decision vector's entries and scales; ``param_names``: the
    engine's parameter columns (the prepared model's parameters, in order); ``strides``: the
    strides simulated (their event columns); ``ties``: ``{dep: src}`` of tied parameters.
    """

    def __init__(self, names: Sequence[str], scale: np.ndarray, param_names: Sequence[str], strides: int, *,
                 prescribed: bool = True, ties: Mapping[str, str] | None = None):
        self.names = tuple(names)
        self.param_names = tuple(param_names)
        self.strides = int(strides)
        P = len(self.param_names)
        self.n_tau = 9 * self.strides if prescribed else 0
        self.n_global = N_STATE + P + self.n_tau
        pcol = {n: N_STATE + j for j, n in enumerate(self.param_names)}
        G = np.zeros((self.n_global, len(self.names)))
        for j, (name, s) in enumerate(zip(self.names, np.asarray(scale, dtype=float))):
            if name.startswith("state."):
                G[STATE_NAMES.index(name[6:]), j] = s
            elif name.startswith("event."):
                if not prescribed:
                    raise ValueError(f"{name}: event times are decision variables only in the prescribed mode")
                _, k, col = name.split(".")
                G[N_STATE + P + 9 * int(k) + SCHEDULE_COLUMNS.index(col), j] = s
            else:
                if name not in pcol:
                    raise ValueError(f"decision entry {name!r} is not a parameter of the engine's model")
                G[pcol[name], j] = s
        for dep, src in (ties or {}).items():
            if src in self.names:
                G[pcol[dep], self.names.index(src)] += G[pcol[src], self.names.index(src)]
        self.G = G
        self.P = P

    def global_matrix(self, d_dy0: np.ndarray, d_dp: np.ndarray, d_dtau: np.ndarray | None = None) -> np.ndarray:
        """``[d_dy0 | d_dp | d_dtau]`` (rows x (16 + P + n_tau))."""
        parts = [np.asarray(d_dy0), np.asarray(d_dp)]
        if self.n_tau:
            parts.append(np.asarray(d_dtau)[:, : self.n_tau])
        return np.hstack(parts)

    def apply(self, d_dy0: np.ndarray, d_dp: np.ndarray, d_dtau: np.ndarray | None = None) -> np.ndarray:
        """The derivative with respect to the scaled decision vector (rows x n)."""
        return self.global_matrix(d_dy0, d_dp, d_dtau) @ self.G

    def event_rows(self) -> np.ndarray:
        """(9 strides x n): the derivative of each schedule entry (strides x 9, raveled) itself."""
        return self.G[N_STATE + self.P: N_STATE + self.P + self.n_tau]

    @staticmethod
    def mask(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """1 where the (scaled) entry lies within its bounds, 0 where clipping holds it."""
        x = np.asarray(x, dtype=float)
        return ((x >= lower) & (x <= upper)).astype(float)


def residual_jacobian(jac, chain: DecisionChain, rows: np.ndarray | None = None) -> np.ndarray:
    """``d residuals[rows] / dx`` from an engine's ``Jacobians`` (all 27 per stride without ``rows``)."""
    J = chain.apply(jac.dres_dy0, jac.dres_dp, jac.dres_dtau)
    return J if rows is None else J[rows]
