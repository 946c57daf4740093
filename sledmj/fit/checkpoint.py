"""Checkpoints of a running fit: an interrupted fit resumes where it stopped.

The fitter works through a fixed plan of local NLopt runs (penalty stages times restarts, see
:mod:`sledmj.fit.fitter`). At the start of each run it writes what that run starts from: the
run's index, the best point and cost so far, the evaluations and seconds spent, the history
and the runs done. Resuming replays the interrupted run from there, so a resumed fit ends
exactly where the uninterrupted one would (fits are deterministic for a seed when stopped by
evaluations or tolerances, not by time); at most one run's work is redone. The best point of
an interrupted run is not lost either: the fitter returns it and the result file holds it.

The file is JSON, written atomically next to the result (``<result>.ckpt.json``, git-ignored). It
is removed when the fit ends with nothing left to do (completed, or its evaluation budget spent)
and kept after Ctrl-C or a time limit. A checkpoint made for another case, another decision space
or other optimiser settings is refused (``fingerprint``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.atomic import atomic_write_json

FORMAT = "sledmj.fit-checkpoint/1"
#: Entries of the improvement history a checkpoint keeps (the latest).
HISTORY_KEPT = 200


def fingerprint(*parts: Any) -> str:
    """A short hash of JSON-serialisable parts (case, decision names, settings, start point)."""
    def plain(o: Any) -> Any:
        if isinstance(o, np.ndarray):
            return [float(v) for v in o.ravel()]
        if isinstance(o, (list, tuple)):
            return [plain(v) for v in o]
        if isinstance(o, dict):
            return {str(k): plain(v) for k, v in o.items()}
        if isinstance(o, float):
            return repr(o)
        return o

    text = json.dumps([plain(p) for p in parts], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class CheckpointState:
    """What a resumed fit needs.

    ``run``: index of the local run under way (its start point is ``start_x``); ``best_x`` and
    ``best_cost``: the best point of the current penalty stage and its cost; ``evaluations`` and
    ``seconds``: spent so far; ``history``: (evaluations, best cost) pairs.
    """

    fingerprint: str
    run: int
    start_x: np.ndarray
    best_x: np.ndarray
    best_cost: float
    evaluations: int
    seconds: float
    history: list[tuple[int, float]] = field(default_factory=list)
    runs_done: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "fingerprint": self.fingerprint, "run": self.run,
            "start_x": [float(v) for v in self.start_x], "best_x": [float(v) for v in self.best_x],
            "best_cost": float(self.best_cost), "evaluations": int(self.evaluations), "seconds": float(self.seconds),
            "history": [[int(a), float(b)] for a, b in self.history[-HISTORY_KEPT:]], "runs_done": self.runs_done,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "CheckpointState":
        return cls(d["fingerprint"], int(d["run"]), np.array(d["start_x"], dtype=float), np.array(d["best_x"], dtype=float),
                   float(d["best_cost"]), int(d["evaluations"]), float(d["seconds"]),
                   [(int(a), float(b)) for a, b in d.get("history", [])], list(d.get("runs_done", [])))


class CheckpointError(ValueError):
    """A checkpoint file is unreadable or belongs to another fit."""


class Checkpoint:
    """A checkpoint file: :meth:`save` after progress, :meth:`load` to resume, :meth:`clear` when done."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def save(self, state: CheckpointState) -> None:
        atomic_write_json(self.path, state.to_json())

    def load(self, expected_fingerprint: str | None = None) -> CheckpointState | None:
        """The saved state, or None if there is no checkpoint; refuses another fit's checkpoint."""
        if not self.path.is_file():
            return None
        try:
            d = json.loads(self.path.read_text(encoding="utf-8"))
            if d.get("format") != FORMAT:
                raise CheckpointError(f"{self.path}: not a sledmj fit checkpoint")
            state = CheckpointState.from_json(d)
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, CheckpointError):
                raise
            raise CheckpointError(f"{self.path}: unreadable checkpoint ({exc})") from None
        if expected_fingerprint is not None and state.fingerprint != expected_fingerprint:
            raise CheckpointError(
                f"{self.path}: checkpoint of another fit (case, decision space or optimiser settings changed); "
                "delete it or run with --fresh"
            )
        return state

    def clear(self) -> None:
        self.path.unlink(missing_ok=True)
