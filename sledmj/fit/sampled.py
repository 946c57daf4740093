"""The fit's sampled terms (admissibility, friction) and their exact Jacobian.

The admissibility and friction entries of a :class:`~sledmj.fit.problem.FitProblem`'s cost vector
are ``max(0, .)`` of functions of the state at sample times (``start_k + u T_k``) and at events
(``start_k + mod(tau_e, T_k)``). Their derivative with respect to the decision vector is that of
the function at the state, through the state's exact sensitivity at those times
(:func:`sledmj.fit.sample_sens.sample_states`), plus the function's rate times the derivative of
the sample's time within its stride; 0 for an inactive entry (docs/derivatives.md, "the fit's
sampled terms"). A re-emergence row (the smallest distance over a swing run,
:func:`sledmj.fit.admissibility.reemergence`) is its best sample's, that sample held fixed.
Forward differences remain for what the sensitivities cannot give.
"""

from __future__ import annotations

import math

import numpy as np

from sledmj.fit.admissibility import ADMISSIBILITY_SAMPLES, FRICTION_SAMPLES, N_FRICTION, N_VIOLATIONS, sample_fractions, sampled_jacobian
from sledmj.model.layout import N_EVENT_COLUMNS, N_EVENTS, N_STATE, T_STRIDE
from sledmj.solvers.chain import FAILED_STATUS as _FAILED_STATUS, DecisionChain


def sampled_rows(problem, sim) -> tuple[np.ndarray, ...]:
    """Every admissibility and friction entry: (weight scale, kind, leg, stride, fraction u or -1,
    event column or -1), in the order of the cost vector."""
    n, ns = problem.n_strides, ADMISSIBILITY_SAMPLES
    cols = []
    if problem.n_admissibility:
        m = n * ns * N_VIOLATIONS
        s_idx = np.arange(m) // N_VIOLATIONS
        cols.append((np.full(m, math.sqrt(problem.weights.admissibility)), sim.adm_kinds, np.arange(m) % N_VIOLATIONS,
                     s_idx // ns, sim.adm_fractions, np.full(m, -1)))
    if problem.n_friction:
        nf = FRICTION_SAMPLES
        uf = sample_fractions(nf)
        j = np.arange(n * N_FRICTION) % N_FRICTION
        sampled = j < 4 * nf
        cols.append((np.full(j.size, math.sqrt(problem.weights.friction)), sim.fric_kinds, sim.fric_legs,
                     np.arange(j.size) // N_FRICTION, np.where(sampled, uf[np.minimum(j // 4, nf - 1)], -1.0),
                     np.where(sampled, -1, j - 4 * nf)))
    return tuple(np.concatenate(c) for c in zip(*cols))


def sampled_rows_jacobian(problem, x: np.ndarray, sim, values: dict[str, float], y0: np.ndarray,
                          table: np.ndarray, chain: DecisionChain) -> np.ndarray:
    """Exact derivatives of the admissibility and friction entries (0 where an entry's ``max(0, .)``
    is inactive): the state and its sensitivity at the active entries' times
    (:func:`sledmj.fit.sample_sens.sample_states`) through :func:`sampled_jacobian`.
    Forward-difference columns where those cannot be had (an engine without the
    integrator settings, a non-differentiable stride)."""
    from sledmj.fit.sample_sens import sample_states

    n = problem.n_strides
    scale, kinds, legs, stride, u, event = sampled_rows(problem, sim)
    out = np.zeros((kinds.size, x.size))
    active = np.flatnonzero(kinds != 0)
    if active.size == 0:
        return out
    starts, t = [], 0.0
    for k in range(n):  # as the engine's loop adds them
        starts.append(t)
        t += float(table[k, T_STRIDE])
    starts = np.array(starts)
    T = table[:n, T_STRIDE]
    raw = table[:n, :N_EVENTS]
    st, ua, ea = stride[active], u[active], event[active]
    local = np.where(ea >= 0, np.mod(raw[st, np.maximum(ea, 0)], T[st]), ua * T[st])
    settings = {k: getattr(problem.engine, k, None) for k in ("rtol", "atol", "max_step")}
    if any(v is None for v in settings.values()):
        return sampled_differences(problem, x, sim)
    try:
        ss = sample_states(problem.runner.model, values, y0, n, table, starts[st] + local, **settings)
    except (ValueError, ZeroDivisionError, FloatingPointError):
        return sampled_differences(problem, x, sim)
    if ss.status in _FAILED_STATUS or not np.all(np.isfinite(ss.dy)):
        return sampled_differences(problem, x, sim)
    P = len(ss.param_names)
    G = N_STATE + P + N_EVENT_COLUMNS * n
    dlocal = np.zeros((active.size, G))
    base = N_STATE + P + N_EVENT_COLUMNS * st
    ev = ea >= 0
    dlocal[~ev, base[~ev] + T_STRIDE] = ua[~ev]  # u T_k
    rows = np.flatnonzero(ev)
    dlocal[rows, base[rows] + ea[rows]] = 1.0  # mod(raw_e, T_k) = raw_e - floor(raw_e / T_k) T_k
    dlocal[rows, base[rows] + T_STRIDE] = -np.floor(raw[st[rows], ea[rows]] / T[st[rows]])
    Jg = sampled_jacobian(ss, kinds[active], legs[active], dlocal)
    out[active] = scale[active, None] * chain.apply(Jg[:, :N_STATE], Jg[:, N_STATE:N_STATE + P], Jg[:, N_STATE + P:])
    return out

def sampled_differences(problem, x: np.ndarray, sim) -> np.ndarray:
    """Forward-difference columns of the admissibility and friction entries while one is positive; 0 otherwise."""
    L = problem.layout
    sl = slice(L.admissibility.start, max(L.admissibility.stop, L.friction.stop))
    a0 = problem._residuals_of(sim, problem.weights.residual)[sl]
    out = np.zeros((a0.size, x.size))
    if not np.any(a0 > 0):
        return out
    for j in range(x.size):
        h = 1e-6 * max(1.0, abs(x[j]))
        if x[j] + h > problem.upper[j]:
            h = -h
        xp = x.copy()
        xp[j] += h
        sp = problem._simulate(xp)
        if sp.events is not None:
            out[:, j] = (problem._residuals_of(sp, problem.weights.residual)[sl] - a0) / h
    return out
