"""The exact full-state Jacobian of one forward-mode stride, for :func:`sledmj.stability.floquet`."""

from __future__ import annotations

import numpy as np

from sledmj.model import Model, State
from sledmj.stability.floquet import ReturnMapError


def forward_state_jacobian(model: Model, state0: State, *, rtol: float = 1e-12, atol: float = 1e-12) -> np.ndarray:
    """``d y_end / d y0`` (16 x 16) of one event-driven stride from the apex ``state0``.

    From the analytic engine's forward-mode sensitivities: saltation at every touchdown and
    liftoff, and the stride end (the apex) moving with the start (``docs/derivatives.md``).
    """
    from sledmj.engines.analytic.sensitivity import stride_jacobians

    jac = stride_jacobians(model, state0, 1, None, rtol=rtol, atol=atol)
    if jac.status != 0:
        raise ReturnMapError(jac.message)
    return np.asarray(jac.dy_end_dy0)
