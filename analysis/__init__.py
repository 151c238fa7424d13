"""Numerics and the ``analyze`` pipeline: DIC, FRFs, EMA, FE models, correlation, updating."""
from analysis.errors import AnalysisError

__all__ = ["AnalysisError"]
