"""A stability verdict checked against perturbed forward runs of the nonlinear return map.

:func:`forward_check` starts ``n`` event-driven strides from the apex ``s* + eps v``, ``v`` the
(real part of the) eigenvector of the dominant non-neutral multiplier, beside ``n`` strides from
``s*`` itself, and compares the separation after each stride with the linear prediction
``eps M^k v``. The verdict of the forward runs is "grows" when the separation after ``n`` strides
exceeds the initial one and "decays" otherwise; it *agrees* with the Floquet verdict when the
two say the same and the linear prediction holds to ``linear_tol`` (``docs/stability.md``
section 3). A large ``linear_error`` means the forward runs do not follow the linearisation
(a perturbed stride that changes its footfall order, a grazing event): the verdict is then not
confirmed, and said so, whatever the growth.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from sledmj.model import Model, State
from sledmj.stability.floquet import Floquet, ReturnMap, ReturnMapError


@dataclass(frozen=True)
class ForwardCheck:
    """Perturbed forward runs against a :class:`~sledmj.stability.floquet.Floquet` verdict.

    Attributes:
        strides: forward strides run from each of the two starts.
        eps: size of the initial perturbation (section units, model units of each coordinate).
        growth: ``|separation after n strides| / eps`` (dimensionless).
        predicted: ``|M^n v|`` (``v`` unit): the linear prediction of ``growth``.
        rate: ``growth ** (1 / n)``, the measured mean amplification per stride.
        linear_error: largest relative difference between separation / eps and ``M^k v`` over
            the ``n`` strides.
        verdict: ``"grows"`` or ``"decays"`` (the forward runs' own verdict).
        agrees: the forward verdict is the Floquet one (``grows`` iff not stable) and
            ``linear_error <= linear_tol``.
        message: empty, or why the runs could not be made (then ``agrees`` is False).
    """

    strides: int
    eps: float
    growth: float
    predicted: float
    rate: float
    linear_error: float
    verdict: str
    agrees: bool
    message: str = ""

    def to_json_dict(self) -> dict:
        return asdict(self)


def dominant_direction(f: Floquet) -> np.ndarray:
    """Unit (real) direction of the largest non-neutral multiplier's eigenvector."""
    w, V = np.linalg.eig(f.monodromy)
    order = np.argsort(-np.abs(w), kind="mergesort")
    neutral_value = f.multipliers[f.neutral] if f.neutral >= 0 else None
    for k in order:
        if neutral_value is not None and abs(w[k] - neutral_value) < 1e-12:
            continue
        v = V[:, k].real if np.linalg.norm(V[:, k].real) > 1e-8 else V[:, k].imag
        return v / np.linalg.norm(v)
    raise ValueError("no non-neutral multiplier")


def strides_for(rho: float, *, factor: float = 8.0, low: int = 8, high: int = 80) -> int:
    """Strides over which ``rho^n`` grows (or decays) by ``factor``, clipped into ``[low, high]``:
    near ``rho = 1`` a few strides cannot tell growth from the rotation of a complex pair."""
    a = abs(math.log(max(rho, 1e-12)))
    return int(min(max(math.ceil(math.log(factor) / a) if a > 0 else high, low), high))


def forward_check(model: Model, f: Floquet, *, strides: int | None = None, eps: float | None = None, engine=None,
                  linear_tol: float = 0.05) -> ForwardCheck:
    """Run the perturbed and unperturbed apex states ``strides`` strides forward (see the module).

    ``strides`` default: :func:`strides_for` the spectral radius (8 to 80: over fewer strides the
    rotation of a complex pair can hide a growth of rho^4 ~ 8). ``eps`` default:
    ``1e-5 / rho^strides`` clipped into ``[1e-10, 1e-6]``, so that the perturbation stays in the
    linear range however fast it grows.
    """
    if engine is None:
        from sledmj.engines.analytic import AnalyticEngine

        engine = AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)
    rho = max(f.spectral_radius, 1e-3)
    if strides is None:
        strides = strides_for(rho)
    if eps is None:
        eps = float(np.clip(1e-5 / rho**strides, 1e-10, 1e-6))
    v = dominant_direction(f)
    pmap = ReturnMap(model, engine)
    a = np.array(f.section_point, dtype=float)
    b = a + eps * v
    pred = v.copy()
    err = 0.0
    try:
        for _ in range(strides):
            a, b = pmap(a), pmap(b)
            pred = f.monodromy @ pred
            err = max(err, float(np.linalg.norm((b - a) / eps - pred) / max(np.linalg.norm(pred), 1e-300)))
    except ReturnMapError as exc:
        nan = float("nan")
        return ForwardCheck(strides, eps, nan, nan, nan, nan, "not run", False, f"a forward stride failed: {exc}")
    growth = float(np.linalg.norm(b - a) / eps)
    verdict = "grows" if growth > 1.0 else "decays"
    agrees = (verdict == "grows") == (not f.stable) and err <= linear_tol
    return ForwardCheck(strides, eps, growth, float(np.linalg.norm(pred)), growth ** (1.0 / strides), err, verdict,
                        agrees)


def check_state(model: Model, state0: State, **kwargs) -> tuple[Floquet, ForwardCheck]:
    """:func:`~sledmj.stability.floquet.floquet` (exact) at ``state0`` and its :func:`forward_check`."""
    from sledmj.stability.floquet import floquet

    f = floquet(model, state0)
    return f, forward_check(model, f, **kwargs)
