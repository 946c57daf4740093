"""The survey of a recording: ``python -m sledmj.survey``.

::

    python -m sledmj.survey RECORDING [--data DIR] [--window 2] [--select A:B]
        [--boundaries all|changes] [--controls N] [--start gait|matching|own|grow] [--grow-from DIR]
        [--scheduler ADDRESS] [--workers N] [--max-time S] [--max-evaluations N] [--lm-iterations N]
        [--seed N] [--profile [--profile-controls N]] --out DIR [--json] [--report DIR]

Every window of ``--window`` consecutive recorded strides (``--select A:B``: first strides
``A <= i < B``) is fitted as one Dask task (a ``LocalCluster`` of ``--workers`` processes, default
one per core, or the cluster at ``--scheduler``); each result goes to ``<out>/<key>.json`` as it
arrives, and a rerun skips the windows already there. ``--boundaries changes`` keeps only the
windows whose tested boundary is a gait change, and ``--controls N`` adds a seeded sample of
``N`` same-gait windows to them (matched: drawn from the gaits the changes involve).

``--json`` prints ``windows`` (each: ``first_stride``, ``strides``, ``gaits``, ``fitted_gaits``
(event-driven re-simulation), ``R2_T``, ``R2_F``, ``R2_D``, ``R2_w``, ``residual_norm``,
``delta_k_swing`` and ``delta_k_swing_ci`` per limb (null where not identifiable),
``identifiable``, ``seconds``, ``result``), ``summary`` (per boundary type: count, medians per
limb with intervals; the three hypotheses of ``docs/survey.md`` with statistic and p-value, and
the answer), ``scheduler`` (the address used) and ``seconds``. Exit status 1 if a window's fit
raised (recorded in ``<out>/<key>.error.json``).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.survey", "Fit every window of consecutive recorded strides, on Dask.")
    p.add_argument("recording", help="a recording CSV (or a published file name, looked up with --data)")
    common.add_recording_arguments(p)
    p.add_argument("--window", type=common.positive_int, default=2, help="strides per window (>= 2; default 2)")
    p.add_argument("--select", metavar="A:B", default=None,
                   help="only windows whose first stride i has A <= i < B (or a list: I,J,K)")
    p.add_argument("--boundaries", choices=("all", "changes"), default="all",
                   help="all windows (default) or only those whose tested boundary is a gait change")
    p.add_argument("--controls", type=common.non_negative_int, default=None, metavar="N",
                   help="with --boundaries changes: add a seeded sample of N same-gait windows of the gaits involved")
    p.add_argument("--start", choices=("gait", "matching", "own", "grow"), default="gait",
                   help="where fits start: the boundary's first gait fit for every window (default: changes and "
                        "controls alike), for a two-stride window the matching committed transition fit, (own) "
                        "the gait start with stride 0's touchdowns in its own recorded gait's order "
                        "(docs/survey.md 5.9), or "
                        "(grow, long windows) the shorter-window fit at the same first stride in --grow-from, grown "
                        "a stride at a time")
    p.add_argument("--grow-from", metavar="DIR", default=None,
                   help="with --start grow: a folder of shorter-window results of the recording")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None, help="an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=common.positive_int, default=None,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--max-time", type=common.positive_float, default=120.0, help="seconds per window (default 120)")
    p.add_argument("--lm-iterations", type=common.positive_int, default=30,
                   help="Levenberg-Marquardt iterations per penalty stage (default 30)")
    p.add_argument("--max-evaluations", type=common.positive_int, default=4000,
                   help="simulations per fit of a window (default 4000; a grown window has one fit per added stride)")
    p.add_argument("--seed", type=common.non_negative_int, default=0, help="base seed of the windows' fits")
    p.add_argument("--results-dir", default=None, help="the committed fits the windows start from (default fitting/results)")
    p.add_argument("--out", required=True, help="folder of the per-window result files")
    p.add_argument("--report", metavar="DIR", default=None, help="write the summary (Markdown) and figures there")
    p.add_argument("--profile", action="store_true",
                   help="also profile the swapped pair's Delta k_swing contrast of every usable gait-change window")
    p.add_argument("--profile-controls", type=common.non_negative_int, default=0, metavar="N",
                   help="with --profile: also profile both pairs of a seeded sample of N usable same-gait windows")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    common.add_json(p, "the windows, the summary and the scheduler")
    p.set_defaults(runner=run)
    return p


def _keep(args: argparse.Namespace, recording):
    """The window filter of --boundaries/--controls (None: every window)."""
    if args.boundaries == "all":
        if args.controls is not None:
            raise common.UsageError("--controls goes with --boundaries changes")
        return None
    from sledmj.survey.windows import windows

    sel = None
    if args.select and "," not in args.select:
        from sledmj.survey.windows import parse_select

        sel = parse_select(args.select)
    ws = windows(recording, args.window, select=sel).windows
    changes = {w.key for w in ws if w.is_change}
    keys = set(changes)
    if args.controls:
        import numpy as np

        gaits = {g for w in ws if w.is_change for g in w.boundary_transition.split("->")}
        pool = sorted(w.key for w in ws if not w.is_change and w.boundary_transition.split("->")[0] in gaits)
        rng = np.random.default_rng(args.seed)
        keys |= set(rng.choice(pool, size=min(args.controls, len(pool)), replace=False).tolist()) if pool else set()
    return lambda w: w.key in keys


def _refuse_out(out: str, results_dir: str | None) -> None:
    """``--out`` must be a folder (or not exist) and not the committed results the windows start from."""
    from pathlib import Path

    from sledmj import config

    o = Path(out).expanduser()
    if o.exists() and not o.is_dir():
        raise common.UsageError(f"--out {out} is a file: the survey writes one result file per window into a folder")
    res = Path(results_dir) if results_dir else config.folder("results", check=False)
    if res.is_dir() and o.resolve() == res.resolve():
        raise common.UsageError(f"--out {out} is the folder of committed fits the windows start from; choose another")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sledmj.survey.survey import survey
    from sledmj.survey.task import SurveySettings
    from sledmj.survey.windows import parse_select

    if args.window < 2:
        raise common.UsageError("--window must be at least 2 (a window tests the boundary between two strides)")
    firsts = None
    if args.select and "," in args.select:
        try:
            firsts = {int(t) for t in args.select.split(",") if t.strip()}
        except ValueError:
            raise common.UsageError(
                f"--select: expected A:B or a list I,J,K of first strides, got {args.select!r}") from None
        if any(i < 0 for i in firsts):
            raise common.UsageError(f"--select: first strides must be >= 0, got {args.select!r}")
    select = parse_select(args.select) if args.select and firsts is None else None
    recording = common.load_recording_arg(args.recording, args)
    common.refuse_overwrite(args.out, [("recording", recording.path)])
    _refuse_out(args.out, args.results_dir)
    if (args.start == "grow") != (args.grow_from is not None):
        raise common.UsageError("--start grow and --grow-from DIR go together")
    if args.grow_from is not None and not Path(args.grow_from).is_dir():
        raise common.UsageError(f"--grow-from {args.grow_from}: no such folder")
    if args.profile_controls and not args.profile:
        raise common.UsageError("--profile-controls goes with --profile")
    keep = _keep(args, recording)
    if firsts is not None:
        keep = (lambda w, k=keep: w.first_stride in firsts and (k is None or k(w)))
    out = survey(recording, args.out, length=args.window, select=select, keep=keep, scheduler=args.scheduler,
                 workers=args.workers,
                 settings=SurveySettings(max_time=args.max_time, max_evaluations=args.max_evaluations,
                                         lm_iterations=args.lm_iterations),
                 results_dir=args.results_dir, policy=args.start, seed=args.seed, progress=not args.no_progress,
                 profiles=args.profile, profile_controls=args.profile_controls, grow_from=args.grow_from)
    doc = out.to_json()
    if args.report:
        from sledmj.survey.report import write_report

        doc["report"] = [str(p) for p in write_report(doc, args.report)]
    if args.json:
        common.print_json(doc)
    else:
        s = doc["summary"]
        print(f"{recording.name}: {len(doc['windows'])} windows ({doc['ran']} fitted now, {doc['already_done']} "
              f"already done) on {doc['scheduler']} in {doc['seconds']:.1f} s; usable {s['usable']}; "
              f"the test: {s['answer']}")
    if out.run.failed:
        raise common.Failed(f"{len(out.run.failed)} window(s) failed: " + ", ".join(sorted(out.run.failed)))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
