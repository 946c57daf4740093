"""The fitting cost: a decision vector -> simulated strides -> template misfit plus consistency.

The cost of MODEL.md section 7, ``w_t |t_sim - t_exp|^2 + w_f |F_sim - F_exp|^2 + w_d |T_sim -
T_exp|^2 + w_r |R|^2``, with each template term divided by its target's total sum of squares,
so that it *is* ``1 - R2`` of the matching score (sledmj's scorer, :mod:`sledmj.fit.scores`):

* timing: the concatenated, offset timing vectors (``1 - R2_T``);
* force: the tugline tension on the template's uniform normalised grid (``1 - R2_F``);
* duration: the grids ``linspace(0, T, n)`` of each stride (``1 - R2_D``, which is
  ``4 (dT / T)^2`` for one stride);
* consistency ``R``: for a single stride the 25 active periodicity residuals (MODEL.md section
  6; load height and rate are identically 0 and left out); for a sequence of strides that change
  gait (a transition) the 9 event-consistency residuals of each stride (feet on the ground at
  their touchdowns and liftoffs, ``dz = 0`` at each stride's final apex); the 18 start-minus-end
  entries of a transition's strides measure the change of gait and are not constrained.

Two optional terms (weight 0 by default; the transition cases use them): ``order`` squares how
far each pair of consecutive touchdowns falls short of the template's order (by a margin of
:data:`ORDER_MARGIN`): R2_T alone hardly sees a swapped hind pair, which is all that separates
TranR from RotL; ``admissibility`` squares the violations of the event-driven mode's rules
(:func:`admissibility_violations`), so that the fitted sequence is what the forward mode and
MuJoCo reproduce.

So with unit weights ``cost = (1 - R2_T) + (1 - R2_F) + (1 - R2_D) + w_r |R|^2``: the weights
say directly how much of which score a unit of cost buys. :meth:`FitProblem.residuals` returns
the vector whose squared norm is the cost (for Gauss-Newton steps and finite-difference
gradients); :meth:`FitProblem.cost` the scalar.

``ties`` make a parameter follow another, ``dep = src`` or ``dep = src + offset`` (``{"k_pre_BL":
"k_swing_BL_0", ...}``: a steady gait, one swing stiffness per leg; ``{"k_swing_BL_0": ("k_pre_BL",
-23.8)}``: an imposed Delta k_swing); a tied parameter does not vary itself.

Two modes:

* ``prescribed`` (analytic engine): the decision vector holds parameters, the apex state and
  every stride's event times (:func:`sledmj.model.decision.pack`); the engine's array-level
  fast path runs each evaluation (~0.5 ms a stride) without building objects;
* ``forward`` (either engine): parameters and the apex state only; the events emerge from the
  event-driven simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from sledmj.engines import Engine
from sledmj.engines.analytic import AnalyticEngine
from sledmj.engines.analytic.dynamics import constants_from_values
from sledmj.model import LEGS, Model, Parameters, State, Trajectory
from sledmj.model.decision import DEFAULT_FREE_STATE, DecisionMap, pack, unpack
from sledmj.model.legs import ANAT_FROM_MODEL, LEG_TO_LIMB
from sledmj.model.parameters import k_swing_name, swing_stiffness_table
from sledmj.model.schedule import Schedule
from sledmj.model.state import STATE_NAMES
from sledmj.solvers.periodic import ACTIVE_RESIDUALS, gait_of_timing
from sledmj.fit.scores import Scores, Target, r2, r2_duration, r2_timing, weighted
from sledmj.io.solution import Solution

Mode = Literal["prescribed", "forward"]
Kind = Literal["gait", "transition"]

#: Consistency residuals of one stride of a transition: feet on the ground at their 8 events, apex.
EVENT_RESIDUALS = np.arange(9)
_ANAT = list(ANAT_FROM_MODEL)
#: Cost of an evaluation whose simulation failed (each entry of the residual vector is 1).
FAILED_ENTRY = 1.0


@dataclass(frozen=True)
class CostWeights:
    """Weights of the cost terms (template terms are ``1 - R2``; ``residual`` multiplies ``|R|^2``)."""

    timing: float = 1.0
    force: float = 1.0
    duration: float = 1.0
    residual: float = 1e3
    admissibility: float = 0.0
    order: float = 0.0

    def __post_init__(self) -> None:
        for name in ("timing", "force", "duration", "residual", "admissibility", "order"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"cost weight {name!r} must be finite and >= 0, got {v}")



@dataclass(frozen=True)
class Evaluation:
    """One point of the decision space, simulated and scored."""

    cost: float
    terms: dict[str, float]
    scores: Scores
    consistency_norm: float
    success: bool
    message: str = ""
    gaits: tuple[str, ...] = ()

    def row(self) -> dict[str, float]:
        return {"cost": self.cost, **self.scores.as_dict()}


@dataclass
class _Sim:
    traj: Trajectory | None
    events: np.ndarray | None  # (strides x 9)
    tension: np.ndarray | None  # concatenated over the target's grids
    consistency: np.ndarray | None
    admissibility: np.ndarray | None = None


#: Smallest touchdown separation (stride fractions) the order term asks of consecutive touchdowns
#: (or half the template's, if that is smaller).
ORDER_MARGIN = 0.02

#: Samples per stride of the admissibility check.
ADMISSIBILITY_SAMPLES = 100


def admissibility_violations(traj: Trajectory, c: np.ndarray, n_strides: int,
                             samples: int = ADMISSIBILITY_SAMPLES) -> np.ndarray:
    """Where a prescribed stride sequence breaks the event-driven (forward) mode's rules, per sample.

    A solution of the prescribed events can have ``R = 0`` and still not be what the forward mode
    (and a physics engine) would do: a swing foot that has re-emerged ahead of the hip (MODEL.md
    section 5) and dips below the ground again before its prescribed touchdown, a stance leg
    longer than its rest length before its prescribed liftoff, or a torso already descending
    between the last liftoff and the stride-ending apex. Returns, on ``samples`` instants per
    stride, ``(strides * samples) x 5`` violations (4 legs, then the apex), 0 where admissible:
    the depth of the foot below ground, the stretch of the stance leg, the downward speed.
    """
    from sledmj.engines.analytic.dynamics import C_L, C_LB

    n = n_strides
    u = (np.arange(samples) + 0.5) / samples
    times = np.concatenate([traj.stride_start[k] + u * traj.events[k, 8] for k in range(n)])
    y = traj.dense(times)
    st = traj.dense.stance(times)
    l, lb = c[C_L], c[C_LB]
    out = np.zeros((times.size, 5))
    idx = np.arange(times.size)
    for i in range(4):
        side, arm = (-1.0, lb) if i in (0, 2) else (1.0, 1.0 - lb)
        att = y[:, 2] + side * arm * np.sin(y[:, 4])
        psi = y[:, 6 + 2 * i] + y[:, 4]
        h = att - l * np.cos(psi)
        stance = st[:, i]
        with np.errstate(divide="ignore", invalid="ignore"):
            length = att / np.cos(psi)
        out[:, i] = np.where(stance, np.maximum(length - l, 0.0), 0.0)
        swing = ~stance
        start = swing & np.concatenate([[True], stance[:-1]])  # first sample of each swing run
        run_start = np.maximum.accumulate(np.where(start, idx, 0))
        armed_at = np.maximum.accumulate(np.where(swing & (psi > 0) & (h > 0), idx, -1))
        last = swing & np.concatenate([stance[1:], [False]])  # the sample just before a touchdown
        armed = swing & (armed_at >= run_start) & ~last
        out[:, i] += np.where(armed, np.maximum(-h, 0.0), 0.0)
    for k in range(n):
        sl = slice(k * samples, (k + 1) * samples)
        T = traj.events[k, 8]
        lo = np.mod(traj.events[k, [1, 3, 5, 7]], T).max()
        tk = u * T
        after = (tk > lo) & (np.arange(samples) < samples - 1)
        out[sl, 4] = np.where(after, np.maximum(-y[sl, 3], 0.0), 0.0)
    out[~np.isfinite(out)] = 1.0
    return out.ravel()


class FitProblem:
    """A decision space, a target and weights: ``x -> cost`` (``x`` scaled: value / scale).

    Build it with :meth:`from_solution`. ``space`` is the named decision space (its ``vary``
    flags choose the decision vector); ``model`` supplies the options; ``target`` has one entry
    per stride simulated.
    """

    def __init__(self, space: Parameters, model: Model, target: Target, weights: CostWeights, *,
                 kind: Kind, mode: Mode = "prescribed", engine: Engine | None = None,
                 ties: dict[str, str | tuple[str, float]] | None = None):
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
        self.space = space
        self.model = model
        self.target = target
        self.weights = weights
        self.kind = kind
        self.mode = mode
        self.n_strides = target.n_strides
        self.engine = engine if engine is not None else AnalyticEngine(dense=True)
        if mode == "prescribed" and not isinstance(self.engine, AnalyticEngine):
            raise ValueError(f"the prescribed mode needs the analytic engine, got {getattr(self.engine, 'name', self.engine)!r}")
        self.map = DecisionMap(space, self.n_strides) if mode == "prescribed" else None
        self.names = space.varying()
        self.scale = np.array([space[n].scale for n in self.names])
        self.lower, self.upper = space.bounds(scaled=True)
        self._fast = isinstance(self.engine, AnalyticEngine)
        self._options = (model.options.swing, model.options.friction)
        self._names_model = [n for n in space if not n.startswith(("state.", "event."))]
        self.evaluations = 0
        # target constants
        t = target
        self._timing_exp = t.timing + np.arange(t.n_strides)[:, None]
        self._ss_timing = float(np.sum((self._timing_exp - self._timing_exp.mean()) ** 2))
        self._force_exp = np.concatenate([np.asarray(f, dtype=float) for f in t.force])
        self._ss_force = float(np.sum((self._force_exp - self._force_exp.mean()) ** 2))
        grids = [np.linspace(0.0, 1.0, n) for n in t.duration_points]
        e = np.concatenate([g * d for g, d in zip(grids, t.durations)])
        self._ss_duration = float(np.sum((e - e.mean()) ** 2))
        self._u2 = np.array([float(np.sum(g**2)) for g in grids])
        self._grids = [np.clip(np.asarray(g, dtype=float), 0.0, 1.0) for g in t.grids]
        self._cons_idx = ACTIVE_RESIDUALS if kind == "gait" else EVENT_RESIDUALS
        if kind == "gait":  # Newton rows: without 9 (tension, implied by 13 and 15) and 16 (= -row 8)
            keep = [k for k, i in enumerate(ACTIVE_RESIDUALS) if i not in (9, 16)]
        else:
            keep = list(range(EVENT_RESIDUALS.size))
        #: Rows of :meth:`consistency` that are independent (what Newton steps solve).
        self.newton_rows = np.array([s * self._cons_idx.size + k for s in range(self.n_strides) for k in keep])
        self.n_template = 8 * t.n_strides + self._force_exp.size + t.n_strides
        # touchdown order of each template stride: consecutive pairs (earlier, later) and the margin
        self._order_pairs = []
        for k in range(t.n_strides):
            td = np.mod(t.timing[k, 0::2], 1.0)
            o = np.argsort(td)
            self._order_pairs.append([(int(a), int(b), min(ORDER_MARGIN, 0.5 * (td[b] - td[a]))) for a, b in zip(o[:-1], o[1:])])
        self.n_order = 3 * t.n_strides if weights.order > 0 else 0

    # Construction ---------------------------------------------------------------------------
    @classmethod
    def from_solution(cls, solution: Solution, target: Target, weights: CostWeights, *, kind: Kind,
                      mode: Mode = "prescribed", engine: Engine | None = None,
                      free_state: Sequence[str] = DEFAULT_FREE_STATE,
                      ties: dict[str, str | tuple[str, float]] | None = None) -> "FitProblem":
        """The problem whose decision space starts at ``solution`` (its parameters' vary flags and bounds)."""
        if solution.schedule is None and mode == "prescribed":
            raise ValueError(f"solution {solution.name!r} has no schedule: the prescribed mode needs one")
        schedule = solution.schedule if solution.schedule is not None else _nominal_schedule(target)
        space = pack(solution.model, solution.state0, schedule, free_state=free_state, free_events=mode == "prescribed")
        return cls(space, solution.model, target, weights, kind=kind, mode=mode, engine=engine, ties=ties)

    def with_engine(self, engine: Engine) -> "FitProblem":
        """The same problem (space, target, weights) simulated by another engine."""
        return FitProblem(self.space, self.model, self.target, self.weights, kind=self.kind, mode=self.mode,
                          engine=engine, ties=self.ties)

    def precise(self) -> "FitProblem":
        """This problem on the analytic engine at tolerance 1e-12 (for Newton steps on ``R``).

        At the fit's 1e-10 the unlocated slack/taut switches of the tugline leave ~1e-7 of noise
        in the load residuals, the size of the last Newton steps; at 1e-12 they are smooth.
        """
        if not isinstance(self.engine, AnalyticEngine):
            return self
        return self.with_engine(AnalyticEngine(rtol=1e-12, atol=1e-12, dense=True,
                                               max_stride_time=self.engine.max_stride_time))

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
                y0[STATE_NAMES.index(name[6:])] = xi
            elif not name.startswith("event."):
                values[name] = float(xi)
        return values, y0, None

    def _simulate(self, x: np.ndarray) -> _Sim:
        self.evaluations += 1
        values, y0, table = self._arrays(x)
        n = self.n_strides
        try:
            if self._fast:
                c = constants_from_values(values, swing=self._options[0], friction=self._options[1])
                traj = self.engine.run(c, swing_stiffness_table(values, n), y0, n, table)  # type: ignore[attr-defined]
            else:
                model = Model(self.model.params.with_values({k: values[k] for k in self._names_model}), self.model.options)
                traj = self.engine.simulate(model, State(y0), n, None)
        except (ValueError, ZeroDivisionError, FloatingPointError):  # unphysical geometry
            return _Sim(None, None, None, None)
        if not traj.success or traj.n_strides < n or not np.all(np.isfinite(traj.events[:n])):
            return _Sim(traj, None, None, None)
        events = traj.events[:n]
        times = [traj.stride_start[k] + g * events[k, 8] for k, g in enumerate(self._grids)]
        tension = traj.tension_at(np.concatenate(times))
        cons = traj.residuals[:n][:, self._cons_idx].ravel()
        if not (np.all(np.isfinite(tension)) and np.all(np.isfinite(cons))):
            return _Sim(traj, None, None, None)
        adm = None
        if self.weights.admissibility > 0 and self.mode == "prescribed":
            adm = admissibility_violations(traj, c, n)
        return _Sim(traj, events, tension, cons, adm)

    def simulate(self, x: np.ndarray) -> Trajectory | None:
        """The trajectory of ``x`` (None if the engine could not start)."""
        return self._simulate(x).traj

    # Cost -----------------------------------------------------------------------------------
    def _template_residuals(self, sim: _Sim) -> np.ndarray:
        w = self.weights
        ev = sim.events
        T = ev[:, 8]
        timing = (np.mod(ev[:, :8], T[:, None]) / T[:, None])[:, _ANAT] + np.arange(self.n_strides)[:, None]
        rt = math.sqrt(w.timing / self._ss_timing) * (timing - self._timing_exp).ravel()
        rf = math.sqrt(w.force / self._ss_force) * (sim.tension - self._force_exp)
        rd = np.sqrt(w.duration * self._u2 / self._ss_duration) * (T - self.target.durations)
        if not self.n_order:
            return np.concatenate([rt, rf, rd])
        td = np.mod(timing - np.arange(self.n_strides)[:, None], 1.0)[:, 0::2]
        ro = np.array([max(0.0, m - (td[k, b] - td[k, a])) for k, pairs in enumerate(self._order_pairs)
                       for a, b, m in pairs])
        return np.concatenate([rt, rf, rd, math.sqrt(w.order) * ro])

    def residuals(self, x: np.ndarray, *, residual_weight: float | None = None) -> np.ndarray:
        """The vector whose squared norm is :meth:`cost`: template terms, then ``sqrt(w_r) R``."""
        wr = self.weights.residual if residual_weight is None else residual_weight
        sim = self._simulate(x)
        return self._residuals_of(sim, wr)

    @property
    def n_admissibility(self) -> int:
        on = self.weights.admissibility > 0 and self.mode == "prescribed"
        return self.n_strides * ADMISSIBILITY_SAMPLES * 5 if on else 0

    def _residuals_of(self, sim: _Sim, wr: float) -> np.ndarray:
        m = self.n_template + self.n_order + self.n_strides * self._cons_idx.size + self.n_admissibility
        if sim.events is None:
            return np.full(m, FAILED_ENTRY)
        parts = [self._template_residuals(sim), math.sqrt(wr) * sim.consistency]
        if self.n_admissibility:
            parts.append(math.sqrt(self.weights.admissibility) * sim.admissibility)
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
        ev = sim.events
        T = ev[:, 8]
        timing = (np.mod(ev[:, :8], T[:, None]) / T[:, None])[:, _ANAT]
        rt = r2_timing(timing, self.target.timing)
        rf = r2(self._force_exp, sim.tension)
        rd = r2_duration(T, self.target.durations, self.target.duration_points)
        cons_norm = float(np.linalg.norm(sim.consistency))
        full = float(np.linalg.norm(sim.traj.residuals[: self.n_strides]))
        extras = {} if self.kind == "gait" else {"residual_norm_all": full}
        sc = Scores(rt, rf, rd, weighted(rt, rf, rd), residual_norm=cons_norm, extras=extras)  # R2_w: equal weights, as the paper's
        k = 8 * self.n_strides
        kf = k + self._force_exp.size
        terms = {"timing": float(r[:k] @ r[:k]), "force": float(r[k:kf] @ r[k:kf]),
                 "duration": float(r[kf:self.n_template] @ r[kf:self.n_template]),
                 "residual": float(wr * cons_norm**2)}
        if self.n_order:
            ro = r[self.n_template:self.n_template + self.n_order]
            terms["order"] = float(ro @ ro)
        if self.n_admissibility:
            terms["admissibility"] = float(self.weights.admissibility * sim.admissibility @ sim.admissibility)
            extras["admissibility_max"] = float(np.max(sim.admissibility))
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
        """``k_swing_<leg>_1 - k_swing_<leg>_0`` of each leg, keyed by limb (``LH, LF, RF, RH``)."""
        values = self._arrays(x)[0]
        return delta_k_swing(values)

    def jacobian(self, x: np.ndarray, r0: np.ndarray | None = None, *, residual_weight: float | None = None,
                 step: float = 1e-6, consistency_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Forward-difference Jacobian of :meth:`residuals` (or of :meth:`consistency`) at ``x``."""
        f = self.consistency if consistency_only else (lambda z: self.residuals(z, residual_weight=residual_weight))
        x = np.asarray(x, dtype=float)
        r0 = f(x) if r0 is None else r0
        J = np.empty((r0.size, x.size))
        for j in range(x.size):
            h = step * max(1.0, abs(x[j]))
            xp = x.copy()
            if xp[j] + h > self.upper[j]:
                h = -h
            xp[j] += h
            J[:, j] = (f(xp) - r0) / h
        return r0, J


def _within(p, value: float) -> float:
    """``value`` widened into a parameter's bounds check: a tied value may not leave them."""
    return float(min(max(value, p.min), p.max))


def delta_k_swing(values: dict[str, float]) -> dict[str, float]:
    """Delta k_swing per limb ``{LH, LF, RF, RH}`` from a ``{name: value}`` with two strides' stiffnesses."""
    out = {LEG_TO_LIMB[leg]: float(values[k_swing_name(leg, 1)] - values[k_swing_name(leg, 0)]) for leg in LEGS}
    return {limb: out[limb] for limb in ("LH", "LF", "RF", "RH")}


def _nominal_schedule(target: Target) -> Schedule:
    return Schedule.from_normalised_timing(target.timing, target.durations)

