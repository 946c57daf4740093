"""The quadruped-load system: named parameters plus options, and what engines derive from them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sledmj.errors import ParameterError
from sledmj.model.options import ModelOptions
from sledmj.model.parameters import Parameters, default_parameters, n_strides_of, swing_stiffness_table

#: The authors' code clamps the CoM-to-hip distance into this range before use.
L_B_CLAMP = (0.1, 0.9)

#: What makes a parameter value physical, whatever its optimiser bounds (those live in
#: :mod:`sledmj.model.parameters` and may be widened): name -> (lowest, highest, lowest allowed,
#: highest allowed, what the parameter is). ``(0, inf, False, False)`` reads "must be positive".
PHYSICAL: dict[str, tuple[float, float, bool, bool, str]] = {
    "k": (0.0, math.inf, False, False, "mean leg stiffness"),
    "k_r": (0.0, math.inf, False, False, "hind/fore leg stiffness ratio"),
    "J": (0.0, math.inf, False, False, "torso pitch inertia"),
    "l": (0.0, math.inf, False, False, "rest leg length"),
    "l_b": (0.0, 1.0, True, True, "CoM-to-hip distance, a fraction of the torso length"),
    "M_L": (0.0, math.inf, False, False, "load mass"),
    "k_t": (0.0, math.inf, True, False, "tugline stiffness"),
    "l_t": (0.0, math.inf, False, False, "tugline rest length"),
    "mu": (0.0, math.inf, True, False, "load friction coefficient"),
    "theta_s": (-math.pi / 2, math.pi / 2, False, False, "slope angle"),
    "H_L": (-math.inf, math.inf, False, False, "height of the tugline's load end"),
}
#: Every swing stiffness (``k_pre_<leg>``, ``k_swing_<leg>_<n>``): ``k_swing / l^2`` is the squared
#: natural frequency of the swinging leg, so it must be positive.
SWING_PHYSICAL = (0.0, math.inf, False, False, "swing stiffness")


def physical_rule(name: str) -> tuple[float, float, bool, bool, str] | None:
    """The :data:`PHYSICAL` rule of a parameter name (swing stiffnesses included), or None."""
    if name in PHYSICAL:
        return PHYSICAL[name]
    if name.startswith(("k_pre_", "k_swing_")):
        return SWING_PHYSICAL
    return None


def physical_problem(name: str, value: float) -> str | None:
    """None when ``value`` is physical for parameter ``name``, else what it must be
    (``"(load mass) must be positive"``)."""
    rule = physical_rule(name)
    if rule is None:
        return None
    lo, hi, lo_ok, hi_ok, what = rule
    if math.isfinite(value) and (value > lo or (lo_ok and value == lo)) and (value < hi or (hi_ok and value == hi)):
        return None
    return f"({what}) must be {_describe(lo, hi, lo_ok, hi_ok)}"


def _describe(lo: float, hi: float, lo_ok: bool, hi_ok: bool) -> str:
    if hi == math.inf:
        return "non-negative" if lo == 0 and lo_ok else "positive" if lo == 0 else f"{'>=' if lo_ok else '>'} {lo:g}"
    return f"in {'[' if lo_ok else '('}{lo:g}, {hi:g}{']' if hi_ok else ')'}"


@dataclass(frozen=True)
class Model:
    """A planar quadruped SLIP pulling a load (docs/model.md sections 4-5).

    ``params`` holds the named parameters of section 4 (see :func:`default_parameters`) with
    the stride-wise swing stiffnesses for :attr:`n_strides` strides; ``options`` selects the
    variant of the dynamics.
    """

    params: Parameters = field(default_factory=default_parameters)
    options: ModelOptions = field(default_factory=ModelOptions)

    @classmethod
    def default(cls, n_strides: int = 1, **values: float) -> "Model":
        return cls(default_parameters(n_strides, **values))

    @property
    def n_strides(self) -> int:
        """Number of strides whose swing stiffnesses the parameters hold."""
        return n_strides_of(self.params)

    def with_params(self, params: Parameters) -> "Model":
        return Model(params, self.options)

    def validate(self, name: str = "") -> "Model":
        """Refuse a model that is not physical, naming the parameter; return the model itself.

        Every parameter of section 4 must be present and physical by :data:`PHYSICAL` (masses,
        inertia, lengths, leg and swing stiffnesses positive; tugline stiffness and friction
        non-negative; ``l_b`` in [0, 1]; the slope within +-90 degrees), whatever its bounds say:
        bounds are the optimiser's, and a solution file may widen them. Run by the command lines
        and :func:`sledmj.io.run.run_solution` before anything is simulated.

        Raises:
            ParameterError: the first missing or unphysical parameter, by name and meaning,
                with its value and what it must be (``name`` prefixes the message).
        """
        where = f"{name}: " if name else ""
        missing = [p for p in PHYSICAL if p not in self.params]
        if missing:
            raise ParameterError(f"{where}missing parameter(s) {', '.join(missing)} "
                                 f"({'; '.join(PHYSICAL[p][4] for p in missing)})")
        if self.n_strides < 1:
            raise ParameterError(f"{where}missing swing stiffnesses: no k_swing_<leg>_0 for every leg")
        for pname, p in self.params.items():
            problem = physical_problem(pname, p.value)
            if problem is not None:
                raise ParameterError(f"{where}parameter {pname!r} {problem}, got {p.value:g}: not a physical model")
        return self

    # Derived quantities shared by every engine --------------------------------------------
    def leg_stiffness(self) -> tuple[float, float]:
        """(k_H, k_F): hind and fore leg stiffness [m g / l0] from ``k`` and ``k_r``."""
        k, kr = self.params.value("k"), self.params.value("k_r")
        if kr <= 0:
            raise ParameterError(f"parameter 'k_r' must be positive, got {kr}")
        return 2 * k / (1 + 1 / kr), 2 * k / (1 + kr)

    def l_b(self) -> float:
        """CoM-to-hip distance after the authors' clamp to [0.1, 0.9]."""
        return float(np.clip(self.params.value("l_b"), *L_B_CLAMP))

    def load_friction(self) -> float:
        """Magnitude of the load's friction force [m g] (always against +x)."""
        mu, th = self.params.value("mu"), self.params.value("theta_s")
        f = mu * np.cos(th)
        return float(f * self.params.value("M_L") if self.options.friction == "scaled" else f)

    def swing_stiffness(self, n_strides: int) -> np.ndarray:
        """(n_strides x 2 x 4): ``[k_pre, k_post]`` per stride and leg (model order).

        Strides beyond those the parameters hold continue with the last stride's ``k_post``.
        """
        return swing_stiffness_table(self.params.valuesdict(), n_strides, extend=True)
