"""Every point's record: a run's chunks gathered into one `DicResult` (`track` here, and each task on a cluster).

`track` holds 22 B per point and frame (displacement, correlation, steps, status); for less,
`analysis.dic.columns` reduces the chunks to each column's sums as they come.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from fullfield.analysis.dic.local import TrackingRun, start_tracking
from fullfield.analysis.dic.options import TrackOptions
from fullfield.analysis.dic.progress import Progress
from fullfield.analysis.dic.results import DicQuality, DicResult
from fullfield.analysis.dic.status import status_counts

__all__ = ["record_of", "track_local"]


def record_of(run: TrackingRun) -> DicResult:
    """Take every chunk of `run` (tracking it) and hold every point's record.

    Parameters
    ----------
    run : TrackingRun
        Set up (`start_tracking`), its chunks not taken yet.

    Returns
    -------
    DicResult
        ``displacement`` (n_points, n_frames, 2) float64 ``(dy, dx)`` px, NaN where not
        trusted, with the quality figures and a reason per point.
    """
    n, n_frames = len(run.points), run.n_frames
    disp = np.empty((n, n_frames, 2))
    along = np.empty((n, n_frames)) if np.isfinite(run.quality["direction"][:, 0]).any() else None
    zncc = np.empty((n, n_frames), dtype=np.float32)
    iters = np.zeros((n, n_frames), dtype=np.uint8)
    status = np.zeros((n, n_frames), dtype=np.uint8)
    for chunk in run.chunks:
        frames_of = slice(chunk.start, chunk.stop)
        disp[:, frames_of] = chunk.displacement
        if along is not None:
            along[:, frames_of] = chunk.along
        zncc[:, frames_of] = chunk.zncc
        iters[:, frames_of] = chunk.iterations
        status[:, frames_of] = chunk.status
    quality = DicQuality(zncc=zncc, iterations=iters, status=status, **run.quality)
    return DicResult(points=run.points, displacement=disp, quality=quality,
                     reason=run.reasons(status_counts(n, n_frames, status)),
                     subset=run.subset, reference=run.reference, interpolant=run.interpolant, along=along,
                     criterion=run.criterion)


def track_local(frames: Any, points: Any, subset: int | tuple[int, int] = 31, reference: int = 0,
                options: TrackOptions | None = None, *, progress: Progress | None = None) -> DicResult:
    """`track` on this machine: set up from the reference frame, every chunk tracked and held.

    What a task on a cluster runs for its block of points (`analysis.dic.distributed`), so
    that the blocks' result is the local one to the bit.

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video (see `track`).
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px.
    subset : int or (height, width)
        Subset side, or rectangle, px.
    reference : int
        Index of the reference frame.
    options : TrackOptions, optional
        How to track (None: ``TrackOptions()``).
    progress : callable(frames_done, n_frames), optional
        Called after each chunk.

    Returns
    -------
    DicResult
        As `track`'s.
    """
    return record_of(start_tracking(frames, points, subset, reference, options, progress=progress))
