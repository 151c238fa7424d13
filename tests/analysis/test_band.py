"""The band an impact test resolves (`analysis.modal.usable_band`) and the modes the update uses.

A half-sine pulse of width T has the spectrum ``(2 T / pi) |cos(pi f T)| / |1 - (2 f T)^2|``
(first zero at 1.5 / T): the -20 dB point of its autospectrum is computable, and the band must
end there, or at 0.8 x the slowest channel's Nyquist frequency when that comes first.
"""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import Beam
from fullfield.analysis.modal import force_autospectrum, usable_band
from fullfield.analysis.pipeline.stages import paired_modes
from fullfield.analysis.updating import MeasuredModes

RATE = 204800.0   # Hz: fine enough that the sampled pulse's spectrum is the continuous one's


def half_sine(width: float, rate: float = RATE, duration: float = 0.25, t0: float = 0.01,
              peak: float = 300.0) -> np.ndarray:
    """A half-sine force pulse of `width` s starting `t0` s into a record of `duration` s, N."""
    t = np.arange(int(round(duration * rate))) / rate
    return np.where((t >= t0) & (t <= t0 + width), peak * np.sin(np.pi * (t - t0) / width), 0.0)


def half_sine_autospectrum(f: np.ndarray, width: float, peak: float = 300.0) -> np.ndarray:
    """The exact ``|F(f)|^2`` of a half-sine pulse, N^2 s^2."""
    x = np.asarray(f) * width
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(np.isclose(np.abs(x), 0.5), np.pi / 4, np.cos(np.pi * x) / (1 - 4 * x ** 2))
    return (2 * peak * width / np.pi * ratio) ** 2


def expected_drop(width: float, df: float, drop_db: float = 20.0) -> float:
    """Where the exact autospectrum falls `drop_db` below the rule's reference level.

    The level: the median over the lines of the lowest 10 % of the band found (a fixed point).
    """
    fine = np.linspace(df, 1.5 / width, 200001)
    exact = half_sine_autospectrum(fine, width)
    high = 1.5 / width
    for _ in range(50):
        level = np.median(half_sine_autospectrum(np.arange(1, max(int(0.1 * high / df), 3) + 1) * df, width))
        found = float(fine[np.argmax(exact < level * 10 ** (-drop_db / 10))])
        if abs(found - high) < 0.1 * df:
            break
        high = found
    return found


def test_the_autospectrum_is_the_pulse_s():
    width = 1e-3
    freq, gff = force_autospectrum(half_sine(width), RATE, force_window=None)
    assert freq[1] == pytest.approx(4.0)          # 1 / 0.25 s
    keep = freq < 1.2 / width
    np.testing.assert_allclose(gff[keep], half_sine_autospectrum(freq[keep], width), rtol=1e-3)


@pytest.mark.parametrize("width", [1e-3, 0.5e-3, 0.25e-3])
def test_the_band_ends_where_the_force_is_20_db_down(width):
    band = usable_band(half_sine(width), RATE, force_window=None)
    limit = 0.8 * RATE / 2
    expected = expected_drop(width, 4.0)
    assert band.limited_by == "force" and band.low_hz == 0.0
    assert band.high_hz == pytest.approx(expected, abs=4.0)   # within a line
    assert 1.25 / width < band.high_hz < 1.5 / width           # before the first zero at 1.5 / T
    assert band.drop_at_high_db == pytest.approx(20.0, abs=0.5)
    assert band.reason == f"force 20 dB down at {band.high_hz:.0f} Hz"
    assert band.nyquist_limit_hz == limit and band.force_drop_hz == band.high_hz


def test_another_drop_moves_the_band():
    width = 1e-3
    ten = usable_band(half_sine(width), RATE, force_window=None, drop_db=10.0)
    twenty = usable_band(half_sine(width), RATE, force_window=None)
    assert ten.high_hz == pytest.approx(expected_drop(width, 4.0, 10.0), abs=4.0)
    assert ten.high_hz < twenty.high_hz


def test_the_camera_s_nyquist_frequency_ends_a_band_the_hammer_excites_beyond():
    # The default virtual lab: a 0.25 ms pulse (20 dB down near 5.2 kHz) and a camera at 8000 fps.
    force = half_sine(0.25e-3, rate=51200.0, duration=0.4)
    band = usable_band(force, 51200.0, response_rate=8000.0)
    assert band.high_hz == pytest.approx(3200.0) and band.limited_by == "nyquist"
    assert np.isnan(band.force_drop_hz)
    assert band.reason.startswith("0.8 x camera Nyquist (3200 Hz); the force is ")
    assert 3.0 < band.drop_at_high_db < 10.0
    # Without the camera the force ends it (0.8 x 25.6 kHz is far above).
    alone = usable_band(force, 51200.0)
    assert alone.limited_by == "force" and 5000.0 < alone.high_hz < 5400.0
    # Another margin.
    assert usable_band(force, 51200.0, response_rate=8000.0, nyquist_margin=0.5).high_hz == pytest.approx(2000.0)


def test_the_daq_s_nyquist_frequency_bounds_it_too():
    force = half_sine(0.05e-3, rate=20000.0, duration=0.2)       # a very hard tip: 26 kHz to -20 dB
    band = usable_band(force, 20000.0, response_rate=100000.0)
    assert band.high_hz == pytest.approx(8000.0) and band.reason.startswith("0.8 x DAQ Nyquist (8000 Hz)")


def test_the_narrow_notches_of_a_double_hit_do_not_end_the_band():
    width, delay, ratio = 1e-3, 5e-3, 0.95
    force = half_sine(width) + ratio * half_sine(width, t0=0.01 + delay)
    band = usable_band(force, RATE, force_window=None)
    # The comb |1 + r exp(-i w d)|^2 dips 26 dB every 200 Hz, a few Hz wide; the pulse's fall ends it.
    assert band.limited_by == "force" and 1.2 / width < band.high_hz < 1.5 / width
    # Taken at its first crossing, the band would end in the first notch (at 100 Hz).
    assert usable_band(force, RATE, force_window=None, hold_fraction=0.0).high_hz < 110.0


def test_the_force_window_removes_the_channel_s_noise():
    width = 0.5e-3
    force = half_sine(width) + np.random.default_rng(1).normal(0.0, 0.5, int(0.25 * RATE))
    clean = usable_band(half_sine(width), RATE, force_window=None)
    windowed = usable_band(force, RATE, force_window="auto")
    assert windowed.high_hz == pytest.approx(clean.high_hz, rel=0.01)


def test_the_analysed_window_and_the_exponential_window_are_taken_as_the_frfs_take_them():
    width = 1e-3
    force = half_sine(width, t0=0.05)                   # trigger at 0.05 s: 0.01 s of pretrigger kept
    band = usable_band(force, RATE, trigger_index=int(0.04 * RATE), start=-0.01, duration=0.2, force_window=None,
                       exp_decay=5.0)
    whole = usable_band(force, RATE, force_window=None)
    assert band.high_hz == pytest.approx(whole.high_hz, rel=0.01)
    freq, _ = force_autospectrum(force, RATE, trigger_index=int(0.04 * RATE), start=-0.01, duration=0.2)
    assert freq[1] == pytest.approx(5.0)


def test_refused_inputs():
    force = half_sine(1e-3)
    with pytest.raises(AnalysisError, match="no hammer pulse"):
        usable_band(np.zeros(1000), RATE, force_window=None)
    with pytest.raises(ArgumentError, match="nyquist_margin"):
        usable_band(force, RATE, nyquist_margin=1.5)
    with pytest.raises(ArgumentError, match="drop_db"):
        usable_band(force, RATE, drop_db=0.0)
    with pytest.raises(ArgumentError, match="response_rate"):
        usable_band(force, RATE, response_rate=-1.0)
    with pytest.raises(ArgumentError, match="inside the force record"):
        usable_band(force, RATE, start=0.0, duration=1.0)
    with pytest.raises(AnalysisError, match="too short"):
        usable_band(force[:40], RATE, response_rate=100.0, force_window=None)


def _beam() -> Beam:
    return Beam(length=0.5, n_elements=60, E=190e9, height=0.01, width=0.015, density=7850.0,
                supports="free-free")


def test_every_elastic_mode_that_pairs_is_used_and_one_that_does_not_is_left_out():
    beam = _beam()
    x = np.linspace(0.02, 0.48, 60)
    modes = beam.modes(4)
    shapes = beam.deflection_at(modes, x)
    shapes = shapes / np.abs(shapes).max(axis=1, keepdims=True)
    noise = np.random.default_rng(3).normal(size=x.size)       # a "mode" that is noise: pairs with none
    measured = MeasuredModes(np.r_[modes.frequencies[:3], 2500.0, modes.frequencies[3]],
                             np.vstack([shapes[:3], noise, shapes[3]]), x, rigid_free=True)
    kept, left = paired_modes(beam, measured, 0.8)
    assert kept.tolist() == [0, 1, 2, 4]
    assert len(left) == 1 and left[0].startswith("2500 Hz (best MAC 0.")
    # Two poles on one model mode: the assignment is one to one, the second is left out.
    twice = MeasuredModes(np.r_[modes.frequencies[:2], modes.frequencies[1] * 1.01],
                          np.vstack([shapes[:2], shapes[1] + 0.01 * noise]), x)
    kept, left = paired_modes(beam, twice, 0.8)
    assert kept.size == 2 and len(left) == 1


def test_a_model_with_the_wrong_supports_leaves_out_the_lowest_mode():
    # What `updating.n_modes: auto` refuses: the free beam's modes against a clamped model pair only
    # where the shapes happen to look alike, not from the lowest mode on.
    free = _beam()
    x = np.linspace(0.02, 0.48, 60)
    modes = free.modes(4)
    measured = MeasuredModes(modes.frequencies, free.deflection_at(modes, x), x)
    clamped = Beam(length=0.5, n_elements=60, E=190e9, height=0.01, width=0.015, density=7850.0, supports="clamped")
    kept, left = paired_modes(clamped, measured, 0.8)
    assert 0 not in kept.tolist() and len(left) >= 1
    assert paired_modes(free, measured, 0.8)[0].tolist() == [0, 1, 2, 3]
