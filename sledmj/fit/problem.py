"""The fitting problem: a decision vector -> simulated strides -> the cost vector (:mod:`sledmj.fit.cost`).

:class:`FitProblem` holds a named decision space, a target and weights. Each evaluation turns
the scaled decision vector into plain values, an apex state and (prescribed mode) a schedule
table, and simulates them through the engine's :class:`~sledmj.engines.Runner` (prepared once):
the problem never tests which engine it holds, only what the engine declares it supports.

:meth:`FitProblem.jacobian` is exact where the engine has derivatives (prescribed mode,
``derivatives="exact"``, the default): the engine's stride sensitivities
(:func:`sledmj.engines.base.jacobians`) chained to the scaled decision vector
(:class:`sledmj.solvers.chain.DecisionChain`) through each term (see :meth:`FitProblem.exact_jacobian`);
elsewhere, and with ``derivatives="fd"``, forward differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from sledmj.data.gaits import gait_of_timing
from sledmj.engines import Engine, require
from sledmj.fit.admissibility import ADMISSIBILITY_SAMPLES, N_FRICTION, N_VIOLATIONS, _admissibility, _friction
from sledmj.fit.admissibility import FOOT_FRICTION, FRICTION_MARGIN, FRICTION_SAMPLES
from sledmj.fit.scores import Scores, Target, weighted
from sledmj.fit.terms import FAILED_ENTRY, CostLayout, CostWeights, Evaluation, TemplateTerms
from sledmj.io.solution import Solution
from sledmj.model import Parameters, Trajectory
from sledmj.model.decision import DEFAULT_FREE_STATE, DecisionMap, pack, unpack
from sledmj.model.layout import ACTIVE_RESIDUALS, EVENT_CONSISTENCY, SOLVER_RESIDUALS, STATE_INDEX, STATE_NAMES, T_STRIDE
from sledmj.model.parameters import delta_k_swing
from sledmj.model.schedule import Schedule
from sledmj.model.system import Model
from sledmj.engines.base import jacobians as engine_jacobians
from sledmj.fit.terms import _ANAT, _TIMING_TD
from sledmj.model.layout import N_EVENTS
from sledmj.solvers.chain import FAILED_STATUS as _FAILED_STATUS, DecisionChain
from sledmj.solvers.steps import fd_jacobian

#: How :meth:`FitProblem.jacobian` differentiates: exactly (engine sensitivities) or by differences.
DERIVATIVES = ("exact", "fd")

Mode = Literal["prescribed", "forward"]
Kind = Literal["gait", "transition"]

#: Consistency residuals of one stride of a transition: feet on the ground at their 8 events, apex.
EVENT_RESIDUALS = EVENT_CONSISTENCY


def consistency_residuals(kind: Kind) -> np.ndarray:
    """The residuals (of the 27) a fit of ``kind`` constrains in each stride."""
    return ACTIVE_RESIDUALS if kind == "gait" else EVENT_CONSISTENCY


@dataclass
class _Sim:
    traj: Trajectory | None
    events: np.ndarray | None  # (strides x 9)
    tension: np.ndarray | None  # concatenated over the target's grids
    consistency: np.ndarray | None
    admissibility: np.ndarray | None = None
    adm_kinds: np.ndarray | None = None
    adm_fractions: np.ndarray | None = None  # stride fraction of each admissibility entry's time
    friction: np.ndarray | None = None
    fric_kinds: np.ndarray | None = None
    fric_legs: np.ndarray | None = None


class FitProblem:
    """A decision space, a target and weights: ``x -> cost`` (``x`` scaled: value / scale).

    Build it with :meth:`from_solution`. ``space`` is the named decision space (its ``vary``
    flags choose the decision vector); ``model`` supplies the options; ``target`` has one entry
    per stride simulated. The prescribed mode needs an engine that supports it; a request the
    engine does not support raises :class:`~sledmj.errors.UnsupportedError`.
    """

    def __init__(self, space: Parameters, model: Model, target: Target, weights: CostWeights, *,
                 kind: Kind, mode: Mode = "prescribed", engine: Engine | None = None,
                 ties: dict[str, str | tuple[str, float]] | None = None, derivatives: str = "exact"):
        if derivatives not in DERIVATIVES:
            raise ValueError(f"derivatives must be one of {DERIVATIVES}, got {derivatives!r}")
        #: ``"exact"`` or ``"fd"``: how :meth:`jacobian` differentiates (exact needs an engine with
        #: derivatives and the prescribed mode; elsewhere it differences either way).
        self.derivatives = derivatives
        if kind not in ("gait", "transition"):
            raise ValueError(f"kind must be 'gait' or 'transition', got {kind!r}")
        if mode not in ("prescribed", "forward"):
            raise ValueError(f"mode must be 'prescribed' or 'forward', got {mode!r}")
        self.ties: dict[str, tuple[str, float]] = {
            dep: (src, 0.0) if isinstance(src, str) else (str(src[0]), float(src[1])) for dep, src in (ties or {}).items()}
        for dep, (src, _) in self.ties.items():
            if dep not in space or src not in space:
                raise ValueError(f"tie {dep} = {src}: unknown parameter")
            if space[dep].vary:
                raise ValueError(f"tie {dep} = {src}: a tied parameter cannot vary itself")
        if engine is None:
            from sledmj.engines.analytic import AnalyticEngine

            engine = AnalyticEngine(dense=True)
        require(engine, mode=mode, dense_output=(weights.admissibility > 0 or weights.friction > 0) and mode == "prescribed")
        self.space = space
        self.model = model
        self.target = target
        self.weights = weights
        self.kind = kind
        self.mode = mode
        self.n_strides = target.n_strides
        self.engine = engine
        self.runner = engine.prepare(model)
        self.map = DecisionMap(space, self.n_strides) if mode == "prescribed" else None
        self.names = space.varying()
        self.scale = np.array([space[n].scale for n in self.names])
        self.lower, self.upper = space.bounds(scaled=True)
        self.evaluations = 0
        self.terms = TemplateTerms(target, weights)
        self._cons_idx = consistency_residuals(kind)
        keep = np.flatnonzero(np.isin(self._cons_idx, SOLVER_RESIDUALS)) if kind == "gait" else np.arange(self._cons_idx.size)
        #: Rows of :meth:`consistency` that are independent (what Newton steps solve): for a gait
        #: the solver's set (without the tension and the periodic dz), for a transition all.
        self.newton_rows = np.array([s * self._cons_idx.size + k for s in range(self.n_strides) for k in keep])
        self.n_template = self.terms.n_template
        self.n_order = self.terms.n_order
        #: Named slices of :meth:`residuals`.
        self.layout = CostLayout.build(self.n_strides, self.terms.force_exp.size, self.n_order,
                                       self.n_strides * self._cons_idx.size, self.n_admissibility, self.n_friction)
        self._chain: DecisionChain | None = None
        self._friction_limit = FOOT_FRICTION - FRICTION_MARGIN
        self._last: tuple[bytes, _Sim] | None = None
        #: Exact Jacobians computed (each one simulation with sensitivities).
        self.jacobian_evaluations = 0

    # Construction ---------------------------------------------------------------------------
    @classmethod
    def from_solution(cls, solution: Solution, target: Target, weights: CostWeights, *, kind: Kind,
                      mode: Mode = "prescribed", engine: Engine | None = None,
                      free_state: Sequence[str] = DEFAULT_FREE_STATE,
                      ties: dict[str, str | tuple[str, float]] | None = None,
                      derivatives: str = "exact") -> "FitProblem":
        """The problem whose decision space starts at ``solution`` (its parameters' vary flags and bounds)."""
        if solution.schedule is None and mode == "prescribed":
            raise ValueError(f"solution {solution.name!r} has no schedule: the prescribed mode needs one")
        schedule = solution.schedule if solution.schedule is not None else _nominal_schedule(target)
        space = pack(solution.model, solution.state0, schedule, free_state=free_state, free_events=mode == "prescribed")
        return cls(space, solution.model, target, weights, kind=kind, mode=mode, engine=engine, ties=ties,
                   derivatives=derivatives)

    def with_engine(self, engine: Engine) -> "FitProblem":
        """The same problem (space, target, weights, friction limit) simulated by another engine."""
        out = FitProblem(self.space, self.model, self.target, self.weights, kind=self.kind, mode=self.mode,
                         engine=engine, ties=self.ties, derivatives=self.derivatives)
        out.friction_limit = self.friction_limit
        return out

    @property
    def has_exact_jacobian(self) -> bool:
        """Whether :meth:`jacobian` is exact: ``derivatives="exact"``, the prescribed mode and an
        engine with derivatives (:attr:`Capabilities.derivatives`)."""
        return self.derivatives == "exact" and self.mode == "prescribed" and self.engine.capabilities.derivatives

    def precise(self) -> "FitProblem":
        """This problem at tolerance 1e-12 (for Newton steps on ``R``), where the engine has tolerances.

        At the fit's 1e-10 the unlocated slack/taut switches of the tugline leave ~1e-7 of noise
        in the load residuals, the size of the last Newton steps; at 1e-12 they are smooth. An
        engine without tolerances (:attr:`Capabilities.tolerance`) is kept as it is.
        """
        if not self.engine.capabilities.tolerance:
            return self
        return self.with_engine(self.engine.with_tolerance(1e-12, 1e-12))  # type: ignore[attr-defined]

    @property
    def n(self) -> int:
        """Length of the decision vector."""
        return len(self.names)

    def x0(self) -> np.ndarray:
        """The scaled decision vector of the space's own values (clipped into the bounds)."""
        return np.clip(self.space.as_vector(scaled=True), self.lower, self.upper)

    # Simulation -----------------------------------------------------------------------------
    def _arrays(self, x: np.ndarray) -> tuple[dict[str, float], np.ndarray, np.ndarray | None]:
        values, y0, table = self._raw_arrays(x)
        for dep, (src, offset) in self.ties.items():
            values[dep] = values[src] + offset
        return values, y0, table

    def _raw_arrays(self, x: np.ndarray) -> tuple[dict[str, float], np.ndarray, np.ndarray | None]:
        if self.map is not None:
            return self.map.arrays(x)
        v = np.clip(np.asarray(x, dtype=float), self.lower, self.upper) * self.scale
        values = {n: p.value for n, p in self.space.items() if not n.startswith(("state.", "event."))}
        y0 = np.array([self.space.value(f"state.{n}") for n in STATE_NAMES])
        for name, xi in zip(self.names, v):
            if name.startswith("state."):
                y0[STATE_INDEX[name[6:]]] = xi
            elif not name.startswith("event."):
                values[name] = float(xi)
        return values, y0, None

    def _simulate(self, x: np.ndarray) -> _Sim:
        """The simulation of ``x``; the last one is kept, so that the Jacobian at the point whose
        residuals were just taken (each Levenberg-Marquardt step) does not simulate it again."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        sim = self._simulate_new(x)
        self._last = (key, sim)
        return sim

    def _simulate_new(self, x: np.ndarray) -> _Sim:
        self.evaluations += 1
        values, y0, table = self._arrays(x)
        n = self.n_strides
        try:
            traj = self.runner.simulate(values, y0, n, table)
        except (ValueError, ZeroDivisionError, FloatingPointError):  # unphysical geometry
            return _Sim(None, None, None, None)
        if not traj.success or traj.n_strides < n or not np.all(np.isfinite(traj.events[:n])):
            return _Sim(traj, None, None, None)
        events = traj.events[:n]
        times = [traj.stride_start[k] + g * events[k, T_STRIDE] for k, g in enumerate(self.terms.grids)]
        tension = traj.tension_at(np.concatenate(times))
        cons = traj.residuals[:n][:, self._cons_idx].ravel()
        if not (np.all(np.isfinite(tension)) and np.all(np.isfinite(cons))):
            return _Sim(traj, None, None, None)
        sim = _Sim(traj, events, tension, cons)
        if self.n_admissibility:
            sim.admissibility, sim.adm_kinds, sim.adm_fractions = _admissibility(traj, values, n, ADMISSIBILITY_SAMPLES)
        if self.n_friction:
            sim.friction, sim.fric_kinds, sim.fric_legs = _friction(traj, n, FRICTION_SAMPLES, self.friction_limit)
        return sim

    def simulate(self, x: np.ndarray) -> Trajectory | None:
        """The trajectory of ``x`` (None if the engine could not start)."""
        return self._simulate(x).traj

    def simulates(self, x: np.ndarray) -> bool:
        """Whether the strides of ``x`` simulate (the kept simulation where ``x`` was the last point
        run: no extra run then). A failed point's residuals are filled with
        :data:`~sledmj.fit.terms.FAILED_ENTRY`, a finite cost that a large penalty weight can make
        look cheap; the fitter and the projection treat it as infinite instead."""
        return self._simulate(x).events is not None

    # Cost -----------------------------------------------------------------------------------
    def residuals(self, x: np.ndarray, *, residual_weight: float | None = None) -> np.ndarray:
        """The vector whose squared norm is :meth:`cost` (slices: :attr:`layout`)."""
        wr = self.weights.residual if residual_weight is None else residual_weight
        sim = self._simulate(x)
        return self._residuals_of(sim, wr)

    @property
    def n_admissibility(self) -> int:
        on = self.weights.admissibility > 0 and self.mode == "prescribed"
        return self.n_strides * ADMISSIBILITY_SAMPLES * N_VIOLATIONS if on else 0

    @property
    def friction_limit(self) -> float:
        """The largest ``|tan psi|`` of a stance leg the friction term leaves free: the feet's
        friction coefficient less a margin (:data:`sledmj.fit.admissibility.FRICTION_MARGIN`)."""
        return self._friction_limit

    @friction_limit.setter
    def friction_limit(self, value: float) -> None:
        self._friction_limit = float(value)
        self._last = None

    @property
    def n_friction(self) -> int:
        """Entries of the friction term (:func:`sledmj.fit.admissibility.friction_violations`), 0 if off."""
        on = self.weights.friction > 0 and self.mode == "prescribed"
        return self.n_strides * N_FRICTION if on else 0

    def _residuals_of(self, sim: _Sim, wr: float) -> np.ndarray:
        if sim.events is None:
            return np.full(self.layout.size, FAILED_ENTRY)
        parts = [self.terms.residuals(sim.events, sim.tension), math.sqrt(wr) * sim.consistency]
        if self.n_admissibility:
            parts.append(math.sqrt(self.weights.admissibility) * sim.admissibility)
        if self.n_friction:
            parts.append(math.sqrt(self.weights.friction) * sim.friction)
        return np.concatenate(parts)

    def consistency(self, x: np.ndarray) -> np.ndarray:
        """The constrained residuals ``R`` alone (NaN-free; FAILED_ENTRY-filled on failure)."""
        sim = self._simulate(x)
        if sim.consistency is None:
            return np.full(self.n_strides * self._cons_idx.size, FAILED_ENTRY)
        return sim.consistency

    def cost(self, x: np.ndarray, *, residual_weight: float | None = None) -> float:
        r = self.residuals(x, residual_weight=residual_weight)
        return float(r @ r)

    def evaluate(self, x: np.ndarray, *, residual_weight: float | None = None) -> Evaluation:
        """Cost, its terms and the scores at ``x``."""
        wr = self.weights.residual if residual_weight is None else residual_weight
        sim = self._simulate(x)
        r = self._residuals_of(sim, wr)
        if sim.events is None:
            nan = float("nan")
            msg = sim.traj.message if sim.traj is not None else "simulation could not start"
            return Evaluation(float(r @ r), {}, Scores(nan, nan, nan, nan, nan), nan, False, msg)
        rt, rf, rd = self.terms.scores(sim.events, sim.tension)
        cons_norm = float(np.linalg.norm(sim.consistency))
        full = float(np.linalg.norm(sim.traj.residuals[: self.n_strides]))
        extras = {} if self.kind == "gait" else {"residual_norm_all": full}
        sc = Scores(rt, rf, rd, weighted(rt, rf, rd), residual_norm=cons_norm, extras=extras)  # R2_w: equal weights, as the paper's
        L = self.layout
        terms = {"timing": float(r[L.timing] @ r[L.timing]), "force": float(r[L.force] @ r[L.force]),
                 "duration": float(r[L.duration] @ r[L.duration]), "residual": float(wr * cons_norm**2)}
        if self.n_order:
            terms["order"] = float(r[L.order] @ r[L.order])
        if self.n_admissibility:
            terms["admissibility"] = float(self.weights.admissibility * sim.admissibility @ sim.admissibility)
            extras["admissibility_max"] = float(np.max(sim.admissibility))
        if self.n_friction:
            terms["friction"] = float(self.weights.friction * sim.friction @ sim.friction)
        timing = self.terms.timing_of(sim.events)
        return Evaluation(float(r @ r), terms, sc, cons_norm, True, "completed", tuple(gait_of_timing(t) for t in timing))

    # Back to objects ------------------------------------------------------------------------
    def to_solution(self, x: np.ndarray, *, name: str = "", meta: dict | None = None) -> Solution:
        """The :class:`Solution` of ``x``: prescribed mode keeps the schedule, forward mode has none."""
        decision = self.space.update_from_vector(np.asarray(x, dtype=float), scaled=True, clip=True)
        if self.ties:
            decision = decision.with_values({dep: _within(decision[dep], decision[src].value + off)
                                             for dep, (src, off) in self.ties.items()})
        model, state0, schedule = unpack(decision, self.model, self.n_strides)
        # every model parameter keeps its own bounds; the vary flags are those of the fit
        return Solution(model, state0, self.n_strides, schedule if self.mode == "prescribed" else None,
                        name=name, meta=dict(meta or {}))

    def decision_values(self, x: np.ndarray) -> dict[str, float]:
        """``{name: value}`` of the varying entries of ``x`` (unscaled), and of the tied ones."""
        v = np.clip(np.asarray(x, dtype=float), self.lower, self.upper) * self.scale
        out = {n: float(xi) for n, xi in zip(self.names, v)}
        for dep, (src, off) in self.ties.items():
            out[dep] = (out[src] if src in out else self.space[src].value) + off
        return out

    def delta_k_swing(self, x: np.ndarray) -> dict[str, float]:
        """The paper's Delta k_swing at ``x`` (:func:`sledmj.model.parameters.delta_k_swing`), by limb."""
        return delta_k_swing(self._arrays(x)[0])

    def jacobian(self, x: np.ndarray, r0: np.ndarray | None = None, *, residual_weight: float | None = None,
                 step: float = 1e-6, consistency_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(r, J)``: :meth:`residuals` (or :meth:`consistency`) at ``x`` and its Jacobian.

        Exact (:meth:`exact_jacobian`) where :attr:`has_exact_jacobian`, else forward differences
        of step ``step`` (stepping backwards at an upper bound); ``r0``, if given, is ``f(x)``
        (used by the differences; the exact path returns its own, equal to it).
        """
        x = np.asarray(x, dtype=float)
        if self.has_exact_jacobian:
            out = self.exact_jacobian(x, residual_weight=residual_weight, consistency_only=consistency_only)
            if out is not None:
                return out
        return self.fd_jacobian(x, r0, residual_weight=residual_weight, step=step, consistency_only=consistency_only)

    def fd_jacobian(self, x: np.ndarray, r0: np.ndarray | None = None, *, residual_weight: float | None = None,
                    step: float = 1e-6, consistency_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Forward-difference Jacobian of :meth:`residuals` (or of :meth:`consistency`) at ``x``
        (stepping backwards at an upper bound). Where the runner simulates batches
        (``simulate_batch``: the MuJoCo engine, forward mode) the perturbed strides run in one
        batch call (:func:`sledmj.fit.batched.batched_fd_jacobian`), with the same columns."""
        from sledmj.fit.batched import batched_fd_jacobian

        f = self.consistency if consistency_only else (lambda z: self.residuals(z, residual_weight=residual_weight))
        x = np.asarray(x, dtype=float)
        out = batched_fd_jacobian(self, f, x, r0, step)
        if out is not None:
            return out
        r0 = f(x) if r0 is None else r0
        return r0, fd_jacobian(f, x, r0, self.lower, self.upper, step)

    def _chain_for(self, param_names: tuple[str, ...]) -> DecisionChain:
        if self._chain is None or self._chain.param_names != param_names:
            self._chain = DecisionChain(self.names, self.scale, param_names, self.n_strides,
                                        ties={dep: src for dep, (src, _) in self.ties.items()})
        return self._chain

    def exact_jacobian(self, x: np.ndarray, *, residual_weight: float | None = None,
                       consistency_only: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
        """``(r, J)`` with the exact Jacobian of :meth:`residuals` (or :meth:`consistency`), or None
        where the strides cannot be differentiated (a failed simulation: the caller differences).

        One simulation (the residuals, the trajectory for the tension's time derivative and the
        admissibility samples) and one with sensitivities (:func:`sledmj.engines.base.jacobians`,
        the tension on the target's grids). Term by term, ``d/dx`` of:

        * timing: ``mod(tau_e, T) / T``, whose derivative is ``dtau_e / T - tau_e dT / T^2`` (the
          schedule entries are decision variables themselves);
        * force: the tension at ``t = t_k + u T_k`` (``t_k`` the stride's start): the engine's
          derivative at a fixed time ``u T_k`` into the stride plus the tension's time derivative
          (``k_t (r . dr/dt) / |r|`` while taut, 0 slack) times ``u dT_k``;
        * duration: ``dT``; consistency: the engine's residual derivatives;
        * order (non-smooth, ``max(0, m - gap)``): the one-sided derivative, ``-d gap`` where the
          term is positive and 0 where it is 0;
        * admissibility and friction (``max(0, .)`` of functions of the state at sample and event
          times): the state's exact sensitivity at the active entries' times
          (:meth:`_sampled_jacobian`; ``u dT_k`` or the event's ``dtau`` times the state's rate
          for the moving sample time), and 0 (the one-sided derivative of an inactive
          constraint) elsewhere;

        every column times 0 where the entry lies outside its bounds (held there by clipping).
        """
        x = np.asarray(x, dtype=float)
        wr = self.weights.residual if residual_weight is None else residual_weight
        values, y0, table = self._arrays(x)
        n = self.n_strides
        T = table[:n, T_STRIDE]
        starts = np.concatenate([[0.0], np.cumsum(T)[:-1]])
        u = [np.asarray(g, dtype=float) for g in self.terms.grids]
        times = np.concatenate([starts[k] + g * T[k] for k, g in enumerate(u)])
        sim = self._simulate(x)
        if sim.events is None:
            return None
        try:
            jj = engine_jacobians(self.runner, values, y0, n, table, grid=None if consistency_only else times)
        except (ValueError, ZeroDivisionError, FloatingPointError):
            return None
        if jj.status in _FAILED_STATUS or not np.all(np.isfinite(jj.dres_dp)):
            return None
        self.jacobian_evaluations += 1
        chain = self._chain_for(tuple(jj.param_names))
        inside = DecisionChain.mask(x, self.lower, self.upper)
        rows = np.concatenate([k * 27 + self._cons_idx for k in range(n)])
        Jc = chain.apply(jj.dres_dy0, jj.dres_dp, jj.dres_dtau)[rows]
        if consistency_only:
            return sim.consistency, Jc * inside
        r = self._residuals_of(sim, wr)
        w, tt = self.weights, self.terms
        E = chain.event_rows().reshape(n, 9, -1)  # d schedule entry / dx
        ET = E[:, T_STRIDE]
        raw = table[:n, :N_EVENTS]
        d_timing = E[:, :N_EVENTS] / T[:, None, None] - (raw / T[:, None] ** 2)[:, :, None] * ET[:, None, :]
        d_timing = d_timing[:, _ANAT]  # strides x 8 x n, anatomical order
        parts = [math.sqrt(w.timing / tt.ss_timing) * d_timing.reshape(n * N_EVENTS, -1)]
        # tension at t = start_k + u T_k: at fixed t, plus its time derivative times dt/dx
        # (the engine's derivative at a grid time of stride k holds the time since the stride's start
        # fixed: the earlier strides' times do not move it; tests/test_fit_jacobian.py checks this
        # against differences over two strides)
        dF = chain.apply(jj.dtension_dy0, jj.dtension_dp, jj.dtension_dtau)
        dt = np.vstack([g[:, None] * ET[k][None, :] for k, g in enumerate(u)])
        # a sample at a stride's very start (u = 0, stride k >= 1) is the engine's left limit, in
        # stride k-1 at a fixed time: its time moves with the earlier strides' T as well
        first = np.cumsum([0] + [g.size for g in u[:-1]])
        for k in range(1, n):
            if u[k].size and u[k][0] == 0.0:
                dt[first[k]] += ET[:k].sum(axis=0)
        dF += self._tension_rate(sim.traj, times, values)[:, None] * dt
        parts.append(math.sqrt(w.force / tt.ss_force) * dF)
        parts.append(np.sqrt(w.duration * tt.u2 / tt.ss_duration)[:, None] * ET)
        if self.n_order:
            td = np.mod(tt.timing_of(sim.events), 1.0)[:, _TIMING_TD]
            dtd = d_timing[:, _TIMING_TD]
            Jo = []
            for k, pairs in enumerate(tt.order_pairs):
                for a, b, m in pairs:
                    active = m - (td[k, b] - td[k, a]) > 0.0
                    Jo.append(-(dtd[k, b] - dtd[k, a]) if active else np.zeros(dtd.shape[2]))
            parts.append(math.sqrt(w.order) * np.array(Jo))
        parts.append(math.sqrt(wr) * Jc)
        if self.n_admissibility or self.n_friction:
            parts.append(self._sampled_jacobian(x, sim, values, y0, table, chain))
        return r, np.vstack(parts) * inside

    @staticmethod
    def _tension_rate(traj: Trajectory, times: np.ndarray, values: dict[str, float]) -> np.ndarray:
        """Time derivative of the tugline tension along ``traj`` at ``times`` (0 where slack)."""
        y = traj.dense(times)
        rx, rz = y[:, 0] - y[:, 14], y[:, 2] - values["H_L"]
        d = np.hypot(rx, rz)
        taut = d > values["l_t"]
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = values["k_t"] * (rx * (y[:, 1] - y[:, 15]) + rz * y[:, 3]) / d
        return np.where(taut, rate, 0.0)

    def _sampled_jacobian(self, x: np.ndarray, sim: _Sim, values: dict[str, float], y0: np.ndarray,
                          table: np.ndarray, chain: DecisionChain) -> np.ndarray:
        """Exact derivatives of the admissibility and friction entries (:func:`sledmj.fit.sampled.sampled_rows_jacobian`)."""
        from sledmj.fit.sampled import sampled_rows_jacobian

        return sampled_rows_jacobian(self, x, sim, values, y0, table, chain)


def _within(p, value: float) -> float:
    """``value`` widened into a parameter's bounds check: a tied value may not leave them."""
    return float(min(max(value, p.min), p.max))


def _nominal_schedule(target: Target) -> Schedule:
    return Schedule.from_normalised_timing(target.timing, target.durations)
