"""The software level trigger: crossing detection, ring buffer, double hits, and its backend."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fullfield.drivers.devices import backends, registry  # noqa: F401  (backends registers software)
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.level_detect import LevelDetector, find_hits, schmitt_crossings
from fullfield.drivers.records import ChannelInfo
from fullfield.drivers.devices.software_trigger import SoftwareTrigger

FS = 51200.0
PULSE_S = 5e-4  # half-sine hammer pulse length
AMPLITUDE = 200.0  # N
LEVEL = 20.0


def pulse_signal(n: int, starts_s: list[float], amplitudes: list[float] | None = None) -> np.ndarray:
    """Noise-free half-sine force pulses starting at `starts_s`, N."""
    t = np.arange(n) / FS
    x = np.zeros(n)
    for t0, a in zip(starts_s, amplitudes or [AMPLITUDE] * len(starts_s)):
        on = (t >= t0) & (t < t0 + PULSE_S)
        x[on] += a * np.sin(np.pi * (t[on] - t0) / PULSE_S)
    return x


def crossing_time(t0: float, amplitude: float = AMPLITUDE, level: float = LEVEL) -> float:
    """When a half-sine pulse starting at t0 reaches `level`, s (analytic)."""
    return t0 + PULSE_S / np.pi * math.asin(level / amplitude)


def stream(data: np.ndarray, block: int):
    for i in range(0, data.shape[1], block):
        yield data[:, i:i + block]


def run(detector: LevelDetector, data: np.ndarray, block: int):
    for b in stream(data, block):
        if detector.feed(b):
            return detector.capture()
    return None


def two_channels(force: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return np.vstack([force, rng.standard_normal(force.size)])


def detector(**kw) -> LevelDetector:
    args = dict(n_channels=2, channel=0, level=LEVEL, hysteresis=5.0, sample_rate=FS, pretrigger=500,
                posttrigger=2000)
    args.update(kw)
    return LevelDetector(**args)


@pytest.mark.parametrize("block", [1, 7, 333, 512, 4000, 10000])
def test_capture_is_the_stream_around_the_crossing_for_any_block_size(block, rng):
    t0 = 0.05
    data = two_channels(pulse_signal(10000, [t0]), rng)
    capture = run(detector(), data, block)
    k = int(np.ceil(crossing_time(t0) * FS))  # first sample at or above the level
    assert capture.trigger_index == 500 and capture.data.shape == (2, 2500)
    np.testing.assert_array_equal(capture.data, data[:, k - 500:k + 2000])
    # linear interpolation between samples of a sine, well under a sample period
    assert capture.trigger_time == pytest.approx(crossing_time(t0), abs=0.02 / FS)
    assert capture.hit_times == (0.0,) and not capture.double_hit


def test_signal_already_above_the_level_does_not_fire_until_it_crosses():
    # Starts at 50 N (above the level), falls to 0, then a real hit comes.
    x = pulse_signal(8000, [0.1])
    x[:1000] = 50.0
    capture = run(detector(n_channels=1, pretrigger=10, posttrigger=100), x[None, :], 256)
    assert capture.trigger_time == pytest.approx(crossing_time(0.1), abs=0.02 / FS)


def test_a_level_test_would_fire_at_the_first_sample_a_crossing_test_does_not():
    x = np.full(100, 30.0)
    crossings, state = schmitt_crossings(x, LEVEL, LEVEL - 5.0, state=1)
    assert crossings.size == 0 and state == 1


def test_hysteresis_fires_once_on_noise_around_the_level(rng):
    # A slow ramp through the level with noise of +-1.5 N: without hysteresis
    # the noise crosses the level many times; with 5 N it is one hit.
    n = 20000
    ramp = np.linspace(0.0, 40.0, n) + rng.uniform(-1.5, 1.5, n)
    chattering, _ = schmitt_crossings(ramp, LEVEL, LEVEL - 1e-9, state=0)
    assert chattering.size > 10
    clean, _ = schmitt_crossings(ramp, LEVEL, LEVEL - 5.0, state=0)
    assert clean.size == 1 and abs(ramp[clean[0]] - LEVEL) < 1.5 + 40.0 / n
    capture = run(detector(n_channels=1, pretrigger=100, posttrigger=n - 12000), ramp[None, :], 1024)
    assert not capture.double_hit


def test_double_hit_is_found_with_its_time(rng):
    first, second = 0.02, 0.031
    data = two_channels(pulse_signal(8000, [first, second], [AMPLITUDE, 80.0]), rng)
    capture = run(detector(), data, 1000)
    assert capture.double_hit and len(capture.hit_times) == 2
    expected = crossing_time(second, 80.0) - crossing_time(first)
    assert capture.hit_times[1] == pytest.approx(expected, abs=0.05 / FS)
    # a window that ends before the second hit, or a higher level, does not see it
    assert not run(detector(double_hit_window=0.005), data, 1000).double_hit
    assert not run(detector(double_hit_level=100.0), data, 1000).double_hit


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=3000), min_size=1, max_size=30))
def test_any_split_of_the_stream_gives_the_same_capture(sizes):
    data = np.vstack([pulse_signal(12000, [0.05, 0.062, 0.15]), np.arange(12000.0)])
    edges = np.cumsum(sizes)
    blocks = np.split(data, edges[edges < data.shape[1]], axis=1)
    det = detector(pretrigger=700, posttrigger=1500)
    for b in blocks:
        if det.feed(b):
            break
    whole = detector(pretrigger=700, posttrigger=1500)
    assert whole.feed(data)
    got, expected = det.capture(), whole.capture()
    np.testing.assert_array_equal(got.data, expected.data)
    assert got.trigger_time == expected.trigger_time and got.hit_times == expected.hit_times
    k = int(np.ceil(crossing_time(0.05) * FS))
    np.testing.assert_array_equal(got.data[1], np.arange(k - 700.0, k + 1500.0))  # no sample lost or repeated


def test_find_hits_checks_a_hardware_triggered_record(rng):
    first, second = 0.02, 0.031
    x = pulse_signal(8000, [first, second], [AMPLITUDE, 80.0])
    k = int(np.ceil(crossing_time(first) * FS))
    hits = find_hits(x, FS, trigger_index=k, level=LEVEL, hysteresis=5.0)
    assert hits[0] == 0.0
    assert hits[1] == pytest.approx(crossing_time(second, 80.0) - crossing_time(first), abs=0.05 / FS)
    # the same answer as the stream detector on the same samples
    streamed = run(detector(pretrigger=k, posttrigger=8000 - k), two_channels(x, rng), 1000)
    assert streamed.hit_times == pytest.approx(hits, abs=1e-12)
    assert find_hits(x, FS, k, LEVEL, 5.0, window=0.005) == (0.0,)
    assert find_hits(-x, FS, k, -LEVEL, 5.0, slope="falling") == pytest.approx(hits)
    with pytest.raises(DriverError, match="trigger index 8000 outside"):
        find_hits(x, FS, 8000, LEVEL, 5.0)


def test_falling_slope(rng):
    data = two_channels(-pulse_signal(8000, [0.03]), rng)
    capture = run(detector(level=-LEVEL, slope="falling"), data, 700)
    assert capture.trigger_time == pytest.approx(crossing_time(0.03), abs=0.02 / FS)
    assert capture.data[0, 500] <= -LEVEL < capture.data[0, 499]


def test_no_trigger_before_the_pretrigger_buffer_is_full(rng):
    # A hit in the first 200 samples cannot have 500 pretrigger samples: it is skipped.
    data = two_channels(pulse_signal(8000, [100 / FS, 0.1]), rng)
    capture = run(detector(), data, 64)
    assert capture.trigger_time == pytest.approx(crossing_time(0.1), abs=0.02 / FS)


def test_wrong_channel_count_or_nan_is_an_error_not_zeros(rng):
    det = detector()
    with pytest.raises(DriverError, match=r"shape \(3, 100\), expected \(2, n_samples\)"):
        det.feed(np.zeros((3, 100)))
    with pytest.raises(DriverError, match=r"shape \(100,\)"):
        det.feed(np.zeros(100))
    bad = np.zeros((2, 100))
    bad[1, 5] = np.nan
    with pytest.raises(DriverError, match="NaN"):
        det.feed(bad)
    with pytest.raises(DriverError, match="channel 2 is not one of the 2"):
        detector(channel=2)
    with pytest.raises(DriverError, match="no complete capture"):
        det.capture()


# -- the backend -------------------------------------------------------------------
NAMES = ("force", "acc1")


def section(**kw) -> dict:
    base = {"channel": "force", "level": LEVEL, "hysteresis": 5.0,
            "pretrigger_samples": 500, "n_samples": 2500}
    base.update(kw)
    return base


def test_backend_reports_the_hit_and_keeps_the_record(rng):
    data = two_channels(pulse_signal(20000, [0.2]), rng)
    shared = {"stream_sample_rate": FS, "stream_channels": NAMES}
    trigger = registry.create("trigger", {"backend": "software", **section()}, shared)
    assert isinstance(trigger, SoftwareTrigger)
    shared["stream"] = lambda: stream(data, 512)  # given after the trigger was made
    with trigger:
        trigger.configure()
        trigger.arm()
        trigger.wait(1.0)
        event = trigger.read()
        record = trigger.daq_record((ChannelInfo("force", "force", "N"), ChannelInfo("acc1", "acceleration", "m/s^2")))
    assert event.source == "software:force" and event.level == LEVEL
    assert event.time == pytest.approx(crossing_time(0.2), abs=0.02 / FS)
    assert not event.double_hit and event.hit_times == (0.0,)
    k = int(np.ceil(crossing_time(0.2) * FS))
    np.testing.assert_array_equal(record.data, data[:, k - 500:k + 2000])
    assert record.trigger_index == 500 and record.sample_rate == FS


def test_double_hit_flag_and_reject(rng):
    data = two_channels(pulse_signal(20000, [0.05, 0.06, 0.2]), rng)
    shared = {"stream_sample_rate": FS, "stream_channels": NAMES, "stream": lambda: stream(data, 1000)}
    with SoftwareTrigger(section(), shared) as flagging:
        flagging.configure()
        flagging.arm()
        flagging.wait(1.0)
        event = flagging.read()
    assert event.double_hit and event.hit_times[1] == pytest.approx(0.01, abs=1.0 / FS)
    with SoftwareTrigger(section(double_hit="reject"), shared) as rejecting:
        rejecting.configure()
        rejecting.arm()
        with pytest.raises(DriverError, match=r"double hit, a second hit 10\.0 ms after the first.*rejected"):
            rejecting.wait(1.0)
        rejecting.wait(1.0)  # re-armed: the next hit on the stream is clean
        event = rejecting.read()
    assert not event.double_hit and event.time == pytest.approx(crossing_time(0.2), abs=0.02 / FS)
    with SoftwareTrigger(section(double_hit="off"), shared) as ignoring:
        ignoring.configure()
        ignoring.arm()
        ignoring.wait(1.0)
        assert not ignoring.read().double_hit


def test_backend_errors_say_what_is_wrong(rng):
    quiet = two_channels(np.zeros(20000), rng)
    shared = {"stream_sample_rate": FS, "stream_channels": NAMES, "stream": lambda: stream(quiet, 1000)}
    with SoftwareTrigger(section(), shared) as trig:
        trig.configure()
        trig.arm()
        with pytest.raises(DriverError, match=r"no crossing of 20 on channel 'force' within 0.1 s of stream"):
            trig.wait(0.1)
        with pytest.raises(DriverError, match="stream ended before a trigger"):
            trig.wait(10.0)
    wide = {**shared, "stream": lambda: stream(np.zeros((3, 100)), 50)}
    with SoftwareTrigger(section(), wide) as trig:
        trig.configure()
        trig.arm()
        with pytest.raises(DriverError, match=r"shape \(3, 50\), expected \(2, n_samples\)"):
            trig.wait(1.0)
    with SoftwareTrigger(section(channel="hammer"), shared) as trig:
        trig.configure()
        with pytest.raises(DriverError, match="channel 'hammer' is not in the stream; stream channels: force, acc1"):
            trig.arm()
    with SoftwareTrigger(section(), {"stream_sample_rate": FS}) as trig:
        trig.configure()
        with pytest.raises(DriverError, match="no stream to watch"):
            trig.arm()


def test_unnamed_stream_takes_the_channel_count_from_the_first_block(rng):
    data = two_channels(pulse_signal(10000, [0.1]), rng)
    chunks = list(stream(data, 256))
    chunks[3] = chunks[3][:1]  # one block loses a channel
    with SoftwareTrigger(section(channel=0, sample_rate=FS), {"stream": chunks}) as trig:
        trig.configure()
        trig.arm()
        with pytest.raises(DriverError, match=r"shape \(1, 256\), expected \(2, n_samples\)"):
            trig.wait(1.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"level": 0.0, "hysteresis": None}, "give a positive 'hysteresis'"),
        ({"hysteresis": -1.0}, "hysteresis must be positive"),
        ({"n_samples": 100}, "must exceed pretrigger_samples"),
        ({"double_hit": "maybe"}, "is not one of 'flag', 'reject', 'off'"),
        ({"channel": -1}, "channel index must be >= 0"),
        ({"levle": 3.0}, "did you mean 'level'"),
    ],
)
def test_bad_settings_are_config_errors(change, message):
    with pytest.raises(ConfigError, match=message):
        registry.create("trigger", {"backend": "software", **section(**change)}, {})
