"""The state and its exact derivatives at sample times of prescribed strides (for the fit's sampled terms).

The admissibility and friction terms of the fitting cost (:mod:`sledmj.fit.admissibility`) are
functions of the state at sample times. The analytic engine gives the state, its rate ``f(y)``
and its sensitivity at fixed time on a grid from its own sensitivity loop
(:func:`~sledmj.engines.analytic.sensitivity.stride_jacobians` with ``states_on_grid``; the grid
adds no steps; docs/derivatives.md, "the fit's sampled terms"); this module asks it for them at
the fit's integrator settings and packs them as :class:`SampleStates`.

A time exactly at an event is taken before its jump (the left limit), as the engine's residuals.
Columns of the returned derivatives: ``[y0 | p | tau]`` as :class:`~sledmj.engines.analytic.sensitivity.Jacobians`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from sledmj.engines.analytic.sensitivity import stride_jacobians
from sledmj.model import Model, Schedule, State


@dataclass(frozen=True)
class SampleStates:
    """The state at sample times of a prescribed stride sequence, with its exact derivatives.

    ``times`` (m,) absolute [sqrt(l0/g)]; ``y`` (m x 16) the state (left limit at an event);
    ``rate`` (m x 16) its time derivative ``f(y)`` there; ``dy`` (m x 16 x G) ``dy(t)/d[y0 | p |
    tau]`` at fixed ``t``; ``c`` the engine's constants and ``dc_dp`` (N_CONST x P) their
    derivatives with respect to ``param_names``; ``status`` 0 when every number is a derivative
    (the engine's status codes, :mod:`sledmj.engines.analytic.sensitivity_core`).
    """

    times: np.ndarray
    y: np.ndarray
    rate: np.ndarray
    dy: np.ndarray
    c: np.ndarray
    dc_dp: np.ndarray
    param_names: tuple[str, ...]
    status: int


def sample_states(model: Model, values: Mapping[str, float], state0: np.ndarray, strides: int, table: np.ndarray,
                  times: np.ndarray, *, rtol: float = 1e-10, atol: float = 1e-10, max_step: float = 0.05) -> SampleStates:
    """:class:`SampleStates` at absolute ``times`` (any order) of ``strides`` prescribed strides of
    ``table`` from ``state0``, with ``model``'s options and parameter order and the ``values``
    given; integrator settings as the analytic engine's (pass its ``rtol``, ``atol``, ``max_step``)."""
    full = Model(model.params.with_values(dict(values)), model.options)
    t_in = np.asarray(times, dtype=float).reshape(-1)
    jj = stride_jacobians(full, State(np.asarray(state0, dtype=float)), strides,
                          Schedule.from_array(np.asarray(table, dtype=float)[:strides]), rtol=rtol, atol=atol,
                          max_step=max_step, grid=t_in, states_on_grid=True)
    dy = np.concatenate([jj.dgrid_state_dy0, jj.dgrid_state_dp, jj.dgrid_state_dtau], axis=2)
    return SampleStates(t_in, jj.grid_state, jj.grid_rate, dy, jj.constants, jj.dconstants_dp, jj.param_names,
                        int(jj.status))
