"""Stability of periodic gallops: Floquet multipliers of the apex return map (:mod:`.floquet`)."""

from sledmj.stability.floquet import SECTION_COORDINATES, Floquet, ReturnMap, ReturnMapError, floquet

__all__ = ["Floquet", "ReturnMap", "ReturnMapError", "SECTION_COORDINATES", "floquet"]
