"""The simulated DAQ against the analytic response, its noise, its ADC and its checks."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError
from fullfield.sim.daq import SimDaqSettings, check_against_lab, synthesize
from fullfield.sim.lab import VirtualLab


@pytest.fixture(scope="module")
def lab() -> VirtualLab:
    lab = VirtualLab()
    lab.arm("daq")
    lab.fire(5.0)
    return lab


def _settings(noise: float, bits: int = 24, **kw) -> SimDaqSettings:
    channels = [
        {"name": "force", "kind": "force", "sensitivity": 2.25e-3, "noise": noise},
        {"name": "acc1", "kind": "acceleration", "position": 0.1, "sensitivity": 5.1e-4, "noise": noise},
        {"name": "tip", "kind": "acceleration", "position": 0.5, "sensitivity": 5.1e-4, "noise": noise},
    ]
    return from_mapping(SimDaqSettings, {"channels": channels, "adc_bits": bits, "duration": 0.1, **kw}, "daq")


def test_noise_free_signals_are_the_analytic_response_to_the_adc_step(lab):
    s = _settings(noise=0.0)
    rec = synthesize(lab, s, np.random.default_rng(0))
    t = rec.time
    assert rec.trigger_index == round(0.01 * 51200) and t[rec.trigger_index] == 0.0
    step = [2 * 5.0 / 2**24 / ch.sensitivity for ch in rec.channels]
    exact = [lab.force(t), *lab.displacement(np.array([0.1, 0.5]), t, 2)]
    for row, ref, q in zip(rec.data, exact, step):
        assert np.max(np.abs(row - ref)) <= q / 2 * (1 + 1e-9)
    assert rec.channels[0].position == lab.config.hammer.position
    assert [c.unit for c in rec.channels] == ["N", "m/s^2", "m/s^2"]
    # Before the hit the beam is at rest; the force peaks at the configured peak.
    assert np.all(rec.data[:, : rec.trigger_index - 10] == 0.0)
    # The sampled peak is within half a sample of the half sine's top.
    h = lab.config.hammer
    half_step = np.pi / (h.width * 51200) / 2
    assert h.peak * np.cos(half_step) - 1e-3 <= np.max(rec.data[0]) <= h.peak + 1e-3


def test_sensor_noise_has_the_configured_rms(lab):
    noisy = synthesize(lab, _settings(noise=0.5), np.random.default_rng(1))
    clean = synthesize(lab, _settings(noise=0.0), np.random.default_rng(1))
    rms = np.std(noisy.data - clean.data, axis=1)
    assert np.allclose(rms, 0.5, rtol=0.03)


def test_adc_quantizes_to_its_step_and_clips_at_its_range(lab):
    rec = synthesize(lab, _settings(noise=0.0, bits=12), np.random.default_rng(0))
    for ch, row in zip(rec.channels, rec.data):
        codes = row * ch.sensitivity / (2 * 5.0 / 2**12)
        assert np.allclose(codes, np.round(codes), atol=1e-6)
    tiny = from_mapping(SimDaqSettings, {"channels": [
        {"name": "force", "kind": "force", "sensitivity": 2.25e-3, "range": 0.1}]}, "daq")
    rec = synthesize(lab, tiny, np.random.default_rng(0))
    assert np.max(rec.data[0]) == pytest.approx(0.1 / 2.25e-3, rel=1e-3)  # clipped at the range


def test_same_rng_gives_the_same_record(lab):
    a = synthesize(lab, _settings(noise=0.1), np.random.default_rng(7))
    b = synthesize(lab, _settings(noise=0.1), np.random.default_rng(7))
    assert np.array_equal(a.data, b.data)


@pytest.mark.parametrize("channels, rate, match", [
    ([{"name": "a", "kind": "acceleration", "position": 0.7}], 51200.0, r"off the beam"),
    ([{"name": "a", "kind": "acceleration"}], 51200.0, "needs a position"),
    ([{"name": "f", "kind": "force", "position": 0.2}], 51200.0, "measures the hammer"),
    ([{"name": "f", "kind": "force"}], 8000.0, "Nyquist"),
])
def test_impossible_settings_are_config_errors(lab, channels, rate, match):
    s = from_mapping(SimDaqSettings, {"channels": channels, "sample_rate": rate}, "daq")
    with pytest.raises(ConfigError, match=match):
        check_against_lab(s, lab)


def test_schema_errors_name_the_key():
    with pytest.raises(ConfigError, match="unknown key 'rate'"):
        from_mapping(SimDaqSettings, {"rate": 1.0}, "daq")
    with pytest.raises(ConfigError, match="not unique"):
        from_mapping(SimDaqSettings, {"channels": [{"name": "f", "kind": "force"}] * 2}, "daq")
    with pytest.raises(ConfigError, match="pretrigger"):
        from_mapping(SimDaqSettings, {"pretrigger": 1.0, "duration": 0.5}, "daq")


# -- the DSA anti-alias filter --------------------------------------------------------------------
def _oversampled(n: int, factor: int = 4):
    """Sample times (in sample periods) of the signal the filter needs for n output samples."""
    from fullfield.sim.daq import anti_alias_taps

    d = anti_alias_taps(factor).size // 2
    return (np.arange(factor * (n - 1) + 1 + 2 * d) - d) / factor


def test_the_anti_alias_filter_keeps_the_pass_band_and_removes_the_stop_band():
    from fullfield.sim.daq import anti_alias, anti_alias_taps

    taps = anti_alias_taps()
    assert taps.size % 2 == 1 and np.array_equal(taps, taps[::-1]) and taps.sum() == pytest.approx(1.0, abs=1e-15)
    n = 512
    i = np.arange(n)
    u = _oversampled(n)                                     # in sample periods; output i at u = i
    rng = np.random.default_rng(3)
    for f in (0.0, 0.01, 0.1, 0.25, 0.4, 0.45):             # cycles per sample: fs units
        phase = rng.uniform(0, 2 * np.pi)
        out = anti_alias(np.cos(2 * np.pi * f * u + phase))
        # Amplitude within the ripple and no phase shift: the same samples as without the filter.
        assert np.max(np.abs(out - np.cos(2 * np.pi * f * i + phase))) < 1.5e-6
    for f in (0.55, 0.6, 0.75, 1.0, 1.45, 1.55, 1.9):       # would alias to 0.45 .. 0.1 fs
        phase = rng.uniform(0, 2 * np.pi)
        assert np.max(np.abs(anti_alias(np.cos(2 * np.pi * f * u + phase)))) < 1.1e-6     # -119 dB


def test_the_anti_alias_filter_removes_white_noise_above_half_the_rate():
    from fullfield.sim.daq import anti_alias, anti_alias_taps

    n = 1 << 16
    x = np.random.default_rng(4).standard_normal(_oversampled(n).size)
    y = anti_alias(x)
    # Plain decimation would keep all of the input's variance (1): the filter keeps the part
    # below fs / 2, a quarter of the band at 4 fs (sum(h^2) = 0.246).
    assert np.var(x[::4]) == pytest.approx(1.0, rel=0.02)
    assert np.var(y) == pytest.approx(np.sum(anti_alias_taps() ** 2), rel=0.02)
    assert np.var(y) == pytest.approx(0.25, rel=0.03)
    # White to 0.45 fs at the input's density (2 / 4 per unit of fs, one-sided), then a fall.
    seg = 512
    spectra = np.abs(np.fft.rfft(y[: n // seg * seg].reshape(-1, seg) * np.hanning(seg), axis=1)) ** 2
    psd = 2 * spectra.mean(axis=0) / np.sum(np.hanning(seg) ** 2)
    f = np.fft.rfftfreq(seg)
    band = (f > 0.01) & (f < 0.44)
    assert psd[band].mean() == pytest.approx(0.5, rel=0.03)
    groups = psd[band][: np.sum(band) // 16 * 16].reshape(-1, 16).mean(axis=1)   # 0.03 fs wide: 2 % scatter
    assert np.all(np.abs(groups / 0.5 - 1) < 0.1)
    assert psd[f > 0.49].mean() < 0.6 * 0.5                # the transition band, aliased back at fs / 2


def test_an_anti_aliased_record_keeps_the_response_and_its_timing(lab):
    from fullfield.sim.daq import anti_alias, anti_alias_taps

    s = _settings(noise=0.0, bits=32, anti_alias=True)
    rec = synthesize(lab, s, np.random.default_rng(0))
    plain = synthesize(lab, _settings(noise=0.0, bits=32), np.random.default_rng(0))
    t = rec.time
    assert rec.trigger_index == plain.trigger_index and np.array_equal(t, plain.time)
    # After the hit (and the filter's 0.8 ms half-length) the band-limited response comes out
    # as it went in: within the ripple, with no delay.
    after = t > 0.002
    exact = lab.displacement(np.array([0.1, 0.5]), t, 2)
    for row, ref in zip(rec.data[1:], exact):
        assert np.max(np.abs(row - ref)[after]) < 2e-6 * np.max(np.abs(ref))
    # The force pulse is rounded off (its corners carry content above 0.5 fs) but keeps its
    # impulse and its centroid: a linear-phase filter with its delay compensated shifts nothing.
    force = rec.data[0]
    h = lab.config.hammer
    p = lab.pulses[0]
    assert np.max(force) < np.max(plain.data[0]) and np.min(force) < -0.5      # rounded, with ripples
    near = np.abs(t - p.start) < 0.004
    assert np.sum(force[near]) / s.sample_rate == pytest.approx(2 * h.peak * h.width / np.pi, rel=1e-6)
    centroid = np.sum(t[near] * force[near]) / np.sum(force[near])
    assert centroid == pytest.approx(p.start + h.width / 2, abs=1e-9)
    # It is the filter applied to the continuous force: a brute-force sampled sum at 32 fs
    # tends to it (its folding error falls as 1 / rate^2; at 4 fs it is 0.2 N).
    taps = anti_alias_taps(32)
    d = taps.size // 2
    u = (np.arange(32 * (t.size - 1) + 1 + 2 * d) - d - 32 * rec.trigger_index) / (32 * s.sample_rate)
    brute = anti_alias(lab.force(u), 32, taps)
    assert np.max(np.abs(brute - force)) < 0.005 * h.peak / 300


def test_anti_aliased_noise_keeps_its_density_in_the_band(lab):
    from fullfield.sim.daq import anti_alias_taps

    s = _settings(noise=0.5, anti_alias=True, duration=0.4)
    noise = synthesize(lab, s, np.random.default_rng(5)).data - synthesize(
        lab, _settings(noise=0.0, anti_alias=True, duration=0.4), np.random.default_rng(5)).data
    # The rms: 0.5 * sqrt(4 sum(h^2)) = 0.992 * 0.5 (the density kept to 0.45 fs, nothing above).
    expected = 0.5 * np.sqrt(4 * np.sum(anti_alias_taps() ** 2))
    assert np.allclose(np.std(noise, axis=1), expected, rtol=0.02)
    seg = 512
    x = noise[:, : noise.shape[1] // seg * seg].reshape(3, -1, seg) * np.hanning(seg)
    psd = 2 * np.mean(np.abs(np.fft.rfft(x, axis=2)) ** 2, axis=1) / np.sum(np.hanning(seg) ** 2)
    f = np.fft.rfftfreq(seg)
    band = (f > 0.01) & (f < 0.44)
    assert np.allclose(psd[:, band].mean(axis=1), 2 * 0.5**2, rtol=0.03)     # white: 2 sigma^2 per fs


def test_without_the_filter_the_samples_are_the_exact_signal_as_before(lab):
    s = _settings(noise=0.3, bits=16)
    rec = synthesize(lab, s, np.random.default_rng(9))
    off = synthesize(lab, _settings(noise=0.3, bits=16, anti_alias=False), np.random.default_rng(9))
    assert not s.anti_alias and np.array_equal(rec.data, off.data)
    # Sample by sample: the exact signal at the instant plus the noise, through the ADC.
    rng = np.random.default_rng(9)
    t = rec.time
    exact = [lab.force(t), *lab.displacement(np.array([0.1, 0.5]), t, 2)]
    for row, clean, ch in zip(rec.data, exact, s.channels):
        step = 2 * ch.range / 2**16
        volts = (clean + ch.noise * rng.standard_normal(t.size)) * ch.sensitivity
        codes = np.clip(np.round(volts / step), -(2**15), 2**15 - 1)
        assert np.array_equal(row, codes * step / ch.sensitivity)


def test_anti_alias_must_be_true_or_false():
    with pytest.raises(ConfigError, match="daq.anti_alias: expected true or false"):
        from_mapping(SimDaqSettings, {"anti_alias": "yes"}, "daq")
