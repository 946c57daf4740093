"""An adaptive Dormand-Prince 8(5,3) integrator with dense output, compiled with numba.

The method, error norm and step control are those of Hairer, Norsett & Wanner (and of scipy's
``DOP853``); the Butcher coefficients are read from scipy at import, not retyped. Compiling the
stepper together with the model's right-hand side (:func:`sledmj.engines.analytic.dynamics.rhs`)
removes the Python overhead per step that dominates ``scipy.integrate.solve_ivp`` for a
16-state system: a stride costs a few thousand right-hand-side evaluations and about a millisecond.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _dop

from sledmj.engines.analytic.dynamics import rhs
from sledmj.model.layout import N_STATE

N_STAGES = _dop.N_STAGES  # 12
N_EXT = _dop.N_STAGES_EXTENDED  # 16
N_POW = _dop.INTERPOLATOR_POWER  # 7
A = np.ascontiguousarray(_dop.A, dtype=np.float64)
B = np.ascontiguousarray(_dop.B, dtype=np.float64)
C = np.ascontiguousarray(_dop.C, dtype=np.float64)
E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
D = np.ascontiguousarray(_dop.D, dtype=np.float64)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0

NY = N_STATE


@njit(cache=True)
def _stage(s, y, h, c, stance, ksw, K, tmp):
    """Stage ``s``: ``K[s] = f(y + h sum_r A[s, r] K[r])``."""
    for j in range(NY):
        acc = 0.0
        for r in range(s):
            acc += A[s, r] * K[r, j]
        tmp[j] = y[j] + h * acc
    rhs(tmp, c, stance, ksw, K[s])


@njit(cache=True)
def rk_stages(y, t, h, c, stance, ksw, K, ynew, tmp):
    """Stages 1..12 of one step (``K[0]`` must hold f(t, y)); writes y(t+h) into ``ynew`` and f there into ``K[12]``."""
    for s in range(1, N_STAGES):
        _stage(s, y, h, c, stance, ksw, K, tmp)
    for j in range(NY):
        acc = 0.0
        for r in range(N_STAGES):
            acc += B[r] * K[r, j]
        ynew[j] = y[j] + h * acc
    rhs(ynew, c, stance, ksw, K[N_STAGES])


@njit(cache=True)
def error_norm(K, h, y, ynew, rtol, atol):
    e5 = 0.0
    e3 = 0.0
    for j in range(NY):
        sc = atol + max(abs(y[j]), abs(ynew[j])) * rtol
        a5 = 0.0
        a3 = 0.0
        for r in range(N_STAGES + 1):
            a5 += K[r, j] * E5[r]
            a3 += K[r, j] * E3[r]
        e5 += (a5 / sc) ** 2
        e3 += (a3 / sc) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * NY)


@njit(cache=True)
def dense_coefficients(y, ynew, t, h, c, stance, ksw, K, F, tmp):
    """The 7 x 16 interpolation coefficients ``F`` of the step just taken (3 extra stages)."""
    for s in range(N_STAGES + 1, N_EXT):
        _stage(s, y, h, c, stance, ksw, K, tmp)
    for j in range(NY):
        dyj = ynew[j] - y[j]
        F[0, j] = dyj
        F[1, j] = h * K[0, j] - dyj
        F[2, j] = 2.0 * dyj - h * (K[N_STAGES, j] + K[0, j])
        for q in range(4):
            acc = 0.0
            for r in range(N_EXT):
                acc += D[q, r] * K[r, j]
            F[3 + q, j] = h * acc


@njit(cache=True)
def dense_eval(F, y0, t0, h, t, out):
    """Interpolated state at ``t`` inside the step ``[t0, t0 + h]``."""
    x = (t - t0) / h
    for j in range(NY):
        acc = 0.0
        for i in range(N_POW):
            acc += F[N_POW - 1 - i, j]
            if i % 2 == 0:
                acc *= x
            else:
                acc *= 1.0 - x
        out[j] = acc + y0[j]


@njit(cache=True)
def attempt_step(y, t, h_abs, t_bound, c, stance, ksw, rtol, atol, K, ynew, tmp):
    """Take one accepted step from ``t`` towards ``t_bound`` (``K[0]`` = f(t, y) on entry).

    Returns ``(t_new, h_used, h_next, n_rhs, ok)``; ``ynew`` and ``K`` hold the accepted step.
    """
    n_rhs = 0
    rejected = False
    min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
    while True:
        if h_abs < min_step:
            return t, 0.0, h_abs, n_rhs, False
        t_new = t + h_abs
        if t_new > t_bound:
            t_new = t_bound
        h = t_new - t
        rk_stages(y, t, h, c, stance, ksw, K, ynew, tmp)
        n_rhs += N_STAGES
        err = error_norm(K, h, y, ynew, rtol, atol)
        if err < 1.0:
            if err == 0.0:
                factor = MAX_FACTOR
            else:
                factor = min(MAX_FACTOR, SAFETY * err**ERROR_EXPONENT)
            if rejected:
                factor = min(1.0, factor)
            return t_new, h, abs(h) * factor if t_new < t_bound else max(h_abs, abs(h)), n_rhs, True
        h_abs *= max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT)
        rejected = True
