"""Admissibility: where a prescribed stride sequence breaks the event-driven mode's rules.

A solution of the prescribed events can have ``R = 0`` and still not be what the forward mode
(and a physics engine) would do. :func:`admissibility_violations` measures how far it is from
admissible; the fitting cost can weight it (:class:`sledmj.fit.terms.CostWeights`).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from sledmj.model import Model, Trajectory
from sledmj.model.kinematics import Geometry, foot_height, leg_angle_to_vertical, stance_length
from sledmj.model.layout import DZ, LO, T_STRIDE
from sledmj.model.system import L_B_CLAMP

#: Samples per stride of the admissibility check.
ADMISSIBILITY_SAMPLES = 100
#: Violation columns per sample: one per leg, then the apex (column :data:`APEX`).
N_VIOLATIONS = 5
APEX = 4


def _geometry(geometry: Model | Mapping[str, float] | np.ndarray) -> Geometry:
    """The :class:`~sledmj.model.kinematics.Geometry` of a model, a ``{name: value}`` of every
    model parameter, or the analytic engine's constant array."""
    if isinstance(geometry, Model):
        return Geometry.of(geometry)
    if isinstance(geometry, Mapping):
        v = geometry
        k, kr = v["k"], v["k_r"]
        return Geometry(l=float(v["l"]), l_b=min(max(v["l_b"], L_B_CLAMP[0]), L_B_CLAMP[1]), H_L=float(v["H_L"]),
                        k_t=float(v["k_t"]), l_t=float(v["l_t"]), k_H=2 * k / (1 + 1 / kr), k_F=2 * k / (1 + kr))
    from sledmj.engines.analytic.dynamics import C_HL, C_KF, C_KH, C_KT, C_L, C_LB, C_LT

    c = np.asarray(geometry, dtype=float)
    return Geometry(l=c[C_L], l_b=c[C_LB], H_L=c[C_HL], k_t=c[C_KT], l_t=c[C_LT], k_H=c[C_KH], k_F=c[C_KF])


def admissibility_violations(traj: Trajectory, geometry: Model | Mapping[str, float] | np.ndarray, n_strides: int,
                             samples: int = ADMISSIBILITY_SAMPLES) -> np.ndarray:
    """Where a prescribed stride sequence breaks the event-driven (forward) mode's rules, per sample.

    Checked: a swing foot that has re-emerged ahead of the hip (docs/model.md section 5) and dips
    below the ground again before its prescribed touchdown, a stance leg longer than its rest
    length before its prescribed liftoff, or a torso already descending between the last liftoff
    and the stride-ending apex. ``traj`` needs a dense output; ``geometry`` gives the leg length
    and ``l_b`` (a :class:`Model`, ``{name: value}``, or the analytic engine's constants). Returns,
    on ``samples`` instants per stride, ``(strides * samples) x 5`` violations (4 legs, then the
    apex), raveled, 0 where admissible: the depth of the foot below ground, the stretch of the
    stance leg, the downward speed.
    """
    if traj.dense is None:
        raise ValueError("admissibility_violations needs a trajectory with dense output")
    n = n_strides
    u = (np.arange(samples) + 0.5) / samples
    times = np.concatenate([traj.stride_start[k] + u * traj.events[k, T_STRIDE] for k in range(n)])
    y = traj.dense(times)
    st = traj.dense.stance(times)
    geom = _geometry(geometry)
    l = geom.l
    out = np.zeros((times.size, N_VIOLATIONS))
    idx = np.arange(times.size)
    for i in range(4):
        psi = leg_angle_to_vertical(y, i)
        h = foot_height(y, geom, i)
        stance = st[:, i]
        with np.errstate(divide="ignore", invalid="ignore"):
            length = stance_length(y, geom, i)
        out[:, i] = np.where(stance, np.maximum(length - l, 0.0), 0.0)
        swing = ~stance
        start = swing & np.concatenate([[True], stance[:-1]])  # first sample of each swing run
        run_start = np.maximum.accumulate(np.where(start, idx, 0))
        armed_at = np.maximum.accumulate(np.where(swing & (psi > 0) & (h > 0), idx, -1))
        last = swing & np.concatenate([stance[1:], [False]])  # the sample just before a touchdown
        armed = swing & (armed_at >= run_start) & ~last
        out[:, i] += np.where(armed, np.maximum(-h, 0.0), 0.0)
    for k in range(n):
        sl = slice(k * samples, (k + 1) * samples)
        T = traj.events[k, T_STRIDE]
        lo = np.mod(traj.events[k, list(LO)], T).max()
        tk = u * T
        after = (tk > lo) & (np.arange(samples) < samples - 1)
        out[sl, APEX] = np.where(after, np.maximum(-y[sl, DZ], 0.0), 0.0)
    out[~np.isfinite(out)] = 1.0
    return out.ravel()
