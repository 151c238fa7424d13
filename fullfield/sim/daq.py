"""The simulated DAQ's settings and the synthesis of its record.

Each channel is a sensor on the true beam: the hammer's force sensor, or an
accelerometer at a position. A sample is the exact true signal at its instant
plus white sensor noise (rms, in the channel's SI unit), converted to volts by
the sensor's sensitivity, quantized by the ADC (``adc_bits`` over
``+-range`` V, clipped at the range like a real input) and converted back.
The true response holds the modes up to ``sim.max_frequency``, below the
DAQ's Nyquist frequency, so the samples are band-limited as an
anti-aliasing filter would leave them (the force pulse is sampled as it is).

With ``anti_alias: true`` the record passes a delta-sigma DSA card's digital
anti-alias filter (`anti_alias_taps`: linear phase, pass band to 0.45 fs with
1e-6 ripple, stop band from 0.55 fs at -120 dB), with its group delay
compensated as NI-DAQmx does for DSA devices by default, so the timing is
unchanged. The filter is a continuous-time kernel (a Kaiser-windowed sinc)
applied to the channel's signal (true signal plus sensor noise) before the
ADC, computed exactly:

- the smooth part of the signal is synthesized at `ANTI_ALIAS_OVERSAMPLING`
  (4) times the sample rate and filtered by the kernel's samples (the taps),
  keeping every 4th instant (the sample instants): exact for content below
  3.45 fs, to the kernel's own -120 dB;
- the hammer's force is not smooth (a half sine starts and ends with a
  corner, so it has content at every frequency, which a sampled sum would
  fold back: 0.2 N, 7e-4 of the peak, at 4x), so its filtered value is the
  integral of the kernel times the pulse, by Gauss-Legendre quadrature; an
  accelerometer's signal is that of the force times the modes' instantaneous
  gain (the sum over the modes of the shape at the sensor times the shape at
  the hit) plus a smooth remainder, filtered as above;
- the sensor noise is white to 2 fs at the density it has without the
  filter (rms ``noise * 2`` at 4 fs), so the record keeps its density up to
  0.45 fs and loses what lies above 0.55 fs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from fullfield.drivers.errors import ArgumentError, ConfigError
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ, MAX_SAMPLES, check_fits_memory
from fullfield.drivers.records import SI_UNITS, ChannelInfo, DaqRecord
from fullfield.sim.lab import VirtualLab

__all__ = ["ANTI_ALIAS_OVERSAMPLING", "NYQUIST_MARGIN", "SimChannel", "SimDaqSettings", "anti_alias",
           "anti_alias_taps", "check_against_lab", "synthesize"]

# The Nyquist frequency must exceed the band by this factor (room for the roll-off).
NYQUIST_MARGIN = 1.2

#: Rate, in sample rates, at which a record is synthesized for the anti-alias filter.
ANTI_ALIAS_OVERSAMPLING = 4

# The DSA filter's design: cut-off (-6 dB) at 0.5 fs, transition 0.45 to 0.55 fs, Kaiser
# window for 120 dB (pass-band ripple and stop-band level 1e-6).
_AA_PASS, _AA_STOP, _AA_DB = 0.45, 0.55, 120.0
# Instants per piece of the oversampled synthesis (bounds its memory to some 50 MB).
_CHUNK = 1 << 14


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
        Rms sensor noise, in the SI unit: white over the band 0 to fs / 2 (density
        ``noise**2 / (fs / 2)`` per Hz). With the DAQ's ``anti_alias`` the noise keeps that
        density up to 0.45 fs and is removed above 0.55 fs (its rms stays within 1 % of
        `noise`).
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
    anti_alias : bool
        Pass every channel (true signal plus sensor noise, before the ADC) through a
        delta-sigma DSA card's anti-alias filter: linear-phase FIR, flat (1e-6) to 0.45 fs,
        -120 dB from 0.55 fs, group delay compensated (no time shift); see `anti_alias`.
        False (default): the exact signal at the sample instants, as before.
    """

    sample_rate: float = 51200.0
    duration: float = 0.4
    pretrigger: float = 0.01
    adc_bits: int = 24
    channels: list[SimChannel] = field(default_factory=_default_channels)
    anti_alias: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.sample_rate <= MAX_SAMPLE_RATE_HZ:
            raise ConfigError(f"daq.sample_rate must be positive and at most {MAX_SAMPLE_RATE_HZ:g} Hz "
                              f"(drivers.limits.MAX_SAMPLE_RATE_HZ), got {self.sample_rate}")
        if not self.duration > 0:
            raise ConfigError(f"daq.duration must be positive, got {self.duration}")
        if self.duration * self.sample_rate > MAX_SAMPLES:
            raise ConfigError(f"daq.duration {self.duration:g} s at {self.sample_rate:g} Hz is more than "
                              f"{MAX_SAMPLES:g} samples per channel (drivers.limits.MAX_SAMPLES)")
        # The synthesis holds a few float64 copies of every channel's record.
        check_fits_memory(4 * 8.0 * self.duration * self.sample_rate * max(len(self.channels), 1),
                          f"daq.duration {self.duration:g} s at {self.sample_rate:g} Hz",
                          "shorten daq.duration or lower daq.sample_rate", error=ConfigError)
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
        if not isinstance(self.anti_alias, (bool, np.bool_)):
            raise ConfigError(f"daq.anti_alias must be true or false, got {self.anti_alias!r}")

    @property
    def n_samples(self) -> int:
        """Samples per channel in the record, pretrigger included: ``round(duration * sample_rate)``."""
        return int(round(self.duration * self.sample_rate))

    @property
    def trigger_index(self) -> int:
        """Index of the trigger's sample in the record: ``round(pretrigger * sample_rate)``."""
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
    if settings.anti_alias:
        return _synthesize_filtered(lab, settings, rng, t)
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


def _synthesize_filtered(lab: VirtualLab, settings: SimDaqSettings, rng: np.random.Generator,
                         t: np.ndarray) -> DaqRecord:
    """`synthesize` with the DSA filter (see the module's docstring for the method)."""
    m = ANTI_ALIAS_OVERSAMPLING
    fs = settings.sample_rate
    taps = anti_alias_taps(m)
    d = taps.size // 2
    n, i0 = t.size, settings.trigger_index
    # The oversampled instants: m per sample, and d more at each side so that the filter sees
    # the signal itself (it exists before and after the record), not a padding.
    t_hi = (np.arange(m * (n - 1) + 1 + 2 * d) - d - m * i0) / (m * fs)
    force_hi = lab.force(t_hi)                                # (raises before any hit)
    force_out = _filtered_pulses(lab.pulses, t, fs, m)          # the filter's exact output for the force
    accel_positions = [ch.position for ch in settings.channels if ch.kind == "acceleration"]
    if accel_positions:
        x = np.array(accel_positions, float)
        # In chunks of instants: the modal response's temporaries are (n_modes, n_t) complex.
        accel = np.concatenate([lab.displacement(x, t_hi[a:a + _CHUNK], 2)
                                for a in range(0, t_hi.size, _CHUNK)], axis=1)
        # The part of the acceleration that follows the force at once (sum over the modes of
        # shape at x times shape at the hit): the rest is smooth (C2), sampled at m fs exactly.
        gain = lab.modes.deflection(x).T @ lab.modes.deflection(np.array([lab.config.hammer.position]))[:, 0]
    rows, infos = [], []
    k = 0
    for ch in settings.channels:
        # White noise of the same density as at the sample rate: rms noise * sqrt(m) at m fs.
        noise = ch.noise * np.sqrt(m) * rng.standard_normal(t_hi.size)
        if ch.kind == "force":
            filtered = anti_alias(noise, m, taps) + force_out
            position = lab.config.hammer.position
        else:
            smooth = accel[k] - gain[k] * force_hi
            filtered = anti_alias(smooth + noise, m, taps) + gain[k] * force_out
            position = ch.position
            k += 1
        rows.append(_adc(filtered * ch.sensitivity, ch.range, settings.adc_bits) / ch.sensitivity)
        infos.append(ChannelInfo(ch.name, ch.kind, SI_UNITS[ch.kind], ch.sensitivity, position, "y"))
    return DaqRecord(np.array(rows), settings.sample_rate, tuple(infos), trigger_index=i0)


def _kernel(u: np.ndarray, factor: int) -> np.ndarray:
    """The DSA filter as a function of the continuous lag `u`, in samples at ``factor * fs``.

    A Kaiser-windowed sinc, zero beyond ``|u| = d``, before the normalisation to unit DC gain:
    its values at the integers are the taps.
    """
    cutoff = 0.5 * (_AA_PASS + _AA_STOP) / factor            # cycles per oversampled sample
    d = _half_length(factor)
    beta = 0.1102 * (_AA_DB - 8.7)
    u = np.asarray(u, dtype=float)
    inside = np.abs(u) <= d
    window = np.i0(beta * np.sqrt(np.clip(1.0 - (u / d) ** 2, 0.0, None))) / np.i0(beta)
    return np.where(inside, 2 * cutoff * np.sinc(2 * cutoff * u) * window, 0.0)


def _half_length(factor: int) -> int:
    """Half the length d of the filter at ``factor * fs`` (Kaiser's estimate for the design)."""
    transition = (_AA_STOP - _AA_PASS) / factor
    return int(np.ceil((_AA_DB - 7.95) / (14.36 * transition) / 2))


_TAPS: dict[int, tuple[np.ndarray, float]] = {}


def _design(factor: int) -> tuple[np.ndarray, float]:
    """The normalised taps at ``factor * fs`` and the normalisation (the raw taps' sum)."""
    if factor not in _TAPS:
        d = _half_length(factor)
        raw = _kernel(np.arange(-d, d + 1), factor)
        norm = float(raw.sum())
        h = raw / norm
        h.setflags(write=False)
        _TAPS[factor] = (h, norm)
    return _TAPS[factor]


def anti_alias_taps(factor: int = ANTI_ALIAS_OVERSAMPLING) -> np.ndarray:
    """Taps of the DSA anti-alias filter at `factor` times the sample rate fs.

    A Kaiser-windowed sinc (linear phase, symmetric, odd length, DC gain 1): cut-off
    (-6 dB) at 0.5 fs, pass band to 0.45 fs with ripple below 1.2e-6 (1e-5 dB), stop band
    from 0.55 fs below -119.8 dB, like the digital filter of a delta-sigma DSA card (NI 446x /
    449x: flat to 0.45 fs, over 100 dB of alias rejection).

    Parameters
    ----------
    factor : int
        The oversampling factor, >= 2: the taps are for the rate ``factor * fs``.

    Returns
    -------
    numpy.ndarray, shape (2 d + 1,)
        The taps (read-only), symmetric about tap d (the group delay, d samples at
        ``factor * fs``; 315 taps at factor 4).
    """
    factor = int(factor)
    if factor < 2:
        raise ArgumentError(f"anti_alias_taps: factor must be at least 2, got {factor}")
    return _design(factor)[0]


def anti_alias(signal: np.ndarray, factor: int = ANTI_ALIAS_OVERSAMPLING, taps: np.ndarray | None = None) -> np.ndarray:
    """Filter a signal sampled at `factor` fs with the DSA filter and keep every `factor`-th sample.

    The group delay is compensated: output sample i is the filter centred on input sample
    ``factor * i + d`` (d = ``taps.size // 2``), so a signal in the pass band comes out at
    the same instants, with its amplitude within the ripple and no phase shift.

    Parameters
    ----------
    signal : numpy.ndarray, shape (factor * (n - 1) + 1 + 2 d,)
        The signal at ``factor * fs``, beginning d samples before the first output instant and
        ending d samples after the last.
    factor : int
        The oversampling factor (default `ANTI_ALIAS_OVERSAMPLING`).
    taps : numpy.ndarray, optional
        The filter (default ``anti_alias_taps(factor)``), symmetric, odd length.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The filtered signal at fs.
    """
    h = anti_alias_taps(factor) if taps is None else np.asarray(taps, dtype=float)
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1 or x.size < h.size or (x.size - h.size) % factor:
        raise ArgumentError(
            f"anti_alias: the signal must have factor * (n - 1) + {h.size} samples (n >= 1), got {x.shape}"
        )
    windows = np.lib.stride_tricks.sliding_window_view(x, h.size)[::factor]
    return windows @ h[::-1]


# Gauss-Legendre rule for the pulses' filtered output: panels of a quarter of the kernel's
# period (2 factor samples at factor fs), 8 nodes each (exact to rounding for these integrands).
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


def _filtered_pulses(pulses, t: np.ndarray, fs: float, factor: int) -> np.ndarray:
    """The DSA filter's output for the hammer's force at the instants `t`, by quadrature.

    ``y(t_i) = int h(u) F(t_i - u / (factor fs)) du`` over the kernel's support, with h the
    normalised `_kernel`: the continuous-time filter whose samples are the taps. The force's
    kinks (a half sine starts and ends with a corner) put content at every frequency, which
    a sampled sum would fold back; the integral does not.
    """
    from fullfield.sim.response import hammer_force

    _, norm = _design(factor)
    d = _half_length(factor)
    rate = factor * fs
    out = np.zeros(t.size)
    for p in pulses:
        near = np.flatnonzero((t >= p.start - d / rate) & (t <= p.start + p.width + d / rate))
        for i in near:
            lo = max(-d, (t[i] - p.start - p.width) * rate)
            hi = min(d, (t[i] - p.start) * rate)
            if hi <= lo:
                continue
            panels = max(1, int(np.ceil((hi - lo) / (factor / 2))))
            edges = np.linspace(lo, hi, panels + 1)
            half = 0.5 * np.diff(edges)
            u = (0.5 * (edges[:-1] + edges[1:]))[:, None] + half[:, None] * _GAUSS_X[None, :]
            f = hammer_force((p,), t[i] - u.ravel() / rate).reshape(u.shape)
            out[i] += np.sum(half[:, None] * _GAUSS_W[None, :] * _kernel(u, factor) * f) / norm
    return out


def _adc(volts: np.ndarray, full_range: float, bits: int) -> np.ndarray:
    """Quantize `volts` to `bits` over +-`full_range` V, clipping at the range."""
    step = 2.0 * full_range / 2**bits
    codes = np.clip(np.round(volts / step), -(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return codes * step
