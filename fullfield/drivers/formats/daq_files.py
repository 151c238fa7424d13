"""DAQ recordings made elsewhere, read into a `DaqRecord` through a channel map.

Another lab's DAQ file says little we can trust about what its channels are; a *channel map*
(`channel_map.load_channel_map`, a small YAML file) says it once, explicitly, and
`read_daq_file` then reads the file into SI units in the structure frame (+y up, the hammer
pushing along +y).

Formats, told by content (the suffix only where the content says nothing), one module each:

- ``"session"``: an HDF5 file with a fullfield ``/daq`` group (`drivers.session`); it needs
  no map and states its own trigger; read here;
- ``"hdf5"``: any other HDF5 file (`hdf5`); a source is a dataset path (``/force``), a 1-D
  dataset per channel or a 2-D array with a ``column`` per channel; the rate from the map or an
  attribute ``sample_rate``, ``fs``, ``sampling_rate`` or ``dt`` of the dataset or the file's root;
- ``"tdms"``: NI TDMS (`tdms`, npTDMS); a source is ``"group/channel"``; the rate from
  ``wf_increment``, the unit checked against ``unit_string``;
- ``"uff"``: universal file format dataset 58 time histories (`uff58`, pyuff); a source is a
  record's 0-based index in the file or its ID line 1; the rate from the abscissa increment, the
  unit checked against the ordinate's units label.

A new format is a module beside these (``is_<format>(head, suffix)`` and
``read_<format>(path, channel_map, allow_external)`` returning `daq_common.RawChannel` rows,
its limits checked with `daq_common`) and one line in ``_BY_CONTENT`` below. What every format
shares is done here: telling the format, assembling the channels (one length, one rate, no NaN,
SI units, +y) and the trigger.

The trigger is never guessed: only a session file, the map or the caller states it.

A file from elsewhere is read as it declares itself only within `drivers.limits`: its sample
rate, its channels' lengths (known before their samples are read) and the memory they need are
checked first; an HDF5 file's external links, external raw storage and virtual datasets (files
it would make the reader open) are refused unless the caller trusts it (``allow_external``).
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import h5py
import numpy as np

from fullfield.drivers.errors import ArgumentError, ConfigError, FormatError
from fullfield.drivers.formats.channel_map import MAP_KEYS, SPEC_KEYS, ChannelMap
from fullfield.drivers.formats.daq_common import RawChannel, is_int, one_line_reason
from fullfield.drivers.formats.hdf5 import read_hdf5
from fullfield.drivers.formats.tdms import is_tdms, read_tdms
from fullfield.drivers.formats.uff58 import is_uff58, read_uff58
from fullfield.drivers.records import SI_UNITS, ChannelInfo, DaqRecord
from fullfield.drivers.session import SCHEMA_VERSION, read_daq_group
from fullfield.drivers.storage.h5confine import check_confined

__all__ = ["FORMATS", "ForeignDaq", "read_daq_file"]


class _Format(NamedTuple):
    """A format told by its first bytes (or its suffix), after HDF5."""

    name: str  # as FORMATS and ForeignDaq.format name it
    label: str  # as the error for a file of no known format names it
    sniff: Callable[[bytes, str], bool]  # (the file's first 512 bytes, its suffix in lower case)
    read: Callable[[Path, ChannelMap, bool], list[RawChannel]]  # (path, map, allow_external)


# The formats besides HDF5, in the order they are tried. A new format: its module, and a line here.
_BY_CONTENT = (
    _Format("tdms", "TDMS", is_tdms, read_tdms),
    _Format("uff", "UFF", is_uff58, read_uff58),
)
FORMATS = ("session", "hdf5") + tuple(f.name for f in _BY_CONTENT)
_READERS = {"hdf5": read_hdf5, **{f.name: f.read for f in _BY_CONTENT}}
_HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")


@dataclass(frozen=True)
class ForeignDaq:
    """A DAQ recording read by `read_daq_file`, with where its facts came from.

    Parameters
    ----------
    record : DaqRecord
        The samples, shape (n_channels, n_samples), in SI units and the structure frame (+y),
        ``ChannelInfo.position`` in m; ``ChannelInfo.direction`` is what the file's sensor
        measured (``"+y"`` or ``"-y"``, the samples already turned to +y), or a session file's
        own entry.
    format : {"session", "hdf5", "tdms", "uff"}
        The format the file was read as.
    trigger_source : {"file", "stated"} or None
        Who said where the trigger is: the file (a session file), the map or the caller
        (``"stated"``), or nobody (None: ``record.trigger_index`` is then 0 and the caller
        must decide).
    source : str
        The path read.
    """

    record: DaqRecord
    format: str
    trigger_source: str | None
    source: str


def read_daq_file(
    path: str | os.PathLike[str],
    channel_map: ChannelMap | None = None,
    *,
    trigger_sample: int | None = None,
    allow_external: bool = False,
) -> ForeignDaq:
    """Read a DAQ recording (a fullfield session file, or another lab's file) into a `DaqRecord`.

    Parameters
    ----------
    path : str or path-like
        The file: a fullfield session (or DAQ) file with a ``/daq`` group, a plain HDF5 file, an
        NI TDMS file or a UFF file of dataset 58 time histories; told apart by content.
    channel_map : ChannelMap or None
        What each channel of a foreign file is (`channel_map.load_channel_map`); required for every format
        but a session file, which describes its own channels and takes none.
    trigger_sample : int or None
        Index of the sample at the trigger; it wins over the map's ``trigger_sample`` and over a
        session file's trigger index.
    allow_external : bool
        Read an HDF5 file (a session file too) that names other files: external links, external
        raw storage, virtual datasets. False by default, whatever the path they name: a DAQ file
        from elsewhere is not trusted to make the reader open files (`drivers.storage.h5confine.check_confined`).

    Returns
    -------
    ForeignDaq
        The record, shape (n_channels, n_samples) in SI units, +y, in the map's channel order,
        with the format read and the source of its trigger index.

    Raises
    ------
    FormatError
        When the file is missing, unreadable, damaged or of no known format (a damaged TDMS
        file's first npTDMS warning is quoted: nothing is printed), when its channels differ in
        length or sample rate, or hold NaN or infinite samples; when an HDF5 file names other
        files and `allow_external` is False; when a rate is over
        `drivers.limits.MAX_SAMPLE_RATE_HZ`, a channel declares more than
        `drivers.limits.MAX_SAMPLES` samples, or the record would not fit in memory (all
        before the samples are read).
    ConfigError
        When a foreign file has no map, a map's source is not in the file (the error lists what
        is), the file's unit or sample rate contradicts the map's, or no sample rate is known.
    ArgumentError
        On a map given for a session file, or a trigger sample outside the record.
    """
    path = Path(path)
    if trigger_sample is not None and not (is_int(trigger_sample) and trigger_sample >= 0):
        raise ArgumentError(f"trigger_sample must be an integer >= 0, got {trigger_sample!r}")
    if channel_map is not None and not isinstance(channel_map, ChannelMap):
        raise ArgumentError(f"channel_map must be a ChannelMap (see load_channel_map), got "
                            f"{type(channel_map).__name__}")
    fmt = _detect(path, allow_external)
    if fmt == "session":
        return _read_session_daq(path, channel_map, trigger_sample, allow_external)
    if channel_map is None:
        raise ConfigError(
            f"{path}: a {fmt} DAQ file needs a channel map (read_daq_file(path, load_channel_map(...))) "
            f"saying what each channel is: top-level keys {', '.join(MAP_KEYS)}; each entry of "
            f"channels: {', '.join(SPEC_KEYS)}"
        )
    try:
        raw = _READERS[fmt](path, channel_map, allow_external)
    except OSError as exc:  # a read failing halfway (a vanished share, a truncated file)
        raise FormatError(f"{path}: cannot read the {fmt} file ({one_line_reason(exc)})") from exc
    record = _assemble(path, channel_map, raw)
    stated = trigger_sample if trigger_sample is not None else channel_map.trigger_sample
    if stated is None:
        return ForeignDaq(record, fmt, None, str(path))
    by = "trigger_sample=" if trigger_sample is not None else "the channel map's trigger_sample "
    _check_trigger(path, stated, record.n_samples, by)
    record.trigger_index = int(stated)
    return ForeignDaq(record, fmt, "stated", str(path))


def _detect(path: Path, allow_external: bool = False) -> str:
    if not path.is_file():
        raise FormatError(f"{path}: DAQ file not found")
    try:
        with path.open("rb") as fh:
            head = fh.read(512)
        is_hdf5 = h5py.is_hdf5(path)
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the DAQ file ({one_line_reason(exc)})") from exc
    suffix = path.suffix.lower()
    if is_hdf5:
        try:
            with h5py.File(path, "r") as h5:
                check_confined(h5, None, allow_external, path)  # before /daq is looked up: it may be a link
                daq = h5.get("daq")
                ours = isinstance(daq, h5py.Group) and "data" in daq and "channel_name" in daq.attrs
        except OSError as exc:
            raise FormatError(f"{path}: damaged HDF5 file ({one_line_reason(exc)})") from exc
        return "session" if ours else "hdf5"
    for fmt in _BY_CONTENT:
        if fmt.sniff(head, suffix):
            return fmt.name
    if suffix in _HDF5_SUFFIXES:
        raise FormatError(f"{path}: not an HDF5 file (no HDF5 signature); damaged or misnamed")
    labels = ["HDF5"] + [fmt.label for fmt in _BY_CONTENT]
    raise FormatError(f"{path}: unknown DAQ file format (not {', '.join(labels[:-1])} or {labels[-1]} by its "
                      f"content); readable formats: {', '.join(FORMATS)}")


def _read_session_daq(path: Path, channel_map: ChannelMap | None, trigger_sample: int | None,
                      allow_external: bool = False) -> ForeignDaq:
    if channel_map is not None:
        raise ArgumentError(f"{path}: a fullfield session file describes its own channels; call "
                            "read_daq_file without a channel map")
    try:
        with h5py.File(path, "r") as h5:
            check_confined(h5, None, allow_external, path)
            version = h5.attrs.get("schema_version")
            if version is not None:
                version = version.decode() if isinstance(version, bytes) else str(version)
                if version.split(".")[0] != SCHEMA_VERSION.split(".")[0]:
                    raise FormatError(f"{path}: session schema version {version} is not supported (this "
                                      f"fullfield reads {SCHEMA_VERSION.split('.')[0]}.x)")
            record = read_daq_group(h5["daq"], path)
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the session file ({one_line_reason(exc)})") from exc
    except (KeyError, ValueError, TypeError) as exc:
        raise FormatError(f"{path}: malformed /daq group ({one_line_reason(exc)})") from exc
    if trigger_sample is None:
        return ForeignDaq(record, "session", "file", str(path))
    _check_trigger(path, trigger_sample, record.n_samples, "trigger_sample=")
    record.trigger_index = int(trigger_sample)
    return ForeignDaq(record, "session", "stated", str(path))


# -- assembling ----------------------------------------------------------------
def _assemble(path: Path, channel_map: ChannelMap, raw: list[RawChannel]) -> DaqRecord:
    specs = channel_map.channels
    lengths = {spec.name: r.samples.size for spec, r in zip(specs, raw)}
    if len(set(lengths.values())) > 1:
        raise FormatError(f"{path}: channels differ in length: "
                          f"{', '.join(f'{n} {k} samples' for n, k in lengths.items())}; fullfield needs "
                          "one length")
    rates: dict[str, float] = {}
    for spec, r in zip(specs, raw):
        if r.rate is None and channel_map.sample_rate is None:
            raise ConfigError(f"{path}: no sample rate for channel {spec.name!r} (looked for {r.rate_where}); "
                              "give sample_rate (Hz) in the channel map")
        if r.rate is not None and channel_map.sample_rate is not None \
                and not math.isclose(r.rate, channel_map.sample_rate, rel_tol=max(1e-9, r.rate_rel_tol)):
            raise ConfigError(f"{path}: channel {spec.name!r} is sampled at {r.rate:g} Hz by the file "
                              f"({r.rate_where}), but the channel map says sample_rate {channel_map.sample_rate:g} Hz")
        # Where both say it (and agree), the map's: it may be more precise than the file's text.
        if channel_map.sample_rate is not None:
            rates[spec.name] = float(channel_map.sample_rate)
        else:
            assert r.rate is not None  # refused above where neither the file nor the map gives it
            rates[spec.name] = r.rate
    first = next(iter(rates.values()))
    if any(not math.isclose(rate, first, rel_tol=1e-9) for rate in rates.values()):
        raise FormatError(f"{path}: channels differ in sample rate: "
                          f"{', '.join(f'{n} {v:g} Hz' for n, v in rates.items())}; fullfield needs one rate")
    rows = []
    for spec, r in zip(specs, raw):
        bad = np.flatnonzero(~np.isfinite(r.samples))
        if bad.size:
            raise FormatError(f"{path}: channel {spec.name!r} (source {spec.source!r}) holds {bad.size} NaN "
                              f"or infinite samples, the first at sample {bad[0]}")
        sign = -1.0 if spec.direction == "-y" else 1.0  # into the structure frame, +y up
        rows.append(r.samples * (sign * spec.factor))
    infos = tuple(
        ChannelInfo(spec.name, spec.kind, SI_UNITS[spec.kind],
                    float(spec.sensitivity) if spec.sensitivity is not None else 1.0,
                    None if spec.position is None else float(spec.position), spec.direction)
        for spec in specs
    )
    data = np.vstack(rows) if rows else np.zeros((0, 0))
    try:
        return DaqRecord(data=data, sample_rate=first, channels=infos)
    except FormatError as exc:
        raise FormatError(f"{path}: {exc}") from exc


def _check_trigger(path: Path, index: int, n_samples: int, by: str) -> None:
    if not 0 <= index < n_samples:
        raise ArgumentError(f"{path}: {by}{index} is outside the record's {n_samples} samples "
                            f"(0 to {n_samples - 1})")
