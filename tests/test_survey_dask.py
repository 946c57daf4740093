"""The survey on dask.distributed: results written once each, reruns skip, a killed worker loses nothing."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pytest

from tests.conftest import IND1_CSV, ROOT

distributed = pytest.importorskip("distributed")

RESULTS = ROOT / "fitting" / "results"

#: A tiny fit: one penalty stage of a few Levenberg-Marquardt iterations, no projection (~1-3 s).
TINY = dict(penalties=(1e2,), lm_iterations=3, max_evaluations=200, max_time=30.0, project=False)


def _jobs(data_dir, n):
    from sledmj.data import load_recording
    from sledmj.survey.start import catalog, start_for
    from sledmj.survey.windows import windows

    rec = load_recording(data_dir / IND1_CSV)
    cat = catalog(IND1_CSV, RESULTS)
    jobs = []
    for w in windows(rec, 2, select=(40, 40 + n)).windows:
        sol, how, path = start_for(w.gaits, cat, w.boundary)
        jobs.append((w.key, w.to_json(), {"solution": sol.to_json_dict(), "how": how, "path": path}))
    return jobs


def test_killed_worker_loses_no_result(tmp_path, data_dir):
    from distributed import Client, LocalCluster

    from sledmj.survey.run import finished, run_survey
    from sledmj.survey.task import SurveySettings

    jobs = _jobs(data_dir, 4)
    settings = SurveySettings(**TINY).as_dict()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50)
    client = Client(cluster)
    killed: list[int] = []

    def killer():
        # as soon as a worker is busy with a window, kill its process (SIGKILL: no clean-up at all)
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if busy:
                pids = client.run(os.getpid, workers=busy[:1])
                pid = next(iter(pids.values()))
                time.sleep(0.3)  # mid-task
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.05)

    t = threading.Thread(target=killer, daemon=True)
    try:
        t.start()
        run = run_survey(jobs, settings, tmp_path, client=client, progress=False)
        t.join(timeout=5)
    finally:
        client.close()
        cluster.close()
    assert killed, "no worker was killed"
    keys = [k for k, _, _ in jobs]
    assert not run.failed
    assert sorted(run.ran) == sorted(keys)
    assert run.writes == {k: 1 for k in keys}  # every window finished, and was written, once
    files = sorted(p.name for p in tmp_path.glob("*.json"))
    assert files == sorted(f"{k}.json" for k in keys)
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    for k in keys:
        assert finished(tmp_path, k)
        doc = json.loads((tmp_path / f"{k}.json").read_text())
        assert doc["key"] == k and set(doc["delta_k_swing"]) == {"LH", "LF", "RF", "RH"}


def test_rerun_skips_finished_windows_and_redoes_a_broken_file(tmp_path, data_dir):
    from sledmj.survey.run import run_survey
    from sledmj.survey.task import SurveySettings

    jobs = _jobs(data_dir, 2)
    settings = SurveySettings(**TINY).as_dict()
    log = tmp_path.parent / f"{tmp_path.name}-calls.txt"

    def task(w, s, st, seed, log=str(log)):  # the real task, each call logged to a file
        with open(log, "a") as f:
            f.write(f"{w['first_stride']}\n")
        from sledmj.survey.task import fit_window

        return fit_window(w, s, st, seed)

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        first = run_survey(jobs, settings, tmp_path, client=client, progress=False, task=task)
        assert sorted(first.ran) == sorted(k for k, _, _ in jobs) and calls(log) == 2
        again = run_survey(jobs, settings, tmp_path, client=client, progress=False, task=task)
        assert again.ran == [] and sorted(again.skipped) == sorted(first.ran) and calls(log) == 2
        assert again.results.keys() == first.results.keys()
        # a truncated file (not a complete result) is fitted again
        k = jobs[0][0]
        (tmp_path / f"{k}.json").write_text('{"key": ')
        third = run_survey(jobs, settings, tmp_path, client=client, progress=False, task=task)
        assert third.ran == [k] and calls(log) == 3


def calls(log) -> int:
    return len(log.read_text().split()) if log.is_file() else 0


def test_a_failing_window_is_recorded_and_the_survey_goes_on(tmp_path, data_dir):
    from distributed import Client, LocalCluster

    from sledmj.survey.run import run_survey

    jobs = _jobs(data_dir, 2)

    def task(w, s, st, seed):
        if w["first_stride"] == 40:
            raise RuntimeError("boom")
        return {"key": f"individual_1-w2-s{w['first_stride']:03d}", "ok": True}

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run = run_survey(jobs, {}, tmp_path, client=client, progress=False, task=task)
    bad, good = jobs[0][0], jobs[1][0]
    assert run.failed == {bad: "RuntimeError: boom"} and run.ran == [good]
    assert json.loads((tmp_path / f"{bad}.error.json").read_text())["error"] == "RuntimeError: boom"
