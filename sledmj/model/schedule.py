"""Event schedules: per stride, the 8 touchdown/liftoff times and the stride time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sledmj.model.layout import LO, N_EVENT_COLUMNS, N_EVENTS, T_STRIDE, TD
from sledmj.model.legs import ANAT_FROM_MODEL, EVENT_NAMES, LEGS, MODEL_FROM_ANAT, SCHEDULE_COLUMNS


@dataclass(frozen=True)
class Schedule:
    """Prescribed footfall sequence of ``n`` strides.

    ``events`` (n x 8) holds ``BL_TD, BL_LO, FL_TD, FL_LO, BR_TD, BR_LO, FR_TD, FR_LO`` of each
    stride, in model time units, each measured from its own stride's start; they may lie outside
    ``[0, t_stride)`` and are then used modulo the stride time (as the authors' code does).
    ``durations`` (n) is each stride's time (start apex to end apex).
    """

    events: np.ndarray
    durations: np.ndarray

    def __post_init__(self) -> None:
        ev = np.array(self.events, dtype=float)
        if ev.ndim == 1:
            ev = ev.reshape(1, -1)
        du = np.array(self.durations, dtype=float).reshape(-1)
        if ev.ndim != 2 or ev.shape[1] != N_EVENTS:
            raise ValueError(f"schedule events must be (strides x 8) in order {', '.join(EVENT_NAMES)}, got shape {ev.shape}")
        if du.shape != (ev.shape[0],):
            raise ValueError(f"schedule has {ev.shape[0]} strides of events but {du.size} durations")
        if not (np.all(np.isfinite(ev)) and np.all(np.isfinite(du))):
            raise ValueError("schedule times must be finite")
        if np.any(du <= 0):
            raise ValueError(f"stride durations must be positive, got {du.tolist()}")
        ev.setflags(write=False)
        du.setflags(write=False)
        object.__setattr__(self, "events", ev)
        object.__setattr__(self, "durations", du)

    @property
    def n_strides(self) -> int:
        return int(self.durations.size)

    @classmethod
    def from_array(cls, table: np.ndarray) -> "Schedule":
        """From a (strides x 9) table with columns :data:`SCHEDULE_COLUMNS`."""
        t = np.atleast_2d(np.asarray(table, dtype=float))
        if t.shape[1] != N_EVENT_COLUMNS:
            raise ValueError(f"a schedule table needs {N_EVENT_COLUMNS} columns ({', '.join(SCHEDULE_COLUMNS)}), got {t.shape[1]}")
        return cls(t[:, :N_EVENTS], t[:, T_STRIDE])

    def as_array(self) -> np.ndarray:
        """(strides x 9) table, columns :data:`SCHEDULE_COLUMNS`."""
        return np.column_stack([self.events, self.durations])

    def wrapped(self) -> np.ndarray:
        """Events mapped into ``[0, t_stride)`` of their stride (n x 8)."""
        return np.mod(self.events, self.durations[:, None])

    def stance_at_start(self) -> np.ndarray:
        """(n x 4) bool: leg i (model order) is in stance at the start of the stride, i.e. its
        liftoff, wrapped into the stride, comes before its touchdown (a stance that spans the
        start apex)."""
        w = self.wrapped()
        return w[:, list(LO)] < w[:, list(TD)]

    def normalised_timing(self) -> np.ndarray:
        """The paper's timing vectors (n x 8), anatomical order ``LH_TD, LH_LO, LF_TD, ...``, in stride fractions."""
        return (self.wrapped() / self.durations[:, None])[:, list(ANAT_FROM_MODEL)]

    @classmethod
    def from_normalised_timing(cls, timing: np.ndarray, durations: np.ndarray) -> "Schedule":
        """Inverse of :meth:`normalised_timing`: anatomical stride fractions and stride times."""
        tv = np.atleast_2d(np.asarray(timing, dtype=float))
        du = np.asarray(durations, dtype=float).reshape(-1)
        return cls(tv[:, list(MODEL_FROM_ANAT)] * du[:, None], du)


def legs_in_stance_at_start(schedule: Schedule | None) -> list[str]:
    """Names of the legs that ``schedule`` has in stance at the start of its first stride
    (:meth:`Schedule.stance_at_start`); none for no schedule."""
    if schedule is None:
        return []
    return [leg for leg, st in zip(LEGS, schedule.stance_at_start()[0]) if st]
