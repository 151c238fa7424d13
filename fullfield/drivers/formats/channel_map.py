"""The channel map: what each channel of another lab's DAQ file is, stated once, explicitly.

Another lab's DAQ file says little we can trust about what its channels are: names in its own
language, units in its own habits, sensors mounted up or down. A *channel map* (a small YAML
file, `load_channel_map`) says it once; `drivers.formats.daq_files.read_daq_file` then reads the
file into SI units in the structure frame (+y up, the hammer pushing along +y)::

    sample_rate: 51200          # Hz, only where the file does not give it
    trigger_sample: 2048        # optional: the sample at the trigger
    samples_axis: 1             # optional: for 2-D HDF5 arrays, the axis over samples
    channels:
      - {source: Untitled/Kraft, name: force, kind: force, unit: kN, position: 0.1, direction: "+y"}
      - {source: Untitled/Beschl1, name: acc1, kind: acceleration, unit: g, position: 0.1,
         direction: "-y"}         # mounted upside down: its samples are negated
      - {source: Untitled/Beschl2, name: acc2, kind: acceleration, unit: V, sensitivity: 0.00102,
         position: 0.3, direction: "+y"}   # V per m/s^2

Each entry is a `ChannelSpec`, the whole a `ChannelMap`. A unit is one of `UNITS` for the
channel's kind (or volts, with a sensitivity), under the spellings files use (``"m/s2"``,
``"Volts"``...); `check_unit` compares it with the unit label a file gives. A direction is one of
`DIRECTIONS`, never defaulted: a ``"-y"`` channel's samples are negated on reading.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fullfield.drivers.config import FieldError, load_yaml, read_text_file, refuse_unknown_keys
from fullfield.drivers.devices.nidaq_settings import POUND_FORCE, STANDARD_GRAVITY
from fullfield.drivers.errors import ConfigError
from fullfield.drivers.formats.daq_common import RATE_LIMIT, is_int, is_number
from fullfield.drivers.limits import MAX_CHANNELS, MAX_SAMPLE_RATE_HZ
from fullfield.drivers.records import CHANNEL_KINDS, SI_UNITS

__all__ = [
    "DIRECTIONS", "MAP_KEYS", "SPEC_KEYS", "UNITS", "ChannelMap", "ChannelSpec", "check_unit", "load_channel_map",
    "parse_channel_map",
]

DIRECTIONS = ("+y", "-y")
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
#: The top-level keys of a channel map.
MAP_KEYS = ("channels", "sample_rate", "trigger_sample", "samples_axis")
#: The keys of one entry of ``channels``.
SPEC_KEYS = ("source", "name", "kind", "unit", "position", "direction", "sensitivity", "column")
_REQUIRED = ("source", "name", "kind", "unit", "direction")
_POSITIONED = ("force", "acceleration")  # kinds whose position the analysis needs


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
        elif not is_number(self.position) or not math.isfinite(self.position) or self.position < 0:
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
        elif not is_number(self.sensitivity) or not math.isfinite(self.sensitivity) or self.sensitivity <= 0:
            raise FieldError("sensitivity", f"must be a positive number (V per {SI_UNITS[self.kind]}), "
                                            f"got {self.sensitivity!r}")
        if self.column is not None and not (is_int(self.column) and self.column >= 0):
            raise FieldError("column", f"must be an integer >= 0, got {self.column!r}")

    @property
    def factor(self) -> float:
        """What multiplies a stored sample to give it in the kind's SI unit (direction aside)."""
        unit = _unit(self.unit)
        if unit in _VOLTS and self.kind != "voltage":
            assert self.sensitivity is not None  # required in volts: checked on construction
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
                is_number(self.sample_rate) and math.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise FieldError("sample_rate", f"must be a positive number of Hz, got {self.sample_rate!r}")
        if self.sample_rate is not None and self.sample_rate > MAX_SAMPLE_RATE_HZ:
            raise FieldError("sample_rate", f"{self.sample_rate:g} Hz is over {RATE_LIMIT}")
        if self.trigger_sample is not None and not (is_int(self.trigger_sample) and self.trigger_sample >= 0):
            raise FieldError("trigger_sample", f"must be an integer >= 0, got {self.trigger_sample!r}")
        if self.samples_axis is not None and not (is_int(self.samples_axis) and self.samples_axis in (0, 1)):
            raise FieldError("samples_axis", f"must be 0 or 1, got {self.samples_axis!r}")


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
                          f"{', '.join(MAP_KEYS)}; got {type(data).__name__}")
    refuse_unknown_keys(data, MAP_KEYS, "the channel map", prefix=f"{source}: ")
    if "channels" not in data:
        raise ConfigError(f"{source}: the channel map lacks the required key 'channels' (a list of "
                          f"entries with the keys {', '.join(SPEC_KEYS)})")
    entries = data["channels"]
    if not isinstance(entries, (list, tuple)) or not entries:
        raise ConfigError(f"{source}: channels must be a non-empty list of entries with the keys "
                          f"{', '.join(SPEC_KEYS)}; got {entries!r}")
    specs = [_parse_spec(entry, i, source) for i, entry in enumerate(entries)]
    try:
        rate: Any = data.get("sample_rate")  # anything the file holds: ChannelMap checks it
        rate = float(rate) if is_int(rate) else rate
        return ChannelMap(tuple(specs), sample_rate=rate,
                          trigger_sample=data.get("trigger_sample"), samples_axis=data.get("samples_axis"))
    except FieldError as exc:
        raise ConfigError(f"{source}: {exc.key} {exc.problem}") from exc


def _parse_spec(entry: Any, i: int, source: str) -> ChannelSpec:
    where = f"channels[{i}]"
    if not isinstance(entry, Mapping):
        raise ConfigError(f"{source}: {where} must be a mapping with the keys {', '.join(SPEC_KEYS)}, "
                          f"got {entry!r}")
    label = f"{where} ({entry['name']!r})" if isinstance(entry.get("name"), str) else where
    refuse_unknown_keys(entry, SPEC_KEYS, label, prefix=f"{source}: ")
    for key in _REQUIRED:
        if key not in entry:
            hint = " ('+y' or '-y': the structure-frame direction a positive sample means)" \
                if key == "direction" else ""
            raise ConfigError(f"{source}: {label} lacks the required key {key!r}{hint}")
    values = dict(entry)
    if is_int(values["source"]):
        values["source"] = str(values["source"])  # a UFF record's index, written as a YAML number
    values.setdefault("position", None)
    if is_int(values["position"]):
        values["position"] = float(values["position"])
    if is_int(values.get("sensitivity")):
        values["sensitivity"] = float(values["sensitivity"])
    try:
        return ChannelSpec(**values)
    except FieldError as exc:
        raise ConfigError(f"{source}: {where}.{exc.key} {exc.problem}") from exc


def check_unit(path: Path, spec: ChannelSpec, label: Any, what: str) -> None:
    """Refuse a channel whose unit, by the file's own label, is not the unit the map states.

    A file's unit label is checked only where we know it: an unknown label (``"EU"``, a language
    of its own) leaves the map's unit, which is required precisely because labels are unreliable.

    Parameters
    ----------
    path : Path
        The file, named in the message.
    spec : ChannelSpec
        The map's entry for the channel.
    label : str, bytes or None
        The unit label the file gives for the channel (None: it gives none).
    what : str
        What the label is in the file (``"unit_string"``), named in the message.

    Raises
    ------
    ConfigError
        When the label is a known unit (after the usual spellings) other than the map's.
    """
    if label is None:
        return
    text = label.decode("utf-8", "replace") if isinstance(label, bytes) else str(label)
    unit = _unit(text.strip())
    if unit in _KNOWN_UNITS and unit != _unit(spec.unit):
        raise ConfigError(f"{path}: channel {spec.source!r} ({spec.name!r}) is in {text.strip()!r} by the "
                          f"file's {what}, but the channel map says {spec.unit!r}; correct the map's unit")


def _unit(text: str) -> str:
    return _ALIASES.get(text, text)
