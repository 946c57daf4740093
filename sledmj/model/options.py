"""Model options: the two places where the authors' code departs from textbook physics."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

SwingOption = Literal["authors", "consistent"]
FrictionOption = Literal["authors", "scaled"]


@dataclass(frozen=True)
class ModelOptions:
    """Which variant of the dynamics an engine integrates.

    swing:
        ``"authors"`` (default): the swing-leg equation of the authors' code, which leaves the
        tugline's pull on the hip out (docs/model.md section 5). ``"consistent"``: the swing leg feels
        the torso's full acceleration, tugline included, as a real small foot mass would.
    friction:
        ``"authors"`` (default): load friction force ``mu cos(theta_s)``, not scaled by the load
        mass, always against +x. ``"scaled"``: ``mu M_L cos(theta_s)`` (Coulomb friction of a
        load of mass ``M_L`` on the ground), still always against +x.
    """

    swing: SwingOption = "authors"
    friction: FrictionOption = "authors"

    def __post_init__(self) -> None:
        if self.swing not in ("authors", "consistent"):
            raise ValueError(f"ModelOptions.swing must be 'authors' or 'consistent', got {self.swing!r}")
        if self.friction not in ("authors", "scaled"):
            raise ValueError(f"ModelOptions.friction must be 'authors' or 'scaled', got {self.friction!r}")
