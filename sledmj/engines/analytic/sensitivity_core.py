"""Compiled stride loops that integrate the state and its sensitivity matrix together.

The state is stepped exactly as in :mod:`.core` (same calls, same absolute times, same step-size
control on the state alone), so states, events and residuals equal the engine's. After each
accepted step the sensitivity ``S = dy/dtheta`` (NY x ncol) is pushed through the differentiated
Runge-Kutta stages of that step::

    dY_s = S + h sum_r a_sr dK_r,   dK_s = df/dy(Y_s) dY_s + df/dtheta(Y_s),   S+ = S + h sum_r b_r dK_r

(the exact derivative of the step map at fixed ``h``; jumps at the events: docs/derivatives.md).
Local columns of ``S`` (the Python layer chains strides): the start state (``0:NY``, as the state),
``c`` from :data:`COL_C`, ``k_pre`` from :data:`COL_KPRE`, ``k_post`` from :data:`COL_KPOST`; in
prescribed mode the stride's event row (8 event times and ``T``, as ``layout.TD/LO/T_STRIDE``)
from :data:`COL_TAU`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic import jacobians as jac
from sledmj.engines.analytic.core import EV_LO, EV_TD, _degenerate
from sledmj.engines.analytic.integrator import (
    A, B, C, D, N_EXT, N_POW, N_STAGES, NY, attempt_step, dense_coefficients, dense_eval, rk_stages,
)
from sledmj.model import layout as L

NZ = jac.NZ
COL_C = L.N_STATE
COL_KPRE = COL_C + dyn.N_CONST
COL_KPOST = COL_KPRE + 4
COL_TAU = COL_KPOST + 4
NCOL_FORWARD = COL_TAU
NCOL_PRESCRIBED = COL_TAU + L.N_EVENT_COLUMNS

OK, STEP_TOO_SMALL, NO_EVENT, DEGENERATE = 0, 2, 3, 4
GRAZING, LIFTOFF_AT_APEX, SIMULTANEOUS, GRID_OUTSIDE = 5, 6, 7, 8
MESSAGES = {
    OK: "completed",
    STEP_TOO_SMALL: "integration step size became too small",
    NO_EVENT: "the stride did not end within the time limit",
    DEGENERATE: "degenerate geometry: a stance leg within 0.1 rad of the ground or its hip below 0.05 l0",
    GRAZING: "not differentiable: a grazing event (the event function's rate grad g . f ~ 0 at the event)",
    LIFTOFF_AT_APEX: "not differentiable: the last liftoff coincides with the apex that ends the stride",
    SIMULTANEOUS: "not differentiable: two events at the same instant whose jumps depend on their order "
                  "(the derivative given is the one-sided one for the order used)",
    GRID_OUTSIDE: "a grid time lies outside the simulated strides",
}
GRAZING_TOL = 1e-8


@njit(cache=True)
def _stage_sens(s, y, h, c, stance, ksw, K, S, kcol, dK, dY, J, Jk, w, ys, tmode=-1):
    """dK[s] from the stage state Y_s (recomputed exactly as the integrator did) and dY_s."""
    ncol = S.shape[1]
    for j in range(NY):
        acc = 0.0
        for r in range(s):
            acc += A[s, r] * K[r, j]
        ys[j] = y[j] + h * acc
    dY[:, :] = S
    for r in range(s):
        a = A[s, r]
        if a != 0.0:
            ha = h * a
            for j in range(NY):
                for q in range(ncol):
                    dY[j, q] += ha * dK[r, j, q]
    jac.rhs_jac_w(ys, c, stance, ksw, J, Jk, w, tmode)
    _apply_jac(J, Jk, dY, dK[s], kcol)


@njit(cache=True)
def _apply_jac(J, Jk, dY, out, kcol):
    """``out = J_y dY + J_c`` (c columns) ``+ J_k`` (the swing stiffness column in use per leg)."""
    ncol = dY.shape[1]
    for m in range(len(L.POSITION)):  # position rows: d/dt x = v
        for q in range(ncol):
            out[L.POSITION[m], q] = dY[L.RATE[m], q]
    for r in L.RATE:
        for q in range(ncol):
            out[r, q] = 0.0
        for k in range(NY):
            jk = J[r, k]
            if jk != 0.0:
                for q in range(ncol):
                    out[r, q] += jk * dY[k, q]
        for m in range(NZ - NY):
            out[r, COL_C + m] += J[r, NY + m]
    for i in range(4):
        out[L.DALPHA[i], kcol[i]] += Jk[L.DALPHA[i], i]


@njit(cache=True)
def sens_step(y, ynew, h, c, stance, ksw, K, S, kcol, dK, dY, J, Jk, w, ys, tmode=-1):
    """Advance ``S`` over the accepted step ``y -> ynew`` of size ``h`` whose stages are in ``K``
    (``tmode``: the tugline branch to differentiate, -1 its own; see :func:`.jacobians.rhs_jac_w`)."""
    ncol = S.shape[1]
    for s in range(N_STAGES):
        _stage_sens(s, y, h, c, stance, ksw, K, S, kcol, dK, dY, J, Jk, w, ys, tmode)
    for r in range(N_STAGES):
        b = B[r]
        if b != 0.0:
            hb = h * b
            for j in range(NY):
                for q in range(ncol):
                    S[j, q] += hb * dK[r, j, q]


@njit(cache=True)
def _out(gi, yt, c, stance, ksw, ygrid, fgrid):
    """Grid row ``gi``: the state ``yt`` and (unless ``fgrid`` is empty) its rate ``f(yt)``."""
    ygrid[gi, :] = yt
    if fgrid.shape[0] > 0:
        dyn.rhs(yt, c, stance, ksw, fgrid[gi])


@njit(cache=True)
def _grid_in_step(y, ynew, t0, h, c, stance, ksw, K, Sold, S, kcol, dK, dY, dF, J, Jk, w, ys, F, tmp,
                  grid, gi, ygrid, fgrid, sgrid, rows, t_hi):
    """State, rate and the sensitivity's ``rows`` at the grid times in ``(t0, t0 + h]`` from the
    differentiated dense output (``sgrid[gi, k]`` is row ``rows[k]`` of ``S``)."""
    ncol = S.shape[1]
    if gi >= grid.shape[0] or grid[gi] > t_hi:
        return gi
    dense_coefficients(y, ynew, t0, h, c, stance, ksw, K, F, tmp)
    # dK of stage 12 (f at ynew) and of the three extra stages
    jac.rhs_jac_w(ynew, c, stance, ksw, J, Jk, w, -1)
    _apply_jac(J, Jk, S, dK[N_STAGES], kcol)
    for s in range(N_STAGES + 1, N_EXT):
        _stage_sens(s, y, h, c, stance, ksw, K, Sold, kcol, dK, dY, J, Jk, w, ys)
    for j in range(NY):
        for q in range(ncol):
            d0 = S[j, q] - Sold[j, q]
            dF[0, j, q] = d0
            dF[1, j, q] = h * dK[0, j, q] - d0
            dF[2, j, q] = 2.0 * d0 - h * (dK[N_STAGES, j, q] + dK[0, j, q])
            for p in range(4):
                acc = 0.0
                for r in range(N_EXT):
                    acc += D[p, r] * dK[r, j, q]
                dF[3 + p, j, q] = h * acc
    yt = np.empty(NY)
    while gi < grid.shape[0] and grid[gi] <= t_hi:
        x = (grid[gi] - t0) / h
        if x < 0.0:
            x = 0.0
        for j in range(NY):
            acc = 0.0
            for p in range(N_POW):
                acc += F[N_POW - 1 - p, j]
                acc *= x if p % 2 == 0 else 1.0 - x
            yt[j] = acc + y[j]
        _out(gi, yt, c, stance, ksw, ygrid, fgrid)
        for k in range(rows.shape[0]):
            j = rows[k]
            for q in range(ncol):
                acc = 0.0
                for p in range(N_POW):
                    acc += dF[N_POW - 1 - p, j, q]
                    acc *= x if p % 2 == 0 else 1.0 - x
                sgrid[gi, k, q] = acc + Sold[j, q]
        gi += 1
    return gi


@njit(cache=True)
def _slack(y, c):
    return jac.tug_vector(y, c)[2] <= c[dyn.C_LT]


@njit(cache=True)
def _crosses_kink(y, ynew, h, c, K, ys):
    """Whether the tugline's slack/taut state differs between any two stage states of the step."""
    s0 = _slack(y, c)
    if _slack(ynew, c) != s0:
        return True
    for s in range(1, N_STAGES):
        for j in range(NY):
            acc = 0.0
            for r in range(s):
                acc += A[s, r] * K[r, j]
            ys[j] = y[j] + h * acc
        if _slack(ys, c) != s0:
            return True
    return False


@njit(cache=True)
def _kink_value(F, y, t0, h, x, c, tmp):
    dense_eval(F, y, t0, h, t0 + x * h, tmp)
    return jac.tug_vector(tmp, c)[2] - c[dyn.C_LT]


@njit(cache=True)
def _var_piece(F, y, t0, h, xa, xb, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys):
    """One step of the DOP853 tableau for the variational equation ``S' = A(y(t)) S + B(y(t))`` over
    ``[t0 + xa h, t0 + xb h]``, with ``y(t)`` from the step's dense output (a smooth piece)."""
    ncol = S.shape[1]
    hs = (xb - xa) * h
    if hs <= 0.0:
        return
    tmode = 0 if _kink_value(F, y, t0, h, 0.5 * (xa + xb), c, ys) <= 0.0 else 1
    for s in range(N_STAGES):
        dense_eval(F, y, t0, h, t0 + (xa + C[s] * (xb - xa)) * h, ys)
        dY[:, :] = S
        for r in range(s):
            a = A[s, r]
            if a != 0.0:
                for j in range(NY):
                    for q in range(ncol):
                        dY[j, q] += hs * a * dK[r, j, q]
        jac.rhs_jac_w(ys, c, stance, ksw, J, Jk, w, tmode)
        _apply_jac(J, Jk, dY, dK[s], kcol)
    for r in range(N_STAGES):
        b = B[r]
        if b != 0.0:
            for j in range(NY):
                for q in range(ncol):
                    S[j, q] += hs * b * dK[r, j, q]


@njit(cache=True)
def _var_advance(F, y, t0, h, xa, xb, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys, tmp):
    """Advance ``S`` from ``xa`` to ``xb`` (fractions of the step), split at the tugline's kinks."""
    n_sub = 16
    x_prev = xa
    va = _kink_value(F, y, t0, h, xa, c, tmp)
    for m in range(1, n_sub + 1):
        xm = xa + (xb - xa) * m / n_sub
        vm = _kink_value(F, y, t0, h, xm, c, tmp)
        if (va > 0.0) != (vm > 0.0):
            lo, hi, vlo = xa + (xb - xa) * (m - 1) / n_sub, xm, va
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                vmid = _kink_value(F, y, t0, h, mid, c, tmp)
                if (vmid > 0.0) == (vlo > 0.0):
                    lo, vlo = mid, vmid
                else:
                    hi = mid
            xr = 0.5 * (lo + hi)
            _var_piece(F, y, t0, h, x_prev, xr, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys)
            x_prev = xr
        va = vm
    _var_piece(F, y, t0, h, x_prev, xb, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys)


@njit(cache=True)
def _sub_step(y, s_len, c, stance, ksw, K1, y1, tmp):
    """One DOP853 step of length ``s_len`` from ``y`` (stages into ``K1``, end into ``y1``); returns d - l_t at the end."""
    dyn.rhs(y, c, stance, ksw, K1[0])
    rk_stages(y, 0.0, s_len, c, stance, ksw, K1, y1, tmp)
    return jac.tug_vector(y1, c)[2] - c[dyn.C_LT]


@njit(cache=True)
def _kink_step(y, ynew, t, h, c, stance, ksw, K, F, tmp, S, kcol, dK, dY, J, Jk, w, ys, grid, gi, ygrid, fgrid, sgrid,
               rows, t_new):
    """A step across the tugline's slack/taut kink. The discrete derivative of such a step is off by
    O(h * jump of df/dy), so ``S`` is propagated instead through two sub-steps that end and start at
    the kink (located on the RK sub-step map itself), each differentiated on its own smooth branch.
    With grid times inside the step (or two kinks in it), ``S`` is integrated along the dense output."""
    dense_coefficients(y, ynew, t, h, c, stance, ksw, K, F, tmp)
    ga = _kink_value(F, y, t, h, 0.0, c, tmp)
    gb = _kink_value(F, y, t, h, 1.0, c, tmp)
    if (ga > 0.0) != (gb > 0.0) and not (gi < grid.shape[0] and grid[gi] <= t_new):
        K1 = np.empty((N_EXT, NY))
        y1 = np.empty(NY)
        sa, sb = 0.0, h
        fa, fb = ga, gb
        side = 0
        for _ in range(100):
            if sb - sa <= 1e-15 * max(1.0, abs(t)):
                break
            sm = (sa * fb - sb * fa) / (fb - fa)
            if not (sa < sm < sb):
                sm = 0.5 * (sa + sb)
            fm = _sub_step(y, sm, c, stance, ksw, K1, y1, tmp)
            if fm == 0.0:
                sa = sb = sm
                break
            if (fm > 0.0) == (fa > 0.0):
                sa, fa = sm, fm
                if side == -1:
                    fb *= 0.5
                side = -1
            else:
                sb, fb = sm, fm
                if side == 1:
                    fa *= 0.5
                side = 1
        sk = 0.5 * (sa + sb)
        m1 = 1 if ga > 0.0 else 0
        _sub_step(y, sk, c, stance, ksw, K1, y1, tmp)
        sens_step(y, y1, sk, c, stance, ksw, K1, S, kcol, dK, dY, J, Jk, w, ys, m1)
        y2 = np.empty(NY)
        _sub_step(y1, h - sk, c, stance, ksw, K1, y2, tmp)
        sens_step(y1, y2, h - sk, c, stance, ksw, K1, S, kcol, dK, dY, J, Jk, w, ys, 1 - m1)
        return gi
    x_prev = 0.0
    while gi < grid.shape[0] and grid[gi] <= t_new:
        x = max(0.0, (grid[gi] - t) / h)
        _var_advance(F, y, t, h, x_prev, x, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys, tmp)
        x_prev = x
        dense_eval(F, y, t, h, t + x * h, tmp)
        _out(gi, tmp, c, stance, ksw, ygrid, fgrid)
        for k in range(rows.shape[0]):
            sgrid[gi, k, :] = S[rows[k], :]
        gi += 1
    _var_advance(F, y, t, h, x_prev, 1.0, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys, tmp)
    return gi


@njit(cache=True)
def _take_step(y, t, t_new, h_used, c, stance, ksw, K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys,
               grid, gi, ygrid, fgrid, sgrid, rows):
    """Sensitivities (and grid output) of the accepted step ``t -> t_new``; returns the grid index."""
    if _crosses_kink(y, ynew, h_used, c, K, ys):
        return _kink_step(y, ynew, t, h_used, c, stance, ksw, K, F, tmp, S, kcol, dK, dY, J, Jk, w, ys,
                          grid, gi, ygrid, fgrid, sgrid, rows, t_new)
    want = gi < grid.shape[0] and grid[gi] <= t_new
    if want:
        Sold[:, :] = S
    sens_step(y, ynew, h_used, c, stance, ksw, K, S, kcol, dK, dY, J, Jk, w, ys)
    if want:
        gi = _grid_in_step(y, ynew, t, h_used, c, stance, ksw, K, Sold, S, kcol, dK, dY, dF, J, Jk, w, ys, F,
                           tmp, grid, gi, ygrid, fgrid, sgrid, rows, t_new)
    return gi


@njit(cache=True)
def _integrate_to(y, t, t1, h, c, stance, ksw, rtol, atol, max_step, K, ynew, tmp, F, S, kcol,
                  dK, dY, Sold, dF, J, Jk, w, ys, grid, gi, ygrid, fgrid, sgrid, rows):
    """As :func:`.core._integrate_to`, carrying ``S``; returns (h_next, status, grid index)."""
    if t1 <= t:
        return h, OK, gi
    dyn.rhs(y, c, stance, ksw, K[0])
    while t < t1:
        t_new, h_used, h, n_rhs, ok = attempt_step(y, t, min(h, max_step), t1, c, stance, ksw, rtol, atol, K, ynew, tmp)
        if not ok:
            return h, STEP_TOO_SMALL, gi
        gi = _take_step(y, t, t_new, h_used, c, stance, ksw, K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w,
                        ys, grid, gi, ygrid, fgrid, sgrid, rows)
        y[:] = ynew
        t = t_new
        for j in range(NY):
            K[0, j] = K[N_STAGES, j]
        if _degenerate(y, c, stance):
            return h, DEGENERATE, gi
    return h, OK, gi


@njit(cache=True)
def _touchdown(y, c, i, S, g):
    """Rate reset of leg i with ``S <- dR S`` (+ dR/dc); ``y`` is reset in place."""
    jac.stance_rate_grad(y, c, i, g)
    row = L.DALPHA[i]
    ncol = S.shape[1]
    new = np.zeros(ncol)
    for k in range(NY):
        if g[k] != 0.0:
            for q in range(ncol):
                new[q] += g[k] * S[k, q]
    for m in range(NZ - NY):
        new[COL_C + m] += g[NY + m]
    S[row, :] = new
    y[row] = dyn.stance_rate(y, c, i)


@njit(cache=True)
def _reset_of_f(fm, g, i, out):
    """``dR/dy f-`` of the touchdown of leg i (``g`` from :func:`.jacobians.stance_rate_grad`)."""
    out[:] = fm
    out[L.DALPHA[i]] = np.dot(g[:NY], fm)


@njit(cache=True)
def _event_grad(y, c, kind, i, g):
    if kind == EV_TD:
        jac.foot_height_grad(y, c, i, g)
    elif kind == EV_LO:
        jac.liftoff_grad(y, c, i, g)
    else:
        jac.apex_grad(g)


@njit(cache=True)
def _row_dot(g, S, fm, out):
    """``out = grad_y g . S + grad_c g`` (c columns); returns ``grad_y g . f-``."""
    ncol = S.shape[1]
    out[:] = 0.0
    gf = 0.0
    for k in range(NY):
        if g[k] != 0.0:
            gf += g[k] * fm[k]
            for q in range(ncol):
                out[q] += g[k] * S[k, q]
    for m in range(NZ - NY):
        out[COL_C + m] += g[NY + m]
    return gf


@njit(cache=True)
def prescribed_stride_sens(y, t_start, c, T, ev, kpre, kpost, rtol, atol, h, max_step, S, foot_res, dfoot,
                           grid, gi, ygrid, fgrid, sgrid, rows):
    """One prescribed stride (as :func:`.core.prescribed_stride`) with its sensitivity ``S`` (NY x NCOL_PRESCRIBED).

    ``S`` holds the start's sensitivity on entry (normally ``[I | 0]``) and the end's on return;
    ``dfoot`` (8 events x NCOL_PRESCRIBED) gets the foot heights' derivatives. Returns (h_next, status, grid index, flags):
    flags = 1 when two events share an instant (their jumps need not commute). At the ``grid``
    times from index ``gi`` (ascending, absolute): the state into ``ygrid``, its rate into
    ``fgrid`` (skipped when empty) and rows ``rows`` of ``S`` into ``sgrid`` (m x len(rows) x NCOL).
    """
    K = np.empty((N_EXT, NY))
    ynew = np.empty(NY)
    tmp = np.empty(NY)
    ys = np.empty(NY)
    F = np.empty((N_POW, NY))
    fm = np.empty(NY)
    fp = np.empty(NY)
    rf = np.empty(NY)
    g = np.empty(NZ)
    ncol = S.shape[1]
    dK = np.zeros((N_EXT, NY, ncol))
    dY = np.empty((NY, ncol))
    Sold = np.empty((NY, ncol))
    dF = np.empty((N_POW, NY, ncol))
    J = np.empty((NY, NZ))
    Jk = np.empty((NY, 4))
    w = np.empty((jac.N_WORK, NZ))
    row = np.empty(ncol)
    stance = np.zeros(4, dtype=np.int64)
    ksw = np.empty(4)
    kcol = np.empty(4, dtype=np.int64)
    wrapped = np.zeros(4, dtype=np.int64)
    for i in range(4):
        ksw[i] = kpre[i]
        kcol[i] = COL_KPRE + i
        if ev[L.LO[i]] < ev[L.TD[i]]:
            wrapped[i] = 1
            stance[i] = 1
    order = np.argsort(ev, kind="mergesort")
    flags = 0
    for q in range(L.N_EVENTS - 1):
        if ev[order[q + 1]] == ev[order[q]]:
            flags = 1
    tloc = 0.0
    for q in range(L.N_EVENTS):
        e = order[q]
        i = L.EVENT_LEG[e]
        te = ev[e]
        h, status, gi = _integrate_to(y, t_start + tloc, t_start + te, h, c, stance, ksw, rtol, atol, max_step,
                                      K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys, grid, gi, ygrid, fgrid,
                                      sgrid, rows)
        if status != OK:
            return h, status, gi, flags
        tloc = max(tloc, te)
        foot_res[e] = dyn.foot_height(y, c, i)
        dyn.rhs(y, c, stance, ksw, fm)
        jac.foot_height_grad(y, c, i, g)
        gf = _row_dot(g, S, fm, row)
        dfoot[e, :] = row
        dfoot[e, COL_TAU + e] += gf
        if L.EVENT_IS_TD[e]:
            stance[i] = 1
            jac.stance_rate_grad(y, c, i, g)
            _reset_of_f(fm, g, i, rf)
            _touchdown(y, c, i, S, g)
        else:
            rf[:] = fm
            stance[i] = 0
            if wrapped[i] == 0:
                ksw[i] = kpost[i]
                kcol[i] = COL_KPOST + i
        dyn.rhs(y, c, stance, ksw, fp)
        for j in range(NY):
            S[j, COL_TAU + e] += rf[j] - fp[j]
    h, status, gi = _integrate_to(y, t_start + tloc, t_start + T, h, c, stance, ksw, rtol, atol, max_step,
                                  K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys, grid, gi, ygrid, fgrid, sgrid,
                                  rows)
    if status == OK:
        dyn.rhs(y, c, stance, ksw, fm)
        for j in range(NY):
            S[j, COL_TAU + L.T_STRIDE] += fm[j]
    return h, status, gi, flags
