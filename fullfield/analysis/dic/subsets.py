"""Subsets and where they may sit: checked subset specs, the border a subset needs, grid points.

A subset is square (an odd side >= 5 px) or rectangular (odd ``(height, width)`` >= 3 px
each); points are ``(row, col)`` integer pixel centres. A region of interest is
``(row0, col0, height, width)`` px, as everywhere in fullfield.
"""
from __future__ import annotations

import numpy as np

from fullfield.analysis.dic.interpolation import n_taps
from fullfield.analysis.errors import ArgumentError

__all__ = ["check_points", "grid_points", "padded_width", "subset_border", "subset_name", "subset_shape",
           "subset_spec"]


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def subset_spec(subset) -> int | tuple[int, int]:
    """A checked subset: an odd int >= 5 (square side), or an odd ``(height, width)`` >= 3 each.

    Returns the int, or the pair as a tuple of ints (a list or an array of two is accepted).

    Parameters
    ----------
    subset : int or (int, int)
        Square side in px, or ``(height, width)`` px as a tuple, list or array of two integers.

    Returns
    -------
    int or (int, int)
        The side px, or ``(height, width)`` px, as Python ints.

    Raises
    ------
    ArgumentError
        For anything else (an even side, too small, not integers, not one or two values).
    """
    if _is_int(subset):
        if subset < 5 or subset % 2 == 0:
            raise ArgumentError(f"DIC subset must be an odd integer >= 5 px (e.g. 31) or a (height, width) "
                                f"pair of odd integers >= 3 px (e.g. (17, 61)), got {subset!r}")
        return int(subset)
    if isinstance(subset, (str, bytes)) or not hasattr(subset, "__len__"):
        raise ArgumentError(f"DIC subset must be an odd integer side (e.g. 31) or a (height, width) pair of "
                            f"odd integers (e.g. (17, 61)) px, got {subset!r}")
    try:
        sides = list(subset)
    except TypeError:  # e.g. a 0-d array
        sides = [subset]
    if len(sides) != 2 or not all(_is_int(v) for v in sides):
        raise ArgumentError(f"DIC subset (height, width) must be two odd integers px (e.g. (17, 61)), "
                            f"got {subset!r} ({len(sides)} value(s))")
    bad = [f"{name} {int(v)}" for name, v in zip(("height", "width"), sides) if v < 3 or v % 2 == 0]
    if bad:
        raise ArgumentError(f"DIC subset (height, width) = {tuple(int(v) for v in sides)}: each side must be "
                            f"an odd integer >= 3 px (the subset is centred on its point); {', '.join(bad)} "
                            f"is not")
    return int(sides[0]), int(sides[1])


def subset_shape(subset) -> tuple[int, int]:
    """``(height, width)`` px of a subset spec (see :func:`subset_spec`).

    Parameters
    ----------
    subset : int or (int, int)
        Square side in px, or ``(height, width)`` px; checked by :func:`subset_spec`.

    Returns
    -------
    (int, int)
        Rows and columns px.
    """
    spec = subset_spec(subset)
    return (spec, spec) if isinstance(spec, int) else spec


def subset_name(subset) -> str:
    """``"31 px"`` for a square subset, ``"17 x 61 px (rows x columns)"`` for a rectangle.

    Parameters
    ----------
    subset : int or (int, int)
        Square side in px, or ``(height, width)`` px; checked by :func:`subset_spec`.

    Returns
    -------
    str
        The subset's size for messages.
    """
    spec = subset_spec(subset)
    return f"{spec} px" if isinstance(spec, int) else f"{spec[0]} x {spec[1]} px (rows x columns)"


def padded_width(width: int) -> int:
    """Subset rows padded to a multiple of 8 columns (the kernel's SIMD width, float32 AVX).

    Parameters
    ----------
    width : int
        Subset width in px (columns); rounded up to the next multiple of 8.

    Returns
    -------
    int
        The padded width, px.
    """
    return -(-int(width) // 8) * 8


def subset_border(subset, interpolant: str) -> tuple[int, int, int, int]:
    """Pixels needed above, below, left and right of a centre for a subset and its taps.

    Parameters
    ----------
    subset : int or (int, int)
        Square side in px, or ``(height, width)`` px; checked by :func:`subset_spec`.
    interpolant : str
        Interpolant name (a key of ``interpolation.KERNELS``); its taps, plus one px of motion,
        widen the border. The right border also covers the kernel's padding of the subset's
        rows to :func:`padded_width`.

    Returns
    -------
    (int, int, int, int)
        Pixels needed above, below, left and right of the centre.
    """
    sh, sw = subset_shape(subset)
    k = n_taps(interpolant)
    # taps at offsets -(k//2 - 1) .. k//2 around the integer part, plus one px of motion; the
    # kernel interpolates the padded columns too (with zero weight), so it reads a few more
    before, after = (k // 2 - 1) + 1, k // 2 + 1
    return sh // 2 + before, sh // 2 + after, sw // 2 + before, sw // 2 + after + padded_width(sw) - sw


def grid_points(roi, step, subset: int | tuple[int, int] = 31, image_shape=None,
                interpolant: str = "bspline7") -> np.ndarray:
    """Points of a regular grid over a region of interest.

    Parameters
    ----------
    roi : (row0, col0, height, width)
        Rectangle in px holding the subset centres: rows ``row0, row0 + dy, ... < row0 + height``
        and likewise the columns.
    step : int or (dy, dx)
        Grid step in px (subsets may overlap).
    subset : int or (height, width)
        Subset side in px (odd), or its rows and columns (odd each, as in :func:`track`);
        with ``image_shape``, used to check that every subset fits.
    image_shape : (height, width), optional
        When given, a grid whose subsets do not fit in the image is refused.
    interpolant : str
        The interpolant ``track`` will use (its taps need a border too).

    Returns
    -------
    ndarray (n_points, 2), int64
        ``(row, col)`` centres, row-major (all columns of the first row first).
    """
    try:
        row0, col0, height, width = (int(v) for v in roi)
    except (TypeError, ValueError):
        raise ArgumentError(f"grid_points: roi must be (row0, col0, height, width) px, got {roi!r}") from None
    # np.ndim, not np.isscalar: the latter's stubs narrow to any NumPy scalar or str/bytes
    dy, dx = (int(step), int(step)) if np.ndim(step) == 0 else (int(step[0]), int(step[1]))
    if dy < 1 or dx < 1 or height < 1 or width < 1:
        raise ArgumentError(f"grid_points: step {step!r} and roi size {roi!r} must be >= 1 px")
    rows = np.arange(row0, row0 + height, dy)
    cols = np.arange(col0, col0 + width, dx)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    pts = np.stack([rr.ravel(), cc.ravel()], axis=1).astype(np.int64)
    subset_spec(subset)
    if image_shape is not None:
        h, w = (int(v) for v in image_shape)
        if row0 < 0 or col0 < 0 or row0 + height > h or col0 + width > w:
            swapped = 0 <= col0 and 0 <= row0 and col0 + width <= h and row0 + height <= w
            hint = (f"; if it was written [col, row, width, height], write [{col0}, {row0}, {width}, {height}]"
                    if swapped else "")
            raise ArgumentError(f"grid_points: roi (row0, col0, height, width) = {tuple(int(v) for v in roi)} px "
                                f"lies outside the {h} x {w} px image (rows x columns){hint}")
        check_points(pts, subset, (h, w), interpolant)
    return pts


def check_points(points, subset, shape: tuple[int, int], interpolant: str) -> np.ndarray:
    """Checked subset centres: integer ``(row, col)`` px whose subsets and taps fit in the image.

    Parameters
    ----------
    points : array_like, shape (n_points, 2)
        Subset centres ``(row, col)`` px; integer-valued (a float array of whole numbers is
        accepted), at least one.
    subset : int or (int, int)
        Square side in px, or ``(height, width)`` px (see :func:`subset_spec`).
    shape : (int, int)
        Image ``(height, width)`` px.
    interpolant : str
        Interpolant name (a key of ``interpolation.KERNELS``); sets the border with
        :func:`subset_border`.

    Returns
    -------
    ndarray (n_points, 2), int64
        The points.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise ArgumentError(f"DIC points must have shape (n_points, 2) (row, col), got {pts.shape}")
    if pts.dtype.kind not in "iu" and (not np.all(np.isfinite(pts)) or not np.array_equal(pts, np.round(pts))):
        raise ArgumentError("DIC points must be integer pixel centres (row, col); round them first")
    pts = pts.astype(np.int64)
    top, bottom, left, right = subset_border(subset, interpolant)
    h, w = shape
    bad = ((pts[:, 0] < top) | (pts[:, 0] > h - 1 - bottom) | (pts[:, 1] < left)
           | (pts[:, 1] > w - 1 - right))
    if np.any(bad):
        idx = np.flatnonzero(bad)
        show = ", ".join(f"#{i} {tuple(int(v) for v in pts[i])}" for i in idx[:5])
        raise ArgumentError(
            f"{idx.size} DIC point(s) too close to the image edge ({show}{', ...' if idx.size > 5 else ''}): "
            f"a {subset_name(subset)} subset with the {interpolant} interpolant needs rows in "
            f"[{top}, {h - 1 - bottom}] and columns in [{left}, {w - 1 - right}] of this {h} x {w} image; "
            f"move them inward or use a smaller subset"
        )
    return pts
