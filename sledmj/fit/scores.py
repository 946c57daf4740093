"""Scores of a simulated stride sequence against an experimental target (docs/model.md section 7).

* ``R2_T``: R^2 of the concatenated timing vectors (stride n's entries offset by n, from 0);
* ``R2_F``: R^2 of the tugline tension against the experimental mean profile, both on the same
  uniform normalised-time grid of each stride (sledmj's score);
* ``R2_D``: R^2 of the stride-duration time grids ``linspace(0, T, n)`` (simulation against
  experiment, ``n`` the experimental stride's sample count, as the authors compare them);
* ``R2_w``: the cost-weight average of the three.

:func:`r2_force_authors` is the authors' force score, kept for comparison only: it maps the
experimental profile onto the solver's own output points *by sample index* with MATLAB's
``interp1(..., 'spline')``, so its value depends on where the integrator happened to step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from sledmj.data.gaits import gait_of_timing
from sledmj.model import Trajectory
from sledmj.model.layout import N_EVENTS, T_STRIDE

if TYPE_CHECKING:
    from sledmj.io.anchor import Anchor
    from sledmj.data.templates import GaitTemplate, TransitionOccurrence, TransitionTemplate


def r2(observed: np.ndarray, predicted: np.ndarray) -> float:
    """Coefficient of determination ``1 - SS_res / SS_tot`` (about the observed mean)."""
    y = np.asarray(observed, dtype=float).ravel()
    f = np.asarray(predicted, dtype=float).ravel()
    if y.shape != f.shape:
        raise ValueError(f"r2: observed has {y.size} values, predicted {f.size}")
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0.0:
        return 1.0 if np.allclose(y, f) else -np.inf
    return 1.0 - float(np.sum((y - f) ** 2)) / ss_tot


@dataclass(frozen=True)
class Target:
    """What a sequence of strides is scored and fitted against (model units).

    Attributes:
        timing: (strides x 8) anatomical timing vectors ``LH_TD, LH_LO, LF_TD, ...`` in stride
            fractions, without the per-stride offset.
        durations: (strides) stride times [sqrt(l0/g)].
        grids: per stride, the normalised times (in [0, 1]) of ``force``.
        force: per stride, the mean tugline tension [m g] on its grid.
        force_sd: per stride, its standard deviation (for plots), or None.
        timing_sd: (strides x 8) or None.
        duration_points: per stride, the sample count of the experimental stride (for R2_D).
        name: where the target came from.
    """

    timing: np.ndarray
    durations: np.ndarray
    grids: tuple[np.ndarray, ...]
    force: tuple[np.ndarray, ...]
    duration_points: tuple[int, ...]
    force_sd: tuple[np.ndarray, ...] | None = None
    timing_sd: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        tv = np.atleast_2d(np.asarray(self.timing, dtype=float))
        du = np.asarray(self.durations, dtype=float).reshape(-1)
        n = tv.shape[0]
        if tv.shape[1] != N_EVENTS or du.size != n or len(self.grids) != n or len(self.force) != n:
            raise ValueError(f"target {self.name!r}: timing, durations, grids and force must all cover {n} strides")
        object.__setattr__(self, "timing", tv)
        object.__setattr__(self, "durations", du)

    @property
    def n_strides(self) -> int:
        return int(self.durations.size)

    @property
    def gait_sequence(self) -> tuple[str, ...]:
        return tuple(gait_of_timing(t) for t in self.timing)

    @classmethod
    def from_gait(cls, t: "GaitTemplate", *, rate_hz: float, name: str = "") -> "Target":
        """A single-stride target from a gait template (``rate_hz``: the recording's sample rate)."""
        n = int(round(t.duration_mean_s * rate_hz))
        return cls(np.asarray(t.timing_mean)[None, :], np.array([t.duration_mean]), (np.asarray(t.grid),),
                   (np.asarray(t.force_mean),), (n,), force_sd=(np.asarray(t.force_sd),),
                   timing_sd=np.asarray(t.timing_sd)[None, :], name=name or t.gait)

    @classmethod
    def from_transition(cls, t: "TransitionTemplate", *, rate_hz: float, occurrence: int | None = None,
                        name: str = "") -> "Target":
        """A two-stride target: the mean of a transition's occurrences, or one of them."""
        if occurrence is None:
            timing = np.asarray(t.timing_mean).reshape(2, N_EVENTS)
            force = np.asarray(t.force_mean)
            durations = np.asarray(t.duration_mean)
            sd = np.stack([o.force for o in t.occurrences]).std(axis=0, ddof=1) if t.n > 1 else None
        else:
            o: "TransitionOccurrence" = t.occurrences[occurrence]
            timing, force, durations, sd = np.asarray(o.timing).reshape(2, N_EVENTS), np.asarray(o.force), np.asarray(o.duration), None
        timing = timing - np.array([[0.0], [1.0]])
        secs = t.duration_mean_s if occurrence is None else t.occurrences[occurrence].duration_s
        pts = tuple(int(round(d * rate_hz)) for d in np.asarray(secs))
        grid = np.asarray(t.grid)
        return cls(timing, durations, (grid, grid), (force[0], force[1]), pts,
                   force_sd=None if sd is None else (sd[0], sd[1]), name=name or t.name)

    @classmethod
    def from_anchor(cls, anchor: "Anchor") -> "Target":
        """The authors' stored template (sample-time grids ``t_exp``)."""
        tp = anchor.template
        if tp is None:
            raise ValueError(f"{anchor.path}: no template stored")
        n = tp.timing.shape[0]
        timing = tp.timing - np.arange(n)[:, None]
        grids, pts, durs = [], [], []
        for t in tp.t:
            dt = float(t[1] - t[0])
            grids.append(np.asarray(t) / (t.size * dt))
            pts.append(int(t.size))
            durs.append(float(t[-1]))  # the authors' T_exp: the last sample time
        return cls(timing, np.array(durs), tuple(grids), tuple(np.asarray(f) for f in tp.force), tuple(pts),
                   force_sd=None if tp.force_sd is None else tuple(tp.force_sd),
                   timing_sd=tp.timing_sd, name=anchor.path.stem)


@dataclass(frozen=True)
class Scores:
    """R^2 scores (1 is perfect) and the residual norm of a simulated sequence."""

    R2_T: float
    R2_F: float
    R2_D: float
    R2_w: float
    residual_norm: float = float("nan")
    extras: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, float]:
        return {"R2_T": self.R2_T, "R2_F": self.R2_F, "R2_D": self.R2_D, "R2_w": self.R2_w,
                "residual_norm": self.residual_norm, **self.extras}


def simulated_timing(traj: Trajectory) -> np.ndarray:
    """(strides x 8) anatomical timing vectors of a trajectory (stride fractions, no offsets)."""
    return traj.schedule.normalised_timing()


def r2_timing(sim_timing: np.ndarray, exp_timing: np.ndarray) -> float:
    """R2_T over the concatenated, offset timing vectors."""
    s = np.atleast_2d(sim_timing)
    e = np.atleast_2d(exp_timing)
    off = np.arange(e.shape[0])[:, None]
    return r2(e + off, s + off)


def grid_times(traj: Trajectory, grids: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Absolute times of each stride's normalised grid points in a trajectory."""
    return [traj.stride_start[n] + np.clip(np.asarray(g, dtype=float), 0.0, 1.0) * traj.events[n, T_STRIDE]
            for n, g in enumerate(grids)]


def simulated_force(traj: Trajectory, grids: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Tugline tension of each stride at its normalised ``grids`` (dense output where the engine has one)."""
    return [traj.tension_at(t) for t in grid_times(traj, grids)]


def r2_force(sim_force: Sequence[np.ndarray], exp_force: Sequence[np.ndarray]) -> float:
    """R2_F over the concatenated per-stride profiles on the same grids."""
    return r2(np.concatenate([np.asarray(f) for f in exp_force]), np.concatenate([np.asarray(f) for f in sim_force]))


def r2_duration(sim_durations: np.ndarray, exp_durations: np.ndarray, points: Sequence[int]) -> float:
    """R2_D: R^2 of ``linspace(0, T_sim, n)`` against ``linspace(0, T_exp, n)``, concatenated over strides."""
    s = np.concatenate([np.linspace(0, ts, n) for ts, n in zip(np.ravel(sim_durations), points)])
    e = np.concatenate([np.linspace(0, te, n) for te, n in zip(np.ravel(exp_durations), points)])
    return r2(e, s)


def r2_force_authors(t: np.ndarray, force: np.ndarray, stride: np.ndarray, exp_force: Sequence[np.ndarray]) -> float:
    """The authors' R2_F: experimental profile spline-resampled by index onto the solver's points."""
    sims, exps = [], []
    for n, fe in enumerate(exp_force):
        m = stride == n
        f = np.asarray(force)[m]
        fe = np.asarray(fe, dtype=float)
        xq = np.linspace(0, fe.size - 1, f.size)
        exps.append(CubicSpline(np.arange(fe.size), fe, bc_type="not-a-knot")(xq))
        sims.append(f)
    return r2(np.concatenate(exps), np.concatenate(sims))


def weighted(r2_t: float, r2_f: float, r2_d: float, weights: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> float:
    w = np.asarray(weights, dtype=float)
    return float(np.dot(w, [r2_t, r2_f, r2_d]) / w.sum())


def score(traj: Trajectory, target: Target, *, weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
          tension: np.ndarray | None = None) -> Scores:
    """All scores of ``traj`` against ``target``.

    ``tension``: the simulated tension on the target's grids (concatenated), if already known.
    """
    n = target.n_strides
    if traj.n_strides < n:
        raise ValueError(f"trajectory has {traj.n_strides} strides, target {target.name!r} needs {n}")
    rt = r2_timing(simulated_timing(traj)[:n], target.timing)
    if tension is None:
        tension = np.concatenate(simulated_force(traj, target.grids))
    rf = r2(np.concatenate(target.force), tension)
    rd = r2_duration(traj.events[:n, T_STRIDE], target.durations, target.duration_points)
    return Scores(rt, rf, rd, weighted(rt, rf, rd, weights), residual_norm=float(np.linalg.norm(traj.residuals[:n])))
