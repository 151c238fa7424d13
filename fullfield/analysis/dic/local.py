"""The local driver: a run set up from its reference frame, then tracked chunk by chunk on numba's threads.

`start_tracking` checks the call, reads the reference frame, sets up each point's reference
data and kernel (`analysis.dic.plan`), and returns a `TrackingRun` whose `chunks` track the
frames as they are taken: the reference frame first (all zeros), then the chunks forwards
from it, then backwards (each pass restarts the predictor). Each chunk is read (`frame_data`),
cleaned of non-finite pixels, prefiltered where a point needs the coefficients, and tracked by
the kernels in parallel over the points. Frames are read in chunks, so any video length runs
in bounded memory (a memory-mapped ``.mraw`` is never read whole). What consumes the chunks is
the caller's: every point's record (`analysis.dic.records`), or each column's sums
(`analysis.dic.columns`).
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from fullfield.analysis.dic import axis_kernel, kernel
from fullfield.analysis.dic.direction import direction_mode, split_components
from fullfield.analysis.dic.frame_data import clean_frames, flag_moved, load_frames, subset_reach
from fullfield.analysis.dic.interpolation import KERNELS, prefilter, weight_polynomials
from fullfield.analysis.dic.options import TrackOptions, check_frames, check_reference, criterion_code, resolve_options
from fullfield.analysis.dic.plan import (KernelPlan, ReferenceData, frames_per_chunk, kernel_plan, reads_as_is,
                                         reference_data)
from fullfield.analysis.dic.progress import Progress
from fullfield.analysis.dic.status import StatusCounts, point_reasons
from fullfield.analysis.dic.subsets import check_points, subset_shape, subset_spec

__all__ = ["TrackChunk", "TrackingRun", "start_tracking"]

#: Points per block of the kernels' dynamic schedule: a thread descheduled by other load on the
#: machine then delays its few points only, not half of the frame.
_BLOCK_POINTS = 16


@dataclass(frozen=True)
class TrackChunk:
    """The results of one chunk of frames, ``start .. stop - 1`` (ascending), for every point.

    Attributes
    ----------
    start, stop : int
        The chunk's frames.
    displacement : ndarray (n_points, stop - start, 2), float64
        ``(dy, dx)`` px, NaN where the status is not ``ok`` and where a 1-D point did not track.
    zncc : ndarray (n_points, stop - start), float32
        Each subset's ZNCC with its reference.
    iterations, status : ndarray (n_points, stop - start), uint8
        Gauss-Newton steps, and status codes (`STATUS`).
    along : ndarray (n_points, stop - start), float64, or None
        A 1-D point's displacement along its direction px (NaN for 2-D points); None when
        every point is 2-D.
    """

    start: int
    stop: int
    displacement: np.ndarray
    zncc: np.ndarray
    iterations: np.ndarray
    status: np.ndarray
    along: np.ndarray | None = None


@dataclass
class TrackingRun:
    """A tracking run set up from its reference frame: its points, their quality, its chunks.

    Attributes
    ----------
    points : ndarray (n_points, 2), int64
        The checked subset centres ``(row, col)`` px.
    n_frames : int
        Frames in the video.
    quality : dict of str to ndarray (n_points,) or (n_points, 2)
        ``hessian_cond``, ``contrast``, ``texture``, ``noise_gain``, ``direction``, ``leakage``
        (see `DicQuality`).
    chunks : iterator of TrackChunk
        The reference frame first, then the chunks forwards from it, then backwards; tracking
        happens as they are taken, each chunk's arrays new (the caller may keep them).
    subset : int or (int, int)
        As given to `start_tracking` (checked).
    reference : int
        The reference frame's index.
    options : TrackOptions
        The run's options.
    inactive : ndarray (n_points,), uint8
        0, or the code of the point's refusal at the reference frame.
    """

    points: np.ndarray
    n_frames: int
    quality: dict
    chunks: Iterator[TrackChunk]
    subset: int | tuple[int, int]
    reference: int
    options: TrackOptions
    inactive: np.ndarray

    @property
    def interpolant(self) -> str:
        """The run's interpolant (`TrackOptions.interpolant`)."""
        return self.options.interpolant

    @property
    def criterion(self) -> str:
        """The run's criterion (`TrackOptions.criterion`)."""
        return self.options.criterion

    def reasons(self, counts: StatusCounts) -> list[str]:
        """One line per point from its status counts: empty for a 2-D point valid in every frame, else why not.

        Parameters
        ----------
        counts : StatusCounts
            The statuses of every frame of the run.

        Returns
        -------
        list of str, length n_points
            As `DicResult.reason`.
        """
        return point_reasons(counts, self.inactive, self.quality, self.options, self.n_frames)


@dataclass(frozen=True)
class _Setup:
    """What every chunk of a run reads: the video, the points, the reference's data and the plan."""

    frames: Any
    pts: np.ndarray
    ref: np.ndarray
    data: ReferenceData
    plan: KernelPlan
    options: TrackOptions
    code: int
    wpoly: np.ndarray
    taps: int
    shape: tuple[int, int]
    half: tuple[int, int]
    reach: int
    reference: int
    n_frames: int
    chunk_frames: int
    as_is: bool


def start_tracking(frames: Any, points: Any, subset: int | tuple[int, int] = 31, reference: int = 0,
                   options: TrackOptions | None = None, *, progress: Progress | None = None) -> TrackingRun:
    """Check the inputs and set up from the reference frame; the frames are tracked as `chunks` is taken.

    For callers that reduce the results as they come (`analysis.dic.track_columns`) instead
    of holding every point and frame (`track`). The checks happen here, before any frame but
    the reference is read.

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
        Called as each chunk is tracked.

    Returns
    -------
    TrackingRun
        Set up; its `chunks` not taken yet.

    Raises
    ------
    ArgumentError
        For frames, a reference, a subset, points or options that cannot be tracked.
    """
    options = resolve_options(options, {})  # None: the defaults; anything else but options refused
    frames, (n_frames, h, w) = check_frames(frames)
    reference = check_reference(reference, n_frames)
    wpoly = weight_polynomials(options.interpolant)
    spec = subset_spec(subset)
    sh, sw = subset_shape(spec)
    pts = check_points(points, subset, (h, w), options.interpolant)
    mode, udir = direction_mode(options.direction, len(pts))

    half, reach = (sh // 2, sw // 2), subset_reach(options.interpolant)
    ref = np.array(np.asarray(frames[reference]), dtype=np.float32, order="C")
    ref_tainted = clean_frames(ref[None], pts, half, reach)[0][:, 0]
    data = reference_data(ref, pts, (sh, sw), options, mode, udir)
    data.inactive[ref_tainted != 0] = kernel.NON_FINITE
    plan = kernel_plan(ref, pts, half, data.inactive, data.quality["direction"], options.interpolant, wpoly)
    # the axis kernel alone reads a camera's integers and float32 frames as they are
    as_is = reads_as_is(plan, np.dtype(getattr(frames, "dtype", np.float32)))
    chunk_frames = options.chunk_frames
    if chunk_frames is None:
        chunk_frames = frames_per_chunk(frames, plan, as_is, pts, half, reach)
    setup = _Setup(frames=frames, pts=pts, ref=ref, data=data, plan=plan, options=options,
                   code=criterion_code(options.criterion), wpoly=wpoly, taps=KERNELS[options.interpolant][1],
                   shape=(sh, sw), half=half, reach=reach, reference=reference, n_frames=n_frames,
                   chunk_frames=int(chunk_frames), as_is=as_is)
    return TrackingRun(points=pts, n_frames=n_frames, quality=data.quality, chunks=_chunks(setup, progress),
                       subset=spec, reference=reference, options=options, inactive=data.inactive)


def _reference_chunk(s: _Setup) -> TrackChunk:
    """The reference frame: zero motion, perfect correlation, refused points NaN with their code."""
    n = len(s.pts)
    inactive = s.data.inactive
    active = (inactive == 0)[:, None]
    zero = np.where(active[:, :, None], 0.0, np.full((1, 1, 2), np.nan))
    along0 = split_components(zero, s.data.quality["direction"])
    return TrackChunk(s.reference, s.reference + 1, zero, np.where(active, 1.0, np.nan).astype(np.float32),
                      np.zeros((n, 1), np.uint8), inactive[:, None].copy(), along0)


def _chunks(s: _Setup, progress: Progress | None) -> Iterator[TrackChunk]:
    """The run's chunks, tracked as they are taken (`TrackingRun.chunks`)."""
    n, (h, w) = len(s.pts), s.ref.shape
    yield _reference_chunk(s)
    coef = work = None
    if s.plan.prefilter:
        coef = np.empty((s.chunk_frames, h, w), dtype=np.float32)
        work = (np.empty((s.chunk_frames, w, h)), np.empty((s.chunk_frames, h, w)))
    # each chunk's frames are handed on inside its TrackChunk only as results, so one buffer
    # serves all; none where the axis kernel reads the frames as they are
    frame_buffer = None if s.as_is else np.empty((s.chunk_frames, h, w), dtype=np.float32)
    done = 1
    if progress is not None:
        progress(done, s.n_frames)
    # forwards from the reference, then backwards from it; each pass restarts the predictor
    for step, start, stop in ((1, s.reference + 1, s.n_frames), (-1, s.reference - 1, -1)):
        hist = np.zeros((n, kernel.HISTORY, 2))
        nhist = np.ones(n, dtype=np.int64)
        pos = start
        while pos != stop:
            end = min(pos + s.chunk_frames, stop) if step > 0 else max(pos - s.chunk_frames, stop)
            lo, hi = (pos, end) if step > 0 else (end + 1, pos + 1)
            m = hi - lo
            raw, finite = load_frames(np.asarray(s.frames[lo:hi]), frame_buffer, s.as_is)
            if s.plan.prefilter:
                tainted, replaced = clean_frames(raw, s.pts, s.half, s.reach, finite)
            else:
                # no prefilter, so nothing spreads: the axis kernel reads each subset's own
                # pixels only, and one that holds a non-finite pixel is NON_FINITE there
                tainted, replaced = np.zeros((n, m), dtype=np.uint8), {}
            # the 1-D points along an axis read the frames at whole pixels: no prefilter for them
            if s.plan.prefilter:
                assert coef is not None     # allocated above whenever the plan prefilters
                c = prefilter(raw, s.options.interpolant, out=coef[:m], work=work)
            else:
                c = raw
            local = np.arange(m, dtype=np.int64)
            if step < 0:
                local = local[::-1].copy()
            disp, zncc, iters, status = _track_frames(s, raw, c, tainted, local, hist, nhist)
            if replaced:
                flag_moved(replaced, s.pts, s.half, s.reach, disp, zncc, status)
            done += m
            if progress is not None:
                progress(done, s.n_frames)
            along = split_components(disp, s.data.quality["direction"])
            yield TrackChunk(lo, hi, disp, zncc, iters, status, along)
            pos = end


def _track_frames(s: _Setup, raw: np.ndarray, c: np.ndarray, tainted: np.ndarray, local: np.ndarray,
                  hist: np.ndarray, nhist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One chunk's frames through the kernels, in the order of `local`: displacement, zncc, steps, status.

    `raw` the frames (m, H, W), `c` their coefficients (or `raw` where nothing is
    prefiltered), `tainted` (n, m) the points near a non-finite pixel, `hist` and `nhist` the
    predictor's history (carried from chunk to chunk, updated).
    """
    n, m = len(s.pts), raw.shape[0]
    sh, sw = s.shape
    opt, plan, d = s.options, s.plan, s.data
    disp = np.empty((n, m, 2))
    zncc = np.empty((n, m), dtype=np.float32)
    iters = np.zeros((n, m), dtype=np.uint8)
    status = np.zeros((n, m), dtype=np.uint8)
    # small dynamic chunks (blocks of `_BLOCK_POINTS` points), see there
    old = numba.set_parallel_chunksize(1)
    try:
        if plan.prefilter:
            # (the 2-D kernel also writes the refused points' NaN and codes)
            kernel.track_chunk(raw, c, s.ref, local, local, s.pts, d.fhat, d.ay, d.ax, sw, d.b, d.a_mean, s.code,
                               plan.inactive, tainted, s.wpoly, s.taps, float(opt.tol), int(opt.max_iter),
                               float(opt.zncc_min), hist, nhist, disp, zncc, iters, status, _BLOCK_POINTS)
        elif plan.refused:
            refused = plan.inactive != kernel.ELSEWHERE
            refused &= plan.inactive != 0
            disp[refused] = np.nan
            zncc[refused] = np.nan
            status[refused] = plan.inactive[refused, None]
        if len(plan.on_axis):
            axis_kernel.track_chunk_axis(raw, *plan.runs, s.ref, plan.means, local, local, s.pts, plan.on_axis,
                                         plan.axis_of, int(sh), int(sw), tainted, s.wpoly, plan.dpoly, float(opt.tol),
                                         int(opt.max_iter), float(opt.zncc_min), s.code, hist, nhist, disp, zncc,
                                         iters, status, _BLOCK_POINTS)
    finally:
        numba.set_parallel_chunksize(old)
    return disp, zncc, iters, status
