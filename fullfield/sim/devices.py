"""The simulated camera, DAQ and trigger, behind the drivers' protocols.

The three devices of one test share one `VirtualLab`, found in (or put into)
the registry's ``shared`` dict under ``"sim_lab"``; ``shared["sim_config"]``
(the ``sim:`` section) makes it when absent. The hammer hits when the trigger
is waited for; devices armed at that moment record the hit, on the trigger's
time base.

Settings are validated by each backend's own dataclass (`SimCameraSettings`,
`SimDaqSettings`, `SimTriggerSettings`) and against the lab (positions on
the beam, rates against the band) when the device is made, so a config that
asks the impossible fails before anything runs.

Optional ``shared`` entries the camera uses: ``"video_path"`` (where to write
the ``.cihx`` + ``.mraw`` when ``camera.video_path`` is not set) and
``"progress"``, a callable ``progress(iterable, total, desc)`` returning an
iterable, which the acquire layer uses to show a progress bar while frames
render (this package prints nothing).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import DaqRecord, TriggerEvent, VideoRecord
from fullfield.sim.camera_model import SimCameraSettings, check_beam_in_view
from fullfield.sim.daq import NYQUIST_MARGIN, SimDaqSettings, check_against_lab, synthesize
from fullfield.sim.frames import FrameRenderer
from fullfield.sim.lab import VirtualLab

__all__ = [
    "SimCamera", "SimDAQ", "SimTrigger", "SimTriggerSettings", "camera_factory", "daq_factory",
    "lab_from_shared", "trigger_factory",
]


@dataclass
class SimTriggerSettings:
    """Settings of the simulated trigger (the ``trigger:`` section with ``backend: sim``).

    Parameters
    ----------
    level : float
        Force (N) on the hammer's line at which the trigger fires.
    double_hit_window : float
        Time after the trigger (s) in which a second rise through `level`
        is reported as a double hit.
    """

    level: float = 5.0
    double_hit_window: float = 0.02

    def __post_init__(self) -> None:
        if not self.level > 0:
            raise ConfigError(f"trigger.level must be a positive force in N, got {self.level}")
        if not self.double_hit_window > 0:
            raise ConfigError(f"trigger.double_hit_window must be positive, got {self.double_hit_window}")


def lab_from_shared(shared: dict) -> VirtualLab:
    """The test's one `VirtualLab`, made from ``shared["sim_config"]`` on first use.

    Parameters
    ----------
    shared : dict
        Objects shared by the devices of a test. ``"sim_lab"``, when present,
        is the lab (it must be a `VirtualLab`); else one is made from
        ``"sim_config"`` (a `SimConfig`, a mapping of the ``sim:`` section or
        None for the defaults) and stored under ``"sim_lab"``.

    Returns
    -------
    VirtualLab
        ``shared["sim_lab"]`` (the same object for every device of the test).

    Raises
    ------
    DriverError
        When ``shared["sim_lab"]`` is not a `VirtualLab`.
    """
    lab = shared.get("sim_lab")
    if lab is None:
        lab = VirtualLab(shared.get("sim_config"))
        shared["sim_lab"] = lab
    if not isinstance(lab, VirtualLab):
        raise DriverError(f"shared['sim_lab'] must be a VirtualLab, got {type(lab).__name__}")
    return lab


class SimTrigger(Device):
    """A trigger on the hammer's line of the virtual lab: it fires on the hit.

    Parameters
    ----------
    lab : VirtualLab
        The test's lab, shared with its camera and DAQ; `wait` makes its
        hammer hit.
    settings : mapping, optional
        The ``trigger`` section without ``backend`` (see `SimTriggerSettings`),
        validated here: the level must be below the hit's peak force.
    """

    def __init__(self, lab: VirtualLab, settings: Mapping[str, Any] | None = None) -> None:
        super().__init__("sim trigger")
        self.lab = lab
        self.settings = self._validate(settings)

    def _validate(self, settings: Mapping[str, Any] | None) -> SimTriggerSettings:
        s = from_mapping(SimTriggerSettings, settings, "trigger")
        peak = self.lab.config.hammer.peak
        if s.level >= peak:
            raise ConfigError(
                f"trigger.level {s.level} N is at or above the hit's peak force (sim.hammer.peak = {peak} N): "
                "the trigger would never fire"
            )
        return s

    def _configure(self, settings: dict[str, Any]) -> None:
        if settings:
            self.settings = self._validate(settings)

    def _arm(self) -> None:
        self.lab.arm("trigger")

    def _wait(self, timeout: float) -> None:
        self.lab.fire(self.settings.level)

    def _read(self) -> TriggerEvent:
        hits = self.lab.hit_times(self.settings.double_hit_window)
        return TriggerEvent(time=0.0, source="sim", level=self.settings.level,
                            double_hit=len(hits) > 1, hit_times=hits)

    def _close(self) -> None:
        self.lab.disarm("trigger")


class SimDAQ(Device):
    """The virtual lab's DAQ: the hammer's force and the accelerometers.

    Parameters
    ----------
    lab : VirtualLab
        The test's lab, shared with its camera and trigger.
    settings : mapping, optional
        The ``daq`` section without ``backend`` (see `SimDaqSettings`),
        validated here and against `lab` (`check_against_lab`).
    """

    def __init__(self, lab: VirtualLab, settings: Mapping[str, Any] | None = None) -> None:
        super().__init__("sim daq")
        self.lab = lab
        self.settings = self._validate(settings)

    def _validate(self, settings: Mapping[str, Any] | None) -> SimDaqSettings:
        s = from_mapping(SimDaqSettings, settings, "daq")
        check_against_lab(s, self.lab)
        return s

    def _configure(self, settings: dict[str, Any]) -> None:
        if settings:
            self.settings = self._validate(settings)

    def _arm(self) -> None:
        self.lab.arm("daq")

    def _wait(self, timeout: float) -> None:
        self.lab.require_hit("daq", timeout)

    def _read(self) -> DaqRecord:
        return synthesize(self.lab, self.settings, self.lab.rng("daq"))

    def _close(self) -> None:
        self.lab.disarm("daq")


class SimCamera(Device):
    """The virtual lab's high-speed camera: renders the speckled face, writes a Photron video.

    Parameters
    ----------
    lab : VirtualLab
        The test's lab, shared with its DAQ and trigger.
    settings : mapping, optional
        The ``camera`` section without ``backend`` (see `SimCameraSettings`),
        validated here: ``fps / 2`` must be at least `NYQUIST_MARGIN` times
        ``sim.band``.
    shared : dict, optional
        Objects shared by the devices of a test; ``"video_path"`` (where to
        write the video when ``camera.video_path`` is not set) and
        ``"progress"`` (a progress-bar wrapper of the frames) are used.
    """

    def __init__(self, lab: VirtualLab, settings: Mapping[str, Any] | None = None,
                 shared: dict | None = None) -> None:
        super().__init__("sim camera")
        self.lab = lab
        self.shared = shared if shared is not None else {}
        self.settings = self._validate(settings)
        self._video = None

    def _validate(self, settings: Mapping[str, Any] | None) -> SimCameraSettings:
        s = from_mapping(SimCameraSettings, settings, "camera")
        check_beam_in_view(s, self.lab.config.beam.length, self.lab.config.beam.height)
        band = self.lab.config.band
        if s.fps / 2 < NYQUIST_MARGIN * band:
            raise ConfigError(
                f"camera.fps {s.fps}: its Nyquist frequency {s.fps / 2} Hz must be at least "
                f"{NYQUIST_MARGIN} x the band (sim.band = {band} Hz); raise camera.fps"
            )
        return s

    def _configure(self, settings: dict[str, Any]) -> None:
        if settings:
            self.settings = self._validate(settings)

    def _arm(self) -> None:
        self.lab.arm("camera")

    def _wait(self, timeout: float) -> None:
        self.lab.require_hit("camera", timeout)

    def _read(self) -> VideoRecord:
        from fullfield.drivers.formats.photron import open_video, save_video

        path = self.settings.video_path or self.shared.get("video_path")
        if path is None:
            raise DriverError("sim camera: nowhere to write the video; set camera.video_path (a .cihx path)")
        s = self.settings
        renderer = FrameRenderer(self.lab, s)
        frames = renderer.frames(self.lab.rng("camera"))
        progress = self.shared.get("progress")
        if progress is not None:
            frames = progress(frames, s.n_frames, "rendering frames")
        header = save_video(
            Path(path), frames, fps=s.fps, bits=s.bits, effective_bits=s.bits, record_rate=s.fps,
            mm_per_px=s.mm_per_px, trigger_frame=s.trigger_frame, camera="fullfield sim (SA-Z model)",
            comment="virtual lab: frames rendered exactly for the true beam's displacement",
        )
        if self._video is not None:
            self._video.close()
        self._video = open_video(header)
        self.renderer = renderer
        return self._video.to_record(mm_per_px=s.mm_per_px, trigger_frame=s.trigger_frame)

    def truth(self) -> dict[str, Any]:
        """Where the beam is in the image, for /truth/camera (after `read`).

        Returns
        -------
        dict
            ``beam_left_px`` and ``beam_axis_px``: the column and the row of the
            beam's left end on its neutral axis (x = 0, z = 0), pixel-centre
            coordinates (pixel (r, c) covers [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5]);
            ``tilt_deg``: the beam's axis turned in the image by t (positive: the
            right end higher), so that the beam's point (x, z) (m along the axis,
            m above it) is at row ``beam_axis_px - (x sin t + z cos t) / scale``
            and column ``beam_left_px + (x cos t - z sin t) / scale`` (scale =
            mm_per_px / 1000 m per px); the axis's row at column c is
            ``beam_axis_px - tan t (c - beam_left_px)``. Without tilt the
            left end's column and the axis's row, as before. ``vignetting``
            (the corners' relative loss of light); ``mm_per_px``;
            ``rows_along`` = ``"-y"`` (image rows point down, the beam's y up,
            before the tilt); the speckles' reference centres (n, 2) px (none, (0, 2),
            with ``sim.speckle.texture: edges``). The camera's effects: ``bits``;
            ``texture`` (``speckle`` or ``edges``); ``illumination_drift``, ``flicker``
            and ``flicker_hz`` (null: random) as configured, and ``illumination``, the
            light's gain in every frame (n_frames,) (all ones with a steady light);
            ``exposure`` (s, null: instantaneous), ``exposure_samples`` (the instants
            averaged, 1 when instantaneous) and ``exposure_offsets`` (s from each frame's
            time, the window centred on it).
        """
        r = getattr(self, "renderer", None)
        if r is None:
            raise DriverError("sim camera: truth() is known after read()")
        return {"beam_left_px": r.left, "beam_axis_px": r.axis, "tilt_deg": float(self.settings.tilt_deg),
                "vignetting": float(self.settings.vignetting), "mm_per_px": self.settings.mm_per_px,
                "rows_along": "-y", "speckle_centres": r.pattern.centres,
                "bits": int(self.settings.bits), "texture": self.lab.config.speckle.texture,
                "illumination_drift": float(self.settings.illumination_drift),
                "flicker": float(self.settings.flicker), "flicker_hz": self.settings.flicker_hz,
                "illumination": np.array(r.illumination()), "exposure": self.settings.exposure,
                "exposure_samples": r.exposure_samples, "exposure_offsets": r.exposure_offsets()}

    def _close(self) -> None:
        self.lab.disarm("camera")
        if self._video is not None:
            self._video.close()
            self._video = None


def camera_factory(settings: Mapping[str, Any], shared: dict) -> SimCamera:
    """Registry factory of the ``sim`` camera.

    Parameters
    ----------
    settings : mapping
        The ``camera`` section without ``backend`` (see `SimCamera`).
    shared : dict
        Objects shared by the devices of a test: the lab is found in (or
        made into) it by `lab_from_shared`; ``video_path`` and ``progress`` are read from it too.

    Returns
    -------
    SimCamera
        A new camera on the test's lab.
    """
    return SimCamera(lab_from_shared(shared), settings, shared)


def daq_factory(settings: Mapping[str, Any], shared: dict) -> SimDAQ:
    """Registry factory of the ``sim`` DAQ.

    Parameters
    ----------
    settings : mapping
        The ``daq`` section without ``backend`` (see `SimDAQ`).
    shared : dict
        Objects shared by the devices of a test: the lab is found in (or
        made into) it by `lab_from_shared`.

    Returns
    -------
    SimDAQ
        A new DAQ on the test's lab.
    """
    return SimDAQ(lab_from_shared(shared), settings)


def trigger_factory(settings: Mapping[str, Any], shared: dict) -> SimTrigger:
    """Registry factory of the ``sim`` trigger.

    Parameters
    ----------
    settings : mapping
        The ``trigger`` section without ``backend`` (see `SimTrigger`).
    shared : dict
        Objects shared by the devices of a test: the lab is found in (or
        made into) it by `lab_from_shared`.

    Returns
    -------
    SimTrigger
        A new trigger on the test's lab.
    """
    return SimTrigger(lab_from_shared(shared), settings)
