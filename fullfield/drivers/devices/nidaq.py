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

With ``acquisition: continuous`` (and trigger ``type: none`` or
``start-digital``) the task streams blocks instead, which the ``software``
trigger of the same test watches and cuts the record from (see
`NidaqDAQ.blocks` and `drivers.devices.software_trigger`).

The start trigger can be exported to a PFI line (``export_start_trigger``)
so that the camera starts with the DAQ, and the reference trigger (the hit)
too (``export_reference_trigger``), for a camera that must see the hit. Samples are read straight into a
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
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import DriverError
from fullfield.drivers.devices.nidaq_settings import (
    STANDARD_GRAVITY,
    NidaqChannelSettings,
    NidaqSettings,
    NidaqTriggerSettings,
)
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import SI_UNITS, ChannelInfo, DaqRecord

__all__ = ["NidaqChannelSettings", "NidaqDAQ", "NidaqSettings", "NidaqTriggerSettings", "factory"]

# DAQmx errors that mean "not yet": wait-until-done, timed out, samples not yet acquired.
DAQMX_TIMEOUT_CODES = (-200560, -200474, -200284)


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
    shared : dict, optional
        Objects shared by the devices of a test (a new empty dict when
        None). A continuous acquisition puts its stream there at
        `configure` (``stream``, ``stream_sample_rate``, ``stream_channels``)
        and reads the record the software trigger cut from ``stream_capture``.

    Notes
    -----
    Life cycle: `configure` builds the task (channels, clock, trigger,
    export) and commits it, so a wrong setting fails before the test;
    `arm` starts it; `wait` blocks until the trigger fired and every
    sample is acquired; `read` returns the `DaqRecord`; `close` clears the
    task.
    """

    def __init__(self, settings: Mapping[str, Any] | None = None, shared: dict | None = None) -> None:
        super().__init__("nidaqmx DAQ")
        self._defaults = dict(settings or {})
        self.shared = shared if shared is not None else {}
        self.settings: NidaqSettings | None = None
        self._task: Any = None
        self._running = False

    @property
    def channels(self) -> tuple[ChannelInfo, ...]:
        """What each row of the records holds (after `configure`)."""
        if self.settings is None:
            raise DriverError(f"{self.name}: not configured; call configure() first")
        return tuple(
            ChannelInfo(
                name=ch.name,
                kind=ch.kind,
                unit=SI_UNITS[ch.kind],
                sensitivity=ch.sensitivity_si,
                position=ch.position,
                direction=ch.direction,
            )
            for ch in self.settings.channels
        )

    def blocks(self) -> Iterator[np.ndarray]:
        """The stream of a continuous acquisition, block after block.

        Yields
        ------
        numpy.ndarray, shape (n_channels, block_size)
            The next samples of every channel in SI units, in order and
            without gaps (DAQmx raises if its buffer overflowed, which ends
            the stream with a `DriverError`).

        Raises
        ------
        DriverError
            When the acquisition is not continuous or not armed, or on a
            device error.
        """
        from nidaqmx.stream_readers import AnalogMultiChannelReader

        config = self.settings
        if config is None or config.acquisition != "continuous":
            raise DriverError(f"{self.name}: blocks() needs acquisition: continuous")
        if not self._running:
            raise DriverError(f"{self.name}: the stream has not started; call arm() first")
        reader = AnalogMultiChannelReader(self._task.in_stream)
        n = config.block_size
        while self._running:
            block = np.empty((len(config.channels), n), dtype=np.float64)
            with self._daq_errors("reading the stream", timeout=config.read_timeout,
                                  hint="the stream stalled; check the sample clock and the device"):
                reader.read_many_sample(block, number_of_samples_per_channel=n, timeout=config.read_timeout)
            yield block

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
        if config.acquisition == "continuous":
            # The software trigger of the same test finds the stream here.
            self.shared.update(
                stream=self.blocks, stream_sample_rate=config.sample_rate, stream_channels=self.channels
            )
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
                sample_mode=AcquisitionType.FINITE if config.acquisition == "finite" else AcquisitionType.CONTINUOUS,
                samps_per_chan=config.buffer_length,
            )
        trig = config.trigger
        with self._daq_errors(f"setting the {trig.type} trigger"):
            if trig.type == "reference-analog":
                task.triggers.reference_trigger.cfg_anlg_edge_ref_trig(
                    config.physical(config.trigger_channel),
                    pretrigger_samples=trig.pretrigger,
                    trigger_slope=Slope.RISING if trig.slope == "rising" else Slope.FALLING,
                    trigger_level=trig.level,
                )
            elif trig.type == "start-digital":
                assert trig.source is not None  # NidaqSettings refuses a start-digital trigger without one
                task.triggers.start_trigger.cfg_dig_edge_start_trig(
                    config.terminal(trig.source),
                    trigger_edge=Edge.RISING if trig.slope == "rising" else Edge.FALLING,
                )
        if config.export_start_trigger:
            terminal = config.terminal(config.export_start_trigger)
            with self._daq_errors(f"exporting the start trigger to {terminal}"):
                task.export_signals.export_signal(Signal.START_TRIGGER, terminal)
        if config.export_reference_trigger:
            terminal = config.terminal(config.export_reference_trigger)
            with self._daq_errors(f"exporting the reference trigger to {terminal}"):
                task.export_signals.export_signal(Signal.REFERENCE_TRIGGER, terminal)
        # Committing reserves the hardware and checks every setting now,
        # not when the operator is already holding the hammer.
        with self._daq_errors("committing the task"):
            task.control(TaskMode.TASK_COMMIT)

    def _arm(self) -> None:
        self._stop()
        self.shared.pop("stream_capture", None)  # a capture of an earlier test is not this one's
        with self._daq_errors("starting the task"):
            self._task.start()
        self._running = True

    def _wait(self, timeout: float) -> None:
        config = self.settings
        assert config is not None  # configure() ran: the life cycle says so
        if config.acquisition == "continuous":
            # The software trigger cut the record from the stream.
            if self.shared.get("stream_capture") is None:
                raise DriverError(
                    f"{self.name}: in continuous acquisition the software trigger cuts the record: "
                    "wait on the trigger (backend: software) before waiting on the DAQ"
                )
            return
        with self._daq_errors("waiting for the trigger", timeout=timeout):
            self._task.wait_until_done(timeout=timeout)

    def _read(self) -> DaqRecord:
        from nidaqmx.stream_readers import AnalogMultiChannelReader

        config = self.settings
        assert config is not None
        if config.acquisition == "continuous":
            capture = self.shared["stream_capture"]
            self._stop()
            return DaqRecord(data=capture.data, sample_rate=config.sample_rate, channels=self.channels,
                             trigger_index=capture.trigger_index)
        n = config.record_length
        data = np.empty((len(config.channels), n), dtype=np.float64)
        with self._daq_errors("reading the samples", timeout=config.read_timeout):
            reader = AnalogMultiChannelReader(self._task.in_stream)
            got = reader.read_many_sample(data, number_of_samples_per_channel=n, timeout=config.read_timeout)
        self._stop()
        if got != n:
            raise DriverError(f"{self.name}: read {got} of {n} samples per channel; check the device and retry")
        return DaqRecord(data=data, sample_rate=config.sample_rate, channels=self.channels,
                         trigger_index=config.trigger.pretrigger)

    def _close(self) -> None:
        self._clear_task()

    # -- helpers ------------------------------------------------------------
    def _stop(self) -> None:
        """Stop a started task (finite ones too, so that they can start again)."""
        if self._running:
            self._running = False
            with self._daq_errors("stopping the task"):
                self._task.stop()

    def _clear_task(self) -> None:
        self._running = False
        task, self._task = self._task, None
        if task is not None:
            with self._daq_errors("closing the task"):
                task.close()

    @contextlib.contextmanager
    def _daq_errors(
        self,
        action: str,
        timeout: float | None = None,
        hint: str = "no trigger arrived; check the trigger source, level and slope, and hit the structure",
    ) -> Iterator[None]:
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
                    f"{self.name}: {action} timed out after {timeout:g} s (DAQmx error {code}): {hint}"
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
        Objects shared by the devices of a test. A continuous acquisition
        puts its stream there at ``configure()`` (``stream``,
        ``stream_sample_rate``, ``stream_channels``) for the software
        trigger, and reads the record the trigger cut from
        ``stream_capture``.

    Returns
    -------
    NidaqDAQ
        Not yet configured: ``configure()`` applies `settings` (keys given
        to ``configure`` override them).
    """
    from_mapping(NidaqSettings, settings, "daq")
    return NidaqDAQ(settings, shared)
