"""Per-gait and per-transition templates of a recording, stored as JSON for the fitter.

A gait template averages the labelled strides of one gallop: the 8-entry timing vector (mean,
SD, min, max), the stride duration (mean, SD; in s and in model time units sqrt(l0 / g)) and the
tugline tension profile in model units (N / (m g)) on a uniform normalised-time grid (default
101 points on [0, 1]). Each stride's profile is linearly interpolated from its samples
``0..n`` at times ``k / n``, where sample ``n`` is the next stride's first sample, so the grid
covers the whole stride, both ends included.

A transition template ``A->B`` (``A != B`` by default) keeps every pair of consecutive labelled
strides with gaits A then B: the 16-entry timing vector (the second stride's 8 entries offset by
+1), both force profiles and both durations, plus their mean.

SD is the sample SD (``ddof = 1``); it is 0 for a single stride.

Strides labelled ``other`` (ties, non-gallop touchdown orders) are in no template; a stride whose
phase-lag signs disagree with its touchdown order stays in the template of its touchdown-order
gait. The segmentation's notes on both are kept in ``issues`` (and printed on stderr by the CLI).

The command line is :mod:`sledmj.cli.templates` (``python -m sledmj.templates``); the committed
default templates are regenerated with::

    python -m sledmj.templates Individual_1_GX010290_120_Hz.csv --data ../shared/data/sled-dogs \\
        --out fitting/templates/individual_1.json
    python -m sledmj.templates Individual_2_GX010293_125_Hz.csv --data ../shared/data/sled-dogs \\
        --out fitting/templates/individual_2.json
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sledmj.data.recording import Recording
from sledmj.errors import SolutionFileError
from sledmj.data.strides import GAITS, OTHER, EventConvention, Segmentation, Stride, segment

DEFAULT_GRID_POINTS = 101
FORMAT = "sledmj-templates/1"


def _sd(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return x.std(axis=axis, ddof=1) if x.shape[axis] > 1 else np.zeros(np.delete(x.shape, axis))


def force_profile(tension: np.ndarray, stride: Stride, grid: np.ndarray) -> np.ndarray:
    """Tension of one stride on the normalised grid (samples ``0..n`` at ``k / n``)."""
    n = stride.n_samples
    stop = min(stride.start + n, tension.shape[0] - 1)
    values = tension[stride.start : stop + 1]
    return np.interp(grid, np.arange(values.shape[0]) / n, values)


@dataclass(frozen=True, eq=False)
class GaitTemplate:
    """Template of one gait. Timing entries are fractions of the stride; force is in m g.

    Attributes:
        gait: ``TranL, TranR, RotL, RotR``.
        n: number of strides averaged; strides: their indices in the labelled list.
        timing_mean, timing_sd, timing_min, timing_max: ``(8,)``.
        duration_mean_s, duration_sd_s: stride duration, s.
        duration_mean, duration_sd: stride duration, model time units sqrt(l0 / g).
        grid: ``(G,)`` normalised time in [0, 1].
        force_mean, force_sd, force_min, force_max: ``(G,)`` tugline tension, m g.
    """

    gait: str
    n: int
    strides: tuple[int, ...]
    timing_mean: np.ndarray
    timing_sd: np.ndarray
    timing_min: np.ndarray
    timing_max: np.ndarray
    duration_mean_s: float
    duration_sd_s: float
    duration_mean: float
    duration_sd: float
    grid: np.ndarray
    force_mean: np.ndarray
    force_sd: np.ndarray
    force_min: np.ndarray
    force_max: np.ndarray

    def __post_init__(self) -> None:
        if self.n < 1 or len(self.strides) != self.n:
            raise ValueError(f"gait template {self.gait}: n = {self.n} but {len(self.strides)} stride indices")
        for name in ("timing_mean", "timing_sd", "timing_min", "timing_max"):
            if np.shape(getattr(self, name)) != (8,):
                raise ValueError(f"gait template {self.gait}: {name} must have 8 entries")
        for name in ("force_mean", "force_sd", "force_min", "force_max"):
            if np.shape(getattr(self, name)) != np.shape(self.grid):
                raise ValueError(f"gait template {self.gait}: {name} must match the grid")


@dataclass(frozen=True, eq=False)
class TransitionOccurrence:
    """One pair of consecutive strides A, B.

    Attributes:
        first_stride: index of stride A in the labelled list; start_s: its start time, s.
        timing: ``(16,)`` A's timing vector, then B's offset by +1.
        force: ``(2, G)`` tension profiles of A and B, m g.
        duration_s: ``(2,)`` s; duration: ``(2,)`` model time units.
    """

    first_stride: int
    start_s: float
    timing: np.ndarray
    force: np.ndarray
    duration_s: np.ndarray
    duration: np.ndarray


@dataclass(frozen=True, eq=False)
class TransitionTemplate:
    """All occurrences of the transition ``source -> target`` and their mean."""

    source: str
    target: str
    grid: np.ndarray
    occurrences: tuple[TransitionOccurrence, ...]

    def __post_init__(self) -> None:
        if not self.occurrences:
            raise ValueError(f"transition {self.name}: no occurrences")

    @property
    def name(self) -> str:
        return f"{self.source}->{self.target}"

    @property
    def n(self) -> int:
        return len(self.occurrences)

    def _stack(self, attr: str) -> np.ndarray:
        return np.stack([getattr(o, attr) for o in self.occurrences])

    @property
    def timing_mean(self) -> np.ndarray:
        """``(16,)``."""
        return self._stack("timing").mean(axis=0)

    @property
    def timing_sd(self) -> np.ndarray:
        return _sd(self._stack("timing"))

    @property
    def force_mean(self) -> np.ndarray:
        """``(2, G)``, m g."""
        return self._stack("force").mean(axis=0)

    @property
    def duration_mean(self) -> np.ndarray:
        """``(2,)``, model time units."""
        return self._stack("duration").mean(axis=0)

    @property
    def duration_mean_s(self) -> np.ndarray:
        return self._stack("duration_s").mean(axis=0)


@dataclass(frozen=True, eq=False)
class TemplateSet:
    """Every template of one recording, with what made them.

    Attributes:
        recording, file: recording name and CSV file name.
        version: ``sledmj.__version__`` that computed them.
        git_commit: the git commit of the sledmj checkout that computed them (None outside one).
        rate_hz, time_unit_s, force_unit_n: the recording's rate and model units.
        options: grid points, event convention, limb mapping, force zero (N and percentile), ...
        gaits: gait name -> template (gaits with at least one stride).
        transitions: ``"A->B"`` -> template.
        issues: the segmentation's notes (ties, non-gallop orders, sign disagreements).
    """

    recording: str
    file: str
    version: str
    rate_hz: float
    time_unit_s: float
    force_unit_n: float
    options: dict[str, Any]
    gaits: dict[str, GaitTemplate]
    transitions: dict[str, TransitionTemplate] = field(default_factory=dict)
    git_commit: str | None = None
    issues: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (the issue's key contract plus the extra detail)."""
        gaits = {
            g: {
                "n": t.n, "strides": list(t.strides),
                "timing_mean": t.timing_mean, "timing_sd": t.timing_sd, "timing_min": t.timing_min, "timing_max": t.timing_max,
                "duration_mean_s": t.duration_mean_s, "duration_sd_s": t.duration_sd_s,
                "duration_mean": t.duration_mean, "duration_sd": t.duration_sd,
                "grid": t.grid, "force_mean": t.force_mean, "force_sd": t.force_sd,
                "force_min": t.force_min, "force_max": t.force_max,
            }
            for g, t in self.gaits.items()
        }
        transitions = {
            name: {
                "n": t.n, "source": t.source, "target": t.target, "grid": t.grid,
                "timing_mean": t.timing_mean, "timing_sd": t.timing_sd, "force_mean": t.force_mean,
                "duration_mean": t.duration_mean, "duration_mean_s": t.duration_mean_s,
                "occurrences": [
                    {"first_stride": o.first_stride, "start_s": o.start_s, "timing": o.timing, "force": o.force,
                     "duration_s": o.duration_s, "duration": o.duration}
                    for o in t.occurrences
                ],
            }
            for name, t in self.transitions.items()
        }
        return _plain({
            "format": FORMAT, "recording": self.recording, "file": self.file, "version": self.version,
            "git_commit": self.git_commit, "rate_hz": self.rate_hz, "time_unit_s": self.time_unit_s,
            "force_unit_n": self.force_unit_n, "options": self.options, "gaits": gaits, "transitions": transitions,
            "issues": list(self.issues),
        })


def _plain(obj: Any) -> Any:
    """Strict JSON types, floats to 10 significant digits (:func:`sledmj.atomic.json_safe`)."""
    from sledmj.atomic import json_safe

    return json_safe(obj, digits=10)


def _git_commit() -> str | None:
    """The commit of the git checkout sledmj runs from (short hash), or None outside one."""
    from sledmj._version import git_commit

    return git_commit() or None


def build_templates(
    recording: Recording,
    segmentation: Segmentation | None = None,
    *,
    grid_points: int = DEFAULT_GRID_POINTS,
    event_convention: EventConvention = "model",
    include_self: bool = False,
) -> TemplateSet:
    """Gait and transition templates of ``recording``.

    Args:
        segmentation: its segmentation (computed with ``event_convention`` if not given).
        grid_points: points of the uniform normalised-time grid on [0, 1] (>= 2).
        event_convention: ``"model"`` (docs/model.md) or ``"authors"`` (touchdowns one sample later).
        include_self: also build ``A->A`` transition templates.
    """
    from sledmj import __version__

    if grid_points < 2:
        raise ValueError(f"grid_points must be at least 2, got {grid_points}")
    seg = segmentation if segmentation is not None else segment(recording, event_convention=event_convention)
    meta = recording.metadata
    grid = np.linspace(0.0, 1.0, grid_points)
    tension = recording.tension
    unit = meta.time_unit_s
    profiles = {s.index: force_profile(tension, s, grid) for s in seg.strides}
    gaits: dict[str, GaitTemplate] = {}
    for g in GAITS:
        members = [s for s in seg.strides if s.gait == g]
        if not members:
            continue
        timing = np.array([s.timing for s in members])
        dur = np.array([s.duration_s for s in members])
        force = np.array([profiles[s.index] for s in members])
        gaits[g] = GaitTemplate(
            gait=g, n=len(members), strides=tuple(s.index for s in members),
            timing_mean=timing.mean(0), timing_sd=_sd(timing), timing_min=timing.min(0), timing_max=timing.max(0),
            duration_mean_s=float(dur.mean()), duration_sd_s=float(_sd(dur)), duration_mean=float(dur.mean() / unit),
            duration_sd=float(_sd(dur) / unit), grid=grid, force_mean=force.mean(0), force_sd=_sd(force),
            force_min=force.min(0), force_max=force.max(0),
        )
    pairs: dict[str, list[TransitionOccurrence]] = {}
    for a, b in zip(seg.strides[:-1], seg.strides[1:]):
        if a.gait not in GAITS or b.gait not in GAITS or (a.gait == b.gait and not include_self):
            continue
        d = np.array([a.duration_s, b.duration_s])
        occ = TransitionOccurrence(
            first_stride=a.index, start_s=a.start_s, timing=np.concatenate([a.timing, np.asarray(b.timing) + 1.0]),
            force=np.stack([profiles[a.index], profiles[b.index]]), duration_s=d, duration=d / unit,
        )
        pairs.setdefault(f"{a.gait}->{b.gait}", []).append(occ)
    order = [f"{x}->{y}" for x in GAITS for y in GAITS]
    transitions = {
        name: TransitionTemplate(source=name.split("->")[0], target=name.split("->")[1], grid=grid, occurrences=tuple(pairs[name]))
        for name in order if name in pairs
    }
    options = {
        "grid_points": grid_points, "event_convention": seg.event_convention, "include_self": include_self,
        "limb_mapping": dict(meta.limb_mapping), "force_zero_percentile": meta.force_zero_percentile,
        "force_zero_n": recording.force_zero_n, "mass_kg": meta.mass_kg, "l0_m": meta.l0_m, "g": meta.g,
    }
    return TemplateSet(
        recording=recording.name, file=recording.path.name, version=__version__, rate_hz=meta.rate_hz,
        time_unit_s=unit, force_unit_n=meta.force_unit_n, options=options, gaits=gaits, transitions=transitions,
        git_commit=_git_commit(), issues=tuple(seg.issues()),
    )


def save_templates(templates: TemplateSet, path: str | Path) -> Path:
    """Write ``templates`` as JSON to ``path`` (parent folders created).

    Raises:
        OSError: the folder cannot be created or the file cannot be written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(templates.to_json(), indent=1)
    text = _NUMBER_LIST.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
    path.write_text(text + "\n")
    return path


_NUMBER_LIST = re.compile(r"\[\s*([-+0-9.eE,\s]+?)\s*\]")  # keep number lists on one line


def load_templates(path: str | Path) -> TemplateSet:
    """Read a templates JSON file written by :func:`save_templates` into typed objects.

    Raises:
        SolutionFileError: the file is missing, not JSON, or lacks a required key (named).
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise SolutionFileError(f"{path}: no such templates file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SolutionFileError(f"{path}: not a JSON templates file ({exc})") from None
    try:
        return _from_json(doc)
    except (KeyError, TypeError, ValueError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise SolutionFileError(f"{path}: malformed templates file ({what})") from None


def _arr(x: Any) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _from_json(doc: dict[str, Any]) -> TemplateSet:
    if doc.get("format") != FORMAT:
        raise ValueError(f"format is {doc.get('format')!r}, expected {FORMAT!r}")
    gaits = {}
    for g, d in doc["gaits"].items():
        if g not in GAITS:
            raise ValueError(f"unknown gait {g!r}")
        gaits[g] = GaitTemplate(
            gait=g, n=int(d["n"]), strides=tuple(int(i) for i in d["strides"]),
            **{k: _arr(d[k]) for k in ("timing_mean", "timing_sd", "timing_min", "timing_max", "grid",
                                       "force_mean", "force_sd", "force_min", "force_max")},
            **{k: float(d[k]) for k in ("duration_mean_s", "duration_sd_s", "duration_mean", "duration_sd")},
        )
    transitions = {}
    for name, d in doc["transitions"].items():
        occ = tuple(
            TransitionOccurrence(
                first_stride=int(o["first_stride"]), start_s=float(o["start_s"]), timing=_arr(o["timing"]),
                force=_arr(o["force"]), duration_s=_arr(o["duration_s"]), duration=_arr(o["duration"]),
            )
            for o in d["occurrences"]
        )
        for o in occ:
            if o.timing.shape != (16,) or o.force.shape != (2, len(d["grid"])):
                raise ValueError(f"transition {name}: occurrence {o.first_stride} has the wrong shape")
        transitions[name] = TransitionTemplate(source=d["source"], target=d["target"], grid=_arr(d["grid"]), occurrences=occ)
    return TemplateSet(
        recording=doc["recording"], file=doc["file"], version=doc["version"], rate_hz=float(doc["rate_hz"]),
        time_unit_s=float(doc["time_unit_s"]), force_unit_n=float(doc["force_unit_n"]), options=dict(doc["options"]),
        gaits=gaits, transitions=transitions, git_commit=doc.get("git_commit"),
        issues=tuple(str(line) for line in doc.get("issues", ())),
    )


MAX_ISSUE_LINES = 10


def issues_summary(name: str, segmentation: Segmentation, *, max_lines: int = MAX_ISSUE_LINES) -> str:
    """A short note on the strides the templates leave out or keep despite a doubt ("" if none).

    One line of counts (ties and non-gallop orders, left out; phase-lag sign disagreements, kept),
    then the first ``max_lines`` of :meth:`Segmentation.issues`, indented.
    """
    issues = segmentation.issues()
    if not issues:
        return ""
    left_out = sum(1 for s in segmentation.strides if s.gait == OTHER)
    tied = len(segmentation.tied)
    disagree = len(segmentation.disagreements)
    parts = []
    if left_out:
        parts.append(f"{left_out} stride(s) labelled {OTHER} left out of the templates "
                     f"({tied} with a tie, {left_out - tied} with a non-gallop order)")
    if disagree:
        parts.append(f"{disagree} stride(s) whose phase-lag signs disagree with the touchdown order kept in that order's gait")
    lines = [f"{name}: {len(issues)} issue(s): {'; '.join(parts)}"]
    lines.extend(f"  {line}" for line in issues[:max_lines])
    if len(issues) > max_lines:
        lines.append(f"  ... and {len(issues) - max_lines} more (all under \"issues\" in the templates JSON)")
    return "\n".join(lines)
