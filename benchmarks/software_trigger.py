"""Throughput and accuracy of the software level trigger (`drivers.devices.level_detect`).

Prints one JSON line:

- ``msamples_s``: samples per channel per second that `LevelDetector.feed`
  processes on a quiet 8-channel stream in 2048-sample blocks (no hit: the
  detection runs on every block, the steady state of a waiting trigger),
  best of three passes over 60 s of stream; ``realtime_factor`` is that
  over the 51.2 kHz sample rate.
- ``block_us_mean`` / ``block_us_max``: time to process one block.
- ``trigger_time_err_us_max``: largest error of the interpolated trigger
  time over 200 noisy half-sine hits at random sub-sample offsets, against
  the analytic crossing of the noise-free pulse.
- ``double_hit_found`` / ``double_hit_false``: share of 100 double hits
  (second hit 2 to 20 ms later, 20 to 60 % of the first) flagged, and of
  100 single hits with 0.2 N noise and 8 N (below-level) ringing wrongly
  flagged.

Usage: ``python benchmarks/software_trigger.py`` (a few seconds). Seeded;
other jobs share the CPUs, so the timings are noisy.
"""
from __future__ import annotations

import json
import math
import time

import numpy as np

from fullfield.drivers.devices.level_detect import LevelDetector

FS = 51200.0
N_CHANNELS = 8
BLOCK = 2048
PULSE_S = 5e-4
LEVEL, HYSTERESIS = 20.0, 5.0


def throughput(rng: np.random.Generator) -> dict:
    stream = rng.standard_normal((N_CHANNELS, int(60 * FS)))
    blocks = [stream[:, i:i + BLOCK] for i in range(0, stream.shape[1] - BLOCK + 1, BLOCK)]
    best, per_block = math.inf, []
    for _ in range(3):
        det = LevelDetector(N_CHANNELS, 0, LEVEL, HYSTERESIS, FS, pretrigger=4096, posttrigger=100000)
        times = []
        start = time.perf_counter()
        for b in blocks:
            t0 = time.perf_counter()
            det.feed(b)
            times.append(time.perf_counter() - t0)
        elapsed = time.perf_counter() - start
        if elapsed < best:
            best, per_block = elapsed, times
    rate = len(blocks) * BLOCK / best
    return {
        "msamples_s": round(rate / 1e6, 2),
        "realtime_factor": round(rate / FS, 1),
        "block_us_mean": round(1e6 * float(np.mean(per_block)), 1),
        "block_us_max": round(1e6 * float(np.max(per_block)), 1),
    }


def pulse(n: int, t0: float, amplitude: float) -> np.ndarray:
    t = np.arange(n) / FS
    on = (t >= t0) & (t < t0 + PULSE_S)
    x = np.zeros(n)
    x[on] = amplitude * np.sin(np.pi * (t[on] - t0) / PULSE_S)
    return x


def capture(x: np.ndarray) -> object:
    det = LevelDetector(1, 0, LEVEL, HYSTERESIS, FS, pretrigger=1024, posttrigger=2048)
    for i in range(0, x.size, BLOCK):
        if det.feed(x[None, i:i + BLOCK]):
            return det.capture()
    raise RuntimeError("no trigger")


def accuracy(rng: np.random.Generator) -> dict:
    n = 8192
    errors = []
    for _ in range(200):
        t0 = (2000 + rng.uniform(0, 1)) / FS
        amplitude = rng.uniform(80, 400)
        x = pulse(n, t0, amplitude) + 0.2 * rng.standard_normal(n)
        truth = t0 + PULSE_S / math.pi * math.asin(LEVEL / amplitude)
        errors.append(abs(capture(x).trigger_time - truth))
    found = false = 0
    for _ in range(100):
        t0, a = 2000 / FS, rng.uniform(100, 400)
        second = pulse(n, t0 + rng.uniform(0.002, 0.02), a * rng.uniform(0.2, 0.6))
        x = pulse(n, t0, a) + second + 0.2 * rng.standard_normal(n)
        found += capture(x).double_hit
        t = np.arange(n) / FS
        ringing = np.where(t > t0, 8.0 * np.exp(-(t - t0) * 200) * np.sin(2 * np.pi * 900 * t), 0.0)
        false += capture(pulse(n, t0, a) + ringing + 0.2 * rng.standard_normal(n)).double_hit
    return {
        "trigger_time_err_us_max": round(1e6 * max(errors), 3),
        "double_hit_found": found / 100,
        "double_hit_false": false / 100,
    }


def main() -> None:
    rng = np.random.default_rng(8)
    figures = {"channels": N_CHANNELS, "block": BLOCK, "sample_rate_hz": FS}
    figures.update(throughput(rng))
    figures.update(accuracy(rng))
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
