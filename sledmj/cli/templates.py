"""Per-gait and per-transition templates of a recording: ``python -m sledmj.templates``.

::

    python -m sledmj.templates RECORDING.csv [--out FILE] [--json] [--grid-points N]
        [--event-convention model|authors] [--include-self] [--data DIR] [--rate-hz ...]

The templates are :func:`sledmj.data.templates.build_templates` (definitions there); ``--json``
prints the templates object, ``--out`` writes it. The segmentation's notes on the strides the
templates leave out are printed on stderr. The committed default templates are regenerated with::

    python -m sledmj.templates Individual_1_GX010290_120_Hz.csv --data ../shared/data/sled-dogs \\
        --out fitting/templates/individual_1.json
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sledmj.cli import common
from sledmj.data.strides import segment
from sledmj.data.templates import DEFAULT_GRID_POINTS, TemplateSet, build_templates, issues_summary, save_templates


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.templates", "Gait and transition templates.")
    p.add_argument("recording", help="CSV file (a bare published file name is looked up in the data folder)")
    p.add_argument("--out", help="write the templates JSON to this file")
    common.add_json(p, "the templates")
    p.add_argument("--grid-points", type=common.positive_int, default=DEFAULT_GRID_POINTS, help="normalised-time grid size (default 101)")
    p.add_argument("--event-convention", choices=("model", "authors"), default="model",
                   help="'authors' puts touchdowns one sample later, as in the authors' templates")
    p.add_argument("--include-self", action="store_true", help="also build A->A transition templates")
    common.add_recording_arguments(p)
    p.set_defaults(runner=run)
    return p


def summary_text(templates: TemplateSet) -> str:
    lines = [f"{templates.recording} ({templates.file}), sledmj {templates.version}, "
             f"{templates.options['grid_points']}-point grid, {templates.options['event_convention']} events"]
    for g, t in templates.gaits.items():
        lines.append(
            f"  {g:<6} n = {t.n:<4} T = {t.duration_mean_s:.4f} +- {t.duration_sd_s:.4f} s ({t.duration_mean:.3f} model), "
            f"peak mean tension {t.force_mean.max():.3f} m g"
        )
        lines.append("         timing " + " ".join(f"{x:.3f}" for x in t.timing_mean))
    for name, t in templates.transitions.items():
        lines.append(f"  {name:<13} n = {t.n}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.grid_points < 2:
        raise common.UsageError("--grid-points must be at least 2")
    path = common.recording_paths([args.recording], all_published=False, data=args.data)[0]
    common.refuse_overwrite(args.out, [("the recording", path), ("the recording's sidecar", path.with_suffix(".toml")),
                                       ("the recording's sidecar", path.with_name(path.name + ".toml"))])
    rec = common.load_recording_arg(path, args)
    seg = segment(rec, event_convention=args.event_convention)
    templates = build_templates(rec, seg, grid_points=args.grid_points, event_convention=args.event_convention,
                                include_self=args.include_self)
    if args.out:
        try:
            save_templates(templates, args.out)
        except OSError as exc:
            raise common.cannot_write(args.out, exc) from None
    note = issues_summary(rec.name, seg)
    if note:
        print(note, file=sys.stderr)
    if args.out:
        print(f"wrote {args.out}", file=sys.stderr)
    if args.json:
        common.print_json(templates.to_json())
    elif not args.out:
        print(summary_text(templates))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
