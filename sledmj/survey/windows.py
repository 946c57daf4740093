"""Windows: runs of consecutive recorded strides, each scored against the strides themselves.

A window of length ``n`` starting at labelled stride ``i`` holds strides ``i .. i + n - 1`` of
one recording's segmentation (:func:`sledmj.data.strides.segment`). Its target is what those
strides recorded, not a mean: each stride's 8-entry timing vector, its tension profile on the
template grid (:func:`sledmj.data.templates.force_profile`, 101 points on [0, 1] by default), its
duration (model units) and its sample count (for ``R2_D``). ``gaits`` are the recorded gaits.

Two-stride windows (``n = 2``) sit at every stride boundary (188 for Individual 1, 210 for
Individual 2): the gait changes and, as the controls, the same-gait boundaries. A window that
holds a stride labelled ``other`` (a tie or a non-gallop order) is left out and listed
(:attr:`WindowSet.skipped`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sledmj.data.gaits import GAITS
from sledmj.data.recording import Recording
from sledmj.data.strides import Segmentation, segment
from sledmj.data.templates import DEFAULT_GRID_POINTS, force_profile
from sledmj.fit.scores import Target


@dataclass(frozen=True, eq=False)
class Window:
    """``n`` consecutive recorded strides of one recording (see the module docstring).

    Attributes:
        recording: the recording's name (``"Individual 1"``); file: its CSV file name.
        first_stride: index of the first stride in the labelled list; strides: all indices.
        gaits: the recorded gait of each stride.
        timing: ``(n, 8)`` anatomical timing vectors (stride fractions, no offsets).
        durations: ``(n,)`` model time units; durations_s: ``(n,)`` s.
        points: ``(n,)`` sample counts of the strides.
        grid: ``(G,)`` normalised times of ``force``; force: ``(n, G)`` tension, m g.
        start_s: recording time of the first stride's first sample, s.
    """

    recording: str
    file: str
    first_stride: int
    strides: tuple[int, ...]
    gaits: tuple[str, ...]
    timing: np.ndarray
    durations: np.ndarray
    durations_s: np.ndarray
    points: tuple[int, ...]
    grid: np.ndarray
    force: np.ndarray
    start_s: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.strides)
        if n < 1 or len(self.gaits) != n or np.shape(self.timing) != (n, 8) or np.shape(self.durations) != (n,) \
                or len(self.points) != n or np.shape(self.force) != (n, np.size(self.grid)):
            raise ValueError(f"window at stride {self.first_stride}: inconsistent shapes for {n} strides")

    @property
    def n_strides(self) -> int:
        return len(self.strides)

    @property
    def key(self) -> str:
        """A file-name-safe identifier: ``individual_1-w2-s017``."""
        slug = re.sub(r"[^a-z0-9]+", "_", self.recording.lower()).strip("_")
        return f"{slug}-w{self.n_strides}-s{self.first_stride:03d}"

    @property
    def transition(self) -> str:
        """``"A->B"`` of a two-stride window (``"A->A"`` for a same-gait boundary); the gait
        sequence joined by ``->`` for a longer one."""
        return "->".join(self.gaits)

    @property
    def boundary(self) -> int:
        """The boundary the window tests, between its strides ``b`` and ``b + 1``: 0 for a
        two-stride window, 1 for a longer one (its first boundary whose both swings are seen from
        a liftoff to a touchdown, :func:`sledmj.survey.uncertainty.boundary_definitions`)."""
        return 0 if self.n_strides <= 2 else 1

    @property
    def boundary_transition(self) -> str:
        """``"A->B"``: the recorded gaits on either side of :attr:`boundary` (``"A->A"``: a control)."""
        b = self.boundary
        return f"{self.gaits[b]}->{self.gaits[b + 1]}"

    @property
    def is_change(self) -> bool:
        """Whether the tested boundary is a gait change."""
        b = self.boundary
        return self.gaits[b] != self.gaits[b + 1]

    def target(self) -> Target:
        """The window's strides as a :class:`~sledmj.fit.scores.Target` (model units)."""
        grid = np.asarray(self.grid, dtype=float)
        return Target(np.asarray(self.timing, dtype=float), np.asarray(self.durations, dtype=float),
                      tuple(grid for _ in self.strides), tuple(np.asarray(f, dtype=float) for f in self.force),
                      tuple(int(p) for p in self.points), name=self.key)

    def head(self, k: int) -> "Window":
        """The window of this one's first ``k`` strides."""
        if not 1 <= k <= self.n_strides:
            raise ValueError(f"window at stride {self.first_stride}: head of {k} strides out of 1..{self.n_strides}")
        return Window(self.recording, self.file, self.first_stride, self.strides[:k], self.gaits[:k],
                      np.asarray(self.timing)[:k], np.asarray(self.durations)[:k], np.asarray(self.durations_s)[:k],
                      self.points[:k], self.grid, np.asarray(self.force)[:k], self.start_s)

    def to_json(self) -> dict[str, Any]:
        return {"recording": self.recording, "file": self.file, "first_stride": self.first_stride,
                "strides": list(self.strides), "gaits": list(self.gaits), "timing": np.asarray(self.timing).tolist(),
                "durations": np.asarray(self.durations).tolist(), "durations_s": np.asarray(self.durations_s).tolist(),
                "points": list(self.points), "grid": np.asarray(self.grid).tolist(),
                "force": np.asarray(self.force).tolist(), "start_s": self.start_s}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Window":
        a = lambda k: np.asarray(d[k], dtype=float)  # noqa: E731
        return cls(d["recording"], d["file"], int(d["first_stride"]), tuple(int(i) for i in d["strides"]),
                   tuple(d["gaits"]), a("timing"), a("durations"), a("durations_s"), tuple(int(p) for p in d["points"]),
                   a("grid"), a("force"), float(d.get("start_s", 0.0)))


@dataclass(frozen=True)
class WindowSet:
    """The windows of one recording and those left out (``(first_stride, reason)``)."""

    windows: tuple[Window, ...]
    skipped: tuple[tuple[int, str], ...] = field(default_factory=tuple)


def windows(recording: Recording, length: int = 2, *, segmentation: Segmentation | None = None,
            grid_points: int = DEFAULT_GRID_POINTS, select: tuple[int | None, int | None] | None = None) -> WindowSet:
    """Every window of ``length`` consecutive labelled strides of ``recording``.

    Args:
        select: ``(a, b)``: only windows whose first stride ``i`` has ``a <= i < b`` (None: open).

    Raises:
        ValueError: ``length < 1`` or ``grid_points < 2``.
    """
    if length < 1:
        raise ValueError(f"window length must be at least 1 stride, got {length}")
    if grid_points < 2:
        raise ValueError(f"grid_points must be at least 2, got {grid_points}")
    seg = segmentation if segmentation is not None else segment(recording)
    grid = np.linspace(0.0, 1.0, grid_points)
    unit = recording.metadata.time_unit_s
    tension = recording.tension
    strides = seg.strides
    lo, hi = (select or (None, None))
    out: list[Window] = []
    skipped: list[tuple[int, str]] = []
    for i in range(0, len(strides) - length + 1):
        if (lo is not None and i < lo) or (hi is not None and i >= hi):
            continue
        run = strides[i:i + length]
        bad = [s.index for s in run if s.gait not in GAITS]
        if bad:
            skipped.append((i, f"stride(s) {', '.join(map(str, bad))} labelled other (not a gallop)"))
            continue
        d_s = np.array([s.duration_s for s in run])
        out.append(Window(
            recording=recording.name, file=recording.path.name, first_stride=i, strides=tuple(s.index for s in run),
            gaits=tuple(s.gait for s in run), timing=np.array([s.timing for s in run], dtype=float),
            durations=d_s / unit, durations_s=d_s, points=tuple(int(s.n_samples) for s in run), grid=grid,
            force=np.stack([force_profile(tension, s, grid) for s in run]), start_s=float(run[0].start_s)))
    return WindowSet(tuple(out), tuple(skipped))


def parse_select(text: str) -> tuple[int | None, int | None]:
    """``"A:B"`` (either end may be empty) -> ``(A, B)``; a single ``"A"`` is ``(A, A + 1)``."""
    t = text.strip()
    try:
        if ":" not in t:
            a = int(t)
            return a, a + 1
        a_s, b_s = t.split(":", 1)
        a = int(a_s) if a_s.strip() else None
        b = int(b_s) if b_s.strip() else None
    except ValueError:
        raise ValueError(f"--select: expected A:B (first-stride indices, either may be empty), got {text!r}") from None
    if (a is not None and a < 0) or (b is not None and b < 0) or (a is not None and b is not None and b <= a):
        raise ValueError(f"--select: expected 0 <= A < B, got {text!r}")
    return a, b
