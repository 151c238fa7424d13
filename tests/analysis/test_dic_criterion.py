"""`track`'s criterion: the zero-normalised SSD (default) against the plain SSD, on known motions."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import erf

from fullfield.analysis.dic import grid_points, track
from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.pipeline.settings import parse_settings
from fullfield.drivers.errors import ConfigError
from fullfield.sim.speckle import make_pattern, render

SHIFTS = np.array([[0, 0], [0.01, -0.02], [0.137, 0.29], [0.31, -0.45], [0.52, 0.77], [1.26, -1.41]])


def _ramp(u, sigma):
    """The integral of a step blurred by a Gaussian of `sigma` px."""
    z = u / sigma
    return u * 0.5 * (1 + erf(z / np.sqrt(2))) + sigma * np.exp(-z * z / 2) / np.sqrt(2 * np.pi)


def _bands(motion, gain=None, width=200, edges=None, levels=None, height=40):
    """Blurred horizontal edges between grey levels, moved down by `motion` px; frames (n, height, width).

    Pixel-integrated, so exact; `gain` (per frame) scales each frame's light. Float, no noise.
    By default 12 edges at random rows between random grey levels (seed 5).
    """
    if edges is None:
        rng = np.random.default_rng(5)
        edges, levels = np.sort(rng.uniform(-5, 45, 12)), rng.uniform(40, 220, 13)
    y = np.arange(height, dtype=float)[:, None] + np.zeros((1, width))
    gain = np.ones(len(motion)) if gain is None else gain
    return np.stack([g * (levels[0] + sum((b - a) * (_ramp(y + 0.5 - e - m, 1.0) - _ramp(y - 0.5 - e - m, 1.0))
                                          for e, a, b in zip(edges, levels[:-1], levels[1:])))
                     for m, g in zip(motion, gain)])


def test_the_ssd_recovers_exact_shifts_of_speckle_in_2d_as_the_znssd_does():
    pattern = make_pattern(66, 120, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(11))
    video = np.stack([render(pattern, (66, 120), shift=s) for s in SHIFTS])
    points = grid_points((20, 20, 25, 80), (8, 8), 31, (66, 120))
    ssd = track(video, points, criterion="ssd")
    assert ssd.valid.all() and ssd.criterion == "ssd"
    err = ssd.displacement - SHIFTS[None]
    assert np.max(np.abs(err)) < 1.5e-3 and np.sqrt(np.mean(err ** 2)) < 4e-4
    np.testing.assert_array_equal(ssd.displacement[:, 0], 0.0)
    assert np.all(ssd.quality.zncc[:, 1:] > 0.999)                   # the ZNCC whatever the criterion
    znssd = track(video, points)
    assert znssd.criterion == "znssd"
    # two estimators of one motion, noise-free: they differ by far less than their error
    assert np.max(np.abs(ssd.displacement - znssd.displacement)) < 2e-4
    assert np.mean(ssd.quality.iterations[:, 1:]) < np.mean(znssd.quality.iterations[:, 1:]) + 0.5


def test_the_ssd_tracks_an_edge_along_an_axis_and_along_a_vector():
    motion = 0.8 * np.sin(np.linspace(0, 3 * np.pi, 16))
    video = _bands(motion).astype(np.float32)
    pts = np.array([[20, c] for c in range(20, 181, 20)])
    along_y = track(video, pts, (11, 21), direction="y", criterion="ssd")            # the axis kernel
    assert along_y.valid.all()
    assert np.max(np.abs(along_y.displacement[:, :, 0] - motion)) < 1e-3
    # about one Gauss-Newton step a frame: the SSD's step is exact on edges too
    assert np.mean(along_y.quality.iterations[:, 1:]) < 2.5
    near_y = track(video, pts, (11, 21), direction=(1.0, 1e-9), criterion="ssd")     # the 2-D kernel, 1-D
    assert np.max(np.abs(near_y.along - along_y.displacement[:, :, 0])) < 1e-3
    auto = track(video, pts, (11, 21), direction="auto", criterion="ssd")
    assert np.array_equal(auto.displacement, along_y.displacement, equal_nan=True)


def test_on_single_edges_in_a_steady_light_the_ssd_is_less_noisy_and_each_noise_gain_predicts_its_error():
    # what the option is for: a subset that holds one edge, whose derivative is a bump of one
    # sign; the ZNSSD estimates an offset and a gain from the same pixels, and the bump's mean
    # is lost to the offset (measured 1.23-1.36 x the SSD's error; on 12 bands of both signs
    # 1.0-1.1 x). Each criterion's noise_gain says so beforehand.
    rng = np.random.default_rng(1)
    motion = 0.4 * np.sin(np.linspace(0, 2 * np.pi, 40))
    frames = _bands(motion, width=400, edges=(15.3, 32.6), levels=(200.0, 2700.0, 200.0), height=48)
    video = (frames + rng.normal(0.0, 10.0, frames.shape)).astype(np.float32)
    pts = np.array([[r, c] for r in (15, 33) for c in range(20, 380, 10)])
    rms, gain = {}, {}
    for criterion in ("znssd", "ssd"):
        res = track(video, pts, (11, 21), direction="y", criterion=criterion)
        assert res.valid.all()
        rms[criterion] = np.sqrt(np.mean((res.displacement[:, 1:, 0] - motion[1:]) ** 2))
        gain[criterion] = np.median(res.quality.noise_gain)
        # both frames' noise through the noise gain (measured 1.02-1.05 and 0.96-1.09 of it)
        predicted = np.sqrt(2.0) * 10.0 * gain[criterion]
        assert 0.85 * predicted < rms[criterion] < 1.15 * predicted
    assert rms["znssd"] > 1.15 * rms["ssd"]
    assert gain["znssd"] > 1.15 * gain["ssd"]


def test_a_change_of_light_is_absorbed_by_the_znssd_and_read_as_motion_by_the_ssd():
    motion = 0.3 * np.sin(np.linspace(0, 2 * np.pi, 12))
    gain = 1.0 + 0.1 * np.linspace(0, 1, 12)                           # the light rises 10 %
    video = _bands(motion, gain).astype(np.float32)
    pts = np.array([[20, c] for c in range(20, 181, 20)])
    error = {c: np.abs(track(video, pts, (11, 21), direction="y", criterion=c).displacement[:, :, 0] - motion).max()
             for c in ("znssd", "ssd")}
    assert error["znssd"] < 1e-3
    assert error["ssd"] > 0.02
    # 2-D on a speckle: the same
    pattern = make_pattern(66, 120, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(11))
    lit = np.stack([(1.0 + 0.1 * k) * render(pattern, (66, 120), shift=s) + 0.05 * k for k, s in enumerate(SHIFTS)])
    points = grid_points((20, 20, 25, 80), (8, 8), 31, (66, 120))
    error = {c: np.abs(track(lit, points, criterion=c).displacement - SHIFTS[None]).max() for c in ("znssd", "ssd")}
    assert error["znssd"] < 1.5e-3
    assert error["ssd"] > 0.02


@pytest.mark.parametrize("bad, words", [("SSD", "did you mean 'ssd'"), ("znsd", "did you mean 'znssd'"),
                                        (None, "must be one of 'znssd', 'ssd'")])
def test_a_bad_criterion_is_refused_before_any_frame_with_the_name_it_was_close_to(bad, words):
    video = _bands(np.zeros(3))
    with pytest.raises(ArgumentError, match=words):
        track(video, [[20, 50]], 11, criterion=bad)


def test_the_analysis_settings_take_the_criterion_and_refuse_another():
    assert parse_settings().dic.criterion == "znssd"
    assert parse_settings(overrides=["dic.criterion=ssd"]).dic.criterion == "ssd"
    with pytest.raises(ConfigError, match="criterion.*'znssd', 'ssd'"):
        parse_settings(overrides=["dic.criterion=zncc"])
