"""Simulate a solution: on an engine, in a mode, for a number of strides; write the trajectory.

:func:`run_solution` is what ``python -m sledmj.simulate`` and the renders call; :func:`save_npz`
writes the trajectory contract of :meth:`sledmj.model.Trajectory.to_npz_dict`;
:func:`solution_jacobians` gives the exact stride derivatives behind ``simulate --jacobian``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sledmj.atomic import atomic_write
from sledmj.errors import SledmjError
from sledmj.io.solution import Solution
from sledmj.model import LEGS, Model, Parameters, Schedule, Trajectory, default_parameters

MODES = ("prescribed", "forward")


def widen(params: Parameters, values: Mapping[str, float]) -> Parameters:
    """``params`` with ``values`` set, each bound widened where a value lies outside it."""
    for name, v in values.items():
        p = params[name]
        if not p.min <= v <= p.max:
            params = params.set(name, min=min(p.min, v), max=max(p.max, v))
        params = params.set(name, value=v)
    return params


def extend_model(model: Model, strides: int) -> Model:
    """``model`` for ``strides`` strides: the swing that starts in stride n >= (its strides) keeps
    the last stride's stiffness (a single-stride model is continued periodically)."""
    have = model.n_strides
    if have >= strides:
        return model
    values = model.params.valuesdict()
    values.update({f"k_swing_{leg}_{n}": values[f"k_swing_{leg}_{have - 1}"] for n in range(have, strides) for leg in LEGS})
    return Model(widen(default_parameters(strides), values), model.options)


def stride_count(solution: Solution, strides: int | None) -> int:
    """``strides``, else the solution's own number of strides; at least 1 (never 0 read as "default")."""
    if strides is None:
        return solution.n_strides
    if isinstance(strides, bool) or int(strides) != strides or strides < 1:
        raise SledmjError(f"the number of strides must be a whole number >= 1, got {strides!r}")
    return int(strides)


def default_mode(solution: Solution) -> str:
    """``prescribed`` when the solution has a schedule, else ``forward``."""
    return "prescribed" if solution.schedule is not None else "forward"


def run_solution(solution: Solution, *, engine: str = "analytic", mode: str = "prescribed",
                 strides: int | None = None, settings: Mapping[str, float] | None = None) -> Trajectory:
    """Simulate ``solution`` on ``engine`` in ``mode`` (prescribed needs the solution's schedule)
    for ``strides`` strides (default: the solution's own); an unphysical model is refused by name
    (:meth:`sledmj.model.Model.validate`). ``settings`` go to the engine (e.g. ``rtol``, ``atol``)."""
    from sledmj.engines import get_engine

    n = stride_count(solution, strides)
    solution.model.validate(solution.name)
    eng = get_engine(engine, **dict(settings or {}))
    if mode == "prescribed":
        if solution.schedule is None:
            raise SledmjError(f"solution {solution.name!r} has no schedule: use --mode forward")
        return eng.simulate(solution.model, solution.state0, n, solution.schedule)
    if mode == "forward":
        if engine == "mujoco":  # every MuJoCo leg starts in swing: refuse a stance spanning the start, by name
            from sledmj.engines.mujoco import check_start

            check_start(solution.schedule, solution.name)
        return eng.simulate(solution.model, solution.state0, n)
    raise SledmjError(f"unknown mode {mode!r}: choose 'prescribed' or 'forward'")


def solution_jacobians(solution: Solution, *, mode: str = "prescribed", strides: int | None = None,
                       rtol: float = 1e-10, atol: float = 1e-10):
    """The exact stride derivatives of ``solution`` (analytic engine; ``docs/derivatives.md``).

    Returns :class:`sledmj.engines.analytic.sensitivity.Jacobians`: the end state, the residuals
    and (forward mode) the event times, each with its Jacobian with respect to the initial state,
    every named parameter and (prescribed mode) every schedule entry.
    """
    from sledmj.engines.analytic.sensitivity import stride_jacobians

    n = stride_count(solution, strides)
    model = extend_model(solution.model, n)
    if mode == "prescribed" and solution.schedule is None:
        raise SledmjError(f"solution {solution.name!r} has no schedule: use --mode forward")
    schedule = solution.schedule if mode == "prescribed" else None
    if schedule is not None and schedule.n_strides > n:
        schedule = Schedule.from_array(schedule.as_array()[:n])
    return stride_jacobians(model, solution.state0, n, schedule, rtol=rtol, atol=atol)


def save_arrays(arrays: Mapping[str, np.ndarray], path: str | Path) -> Path:
    """Write ``arrays`` as ``.npz``, atomically."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    return atomic_write(path, write)


def save_npz(traj: Trajectory, path: str | Path) -> Path:
    """Write the trajectory's arrays (:meth:`~sledmj.model.Trajectory.to_npz_dict`) as ``.npz``, atomically."""
    return save_arrays(traj.to_npz_dict(), path)
