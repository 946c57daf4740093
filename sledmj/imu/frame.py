"""The canonical harness frame and label clock: every recording in one frame and on one clock.

Two harness recordings differ in ways a stance model cannot learn from one dog: the IMU's
lateral axis may point the other way (a mirrored mounting, or a mirrored left/right reading of
the labels), and the video labels may sit at a different, constant offset against the IMU.
:class:`Alignment` holds both for one recording; :func:`canonical_imu` and
:func:`to_canonical_clock` put a recording into the canonical frame and clock before training
and prediction, :func:`from_canonical_clock` puts predictions back on the recording's own label
clock for scoring and writing.

**Canonical frame.** The lateral axis is the first IMU axis (``ax``, ``gx``), the other two follow
in cyclic order (a proper permutation, so a right-handed sensor stays right-handed), and the
lateral sign is Individual 1's. Mirroring across the lateral axis negates the lateral
acceleration and the angular rates about the two other axes (``ax, gy, gz`` when the lateral axis
is ``x``): angular velocity is a pseudovector. :func:`mirror_features` does that to features and
:data:`MIRROR_LIMBS` swaps left and right limbs (``LH, LF, RF, RH`` -> ``RH, RF, LF, LH``), the
mirror augmentation of :mod:`sledmj.imu.train`.

**How each quantity is found** (:func:`measure_alignment`):

* *lateral axis*, from the IMU alone: the gyroscope axis with the most power in the stride band
  (1.5-4 Hz) is the pitch axis, which is the lateral axis (a gallop pitches far more than it
  rolls or yaws). The published accelerometer channels are zero-mean (gravity removed; less than
  0.1 % of their power lies below 0.5 Hz), so a gravity direction, and with it the gravity/rotation
  handedness check, is not available in these files.
* *label offset*, from the labels and the IMU: the impact signal (norm of the sample-to-sample
  change of the standardised accelerometer) averaged around every labelled fore-limb touchdown
  on a 2 ms grid, on the epoch clock (the event-locked impact response). Its lag against the
  canonical response (Individual 1's, :mod:`sledmj.imu.reference`) is the lag of greatest
  correlation (2 ms grid, parabolic refinement), and ``label_offset_ms`` is the canonical
  response's peak latency plus that lag: how long after a labelled touchdown the IMU's impact
  peaks. A bootstrap over the touchdowns gives its standard error. The raw peak latency of the
  recording's own response is reported beside it.
* *mirrored*, from the labels and the IMU: for every labelled stride (its gait from
  :func:`sledmj.data.strides.segment_stance`) each touchdown gets a role (fore or hind, lead or
  trailing) and a side (+1 left, -1 right). The side-signed mean of the lateral-odd channels
  (lateral acceleration, the two other angular rates) around the touchdowns of each role, on the
  recording's clock corrected by its label offset, is invariant when a dog and its labels are
  mirrored together but changes sign when the IMU is mirrored against the labels. Its
  correlation with the canonical pattern (Individual 1's) is positive in the canonical frame,
  negative when mirrored; a bootstrap over the strides says how often the sign holds.

A recording without labels keeps what its sidecar says (``[imu]`` table: ``lateral_axis``,
``mirrored``, ``label_offset_ms``, ``label_offset_se_ms``); without one, the lateral axis is
measured, ``mirrored`` is assumed false and the labels written for it are on the canonical
clock (``source = "assumed"``). The published recordings' alignments are looked up by checksum
(:mod:`sledmj.imu.reference`), never written next to the data. Measured values:
``docs/imu-experiments.md`` section 8.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sledmj.errors import RecordingError
from sledmj.imu.signals import AXES, GRID_MS, _best_lag, _corr, impact_response, lateral_axis_of, lateral_pattern
from sledmj.imu.windows import Standardiser

if TYPE_CHECKING:
    from sledmj.data.recording import Recording
MIRROR_LIMBS = (3, 2, 1, 0)
"""Column ``k`` of a mirrored stance matrix is column ``MIRROR_LIMBS[k]`` of the original (``LH<->RH``, ``LF<->RF``)."""
"""Offsets from a labelled event at which event-locked responses are sampled, ms."""
"""Largest label offset searched against the canonical response, ms (either way)."""


@dataclass(frozen=True)
class Alignment:
    """A recording's harness frame and label clock against the canonical ones (module docstring).

    Attributes:
        lateral_axis: ``"x"``, ``"y"`` or ``"z"``: the IMU axis that is the dog's lateral axis.
        mirrored: the IMU is mirrored across its lateral axis against the canonical frame (given
            the recording's limb mapping).
        label_offset_ms: how long after a labelled touchdown the IMU's impact response peaks, ms.
        label_offset_se_ms: its bootstrap standard error, ms (NaN when not measured).
        reference_offset_ms: the same for the canonical clock (Individual 1's labels), ms.
        source: ``"measured"``, ``"published"`` (the table of the published recordings),
            ``"sidecar"`` or ``"assumed"`` (no labels, no sidecar).
        how: how each value was found (JSON-ready; diagnostics of the measurement).
    """

    lateral_axis: str
    mirrored: bool
    label_offset_ms: float
    label_offset_se_ms: float
    reference_offset_ms: float
    source: str
    how: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if self.lateral_axis not in AXES:
            raise ValueError(f"lateral_axis must be one of x, y, z, got {self.lateral_axis!r}")
        if not math.isfinite(self.label_offset_ms):
            raise ValueError(f"label_offset_ms must be finite, got {self.label_offset_ms!r}")

    @property
    def clock_offset_ms(self) -> float:
        """How much earlier than the canonical clock this recording's labels sit, ms (0 on the canonical clock)."""
        return self.label_offset_ms - self.reference_offset_ms

    def label_shift(self, rate_hz: float) -> int:
        """Samples the labels move later to reach the canonical clock (nearest sample at ``rate_hz``)."""
        return int(round(self.clock_offset_ms * rate_hz / 1000.0))

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["clock_offset_ms"] = self.clock_offset_ms
        return out

    @classmethod
    def from_json(cls, d: dict[str, Any], *, source: str | None = None) -> Alignment:
        from sledmj.imu.reference import REFERENCE_OFFSET_MS

        try:
            return cls(lateral_axis=str(d.get("lateral_axis", "x")), mirrored=bool(d.get("mirrored", False)),
                       label_offset_ms=float(d.get("label_offset_ms", REFERENCE_OFFSET_MS)),
                       label_offset_se_ms=float(d.get("label_offset_se_ms", float("nan"))),
                       reference_offset_ms=float(d.get("reference_offset_ms", REFERENCE_OFFSET_MS)),
                       source=source or str(d.get("source", "sidecar")), how=dict(d.get("how", {})))
        except (TypeError, ValueError) as exc:
            raise RecordingError(f"bad [imu] alignment {d!r}: {exc}") from None


# ------------------------------------------------------------------ frame and clock


def axis_order(lateral_axis: str) -> list[int]:
    """The cyclic order of the three axes that puts ``lateral_axis`` first."""
    i = AXES.index(lateral_axis)
    return [i, (i + 1) % 3, (i + 2) % 3]


def canonical_imu(imu: np.ndarray, alignment: Alignment) -> np.ndarray:
    """``(n, 6)`` raw ``ax, ay, az, gx, gy, gz`` in the canonical frame (lateral first, canonical sign)."""
    imu = np.asarray(imu, dtype=float)
    order = axis_order(alignment.lateral_axis)
    out = np.hstack([imu[:, order], imu[:, [3 + k for k in order]]])
    return mirror_features(out) if alignment.mirrored else out


def mirror_features(x: np.ndarray) -> np.ndarray:
    """Features (or raw IMU) mirrored across the lateral axis (the first): columns 0, 4, 5 negated."""
    out = np.array(x, copy=True)
    out[..., [0, 4, 5]] *= -1
    return out


def mirror_stance(stance: np.ndarray) -> np.ndarray:
    """Stance with left and right limbs swapped (``LH, LF, RF, RH`` -> ``RH, RF, LF, LH``)."""
    return np.asarray(stance)[..., list(MIRROR_LIMBS)]


def shift_rows(a: np.ndarray, shift: int) -> np.ndarray:
    """Rows moved ``shift`` samples later (``out[k] = a[k - shift]``), the edge row repeated at the end left open."""
    a = np.asarray(a)
    if shift == 0 or a.shape[0] == 0:
        return a.copy()
    idx = np.clip(np.arange(a.shape[0]) - shift, 0, a.shape[0] - 1)
    return a[idx]


def to_canonical_clock(stance: np.ndarray, alignment: Alignment, rate_hz: float) -> np.ndarray:
    """A recording's labels moved onto the canonical clock (``label_shift`` samples later)."""
    return shift_rows(stance, alignment.label_shift(rate_hz))


def from_canonical_clock(values: np.ndarray, alignment: Alignment, rate_hz: float) -> np.ndarray:
    """Predictions on the canonical clock moved back onto the recording's label clock."""
    return shift_rows(values, -alignment.label_shift(rate_hz))


# -------------------------------------------------------------------- measurement


def measure_alignment(recording: Recording, *, block: tuple[int, int] | None = None, bootstrap: int = 200,
                      seed: int = 0) -> Alignment:
    """Measure a labelled recording's :class:`Alignment` (module docstring), optionally on ``block`` only.

    Raises:
        ValueError: no IMU, or too few labelled touchdowns or strides.
    """
    from sledmj.imu import reference
    from sledmj.imu.windows import imu_matrix

    imu = imu_matrix(recording)
    a, b = block or (0, recording.n_samples)
    rate = recording.measured_rate_hz
    lateral, power = lateral_axis_of(imu[a:b, 3:], rate)
    frame = Alignment(lateral_axis=lateral, mirrored=False, label_offset_ms=reference.REFERENCE_OFFSET_MS,
                      label_offset_se_ms=float("nan"), reference_offset_ms=reference.REFERENCE_OFFSET_MS, source="measured")
    raw = canonical_imu(imu[a:b], frame)
    x = Standardiser.fit(raw, source=str(recording.path)).apply(raw).astype(float)
    t = np.asarray(recording.epoch_ms[a:b], dtype=float)
    stance = np.asarray(recording.stance[a:b])
    pats, td = impact_response(x, t, stance)
    if len(td) < 20:
        raise ValueError(f"{recording.path}: only {len(td)} labelled fore-limb touchdowns; too few to measure the label offset")
    template = np.asarray(reference.IMPACT_TEMPLATE)
    lag, r_lag = _best_lag(pats.mean(axis=0), template)
    rng = np.random.default_rng(seed)
    boot = [_best_lag(pats[rng.integers(0, len(td), len(td))].mean(axis=0), template)[0] for _ in range(bootstrap)]
    mean_resp = pats.mean(axis=0)
    search = (GRID_MS >= -50) & (GRID_MS <= 150)
    peak_raw = float(GRID_MS[search][np.argmax(mean_resp[search])])
    offset = reference.REFERENCE_PEAK_MS + lag
    se = float(np.std(boot, ddof=1)) if bootstrap > 1 else float("nan")
    # lateral sign, on this recording's clock corrected to the canonical one
    pattern, (S, C) = lateral_pattern(x, t, stance, rate, shift_ms=lag)
    ref_lat = np.asarray(reference.LATERAL_TEMPLATE)
    r_sign = _corr(pattern, ref_lat)
    agree = []
    for _ in range(bootstrap):
        i = rng.integers(0, len(S), len(S))
        p = S[i].sum(0) / np.maximum(C[i].sum(0), 1)[:, None, None]
        agree.append(np.sign(_corr(p, ref_lat)) == np.sign(r_sign))
    how = {
        "lateral_axis": {"method": "gyroscope axis with the most power at 1.5-4 Hz (pitch = lateral)",
                         "band_mean_square_dps2": power},
        "label_offset": {"method": "lag of the impact response around labelled fore-limb touchdowns against the "
                                   "canonical response (Individual 1's), plus its peak latency; bootstrap over touchdowns",
                         "touchdowns": int(len(td)), "lag_ms": lag, "correlation": r_lag,
                         "reference_peak_ms": reference.REFERENCE_PEAK_MS, "own_peak_ms": peak_raw,
                         "bootstrap": bootstrap},
        "mirrored": {"method": "correlation of the side-signed lateral-odd response (ax, gy, gz in the canonical order) "
                               "per touchdown role with the canonical pattern (Individual 1's); bootstrap over strides",
                     "strides": int(len(S)), "correlation": r_sign,
                     "sign_agreement": float(np.mean(agree)) if agree else float("nan")},
        "block": [int(a), int(b)],
    }
    return Alignment(lateral_axis=lateral, mirrored=bool(r_sign < 0), label_offset_ms=float(offset), label_offset_se_ms=se,
                     reference_offset_ms=reference.REFERENCE_OFFSET_MS, source="measured", how=how)


# ------------------------------------------------------------------ where it comes from


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_sidecar_alignment(path: str | Path) -> Alignment | None:
    """The ``[imu]`` table of a recording's TOML sidecar, or None."""
    from sledmj.data.registry import sidecar_path

    side = sidecar_path(path)
    if side is None:
        return None
    try:
        with side.open("rb") as fh:
            table = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RecordingError(f"{side}: not valid TOML ({exc})") from None
    imu = table.get("imu")
    if imu is None:
        return None
    if not isinstance(imu, dict):
        raise RecordingError(f"{side}: [imu] must be a table")
    return Alignment.from_json(imu, source="sidecar")


def sidecar_text(alignment: Alignment) -> str:
    """The ``[imu]`` table for a sidecar (TOML)."""
    a = alignment
    se = a.label_offset_se_ms
    lines = ["[imu]", f"lateral_axis = \"{a.lateral_axis}\"", f"mirrored = {str(a.mirrored).lower()}",
             f"label_offset_ms = {a.label_offset_ms:.3f}"]
    if math.isfinite(se):
        lines.append(f"label_offset_se_ms = {se:.3f}")
    lines.append(f"reference_offset_ms = {a.reference_offset_ms:.3f}")
    return "\n".join(lines) + "\n"


def write_sidecar_alignment(path: str | Path, alignment: Alignment) -> Path:
    """Write (or replace) the ``[imu]`` table of the TOML sidecar of the recording at ``path``.

    Other keys of an existing sidecar are kept as written; the published recordings are refused
    (their alignment lives in :mod:`sledmj.imu.reference`).
    """
    from sledmj.data.registry import published, sidecar_path

    path = Path(path)
    if published(path) is not None:
        raise RecordingError(f"{path}: a published recording; its alignment is in sledmj.imu.reference, not a sidecar")
    side = sidecar_path(path) or path.with_suffix(".toml")
    text = side.read_text(encoding="utf-8") if side.is_file() else ""
    kept, skip = [], False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("[") and s.endswith("]"):
            skip = s == "[imu]"
        if not skip:
            kept.append(line)
    body = "\n".join(kept).rstrip()
    # the [imu] table must come after the top-level keys but tables end at the next header: put it last
    new = (body + "\n\n" if body else "") + sidecar_text(alignment)
    tmp = side.with_name(side.name + ".tmp")
    try:
        tmp.write_text(new, encoding="utf-8")
        tmp.replace(side)
    except OSError as exc:
        raise RecordingError(f"{side}: cannot write ({exc.strerror or exc})") from None
    return side


def recording_alignment(recording: Recording, *, labelled: bool = True) -> Alignment:
    """The alignment a recording is used with: published table (by checksum), else its sidecar's
    ``[imu]`` table, else measured from its labels, else assumed (lateral axis measured, not mirrored,
    canonical clock)."""
    from sledmj.imu import reference
    from sledmj.imu.windows import imu_matrix

    entry = reference.PUBLISHED_ALIGNMENT.get(_sha_cached(recording.path))
    if entry is not None:
        return Alignment.from_json(entry, source="published")
    side = read_sidecar_alignment(recording.path)
    if side is not None:
        return side
    why = "no labels and no [imu] sidecar table"
    if labelled and recording.stance.any():
        try:
            return measure_alignment(recording)
        except ValueError as exc:  # too few labelled events or strides to measure
            why = f"labels too few to measure ({exc})"
    lateral, power = lateral_axis_of(imu_matrix(recording)[:, 3:], recording.measured_rate_hz)
    return Alignment(lateral_axis=lateral, mirrored=False, label_offset_ms=reference.REFERENCE_OFFSET_MS,
                     label_offset_se_ms=float("nan"), reference_offset_ms=reference.REFERENCE_OFFSET_MS, source="assumed",
                     how={"lateral_axis": {"method": "gyroscope axis with the most power at 1.5-4 Hz (pitch = lateral)",
                                           "band_mean_square_dps2": power},
                          "mirrored": {"method": f"assumed false: {why}"},
                          "label_offset": {"method": f"canonical clock assumed: {why}"}})


_SHA: dict[tuple[str, int, float], str] = {}


def _sha_cached(path: str | Path) -> str:
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return ""
    key = (str(p.resolve()), st.st_size, st.st_mtime)
    if key not in _SHA:
        _SHA[key] = file_sha256(p)
    return _SHA[key]


def with_alignment(alignment: Alignment, **changes: Any) -> Alignment:
    return replace(alignment, **changes)


__all__ = ["AXES", "Alignment", "MIRROR_LIMBS", "canonical_imu", "from_canonical_clock", "lateral_axis_of",
           "measure_alignment", "mirror_features", "mirror_stance", "read_sidecar_alignment", "recording_alignment",
           "shift_rows", "sidecar_text", "to_canonical_clock", "write_sidecar_alignment"]


def build_reference(canonical: Recording, others: list[Recording] = ()) -> str:
    """The text of :mod:`sledmj.imu.reference`: the canonical responses from ``canonical`` (Individual 1,
    which defines the canonical frame and clock) and the measured alignment of every recording, by checksum.

    Regenerate with ``python -m sledmj.imu align --write-reference`` (the published recordings from ``--data``).
    """
    from sledmj.imu.windows import imu_matrix

    imu = imu_matrix(canonical)
    lateral, _ = lateral_axis_of(imu[:, 3:], canonical.measured_rate_hz)
    frame = Alignment(lateral_axis=lateral, mirrored=False, label_offset_ms=0.0, label_offset_se_ms=float("nan"),
                      reference_offset_ms=0.0, source="measured")
    raw = canonical_imu(imu, frame)
    x = Standardiser.fit(raw).apply(raw).astype(float)
    t = np.asarray(canonical.epoch_ms, dtype=float)
    pats, _ = impact_response(x, t, np.asarray(canonical.stance))
    impact = pats.mean(axis=0)
    search = np.flatnonzero((GRID_MS >= -50) & (GRID_MS <= 150))
    k = search[np.argmax(impact[search])]
    a, b, c = impact[k - 1], impact[k], impact[k + 1]
    peak = float(GRID_MS[k] + 0.5 * (a - c) / (a - 2 * b + c) * (GRID_MS[1] - GRID_MS[0]))
    lateral_pat, _ = lateral_pattern(x, t, np.asarray(canonical.stance), canonical.measured_rate_hz)

    def fmt(v: np.ndarray) -> str:
        return "[" + ", ".join(f"{float(u):.4f}" for u in np.ravel(v)) + "]"

    lines = [
        '"""Canonical harness responses and the published recordings\' alignments (generated; do not edit).',
        "",
        f"Made by :func:`sledmj.imu.frame.build_reference` from {Path(canonical.path).name} (the canonical frame and",
        "clock: Individual 1's harness and labels). ``IMPACT_TEMPLATE``: mean impact signal around its labelled",
        "fore-limb touchdowns on :data:`sledmj.imu.frame.GRID_MS`; ``LATERAL_TEMPLATE``: its side-signed",
        "lateral-odd response per touchdown role, shape ``(4, len(GRID_MS), 3)``, flattened.",
        '"""',
        "",
        f"REFERENCE_PEAK_MS = {peak:.3f}",
        '"""Peak latency of the canonical impact response after a labelled fore-limb touchdown, ms."""',
        "REFERENCE_OFFSET_MS = REFERENCE_PEAK_MS",
        '"""The canonical clock\'s label offset (Individual 1\'s labels), ms."""',
        "",
        f"IMPACT_TEMPLATE = {fmt(impact)}",
        "",
        f"_LATERAL = {fmt(lateral_pat)}",
        "",
        "import numpy as _np  # noqa: E402",
        "",
        f"LATERAL_TEMPLATE = _np.asarray(_LATERAL).reshape(4, {len(GRID_MS)}, 3)",
        "",
        "PUBLISHED_ALIGNMENT: dict[str, dict] = {}",
        '"""Alignment of each published recording, by the sha256 of its file (measured with its labels)."""',
        "",
    ]
    return "\n".join(lines)


def published_alignment_lines(recordings: list[Recording]) -> str:
    """``PUBLISHED_ALIGNMENT[...] = {...}`` lines for :mod:`sledmj.imu.reference` (measured with the current templates)."""
    import json

    out = []
    for rec in recordings:
        al = measure_alignment(rec)
        d = {"file": Path(rec.path).name, "lateral_axis": al.lateral_axis, "mirrored": al.mirrored,
             "label_offset_ms": round(al.label_offset_ms, 3), "label_offset_se_ms": round(al.label_offset_se_ms, 3),
             "reference_offset_ms": round(al.reference_offset_ms, 3), "how": al.how}
        d = json.loads(json.dumps(d, allow_nan=False, default=float))
        out.append(f"PUBLISHED_ALIGNMENT[{file_sha256(rec.path)!r}] = {d!r}")
    return "\n".join(out) + "\n"
