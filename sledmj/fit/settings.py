"""How a fit runs: :class:`OptimizerSettings` (the ``[optimizer]`` table of a case file) and the
NLopt algorithm names (:func:`algorithm_id`, :func:`uses_gradient`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import nlopt

#: Algorithms that need a local optimiser (``local_algorithm``).
NEEDS_LOCAL = ("AUGLAG", "AUGLAG_EQ", "LN_AUGLAG", "LN_AUGLAG_EQ", "LD_AUGLAG", "LD_AUGLAG_EQ",
               "G_MLSL", "G_MLSL_LDS", "GN_MLSL", "GN_MLSL_LDS", "GD_MLSL", "GD_MLSL_LDS")

def algorithm_id(name: str) -> int:
    """NLopt's constant for an algorithm name (``"LN_BOBYQA"``, ``"LD_SLSQP"``, ...)."""
    value = getattr(nlopt, name.upper(), None)
    if not isinstance(value, int) or name.upper() in ("SUCCESS", "FAILURE") or not name[:2].upper() in ("LN", "LD", "GN", "GD", "G_", "AU"):
        known = sorted(a for a in dir(nlopt) if a[:3] in ("LN_", "LD_", "GN_", "GD_", "G_M") or a.startswith("AUGLAG"))
        raise ValueError(f"unknown NLopt algorithm {name!r} (known: {', '.join(known)})")
    return value


def uses_gradient(name: str) -> bool:
    return name.upper().startswith(("LD_", "GD_"))


@dataclass(frozen=True)
class OptimizerSettings:
    """How a fit runs (the ``[optimizer]`` table of a case file).

    algorithm: NLopt algorithm name; ``local_algorithm`` for AUGLAG/MLSL.
    penalties: consistency weights ``w_r`` of the successive stages.
    restarts: further local runs per stage, each from the stage's best point (re-preconditioned);
        restart_sigma: the perturbation of their start (Gaussian; in whitened units, where the
        cost rises by about ``restart_sigma^2`` per unit, or as a fraction of each bound range
        without preconditioning; 0 = none); min_improvement: a run that improves the stage's
        best cost by less than this fraction ends the stage.
    precondition: local algorithms work in coordinates whitened by the Gauss-Newton metric
        ``J^T J`` at each run's start (singular values floored at ``precondition_floor`` times
        the largest); box bounds then act through a penalty on the clipped excess.
    max_evaluations: simulations in all (finite-difference ones included); max_run_evaluations:
        per local run.
    max_time: seconds, or None. ftol_rel, xtol_rel: NLopt's per-run tolerances.
    initial_step: derivative-free initial step (whitened units; without preconditioning a
        fraction of each variable's bound range).
    gradient_step: relative forward-difference step for ``LD_*`` algorithms.
    seed: seeds NLopt (``nlopt.srand``) and the restart perturbations.
    tol: the projection's target ``|R|``; project: whether to project at all.
    derivatives: ``"exact"`` (the engine's stride sensitivities, where it has them; finite
        differences elsewhere) or ``"fd"`` (finite differences everywhere: the derivative-free path).
    method: ``"auto"`` (Levenberg-Marquardt where the Jacobians are exact, unless ``algorithm`` is
        a gradient one, ``LD_*``; else NLopt), ``"lm"``
        (bounded Levenberg-Marquardt on the residual vector, :func:`sledmj.solvers.steps.levenberg_marquardt`)
        or ``"nlopt"`` (``algorithm``). lm_iterations: iterations of one Levenberg-Marquardt run;
        lm_restarts: its restarts per stage (at most ``restarts``); lm_ftol: its relative tolerance
        on the cost change and on the step (a Levenberg-Marquardt run converges in tens of steps
        where a derivative-free one needs thousands of evaluations, so the defaults differ);
        lm_damping: its initial damping (relative to the diagonal of ``J^T J``); None: 1e-3 for a
        gait, 1 for a transition (measured on the committed cases: from the cold start a
        transition's first long steps land in other basins, RotL->TranL's in a non-gallop).
    """

    algorithm: str = "LN_BOBYQA"
    local_algorithm: str | None = None
    penalties: tuple[float, ...] = (1e2, 1e4)
    restarts: int = 6
    restart_sigma: float = 0.05
    min_improvement: float = 1e-3
    precondition: bool = True
    precondition_floor: float = 1e-3
    max_evaluations: int = 60000
    max_run_evaluations: int = 15000
    max_time: float | None = None
    ftol_rel: float = 1e-9
    xtol_rel: float = 1e-9
    initial_step: float = 0.05
    gradient_step: float = 1e-6
    seed: int = 0
    tol: float = 1e-6
    project: bool = True
    derivatives: str = "exact"
    method: str = "auto"
    lm_iterations: int = 40
    lm_restarts: int = 2
    lm_ftol: float = 1e-6
    lm_damping: float | None = None

    def __post_init__(self) -> None:
        algorithm_id(self.algorithm)
        if self.derivatives not in ("exact", "fd"):
            raise ValueError(f"derivatives must be 'exact' or 'fd', got {self.derivatives!r}")
        if self.method not in ("auto", "lm", "nlopt"):
            raise ValueError(f"method must be 'auto', 'lm' or 'nlopt', got {self.method!r}")
        if self.lm_iterations < 1 or self.lm_restarts < 0 or not self.lm_ftol > 0 or not (
                self.lm_damping is None or self.lm_damping > 0):
            raise ValueError("lm_iterations must be >= 1, lm_restarts >= 0, lm_ftol and lm_damping > 0")
        if self.algorithm.upper() in NEEDS_LOCAL and not self.local_algorithm:
            raise ValueError(f"algorithm {self.algorithm} needs local_algorithm (e.g. 'LN_BOBYQA')")
        if self.local_algorithm:
            algorithm_id(self.local_algorithm)
        if not self.penalties or any(not (p > 0 and math.isfinite(p)) for p in self.penalties):
            raise ValueError(f"penalties must be positive numbers, got {self.penalties}")
        if self.restarts < 0:
            raise ValueError(f"restarts must be >= 0, got {self.restarts}")
        for name in ("max_evaluations", "max_run_evaluations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.max_time is not None and not self.max_time > 0:
            raise ValueError(f"max_time must be positive, got {self.max_time}")
        if not (0 < self.initial_step <= 1) or not (0 <= self.restart_sigma <= 1):
            raise ValueError("initial_step must be in (0, 1] and restart_sigma in [0, 1]")
        if not (0 <= self.min_improvement < 1):
            raise ValueError(f"min_improvement must be in [0, 1), got {self.min_improvement}")
        if not (0 < self.precondition_floor < 1):
            raise ValueError(f"precondition_floor must be in (0, 1), got {self.precondition_floor}")
        if not self.tol > 0:
            raise ValueError(f"tol must be positive, got {self.tol}")

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["penalties"] = list(self.penalties)
        return d
