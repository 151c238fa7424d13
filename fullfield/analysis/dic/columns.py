"""DIC reduced as it goes: each column's mean displacement, without every point's record.

`track` holds 22 B per point and frame (displacement, correlation, steps, status), and the
column average of `average_rows` as much again while it works. `track_columns` keeps, for every
frame, only each column's sums (the averaging of the paper's rows of points, done chunk by
chunk in the same order with `add_to_columns`, so the means are `average_rows`'s to the bit),
and per point only its lowest correlation and its status counts: 32 B per column and frame, a
third to a fifth of `track` with three to five rows of points. Or it hands each chunk's means
to a sink (a scratch file) and holds nothing record-long.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fullfield.analysis.dic.local import start_tracking
from fullfield.analysis.dic.options import TrackOptions, resolve_options
from fullfield.analysis.dic.progress import Progress
from fullfield.analysis.dic.results import DicResult
from fullfield.analysis.dic.status import status_counts
from fullfield.analysis.errors import ArgumentError

__all__ = ["ColumnTrack", "Sink", "add_to_columns", "average_rows", "column_means", "columns_of", "track_columns"]

#: `track_columns`'s sink: ``sink(start, stop, means)`` with each chunk's column means.
Sink = Callable[[int, int, np.ndarray], None]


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


def add_to_columns(total: np.ndarray, count: np.ndarray, column_of: np.ndarray, disp: np.ndarray) -> None:
    """Add each point's valid displacements to its column's sums, in the points' order, in place.

    Parameters
    ----------
    total, count : ndarray (n_cols, m, 2), float64
        Sums of the valid values, and how many there were (views of a longer record will do).
    column_of : ndarray (n_points,), int
        Each point's column index.
    disp : ndarray (n_points, m, 2)
        The points' displacements over the same m frames (NaN: not valid).
    """
    valid = np.isfinite(disp)
    np.add.at(total, column_of, np.where(valid, disp, 0.0))
    np.add.at(count, column_of, valid)


def column_means(total: np.ndarray, count: np.ndarray) -> np.ndarray:
    """``total / count`` where count > 0, NaN elsewhere (the sums of `add_to_columns`), in place.

    Parameters
    ----------
    total : ndarray (n_cols, m, 2), float64
        Sums; becomes the means (no second record-long array is made).
    count : ndarray (n_cols, m, 2), float64
        How many values each sum holds; overwritten.

    Returns
    -------
    ndarray (n_cols, m, 2), float64
        `total`, now the means px (NaN where the count was 0).
    """
    empty = count == 0
    np.maximum(count, 1.0, out=count)
    np.divide(total, count, out=total)
    total[empty] = np.nan
    return total


def average_rows(result_or_disp: DicResult | np.ndarray, points: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Average the points that share a column (the paper's rows of points -> one per column).

    Parameters
    ----------
    result_or_disp : DicResult or ndarray (n_points, n_frames, 2)
        Displacements ``(dy, dx)`` px.
    points : ndarray (n_points, 2), optional
        ``(row, col)`` of each point (taken from the result when omitted).

    Returns
    -------
    positions_px : ndarray (n_cols,), float64
        The distinct columns, ascending, px.
    displacement : ndarray (n_cols, n_frames, 2), float64
        Mean over the valid (non-NaN) points of each column, per frame, px; NaN only where
        every point of the column is NaN in that frame.

    Raises
    ------
    ArgumentError
        For an array without its points, or shapes that do not match.
    """
    if isinstance(result_or_disp, DicResult):
        disp = result_or_disp.displacement
        points = result_or_disp.points if points is None else points
    else:
        disp = np.asarray(result_or_disp, dtype=np.float64)
    if points is None:
        raise ArgumentError("average_rows: give the points (n_points, 2) with a displacement array")
    pts = np.asarray(points)
    if disp.ndim != 3 or disp.shape[2] != 2 or pts.shape != (disp.shape[0], 2):
        raise ArgumentError(f"average_rows: displacement {disp.shape} must be (n_points, n_frames, 2) "
                            f"and points {pts.shape} (n_points, 2)")
    cols, inverse = np.unique(pts[:, 1], return_inverse=True)
    total = np.zeros((len(cols),) + disp.shape[1:])
    count = np.zeros_like(total)
    add_to_columns(total, count, inverse, disp)
    return cols.astype(np.float64), column_means(total, count)


def _mean_rows(points: np.ndarray, columns: np.ndarray) -> np.ndarray:
    return np.asarray([points[points[:, 1] == c, 0].mean() for c in columns], dtype=np.float64)


def columns_of(result: DicResult) -> ColumnTrack:
    """The `ColumnTrack` of a whole `DicResult` (from `track`, e.g. on a cluster).

    Parameters
    ----------
    result : DicResult
        Every point's record.

    Returns
    -------
    ColumnTrack
        The same as `track_columns` gives for the same run.
    """
    columns, mean = average_rows(result)
    return ColumnTrack(columns, mean, _mean_rows(result.points, columns), result.points,
                       np.fmin.reduce(result.quality.zncc, axis=1), result.quality.noise_gain, result.valid,
                       list(result.reason), result.quality.direction)


def track_columns(frames: Any, points: Any, subset: int | tuple[int, int] = 31, reference: int = 0,
                  options: TrackOptions | None = None, *, progress: Progress | None = None,
                  sink: Sink | None = None, **overrides: Any) -> ColumnTrack:
    """`track` followed by `average_rows`, reduced chunk by chunk: the same means, a fraction of the memory.

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video (see `track`).
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px.
    subset : int or (height, width)
        Subset side, or rectangle, px (see `track`).
    reference : int
        Index of the reference frame.
    options : TrackOptions, optional
        How to track (None: ``TrackOptions()``).
    progress : callable(frames_done, n_frames), optional
        Called after each chunk.
    sink : callable(start, stop, means), optional
        Given each chunk's column means as it is tracked: ``means`` (n_cols, stop - start, 2)
        ``(dy, dx)`` px of frames ``start .. stop - 1`` (the reference frame first, then the
        chunks forwards from it, then backwards). Nothing record-long is then held here (a
        few chunks' worth), and the result's `displacement` is None: the memory does not grow
        with the recording's length. None (default): the means are returned.
    **overrides
        Fields of `TrackOptions` by name, applied over `options` (``chunk_frames=16``).

    Returns
    -------
    ColumnTrack
        Each column's means (or None with a `sink`) and each point's figures.

    Raises
    ------
    ArgumentError
        As `track`, before any frame but the reference is read.
    """
    run = start_tracking(frames, points, subset, reference, resolve_options(options, overrides), progress=progress)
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
