"""DAQ recordings made elsewhere, read into a `DaqRecord` through a channel map.

Another lab's DAQ file says little we can trust about what its channels are: names in its own
language, units in its own habits, sensors mounted up or down. A *channel map* (a small YAML
file, `load_channel_map`) says it once, explicitly; `read_daq_file` then reads the file into
SI units in the structure frame (+y up, the hammer pushing along +y)::

    sample_rate: 51200          # Hz, only where the file does not give it
    trigger_sample: 2048        # optional: the sample at the trigger
    samples_axis: 1             # optional: for 2-D HDF5 arrays, the axis over samples
    channels:
      - {source: Untitled/Kraft, name: force, kind: force, unit: kN, position: 0.1, direction: "+y"}
      - {source: Untitled/Beschl1, name: acc1, kind: acceleration, unit: g, position: 0.1,
         direction: "-y"}         # mounted upside down: its samples are negated
      - {source: Untitled/Beschl2, name: acc2, kind: acceleration, unit: V, sensitivity: 0.00102,
         position: 0.3, direction: "+y"}   # V per m/s^2

Formats, told by content (the suffix only where the content says nothing):

- ``"session"``: an HDF5 file with a fullfield ``/daq`` group (`drivers.session`); it needs
  no map and states its own trigger;
- ``"hdf5"``: any other HDF5 file; a source is a dataset path (``/force``), a 1-D dataset per
  channel or a 2-D array with a ``column`` per channel; the rate from the map or an attribute
  ``sample_rate``, ``fs``, ``sampling_rate`` or ``dt`` of the dataset or the file's root;
- ``"tdms"``: NI TDMS (npTDMS); a source is ``"group/channel"``; the rate from
  ``wf_increment``, the unit checked against ``unit_string``;
- ``"uff"``: universal file format dataset 58 time histories (pyuff); a source is a record's
  0-based index in the file or its ID line 1; the rate from the abscissa increment, the unit
  checked against the ordinate's units label.

The trigger is never guessed: only a session file, the map or the caller states it.

A file from elsewhere is read as it declares itself only within `drivers.limits`: its sample
rate, its channels' lengths (known before their samples are read) and the memory they need are
checked first; an HDF5 file's external links, external raw storage and virtual datasets (files
it would make the reader open) are refused unless the caller trusts it (``allow_external``).
"""
from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from drivers.config import FieldError, load_yaml, read_text_file, refuse_unknown_keys
from drivers.errors import ArgumentError, ConfigError, FormatError
from drivers.limits import MAX_CHANNELS, MAX_SAMPLE_RATE_HZ, MAX_SAMPLES, check_fits_memory
from drivers.nidaq_settings import POUND_FORCE, STANDARD_GRAVITY
from drivers.records import CHANNEL_KINDS, SI_UNITS, ChannelInfo, DaqRecord
from drivers.h5confine import check_confined
from drivers.session import SCHEMA_VERSION, read_daq_group

__all__ = [
    "DIRECTIONS", "FORMATS", "RATE_ATTRIBUTES", "UNITS", "ChannelMap", "ChannelSpec", "ForeignDaq",
    "load_channel_map", "parse_channel_map", "read_daq_file",
]

FORMATS = ("session", "hdf5", "tdms", "uff")
DIRECTIONS = ("+y", "-y")
# HDF5 attributes that may hold the sample rate, in the order they are looked for ("dt": 1/rate).
RATE_ATTRIBUTES = ("sample_rate", "fs", "sampling_rate", "dt")
# Units a map may state for the samples as stored, per kind: the factor to the kind's SI unit.
# Volts ("V", "mV") are accepted for every kind besides, through the channel's sensitivity.
UNITS: dict[str, dict[str, float]] = {
    "force": {"N": 1.0, "kN": 1e3, "lbf": POUND_FORCE},
    "acceleration": {"m/s^2": 1.0, "g": STANDARD_GRAVITY, "mm/s^2": 1e-3},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
    "displacement": {"m": 1.0, "mm": 1e-3},
    "voltage": {"V": 1.0, "mV": 1e-3},
}
_VOLTS = {"V": 1.0, "mV": 1e-3}
# Spellings of the same unit that files (and people) use; compared after this normalisation.
_ALIASES = {
    "m/s2": "m/s^2", "m/s**2": "m/s^2", "m/s\u00b2": "m/s^2", "m s^-2": "m/s^2", "m/sec^2": "m/s^2",
    "mm/s2": "mm/s^2", "mm/s**2": "mm/s^2", "mm/s\u00b2": "mm/s^2",
    "newton": "N", "newtons": "N", "Newton": "N", "Newtons": "N",
    "kilonewton": "kN", "KN": "kN", "lb": "lbf", "lbs": "lbf",
    "G": "g", "gn": "g", "g0": "g",
    "volt": "V", "volts": "V", "Volt": "V", "Volts": "V", "millivolts": "mV", "Millivolts": "mV",
    "meter": "m", "meters": "m", "metre": "m", "metres": "m",
}
_KNOWN_UNITS = {u for table in UNITS.values() for u in table}
_MAP_KEYS = ("channels", "sample_rate", "trigger_sample", "samples_axis")
_SPEC_KEYS = ("source", "name", "kind", "unit", "position", "direction", "sensitivity", "column")
_REQUIRED = ("source", "name", "kind", "unit", "direction")
_POSITIONED = ("force", "acceleration")  # kinds whose position the analysis needs
_LIST_MAX = 20  # names listed in an error before "..."
_WARNING_CHARS = 200  # of a library's warning quoted in an error
_RATE_LIMIT = f"fullfield's limit of {MAX_SAMPLE_RATE_HZ:g} Hz (MAX_SAMPLE_RATE_HZ in drivers/limits.py)"


@dataclass(frozen=True)
class ChannelSpec:
    """One entry of a channel map: where a channel's samples are and what they mean.

    Parameters
    ----------
    source : str
        Where the samples are: an HDF5 dataset path (``"/force"``, ``"/data"``), a TDMS
        ``"group/channel"``, or a UFF record (its 0-based index in the file as text, or the
        record's ID line 1).
    name : str
        Our channel name, unique in the map (``"force"``, ``"acc1"``).
    kind : str
        One of `drivers.records.CHANNEL_KINDS`.
    unit : str
        Unit of the samples as stored in the file: one of `UNITS` for `kind` (SI, or ``"kN"``,
        ``"lbf"``, ``"g"`` = 9.80665 m/s^2, ``"mm/s^2"``, ``"mm/s"``, ``"mm"``), or ``"V"`` /
        ``"mV"`` with a `sensitivity`.
    position : float or None
        Position along the beam from its left end, m; required for force and acceleration,
        None allowed for the other kinds.
    direction : {"+y", "-y"}
        The structure-frame direction (+y up, the hammer pushing along +y) that a positive
        sample means; ``"-y"`` samples are negated on reading. Never defaulted.
    sensitivity : float or None
        V per SI unit of `kind` (V/N, V/(m/s^2)...), for a channel of a physical kind stored
        in volts; None otherwise.
    column : int or None
        For a 2-D HDF5 dataset: the 0-based index, across the samples axis, of this channel's
        samples; None for 1-D sources.

    Raises
    ------
    drivers.config.FieldError
        (an `ArgumentError`) naming the field whose value cannot be used.
    """

    source: str
    name: str
    kind: str
    unit: str
    position: float | None
    direction: str
    sensitivity: float | None = None
    column: int | None = None

    def __post_init__(self) -> None:
        for key in ("source", "name"):
            value = getattr(self, key)
            if not isinstance(value, str) or not value.strip():
                raise FieldError(key, f"must be non-empty text, got {value!r}")
        if self.kind not in CHANNEL_KINDS:
            raise FieldError("kind", f"{self.kind!r} is unknown; valid kinds: {', '.join(CHANNEL_KINDS)}")
        if not isinstance(self.unit, str) or _unit(self.unit) not in {**UNITS[self.kind], **_VOLTS}:
            known = list(UNITS[self.kind]) + [u for u in _VOLTS if u not in UNITS[self.kind]]
            raise FieldError("unit", f"{self.unit!r} is not a known unit for a {self.kind} channel; "
                                     f"known: {', '.join(known)}")
        if self.direction not in DIRECTIONS:
            raise FieldError("direction", f"must be '+y' or '-y' (the structure-frame direction a "
                                          f"positive sample means), got {self.direction!r}")
        if self.position is None:
            if self.kind in _POSITIONED:
                raise FieldError("position", f"is required for a {self.kind} channel "
                                             "(m along the beam from its left end)")
        elif not _is_number(self.position) or not math.isfinite(self.position) or self.position < 0:
            raise FieldError("position", f"must be a finite number >= 0 (m from the beam's left end), "
                                         f"got {self.position!r}")
        in_volts = _unit(self.unit) in _VOLTS and self.kind != "voltage"
        if self.sensitivity is None:
            if in_volts:
                raise FieldError("sensitivity", f"is required for a {self.kind} channel stored in "
                                                f"{self.unit} (V per {SI_UNITS[self.kind]})")
        elif not in_volts:
            raise FieldError("sensitivity", f"applies only to a force, acceleration, velocity or "
                                            f"displacement channel stored in V or mV, not to a "
                                            f"{self.kind} channel in {self.unit}")
        elif not _is_number(self.sensitivity) or not math.isfinite(self.sensitivity) or self.sensitivity <= 0:
            raise FieldError("sensitivity", f"must be a positive number (V per {SI_UNITS[self.kind]}), "
                                            f"got {self.sensitivity!r}")
        if self.column is not None and not (_is_int(self.column) and self.column >= 0):
            raise FieldError("column", f"must be an integer >= 0, got {self.column!r}")

    @property
    def factor(self) -> float:
        """What multiplies a stored sample to give it in the kind's SI unit (direction aside)."""
        unit = _unit(self.unit)
        if unit in _VOLTS and self.kind != "voltage":
            return _VOLTS[unit] / float(self.sensitivity)  # volts over V per SI unit
        return UNITS[self.kind][unit]


@dataclass(frozen=True)
class ChannelMap:
    """What each channel of a foreign DAQ file is, and what the file does not say.

    Parameters
    ----------
    channels : tuple of ChannelSpec
        The channels to read, in the order of the record's rows; names unique; at most
        `drivers.limits.MAX_CHANNELS`.
    sample_rate : float or None
        Sample rate, Hz, for files that do not give it; where the file gives one too, they must
        agree. At most `drivers.limits.MAX_SAMPLE_RATE_HZ`.
    trigger_sample : int or None
        Index of the sample at which the trigger fired, where the map states it.
    samples_axis : {0, 1} or None
        For 2-D HDF5 arrays: the axis that runs over samples (None: the longer one).

    Raises
    ------
    drivers.config.FieldError
        (an `ArgumentError`) naming the field whose value cannot be used.
    """

    channels: tuple[ChannelSpec, ...]
    sample_rate: float | None = None
    trigger_sample: int | None = None
    samples_axis: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        if not self.channels:
            raise FieldError("channels", "must list at least one channel")
        for i, spec in enumerate(self.channels):
            if not isinstance(spec, ChannelSpec):
                raise FieldError(f"channels[{i}]", f"must be a ChannelSpec, got {type(spec).__name__}")
        seen: dict[str, int] = {}
        for i, spec in enumerate(self.channels):
            if spec.name in seen:
                raise FieldError(f"channels[{i}].name",
                                 f"{spec.name!r} is already the name of channels[{seen[spec.name]}]; "
                                 "names must be unique")
            seen[spec.name] = i
        if len(self.channels) > MAX_CHANNELS:
            raise FieldError("channels", f"lists {len(self.channels)} channels, over fullfield's limit of "
                                         f"{MAX_CHANNELS} (MAX_CHANNELS in drivers/limits.py)")
        if self.sample_rate is not None and not (
                _is_number(self.sample_rate) and math.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise FieldError("sample_rate", f"must be a positive number of Hz, got {self.sample_rate!r}")
        if self.sample_rate is not None and self.sample_rate > MAX_SAMPLE_RATE_HZ:
            raise FieldError("sample_rate", f"{self.sample_rate:g} Hz is over {_RATE_LIMIT}")
        if self.trigger_sample is not None and not (_is_int(self.trigger_sample) and self.trigger_sample >= 0):
            raise FieldError("trigger_sample", f"must be an integer >= 0, got {self.trigger_sample!r}")
        if self.samples_axis is not None and not (_is_int(self.samples_axis) and self.samples_axis in (0, 1)):
            raise FieldError("samples_axis", f"must be 0 or 1, got {self.samples_axis!r}")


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


def load_channel_map(path: str | os.PathLike[str]) -> ChannelMap:
    """Read a channel map from a YAML file.

    Parameters
    ----------
    path : str or path-like
        The YAML file: top-level keys ``channels`` (a list of entries with keys ``source``,
        ``name``, ``kind``, ``unit``, ``position``, ``direction``, optional ``sensitivity``
        and ``column``), optional ``sample_rate`` (Hz), ``trigger_sample`` and
        ``samples_axis``. YAML 1.2 floats (``5.12e4``) read as numbers.

    Returns
    -------
    ChannelMap
        The validated map.

    Raises
    ------
    ConfigError
        When the file cannot be read or is not valid YAML, or as `parse_channel_map`, naming
        the file.
    """
    path = Path(path)
    return parse_channel_map(load_yaml(read_text_file(path, "the channel map"), str(path)), str(path))


def parse_channel_map(data: Mapping[str, Any], source: str = "<channel map>") -> ChannelMap:
    """Validate a channel map given as a mapping (as YAML reads it).

    Parameters
    ----------
    data : mapping
        The map's top level, with the keys described in `load_channel_map`. A UFF record's
        index may be given as an integer ``source``.
    source : str
        Where the map comes from (its file name), named in every error.

    Returns
    -------
    ChannelMap
        The validated map.

    Raises
    ------
    ConfigError
        Naming `source`, the entry (``channels[1]``) and the key, on an unknown key (with the
        closest valid one), a missing required key, an unknown kind (listing the valid ones), a
        direction other than ``"+y"``/``"-y"``, an unknown unit (listing the known ones), volts
        without a sensitivity, a repeated name, or a value of the wrong type or range.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: the channel map must be a mapping with the keys "
                          f"{', '.join(_MAP_KEYS)}; got {type(data).__name__}")
    refuse_unknown_keys(data, _MAP_KEYS, "the channel map", prefix=f"{source}: ")
    if "channels" not in data:
        raise ConfigError(f"{source}: the channel map lacks the required key 'channels' (a list of "
                          f"entries with the keys {', '.join(_SPEC_KEYS)})")
    entries = data["channels"]
    if not isinstance(entries, (list, tuple)) or not entries:
        raise ConfigError(f"{source}: channels must be a non-empty list of entries with the keys "
                          f"{', '.join(_SPEC_KEYS)}; got {entries!r}")
    specs = [_parse_spec(entry, i, source) for i, entry in enumerate(entries)]
    try:
        rate = data.get("sample_rate")
        rate = float(rate) if _is_int(rate) else rate
        return ChannelMap(tuple(specs), sample_rate=rate,
                          trigger_sample=data.get("trigger_sample"), samples_axis=data.get("samples_axis"))
    except FieldError as exc:
        raise ConfigError(f"{source}: {exc.key} {exc.problem}") from exc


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
        What each channel of a foreign file is (`load_channel_map`); required for every format
        but a session file, which describes its own channels and takes none.
    trigger_sample : int or None
        Index of the sample at the trigger; it wins over the map's ``trigger_sample`` and over a
        session file's trigger index.
    allow_external : bool
        Read an HDF5 file (a session file too) that names other files: external links, external
        raw storage, virtual datasets. False by default, whatever the path they name: a DAQ file
        from elsewhere is not trusted to make the reader open files (`drivers.h5confine.check_confined`).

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
    if trigger_sample is not None and not (_is_int(trigger_sample) and trigger_sample >= 0):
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
            f"saying what each channel is: top-level keys {', '.join(_MAP_KEYS)}; each entry of "
            f"channels: {', '.join(_SPEC_KEYS)}"
        )
    try:
        if fmt == "hdf5":
            raw = _read_hdf5(path, channel_map, allow_external)
        else:
            raw = {"tdms": _read_tdms, "uff": _read_uff}[fmt](path, channel_map)
    except OSError as exc:  # a read failing halfway (a vanished share, a truncated file)
        raise FormatError(f"{path}: cannot read the {fmt} file ({_reason(exc)})") from exc
    record = _assemble(path, channel_map, raw)
    stated = trigger_sample if trigger_sample is not None else channel_map.trigger_sample
    if stated is None:
        return ForeignDaq(record, fmt, None, str(path))
    by = "trigger_sample=" if trigger_sample is not None else "the channel map's trigger_sample "
    _check_trigger(path, stated, record.n_samples, by)
    record.trigger_index = int(stated)
    return ForeignDaq(record, fmt, "stated", str(path))


# -- the map -----------------------------------------------------------------
def _parse_spec(entry: Any, i: int, source: str) -> ChannelSpec:
    where = f"channels[{i}]"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{source}: {where} must be a mapping with the keys {', '.join(_SPEC_KEYS)}, "
                          f"got {entry!r}")
    label = f"{where} ({entry['name']!r})" if isinstance(entry.get("name"), str) else where
    refuse_unknown_keys(entry, _SPEC_KEYS, label, prefix=f"{source}: ")
    for key in _REQUIRED:
        if key not in entry:
            hint = " ('+y' or '-y': the structure-frame direction a positive sample means)" \
                if key == "direction" else ""
            raise ConfigError(f"{source}: {label} lacks the required key {key!r}{hint}")
    values = dict(entry)
    if _is_int(values["source"]):
        values["source"] = str(values["source"])  # a UFF record's index, written as a YAML number
    values.setdefault("position", None)
    if _is_int(values["position"]):
        values["position"] = float(values["position"])
    if _is_int(values.get("sensitivity")):
        values["sensitivity"] = float(values["sensitivity"])
    try:
        return ChannelSpec(**values)
    except FieldError as exc:
        raise ConfigError(f"{source}: {where}.{exc.key} {exc.problem}") from exc


# -- formats -----------------------------------------------------------------
def _detect(path: Path, allow_external: bool = False) -> str:
    if not path.is_file():
        raise FormatError(f"{path}: DAQ file not found")
    try:
        with path.open("rb") as fh:
            head = fh.read(512)
        is_hdf5 = h5py.is_hdf5(path)
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the DAQ file ({_reason(exc)})") from exc
    suffix = path.suffix.lower()
    if is_hdf5:
        try:
            with h5py.File(path, "r") as h5:
                check_confined(h5, None, allow_external, path)  # before /daq is looked up: it may be a link
                daq = h5.get("daq")
                ours = isinstance(daq, h5py.Group) and "data" in daq and "channel_name" in daq.attrs
        except OSError as exc:
            raise FormatError(f"{path}: damaged HDF5 file ({_reason(exc)})") from exc
        return "session" if ours else "hdf5"
    if head.startswith(b"TDSm") or suffix == ".tdms":
        return "tdms"
    if suffix in (".uff", ".unv") or _looks_like_uff(head):
        return "uff"
    if suffix in (".h5", ".hdf5", ".hdf"):
        raise FormatError(f"{path}: not an HDF5 file (no HDF5 signature); damaged or misnamed")
    raise FormatError(f"{path}: unknown DAQ file format (not HDF5, TDMS or UFF by its content); "
                      f"readable formats: {', '.join(FORMATS)}")


def _looks_like_uff(head: bytes) -> bool:
    # A UFF file opens with a "-1" delimiter line, then the dataset number ("58", "58b"...).
    lines = [ln.strip() for ln in head.decode("latin-1").splitlines() if ln.strip()]
    return len(lines) >= 2 and lines[0] == "-1" and lines[1].split()[0].rstrip("b").isdigit()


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
        raise FormatError(f"{path}: cannot read the session file ({_reason(exc)})") from exc
    except (KeyError, ValueError, TypeError) as exc:
        raise FormatError(f"{path}: malformed /daq group ({_reason(exc)})") from exc
    if trigger_sample is None:
        return ForeignDaq(record, "session", "file", str(path))
    _check_trigger(path, trigger_sample, record.n_samples, "trigger_sample=")
    record.trigger_index = int(trigger_sample)
    return ForeignDaq(record, "session", "stated", str(path))


@dataclass
class _Raw:
    """One channel as the file holds it: samples in the map's unit, the file's rate if it gives one."""

    samples: np.ndarray
    rate: float | None
    rate_where: str  # where the rate was looked for, for the error when nobody gives one
    rate_rel_tol: float = 1e-9  # how precisely the file states its rate


def _read_hdf5(path: Path, channel_map: ChannelMap, allow_external: bool = False) -> list[_Raw]:
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: damaged HDF5 file ({_reason(exc)})") from exc
    with h5:
        check_confined(h5, None, allow_external, path)
        root_rate = _rate_attribute(h5.attrs, path, "the file root")
        # Every channel's layout, rate and declared length first; the samples once all are known to fit.
        picked = []
        for spec in channel_map.channels:
            item = h5.get(spec.source)
            if not isinstance(item, h5py.Dataset):
                raise ConfigError(f"{path}: no dataset {spec.source!r} (channel {spec.name!r}; datasets: "
                                  f"{_listing(_datasets(h5))})")
            if item.dtype.kind not in "iuf":
                raise FormatError(f"{path}: dataset {spec.source!r} holds {item.dtype} values, not real numbers")
            rate = _rate_attribute(item.attrs, path, spec.source)
            axis = _hdf5_axis(path, item, spec, channel_map.samples_axis)
            n_samples = item.shape[0] if axis is None else item.shape[axis]
            _check_length(f"{path}: dataset {spec.source!r} (channel {spec.name!r})", n_samples)
            picked.append((spec, item, axis, rate, n_samples))
        _check_record_fits(path, [n for *_, n in picked])
        out = []
        for spec, item, axis, rate, _ in picked:
            looked = f"attributes {', '.join(RATE_ATTRIBUTES)} on {spec.source!r} and on the file root"
            out.append(_Raw(_hdf5_samples(item, spec, axis), rate if rate is not None else root_rate, looked))
    return out


def _hdf5_axis(path: Path, dataset: h5py.Dataset, spec: ChannelSpec, samples_axis: int | None) -> int | None:
    """The axis over samples of a channel's dataset (None: 1-D), its shape and column checked."""
    where = f"{path}: dataset {spec.source!r} (channel {spec.name!r})"
    if dataset.ndim == 1:
        if spec.column is not None:
            raise ConfigError(f"{where} is 1-D; column is only for 2-D datasets")
        return None
    if dataset.ndim != 2:
        raise ConfigError(f"{where} has shape {dataset.shape}; a channel is a 1-D dataset or a column "
                          "of a 2-D one")
    if spec.column is None:
        raise ConfigError(f"{where} is 2-D, shape {dataset.shape}; give the channel's column")
    axis = samples_axis
    if axis is None:
        if dataset.shape[0] == dataset.shape[1]:
            raise ConfigError(f"{where} is square, shape {dataset.shape}; give samples_axis (0 or 1) in "
                              "the channel map")
        axis = int(np.argmax(dataset.shape))  # more samples than channels, by far, in any DAQ file
    across = dataset.shape[1 - axis]
    if spec.column >= across:
        raise ConfigError(f"{where}: column {spec.column} is out of range; it has {across} columns "
                          f"(0 to {across - 1}) across samples axis {axis}")
    return axis


def _hdf5_samples(dataset: h5py.Dataset, spec: ChannelSpec, axis: int | None) -> np.ndarray:
    if axis is None:
        return np.asarray(dataset[()], dtype=float)
    picked = dataset[:, spec.column] if axis == 0 else dataset[spec.column, :]
    return np.asarray(picked, dtype=float)


def _check_length(where: str, n_samples: int) -> None:
    """Refuse a channel declaring more samples than `MAX_SAMPLES`, before they are read."""
    if n_samples > MAX_SAMPLES:
        raise FormatError(f"{where} declares {n_samples} samples, over fullfield's limit of {MAX_SAMPLES} "
                          "(MAX_SAMPLES in drivers/limits.py)")


def _check_record_fits(path: Path, lengths: list[int], per_sample: float = 8.0) -> None:
    """Refuse a record whose channels would not fit in memory, before any is read.

    Each sample is held three times at the peak, as float64: the channel read, its row in SI
    units and the assembled record; `per_sample` adds what the reader holds for it besides.
    """
    total = float(sum(lengths))
    check_fits_memory(total * (3 * 8.0 + per_sample - 8.0),
                      f"{path}: {len(lengths)} channel(s) of up to {max(lengths, default=0)} samples",
                      hint="map fewer channels, or read the file on a machine with more memory")


def _check_rate(rate: float, what: str) -> float:
    """`rate` (Hz), or a FormatError naming `what` when it is over `MAX_SAMPLE_RATE_HZ`."""
    if rate > MAX_SAMPLE_RATE_HZ:
        raise FormatError(f"{what}: a sample rate of {rate:g} Hz, over {_RATE_LIMIT}")
    return rate


def _rate_attribute(attrs: Any, path: Path, where: str) -> float | None:
    for key in RATE_ATTRIBUTES:
        if key not in attrs:
            continue
        value = np.asarray(attrs[key])
        if value.size != 1 or value.dtype.kind not in "iuf":
            raise FormatError(f"{path}: attribute {key!r} of {where} is {attrs[key]!r}, not a number")
        number = float(value.reshape(()))
        if not (math.isfinite(number) and number > 0):
            raise FormatError(f"{path}: attribute {key!r} of {where} must be positive, got {number}")
        if key == "dt":
            # Compared as an interval: 1/dt of a subnormal dt overflows.
            if number < 1.0 / MAX_SAMPLE_RATE_HZ:
                raise FormatError(f"{path}: attribute 'dt' of {where} is {number:g} s, a sample rate over "
                                  f"{_RATE_LIMIT}")
            return 1.0 / number
        return _check_rate(number, f"{path}: attribute {key!r} of {where} is {number:g}")
    return None


def _datasets(h5: h5py.File) -> list[str]:
    names: list[str] = []
    h5.visititems(lambda name, obj: names.append("/" + name) if isinstance(obj, h5py.Dataset) else None)
    return names


def _read_tdms(path: Path, channel_map: ChannelMap) -> list[_Raw]:
    from nptdms import TdmsFile  # loaded only for TDMS files, as the other vendor libraries

    # npTDMS logs what it finds wrong (a truncated segment, a bad version...) on its own stderr
    # handler and reads on, partly: caught here, and a file it warned about is refused.
    with _nptdms_warnings() as warned:
        try:
            tdms = TdmsFile.open(path)  # the metadata only: lengths and properties before samples
        except OSError:
            raise
        except Exception as exc:  # npTDMS reports a damaged file with ValueError, struct.error, KeyError...
            raise FormatError(f"{path}: damaged TDMS file ({_reason(exc)}{_first_warning(warned, '; ')})") from exc
        with tdms:
            _refuse_warned(path, warned)
            channels = {f"{g.name}/{c.name}": c for g in tdms.groups() for c in g.channels()}
            if not channels:  # npTDMS stops quietly at a lead-in cut short
                raise FormatError(f"{path}: the TDMS file holds no channels: it is empty or damaged")
            picked = []
            for spec in channel_map.channels:
                channel = channels.get(spec.source)
                if channel is None:
                    raise ConfigError(f"{path}: no channel {spec.source!r} (channels: {_listing(list(channels))}); "
                                      f"the source of channel {spec.name!r} in the channel map")
                props = channel.properties
                _check_unit(path, spec, props.get("unit_string"), "unit_string")
                rate = None
                if "wf_increment" in props:
                    increment = _number(props["wf_increment"])
                    if increment is None or not increment > 0:
                        raise FormatError(f"{path}: channel {spec.source!r} has wf_increment "
                                          f"{props['wf_increment']!r}; it must be a positive number of s")
                    if increment < 1.0 / MAX_SAMPLE_RATE_HZ:
                        raise FormatError(f"{path}: channel {spec.source!r} has wf_increment {increment:g} s, a "
                                          f"sample rate over {_RATE_LIMIT}")
                    rate = 1.0 / increment
                # wf_start_offset, wf_trigger_offset...: their meaning varies between writers; not used.
                _check_length(f"{path}: channel {spec.source!r} (channel {spec.name!r})", len(channel))
                picked.append((spec, channel, rate))
            _check_record_fits(path, [len(channel) for _, channel, _ in picked])
            out = []
            for spec, channel, rate in picked:
                try:
                    data = np.asarray(channel[:])
                except Exception as exc:  # as above: npTDMS's own errors on a damaged segment
                    raise FormatError(f"{path}: channel {spec.source!r} cannot be read ({_reason(exc)}"
                                      f"{_first_warning(warned, '; ')})") from exc
                _refuse_warned(path, warned)
                if data.ndim != 1 or data.dtype.kind not in "iuf":
                    raise FormatError(f"{path}: channel {spec.source!r} holds {data.dtype} values, not real numbers")
                out.append(_Raw(data.astype(float), rate, f"property wf_increment of {spec.source!r}"))
    return out


@contextmanager
def _nptdms_warnings() -> Iterator[list[str]]:
    """Catch what npTDMS logs while the block runs: nothing is printed; its warnings are listed.

    npTDMS logs through `logging`, to loggers named ``nptdms.<module>`` that each carry their
    own stderr handler, so a handler added above them would not stop the printing: a filter on
    each of those loggers drops their records (after noting the warnings).
    """
    caught: list[str] = []

    class _Catch(logging.Filter):
        def filter(self, record: logging.LogRecord) -> bool:
            if record.levelno >= logging.WARNING:
                try:
                    caught.append(record.getMessage())
                except Exception:  # a malformed log call: its template is still a clue
                    caught.append(str(record.msg))
            return False

    catch = _Catch()
    names = [name for name in list(logging.root.manager.loggerDict)
             if name == "nptdms" or name.startswith("nptdms.")]
    loggers = [logging.getLogger(name) for name in names]
    for logger in loggers:
        logger.addFilter(catch)
    try:
        yield caught
    finally:
        for logger in loggers:
            logger.removeFilter(catch)


def _first_warning(warned: list[str], lead: str = "") -> str:
    """The first of `warned`, on one line and cut to `_WARNING_CHARS`, after `lead`; "" when none."""
    if not warned:
        return ""
    text = " ".join(warned[0].split())
    if len(text) > _WARNING_CHARS:
        text = text[:_WARNING_CHARS - 3] + "..."
    return f"{lead}npTDMS: {text}"


def _refuse_warned(path: Path, warned: list[str]) -> None:
    # A warning is npTDMS reading past damage (a truncated segment, a wrong version, an unknown
    # scaling): what it returns would be partial or wrong, so the file is refused.
    if warned:
        raise FormatError(f"{path}: damaged TDMS file ({_first_warning(warned)})")


def _read_uff(path: Path, channel_map: ChannelMap) -> list[_Raw]:
    import pyuff  # loaded only for UFF files

    # pyuff reads the whole file, then parses its text into Python floats: a few times its size.
    check_fits_memory(4.0 * path.stat().st_size, f"{path}: reading the UFF file ({path.stat().st_size} bytes)")
    try:
        uff = pyuff.UFF(str(path))
        types = [int(t) for t in np.atleast_1d(uff.get_set_types())]
        # Headers first: the declared length and rate are checked before any record's samples are parsed.
        headers = {i: _one(uff.read_sets(i, header_only=True)) for i, t in enumerate(types) if t == 58}
    except OSError:
        raise
    except Exception as exc:  # pyuff raises bare Exception, ValueError, IndexError on damaged records
        raise FormatError(f"{path}: damaged UFF file ({_reason(exc)})") from exc
    if not headers:
        found = ", ".join(str(t) for t in sorted(set(types))) or "none"
        raise FormatError(f"{path}: no dataset 58 records (time histories) in the UFF file "
                          f"(dataset types found: {found})")
    exists = [f"{i} ({str(r.get('id1', '')).strip()!r})" for i, r in headers.items()]
    picked = []
    for spec in channel_map.channels:
        index = _uff_record(path, spec, types, headers, exists)
        head = headers[index]
        where = f"{path}: UFF record {index} ({str(head.get('id1', '')).strip()!r})"
        if int(head.get("func_type", 0)) not in (0, 1):
            raise FormatError(f"{where} is of function type {head.get('func_type')}, not a time response (1)")
        declared = _number(head.get("num_pts"))
        if declared is None or declared < 0 or declared != int(declared):
            raise FormatError(f"{where} declares {head.get('num_pts')!r} samples; a record holds a whole number")
        _check_length(where, int(declared))
        if int(head.get("abscissa_spacing", 1)) == 1:
            _uff_rate(where, head)  # refused here, before the samples, when impossible
        picked.append((spec, index, where, int(declared)))
    _check_record_fits(path, [n for *_, n in picked])
    out = []
    records: dict[int, dict] = {}
    for spec, index, where, declared in picked:
        if index not in records:
            try:
                records[index] = _one(uff.read_sets(index))
            except OSError:
                raise
            except Exception as exc:
                raise FormatError(f"{path}: damaged UFF file ({_reason(exc)})") from exc
        rec = records[index]
        data = np.asarray(rec["data"])
        if data.ndim != 1 or data.dtype.kind not in "iuf":
            raise FormatError(f"{where} holds {data.dtype} values, not a real time history")
        if data.size != declared:
            raise FormatError(f"{where} declares {declared} samples but holds {data.size}: the record is "
                              "truncated or damaged")
        _check_unit(path, spec, rec.get("ordinate_axis_units_lab"), "ordinate units label")
        rate, tol = _uff_rate(where, rec)
        out.append(_Raw(data.astype(float), rate, f"abscissa of UFF record {index}", tol))
    return out


def _one(sets: Any) -> dict:
    # pyuff returns the dict itself for one set, a list for several.
    return sets[0] if isinstance(sets, list) else sets


def _uff_record(path: Path, spec: ChannelSpec, types: list[int], records: dict[int, dict],
                exists: list[str]) -> int:
    text = spec.source.strip()
    if text.isdigit():  # an index wins over an ID line that happens to be digits
        index = int(text)
        if index in records:
            return index
        if index < len(types):
            raise ConfigError(f"{path}: UFF record {index} (channel {spec.name!r}) is a dataset {types[index]}, "
                              f"not a dataset 58 time history; time histories: {_listing(exists)}")
    else:
        hits = [i for i, r in records.items() if str(r.get("id1", "")).strip() == text]
        if len(hits) == 1:
            return hits[0]
        if len(hits) > 1:
            raise ConfigError(f"{path}: several UFF records have ID line 1 {text!r} (records "
                              f"{', '.join(map(str, hits))}); name channel {spec.name!r}'s by its index")
    raise ConfigError(f"{path}: no UFF record {spec.source!r} (channel {spec.name!r}); dataset 58 records "
                      f"(index and ID line 1): {_listing(exists)}")


def _uff_rate(where: str, rec: Mapping) -> tuple[float, float]:
    """The record's sample rate, Hz, and its relative precision.

    UFF writes the abscissa increment (and uneven abscissae) as E13.5, six significant digits:
    1/5120 s is stored as 1.95313e-04, i.e. 5119.987 Hz. Any rate within that rounding agrees
    with the file; the shortest decimal among them is the one a lab sets on its DAQ.
    """
    if int(rec.get("abscissa_spacing", 1)) == 1:
        increment = _number(rec.get("abscissa_inc"))
    else:  # uneven spacing: usable only when it is even after all
        x = np.asarray(rec.get("x", []), dtype=float)
        steps = np.diff(x)
        if steps.size == 0 or not np.allclose(steps, steps[0], rtol=1e-4, atol=0):
            raise FormatError(f"{where} has unevenly spaced samples; fullfield needs one sample rate")
        increment = float((x[-1] - x[0]) / steps.size)
    if increment is None or not (math.isfinite(increment) and increment > 0):
        raise FormatError(f"{where} has abscissa increment {rec.get('abscissa_inc')!r}; it must be a "
                          "positive number of s")
    if increment < 1.0 / MAX_SAMPLE_RATE_HZ:
        raise FormatError(f"{where} has abscissa increment {increment:g} s, a sample rate over {_RATE_LIMIT}")
    half_digit = 0.5e-5 * 10.0 ** math.floor(math.log10(increment))  # half a unit of the 6th digit
    rel_tol = 1.001 * half_digit / increment
    rate = 1.0 / increment
    for digits in range(1, 18):
        shortest = float(f"{rate:.{digits}g}")
        if abs(shortest - rate) <= rel_tol * rate:
            return shortest, rel_tol
    return rate, rel_tol


def _check_unit(path: Path, spec: ChannelSpec, label: Any, what: str) -> None:
    # A file's unit label is checked only where we know it: an unknown label ("EU", a language of
    # its own) leaves the map's unit, which is required precisely because labels are unreliable.
    if label is None:
        return
    text = label.decode("utf-8", "replace") if isinstance(label, bytes) else str(label)
    unit = _unit(text.strip())
    if unit in _KNOWN_UNITS and unit != _unit(spec.unit):
        raise ConfigError(f"{path}: channel {spec.source!r} ({spec.name!r}) is in {text.strip()!r} by the "
                          f"file's {what}, but the channel map says {spec.unit!r}; correct the map's unit")


# -- assembling ----------------------------------------------------------------
def _assemble(path: Path, channel_map: ChannelMap, raw: list[_Raw]) -> DaqRecord:
    specs = channel_map.channels
    lengths = {spec.name: r.samples.size for spec, r in zip(specs, raw)}
    if len(set(lengths.values())) > 1:
        raise FormatError(f"{path}: channels differ in length: "
                          f"{', '.join(f'{n} {k} samples' for n, k in lengths.items())}; fullfield needs "
                          "one length")
    rates = {}
    for spec, r in zip(specs, raw):
        if r.rate is None and channel_map.sample_rate is None:
            raise ConfigError(f"{path}: no sample rate for channel {spec.name!r} (looked for {r.rate_where}); "
                              "give sample_rate (Hz) in the channel map")
        if r.rate is not None and channel_map.sample_rate is not None \
                and not math.isclose(r.rate, channel_map.sample_rate, rel_tol=max(1e-9, r.rate_rel_tol)):
            raise ConfigError(f"{path}: channel {spec.name!r} is sampled at {r.rate:g} Hz by the file "
                              f"({r.rate_where}), but the channel map says sample_rate {channel_map.sample_rate:g} Hz")
        # Where both say it (and agree), the map's: it may be more precise than the file's text.
        rates[spec.name] = float(channel_map.sample_rate) if channel_map.sample_rate is not None else r.rate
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


# -- small helpers -----------------------------------------------------------
def _unit(text: str) -> str:
    return _ALIASES.get(text, text)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _listing(names: list[str]) -> str:
    if not names:
        return "none"
    shown = ", ".join(names[:_LIST_MAX])
    return shown + (f", ... ({len(names)} in all)" if len(names) > _LIST_MAX else "")


def _reason(exc: BaseException) -> str:
    # One line: some libraries put the whole traceback-like story in the message.
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
