"""One named decision space over a whole solution: model parameters, initial state, event times.

Solvers and fitters see a single :class:`~sledmj.model.Parameters`; entry names are

* the model's own parameter names (``k``, ``mu``, ``k_swing_BL_1``, ...);
* ``state.<name>`` for the initial apex state (``state.dx``, ``state.alpha_FL``, ...);
* ``event.<n>.<column>`` for stride ``n``'s schedule (``event.0.BL_TD``, ``event.1.t_stride``).

:func:`pack` and :func:`unpack` are the only translation between the two views.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from sledmj.model.layout import T_STRIDE
from sledmj.model.legs import LEGS, SCHEDULE_COLUMNS
from sledmj.model.parameters import Parameter, Parameters
from sledmj.model.schedule import Schedule
from sledmj.model.state import STATE_NAMES, State
from sledmj.model.system import Model

#: (min, max, scale) of each state entry in a decision space; x is fixed (translation).
STATE_BOUNDS: dict[str, tuple[float, float, float]] = {
    "x": (-np.inf, np.inf, 1.0),
    "dx": (0.2, 12.0, 1.0),
    "z": (0.2, 2.5, 0.1),
    "dz": (-3.0, 3.0, 0.1),
    "pitch": (-1.0, 1.0, 0.05),
    "dpitch": (-6.0, 6.0, 0.1),
    **{f"alpha_{leg}": (-2.0, 2.0, 0.1) for leg in LEGS},
    **{f"dalpha_{leg}": (-25.0, 25.0, 1.0) for leg in LEGS},
    "x_load": (-12.0, 12.0, 0.1),
    "dx_load": (-2.0, 12.0, 1.0),
}
#: State entries that vary by default: all but x (translation) and dz (0 at the apex).
DEFAULT_FREE_STATE: tuple[str, ...] = tuple(n for n in STATE_NAMES if n not in ("x", "dz"))


def state_key(name: str) -> str:
    return f"state.{name}"


def event_key(stride: int, column: str) -> str:
    return f"event.{stride}.{column}"


def pack(
    model: Model,
    state0: State,
    schedule: Schedule,
    *,
    free_state: Iterable[str] = DEFAULT_FREE_STATE,
    free_events: bool = True,
) -> Parameters:
    """All of a solution as one :class:`Parameters` (model parameters keep their own vary flags)."""
    free_state = set(free_state)
    ps: list[Parameter] = list(model.params.values())
    for name in STATE_NAMES:
        lo, hi, sc = STATE_BOUNDS[name]
        v = state0[name]
        ps.append(Parameter(state_key(name), v, min(lo, v), max(hi, v), vary=name in free_state, scale=sc, unit="model"))
    table = schedule.as_array()
    for n in range(schedule.n_strides):
        T = table[n, T_STRIDE]
        for j, col in enumerate(SCHEDULE_COLUMNS):
            v = table[n, j]
            if col == "t_stride":
                lo, hi, sc = 0.2, 6.0, 0.1
            else:
                lo, hi, sc = -T, 2.0 * T, 0.05
            ps.append(Parameter(event_key(n, col), v, min(lo, v), max(hi, v), vary=free_events, scale=sc, unit="sqrt(l0/g)"))
    return Parameters(ps)


def unpack(decision: Parameters, model: Model, n_strides: int) -> tuple[Model, State, Schedule]:
    """The (model, state0, schedule) a decision collection stands for; ``model`` supplies options."""
    mp = Parameters(p for name, p in decision.items() if not name.startswith(("state.", "event.")))
    state = State(np.array([decision.value(state_key(n)) for n in STATE_NAMES]))
    rows = np.array([[decision.value(event_key(s, c)) for c in SCHEDULE_COLUMNS] for s in range(n_strides)])
    return Model(mp, model.options), state, Schedule.from_array(rows)


class DecisionMap:
    """A decision space compiled for speed: ``x -> ({name: value}, state vector, schedule table)``.

    Built once from :func:`pack`'s output; :meth:`arrays` is what solvers call per evaluation (it
    builds no :class:`Parameter` objects). :meth:`to_parameters` returns to the named view.
    """

    def __init__(self, space: Parameters, n_strides: int):
        self.space = space
        self.n_strides = n_strides
        self.names = space.varying()
        self.scale = np.array([space[n].scale for n in self.names])
        self.lower, self.upper = space.bounds()
        self.values = {n: p.value for n, p in space.items() if not n.startswith(("state.", "event."))}
        self.y0 = np.array([space.value(state_key(n)) for n in STATE_NAMES])
        self.table = np.array([[space.value(event_key(s, c)) for c in SCHEDULE_COLUMNS] for s in range(n_strides)])
        self._targets: list[tuple[int, object]] = []
        for name in self.names:
            if name.startswith("state."):
                self._targets.append((1, STATE_NAMES.index(name[6:])))
            elif name.startswith("event."):
                _, s, col = name.split(".")
                self._targets.append((2, (int(s), SCHEDULE_COLUMNS.index(col))))
            else:
                self._targets.append((0, name))

    def arrays(self, x: np.ndarray, *, scaled: bool = True) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
        v = np.clip(np.asarray(x, dtype=float) * (self.scale if scaled else 1.0), self.lower, self.upper)
        values = dict(self.values)
        y0 = self.y0.copy()
        table = self.table.copy()
        for (kind, key), xi in zip(self._targets, v):
            if kind == 0:
                values[key] = float(xi)  # type: ignore[index]
            elif kind == 1:
                y0[key] = xi  # type: ignore[index]
            else:
                table[key] = xi  # type: ignore[index]
        return values, y0, table

    def to_parameters(self, x: np.ndarray, *, scaled: bool = True) -> Parameters:
        return self.space.update_from_vector(x, scaled=scaled, clip=True)
