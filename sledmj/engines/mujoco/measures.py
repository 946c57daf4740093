"""Model quantities computed from states with the model's own formulas (MODEL.md sections 5-6).

These are what the analytic engine reports, evaluated on MuJoCo states: foot heights of the
rigid rest-length leg, tugline tension, and the 27 per-stride residuals.
"""

from __future__ import annotations

import numpy as np

from sledmj.model import LEGS, STATE_INDEX, Model
from sledmj.model.legs import IS_HIND

_I = STATE_INDEX
_ALPHA = np.array([_I[f"alpha_{leg}"] for leg in LEGS])
_DALPHA = np.array([_I[f"dalpha_{leg}"] for leg in LEGS])


def attach_offsets(model: Model) -> np.ndarray:
    """(4): signed distance along the torso from the CoM to each leg's hip or shoulder."""
    l_b = model.l_b()
    return np.array([-l_b if hind else 1.0 - l_b for hind in IS_HIND])


def foot_heights(model: Model, states: np.ndarray) -> np.ndarray:
    """((N x) 4) foot height ``h_i - l cos(alpha_i + theta)`` of a rest-length leg."""
    s = np.asarray(states, dtype=float)
    pitch = s[..., _I["pitch"]][..., None]
    h = s[..., _I["z"]][..., None] + attach_offsets(model) * np.sin(pitch)
    return h - model.params.value("l") * np.cos(s[..., _ALPHA] + pitch)


def tug_distance(model: Model, states: np.ndarray) -> np.ndarray:
    """((N)) distance from the torso CoM to the load's hitch ``(x_L, H_L)``."""
    s = np.asarray(states, dtype=float)
    return np.hypot(s[..., _I["x"]] - s[..., _I["x_load"]], s[..., _I["z"]] - model.params.value("H_L"))


def tug_tension(model: Model, states: np.ndarray) -> np.ndarray:
    """((N)) tugline tension ``k_t max(0, d - l_t)``."""
    p = model.params
    return p.value("k_t") * np.maximum(tug_distance(model, states) - p.value("l_t"), 0.0)


#: Residual rows 0-7: (leg index, 0 = touchdown / 1 = liftoff), MODEL.md section 6.
_FOOT_RESIDUALS = ((0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (3, 0), (2, 1), (3, 1))
_END_ENTRIES = np.array([_I[n] for n in ("dx", "z", "dz", "pitch", "dpitch")]
                        + [j for pair in zip(_ALPHA, _DALPHA) for j in pair])


def stride_residuals(model: Model, start: np.ndarray, end: np.ndarray, event_states: np.ndarray) -> np.ndarray:
    """The 27 residuals of one stride (MODEL.md section 6, :data:`RESIDUAL_NAMES`).

    start, end: (16) states at the stride's start and end apex.
    event_states: (4 x 2 x 16) state of each leg (model order) at its touchdown and liftoff.
    """
    r = np.zeros(27)
    heights = foot_heights(model, event_states)  # (4 x 2 x 4)
    for row, (leg, kind) in enumerate(_FOOT_RESIDUALS):
        r[row] = heights[leg, kind, leg]
    r[8] = end[_I["dz"]]
    r[9] = tug_tension(model, end) - tug_tension(model, start)
    r[10] = start[_I["dx_load"]] - end[_I["dx_load"]]
    # 11, 12: load height and its rate, constant here.

    def dist(s: np.ndarray) -> float:  # the authors leave H_L out of this distance
        return float(np.hypot(s[_I["x"]] - s[_I["x_load"]], s[_I["z"]]))

    r[13] = dist(start) - dist(end)
    r[14:] = start[_END_ENTRIES] - end[_END_ENTRIES]
    return r
