"""The bottom floor: the records devices return, the devices themselves, files and their formats.

Sub-packages, each with its own job (its docstring says what belongs there):

- `devices`: the `Camera`, `DAQ` and `Trigger` protocols, the real backends and the registry;
- `formats`: other tools' files (Photron video, other labs' DAQ files and their channel maps);
- `storage`: atomic writes, file sets published together, HDF5 written safely and read confined;
- `session`: fullfield's own session file (one test, or a roving-hammer test).

Beside them, the modules every floor uses: `records` (`DaqRecord`, `VideoRecord`, ...),
`errors` (the exception family), `config` (typed config sections and the one YAML reader),
`limits` (the sizes and rates accepted), `version`, `program_exit`.

It imports nothing of ``analysis``, ``sim`` or ``acquire``. Vendor libraries (nidaqmx,
pyserial) are imported only inside their backend modules. The names a user starts from are
here (loaded when first used):
"""
from __future__ import annotations

from typing import Any

from fullfield.drivers.errors import ArgumentError, ConfigError, DriverError, FormatError, FullfieldError, StorageError

__all__ = ["ArgumentError", "ChannelInfo", "ConfigError", "DaqRecord", "DriverError", "FormatError", "FullfieldError",
           "StorageError", "VideoRecord", "load_channel_map", "open_video", "read_daq_file", "read_session",
           "write_session"]

#: Name -> module of the names loaded when first used (importing them all would load h5py and
#: the Photron codec for every ``from fullfield.drivers.errors import ...``).
_LAZY = {"ChannelInfo": "fullfield.drivers.records", "DaqRecord": "fullfield.drivers.records",
         "VideoRecord": "fullfield.drivers.records", "read_session": "fullfield.drivers.session",
         "write_session": "fullfield.drivers.session", "open_video": "fullfield.drivers.formats.photron",
         "read_daq_file": "fullfield.drivers.formats.daq_files",
         "load_channel_map": "fullfield.drivers.formats.channel_map"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fullfield.drivers' has no attribute {name!r}")
