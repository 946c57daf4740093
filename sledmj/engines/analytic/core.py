"""Compiled stride loops of the analytic engine: prescribed (scheduled) and forward (event-driven).

Both write into a :class:`Buffers` of preallocated arrays: output samples (every accepted step
end, and each event instant twice, before and after its reset) and, optionally, the dense-output
coefficients of every step, from which any instant can be evaluated to the integrator's accuracy.

Status codes returned by the loops: :data:`OK`, :data:`FULL` (buffers too small: the caller
enlarges them and retries), :data:`STEP_TOO_SMALL`, :data:`NO_EVENT` (forward mode: the stride
did not end within the time limit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sledmj.engines.analytic import dynamics as dyn
from sledmj.model import layout as L
from sledmj.engines.analytic.integrator import (
    N_EXT,
    N_POW,
    NY,
    attempt_step,
    dense_coefficients,
    dense_eval,
)

OK, FULL, STEP_TOO_SMALL, NO_EVENT, DEGENERATE = 0, 1, 2, 3, 4
MESSAGES = {
    OK: "completed",
    FULL: "output buffers full",
    STEP_TOO_SMALL: "integration step size became too small",
    NO_EVENT: "the stride did not end (no apex after every leg touched down and lifted off) within the time limit",
    DEGENERATE: "degenerate geometry: a stance leg within 0.1 rad of the ground or its hip below 0.05 l0",
}


@njit(cache=True)
def _degenerate(y, c, stance):
    for i in range(4):
        if stance[i]:
            if math.cos(y[L.ALPHA[i]] + y[L.PITCH]) < 0.1 or dyn.attachment_height(y, c, i) < 0.05:
                return True
    return False

# Kinds of forward-mode event
EV_TD, EV_LO, EV_APEX = 0, 1, 2


class Buffers:
    """Preallocated output arrays for ``capacity`` samples and dense steps."""

    def __init__(self, capacity: int = 4096, dense: bool = True):
        self.capacity = capacity
        self.dense = dense
        self.t = np.empty(capacity)
        self.y = np.empty((capacity, NY))
        self.stance = np.empty((capacity, 4), dtype=np.int64)
        self.seg_t0 = np.empty(capacity)
        self.seg_h = np.empty(capacity)
        self.seg_y0 = np.empty((capacity, NY))
        self.seg_F = np.empty((capacity if dense else 1, N_POW, NY))
        self.seg_stance = np.empty((capacity, 4), dtype=np.int64)
        self.counts = np.zeros(2, dtype=np.int64)  # samples, dense steps

    def grown(self) -> "Buffers":
        return Buffers(2 * self.capacity, self.dense)


@njit(cache=True)
def _record(bt, by, bst, counts, t, y, stance):
    n = counts[0]
    if n >= bt.shape[0]:
        return False
    bt[n] = t
    by[n, :] = y
    bst[n, :] = stance
    counts[0] = n + 1
    return True


@njit(cache=True)
def _record_dense(seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, t0, h, y0, F, stance, dense):
    n = counts[1]
    if n >= seg_t0.shape[0]:
        return False
    seg_t0[n] = t0
    seg_h[n] = h
    seg_y0[n, :] = y0
    seg_st[n, :] = stance
    if dense:
        seg_F[n] = F
    counts[1] = n + 1
    return True


@njit(cache=True)
def _integrate_to(y, t, t1, h, c, stance, ksw, rtol, atol, max_step, K, ynew, tmp, F,
                  bt, by, bst, seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, dense, nfev):
    """Integrate in place from t to t1 with a fixed contact configuration; returns (h_next, status, nfev)."""
    if t1 <= t:
        return h, OK, nfev
    dyn.rhs(y, c, stance, ksw, K[0])
    nfev += 1
    while t < t1:
        t_new, h_used, h, n_rhs, ok = attempt_step(y, t, min(h, max_step), t1, c, stance, ksw, rtol, atol, K, ynew, tmp)
        nfev += n_rhs
        if not ok:
            return h, STEP_TOO_SMALL, nfev
        if dense:
            dense_coefficients(y, ynew, t, h_used, c, stance, ksw, K, F, tmp)
            nfev += N_EXT - 13
        if not _record_dense(seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, t, h_used, y, F, stance, dense):
            return h, FULL, nfev
        y[:] = ynew
        t = t_new
        for j in range(NY):
            K[0, j] = K[12, j]
        if not _record(bt, by, bst, counts, t, y, stance):
            return h, FULL, nfev
        if _degenerate(y, c, stance):
            return h, DEGENERATE, nfev
    return h, OK, nfev


@njit(cache=True)
def prescribed_stride(y, t_start, c, T, ev, kpre, kpost, rtol, atol, h, max_step, dense,
                      bt, by, bst, seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, foot_res):
    """Integrate one stride of duration ``T`` through the prescribed events ``ev`` (8, wrapped).

    ``y`` (the apex state at ``t_start``) is advanced in place to the stride end. Foot heights at
    the 8 events are written to ``foot_res`` in schedule order. Returns (h_next, status, nfev).
    """
    K = np.empty((N_EXT, NY))
    ynew = np.empty(NY)
    tmp = np.empty(NY)
    F = np.empty((N_POW, NY))
    stance = np.zeros(4, dtype=np.int64)
    ksw = np.empty(4)
    wrapped = np.zeros(4, dtype=np.int64)
    for i in range(4):
        ksw[i] = kpre[i]
        if ev[L.LO[i]] < ev[L.TD[i]]:
            wrapped[i] = 1
            stance[i] = 1
    order = np.argsort(ev, kind="mergesort")
    nfev = 0
    if not _record(bt, by, bst, counts, t_start, y, stance):
        return h, FULL, nfev
    tloc = 0.0
    for q in range(L.N_EVENTS):
        e = order[q]
        i = L.EVENT_LEG[e]
        te = ev[e]
        h, status, nfev = _integrate_to(y, t_start + tloc, t_start + te, h, c, stance, ksw, rtol, atol, max_step,
                                        K, ynew, tmp, F, bt, by, bst, seg_t0, seg_h, seg_y0, seg_F, seg_st,
                                        counts, dense, nfev)
        if status != OK:
            return h, status, nfev
        tloc = max(tloc, te)
        foot_res[e] = dyn.foot_height(y, c, i)
        if L.EVENT_IS_TD[e]:  # touchdown: rate reset to the foot-fixed value
            stance[i] = 1
            y[L.DALPHA[i]] = dyn.stance_rate(y, c, i)
        else:  # liftoff
            stance[i] = 0
            if wrapped[i] == 0:
                ksw[i] = kpost[i]
        if not _record(bt, by, bst, counts, t_start + te, y, stance):
            return h, FULL, nfev
    h, status, nfev = _integrate_to(y, t_start + tloc, t_start + T, h, c, stance, ksw, rtol, atol, max_step,
                                    K, ynew, tmp, F, bt, by, bst, seg_t0, seg_h, seg_y0, seg_F, seg_st,
                                    counts, dense, nfev)
    return h, status, nfev


@njit(cache=True)
def _event_value(y, c, kind, i):
    if kind == EV_TD:
        return dyn.foot_height(y, c, i)
    if kind == EV_LO:
        return c[dyn.C_L] - dyn.stance_length(y, c, i)
    return y[L.DZ]


@njit(cache=True)
def _dense_event_value(F, y0, t0, h, t, c, kind, i, tmp):
    dense_eval(F, y0, t0, h, t, tmp)
    return _event_value(tmp, c, kind, i)


@njit(cache=True)
def _locate(F, y0, t0, h, ta, tb, ga, gb, c, kind, i, tmp, xtol):
    """Root of the event function in [ta, tb] (sign change ga -> gb) by the Illinois method."""
    side = 0
    for _ in range(200):
        if tb - ta <= xtol:
            break
        tm = (ta * gb - tb * ga) / (gb - ga)
        if not (ta < tm < tb):
            tm = 0.5 * (ta + tb)
        gm = _dense_event_value(F, y0, t0, h, tm, c, kind, i, tmp)
        if gm == 0.0:
            return tm
        if (gm > 0) == (ga > 0):
            ta, ga = tm, gm
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            tb, gb = tm, gm
            if side == 1:
                ga *= 0.5
            side = 1
    return tb


@njit(cache=True)
def forward_stride(y, t_start, c, kpre, kpost, stance0, rtol, atol, h, max_step, t_max, xtol,
                   bt, by, bst, seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, ev_out, foot_res):
    """Event-driven stride from the apex ``y`` at ``t_start``; advances ``y`` to the next stride apex.

    Touchdown: downward zero of the foot height after the foot re-emerged ahead of the hip
    (``psi > 0`` and height > 0); liftoff: stance leg back at rest length while extending;
    the stride ends at the first apex (``dz`` from + to -) with all feet off the ground once
    every leg has touched down and lifted off. Event times (from the stride start) go to
    ``ev_out`` (8, schedule order; NaN if an event did not happen). Returns (h_next, status, nfev).
    """
    K = np.empty((N_EXT, NY))
    ynew = np.empty(NY)
    tmp = np.empty(NY)
    yev = np.empty(NY)
    F = np.empty((N_POW, NY))
    stance = np.zeros(4, dtype=np.int64)
    armed = np.zeros(4, dtype=np.int64)
    done_td = np.zeros(4, dtype=np.int64)
    done_lo = np.zeros(4, dtype=np.int64)
    started_in_stance = np.zeros(4, dtype=np.int64)
    ksw = np.empty(4)
    for k in range(L.N_EVENTS):
        ev_out[k] = np.nan
        foot_res[k] = 0.0
    for i in range(4):
        ksw[i] = kpre[i]
        stance[i] = stance0[i]
        started_in_stance[i] = stance0[i]
    nfev = 0
    if not _record(bt, by, bst, counts, t_start, y, stance):
        return h, FULL, nfev
    t = t_start
    dyn.rhs(y, c, stance, ksw, K[0])
    nfev += 1
    for i in range(4):
        if stance[i] == 0 and dyn.foot_height(y, c, i) > 0 and y[L.ALPHA[i]] + y[L.PITCH] > 0:
            armed[i] = 1
    while t < t_start + t_max:
        t_new, h_used, h_next, n_rhs, ok = attempt_step(y, t, min(h, max_step), t_start + t_max, c, stance, ksw,
                                                        rtol, atol, K, ynew, tmp)
        nfev += n_rhs
        if not ok:
            return h, STEP_TOO_SMALL, nfev
        dense_coefficients(y, ynew, t, h_used, c, stance, ksw, K, F, tmp)
        nfev += N_EXT - 13
        # earliest event inside the step
        best_t = np.inf
        best_kind = -1
        best_leg = -1
        all_done = True
        for i in range(4):
            if done_td[i] == 0 or done_lo[i] == 0:
                all_done = False
        crossing = np.full(4, -1, dtype=np.int64)  # kind of each leg's event that crosses in this step
        for i in range(4):
            kind = EV_LO if stance[i] == 1 else (EV_TD if armed[i] == 1 else -1)
            if kind < 0:
                continue
            ga = _event_value(y, c, kind, i)
            gb = _event_value(ynew, c, kind, i)
            if ga > 0.0 and gb <= 0.0:  # downward crossing inside the step
                crossing[i] = kind
                te = _locate(F, y, t, h_used, t, t_new, ga, gb, c, kind, i, tmp, xtol)
                if te < best_t:
                    best_t, best_kind, best_leg = te, kind, i
        if all_done and stance[0] + stance[1] + stance[2] + stance[3] == 0:
            ga = y[L.DZ]
            gb = ynew[L.DZ]
            if ga > 0.0 and gb <= 0.0:
                te = _locate(F, y, t, h_used, t, t_new, ga, gb, c, EV_APEX, 0, tmp, xtol)
                if te < best_t:
                    best_t, best_kind, best_leg = te, EV_APEX, 0
        if best_kind < 0:
            if not _record_dense(seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, t, h_used, y, F, stance, True):
                return h, FULL, nfev
            y[:] = ynew
            t = t_new
            h = h_next
            for j in range(NY):
                K[0, j] = K[12, j]
            for i in range(4):
                if stance[i] == 0 and armed[i] == 0 and dyn.foot_height(y, c, i) > 0 and y[L.ALPHA[i]] + y[L.PITCH] > 0:
                    armed[i] = 1
            if not _record(bt, by, bst, counts, t, y, stance):
                return h, FULL, nfev
            if _degenerate(y, c, stance):
                return h, DEGENERATE, nfev
            continue
        # re-take the step exactly to the event for full accuracy
        he = best_t - t
        if he > 0:
            t_e, h_e, h_dummy, n_rhs, ok = attempt_step(y, t, he, best_t, c, stance, ksw, 1.0, 1.0, K, yev, tmp)
            nfev += n_rhs
            dense_coefficients(y, yev, t, h_e, c, stance, ksw, K, F, tmp)
            nfev += N_EXT - 13
            if not _record_dense(seg_t0, seg_h, seg_y0, seg_F, seg_st, counts, t, h_e, y, F, stance, True):
                return h, FULL, nfev
            y[:] = yev
        t = best_t
        if not _record(bt, by, bst, counts, t, y, stance):
            return h, FULL, nfev
        if best_kind == EV_APEX:
            return h, OK, nfev
        # the events of this instant: the located one, then any other leg whose event crossed in
        # this step and is already at or past its zero (two feet touching down together)
        legs = np.empty(4, dtype=np.int64)
        kinds = np.empty(4, dtype=np.int64)
        legs[0], kinds[0] = best_leg, best_kind
        n_ev = 1
        for i in range(4):
            if i != best_leg and crossing[i] >= 0 and _event_value(y, c, crossing[i], i) <= 0.0:
                legs[n_ev], kinds[n_ev] = i, crossing[i]
                n_ev += 1
        for m in range(n_ev):
            i = legs[m]
            if kinds[m] == EV_TD:
                stance[i] = 1
                armed[i] = 0
                done_td[i] = 1
                if np.isnan(ev_out[L.TD[i]]):
                    ev_out[L.TD[i]] = t - t_start
                    foot_res[L.TD[i]] = dyn.foot_height(y, c, i)
                y[L.DALPHA[i]] = dyn.stance_rate(y, c, i)
            else:
                stance[i] = 0
                done_lo[i] = 1
                if np.isnan(ev_out[L.LO[i]]):
                    ev_out[L.LO[i]] = t - t_start
                    foot_res[L.LO[i]] = dyn.foot_height(y, c, i)
                if started_in_stance[i] == 0:
                    ksw[i] = kpost[i]
        if not _record(bt, by, bst, counts, t, y, stance):
            return h, FULL, nfev
        dyn.rhs(y, c, stance, ksw, K[0])
        nfev += 1
    return h, NO_EVENT, nfev


@njit(cache=True)
def sample_dense(times, seg, seg_t0, seg_h, seg_y0, seg_F, out):
    """Evaluate the dense output at ``times``, each in its dense step ``seg`` (one row of ``out`` each)."""
    tmp = np.empty(NY)
    for m in range(times.shape[0]):
        k = seg[m]
        dense_eval(seg_F[k], seg_y0[k], seg_t0[k], seg_h[k], times[m], tmp)
        out[m, :] = tmp


@njit(cache=True)
def forces(y, stance, c, ft_out, lf_out, grf_out):
    """Tugline tension, leg forces and ground reactions for each row of ``y`` with ``stance``."""
    for m in range(y.shape[0]):
        ft, cphi, sphi = dyn.tug_tension(y[m], c)
        ft_out[m] = ft
        for i in range(4):
            if stance[m, i]:
                f = dyn.leg_force(y[m], c, i)
                psi = y[m, L.ALPHA[i]] + y[m, L.PITCH]
                lf_out[m, i] = f
                grf_out[m, i, 0] = -f * math.sin(psi)
                grf_out[m, i, 1] = f * math.cos(psi)
            else:
                lf_out[m, i] = 0.0
                grf_out[m, i, 0] = 0.0
                grf_out[m, i, 1] = 0.0


@njit(cache=True)
def tensions(y, c, out):
    """Tugline tension of each row of ``y``."""
    for m in range(y.shape[0]):
        out[m] = dyn.tug_tension(y[m], c)[0]
