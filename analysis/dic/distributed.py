"""DIC on a Dask cluster: the points split into blocks, each block tracked by `track` on a worker.

Every point is tracked independently of the others (its own reference subset, its own
predictor), and each worker prefilters the same frames the same way, so a block's result is
the local run's for those points to the last bit, whatever the blocks and the workers. The
frames travel as what they are: a Photron video's frames (`drivers.photron.MrawFrames`) pickle
as their path and are opened again by each worker, which must see the recording at the same
path (storage the workers share); an in-memory array is scattered to the workers once.

A worker that dies mid-run loses its blocks; the scheduler runs them again on another worker
(up to Dask's ``distributed.scheduler.allowed-failures`` times, 3 by default), so the result
does not change. Dask is imported here only: the local path never needs it
(``pip install .[dask]`` adds it).
"""
from __future__ import annotations

import math
import uuid
from collections.abc import Callable
from typing import Any

import numpy as np

from analysis.dic.subsets import check_points
from analysis.dic.tracking import DicQuality, DicResult, criterion_code, direction_mode, track
from analysis.errors import AnalysisError, ArgumentError

__all__ = ["connect", "merge_blocks", "point_blocks", "track_distributed"]


def point_blocks(n_points: int, block_points: int) -> list[tuple[int, int]]:
    """Consecutive ``(start, stop)`` index ranges of at most `block_points` points covering ``0 .. n_points``.

    Parameters
    ----------
    n_points : int
        Points to split (>= 0).
    block_points : int
        Points per block (>= 1); the last block holds the rest.
    """
    if not (isinstance(block_points, (int, np.integer)) and block_points >= 1):
        raise ArgumentError(f"DIC block_points must be an integer >= 1, got {block_points!r}")
    return [(a, min(a + int(block_points), n_points)) for a in range(0, n_points, int(block_points))]


def merge_blocks(parts: list[DicResult]) -> DicResult:
    """One `DicResult` of blocks of points tracked on the same video, in the blocks' order.

    Parameters
    ----------
    parts : list of DicResult
        Results of consecutive blocks of points (the same frames, subset, reference and
        interpolant and criterion).
    """
    if not parts:
        raise ArgumentError("merge_blocks: no blocks to merge")
    first = parts[0]
    fields = {}
    for name in ("zncc", "iterations", "status", "hessian_cond", "contrast", "texture", "noise_gain", "direction",
                 "leakage"):
        fields[name] = np.concatenate([getattr(p.quality, name) for p in parts])
    along = None
    if any(p.along is not None for p in parts):
        along = np.concatenate([p.along if p.along is not None else np.full(p.displacement.shape[:2], np.nan)
                                for p in parts])
    return DicResult(points=np.concatenate([p.points for p in parts]),
                     displacement=np.concatenate([p.displacement for p in parts]),
                     quality=DicQuality(**fields), reason=[r for p in parts for r in p.reason],
                     subset=first.subset, reference=first.reference, interpolant=first.interpolant, along=along,
                     criterion=first.criterion)


def connect(scheduler: Any):
    """A `distributed.Client` for `scheduler`, and whether the caller must close it.

    Parameters
    ----------
    scheduler : str or distributed.Client
        The scheduler's address (``tcp://HOST:8786``), or a client (used as it is, not closed).

    Raises
    ------
    AnalysisError
        Without Dask installed, or when the scheduler cannot be reached.
    ArgumentError
        For a `scheduler` that is neither.
    """
    try:
        from distributed import Client
    except ImportError:
        raise AnalysisError("DIC on a cluster needs Dask: pip install 'fullfield[dask]' "
                            "(or leave the scheduler unset to track on this machine)") from None
    if isinstance(scheduler, Client):
        return scheduler, False
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ArgumentError(f"DIC scheduler must be an address such as tcp://HOST:8786 or a "
                            f"distributed.Client, got {scheduler!r}")
    try:
        return Client(scheduler, timeout="20s"), True
    except OSError as exc:
        raise AnalysisError(f"DIC scheduler {scheduler}: cannot connect ({exc}); is `dask scheduler` "
                            "running there and reachable from here?") from None


def track_distributed(frames, points, subset: int | tuple[int, int] = 31, reference: int = 0, *,
                      scheduler: Any, block_points: int | None = None,
                      progress: Callable[[int, int], None] | None = None, **options: Any) -> DicResult:
    """`track` on a Dask cluster, the points split into blocks (one task each).

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video: a Photron video's ``.frames`` (each worker opens the file at the same path)
        or an array (sent to the workers once).
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px, checked here before any task starts.
    subset, reference
        As for `track`.
    scheduler : str or distributed.Client
        The scheduler's address (``tcp://HOST:8786``) or a connected client.
    block_points : int, optional
        Points per task; by default one task per worker thread. Each task reads and prefilters
        every frame (1.1 ms for a 1024 x 72 px 12-bit frame on one thread, as long as tracking
        about 900 points through it: `benchmarks/scale.py`), so fewer, larger blocks waste less; smaller ones share the work out better
        when the workers differ, and lose less to a worker that dies.
    progress : callable(points_done, n_points), optional
        Called as blocks finish, in points (each tracked through every frame).
    **options
        `track`'s keyword options (``interpolant``, ``tol``, ``max_iter``, ...).

    Returns
    -------
    DicResult
        The same as ``track(frames, points, subset, reference, **options)``.
    """
    shape = getattr(frames, "shape", None)
    if shape is None or len(shape) != 3:
        raise ArgumentError(f"DIC frames must be array-like (n_frames, height, width), got shape {shape}")
    pts = check_points(points, subset, tuple(int(v) for v in shape[1:]), options.get("interpolant", "bspline7"))
    # a bad direction or criterion refused here, before connecting, not in every task
    direction = options.pop("direction", None)
    direction_mode(direction, len(pts))
    criterion_code(options.get("criterion", "znssd"))
    client, own = connect(scheduler)
    try:
        if block_points is None:
            threads = max(1, sum(client.nthreads().values()))
            block_points = max(1, math.ceil(len(pts) / threads))
        blocks = point_blocks(len(pts), block_points)
        # hash=False: a key of its own (the same frames scattered again by a later call must not
        # share a key that this call releases when it ends)
        data = client.scatter(frames, broadcast=True, hash=False) if isinstance(frames, np.ndarray) else frames
        run = uuid.uuid4().hex[:12]
        per_point = not (direction is None or isinstance(direction, str) or np.ndim(direction) == 1)
        futures = [client.submit(track, data, pts[a:b], subset, reference, key=f"fullfield-dic-{run}-{i}",
                                 direction=np.asarray(direction)[a:b] if per_point else direction, **options)
                   for i, (a, b) in enumerate(blocks)]
        if progress is not None:
            from distributed import as_completed

            sizes = {f.key: b - a for f, (a, b) in zip(futures, blocks)}
            done = 0
            for future in as_completed(futures):
                done += sizes[future.key]
                progress(done, len(pts))
        parts = client.gather(futures)
    finally:
        if own:
            client.close()
    return merge_blocks(parts)
