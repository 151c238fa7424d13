"""The exception family of fullfield.

Every error the package raises on bad input derives from `FullfieldError`, so
the command-line tools can print its one-line message and exit non-zero.
Each message says what was wrong, where (file, key, channel) and what to do.
"""
from __future__ import annotations


class FullfieldError(Exception):
    """Base of every error fullfield raises on purpose."""


class FormatError(FullfieldError):
    """A file is damaged, inconsistent or of an unknown format."""


class ConfigError(FullfieldError):
    """A configuration is invalid: an unknown key, a wrong type, an impossible value."""


class DriverError(FullfieldError):
    """A device failed, timed out, was used out of order or is not installed."""
