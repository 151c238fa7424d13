"""Speckle patterns and their exact, pixel-integrated rendering.

A pattern is a jittered grid of dark Gaussian speckles (like the ``speckle-pattern`` package
used in the paper's experiment). The renderer integrates each speckle over every pixel's area
with erf differences, so the image is an exact, smooth function of the speckle positions: a
shift of 0.01 px changes it exactly as the continuous pattern would (nothing is rounded to a
grid of sub-pixel positions, unlike an image warp).

Conventions
-----------
- Pixel ``(r, c)`` is centred on the coordinates ``(r, c)`` and covers
  ``[r - 0.5, r + 0.5] x [c - 0.5, c + 0.5]``; coordinates are ``(row, col)`` in px, rows down.
- A speckle ``k`` is the Gaussian ``a_k exp(-|x - x_k|^2 / (2 sigma_k^2))``; its density in a
  pixel is the Gaussian's integral over the pixel's area (pixel area 1 px^2), so the total
  density of a speckle wholly inside the image is ``2 pi sigma_k^2 a_k``.
- The image is ``background * (1 - contrast * (1 - exp(-D)))`` where ``D`` is the summed density
  (a smooth saturation: overlapping speckles never go below black), so intensities lie in
  ``[background * (1 - contrast), background]``.
- ``speckle_size`` is the speckle's diameter in px, measured as the full width at half maximum
  of its Gaussian: ``sigma = speckle_size / (2 sqrt(2 ln 2)) = speckle_size / 2.3548``.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import erfcx

from fullfield.drivers.errors import ArgumentError

__all__ = ["SpecklePattern", "make_pattern", "render", "render_density", "FWHM_PER_SIGMA"]

#: Ratio of a Gaussian's full width at half maximum to its standard deviation.
FWHM_PER_SIGMA = 2.0 * math.sqrt(2.0 * math.log(2.0))

# Half-width of a speckle's rendering window in sigmas: the Gaussian's tail beyond it is below
# exp(-18) = 1.5e-8 of the peak, so moving a speckle across a window boundary changes nothing
# measurable (a 1e-4 px shift test sees ~1e-8 relative, far below the signal).
_WINDOW_SIGMAS = 6.0


@dataclass(frozen=True)
class SpecklePattern:
    """A set of Gaussian speckles in the reference image.

    Attributes
    ----------
    centres : ndarray, shape (n, 2), float64
        Speckle centres ``(row, col)`` in px, in the reference (undeformed) image.
    sigmas : ndarray, shape (n,), float64
        Standard deviation of each speckle's Gaussian in px (FWHM = 2.3548 sigma).
    amplitudes : ndarray, shape (n,), float64
        Peak density of each speckle (dimensionless; 1.5 makes a speckle's core
        ``1 - exp(-1.5) = 78 %`` dark before ``contrast`` scales it).
    """

    centres: np.ndarray
    sigmas: np.ndarray
    amplitudes: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=np.float64)
        s = np.asarray(self.sigmas, dtype=np.float64)
        a = np.asarray(self.amplitudes, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 2:
            raise ArgumentError(f"SpecklePattern.centres must have shape (n, 2), got {c.shape}")
        n = c.shape[0]
        if s.shape != (n,) or a.shape != (n,):
            raise ArgumentError(
                f"SpecklePattern: sigmas {s.shape} and amplitudes {a.shape} must both be ({n},)"
            )
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(s)) and np.all(np.isfinite(a))):
            raise ArgumentError("SpecklePattern: centres, sigmas and amplitudes must be finite")
        if n and np.min(s) <= 0.0:
            raise ArgumentError("SpecklePattern: every sigma must be > 0 px")
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "sigmas", s)
        object.__setattr__(self, "amplitudes", a)

    @property
    def n(self) -> int:
        """Number of speckles."""
        return int(self.centres.shape[0])


def make_pattern(
    height_px: float,
    width_px: float,
    grid_step: float = 6.0,
    speckle_size: float = 3.5,
    randomness: float = 0.35,
    size_variation: float = 0.2,
    rng: np.random.Generator | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
    amplitude: float = 1.5,
) -> SpecklePattern:
    """Make a jittered-grid speckle pattern covering a rectangle.

    Parameters
    ----------
    height_px, width_px : float
        Size in px of the rectangle to cover, whose top-left corner is ``origin``. The grid
        extends two steps beyond every side, so that content moving into view is speckled too.
    grid_step : float
        Distance in px between neighbouring grid nodes (one speckle per node).
    speckle_size : float
        Mean speckle diameter in px, as the FWHM of its Gaussian (sigma = size / 2.3548).
    randomness : float
        Position jitter: each centre moves from its node by a uniform random offset in
        ``[-randomness, +randomness] * grid_step`` along each axis (0 gives a regular grid).
    size_variation : float
        Relative diameter spread: diameter = ``speckle_size * (1 + size_variation * u)``,
        ``u`` uniform in ``[-1, 1]``; must be in ``[0, 1)``.
    rng : numpy.random.Generator
        Seeded generator (required for repeatability; ``default_rng(0)`` when omitted).
    origin : (float, float)
        ``(row, col)`` in px of the rectangle's top-left corner.
    amplitude : float
        Peak density of every speckle (see :class:`SpecklePattern`).

    Returns
    -------
    SpecklePattern
        The speckles, ``n`` of them, in row-major grid order.
    """
    for name, value in (("height_px", height_px), ("width_px", width_px), ("grid_step", grid_step),
                        ("speckle_size", speckle_size), ("amplitude", amplitude)):
        if not (np.isfinite(value) and value > 0):
            raise ArgumentError(f"make_pattern: {name} must be a finite number > 0, got {value!r}")
    if not (0.0 <= randomness <= 1.0):
        raise ArgumentError(f"make_pattern: randomness must be in [0, 1], got {randomness!r}")
    if not (0.0 <= size_variation < 1.0):
        raise ArgumentError(f"make_pattern: size_variation must be in [0, 1), got {size_variation!r}")
    if rng is None:
        rng = np.random.default_rng(0)
    rows = origin[0] + grid_step * np.arange(-2, int(np.ceil(height_px / grid_step)) + 3)
    cols = origin[1] + grid_step * np.arange(-2, int(np.ceil(width_px / grid_step)) + 3)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    centres = np.stack([rr.ravel(), cc.ravel()], axis=1)
    n = centres.shape[0]
    centres = centres + rng.uniform(-randomness, randomness, size=(n, 2)) * grid_step
    diameters = speckle_size * (1.0 + size_variation * rng.uniform(-1.0, 1.0, size=n))
    return SpecklePattern(centres, diameters / FWHM_PER_SIGMA, np.full(n, float(amplitude)))


def _erfcx_pieces(n_pieces: int = 13, degree: int = 12) -> np.ndarray:
    """Coefficients of erfcx(x) = exp(x^2) erfc(x) on the pieces [k/2, (k+1)/2] of [0, 6.5], (n_pieces + 1, 13).

    Row k: the power series in ``t = x - (k/2 + 1/4)``, a Chebyshev fit to scipy's erfcx on 48
    nodes, within 4e-15 of it relative; the last row is zero (beyond 6.5 erfc is below 4e-20).
    """
    nodes = np.cos(np.pi * (np.arange(48) + 0.5) / 48)
    table = np.zeros((n_pieces + 1, degree + 1))
    for k in range(n_pieces):
        cheb = np.polynomial.chebyshev.chebfit(nodes, erfcx((k + 0.5 + nodes / 2) / 2), degree)
        table[k] = np.polynomial.chebyshev.cheb2poly(cheb) * 4.0 ** np.arange(degree + 1)
    return table


# Why not numba's math.erf: its series and continued fraction take 20-30 ns a call, and a frame
# needs 50 000 calls; this takes half of that (checked against scipy's erf in tests/sim).
_ERFCX = _erfcx_pieces()


@numba.njit(cache=True, nogil=True, inline="always", fastmath={"contract"})
def _erf_from_gaussian(u, gauss, table):
    """erf(u) given ``gauss = exp(-u^2)``: ``1 - gauss erfcx(|u|)``, with the sign of u."""
    x = abs(u)
    k = min(int(x * 2.0), table.shape[0] - 1)
    t = x - (k * 0.5 + 0.25)
    c = table[k]
    # Horner unrolled: constant indices, no bounds arithmetic in the chain
    a = c[12]
    a = a * t + c[11]
    a = a * t + c[10]
    a = a * t + c[9]
    a = a * t + c[8]
    a = a * t + c[7]
    a = a * t + c[6]
    a = a * t + c[5]
    a = a * t + c[4]
    a = a * t + c[3]
    a = a * t + c[2]
    a = a * t + c[1]
    a = a * t + c[0]
    tail = gauss * a
    return 1.0 - tail if u >= 0.0 else tail - 1.0


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _erf_diffs(centre: float, sigma: float, lo: int, n: int, out: np.ndarray, table: np.ndarray) -> None:
    """Integral of exp(-(x - centre)^2 / (2 sigma^2)) over [k - 0.5, k + 0.5], k = lo..lo+n-1.

    The pixel boundaries are equally spaced (by ``d`` in the erf's argument u), so their
    Gaussian factors follow ``exp(-(u + d)^2) = exp(-u^2) exp(-2 u d - d^2)``, the second
    factor multiplied by ``exp(-2 d^2)`` at each step: three exps a profile, not one a
    boundary. Within 3e-14 of scipy's erf differences (the products' rounding over a window).
    """
    inv = 1.0 / (math.sqrt(2.0) * sigma)
    scale = sigma * math.sqrt(math.pi / 2.0)
    u = (lo - 0.5 - centre) * inv
    gauss = math.exp(-u * u)
    step = math.exp(-2.0 * u * inv - inv * inv)
    ratio = math.exp(-2.0 * inv * inv)
    prev = _erf_from_gaussian(u, gauss, table)
    for i in range(n):
        gauss *= step
        step *= ratio
        nxt = _erf_from_gaussian((lo + i + 0.5 - centre) * inv, gauss, table)
        out[i] = scale * (nxt - prev)
        prev = nxt


@numba.njit(cache=True, nogil=True)
def _windows(pos, sigmas, h, w, win_sigmas):
    """Each speckle's window, clipped to the image: first and last rows and columns, (n,) int64 each."""
    n = pos.shape[0]
    r0 = np.empty(n, dtype=np.int64)
    r1 = np.empty(n, dtype=np.int64)
    c0 = np.empty(n, dtype=np.int64)
    c1 = np.empty(n, dtype=np.int64)
    for k in range(n):
        half = int(math.ceil(win_sigmas * sigmas[k])) + 1
        ir = int(math.floor(pos[k, 0] + 0.5))
        ic = int(math.floor(pos[k, 1] + 0.5))
        r0[k] = max(ir - half, 0)
        r1[k] = min(ir + half, h - 1)
        c0[k] = max(ic - half, 0)
        c1[k] = min(ic + half, w - 1)
    return r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def _profiles(k, pos, sigmas, amps, r0, r1, c0, c1, gy, gx, table):
    """Speckle k's pixel-integrated profiles down its rows (times its amplitude) and along its columns."""
    if r1[k] >= r0[k] and c1[k] >= c0[k]:
        _erf_diffs(pos[k, 0], sigmas[k], r0[k], r1[k] - r0[k] + 1, gy[k], table)
        _erf_diffs(pos[k, 1], sigmas[k], c0[k], c1[k] - c0[k] + 1, gx[k], table)
        for i in range(r1[k] - r0[k] + 1):
            gy[k, i] *= amps[k]


@numba.njit(cache=True, nogil=True)
def _accumulate(lo, hi, r0, r1, c0, c1, gy, gx, out):
    """Add every speckle's separable window to rows lo..hi of `out`, speckle by speckle in order."""
    for k in range(r0.size):
        a = max(r0[k], lo)
        b = min(r1[k], hi)
        if b < a or c1[k] < c0[k]:
            continue
        width = c1[k] - c0[k] + 1
        gxk = gx[k, :width]
        for r in range(a, b + 1):
            wy = gy[k, r - r0[k]]
            # slices indexed from 0: no negative-index checks, so the loop vectorises
            row = out[r, c0[k]:c0[k] + width]
            for j in range(width):
                row[j] += wy * gxk[j]


@numba.njit(cache=True, parallel=True)
def _density_kernel(pos, sigmas, amps, win_sigmas, table, out, gy, gx, n_threads):
    # A parallel pass computing the 1-D pixel-integrated profiles (the costly erf part), then a
    # parallel accumulation over bands of rows, so that no two threads write the same pixel.
    h, w = out.shape
    r0, r1, c0, c1 = _windows(pos, sigmas, h, w, win_sigmas)
    for k in numba.prange(pos.shape[0]):
        _profiles(k, pos, sigmas, amps, r0, r1, c0, c1, gy, gx, table)
    out[:] = 0.0
    nb = min(h, 4 * n_threads)
    band = (h + nb - 1) // nb
    for bi in numba.prange(nb):
        _accumulate(bi * band, min(bi * band + band, h) - 1, r0, r1, c0, c1, gy, gx, out)
    return out


@numba.njit(cache=True, nogil=True)
def _density_serial(pos, sigmas, amps, win_sigmas, table, out, gy, gx):
    # `_density_kernel` on the calling thread, without the GIL, for callers rendering several frames
    # at once on threads of their own (numba's default threading layer must not be entered from two
    # threads at the same time); the sums run in the same order, so the image is the same to the bit.
    # It writes into the caller's arrays: fresh memory for every frame costs page faults, which the
    # kernel serialises between threads.
    h, w = out.shape
    r0, r1, c0, c1 = _windows(pos, sigmas, h, w, win_sigmas)
    for k in range(pos.shape[0]):
        _profiles(k, pos, sigmas, amps, r0, r1, c0, c1, gy, gx, table)
    out[:] = 0.0
    _accumulate(0, h - 1, r0, r1, c0, c1, gy, gx, out)
    return out


# Each calling thread's profile scratch for the density kernels, kept between calls.
_SCRATCH = threading.local()


def _profile_scratch(n: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Two (n, width) float64 arrays of this thread's, reused while n and width stay the same."""
    gy, gx = getattr(_SCRATCH, "arrays", (None, None))
    if gy is None or gy.shape != (n, width):
        gy, gx = np.empty((n, width)), np.empty((n, width))
        _SCRATCH.arrays = (gy, gx)
    return gy, gx


def _positions(pattern: SpecklePattern, shift) -> np.ndarray:
    """Speckle centres after the shift, (n, 2) float64 px."""
    if shift is None:
        return pattern.centres
    s = np.asarray(shift, dtype=np.float64)
    if s.shape == (2,):
        return pattern.centres + s[None, :]
    if s.shape == (pattern.n, 2):
        return pattern.centres + s
    raise ArgumentError(
        f"render: shift must be None, (2,) or ({pattern.n}, 2) (dy, dx) px, got shape {s.shape}"
    )


def _shape(shape) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise ArgumentError(f"render: shape must be (height, width) in px, got {shape!r}") from None
    if h < 1 or w < 1:
        raise ArgumentError(f"render: shape must be positive, got {shape!r}")
    return h, w


def render_density(pattern: SpecklePattern, shape: tuple[int, int], shift=None,
                   parallel: bool = True, out: np.ndarray | None = None) -> np.ndarray:
    """Summed pixel-integrated speckle density (the linear part of :func:`render`).

    Parameters
    ----------
    pattern : SpecklePattern
        The speckles.
    shape : (int, int)
        Image ``(height, width)`` in px.
    shift : None, array_like (2,) or (n, 2)
        Displacement ``(dy, dx)`` in px, of all speckles or of each one.
    parallel : bool
        Spread the work on numba's threads (default); False renders on the calling thread
        only, without holding the GIL, for callers that render frames on threads of their own.
        Both give the same image to the last bit.
    out : numpy.ndarray, shape (height, width), float64, optional
        Where to write the density, instead of a new array.

    Returns
    -------
    ndarray, shape (height, width), float64
        Density ``D``; a speckle wholly inside contributes ``2 pi sigma^2 a`` to its sum.
    """
    h, w = _shape(shape)
    pos = np.ascontiguousarray(_positions(pattern, shift))
    if not np.all(np.isfinite(pos)):
        raise ArgumentError("render: shift must be finite")
    if out is None:
        out = np.empty((h, w))
    elif out.shape != (h, w) or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ArgumentError(f"render_density: out must be a C-contiguous float64 ({h}, {w}) array")
    width = 2 * int(math.ceil(_WINDOW_SIGMAS * (np.max(pattern.sigmas) if pattern.n else 0.0))) + 3
    gy, gx = _profile_scratch(pattern.n, width)
    if parallel:
        return _density_kernel(pos, pattern.sigmas, pattern.amplitudes, _WINDOW_SIGMAS, _ERFCX, out, gy, gx,
                               numba.get_num_threads())
    return _density_serial(pos, pattern.sigmas, pattern.amplitudes, _WINDOW_SIGMAS, _ERFCX, out, gy, gx)


def _face_coverage(face, h: int, w: int) -> np.ndarray:
    """Fraction of each pixel's area between the face's top and bottom edge rows, (h, w)."""
    try:
        top, bottom = face
    except (TypeError, ValueError):
        raise ArgumentError("render: face must be (top_row, bottom_row), each a float or (width,)") from None
    top = np.broadcast_to(np.asarray(top, dtype=np.float64), (w,))
    bottom = np.broadcast_to(np.asarray(bottom, dtype=np.float64), (w,))
    if not (np.all(np.isfinite(top)) and np.all(np.isfinite(bottom))):
        raise ArgumentError("render: face edges must be finite")
    if np.any(bottom < top):
        raise ArgumentError("render: face bottom_row must be >= top_row in every column")
    r = np.arange(h, dtype=np.float64)[:, None]
    return np.clip(np.minimum(r + 0.5, bottom[None, :]) - np.maximum(r - 0.5, top[None, :]), 0.0, 1.0)


def render(
    pattern: SpecklePattern,
    shape: tuple[int, int],
    shift=None,
    background: float = 0.85,
    contrast: float = 0.7,
    face=None,
    dark: float = 0.05,
) -> np.ndarray:
    """Render the speckle pattern, each speckle moved by its displacement, exactly.

    Parameters
    ----------
    pattern : SpecklePattern
        The speckles (centres in the reference image).
    shape : (int, int)
        Image ``(height, width)`` in px.
    shift : None, array_like (2,) or (n, 2)
        Displacement ``(dy, dx)`` in px (positive down/right) of all speckles, or one per speckle.
    background : float
        Intensity of the bare surface, in ``(0, 1]``.
    contrast : float
        Darkness of a saturated speckle relative to the background, in ``[0, 1]``.
    face : None or (top_row, bottom_row)
        When given, only the beam's face is lit: the rows between ``top_row`` and ``bottom_row``
        (floats in px, or arrays (width,) of per-column edge rows, already displaced) show the
        speckle; the rest is ``dark``. Edge pixels are mixed by the covered fraction of their
        area (exact for edges that are horizontal within a pixel's width).
    dark : float
        Intensity off the face (only with ``face``).

    Returns
    -------
    ndarray, shape (height, width), float64
        Intensities in ``[0, 1]``: ``background * (1 - contrast * (1 - exp(-D)))`` on the face.
    """
    if not (0.0 < background <= 1.0):
        raise ArgumentError(f"render: background must be in (0, 1], got {background!r}")
    if not (0.0 <= contrast <= 1.0):
        raise ArgumentError(f"render: contrast must be in [0, 1], got {contrast!r}")
    density = render_density(pattern, shape, shift)
    img = background * (1.0 - contrast * (1.0 - np.exp(-density)))
    if face is not None:
        if not (0.0 <= dark <= 1.0):
            raise ArgumentError(f"render: dark must be in [0, 1], got {dark!r}")
        cov = _face_coverage(face, img.shape[0], img.shape[1])
        img = dark + cov * (img - dark)
    return img
