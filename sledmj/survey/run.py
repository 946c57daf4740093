"""Running a survey on ``dask.distributed``: one pure task per window, one result file per window.

:func:`run_survey` submits :func:`sledmj.survey.task.fit_window` once per window that has no
result yet under ``out`` (``<out>/<key>.json``; a rerun skips finished windows), to a
``LocalCluster`` of ``workers`` single-threaded worker processes (default: one per core) or to
the scheduler at ``scheduler`` (any existing Dask cluster). Each task is a function of its
inputs alone (the window's data, its start solution, the settings and a seed derived from the
window's key), so a task lost with a worker is simply rerun by the scheduler on another worker
(``allowed_failures`` times). The client writes each result as it arrives, atomically
(:func:`sledmj.atomic.atomic_write_json`: the old file or the whole new one, never half), so
nothing finished is lost when a worker dies, and a task that fails (an exception in the fit)
is recorded in ``<out>/<key>.error.json`` and does not stop the survey. A tqdm bar on stderr
counts windows done of the total, with the time left.

Results are written by the client: a remote cluster needs no shared file system.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from sledmj.atomic import atomic_write_json

Task = Callable[[dict, dict, dict, int], dict]


def window_seed(key: str, base: int = 0) -> int:
    """A seed from the window's key and the survey's base seed (stable across runs and machines)."""
    h = hashlib.sha256(f"{base}:{key}".encode()).digest()
    return int.from_bytes(h[:4], "little")


def result_file(out: str | Path, key: str) -> Path:
    return Path(out) / f"{key}.json"


def finished(out: str | Path, key: str) -> bool:
    """Whether ``<out>/<key>.json`` holds a complete result (readable JSON with the window's key)."""
    p = result_file(out, key)
    if not p.is_file():
        return False
    try:
        return json.loads(p.read_text()).get("key") == key
    except (OSError, ValueError):
        return False


@dataclass
class SurveyRun:
    """What :func:`run_survey` did: the scheduler's address, windows run and skipped, failures,
    results (key -> result dict, all windows with a result, the skipped ones read back) and the
    number of times each key was written this run."""

    scheduler: str
    ran: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    results: dict[str, dict] = field(default_factory=dict)
    writes: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0


def run_survey(jobs: Sequence[tuple[str, dict, dict]], settings: dict, out: str | Path, *,
               scheduler: str | None = None, workers: int | None = None, seed: int = 0,
               progress: bool = True, task: Task | None = None,
               on_result: Callable[[str, dict], None] | None = None, client: Any = None) -> SurveyRun:
    """Run ``jobs`` (``(key, window_json, start_json)``) and write each result under ``out``.

    Args:
        scheduler: address of an existing Dask scheduler; None starts a ``LocalCluster`` of
            ``workers`` processes (default ``os.cpu_count()``), one thread each.
        seed: the survey's base seed (each window's seed: :func:`window_seed`).
        task: the task function (default :func:`sledmj.survey.task.fit_window`; tests pass others).
        on_result: called in the client with each new result (after it is written).
        client: an existing ``distributed.Client`` to use (then ``scheduler``/``workers`` are ignored).
    """
    from distributed import Client, LocalCluster, as_completed

    if task is None:
        from sledmj.survey.task import fit_window as task
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    todo = [(k, w, s) for k, w, s in jobs if not finished(out, k)]
    done_keys = [k for k, _, _ in jobs if finished(out, k)]
    run = SurveyRun(scheduler="")
    run.skipped = done_keys
    for k in done_keys:
        run.results[k] = json.loads(result_file(out, k).read_text())
    cluster = None
    own_client = client is None
    if client is None:
        if scheduler:
            client = Client(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=40)
            client = Client(cluster)
    run.scheduler = client.scheduler.address
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(done_keys), desc="survey", unit="window", dynamic_ncols=True,
                   smoothing=0.0)
    try:
        if todo:
            futures = {client.submit(task, w, s, settings, window_seed(k, seed), key=f"survey-{k}", pure=False): k
                       for k, w, s in todo}
            for fut in as_completed(list(futures)):
                k = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # a failed fit (or a task killed too often): recorded, not fatal
                    run.failed[k] = f"{type(exc).__name__}: {exc}"
                    atomic_write_json(out / f"{k}.error.json", {"key": k, "error": run.failed[k]})
                else:
                    atomic_write_json(result_file(out, k), res)
                    (out / f"{k}.error.json").unlink(missing_ok=True)
                    run.writes[k] = run.writes.get(k, 0) + 1
                    run.results[k] = res
                    run.ran.append(k)
                    if on_result is not None:
                        on_result(k, res)
                if bar is not None:
                    bar.update(1)
                fut.release()
    finally:
        if bar is not None:
            bar.close()
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()
    run.seconds = time.perf_counter() - t0
    return run
