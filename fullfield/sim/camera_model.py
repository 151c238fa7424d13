"""The simulated high-speed camera's settings and sensor model.

The camera looks at the beam's front face, rows pointing down (image rows run
along -y of the beam), columns along +x. The default is the paper's Photron
FASTCAM SA-Z: a 1024 x 1024 sensor, a region of interest 72 px high and 1024 px
wide at 0.515 mm/px, 12 bit. The frame rate is lowered from the paper's 100 000 fps to
8000 fps (Nyquist 4 kHz, above the modes up to ``sim.max_frequency`` = 3.8 kHz
and the 2 kHz band) and the record from 1 s to 0.4 s, so that a simulated test
renders in well under a minute.

Optics: the lens and the sensor's pixel crosstalk blur the image by a
Gaussian point-spread function of ``psf_sigma`` px, applied as a fixed discrete
filter to the exactly pixel-integrated scene (a linear, shift-invariant filter:
it rounds no position). Without it the face's edges are perfect steps, which
no real optics deliver and which bias a DIC interpolant near them.

Sensor model of a pixel of intensity ``I`` (fraction of the full well): signal
``S = I * full_well`` electrons, photon shot noise of variance ``S`` (Gaussian:
at thousands of electrons it is indistinguishable from Poisson), read noise
``read_noise`` electrons rms, then ``DN = offset + gain * electrons`` rounded and
clipped to ``[0, 2**bits - 1]``.

Two imperfections of a real set-up, off by default: ``vignetting``, the lens's
radial fall-off of illumination, ``1 - vignetting (rho / rho_corner)**2``
(rho the distance of a pixel's centre from the image's centre, rho_corner
that of a corner pixel's centre), multiplying the optics' image before the
sensor; and ``tilt_deg``, the beam's axis turned in the image (the camera not
quite square to the beam), see `sim.frames`.

Two more of a real camera's effects, each off by default (with both off the frames are the
same to the bit as without them):

- the light changing between frames (`illumination_gain`): a slow linear ``illumination_drift``
  (a lamp warming up or fading) and a ``flicker``, random from frame to frame (drawn from the
  lab's own ``illumination`` random stream, so that the camera noise is unchanged) or a
  sinusoid at ``flicker_hz`` (a mains-powered lamp at 100 Hz). The gain of a frame multiplies
  its optics' image, like the vignetting, before the sensor's noise;
- motion blur: an ``exposure`` time over which the sensor integrates the moving face, the
  frame the mean of the noise-free images at ``exposure_samples`` instants spread over the
  exposure window, which is centred on the frame's time (see `exposure_offsets`).

An 8-bit sensor (``bits: 8``) works with all of them: 191 DN above the default black level of
64 DN, the full well at 255 (a flash of flicker beyond it saturates there). The face without
speckle, its edges only, is the ``sim.speckle.texture`` setting (`sim.config.SpeckleConfig`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from fullfield.drivers.errors import ArgumentError, ConfigError
from fullfield.drivers.limits import describe_bytes

__all__ = ["AUTO_EXPOSURE_STEP_PX", "MAX_AUTO_EXPOSURE_SAMPLES", "MAX_DRIFT", "MAX_EXPOSURE_SAMPLES", "MAX_FLICKER",
           "MAX_FPS", "MAX_TILT_DEG", "MAX_VIGNETTING", "PIXEL_RATE", "SimCameraSettings", "auto_exposure_samples",
           "check_beam_in_view", "expose", "exposure_offsets", "illumination_gain", "old_roi_hint",
           "vignetting_gain"]

# The sensor's throughput limits of the SA-Z: 1024 x 1024 px at 21 000 fps and at most 2.1 Mfps.
PIXEL_RATE = 1024 * 1024 * 21000.0
MAX_FPS = 2.1e6
#: The largest memory of a high-speed camera (Photron's biggest models: 128 GiB), bytes.
CAMERA_MEMORY_BYTES = 128 * 1024 ** 3
#: Largest ``camera.vignetting`` (the corners' relative loss of light).
MAX_VIGNETTING = 0.8
#: Largest ``|camera.tilt_deg|``, degrees.
MAX_TILT_DEG = 3.0
#: Largest ``|camera.illumination_drift|``, relative change of the light per second.
MAX_DRIFT = 1.0
#: Largest ``camera.flicker``, relative rms of the light's fluctuation.
MAX_FLICKER = 0.2
#: Largest ``camera.exposure_samples`` that may be given.
MAX_EXPOSURE_SAMPLES = 256
#: The automatic ``camera.exposure_samples``: sub-instants at most this far apart in the fastest
#: point's motion, px, ...
AUTO_EXPOSURE_STEP_PX = 0.1
#: ... but at most this many (and at least 2).
MAX_AUTO_EXPOSURE_SAMPLES = 32
# A random flicker's standard normal draws are clipped to +-this: the gain stays >= 1 - 4 * 0.2
# = 0.2 > 0 (the clipping changes its rms by less than 1e-3 relative).
_FLICKER_CLIP = 4.0


def old_roi_hint(roi: list[int]) -> str:
    """A hint for an ROI perhaps written in the old order ``[col, row, width, height]``.

    Parameters
    ----------
    roi : list of int
        The ROI as given, read as ``[row0, col0, height, width]`` px.

    Returns
    -------
    str
        ``"; an ROI is [row0, col0, height, width]: ..."`` with the same rectangle in the new order.
    """
    col, row, w, h = roi
    return (f"; an ROI is [row0, col0, height, width] px (rows first, as numpy indexes an image): if "
            f"{list(roi)} was written in the old order [col, row, width, height], write [{row}, {col}, {h}, {w}]")

def check_beam_in_view(settings: "SimCameraSettings", length: float, height: float) -> None:
    """Refuse a view that could only come from an ROI written in the old order.

    Parameters
    ----------
    settings : SimCameraSettings
        The camera (its ROI and scale).
    length, height : float
        The beam's length and height, m (it lies along the image's columns).

    Raises
    ------
    ConfigError
        When the view is too narrow for the beam but would hold it with its height and width
        swapped (an ROI in the old order ``[col, row, width, height]``), naming the new order;
        or, with ``tilt_deg``, when the tilted face's corners leave the view's rows (the
        default 72 px high view holds a tilt of 2.5 degrees).
    """
    scale = settings.mm_per_px / 1000.0
    length_px, height_px = length / scale, height / scale
    h_px, w_px = settings.height, settings.width
    if length_px > w_px and length_px <= h_px and height_px <= w_px:
        raise ConfigError(
            f"camera.roi {list(settings.roi)} is a {h_px} px high, {w_px} px wide view, which cannot hold "
            f"the {length * 1e3:g} mm ({length_px:.0f} px) long beam lying along the columns"
            f"{old_roi_hint(settings.roi)}")
    if settings.tilt_deg != 0.0:
        # The tilted face's corners (it turns about its centre) must stay in the view's rows.
        axis = (h_px - 1) / 2 if settings.beam_axis is None else float(settings.beam_axis)
        t = math.radians(settings.tilt_deg)
        reach = length_px / 2 * abs(math.sin(t)) + height_px / 2 * math.cos(t)
        if axis - reach < -0.5 or axis + reach > h_px - 0.5:
            need = int(math.ceil(2 * reach))
            raise ConfigError(
                f"camera.tilt_deg {settings.tilt_deg}: the tilted face spans rows {axis - reach:.1f} to "
                f"{axis + reach:.1f}, beyond the {h_px} px high view; give camera.roi at least {need} rows "
                "(centred on the beam) or a smaller tilt")


@dataclass
class SimCameraSettings:
    """Settings of the simulated camera (the ``camera:`` section with ``backend: sim``).

    Parameters
    ----------
    fps : float
        Frame rate, Hz.
    duration : float
        Length of the record, s (pretrigger included).
    pretrigger : float
        Time recorded before the trigger, s.
    mm_per_px : float
        Image scale on the beam's face.
    sensor : list of int
        Sensor size ``[width, height]`` px.
    roi : list of int
        Region of interest on the sensor, ``[row0, col0, height, width]`` px (fullfield's one
        ROI convention, as numpy indexes an image: rows first). The beam lies along the
        columns, so a beam test's ROI is much wider than high.
    bits : int
        Bit depth of the pixels (8, 12 or 16).
    full_well : float
        Electrons of a pixel at intensity 1.
    read_noise : float
        Read noise, electrons rms.
    offset : float
        Black level, DN.
    gain : float or None
        DN per electron; None maps the full well to the top of the range.
    psf_sigma : float
        Standard deviation of the optics' Gaussian blur, px (0: none).
    beam_left : float or None
        Column (px, pixel-centre coordinates of the ROI) of the beam's left
        end; None centres the beam.
    beam_axis : float or None
        Row (px) of the beam's neutral axis; None centres it. `beam_left` and `beam_axis`
        place the beam before its `tilt_deg`, which turns it about its centre.
    vignetting : float
        Relative loss of illumination at the image's corners, in [0, 0.8] (default 0: none).
        The intensity is multiplied by ``1 - vignetting (rho / rho_corner)**2``, rho the
        distance of the pixel's centre from the image's centre ``((h - 1) / 2, (w - 1) / 2)``
        and rho_corner that of a corner pixel's centre (so the corner pixels lose exactly
        `vignetting`), after the optics' blur and before the sensor's noise.
    tilt_deg : float
        Angle of the beam's axis in the image, degrees, |tilt_deg| <= 3 (default 0).
        Positive: the right end higher (rows decrease along the beam, +x). The beam turns
        about its centre (mid length, on the neutral axis), which stays where `beam_left`
        and `beam_axis` put it (the image's centre by default). Everything drawn follows:
        the speckles, the face's edges, its ends and the notch walls, and the motion (a
        deflection w moves the face by ``(-w cos t, -w sin t) / scale`` px in (row, col)).
    illumination_drift : float
        Relative change of the light per second, linear in time from the first frame, within
        +-1 per s (default 0: steady); -0.05 fades the light by 5 % of its first frame's per
        second. The light must stay on over the record (``1 + drift * (n_frames - 1) / fps > 0``).
        It multiplies the `flicker`'s factor (`illumination_gain`).
    flicker : float
        Relative rms amplitude of the light's fluctuation from frame to frame, in [0, 0.2]
        (default 0: none). See `flicker_hz` and `illumination_gain`.
    flicker_hz : float or None
        None (default): the flicker is random, independent from frame to frame (white):
        ``1 + flicker * n_k``, n_k standard normal draws (clipped to +-4) from the lab's
        ``illumination`` random stream, one per frame in order. A frequency, Hz, > 0: the
        flicker is the sinusoid ``1 + sqrt(2) flicker sin(2 pi flicker_hz (t - t_0))`` (rms
        `flicker`; t_0 the first frame's time), e.g. 100 Hz for a lamp on 50 Hz mains (it is
        sampled at the frames' times, aliased as a real camera aliases it). Either way the
        light is one gain per frame, held over its `exposure` (its value at the frame's time,
        the exposure's centre: at 100 Hz and 1/8000 s the sinusoid's mean over the exposure
        differs from it by under 0.03 % of its amplitude).
    exposure : float or None
        Exposure time of a frame, s, in (0, 1 / fps] (default None: instantaneous frames, each
        drawn at its time). With it each frame is motion-blurred: the mean of the noise-free
        images at `exposure_samples` instants spread uniformly over a window of `exposure`
        centred on the frame's time (so a blurred frame's mean displacement stays at the
        frame's time, to second order in the exposure); see `exposure_offsets`.
    exposure_samples : int or None
        The instants averaged over the exposure, 1 to 256 (only with `exposure`). None
        (default): enough that the fastest point of the face moves at most
        `AUTO_EXPOSURE_STEP_PX` (0.1 px) between two of them, at least 2 and at most 32
        (`auto_exposure_samples`). 1: one instant, at the frame's time: the frame is then the
        instantaneous one, the same to the bit as without `exposure`.
    video_path : str or None
        The ``.cihx`` to write; None lets the test's session decide (``acquire``
        puts it beside the session file).
    """

    fps: float = 8000.0
    duration: float = 0.4
    pretrigger: float = 0.01
    mm_per_px: float = 0.515
    sensor: list[int] = field(default_factory=lambda: [1024, 1024])
    roi: list[int] = field(default_factory=lambda: [476, 0, 72, 1024])
    bits: int = 12
    full_well: float = 20000.0
    read_noise: float = 20.0
    offset: float = 64.0
    gain: float | None = None
    psf_sigma: float = 0.8
    beam_left: float | None = None
    beam_axis: float | None = None
    video_path: str | None = None
    vignetting: float = 0.0
    tilt_deg: float = 0.0
    illumination_drift: float = 0.0
    flicker: float = 0.0
    flicker_hz: float | None = None
    exposure: float | None = None
    exposure_samples: int | None = None

    def __post_init__(self) -> None:
        for key in ("fps", "duration", "mm_per_px", "full_well"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"camera.{key} must be positive, got {getattr(self, key)}")
        if not 0 <= self.pretrigger < self.duration:
            raise ConfigError(f"camera.pretrigger must be in [0, duration), got {self.pretrigger}")
        if self.bits not in (8, 12, 16):
            raise ConfigError(f"camera.bits must be 8, 12 or 16, got {self.bits}")
        if self.read_noise < 0 or self.offset < 0:
            raise ConfigError("camera.read_noise and camera.offset must be >= 0")
        if len(self.sensor) != 2 or min(self.sensor) < 1:
            raise ConfigError(f"camera.sensor must be [width, height] px, got {self.sensor}")
        if len(self.roi) != 4:
            raise ConfigError(f"camera.roi must be [row0, col0, height, width] px, got {self.roi}")
        row, col, h, w = self.roi
        sw, sh = self.sensor
        if w < 1 or h < 1 or col < 0 or row < 0 or col + w > sw or row + h > sh:
            raise ConfigError(
                f"camera.roi {self.roi} (row0, col0, height, width) lies outside the {sw} x {sh} px sensor"
                f"{old_roi_hint(self.roi)}"
            )
        max_fps = min(MAX_FPS, PIXEL_RATE / (w * h))
        if self.fps > max_fps:
            raise ConfigError(
                f"camera.fps {self.fps} is beyond the camera: at a {w} x {h} px ROI it reaches "
                f"{max_fps:.0f} fps; lower fps or shrink camera.roi"
            )
        recording = self.duration * self.fps * w * h * self.bits / 8
        if recording > CAMERA_MEMORY_BYTES:
            raise ConfigError(
                f"camera.duration {self.duration:g} s at {self.fps:g} fps of {w} x {h} px is "
                f"{describe_bytes(recording)} of frames, more than a high-speed camera's memory holds "
                f"({describe_bytes(CAMERA_MEMORY_BYTES)}); shorten camera.duration or shrink camera.roi")
        if not 0 <= self.psf_sigma <= 5:
            raise ConfigError(f"camera.psf_sigma must be in [0, 5] px, got {self.psf_sigma}")
        if not 0 <= self.vignetting <= MAX_VIGNETTING:
            raise ConfigError(
                f"camera.vignetting must be in [0, {MAX_VIGNETTING}] (the corners' relative loss of "
                f"light), got {self.vignetting}")
        if not abs(self.tilt_deg) <= MAX_TILT_DEG:
            raise ConfigError(
                f"camera.tilt_deg must be within +-{MAX_TILT_DEG} degrees (a beam nearly level in the "
                f"image), got {self.tilt_deg}")
        if self.gain is not None and not self.gain > 0:
            raise ConfigError(f"camera.gain must be positive, got {self.gain}")
        if self.offset >= 2**self.bits - 1:
            raise ConfigError(f"camera.offset {self.offset} DN leaves no room in {self.bits} bits")
        self._check_light()
        self._check_exposure()

    def _check_light(self) -> None:
        """Refuse a light drift or flicker out of range, or one that would put the light out."""
        if not abs(self.illumination_drift) <= MAX_DRIFT:
            raise ConfigError(
                f"camera.illumination_drift must be within +-{MAX_DRIFT} per s (the light's relative "
                f"change per second), got {self.illumination_drift}")
        last = (self.n_frames - 1) / self.fps
        if not 1.0 + self.illumination_drift * last > 0:
            raise ConfigError(
                f"camera.illumination_drift {self.illumination_drift} per s puts the light out within "
                f"the {last:g} s record (the gain 1 + drift * t must stay positive); give a smaller "
                "drift or a shorter camera.duration")
        if not 0 <= self.flicker <= MAX_FLICKER:
            raise ConfigError(
                f"camera.flicker must be in [0, {MAX_FLICKER}] (the light's relative rms fluctuation), "
                f"got {self.flicker}")
        if self.flicker_hz is not None and not (math.isfinite(self.flicker_hz) and self.flicker_hz > 0):
            raise ConfigError(
                f"camera.flicker_hz must be a positive frequency, Hz (or null: a random flicker), "
                f"got {self.flicker_hz}")

    def _check_exposure(self) -> None:
        """Refuse an exposure longer than a frame's period or sub-instants out of range."""
        if self.exposure is not None:
            period = 1.0 / self.fps
            # (a relative 1e-9 of slack: an exposure written as 1 / fps in decimals)
            if not (math.isfinite(self.exposure) and 0 < self.exposure <= period * (1 + 1e-9)):
                raise ConfigError(
                    f"camera.exposure must be in (0, 1 / fps] = (0, {period:g}] s (a frame's exposure "
                    f"cannot outlast its period), got {self.exposure}")
        if self.exposure_samples is not None:
            if self.exposure is None:
                raise ConfigError("camera.exposure_samples needs camera.exposure (the exposure time it "
                                  "samples); give camera.exposure or remove exposure_samples")
            n = self.exposure_samples
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_EXPOSURE_SAMPLES:
                raise ConfigError(
                    f"camera.exposure_samples must be an integer in [1, {MAX_EXPOSURE_SAMPLES}], got "
                    f"{self.exposure_samples}")

    @property
    def steady_light(self) -> bool:
        """True when the light is the same in every frame (no `illumination_drift`, no `flicker`)."""
        return self.illumination_drift == 0.0 and self.flicker == 0.0

    @property
    def width(self) -> int:
        """Image width, px (columns)."""
        return int(self.roi[3])

    @property
    def height(self) -> int:
        """Image height, px (rows)."""
        return int(self.roi[2])

    @property
    def n_frames(self) -> int:
        """Frames in the record, ``duration * fps``."""
        return int(round(self.duration * self.fps))

    @property
    def trigger_frame(self) -> int:
        """Index of the frame recorded at the trigger, ``pretrigger * fps``."""
        return int(round(self.pretrigger * self.fps))

    @property
    def dn_per_electron(self) -> float:
        """The gain, DN per electron (the full well at the top of the range when not given)."""
        if self.gain is not None:
            return float(self.gain)
        return (2**self.bits - 1 - self.offset) / self.full_well


def vignetting_gain(shape: tuple[int, int], vignetting: float) -> np.ndarray:
    """The lens's relative illumination over the image, ``1 - v (rho / rho_corner)**2``.

    Parameters
    ----------
    shape : (int, int)
        Image ``(height, width)`` px.
    vignetting : float
        Relative loss of light at the corners' pixel centres, v in [0, 1).

    Returns
    -------
    numpy.ndarray, shape (height, width)
        The gain at each pixel's centre: 1 at the image's centre ``((h - 1) / 2, (w - 1) / 2)``,
        ``1 - v`` at the corner pixels (all ones for a 1 x 1 image).
    """
    h, w = int(shape[0]), int(shape[1])
    r = np.arange(h) - (h - 1) / 2
    c = np.arange(w) - (w - 1) / 2
    corner = ((h - 1) / 2) ** 2 + ((w - 1) / 2) ** 2
    if corner == 0:
        return np.ones((h, w))
    return 1.0 - vignetting * (r[:, None] ** 2 + c[None, :] ** 2) / corner


def illumination_gain(settings: SimCameraSettings, times: np.ndarray,
                      normal: np.ndarray | None = None) -> np.ndarray:
    """The light's gain in each frame, relative to the first frame's steady light.

    ``(1 + illumination_drift (t - t_0)) * f``, t_0 the first frame's time and the flicker
    factor f ``1 + flicker * clip(n, -4, 4)`` (random, `flicker_hz` None) or
    ``1 + sqrt(2) flicker sin(2 pi flicker_hz (t - t_0))`` (sinusoidal), 1 without flicker.
    The gain is positive (`SimCameraSettings` keeps the drift's factor positive over the
    record, and the flicker's factor is at least ``1 - 4 * 0.2 = 0.2``).

    Parameters
    ----------
    settings : SimCameraSettings
        The camera's `illumination_drift`, `flicker` and `flicker_hz`.
    times : numpy.ndarray, shape (n_frames,)
        The frames' times, s (any origin: only ``t - t[0]`` counts).
    normal : numpy.ndarray, shape (n_frames,), optional
        Standard normal draws, one per frame in order (the lab's ``illumination`` stream);
        needed only for a random flicker (`flicker` > 0, `flicker_hz` None).

    Returns
    -------
    numpy.ndarray, shape (n_frames,)
        The gains; all exactly 1.0 with a steady light.
    """
    t = np.asarray(times, dtype=float)
    elapsed = t - t[0] if t.size else t
    gain = 1.0 + settings.illumination_drift * elapsed
    if settings.flicker > 0:
        if settings.flicker_hz is None:
            if normal is None or np.shape(normal) != t.shape:
                raise ArgumentError(f"illumination_gain: a random flicker needs {t.size} normal draws, one per frame")
            factor = 1.0 + settings.flicker * np.clip(normal, -_FLICKER_CLIP, _FLICKER_CLIP)
        else:
            factor = 1.0 + math.sqrt(2.0) * settings.flicker * np.sin(2.0 * np.pi * settings.flicker_hz * elapsed)
        gain = gain * factor
    return gain


def exposure_offsets(settings: SimCameraSettings, samples: int) -> np.ndarray:
    """The instants averaged over a frame's exposure, from the frame's time, s.

    The midpoint rule over the window ``[-exposure / 2, exposure / 2]`` centred on the frame's
    time: ``exposure * ((j + 1/2) / samples - 1/2)``, j = 0 .. samples - 1 (so the instants are
    ``exposure / samples`` apart and symmetric about 0; one sample is at 0).

    Parameters
    ----------
    settings : SimCameraSettings
        The camera's `exposure` (None: an instantaneous frame, ``[0.0]``).
    samples : int
        The number of instants, >= 1.

    Returns
    -------
    numpy.ndarray, shape (samples,)
    """
    if settings.exposure is None:
        return np.zeros(1)
    samples = int(samples)
    if samples < 1:
        raise ArgumentError(f"exposure_offsets: samples must be >= 1, got {samples}")
    return settings.exposure * ((np.arange(samples) + 0.5) / samples - 0.5)


def auto_exposure_samples(max_speed: float, exposure: float) -> int:
    """The instants to average over an `exposure` when ``camera.exposure_samples`` is not given.

    Enough that a point moving at `max_speed` px/s moves at most `AUTO_EXPOSURE_STEP_PX` between
    two of them, at least 2 and at most `MAX_AUTO_EXPOSURE_SAMPLES`.

    Parameters
    ----------
    max_speed : float
        The fastest image point's speed over the record, px/s.
    exposure : float
        The exposure time, s.

    Returns
    -------
    int
    """
    travel = abs(float(max_speed)) * float(exposure)
    n = int(math.ceil(travel / AUTO_EXPOSURE_STEP_PX)) if math.isfinite(travel) else MAX_AUTO_EXPOSURE_SAMPLES
    return max(2, min(MAX_AUTO_EXPOSURE_SAMPLES, n))


def expose(image: np.ndarray, normal: np.ndarray, settings: SimCameraSettings, out: np.ndarray) -> np.ndarray:
    """Turn an ideal image into the camera's digital numbers.

    Parameters
    ----------
    image : numpy.ndarray, shape (h, w), float64
        Intensities as fractions of the full well, in [0, 1].
    normal : numpy.ndarray, shape (h, w), float64
        Standard normal draws, one per pixel, from the caller's seeded generator.
    settings : SimCameraSettings
        The sensor: full well, read noise, gain, offset and bit depth.
    out : numpy.ndarray, shape (h, w), uint16
        Where to write the frame.

    Returns
    -------
    numpy.ndarray
        `out`, in DN, within ``[0, 2**bits - 1]``.
    """
    _expose(image, normal, settings.full_well, settings.read_noise**2, settings.dn_per_electron,
            settings.offset, float(2**settings.bits - 1), out)
    return out


@numba.njit(cache=True, nogil=True)
def _expose(image, normal, full_well, read_var, gain, offset, top, out):
    h, w = image.shape
    for r in range(h):
        for c in range(w):
            s = max(image[r, c], 0.0) * full_well
            e = s + np.sqrt(s + read_var) * normal[r, c]
            dn = np.floor(offset + gain * e + 0.5)
            out[r, c] = min(max(dn, 0.0), top)
