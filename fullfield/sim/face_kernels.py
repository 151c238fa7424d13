"""The numba kernels that draw the lit face onto a frame: its coverage of each pixel, and the lens's blur.

`sim.frames.FrameRenderer` calls them for every frame: `compose` for a level beam (the face's
rectangles and its notches' cuts, each pixel's coverage integrated exactly, blurred by the
lens's Gaussian when asked), `compose_tilted` for a tilted one (slanted edges, ends and
walls), and `blur` for the separable Gaussian blur of a whole frame (`psf_weights` gives its
taps). Coordinates are those of `sim.frames`: pixel centres at integers.
"""
from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["blur", "compose", "compose_tilted", "psf_weights"]


def psf_weights(sigma: float) -> np.ndarray:
    """Taps of the discrete Gaussian blur of `sigma` px, out to 4 sigma.

    Parameters
    ----------
    sigma : float
        Standard deviation of the Gaussian, px (> 0); the radius ``r`` is
        ``ceil(4 sigma)``, at least 1.

    Returns
    -------
    numpy.ndarray, shape (2 r + 1,), float64
        ``exp(-k^2 / (2 sigma^2))`` for k = -r .. r, normalised to sum to 1.
    """
    radius = max(1, int(np.ceil(4.0 * sigma)))
    k = np.arange(-radius, radius + 1, dtype=float)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    return w / w.sum()


@numba.njit(cache=True, nogil=True)
def blur(src, weights, tmp, out):
    """Separable convolution of `src` with `weights` along rows then columns, edges repeated.

    Each output sums its taps in the order of `weights`, so the result does not depend on how
    the loops run; they run tap by tap over whole rows, which the compiler vectorises.

    Parameters
    ----------
    src : numpy.ndarray, shape (height, width), float64
        The image to blur.
    weights : numpy.ndarray, shape (2 r + 1,), float64
        The taps, centre at index ``r`` (`psf_weights`); the same along rows and columns.
    tmp : numpy.ndarray, shape (height, width), float64
        Work array: overwritten with the rows' pass.
    out : numpy.ndarray, shape (height, width), float64
        Written with the blurred image (the columns' pass reads `tmp` only, so it may be `src`).
    """
    h, w = src.shape
    r = weights.size // 2
    padded = np.empty(w + 2 * r)
    for i in range(h):
        # The row with its end pixels repeated r times: the taps then read it without bounds tests.
        for j in range(r):
            padded[j] = src[i, 0]
            padded[w + r + j] = src[i, w - 1]
        for j in range(w):
            padded[r + j] = src[i, j]
        for j in range(w):
            tmp[i, j] = 0.0
        for k in range(2 * r + 1):
            wk = weights[k]
            for j in range(w):
                tmp[i, j] += wk * padded[j + k]
    for i in range(h):
        for j in range(w):
            out[i, j] = 0.0
        for k in range(-r, r + 1):
            ii = min(max(i + k, 0), h - 1)
            wk = weights[k + r]
            for j in range(w):
                out[i, j] += wk * tmp[ii, j]


@numba.njit(cache=True, nogil=True)
def _overlap(lo, hi, a, b):
    """Length of [lo, hi] inside [a, b]."""
    v = min(hi, b) - max(lo, a)
    return v if v > 0.0 else 0.0


@numba.njit(cache=True, nogil=True, inline="always")
def _ramp_of_step(u, sigma):
    """int_-inf^u Phi(v / sigma) dv: the integral of a step blurred by a Gaussian of std `sigma`."""
    z = u / sigma
    # beyond 8 std the Gaussian's tail (6e-16) is below float64's resolution of the result
    if z > 8.0:
        return u
    if z < -8.0:
        return 0.0
    return u * 0.5 * (1.0 + math.erf(z * 0.7071067811865476)) + sigma * 0.3989422804014327 * math.exp(-0.5 * z * z)


@numba.njit(cache=True, nogil=True)
def _covered(lo, hi, a, b, sigma):
    """How much of the pixel interval [lo, hi] the interval [a, b] covers, blurred first by a Gaussian.

    `sigma` 0: the plain overlap (`_overlap`); else the integral over [lo, hi] of the
    indicator of [a, b] convolved with a Gaussian of std `sigma` px (the lens blurs the scene,
    then the pixel integrates it).
    """
    if sigma == 0.0:
        return _overlap(lo, hi, a, b)
    return ((_ramp_of_step(hi - a, sigma) - _ramp_of_step(lo - a, sigma))
            - (_ramp_of_step(hi - b, sigma) - _ramp_of_step(lo - b, sigma)))


@numba.njit(cache=True, nogil=True)
def compose(density, background, contrast, top, bottom, ends, top_walls, bottom_walls,
            depth_top, depth_bottom, dark, out, sigma):
    """out = dark + coverage * (texture - dark), coverage the lit face's area in each pixel.

    The texture is `sim.speckle.render`'s, ``background (1 - contrast (1 - exp(-density)))``,
    computed here in the same pass. Notch i cuts ``depth_top[i]`` rows below the top edge
    between ``top_walls[i]`` and ``depth_bottom[i]`` above the bottom edge between
    ``bottom_walls[i]`` (the notches do not overlap, so their cuts add). `sigma` > 0: the
    coverage of the face blurred by a Gaussian of that std, px, before the pixels integrate it
    (`_covered`; the face and its cuts are rectangles, whose blur is the product of their
    sides' blurs); 0: the plain coverage.

    Parameters
    ----------
    density : numpy.ndarray, shape (height, width), float64
        Speckle density of each pixel (`sim.speckle.render_density`; zeros for a bare face,
        whose texture is then `background`).
    background : float
        The lit paint's intensity, fraction of full scale.
    contrast : float
        The speckles' darkness (``SpeckleConfig.contrast``).
    top, bottom : numpy.ndarray, shape (width,), float64
        Rows of the face's top and bottom edges at every column's centre (`FaceOutline`).
    ends : numpy.ndarray, shape (2,), float64
        Columns of the beam's left and right ends.
    top_walls, bottom_walls : numpy.ndarray, shape (n_notches, 2), float64
        Columns of each notch's two walls in its top and its bottom cut.
    depth_top, depth_bottom : numpy.ndarray, shape (n_notches,), float64
        Each notch's depth below the top edge and above the bottom edge, px (0: no cut there).
    dark : float
        Intensity of the screen behind the beam, fraction of full scale.
    out : numpy.ndarray, shape (height, width), float64
        Written with the image.
    sigma : float
        Std of the lens's Gaussian blur of the face, px (0: no blur).
    """
    h, w = density.shape
    n_notches = depth_top.size
    # The columns' covered fractions first, then the image row by row (as it lies in memory).
    f_beam = np.empty(w)
    f_top = np.zeros((n_notches, w))
    f_bot = np.zeros((n_notches, w))
    for c in range(w):
        lo, hi = c - 0.5, c + 0.5
        f_beam[c] = _covered(lo, hi, ends[0], ends[1], sigma)
        for i in range(n_notches):
            f_top[i, c] = _covered(lo, hi, top_walls[i, 0], top_walls[i, 1], sigma) if depth_top[i] > 0 else 0.0
            f_bot[i, c] = (_covered(lo, hi, bottom_walls[i, 0], bottom_walls[i, 1], sigma)
                           if depth_bottom[i] > 0 else 0.0)
    cover = np.empty(w)
    for r in range(h):
        rl, rh = r - 0.5, r + 0.5
        # The row's coverage in one branch-free sweep (a notch's term is exactly 0 off its walls),
        # then the texture only where the face is lit.
        for c in range(w):
            t, b = top[c], bottom[c]
            cover[c] = f_beam[c] * _covered(rl, rh, t, b, sigma)
        for i in range(n_notches):
            if depth_top[i] > 0:
                for c in range(w):
                    cover[c] -= f_top[i, c] * _covered(rl, rh, top[c], top[c] + depth_top[i], sigma)
            if depth_bottom[i] > 0:
                for c in range(w):
                    cover[c] -= f_bot[i, c] * _covered(rl, rh, bottom[c] - depth_bottom[i], bottom[c], sigma)
        for c in range(w):
            cov = cover[c]
            if cov > 0.0:
                texture = background * (1.0 - contrast * (1.0 - np.exp(-density[r, c])))
                out[r, c] = dark + cov * (texture - dark)
            else:
                out[r, c] = dark


@numba.njit(cache=True, nogil=True)
def _ramp_integral(u):
    """int_0^u clamp(v, 0, 1) dv."""
    if u <= 0.0:
        return 0.0
    if u < 1.0:
        return 0.5 * u * u
    return u - 0.5


@numba.njit(cache=True, nogil=True)
def _below(a, half_spread):
    """Mean over a column of clamp(a + s xi, 0, 1), xi in [-1/2, 1/2], |s| / 2 = `half_spread`.

    The fraction of a pixel's row interval below an edge line crossing the column (a: the
    pixel's lower boundary minus the edge's row at the column's centre): exact for a straight edge.
    """
    if half_spread < 1e-9:                 # level within 2e-9 rows per column: the midpoint is exact to 3e-10
        return min(max(a, 0.0), 1.0)
    lo = a - half_spread
    hi = a + half_spread
    if lo >= 1.0:
        return 1.0
    if hi <= 0.0:
        return 0.0
    if lo >= 0.0 and hi <= 1.0:
        return a
    return (_ramp_integral(hi) - _ramp_integral(lo)) / (2.0 * half_spread)


@numba.njit(cache=True, nogil=True)
def compose_tilted(density, background, contrast, top, bottom, half_spread, slope_cols, ends,
                   top_walls, bottom_walls, depth_top, depth_bottom, dark, out):
    """`compose` for a tilted beam: slanted edges (exact coverage), slanted ends and walls.

    `top` and `bottom` are the edges' rows at the column centres, their slope ``2 half_spread``
    rows per column in magnitude; `ends` and the walls are columns at row 0 of lines of
    `slope_cols` columns per row, evaluated at each pixel's mid row; the depths are per column.

    Parameters
    ----------
    density : numpy.ndarray, shape (height, width), float64
        Speckle density of each pixel, as for `compose`.
    background, contrast : float
        The lit paint's intensity (fraction of full scale) and the speckles' darkness, as for
        `compose`.
    top, bottom : numpy.ndarray, shape (width,), float64
        Rows of the face's top and bottom edges at every column's centre.
    half_spread : float
        Half the edges' slope in magnitude, rows per column (``|slope_rows| / 2``): how far an
        edge moves between a column's centre and its sides.
    slope_cols : float
        The ends' and walls' slope, columns per row.
    ends : numpy.ndarray, shape (2,), float64
        Columns of the beam's left and right ends at row 0 of their slanted lines.
    top_walls, bottom_walls : numpy.ndarray, shape (n_notches, 2), float64
        Columns of each notch's two walls in its top and its bottom cut, at row 0.
    depth_top, depth_bottom : numpy.ndarray, shape (n_notches,), float64
        Each notch's depth below the top edge and above the bottom edge, rows along a column
        (0: no cut there).
    dark : float
        Intensity of the screen behind the beam, fraction of full scale.
    out : numpy.ndarray, shape (height, width), float64
        Written with the image.
    """
    h, w = density.shape
    n_notches = depth_top.size
    for c in range(w):
        lo, hi = c - 0.5, c + 0.5
        t, b = top[c], bottom[c]
        for r in range(h):
            shift = slope_cols * r
            f_beam = _overlap(lo, hi, ends[0] + shift, ends[1] + shift)
            rh = r + 0.5
            cov = 0.0
            if f_beam > 0.0:
                below_t = _below(rh - t, half_spread)
                below_b = _below(rh - b, half_spread)
                cov = f_beam * (below_t - below_b)
                for i in range(n_notches):
                    if depth_top[i] > 0.0:
                        f = _overlap(lo, hi, top_walls[i, 0] + shift, top_walls[i, 1] + shift)
                        if f > 0.0:
                            cov -= f * (below_t - _below(rh - t - depth_top[i], half_spread))
                    if depth_bottom[i] > 0.0:
                        f = _overlap(lo, hi, bottom_walls[i, 0] + shift, bottom_walls[i, 1] + shift)
                        if f > 0.0:
                            cov -= f * (_below(rh - b + depth_bottom[i], half_spread) - below_b)
            if cov > 0.0:
                texture = background * (1.0 - contrast * (1.0 - np.exp(-density[r, c])))
                out[r, c] = dark + cov * (texture - dark)
            else:
                out[r, c] = dark
