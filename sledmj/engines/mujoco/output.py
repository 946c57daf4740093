"""The :class:`Trajectory` of a MuJoCo run from its recorded samples (:mod:`sledmj.engines.mujoco.run`)."""

from __future__ import annotations

import numpy as np

from sledmj.model import Trajectory
from sledmj.model.kinematics import Geometry, tug_tension
from sledmj.model.layout import ALPHA, N_EVENT_COLUMNS, N_RESIDUALS, N_STATE, PITCH

_ALPHA = np.array(ALPHA)


def trajectory_of(samples: list, events: list, residuals: list, stride_start: list, k_leg: np.ndarray, geom: Geometry,
                  failure: str, message: str, steps: int) -> Trajectory:
    """The run's output: ``samples`` are ``(t, state (16), slides (4), stance (4), stride)`` tuples;
    ``events``/``residuals`` one row per stride (a failed stride's included); ``k_leg`` (4) the leg
    spring stiffnesses; ``failure`` the failure message or ""; ``message`` the success message."""
    t = np.array([s[0] for s in samples])
    states = np.array([s[1] for s in samples]).reshape(-1, N_STATE)
    spring = np.array([s[2] for s in samples]).reshape(-1, 4)
    stance = np.array([s[3] for s in samples], dtype=bool).reshape(-1, 4)
    # a stance leg's ground reaction is its spring force along the leg (exact for a massless
    # foot, O(m_foot) here); a swinging leg carries none
    leg_force = -k_leg * spring * stance
    psi = states[:, [PITCH]] + states[:, _ALPHA]
    grf = leg_force[..., None] * np.stack([-np.sin(psi), np.cos(psi)], axis=-1)
    return Trajectory(
        t=t,
        states=states,
        tug_force=tug_tension(states, geom),
        leg_force=leg_force,
        grf=grf,
        stance=stance,
        stride=np.array([s[4] for s in samples], dtype=int),
        events=np.array(events).reshape(-1, N_EVENT_COLUMNS),
        residuals=np.array(residuals).reshape(-1, N_RESIDUALS),
        stride_start=np.array(stride_start),
        engine="mujoco",
        mode="forward",
        success=not failure,
        message=failure or message,
        rhs_evaluations=steps,
    )
