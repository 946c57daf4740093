"""Floquet stability of a periodic gallop: the monodromy of the apex-to-apex return map.

The Poincaré section is the apex of the torso (``dz = 0``, falling through it), where every
stride starts and ends (docs/model.md section 1). One stride of the event-driven (forward) mode maps
an apex state to the next; the section coordinates drop what the section or an exact symmetry
fixes (``docs/stability.md``):

* ``dz`` is 0 on the section;
* ``x`` is a translation symmetry (nothing depends on where the dog is, only on the load's
  position relative to the torso), so it is dropped and ``x_load`` is measured from ``x``.

That leaves the 14 coordinates of :data:`SECTION_COORDINATES`. The monodromy ``M = dP/ds`` comes
from the forward-mode sensitivities of the analytic engine (saltation at every touchdown, liftoff
and at the apex, so the moving stride end is included) or from central finite differences of the
return map; both are offered so that each checks the other.

The gallop is *stable* as a passive orbit when every multiplier lies inside the unit circle,
apart from a multiplier at +1 whose eigenvector is tangent to a family of periodic orbits
(a neutral direction: neighbouring orbits neither approach nor leave). :func:`floquet` reports
every multiplier, marks such a neutral one, and defines the spectral radius over the others.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from sledmj.model import Model, State
from sledmj.model import layout as L
from sledmj.model.layout import STATE_NAMES

#: Section coordinates: the state without ``x`` and ``dz``, with the load measured from the torso.
SECTION_COORDINATES: tuple[str, ...] = tuple(
    "x_load_rel" if n == "x_load" else n for n in STATE_NAMES if n not in ("x", "dz")
)
_KEPT = np.array([STATE_NAMES.index(n) for n in STATE_NAMES if n not in ("x", "dz")])
N_SECTION = len(SECTION_COORDINATES)
_ROW_LOAD = SECTION_COORDINATES.index("x_load_rel")

#: Default relative tolerance for calling a multiplier neutral (+1 within it).
NEUTRAL_TOL = 1e-4


def to_section(y: np.ndarray) -> np.ndarray:
    """Section coordinates of an apex state (16,) -> (14,)."""
    y = np.asarray(y, dtype=float)
    s = y[_KEPT].copy()
    s[_ROW_LOAD] = y[L.X_LOAD] - y[L.X]
    return s


def from_section(s: np.ndarray, x: float = 0.0) -> np.ndarray:
    """The apex state (16,) of section coordinates ``s`` with the torso at ``x`` (``dz = 0``)."""
    y = np.zeros(L.N_STATE)
    y[_KEPT] = s
    y[L.X] = x
    y[L.DZ] = 0.0
    y[L.X_LOAD] = x + s[_ROW_LOAD]
    return y


def section_projection() -> tuple[np.ndarray, np.ndarray]:
    """(C, E): ``s = C y`` (14 x 16) and ``y = E s`` (16 x 14) at ``x = 0``, as matrices."""
    C = np.zeros((N_SECTION, L.N_STATE))
    C[np.arange(N_SECTION), _KEPT] = 1.0
    C[_ROW_LOAD, L.X] = -1.0
    E = np.zeros((L.N_STATE, N_SECTION))
    E[_KEPT, np.arange(N_SECTION)] = 1.0
    return C, E


class ReturnMapError(RuntimeError):
    """A stride of the return map did not complete, or changed its footfall order."""


@dataclass
class ReturnMap:
    """``P(s)``: one forward-mode stride of ``model`` from the apex with section coordinates ``s``.

    ``engine`` is any engine with a forward mode; ``order`` (if given) is the touchdown/liftoff
    order the stride must keep (a perturbed stride whose events reorder is a different branch
    of the hybrid map, and :meth:`__call__` raises :class:`ReturnMapError`).
    """

    model: Model
    engine: object
    order: tuple[int, ...] | None = None
    evaluations: int = 0

    def stride(self, s: np.ndarray):
        self.evaluations += 1
        tr = self.engine.simulate(self.model, State(from_section(s)), 1)  # type: ignore[attr-defined]
        if not tr.success:
            raise ReturnMapError(tr.message)
        return tr

    def __call__(self, s: np.ndarray) -> np.ndarray:
        tr = self.stride(s)
        if self.order is not None and event_order(tr.events[0]) != self.order:
            raise ReturnMapError("the footfall order changed")
        return to_section(tr.states[-1])


def event_order(events: np.ndarray) -> tuple[int, ...]:
    """Order of a stride's 8 events (indices into the event row, earliest first)."""
    return tuple(int(k) for k in np.argsort(np.asarray(events[: L.N_EVENTS], dtype=float), kind="mergesort"))


def monodromy_fd(pmap: ReturnMap, s: np.ndarray, *, step: float = 1e-5) -> np.ndarray:
    """Central finite differences of the return map: (14 x 14), column j = dP/ds_j."""
    M = np.empty((N_SECTION, N_SECTION))
    for j in range(N_SECTION):
        h = step * max(1.0, abs(s[j]))
        sp, sm = s.copy(), s.copy()
        sp[j] += h
        sm[j] -= h
        M[:, j] = (pmap(sp) - pmap(sm)) / (2 * h)
    return M


def monodromy_from_state_jacobian(dy_end_dy0: np.ndarray) -> np.ndarray:
    """The section's monodromy ``C (dy_end/dy0) E`` from the full-state Jacobian of one stride."""
    C, E = section_projection()
    return C @ np.asarray(dy_end_dy0, dtype=float) @ E


@dataclass(frozen=True)
class Floquet:
    """Floquet multipliers of a periodic gallop at the apex section.

    Attributes:
        multipliers: (14) complex eigenvalues of :attr:`monodromy`, largest modulus first.
        neutral: index into ``multipliers`` of the one taken as the neutral family direction
            (+1 within ``neutral_tol``), or -1.
        spectral_radius: largest modulus over the other multipliers.
        stable: ``spectral_radius < 1``.
        coordinates: :data:`SECTION_COORDINATES` (rows and columns of ``monodromy``).
        monodromy: (14 x 14) ``dP/ds``.
        fixed_point_error: ``|P(s) - s|`` at the section point used.
        method: ``"exact"`` (forward-mode sensitivities) or ``"fd"`` (central differences).
        seconds: wall time of the computation [s].
    """

    multipliers: np.ndarray
    neutral: int
    spectral_radius: float
    stable: bool
    coordinates: tuple[str, ...]
    monodromy: np.ndarray
    fixed_point_error: float
    method: str
    seconds: float
    section_point: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(N_SECTION))

    def to_json_dict(self) -> dict:
        return {
            "multipliers": [[float(z.real), float(z.imag)] for z in self.multipliers],
            "moduli": [float(abs(z)) for z in self.multipliers],
            "neutral": int(self.neutral),
            "spectral_radius": float(self.spectral_radius),
            "stable": bool(self.stable),
            "coordinates": list(self.coordinates),
            "monodromy": self.monodromy.tolist(),
            "fixed_point_error": float(self.fixed_point_error),
            "method": self.method,
            "seconds": float(self.seconds),
        }


def forward_state_jacobian(model: Model, state0: State, *, rtol: float = 1e-12, atol: float = 1e-12) -> np.ndarray:
    """``d y_end / d y0`` (16 x 16) of one event-driven stride from the apex ``state0``.

    From the analytic engine's forward-mode sensitivities: saltation at every touchdown and
    liftoff, and the stride end (the apex) moving with the start (``docs/derivatives.md``).
    """
    from sledmj.engines.analytic.sensitivity import stride_jacobians

    jac = stride_jacobians(model, state0, 1, None, rtol=rtol, atol=atol)
    if jac.status != 0:
        raise ReturnMapError(jac.message)
    return np.asarray(jac.dy_end_dy0)


def classify(M: np.ndarray, *, neutral_tol: float = NEUTRAL_TOL) -> tuple[np.ndarray, int, float]:
    """(multipliers sorted by modulus, index of the neutral one or -1, spectral radius of the rest)."""
    mult = np.linalg.eigvals(M)
    mult = mult[np.argsort(-np.abs(mult), kind="mergesort")]
    dist = np.abs(mult - 1.0)
    k = int(np.argmin(dist))
    neutral = k if dist[k] <= neutral_tol else -1
    others = np.delete(np.abs(mult), neutral) if neutral >= 0 else np.abs(mult)
    return mult, neutral, float(others.max()) if others.size else 0.0


def floquet(
    model: Model,
    state0: State,
    *,
    method: str = "exact",
    engine=None,
    step: float = 1e-5,
    neutral_tol: float = NEUTRAL_TOL,
    jacobian: Callable[[Model, State], np.ndarray] | None = None,
) -> Floquet:
    """Floquet multipliers of the gallop through the apex ``state0`` of ``model``.

    ``method="exact"`` (default): the full-state Jacobian ``dy_end/dy0`` (16 x 16) of one forward
    stride, saltations included, from ``jacobian(model, state0)`` (default: the analytic engine's
    forward-mode sensitivities, :func:`forward_state_jacobian`).
    ``method="fd"``: central differences of the forward return map with relative ``step`` (each
    perturbed stride must keep the footfall order, else :class:`ReturnMapError`).
    """
    t0 = time.perf_counter()
    if engine is None:
        from sledmj.engines.analytic import AnalyticEngine

        engine = AnalyticEngine(dense=False, rtol=1e-12, atol=1e-12)
    y0 = np.array(state0.vector, dtype=float)
    s0 = to_section(y0)
    base = ReturnMap(model, engine)
    tr = base.stride(s0)
    pmap = ReturnMap(model, engine, order=event_order(tr.events[0]))
    err = float(np.linalg.norm(to_section(tr.states[-1]) - s0))
    if method == "fd":
        M = monodromy_fd(pmap, s0, step=step)
    elif method == "exact":
        if jacobian is None:
            jacobian = forward_state_jacobian
        M = monodromy_from_state_jacobian(jacobian(model, State(from_section(s0))))
    else:
        raise ValueError(f"method must be 'fd' or 'exact', got {method!r}")
    mult, neutral, rho = classify(M, neutral_tol=neutral_tol)
    return Floquet(mult, neutral, rho, rho < 1.0, SECTION_COORDINATES, M, err, method,
                   time.perf_counter() - t0, s0)
