"""The one engine interface: every engine simulates a :class:`Model` into a :class:`Trajectory`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from sledmj.model import Model, Schedule, State, Trajectory


@runtime_checkable
class Engine(Protocol):
    """What fitting, validation and plotting rely on; nothing else about an engine is assumed.

    ``simulate(model, state0, strides, schedule=None)``:

    * with a ``schedule`` (prescribed mode, the authors' method): integrate each stride between
      the given event times and report the 27 residuals of MODEL.md section 6 per stride;
    * without one (forward mode): event-driven; touchdowns and liftoffs are located where they
      happen and the stride ends at the apex of the torso after the last liftoff.

    ``state0`` is the apex state at the start of stride 0. The returned trajectory has
    ``success=False`` and a ``message`` if a stride could not be completed.
    """

    name: str

    def simulate(self, model: Model, state0: State, strides: int = 1, schedule: Schedule | None = None) -> Trajectory:
        ...


def get_engine(name: str, **settings) -> Engine:
    """The engine called ``name`` (``"analytic"`` or ``"mujoco"``), built with ``settings``."""
    if name == "analytic":
        from sledmj.engines.analytic import AnalyticEngine

        return AnalyticEngine(**settings)
    if name == "mujoco":
        from sledmj.engines.mujoco import MujocoEngine

        return MujocoEngine(**settings)
    raise ValueError(f"unknown engine {name!r}: choose 'analytic' or 'mujoco'")
