"""Compiled per-block helpers of a MuJoCo run (:mod:`sledmj.engines.mujoco.run`): what the engine
computes on every native block besides the event scan (:func:`~sledmj.engines.mujoco.events.scan_rows`).

Each does in one compiled call what the run did with several numpy expressions per block (the
event signals of one row, the failure checks, the sample rows, the authors'-swing foot forces),
with the same floating-point operations in the same order, so that a run's numbers do not change
(``python -m sledmj.validate --no-convergence --json`` before and after: docs/mujoco-model.md
section 4, "Where the time goes").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: :func:`check_rows` results.
CHECK_OK, CHECK_NONFINITE, CHECK_FELL, CHECK_LIMIT = 0, 1, 2, 3


@njit(cache=True)
def row_signals(row, q_z, q_pitch, q_swing, q_spring, v_z, offsets, l, out_h, out_s):
    """The event signals of one FULLPHYSICS row (as :meth:`_Run.signals` and the compiled scan
    compute them): foot-centre heights into ``out_h`` (4), slides ``q / l`` into ``out_s`` (4);
    returns the torso's vertical velocity."""
    pitch = row[q_pitch]
    for i in range(4):
        psi = pitch + row[q_swing[i]]
        q = row[q_spring[i]]
        out_h[i] = row[q_z] + offsets[i] * math.sin(pitch) - (l + q) * math.cos(psi)
        out_s[i] = q / l
    return row[v_z]


@njit(cache=True)
def check_rows(rows, last, q_z, spring_cols, z_floor, spring_floor):
    """Failure of rows ``0..last`` (``_Run.check``): :data:`CHECK_NONFINITE` if row ``last`` has a
    non-finite entry, :data:`CHECK_FELL` if the torso height went below ``z_floor``,
    :data:`CHECK_LIMIT` if a slide went below ``spring_floor``, else :data:`CHECK_OK`."""
    for c in range(rows.shape[1]):
        if not np.isfinite(rows[last, c]):
            return CHECK_NONFINITE
    for r in range(last + 1):
        if rows[r, q_z] < z_floor:
            return CHECK_FELL
    for r in range(last + 1):
        for j in range(spring_cols.shape[0]):
            if rows[r, spring_cols[j]] < spring_floor:
                return CHECK_LIMIT
    return CHECK_OK


@njit(cache=True)
def sample_rows(rows, nrows, t_before, interval, out):
    """Rows of ``rows[:nrows]`` (consecutive, after time ``t_before``; time in column 0) that are
    the first at or past a multiple of ``interval``, into ``out``; returns their count."""
    prev = math.floor(t_before / interval + 1e-9)
    n = 0
    for k in range(nrows):
        b = math.floor(rows[k, 0] / interval + 1e-9)
        if b > prev:
            out[n] = k
            n += 1
        prev = b
    return n


@njit(cache=True)
def foot_pull(r0x, r0z, r1x, r1z, r2x, r2z, dt, nstep, k_t, l_t, foot_mass, foot_cols, ctrl):
    """The authors'-swing foot forces of ``nstep`` steps into ``ctrl`` (nstep x nctrl, columns
    ``foot_cols`` and ``foot_cols + 2``): ``m_foot`` times the tugline's pull per unit mass on the
    CoM-to-hitch vector predicted at each step by ``r0 + r1 t + r2 t^2 / 2`` (``_Run.feed_forward``)."""
    for k in range(nstep):
        tk = dt * k
        rx = r0x + r1x * tk + 0.5 * r2x * tk * tk
        rz = r0z + r1z * tk + 0.5 * r2z * tk * tk
        dist = math.sqrt(rx * rx + rz * rz)
        pull = -k_t * max(dist - l_t, 0.0) / dist
        fx = foot_mass * pull * rx
        fz = foot_mass * pull * rz
        for col in foot_cols:
            ctrl[k, col] = fx
            ctrl[k, col + 2] = fz
