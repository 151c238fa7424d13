"""DIC reduced as it goes: each column's mean displacement, without every point's record.

`track` holds 22 B per point and frame (displacement, correlation, steps, status), and the
column average of `average_rows` as much again while it works. `track_columns` keeps, for every
frame, only each column's sums (the averaging of the paper's rows of points, done chunk by
chunk in the same order, so the means are `average_rows`'s to the bit), and per point only its
lowest correlation and its status counts: 32 B per column and frame, a third to a fifth of
`track` with three to five rows of points.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fullfield.analysis.dic.tracking import (DicResult, add_to_columns, average_rows, column_means, start_tracking,
                                   status_counts)

__all__ = ["ColumnTrack", "columns_of", "track_columns"]


@dataclass(frozen=True)
class ColumnTrack:
    """Column-averaged displacements of tracked points, and each point's figures.

    Attributes
    ----------
    columns : ndarray (n_cols,), float64
        The distinct columns of the points, ascending, px.
    displacement : ndarray (n_cols, n_frames, 2), float64, or None
        Mean ``(dy, dx)`` px of each column's valid points per frame; NaN where none is valid.
        None when `track_columns` handed each chunk's means to its ``sink`` instead.
    mean_row : ndarray (n_cols,), float64
        Mean row of each column's points, px.
    points : ndarray (n_points, 2), int64
        Subset centres ``(row, col)`` px.
    zncc_min : ndarray (n_points,), float32
        Each point's lowest ZNCC over the frames (NaN for a refused point).
    noise_gain : ndarray (n_points,), px per intensity unit
        As in `DicQuality`.
    valid : ndarray (n_points,), bool
        The point is valid in every frame.
    reason : list of str
        Empty for a valid 2-D point, else why not (as `DicResult.reason`).
    direction : ndarray (n_points, 2), float64
        The unit vector a 1-D point was tracked along, NaN for 2-D points (as
        `DicQuality.direction`). A 1-D point adds to its column's mean only the component it
        tracked (an oblique one adds none).
    """

    columns: np.ndarray
    displacement: np.ndarray | None
    mean_row: np.ndarray
    points: np.ndarray
    zncc_min: np.ndarray
    noise_gain: np.ndarray
    valid: np.ndarray
    reason: list[str] = field(default_factory=list)
    direction: np.ndarray | None = None


def _mean_rows(points: np.ndarray, columns: np.ndarray) -> np.ndarray:
    return np.asarray([points[points[:, 1] == c, 0].mean() for c in columns], dtype=np.float64)


def columns_of(result: DicResult) -> ColumnTrack:
    """The `ColumnTrack` of a whole `DicResult` (from `track`, e.g. on a cluster).

    Parameters
    ----------
    result : DicResult
        Every point's record.
    """
    columns, mean = average_rows(result)
    return ColumnTrack(columns, mean, _mean_rows(result.points, columns), result.points,
                       np.fmin.reduce(result.quality.zncc, axis=1), result.quality.noise_gain, result.valid,
                       list(result.reason), result.quality.direction)


def track_columns(frames, points, subset: int | tuple[int, int] = 31, reference: int = 0, *,
                  progress: Callable[[int, int], None] | None = None,
                  sink: Callable[[int, int, np.ndarray], None] | None = None, **options) -> ColumnTrack:
    """`track` followed by `average_rows`, reduced chunk by chunk: the same means, a fraction of the memory.

    Parameters
    ----------
    frames, points, subset, reference, progress
        As for `track`.
    sink : callable(start, stop, means), optional
        Given each chunk's column means as it is tracked: ``means`` (n_cols, stop - start, 2)
        ``(dy, dx)`` px of frames ``start .. stop - 1`` (the reference frame first, then the
        chunks forwards from it, then backwards). Nothing record-long is then held here (a
        few chunks' worth), and the result's `displacement` is None: the memory does not grow
        with the recording's length. None (default): the means are returned.
    **options
        `track`'s other keyword options (``interpolant``, ``tol``, ``max_iter``, ``zncc_min``,
        ``min_contrast``, ``max_cond``, ``direction``, ``max_leakage``, ``criterion``, ``chunk_frames``).

    Returns
    -------
    ColumnTrack
    """
    run = start_tracking(frames, points, subset, reference, progress=progress, **options)
    pts, n_frames = run.points, run.n_frames
    columns, column_of = np.unique(pts[:, 1], return_inverse=True)
    if sink is None:
        total = np.zeros((len(columns), n_frames, 2))
        count = np.zeros_like(total)
    counts = status_counts(len(pts), n_frames)
    zncc_min = np.full(len(pts), np.nan, dtype=np.float32)
    for chunk in run.chunks:
        if sink is None:
            add_to_columns(total[:, chunk.start:chunk.stop], count[:, chunk.start:chunk.stop], column_of,
                           chunk.displacement)
        else:
            # each frame's sums are complete once its chunk is: the same means, frame by frame
            part = np.zeros((len(columns), chunk.stop - chunk.start, 2))
            part_count = np.zeros_like(part)
            add_to_columns(part, part_count, column_of, chunk.displacement)
            sink(chunk.start, chunk.stop, column_means(part, part_count))
        counts.add(chunk.start, chunk.status)
        np.fmin(zncc_min, np.fmin.reduce(chunk.zncc, axis=1), out=zncc_min)
    mean = None
    if sink is None:
        mean = column_means(total, count)
        del count
    valid = counts.counts[:, 1:].sum(axis=1) == 0
    return ColumnTrack(columns.astype(np.float64), mean, _mean_rows(pts, columns), pts, zncc_min,
                       run.quality["noise_gain"], valid, run.reasons(counts), run.quality["direction"])
