"""Speed of the survey: windows fitted per minute per core on a Dask LocalCluster.

Run: ``python benchmarks/bench_survey.py [--windows 6] [--window 2] [--workers N] [--first 40]
[--json]`` (needs the published recordings: ``--data DIR`` or ``$SLEDMJ_DATA``).

Fits ``--windows`` consecutive windows of Individual 1 from stride ``--first`` with the survey's
default settings into a temporary folder (never ``fitting/survey``), on a fresh ``LocalCluster``
of ``--workers`` processes (default: one per core), and prints the wall time, the median of the
windows' own fit times, and ``windows_per_minute_per_core`` = windows / wall minutes / workers
(cluster start-up included, so a short run understates a long one; the per-window median is
the steady figure: ``60 / median`` windows per minute per core). The machine is shared: the load
(``os.getloadavg``) is printed beside the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=int, default=6)
    ap.add_argument("--window", type=int, default=2)
    ap.add_argument("--first", type=int, default=40)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--data", default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from sledmj.data import load_recording
    from sledmj.data.locate import data_dir
    from sledmj.survey.survey import survey

    rec = load_recording(data_dir(args.data) / "Individual_1_GX010290_120_Hz.csv")
    workers = args.workers or os.cpu_count() or 1
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = survey(rec, tmp, length=args.window, select=(args.first, args.first + args.windows), workers=workers,
                     progress=False)
        wall = time.perf_counter() - t0
    secs = [w["seconds"] for w in out.windows if w.get("seconds") is not None]
    doc = {"windows": len(out.windows), "window_strides": args.window, "workers": workers, "wall_s": wall,
           "median_window_s": statistics.median(secs) if secs else None,
           "windows_per_minute_per_core": len(out.windows) / (wall / 60.0) / workers,
           "steady_windows_per_minute_per_core": 60.0 / statistics.median(secs) if secs else None,
           "load_before": load0, "load_after": os.getloadavg()}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"{doc['windows']} windows of {args.window} strides on {workers} workers in {wall:.1f} s: "
              f"{doc['windows_per_minute_per_core']:.2f} windows/min/core (median window {doc['median_window_s']:.1f} s, "
              f"steady {doc['steady_windows_per_minute_per_core']:.2f}/min/core); load {load0[0]:.1f} -> {doc['load_after'][0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
