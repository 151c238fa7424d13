"""The installed fullfield's version, for provenance, ``--version`` and the report."""
from __future__ import annotations

from importlib import metadata

__all__ = ["package_version"]


def package_version() -> str:
    """The version of the installed ``fullfield`` distribution.

    Returns
    -------
    str
        The distribution's version string, or ``"unknown"`` when it is not installed.
    """
    try:
        return metadata.version("fullfield")
    except metadata.PackageNotFoundError:
        return "unknown"
