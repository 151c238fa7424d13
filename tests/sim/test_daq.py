"""The simulated DAQ against the analytic response, its noise, its ADC and its checks."""
from __future__ import annotations

import numpy as np
import pytest

from drivers.config import from_mapping
from drivers.errors import ConfigError
from sim.daq import SimDaqSettings, check_against_lab, synthesize
from sim.lab import VirtualLab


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
