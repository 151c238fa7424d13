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
from dataclasses import dataclass

import numba
import numpy as np

from drivers.errors import ArgumentError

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


@numba.njit(cache=True)
def _erf_diffs(centre: float, sigma: float, lo: int, n: int, out: np.ndarray) -> None:
    """Integral of exp(-(x - centre)^2 / (2 sigma^2)) over [k - 0.5, k + 0.5], k = lo..lo+n-1."""
    inv = 1.0 / (math.sqrt(2.0) * sigma)
    scale = sigma * math.sqrt(math.pi / 2.0)
    prev = math.erf((lo - 0.5 - centre) * inv)
    for i in range(n):
        nxt = math.erf((lo + i + 0.5 - centre) * inv)
        out[i] = scale * (nxt - prev)
        prev = nxt


@numba.njit(cache=True, parallel=True)
def _density_kernel(pos: np.ndarray, sigmas: np.ndarray, amps: np.ndarray,
                    h: int, w: int, win_sigmas: float, n_threads: int) -> np.ndarray:
    n = pos.shape[0]
    # Windows per speckle, clipped to the image; first a parallel pass computing the 1-D
    # pixel-integrated profiles (the costly erf part), then a parallel accumulation over bands
    # of rows, so that no two threads write the same pixel.
    hw = np.empty(n, dtype=np.int64)
    for k in range(n):
        hw[k] = int(math.ceil(win_sigmas * sigmas[k])) + 1
    maxw = 1
    for k in range(n):
        if 2 * hw[k] + 1 > maxw:
            maxw = 2 * hw[k] + 1
    r0 = np.empty(n, dtype=np.int64)
    r1 = np.empty(n, dtype=np.int64)
    c0 = np.empty(n, dtype=np.int64)
    c1 = np.empty(n, dtype=np.int64)
    gy = np.zeros((n, maxw))
    gx = np.zeros((n, maxw))
    for k in numba.prange(n):
        ir = int(math.floor(pos[k, 0] + 0.5))
        ic = int(math.floor(pos[k, 1] + 0.5))
        a = max(ir - hw[k], 0)
        b = min(ir + hw[k], h - 1)
        c = max(ic - hw[k], 0)
        d = min(ic + hw[k], w - 1)
        r0[k] = a
        r1[k] = b
        c0[k] = c
        c1[k] = d
        if b >= a and d >= c:
            _erf_diffs(pos[k, 0], sigmas[k], a, b - a + 1, gy[k])
            _erf_diffs(pos[k, 1], sigmas[k], c, d - c + 1, gx[k])
            for i in range(b - a + 1):
                gy[k, i] *= amps[k]
    out = np.zeros((h, w))
    nb = min(h, 4 * n_threads)
    band = (h + nb - 1) // nb
    for bi in numba.prange(nb):
        lo = bi * band
        hi = min(lo + band, h) - 1
        for k in range(n):
            a = max(r0[k], lo)
            b = min(r1[k], hi)
            if b < a or c1[k] < c0[k]:
                continue
            for r in range(a, b + 1):
                wy = gy[k, r - r0[k]]
                for j in range(c1[k] - c0[k] + 1):
                    out[r, c0[k] + j] += wy * gx[k, j]
    return out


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


def render_density(pattern: SpecklePattern, shape: tuple[int, int], shift=None) -> np.ndarray:
    """Summed pixel-integrated speckle density (the linear part of :func:`render`).

    Parameters
    ----------
    pattern : SpecklePattern
        The speckles.
    shape : (int, int)
        Image ``(height, width)`` in px.
    shift : None, array_like (2,) or (n, 2)
        Displacement ``(dy, dx)`` in px, of all speckles or of each one.

    Returns
    -------
    ndarray, shape (height, width), float64
        Density ``D``; a speckle wholly inside contributes ``2 pi sigma^2 a`` to its sum.
    """
    h, w = _shape(shape)
    pos = np.ascontiguousarray(_positions(pattern, shift))
    if not np.all(np.isfinite(pos)):
        raise ArgumentError("render: shift must be finite")
    return _density_kernel(pos, pattern.sigmas, pattern.amplitudes, h, w, _WINDOW_SIGMAS,
                           numba.get_num_threads())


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
