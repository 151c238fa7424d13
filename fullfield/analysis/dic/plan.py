"""A run's set-up from its reference frame: each point's reference data, which kernel tracks it, the chunk size.

Two kernels track points: `analysis.dic.kernel` (2-D points and 1-D points along an oblique
vector, on the frames' prefiltered coefficients) and `analysis.dic.axis_kernel` (1-D points
along an image axis, on the frames at whole pixels against the interpolated reference).
`kernel_plan` splits the points between them (`KernelPlan`); a run that needs no
coefficients prefilters no frame and may read a camera's frames as they are
(`reads_as_is`), which sets the default chunk size (`frames_per_chunk`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from fullfield.analysis.dic import axis_kernel, kernel
from fullfield.analysis.dic.interpolation import derivative_polynomials, n_taps, prefilter_axis, reference_gradient
from fullfield.analysis.dic.options import TrackOptions, criterion_code
from fullfield.analysis.dic.subsets import padded_width

__all__ = ["KernelPlan", "ReferenceData", "frames_per_chunk", "kernel_plan", "reads_as_is", "reference_data"]


@dataclass(frozen=True)
class ReferenceData:
    """What the 2-D kernel reads of each point's reference subset, its refusals and quality figures.

    Attributes
    ----------
    fhat : ndarray (n_points, height, padded width), float32
        The normalised reference subset (`kernel.reference_subsets`; zero for refused points
        and for those the axis kernel tracks).
    ay, ax : ndarray (n_points, height, padded width), float32
        Zero-mean steepest-descent images (y and x).
    b : ndarray (n_points, 2), float64
        ZNSSD: ``sum(A' fhat)``; SSD: ``sum(A f)``.
    a_mean : ndarray (n_points, 2), float64
        SSD: the steepest-descent images' means; ZNSSD: zero.
    inactive : ndarray (n_points,), uint8
        0, or the code of the point's refusal (``no texture``, ...); written to by the caller
        for a reference frame's non-finite pixels.
    quality : dict of str to ndarray (n_points,) or (n_points, 2)
        ``hessian_cond``, ``contrast``, ``texture``, ``noise_gain``, ``direction``,
        ``leakage`` (see `DicQuality`).
    """

    fhat: np.ndarray
    ay: np.ndarray
    ax: np.ndarray
    b: np.ndarray
    a_mean: np.ndarray
    inactive: np.ndarray
    quality: dict


def reference_data(ref: np.ndarray, pts: np.ndarray, shape: tuple[int, int], options: TrackOptions, mode: int,
                   udir: np.ndarray) -> ReferenceData:
    """Each point's reference subset as the kernels read it, its refusal code and quality figures.

    Parameters
    ----------
    ref : ndarray (height, width), float32
        The reference frame (its non-finite pixels already replaced).
    pts : ndarray (n_points, 2), int64
        Checked subset centres ``(row, col)`` px.
    shape : (int, int)
        The subset's ``(height, width)`` px.
    options : TrackOptions
        The run's thresholds and criterion.
    mode : int
        ``kernel.TWO_D``, ``kernel.FIXED`` or ``kernel.AUTO`` (`direction_mode`).
    udir : ndarray (n_points, 2), float64
        Unit vectors (`direction_mode`).

    Returns
    -------
    ReferenceData
        Arrays of (n_points, height, padded width) and per-point figures.
    """
    ref64 = np.ascontiguousarray(ref, dtype=np.float64)
    sh, sw = shape
    # the gradient only where the subsets are (a few edge points on a large frame need a
    # fraction of it); each value the same as the whole frame's
    window = (int(pts[:, 0].min()) - sh // 2, int(pts[:, 0].max()) + sh // 2 + 1,
              int(pts[:, 1].min()) - sw // 2, int(pts[:, 1].max()) + sw // 2 + 1)
    gy, gx = reference_gradient(ref64, window)
    fh, ay, ax, b, a_mean, inactive, cond, contrast, texture, noise_gain, direction, leakage = \
        kernel.reference_subsets(ref64, gy, gx, (window[0], window[2]), pts, int(sh), int(sw), padded_width(sw),
                                 float(options.min_contrast), float(options.max_cond), int(mode), udir,
                                 float(options.max_leakage), float(options.auto_cond),
                                 int(criterion_code(options.criterion)))
    quality = dict(hessian_cond=cond, contrast=contrast, texture=texture, noise_gain=noise_gain,
                   direction=direction, leakage=leakage)
    return ReferenceData(fhat=fh, ay=ay, ax=ax, b=b, a_mean=a_mean, inactive=inactive, quality=quality)


@dataclass(frozen=True)
class KernelPlan:
    """Which kernel tracks which point of a run.

    Attributes
    ----------
    inactive : ndarray (n_points,), uint8
        `kernel.track_chunk`'s codes: the refusals, and ``kernel.ELSEWHERE`` for the points
        of `on_axis`.
    on_axis : ndarray (s,), int64
        The active 1-D points along an image axis, tracked by `axis_kernel.track_chunk_axis`
        (the current frames at whole pixels, the reference interpolated).
    axis_of : ndarray (n_points,), int64
        0 (y) or 1 (x) for the points of `on_axis`, -1 elsewhere.
    runs : (ndarray, ndarray, ndarray)
        The strips, run sums and Gram matrices of the reference around each point of `on_axis`
        (`axis_kernel.reference_runs`).
    means : ndarray (n_points,), float32
        Each point's reference subset mean (0 for points not on an axis).
    dpoly : ndarray (K, D), float64
        The interpolant's derivative weights.
    prefilter : bool
        Some active point is tracked by the 2-D kernel (2-D, or 1-D oblique): the frames
        need their coefficients.
    refused : bool
        Some point is refused (its NaN and code are written in every chunk: by the 2-D kernel
        when it runs, else by the driver).
    """

    inactive: np.ndarray
    on_axis: np.ndarray
    axis_of: np.ndarray
    runs: tuple[np.ndarray, np.ndarray, np.ndarray]
    means: np.ndarray
    dpoly: np.ndarray
    prefilter: bool
    refused: bool


def kernel_plan(ref: np.ndarray, pts: np.ndarray, half: tuple[int, int], inactive: np.ndarray, direction: np.ndarray,
                interpolant: str, wpoly: np.ndarray) -> KernelPlan:
    """Split a run's points between the 2-D kernel and the axis kernel.

    Parameters
    ----------
    ref : ndarray (height, width), float32
        The reference frame.
    pts : ndarray (n_points, 2), int64
        Subset centres ``(row, col)`` px.
    half : (int, int)
        Subset half-height and half-width, px.
    inactive : ndarray (n_points,), uint8
        0, or the point's refusal code.
    direction : ndarray (n_points, 2), float64
        `DicQuality.direction` (NaN rows: 2-D points).
    interpolant : str
        The run's interpolant.
    wpoly : ndarray (K, D), float64
        Its tap weights (`interpolation.weight_polynomials`).

    Returns
    -------
    KernelPlan
        The split, and the axis kernel's reference data.
    """
    active = inactive == 0
    # the same rule as `kernel.reference_subsets`, which leaves these points' 2-D images out
    axis_of = np.where(active, kernel.image_axes(direction), -1)
    on_axis = np.flatnonzero(axis_of >= 0).astype(np.int64)
    codes = inactive.copy()
    codes[on_axis] = kernel.ELSEWHERE
    # each axis's coefficients only across the span of its points' subsets
    coef, origins = [np.zeros((1, 1), dtype=np.float32)] * 2, [0, 0]
    for a in (0, 1):
        if np.any(axis_of == a):
            across = pts[axis_of == a, 1 - a]
            origins[a] = int(across.min()) - half[1 - a]
            coef[a] = prefilter_axis(ref, interpolant, a, (origins[a], int(across.max()) + half[1 - a] + 1))
    runs = axis_kernel.reference_runs(ref, coef[0], coef[1], origins, pts, on_axis, axis_of, 2 * half[0] + 1,
                                      2 * half[1] + 1, n_taps(interpolant))
    return KernelPlan(inactive=codes, on_axis=on_axis, axis_of=axis_of, runs=runs[:3], means=runs[3],
                      dpoly=derivative_polynomials(wpoly),
                      prefilter=bool(np.any(active & (axis_of < 0))), refused=bool(np.any(~active)))


def reads_as_is(plan: KernelPlan, dtype: np.dtype) -> bool:
    """Whether the run reads frames of `dtype` as they are (no float32 copy).

    Parameters
    ----------
    plan : KernelPlan
        The run's plan.
    dtype : numpy.dtype
        The video's frames' type.

    Returns
    -------
    bool
        The axis kernel alone reads the frames, and they are a camera's integers (<= 16 bit)
        or float32.
    """
    return not plan.prefilter and (dtype.kind in "iu" and dtype.itemsize <= 2 or dtype == np.float32)


def frames_per_chunk(frames: Any, plan: KernelPlan, as_is: bool, pts: np.ndarray, half: tuple[int, int],
                     reach: int) -> int:
    """The default number of frames read and tracked at a time (`TrackOptions.chunk_frames` None).

    Parameters
    ----------
    frames : array_like (n_frames, height, width)
        The video.
    plan : KernelPlan
        The run's plan (does it prefilter).
    as_is : bool
        `reads_as_is` of the run.
    pts : ndarray (n_points, 2), int64
        Subset centres ``(row, col)`` px.
    half : (int, int)
        Subset half-height and half-width, px.
    reach : int
        `frame_data.subset_reach` of the run, px.

    Returns
    -------
    int
        Frames per chunk: a multiple of numba's threads.
    """
    h, w = (int(v) for v in frames.shape[1:])
    dtype = np.dtype(getattr(frames, "dtype", np.float32))
    if plan.prefilter:
        # ~2 MB of coefficients: the chunk stays in cache between prefiltering and tracking
        # (bigger chunks measured slower), and >= 4 frames per launch
        chunk_frames = int(np.clip((2 << 20) // (4 * h * w), 4, 64))
    else:
        # no coefficients: ~4 MB of the pixels the kernel reads (frames in memory read as
        # they are: those within reach; copies: whole float32 frames), fewer launches (64
        # float32 frames of 72 x 1024 px measured a third slower than 8 to 28: the frames fall
        # out of cache; a launch wakes the threads, 0.1-0.3 ms after a pause). Frames read
        # from a file (a video's frames) come whole: there the whole frames count.
        if as_is and isinstance(frames, np.ndarray):
            # the rows and columns within the points' reach (a few edge points on a large
            # frame reach a small part of it)
            dr, dc = half[0] + reach, half[1] + reach
            rows = min(int(pts[:, 0].max()) + dr + 1, h) - max(int(pts[:, 0].min()) - dr, 0)
            cols = min(int(pts[:, 1].max()) + dc + 1, w) - max(int(pts[:, 1].min()) - dc, 0)
            chunk_bytes = dtype.itemsize * rows * cols
        else:
            chunk_bytes = (dtype.itemsize if as_is else 4) * h * w
        chunk_frames = int(np.clip((4 << 20) // chunk_bytes, 4, 256))
    # a multiple of the threads: the prefilter shares a chunk's frames among them
    threads = numba.get_num_threads()
    return -(-chunk_frames // threads) * threads
