"""Periodic orbits of n strides, and leaving a branch at a period doubling (``docs/continuation.md`` 5).

Nothing here knows about gallops: a *stride* is any map ``(y, tau, p) -> y_end`` with residual
rows of its own (:class:`StrideLinearisation`: the end state and the rows with their derivatives
with respect to the start state ``y`` (m), the stride's own unknowns ``tau`` (q: a gallop's
schedule row) and the parameters ``p`` (P)). :class:`NStrideSystem` chains n strides (stride
k+1 starts at stride k's end) and keeps

* the ``event_rows`` of every stride (a gallop's feet on the ground at their events, its apex),
* the sum over the strides of the ``summed_rows`` (rows of the form ``g(y_start) - g(y_end)``:
  their sum telescopes to ``g(y_0) - g(y_n)``, start minus end of the whole sequence),

as functions of the unknowns ``u`` through an affine map ``z = z0 + A u`` onto
``z = [y_0 | tau_0 ... tau_(n-1) | p]``. The Jacobian is exact: each stride's derivatives chained
by ``dy_(k+1)/dz = dy_end/dy dy_k/dz + dy_end/dtau dtau_k/dz + dy_end/dp dp/dz``.

At a period doubling of the one-stride branch the two-stride system has a branch point: its
Jacobian's kernel is two-dimensional, spanned by the one-stride branch's tangent and the
direction of the doubled branch (:func:`pitchfork_direction`); :func:`seed` corrects a first
point off the branch along it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from sledmj.continuation.arclength import Jacobian, Residual, Settings, Vector, correct


@dataclass(frozen=True)
class StrideLinearisation:
    """One stride and its derivatives (shapes: m state entries, r rows, q own unknowns, P parameters).

    ``y_end`` (m), ``rows`` (r); ``dy`` (m x m), ``dtau`` (m x q), ``dp`` (m x P) of ``y_end``;
    ``rows_dy`` (r x m), ``rows_dtau`` (r x q), ``rows_dp`` (r x P) of ``rows`` (the dependence
    through ``y_end`` included).
    """

    y_end: np.ndarray
    rows: np.ndarray
    dy: np.ndarray
    dtau: np.ndarray
    dp: np.ndarray
    rows_dy: np.ndarray
    rows_dtau: np.ndarray
    rows_dp: np.ndarray


#: ``stride(y, tau, p) -> StrideLinearisation``.
StrideFn = Callable[[np.ndarray, np.ndarray, np.ndarray], StrideLinearisation]


@dataclass
class NStrideSystem:
    """``F(u)`` and ``dF/du`` of an n-stride periodic orbit (module docstring).

    ``z0`` (m + n q + P) and ``A`` ((m + n q + P) x len(u)) map the unknowns onto
    ``z = [y_0 | tau_0 ... tau_(n-1) | p]``. ``F`` is ``[rows_0[event_rows], ...,
    rows_(n-1)[event_rows], sum_k rows_k[summed_rows]]``.
    """

    stride: StrideFn
    n: int
    m: int
    q: int
    P: int
    event_rows: Sequence[int]
    summed_rows: Sequence[int]
    z0: np.ndarray
    A: np.ndarray

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ValueError(f"an n-stride system needs n >= 1, got {self.n}")
        if self.A.shape[0] != self.m + self.n * self.q + self.P or self.z0.shape != (self.A.shape[0],):
            raise ValueError("z0 and A must map u onto [y0 | tau_0 .. tau_(n-1) | p]")
        self.event_rows = np.asarray(self.event_rows, dtype=int)
        self.summed_rows = np.asarray(self.summed_rows, dtype=int)

    @property
    def n_equations(self) -> int:
        return self.n * len(self.event_rows) + len(self.summed_rows)

    def split(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(y_0 (m), tau (n x q), p (P))`` of the unknowns ``u``."""
        z = self.z0 + self.A @ np.asarray(u, dtype=float)
        m, nq = self.m, self.n * self.q
        return z[:m], z[m:m + nq].reshape(self.n, self.q), z[m + nq:]

    def evaluate(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """``(F, dF/du, [y_0, ..., y_n])``: the residual, its exact Jacobian and the apex states."""
        y, taus, p = self.split(u)
        m, q, G = self.m, self.q, self.A.shape[0]
        dy = np.zeros((m, G))
        dy[:, :m] = np.eye(m)
        dp = np.zeros((self.P, G))
        dp[:, m + self.n * q:] = np.eye(self.P)
        ev, sum_f, sum_j = [], 0.0, 0.0
        apexes = [np.array(y, dtype=float)]
        for k in range(self.n):
            s = self.stride(apexes[-1], taus[k], p)
            dtau = np.zeros((q, G))
            dtau[:, m + k * q: m + (k + 1) * q] = np.eye(q)
            drows = s.rows_dy @ dy + s.rows_dtau @ dtau + s.rows_dp @ dp
            ev.append((s.rows[self.event_rows], drows[self.event_rows]))
            sum_f = sum_f + s.rows[self.summed_rows]
            sum_j = sum_j + drows[self.summed_rows]
            dy = s.dy @ dy + s.dtau @ dtau + s.dp @ dp
            apexes.append(np.array(s.y_end, dtype=float))
        F = np.concatenate([f for f, _ in ev] + [np.atleast_1d(sum_f)])
        Jz = np.vstack([j for _, j in ev] + [np.atleast_2d(sum_j)])
        return F, Jz @ self.A, apexes


def pitchfork_direction(J: np.ndarray, trivial: Vector, *, lam_index: int = -1) -> Vector:
    """The direction of the branch that crosses ``trivial``'s branch at a branch point.

    ``J`` (N x (N+1)) at the branch point has a two-dimensional kernel (its two smallest right
    singular vectors), which holds ``trivial`` (the known branch's tangent). At a period
    doubling the doubled branch leaves with the parameter held (``d lam = 0``: the flip is a
    pitchfork of the two-stride system, ``lam - lam_PD`` is quadratic in the amplitude), so the
    kernel vector with a zero ``lam`` component is returned (unit length); where ``trivial``
    itself has none (a branch point at a fold) the kernel vector orthogonal to ``trivial``.
    """
    _, _, vt = np.linalg.svd(J, full_matrices=True)
    K = vt[-2:].T  # (N+1) x 2: the kernel and the nearest direction to it
    t = K @ (K.T @ trivial)  # trivial's part in the kernel
    if abs(trivial[lam_index]) > 1e-6 * np.linalg.norm(trivial):
        c = K[lam_index]  # coefficients (a, b): a K0 + b K1 with zero lam component
        d = K @ np.array([c[1], -c[0]])
    else:
        a = K.T @ t
        d = K @ np.array([-a[1], a[0]])  # the kernel vector orthogonal to trivial's part
    return d / np.linalg.norm(d)


def seed(F: Residual, J: Jacobian, u_bp: Vector, direction: Vector, ds: float, settings: Settings) -> Vector | None:
    """A point of the branch that leaves ``u_bp`` along ``direction``: Newton on
    ``[F(u); direction . (u - u_bp - ds direction)] = 0`` from ``u_bp + ds direction`` (None if it fails)."""
    u, _, _ = correct(F, J, u_bp + ds * direction, direction, settings)
    return u
