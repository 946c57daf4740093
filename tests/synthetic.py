"""Synthetic recordings of known strides and gaits, written in the published CSV format.

A recording is a run of *cycles*. Cycle k starts with its long aerial phase (``flight``
samples), then the four feet touch down in the given order at offsets ``flight``,
``flight + lag``, ``flight + lag + stance + gap``, ``flight + 2 lag + stance + gap`` (hind pair,
then fore pair; ``gap > 0`` adds a short "gathered" aerial phase between them) and each stays
down ``stance`` samples; the cycle ends on the last fore stance sample, so the next cycle's
flight starts right after. The segmentation of MODEL.md section 3 must then give labelled stride
k from the middle of cycle k's flight (``c_k + flight // 2``) to just before the middle of cycle
k+1's, with the touchdown order of cycle k. One extra cycle closes the recording (the last
detected stride, which is dropped), followed by a last flight and two all-stance samples.

Tugline force: ``baseline + per_foot * (feet on the ground)`` N, so the slack level (5th
percentile) is exactly ``baseline``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

LIMBS = ("LH", "LF", "RF", "RH")
ORDERS = {
    "TranL": ("RH", "LH", "RF", "LF"),
    "TranR": ("LH", "RH", "LF", "RF"),
    "RotL": ("RH", "LH", "LF", "RF"),
    "RotR": ("LH", "RH", "RF", "LF"),
    "other": ("LH", "LF", "RH", "RF"),  # hinds and fores interleaved: not a gallop
}
HEADER_1 = ["epoch", "ax", "ay", "az", "gx", "gy", "gz", "load", "offset", "error", "force", "frame", "LF", "RF", "LH", "RH"]


@dataclass
class Cycle:
    """One cycle: touchdown order, timing parameters (samples)."""

    gait: str
    flight: int = 6
    lag: int = 3
    stance: int = 8
    gap: int = 0
    order: tuple[str, ...] | None = None  # default ORDERS[gait]

    @property
    def length(self) -> int:
        return self.flight + 2 * self.lag + 2 * self.stance + self.gap

    def touchdowns(self) -> dict[str, int]:
        """Offset (from the cycle start) of each limb's touchdown (first stance sample)."""
        order = self.order or ORDERS[self.gait]
        f, lag, st, gap = self.flight, self.lag, self.stance, self.gap
        offsets = [f, f + lag, f + lag + st + gap, f + 2 * lag + st + gap]
        if self.lag == 0:  # a tie inside each pair
            offsets = [f, f, f + st + gap, f + st + gap]
        return dict(zip(order, offsets))

    def matrix(self) -> np.ndarray:
        m = np.zeros((self.length, 4), dtype=np.int8)
        for limb, td in self.touchdowns().items():
            m[td : td + self.stance, LIMBS.index(limb)] = 1
        return m


@dataclass
class Synthetic:
    """A synthetic recording and the strides the segmentation must find in it."""

    cycles: list[Cycle]
    rate_hz: float = 120.0
    baseline_n: float = -16.0
    per_foot_n: float = 40.0
    lead_in: int = 2
    stance: np.ndarray = field(init=False)
    starts: list[int] = field(init=False)  # first sample of each cycle

    def __post_init__(self) -> None:
        closing = Cycle(self.cycles[-1].gait, flight=self.cycles[-1].flight)
        blocks = [np.ones((self.lead_in, 4), dtype=np.int8)]
        self.starts = []
        pos = self.lead_in
        for c in [*self.cycles, closing]:
            self.starts.append(pos)
            blocks.append(c.matrix())
            pos += c.length
        blocks.append(np.zeros((closing.flight, 4), dtype=np.int8))
        blocks.append(np.ones((2, 4), dtype=np.int8))
        self.stance = np.concatenate(blocks)
        self._all = [*self.cycles, closing]

    # ---- what the segmentation must find (labelled strides = self.cycles)
    @property
    def n_samples(self) -> int:
        return int(self.stance.shape[0])

    @property
    def gaits(self) -> list[str]:
        return [c.gait for c in self.cycles]

    def stride_bounds(self) -> list[tuple[int, int]]:
        out = []
        for k in range(len(self.cycles)):
            a = self.starts[k] + self._all[k].flight // 2
            b = self.starts[k + 1] + self._all[k + 1].flight // 2 - 1
            out.append((a, b))
        return out

    def timing(self, k: int) -> list[float]:
        """Expected MODEL.md timing vector of labelled stride k."""
        a, b = self.stride_bounds()[k]
        n = b - a + 1
        c = self.cycles[k]
        tds = c.touchdowns()
        out = []
        for limb in LIMBS:
            td = self.starts[k] + tds[limb] - a
            out += [td / n, (td + c.stance) / n]
        return out

    def touchdowns_abs(self, limb: str) -> list[int]:
        return [s + c.touchdowns()[limb] for s, c in zip(self.starts, self._all)]

    @property
    def force_n(self) -> np.ndarray:
        return self.baseline_n + self.per_foot_n * self.stance.sum(axis=1)

    # ---- writing
    def write(
        self,
        path: Path,
        *,
        mirrored_header: bool = False,
        trailing_comma: bool = True,
        sidecar: dict[str, object] | None = None,
    ) -> Path:
        """Write the CSV (Individual 1's layout; ``mirrored_header``: Individual 2's) and a sidecar."""
        n = self.n_samples
        k = np.arange(n)
        epoch = 1670359906485.0 + np.round(k * 1000.0 / self.rate_hz)
        cols = {
            "epoch": epoch, "ax": 0.1 * np.sin(k / 7), "ay": -1.0 + 0.05 * np.cos(k / 5), "az": 0.02 * k / n,
            "gx": 10 * np.sin(k / 9), "gy": np.zeros(n), "gz": np.ones(n), "load": 1000.0 + k, "offset": np.full(n, 14228.0),
            "error": np.zeros(n), "force": self.force_n, "frame": 2.0 * k,
        }
        stance = {limb: self.stance[:, i] for i, limb in enumerate(LIMBS)}
        header = list(HEADER_1)
        if mirrored_header:  # Individual 2: true LF, RF, LH, RH under the names RF, LF, RH, LH
            header[12:] = ["RF", "LF", "RH", "LH"]
        data = [cols[h] for h in header[:12]] + [stance[t] for t in HEADER_1[12:]]
        lines = [",".join(header) + ("," if trailing_comma else "")]
        for row in zip(*data):
            cells = [f"{row[0]:.2f}"] + [repr(float(v)) for v in row[1:12]] + [str(int(v)) for v in row[12:]]
            lines.append(",".join(cells) + ("," if trailing_comma else ""))
        path.write_text("\n".join(lines) + "\n")
        if sidecar is not None:
            body = []
            for key, value in sidecar.items():
                if isinstance(value, dict):
                    continue
                body.append(f"{key} = {value!r}" if not isinstance(value, str) else f'{key} = "{value}"')
            for key, value in sidecar.items():
                if isinstance(value, dict):
                    body.append(f"[{key}]")
                    body += [f'{k} = "{v}"' for k, v in value.items()]
            path.with_suffix(".toml").write_text("\n".join(body) + "\n")
        return path


SIDECAR = {"name": "Synthetic dog", "rate_hz": 120.0, "mass_kg": 30.0, "l0_m": 0.5}
SEQUENCE = ["RotL", "RotL", "RotL", "TranR", "TranR", "RotL", "TranL", "RotR", "TranR"]


def standard(**kwargs) -> Synthetic:
    """The reference sequence: every gallop, with cycles of different lengths and a gathered flight."""
    cycles = []
    for i, g in enumerate(SEQUENCE):
        cycles.append(Cycle(g, stance=8 + (i % 3), gap=2 if i == 4 else 0))
    return Synthetic(cycles, **kwargs)


def write_standard(folder: Path, name: str = "synthetic.csv", **write_kwargs) -> tuple[Synthetic, Path]:
    syn = standard()
    write_kwargs.setdefault("sidecar", SIDECAR)
    return syn, syn.write(folder / name, **write_kwargs)
