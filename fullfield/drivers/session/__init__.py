"""The session file: one impact test in one HDF5 file, as ``acquire`` writes it and ``analyze`` reads it.

- `single`: the schema of one test (``/daq``, ``/camera``, ``/trigger``, ``/structure``,
  ``/config``, ``/provenance``, ``/truth``), written atomically, read with every declared size,
  rate and linked file checked;
- `roving`: a roving-hammer test, one DAQ block per hit under ``/roving``.

What belongs here: the layout of fullfield's own session files and nothing else (other tools'
files are in `fullfield.drivers.formats`, how files are written in `fullfield.drivers.storage`).
"""
from fullfield.drivers.session.single import (SCHEMA_VERSION, Session, check_daq_shape, open_h5, read_daq_group,
                                              read_session, read_tree, read_whole, write_daq_group, write_session,
                                              write_tree)
from fullfield.drivers.session.roving import ROVING_GROUP, hit_name, read_roving_group, write_session_ext

__all__ = ["ROVING_GROUP", "SCHEMA_VERSION", "Session", "check_daq_shape", "hit_name", "open_h5", "read_daq_group",
           "read_roving_group", "read_session", "read_tree", "read_whole", "write_daq_group", "write_session",
           "write_session_ext", "write_tree"]
