"""The virtual camera's frame written again in plain numpy: the check and the yardstick of `sim.frames`.

The same formulas as `sim.frames.FrameRenderer` (pixel-integrated Gaussian speckles, the face's
exact coverage, the optics' separable Gaussian blur with repeated edges, vignetting, shot and
read noise, rounding to digital numbers), each as whole-array numpy and scipy operations and
none of the compiled kernels. The tests compare the two frame by frame; `benchmarks/sim_render.py`
times the compiled renderer against this one in the same run. Only a level beam (no
``camera.tilt_deg``) is drawn here.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import correlate1d
from scipy.special import erf

from fullfield.drivers.errors import ArgumentError
from fullfield.sim.camera_model import vignetting_gain
from fullfield.sim.frames import FrameRenderer, psf_weights
from fullfield.sim.speckle import SpecklePattern

__all__ = ["plain_density", "plain_frame", "plain_image"]

#: Half-width of a speckle's window in sigmas, as in `sim.speckle`.
WINDOW_SIGMAS = 6.0


def plain_density(pattern: SpecklePattern, shape: tuple[int, int], shift: np.ndarray) -> np.ndarray:
    """Summed pixel-integrated speckle density, shape (height, width), float64.

    Parameters
    ----------
    pattern : SpecklePattern
        The speckles (reference centres, px).
    shape : (int, int)
        Image ``(height, width)`` px.
    shift : numpy.ndarray, shape (n, 2)
        Each speckle's displacement ``(dy, dx)`` px.

    Returns
    -------
    numpy.ndarray, shape (height, width), float64
        Each pixel's integral of the speckles' Gaussians times their amplitudes (each
        speckle cut off beyond its window, and at the image's edges).
    """
    h, w = shape
    pos = pattern.centres + shift
    half = np.ceil(WINDOW_SIGMAS * pattern.sigmas).astype(np.int64) + 1                 # (n,)
    offsets = np.arange(-int(half.max()), int(half.max()) + 1)                          # (m,)
    centre_px = np.floor(pos + 0.5).astype(np.int64)                                    # (n, 2)
    inv = 1.0 / (np.sqrt(2.0) * pattern.sigmas)[:, None]
    scale = (pattern.sigmas * np.sqrt(np.pi / 2.0))[:, None]

    def profile(axis: int, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel indices (n, m) along `axis` and each speckle's integral over them (0 off its window)."""
        idx = centre_px[:, axis, None] + offsets[None, :]
        centre = pos[:, axis, None]
        values = scale * (erf((idx + 0.5 - centre) * inv) - erf((idx - 0.5 - centre) * inv))
        inside = (np.abs(offsets)[None, :] <= half[:, None]) & (idx >= 0) & (idx < size)
        return np.clip(idx, 0, size - 1), np.where(inside, values, 0.0)

    rows, gy = profile(0, h)
    cols, gx = profile(1, w)
    gy = gy * pattern.amplitudes[:, None]
    flat = rows[:, :, None] * w + cols[:, None, :]                                       # (n, m, m)
    weights = gy[:, :, None] * gx[:, None, :]
    return np.bincount(flat.ravel(), weights.ravel(), minlength=h * w).reshape(h, w)


def _overlap(lo: np.ndarray, hi: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Length of [lo, hi] inside [a, b], elementwise (broadcast)."""
    return np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)


def plain_image(renderer: FrameRenderer, q: np.ndarray) -> np.ndarray:
    """The noise-free image for modal coordinates `q`, as `FrameRenderer.image` gives it.

    Parameters
    ----------
    renderer : FrameRenderer
        The camera and beam (a level beam: ``tilt_deg`` 0).
    q : numpy.ndarray, shape (n_modes,)
        Modal coordinates.

    Returns
    -------
    numpy.ndarray, shape (height, width), float64
        Intensities as fractions of the full well, blurred and vignetted, before the noise.

    Raises
    ------
    ArgumentError
        For a tilted beam.
    """
    s = renderer.settings
    if s.tilt_deg != 0.0:
        raise ArgumentError("plain_image draws a level beam only (camera.tilt_deg 0)")
    h, w = renderer.shape
    sp = renderer.lab.config.speckle
    density = plain_density(renderer.pattern, (h, w), renderer.speckle_shift(q))
    o = renderer.outline(q)
    r = np.arange(h, dtype=float)[:, None]
    c = np.arange(w, dtype=float)[None, :]
    cover = _overlap(c - 0.5, c + 0.5, o.ends[0], o.ends[1]) * _overlap(r - 0.5, r + 0.5, o.top, o.bottom)
    for i in range(o.depth_top.size):
        if o.depth_top[i] > 0:
            cover -= (_overlap(c - 0.5, c + 0.5, o.top_walls[i, 0], o.top_walls[i, 1])
                      * _overlap(r - 0.5, r + 0.5, o.top, o.top + o.depth_top[i]))
        if o.depth_bottom[i] > 0:
            cover -= (_overlap(c - 0.5, c + 0.5, o.bottom_walls[i, 0], o.bottom_walls[i, 1])
                      * _overlap(r - 0.5, r + 0.5, o.bottom - o.depth_bottom[i], o.bottom))
    texture = sp.background * (1.0 - sp.contrast * (1.0 - np.exp(-density)))
    image = np.where(cover > 0.0, sp.dark + cover * (texture - sp.dark), sp.dark)
    if s.psf_sigma > 0:
        taps = psf_weights(s.psf_sigma)
        image = correlate1d(correlate1d(image, taps, axis=1, mode="nearest"), taps, axis=0, mode="nearest")
    if s.vignetting > 0:
        image = image * vignetting_gain((h, w), s.vignetting)
    return image


def plain_frame(renderer: FrameRenderer, q: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The recorded frame for modal coordinates `q` and the noise draws `normal`, uint16 (height, width).

    Parameters
    ----------
    renderer : FrameRenderer
        The camera and beam (level).
    q : numpy.ndarray, shape (n_modes,)
        Modal coordinates.
    normal : numpy.ndarray, shape (height, width)
        Standard normal draws, one per pixel (as `FrameRenderer.frames` draws them).

    Returns
    -------
    numpy.ndarray, shape (height, width), uint16
        Digital numbers: the shot- and read-noisy electrons converted, offset, rounded
        and clipped to ``[0, 2**bits - 1]``.
    """
    s = renderer.settings
    signal = np.maximum(plain_image(renderer, q), 0.0) * s.full_well
    electrons = signal + np.sqrt(signal + s.read_noise**2) * normal
    dn = np.floor(s.offset + s.dn_per_electron * electrons + 0.5)
    return np.clip(dn, 0.0, 2.0**s.bits - 1).astype(np.uint16)
