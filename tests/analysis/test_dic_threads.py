"""Small DIC work runs on one thread, large work on numba's threads, with the same result to the bit."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from fullfield.analysis.dic import axis_kernel, interpolation, kernel, threads, track
from fullfield.sim.speckle import make_pattern, render

MODULES = (axis_kernel, interpolation, kernel)


def test_work_shorter_than_a_launch_stays_on_one_thread():
    launch = threads.launch_cost()
    assert launch in threads.LAUNCH_S.values()
    assert not threads.worth_threads(0.5 * launch)
    assert not threads.worth_threads(1.0, tasks=1)       # one frame: nothing to share
    assert threads.worth_threads(1.0) == (numba.get_num_threads() > 1)


@pytest.fixture
def video_and_points():
    rng = np.random.default_rng(11)
    pattern = make_pattern(72, 240, rng=rng)
    shifts = [(0.0, 0.0), (0.31, -0.12), (0.62, 0.05), (0.2, 0.4)]
    frames = np.stack([render(pattern, (72, 240), shift=s) for s in shifts]).astype(np.float32)
    # a row of 2-D points on the speckle, and two rows tracked along y and x
    pts = np.array([[r, c] for r in (20, 36, 52) for c in range(30, 211, 12)])
    return frames, pts


@pytest.mark.parametrize("direction", [None, "y", "x", "auto"])
def test_the_result_is_the_same_serial_or_threaded(monkeypatch, video_and_points, direction):
    frames, pts = video_and_points
    runs = []
    for threaded in (False, True):
        for module in MODULES:
            monkeypatch.setattr(module, "worth_threads", lambda *_, __t=threaded, **__: __t)
        runs.append(track(frames, pts, 17, direction=direction))
    serial, threaded = runs
    assert np.array_equal(serial.displacement, threaded.displacement, equal_nan=True)
    assert np.array_equal(serial.quality.zncc, threaded.quality.zncc, equal_nan=True)
    assert np.array_equal(serial.quality.iterations, threaded.quality.iterations)
    assert np.array_equal(serial.quality.hessian_cond, threaded.quality.hessian_cond)
    assert np.isfinite(serial.displacement).any()
