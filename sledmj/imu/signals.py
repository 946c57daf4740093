"""The IMU signals behind the harness alignment: the lateral axis from the gyroscope's stride-band
power, the impact response to labelled touchdowns and its lag, the side-signed lateral pattern
(:mod:`sledmj.imu.frame` measures an :class:`~sledmj.imu.frame.Alignment` with them)."""

from __future__ import annotations

import numpy as np


AXES = ("x", "y", "z")

GRID_MS = np.arange(-100.0, 250.0 + 1e-9, 2.0)

LAG_RANGE_MS = 100.0

STRIDE_BAND_HZ = (1.5, 4.0)


def lateral_axis_of(gyro_dps: np.ndarray, rate_hz: float) -> tuple[str, dict[str, float]]:
    """The pitch (= lateral) axis: the gyroscope axis with the most power in the stride band; and each axis's power."""
    g = np.asarray(gyro_dps, dtype=float)
    g = g - g.mean(axis=0)
    f = np.fft.rfftfreq(g.shape[0], 1.0 / rate_hz)
    p = np.abs(np.fft.rfft(g, axis=0)) ** 2
    band = (f >= STRIDE_BAND_HZ[0]) & (f < STRIDE_BAND_HZ[1])
    power = p[band].sum(axis=0) / max(band.sum(), 1) * 2 / g.shape[0] ** 2  # mean square per axis in the band
    k = int(np.argmax(power))
    return AXES[k], {f"g{a}": float(v) for a, v in zip(AXES, power)}


def _impact(features: np.ndarray) -> np.ndarray:
    d = np.diff(features[:, :3], axis=0, prepend=features[:1, :3])
    return np.linalg.norm(d, axis=1)


def _locked(signal: np.ndarray, t_ms: np.ndarray, events: np.ndarray) -> np.ndarray:
    """``(len(events), len(GRID_MS), c)`` signal at each event's time plus each grid offset (linear interpolation)."""
    sig = signal if signal.ndim == 2 else signal[:, None]
    times = t_ms[events][:, None] + GRID_MS[None, :]
    out = np.empty((len(events), len(GRID_MS), sig.shape[1]))
    for c in range(sig.shape[1]):
        out[:, :, c] = np.interp(times, t_ms, sig[:, c])
    return out


def _events(stance: np.ndarray, limb: int) -> np.ndarray:
    col = np.asarray(stance[:, limb]).astype(np.int8)
    return np.flatnonzero(np.diff(col, prepend=col[:1]) == 1)


def _inside(events: np.ndarray, t_ms: np.ndarray) -> np.ndarray:
    lo, hi = t_ms[0] - GRID_MS[0] + LAG_RANGE_MS, t_ms[-1] - GRID_MS[-1] - LAG_RANGE_MS
    return events[(t_ms[events] >= lo) & (t_ms[events] <= hi)]


def _best_lag(pattern: np.ndarray, template: np.ndarray) -> tuple[float, float]:
    """Lag (ms) by which ``pattern`` is ``template`` moved later, and the correlation there (2 ms grid, parabola)."""
    step = GRID_MS[1] - GRID_MS[0]
    lags = np.arange(-LAG_RANGE_MS, LAG_RANGE_MS + 1e-9, step)
    inner = (GRID_MS >= GRID_MS[0] + LAG_RANGE_MS) & (GRID_MS <= GRID_MS[-1] - LAG_RANGE_MS)
    p = pattern.reshape(len(GRID_MS), -1)[inner]
    p = (p - p.mean(axis=0)).ravel()
    tmpl = template.reshape(len(GRID_MS), -1)
    r = np.empty(len(lags))
    for i, lag in enumerate(lags):
        q = np.stack([np.interp(GRID_MS[inner] - lag, GRID_MS, tmpl[:, c]) for c in range(tmpl.shape[1])], axis=1)
        q = (q - q.mean(axis=0)).ravel()
        den = np.linalg.norm(p) * np.linalg.norm(q)
        r[i] = p @ q / den if den > 0 else -np.inf
    k = int(np.argmax(r))
    frac = 0.0
    if 0 < k < len(lags) - 1:
        a, b, c = r[k - 1], r[k], r[k + 1]
        den = a - 2 * b + c
        frac = 0.5 * (a - c) / den if den < 0 else 0.0
    return float(lags[k] + frac * step), float(r[k])


def impact_response(features: np.ndarray, t_ms: np.ndarray, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per fore-limb touchdown, ``(events, len(GRID_MS))`` impact signal around it; and the touchdown samples."""
    td = np.sort(np.concatenate([_events(stance, k) for k in (1, 2)]))
    td = _inside(td, t_ms)
    return _locked(_impact(features), t_ms, td)[:, :, 0], td


def _strides_roles(stance: np.ndarray, rate_hz: float) -> list[list[tuple[int, int, float]]]:
    """Per labelled stride: ``(role, sample, side)`` of its first touchdown of each limb.

    Roles: 0 fore trailing, 1 fore lead, 2 hind trailing, 3 hind lead (the lead limb of a pair
    touches down second); side +1 for a left limb, -1 for a right one.
    """
    from sledmj.data.strides import segment_stance

    seg = segment_stance(stance, rate_hz=rate_hz, source="labels")
    out = []
    for s in seg.strides:
        first = []
        for k in range(4):
            on = np.flatnonzero(stance[s.start : s.end + 1, k])
            first.append(s.start + int(on[0]) if on.size else None)
        if any(v is None for v in first):
            continue
        items = []
        for pair, base in (((1, 2), 0), ((0, 3), 2)):  # fore LF, RF; hind LH, RH
            a, b = pair
            if first[a] == first[b]:
                continue
            lead, trail = (a, b) if first[a] > first[b] else (b, a)
            for limb, role in ((trail, base), (lead, base + 1)):
                items.append((role, first[limb], 1.0 if limb in (0, 1) else -1.0))
        out.append(items)
    return out


def lateral_pattern(features: np.ndarray, t_ms: np.ndarray, stance: np.ndarray, rate_hz: float,
                    shift_ms: float = 0.0) -> tuple[np.ndarray, list[np.ndarray]]:
    """Side-signed lateral-odd response per role (module docstring): ``(4, len(GRID_MS), 3)`` and, per stride,
    its ``(4, len(GRID_MS), 3)`` sums and ``(4,)`` counts packed as a list (for the bootstrap)."""
    odd = features[:, [0, 4, 5]]
    strides = _strides_roles(stance, rate_hz)
    sums, counts = [], []
    for items in strides:
        s = np.zeros((4, len(GRID_MS), 3))
        c = np.zeros(4)
        for role, k, side in items:
            tk = t_ms[k] + shift_ms
            if not (t_ms[0] - GRID_MS[0] <= tk <= t_ms[-1] - GRID_MS[-1]):
                continue
            times = tk + GRID_MS
            s[role] += side * np.stack([np.interp(times, t_ms, odd[:, j]) for j in range(3)], axis=1)
            c[role] += 1
        sums.append(s)
        counts.append(c)
    if not sums:
        raise ValueError("no labelled strides with all four limbs: cannot measure the lateral sign")
    S, C = np.stack(sums), np.stack(counts)
    return S.sum(0) / np.maximum(C.sum(0), 1)[:, None, None], [S, C]


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a.ravel() - a.mean(), b.ravel() - b.mean()
    den = np.linalg.norm(a) * np.linalg.norm(b)
    return float(a @ b / den) if den > 0 else float("nan")
