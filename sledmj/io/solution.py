"""A solution: everything needed to re-simulate a fitted or published stride sequence.

Solutions come from the authors' anchor files (:mod:`sledmj.io.anchor`), from the periodic-orbit
solver and from fits (``fitting/results/<case>.json``); every engine, the simulate and render
command lines and the figures take them alike.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sledmj._version import __version__
from sledmj.atomic import atomic_write_json, json_safe
from sledmj.errors import SolutionFileError
from sledmj.model import Model, ModelOptions, Parameters, Schedule, State, default_parameters
from sledmj.model.legs import SCHEDULE_COLUMNS

FORMAT = "sledmj.solution/1"


@dataclass(frozen=True)
class Solution:
    """A model (parameters and options), an initial apex state and, optionally, a schedule.

    ``n_strides`` strides are simulated; ``schedule`` (if any) holds their event times (prescribed
    mode). ``meta`` carries provenance and scores (free-form, JSON-serialisable).
    """

    model: Model
    state0: State
    n_strides: int
    schedule: Schedule | None = None
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.n_strides < 1:
            raise SolutionFileError(f"solution {self.name!r}: n_strides must be >= 1")
        if self.schedule is not None and self.schedule.n_strides != self.n_strides:
            raise SolutionFileError(
                f"solution {self.name!r}: schedule has {self.schedule.n_strides} strides, n_strides is {self.n_strides}"
            )
        if self.model.n_strides < self.n_strides:
            raise SolutionFileError(
                f"solution {self.name!r}: parameters hold swing stiffnesses for {self.model.n_strides} strides, need {self.n_strides}"
            )

    def to_json_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "code_version": __version__,
            "n_strides": self.n_strides,
            "options": {"swing": self.model.options.swing, "friction": self.model.options.friction},
            "parameters": json_safe(self.model.params.to_dict()),  # infinite bounds as null
            "state0": self.state0.as_dict(),
            "schedule": None
            if self.schedule is None
            else {"columns": list(SCHEDULE_COLUMNS), "rows": self.schedule.as_array().tolist()},
        }
        d.update(self.meta)
        return d

    def save(self, path: str | Path) -> Path:
        """Write as JSON, atomically."""
        return atomic_write_json(path, self.to_json_dict())


_CORE_KEYS = {"format", "name", "code_version", "n_strides", "options", "parameters", "state0", "schedule"}


def load_solution(path: str | Path) -> Solution:
    """Read a solution JSON file; errors name the file and the faulty field."""
    path = Path(path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SolutionFileError(f"{path}: no such solution file") from None
    except UnicodeDecodeError:
        hint = "; an authors' .mat solution goes to --anchor-solution" if path.suffix.lower() == ".mat" else ""
        raise SolutionFileError(f"{path}: not a JSON solution (a binary file){hint}") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise SolutionFileError(f"{path}: not a readable JSON solution ({exc})") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise SolutionFileError(f"{path}: not a sledmj solution (expected \"format\": \"{FORMAT}\")")
    try:
        n = int(d["n_strides"])
        params = Parameters.from_dict(d["parameters"], template=default_parameters(n))
        opts = ModelOptions(**d.get("options", {}))
        state0 = State.from_mapping(d["state0"])
        sched = d.get("schedule")
        schedule = None if sched is None else Schedule.from_array(np.array(sched["rows"], dtype=float))
    except (KeyError, TypeError, ValueError) as exc:
        raise SolutionFileError(f"{path}: malformed solution ({exc})") from None
    meta = {k: v for k, v in d.items() if k not in _CORE_KEYS}
    return Solution(Model(params, opts), state0, n, schedule, name=d.get("name") or path.stem, meta=meta)
