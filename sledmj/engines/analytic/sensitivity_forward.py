"""Compiled forward-mode (event-driven) stride loop with sensitivities and saltation matrices.

Split from :mod:`.sensitivity_core` (which holds the step machinery shared with the prescribed
loop) to keep each module short. At a state-triggered event ``g(y) = 0`` (touchdown: foot height,
liftoff: ``l - L``, stride end: apex ``dz``)::

    dt*/dtheta = -(grad_y g . S- + grad_c g) / (grad_y g . f-)
    S+ = dR/dy S- + dR/dc + (dR/dy f- - f+) dt*/dtheta

(docs/derivatives.md section 4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic import jacobians as jac
from sledmj.engines.analytic.core import EV_APEX, EV_LO, EV_TD, _degenerate, _event_value, _locate
from sledmj.engines.analytic.integrator import N_EXT, N_POW, N_STAGES, NY, attempt_step, dense_coefficients
from sledmj.engines.analytic.sensitivity_core import (
    COL_KPOST, COL_KPRE, DEGENERATE, GRAZING, GRAZING_TOL, LIFTOFF_AT_APEX, NO_EVENT, NZ, OK, SIMULTANEOUS,
    STEP_TOO_SMALL, _event_grad, _reset_of_f, _row_dot, _take_step, _touchdown,
)
from sledmj.model import layout as L


@njit(cache=True)
def _state_event(kind, i, y, c, stance, ksw, kcol, started, S, dtv, gfoot):
    """Apply the state-triggered event (kind, leg i) at ``y`` with its saltation; ``dtv`` gets the
    event time's derivative, ``gfoot`` the derivative of leg i's foot height at the event.
    Returns (grazing, foot height)."""
    ncol = S.shape[1]
    fm = np.empty(NY)
    fp = np.empty(NY)
    rf = np.empty(NY)
    g = np.empty(NZ)
    g2 = np.empty(NZ)
    dyn.rhs(y, c, stance, ksw, fm)
    _event_grad(y, c, kind, i, g)
    gf = _row_dot(g, S, fm, dtv)
    gn = 0.0
    fn = 0.0
    for k in range(NY):
        gn += g[k] * g[k]
        fn += fm[k] * fm[k]
    grazing = abs(gf) <= GRAZING_TOL * math.sqrt(gn * fn)
    for q in range(ncol):
        dtv[q] = -dtv[q] / gf
    # foot height of the leg at the event, along the event (y(t*) moves with dt*)
    jac.foot_height_grad(y, c, i, g2)
    ffm = _row_dot(g2, S, fm, gfoot)
    for q in range(ncol):
        gfoot[q] += ffm * dtv[q]
    foot = dyn.foot_height(y, c, i)
    if kind == EV_TD:
        stance[i] = 1
        jac.stance_rate_grad(y, c, i, g2)
        _reset_of_f(fm, g2, i, rf)
        _touchdown(y, c, i, S, g2)
    else:
        rf[:] = fm
        stance[i] = 0  # the caller switches the swing stiffness
    return grazing, foot, rf, fm


@njit(cache=True)
def _jump(S, rf, fp, dtv):
    for j in range(NY):
        d = rf[j] - fp[j]
        if d != 0.0:
            for q in range(S.shape[1]):
                S[j, q] += d * dtv[q]


@njit(cache=True)
def forward_stride_sens(y, t_start, c, kpre, kpost, rtol, atol, h, max_step, t_max, xtol, S, ev_out, dev,
                        foot_res, dfoot, grid, gi, ygrid, fgrid, sgrid, rows):
    """Event-driven stride (as :func:`.core.forward_stride`, every foot starting in the air) with its
    sensitivity ``S`` (NY x NCOL_FORWARD), the event times' derivatives ``dev`` (an event row: 8 events, stride time)
    and saltation matrices at every touchdown, liftoff and the final apex.

    Events of different legs found at the same instant (the second one's event function already
    <= 0 at the first one's located time) are applied together at that instant; their saltations
    are composed in both orders and compared. Returns (h_next, status, grid index, n_simultaneous, T).
    """
    K = np.empty((N_EXT, NY))
    ynew = np.empty(NY)
    yev = np.empty(NY)
    tmp = np.empty(NY)
    ys = np.empty(NY)
    F = np.empty((N_POW, NY))
    fp = np.empty(NY)
    ncol = S.shape[1]
    dK = np.zeros((N_EXT, NY, ncol))
    dY = np.empty((NY, ncol))
    Sold = np.empty((NY, ncol))
    dF = np.empty((N_POW, NY, ncol))
    J = np.empty((NY, NZ))
    Jk = np.empty((NY, 4))
    w = np.empty((jac.N_WORK, NZ))
    dtv = np.empty(ncol)
    gfoot = np.empty(ncol)
    stance = np.zeros(4, dtype=np.int64)
    armed = np.zeros(4, dtype=np.int64)
    done_td = np.zeros(4, dtype=np.int64)
    done_lo = np.zeros(4, dtype=np.int64)
    started = np.zeros(4, dtype=np.int64)
    ksw = np.empty(4)
    kcol = np.empty(4, dtype=np.int64)
    cand_kind = np.empty(4, dtype=np.int64)
    status = OK
    n_sim = 0
    last_lo = -np.inf
    for k in range(L.N_EVENTS):
        ev_out[k] = np.nan
        foot_res[k] = 0.0
    for i in range(4):
        ksw[i] = kpre[i]
        kcol[i] = COL_KPRE + i
    t = t_start
    dyn.rhs(y, c, stance, ksw, K[0])
    for i in range(4):
        if dyn.foot_height(y, c, i) > 0 and y[L.ALPHA[i]] + y[L.PITCH] > 0:
            armed[i] = 1
    while t < t_start + t_max:
        t_new, h_used, h_next, n_rhs, ok = attempt_step(y, t, min(h, max_step), t_start + t_max, c, stance, ksw,
                                                        rtol, atol, K, ynew, tmp)
        if not ok:
            return h, STEP_TOO_SMALL, gi, n_sim, np.nan
        dense_coefficients(y, ynew, t, h_used, c, stance, ksw, K, F, tmp)
        best_t = np.inf
        best_kind = -1
        best_leg = -1
        all_done = True
        for i in range(4):
            if done_td[i] == 0 or done_lo[i] == 0:
                all_done = False
        for i in range(4):
            kind = EV_LO if stance[i] == 1 else (EV_TD if armed[i] == 1 else -1)
            cand_kind[i] = -1
            if kind < 0:
                continue
            ga = _event_value(y, c, kind, i)
            gb = _event_value(ynew, c, kind, i)
            if ga > 0.0 and gb <= 0.0:
                cand_kind[i] = kind
                te = _locate(F, y, t, h_used, t, t_new, ga, gb, c, kind, i, tmp, xtol)
                if te < best_t:
                    best_t, best_kind, best_leg = te, kind, i
        if all_done and stance[0] + stance[1] + stance[2] + stance[3] == 0:
            if y[L.DZ] > 0.0 and ynew[L.DZ] <= 0.0:
                te = _locate(F, y, t, h_used, t, t_new, y[L.DZ], ynew[L.DZ], c, EV_APEX, 0, tmp, xtol)
                if te < best_t:
                    best_t, best_kind, best_leg = te, EV_APEX, 0
        if best_kind < 0:
            gi = _take_step(y, t, t_new, h_used, c, stance, ksw, K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk,
                            w, ys, grid, gi, ygrid, fgrid, sgrid, rows)
            y[:] = ynew
            t = t_new
            h = h_next
            for j in range(NY):
                K[0, j] = K[N_STAGES, j]
            for i in range(4):
                if stance[i] == 0 and armed[i] == 0 and dyn.foot_height(y, c, i) > 0 and y[L.ALPHA[i]] + y[L.PITCH] > 0:
                    armed[i] = 1
            if _degenerate(y, c, stance):
                return h, DEGENERATE, gi, n_sim, np.nan
            continue
        he = best_t - t
        if he > 0:
            t_e, h_e, h_dummy, n_rhs, ok = attempt_step(y, t, he, best_t, c, stance, ksw, 1.0, 1.0, K, yev, tmp)
            gi = _take_step(y, t, t_e, h_e, c, stance, ksw, K, yev, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys,
                            grid, gi, ygrid, fgrid, sgrid, rows)
            y[:] = yev
        t = best_t
        if best_kind == EV_APEX:
            dyn.rhs(y, c, stance, ksw, fp)
            if abs(fp[L.DZ]) <= GRAZING_TOL:
                status = GRAZING
            for q in range(ncol):
                dtv[q] = -S[L.DZ, q] / fp[L.DZ]
                dev[L.T_STRIDE, q] = dtv[q]
            for j in range(NY):
                for q in range(ncol):
                    S[j, q] += fp[j] * dtv[q]
            if t - last_lo <= 1e-9:
                status = LIFTOFF_AT_APEX
            return h, status, gi, n_sim, t - t_start
        # the events of this instant: the located one, then any other leg already past its zero
        order = np.empty(4, dtype=np.int64)
        kinds = np.empty(4, dtype=np.int64)
        n_ev = 1
        order[0] = best_leg
        kinds[0] = best_kind
        for i in range(4):
            if i != best_leg and cand_kind[i] >= 0 and _event_value(y, c, cand_kind[i], i) <= 0.0:
                order[n_ev] = i
                kinds[n_ev] = cand_kind[i]
                n_ev += 1
        if n_ev > 1:
            n_sim += n_ev - 1
            S_save = S.copy()
            y_save = y.copy()
            st_save = stance.copy()
            k_save = ksw.copy()
            kc_save = kcol.copy()
            S_rev = S.copy()
            for m in range(n_ev - 1, -1, -1):  # the reverse order, to compare
                i = order[m]
                gr, ft, rf, fm = _state_event(kinds[m], i, y, c, stance, ksw, kcol, started, S_rev, dtv, gfoot)
                if kinds[m] == EV_LO and started[i] == 0:
                    ksw[i] = kpost[i]
                    kcol[i] = COL_KPOST + i
                dyn.rhs(y, c, stance, ksw, fp)
                _jump(S_rev, rf, fp, dtv)
            S[:, :] = S_save
            y[:] = y_save
            stance[:] = st_save
            ksw[:] = k_save
            kcol[:] = kc_save
        for m in range(n_ev):
            i = order[m]
            kind = kinds[m]
            gr, ft, rf, fm = _state_event(kind, i, y, c, stance, ksw, kcol, started, S, dtv, gfoot)
            if gr and status == OK:
                status = GRAZING
            if kind == EV_TD:
                armed[i] = 0
                done_td[i] = 1
                e = L.TD[i]
            else:
                done_lo[i] = 1
                last_lo = t
                if started[i] == 0:
                    ksw[i] = kpost[i]
                    kcol[i] = COL_KPOST + i
                e = L.LO[i]
            dyn.rhs(y, c, stance, ksw, fp)
            _jump(S, rf, fp, dtv)
            if np.isnan(ev_out[e]):
                ev_out[e] = t - t_start
                foot_res[e] = ft
                dev[e, :] = dtv
                dfoot[e, :] = gfoot
        if n_ev > 1:
            scale = 1.0
            diff = 0.0
            for j in range(NY):
                for q in range(ncol):
                    scale = max(scale, abs(S[j, q]))
                    diff = max(diff, abs(S[j, q] - S_rev[j, q]))
            if diff > 1e-8 * scale and status == OK:
                status = SIMULTANEOUS
        dyn.rhs(y, c, stance, ksw, K[0])
    return h, NO_EVENT, gi, n_sim, np.nan
