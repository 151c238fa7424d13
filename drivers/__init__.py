"""Device protocols, the records they return, real backends and file formats.

The bottom layer of fullfield: it imports nothing of ``analysis``, ``sim`` or
``acquire``. Vendor libraries (nidaqmx, pyserial) are imported only inside
their backend modules.
"""
from drivers.errors import ArgumentError, ConfigError, DriverError, FormatError, FullfieldError

__all__ = ["ArgumentError", "ConfigError", "DriverError", "FormatError", "FullfieldError"]
