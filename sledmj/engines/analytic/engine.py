"""The analytic engine: the hybrid SLIP-load model integrated to high precision (docs/model.md 4-6)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from sledmj.engines.analytic import core
from sledmj.engines.analytic.dynamics import constants_from_values, pack_constants
from sledmj.engines.analytic.residuals import stride_residuals
from sledmj.engines.base import Capabilities, Values, require, values_dict
from sledmj.errors import IntegrationError
from sledmj.model import Model, Schedule, State, Trajectory
from sledmj.model.layout import N_EVENT_COLUMNS, N_EVENTS, N_RESIDUALS, N_STATE, T_STRIDE
from sledmj.model.parameters import swing_stiffness_table


class DenseOutput:
    """``times -> states`` from the integrator's per-step interpolants (7th order, DOP853).

    At an instant shared by two steps (an event, a stride end) the earlier step answers, so an
    event instant gives the state before its reset.
    """

    def __init__(self, t0: np.ndarray, h: np.ndarray, y0: np.ndarray, F: np.ndarray, stance: np.ndarray):
        self.t0, self.h, self.y0, self.F, self.stance_seg = t0, h, y0, F, stance

    @property
    def t_span(self) -> tuple[float, float]:
        return float(self.t0[0]), float(self.t0[-1] + self.h[-1])

    def _segments(self, times: np.ndarray, side: str) -> np.ndarray:
        if side == "left":  # the step that ends at or after t
            k = np.searchsorted(self.t0 + self.h, times, side="left")
        elif side == "right":  # the step that starts at or before t
            k = np.searchsorted(self.t0, times, side="right") - 1
        else:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        return np.clip(k, 0, self.t0.size - 1)

    def __call__(self, times: np.ndarray, side: str = "left") -> np.ndarray:
        """States at ``times``; at an event instant ``side="left"`` is before its reset, ``"right"`` after."""
        times = np.asarray(times, dtype=float).reshape(-1)
        lo, hi = self.t_span
        slack = 1e-9 * max(1.0, abs(hi))
        if times.size and (times.min() < lo - slack or times.max() > hi + slack):
            raise ValueError(f"dense output covers [{lo:g}, {hi:g}], asked for [{times.min():g}, {times.max():g}]")
        out = np.empty((times.size, N_STATE))
        core.sample_dense(times, self._segments(times, side), self.t0, self.h, self.y0, self.F, out)
        return out

    def stance(self, times: np.ndarray, side: str = "left") -> np.ndarray:
        """(N x 4) stance flags in force at ``times`` (``side`` as in :meth:`__call__`)."""
        return self.stance_seg[self._segments(np.asarray(times, dtype=float).reshape(-1), side)].astype(bool)


class _TensionOf:
    """``times -> tension`` from a dense output (the tension is a function of the state only)."""

    def __init__(self, dense: DenseOutput, c: np.ndarray):
        self.dense, self.c = dense, c

    def __call__(self, times: np.ndarray) -> np.ndarray:
        y = self.dense(times)
        out = np.empty(y.shape[0])
        core.tensions(y, self.c, out)
        return out


def _failed(engine: str, mode: str, state0: State, message: str) -> Trajectory:
    y = np.array(state0.vector)[None, :]
    return Trajectory(
        t=np.zeros(1), states=y, tug_force=np.zeros(1), leg_force=np.zeros((1, 4)), grf=np.zeros((1, 4, 2)),
        stance=np.zeros((1, 4), dtype=bool), stride=np.zeros(1, dtype=np.int64), events=np.full((1, N_EVENT_COLUMNS), np.nan),
        residuals=np.full((1, N_RESIDUALS), np.nan), stride_start=np.zeros(1), engine=engine, mode=mode, success=False,
        message=message,
    )


@dataclass(frozen=True)
class AnalyticEngine:
    """Adaptive DOP853 (numba-compiled with the model's right-hand side) with exact event handling.

    Settings:
        rtol, atol: integrator tolerances (the authors used ode45 at 1e-12; 1e-10 with DOP853
            reproduces their runs to ~1e-9).
        max_step: largest step [sqrt(l0/g)].
        dense: keep the dense output (needed for :meth:`Trajectory.sample` at full accuracy).
        event_tol: forward mode: width of the bracket on each located event time.
        max_stride_time: forward mode: a stride that has not ended by then fails.
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    max_step: float = 0.05
    dense: bool = True
    event_tol: float = 1e-12
    max_stride_time: float = 6.0
    capacity: int = 2048

    name: ClassVar[str] = "analytic"
    capabilities: ClassVar[Capabilities] = Capabilities(modes=("prescribed", "forward"), derivatives=True,
                                                        dense_output=True, tolerance=True, stance_at_start=False)

    def with_tolerance(self, rtol: float, atol: float) -> "AnalyticEngine":
        """This engine at tolerances ``rtol``, ``atol`` (every other setting kept; dense output on)."""
        return replace(self, rtol=rtol, atol=atol, dense=True)

    def prepare(self, model: Model) -> "AnalyticRunner":
        """A :class:`AnalyticRunner` for ``model``'s options (see :class:`sledmj.engines.base.Runner`)."""
        return AnalyticRunner(self, model)

    def simulate(self, model: Model, state0: State, strides: int = 1, schedule: Schedule | None = None) -> Trajectory:
        """Simulate ``strides`` strides from the apex ``state0`` (see :class:`sledmj.engines.Engine`).

        Forward mode (``schedule=None``) starts with every foot in the air, as at the apex of
        the longest aerial phase. An unphysical model is refused by name (:meth:`Model.validate`).
        """
        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        require(self, mode="forward" if schedule is None else "prescribed")
        model.validate()
        if schedule is not None and schedule.n_strides < strides:
            raise ValueError(f"schedule holds {schedule.n_strides} strides, {strides} requested")
        table = None if schedule is None else schedule.as_array()[:strides]
        return self.run(pack_constants(model), model.swing_stiffness(strides), state0.vector, strides, table)

    def run(self, c: np.ndarray, ksw: np.ndarray, y0: np.ndarray, strides: int, table: np.ndarray | None) -> Trajectory:
        """Array-level entry (what :meth:`simulate` and :class:`AnalyticRunner` call; no objects built).

        ``c`` from :func:`~sledmj.engines.analytic.dynamics.constants_from_values`, ``ksw``
        (strides x 2 x 4) ``[k_pre, k_post]``, ``y0`` (16) the apex state, ``table`` (strides x 9)
        the schedule or None for forward mode.
        """
        mode = "prescribed" if table is not None else "forward"
        cap = self.capacity
        while True:
            buf = core.Buffers(cap, dense=self.dense or table is None)
            try:
                result = self._run(buf, c, ksw, np.array(y0, dtype=float), strides, table)
            except ZeroDivisionError:  # a leg parallel to the ground or a hip at ground level
                return _failed(self.name, mode, State(y0), "degenerate geometry (a stance leg parallel to the ground)")
            if result is not None:
                return result
            cap *= 2
            if cap > 1 << 22:
                raise IntegrationError("analytic engine: output buffers exceeded 4M samples")

    def _run(self, buf: core.Buffers, c, ksw, y, strides, schedule) -> Trajectory | None:
        h = 0.01
        t = 0.0
        events = np.full((strides, N_EVENT_COLUMNS), np.nan)
        residuals = np.full((strides, N_RESIDUALS), np.nan)
        stride_of = np.empty(buf.capacity, dtype=np.int64)
        starts = np.zeros(strides)
        nfev = 0
        status = core.OK
        done = 0
        foot = np.zeros(8)
        ev = np.zeros(8)
        for n in range(strides):
            y_start = y.copy()
            starts[n] = t
            first = int(buf.counts[0])
            if schedule is not None:
                T = float(schedule[n, T_STRIDE])
                ev = np.mod(np.asarray(schedule[n, :N_EVENTS], dtype=float), T)
                h, status, nf = core.prescribed_stride(
                    y, t, c, T, ev, ksw[n, 0], ksw[n, 1], self.rtol, self.atol, h, self.max_step, self.dense,
                    buf.t, buf.y, buf.stance, buf.seg_t0, buf.seg_h, buf.seg_y0, buf.seg_F, buf.seg_stance,
                    buf.counts, foot,
                )
            else:
                stance0 = np.zeros(4, dtype=np.int64)
                h, status, nf = core.forward_stride(
                    y, t, c, ksw[n, 0], ksw[n, 1], stance0, self.rtol, self.atol, h, self.max_step,
                    self.max_stride_time, self.event_tol,
                    buf.t, buf.y, buf.stance, buf.seg_t0, buf.seg_h, buf.seg_y0, buf.seg_F, buf.seg_stance,
                    buf.counts, ev, foot,
                )
                T = float(buf.t[buf.counts[0] - 1] - t)
            nfev += nf
            if status == core.FULL:
                return None
            stride_of[first: buf.counts[0]] = n
            if status != core.OK:
                break
            events[n, :N_EVENTS] = ev
            events[n, T_STRIDE] = T
            residuals[n] = stride_residuals(y_start, y, foot, c)
            t += T
            done += 1
        return self._trajectory(buf, c, stride_of, events, residuals, starts, nfev, status, done, strides,
                                "prescribed" if schedule is not None else "forward")

    def _trajectory(self, buf, c, stride_of, events, residuals, starts, nfev, status, done, strides, mode) -> Trajectory:
        n = int(buf.counts[0])
        ns = int(buf.counts[1])
        t = buf.t[:n].copy()
        y = buf.y[:n].copy()
        st = buf.stance[:n].copy()
        ft = np.empty(n)
        lf = np.empty((n, 4))
        grf = np.empty((n, 4, 2))
        core.forces(y, st, c, ft, lf, grf)
        dense = dense_tension = None
        if buf.dense and ns:
            dense = DenseOutput(buf.seg_t0[:ns].copy(), buf.seg_h[:ns].copy(), buf.seg_y0[:ns].copy(),
                                buf.seg_F[:ns].copy(), buf.seg_stance[:ns].copy())
            dense_tension = _TensionOf(dense, c)
        ok = status == core.OK and done == strides
        msg = core.MESSAGES[status] if status != core.OK else "completed"
        if not ok:
            msg = f"stride {done}: {msg}"
        return Trajectory(
            t=t, states=y, tug_force=ft, leg_force=lf, grf=grf, stance=st.astype(bool),
            stride=stride_of[:n].copy(), events=events[: max(done, 1) if not ok else strides],
            residuals=residuals[: max(done, 1) if not ok else strides], stride_start=starts[: min(done + 1, strides)],
            engine=self.name, mode=mode, success=ok, message=msg, rhs_evaluations=int(nfev), dense=dense,
            dense_tension=dense_tension,
        )

    def forces_at(self, model: Model, traj: Trajectory, times: np.ndarray, side: str = "left") -> dict[str, np.ndarray]:
        """States, tension, leg forces and ground reactions at arbitrary ``times`` from the dense output.

        At an event instant ``side="left"`` gives the values before the event, ``"right"`` after.
        """
        if traj.dense is None:
            raise ValueError("this trajectory has no dense output (simulate with dense=True)")
        times = np.asarray(times, dtype=float).reshape(-1)
        y = traj.dense(times, side)
        st = traj.dense.stance(times, side).astype(np.int64)
        ft = np.empty(times.size)
        lf = np.empty((times.size, 4))
        grf = np.empty((times.size, 4, 2))
        core.forces(y, st, pack_constants(model), ft, lf, grf)
        return {"t": times, "states": y, "tug_force": ft, "leg_force": lf, "grf": grf}


class AnalyticRunner:
    """The analytic engine prepared for one model's options: values and arrays in, a trajectory out.

    :meth:`simulate` packs the constants from ``{name: value}`` and calls
    :meth:`AnalyticEngine.run` (the array-level fast path); it builds no :class:`Model`.
    """

    def __init__(self, engine: AnalyticEngine, model: Model):
        self.engine, self.model = engine, model
        self.swing, self.friction = model.options.swing, model.options.friction

    def simulate(self, values: Values | None, state0: np.ndarray, strides: int = 1,
                 table: np.ndarray | None = None) -> Trajectory:
        """See :class:`sledmj.engines.base.Runner`."""
        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        if table is not None and len(table) < strides:
            raise ValueError(f"schedule holds {len(table)} strides, {strides} requested")
        v = values_dict(self.model, values)
        c = constants_from_values(v, swing=self.swing, friction=self.friction)
        ksw = swing_stiffness_table(v, strides, extend=True)
        return self.engine.run(c, ksw, state0, strides, None if table is None else np.asarray(table)[:strides])

    def jacobians(self, values: Values | None, state0: np.ndarray, strides: int = 1,
                  table: np.ndarray | None = None, *, grid: np.ndarray | None = None, states_on_grid: bool = False):
        """The exact derivatives of :meth:`simulate`'s strides
        (:func:`sledmj.engines.analytic.sensitivity.stride_jacobians`, at this engine's
        tolerances): prescribed mode with a ``table``, forward mode without. ``grid``: absolute
        times where the tugline tension and its derivatives are wanted; ``states_on_grid``: also
        the state, its rate and its derivatives at those times (``grid_state`` ...). Returns a
        :class:`~sledmj.engines.analytic.sensitivity.Jacobians` whose ``param_names`` are the
        prepared model's parameters (``status`` != 0 says where a number is not a derivative).
        """
        from sledmj.engines.analytic.sensitivity import stride_jacobians

        if strides < 1:
            raise ValueError(f"strides must be >= 1, got {strides}")
        if table is not None and len(table) < strides:
            raise ValueError(f"schedule holds {len(table)} strides, {strides} requested")
        v = values_dict(self.model, values)
        model = Model(self.model.params.with_values(v), self.model.options)
        schedule = None if table is None else Schedule.from_array(np.asarray(table, dtype=float)[:strides])
        e = self.engine
        return stride_jacobians(model, State(np.asarray(state0, dtype=float)), strides, schedule, rtol=e.rtol,
                                atol=e.atol, grid=grid, max_step=e.max_step, max_stride_time=e.max_stride_time,
                                event_tol=e.event_tol, states_on_grid=states_on_grid)
