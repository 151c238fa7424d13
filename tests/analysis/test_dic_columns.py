"""track_columns against track + average_rows: the same means and per-point figures, to the bit."""
from __future__ import annotations

import numpy as np

from fullfield.analysis.dic import average_rows, columns_of, grid_points, track, track_columns
from fullfield.sim.speckle import make_pattern, render


def test_column_sums_chunk_by_chunk_equal_the_whole_record_s_average():
    h, w = 72, 300
    pattern = make_pattern(h, w, rng=np.random.default_rng(1))
    t = np.arange(30)
    shifts = np.stack([0.4 * np.sin(t / 3), 0.1 * np.cos(t / 5)], axis=1)
    video = np.stack([render(pattern, (h, w), shift=s) for s in shifts]).astype(np.float32)
    video[12, 30:40, 50:60] = np.nan                     # some points lose frame 12
    video[20] = np.roll(video[20], 9, axis=1)            # and others frame 20 (a jump)
    points = grid_points((14, 20, 42, w - 42), 4, 21, (h, w), "bspline7")
    # reference in the middle (a backward pass too) and small chunks: many partial sums
    whole = track(video, points, 21, reference=7, chunk_frames=4)
    reduced = track_columns(video, points, 21, reference=7, chunk_frames=4)
    columns, mean = average_rows(whole)
    assert np.array_equal(reduced.columns, columns) and np.array_equal(reduced.displacement, mean, equal_nan=True)
    assert np.isnan(mean).any() and np.isfinite(mean).any()
    assert np.array_equal(reduced.zncc_min, np.fmin.reduce(whole.quality.zncc, axis=1), equal_nan=True)
    assert np.array_equal(reduced.valid, whole.valid) and not reduced.valid.all()
    assert reduced.reason == whole.reason
    again = columns_of(whole)
    assert np.array_equal(again.displacement, reduced.displacement, equal_nan=True)
    assert np.array_equal(again.mean_row, reduced.mean_row) and again.reason == reduced.reason
