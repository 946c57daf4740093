"""Run control of a fit: Ctrl-C remembered through sub-fits, the time-budget progress bar, the
resume note, and the ``--max-time`` check (:func:`sledmj.fit.pipeline.fit_case` uses them)."""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sledmj.fit.cases import ROOT
from sledmj.fit.checkpoint import Checkpoint, CheckpointError
from sledmj.fit.fitter import Fitter
from sledmj.fit.problem import FitProblem


def _stderr_note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr, flush=True)


def _shown(path: Path) -> str:
    return str(path.relative_to(ROOT) if path.is_absolute() and path.is_relative_to(ROOT) else path)


def check_max_time(max_time: float | None) -> None:
    """``None`` (the case's limit) or seconds ``>= 0`` (0: stop at once); NaN and negatives are refused."""
    if max_time is not None and not (isinstance(max_time, (int, float)) and max_time >= 0):
        raise ValueError(f"--max-time: expected seconds >= 0 (0 stops at once and writes a partial result), "
                         f"got {max_time!r}")


class _Interrupts:
    """Remembers a Ctrl-C even where a sub-fit (pre-fit, Delta k hops) catches it and goes on."""

    def __init__(self) -> None:
        self.seen = False
        self._old: Any = None

    def __enter__(self) -> "_Interrupts":
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.default_int_handler

            def handler(signum: int, frame: Any) -> None:
                self.seen = True
                raise KeyboardInterrupt

            signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


class _BudgetBar:
    """The main fit's progress bar: seconds of its time budget (total = the time limit), so the
    bar ends where the fit must and its estimate is an upper bound; without a time limit, a
    counter (no total, no estimate). Shows simulations and the best cost (from the fitter's
    callback); updated by a daemon thread twice a second."""

    def __init__(self, enabled: bool, label: str, limit: float | None, spent: float, problem: FitProblem):
        self.bar = None
        self.best = math.nan
        self._stop = threading.Event()
        if not enabled:
            return
        from tqdm import tqdm

        self.limit = limit
        self.spent = spent
        self.problem = problem
        self.t0 = time.perf_counter()
        total = None if limit is None or not math.isfinite(limit) else max(float(limit), 1e-9)
        self.bar = tqdm(total=total, initial=min(spent, total) if total else 0, desc=f"{label} fit",
                        unit="s", dynamic_ncols=True, leave=True, mininterval=0.5,
                        bar_format=("{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s of the time limit "
                                    "[{elapsed}<{remaining} at most{postfix}]") if total else
                        "{desc}: {n:.0f} s [{elapsed}{postfix}]")
        self._thread = threading.Thread(target=self._tick, daemon=True)
        self._thread.start()

    def callback(self, evals: int, cost: float) -> None:
        self.best = cost

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            self._draw()

    def _draw(self, refresh: bool = True) -> None:
        if self.bar is None:
            return
        n = self.spent + time.perf_counter() - self.t0
        if self.bar.total:
            n = min(n, self.bar.total)
        self.bar.n = n
        post = f"{int(getattr(self.problem, 'evaluations', 0))} sims"
        if math.isfinite(self.best):
            post += f", cost {self.best:.4g}"
        self.bar.set_postfix_str(post, refresh=False)
        if refresh:
            self.bar.refresh()

    def close(self) -> None:
        self._stop.set()
        if self.bar is not None:
            self._thread.join(timeout=2.0)
            self._draw(refresh=False)
            self.bar.close()


def _resume_note(ckpt: Checkpoint, fitter: Fitter, x0: np.ndarray, resume: bool, limit: float | None,
                 label: str, note: Callable[[str], None]) -> None:
    """Say which checkpoint a fit resumes and how far it had got (or that ``--fresh`` ignores it)."""
    if not ckpt.path.is_file():
        return
    try:
        plan = fitter.plan()
        fp = fitter.fingerprint(np.clip(np.asarray(x0, dtype=float), fitter.problem.lower, fitter.problem.upper))
    except Exception:  # the fitter's internals changed: the fitter itself still checks the fingerprint
        plan, fp = [], None
    try:
        state = ckpt.load()
    except CheckpointError as exc:
        if resume:
            raise CheckpointError(f"{exc}; delete it or run with --fresh") from None
        note(f"{label}: --fresh: ignoring the unreadable checkpoint {_shown(ckpt.path)}")
        return
    if state is None:
        return
    n_stages = len(fitter.settings.penalties)
    where = f"run {min(state.run + 1, len(plan) or state.run + 1)} of {len(plan)}" if plan else f"run {state.run + 1}"
    if plan and state.run < len(plan):
        where += f" (penalty stage {plan[state.run][0] + 1} of {n_stages})"
    elif plan:
        where = f"all {len(plan)} runs done (projection left)"
    far = f"{where}, {state.evaluations} simulations and {state.seconds:.1f} s done"
    if not resume:
        note(f"{label}: --fresh: ignoring the checkpoint {_shown(ckpt.path)} ({far}); starting over")
        return
    if fp is not None and state.fingerprint != fp:
        return  # the fitter refuses it with its own message (another case, space or settings)
    text = f"{label}: resuming from the checkpoint {_shown(ckpt.path)}: {far}; --fresh starts over"
    if limit is not None and state.seconds >= limit:
        text += (f". Its time limit ({limit:g} s) is already spent, so it stops at once: give a larger "
                 "--max-time (the total, seconds) or --fresh")
    note(text)
