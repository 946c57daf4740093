"""The result of a simulation, the same for every engine."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from sledmj.model import layout as L
from sledmj.model.layout import RESIDUAL_NAMES
from sledmj.model.legs import SCHEDULE_COLUMNS
from sledmj.model.schedule import Schedule
from sledmj.model.state import STATE_INDEX, STATE_NAMES, State



@dataclass(frozen=True)
class Trajectory:
    """A simulated sequence of strides, sampled at ``N`` instants.

    Attributes (model units, legs in order ``BL, FL, BR, FR``):
        t: (N) time from the sequence start; every event instant and every stride end is a
            sample (an event appears twice, before and after its reset).
        states: (N x 16) states, columns :data:`STATE_NAMES`; ``x`` and ``x_load`` are continuous
            over the whole sequence (see :meth:`stride_relative_states`).
        tug_force: (N) tugline tension [m g].
        leg_force: (N x 4) force along each leg [m g], positive when compressed (0 in swing).
        grf: (N x 4 x 2) ground-reaction (x, z) of each leg [m g].
        stance: (N x 4) bool, leg on the ground.
        stride: (N) stride index of each sample, from 0.
        events: (strides x 9) columns :data:`SCHEDULE_COLUMNS`, each from its own stride's start.
        residuals: (strides x 27), :data:`RESIDUAL_NAMES`.
        stride_start: (strides) time at which each stride starts.
        success, message: whether the engine completed every stride, and why not.
        rhs_evaluations: right-hand-side evaluations used (analytic engine), else steps.
        dense: optional ``times -> (len(times) x 16)`` states to the engine's own accuracy
            (the analytic engine's dense output); :meth:`sample` falls back to linear
            interpolation without it.
        dense_tension: optional ``times -> tension`` to the same accuracy.
    """

    t: np.ndarray
    states: np.ndarray
    tug_force: np.ndarray
    leg_force: np.ndarray
    grf: np.ndarray
    stance: np.ndarray
    stride: np.ndarray
    events: np.ndarray
    residuals: np.ndarray
    stride_start: np.ndarray
    engine: str = ""
    mode: str = ""
    success: bool = True
    message: str = ""
    rhs_evaluations: int = 0
    dense: Callable[..., np.ndarray] | None = field(default=None, repr=False, compare=False)
    dense_tension: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False, compare=False)

    @property
    def n_strides(self) -> int:
        return int(self.events.shape[0])

    @property
    def schedule(self) -> Schedule:
        return Schedule.from_array(self.events)

    def column(self, name: str) -> np.ndarray:
        """One state column by name."""
        return self.states[:, STATE_INDEX[name]]

    def final_state(self) -> State:
        return State(self.states[-1])

    def stride_relative_states(self) -> np.ndarray:
        """States with ``x`` and ``x_load`` measured from each stride's starting ``x`` (the authors' layout)."""
        s = self.states.copy()
        ix, il = L.X, L.X_LOAD
        starts = np.searchsorted(self.t, self.stride_start, side="left")
        x0 = s[starts, ix][self.stride]
        s[:, ix] -= x0
        s[:, il] -= x0
        return s

    def residual_norm(self) -> float:
        return float(np.linalg.norm(self.residuals))

    def sample(self, times: np.ndarray) -> np.ndarray:
        """States at ``times`` (N x 16): the engine's dense output if it has one, else linear interpolation.

        At an event instant the state before the event's reset is returned.
        """
        times = np.asarray(times, dtype=float).reshape(-1)
        if self.dense is not None:
            return self.dense(times)
        return np.column_stack([np.interp(times, self.t, self.states[:, j]) for j in range(L.N_STATE)])

    def tension_at(self, times: np.ndarray) -> np.ndarray:
        """Tugline tension at ``times``: dense where the engine provides it, else linear interpolation."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if self.dense_tension is not None:
            return self.dense_tension(times)
        return np.interp(times, self.t, self.tug_force)

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """The arrays of the ``python -m sledmj.simulate`` output contract."""
        return {
            "t": self.t,
            "state": self.stride_relative_states(),
            "state_names": np.array(STATE_NAMES),
            "tug_force": self.tug_force,
            "leg_force": self.leg_force,
            "grf": self.grf,
            "stride": self.stride,
            "events": self.events,
            "event_names": np.array(SCHEDULE_COLUMNS),
            "residuals": self.residuals,
        }
