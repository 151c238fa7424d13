"""Errors of the analysis layer."""
from __future__ import annotations

from drivers.errors import FullfieldError


class AnalysisError(FullfieldError):
    """An analysis cannot give a trustworthy answer on its input (say what to change)."""
