"""Speed of the survey: CPU seconds per window, windows per minute per core, and the projected
wall time of the full two-stride survey (398 windows of both recordings) on ``--workers`` cores.

Run: ``python benchmarks/bench_survey.py [--windows 12] [--window 2] [--workers N] [--json]``
(needs the published recordings: ``--data DIR`` or ``$SLEDMJ_DATA``).

Fits ``--windows`` windows spread evenly over both recordings (every ``k``-th first stride, so
gait changes and controls of both dogs are in the sample in about their proportions) with the
survey's default settings into a temporary folder (never ``fitting/survey``), on a fresh
``LocalCluster`` of ``--workers`` processes (default: one per core). Each window's task measures
its own CPU time (``time.process_time`` in the worker: ``cpu_seconds`` of the result), which a
shared machine's load does not inflate the way it inflates wall time. Printed:

- ``cpu_s_per_window`` (mean, median, max) and ``windows_per_minute_per_core = 60 / mean``;
- ``projected_wall_s``: ``398 x mean / workers`` plus the cluster's start-up as measured here
  (what the full survey takes on ``workers`` otherwise idle cores);
- the wall time of this run and the load average before and after (``os.getloadavg``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

FULL = 398  #: two-stride windows of both recordings (188 + 210)
FILES = ("Individual_1_GX010290_120_Hz.csv", "Individual_2_GX010293_125_Hz.csv")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=12, help="windows in the sample (spread over both recordings)")
    ap.add_argument("--window", type=int, default=2)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--data", default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    from sledmj.data import load_recording
    from sledmj.data.locate import data_dir
    from sledmj.survey.survey import survey
    from sledmj.survey.windows import windows

    recs = [load_recording(data_dir(args.data) / f) for f in FILES]
    counts = [len(windows(r, args.window).windows) for r in recs]
    total = sum(counts)
    step = max(total // max(args.windows, 1), 1)
    picks = list(range(step // 2, total, step))[: args.windows]
    workers = args.workers or os.cpu_count() or 1
    load0 = os.getloadavg()
    cpu, secs, r2 = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=40)
        client = Client(cluster)
        startup = time.perf_counter() - t0
        # compile (or load the numba cache of) the kernels in every worker before timing
        client.run(lambda: __import__("sledmj.engines.analytic", fromlist=["AnalyticEngine"]))
        t1 = time.perf_counter()
        try:
            base = 0
            for rec, n in zip(recs, counts):
                mine = [p - base for p in picks if base <= p < base + n]
                base += n
                if not mine:
                    continue
                keep = set(mine)
                ws = {w.key for w in windows(rec, args.window).windows if w.first_stride in keep}
                out = survey(rec, os.path.join(tmp, rec.path.stem), length=args.window, keep=lambda w: w.key in ws,
                             progress=False, task=None, workers=workers, scheduler=client.scheduler.address)
                for k in out.run.results.values():
                    cpu.append(k.get("cpu_seconds"))
                    secs.append(k["seconds"])
                    r2.append(k["R2_w"])
        finally:
            client.close()
            cluster.close()
        wall = time.perf_counter() - t1
    cpu = [c for c in cpu if c is not None]
    mean = statistics.fmean(cpu) if cpu else float("nan")
    doc = {"windows": len(secs), "window_strides": args.window, "workers": workers, "wall_s": wall,
           "cluster_startup_s": startup,
           "cpu_s_per_window": {"mean": mean, "median": statistics.median(cpu) if cpu else None,
                                "max": max(cpu) if cpu else None},
           "wall_s_per_window_median": statistics.median(secs) if secs else None,
           "windows_per_minute_per_core": 60.0 / mean if cpu else None,
           "projected_wall_s": FULL * mean / workers + startup if cpu else None, "projected_for": FULL,
           "R2_w_min": min((v for v in r2 if v is not None), default=None),
           "load_before": load0, "load_after": os.getloadavg()}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"{doc['windows']} windows of {args.window} strides on {workers} workers: CPU {mean:.2f} s a window "
              f"(median {doc['cpu_s_per_window']['median']:.2f}, max {doc['cpu_s_per_window']['max']:.2f}) = "
              f"{doc['windows_per_minute_per_core']:.1f} windows/min/core; projected {FULL} windows on {workers} "
              f"workers {doc['projected_wall_s']:.0f} s; this run {wall:.1f} s wall; "
              f"load {load0[0]:.1f} -> {doc['load_after'][0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
