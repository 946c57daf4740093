"""Cross-validation of the MuJoCo engine against the analytic engine: ``python -m sledmj.validate``.

::

    python -m sledmj.validate [--pinned] [--no-convergence] [--convergence-case NAME]
        [--plot FILE.png] [--table FILE.md] [--preset NAME] [--foot-mass M] [--timestep DT]
        [--templates DIR] [--reference DIR | --no-reference] [--results-dir DIR] [--json]

Every case needs its inputs: the templates folder (its gallops; not with ``--pinned``) and the
authors' reference files (the transitions and the anchor starts). A folder that is missing is an
error naming it, never a shorter report; ``--no-reference`` asks, explicitly, for the cases that
need no reference files. ``--plot`` and ``--table`` may not name a file of those folders.

``--json`` prints the report (:meth:`sledmj.validation.Report.to_json`: ``cases``,
``convergence``, ``swing_option_gap``, ``settings``, ``summary``); the progress goes to stderr.
Exit status 1 when a case misses its targets.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from sledmj import config
from sledmj.cli import common


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.validate", "Cross-validation of the MuJoCo engine against the analytic engine.")
    common.add_json(p, "the report")
    p.add_argument("--pinned", action="store_true", help="use the pinned gallops instead of solving for them")
    p.add_argument("--no-convergence", action="store_true", help="skip the convergence study")
    p.add_argument("--convergence-case", default=None, help="gallop of the convergence study (default: the first)")
    p.add_argument("--plot", type=Path, default=None, help="write the convergence plot (PNG) here")
    p.add_argument("--table", type=Path, default=None, help="write the convergence table (Markdown) here")
    p.add_argument("--preset", default=None, metavar="NAME",
                   help="a named MuJoCo preset (sledmj.engines.mujoco.PRESETS, e.g. fast); --foot-mass and "
                        "--timestep override its values")
    p.add_argument("--foot-mass", type=common.positive_float, default=None, help="MuJoCo foot mass (default: the engine's)")
    p.add_argument("--timestep", type=common.positive_float, default=None, help="MuJoCo timestep (default: the engine's)")
    p.add_argument("--templates", type=Path, default=None,
                   help="folder of template JSON files (else $SLEDMJ_TEMPLATES, else fitting/templates)")
    ref = p.add_mutually_exclusive_group()
    ref.add_argument("--reference", type=Path, default=None,
                     help="the authors' reference files (else $SLEDMJ_REFERENCE, else ../shared/reference)")
    ref.add_argument("--no-reference", action="store_true",
                     help="run only the cases that need no reference files (no transitions, no anchor starts)")
    p.add_argument("--results-dir", "--results", type=Path, default=None,
                   help="result files, each re-simulated on MuJoCo and a start for the gallops "
                        "(else $SLEDMJ_RESULTS, else fitting/results)")
    p.set_defaults(runner=run)
    return p


def _write_plot(rows, path: Path, case: str) -> None:
    from sledmj.figures.convergence import plot_convergence
    from sledmj.validation import EVENT_TARGET, FORCE_R2_TARGET

    axes = plot_convergence(rows, event_target=EVENT_TARGET, force_r2_target=FORCE_R2_TARGET,
                            title=f"MuJoCo vs analytic engine (consistent swing): {case.split(' x')[0]}, one stride")
    path.parent.mkdir(parents=True, exist_ok=True)
    axes[0].figure.savefig(path, dpi=120)


def input_folders(args: argparse.Namespace) -> tuple[Path, Path | None, Path]:
    """The templates, reference (None with ``--no-reference``) and results folders, each
    required to be there (module docstring)."""
    templates = config.templates_dir(args.templates)
    if not args.pinned and not any(Path(templates).glob("*.json")):
        why = "no such folder" if not Path(templates).is_dir() else "no template files (*.json) in it"
        raise common.UsageError(f"{templates}: {why} (templates folder, {config.source('templates', args.templates)}); "
                                "give --templates DIR or $SLEDMJ_TEMPLATES, or use --pinned")
    if args.no_reference:
        reference = None
    else:
        reference = config.reference_dir(args.reference)
        if not (Path(reference) / "anchor-solutions").is_dir():
            why = "no such folder" if not Path(reference).is_dir() else "no anchor-solutions/ in it"
            raise common.UsageError(
                f"{reference}: {why} (the authors' reference files, {config.source('reference', args.reference)}); "
                "give --reference DIR or $SLEDMJ_REFERENCE, or --no-reference to run only the cases that need none")
    return templates, reference, config.results_dir(args.results_dir)


def run(args: argparse.Namespace) -> int:
    from sledmj.validation import convergence_markdown, validate

    log = (lambda s: print(s, file=sys.stderr)) if args.json else print
    settings = {k: v for k, v in (("foot_mass", args.foot_mass), ("timestep", args.timestep)) if v is not None}
    if args.preset is not None:
        from sledmj.engines.mujoco import PRESETS

        if args.preset not in PRESETS:
            raise common.UsageError(f"--preset: unknown MuJoCo preset {args.preset!r} (have: {', '.join(PRESETS)})")
        settings = {**PRESETS[args.preset], **settings}
    templates, reference, results = input_folders(args)
    for flag, out in (("--plot", args.plot), ("--table", args.table)):
        common.refuse_overwrite_in(out, [("the templates", templates), ("the reference files", reference),
                                         ("the results", results)], flag=flag)
    report = validate(pinned=args.pinned, templates_dir=templates,
                      reference_dir=reference, results_dir=results, with_reference=reference is not None,
                      with_convergence=not args.no_convergence, convergence_case=args.convergence_case,
                      mujoco_settings=settings, log=log)
    if report.convergence:
        case = report.settings["convergence_case"]
        table = convergence_markdown(report.convergence)
        log(f"\nconvergence ({case}; max event error, % of stride / tugline R2):\n{table}")
        if args.plot:
            _write_plot(report.convergence, args.plot, case)
            log(f"wrote {args.plot}")
        if args.table:
            args.table.parent.mkdir(parents=True, exist_ok=True)
            args.table.write_text(f"<!-- python -m sledmj.validate: convergence, {case} -->\n{table}\n")
            log(f"wrote {args.table}")
    sm = report.summary()
    if args.json:
        common.print_json(report.to_json())
    else:
        print("\nswing-option gap (analytic authors vs consistent):")
        for g in report.swing_option_gap:
            print(f"  {g['name']:34s} events {g['event_gap_max']:8.2e}  duration {g['duration_gap_max']:8.2e}  force R2 {g['force_r2']:.5f}")
        print(f"\n{sm['meeting_targets']} of {sm['cases']} cases meet the targets"
              + ("" if report.ok() else f"; FAILING: {', '.join(sm['failing'])}"))
    if not report.ok():
        raise common.Failed(f"{sm['cases'] - sm['meeting_targets']} of {sm['cases']} cases miss the targets: "
                            f"{', '.join(sm['failing']) or 'no cases'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
