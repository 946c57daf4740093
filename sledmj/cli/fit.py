"""``python -m sledmj.fit``: fit cases to the sled dogs' templates, print scores, write a report.

::

    python -m sledmj.fit [CASE ...] [--all] [--engine analytic|mujoco] [--max-time S]
                         [--report DIR] [--no-fit] [--sensitivity] [--json] [--seed N]
                         [--fresh] [--quiet] [--cases-dir DIR] [--results-dir DIR] [--start FILE]

With no case it fits ``ind1-rotl`` and prints its score row, then a line saying which of its
targets (the paper's floors, ``[targets]`` of the case file) it met. ``--start FILE`` (one case)
starts the fit from a solution file (a committed result, say) instead of the cold start: its
parameters, state and schedule, with the case's vary flags, bounds and weights (a value outside
the bounds is clipped, with a note); a file of another kind or number of strides is refused. ``--all`` fits every case
of the cases folder. ``--no-fit --sensitivity`` recomputes the Delta k_swing scans of the
transition results. ``--report DIR`` writes the Markdown report of every result in the results
folder after the fits (``--no-fit``: from the results already there).

Folders (:mod:`sledmj.config`): ``--cases-dir`` / ``$SLEDMJ_CASES``, else the checkout's (or the
installed) ``fitting/cases``. Fits write into ``--results-dir`` / ``$SLEDMJ_RESULTS``, else the
git-ignored ``fitting/runs`` (:func:`sledmj.config.runs_dir`), so a default run leaves a checkout
clean; ``--results-dir fitting/results`` regenerates the committed results. ``--no-fit`` reads
the committed ``fitting/results`` by default.

What a fit writes (:mod:`sledmj.fit.output`): a finished fit writes ``<case>.json``; a fit
stopped early (Ctrl-C, ``--max-time``, the case's time limit) writes ``<case>.partial.json``,
says so on stderr, and replaces ``<case>.json`` only when it is better (residual within the
case's tolerance first, then the higher R2_w). A rerun resumes the checkpoint of a stopped fit
and says so; ``--fresh`` starts over. Two fits of the same result at once: the second is
refused (``<case>.lock``). ``--max-time 0`` stops the optimiser at once (after the cold start and
pre-fit that build its start) and writes a partial result; NaN or a negative time is an error.

``--json`` prints ``{"case", "engine", "R2_T", "R2_F", "R2_D", "R2_w", "residual_norm",
"evaluations", "seconds", "result_path", "stop", "written", "targets", "targets_met"}``
(``{"cases": [...]}`` for several; transitions add ``"delta_k_swing"``): ``stop`` is
``completed``, ``max_evaluations``, ``max_time`` or ``interrupted``; ``written`` the files
written; ``result_path`` the file holding this fit's result.

Exit status: 0 when every fitted case meets its targets, 1 when one misses some, 2 on an error,
130 on Ctrl-C (after writing the stopped fit's partial result).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Sequence

from sledmj import config
from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.fit", "Fit the quadruped-load model to gait templates.")
    p.add_argument("cases", nargs="*", metavar="CASE", help="case names (<cases folder>/<CASE>.toml) or paths; default ind1-rotl")
    p.add_argument("--all", action="store_true", help="fit every case of the cases folder")
    p.add_argument("--engine", choices=("analytic", "mujoco"), default=None,
                   help="engine (default: the case's; mujoco fits run in the forward mode)")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="the optimiser's wall-time limit per case, seconds, overriding the case's (0: stop at once "
                        "and write a partial result)")
    p.add_argument("--report", metavar="DIR", default=None, help="write the Markdown report and figures to DIR")
    p.add_argument("--no-fit", action="store_true",
                   help="with --report / --sensitivity: use the existing results, fit nothing")
    common.add_json(p, "the score rows")
    p.add_argument("--sensitivity", action="store_true",
                   help="with --no-fit: recompute the Delta k_swing sensitivity scans of the transition results")
    p.add_argument("--seed", type=int, default=None, help="override the cases' seeds")
    p.add_argument("--fresh", action="store_true", help="ignore (and overwrite) the checkpoints of stopped fits")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--cases-dir", default=None, help="folder of case files (else $SLEDMJ_CASES, else fitting/cases)")
    p.add_argument("--results-dir", "--results", dest="results", default=None,
                   help="results folder (else $SLEDMJ_RESULTS, else fitting/runs for fits and the committed "
                        "fitting/results for --no-fit; --results-dir fitting/results regenerates the committed results)")
    p.add_argument("--start", metavar="FILE", default=None,
                   help="start the fit (one case) from this solution file's parameters, state and schedule instead "
                        "of the cold start (the case's vary flags, bounds and weights apply)")
    p.set_defaults(runner=run)
    return p


def format_row(row: dict[str, Any]) -> str:
    s = (f"{row['case']:<16} {row['engine']:<8} R2_T {row['R2_T']:.4f}  R2_F {row['R2_F']:.4f}  "
         f"R2_D {row['R2_D']:.4f}  R2_w {row['R2_w']:.4f}  |R| {row['residual_norm']:.1e}  "
         f"{row['evaluations']} sims  {row['seconds']:.1f} s")
    if "delta_k_swing" in row:
        s += "  dk " + " ".join(f"{k} {v:+.1f}" for k, v in row["delta_k_swing"].items())
    return s + f"  -> {row['result_path']}"


def run(args: argparse.Namespace) -> int:
    from sledmj.fit.cases import DEFAULT_CASE, list_cases, load_case

    if args.no_fit and not (args.report or args.sensitivity):
        raise common.UsageError("--no-fit needs --report DIR or --sensitivity")
    if args.sensitivity and not args.no_fit:
        raise common.UsageError("--sensitivity recomputes the scans of existing results: use it with --no-fit "
                                "(a fit computes them anyway)")
    if args.start is not None and (args.no_fit or args.all or len(args.cases) > 1):
        raise common.UsageError("--start FILE starts one fit: give one CASE (not --all or --no-fit)")
    from sledmj.fit.pipeline import check_max_time

    try:
        check_max_time(args.max_time)
    except ValueError as exc:
        raise common.UsageError(str(exc)) from None
    cases_dir = config.cases_dir(args.cases_dir)
    results = config.results_dir(args.results) if args.no_fit else config.runs_dir(args.results)
    rows: list[dict[str, Any]] = []
    missed: list[str] = []
    if not args.no_fit:
        names = list_cases(cases_dir) if args.all else (args.cases or [DEFAULT_CASE])
        cases = [load_case(n, cases_dir) for n in names]  # validate every file before fitting any
        if args.engine:
            cases = [c.with_engine(args.engine) for c in cases]
        from sledmj.fit.pipeline import fit_case, targets_line

        for case in cases:
            res = fit_case(case, results_dir=results, max_time=args.max_time, progress=not args.quiet,
                           resume=not args.fresh, seed=args.seed, start=args.start)
            rows.append(res.row)
            met = res.solution.meta.get("targets_met", {})
            if not all(met.values()):
                missed.append(f"{case.name}: {', '.join(k for k, v in met.items() if not v)}")
            if res.message:
                print(f"note: {res.message}", file=sys.stderr, flush=True)
            if not args.json:
                print(format_row(res.row), flush=True)
                print(targets_line(res), flush=True)
            if res.stop == "interrupted":
                if args.json:
                    common.print_json(common.one_or_many(rows, "cases"))
                raise KeyboardInterrupt  # the partial result is written; exit 130, no further case
    if args.sensitivity:
        from sledmj.fit.pipeline import rescan_sensitivity

        names = list_cases(cases_dir) if args.all else (args.cases or [])
        for case in (load_case(n, cases_dir) for n in names):
            if case.kind == "transition":
                scans = rescan_sensitivity(case, results_dir=results)
                if not args.json:
                    cons = scans.get("consistent", {})
                    print(f"{case.name}: sensitivity ranking, events held: {', '.join(scans.get('ranking', []))}; "
                          f"events re-solved: {', '.join(cons.get('ranking', []))}", flush=True)
    if args.report:
        from sledmj.fit.report import write_report

        path = write_report(args.report, results_dir=results, cases_dir=cases_dir)
        if not args.json:
            print(f"report: {path}")
    if args.json and rows:
        common.print_json(common.one_or_many(rows, "cases"))
    if missed:
        raise common.Failed("target missed: " + "; ".join(missed))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
