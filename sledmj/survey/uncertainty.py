"""Confidence intervals from the curvature of a window's cost (Gauss-Newton / Laplace).

At the fitted point ``x`` (scaled decision vector) the cost is ``C(x) = |r(x)|^2`` with ``r`` the
problem's residual vector (:meth:`sledmj.fit.problem.FitProblem.residuals`: the template rows
``r_t`` -- timing, tension, duration, each divided by its target's spread, so that its squares sum
to ``1 - R2`` --, the touchdown-order and admissibility penalties, and the consistency residuals
``R`` at the last penalty weight, which act as constraints). With the template rows taken as
independent errors of one variance, the Laplace approximation of ``exp(-C / (2 s^2))`` gives

    Cov(x) = f s^2 (J^T J)^+,     s^2 = |r_t|^2 / max(m - p, 1),

``J`` the exact Jacobian of ``r`` (:meth:`FitProblem.jacobian`), ``m`` the number of template
rows and ``p`` the number of decision variables less the number of consistency rows (the
constraints take that many directions). The tension rows are 101 samples of a smooth profile a
stride, so their errors are not independent: ``f = (1 + rho) / (1 - rho)`` (clipped to [1, 100]),
``rho`` the lag-1 autocorrelation of the tension residuals within each stride, inflates the
covariance as an AR(1) error would (an effective sample size ``m / f``). The interval of a
quantity ``q = g . x`` (a parameter; ``Delta k_swing,i = k_swing_<leg>_0 - k_pre_<leg>``; a pair
contrast) is ``q +- z sqrt(g^T Cov g)``, ``z`` the normal quantile of the level.

**Not identifiable** (the rule; reported as ``identifiable: false``, its interval as null):

1. the quantity moves along a direction the data do not see: with ``J = U S V^T`` and the
   singular values below ``1e-10 s_max`` taken as zero, the part of ``g`` in their right
   singular vectors exceeds ``1e-3 |g|``; or
2. its interval is wider than its bounds allow: the half-width exceeds the parameter's bound
   range (for ``Delta k_swing`` and the pair contrasts, the swing stiffness's range, 149.5); or
3. the parameter (or either term of a difference) sits at a bound (within ``1e-9`` scaled):
   the curvature of a bounded minimum does not give its interval.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sledmj.model import LEGS
from sledmj.model.legs import LEG_TO_LIMB
from sledmj.model.parameters import K_SWING_BOUNDS, k_pre_name, k_swing_name

#: Relative singular-value floor of rule 1, and the null-space share of rule 1.
RCOND = 1e-10
NULL_SHARE = 1e-3
AT_BOUND = 1e-9


def _z(level: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(0.5 + level / 2.0))


def _ar1(res: np.ndarray, n_strides: int) -> float:
    """Lag-1 autocorrelation of the tension residuals, pooled over the strides."""
    parts = np.array_split(np.asarray(res, dtype=float), n_strides)
    num = den = 0.0
    for p in parts:
        p = p - p.mean()
        num += float(p[1:] @ p[:-1])
        den += float(p @ p)
    return num / den if den > 0 else 0.0


def laplace(problem, x: np.ndarray, *, level: float = 0.95) -> dict[str, Any]:
    """Intervals and identifiability of every fitted model parameter, every ``Delta k_swing`` and
    the hind (``LH - RH``) and fore (``LF - RF``) pair contrasts at ``x`` (module docstring)."""
    x = np.asarray(x, dtype=float)
    r, J = problem.jacobian(x)
    L = problem.layout
    rt = r[L.template]
    m = rt.size
    n_cons = L.consistency.stop - L.consistency.start
    p_eff = max(problem.n - n_cons, 0)
    s2 = float(rt @ rt) / max(m - p_eff, 1)
    rho = _ar1(r[L.force], problem.n_strides)
    f = float(np.clip((1 + rho) / (1 - rho), 1.0, 100.0)) if rho < 1 else 100.0
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    smax = float(sv[0]) if sv.size else 0.0
    keep = sv > RCOND * smax
    Vk, Vn = Vt[keep].T, Vt[~keep].T
    cov = (Vk / sv[keep] ** 2) @ Vk.T * (f * s2)
    z = _z(level)
    names = list(problem.names)
    idx = {n: i for i, n in enumerate(names)}
    at_bound = (x - problem.lower <= AT_BOUND) | (problem.upper - x <= AT_BOUND)
    scale = problem.scale

    def quantity(g: np.ndarray, value: float, width_limit: float, terms: list[int]) -> dict[str, Any]:
        gn = float(np.linalg.norm(g))
        null = float(np.linalg.norm(Vn.T @ g)) / gn if gn > 0 and Vn.size else 0.0
        sd = math.sqrt(max(float(g @ cov @ g), 0.0))
        half = z * sd
        reasons = []
        if null > NULL_SHARE:
            reasons.append(f"moves along an unseen direction (share {null:.2g} of it in the null space of J)")
        if half > width_limit:
            reasons.append(f"interval half-width {half:.3g} wider than its bound range {width_limit:.3g}")
        if any(at_bound[i] for i in terms):
            reasons.append("at a bound")
        ok = not reasons
        return {"value": value, "sd": sd if ok else None, "ci": [value - half, value + half] if ok else None,
                "identifiable": ok, "reason": "; ".join(reasons), "null_share": null, "half_width": half}

    values = problem.decision_values(x)
    params: dict[str, Any] = {}
    for n in names:
        if n.startswith(("state.", "event.")):
            continue
        i = idx[n]
        g = np.zeros(len(names))
        g[i] = scale[i]
        sp = problem.space[n]
        params[n] = quantity(g, values[n], float(sp.max - sp.min), [i])
    full = {**{n: p.value for n, p in problem.space.items()}, **values}
    k_range = float(K_SWING_BOUNDS[1] - K_SWING_BOUNDS[0])
    boundaries = []
    for bnd, (after, before) in enumerate(boundary_definitions(problem.n_strides)):
        grads: dict[str, tuple[np.ndarray, float, list[int]]] = {}
        dk: dict[str, Any] = {}
        for leg in LEGS:
            a, b = after(leg), before(leg)
            g = np.zeros(len(names))
            terms = []
            for name, sign in ((a, 1.0), (b, -1.0)):
                if name in idx:
                    g[idx[name]] += sign * scale[idx[name]]
                    terms.append(idx[name])
            v = float(full[a] - full[b])
            limb = LEG_TO_LIMB[leg]
            grads[limb] = (g, v, terms)
            dk[limb] = {"definition": f"{a} - {b}", **quantity(g, v, k_range, terms)}
        pairs = {}
        for pair, (p, q) in {"hind": ("LH", "RH"), "fore": ("LF", "RF")}.items():
            g = grads[p][0] - grads[q][0]
            pairs[pair] = {"contrast": f"{p} - {q}", **quantity(g, grads[p][1] - grads[q][1], 2 * k_range,
                                                                grads[p][2] + grads[q][2])}
        boundaries.append({"boundary": bnd, "delta_k_swing": dk, "pairs": pairs})
    return {"level": level, "s2": s2, "ar1": rho, "inflation": f, "template_rows": m, "effective_parameters": p_eff,
            "singular_values": {"max": smax, "min": float(sv[-1]) if sv.size else 0.0,
                                "rank": int(keep.sum()), "n": int(sv.size)},
            "parameters": params, "boundaries": boundaries}


def boundary_definitions(n_strides: int):
    """Per boundary ``b`` of an ``n``-stride window (between its strides ``b`` and ``b + 1``, ``b =
    0 .. n - 2``), the two swing stiffnesses whose difference is that boundary's ``Delta k_swing``:
    ``(after(leg), before(leg))`` name functions. Boundary 0 is the paper's definition
    (``k_swing_<leg>_0 - k_pre_<leg>``); boundary ``b >= 1`` is ``k_swing_<leg>_b -
    k_swing_<leg>_(b-1)``: the same quantity (the swing that starts in the stride before the
    boundary against the one before it), with both swings observed from a liftoff to a touchdown."""
    out = []
    for b in range(n_strides - 1):
        if b == 0:
            out.append((lambda leg: k_swing_name(leg, 0), k_pre_name))
        else:
            out.append(((lambda bb: lambda leg: k_swing_name(leg, bb))(b), (lambda bb: lambda leg: k_swing_name(leg, bb - 1))(b)))
    return out
