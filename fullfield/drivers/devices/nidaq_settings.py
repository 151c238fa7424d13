"""Settings of the ``nidaqmx`` DAQ backend: channels, clock, trigger, and SI sensitivities.

`NidaqSettings` is the ``daq`` section of a config using ``backend:
nidaqmx`` (see `drivers.devices.nidaq` for an example), validated with
`drivers.config.from_mapping`. Sensitivities given per g or per lbf are
converted here to V per SI unit, the unit every record is stored in.
It imports nothing of nidaqmx, so a config can be checked without it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from fullfield.drivers.errors import ConfigError
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ, MAX_SAMPLES

__all__ = [
    "DEFAULT_FULL_SCALE_V", "DEFAULT_PRETRIGGER", "MIN_REFERENCE_SAMPLES", "NidaqChannelSettings",
    "NidaqSettings", "NidaqTriggerSettings", "POUND_FORCE", "SENSITIVITY_UNITS", "STANDARD_GRAVITY",
]

STANDARD_GRAVITY = 9.80665  # m/s^2 per g, exact by definition (CGPM 1901)
POUND_FORCE = 4.4482216152605  # N per lbf, exact by definition

# Sensitivity units accepted in a config, as a factor to V per SI unit of the
# channel (V/N for force, V/(m/s^2) for acceleration).
SENSITIVITY_UNITS: dict[str, dict[str, float]] = {
    "force": {
        "mV/N": 1e-3,
        "V/N": 1.0,
        "mV/lbf": 1e-3 / POUND_FORCE,
        "V/lbf": 1.0 / POUND_FORCE,
    },
    "acceleration": {
        "mV/g": 1e-3 / STANDARD_GRAVITY,
        "V/g": 1.0 / STANDARD_GRAVITY,
        "mV/(m/s^2)": 1e-3,
        "V/(m/s^2)": 1.0,
    },
}
# Full-scale input of the IEPE modules labs use (NI 9234, 9230, 4431): the
# default channel range is this voltage over the sensitivity.
DEFAULT_FULL_SCALE_V = 5.0
# DAQmx requires at least two samples on each side of a reference trigger.
MIN_REFERENCE_SAMPLES = 2
DEFAULT_PRETRIGGER = 2048  # 40 ms at 51.2 kHz: the quiet before the hit


@dataclass
class NidaqChannelSettings:
    """One IEPE sensor on one analog input.

    Parameters
    ----------
    name : str
        Unique channel name (``"force"``, ``"acc1"``), also the DAQmx
        virtual channel name.
    kind : {"force", "acceleration"}
        What the sensor measures.
    physical_channel : str
        ``"ai0"`` (on `NidaqSettings.device`) or a full ``"Dev1/ai0"``.
    sensitivity : float
        Sensor sensitivity in `sensitivity_unit`, from its calibration sheet.
    sensitivity_unit : str
        One of `SENSITIVITY_UNITS` for the kind, e.g. ``"mV/N"``, ``"mV/g"``.
    excitation_current : float
        IEPE excitation current, A (0.004 A by default; 0 turns it off).
    coupling : {"AC", "DC"}
        Input coupling; IEPE sensors are normally AC coupled.
    range : (float, float) or None
        Expected minimum and maximum of the measured quantity in SI units
        (N or m/s^2); None: +-5 V over the sensitivity.
    position : float or None
        Position along the structure, m.
    direction : str
        Measured direction on the structure (``"y"``).
    """

    name: str
    kind: Literal["force", "acceleration"]
    physical_channel: str
    sensitivity: float
    sensitivity_unit: str
    excitation_current: float = 0.004
    coupling: Literal["AC", "DC"] = "AC"
    range: tuple[float, float] | None = None
    position: float | None = None
    direction: str = "y"

    def __post_init__(self) -> None:
        units = SENSITIVITY_UNITS[self.kind]
        if self.sensitivity_unit not in units:
            raise ConfigError(
                f"channel {self.name!r}: sensitivity_unit {self.sensitivity_unit!r} is not valid for a "
                f"{self.kind} channel; valid units: {', '.join(units)}"
            )
        if not (math.isfinite(self.sensitivity) and self.sensitivity > 0):
            raise ConfigError(f"channel {self.name!r}: sensitivity must be positive, got {self.sensitivity}")
        if not (math.isfinite(self.excitation_current) and 0 <= self.excitation_current <= 0.02):
            raise ConfigError(
                f"channel {self.name!r}: excitation_current is in A, between 0 and 0.02 "
                f"(IEPE uses 0.002 to 0.01), got {self.excitation_current}"
            )
        if self.range is not None and not self.range[0] < self.range[1]:
            raise ConfigError(f"channel {self.name!r}: range must be (min, max) with min < max, got {self.range}")

    @property
    def sensitivity_si(self) -> float:
        """Sensitivity in V per SI unit (V/N or V/(m/s^2))."""
        return self.sensitivity * SENSITIVITY_UNITS[self.kind][self.sensitivity_unit]

    @property
    def limits(self) -> tuple[float, float]:
        """(min, max) of the measured quantity, SI units."""
        if self.range is not None:
            return (float(self.range[0]), float(self.range[1]))
        full_scale = DEFAULT_FULL_SCALE_V / self.sensitivity_si
        return (-full_scale, full_scale)


@dataclass
class NidaqTriggerSettings:
    """The trigger that starts (or references) the acquisition.

    Parameters
    ----------
    type : {"reference-analog", "start-digital", "none"}
        Analog edge reference trigger on a channel of the task, digital
        edge start trigger on a PFI line, or none (the task starts at
        `arm`: a continuous stream cut by the software trigger).
    source : str or None
        ``reference-analog``: name of the channel to trigger on (None: the
        first force channel). ``start-digital``: the terminal, e.g.
        ``"/Dev1/PFI1"`` or ``"PFI1"`` on `NidaqSettings.device` (required).
    level : float
        Trigger level of ``reference-analog`` in the channel's SI unit (N).
    slope : {"rising", "falling"}
        Edge to trigger on.
    pretrigger_samples : int or None
        Samples kept before the reference trigger (at least 2; None: 2048);
        0 or None for the other types, which have none.
    """

    type: Literal["reference-analog", "start-digital", "none"] = "reference-analog"
    source: str | None = None
    level: float = 10.0
    slope: Literal["rising", "falling"] = "rising"
    pretrigger_samples: int | None = None

    @property
    def pretrigger(self) -> int:
        """Samples before the trigger in the record."""
        if self.pretrigger_samples is not None:
            return self.pretrigger_samples
        return DEFAULT_PRETRIGGER if self.type == "reference-analog" else 0


@dataclass
class NidaqSettings:
    """The ``daq`` section of the ``nidaqmx`` backend.

    Parameters
    ----------
    device : str
        DAQmx device name as shown in NI MAX (``"Dev1"``, ``"cDAQ1Mod1"``).
    sample_rate : float
        Sample clock rate, Hz.
    acquisition : {"finite", "continuous"}
        ``finite``: one triggered record of `n_samples`. ``continuous``: a
        stream of blocks for the software trigger, which cuts the record
        (its section sets the record length then).
    n_samples : int or None
        Samples per channel in a finite record, pretrigger included.
    duration : float or None
        Finite record length in s, used when `n_samples` is None (2 s if
        both are None).
    block_size : int
        Samples per channel in each block of a continuous stream.
    channels : list of NidaqChannelSettings
        The sensors, at least one.
    trigger : NidaqTriggerSettings
        How the acquisition is triggered.
    export_start_trigger : str or None
        Terminal the start trigger is exported to for the camera
        (``"/Dev1/PFI0"``, or ``"PFI0"`` on `device`), or None. With a
        digital start trigger this is the hit; with a reference trigger it
        is the moment the task starts (at `arm`).
    export_reference_trigger : str or None
        Terminal the reference trigger (the hit, with ``reference-analog``)
        is exported to, for a camera that must see the hit itself (a
        Photron in centre or end trigger mode), or None.
    read_timeout : float
        Seconds allowed for reading the samples once the task is done (or
        for one block of a stream).
    task_name : str
        Name of the DAQmx task.
    """

    device: str = "Dev1"
    sample_rate: float = 51200.0
    acquisition: Literal["finite", "continuous"] = "finite"
    n_samples: int | None = None
    duration: float | None = None
    block_size: int = 2048
    channels: list[NidaqChannelSettings] = field(default_factory=list)
    trigger: NidaqTriggerSettings = field(default_factory=NidaqTriggerSettings)
    export_start_trigger: str | None = None
    export_reference_trigger: str | None = None
    read_timeout: float = 10.0
    task_name: str = "fullfield-daq"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_rate) and 0 < self.sample_rate <= MAX_SAMPLE_RATE_HZ):
            raise ConfigError(f"section 'daq': sample_rate must be positive and at most {MAX_SAMPLE_RATE_HZ:g} Hz "
                              f"(drivers.limits.MAX_SAMPLE_RATE_HZ), got {self.sample_rate}")
        if not self.channels:
            raise ConfigError("section 'daq': list at least one channel under 'channels'")
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ConfigError(f"section 'daq': channel names must be unique, got {names}")
        physical = [self.physical(c) for c in self.channels]
        if len(set(physical)) != len(physical):
            raise ConfigError(f"section 'daq': two channels use one physical channel: {physical}")
        if self.n_samples is not None and self.duration is not None:
            raise ConfigError("section 'daq': give n_samples or duration, not both")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError(f"section 'daq': duration must be a positive number of s, got {self.duration}")
        if self.record_length > MAX_SAMPLES:
            raise ConfigError(f"section 'daq': the record of {self.record_length:g} samples per channel is more than "
                              f"{MAX_SAMPLES:g} (drivers.limits.MAX_SAMPLES); shorten duration or n_samples")
        if self.record_length < 2:
            raise ConfigError(f"section 'daq': the record must hold at least 2 samples, got {self.record_length}")
        if self.block_size < 1:
            raise ConfigError(f"section 'daq': block_size must be positive, got {self.block_size}")
        trig = self.trigger
        if trig.type == "reference-analog":
            if self.acquisition == "continuous":
                raise ConfigError(
                    "section 'daq.trigger': DAQmx reference triggers need a finite acquisition; with "
                    "acquisition: continuous use trigger type none (and the software trigger) or start-digital"
                )
            self.trigger_channel  # validates the source
            post = self.record_length - trig.pretrigger
            if trig.pretrigger < MIN_REFERENCE_SAMPLES or post < MIN_REFERENCE_SAMPLES:
                raise ConfigError(
                    f"section 'daq.trigger': pretrigger_samples must be at least {MIN_REFERENCE_SAMPLES} and leave "
                    f"{MIN_REFERENCE_SAMPLES} after the trigger in the {self.record_length}-sample record, "
                    f"got {trig.pretrigger}"
                )
            if not math.isfinite(trig.level):
                raise ConfigError(f"section 'daq.trigger': level must be finite, got {trig.level}")
        else:
            if trig.type == "start-digital" and not trig.source:
                raise ConfigError(
                    "section 'daq.trigger': a start-digital trigger needs 'source', the PFI terminal "
                    "of the trigger line, e.g. /Dev1/PFI1"
                )
            if trig.pretrigger != 0:
                raise ConfigError(
                    f"section 'daq.trigger': a {trig.type} trigger has no pretrigger samples; "
                    "remove pretrigger_samples or use type: reference-analog"
                )
        if self.export_reference_trigger and trig.type != "reference-analog":
            raise ConfigError(
                f"section 'daq': export_reference_trigger needs trigger type reference-analog, not {trig.type}; "
                "export the start trigger instead"
            )
        if not self.read_timeout > 0:
            raise ConfigError(f"section 'daq': read_timeout must be positive, got {self.read_timeout}")

    @property
    def buffer_length(self) -> int:
        """Samples per channel DAQmx is asked to buffer: the record, or >= 1 s of a stream."""
        if self.acquisition == "finite":
            return self.record_length
        return max(int(self.sample_rate), 10 * self.block_size)

    @property
    def record_length(self) -> int:
        """Samples per channel, pretrigger included."""
        if self.n_samples is not None:
            return int(self.n_samples)
        duration = 2.0 if self.duration is None else self.duration
        return int(round(duration * self.sample_rate))

    def terminal(self, name: str) -> str:
        """Fully qualified terminal of `name`: ``"PFI0"`` -> ``"/Dev1/PFI0"``; ``"/Dev1/PFI0"`` stays.

        Parameters
        ----------
        name : str
            A terminal on `device` (``"PFI0"``), or a full one starting with
            ``/`` (``"/Dev1/PFI0"``), returned as it is.

        Returns
        -------
        str
            ``"/<device>/<name>"``, or `name` when it starts with ``/``.
        """
        return name if name.startswith("/") else f"/{self.device}/{name}"

    def physical(self, channel: NidaqChannelSettings) -> str:
        """Fully qualified physical channel of `channel` (``"Dev1/ai0"``).

        Parameters
        ----------
        channel : NidaqChannelSettings
            The sensor; its `physical_channel` is prefixed with `device`
            unless it already names a device (contains ``/``).

        Returns
        -------
        str
            ``"<device>/<physical_channel>"``, or `physical_channel` when it contains ``/``.
        """
        if "/" in channel.physical_channel:
            return channel.physical_channel
        return f"{self.device}/{channel.physical_channel}"

    @property
    def trigger_channel(self) -> NidaqChannelSettings:
        """The channel the reference trigger watches."""
        source = self.trigger.source
        if source is None:
            forces = [c for c in self.channels if c.kind == "force"]
            if not forces:
                raise ConfigError(
                    "section 'daq.trigger': no force channel to trigger on; name the channel in 'source'"
                )
            return forces[0]
        for c in self.channels:
            if c.name == source:
                return c
        raise ConfigError(
            f"section 'daq.trigger': source {source!r} names no channel; "
            f"channels: {', '.join(c.name for c in self.channels)}"
        )
