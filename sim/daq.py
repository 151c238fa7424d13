"""The simulated DAQ's settings and the synthesis of its record.

Each channel is a sensor on the true beam: the hammer's force sensor, or an
accelerometer at a position. A sample is the exact true signal at its instant
plus white sensor noise (rms, in the channel's SI unit), converted to volts by
the sensor's sensitivity, quantized by the ADC (``adc_bits`` over
``+-range`` V, clipped at the range like a real input) and converted back.
The true response holds the modes up to ``sim.max_frequency``, below the
DAQ's Nyquist frequency, so the samples are band-limited as an
anti-aliasing filter would leave them (the force pulse is sampled as it is).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from drivers.errors import ConfigError
from drivers.records import SI_UNITS, ChannelInfo, DaqRecord
from sim.lab import VirtualLab

__all__ = ["NYQUIST_MARGIN", "SimChannel", "SimDaqSettings", "check_against_lab", "synthesize"]

# The Nyquist frequency must exceed the band by this factor (room for the roll-off).
NYQUIST_MARGIN = 1.2


@dataclass
class SimChannel:
    """One channel of the simulated DAQ.

    Parameters
    ----------
    name : str
        Unique channel name.
    kind : {"force", "acceleration"}
        The hammer's force sensor, or an accelerometer.
    position : float or None
        Position on the beam, m (required for an accelerometer; a force
        channel is at the hammer, ``sim.hammer.position``).
    sensitivity : float
        Sensor sensitivity, V per SI unit (V/N, V/(m/s^2)).
    noise : float
        Rms sensor noise, in the SI unit.
    range : float
        The ADC input range, +-V.
    """

    name: str
    kind: Literal["force", "acceleration"]
    position: float | None = None
    sensitivity: float = 1.0
    noise: float = 0.0
    range: float = 5.0


def _default_channels() -> list[SimChannel]:
    # A modal hammer (2.25 mV/N) and two 4 g accelerometers (0.51 mV/(m/s^2) = 5 mV/g).
    return [
        SimChannel("force", "force", 0.1, sensitivity=2.25e-3, noise=0.02, range=5.0),
        SimChannel("acc1", "acceleration", 0.1, sensitivity=5.1e-4, noise=0.03, range=5.0),
        SimChannel("acc2", "acceleration", 0.3, sensitivity=5.1e-4, noise=0.03, range=5.0),
    ]


@dataclass
class SimDaqSettings:
    """Settings of the simulated DAQ (the ``daq:`` section with ``backend: sim``).

    Parameters
    ----------
    sample_rate : float
        Samples per second, Hz.
    duration : float
        Length of the record, s (pretrigger included).
    pretrigger : float
        Time recorded before the trigger, s.
    adc_bits : int
        ADC resolution over the input range.
    channels : list of SimChannel
        The sensors, at least one, names unique; by default the hammer's
        force sensor at 0.1 m and accelerometers at 0.1 m and 0.3 m.
    """

    sample_rate: float = 51200.0
    duration: float = 0.4
    pretrigger: float = 0.01
    adc_bits: int = 24
    channels: list[SimChannel] = field(default_factory=_default_channels)

    def __post_init__(self) -> None:
        if not self.sample_rate > 0:
            raise ConfigError(f"daq.sample_rate must be positive, got {self.sample_rate}")
        if not self.duration > 0:
            raise ConfigError(f"daq.duration must be positive, got {self.duration}")
        if not 0 <= self.pretrigger < self.duration:
            raise ConfigError(f"daq.pretrigger must be in [0, duration), got {self.pretrigger}")
        if not 8 <= self.adc_bits <= 32:
            raise ConfigError(f"daq.adc_bits must be 8 to 32, got {self.adc_bits}")
        if not self.channels:
            raise ConfigError("daq.channels is empty; give at least the force channel")
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise ConfigError(f"daq.channels: names are not unique: {names}")
        for i, c in enumerate(self.channels):
            for key in ("sensitivity", "range"):
                if not getattr(c, key) > 0:
                    raise ConfigError(f"daq.channels[{i}].{key} must be positive, got {getattr(c, key)}")
            if not c.noise >= 0:
                raise ConfigError(f"daq.channels[{i}].noise must be >= 0, got {c.noise}")

    @property
    def n_samples(self) -> int:
        return int(round(self.duration * self.sample_rate))

    @property
    def trigger_index(self) -> int:
        return int(round(self.pretrigger * self.sample_rate))


def check_against_lab(settings: SimDaqSettings, lab: VirtualLab) -> None:
    """Refuse settings that the virtual lab cannot honour.

    Parameters
    ----------
    settings : SimDaqSettings
        The simulated DAQ's settings to check.
    lab : VirtualLab
        The lab they are for: its beam length, hammer position and
        ``sim.max_frequency`` bound the channels and the sample rate.

    Raises
    ------
    ConfigError
        A channel off the beam, an accelerometer without a position, a force
        channel away from the hammer, or a sample rate whose Nyquist frequency
        does not cover the band with margin.
    """
    c = lab.config
    length = c.beam.length
    nyquist = settings.sample_rate / 2
    if nyquist < NYQUIST_MARGIN * c.max_frequency:
        raise ConfigError(
            f"daq.sample_rate {settings.sample_rate} Hz: its Nyquist frequency {nyquist} Hz must be at "
            f"least {NYQUIST_MARGIN} x sim.max_frequency ({c.max_frequency} Hz); raise the rate"
        )
    for i, ch in enumerate(settings.channels):
        where = f"daq.channels[{i}] ({ch.name!r})"
        if ch.kind == "acceleration":
            if ch.position is None:
                raise ConfigError(f"{where}: an accelerometer needs a position on the beam (m)")
            if not 0 <= ch.position <= length:
                raise ConfigError(f"{where}: position {ch.position} m is off the beam (0 to {length} m)")
        elif ch.position is not None and abs(ch.position - c.hammer.position) > 1e-9:
            raise ConfigError(
                f"{where}: a force channel measures the hammer, at sim.hammer.position = "
                f"{c.hammer.position} m, not at {ch.position} m"
            )


def synthesize(lab: VirtualLab, settings: SimDaqSettings, rng: np.random.Generator) -> DaqRecord:
    """The DAQ's record of the lab's hit.

    Parameters
    ----------
    lab : VirtualLab
        A lab whose hammer has hit (`VirtualLab.fire`).
    settings : SimDaqSettings
        Sample rate, record length, pretrigger, ADC and channels to record.
    rng : numpy.random.Generator
        Source of the sensor noise.

    Returns
    -------
    DaqRecord
        ``(n_channels, n_samples)`` in N and m/s^2, trigger at ``trigger_index``.
    """
    n, i0 = settings.n_samples, settings.trigger_index
    t = (np.arange(n) - i0) / settings.sample_rate
    rows, infos = [], []
    accel_positions = [ch.position for ch in settings.channels if ch.kind == "acceleration"]
    accel = lab.displacement(np.array(accel_positions, float), t, 2) if accel_positions else None
    k = 0
    for ch in settings.channels:
        if ch.kind == "force":
            clean = lab.force(t)
            position = lab.config.hammer.position
        else:
            clean = accel[k]
            position = ch.position
            k += 1
        noisy = clean + ch.noise * rng.standard_normal(n)
        rows.append(_adc(noisy * ch.sensitivity, ch.range, settings.adc_bits) / ch.sensitivity)
        infos.append(ChannelInfo(ch.name, ch.kind, SI_UNITS[ch.kind], ch.sensitivity, position, "y"))
    return DaqRecord(np.array(rows), settings.sample_rate, tuple(infos), trigger_index=i0)


def _adc(volts: np.ndarray, full_range: float, bits: int) -> np.ndarray:
    """Quantize `volts` to `bits` over +-`full_range` V, clipping at the range."""
    step = 2.0 * full_range / 2**bits
    codes = np.clip(np.round(volts / step), -(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return codes * step
