"""The template terms of the fitting cost, their weights, and the layout of the cost vector.

Each template term is divided by its target's total sum of squares, so that it *is* ``1 - R2``
of the matching score (:mod:`sledmj.fit.scores`); see :mod:`sledmj.fit.cost` for the whole cost.
:class:`TemplateTerms` holds a target's constants and turns simulated events and tensions into
the template part of the residual vector; :class:`CostLayout` names the slices of that vector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sledmj.fit.scores import Scores, Target, r2, r2_duration, r2_timing
from sledmj.model.layout import N_EVENTS, T_STRIDE, TIMING_TD
from sledmj.model.legs import ANAT_FROM_MODEL

#: Cost of an evaluation whose simulation failed (each entry of the residual vector is 1).
FAILED_ENTRY = 1.0

#: Smallest touchdown separation (stride fractions) the order term asks of consecutive touchdowns
#: (or half the template's, if that is smaller).
ORDER_MARGIN = 0.02

_ANAT = list(ANAT_FROM_MODEL)
_TIMING_TD = list(TIMING_TD)  # touchdown columns of an anatomical timing vector


#: Default weight of the friction term, on the squared lean beyond the cone: with 1e4 an entry
#: 0.001 past :data:`sledmj.fit.admissibility.FOOT_FRICTION` ``- FRICTION_MARGIN`` costs 0.01 (a
#: hundredth of an R2), so a fit pays its way back to within ~1e-4 of the threshold, well inside
#: the margin (0.05) below the feet's friction.
FRICTION_WEIGHT = 1e4


@dataclass(frozen=True)
class CostWeights:
    """Weights of the cost terms (template terms are ``1 - R2``; ``residual`` multiplies ``|R|^2``).

    ``admissibility`` and ``order`` are 0 unless a case sets them; ``friction`` (on by default,
    :data:`FRICTION_WEIGHT`) weights the squared lean of the stance legs beyond the feet's
    friction cone (:func:`sledmj.fit.admissibility.friction_violations`; 0 turns it off).
    """

    timing: float = 1.0
    force: float = 1.0
    duration: float = 1.0
    residual: float = 1e3
    admissibility: float = 0.0
    order: float = 0.0
    friction: float = FRICTION_WEIGHT

    def __post_init__(self) -> None:
        for name in ("timing", "force", "duration", "residual", "admissibility", "order", "friction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"cost weight {name!r} must be finite and >= 0, got {v}")


@dataclass(frozen=True)
class Evaluation:
    """One point of the decision space, simulated and scored."""

    cost: float
    terms: dict[str, float]
    scores: Scores
    consistency_norm: float
    success: bool
    message: str = ""
    gaits: tuple[str, ...] = ()

    def row(self) -> dict[str, float]:
        return {"cost": self.cost, **self.scores.as_dict()}


@dataclass(frozen=True)
class CostLayout:
    """Named slices of the residual vector whose squared norm is the cost, in order.

    ``timing`` (8 per stride), ``force`` (the template's force samples), ``duration`` (1 per
    stride) -- together ``template`` --, then ``order`` (3 per stride, if weighted),
    ``consistency`` (the constrained residuals of each stride), ``admissibility`` and ``friction``
    (if weighted).
    """

    timing: slice
    force: slice
    duration: slice
    order: slice
    consistency: slice
    admissibility: slice
    friction: slice = field(default_factory=lambda: slice(0, 0))

    @classmethod
    def build(cls, n_strides: int, n_force: int, n_order: int, n_consistency: int, n_admissibility: int,
              n_friction: int = 0) -> "CostLayout":
        edges = np.cumsum([0, N_EVENTS * n_strides, n_force, n_strides, n_order, n_consistency, n_admissibility,
                           n_friction])
        return cls(*(slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])))

    @property
    def template(self) -> slice:
        return slice(self.timing.start, self.duration.stop)

    @property
    def size(self) -> int:
        return max(self.admissibility.stop, self.friction.stop)


class TemplateTerms:
    """A target's constants and the template part of the cost vector (timing, force, duration, order)."""

    def __init__(self, target: Target, weights: CostWeights):
        t = target
        self.target, self.weights = t, weights
        self.n_strides = t.n_strides
        self.timing_exp = t.timing + np.arange(t.n_strides)[:, None]
        self.ss_timing = float(np.sum((self.timing_exp - self.timing_exp.mean()) ** 2))
        self.force_exp = np.concatenate([np.asarray(f, dtype=float) for f in t.force])
        self.ss_force = float(np.sum((self.force_exp - self.force_exp.mean()) ** 2))
        grids = [np.linspace(0.0, 1.0, n) for n in t.duration_points]
        e = np.concatenate([g * d for g, d in zip(grids, t.durations)])
        self.ss_duration = float(np.sum((e - e.mean()) ** 2))
        self.u2 = np.array([float(np.sum(g**2)) for g in grids])
        #: Normalised times of each stride's force samples (clipped into [0, 1]).
        self.grids = [np.clip(np.asarray(g, dtype=float), 0.0, 1.0) for g in t.grids]
        # touchdown order of each template stride: consecutive pairs (earlier, later) and the margin
        self.order_pairs = []
        for k in range(t.n_strides):
            td = np.mod(t.timing[k, _TIMING_TD], 1.0)
            o = np.argsort(td)
            self.order_pairs.append([(int(a), int(b), min(ORDER_MARGIN, 0.5 * (td[b] - td[a]))) for a, b in zip(o[:-1], o[1:])])
        #: Entries of the order term (3 pairs per stride), 0 when it is not weighted.
        self.n_order = 3 * t.n_strides if weights.order > 0 else 0
        #: Entries of the timing, force and duration terms.
        self.n_template = N_EVENTS * t.n_strides + self.force_exp.size + t.n_strides

    @staticmethod
    def timing_of(events: np.ndarray) -> np.ndarray:
        """(strides x 8) anatomical timing vectors (stride fractions) of an event table."""
        T = events[:, T_STRIDE]
        return (np.mod(events[:, :N_EVENTS], T[:, None]) / T[:, None])[:, _ANAT]

    def residuals(self, events: np.ndarray, tension: np.ndarray) -> np.ndarray:
        """The template part of the cost vector: timing, force, duration (and order, if weighted)."""
        w = self.weights
        T = events[:, T_STRIDE]
        timing = self.timing_of(events) + np.arange(self.n_strides)[:, None]
        rt = math.sqrt(w.timing / self.ss_timing) * (timing - self.timing_exp).ravel()
        rf = math.sqrt(w.force / self.ss_force) * (tension - self.force_exp)
        rd = np.sqrt(w.duration * self.u2 / self.ss_duration) * (T - self.target.durations)
        if not self.n_order:
            return np.concatenate([rt, rf, rd])
        td = np.mod(timing - np.arange(self.n_strides)[:, None], 1.0)[:, _TIMING_TD]
        ro = np.array([max(0.0, m - (td[k, b] - td[k, a])) for k, pairs in enumerate(self.order_pairs)
                       for a, b, m in pairs])
        return np.concatenate([rt, rf, rd, math.sqrt(w.order) * ro])

    def scores(self, events: np.ndarray, tension: np.ndarray) -> tuple[float, float, float]:
        """``(R2_T, R2_F, R2_D)`` of simulated events and tensions against the target."""
        T = events[:, T_STRIDE]
        rt = r2_timing(self.timing_of(events), self.target.timing)
        rf = r2(self.force_exp, tension)
        rd = r2_duration(T, self.target.durations, self.target.duration_points)
        return rt, rf, rd
