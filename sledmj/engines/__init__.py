"""Engines: one interface (:class:`Engine`), two implementations (analytic, MuJoCo)."""

from sledmj.engines.base import MODES, Capabilities, Engine, Runner, get_engine, require

__all__ = ["MODES", "Capabilities", "Engine", "Runner", "get_engine", "require"]
