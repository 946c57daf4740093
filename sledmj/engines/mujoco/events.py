"""Contact gating and sub-step location of touchdown, liftoff and apex (docs/model.md section 5).

The logic here is pure: it scans :class:`Signals` (one row per MuJoCo step, as returned by a
native multi-step rollout) and says where the first thing happens, without touching MuJoCo.

Gating (the choice made for docs/model.md section 5's touchdown rule): a swinging foot's ground
contact is *off* from its liftoff until the foot is above the ground and ahead of its hip or
shoulder (``h > 0`` and ``psi = alpha + theta > 0``), i.e. until its re-emergence after the
mid-swing dip below the ground that a rest-length leg makes; it is then *on* until the next
liftoff. A leg that lifts off already ahead of its hip and above the ground must first leave
that region, so that it cannot touch down again at once. No swing-leg retraction is used: the
swing leg stays at rest length, as in the model.

Event instants are located inside the step in which the signal changes sign, by linear
interpolation of the signal between the step's two ends (a step of 5e-4 is ~3e-4 of a stride;
the interpolation error is second order in it, far below the foot-mass error):

* touchdown: foot height (of the foot's centre; the ground is offset by the foot radius) falls
  through 0 while the foot's contact is on;
* liftoff: the leg spring's slide returns to rest length (``q = 0``, the hard stop) after the
  stance has compressed it;
* apex (stride end): the torso's vertical velocity falls through 0 once every leg has touched
  down and lifted off in this stride and all four feet are off the ground.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np
from numba import njit

#: A stance leg is armed for liftoff once compressed by more than this fraction of ``l``.
LIFTOFF_ARM = 1e-5

#: Leg phases.
GATED = 0  #: swinging, ground contact off
ARMED = 1  #: swinging ahead of the hip, ground contact on, waiting for touchdown
STANCE = 2  #: foot on the ground
PHASE_NAMES = ("gated", "armed", "stance")


@dataclass(frozen=True)
class Signals:
    """What the event logic watches, one row per instant (legs in model order).

    psi: (n x 4) absolute leg angle ``alpha + theta`` [rad]; height: (n x 4) foot-centre height;
    spring: (n x 4) leg-spring slide ``q / l`` (0 at rest length, < 0 compressed);
    dz: (n) torso vertical velocity.
    """

    psi: np.ndarray
    height: np.ndarray
    spring: np.ndarray
    dz: np.ndarray

    def row(self, k: int) -> "Signals":
        """Row ``k`` as a one-row :class:`Signals`."""
        s = slice(k, k + 1) if k != -1 else slice(-1, None)
        return Signals(self.psi[s], self.height[s], self.spring[s], self.dz[s])

    def __len__(self) -> int:
        return int(self.dz.shape[0])


@dataclass(frozen=True)
class Event:
    """Something that happens at row ``row`` of a scanned block.

    kind: "TD" (touchdown), "LO" (liftoff), "APEX" (stride end) or "ON" (contact switched on);
    leg: model leg index (-1 for the apex); fraction: where in the step that ends at ``row``
    the event lies, in [0, 1] (1 for "ON", applied at the row itself).
    """

    kind: str
    leg: int
    row: int
    fraction: float


def crossing(f0: float, f1: float) -> float:
    """Where in [0, 1] the line from ``f0`` to ``f1`` crosses zero (clipped)."""
    f0, f1 = float(f0), float(f1)
    den = f0 - f1
    if den == 0.0:
        return 1.0
    return min(max(f0 / den, 0.0), 1.0)


def _first(mask: np.ndarray, start: int = 0) -> int:
    """Index of the first True of ``mask`` at or after ``start``, or -1."""
    if start >= mask.size:
        return -1
    k = int(np.argmax(mask[start:]))
    return k + start if mask[start + k] else -1


@dataclass
class GaitTracker:
    """Phases of the four legs and what each has done in the current stride."""

    phase: np.ndarray = field(default_factory=lambda: np.full(4, GATED, dtype=int))
    blocked: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))
    lo_armed: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=bool))
    touchdowns: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=int))
    liftoffs: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=int))

    def stance(self) -> np.ndarray:
        return self.phase == STANCE

    def stride_complete(self) -> bool:
        """Every leg touched down and lifted off in this stride, and all feet are off the ground."""
        return bool(stride_complete(self.touchdowns, self.liftoffs, self.phase))

    def scan(self, prev: Signals, block: Signals) -> list[Event]:
        """The events at the first row of ``block`` where anything happens (empty if none).

        ``prev`` is the one-row signal just before the block (the start of its first step).
        """
        n = len(block)
        ahead = (block.psi > 0.0) & (block.height > 0.0)
        found: list[Event] = []
        best = n
        for i in range(4):
            ph = self.phase[i]
            if ph == GATED:
                start = 0
                if self.blocked[i]:
                    start = _first(~ahead[:, i])
                    if start < 0:
                        continue
                k = _first(ahead[:, i], start)
                ev = None if k < 0 else Event("ON", i, k, 1.0)
            elif ph == ARMED:
                k = _first(block.height[:, i] <= 0.0)
                ev = None
                if k >= 0:
                    h0 = block.height[k - 1, i] if k > 0 else prev.height[0, i]
                    ev = Event("TD", i, k, crossing(h0, block.height[k, i]))
            else:
                start = 0
                if not self.lo_armed[i]:
                    start = _first(block.spring[:, i] < -LIFTOFF_ARM)
                    if start < 0:
                        continue
                k = _first(block.spring[:, i] >= 0.0, start)
                ev = None
                if k >= 0:
                    q0 = block.spring[k - 1, i] if k > 0 else prev.spring[0, i]
                    ev = Event("LO", i, k, crossing(q0, block.spring[k, i]))
            if ev is None:
                continue
            if ev.row < best:
                best, found = ev.row, [ev]
            elif ev.row == best:
                found.append(ev)
        if self.stride_complete():
            k = _first(block.dz <= 0.0)
            if 0 <= k <= best:
                dz0 = block.dz[k - 1] if k > 0 else prev.dz[0]
                apex = Event("APEX", -1, k, crossing(dz0, block.dz[k]))
                found = [apex] + (found if k == best else [])
        return sorted(found, key=lambda e: (e.fraction, e.kind != "APEX"))

    def observe(self, block: Signals, last: int) -> None:
        """Bookkeeping over rows ``0..last``: arm compressed stance legs, unblock gated legs."""
        rows = slice(0, last + 1)
        self.lo_armed |= (self.phase == STANCE) & (block.spring[rows] < -LIFTOFF_ARM).any(axis=0)
        left = ~((block.psi[rows] > 0.0) & (block.height[rows] > 0.0))
        self.blocked &= ~left.any(axis=0)

    def touchdown(self, i: int) -> None:
        self.phase[i] = STANCE
        self.lo_armed[i] = False
        self.touchdowns[i] += 1

    def liftoff(self, i: int) -> None:
        self.phase[i] = GATED
        self.blocked[i] = True
        self.liftoffs[i] += 1

    def enable(self, i: int) -> None:
        self.phase[i] = ARMED

    def new_stride(self) -> None:
        self.touchdowns[:] = 0
        self.liftoffs[:] = 0


# -- the compiled scan of a block of state rows ---------------------------------------------------

@njit(cache=True)
def stride_complete(touchdowns, liftoffs, phase):
    """:meth:`GaitTracker.stride_complete` of its arrays, compiled (a few numpy reductions per block
    cost ~4 us; this ~0.6 us)."""
    for i in range(4):
        if touchdowns[i] == 0 or liftoffs[i] == 0 or phase[i] == STANCE:
            return False
    return True


@njit(cache=True)
def observe_first(phase, lo_armed, blocked, first_compressed, first_left, last):
    """:meth:`GaitTracker.observe` from the first rows :func:`scan_rows` found (``first_compressed``,
    ``first_left``) over rows ``0..last``: arm the stance legs compressed by then, unblock the
    gated legs that left the "ahead and above" region by then."""
    for i in range(4):
        if phase[i] == STANCE and first_compressed[i] <= last:
            lo_armed[i] = True
        if first_left[i] <= last:
            blocked[i] = False

#: Event kinds of :func:`scan_rows` (``kinds`` entries).
K_NONE, K_ON, K_TD, K_LO, K_APEX = 0, 1, 2, 3, 4
KIND_NAMES = ("", "ON", "TD", "LO", "APEX")


@njit(cache=True)
def scan_rows(rows, nrows, q_z, q_pitch, q_swing, q_spring, v_z, offsets, l, arm, phase, blocked, lo_armed,
              complete, prev_h, prev_q, prev_dz, out_kind, out_frac, out_first_compressed, out_first_left):
    """:meth:`GaitTracker.scan` and the signals of :meth:`sledmj.engines.mujoco.run._Run.signals`, compiled, on FULLPHYSICS
    rows ``rows[:nrows]`` (``q_*``/``v_*``: column of that coordinate in a row).

    Writes, per leg, ``out_kind`` (``K_*``: the leg's event at the returned row, or ``K_NONE``)
    and ``out_frac`` (where in that row's step), and index 4 for the apex; ``out_first_compressed``
    / ``out_first_left``: the first row at which each leg is compressed beyond
    ``arm`` (a fraction of ``l``; the engine's ``liftoff_arm``, default :data:`LIFTOFF_ARM`) / out of the "ahead and above" region (``nrows`` if none), for
    :meth:`GaitTracker.observe`. Returns the row of the first event, or -1.
    """
    best = nrows
    k_leg = np.full(4, -1)
    for i in range(4):
        out_kind[i] = K_NONE
        out_frac[i] = 1.0
        out_first_compressed[i] = nrows
        out_first_left[i] = nrows
    out_kind[4] = K_NONE
    out_frac[4] = 1.0
    # the pitch's sine once per row (not once per leg and row: the same value)
    sin_pitch = np.empty(nrows)
    for r in range(nrows):
        sin_pitch[r] = math.sin(rows[r, q_pitch])
    # per-row signals, leg by leg
    for i in range(4):
        ph = phase[i]
        hprev = prev_h[i]
        qprev = prev_q[i]
        start_gated = not blocked[i]
        armed_lo = lo_armed[i]
        for r in range(nrows):
            pitch = rows[r, q_pitch]
            psi = pitch + rows[r, q_swing[i]]
            q = rows[r, q_spring[i]]
            h = rows[r, q_z] + offsets[i] * sin_pitch[r] - (l + q) * math.cos(psi)
            s = q / l
            ahead = psi > 0.0 and h > 0.0
            if not ahead and out_first_left[i] == nrows:
                out_first_left[i] = r
            if s < -arm and out_first_compressed[i] == nrows:
                out_first_compressed[i] = r
            if k_leg[i] < 0:
                if ph == GATED:
                    if not start_gated:
                        if not ahead:
                            start_gated = True
                    elif ahead:
                        k_leg[i] = r
                        out_kind[i] = K_ON
                        out_frac[i] = 1.0
                elif ph == ARMED:
                    if h <= 0.0:
                        k_leg[i] = r
                        out_kind[i] = K_TD
                        den = hprev - h
                        out_frac[i] = 1.0 if den == 0.0 else min(max(hprev / den, 0.0), 1.0)
                else:
                    if not armed_lo:
                        if s < -arm:
                            armed_lo = True
                    if armed_lo and s >= 0.0 and k_leg[i] < 0:
                        k_leg[i] = r
                        out_kind[i] = K_LO
                        den = qprev - s
                        out_frac[i] = 1.0 if den == 0.0 else min(max(qprev / den, 0.0), 1.0)
            hprev = h
            qprev = s
        if k_leg[i] >= 0 and k_leg[i] < best:
            best = k_leg[i]
    # only the events at the first row count
    for i in range(4):
        if k_leg[i] != best:
            out_kind[i] = K_NONE
    if complete:
        dzp = prev_dz
        for r in range(nrows):
            dz = rows[r, v_z]
            if dz <= 0.0:
                if r <= best:
                    out_kind[4] = K_APEX
                    den = dzp - dz
                    out_frac[4] = 1.0 if den == 0.0 else min(max(dzp / den, 0.0), 1.0)
                    if r < best:
                        for i in range(4):
                            out_kind[i] = K_NONE
                        best = r
                break
            dzp = dz
    return best if best < nrows else -1


@njit(cache=True)
def steps_to_event(row, q_z, q_pitch, q_swing, q_spring, v_z, v_pitch, v_swing, v_spring, offsets, l, dt,
                   phase, blocked, lo_armed, complete, dz_rate):
    """Steps until the earliest event predicted from one FULLPHYSICS row (its rates from qvel),
    by linear extrapolation of each leg's gating function; ``dz_rate`` is the torso's vertical
    acceleration assumed for the apex. Returns a large number where nothing is predicted."""
    big = 1e9
    best = big
    pitch = row[q_pitch]
    dpitch = row[v_pitch]
    for i in range(4):
        psi = pitch + row[q_swing[i]]
        dpsi = dpitch + row[v_swing[i]]
        q = row[q_spring[i]]
        dq = row[v_spring[i]]
        h = row[q_z] + offsets[i] * math.sin(pitch) - (l + q) * math.cos(psi)
        dh = row[v_z] + offsets[i] * math.cos(pitch) * dpitch - dq * math.cos(psi) + (l + q) * math.sin(psi) * dpsi
        ph = phase[i]
        t = big
        if ph == GATED:
            if not blocked[i]:
                tp = 0.0 if psi > 0.0 else (-psi / dpsi if dpsi > 0.0 else big)
                th = 0.0 if h > 0.0 else (-h / dh if dh > 0.0 else big)
                t = max(tp, th)
        elif ph == ARMED:
            t = h / -dh if dh < 0.0 else big
        elif lo_armed[i]:
            t = -q / dq if dq > 0.0 else big
        if t < best:
            best = t
    if complete and dz_rate < 0.0:
        t = row[v_z] / -dz_rate
        if t < best:
            best = t
    return best / dt
