"""Interpolants for DIC: B-spline / OMOMS kernels and their prefilter (numba).

An image is interpolated as ``g(y, x) = sum_jk c[j, k] phi(y - j) phi(x - k)`` with the
coefficients ``c`` from the recursive prefilter (Unser's causal/anticausal IIR, mirror
boundaries), so that ``g`` passes exactly through every pixel value. Four kernels (the bias
figures: gain bias measured on exactly rendered 3.5 px speckle, benchmarks/dic.py's motion):

``"bspline3"``  cubic B-spline, 4 taps: 0.46 %.
``"omoms3"``    cubic OMOMS (Thevenaz, Blu & Unser 2001), 4 taps: 0.29 %, for the same cost.
``"bspline5"``  quintic B-spline, 6 taps: 0.065 %.
``"bspline7"``  septic B-spline, 8 taps: 0.02 %, the default, for ~25 % more work than quintic.

For a translation-only subset every pixel shares the same fractional offset, so the
interpolation of a subset is a separable pass with one weight vector per axis (from
:func:`weights`), applied to a ``(SH + K - 1) x (SW + K - 1)`` patch of coefficients for a
subset of SH rows by SW columns.
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np

from fullfield.analysis.dic.threads import worth_threads
from fullfield.analysis.errors import ArgumentError

__all__ = ["KERNELS", "derivative_polynomials", "kernel_id", "n_taps", "prefilter", "prefilter_axis",
           "reference_gradient", "weight_polynomials"]

#: Interpolant names -> (id used inside the numba kernels, taps, prefilter poles).
KERNELS: dict[str, tuple[int, int, tuple[float, ...]]] = {
    "bspline3": (0, 4, (math.sqrt(3.0) - 2.0,)),
    "omoms3": (1, 4, ((-13.0 + math.sqrt(105.0)) / 8.0,)),
    "bspline5": (2, 6, (-0.43057534709997379, -0.043096288203264653)),
    "bspline7": (3, 8, (-0.53528043079643816554, -0.12255461519232669052, -0.0091486948096082769286)),
}


def kernel_id(name: str) -> int:
    """Numeric id of an interpolant name (for the numba kernels).

    Parameters
    ----------
    name : str
        Interpolant name, a key of :data:`KERNELS` (``"bspline3"``, ``"omoms3"``,
        ``"bspline5"`` or ``"bspline7"``).

    Returns
    -------
    int
        The kernels' id of the interpolant (the first entry of its :data:`KERNELS` row).

    Raises
    ------
    ArgumentError
        For a name that is not a key of :data:`KERNELS`.
    """
    if name not in KERNELS:
        raise ArgumentError(f"unknown interpolant {name!r}; choose one of {sorted(KERNELS)}")
    return KERNELS[name][0]


def n_taps(name: str) -> int:
    """Number of taps ``K`` of an interpolant; taps sit at offsets ``-(K//2 - 1) .. K//2``.

    Parameters
    ----------
    name : str
        Interpolant name, a key of :data:`KERNELS`.

    Returns
    -------
    int
        ``K``: 4 (cubic), 6 (quintic) or 8 (septic).
    """
    kernel_id(name)
    return KERNELS[name][1]


@numba.njit(cache=True, inline="always")
def _bspline3(x: float) -> float:
    a = abs(x)
    if a < 1.0:
        return 2.0 / 3.0 - a * a + 0.5 * a * a * a
    if a < 2.0:
        b = 2.0 - a
        return b * b * b / 6.0
    return 0.0


@numba.njit(cache=True, inline="always")
def _omoms3(x: float) -> float:
    # beta3 + beta3'' / 42 (a C0 kernel of approximation order 4 with minimal constant)
    a = abs(x)
    if a < 1.0:
        return 2.0 / 3.0 - a * a + 0.5 * a * a * a + (3.0 * a - 2.0) / 42.0
    if a < 2.0:
        b = 2.0 - a
        return b * b * b / 6.0 + b / 42.0
    return 0.0


@numba.njit(cache=True, inline="always")
def _bspline5(x: float) -> float:
    a = abs(x)
    if a < 1.0:
        a2 = a * a
        return 11.0 / 20.0 - a2 / 2.0 + a2 * a2 / 4.0 - a2 * a2 * a / 12.0
    if a < 2.0:
        a2 = a * a
        return (17.0 / 40.0 + 5.0 * a / 8.0 - 7.0 * a2 / 4.0 + 5.0 * a2 * a / 4.0
                - 3.0 * a2 * a2 / 8.0 + a2 * a2 * a / 24.0)
    if a < 3.0:
        b = 3.0 - a
        b2 = b * b
        return b2 * b2 * b / 120.0
    return 0.0


@numba.njit(cache=True, inline="always")
def _bspline7(x: float) -> float:
    # truncated-power form, (1/7!) sum_k (-1)^k C(8, k) (4 - |x| - k)_+^7: its terms stay
    # below ~230, so float64 keeps ~1e-13 of the kernel's value
    a = abs(x)
    if a >= 4.0:
        return 0.0
    s = 0.0
    binom = 1.0
    for k in range(8):
        y = 4.0 - a - k
        if y <= 0.0:
            break
        y2 = y * y
        s += binom * y2 * y2 * y2 * y
        binom *= -(8.0 - k) / (k + 1.0)
    return s / 5040.0


@numba.njit(cache=True)
def weights(kind: int, t: float, out: np.ndarray) -> None:
    """Tap weights for the fractional offset ``t`` in [0, 1): ``out[j] = phi(t - j + left)``.

    ``left = K//2 - 1`` is the number of taps before the integer position.

    Parameters
    ----------
    kind : int
        The interpolant's id (`kernel_id`).
    t : float
        The fractional offset, in [0, 1) px.
    out : ndarray (K,), float32 or float64
        Written with the K tap weights.
    """
    if kind == 0:
        for j in range(4):
            out[j] = _bspline3(t - (j - 1))
    elif kind == 1:
        for j in range(4):
            out[j] = _omoms3(t - (j - 1))
    elif kind == 2:
        for j in range(6):
            out[j] = _bspline5(t - (j - 2))
    else:
        for j in range(8):
            out[j] = _bspline7(t - (j - 3))


def weight_polynomials(name: str) -> np.ndarray:
    """Tap weights as polynomials of the fractional offset, for branch-free evaluation.

    Fitted once per interpolant (a least-squares fit costs more than a small track call); the
    caller gets its own copy.

    Parameters
    ----------
    name : str
        One of :data:`KERNELS`.

    Returns
    -------
    ndarray, shape (K, D), float64
        ``weights(t)[j] = sum_m P[j, m] t**m`` for ``t`` in [0, 1) (each kernel is one
        polynomial piece per tap over that interval; D = degree + 1).
    """
    return _fitted_weight_polynomials(name).copy()


@functools.cache
def _fitted_weight_polynomials(name: str) -> np.ndarray:
    kind = kernel_id(name)
    K = KERNELS[name][1]
    degree = 3 if K == 4 else K - 1
    # Chebyshev-spaced samples and a least-squares fit: exact up to rounding (~1e-15)
    t = 0.5 - 0.5 * np.cos(np.pi * (np.arange(4 * degree) + 0.5) / (4 * degree))
    w = np.empty((t.size, K))
    for i, ti in enumerate(t):
        weights(kind, float(ti), w[i])
    vander = t[:, None] ** np.arange(degree + 1)[None, :]
    coeffs, *_ = np.linalg.lstsq(vander, w, rcond=None)
    return np.ascontiguousarray(coeffs.T)


def derivative_polynomials(wpoly: np.ndarray) -> np.ndarray:
    """The tap weights' derivatives with respect to the fractional offset, as polynomials.

    Parameters
    ----------
    wpoly : ndarray (K, D), float64
        Tap weights as polynomials of the offset (:func:`weight_polynomials`).

    Returns
    -------
    ndarray (K, D), float64
        ``d weights(t)[j] / dt = sum_m P[j, m] t**m`` (the last column zero), per px: with
        them the interpolant's derivative along the axis comes from the same taps.
    """
    K, D = wpoly.shape
    out = np.zeros((K, D))
    out[:, :D - 1] = wpoly[:, 1:] * np.arange(1, D)[None, :]
    return out


@numba.njit(cache=True, fastmath={"nsz", "contract"})
def _filter_axis0(x: np.ndarray, poles: np.ndarray, gain: float, tol: float) -> None:
    """In-place prefilter of every column of x (N, M) along axis 0, vectorised over columns."""
    n, m = x.shape
    for k in range(n):
        for j in range(m):
            x[k, j] *= gain
    if n == 1:
        return
    s = np.empty(m)
    for z in poles:
        horizon = min(n, int(math.ceil(math.log(tol) / math.log(abs(z)))))
        for j in range(m):
            s[j] = x[0, j]
        zn = z
        for k in range(1, horizon):
            for j in range(m):
                s[j] += zn * x[k, j]
            zn *= z
        for j in range(m):
            x[0, j] = s[j]
        for k in range(1, n):
            for j in range(m):
                x[k, j] += z * x[k - 1, j]
        a = z / (z * z - 1.0)
        for j in range(m):
            x[n - 1, j] = a * (x[n - 1, j] + z * x[n - 2, j])
        for k in range(n - 2, -1, -1):
            for j in range(m):
                x[k, j] = z * (x[k + 1, j] - x[k, j])


@numba.njit(cache=True)
def _transpose(src: np.ndarray, dst: np.ndarray) -> None:
    """dst[c, r] = src[r, c], in 16 x 16 tiles (both sides stay in cache)."""
    h, w = src.shape
    for rb in range(0, h, 16):
        for cb in range(0, w, 16):
            # contiguous writes; strided reads (long power-of-two strides on the write side
            # alias in the cache and measured 4x slower)
            for c in range(cb, min(cb + 16, w)):
                for r in range(rb, min(rb + 16, h)):
                    dst[c, r] = src[r, c]


@numba.njit(cache=True, parallel=True)
def _prefilter_parallel(frames, out, poles, gain, work_t, work_u):
    for f in numba.prange(frames.shape[0]):
        _prefilter_frame(frames, out, f, poles, gain, work_t, work_u)


@numba.njit(cache=True)
def _prefilter_serial(frames, out, poles, gain, work_t, work_u):
    for f in range(frames.shape[0]):
        _prefilter_frame(frames, out, f, poles, gain, work_t, work_u)


@numba.njit(cache=True)
def _prefilter_frame(frames, out, f, poles, gain, work_t, work_u):
    """Frame f's coefficients into out[f] (work buffers from the caller: fresh large arrays per
    frame cost page faults)."""
    h, w = frames.shape[1:]
    tol = 1e-9
    # Each recursion runs down axis 0 with whole rows as vectors (one line's recursion is a
    # serial chain; many lines side by side is what makes it fast): the row direction on the
    # transposed frame, then the column direction. float64 work (the recursions amplify
    # rounding), float32 coefficients out.
    t = work_t[f]
    _transpose(frames[f], t)
    _filter_axis0(t, poles, gain, tol)
    u = work_u[f]
    _transpose(t, u)
    _filter_axis0(u, poles, gain, tol)
    for r in range(h):
        for c in range(w):
            out[f, r, c] = u[r, c]


def _poles_and_gain(interpolant: str) -> tuple[np.ndarray, float]:
    """The prefilter's poles (a new array) and its gain ``prod (1 - z)(1 - 1/z)``."""
    poles = np.array(KERNELS[interpolant][2])
    return poles, _gain(interpolant)


@functools.cache
def _gain(interpolant: str) -> float:
    """The gain of `interpolant`'s prefilter (computed once)."""
    return float(np.prod([(1.0 - z) * (1.0 - 1.0 / z) for z in KERNELS[interpolant][2]]))


def prefilter(frames: np.ndarray, interpolant: str = "bspline7", out: np.ndarray | None = None,
              work: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Interpolation coefficients of each frame.

    Parameters
    ----------
    frames : ndarray, shape (m, height, width)
        Intensities (any real dtype).
    interpolant : str
        One of :data:`KERNELS`.
    out : ndarray, shape (m, height, width), float32 or float64, optional
        Where to write the coefficients (float32 when omitted).
    work : (ndarray (>= m, width, height), ndarray (>= m, height, width)), float64, optional
        Scratch buffers, to reuse across calls (allocated when omitted).

    Returns
    -------
    ndarray, shape (m, height, width)
        Coefficients ``c`` such that the interpolant passes through every pixel value.
    """
    frames = np.asarray(frames)
    if frames.ndim != 3:
        raise ArgumentError(f"prefilter: frames must have shape (m, height, width), got {frames.shape}")
    kernel_id(interpolant)
    poles, gain = _poles_and_gain(interpolant)
    m, h, w = frames.shape
    if out is None:
        out = np.empty(frames.shape, dtype=np.float32)
    if work is None or work[0].shape[0] < m or work[0].shape[1:] != (w, h) or work[1].shape[1:] != (h, w):
        work = (np.empty((m, w, h)), np.empty((m, h, w)))
    # about 4 ns per pixel on one thread (6 on frames beyond the cache); a task per frame
    if worth_threads(4e-9 * frames.size, tasks=m):
        _prefilter_parallel(frames, out, poles, gain, work[0], work[1])
    else:
        _prefilter_serial(frames, out, poles, gain, work[0], work[1])
    return out


def prefilter_axis(image: np.ndarray, interpolant: str, axis: int, across: tuple[int, int] | None = None
                   ) -> np.ndarray:
    """Interpolation coefficients of an image along one axis only.

    Along that axis the interpolant passes through every pixel; across it the coefficients
    are the pixels themselves, so a sample at a fractional offset along the axis and an
    integer position across it takes ``K`` taps (what 1-D tracking along an image axis reads).

    Parameters
    ----------
    image : ndarray (height, width)
        Intensities (any real dtype).
    interpolant : str
        One of :data:`KERNELS`.
    axis : {0, 1}
        0: along the columns (down the rows, y); 1: along the rows (x).
    across : (start, stop), optional
        Only these columns (axis 0) or rows (axis 1), half-open: each line is filtered on its
        own, so each value is the same to the bit as the whole image's.

    Returns
    -------
    ndarray (height, width), float32
        The coefficients (prefiltered in float64); ``(height, stop - start)`` or
        ``(stop - start, width)`` with `across`.
    """
    kernel_id(interpolant)
    if axis not in (0, 1):
        raise ArgumentError(f"prefilter_axis: axis must be 0 (y) or 1 (x), got {axis!r}")
    poles, gain = _poles_and_gain(interpolant)
    img = np.asarray(image)
    if img.ndim != 2:
        raise ArgumentError(f"prefilter_axis: image must have shape (height, width), got {img.shape}")
    start, stop = (0, img.shape[1 - axis]) if across is None else (int(v) for v in across)
    if not 0 <= start < stop <= img.shape[1 - axis]:
        raise ArgumentError(f"prefilter_axis: across {across!r} is not a range [start, stop) of the image's "
                            f"{img.shape[1 - axis]} {'columns' if axis == 0 else 'rows'}")
    # one converted copy, filtered in place (a second copy measured dearer than the filter)
    work = np.array(img[:, start:stop] if axis == 0 else img[start:stop].T, dtype=np.float64, order="C")
    _filter_axis0(work, poles, gain, 1e-9)
    return np.ascontiguousarray(work if axis == 0 else work.T, dtype=np.float32)


def reference_gradient(image: np.ndarray, window: tuple[int, int, int, int] | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Gradient of an image's quintic B-spline interpolant at every pixel (or those of a window).

    The quintic spline's derivative is smooth and accurate (approximation order 6), so the
    reference subsets' steepest-descent images are good whichever interpolant tracks.

    At a pixel the interpolant equals the pixel, so along x it is the image itself there: the
    derivative down y takes the coefficients of each column alone (prefiltered down it), the
    one along x those of each row alone. A window needs only its own columns and rows, and each
    value is the same to the bit as the whole image's. A non-finite pixel spreads to ``gy`` of
    its column and ``gx`` of its row.

    Parameters
    ----------
    image : ndarray, shape (height, width)
        Intensities.
    window : (row0, row1, col0, col1), optional
        Only these rows and columns (half-open), e.g. those a run's subsets cover.

    Returns
    -------
    gy, gx : ndarray, shape (height, width) or (row1 - row0, col1 - col0), float64
        Derivatives along rows (down) and columns (right), intensity per px.
    """
    img = np.asarray(image)
    if img.ndim != 2:
        raise ArgumentError(f"reference_gradient: image must have shape (height, width), got {img.shape}")
    h, w = img.shape
    r0, r1, c0, c1 = (0, h, 0, w) if window is None else (int(v) for v in window)
    if not (0 <= r0 < r1 <= h and 0 <= c0 < c1 <= w):
        raise ArgumentError(f"reference_gradient: window {window!r} is not rows [r0, r1) and columns [c0, c1) "
                            f"within the {h} x {w} image")
    poles, gain = _poles_and_gain("bspline5")
    # the taps reach 2 px beyond the window along each derivative (mirrored at the image's edges)
    return _axis_gradients(np.ascontiguousarray(img, dtype=np.float64), poles, gain, r0, r1, c0, c1)


@numba.njit(cache=True)
def _axis_gradients(img, poles, gain, r0, r1, c0, c1):
    """gy and gx of img's rows r0 .. r1 - 1 and columns c0 .. c1 - 1, each from its 1-D coefficients."""
    h, w = img.shape
    nr, nc = r1 - r0, c1 - c0
    # down the window's columns, whole (the columns side by side: the recursion's vectors)
    cols = np.empty((h, nc))
    for r in range(h):
        for c in range(nc):
            cols[r, c] = img[r, c0 + c]
    gy = _derivative_down(cols, r0, nr, poles, gain)
    # along the window's rows, whole: transposed, each row a column
    rows = np.empty((w, nr))
    _transpose(img[r0:r1], rows)
    gx = np.empty((nr, nc))
    _transpose(_derivative_down(rows, c0, nc, poles, gain), gx)
    return gy, gx


@numba.njit(cache=True)
def _derivative_down(lines, start, count, poles, gain):
    """The quintic spline's derivative down each column of lines (n, m), at rows start ..
    start + count - 1: (count, m). The columns are prefiltered whole, in place."""
    n, m = lines.shape
    _filter_axis0(lines, poles, gain, 1e-9)
    d = _D5
    out = np.empty((count, m))
    for r in range(count):
        at = start + r
        inner = 2 <= at < n - 2
        for c in range(m):
            a = 0.0
            for j in range(5):
                a += d[j] * lines[at + j - 2 if inner else _mirror(at + j - 2, n), c]
            out[r, c] = a
    return out


@numba.njit(cache=True, inline="always")
def _mirror(i: int, n: int) -> int:
    """Index i reflected into [0, n) about the end pixels (scipy.ndimage's "mirror")."""
    if n == 1:
        return 0
    period = 2 * (n - 1)
    i = abs(i) % period
    return period - i if i >= n else i


# phi'(-j), j = -2 .. 2, of the quintic B-spline
_D5 = np.array([-1.0 / 24.0, -5.0 / 12.0, 0.0, 5.0 / 12.0, 1.0 / 24.0])
