"""Readers and writers of other tools' files.

- `photron`: the Photron codec (``.cih``/``.cihx`` headers, 8/12/16-bit ``.mraw``), memory-mapped;
- other labs' DAQ files, read through a channel map that states each channel's kind, unit,
  position and sign:

  - `daq_files`: `read_daq_file`, the one entry: tells the format by content, reads a fullfield
    session's ``/daq`` itself, hands the rest to a format's module, then assembles the channels
    (one length, one rate, SI units, +y) and the trigger;
  - `channel_map`: the map (`load_channel_map`, `ChannelSpec`, `ChannelMap`), its units and
    sign conventions;
  - `hdf5` (plain HDF5), `tdms` (NI TDMS), `uff58` (UFF dataset 58 time histories): one
    module per format;
  - `daq_common`: what those readers share (`RawChannel`, the limit checks, message helpers).

What belongs here: a format fullfield reads or writes that another tool defines. New readers
(Phantom ``.cine``, image sequences, LabVIEW ``.lvm``, CSV) go here, one module each; a DAQ
format is its module (``is_<format>``, ``read_<format>``) and one line in `daq_files`.
"""
