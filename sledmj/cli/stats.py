"""Gait statistics of recordings: ``python -m sledmj.stats``.

::

    python -m sledmj.stats RECORDING.csv [RECORDING.csv ...] [--all] [--data DIR] [--json] [--plot DIR]
        [--rate-hz HZ --mass-kg KG --l0-m M --limbs ...]

With no recording (or ``--all``) both published recordings in the data folder are used. The
statistics are :func:`sledmj.data.stats.compute_stats` (definitions there). ``--json`` prints one
object per recording (the keys ``strides``, ``gaits``, ``transitions``, ``stance_s``,
``swing_s``, ``stride_frequency_hz`` and a few more); several recordings give
``{"recordings": [...]}``. ``--plot DIR`` writes the four figures of each recording
(:func:`sledmj.reports.recording.write_recording_figures`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sledmj.cli import common
from sledmj.data.stats import RecordingStats, compute_stats
from sledmj.data.strides import LABELS, segment


def build_parser() -> argparse.ArgumentParser:
    p = common.parser("python -m sledmj.stats", "Gait statistics of sled-dog recordings.")
    p.add_argument("recordings", nargs="*", help="CSV files (a bare published file name is looked up in the data folder)")
    p.add_argument("--all", action="store_true", help="both published recordings (the default with no file)")
    common.add_json(p, "the statistics")
    p.add_argument("--plot", metavar="DIR", help="write the figures (PNG and PDF) into DIR")
    common.add_recording_arguments(p)
    p.set_defaults(runner=run)
    return p


def summary_text(stats: RecordingStats) -> str:
    """A readable multi-line summary."""
    lines = [f"{stats.recording} ({stats.file}): {stats.strides} labelled strides"]
    lines.append("  gaits:  " + ", ".join(f"{g} {n} ({stats.gait_percent[g]:.1f} %)" for g, n in stats.gaits.items()))
    used = [g for g in LABELS if stats.gaits[g] or any(stats.transitions[a][g] for a in LABELS)]
    pct = stats.transition_percent
    lines.append("  transitions (from \\ to: count, row %):")
    lines.append("    " + " " * 6 + "".join(f"{g:>14}" for g in used))
    for a in used:
        cells = "".join(f"{stats.transitions[a][b]:>5d} {pct[a][b]:5.1f}%  " for b in used)
        lines.append(f"    {a:<6}{cells}")
    n_change = sum(stats.transitions[a][b] for a in LABELS for b in LABELS if a != b)
    lines.append(f"  gait changes: {n_change} of {stats.strides - 1} consecutive pairs")
    for label, sp in (("stance", stats.stance_s), ("swing", stats.swing_s)):
        lines.append(f"  {label:<6} {sp.mean:.4f} s  SD {sp.sd:.4f} s  CV {sp.cv:.3f}  (n = {sp.n})")
    lines.append(
        f"  stride frequency {stats.stride_frequency_hz:.3f} Hz  SD {stats.stride_frequency_sd_hz:.3f} Hz "
        f"(n = {stats.frequency.frequency_hz.size} hind-limb intervals)"
    )
    if stats.issues:
        lines.append(f"  {len(stats.issues)} issue(s):")
        lines.extend(f"    {line}" for line in stats.issues)
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    results = []
    for path in common.recording_paths(args.recordings, all_published=args.all, data=args.data):
        rec = common.load_recording_arg(path, args)
        seg = segment(rec)
        stats = compute_stats(rec, seg)
        if args.plot:
            from sledmj.reports.recording import write_recording_figures

            try:
                written = write_recording_figures(rec, seg, stats, out_dir=args.plot)
            except OSError as exc:
                raise common.cannot_write(args.plot, exc) from None
            print(f"{rec.name}: wrote {len(written)} figure files to {args.plot}", file=sys.stderr)
        results.append(stats)
    if args.json:
        common.print_json(common.one_or_many([s.to_json() for s in results], "recordings"))
    else:
        print("\n\n".join(summary_text(s) for s in results))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return common.run(build_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
