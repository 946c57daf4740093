"""The analytic engine (reference physics): see :class:`AnalyticEngine`."""

from sledmj.engines.analytic.engine import AnalyticEngine, AnalyticRunner, DenseOutput

__all__ = ["AnalyticEngine", "AnalyticRunner", "DenseOutput"]
