"""NI-DAQmx backend: IEPE force and acceleration channels of a hammer test.

The ``nidaqmx`` backend of the ``daq`` role. It builds one DAQmx task with
an IEPE channel per sensor (``DAQmxCreateAIForceIEPEChan`` for the hammer,
``DAQmxCreateAIAccelChan`` for the accelerometers), a finite sample clock
(51 200 Hz by default) and one of the two triggers a hammer test uses:

``reference-analog``
    A reference trigger on the force channel: an analog edge at ``level``
    newtons on the ``slope`` given, keeping ``pretrigger_samples`` before it.
``start-digital``
    A start trigger on a digital edge of a PFI line (e.g. a trigger box).

The start trigger can be exported to a PFI line (``export_start_trigger``)
so that the camera starts with the DAQ. Samples are read straight into a
numpy array with `nidaqmx.stream_readers.AnalogMultiChannelReader`, already
scaled by DAQmx to SI units (N and m/s^2), and returned as a `DaqRecord`.

``nidaqmx`` (major version 1) is imported inside this module only. Without
NI's driver, or when the device reports an error, every step raises a
`DriverError` that says what to install or check.

A config section looks like::

    daq:
      backend: nidaqmx
      device: Dev1
      sample_rate: 51200
      duration: 2.0
      export_start_trigger: /Dev1/PFI0
      trigger: {type: reference-analog, source: force, level: 20.0,
                slope: rising, pretrigger_samples: 2048}
      channels:
        - {name: force, kind: force, physical_channel: ai0,
           sensitivity: 2.25, sensitivity_unit: mV/N}
        - {name: acc1, kind: acceleration, physical_channel: ai1,
           sensitivity: 100, sensitivity_unit: mV/g, position: 0.25}
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from drivers.config import from_mapping
from drivers.errors import ConfigError, DriverError
from drivers.protocols import Device
from drivers.records import SI_UNITS, ChannelInfo, DaqRecord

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
DAQMX_TIMEOUT_CODES = (-200560, -200474, -200284)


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
    type : {"reference-analog", "start-digital"}
        Analog edge reference trigger on a channel of the task, or digital
        edge start trigger on a PFI line.
    source : str or None
        ``reference-analog``: name of the channel to trigger on (None: the
        first force channel). ``start-digital``: the terminal, e.g.
        ``"/Dev1/PFI1"`` (required).
    level : float
        Trigger level of ``reference-analog`` in the channel's SI unit (N).
    slope : {"rising", "falling"}
        Edge to trigger on.
    pretrigger_samples : int
        Samples kept before the reference trigger (at least 2); must be 0
        for a start trigger, which has none.
    """

    type: Literal["reference-analog", "start-digital"] = "reference-analog"
    source: str | None = None
    level: float = 10.0
    slope: Literal["rising", "falling"] = "rising"
    pretrigger_samples: int = 2048


@dataclass
class NidaqSettings:
    """The ``daq`` section of the ``nidaqmx`` backend.

    Parameters
    ----------
    device : str
        DAQmx device name as shown in NI MAX (``"Dev1"``, ``"cDAQ1Mod1"``).
    sample_rate : float
        Sample clock rate, Hz.
    n_samples : int or None
        Samples per channel in the record, pretrigger included.
    duration : float or None
        Record length in s, used when `n_samples` is None (2 s if both are
        None).
    channels : list of NidaqChannelSettings
        The sensors, at least one.
    trigger : NidaqTriggerSettings
        How the acquisition is triggered.
    export_start_trigger : str or None
        Terminal the start trigger is exported to for the camera
        (``"/Dev1/PFI0"``), or None.
    read_timeout : float
        Seconds allowed for reading the samples once the task is done.
    task_name : str
        Name of the DAQmx task.
    """

    device: str = "Dev1"
    sample_rate: float = 51200.0
    n_samples: int | None = None
    duration: float | None = None
    channels: list[NidaqChannelSettings] = field(default_factory=list)
    trigger: NidaqTriggerSettings = field(default_factory=NidaqTriggerSettings)
    export_start_trigger: str | None = None
    read_timeout: float = 10.0
    task_name: str = "fullfield-daq"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise ConfigError(f"section 'daq': sample_rate must be positive, got {self.sample_rate}")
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
        if self.record_length < 2:
            raise ConfigError(f"section 'daq': the record must hold at least 2 samples, got {self.record_length}")
        trig = self.trigger
        if trig.type == "reference-analog":
            self.trigger_channel  # validates the source
            post = self.record_length - trig.pretrigger_samples
            if trig.pretrigger_samples < MIN_REFERENCE_SAMPLES or post < MIN_REFERENCE_SAMPLES:
                raise ConfigError(
                    f"section 'daq.trigger': pretrigger_samples must be at least {MIN_REFERENCE_SAMPLES} and leave "
                    f"{MIN_REFERENCE_SAMPLES} after the trigger in the {self.record_length}-sample record, "
                    f"got {trig.pretrigger_samples}"
                )
            if not math.isfinite(trig.level):
                raise ConfigError(f"section 'daq.trigger': level must be finite, got {trig.level}")
        else:
            if not trig.source:
                raise ConfigError(
                    "section 'daq.trigger': a start-digital trigger needs 'source', the PFI terminal "
                    "of the trigger line, e.g. /Dev1/PFI1"
                )
            if trig.pretrigger_samples != 0:
                raise ConfigError(
                    "section 'daq.trigger': a start-digital trigger has no pretrigger samples; "
                    "set pretrigger_samples: 0 or use type: reference-analog"
                )
        if not self.read_timeout > 0:
            raise ConfigError(f"section 'daq': read_timeout must be positive, got {self.read_timeout}")

    @property
    def record_length(self) -> int:
        """Samples per channel, pretrigger included."""
        if self.n_samples is not None:
            return int(self.n_samples)
        duration = 2.0 if self.duration is None else self.duration
        return int(round(duration * self.sample_rate))

    def physical(self, channel: NidaqChannelSettings) -> str:
        """Fully qualified physical channel of `channel` (``"Dev1/ai0"``)."""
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


def _import_nidaqmx() -> Any:
    """Import ``nidaqmx`` (major version 1) or say how to install it."""
    try:
        import nidaqmx
        import nidaqmx.stream_readers  # noqa: F401  (used in _read)
    except ImportError as exc:
        raise DriverError(
            f"the nidaqmx backend needs the Python package nidaqmx 1.x: pip install 'nidaqmx>=1,<2' ({exc})"
        ) from exc
    major = str(getattr(nidaqmx, "__version__", "1")).split(".")[0]
    if major != "1":
        raise DriverError(
            f"the nidaqmx backend is written for nidaqmx 1.x, found {nidaqmx.__version__}; "
            "pip install 'nidaqmx>=1,<2'"
        )
    return nidaqmx


class NidaqDAQ(Device):
    """A DAQmx task recording one triggered hammer test.

    Parameters
    ----------
    settings : mapping, optional
        Default settings (see `NidaqSettings`), applied by `configure`.

    Notes
    -----
    Life cycle: `configure` builds the task (channels, clock, trigger,
    export) and commits it, so a wrong setting fails before the test;
    `arm` starts it; `wait` blocks until the trigger fired and every
    sample is acquired; `read` returns the `DaqRecord`; `close` clears the
    task.
    """

    def __init__(self, settings: Mapping[str, Any] | None = None) -> None:
        super().__init__("nidaqmx DAQ")
        self._defaults = dict(settings or {})
        self.settings: NidaqSettings | None = None
        self._task: Any = None

    # -- life cycle -------------------------------------------------------
    def _configure(self, settings: dict[str, Any]) -> None:
        # Keys given to configure() override those the factory was given.
        config = from_mapping(NidaqSettings, {**self._defaults, **settings}, "daq")
        nidaqmx = _import_nidaqmx()
        from nidaqmx.constants import (
            AccelSensitivityUnits,
            AccelUnits,
            AcquisitionType,
            Coupling,
            Edge,
            ExcitationSource,
            ForceIEPESensorSensitivityUnits,
            ForceUnits,
            Signal,
            Slope,
            TaskMode,
        )

        self._clear_task()
        self.settings = config
        with self._daq_errors("creating the task"):
            self._task = nidaqmx.Task(config.task_name)
        task = self._task
        for ch in config.channels:
            physical = config.physical(ch)
            source = ExcitationSource.INTERNAL if ch.excitation_current > 0 else ExcitationSource.NONE
            low, high = ch.limits
            with self._daq_errors(f"adding channel {ch.name!r} on {physical}"):
                if ch.kind == "force":
                    # DAQmx scales to newtons itself from a sensitivity in mV/N.
                    chan = task.ai_channels.add_ai_force_iepe_chan(
                        physical,
                        name_to_assign_to_channel=ch.name,
                        min_val=low,
                        max_val=high,
                        units=ForceUnits.NEWTONS,
                        sensitivity=ch.sensitivity_si * 1e3,
                        sensitivity_units=ForceIEPESensorSensitivityUnits.MILLIVOLTS_PER_NEWTON,
                        current_excit_source=source,
                        current_excit_val=ch.excitation_current,
                    )
                else:
                    # DAQmx takes accelerometer sensitivities per g only; it
                    # still scales the samples to m/s^2 when asked to.
                    chan = task.ai_channels.add_ai_accel_chan(
                        physical,
                        name_to_assign_to_channel=ch.name,
                        min_val=low,
                        max_val=high,
                        units=AccelUnits.METERS_PER_SECOND_SQUARED,
                        sensitivity=ch.sensitivity_si * STANDARD_GRAVITY * 1e3,
                        sensitivity_units=AccelSensitivityUnits.MILLIVOLTS_PER_G,
                        current_excit_source=source,
                        current_excit_val=ch.excitation_current,
                    )
                chan.ai_coupling = Coupling.AC if ch.coupling == "AC" else Coupling.DC
        with self._daq_errors("setting the sample clock"):
            task.timing.cfg_samp_clk_timing(
                config.sample_rate,
                sample_mode=AcquisitionType.FINITE,
                samps_per_chan=config.record_length,
            )
        trig = config.trigger
        with self._daq_errors(f"setting the {trig.type} trigger"):
            if trig.type == "reference-analog":
                task.triggers.reference_trigger.cfg_anlg_edge_ref_trig(
                    config.physical(config.trigger_channel),
                    pretrigger_samples=trig.pretrigger_samples,
                    trigger_slope=Slope.RISING if trig.slope == "rising" else Slope.FALLING,
                    trigger_level=trig.level,
                )
            else:
                task.triggers.start_trigger.cfg_dig_edge_start_trig(
                    trig.source,
                    trigger_edge=Edge.RISING if trig.slope == "rising" else Edge.FALLING,
                )
        if config.export_start_trigger:
            with self._daq_errors(f"exporting the start trigger to {config.export_start_trigger}"):
                task.export_signals.export_signal(Signal.START_TRIGGER, config.export_start_trigger)
        # Committing reserves the hardware and checks every setting now,
        # not when the operator is already holding the hammer.
        with self._daq_errors("committing the task"):
            task.control(TaskMode.TASK_COMMIT)

    def _arm(self) -> None:
        with self._daq_errors("starting the task"):
            self._task.start()

    def _wait(self, timeout: float) -> None:
        with self._daq_errors("waiting for the trigger", timeout=timeout):
            self._task.wait_until_done(timeout=timeout)

    def _read(self) -> DaqRecord:
        from nidaqmx.stream_readers import AnalogMultiChannelReader

        config = self.settings
        assert config is not None  # configure() ran: the life cycle says so
        n = config.record_length
        data = np.empty((len(config.channels), n), dtype=np.float64)
        with self._daq_errors("reading the samples", timeout=config.read_timeout):
            reader = AnalogMultiChannelReader(self._task.in_stream)
            got = reader.read_many_sample(data, number_of_samples_per_channel=n, timeout=config.read_timeout)
            self._task.stop()
        if got != n:
            raise DriverError(f"{self.name}: read {got} of {n} samples per channel; check the device and retry")
        channels = tuple(
            ChannelInfo(
                name=ch.name,
                kind=ch.kind,
                unit=SI_UNITS[ch.kind],
                sensitivity=ch.sensitivity_si,
                position=ch.position,
                direction=ch.direction,
            )
            for ch in config.channels
        )
        trigger_index = config.trigger.pretrigger_samples if config.trigger.type == "reference-analog" else 0
        return DaqRecord(data=data, sample_rate=config.sample_rate, channels=channels, trigger_index=trigger_index)

    def _close(self) -> None:
        self._clear_task()

    # -- helpers ------------------------------------------------------------
    def _clear_task(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            with self._daq_errors("closing the task"):
                task.close()

    @contextlib.contextmanager
    def _daq_errors(self, action: str, timeout: float | None = None) -> Iterator[None]:
        """Turn nidaqmx's errors during `action` into a `DriverError` saying what to do."""
        import nidaqmx.errors

        device = self.settings.device if self.settings is not None else "the device"
        try:
            yield
        except nidaqmx.errors.DaqNotFoundError as exc:
            # Not a DaqError: the C library itself is missing.
            raise DriverError(
                f"{self.name}: NI-DAQmx is not installed ({action}): install NI's driver "
                "(Windows: NI-DAQmx from ni.com/downloads; Linux: python -m nidaqmx installdriver), "
                "or use backend: sim without hardware"
            ) from exc
        except nidaqmx.errors.DaqError as exc:
            code = exc.error_code
            summary = str(exc).strip().splitlines()[0] if str(exc).strip() else "no description"
            if code in DAQMX_TIMEOUT_CODES and timeout is not None:
                raise DriverError(
                    f"{self.name}: {action} timed out after {timeout:g} s (DAQmx error {code}): "
                    "no trigger arrived; check the trigger source, level and slope, and hit the structure"
                ) from exc
            raise DriverError(
                f"{self.name}: {action} failed on {device} (DAQmx error {code}: {summary}); "
                "check the device name and channels in NI MAX, the wiring and the settings"
            ) from exc
        except nidaqmx.errors.Error as exc:
            raise DriverError(f"{self.name}: {action} failed: {exc}; check the NI-DAQmx installation") from exc


def factory(settings: Mapping[str, Any], shared: dict) -> NidaqDAQ:
    """Registry factory of the ``nidaqmx`` DAQ backend.

    Parameters
    ----------
    settings : mapping
        The ``daq`` section without ``backend`` (see `NidaqSettings`).
        Validated here, so a bad key fails before any hardware is touched.
    shared : dict
        Objects shared by the devices of a test (unused).

    Returns
    -------
    NidaqDAQ
        Not yet configured: ``configure()`` applies `settings` (keys given
        to ``configure`` override them).
    """
    from_mapping(NidaqSettings, settings, "daq")
    return NidaqDAQ(settings)
