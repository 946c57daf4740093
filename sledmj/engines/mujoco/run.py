"""One MuJoCo run of a sequence of strides: native blocks, events located inside the step, the
model switched at each event, and the output samples (:class:`_Run`; the engine is
:mod:`sledmj.engines.mujoco.engine`, whose module docstring describes the scheme)."""


from __future__ import annotations

import math

import mujoco
import numpy as np
from mujoco import rollout

from sledmj.model import LEGS, Model, State, Trajectory
from sledmj.model import kinematics as K
from sledmj.model.kinematics import Geometry
from sledmj.model.layout import DZ, LO, N_EVENT_COLUMNS, N_RESIDUALS, N_STATE, T_STRIDE, TD
from sledmj.engines.mujoco.events import (K_NONE, KIND_NAMES, Event, GaitTracker, Signals, observe_first, scan_rows,
                                         steps_to_event)
from sledmj.engines.mujoco.kernels import CHECK_FELL, CHECK_LIMIT, CHECK_NONFINITE, check_rows, foot_pull, row_signals, sample_rows
from sledmj.engines.mujoco.output import trajectory_of
from sledmj.engines.mujoco.spec import LEG_TRAVEL, ModelIndex, PhysicsSettings

_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_XFRC = mujoco.mjtState.mjSTATE_XFRC_APPLIED
#: One rollout object (no thread pool) reused by every call: no set-up per block.
_ROLLOUT = rollout.Rollout(nthread=0)
_TD, _LO = list(TD), list(LO)
_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
#: How far a foot is put into the ground at its touchdown instant (model units; see ``stop_foot``).
TOUCHDOWN_DEPTH = 1e-8


class _Run:
    """One simulation: the MuJoCo data, the gait tracker and the growing output."""

    def __init__(self, model: Model, m: mujoco.MjModel, settings: PhysicsSettings, strides: int,
                 sample_interval: float, block_steps: int, max_stride_time: float, adaptive: bool = True,
                 data: mujoco.MjData | None = None, index: ModelIndex | None = None):
        # data, index: an MjData and the ModelIndex of ``m`` to reuse (a prepared runner keeps them
        # with its compiled model: an MjData costs ~0.5 ms to make; :meth:`start` resets it)
        self.model, self.m, self.settings, self.strides = model, m, settings, strides
        self.d = mujoco.MjData(m) if data is None else data
        self.idx = ModelIndex(m) if index is None else index
        self.dt = settings.timestep
        self.sample_interval = sample_interval
        self.block = block_steps
        self.max_stride_time = max_stride_time
        p = model.params
        self.l = p.value("l")
        self.geom = Geometry.of(model)
        k_h, k_f = model.leg_stiffness()
        self.k_leg = np.array([k_h, k_f, k_h, k_f])
        self.offsets = self.geom.arms()  # attach_offsets(model), without building the geometry again
        self.k_table = model.swing_stiffness(strides)  # (strides x 2 x 4)
        self.gait = GaitTracker()
        self.reset_feet = settings.reset_feet
        self.spring_stop = settings.leg_stop == "spring"
        # swing spring of the slide: omega = 1 / (stop_steps dt), critically damped (implicit in Euler)
        self.stop_k = settings.foot_mass / (settings.stop_steps * self.dt) ** 2
        self.stop_b = 2.0 * math.sqrt(self.stop_k * settings.foot_mass)
        self.nstate = mujoco.mj_stateSize(m, _SPEC)
        #: the solver's warm start at each block's start and sub-step: zero, so that a run depends on
        #: its states alone (not on steps thrown away, nor on a batch's thread): alone = in a batch
        self.warm0 = np.zeros((1, m.nv))
        self.rows = np.empty((1, block_steps, self.nstate))
        self.sens = np.empty((1, block_steps, m.nsensordata))
        self.q0, self.v0 = 1, 1 + m.nq  # qpos and qvel offsets inside a state row
        self.state_cols = 1 + self.idx.state_columns
        self.spring_cols = self.q0 + self.idx.q_spring
        # The authors' swing option: the swing equation leaves the tugline's pull on the hip out.
        # Each foot is given the tugline's acceleration of the torso (m_foot times it, a force
        # applied at the foot), so that it swings as if the hip were not pulled (feed-forward,
        # extrapolated linearly over each block from the block's start).
        self.authors_swing = model.options.swing == "authors"
        if self.authors_swing:
            self.nctrl = mujoco.mj_stateSize(m, _XFRC)
            self.ctrl = np.zeros((1, block_steps, self.nctrl))
            self.foot_cols = np.array([6 * int(b) for b in self.idx.b_feet], dtype=np.int64)
        self._q_swing = (self.q0 + self.idx.q_swing).astype(np.int64)
        self._q_spring = (self.q0 + self.idx.q_spring).astype(np.int64)
        self._v_swing = (self.v0 + self.idx.v_swing).astype(np.int64)
        self._v_spring = (self.v0 + self.idx.v_spring).astype(np.int64)
        self._spring_cols = self.spring_cols.astype(np.int64)
        self._sample_idx = np.empty(block_steps, dtype=np.int64)
        self._sample_cols = np.concatenate([[0], self.state_cols, self.spring_cols]).astype(np.int64)
        #: the event signals of the current row (:meth:`set_prev`): foot heights, slides / l, dz
        self.prev_h, self.prev_s, self.prev_dz = np.zeros(4), np.zeros(4), 0.0
        self.g_normal = math.cos(model.params.value("theta_s"))
        self._contact_on = [False] * 4
        self.adaptive = adaptive
        self.min_block = 2
        #: the compiled scan's outputs: kinds, fractions, first compressed row, first row out of "ahead"
        self._scan = (np.zeros(5, dtype=np.int64), np.ones(5), np.zeros(4, dtype=np.int64), np.zeros(4, dtype=np.int64))
        self.steps = 0  # steps taken (whole steps; a sub-step to an event counts as one)
        self.events: list[np.ndarray] = []
        self.residuals: list[np.ndarray] = []
        self.stride_start: list[float] = []
        #: samples, one or a block of ``count`` at a time: (t, states, slides, stance, stride, count)
        self.samples: list[tuple] = []
        self.n = 0
        self.failure = ""
        self.done = False

    # -- signals ---------------------------------------------------------------------------
    def signals(self, rows: np.ndarray) -> Signals:
        """Event signals of state rows (n x nstate)."""
        i = self.idx
        qp = rows[:, self.q0:self.q0 + i.nq]
        pitch = qp[:, i.q_pitch][:, None]
        psi = pitch + qp[:, i.q_swing]
        q = qp[:, i.q_spring]
        height = qp[:, i.q_z][:, None] + self.offsets * np.sin(pitch) - (self.l + q) * np.cos(psi)
        return Signals(psi, height, q / self.l, rows[:, self.v0 + i.v_z].copy())

    def model_state(self, row: np.ndarray) -> np.ndarray:
        """The model state (16) of a FULLPHYSICS state row."""
        return row[self.state_cols]

    # -- model switches --------------------------------------------------------------------
    def set_contact(self, leg: int, on: bool) -> None:
        """Switch the foot's ground contact; while no foot's is on, MuJoCo's collision detection is
        switched off (the ``contact`` disable flag: the same steps, number for number, ~15 % cheaper)."""
        m = self.m
        m.geom_contype[self.idx.g_foot[leg]] = self.idx.foot_contype if on else 0
        self._contact_on[leg] = bool(on and self.idx.foot_contype)  # whether its contype is now nonzero (start() sets all four)
        if any(self._contact_on):
            m.opt.disableflags &= ~_NO_CONTACT
        else:
            m.opt.disableflags |= _NO_CONTACT

    def set_swing_stiffness(self, leg: int, k_swing: float) -> None:
        self.m.jnt_stiffness[self.idx.j_swing[leg]] = k_swing * self.settings.foot_mass

    def set_leg_spring(self, leg: int, stance: bool) -> None:
        """The leg's slide: its leg spring in stance; with the ``"spring"`` stop, a stiff critically
        damped spring at rest length in swing (the rigid swing leg, no constraint row)."""
        if not self.spring_stop:
            return
        j, v = self.idx.j_spring[leg], self.idx.v_spring[leg]
        if stance:
            self.m.jnt_stiffness[j], self.m.dof_damping[v] = self.k_leg[leg], 0.0
        else:
            self.m.jnt_stiffness[j], self.m.dof_damping[v] = self.stop_k, self.stop_b

    # -- the authors' swing option ---------------------------------------------------------
    def feed_forward(self, row: np.ndarray, nstep: int) -> None:
        """Fill the per-step foot forces of the next ``nstep`` steps from ``row`` (authors' swing).

        The CoM-to-hitch vector is predicted over the block by its second-order Taylor expansion
        from ``row`` (positions, velocities and the accelerations of a forward pass there), and the
        tugline's pull is evaluated exactly on it at each step (dead band included): the force
        then hardly depends on where blocks begin (an error third order in the block's length)."""
        m, d, i = self.m, self.d, self.idx
        mujoco.mj_setState(m, d, row, _SPEC)
        d.xfrc_applied[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(m, d)
        q0, v0, qacc = self.q0, self.v0, d.qacc
        foot_pull(row[q0 + i.q_x] - row[q0 + i.q_load], row[q0 + i.q_z] - self.geom.H_L,
                  row[v0 + i.v_x] - row[v0 + i.v_load], row[v0 + i.v_z], qacc[i.v_x] - qacc[i.v_load], qacc[i.v_z],
                  self.dt, nstep, self.geom.k_t, self.geom.l_t, self.settings.foot_mass, self.foot_cols, self.ctrl[0])

    # -- stepping --------------------------------------------------------------------------
    def block_length(self, cur: np.ndarray) -> int:
        """Steps of the next native block: up to the predicted next event (linear extrapolation of
        the gating functions from ``cur``, :func:`steps_to_event`) and one more, at most
        ``block_steps``; so that few steps past an event are computed and thrown away."""
        i, g = self.idx, self.gait
        complete = g.stride_complete()
        # in flight the torso falls with gravity (and the tugline's pull, left out here)
        pred = steps_to_event(cur, self.q0 + i.q_z, self.q0 + i.q_pitch, self._q_swing, self._q_spring,
                              self.v0 + i.v_z, self.v0 + i.v_pitch, self._v_swing, self._v_spring, self.offsets, self.l,
                              self.dt, g.phase, g.blocked, g.lo_armed, complete, -self.g_normal)
        return int(min(self.block, max(self.min_block, math.ceil(pred) + 1)))

    def roll(self, cur: np.ndarray, n: int) -> np.ndarray:
        """``n`` native steps from the state row ``cur``; the (n x nstate) rows after each step."""
        rows, sens = self.rows[:, :n], self.sens[:, :n]
        if self.authors_swing:
            self.feed_forward(cur, n)
            _ROLLOUT.rollout([self.m], [self.d], cur[None], self.ctrl[:, :n], control_spec=_XFRC, nstep=n,
                             initial_warmstart=self.warm0, state=rows, sensordata=sens, skip_checks=True)
        else:
            _ROLLOUT.rollout([self.m], [self.d], cur[None], nstep=n, initial_warmstart=self.warm0, state=rows,
                             sensordata=sens, skip_checks=True)
        return rows[0]

    def substep(self, base: np.ndarray, h: float) -> np.ndarray:
        """One step of length ``h`` (< dt) from the state row ``base``: the state at an event instant."""
        if h <= 0.0:
            return base.copy()
        m, d = self.m, self.d
        mujoco.mj_setState(m, d, base, _SPEC)
        xfrc = d.xfrc_applied
        xfrc[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        if self.authors_swing:  # each foot: m_foot times the tugline's acceleration of the torso at ``base``
            q0 = self.q0
            rx, rz = base[q0 + self.idx.q_x] - base[q0 + self.idx.q_load], base[q0 + self.idx.q_z] - self.geom.H_L
            dist = math.hypot(rx, rz)
            if dist > self.geom.l_t:
                f = self.geom.k_t * (dist - self.geom.l_t) / dist
                fm = self.settings.foot_mass
                xfrc[self.idx.b_feet, 0] = fm * (-f * rx)
                xfrc[self.idx.b_feet, 2] = fm * (-f * rz)
        opt = m.opt
        opt.timestep = h
        try:
            mujoco.mj_step(m, d)
        finally:
            opt.timestep = self.dt
        out = np.empty(self.nstate)
        mujoco.mj_getState(m, d, out, _SPEC)
        return out

    def locate(self, ev: Event, base: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The state row at ``ev``: a sub-step from ``base`` (the row before the event's step) to the
        linear crossing of its gating function, refined by one secant step on the function's value
        there (against the end of the bracket it lies in)."""
        dt = self.dt
        h = ev.fraction * dt
        row = self.substep(base, h)
        if not 0.0 < h < dt:
            return row
        gh = self.signal_of(ev, row)
        if gh == 0.0:
            return row
        g0, g1 = self.signal_of(ev, base), self.signal_of(ev, rows[ev.row])
        if (g0 < 0.0) != (gh < 0.0):  # the crossing lies in [0, h]
            h2 = h - gh * h / (gh - g0) if gh != g0 else h
        else:  # in [h, dt]
            h2 = h - gh * (dt - h) / (g1 - gh) if g1 != gh else h
        h2 = min(max(h2, 0.0), dt)
        if abs(h2 - h) > 1e-3 * dt:
            row = self.substep(base, h2)
        return row

    def signal_of(self, ev: Event, row: np.ndarray) -> float:
        """The gating function of ``ev`` at a state row (0 at the event)."""
        i, h, q = self.idx, np.empty(4), np.empty(4)
        dz = row_signals(row, self.q0 + i.q_z, self.q0 + i.q_pitch, self._q_swing, self._q_spring, self.v0 + i.v_z,
                         self.offsets, self.l, h, q)
        return float(h[ev.leg] if ev.kind == "TD" else q[ev.leg] if ev.kind == "LO" else dz)

    # -- events ----------------------------------------------------------------------------
    def apply(self, ev: Event, row: np.ndarray) -> None:
        """Apply the event ``ev`` at the state row ``row`` (the state at the event instant; changed
        in place by the resets)."""
        leg, g = ev.leg, self.gait
        if ev.kind == "ON":
            g.enable(leg)
            self.set_contact(leg, True)
            return
        t, state = float(row[0]), self.model_state(row)  # (fancy indexing: copies)
        if ev.kind == "APEX":
            self.end_stride(t, state, row)
            return
        before = g.stance()
        spring = row[self.spring_cols]
        # A stride reports each leg's first touchdown and liftoff (a leg may step twice in a
        # stride that is waiting for its apex; the analytic engine does the same).
        if ev.kind == "TD":
            if g.touchdowns[leg] == 0:
                self.td_time[leg], self.event_states[leg, 0] = t, state
            g.touchdown(leg)
            self.set_swing_stiffness(leg, 0.0)
            self.set_leg_spring(leg, True)
            if self.reset_feet:
                self.stop_foot(leg, row)
        else:
            if g.liftoffs[leg] == 0:
                self.lo_time[leg], self.event_states[leg, 1] = t, state
            g.liftoff(leg)
            self.set_swing_stiffness(leg, self.k_table[self.n, 1, leg])
            self.set_leg_spring(leg, False)
            self.set_contact(leg, False)
            if self.reset_feet:
                row[self.spring_cols[leg]] = 0.0
                row[self.v0 + self.idx.v_spring[leg]] = 0.0
            if g.stride_complete() and state[DZ] <= 0.0:
                self.failure = (f"stride {self.n}: no apex after the last liftoff ({LEGS[leg]} at t = {t:.4f}): "
                                "the torso is already descending")
        # the event is a sample twice: the stance before it and after it
        self.record(t, state, spring, before)
        self.record(t, state, spring, g.stance())

    def stop_foot(self, leg: int, row: np.ndarray) -> None:
        """Touchdown reset: give the foot zero velocity by setting its leg's rates, as the model does.

        The model's leg is massless: at touchdown its angular rate is reset to the stance value
        and nothing reaches the torso. Here the foot's momentum (``m_foot`` times its swing
        velocity) is dropped the same way instead of being passed to the torso by the impact.
        """
        i, q0, v0 = self.idx, self.q0, self.v0
        pitch, dpitch = row[q0 + i.q_pitch], row[v0 + i.v_pitch]
        psi = pitch + row[q0 + i.q_swing[leg]]
        off = self.offsets[leg]
        vx = row[v0 + i.v_x] - off * math.sin(pitch) * dpitch
        vz = row[v0 + i.v_z] + off * math.cos(pitch) * dpitch
        length = self.l + row[q0 + i.q_spring[leg]]
        c, s = math.cos(psi), math.sin(psi)
        row[v0 + i.v_swing[leg]] = -(vx * c + vz * s) / length - dpitch
        row[v0 + i.v_spring[leg]] = -(vx * s - vz * c)
        # and put the foot a hair into the ground (TOUCHDOWN_DEPTH), so that its contact acts from
        # the first step after the touchdown instant whatever the sign of the located height's
        # error (otherwise it starts one step later or not, and the trajectory jumps with dt)
        attach = row[q0 + i.q_z] + off * math.sin(pitch)
        row[q0 + i.q_spring[leg]] = (attach + TOUCHDOWN_DEPTH) / c - self.l

    def end_stride(self, t: float, state: np.ndarray, row: np.ndarray) -> None:
        start = self.stride_start[self.n]
        ev = np.empty(N_EVENT_COLUMNS)
        ev[_TD] = self.td_time - start
        ev[_LO] = self.lo_time - start
        ev[T_STRIDE] = t - start
        self.events.append(ev)
        # measures.stride_residuals on this run's geometry
        self.residuals.append(K.stride_residuals(self.stride_state0, state, K.event_foot_heights(self.event_states, self.geom),
                                                 self.geom))
        none = np.zeros(4, dtype=bool)
        spring = row[self.spring_cols].copy()
        self.record(t, state, spring, none)
        self.n += 1
        if self.n == self.strides:
            self.done = True
            return
        self.begin_stride(t, state)
        self.record(t, state, spring, none)

    def begin_stride(self, t: float, state: np.ndarray) -> None:
        self.stride_start.append(t)
        self.stride_state0 = state
        self.td_time = np.full(4, np.nan)
        self.lo_time = np.full(4, np.nan)
        self.event_states = np.full((4, 2, N_STATE), np.nan)
        self.gait.new_stride()

    # -- output ----------------------------------------------------------------------------
    def record(self, t: float, state: np.ndarray, spring: np.ndarray, stance: np.ndarray) -> None:
        """One sample: ``t``, the model state (16), the slides (4) and the stance flags (4)."""
        self.samples.append((np.array((t,)), state[None], spring[None], stance, self.n, 1))

    def record_rows(self, rows: np.ndarray, t_before: float) -> None:
        """Regular samples: the rows of ``rows`` (consecutive, after ``t_before``) that are the first
        at or past a multiple of ``sample_interval`` (kept as one block of samples)."""
        n = rows.shape[0]
        if n == 0:
            return
        idx = self._sample_idx
        count = sample_rows(rows, n, t_before, self.sample_interval, idx)
        if count == 0:
            return
        sel = rows.take(idx[:count], axis=0).take(self._sample_cols, axis=1)  # t, state (16), slides (4)
        self.samples.append((sel[:, 0], sel[:, 1:1 + N_STATE], sel[:, 1 + N_STATE:], self.gait.stance(), self.n, count))

    # -- the run ---------------------------------------------------------------------------
    def start(self, state0: State) -> np.ndarray:
        m, d, i = self.m, self.d, self.idx
        mujoco.mj_resetData(m, d)
        qpos, qvel = i.from_state(state0)
        d.qpos[:], d.qvel[:] = qpos, qvel
        d.time = 0.0
        for leg in range(4):
            self.set_contact(leg, False)
            self.set_swing_stiffness(leg, self.k_table[0, 0, leg])
            self.set_leg_spring(leg, False)
        row = np.empty(self.nstate)
        mujoco.mj_getState(m, d, row, _SPEC)
        self.begin_stride(0.0, self.model_state(row))
        sig = self.signals(row[None])
        ahead = (sig.psi[0] > 0) & (sig.height[0] > 0)
        for leg in np.flatnonzero(ahead):
            self.gait.enable(int(leg))
            self.set_contact(int(leg), True)
        return row

    def check(self, rows: np.ndarray, last: int) -> None:
        """A failure in rows ``0..last`` (non-finite, torso on the ground, a leg at its travel limit,
        a stride too long), as :attr:`failure`."""
        t = float(rows[last, 0])
        i = self.idx
        # a non-finite value stays so in later rows: row ``last`` is checked for it
        code = check_rows(rows, last, self.q0 + i.q_z, self._spring_cols, 0.1 * self.l, -(LEG_TRAVEL - 0.05) * self.l)
        if code == CHECK_NONFINITE:
            self.failure = f"stride {self.n}: the simulation became unstable near t = {t:.4f}"
        elif code == CHECK_FELL:
            self.failure = f"stride {self.n}: the torso fell to the ground near t = {t:.4f}"
        elif code == CHECK_LIMIT:
            leg = LEGS[int(np.argmin(rows[: last + 1, self.spring_cols].min(axis=0)))]
            self.failure = f"stride {self.n}: leg {leg} compressed to its limit near t = {t:.4f}"
        elif t - self.stride_start[self.n] > self.max_stride_time:
            missing = [LEGS[k] for k in range(4) if not (self.gait.touchdowns[k] and self.gait.liftoffs[k])]
            why = f"legs {', '.join(missing)} did not complete a step" if missing else "no apex after the last liftoff"
            self.failure = f"stride {self.n}: not finished after {self.max_stride_time:g} time units ({why})"

    def set_prev(self) -> None:
        """The event signals of the current row (the start of the next block's first step)."""
        i = self.idx
        self.prev_dz = row_signals(self.cur, self.q0 + i.q_z, self.q0 + i.q_pitch, self._q_swing, self._q_spring,
                                   self.v0 + i.v_z, self.offsets, self.l, self.prev_h, self.prev_s)

    def scan(self, rows: np.ndarray) -> tuple[int, list[Event]]:
        """The first row of ``rows`` at which something happens and its events (compiled scan,
        :func:`~sledmj.engines.mujoco.events.scan_rows`); ``(-1, [])`` if nothing does."""
        i, g, sc = self.idx, self.gait, self._scan
        k = scan_rows(rows, rows.shape[0], self.q0 + i.q_z, self.q0 + i.q_pitch, self._q_swing, self._q_spring,
                      self.v0 + i.v_z, self.offsets, self.l, self.settings.liftoff_arm, g.phase, g.blocked, g.lo_armed,
                      g.stride_complete(),
                      self.prev_h, self.prev_s, self.prev_dz, sc[0], sc[1], sc[2], sc[3])
        if k < 0:
            return -1, []
        kinds, frac = sc[0], sc[1]
        events = [Event(KIND_NAMES[int(kinds[j])], j if j < 4 else -1, k, float(frac[j]))
                  for j in range(5) if kinds[j] != K_NONE]
        return k, sorted(events, key=lambda e: (e.fraction, e.kind != "APEX"))

    def observe(self, last: int) -> None:
        """:meth:`GaitTracker.observe` over rows ``0..last`` of the block just scanned."""
        g, sc = self.gait, self._scan
        observe_first(g.phase, g.lo_armed, g.blocked, sc[2], sc[3], last)

    def begin(self, state0: State) -> None:
        """Set up the run at its start apex (:meth:`advance` then takes the blocks)."""
        self.cur = self.start(state0)
        self.record(0.0, self.model_state(self.cur).copy(), self.cur[self.spring_cols].copy(), self.gait.stance().copy())
        self.set_prev()

    @property
    def finished(self) -> bool:
        return self.done or bool(self.failure)

    def next_length(self) -> int:
        """Steps of the next block from the current state."""
        return self.block_length(self.cur) if self.adaptive else self.block

    def advance(self, rows: np.ndarray) -> None:
        """Take the block ``rows`` (the states after each of its steps from the current state):
        record it up to its first event, apply that event at its instant (a sub-step), and move
        the current state there; the rest of the block is discarded."""
        cur = self.cur
        n = rows.shape[0]
        k, events = self.scan(rows)
        self.check(rows, k if k >= 0 else n - 1)
        if self.failure:
            return
        if k < 0:
            self.observe(n - 1)
            self.record_rows(rows, float(cur[0]))
            self.steps += n
            self.cur = rows[-1].copy()
            self.set_prev()
            return
        switches = [e for e in events if e.kind != "ON"]
        if not switches:
            # contact switched on at row k (the foot is above the ground: nothing to locate)
            self.observe(k)
            self.record_rows(rows[: k + 1], float(cur[0]))
            self.cur = rows[k].copy()
            for ev in events:
                self.apply(ev, self.cur)
            self.steps += k + 1
            self.set_prev()
            return
        # the first touchdown, liftoff or apex: restart from the row before its step with a
        # sub-step to its instant; the rest of the block is discarded (a later event of the same
        # step is found again from the new state)
        ev = switches[0]
        if k > 0:
            self.observe(k - 1)
            self.record_rows(rows[:k], float(cur[0]))
        base = rows[k - 1] if k > 0 else cur
        self.cur = self.locate(ev, base, rows)
        self.steps += k + 1
        self.apply(ev, self.cur)
        self.set_prev()

    def execute(self, state0: State) -> Trajectory:
        self.begin(state0)
        while not self.finished:
            n = self.next_length()
            self.advance(self.roll(self.cur, n))
        return self.trajectory()

    def trajectory(self) -> Trajectory:
        events, residuals = list(self.events), list(self.residuals)
        if self.failure:
            row = np.full(N_EVENT_COLUMNS, np.nan)
            start = self.stride_start[self.n]
            row[_TD] = self.td_time - start
            row[_LO] = self.lo_time - start
            events.append(row)
            residuals.append(np.full(N_RESIDUALS, np.nan))
        return trajectory_of(self.samples, events, residuals, self.stride_start, self.k_leg, self.geom, self.failure,
                             f"{self.n} stride(s) completed in {self.steps} steps", self.steps)
