"""The one gait table: which gallop a stride is, from its touchdown order, its phase-lag signs
or a timing vector (docs/model.md section 2; the lead side is the hind lead).

Limbs are anatomical (:data:`sledmj.model.legs.LIMBS`: ``LH, LF, RF, RH``).
"""

from __future__ import annotations

from typing import Final, Sequence

import numpy as np

from sledmj.model.layout import TIMING_TD
from sledmj.model.legs import LIMBS

GAITS: Final[tuple[str, str, str, str]] = ("TranL", "TranR", "RotL", "RotR")
OTHER: Final[str] = "other"
#: Every stride label: the four gallops, then :data:`OTHER`.
LABELS: Final[tuple[str, ...]] = (*GAITS, OTHER)

TOUCHDOWN_ORDERS: Final[dict[tuple[str, ...], str]] = {
    ("RH", "LH", "RF", "LF"): "TranL",
    ("LH", "RH", "LF", "RF"): "TranR",
    ("RH", "LH", "LF", "RF"): "RotL",
    ("LH", "RH", "RF", "LF"): "RotR",
}
"""Touchdown order within a stride -> gallop."""

#: Signs of the fore and hind phase lags, ``(d_f > 0, d_h > 0)`` -> gallop (the same gallops as
#: :data:`TOUCHDOWN_ORDERS`: ``d_f = t_LF - t_RF``, ``d_h = t_LH - t_RH``, wrapped).
SIGN_GAITS: Final[dict[tuple[bool, bool], str]] = {
    (True, True): "TranL", (False, False): "TranR", (False, True): "RotL", (True, False): "RotR",
}


def gait_of_order(order: Sequence[str]) -> str:
    """The gallop of a touchdown order (limb names, first to land first), or :data:`OTHER`."""
    return TOUCHDOWN_ORDERS.get(tuple(order), OTHER)


def gait_from_signs(d_f: float, d_h: float) -> str:
    """The gallop whose phase-lag signs ``(d_f, d_h)`` these are, or :data:`OTHER` if one is 0."""
    if d_f == 0 or d_h == 0:
        return OTHER
    return SIGN_GAITS[(d_f > 0, d_h > 0)]


def gait_of_timing(timing: Sequence[float]) -> str:
    """Gallop named by the touchdown order of an anatomical timing vector, or :data:`OTHER`
    (also when two touchdowns coincide to 12 decimals)."""
    tv = np.mod(np.asarray(timing, dtype=float), 1.0)
    td = {limb: tv[TIMING_TD[j]] for j, limb in enumerate(LIMBS)}
    if len(set(np.round(list(td.values()), 12))) < 4:
        return OTHER
    return gait_of_order(sorted(td, key=td.get))
