"""Engines: one interface (:class:`Engine`), two implementations (analytic, MuJoCo)."""

from sledmj.engines.base import Engine, get_engine

__all__ = ["Engine", "get_engine"]
