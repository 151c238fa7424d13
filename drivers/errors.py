"""The exception family of fullfield.

Every error the package raises on bad input derives from `FullfieldError`, so
the command-line tools can print its one-line message and exit non-zero.
Each message says what was wrong, where (file, key, channel) and what to do.

- `ArgumentError`: a function's argument cannot be used (also a `ValueError`);
- `FormatError`: a file is damaged or of an unknown format;
- `ConfigError`: a configuration key or value is invalid;
- `DriverError`: a device failed, timed out or is missing;
- ``analysis.AnalysisError``: an analysis cannot give a trustworthy answer on its data.
"""
from __future__ import annotations

__all__ = ["ArgumentError", "ConfigError", "DriverError", "FormatError", "FullfieldError"]


class FullfieldError(Exception):
    """Base of every error fullfield raises on purpose."""


class ArgumentError(FullfieldError, ValueError):
    """A function was called with an argument it cannot take: a wrong shape, type or range.

    It is also a `ValueError` (as numpy's ``AxisError`` is), so ``except ValueError`` catches
    it as users of numerical libraries expect. Raised before any long work starts.
    """


class FormatError(FullfieldError):
    """A file is damaged, inconsistent or of an unknown format."""


class ConfigError(FullfieldError):
    """A configuration is invalid: an unknown key, a wrong type, an impossible value."""


class DriverError(FullfieldError):
    """A device failed, timed out, was used out of order or is not installed."""
