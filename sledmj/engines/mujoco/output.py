"""The :class:`Trajectory` of a MuJoCo run from its recorded samples (:mod:`sledmj.engines.mujoco.run`)."""

from __future__ import annotations

import numpy as np

from sledmj.model import Trajectory
from sledmj.model.kinematics import Geometry, tug_tension
from sledmj.model.layout import ALPHA, N_EVENT_COLUMNS, N_RESIDUALS, N_STATE, PITCH

_ALPHA = np.array(ALPHA)


def trajectory_of(samples: list, events: list, residuals: list, stride_start: list, k_leg: np.ndarray, geom: Geometry,
                  failure: str, message: str, steps: int) -> Trajectory:
    """The run's output: ``samples`` are ``(t, states, slides, stance, stride, count)`` tuples, each
    ``count`` samples: ``t`` (count), states (count x 16), slides (count x 4), ``stance`` (4) the
    flags of all of them;
    ``events``/``residuals`` one row per stride (a failed stride's included); ``k_leg`` (4) the leg
    spring stiffnesses; ``failure`` the failure message or ""; ``message`` the success message."""
    counts = [s[5] for s in samples]
    t = np.concatenate([s[0] for s in samples])
    states = np.concatenate([s[1] for s in samples]).reshape(-1, N_STATE)
    spring = np.concatenate([s[2] for s in samples]).reshape(-1, 4)
    stance = np.repeat(np.array([s[3] for s in samples], dtype=bool).reshape(-1, 4), counts, axis=0)
    stride = np.repeat(np.array([s[4] for s in samples], dtype=int), counts)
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
        stride=stride,
        events=np.array(events).reshape(-1, N_EVENT_COLUMNS),
        residuals=np.array(residuals).reshape(-1, N_RESIDUALS),
        stride_start=np.array(stride_start),
        engine="mujoco",
        mode="forward",
        success=not failure,
        message=failure or message,
        rhs_evaluations=steps,
    )
