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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from drivers.errors import ConfigError

__all__ = ["MAX_FPS", "MAX_TILT_DEG", "MAX_VIGNETTING", "PIXEL_RATE", "SimCameraSettings", "check_beam_in_view",
           "expose", "old_roi_hint", "vignetting_gain"]

# The sensor's throughput limits of the SA-Z: 1024 x 1024 px at 21 000 fps and at most 2.1 Mfps.
PIXEL_RATE = 1024 * 1024 * 21000.0
MAX_FPS = 2.1e6
#: Largest ``camera.vignetting`` (the corners' relative loss of light).
MAX_VIGNETTING = 0.8
#: Largest ``|camera.tilt_deg|``, degrees.
MAX_TILT_DEG = 3.0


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
