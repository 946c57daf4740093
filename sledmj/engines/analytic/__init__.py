"""The analytic engine (reference physics): see :class:`AnalyticEngine`."""

from sledmj.engines.analytic.engine import AnalyticEngine, DenseOutput

__all__ = ["AnalyticEngine", "DenseOutput"]
