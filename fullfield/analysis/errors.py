"""Errors of the analysis layer.

`AnalysisError` says that an analysis cannot give a trustworthy answer on its data (modes
that do not pair, a band without modes, a subset without texture) and what to change.
A call with an unusable argument raises the family's `ArgumentError` (also a `ValueError`).
"""
from __future__ import annotations

from fullfield.drivers.errors import ArgumentError, FullfieldError

__all__ = ["AnalysisError", "ArgumentError"]


class AnalysisError(FullfieldError):
    """An analysis cannot give a trustworthy answer on its input (say what to change)."""
