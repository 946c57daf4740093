"""Exact derivatives of simulated strides: :func:`stride_jacobians` (see docs/derivatives.md).

The compiled loops of :mod:`.sensitivity_core` return, per stride, the derivatives with respect
to that stride's own start state, the constants ``c`` of the right-hand side, its ``k_pre`` /
``k_post`` and (prescribed mode) its 9 schedule entries. This module chains the strides
(stride n+1 starts from stride n's end) and maps ``c`` and the swing-stiffness table to the
model's named parameters by the chain rule ``dc/dp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from sledmj.engines.analytic import dynamics as dyn
from sledmj.engines.analytic import jacobians as jac
from sledmj.engines.analytic import sensitivity_core as sc
from sledmj.engines.analytic import sensitivity_forward as sf
from sledmj.engines.analytic.residuals import stride_residuals
from sledmj.model import LEGS, SCHEDULE_COLUMNS, STATE_NAMES, Model, Schedule, State
from sledmj.model import layout as L
from sledmj.model.parameters import k_pre_name, k_swing_name, n_strides_of
from sledmj.model.system import L_B_CLAMP

OK = sc.OK
NY = L.N_STATE
N_EV = L.N_EVENT_COLUMNS
#: the state rows the tugline tension depends on (ascending; :func:`.jacobians.tension_grad`)
TENSION_ROWS = np.array(sorted((L.X, L.Z, L.X_LOAD)), dtype=np.int64)


@dataclass(frozen=True)
class Jacobians:
    """Derivatives of a simulated stride sequence (all arrays; ``None`` where a mode lacks them).

    ``dy_end_dp`` etc. have one column per name in ``param_names`` (``model.params`` order);
    ``*_dtau`` one per name in ``event_names`` (prescribed mode: each stride's 8 event times and
    its stride time). With ``states_on_grid``: ``grid_state`` (m x 16) the state at the grid times
    (the left limit at an event), ``grid_rate`` (m x 16) its time derivative ``f(y)`` there,
    ``dgrid_state_*`` (m x 16 x columns) its derivatives at fixed time, and the right-hand side's
    constants ``constants`` (N_CONST) with ``dconstants_dp`` (N_CONST x P), for functions of the
    state and the constants. ``status`` is 0 when every returned number is a derivative; otherwise
    ``message`` says why it is not (a non-differentiable situation, or a failed integration).
    """

    mode: str
    state_names: tuple[str, ...]
    param_names: tuple[str, ...]
    y_end: np.ndarray
    dy_end_dy0: np.ndarray
    dy_end_dp: np.ndarray
    residuals: np.ndarray
    dres_dy0: np.ndarray
    dres_dp: np.ndarray
    status: int = OK
    message: str = "completed"
    event_names: tuple[str, ...] | None = None
    dy_end_dtau: np.ndarray | None = None
    dres_dtau: np.ndarray | None = None
    events: np.ndarray | None = None
    devents_dy0: np.ndarray | None = None
    devents_dp: np.ndarray | None = None
    grid: np.ndarray | None = None
    tension: np.ndarray | None = None
    dtension_dy0: np.ndarray | None = None
    dtension_dp: np.ndarray | None = None
    dtension_dtau: np.ndarray | None = None
    grid_state: np.ndarray | None = None
    grid_rate: np.ndarray | None = None
    dgrid_state_dy0: np.ndarray | None = None
    dgrid_state_dp: np.ndarray | None = None
    dgrid_state_dtau: np.ndarray | None = None
    constants: np.ndarray | None = None
    dconstants_dp: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == OK

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """``{key: array}`` of every field present, for ``np.savez``."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is not None:
                out[f.name] = np.asarray(v)
        return out


def _dc_dp(model: Model, names: tuple[str, ...]) -> np.ndarray:
    """(N_CONST x P): derivative of the constants array with respect to the named parameters."""
    v = model.params.valuesdict()
    col = {n: j for j, n in enumerate(names)}
    M = np.zeros((dyn.N_CONST, len(names)))
    k, kr = v["k"], v["k_r"]
    M[dyn.C_KH, col["k"]] = 2 * kr / (kr + 1)
    M[dyn.C_KH, col["k_r"]] = 2 * k / (kr + 1) ** 2
    M[dyn.C_KF, col["k"]] = 2 / (1 + kr)
    M[dyn.C_KF, col["k_r"]] = -2 * k / (1 + kr) ** 2
    for ci, n in ((dyn.C_J, "J"), (dyn.C_L, "l"), (dyn.C_ML, "M_L"), (dyn.C_KT, "k_t"), (dyn.C_LT, "l_t"),
                  (dyn.C_THS, "theta_s"), (dyn.C_HL, "H_L")):
        M[ci, col[n]] = 1.0
    if L_B_CLAMP[0] < v["l_b"] < L_B_CLAMP[1]:
        M[dyn.C_LB, col["l_b"]] = 1.0  # outside the clamp c does not move with l_b
    mu, ths = v["mu"], v["theta_s"]
    scale = v["M_L"] if model.options.friction == "scaled" else 1.0
    M[dyn.C_FRIC, col["mu"]] = math.cos(ths) * scale
    M[dyn.C_FRIC, col["theta_s"]] = -mu * math.sin(ths) * scale
    if model.options.friction == "scaled":
        M[dyn.C_FRIC, col["M_L"]] = mu * math.cos(ths)
    return M


def _swing_columns(model: Model, names: tuple[str, ...], strides: int) -> np.ndarray:
    """(strides x 2 x 4) parameter column of each stride's ``[k_pre, k_post]`` (as ``swing_stiffness_table``)."""
    col = {n: j for j, n in enumerate(names)}
    held = n_strides_of(model.params)
    out = np.empty((strides, 2, 4), dtype=np.int64)
    for n in range(strides):
        for j, leg in enumerate(LEGS):
            out[n, 0, j] = col[k_pre_name(leg)] if n == 0 else col[k_swing_name(leg, min(n - 1, held - 1))]
            out[n, 1, j] = col[k_swing_name(leg, min(n, held - 1))]
    return out


def _local_to_global(S_start, dcdp, kcols, n, ncol_local, n_glob, P, ev_raw=None, T=None):
    """(ncol_local x G) map of stride n's local columns to ``[y0 | p | tau]``."""
    M = np.zeros((ncol_local, n_glob))
    M[:NY] = S_start
    M[sc.COL_C:sc.COL_C + dyn.N_CONST, NY:NY + P] = dcdp
    for i in range(4):
        M[sc.COL_KPRE + i, NY + kcols[n, 0, i]] += 1.0
        M[sc.COL_KPOST + i, NY + kcols[n, 1, i]] += 1.0
    if ev_raw is not None:
        base = NY + P + N_EV * n
        for e in range(L.N_EVENTS):  # ev = mod(raw, T) = raw - floor(raw / T) T
            M[sc.COL_TAU + e, base + e] = 1.0
            M[sc.COL_TAU + e, base + L.T_STRIDE] = -math.floor(ev_raw[e] / T)
        M[sc.COL_TAU + L.T_STRIDE, base + L.T_STRIDE] = 1.0
    return M


def _grad_tension(y, c):
    g = np.empty(jac.NZ)
    ft = jac.tension_grad(np.ascontiguousarray(y, dtype=float), c, g)
    return ft, g[:NY], g[jac.OFF_C:]


@njit(cache=True)
def _grid_tension(ygrid, sgrid, rows, c, tens, dtens):
    """Tension at each grid state and its derivative ``grad f_t . S`` (+ the c part), local columns;
    ``sgrid`` holds the ``rows`` of ``S`` (ascending; all those the tension depends on)."""
    g = np.empty(jac.NZ)
    for gi in range(ygrid.shape[0]):
        tens[gi] = jac.tension_grad(ygrid[gi], c, g)
        dtens[gi, :] = 0.0
        for k in range(rows.shape[0]):
            j = rows[k]
            if g[j] != 0.0:
                for q in range(dtens.shape[1]):
                    dtens[gi, q] += g[j] * sgrid[gi, k, q]
        for m in range(jac.NZ - NY):
            dtens[gi, sc.COL_C + m] += g[NY + m]


def _residual_jacobian(y_start, y_end, S0, S1, dfoot, c, dcdp, P):
    """(N_RESIDUALS x G) derivative of :func:`.residuals.stride_residuals` from the chained sensitivities."""
    G = S0.shape[1]
    R = np.zeros((L.N_RESIDUALS, G))
    R[L.FOOT_RESIDUALS] = dfoot[L.FOOT_EVENT]
    R[L.R_APEX_DZ] = S1[L.DZ]
    _, gy1, gc1 = _grad_tension(y_end, c)
    _, gy0, gc0 = _grad_tension(y_start, c)
    R[L.R_TENSION] = gy1 @ S1 - gy0 @ S0
    R[L.R_TENSION, NY:NY + P] += (gc1 - gc0) @ dcdp
    R[L.R_DX_LOAD] = S0[L.DX_LOAD] - S1[L.DX_LOAD]

    def dist_grad(y, S):
        rx, z = y[L.X] - y[L.X_LOAD], y[L.Z]
        d = math.hypot(rx, z)
        return (rx * (S[L.X] - S[L.X_LOAD]) + z * S[L.Z]) / d

    R[L.R_TUG_DISTANCE] = dist_grad(y_start, S0) - dist_grad(y_end, S1)
    R[L.PERIODIC_RESIDUALS] = S0[L.PERIODIC_STATE] - S1[L.PERIODIC_STATE]
    return R


def stride_jacobians(model: Model, state0: State, strides: int = 1, schedule: Schedule | None = None, *,
                     rtol: float = 1e-10, atol: float = 1e-10, grid: np.ndarray | None = None,
                     max_step: float = 0.05, max_stride_time: float = 6.0, event_tol: float = 1e-12,
                     states_on_grid: bool = False) -> Jacobians:
    """Simulate ``strides`` strides from ``state0`` and return the exact derivatives (see :class:`Jacobians`).

    Prescribed mode with a ``schedule``, forward (event-driven) mode without. The integrator
    settings default to :class:`~sledmj.engines.analytic.AnalyticEngine`'s, so states, events
    and residuals are the engine's to rounding. ``grid`` (absolute times, within the strides)
    asks for the tugline tension and its derivatives there, and with ``states_on_grid`` for the
    state, its rate and its derivatives too (computed in the same loop, from the same dense output).
    """
    if strides < 1:
        raise ValueError(f"strides must be >= 1, got {strides}")
    if states_on_grid and grid is None:
        raise ValueError("states_on_grid needs a grid (the times where the states are wanted)")
    names = tuple(model.params)
    P = len(names)
    c = dyn.pack_constants(model)
    ksw = model.swing_stiffness(strides)
    dcdp = _dc_dp(model, names)
    kcols = _swing_columns(model, names, strides)
    prescribed = schedule is not None
    if prescribed and schedule.n_strides < strides:
        raise ValueError(f"schedule holds {schedule.n_strides} strides, {strides} requested")
    n_tau = N_EV * strides if prescribed else 0
    G = NY + P + n_tau
    if grid is None:
        g_arr = np.zeros(0)
        g_order = np.zeros(0, dtype=np.int64)
    else:
        g_in = np.asarray(grid, dtype=float).reshape(-1)
        g_order = np.argsort(g_in, kind="mergesort")
        g_arr = np.ascontiguousarray(g_in[g_order])
    ncl = sc.NCOL_PRESCRIBED if prescribed else sc.NCOL_FORWARD
    m = g_arr.size
    # the kernels store the state, its rate and these rows of S at the grid times (rows below gi are set)
    rows = np.arange(NY) if states_on_grid else TENSION_ROWS
    yg, sg_loc = np.full((m, NY), np.nan), np.empty((m, rows.size, ncl))
    fg = np.full((m if states_on_grid else 0, NY), np.nan)  # empty: the kernels skip the rate
    tens, dtens_loc, dtens = np.full(m, np.nan), np.empty((m, ncl)), np.full((m, G), np.nan)
    dyg = np.full((m, NY, G), np.nan) if states_on_grid else None
    y = np.array(state0.vector, dtype=float)
    S_glob = np.zeros((NY, G))
    S_glob[:, :NY] = np.eye(NY)
    residuals = np.full((strides, L.N_RESIDUALS), np.nan)
    R = np.full((strides, L.N_RESIDUALS, G), np.nan)
    events = np.full((strides, N_EV), np.nan)
    dev = np.full((strides, N_EV, G), np.nan)
    h, t, gi = 0.01, 0.0, 0
    status, flags, msg_extra = OK, 0, ""
    table = schedule.as_array()[:strides] if prescribed else None
    if g_arr.size and g_arr[0] < 0.0:
        status = sc.GRID_OUTSIDE
    for n in range(strides):
        if status not in (OK, sc.SIMULTANEOUS, sc.GRAZING, sc.LIFTOFF_AT_APEX):
            break
        y_start = y.copy()
        S_loc = np.zeros((NY, ncl))
        S_loc[:, :NY] = np.eye(NY)
        foot = np.zeros(L.N_EVENTS)
        dfoot = np.zeros((L.N_EVENTS, ncl))
        gi0 = gi
        try:
            if prescribed:
                T = float(table[n, L.T_STRIDE])
                raw = np.asarray(table[n, :L.N_EVENTS], dtype=float)
                ev = np.mod(raw, T)
                h, st, gi, fl = sc.prescribed_stride_sens(y, t, c, T, ev, ksw[n, 0], ksw[n, 1], rtol, atol, h, max_step,
                                                          S_loc, foot, dfoot, g_arr, gi, yg, fg, sg_loc, rows)
                M = _local_to_global(S_glob, dcdp, kcols, n, ncl, G, P, raw, T)
                if fl:
                    st = st if st != OK else sc.SIMULTANEOUS
                events[n, :L.N_EVENTS], events[n, L.T_STRIDE] = ev, T
            else:
                ev = np.zeros(L.N_EVENTS)
                dev_loc = np.zeros((N_EV, ncl))
                h, st, gi, fl, T = sf.forward_stride_sens(y, t, c, ksw[n, 0], ksw[n, 1], rtol, atol, h, max_step,
                                                          max_stride_time, event_tol, S_loc, ev, dev_loc, foot, dfoot,
                                                          g_arr, gi, yg, fg, sg_loc, rows)
                T = float(T)
                M = _local_to_global(S_glob, dcdp, kcols, n, ncl, G, P)
                events[n, :L.N_EVENTS], events[n, L.T_STRIDE] = ev, T
                dev[n] = dev_loc @ M
                if fl:
                    msg_extra = f"; {fl} simultaneous event pair(s) handled as one instant (their jumps commute)"
        except ZeroDivisionError:
            st = sc.DEGENERATE
        if st in (sc.STEP_TOO_SMALL, sc.NO_EVENT, sc.DEGENERATE):
            status = st
            break
        if st != OK and status == OK:
            status = st
        S_new = S_loc @ M
        if gi > gi0:
            _grid_tension(yg[gi0:gi], sg_loc[gi0:gi], rows, c, tens[gi0:gi], dtens_loc[gi0:gi])
            dtens[gi0:gi] = dtens_loc[gi0:gi] @ M
            if states_on_grid:
                dyg[gi0:gi] = sg_loc[gi0:gi] @ M
        residuals[n] = stride_residuals(y_start, y, foot, c)
        R[n] = _residual_jacobian(y_start, y, S_glob, S_new, dfoot @ M, c, dcdp, P)
        S_glob = S_new
        t += T
    if status == OK and gi < g_arr.size:
        status = sc.GRID_OUTSIDE
    R = R.reshape(strides * L.N_RESIDUALS, G)
    inv = np.empty_like(g_order)
    inv[g_order] = np.arange(g_order.size)
    event_names = tuple(f"{col}_{n}" for n in range(strides) for col in SCHEDULE_COLUMNS) if prescribed else None
    kw = {}
    if prescribed:
        kw.update(event_names=event_names, dy_end_dtau=S_glob[:, NY + P:], dres_dtau=R[:, NY + P:])
    else:
        kw.update(devents_dy0=dev[:, :, :NY], devents_dp=dev[:, :, NY:NY + P])
    if grid is not None:
        kw.update(grid=np.asarray(grid, dtype=float).reshape(-1), tension=tens[inv], dtension_dy0=dtens[inv, :NY],
                  dtension_dp=dtens[inv, NY:NY + P])
        if prescribed:
            kw["dtension_dtau"] = dtens[inv, NY + P:]
        if states_on_grid:
            kw.update(grid_state=yg[inv], grid_rate=fg[inv], dgrid_state_dy0=dyg[inv, :, :NY],
                      dgrid_state_dp=dyg[inv, :, NY:NY + P], constants=c, dconstants_dp=dcdp)
            if prescribed:
                kw["dgrid_state_dtau"] = dyg[inv, :, NY + P:]
    return Jacobians(
        mode="prescribed" if prescribed else "forward", state_names=tuple(STATE_NAMES), param_names=names,
        y_end=y, dy_end_dy0=S_glob[:, :NY], dy_end_dp=S_glob[:, NY:NY + P], residuals=residuals.reshape(-1),
        dres_dy0=R[:, :NY], dres_dp=R[:, NY:NY + P], status=int(status),
        message=sc.MESSAGES[status] + msg_extra, events=events, **kw,
    )
