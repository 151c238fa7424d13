"""Frames of the beam's face, rendered exactly for its displacement at each instant.

The face carries a speckle pattern painted on it (`sim.speckle`). At time t a
face point at x along the beam and z above the neutral axis moves by the
beam's deflection w(x, t) vertically and by ``-z psi(x, t)`` horizontally
(psi the section's rotation), so each speckle is drawn, pixel-integrated, at
its own displaced centre: ``dy = -w / scale`` (rows point down) and
``dx = -z psi / scale``. No image warp and no interpolant are involved.

The face is lit in front of a black screen. Its silhouette is drawn as the
exact covered area of each pixel: the top and bottom edges (at each column's
own deflection; an edge's slope within one pixel, about 1e-4, is neglected),
the beam's ends and the notch's walls (moved by the rotation at their mid
height) as vertical edges. The notch removes the face (and its speckles) over
its depth.

To render fast, the mode shapes are evaluated once at every speckle and every
column; a frame is then a small matrix product of those with the modal
coordinates at its instant.
"""
from __future__ import annotations

import contextlib

import numba
import numpy as np

from sim.camera_model import SimCameraSettings, check_beam_in_view
from sim.lab import VirtualLab
from sim.speckle import SpecklePattern, make_pattern, render_density

__all__ = ["FrameRenderer", "psf_weights"]


class FrameRenderer:
    """Renders the lab's beam as the simulated camera sees it.

    Parameters
    ----------
    lab : VirtualLab
        The lab; its hammer must have hit before `frame_at` or `frames`.
    settings : SimCameraSettings
        The camera's geometry and sensor.
    pattern : SpecklePattern, optional
        The speckles on the face, in image px (reference position); by default
        made from ``sim.speckle`` with the lab's ``speckle`` random stream.
    threads : int
        Threads of the speckle renderer while streaming frames. One frame of
        1024 x 72 px is too small a job to share: on a loaded machine a
        parallel render waits for the busiest core (measured 2 ms on one
        thread, 30 ms on two, with the other core busy).
    """

    def __init__(self, lab: VirtualLab, settings: SimCameraSettings,
                 pattern: SpecklePattern | None = None, threads: int = 1) -> None:
        self.lab = lab
        self.threads = int(threads)
        self.settings = settings
        c = lab.config
        self.scale = settings.mm_per_px / 1000.0                     # m per px
        self.shape = (settings.height, settings.width)
        h_px, w_px = self.shape
        length_px = c.beam.length / self.scale
        height_px = c.beam.height / self.scale
        check_beam_in_view(settings, c.beam.length, c.beam.height)
        # Pixel (r, c) covers [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5] (the renderer's convention).
        self.left = (w_px - length_px) / 2 - 0.5 if settings.beam_left is None else float(settings.beam_left)
        self.axis = (h_px - 1) / 2 if settings.beam_axis is None else float(settings.beam_axis)
        self.half_height_px = height_px / 2
        sp = c.speckle
        if pattern is None:
            pattern = _sticker(make_pattern(
                height_px, length_px, grid_step=sp.grid_step, speckle_size=sp.speckle_size,
                randomness=sp.randomness, size_variation=sp.size_variation, rng=lab.rng("speckle"),
                origin=(self.axis - height_px / 2, self.left),
            ), (self.axis - height_px / 2, self.left), (height_px, length_px))
        self.pattern = pattern
        length = c.beam.length
        # Beam coordinates of the speckles and of the column centres.
        x_sp = np.clip((pattern.centres[:, 1] - self.left) * self.scale, 0.0, length)
        self.z_sp = (self.axis - pattern.centres[:, 0]) * self.scale        # m above the axis
        x_col = np.clip((np.arange(w_px) - self.left) * self.scale, 0.0, length)
        modes = lab.modes
        # Shapes in px per unit modal coordinate, signs folded in: dy = -w / scale.
        self._dy_sp = -modes.deflection(x_sp).T / self.scale                      # (n_sp, n_modes)
        self._dx_sp = -(self.z_sp[:, None] * modes.rotation(x_sp).T) / self.scale  # (n_sp, n_modes)
        self._dy_col = -modes.deflection(x_col).T / self.scale                    # (w, n_modes)
        # Vertical edges: the two ends (at mid height: no horizontal motion) and the notch's walls.
        self._notch = None
        if c.notch is not None:
            n = c.notch
            depth_px = n.depth / self.scale
            top = {"both": depth_px / 2, "top": depth_px, "bottom": 0.0}[n.sides]
            bottom = depth_px - top
            walls = np.array([n.position - n.width / 2, n.position + n.width / 2])
            # A wall's horizontal motion is -z psi at the mid height of the cut it bounds.
            z_top = c.beam.height / 2 - top * self.scale / 2
            z_bot = -(c.beam.height / 2 - bottom * self.scale / 2)
            rot = modes.rotation(walls).T / self.scale                               # (2, n_modes)
            self._notch = {
                "cols": self.left + walls / self.scale,
                "dx_top": -z_top * rot, "dx_bottom": -z_bot * rot,
                "depth_top": top, "depth_bottom": bottom,
            }
        self._psf = psf_weights(settings.psf_sigma) if settings.psf_sigma > 0 else None
        self.times = (np.arange(settings.n_frames) - settings.trigger_frame) / settings.fps
        self._q: np.ndarray | None = None

    # -- displacement ----------------------------------------------------------
    def speckle_shift(self, q: np.ndarray) -> np.ndarray:
        """Displacement (dy, dx) px of every speckle for modal coordinates `q` (n_modes,), shape (n, 2).

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates of the lab's modes (zeros: the beam at rest);
            dy is positive down (``-w / scale``), dx is ``-z psi / scale``.
        """
        return np.stack([self._dy_sp @ q, self._dx_sp @ q], axis=1)

    def column_shift(self, q: np.ndarray) -> np.ndarray:
        """Vertical displacement dy px of the face at every column's centre, shape (width,).

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates of the lab's modes; dy is positive down
            (``-w / scale``), columns off the beam take its nearest end's.
        """
        return self._dy_col @ q

    def modal_coordinates(self) -> np.ndarray:
        """Modal coordinates at every frame's instant, shape (n_modes, n_frames)."""
        if self._q is None:
            self._q = self.lab.modal_coordinates(self.times)
        return self._q

    # -- images --------------------------------------------------------------
    def image(self, q: np.ndarray, extra_shift: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """The noise-free image for modal coordinates `q`.

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates (zeros: the beam at rest).
        extra_shift : (float, float)
            A uniform rigid displacement (dy, dx) px added to the whole beam
            (speckles, edges, ends and walls), for tests of the renderer.

        Returns
        -------
        numpy.ndarray, shape (height, width), float64
            Intensities as fractions of the full well, blurred by the optics
            (``psf_sigma``), before the sensor's noise.
        """
        q = np.asarray(q, dtype=float)
        ey, ex = float(extra_shift[0]), float(extra_shift[1])
        shift = self.speckle_shift(q)
        shift[:, 0] += ey
        shift[:, 1] += ex
        sp = self.lab.config.speckle
        density = render_density(self.pattern, self.shape, shift=shift)
        dy = self.column_shift(q) + ey
        top = self.axis - self.half_height_px + dy
        bottom = self.axis + self.half_height_px + dy
        length_px = self.lab.config.beam.length / self.scale
        ends = np.array([self.left + ex, self.left + length_px + ex])
        if self._notch is not None:
            n = self._notch
            top_walls = n["cols"] + n["dx_top"] @ q + ex
            bottom_walls = n["cols"] + n["dx_bottom"] @ q + ex
            depths = (n["depth_top"], n["depth_bottom"])
        else:
            top_walls = bottom_walls = np.zeros(2)
            depths = (0.0, 0.0)
        out = np.empty(self.shape)
        _compose(density, sp.background, sp.contrast, top, bottom, ends, top_walls, bottom_walls,
                 depths[0], depths[1], sp.dark, out)
        if self._psf is not None:
            # The optics: one fixed separable Gaussian filter, the same for every frame.
            blurred = np.empty_like(out)
            _blur(out, self._psf, np.empty_like(out), blurred)
            out = blurred
        return out

    def frame_at(self, index: int) -> np.ndarray:
        """The noise-free image of frame `index` (0 .. n_frames - 1), float64 (height, width).

        Parameters
        ----------
        index : int
            Frame index, 0 .. n_frames - 1; frame ``trigger_frame`` is at the
            trigger (time 0).
        """
        return self.image(self.modal_coordinates()[:, index])

    def frames(self, rng: np.random.Generator):
        """Yield every frame as the camera records it: noisy, quantized, uint16 (height, width).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the camera noise (drawn frame by frame, in order).
        """
        from sim.camera_model import expose

        q = self.modal_coordinates()
        for k in range(q.shape[1]):
            normal = rng.standard_normal(self.shape)
            with _threads(self.threads):
                image = self.image(q[:, k])
            yield expose(image, normal, self.settings, np.empty(self.shape, np.uint16))


@contextlib.contextmanager
def _threads(n: int):
    """Run numba's parallel kernels on `n` threads (numba's setting is per calling thread)."""
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def psf_weights(sigma: float) -> np.ndarray:
    """Taps of the discrete Gaussian blur of `sigma` px, out to 4 sigma, summing to 1, (2 r + 1,).

    Parameters
    ----------
    sigma : float
        Standard deviation of the Gaussian, px (> 0); the radius ``r`` is
        ``ceil(4 sigma)``, at least 1.
    """
    radius = max(1, int(np.ceil(4.0 * sigma)))
    k = np.arange(-radius, radius + 1, dtype=float)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    return w / w.sum()


@numba.njit(cache=True)
def _blur(src, weights, tmp, out):
    """Separable convolution of `src` with `weights` along rows then columns, edges repeated."""
    h, w = src.shape
    r = weights.size // 2
    for i in range(h):
        for j in range(w):
            acc = 0.0
            for k in range(-r, r + 1):
                jj = min(max(j + k, 0), w - 1)
                acc += weights[k + r] * src[i, jj]
            tmp[i, j] = acc
    for i in range(h):
        for j in range(w):
            acc = 0.0
            for k in range(-r, r + 1):
                ii = min(max(i + k, 0), h - 1)
                acc += weights[k + r] * tmp[ii, j]
            out[i, j] = acc


def _sticker(pattern: SpecklePattern, origin: tuple[float, float], size: tuple[float, float]) -> SpecklePattern:
    """The speckles of the sticker on the face: those centred on it or within 3 sigma of its edges.

    `make_pattern` covers two grid steps beyond the face; speckles farther out
    than 3 sigma would add at most exp(-4.5) = 1 % of a speckle's peak density
    inside the face, and they cost time, so the sticker is cut there.
    """
    margin = 3.0 * float(np.max(pattern.sigmas)) if pattern.n else 0.0
    c = pattern.centres
    keep = ((c[:, 0] >= origin[0] - margin) & (c[:, 0] <= origin[0] + size[0] + margin)
            & (c[:, 1] >= origin[1] - margin) & (c[:, 1] <= origin[1] + size[1] + margin))
    return SpecklePattern(c[keep], pattern.sigmas[keep], pattern.amplitudes[keep])


@numba.njit(cache=True)
def _overlap(lo, hi, a, b):
    """Length of [lo, hi] inside [a, b]."""
    v = min(hi, b) - max(lo, a)
    return v if v > 0.0 else 0.0


@numba.njit(cache=True)
def _compose(density, background, contrast, top, bottom, ends, top_walls, bottom_walls,
             depth_top, depth_bottom, dark, out):
    """out = dark + coverage * (texture - dark), coverage the lit face's area in each pixel.

    The texture is `sim.speckle.render`'s, ``background (1 - contrast (1 - exp(-density)))``,
    computed here in the same pass.
    """
    h, w = density.shape
    for c in range(w):
        lo, hi = c - 0.5, c + 0.5
        f_beam = _overlap(lo, hi, ends[0], ends[1])
        f_top = _overlap(lo, hi, top_walls[0], top_walls[1]) if depth_top > 0 else 0.0
        f_bot = _overlap(lo, hi, bottom_walls[0], bottom_walls[1]) if depth_bottom > 0 else 0.0
        t, b = top[c], bottom[c]
        for r in range(h):
            rl, rh = r - 0.5, r + 0.5
            cov = f_beam * _overlap(rl, rh, t, b)
            if f_top > 0.0:
                cov -= f_top * _overlap(rl, rh, t, t + depth_top)
            if f_bot > 0.0:
                cov -= f_bot * _overlap(rl, rh, b - depth_bottom, b)
            if cov > 0.0:
                texture = background * (1.0 - contrast * (1.0 - np.exp(-density[r, c])))
                out[r, c] = dark + cov * (texture - dark)
            else:
                out[r, c] = dark
