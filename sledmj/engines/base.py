"""The one engine interface: every engine simulates a :class:`Model` into a :class:`Trajectory`.

An engine declares what it supports (:class:`Capabilities`); a request outside that fails with
:class:`~sledmj.errors.UnsupportedError` naming the engine and what it supports
(:func:`require`). Solvers that simulate many times call :meth:`Engine.prepare` once and then
the returned :class:`Runner`, which takes plain values and arrays (no objects built per call);
they never test which engine they hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping, Protocol, Sequence, Union, runtime_checkable

import numpy as np

from sledmj.errors import UnsupportedError
from sledmj.model import Model, Schedule, State, Trajectory

Mode = Literal["prescribed", "forward"]
#: Every mode an engine may support.
MODES: tuple[str, ...] = ("prescribed", "forward")

#: Parameter values a :class:`Runner` simulates: ``{name: value}`` of every model parameter, or a
#: vector in the order of the prepared model's parameters.
Values = Union[Mapping[str, float], Sequence[float], np.ndarray]


@dataclass(frozen=True)
class Capabilities:
    """What an engine supports.

    modes: the simulation modes, among :data:`MODES`: ``"prescribed"`` (integrate between given
        event times, the authors' method) and ``"forward"`` (event-driven).
    derivatives: whether the engine's runner gives exact derivatives of its strides
        (``Runner.jacobians``: residuals, end state and tugline tension with respect to the
        initial state, every named parameter and, in prescribed mode, every event time;
        :func:`jacobians`); the analytic engine does, MuJoCo does not.
    dense_output: whether a trajectory carries a dense ``times -> states`` to the engine's own
        accuracy (:attr:`Trajectory.dense`); without it :meth:`Trajectory.sample` interpolates.
    tolerance: whether the engine's accuracy is set by tolerances (``with_tolerance(rtol, atol)``
        returns the same engine at other tolerances); a fixed-step engine has ``False``.
    stance_at_start: whether the forward mode can start with a leg in stance.
    """

    modes: tuple[str, ...]
    derivatives: bool = False
    dense_output: bool = False
    tolerance: bool = False
    stance_at_start: bool = False

    def __post_init__(self) -> None:
        unknown = [m for m in self.modes if m not in MODES]
        if unknown or not self.modes:
            raise ValueError(f"modes must be a non-empty subset of {MODES}, got {self.modes}")

    def describe(self) -> str:
        """One line: ``modes prescribed, forward; dense output; no derivatives``."""
        parts = [f"mode{'s' if len(self.modes) > 1 else ''} {', '.join(self.modes)}",
                 "dense output" if self.dense_output else "no dense output",
                 "derivatives" if self.derivatives else "no derivatives"]
        return "; ".join(parts)


def require(engine: "Engine", *, mode: str | None = None, derivatives: bool = False,
            dense_output: bool = False) -> None:
    """Raise :class:`UnsupportedError` unless ``engine`` supports what is asked.

    The message names the engine, the request and everything the engine supports.
    """
    name = getattr(engine, "name", type(engine).__name__)
    caps = getattr(engine, "capabilities", None)
    if not isinstance(caps, Capabilities):
        raise TypeError(f"{name!r} is not an engine: it declares no capabilities (see sledmj.engines.Engine)")
    missing = []
    if mode is not None and mode not in caps.modes:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}: choose one of {', '.join(MODES)}")
        missing.append(f"the {mode} mode")
    if derivatives and not caps.derivatives:
        missing.append("derivatives")
    if dense_output and not caps.dense_output:
        missing.append("dense output")
    if missing:
        hint = ""
        if mode == "prescribed" and "prescribed" not in caps.modes:
            hint = (": simulate without a schedule (forward mode), or use the analytic engine "
                    "(get_engine('analytic')) for prescribed event times")
        raise UnsupportedError(f"the {name} engine does not support {' or '.join(missing)} "
                               f"(it supports {caps.describe()}){hint}")


@runtime_checkable
class Runner(Protocol):
    """An engine prepared for one model layout (its options and parameter names).

    ``simulate(values, state0, strides, table)`` is :meth:`Engine.simulate` of the prepared model
    with its parameters replaced by ``values``, started at the apex state vector ``state0`` (16),
    over ``strides`` strides of the schedule ``table`` (strides x 9, ``None`` for the forward
    mode). It gives the same trajectory as ``simulate`` of the equivalent objects, without
    building them (the analytic runner's array fast path; the MuJoCo runner reuses its compiled
    model while the geometry does not change).

    A runner of an engine with ``capabilities.derivatives`` also has ``jacobians(values, state0,
    strides, table, *, grid=None)``: the same strides with their exact derivatives; callers go
    through :func:`jacobians`, which refuses an engine without them.
    """

    engine: "Engine"
    model: Model

    def simulate(self, values: Values | None, state0: np.ndarray, strides: int = 1,
                 table: np.ndarray | None = None) -> Trajectory:
        ...


def jacobians(runner: Runner, values: Values | None, state0: np.ndarray, strides: int = 1,
              table: np.ndarray | None = None, *, grid: np.ndarray | None = None):
    """``runner.jacobians(...)``: the exact derivatives of the prepared engine's strides.

    Returns the engine's ``Jacobians`` (for the analytic engine
    :class:`sledmj.engines.analytic.sensitivity.Jacobians`). An engine whose capabilities have
    ``derivatives=False`` raises :class:`UnsupportedError` (:func:`require`), whatever its runner
    has: callers test the capability, never the engine's type.
    """
    require(runner.engine, mode="forward" if table is None else "prescribed", derivatives=True)
    return runner.jacobians(values, state0, strides, table, grid=grid)  # type: ignore[attr-defined]


@runtime_checkable
class Engine(Protocol):
    """What fitting, validation and plotting rely on; nothing else about an engine is assumed.

    ``capabilities``: a :class:`Capabilities` (class attribute) saying what the engine supports;
    a request outside it raises :class:`~sledmj.errors.UnsupportedError` (:func:`require`).

    ``simulate(model, state0, strides, schedule=None)``:

    * with a ``schedule`` (prescribed mode, the authors' method): integrate each stride between
      the given event times and report the 27 residuals of docs/model.md section 6 per stride;
    * without one (forward mode): event-driven; touchdowns and liftoffs are located where they
      happen and the stride ends at the apex of the torso after the last liftoff.

    ``state0`` is the apex state at the start of stride 0. The returned trajectory has
    ``success=False`` and a ``message`` if a stride could not be completed (not an exception);
    bad input (``strides < 1``, a schedule too short, a missing swing stiffness) raises.

    ``prepare(model)`` returns a :class:`Runner` for repeated simulations of that model's layout.
    """

    name: str
    capabilities: Capabilities

    def simulate(self, model: Model, state0: State, strides: int = 1, schedule: Schedule | None = None) -> Trajectory:
        ...

    def prepare(self, model: Model) -> Runner:
        ...


def values_dict(model: Model, values: Values | None) -> Mapping[str, float]:
    """``values`` as ``{name: value}`` over ``model``'s parameters (``None``: the model's own; a
    mapping is returned as it is, not copied)."""
    if values is None:
        return model.params.valuesdict()
    if isinstance(values, Mapping):
        return values  # type: ignore[return-value]  # read, never written
    v = np.asarray(values, dtype=float).reshape(-1)
    names = list(model.params)
    if v.size != len(names):
        raise ValueError(f"a value vector needs {len(names)} entries (the model's parameters), got {v.size}")
    return {n: float(x) for n, x in zip(names, v)}


def get_engine(name: str, **settings) -> Engine:
    """The engine called ``name`` (``"analytic"`` or ``"mujoco"``), built with ``settings``."""
    if name == "analytic":
        from sledmj.engines.analytic import AnalyticEngine

        return AnalyticEngine(**settings)
    if name == "mujoco":
        from sledmj.engines.mujoco import MujocoEngine

        return MujocoEngine(**settings)
    raise ValueError(f"unknown engine {name!r}: choose 'analytic' or 'mujoco'")
