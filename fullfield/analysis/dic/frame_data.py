"""A chunk's frames as the kernels read them, and the non-finite pixels in them.

A NaN or inf pixel is replaced by the frame's mean before prefiltering (the prefilter recurses
along whole rows and columns, and would spread it over the frame), and every subset within
its reach (`subset_reach`) gets status ``non-finite data`` in that frame (`clean_frames`);
a subset found further than `MOTION_PX` from its place is checked again where it was found
(`flag_moved`).
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.dic import kernel
from fullfield.analysis.dic.interpolation import KERNELS, n_taps

__all__ = ["MOTION_PX", "any_within", "clean_frames", "flag_moved", "load_frames", "subset_reach"]

#: Motion in px that `subset_reach` allows for; a subset found further from its reference place
#: is checked again where it was found (`flag_moved`).
MOTION_PX = 4


def subset_reach(interpolant: str) -> int:
    """Distance in px beyond a subset's edge at which a pixel no longer affects it.

    The taps, `MOTION_PX` of motion, and the prefilter's decay |z_max|^d below 1e-7 (float32's
    resolution of the coefficients).

    Parameters
    ----------
    interpolant : str
        A name of ``interpolation.KERNELS``.

    Returns
    -------
    int
        The reach, px (26 for the septic B-spline).
    """
    k = n_taps(interpolant)
    z = max(abs(p) for p in KERNELS[interpolant][2])
    return k // 2 + MOTION_PX + int(np.ceil(np.log(1e-7) / np.log(z)))


def load_frames(src: np.ndarray, out: np.ndarray | None, as_is: bool) -> tuple[np.ndarray, bool | None]:
    """A chunk's frames as the kernels read them, and whether all are finite.

    With `as_is` (the axis kernel alone reads them: it finds a non-finite pixel in the subsets
    it reads itself), frames of the native byte order and C order are returned as they are
    where it can read them so: integer frames (they hold no NaN), and float32 frames, not
    checked (None). Otherwise a float32 copy (`clean_frames` may write to it), converted and
    checked in one pass (`kernel.copy_frames`) into `out` when it holds m frames or more.

    Parameters
    ----------
    src : ndarray (m, height, width)
        The frames as read from the video.
    out : ndarray (>= m, height, width), float32, or None
        A buffer for the copy (None: a new array).
    as_is : bool
        Only the axis kernel reads the frames (see above).

    Returns
    -------
    raw : ndarray (m, height, width)
        `src` itself, or its float32 copy (a view of `out` where it served).
    finite : bool or None
        Every pixel is finite; None: not checked.
    """
    m = src.shape[0]
    numba_takes = src.ndim == 3 and src.dtype.kind in "iuf" and src.dtype.itemsize <= 8 and src.dtype.isnative
    if as_is and numba_takes and src.flags.c_contiguous:
        if src.dtype.kind in "iu" and src.dtype.itemsize <= 2:
            return src, True
        if src.dtype == np.float32:
            return src, None
    if not numba_takes:
        # anything numba cannot take as it is: numpy converts, then the check
        raw = np.array(src, dtype=np.float32, order="C")
        return raw, bool(np.isfinite(raw.sum()))
    raw = np.empty(src.shape, dtype=np.float32) if out is None or out.shape[0] < m else out[:m]
    return raw, bool(kernel.copy_frames(src, raw))


def clean_frames(raw: np.ndarray, pts: np.ndarray, half: tuple[int, int], reach: int,
                 finite: bool | None = None) -> tuple[np.ndarray, dict]:
    """Where a point is within reach of a non-finite pixel, and those pixels replaced.

    Parameters
    ----------
    raw : float32 (m, H, W)
        Frames; their NaN / inf pixels become the frame's finite mean (0 if none), for the
        prefilter, which would spread them.
    pts : int64 (n, 2)
        Subset centres ``(row, col)`` px.
    half : (int, int)
        Subset half-height and half-width, px.
    reach : int
        Reach beyond the subset's edge, px.
    finite : bool, optional
        Already known: every pixel is finite (`load_frames`); None: checked here.

    Returns
    -------
    tainted : ndarray (n_points, m), uint8
        1 where a point is within reach of a non-finite pixel in that frame.
    replaced : dict of int to ndarray (H + 1, W + 1), int64
        Per frame that had non-finite pixels, the summed-area table of where they were (for
        `flag_moved`).
    """
    tainted = np.zeros((len(pts), raw.shape[0]), dtype=np.uint8)
    replaced: dict = {}
    # a NaN or inf anywhere makes the sum non-finite (so does an overflow, which the mask
    # below then clears): one pass without a mask for the usual clean chunk
    if finite if finite is not None else np.isfinite(raw.sum()):
        return tainted, replaced
    bad = ~np.isfinite(raw)
    if not bad.any():
        return tainted, replaced
    m, h, w = raw.shape
    for f in np.flatnonzero(bad.any(axis=(1, 2))):
        # summed-area table: bad pixels in each point's rectangle
        sat = np.zeros((h + 1, w + 1), dtype=np.int64)
        sat[1:, 1:] = np.cumsum(np.cumsum(bad[f], axis=0), axis=1)
        tainted[:, f] = any_within(sat, pts, (half[0] + reach, half[1] + reach))
        good = raw[f][~bad[f]]
        raw[f][bad[f]] = good.mean() if good.size else 0.0
        replaced[int(f)] = sat
    return tainted, replaced


def any_within(sat: np.ndarray, centres: np.ndarray, margin: tuple[int, int]) -> np.ndarray:
    """Whether a pixel counted by a summed-area table lies within a margin of each centre.

    Parameters
    ----------
    sat : ndarray (H + 1, W + 1), int64
        Summed-area table of the pixels (``sat[r, c]``: those in rows < r and columns < c).
    centres : ndarray (n, 2), int64
        ``(row, col)`` px.
    margin : (int, int)
        Rows and columns px either side of a centre.

    Returns
    -------
    ndarray (n,), bool
        A counted pixel lies in the centre's rectangle (clipped to the image).
    """
    h, w = sat.shape[0] - 1, sat.shape[1] - 1
    r0, r1 = np.clip(centres[:, 0] - margin[0], 0, h), np.clip(centres[:, 0] + margin[0] + 1, 0, h)
    c0, c1 = np.clip(centres[:, 1] - margin[1], 0, w), np.clip(centres[:, 1] + margin[1] + 1, 0, w)
    return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0] > 0


def flag_moved(replaced: dict, pts: np.ndarray, half: tuple[int, int], reach: int, disp: np.ndarray,
               zncc: np.ndarray, status: np.ndarray) -> None:
    """A point found beyond `MOTION_PX` of its place near a replaced pixel: ``non-finite data``, in place.

    `clean_frames`'s rectangles allow for `MOTION_PX` of motion; here each point valid in a
    frame that had replaced pixels is checked where it was found, its reach less that
    allowance.

    Parameters
    ----------
    replaced : dict of int to ndarray (H + 1, W + 1), int64
        `clean_frames`'s summed-area tables, by the chunk's frame index.
    pts : int64 (n, 2)
        Subset centres ``(row, col)`` px.
    half : (int, int)
        Subset half-height and half-width, px.
    reach : int
        `subset_reach` of the run (with the allowance), px.
    disp, zncc, status : ndarray (n, m, 2), (n, m), (n, m)
        The chunk's results, by the same frame index; flagged points become NaN.
    """
    margin = (half[0] + reach - MOTION_PX, half[1] + reach - MOTION_PX)
    for f, sat in replaced.items():
        # a 1-D point's other component is 0 (the axis kernel) or along its direction (the 2-D one)
        found = pts + np.round(np.nan_to_num(disp[:, f], nan=0.0)).astype(np.int64)
        near = (status[:, f] == 0) & any_within(sat, found, margin)
        disp[near, f] = np.nan
        zncc[near, f] = np.nan
        status[near, f] = kernel.NON_FINITE
