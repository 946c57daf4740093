"""The quadruped-load system: named parameters plus options, and what engines derive from them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sledmj.errors import ParameterError
from sledmj.model.options import ModelOptions
from sledmj.model.parameters import Parameters, default_parameters, n_strides_of, swing_stiffness_table

#: The authors' code clamps the CoM-to-hip distance into this range before use.
L_B_CLAMP = (0.1, 0.9)


@dataclass(frozen=True)
class Model:
    """A planar quadruped SLIP pulling a load (MODEL.md sections 4-5).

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
