"""The branch of a periodic gallop as one named parameter changes (``docs/continuation.md``).

Unknowns of a periodic stride (prescribed mode): the apex state without ``x`` (translation) and
``dz`` (0 at the apex), the 8 event times, and one energy parameter; the stride time is pinned.
Equations: the 23 independent periodicity and event residuals (:data:`layout.SOLVER_RESIDUALS`).
Why these:

* a periodic stride with every foot on the ground at its events needs
  ``mu cos(theta_s) = sin(theta_s)`` (docs/model.md section 6), so the energy parameter ``mu`` is
  solved for (``theta_s`` when the continuation parameter is ``mu`` itself);
* at fixed parameters the periodic gallops form a one-parameter family (the Floquet multiplier
  at +1, ``docs/stability.md``); pinning the stride time picks one member.

With those, ``F(x, lam) = 0`` has 23 equations in 23 unknowns plus ``lam``: a curve, which
:func:`sledmj.continuation.arclength.continue_branch` follows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from sledmj.data.gaits import gait_of_timing
from sledmj.io.solution import Solution
from sledmj.model import LIMB_TO_LEG, LEGS, Model, Schedule, State
from sledmj.model import layout as L
from sledmj.model.decision import STATE_BOUNDS
from sledmj.model.kinematics import leg_angle_to_vertical
from sledmj.model.parameters import k_pre_name, k_swing_name

#: Named pairs of legs (anatomical limbs) for the sum/difference continuation parameters.
PAIRS: dict[str, tuple[str, str]] = {"hind": ("LH", "RH"), "fore": ("LF", "RF")}
#: Free state entries: all but the translation ``x`` and ``dz`` (0 at the apex).
FREE_STATE = tuple(i for i in range(L.N_STATE) if i not in (L.X, L.DZ))
#: Scale of each free state entry (its typical size, from the decision space's bounds) and of the
#: event times in the arclength metric.
STATE_SCALE = np.array([STATE_BOUNDS[L.STATE_NAMES[i]][2] for i in FREE_STATE])
EVENT_SCALE = 0.05
#: Foot friction of the MuJoCo feet: a stance leg leaning beyond it is not admissible.
FOOT_FRICTION = 2.0


@dataclass(frozen=True)
class ContinuationParameter:
    """``lam``: a model parameter, or a leg's steady swing stiffness, or a pair's sum or difference.

    ``coefficients[name]`` is ``d value(name) / d lam`` (the map from ``lam`` to the model's
    parameters is affine); ``scale`` is its typical size (the arclength metric divides by it).
    """

    name: str
    coefficients: Mapping[str, float]
    scale: float
    origin: Mapping[str, float]  # the parameter values at lam = lam0
    lam0: float

    def values(self, lam: float) -> dict[str, float]:
        return {n: self.origin[n] + c * (lam - self.lam0) for n, c in self.coefficients.items()}

    def limits(self, model: Model) -> list[tuple[float, int, str]]:
        """``(lam, side, reason)`` of the lowest (side -1) and highest (side +1) ``lam`` at which every
        parameter it moves stays within its bounds in ``model`` (none where they are infinite); the
        reason names the bound, e.g. ``"M_L reached its upper bound 2.0"``."""
        out: dict[int, tuple[float, int, str]] = {}
        for n, c in self.coefficients.items():
            p = model.params[n]
            for edge, word in ((p.min, "lower"), (p.max, "upper")):
                if not np.isfinite(edge) or c == 0.0:
                    continue
                lam = self.lam0 + (edge - self.origin[n]) / c
                side = 1 if (c > 0) == (word == "upper") else -1
                if side in out and side * (lam - out[side][0]) >= 0:
                    continue
                if n == self.name:
                    why = f"{n} reached its {word} bound {float(edge)!r}"
                else:
                    why = (f"{self.name} reached its {'upper' if side > 0 else 'lower'} bound {lam:.6g} "
                           f"({n} at its {word} bound {float(edge)!r})")
                out[side] = (lam, side, why)
        return sorted(out.values(), key=lambda b: b[1])


def _leg_names(limb_or_leg: str) -> tuple[str, str]:
    leg = LIMB_TO_LEG.get(limb_or_leg, limb_or_leg)
    if leg not in LEGS:
        raise ValueError(f"unknown leg {limb_or_leg!r} (legs: {', '.join(LEGS)}; limbs: {', '.join(LIMB_TO_LEG)})")
    return k_pre_name(leg), k_swing_name(leg, 0)


def continuation_parameter(name: str, model: Model) -> ContinuationParameter:
    """Parse ``name``: a model parameter (``mu``, ``theta_s``, ``M_L``, ``k_t``, ...), ``k_swing_<limb>``
    (both swing stiffnesses of a steady stride's leg), ``k_swing_hind_diff`` (LH minus RH, sum held),
    ``k_swing_hind_sum`` (difference held), and the same for ``fore`` (LF, RF)."""
    v = model.params.valuesdict()
    if name.startswith("k_swing_") and name.endswith(("_diff", "_sum")):
        pair, kind = name[len("k_swing_"):].rsplit("_", 1)
        if pair not in PAIRS:
            raise ValueError(f"unknown pair {pair!r} in {name!r} (pairs: {', '.join(PAIRS)})")
        a, b = (_leg_names(x) for x in PAIRS[pair])
        sign = -1.0 if kind == "diff" else 1.0
        coeff = {a[0]: 0.5, a[1]: 0.5, b[0]: 0.5 * sign, b[1]: 0.5 * sign}
        lam0 = v[a[1]] + sign * v[b[1]]
        return ContinuationParameter(name, coeff, 10.0, {n: v[n] for n in coeff}, lam0)
    if name.startswith("k_swing_") and name.count("_") == 2:
        pre, post = _leg_names(name[len("k_swing_"):])
        return ContinuationParameter(name, {pre: 1.0, post: 1.0}, 10.0, {pre: v[pre], post: v[post]}, v[post])
    if name not in v:
        raise ValueError(f"unknown continuation parameter {name!r} (a model parameter, k_swing_<limb>, "
                         f"k_swing_hind_diff/_sum or k_swing_fore_diff/_sum)")
    return ContinuationParameter(name, {name: 1.0}, model.params[name].scale, {name: v[name]}, v[name])


def forward_differences(residual, u: np.ndarray, step: float) -> np.ndarray:
    """``dF/du`` of ``residual`` at ``u`` by forward differences, step ``step * max(1, |u_j|)``."""
    f0 = residual(u)
    J = np.empty((f0.size, u.size))
    for j in range(u.size):
        h = step * max(1.0, abs(u[j]))
        up = u.copy()
        up[j] += h
        J[:, j] = (residual(up) - f0) / h
    return J


@dataclass
class GallopSystem:
    """``F(u)`` and its Jacobian for the branch of ``solution``'s gallop in ``param``.

    ``u`` is scaled: ``[state entries / STATE_SCALE, event times / EVENT_SCALE, energy / its scale,
    lam / param.scale]``. :meth:`jacobian` is exact (``method="exact"``, the default) or by forward
    differences (``method="fd"``).
    """

    solution: Solution
    param: ContinuationParameter
    engine: object
    energy: str = "mu"
    pin: str = "t_stride"
    fd_step: float = 1e-7
    method: str = "exact"

    def __post_init__(self) -> None:
        sch = self.solution.schedule
        if sch is None or self.solution.n_strides != 1:
            raise ValueError(f"{self.solution.name}: continuation needs a single periodic stride with a schedule")
        if self.energy in self.param.coefficients:
            raise ValueError(f"the energy parameter {self.energy!r} cannot also be the continuation parameter")
        self.base = self.solution.model.params.valuesdict()
        self.T = float(sch.durations[0])
        self.energy_scale = max(abs(self.base[self.energy]), 0.1)
        self.evaluations = 0
        if self.pin not in PINS:
            raise ValueError(f"pin must be one of {', '.join(PINS)}, got {self.pin!r}")
        self.n_events = L.N_EVENTS if self.pin == "t_stride" else L.N_EVENT_COLUMNS
        self.speed = mean_speed(self.engine.simulate(self.solution.model, self.solution.state0, 1, sch))  # type: ignore[attr-defined]

    # packing ------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(FREE_STATE) + self.n_events + 1

    def pack(self, state: np.ndarray, events: np.ndarray, energy: float, lam: float) -> np.ndarray:
        return np.concatenate([np.asarray(state)[list(FREE_STATE)] / STATE_SCALE,
                               np.asarray(events)[: self.n_events] / EVENT_SCALE,
                               [energy / self.energy_scale, lam / self.param.scale]])

    def start(self) -> np.ndarray:
        s = self.solution
        return self.pack(s.state0.vector, s.schedule.as_array()[0], self.base[self.energy], self.param.lam0)

    def unpack(self, u: np.ndarray) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
        """(parameter values, apex state (16), schedule table (1 x 9)) of ``u``."""
        k = len(FREE_STATE)
        y = np.array(self.solution.state0.vector, dtype=float)
        y[list(FREE_STATE)] = u[:k] * STATE_SCALE
        y[L.DZ] = 0.0
        table = np.full((1, L.N_EVENT_COLUMNS), self.T)
        table[0, : self.n_events] = u[k: k + self.n_events] * EVENT_SCALE
        values = dict(self.base)
        values[self.energy] = float(u[k + self.n_events]) * self.energy_scale
        values.update(self.param.values(float(u[-1]) * self.param.scale))
        return values, y, table

    def model_of(self, u: np.ndarray) -> tuple[Model, State, Schedule]:
        values, y, table = self.unpack(u)
        m = self.solution.model
        return m.with_params(m.params.with_values(values)), State(y), Schedule.from_array(table)

    def lam(self, u: np.ndarray) -> float:
        return float(u[-1]) * self.param.scale

    # F and J --------------------------------------------------------------------------------
    def residual(self, u: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        try:
            model, state, schedule = self.model_of(u)
        except ValueError:  # a parameter outside its bounds
            return np.full(L.SOLVER_RESIDUALS.size + (self.pin == "speed"), np.nan)
        tr = self.engine.simulate(model, state, 1, schedule)  # type: ignore[attr-defined]
        n_eq = L.SOLVER_RESIDUALS.size + (self.pin == "speed")
        if not tr.success:
            return np.full(n_eq, np.nan)
        r = tr.residuals[0, L.SOLVER_RESIDUALS]
        return r if self.pin == "t_stride" else np.append(r, mean_speed(tr) - self.speed)

    def jacobian(self, u: np.ndarray) -> np.ndarray:
        """``dF/du``: exact (:meth:`exact`) unless ``method="fd"`` (forward differences)."""
        if self.method == "exact":
            return self.exact(u)
        return self.fd(u)

    def fd(self, u: np.ndarray) -> np.ndarray:
        """``dF/du`` by forward differences of :meth:`residual`."""
        return forward_differences(self.residual, u, self.fd_step)

    def exact(self, u: np.ndarray) -> np.ndarray:
        """``dF/du`` from the analytic engine's prescribed-mode sensitivities (``docs/derivatives.md``)."""
        from sledmj.engines.analytic.sensitivity import stride_jacobians

        model, state, schedule = self.model_of(u)
        jac = stride_jacobians(model, state, 1, schedule, rtol=1e-12, atol=1e-12)
        names = list(jac.param_names)
        rows = L.SOLVER_RESIDUALS
        k = len(FREE_STATE)
        J = np.zeros((rows.size + (self.pin == "speed"), self.n + 1))
        J[: rows.size, :k] = jac.dres_dy0[rows][:, list(FREE_STATE)] * STATE_SCALE
        J[: rows.size, k: k + self.n_events] = jac.dres_dtau[rows, : self.n_events] * EVENT_SCALE
        J[: rows.size, k + self.n_events] = jac.dres_dp[rows, names.index(self.energy)] * self.energy_scale
        dlam = sum(c * jac.dres_dp[:, names.index(n)] for n, c in self.param.coefficients.items())
        J[: rows.size, -1] = dlam[rows] * self.param.scale
        if self.pin == "speed":
            T = self.T if self.n_events == L.N_EVENTS else float(schedule.durations[0])
            dx = float(jac.y_end[L.X] - state.vector[L.X])
            ddy0 = (jac.dy_end_dy0[L.X] - np.eye(L.N_STATE)[L.X]) / T
            J[-1, :k] = ddy0[list(FREE_STATE)] * STATE_SCALE
            dtau = jac.dy_end_dtau[L.X, : self.n_events] / T
            if self.n_events == L.N_EVENT_COLUMNS:
                dtau[L.T_STRIDE] -= dx / T**2
            J[-1, k: k + self.n_events] = dtau * EVENT_SCALE
            J[-1, k + self.n_events] = jac.dy_end_dp[L.X, names.index(self.energy)] / T * self.energy_scale
            J[-1, -1] = sum(c * jac.dy_end_dp[L.X, names.index(n)] for n, c in self.param.coefficients.items()) / T * self.param.scale
        return J

    def solution_at(self, u: np.ndarray, name: str = "") -> Solution:
        model, state, schedule = self.model_of(u)
        return Solution(model, state, 1, schedule, name=name or self.solution.name,
                        meta={"source": "sledmj.continuation", "param": self.param.name, "value": self.lam(u)})


#: What fixes the member of the family of periodic orbits: the stride time, or the mean speed.
PINS = ("t_stride", "speed")


def mean_speed(traj) -> float:
    """Mean forward speed of the torso over a trajectory [sqrt(g l0)]."""
    return float((traj.states[-1, L.X] - traj.states[0, L.X]) / (traj.t[-1] - traj.t[0]))


def friction_needed(traj) -> float:
    """Largest ``|tan psi|`` of a stance leg over a trajectory (the foot friction it needs)."""
    need = 0.0
    for i in range(4):
        psi = leg_angle_to_vertical(traj.states, i)
        st = np.asarray(traj.stance)[:, i]
        if st.any():
            need = max(need, float(np.abs(np.tan(psi[st])).max()))
    return need


def admissibility(solution: Solution, engine) -> tuple[str, object]:
    """("" or why the periodic stride is not reproducible on a physical engine, the forward trajectory)."""
    fwd = engine.simulate(solution.model, solution.state0, 1)
    T = float(solution.schedule.durations[0])
    if not fwd.success:
        return f"not admissible: the event-driven run fails ({fwd.message})", fwd
    if not np.allclose(fwd.events, solution.schedule.as_array(), atol=1e-6 * T):
        return "not admissible: the event-driven run takes other events (a foot meets the ground before its touchdown)", fwd
    need = friction_needed(fwd)
    if need > FOOT_FRICTION:
        return f"not admissible: a stance leg leans beyond the feet's friction (|tan psi| {need:.2f} > {FOOT_FRICTION:g})", fwd
    return "", fwd


def gait_of(schedule: Schedule) -> str:
    return gait_of_timing(schedule.normalised_timing()[0])
