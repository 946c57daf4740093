"""Gait statistics of a recording: usage, transitions, stance/swing, stride frequency.

Definitions (all over the labelled strides of :func:`sledmj.data.strides.segment`):

* gait occupancy: labelled strides per gait (``TranL, TranR, RotL, RotR, other``);
* transitions: counts over consecutive labelled strides ``(i, i + 1)``, self-transitions
  included; percentages are per row (of the strides that have a successor, the share whose
  successor has each gait);
* stance and swing: for every labelled stride and every leg, the stance that starts at the
  leg's first touchdown in the stride and the swing that follows it (to the leg's next
  touchdown), in samples / nominal rate; pooled over the four legs: mean, sample SD, CV;
* stride frequency: ``1 / interval`` between consecutive touchdowns of the same hind limb (each
  labelled stride's first LH and RH touchdown to that limb's next one); the summary value is
  the mean of these frequencies (pooled LH and RH), the series is plotted at each interval's
  midpoint, and transition times are the start times of strides whose gait differs from their
  predecessor's.

Command line::

    python -m sledmj.stats RECORDING.csv [RECORDING.csv ...] [--all] [--data DIR] [--json] [--plot DIR]

With no recording (or ``--all``) both published recordings in the data folder are used.
``--json`` prints one object per recording (a list for several) with the keys ``strides``,
``gaits``, ``transitions``, ``stance_s``, ``swing_s``, ``stride_frequency_hz`` and a few more.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.data.recording import Recording
from sledmj.data.strides import LABELS, Segmentation, segment

HIND = (0, 3)  # LH, RH in the LH, LF, RF, RH order


@dataclass(frozen=True)
class Spread:
    """Mean, sample SD and coefficient of variation of a pooled set of durations, s."""

    mean: float
    sd: float
    cv: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float] | np.ndarray) -> Spread:
        v = np.asarray(values, dtype=float)
        if v.size == 0:
            return cls(mean=float("nan"), sd=float("nan"), cv=float("nan"), n=0)
        mean = float(v.mean())
        sd = float(v.std(ddof=1)) if v.size > 1 else 0.0
        return cls(mean=mean, sd=sd, cv=sd / mean if mean else float("nan"), n=int(v.size))

    def to_json(self) -> dict[str, float]:
        return {"mean": self.mean, "sd": self.sd, "cv": self.cv}


@dataclass(frozen=True, eq=False)
class FrequencySeries:
    """Stride frequency over time.

    Attributes:
        time_s: ``(k,)`` midpoint of each hind-limb touchdown interval, s (recording time).
        frequency_hz: ``(k,)`` ``1 / interval``, Hz.
        limb: ``(k,)`` ``"LH"`` or ``"RH"``.
        stride: ``(k,)`` index of the labelled stride the interval starts in.
        transitions: ``(time_s, from_gait, to_gait)`` at each change of gait.
    """

    time_s: np.ndarray
    frequency_hz: np.ndarray
    limb: np.ndarray
    stride: np.ndarray
    transitions: tuple[tuple[float, str, str], ...]


@dataclass(frozen=True, eq=False)
class RecordingStats:
    """Statistics of one recording (see the module docstring for definitions)."""

    recording: str
    file: str
    strides: int
    gaits: dict[str, int]
    transitions: dict[str, dict[str, int]]
    stance_s: Spread
    swing_s: Spread
    stride_frequency_hz: float
    stride_frequency_sd_hz: float
    frequency: FrequencySeries
    issues: tuple[str, ...] = field(default=())

    @property
    def transition_percent(self) -> dict[str, dict[str, float]]:
        """Row percentages of :attr:`transitions` (0 for a gait never followed by another)."""
        out = {}
        for a, row in self.transitions.items():
            total = sum(row.values())
            out[a] = {b: (100.0 * n / total if total else 0.0) for b, n in row.items()}
        return out

    @property
    def gait_percent(self) -> dict[str, float]:
        return {g: 100.0 * n / self.strides for g, n in self.gaits.items()}

    def to_json(self) -> dict[str, Any]:
        return {
            "recording": self.recording,
            "file": self.file,
            "strides": self.strides,
            "gaits": dict(self.gaits),
            "transitions": {a: dict(r) for a, r in self.transitions.items()},
            "transition_percent": self.transition_percent,
            "stance_s": self.stance_s.to_json(),
            "swing_s": self.swing_s.to_json(),
            "stride_frequency_hz": self.stride_frequency_hz,
            "stride_frequency_sd_hz": self.stride_frequency_sd_hz,
            "issues": list(self.issues),
        }


def _touchdowns(stance: np.ndarray) -> list[np.ndarray]:
    return [np.flatnonzero(np.diff(stance[:, leg].astype(np.int8)) == 1) + 1 for leg in range(4)]


def compute_stats(recording: Recording, segmentation: Segmentation | None = None) -> RecordingStats:
    """Statistics of ``recording`` (segmented here with the model event convention if not given)."""
    seg = segmentation if segmentation is not None else segment(recording)
    if seg.event_convention != "model":
        seg = segment(recording)  # durations must be sample counts, not the authors' shifted indices
    rate, t = recording.rate_hz, recording.time_s
    tds = _touchdowns(recording.stance)
    stance, swing = [], []
    f_time, f_hz, f_limb, f_stride = [], [], [], []
    for s in seg.strides:
        for leg in range(4):
            td = s.start + s.touchdown[leg]
            lo = s.start + s.liftoff[leg]
            k = np.searchsorted(tds[leg], lo)
            stance.append((lo - td) / rate)
            if k < tds[leg].size:
                nxt = int(tds[leg][k])
                swing.append((nxt - lo) / rate)
                if leg in HIND:
                    f_time.append(0.5 * (t[td] + t[nxt]))
                    f_hz.append(rate / (nxt - td))
                    f_limb.append("LH" if leg == 0 else "RH")
                    f_stride.append(s.index)
    gaits = seg.gaits
    transitions = {a: {b: 0 for b in LABELS} for a in LABELS}
    changes = []
    for prev, nxt in zip(seg.strides[:-1], seg.strides[1:]):
        transitions[prev.gait][nxt.gait] += 1
        if prev.gait != nxt.gait:
            changes.append((nxt.start_s, prev.gait, nxt.gait))
    freq = np.asarray(f_hz)
    series = FrequencySeries(
        time_s=np.asarray(f_time), frequency_hz=freq, limb=np.asarray(f_limb), stride=np.asarray(f_stride, dtype=int),
        transitions=tuple(changes),
    )
    return RecordingStats(
        recording=recording.name, file=recording.path.name, strides=len(gaits), gaits=seg.counts(),
        transitions=transitions, stance_s=Spread.of(stance), swing_s=Spread.of(swing),
        stride_frequency_hz=float(freq.mean()) if freq.size else float("nan"),
        stride_frequency_sd_hz=float(freq.std(ddof=1)) if freq.size > 1 else float("nan"),
        frequency=series, issues=tuple(seg.issues()),
    )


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


# ---------------------------------------------------------------- command line


def build_parser() -> argparse.ArgumentParser:
    from sledmj.data.registry import add_metadata_arguments

    parser = argparse.ArgumentParser(prog="python -m sledmj.stats", description="Gait statistics of sled-dog recordings.")
    parser.add_argument("recordings", nargs="*", help="CSV files (a bare published file name is looked up in the data folder)")
    parser.add_argument("--all", action="store_true", help="both published recordings (the default with no file)")
    parser.add_argument("--data", help="data folder (else $SLEDMJ_DATA, else the user cache)")
    parser.add_argument("--json", action="store_true", help="print JSON (an object, or a list for several recordings)")
    parser.add_argument("--plot", metavar="DIR", help="write the figures (PNG and PDF) into DIR")
    add_metadata_arguments(parser)
    return parser


def recording_paths(recordings: Sequence[str], *, all_published: bool, data: str | None) -> list[Path]:
    """The files a CLI should read: the given ones, plus both published ones with ``--all`` or none given."""
    from sledmj.data.locate import data_dir, published_paths

    paths = [Path(r) for r in recordings]
    paths = [p if p.exists() or p.parent != Path(".") else data_dir(data) / p.name for p in paths]
    if all_published or not paths:
        paths += [p for p in published_paths(data) if p not in paths]
    return paths


def load_for_cli(path: Path, args: argparse.Namespace) -> Recording:
    """Load ``path`` with the metadata options of :func:`sledmj.data.registry.add_metadata_arguments`."""
    from sledmj.data.recording import load_recording
    from sledmj.data.registry import parse_limbs_option, resolve_metadata

    meta = resolve_metadata(
        path, rate_hz=args.rate_hz, mass_kg=args.mass_kg, l0_m=args.l0_m, limb_mapping=parse_limbs_option(args.limbs)
    )
    return load_recording(path, metadata=meta)


def cannot_write(path: str | Path, exc: OSError) -> str:
    """The CLI's one-line message for an output file or folder that cannot be written."""
    reason = exc.strerror or str(exc)
    if exc.filename is not None and str(exc.filename) != str(path):
        reason = f"{reason}: {exc.filename}"  # the folder or file the system refused, if not ``path`` itself
    return f"error: {path}: cannot write ({reason})"


def main(argv: Sequence[str] | None = None) -> int:
    from sledmj.errors import SledmjError

    args = build_parser().parse_args(argv)
    try:
        results = []
        for path in recording_paths(args.recordings, all_published=args.all, data=args.data):
            rec = load_for_cli(path, args)
            seg = segment(rec)
            stats = compute_stats(rec, seg)
            if args.plot:
                from sledmj.figures import write_recording_figures

                try:
                    written = write_recording_figures(rec, seg, stats, out_dir=args.plot)
                except OSError as exc:
                    print(cannot_write(args.plot, exc), file=sys.stderr)
                    return 2
                print(f"{rec.name}: wrote {len(written)} figure files to {args.plot}", file=sys.stderr)
            results.append(stats)
    except SledmjError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        payload = [s.to_json() for s in results]
        print(json.dumps(payload[0] if len(payload) == 1 else payload, indent=2))
    else:
        print("\n\n".join(summary_text(s) for s in results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
