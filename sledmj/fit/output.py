"""Where a fit's result goes, and when it may replace the one already there.

Rules (what ``python -m sledmj.fit`` does for each case, :func:`sledmj.fit.pipeline.fit_case`):

* **Finished fits write the result.** A fit that ran its plan to the end (``stop`` is
  ``"completed"``, or ``"max_evaluations"``: its evaluation budget spent) writes
  ``<case>.json`` (``<case>-mujoco.json`` for MuJoCo) and removes a ``<case>.partial.json`` of an
  earlier stopped run.
* **Stopped fits write a partial result.** A fit stopped early (Ctrl-C, ``--max-time``, the case's
  ``[optimizer] max_time``) writes its best point to ``<case>.partial.json`` beside the result,
  keeps its checkpoint (a rerun resumes it) and says so. It replaces ``<case>.json`` only when it
  is *better* than that result (:func:`better`), and never creates ``<case>.json`` from nothing.
* **Better**, plainly: a result is ranked by (its residual norm is within the case's tolerance,
  its R2_w). The tolerance is the case's ``[targets] residual_norm`` (1e-6 when the case gives
  none). So a result on the periodic orbit (or event-consistent, for a transition) beats one
  that is not; between two that both are (or both are not), the higher R2_w wins; ties keep the
  old one. A result file that is unreadable or belongs to another case, engine or mode is never
  replaced by a stopped fit.
* **Atomic writes** (:mod:`sledmj.atomic`): every file is the old one or the complete new one.
* **One fit per result at a time** (:class:`ResultLock`): ``<case>.lock`` beside the result holds
  the pid, host and start time of the fit that writes it, under an advisory ``flock`` that the
  kernel releases when that process ends; a second fit of the same result is refused with
  :class:`ResultLockedError` naming the holder. A lock file left by a process that is gone is
  taken over, with a note saying so.
"""

from __future__ import annotations

import json
import math
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any, Callable

from sledmj.errors import SledmjError

#: Stops after which the fit's plan is done (the result is final); the others are early stops.
FINISHED = ("completed", "max_evaluations")
#: Residual tolerance of a case that names none in ``[targets]``.
DEFAULT_TOLERANCE = 1e-6


class ResultLockedError(SledmjError, RuntimeError):
    """Another running fit holds the lock of this result; the message names it."""


def partial_path(path: Path) -> Path:
    """``<case>.partial.json`` beside ``<case>.json``."""
    return path.with_name(path.stem + ".partial.json")


def lock_path(path: Path) -> Path:
    return path.with_name(path.stem + ".lock")


def tolerance(targets: dict[str, float]) -> float:
    return float(targets.get("residual_norm", DEFAULT_TOLERANCE))


def rank(scores: dict[str, Any], tol: float) -> tuple[bool, float]:
    """(residual within ``tol``, R2_w): the order :func:`better` compares by (NaN/None rank lowest)."""
    def num(v: Any) -> float:
        try:
            v = float(v)
        except (TypeError, ValueError):
            return math.nan
        return v

    r, w = num(scores.get("residual_norm")), num(scores.get("R2_w"))
    return (bool(r <= tol), w if math.isfinite(w) else -math.inf)


def better(new: dict[str, Any], old: dict[str, Any], tol: float) -> bool:
    """Whether scores ``new`` beat ``old``: residual within ``tol`` first, then the higher R2_w."""
    return rank(new, tol) > rank(old, tol)


def existing_scores(path: Path, *, case: str, engine: str, mode: str) -> tuple[dict[str, Any] | None, str]:
    """The scores of the result at ``path`` and a word on it: ``(scores, "")``, or ``(None, why)``
    when there is none, it is unreadable, or it belongs to another case, engine or mode."""
    if not path.is_file():
        return None, "none there"
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        meta = d.get("meta", d) if isinstance(d, dict) else {}
        scores = meta["scores"]
        if not isinstance(scores, dict):
            raise TypeError("scores is not a table")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return None, f"unreadable ({type(exc).__name__}: {exc})"
    who = (meta.get("case"), meta.get("engine"), meta.get("mode"))
    if who != (case, engine, mode):
        return None, f"of another fit (case {who[0]!r}, engine {who[1]!r}, mode {who[2]!r})"
    return scores, ""


def describe(scores: dict[str, Any]) -> str:
    def f(k: str, fmt: str) -> str:
        v = scores.get(k)
        return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "n/a"

    return f"R2_w {f('R2_w', '.4f')}, |R| {f('residual_norm', '.1e')}"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


class ResultLock:
    """Exclusive lock of one result file for the duration of a fit (a context manager).

    ``note(text)`` receives the take-over message of a stale lock (default: stderr).
    """

    def __init__(self, result: str | Path, *, note: Callable[[str], None] | None = None):
        self.result = Path(result)
        self.path = lock_path(self.result)
        self.note = note or (lambda text: print(f"note: {text}", file=sys.stderr, flush=True))
        self._fd: int | None = None

    @staticmethod
    def holder(path: Path) -> dict[str, Any]:
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            return d if isinstance(d, dict) else {}
        except (OSError, ValueError):
            return {}

    def acquire(self) -> "ResultLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                if not self._try_lock(fd):
                    info = self.holder(self.path)
                    pid = info.get("pid", "?")
                    since = info.get("started", "?")
                    host = info.get("host")
                    where = f" on {host}" if host and host != socket.gethostname() else ""
                    raise ResultLockedError(
                        f"{self.result}: another fit is writing this result (pid {pid}{where}, since {since}; "
                        f"lock {self.path}): wait for it to end or stop it, or fit into another folder "
                        "with --results-dir DIR")
                st_path = os.stat(self.path) if self.path.exists() else None
                if st_path is None or st_path.st_ino != os.fstat(fd).st_ino:
                    os.close(fd)  # the file was removed and replaced while we waited: lock the new one
                    fd = -1
                    continue
                old = self.holder(self.path)
                pid = old.get("pid")
                if isinstance(pid, int) and pid != os.getpid():
                    state = "no longer running" if not _pid_alive(pid) else "its lock released"
                    self.note(f"{self.result}: taking over the lock {self.path} left by pid {pid} ({state})")
                payload = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                      "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                                      "command": " ".join(sys.argv)[:500]}) + "\n"
                os.ftruncate(fd, 0)
                os.pwrite(fd, payload.encode(), 0)
                self._fd, fd = fd, -1
                return self
            finally:
                if fd >= 0:
                    os.close(fd)
        raise ResultLockedError(f"{self.path}: could not take the lock (it keeps being replaced)")

    def _try_lock(self, fd: int) -> bool:
        try:
            import fcntl
        except ImportError:  # no flock (Windows): a lock file of a live pid is held
            info = self.holder(self.path)
            pid = info.get("pid")
            return not (isinstance(pid, int) and pid != os.getpid() and _pid_alive(pid))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # while still locked: a waiter re-checks the inode
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "ResultLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()
