"""The periodic gallop of n strides: the system continued on a period-doubled branch (``docs/continuation.md`` 5).

Unknowns (scaled as in :class:`~sledmj.continuation.gallop.GallopSystem`): the apex state without
``x`` and ``dz``, every stride's 8 event times, the stride times ``T_0 .. T_(n-2)``, the energy
parameter and ``lam``; the period is pinned, ``T_(n-1) = n T - (T_0 + ... + T_(n-2))`` (``T``
the one-stride orbit's stride time). Equations: every stride's event consistency
(:data:`layout.EVENT_CONSISTENCY`: the feet on the ground at their events, the apex) and the sum
over the strides of the other 14 solver rows (``dx_load``, the tugline distance and start minus
end of ``dx, z, pitch, dpitch`` and the legs): a sum that telescopes to start minus end of the
whole sequence. That is ``9 n + 14`` equations in as many unknowns besides ``lam``; for ``n = 1``
it is the one-stride system with its rows reordered.

The residual comes from the engine's n-stride prescribed run; the Jacobian from each stride's
exact sensitivities (the ones the one-stride system uses), chained by
:class:`~sledmj.continuation.nstride.NStrideSystem`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sledmj.continuation.gallop import (EVENT_SCALE, FREE_STATE, FOOT_FRICTION, STATE_SCALE, GallopSystem,
                                        forward_differences, friction_needed, gait_of)
from sledmj.continuation.nstride import NStrideSystem, StrideLinearisation
from sledmj.io.solution import Solution
from sledmj.model import LEGS, Model, Schedule, State
from sledmj.model import layout as L
from sledmj.model.legs import EVENT_NAMES
from sledmj.model.parameters import k_pre_name, k_swing_name
from sledmj.stability.floquet import classify, monodromy_from_state_jacobian, to_section

#: Rows kept per stride, and rows summed over the strides (start minus end of the sequence).
EVENT_ROWS = L.EVENT_CONSISTENCY
SUMMED_ROWS = np.array([k for k in L.SOLVER_RESIDUALS if k not in L.EVENT_CONSISTENCY])
NY, NQ = L.N_STATE, L.N_EVENT_COLUMNS


@dataclass
class GallopStrides:
    """``F(u)`` and its exact Jacobian for the n-stride gallop of ``base``'s branch (module docstring)."""

    base: GallopSystem
    n: int = 2
    method: str = "exact"
    fd_step: float = 1e-7

    def __post_init__(self) -> None:
        b = self.base
        if b.pin != "t_stride":
            raise ValueError(f"the n-stride system pins the period (n stride times); pin {b.pin!r} is not supported")
        v = b.base
        bad = [leg for leg in LEGS if abs(v[k_pre_name(leg)] - v[k_swing_name(leg, 0)]) > 1e-9 * max(1.0, abs(v[k_pre_name(leg)]))]
        if bad:
            raise ValueError(f"{b.solution.name}: not a steady stride (k_pre != k_swing_0 for {', '.join(bad)}); "
                             f"its strides would differ")
        self.period = self.n * b.T
        self.evaluations = 0
        k, n = len(FREE_STATE), self.n
        N = k + L.N_EVENTS * n + (n - 1) + 2
        G = NY + NQ * n + 2
        A = np.zeros((G, N))
        z0 = np.zeros(G)
        z0[:NY] = b.solution.state0.vector
        z0[list(FREE_STATE)] = 0.0
        z0[L.DZ] = 0.0
        A[list(FREE_STATE), np.arange(k)] = STATE_SCALE
        for s in range(n):
            A[NY + NQ * s + np.arange(L.N_EVENTS), k + L.N_EVENTS * s + np.arange(L.N_EVENTS)] = EVENT_SCALE
        last = NY + NQ * (n - 1) + L.T_STRIDE
        z0[last] = self.period
        for s in range(n - 1):
            A[NY + NQ * s + L.T_STRIDE, k + L.N_EVENTS * n + s] = EVENT_SCALE
            A[last, k + L.N_EVENTS * n + s] = -EVENT_SCALE
        A[-2, -2] = b.energy_scale
        A[-1, -1] = b.param.scale
        self.chain = NStrideSystem(self._stride, n, NY, NQ, 2, EVENT_ROWS, SUMMED_ROWS, z0, A)

    # packing ------------------------------------------------------------------------------
    @property
    def param(self):
        return self.base.param

    def lift(self, u1: np.ndarray, tangent: bool = False) -> np.ndarray:
        """The one-stride unknowns ``u1`` (or a tangent) as the n-stride ones: every stride the same."""
        k = len(FREE_STATE)
        ev = u1[k:k + L.N_EVENTS]
        T = np.full(self.n - 1, 0.0 if tangent else self.base.T / EVENT_SCALE)
        return np.concatenate([u1[:k], np.tile(ev, self.n), T, u1[-2:]])

    def _values(self, p: np.ndarray) -> dict[str, float]:
        values = dict(self.base.base)
        values[self.base.energy] = float(p[0])
        values.update(self.param.values(float(p[1])))
        return values

    def model_of(self, u: np.ndarray) -> tuple[Model, State, Schedule]:
        y, taus, p = self.chain.split(u)
        m = self.base.solution.model
        return m.with_params(m.params.with_values(self._values(p))), State(y), Schedule.from_array(taus)

    def lam(self, u: np.ndarray) -> float:
        return float(u[-1]) * self.param.scale

    # F and J --------------------------------------------------------------------------------
    def _rows(self, residuals: np.ndarray) -> np.ndarray:
        return np.concatenate([*(residuals[s, EVENT_ROWS] for s in range(self.n)), residuals[:, SUMMED_ROWS].sum(axis=0)])

    def residual(self, u: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        n_eq = self.chain.n_equations
        try:
            model, state, schedule = self.model_of(u)
        except ValueError:  # a parameter outside its bounds, a stride time <= 0
            return np.full(n_eq, np.nan)
        tr = self.base.engine.simulate(model, state, self.n, schedule)  # type: ignore[attr-defined]
        return self._rows(tr.residuals) if tr.success else np.full(n_eq, np.nan)

    def _stride(self, y: np.ndarray, tau: np.ndarray, p: np.ndarray) -> StrideLinearisation:
        from sledmj.engines.analytic.sensitivity import stride_jacobians

        m = self.base.solution.model
        model = m.with_params(m.params.with_values(self._values(p)))
        jac = stride_jacobians(model, State(y), 1, Schedule.from_array(tau[None]), rtol=1e-12, atol=1e-12)
        names = list(jac.param_names)
        e = names.index(self.base.energy)

        def along(d: np.ndarray) -> np.ndarray:  # d/d(energy, lam)
            dl = sum(c * d[:, names.index(nm)] for nm, c in self.param.coefficients.items())
            return np.column_stack([d[:, e], dl])

        return StrideLinearisation(jac.y_end, jac.residuals, jac.dy_end_dy0, jac.dy_end_dtau, along(jac.dy_end_dp),
                                   jac.dres_dy0, jac.dres_dtau, along(jac.dres_dp))

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        if self.method == "exact":
            return self.chain.evaluate(u)[1]
        return forward_differences(self.residual, u, self.fd_step)

    def solution_at(self, u: np.ndarray, name: str = "") -> Solution:
        """The n-stride solution file of ``u`` (the swing stiffnesses of strides 1.. copied from stride 0)."""
        model, state, schedule = self.model_of(u)
        p = model.params
        extra = [replace(p[k_swing_name(leg, 0)], name=k_swing_name(leg, s)) for s in range(1, self.n) for leg in LEGS
                 if k_swing_name(leg, s) not in p]
        return Solution(model.with_params(p.extend(extra)), state, self.n, schedule, name=name or self.base.solution.name,
                        meta={"source": "sledmj.continuation", "param": self.param.name, "value": self.lam(u),
                              "strides": self.n})


def apex_states(traj, n: int) -> np.ndarray:
    """(n + 1) x 16: the apex states at the start of each of ``n`` strides and at the end."""
    ends = [int(np.flatnonzero(np.asarray(traj.stride) == s)[-1]) for s in range(n)]
    return np.vstack([traj.states[0], traj.states[ends]])


def amplitude(apexes: np.ndarray) -> float:
    """Largest distance of a stride's start apex from the first one in section coordinates (the load
    measured from the torso), each divided by its scale: 0 on a period-1 orbit."""
    s = np.array([to_section(y) for y in apexes[:-1]]) / STATE_SCALE
    return float(np.linalg.norm(s[1:] - s[0], axis=1).max()) if len(s) > 1 else 0.0


def check_strides(sol: Solution, engine) -> tuple[str, object]:
    """("" or why the n-stride orbit is not reproducible by the event-driven run, the forward trajectory)."""
    n = sol.n_strides
    fwd = engine.simulate(sol.model, sol.state0, n)
    if not fwd.success:
        return f"not admissible: the event-driven run fails ({fwd.message})", fwd
    T = float(np.max(sol.schedule.durations))
    if not np.allclose(fwd.events, sol.schedule.as_array(), atol=1e-6 * T):
        return "not admissible: the event-driven run takes other events (a foot meets the ground before its touchdown)", fwd
    need = friction_needed(fwd)
    if need > FOOT_FRICTION:
        return f"not admissible: a stance leg leans beyond the feet's friction (|tan psi| {need:.2f} > {FOOT_FRICTION:g})", fwd
    return "", fwd


def edge_event(schedule: Schedule, *, tol: float = 1e-3) -> str:
    """The first event within ``tol`` (a fraction of its stride time) of its stride's start or end
    apex, as ``"FR_LO of stride 1"``, or "" (where an event crosses the section the prescribed
    system is not smooth and the branch of this footfall sequence ends)."""
    for s, row in enumerate(schedule.as_array()):
        T = row[L.T_STRIDE]
        for e in range(L.N_EVENTS):
            if min(row[e], T - row[e]) < tol * T:
                return f"{EVENT_NAMES[e]} of stride {s}"
    return ""


def gaits_of(schedule: Schedule) -> list[str]:
    table = schedule.as_array()
    return [gait_of(Schedule.from_array(table[s:s + 1])) for s in range(schedule.n_strides)]


def floquet_n(sol: Solution) -> tuple[np.ndarray, int, float]:
    """(multipliers, neutral index, spectral radius) of the n-stride return map (exact, forward mode)."""
    from sledmj.engines.analytic.sensitivity import stride_jacobians

    jac = stride_jacobians(sol.model, sol.state0, sol.n_strides, None, rtol=1e-12, atol=1e-12)
    if jac.status != 0:
        raise RuntimeError(jac.message)
    return classify(monodromy_from_state_jacobian(jac.dy_end_dy0))
