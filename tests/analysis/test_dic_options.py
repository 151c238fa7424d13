"""`TrackOptions`: one checked, documented options object for track / track_columns / track_distributed."""
from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from fullfield.analysis.dic import TrackOptions, grid_points, track, track_columns
from fullfield.analysis.errors import ArgumentError
from fullfield.sim.speckle import make_pattern, render

H, W = 48, 120


@pytest.fixture(scope="module")
def video():
    pattern = make_pattern(H, W, rng=np.random.default_rng(5))
    return np.stack([render(pattern, (H, W), shift=(0.2 * k, -0.1 * k)) for k in range(6)]).astype(np.float32)


@pytest.fixture(scope="module")
def points():
    return grid_points((18, 30, 12, 60), 6, 17, (H, W))


class _Counting:
    """A video that counts the frames read from it."""

    def __init__(self, frames):
        self.frames, self.reads, self.shape, self.dtype = frames, 0, frames.shape, frames.dtype

    def __getitem__(self, index):
        self.reads += 1
        return self.frames[index]


def test_the_defaults_are_the_former_keyword_defaults():
    o = TrackOptions()
    assert (o.interpolant, o.tol, o.max_iter, o.zncc_min, o.min_contrast, o.max_cond, o.direction, o.max_leakage,
            o.auto_cond, o.criterion, o.chunk_frames) == ("bspline7", 1e-2, 20, 0.9, 0.01, 100.0, None, 0.1, 10.0,
                                                          "znssd", None)


@pytest.mark.parametrize("bad, words", [
    (dict(tol=0.0), "DIC tol must be a positive number of px"), (dict(tol=np.inf), "DIC tol must be"),
    (dict(tol="1e-2"), "DIC tol must be a number"),
    (dict(max_iter=0), r"DIC max_iter must be an integer in \[1, 255\]"),
    (dict(max_iter=2.0), "max_iter must be an integer"),
    (dict(max_leakage=-0.1), "DIC max_leakage must be a number >= 0"),
    (dict(auto_cond=0.5), "DIC auto_cond must be a condition number >= 1"),
    (dict(zncc_min=None), "zncc_min must be a number"),
    (dict(criterion="SSD"), "did you mean 'ssd'"), (dict(criterion=None), "must be one of 'znssd', 'ssd'"),
    (dict(interpolant="bspline77"), r"unknown interpolant 'bspline77'.*did you mean 'bspline7'"),
    (dict(chunk_frames=0), "DIC chunk_frames must be an integer >= 1"),
    (dict(direction="z"), "must be None, 'auto', 'y', 'x'"), (dict(direction=(0.0, 0.0)), "non-zero"),
    (dict(direction=(1.0, 2.0, 3.0)), r"must be \(uy, ux\)"), (dict(direction=(np.nan, 1.0)), "finite"),
    (dict(direction=[[1.0, 0.0], [0.0, 0.0]]), "direction of point 1"),
])
def test_a_bad_option_is_refused_when_made_and_by_track_before_any_frame(video, points, bad, words):
    with pytest.raises(ArgumentError, match=words):
        TrackOptions(**bad)
    with pytest.raises(ArgumentError, match=words):
        dataclasses.replace(TrackOptions(), **bad)
    counting = _Counting(video)
    with pytest.raises(ArgumentError, match=words):
        track(counting, points, 17, **bad)
    with pytest.raises(ArgumentError, match=words):
        track_columns(counting, points, 17, **bad)
    assert counting.reads == 0


def test_a_direction_per_point_of_the_wrong_length_is_refused_before_any_frame(video, points):
    counting = _Counting(video)
    options = TrackOptions(direction=np.tile([1.0, 0.0], (len(points) + 1, 1)))
    with pytest.raises(ArgumentError, match=rf"one per point \({len(points)}, 2\), got shape \({len(points) + 1}, 2\)"):
        track(counting, points, 17, options=options)
    assert counting.reads == 0


def test_a_name_that_is_not_an_option_is_refused_with_the_closest(video, points):
    with pytest.raises(ArgumentError, match=r"'tols' is not one of TrackOptions' fields.*did you mean 'tol'"):
        track(video, points, 17, tols=1e-3)
    with pytest.raises(ArgumentError, match="'sink' is not one of TrackOptions' fields"):
        track(video, points, 17, sink=print)
    with pytest.raises(ArgumentError, match="DIC options must be a TrackOptions"):
        track(video, points, 17, 0, {"tol": 1e-3})


def test_options_and_keywords_track_the_same_to_the_bit(video, points):
    options = TrackOptions(interpolant="bspline5", tol=1e-3, chunk_frames=2, direction="auto", auto_cond=1.1,
                           criterion="ssd")
    by_options = track(video, points, 17, 1, options)
    by_keywords = track(video, points, 17, 1, interpolant="bspline5", tol=1e-3, chunk_frames=2, direction="auto",
                        auto_cond=1.1, criterion="ssd")
    over = track(video, points, 17, 1, TrackOptions(interpolant="bspline5", tol=0.5, criterion="ssd"), tol=1e-3,
                 chunk_frames=2, direction="auto", auto_cond=1.1)
    for other in (by_keywords, over):
        assert np.array_equal(by_options.displacement, other.displacement, equal_nan=True)
        assert np.array_equal(by_options.quality.status, other.quality.status)
        assert by_options.reason == other.reason
    assert by_options.criterion == "ssd" and by_options.interpolant == "bspline5"
    columns = track_columns(video, points, 17, 1, options)
    assert np.array_equal(columns.displacement, track_columns(video, points, 17, 1, **dataclasses.asdict(options))
                          .displacement, equal_nan=True)


def test_options_compare_hash_and_pickle_with_a_direction_per_point():
    per_point = np.array([[1.0, 0.0], [0.6, 0.8]], dtype=np.float32)
    a, b = TrackOptions(direction=per_point), TrackOptions(direction=per_point.tolist())
    assert a == b and hash(a) == hash(b) and a != TrackOptions()
    assert a.direction == ((1.0, 0.0), (float(np.float32(0.6)), float(np.float32(0.8))))  # the same values
    assert TrackOptions(direction=np.array([0.0, 2.0])).direction == (0.0, 2.0)             # normalised when tracking
    assert pickle.loads(pickle.dumps(a)) == a
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.tol = 1.0  # type: ignore[misc]
    assert TrackOptions(direction="auto").auto and not TrackOptions(direction="y").auto


def test_a_direction_per_point_as_options_tracks_as_the_array_did(video, points):
    u = np.tile([3.0, 0.0], (len(points), 1))
    assert np.array_equal(track(video, points, 17, direction=u).displacement,
                          track(video, points, 17, options=TrackOptions(direction="y")).displacement, equal_nan=True)
