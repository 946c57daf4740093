"""Model quantities computed from states with the model's own formulas (docs/model.md sections 5-6).

These are what the analytic engine reports, evaluated on MuJoCo states: foot heights of the
rigid rest-length leg, tugline tension, and the 27 per-stride residuals. The formulas are
those of :mod:`sledmj.model.kinematics`; this module only takes a :class:`Model`.
"""

from __future__ import annotations

import numpy as np

from sledmj.model import Model
from sledmj.model import kinematics as K


def attach_offsets(model: Model) -> np.ndarray:
    """(4): signed distance along the torso from the CoM to each leg's hip or shoulder."""
    return K.Geometry.of(model).arms()


def foot_heights(model: Model, states: np.ndarray) -> np.ndarray:
    """((N x) 4) foot height ``h_i - l cos(alpha_i + theta)`` of a rest-length leg."""
    return K.foot_heights(states, K.Geometry.of(model))


def tug_distance(model: Model, states: np.ndarray) -> np.ndarray:
    """((N)) distance from the torso CoM to the load's hitch ``(x_L, H_L)``."""
    return K.tug_distance(states, K.Geometry.of(model))


def tug_tension(model: Model, states: np.ndarray) -> np.ndarray:
    """((N)) tugline tension ``k_t max(0, d - l_t)``."""
    return K.tug_tension(states, K.Geometry.of(model))


def stride_residuals(model: Model, start: np.ndarray, end: np.ndarray, event_states: np.ndarray) -> np.ndarray:
    """The 27 residuals of one stride (docs/model.md section 6, :data:`RESIDUAL_NAMES`).

    start, end: (16) states at the stride's start and end apex.
    event_states: (4 x 2 x 16) state of each leg (model order) at its touchdown and liftoff.
    """
    g = K.Geometry.of(model)
    return K.stride_residuals(start, end, K.event_foot_heights(event_states, g), g)
