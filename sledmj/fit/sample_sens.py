"""The state and its exact derivatives at sample times of prescribed strides (for the fit's sampled terms).

The analytic engine's :func:`~sledmj.engines.analytic.sensitivity.stride_jacobians` returns the
tugline tension on a grid, not the state. The admissibility and friction terms of the fitting
cost (:mod:`sledmj.fit.admissibility`) are functions of the state at sample times, so this
module runs the same prescribed stride loop with the sensitivity ``S = dy/dtheta`` and stores,
at each requested time, the state ``y(t)``, its rate ``f(y(t))`` and ``S(t)`` from the
differentiated dense output (the engine's steps, unchanged: the grid adds no steps; see
docs/derivatives.md, "the fit's sampled terms"). The compiled pieces of
:mod:`sledmj.engines.analytic.sensitivity_core` are called, not copied, where they take no grid;
the three that carry the grid (the step, the integration to an event and the stride) follow
that module's loops line by line with a full-state output instead of the tension's.

A time exactly at an event is taken before its jump (the left limit), as the engine's residuals.
Columns of the returned derivatives: ``[y0 | p | tau]`` as :class:`~sledmj.engines.analytic.sensitivity.Jacobians`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numba import njit

from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic import jacobians as jac
from sledmj.engines.analytic import sensitivity_core as sc
from sledmj.engines.analytic.core import _degenerate
from sledmj.engines.analytic.dynamics import constants_from_values
from sledmj.engines.analytic.integrator import D, N_EXT, N_POW, N_STAGES, NY, attempt_step, dense_coefficients, dense_eval
from sledmj.engines.analytic.sensitivity import _dc_dp, _local_to_global, _swing_columns
from sledmj.model import Model
from sledmj.model import layout as L
from sledmj.model.parameters import swing_stiffness_table

OK = sc.OK
NZ = jac.NZ


@njit(cache=True)
def _out(gi, yt, Sg, c, stance, ksw, ygrid, fgrid, sgrid):
    ygrid[gi, :] = yt
    dyn.rhs(yt, c, stance, ksw, fgrid[gi])
    sgrid[gi, :, :] = Sg


@njit(cache=True)
def _grid_in_step(y, ynew, t0, h, c, stance, ksw, K, Sold, S, kcol, dK, dY, dF, J, Jk, w, ys, F, tmp,
                  grid, gi, ygrid, fgrid, sgrid, t_hi):
    """As ``sensitivity_core._grid_in_step``, storing the whole state and its sensitivity."""
    ncol = S.shape[1]
    if gi >= grid.shape[0] or grid[gi] > t_hi:
        return gi
    dense_coefficients(y, ynew, t0, h, c, stance, ksw, K, F, tmp)
    jac.rhs_jac_w(ynew, c, stance, ksw, J, Jk, w, -1)
    sc._apply_jac(J, Jk, S, dK[N_STAGES], kcol)
    for s in range(N_STAGES + 1, N_EXT):
        sc._stage_sens(s, y, h, c, stance, ksw, K, Sold, kcol, dK, dY, J, Jk, w, ys)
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
    Sg = np.empty((NY, ncol))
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
            for q in range(ncol):
                acc = 0.0
                for p in range(N_POW):
                    acc += dF[N_POW - 1 - p, j, q]
                    acc *= x if p % 2 == 0 else 1.0 - x
                Sg[j, q] = acc + Sold[j, q]
        _out(gi, yt, Sg, c, stance, ksw, ygrid, fgrid, sgrid)
        gi += 1
    return gi


@njit(cache=True)
def _take_step(y, t, t_new, h_used, c, stance, ksw, K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys,
               grid, gi, ygrid, fgrid, sgrid, none_g, none_t, none_d):
    """As ``sensitivity_core._take_step`` (a step across the tugline's kink with grid times in it is
    integrated along the dense output, as ``_kink_step`` does)."""
    want = gi < grid.shape[0] and grid[gi] <= t_new
    if sc._crosses_kink(y, ynew, h_used, c, K, ys):
        if not want:
            sc._kink_step(y, ynew, t, h_used, c, stance, ksw, K, F, tmp, S, kcol, dK, dY, J, Jk, w, ys,
                          none_g, 0, none_t, none_d, t_new)
            return gi
        dense_coefficients(y, ynew, t, h_used, c, stance, ksw, K, F, tmp)
        x_prev = 0.0
        while gi < grid.shape[0] and grid[gi] <= t_new:
            x = max(0.0, (grid[gi] - t) / h_used)
            sc._var_advance(F, y, t, h_used, x_prev, x, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys, tmp)
            x_prev = x
            dense_eval(F, y, t, h_used, t + x * h_used, tmp)
            _out(gi, tmp, S, c, stance, ksw, ygrid, fgrid, sgrid)
            gi += 1
        sc._var_advance(F, y, t, h_used, x_prev, 1.0, c, stance, ksw, S, kcol, dK, dY, J, Jk, w, ys, tmp)
        return gi
    if want:
        Sold[:, :] = S
    sc.sens_step(y, ynew, h_used, c, stance, ksw, K, S, kcol, dK, dY, J, Jk, w, ys)
    if want:
        gi = _grid_in_step(y, ynew, t, h_used, c, stance, ksw, K, Sold, S, kcol, dK, dY, dF, J, Jk, w, ys, F,
                           tmp, grid, gi, ygrid, fgrid, sgrid, t_new)
    return gi


@njit(cache=True)
def _integrate_to(y, t, t1, h, c, stance, ksw, rtol, atol, max_step, K, ynew, tmp, F, S, kcol,
                  dK, dY, Sold, dF, J, Jk, w, ys, grid, gi, ygrid, fgrid, sgrid, none_g, none_t, none_d):
    """As ``sensitivity_core._integrate_to``; returns (h_next, status, grid index)."""
    if t1 <= t:
        return h, OK, gi
    dyn.rhs(y, c, stance, ksw, K[0])
    while t < t1:
        t_new, h_used, h, n_rhs, ok = attempt_step(y, t, min(h, max_step), t1, c, stance, ksw, rtol, atol, K, ynew, tmp)
        if not ok:
            return h, sc.STEP_TOO_SMALL, gi
        gi = _take_step(y, t, t_new, h_used, c, stance, ksw, K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w,
                        ys, grid, gi, ygrid, fgrid, sgrid, none_g, none_t, none_d)
        y[:] = ynew
        t = t_new
        for j in range(NY):
            K[0, j] = K[N_STAGES, j]
        if _degenerate(y, c, stance):
            return h, sc.DEGENERATE, gi
    return h, OK, gi


@njit(cache=True)
def prescribed_stride_states(y, t_start, c, T, ev, kpre, kpost, rtol, atol, h, max_step, S, grid, gi,
                             ygrid, fgrid, sgrid):
    """One prescribed stride (as ``sensitivity_core.prescribed_stride_sens``) storing the state,
    its rate and ``S`` (NY x NCOL_PRESCRIBED, local columns) at the grid times. Returns (h_next, status, grid index)."""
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
    none_g = np.empty(0)
    none_t = np.empty(0)
    none_d = np.empty((0, ncol))
    stance = np.zeros(4, dtype=np.int64)
    ksw = np.empty(4)
    kcol = np.empty(4, dtype=np.int64)
    wrapped = np.zeros(4, dtype=np.int64)
    for i in range(4):
        ksw[i] = kpre[i]
        kcol[i] = sc.COL_KPRE + i
        if ev[L.LO[i]] < ev[L.TD[i]]:
            wrapped[i] = 1
            stance[i] = 1
    order = np.argsort(ev, kind="mergesort")
    tloc = 0.0
    for q in range(L.N_EVENTS):
        e = order[q]
        i = L.EVENT_LEG[e]
        te = ev[e]
        h, status, gi = _integrate_to(y, t_start + tloc, t_start + te, h, c, stance, ksw, rtol, atol, max_step,
                                      K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys, grid, gi,
                                      ygrid, fgrid, sgrid, none_g, none_t, none_d)
        if status != OK:
            return h, status, gi
        tloc = max(tloc, te)
        dyn.rhs(y, c, stance, ksw, fm)
        if L.EVENT_IS_TD[e]:
            stance[i] = 1
            jac.stance_rate_grad(y, c, i, g)
            sc._reset_of_f(fm, g, i, rf)
            sc._touchdown(y, c, i, S, g)
        else:
            rf[:] = fm
            stance[i] = 0
            if wrapped[i] == 0:
                ksw[i] = kpost[i]
                kcol[i] = sc.COL_KPOST + i
        dyn.rhs(y, c, stance, ksw, fp)
        for j in range(NY):
            S[j, sc.COL_TAU + e] += rf[j] - fp[j]
    h, status, gi = _integrate_to(y, t_start + tloc, t_start + T, h, c, stance, ksw, rtol, atol, max_step,
                                  K, ynew, tmp, F, S, kcol, dK, dY, Sold, dF, J, Jk, w, ys, grid, gi,
                                  ygrid, fgrid, sgrid, none_g, none_t, none_d)
    if status == OK:
        dyn.rhs(y, c, stance, ksw, fm)
        for j in range(NY):
            S[j, sc.COL_TAU + L.T_STRIDE] += fm[j]
    return h, status, gi


@dataclass(frozen=True)
class SampleStates:
    """The state at sample times of a prescribed stride sequence, with its exact derivatives.

    ``times`` (m,) absolute [sqrt(l0/g)]; ``y`` (m x 16) the state (left limit at an event);
    ``rate`` (m x 16) its time derivative ``f(y)`` there; ``dy`` (m x 16 x G) ``dy(t)/d[y0 | p |
    tau]`` at fixed ``t``; ``c`` the engine's constants and ``dc_dp`` (N_CONST x P) their
    derivatives with respect to ``param_names``; ``status`` 0 when every number is a derivative.
    """

    times: np.ndarray
    y: np.ndarray
    rate: np.ndarray
    dy: np.ndarray
    c: np.ndarray
    dc_dp: np.ndarray
    param_names: tuple[str, ...]
    status: int


def sample_states(model: Model, values: Mapping[str, float], state0: np.ndarray, strides: int, table: np.ndarray,
                  times: np.ndarray, *, rtol: float = 1e-10, atol: float = 1e-10, max_step: float = 0.05) -> SampleStates:
    """:class:`SampleStates` at absolute ``times`` (any order) of ``strides`` prescribed strides of
    ``table`` from ``state0``, with ``model``'s options and parameter order and the ``values``
    given; integrator settings as the analytic engine's (pass its ``rtol``, ``atol``, ``max_step``)."""
    names = tuple(model.params)
    P = len(names)
    full = Model(model.params.with_values(dict(values)), model.options)
    c = constants_from_values(values, swing=model.options.swing, friction=model.options.friction)
    ksw = swing_stiffness_table(values, strides, extend=True)
    dcdp = _dc_dp(full, names)
    kcols = _swing_columns(full, names, strides)
    G = NY + P + L.N_EVENT_COLUMNS * strides
    t_in = np.asarray(times, dtype=float).reshape(-1)
    order = np.argsort(t_in, kind="mergesort")
    grid = np.ascontiguousarray(t_in[order])
    ncl = sc.NCOL_PRESCRIBED
    m = grid.size
    yg, fg = np.full((m, NY), np.nan), np.full((m, NY), np.nan)
    sg_loc = np.zeros((m, NY, ncl))
    dy = np.full((m, NY, G), np.nan)
    y = np.array(state0, dtype=float)
    S_glob = np.zeros((NY, G))
    S_glob[:, :NY] = np.eye(NY)
    h, t, gi, status = 0.01, 0.0, 0, OK
    for n in range(strides):
        T = float(table[n, L.T_STRIDE])
        raw = np.asarray(table[n, :L.N_EVENTS], dtype=float)
        ev = np.mod(raw, T)
        S_loc = np.zeros((NY, ncl))
        S_loc[:, :NY] = np.eye(NY)
        gi0 = gi
        try:
            h, st, gi = prescribed_stride_states(y, t, c, T, ev, ksw[n, 0], ksw[n, 1], rtol, atol, h, max_step, S_loc,
                                                 grid, gi, yg, fg, sg_loc)
        except ZeroDivisionError:
            st = sc.DEGENERATE
        M = _local_to_global(S_glob, dcdp, kcols, n, ncl, G, P, raw, T)
        if gi > gi0:
            dy[gi0:gi] = sg_loc[gi0:gi] @ M
        if st != OK:
            status = st
            break
        S_glob = S_loc @ M
        t += T
    if status == OK and gi < m:
        status = sc.GRID_OUTSIDE
    inv = np.empty_like(order)
    inv[order] = np.arange(order.size)
    return SampleStates(t_in, yg[inv], fg[inv], dy[inv], c, dcdp, names, int(status))
