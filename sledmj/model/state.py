"""The 16-entry named state of the planar quadruped-load model."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from sledmj.model.layout import N_STATE, STATE_INDEX, STATE_NAMES



@dataclass(frozen=True)
class State:
    """One instant of the model, in model units.

    Entries (see :data:`STATE_NAMES`): torso CoM ``x, z`` [l0] and rates [sqrt(g l0)];
    ``pitch`` [rad] and ``dpitch`` [sqrt(g/l0)]; leg angles ``alpha_<leg>`` [rad], relative to
    the torso's normal (0 = perpendicular to the torso, positive swings the foot forward), and
    their rates; load position ``x_load`` [l0] and rate. The load height ``H_L`` is a parameter.
    """

    vector: np.ndarray

    def __post_init__(self) -> None:
        v = np.array(self.vector, dtype=float).reshape(-1)
        if v.shape != (N_STATE,):
            raise ValueError(f"a State needs {N_STATE} entries ({', '.join(STATE_NAMES)}), got {v.size}")
        if not np.all(np.isfinite(v)):
            bad = [STATE_NAMES[i] for i in np.flatnonzero(~np.isfinite(v))]
            raise ValueError(f"State entries are not finite: {', '.join(bad)}")
        v.setflags(write=False)
        object.__setattr__(self, "vector", v)

    @classmethod
    def from_mapping(cls, values: Mapping[str, float], *, default: float | None = None) -> "State":
        """Build from ``{name: value}``; every name is required unless ``default`` is given."""
        unknown = sorted(set(values) - set(STATE_NAMES))
        if unknown:
            raise ValueError(f"unknown state entries: {', '.join(unknown)} (known: {', '.join(STATE_NAMES)})")
        missing = [n for n in STATE_NAMES if n not in values]
        if missing and default is None:
            raise ValueError(f"missing state entries: {', '.join(missing)}")
        return cls(np.array([values.get(n, default) for n in STATE_NAMES], dtype=float))

    def __getitem__(self, name: str) -> float:
        try:
            return float(self.vector[STATE_INDEX[name]])
        except KeyError:
            raise KeyError(f"unknown state entry {name!r} (known: {', '.join(STATE_NAMES)})") from None

    def replace(self, **values: float) -> "State":
        """A copy with the named entries changed."""
        v = self.vector.copy()
        for name, value in values.items():
            if name not in STATE_INDEX:
                raise KeyError(f"unknown state entry {name!r}")
            v[STATE_INDEX[name]] = value
        return State(v)

    def as_dict(self) -> dict[str, float]:
        return {n: float(x) for n, x in zip(STATE_NAMES, self.vector)}
