"""Geometry of the model written once, in numpy: attachment points, foot heights, leg angles,
stance lengths, the tugline, and the 27 stride residuals (docs/model.md sections 5-6).

Every function takes a state (16) or states (N x 16, or any ``(..., 16)``) indexed by
:mod:`sledmj.model.layout` and a :class:`Geometry` (the constants the geometry needs), and
returns one value per state. The compiled right-hand side in
:mod:`sledmj.engines.analytic.dynamics` evaluates the same formulas inside its kernels;
``tests/test_layout.py`` checks that both agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sledmj.model import layout as L
from sledmj.model.legs import IS_HIND
from sledmj.model.system import Model


@dataclass(frozen=True)
class Geometry:
    """The constants of the model's geometry (model units).

    l: leg rest length; l_b: CoM-to-hip distance (clamped, :meth:`Model.l_b`); H_L: hitch
    height of the load; k_t, l_t: tugline stiffness and rest length; k_H, k_F: hind and fore
    leg stiffness.
    """

    l: float
    l_b: float
    H_L: float
    k_t: float
    l_t: float
    k_H: float
    k_F: float

    @classmethod
    def of(cls, model: Model) -> "Geometry":
        p = model.params
        k_H, k_F = model.leg_stiffness()
        return cls(l=p.value("l"), l_b=model.l_b(), H_L=p.value("H_L"), k_t=p.value("k_t"),
                   l_t=p.value("l_t"), k_H=k_H, k_F=k_F)

    def arm(self, leg: int) -> float:
        """Signed distance along the torso from the CoM to leg ``leg``'s hip (hind) or shoulder (fore)."""
        return -self.l_b if IS_HIND[leg] else 1.0 - self.l_b

    def arms(self) -> np.ndarray:
        """(4) :meth:`arm` of every leg, model order."""
        return np.array([self.arm(i) for i in range(4)])

    def leg_stiffness(self, leg: int) -> float:
        return self.k_H if IS_HIND[leg] else self.k_F


def _s(states) -> np.ndarray:
    return np.asarray(states, dtype=float)


def attachment_point(states, geom: Geometry, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, z) of leg ``leg``'s hip or shoulder."""
    s = _s(states)
    a = geom.arm(leg)
    pitch = s[..., L.PITCH]
    return s[..., L.X] + a * np.cos(pitch), s[..., L.Z] + a * np.sin(pitch)


def attachment_height(states, geom: Geometry, leg: int) -> np.ndarray:
    """``h_i = z + s_i l_i sin(theta)``: height of leg ``leg``'s hip or shoulder."""
    s = _s(states)
    return s[..., L.Z] + geom.arm(leg) * np.sin(s[..., L.PITCH])


def leg_angle_to_vertical(states, leg: int) -> np.ndarray:
    """``psi_i = alpha_i + theta``: leg ``leg``'s angle from the vertical in the world frame."""
    s = _s(states)
    return s[..., L.ALPHA[leg]] + s[..., L.PITCH]


def foot_height(states, geom: Geometry, leg: int) -> np.ndarray:
    """Height of leg ``leg``'s foot at rest length: ``h_i - l cos(alpha_i + theta)`` (docs/model.md section 6)."""
    return attachment_height(states, geom, leg) - geom.l * np.cos(leg_angle_to_vertical(states, leg))


def foot_heights(states, geom: Geometry) -> np.ndarray:
    """((...) x 4) :func:`foot_height` of every leg, model order."""
    return np.stack([foot_height(states, geom, i) for i in range(4)], axis=-1)


def stance_length(states, geom: Geometry, leg: int) -> np.ndarray:
    """Actual length of stance leg ``leg`` (foot on the ground): ``h_i / cos(alpha_i + theta)``."""
    return attachment_height(states, geom, leg) / np.cos(leg_angle_to_vertical(states, leg))


def leg_force(states, geom: Geometry, leg: int) -> np.ndarray:
    """Force along stance leg ``leg``, ``k_i (l - L)`` (positive when compressed; not clipped)."""
    return geom.leg_stiffness(leg) * (geom.l - stance_length(states, geom, leg))


def tug_distance(states, geom: Geometry) -> np.ndarray:
    """Distance from the torso's CoM to the load's hitch ``(x_L, H_L)``."""
    s = _s(states)
    rx = s[..., L.X] - s[..., L.X_LOAD]
    rz = s[..., L.Z] - geom.H_L
    return np.sqrt(rx * rx + rz * rz)


def tug_tension(states, geom: Geometry) -> np.ndarray:
    """Tugline tension ``k_t (d - l_t)`` when taut (``d > l_t``), else 0."""
    d = tug_distance(states, geom)
    return np.where(d > geom.l_t, geom.k_t * (d - geom.l_t), 0.0)


def residual_tug_distance(states) -> np.ndarray:
    """The distance of residual ``tug_distance``: CoM to ``(x_L, 0)`` (the authors leave ``H_L`` out)."""
    s = _s(states)
    return np.hypot(s[..., L.X] - s[..., L.X_LOAD], s[..., L.Z])


def stride_residuals(y_start, y_end, foot_heights: np.ndarray, geom: Geometry) -> np.ndarray:
    """(27) residuals of one stride (docs/model.md section 6, :data:`~sledmj.model.layout.RESIDUAL_NAMES`).

    y_start, y_end: (16) states at the stride's start and end apex. foot_heights: (8) the foot
    height of each event's leg at that event, in event-table order (``BL_TD, BL_LO, FL_TD, ...``).
    """
    y0, y1 = _s(y_start), _s(y_end)
    r = np.zeros(L.N_RESIDUALS)
    r[L.FOOT_RESIDUALS] = np.asarray(foot_heights, dtype=float)[L.FOOT_EVENT]
    r[L.R_APEX_DZ] = y1[L.DZ]
    r[L.R_TENSION] = float(tug_tension(y1, geom)) - float(tug_tension(y0, geom))
    r[L.R_DX_LOAD] = y0[L.DX_LOAD] - y1[L.DX_LOAD]
    r[L.R_LOAD_HEIGHT] = 0.0  # the load height is a parameter here: always 0
    r[L.R_LOAD_DHEIGHT] = 0.0
    r[L.R_TUG_DISTANCE] = float(residual_tug_distance(y0)) - float(residual_tug_distance(y1))
    r[L.PERIODIC_RESIDUALS] = y0[L.PERIODIC_STATE] - y1[L.PERIODIC_STATE]
    return r


def event_foot_heights(event_states: np.ndarray, geom: Geometry) -> np.ndarray:
    """(8) foot height of each event's leg at that event, event-table order, from the (4 x 2 x 16)
    states of each leg (model order) at its touchdown (``[:, 0]``) and liftoff (``[:, 1]``)."""
    es = _s(event_states)
    out = np.empty(L.N_EVENTS)
    for i in range(4):
        out[L.TD[i]] = foot_height(es[i, 0], geom, i)
        out[L.LO[i]] = foot_height(es[i, 1], geom, i)
    return out
