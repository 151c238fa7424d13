"""Digital image correlation: displacements of subsets tracked through a video (paper Eq. 1).

Translation-only subsets are matched to a fixed reference frame by inverse-compositional
Gauss-Newton on the zero-normalised SSD (insensitive to uniform changes of brightness and
contrast), with a low-bias interpolant on prefiltered coefficients (septic B-spline by default)
and each frame started from a prediction extrapolated from the point's previous frames.
Frames are read in chunks, so any video length runs in bounded memory (a memory-mapped
``.mraw`` is never read whole); all cores are used (numba, parallel over points). How to track
is one `TrackOptions` (`analysis.dic.options`): the interpolant, the solver's tolerance and
cap, the thresholds, the direction mode, the criterion, the chunk size.

Subsets are square (an odd side) or rectangular (odd ``(height, width)``): a wide rectangle
such as 17 x 61 px keeps a large subset's pixel count, hence its low noise, on a face too
low for a large square (the noise std scales as 1 / sqrt(pixels)).

Conventions: points are ``(row, col)`` integer pixel centres (a subset's centre); displacements are
``(point, frame, 2)`` with the last axis ``(dy, dx)`` in px, positive where the image content
moves down / right; the reference frame is exactly zero.

Accuracy and speed (benchmarks/dic.py, exactly rendered 3.5 px speckle, 0.3 px motion): the
default septic B-spline gives about 4e-5 px RMS error and 0.02 % gain bias noise-free; one
Gauss-Newton step per frame usually suffices. Memory: the frames of one chunk (about 2 MB of
coefficients) plus the results, ``n_points * n_frames * 22`` bytes.

A NaN or inf pixel is replaced by the frame's mean before prefiltering (the prefilter
recurses along whole rows and columns, and would spread it over the frame), and every subset
within its reach gets status 6 (``non-finite data``) in that frame, never a number computed
from it. The reach is the subset, the taps, 4 px of motion and the distance beyond which the
prefilter carries less than 1e-7 of a pixel's value (26 px for the septic B-spline); a subset
found further than 4 px from its place is checked again where it was found. Where only points
along an image axis are tracked no frame is prefiltered and nothing spreads: the pixel stays,
and a subset that reads it is status 6 in that frame; the others are as they would be without
it (`analysis.dic.frame_data`).

A point (or a frame of it) that cannot be trusted is NaN with a status code and a reason;
it is never a silent wrong number. Status codes (``DicQuality.status``, names in ``STATUS``):

0 ``ok``; 1 ``no texture`` (intensity contrast below ``min_contrast``); 2 ``one-directional
texture`` (the Hessian's condition number above ``max_cond``: e.g. stripes, an edge);
3 ``not converged`` (``max_iter`` steps without a step below ``tol``); 4 ``low correlation``
(ZNCC below ``zncc_min``: lost, occluded, decorrelated); 5 ``left the image`` (the subset
moved off the frame); 6 ``non-finite data`` (NaN or inf pixels); 7 ``no texture along the
direction`` (1-D tracking along a direction the texture does not fix).

Directional (1-D) tracking (``direction=``): a texture of edges or stripes fixes the motion
across them only, and a 2-D solve there lets the free component wander and drag the other
with it. A 1-D point solves for the displacement along one unit vector ``u`` (the other
component is not an unknown: it is NaN, "not tracked"); ``"auto"`` makes each point 2-D where
its Hessian's condition is within ``auto_cond`` (10: speckle and natural textures) and 1-D
along the image axis its texture fixes where not (when the motion across that axis leaks into
the solution by at most ``max_leakage``). `DicQuality.direction` records which points are 1-D
and along what. A point 1-D along an image axis is tracked by `analysis.dic.axis_kernel`: the
current frame read at whole pixels, the reference interpolated along the axis (prefiltered
once), the same criterion with its exact Gauss-Newton step; a run whose every point is such
prefilters no frame. Oblique 1-D points and 2-D points go through `analysis.dic.kernel`.

Criterion (``criterion=``): ``"znssd"`` (default) absorbs a change of the subset's brightness
and contrast (illumination drift, flicker, a body turning in the light); ``"ssd"``, the plain
sum of squared differences that pyIDI's Lucas-Kanade methods minimise, reads such a change as
motion but has no offset and gain to estimate, so its noise is lower where a subset holds few
features (an edge): for a steady light (docs/offline.md gives the figures).

Modules of this driver, each one concept, each importing only those before it here:
`results` (`DicResult`, `DicQuality`, `STATUS`), `direction` (the direction modes),
`options` (`TrackOptions` and the argument checks), `status` (status counts and reasons),
`frame_data` (a chunk's frames and their non-finite pixels), `plan` (the reference data, which
kernel tracks which point, the chunk size), `progress`, `local` (`start_tracking`: the chunks,
the threads), `records` (every point's record), `columns` (each column's sums),
`distributed` (the points in blocks on Dask workers), and this one (`track`: here or there).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from fullfield.analysis.dic.distributed import track_distributed
from fullfield.analysis.dic.options import TrackOptions, resolve_options
from fullfield.analysis.dic.progress import Progress, points_as_frames
from fullfield.analysis.dic.records import track_local
from fullfield.analysis.dic.results import DicResult

__all__ = ["track"]


def track(frames: Any, points: Any, subset: int | tuple[int, int] = 31, reference: int = 0,
          options: TrackOptions | None = None, *, progress: Progress | None = None, scheduler: Any = None,
          block_points: int | None = None, **overrides: Any) -> DicResult:
    """Track subsets through a video against a fixed reference frame.

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video (a numpy array, a memory map, a Photron video's ``.frames``); read in chunks
        of ``options.chunk_frames`` frames by slicing.
    points : array_like (n_points, 2)
        Integer subset centres ``(row, col)`` px (e.g. from :func:`~analysis.dic.subsets.grid_points`). Points whose
        subset (plus the interpolant's taps) does not fit in the image are refused.
    subset : int or (height, width)
        Subset side in px (odd, >= 5), or a rectangle's rows and columns (odd, >= 3 each),
        e.g. ``(17, 61)``: about the pixels (so the noise) of a 32 px square, inside a face
        too low for one. Points are the rectangle's centre.
    reference : int
        Index of the reference frame; frames after it are tracked forwards from it, frames
        before it backwards.
    options : TrackOptions, optional
        How to track: interpolant, tolerance, iteration cap, thresholds, direction mode,
        criterion, chunk size (see `TrackOptions`). None: ``TrackOptions()``.
    progress : callable(frames_done, n_frames), optional
        Called after each chunk (for a progress bar in the CLI layer); on a cluster, as blocks
        of points finish (their share of the points, in frames).
    scheduler : str or distributed.Client, optional
        Track on a Dask cluster (``tcp://HOST:8786`` or a client): the points split into
        blocks of `block_points`, one task each (`analysis.dic.distributed`); the result is
        the local one to the last bit. None (default): here, without Dask.
    block_points : int, optional
        Points per task on a cluster (default: one task per worker thread).
    **overrides
        Fields of `TrackOptions` by name, applied over `options`: ``track(frames, points,
        direction="y")`` is ``track(frames, points, options=TrackOptions(direction="y"))``. A
        name that is not a field is refused (naming the closest).

    Returns
    -------
    DicResult
        ``displacement`` (n_points, n_frames, 2) float64 ``(dy, dx)`` px, NaN where not
        trusted, with the quality figures and a reason per point.

    Raises
    ------
    ArgumentError
        For frames, points, a subset, a reference or options that cannot be tracked, before
        any frame but the reference is read (on a cluster, before connecting).
    """
    options = resolve_options(options, overrides)
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)  # e.g. a list of 2-D frames
    if scheduler is None:
        return track_local(frames, points, subset, reference, options, progress=progress)
    # the caller counts frames; a cluster reports points as their blocks finish
    n_all = int(frames.shape[0]) if len(getattr(frames, "shape", ())) == 3 else 0
    return track_distributed(frames, points, subset, reference, options, scheduler=scheduler,
                             block_points=block_points, progress=points_as_frames(progress, n_all))
