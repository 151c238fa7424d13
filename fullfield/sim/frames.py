"""Frames of the beam's face, rendered exactly for its displacement at each instant.

The face carries a speckle pattern painted on it (`sim.speckle`). At time t a
face point at x along the beam and z above the neutral axis moves by the
beam's deflection w(x, t) along the beam's normal (+y) and by ``u = -z psi(x, t)``
along its axis (psi the section's rotation), so each speckle is drawn,
pixel-integrated, at its own displaced centre: with the beam level in the image,
``dy = -w / scale`` (rows point down) and ``dx = -z psi / scale``. No image warp
and no interpolant are involved.

The face is lit in front of a black screen. Its silhouette is drawn as the
exact covered area of each pixel: the top and bottom edges (at each column's
own deflection; an edge's slope within one pixel, about 1e-4, is neglected),
the beam's ends and the notches' walls (moved by the rotation at their mid
height) as vertical edges. Each notch removes the face (and its speckles) over
its depth.

Tilt (``camera.tilt_deg`` = t, positive: the right end higher). The beam turns
about its centre (mid length, on the axis). In (row, col) px, a point at
(x, z) of the beam is at ``(axis - (x sin t + z cos t) / scale,
left + (x cos t - z sin t) / scale)``, (left, axis) being the image of the
left end's axis point (x = z = 0; `FrameRenderer.left` / ``axis``,
/truth/camera ``beam_left_px`` / ``beam_axis_px``). The beam's axis +x is
the image direction ``(-sin t, cos t)`` and its normal +y is
``(-cos t, -sin t)``, so a displacement (u, w) moves content by
``((-u sin t - w cos t), (u cos t - w sin t)) / scale``. At a fixed column the
top and bottom edges (lines of slope ``-tan t`` rows per column) move by
``-w / (scale cos t)`` (the axial u slides an edge along itself), and the face
is ``height / (scale cos t)`` px high; at a fixed row the ends and the notch
walls (perpendicular to the axis: ``tan t`` columns per row) move by
``u / (scale cos t)``. The coverage of a pixel by the long edges is exact for
their slope (the integral across the column of the coverage of each row
interval); the ends and walls use their column at the pixel's mid row, and
the face's coverage is the product of the two, which is exact except in a
pixel that an end or a wall line crosses a column boundary in (error at most
``tan|t| / 8`` of the pixel's area, 0.0065 at 3 degrees) or where an end or
a wall meets an edge (at most ``tan|t| / 4``); a few tens of pixels per frame.

Vignetting (``camera.vignetting``) multiplies the optics' image by the lens's
radial fall-off (`sim.camera_model.vignetting_gain`), before the sensor.

Real-camera effects, each off by default (the frames are then the same to the bit):

- The light (``camera.illumination_drift``, ``camera.flicker``, ``camera.flicker_hz``): frame
  k's optics' image is multiplied by its gain ``FrameRenderer.illumination()[k]``
  (`sim.camera_model.illumination_gain`), after the vignetting, before the sensor. The gains
  are computed once for the whole record, before any frame is rendered (a random flicker's
  draws come from the lab's ``illumination`` stream, frame by frame in order), so they depend
  on the seed only, not on the render threads.
- Motion blur (``camera.exposure``): frame k is the mean of the face's scenes (drawn exactly,
  as above) at the instants ``times[k] + FrameRenderer.exposure_offsets()``, uniformly
  spread over the exposure window centred on ``times[k]``, then blurred by the optics and
  vignetted (both linear: the mean of `FrameRenderer.image` at those instants, to rounding).
  A tracked point's measured displacement is then, for motion small within the exposure,
  the mean of its displacement over the window.
- A bare face (``sim.speckle.texture: edges``): no speckle is drawn (`FrameRenderer.pattern`
  is empty); the face is lit uniformly at ``background``, its exact edges, ends and notch walls
  its only features. A level bare face is blurred by the lens before its pixels integrate it
  (the exact integral of the Gaussian-blurred face over each pixel), not after as the speckled
  face is: an edge's image then moves as the real one does, without the blend between
  whole-pixel positions that a blur of the pixels' coverage gives (0.014 px of sub-pixel bias
  at psf_sigma 0.8; a tilted bare face is still drawn that way).

To render fast, the mode shapes are evaluated once at every speckle and every
column; a frame is then a small matrix product of those with the modal
coordinates at its instant.
"""
from __future__ import annotations

import collections
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from fullfield.drivers.errors import ArgumentError
from fullfield.sim.camera_model import (SimCameraSettings, auto_exposure_samples, check_beam_in_view, expose, exposure_offsets,
                              illumination_gain, vignetting_gain)
from fullfield.sim.face_kernels import blur, compose, compose_tilted, psf_weights
from fullfield.sim.lab import VirtualLab
from fullfield.sim.speckle import SpecklePattern, make_pattern, render_density

__all__ = ["FaceOutline", "FrameRenderer", "default_render_threads", "psf_weights"]


class FaceOutline(NamedTuple):
    """Where the lit face is in one frame, px (pixel-centre coordinates, see `sim.frames`).

    Attributes
    ----------
    top, bottom : numpy.ndarray, shape (width,)
        Rows of the face's top and bottom edges at every column's centre.
    ends : numpy.ndarray, shape (2,)
        Columns of the beam's left and right ends (with a tilt: at row 0 of their slanted lines).
    top_walls, bottom_walls : numpy.ndarray, shape (n_notches, 2)
        Columns of each notch's two walls in its top and its bottom cut (at row 0 with a tilt).
    depth_top, depth_bottom : numpy.ndarray, shape (n_notches,)
        Each notch's depth below the top edge and above the bottom edge, px (0: no cut there).
    slope_rows : float
        The edges' slope, rows per column (0 without tilt).
    slope_cols : float
        The ends' and walls' slope, columns per row (0 without tilt).
    """

    top: np.ndarray
    bottom: np.ndarray
    ends: np.ndarray
    top_walls: np.ndarray
    bottom_walls: np.ndarray
    depth_top: np.ndarray
    depth_bottom: np.ndarray
    slope_rows: float
    slope_cols: float


class FrameRenderer:
    """Renders the lab's beam as the simulated camera sees it.

    Parameters
    ----------
    lab : VirtualLab
        The lab; its hammer must have hit before `frame_at` or `frames`.
    settings : SimCameraSettings
        The camera's geometry and sensor.
    pattern : SpecklePattern, optional
        The speckles on the face, in image px (reference position, where the tilted
        face is when ``tilt_deg`` is set); by default made from ``sim.speckle`` with
        the lab's ``speckle`` random stream (drawn on the level face, then turned with it).
        With ``sim.speckle.texture: edges`` the face has no speckle: the pattern is empty and
        one given is refused.
    threads : int or None
        Frames rendered at once by `frames`, each on a thread of its own (the speckles, the
        face and the noise of one frame on one thread: a 1024 x 72 px frame is too small a job
        to share, and on a loaded machine a frame split across threads waits for the busiest
        core). None: `default_render_threads`. The frames do not depend on it.

    Notes
    -----
    ``left`` and ``axis`` (px) are the column and row of the beam's left end on
    its neutral axis, ``tilt`` the beam's angle in the image (rad, positive:
    right end higher); see the module's docstring for the mapping of the beam's
    points into the image. A tilt costs about 0.2 ms a frame (7 % of the
    rendering; the edges' exact slanted coverage), vignetting 0.04 ms.

    `image` is one instant's noise-free image; `frame_at` and `frames` give the
    frames, with the camera's per-frame effects: the light's gain (`illumination`)
    and the motion blur over the exposure (`exposure_offsets`, `exposure_samples`),
    which costs a scene per sub-instant.
    """

    def __init__(self, lab: VirtualLab, settings: SimCameraSettings,
                 pattern: SpecklePattern | None = None, threads: int | None = None) -> None:
        self.lab = lab
        self.threads = default_render_threads() if threads is None else int(threads)
        self.settings = settings
        c = lab.config
        self.scale = settings.mm_per_px / 1000.0                     # m per px
        self.shape = (settings.height, settings.width)
        h_px, w_px = self.shape
        length_px = c.beam.length / self.scale
        height_px = c.beam.height / self.scale
        check_beam_in_view(settings, c.beam.length, c.beam.height)
        # Pixel (r, c) covers [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5] (the renderer's convention).
        left0 = (w_px - length_px) / 2 - 0.5 if settings.beam_left is None else float(settings.beam_left)
        axis0 = (h_px - 1) / 2 if settings.beam_axis is None else float(settings.beam_axis)
        self.tilt = math.radians(settings.tilt_deg)
        ct, st = math.cos(self.tilt), math.sin(self.tilt)
        self._cos, self._sin = ct, st
        # The tilt turns the beam about its centre (left0 + length / 2, axis0); (left, axis) is
        # the image of the left end's axis point (the untilted placement at tilt 0).
        self.left = left0 + length_px / 2 * (1.0 - ct)
        self.axis = axis0 + length_px / 2 * st
        self.half_height_px = height_px / 2
        sp = c.speckle
        self.edges_only = sp.texture == "edges"
        if self.edges_only:
            if pattern is not None:
                raise ArgumentError("FrameRenderer: sim.speckle.texture is 'edges' (a bare face): give no "
                                    "speckle pattern, or use texture 'speckle'")
            pattern = SpecklePattern(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
        elif pattern is None:
            origin = (axis0 - height_px / 2, left0)
            pattern = _sticker(make_pattern(
                height_px, length_px, grid_step=sp.grid_step, speckle_size=sp.speckle_size,
                randomness=sp.randomness, size_variation=sp.size_variation, rng=lab.rng("speckle"),
                origin=origin,
            ), origin, (height_px, length_px))
            if self.tilt != 0.0:
                # The same sticker on the turned face: its points keep their place on the beam.
                rows, cols = self._image_px(pattern.centres[:, 1] - left0, axis0 - pattern.centres[:, 0])
                pattern = SpecklePattern(np.stack([rows, cols], axis=1), pattern.sigmas, pattern.amplitudes)
        self.pattern = pattern
        length = c.beam.length
        # Beam coordinates of the speckles and of the column centres.
        along_px, above_px = self._beam_px(pattern.centres[:, 0], pattern.centres[:, 1])
        x_sp = np.clip(along_px * self.scale, 0.0, length)
        self.z_sp = above_px * self.scale                                  # m above the axis
        modes = lab.modes
        w_sp = modes.deflection(x_sp).T                                     # (n_sp, n_modes), m
        u_sp = -(self.z_sp[:, None] * modes.rotation(x_sp).T)               # along the axis, m
        if self.tilt == 0.0:
            # Shapes in px per unit modal coordinate, signs folded in: dy = -w / scale.
            self._dy_sp = -w_sp / self.scale
            self._dx_sp = u_sp / self.scale
            x_col = np.clip((np.arange(w_px) - self.left) * self.scale, 0.0, length)
            self._dy_col = -modes.deflection(x_col).T / self.scale                # (w, n_modes)
            self._dy_bottom = self._dy_col
            self._top_ref = self._bottom_ref = None
        else:
            self._dy_sp = (-w_sp * ct - u_sp * st) / self.scale
            self._dx_sp = (u_sp * ct - w_sp * st) / self.scale
            # The edges' rows at the column centres: at rest, and per unit q (-w / (scale cos t),
            # w at the edge's own point in that column).
            cols = np.arange(w_px, dtype=float)
            hh = self.half_height_px
            refs, shifts = [], []
            for z in (hh, -hh):
                along = (cols - self.left + z * st) / ct
                refs.append(self.axis - along * st - z * ct)
                x_edge = np.clip(along * self.scale, 0.0, length)
                shifts.append(-modes.deflection(x_edge).T / (self.scale * ct))
            self._top_ref, self._bottom_ref = refs
            self._dy_col, self._dy_bottom = shifts
        # Vertical edges: the two ends (at mid height: no motion across them) and the notches' walls.
        self._notches = []
        for n in c.notches:
            depth_px = n.depth / self.scale
            top = {"both": depth_px / 2, "top": depth_px, "bottom": 0.0}[n.sides]
            bottom = depth_px - top
            walls = np.array([n.position - n.width / 2, n.position + n.width / 2])
            # A wall's motion across it is -z psi (/ cos t) at the mid height of the cut it bounds.
            z_top = c.beam.height / 2 - top * self.scale / 2
            z_bot = -(c.beam.height / 2 - bottom * self.scale / 2)
            rot = modes.rotation(walls).T / self.scale                               # (2, n_modes)
            if self.tilt == 0.0:
                notch = {"cols": self.left + walls / self.scale,
                         "dx_top": -z_top * rot, "dx_bottom": -z_bot * rot,
                         "depth_top": top, "depth_bottom": bottom}
            else:
                # Each wall's column at row 0 (a line of tan t columns per row).
                notch = {"cols": self.left - st / ct * self.axis + walls / (self.scale * ct),
                         "dx_top": -z_top * rot / ct, "dx_bottom": -z_bot * rot / ct,
                         "depth_top": top / ct, "depth_bottom": bottom / ct}
            self._notches.append(notch)
        self._psf = psf_weights(settings.psf_sigma) if settings.psf_sigma > 0 else None
        self._vignette = vignetting_gain(self.shape, settings.vignetting) if settings.vignetting > 0 else None
        self.times = (np.arange(settings.n_frames) - settings.trigger_frame) / settings.fps
        self._q: np.ndarray | None = None
        # The bare face's zero speckle density, shared read-only by every thread: its texture is
        # then exactly `background` (exp(-0) = 1).
        self._no_density = np.zeros(self.shape) if self.edges_only else None
        # A level bare face is drawn already blurred (`compose`'s sigma): the lens blurs the
        # scene before the pixels integrate it. Blurring the pixels' coverage instead (as the
        # speckled face is, where it does not matter) makes an edge's image blend linearly
        # between whole-pixel positions as it moves, which shows as a sub-pixel bias of 0.014
        # px (psf_sigma 0.8) in any tracker; a tilted bare face is still drawn that way.
        self._edge_sigma = float(settings.psf_sigma) if self.edges_only and self.tilt == 0.0 else 0.0
        if self._no_density is not None:
            self._no_density.flags.writeable = False
        self._gains: np.ndarray | None = None
        self._samples: int | None = None
        self._q_exposed: np.ndarray | None = None
        self._local = threading.local()

    def _image_px(self, along_px, above_px):
        """(rows, cols) in the image of beam points `along_px` along the axis from the left end, `above_px` above it."""
        ct, st = self._cos, self._sin
        along_px = np.asarray(along_px, dtype=float)
        above_px = np.asarray(above_px, dtype=float)
        return self.axis - along_px * st - above_px * ct, self.left + along_px * ct - above_px * st

    def _beam_px(self, rows, cols):
        """(along, above) px in the beam's frame of image points (rows, cols); `_image_px` inverted."""
        if self.tilt == 0.0:
            return cols - self.left, self.axis - rows
        ct, st = self._cos, self._sin
        dr, dc = rows - self.axis, cols - self.left
        return dc * ct - dr * st, -dr * ct - dc * st

    # -- displacement ----------------------------------------------------------
    def speckle_shift(self, q: np.ndarray) -> np.ndarray:
        """Displacement (dy, dx) px of every speckle for modal coordinates `q`.

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates of the lab's modes (zeros: the beam at rest);
            dy is positive down (``-w / scale``), dx is ``-z psi / scale``; with a
            tilt t, ``dy = (-u sin t - w cos t) / scale`` and ``dx = (u cos t - w sin t) / scale``
            (u = -z psi along the axis).

        Returns
        -------
        numpy.ndarray, shape (n_speckles, 2), float64
            ``(dy, dx)`` px of each speckle of `pattern`, in its order.
        """
        return np.stack([self._dy_sp @ q, self._dx_sp @ q], axis=1)

    def column_shift(self, q: np.ndarray, edge: str = "top") -> np.ndarray:
        """Vertical displacement dy px of the face's edge at every column's centre.

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates of the lab's modes; dy is positive down
            (``-w / (scale cos t)``, w at the edge's point in the column: ``-w / scale``
            without tilt), columns off the beam take its nearest end's.
        edge : {"top", "bottom"}
            The face's edge (without tilt both are the same).

        Returns
        -------
        numpy.ndarray, shape (width,), float64
            dy px of the edge in each column, positive down.

        Raises
        ------
        ArgumentError
            When `edge` is neither ``"top"`` nor ``"bottom"``.
        """
        if edge not in ("top", "bottom"):
            raise ArgumentError(f"column_shift: edge must be 'top' or 'bottom', got {edge!r}")
        return (self._dy_col if edge == "top" else self._dy_bottom) @ q

    def edge_rows(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows of the face's top and bottom edges at every column's centre, px, shapes (width,).

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates of the lab's modes (zeros: the beam at rest).

        Returns
        -------
        top, bottom : numpy.ndarray
            The edges' rows (pixel-centre coordinates), the displacement included; off the
            beam's ends the lines go on (their coverage is zero there).
        """
        if self.tilt == 0.0:
            dy = self.column_shift(q)
            return self.axis - self.half_height_px + dy, self.axis + self.half_height_px + dy
        return self._top_ref + self._dy_col @ q, self._bottom_ref + self._dy_bottom @ q

    def modal_coordinates(self) -> np.ndarray:
        """Modal coordinates at every frame's instant (computed once, then kept).

        Returns
        -------
        numpy.ndarray, shape (n_modes, n_frames), float64
            ``lab.modal_coordinates(times)``: q of each lab mode (sqrt(kg) m) at each frame.
        """
        if self._q is None:
            self._q = self.lab.modal_coordinates(self.times)
        return self._q

    # -- the camera's per-frame effects ------------------------------------------
    def illumination(self) -> np.ndarray:
        """The light's gain in every frame (the truth of the light).

        `sim.camera_model.illumination_gain` of the frames' `times`: 1 in the first frame but
        for its flicker, all exactly 1.0 with a steady light (``camera.illumination_drift`` and
        ``camera.flicker`` 0). A random flicker draws one standard normal per frame, in order,
        from a fresh generator of the lab's ``illumination`` stream: the same seed gives the
        same gains, whatever the threads or the frames asked for before.

        Returns
        -------
        numpy.ndarray, shape (n_frames,), float64
            The gains, read-only (computed once, then the same array).
        """
        if self._gains is None:
            s = self.settings
            normal = None
            if s.flicker > 0 and s.flicker_hz is None:
                normal = self.lab.rng("illumination").standard_normal(self.times.size)
            gains = illumination_gain(s, self.times, normal)
            gains.flags.writeable = False
            self._gains = gains
        return self._gains

    @property
    def exposure_samples(self) -> int:
        """The instants averaged over a frame's exposure (1: instantaneous frames).

        ``camera.exposure_samples`` when given, 1 without ``camera.exposure``; otherwise
        `sim.camera_model.auto_exposure_samples` of `max_speed` (the lab must have been hit),
        one number for the whole record.
        """
        s = self.settings
        if s.exposure is None:
            return 1
        if s.exposure_samples is not None:
            return int(s.exposure_samples)
        if self._samples is None:
            self._samples = auto_exposure_samples(self.max_speed(), s.exposure)
        return self._samples

    def exposure_offsets(self) -> np.ndarray:
        """The instants averaged in each frame, s from the frame's time.

        The exposure window ``[-exposure / 2, exposure / 2]`` is centred on the frame's time:
        the midpoint rule's instants ``exposure * ((j + 1/2) / n - 1/2)``, j = 0 .. n - 1
        (`sim.camera_model.exposure_offsets`); ``[0.0]`` without ``camera.exposure`` or with
        ``exposure_samples`` 1 (the frame is then the instantaneous one). Frame k's noise-free
        image is the mean of ``image(lab.modal_coordinates(times[k] + offsets))`` over them.

        Returns
        -------
        numpy.ndarray, shape (exposure_samples,), float64
            The offsets, s, increasing.
        """
        return exposure_offsets(self.settings, self.exposure_samples)

    def max_speed(self) -> float:
        """The fastest image point's speed at the frames' instants, px/s (the lab must have been hit).

        The speckles (their (dy, dx) speed), the face's edges at every column and the notch
        walls; what the automatic `exposure_samples` is sized by.

        Returns
        -------
        float
            The largest speed over the frames' instants, px/s (>= 0).
        """
        qd = self.lab.modal_coordinates(self.times, derivative=1)
        fastest = 0.0
        # In chunks of frames: the speckles' speeds for the whole record at once would be large.
        for k0 in range(0, qd.shape[1], 256):
            v = qd[:, k0:k0 + 256]
            if self.pattern.n:
                fastest = max(fastest, float(np.max(np.hypot(self._dy_sp @ v, self._dx_sp @ v))))
            for shape in [self._dy_col, self._dy_bottom] + [n[key] for n in self._notches
                                                             for key in ("dx_top", "dx_bottom")]:
                fastest = max(fastest, float(np.max(np.abs(shape @ v))))
        return fastest

    def _blurred(self) -> bool:
        """True when the frames average several instants over their exposure."""
        return self.settings.exposure is not None and self.exposure_samples > 1

    def _exposure_coordinates(self) -> np.ndarray:
        """Modal coordinates at every frame's sub-instants, shape (n_modes, n_frames, exposure_samples)."""
        if self._q_exposed is None:
            offsets = self.exposure_offsets()
            t = (self.times[:, None] + offsets[None, :]).ravel()
            self._q_exposed = self.lab.modal_coordinates(t).reshape(-1, self.times.size, offsets.size)
        return self._q_exposed

    def outline(self, q: np.ndarray, extra_shift: tuple[float, float] = (0.0, 0.0)) -> "FaceOutline":
        """The lit face's outline for modal coordinates `q`: its edges, ends and notch walls, px.

        Parameters
        ----------
        q : numpy.ndarray, shape (n_modes,)
            Modal coordinates (zeros: the beam at rest).
        extra_shift : (float, float)
            A uniform rigid displacement (dy, dx) px added to the whole beam (see `image`).

        Returns
        -------
        FaceOutline
            The edges' rows at each column, the ends' and notch walls' columns, the notches'
            depths and the slopes, px.
        """
        q = np.asarray(q, dtype=float)
        ey, ex = float(extra_shift[0]), float(extra_shift[1])
        length_px = self.lab.config.beam.length / self.scale
        n_notches = len(self._notches)
        top_walls = np.zeros((n_notches, 2))
        bottom_walls = np.zeros((n_notches, 2))
        depth_top = np.array([n["depth_top"] for n in self._notches], dtype=float)
        depth_bottom = np.array([n["depth_bottom"] for n in self._notches], dtype=float)
        if self.tilt == 0.0:
            dy = self.column_shift(q) + ey
            top = self.axis - self.half_height_px + dy
            bottom = self.axis + self.half_height_px + dy
            ends = np.array([self.left + ex, self.left + length_px + ex])
            across, slope_rows, slope_cols = ex, 0.0, 0.0
        else:
            ct, st = self._cos, self._sin
            slope_rows, slope_cols = -st / ct, st / ct      # edges: rows per column; ends, walls: columns per row
            # A uniform shift (ey, ex) moves a line of slope m by ey - m ex at a fixed column,
            # and one of slope k (columns per row) by ex - k ey at a fixed row.
            top, bottom = self.edge_rows(q)
            top = top + (ey - slope_rows * ex)
            bottom = bottom + (ey - slope_rows * ex)
            across = ex - slope_cols * ey
            base = self.left - slope_cols * self.axis + across             # the left end's column at row 0
            ends = np.array([base, base + length_px / ct])
        for i, n in enumerate(self._notches):
            top_walls[i] = n["cols"] + n["dx_top"] @ q + across
            bottom_walls[i] = n["cols"] + n["dx_bottom"] @ q + across
        return FaceOutline(top, bottom, ends, top_walls, bottom_walls, depth_top, depth_bottom,
                           slope_rows, slope_cols)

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
            (``psf_sigma``) and vignetted (``vignetting``), before the sensor's noise.
        """
        return self._image(q, extra_shift, parallel=True)

    def _image(self, q, extra_shift, parallel: bool, work: dict | None = None) -> np.ndarray:
        """`image`, its speckles on numba's threads (`parallel`) or on the calling thread only.

        `work` (from `_workspace`): the calling thread's arrays to render into; the image returned
        is then one of them, overwritten by the next call.
        """
        work = work if work is not None else self._new_workspace()
        return self._optics(self._scene(q, extra_shift, parallel, work), work)

    def _scene(self, q, extra_shift, parallel: bool, work: dict) -> np.ndarray:
        """The face as it is at one instant, before the optics: ``work["out"]``."""
        q = np.asarray(q, dtype=float)
        ey, ex = float(extra_shift[0]), float(extra_shift[1])
        sp = self.lab.config.speckle
        if self.edges_only:
            density = self._no_density
        else:
            shift = self.speckle_shift(q)
            shift[:, 0] += ey
            shift[:, 1] += ex
            density = render_density(self.pattern, self.shape, shift=shift, parallel=parallel,
                                     out=None if parallel else work["density"])
        o = self.outline(q, extra_shift)
        out = work["out"]
        if self.tilt == 0.0:
            compose(density, sp.background, sp.contrast, o.top, o.bottom, o.ends, o.top_walls, o.bottom_walls,
                     o.depth_top, o.depth_bottom, sp.dark, out, self._edge_sigma)
        else:
            compose_tilted(density, sp.background, sp.contrast, o.top, o.bottom, abs(o.slope_rows) / 2,
                            o.slope_cols, o.ends, o.top_walls, o.bottom_walls, o.depth_top, o.depth_bottom,
                            sp.dark, out)
        return out

    def _optics(self, out: np.ndarray, work: dict) -> np.ndarray:
        """The lens on a scene `out` (one of `work`'s arrays): its blur, then its vignetting."""
        if self._psf is not None and self._edge_sigma == 0.0:
            # The optics: one fixed separable Gaussian filter, the same for every frame.
            blur(out, self._psf, work["tmp"], work["blurred"])
            out = work["blurred"]
        if self._vignette is not None:
            out *= self._vignette
        return out

    def _frame_image(self, index: int, parallel: bool, work: dict) -> np.ndarray:
        """Frame `index`'s noise-free image: its exposure's mean scene through the optics, times its light."""
        if self._blurred():
            q = self._exposure_coordinates()[:, index, :]
            # The scenes' mean, then the optics once: they are linear, and a blur per sub-instant
            # would cost as much as the scene.
            total = work["sum"]
            for j in range(q.shape[1]):
                scene = self._scene(q[:, j], (0.0, 0.0), parallel, work)
                if j == 0:
                    total[...] = scene
                else:
                    total += scene
            total /= q.shape[1]
            image = self._optics(total, work)
        else:
            image = self._image(self.modal_coordinates()[:, index], (0.0, 0.0), parallel, work)
        if not self.settings.steady_light:
            # The light's gain multiplies the optics' image, like the vignetting, before the sensor.
            image *= self.illumination()[index]
        return image

    def _workspace(self) -> dict:
        """The calling thread's arrays for `_image`, made on its first frame and kept.

        Fresh memory for every frame costs page faults, which the kernel serialises between the
        threads that render at once.
        """
        work = getattr(self._local, "work", None)
        if work is None:
            work = self._local.work = self._new_workspace()
        return work

    def _new_workspace(self) -> dict:
        """Frame-sized arrays for `_image`: speckle density, face, the blur's two passes, an exposure's sum."""
        return {name: np.empty(self.shape) for name in ("density", "out", "tmp", "blurred", "sum")}

    def frame_at(self, index: int) -> np.ndarray:
        """The noise-free image of frame `index` (0 .. n_frames - 1).

        What the sensor receives in that frame: the optics' image, motion-blurred over the
        exposure (``camera.exposure``) and times the frame's light (`illumination`); without
        those, ``image(modal_coordinates()[:, index])``.

        Parameters
        ----------
        index : int
            Frame index, 0 .. n_frames - 1 (negative: from the end); frame
            ``trigger_frame`` is at the trigger (time 0).

        Returns
        -------
        numpy.ndarray, shape (height, width), float64
            Intensities as fractions of the full well, before the sensor's noise.

        Raises
        ------
        ArgumentError
            When `index` is not a frame.
        """
        n = self.times.size
        index = int(index)
        if not -n <= index < n:
            raise ArgumentError(f"frame_at: index {index} is not a frame (0 .. {n - 1}, or from the end)")
        index %= n
        self._prepare()
        return self._frame_image(index, parallel=True, work=self._new_workspace())

    def _prepare(self) -> None:
        """Compute what every frame shares before any is rendered (the threads then only read it)."""
        self.modal_coordinates()
        if not self.settings.steady_light:
            self.illumination()
        if self._blurred():
            self._exposure_coordinates()

    def frames(self, rng: np.random.Generator):
        """Yield every frame as the camera records it: noisy and quantized.

        Frames are rendered `threads` at a time, each on one thread; the noise is drawn here,
        frame by frame in order, and the light's gains and the exposures' instants are computed
        before the first frame, so the frames do not depend on the number of threads.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the camera noise (drawn frame by frame, in order).

        Yields
        ------
        numpy.ndarray, shape (height, width), uint16
            Frame 0, 1, ... n_frames - 1 in digital numbers, a new array each.
        """
        self._prepare()
        n_frames = self.times.size
        if self.threads <= 1:
            for k in range(n_frames):
                yield self._recorded(k, rng.standard_normal(self.shape))
            return
        in_flight = 2 * self.threads
        # The noise of frame k goes into buffer k mod (in_flight + 1): frame k - in_flight - 1
        # that used it last has been collected by then.
        noise = np.empty((in_flight + 1,) + self.shape)
        pool = ThreadPoolExecutor(self.threads, thread_name_prefix="sim-camera")
        pending: collections.deque = collections.deque()
        try:
            for k in range(n_frames):
                normal = rng.standard_normal(out=noise[k % (in_flight + 1)])
                pending.append(pool.submit(self._recorded, k, normal))
                if len(pending) >= in_flight:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _recorded(self, index: int, normal: np.ndarray) -> np.ndarray:
        """Frame `index` with the sensor noise `normal`, uint16 (height, width)."""
        image = self._frame_image(index, parallel=False, work=self._workspace())
        return expose(image, normal, self.settings, np.empty(self.shape, np.uint16))


def default_render_threads() -> int:
    """Frames the simulated camera renders at once.

    Returns
    -------
    int
        The CPUs this process may use (its affinity, else the machine's), 1 to 4.
    """
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:                     # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(4, cpus))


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
