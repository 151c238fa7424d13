"""Run one impact test: config -> devices -> trigger -> record -> session file.

The order is fixed: make every device (each validates its settings, so an
impossible config fails before anything runs), configure them, arm the
camera, arm the DAQ, arm the trigger, wait for the trigger and then for each
device's data (with the session's timeout), read, and write the session file
atomically (with ``/truth`` for a simulated test). Devices are closed whatever
happens.

From arming on, Ctrl-C or a device failure (any `FullfieldError` of a
device) ends the test as `acquire.partial.AcquisitionAborted`: the records
already read are written to a session file marked incomplete (see
`acquire.partial`), the devices are closed, and the message says where the
data went. A camera writes its video under a name no earlier recording has
(`acquire.partial.free_video_path`).
"""
from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import fullfield.drivers.devices.backends  # noqa: F401  (registers the real backends)
import fullfield.sim  # noqa: F401  (registers the sim backends)
from fullfield.acquire.config import LabConfig, structure_mapping
from fullfield.acquire.partial import AcquisitionAborted, free_video_path, rescue_folder, save_without_overwrite
from fullfield.drivers.storage.atomic import check_writable
from fullfield.drivers.errors import ConfigError, DriverError, FullfieldError, StorageError
from fullfield.drivers.records import DaqRecord, TriggerEvent, VideoRecord
from fullfield.drivers.devices.registry import create
from fullfield.drivers.session import write_session
from fullfield.drivers.session.roving import write_session_ext

__all__ = [
    "Progress", "Recorded", "Summary", "abort", "close_devices", "make_shared", "open_devices",
    "record_one", "run_test", "sim_truth",
]

Progress = Callable[[Iterable, int, str], Iterable]


@dataclass(frozen=True)
class Summary:
    """What one test recorded, for the operator.

    Attributes
    ----------
    path : Path
        The session file.
    channels : tuple of str
        DAQ channel names.
    sample_rate : float
        Hz.
    peak_force : float or None
        Largest absolute force on the force channels, N.
    n_frames : int
        Frames recorded (0 without a camera).
    frame_shape : tuple of int
        (height, width) px.
    fps : float or None
        Saved-frame rate of the video, Hz (None without a camera).
    trigger_time : float
        Time of the trigger on its source's clock, s.
    double_hit : bool
        True when the trigger detected a second hit.
    file_bytes : int
        Size of the session file and of its linked video files, bytes.
    """

    path: Path
    channels: tuple[str, ...]
    sample_rate: float
    peak_force: float | None
    n_frames: int
    frame_shape: tuple[int, ...]
    fps: float | None
    trigger_time: float
    double_hit: bool
    file_bytes: int

    def lines(self) -> list[str]:
        """The summary as short lines of text.

        Returns
        -------
        list of str
            The session file and its size, the DAQ (channels, rate Hz, peak force N), the
            camera (frames, size px, fps; only with a video) and the trigger (time s,
            double-hit flag).
        """
        out = [f"session  {self.path}  ({self.file_bytes / 1e6:.1f} MB with its video)"]
        force = "n/a" if self.peak_force is None else f"{self.peak_force:.1f} N"
        out.append(f"daq      {len(self.channels)} channels ({', '.join(self.channels)}) at "
                   f"{self.sample_rate:g} Hz; peak force {force}")
        if self.n_frames:
            h, w = self.frame_shape
            out.append(f"camera   {self.n_frames} frames of {h} x {w} px (rows x columns) at {self.fps:g} fps")
        hit = "  DOUBLE HIT" if self.double_hit else ""
        out.append(f"trigger  at t = {self.trigger_time:g} s{hit}")
        return out


def run_test(config: LabConfig, out: str | os.PathLike, *, progress: Progress | None = None,
             command: str | None = None) -> Summary:
    """Record one test with the devices of `config` into the session file `out`.

    Parameters
    ----------
    config : LabConfig
        The validated lab config.
    out : path-like
        The ``.h5`` session file; a camera's video goes beside it
        (``<stem>.cihx`` + ``<stem>.mraw``, or ``<stem>-<time>.cihx`` when
        those exist already).
    progress : callable, optional
        ``progress(iterable, total, desc)`` wrapping the frames as they render.
    command : str, optional
        The command line, for the provenance.

    Returns
    -------
    Summary

    Raises
    ------
    ConfigError
        When a device's settings are invalid (before anything runs), or the
        config is a roving test (run it with `acquire.roving.run_roving`).
    DriverError
        When a device fails while it is made or configured (nothing recorded).
    AcquisitionAborted
        On Ctrl-C or a device failure once the devices are armed; the records
        read so far are saved, marked incomplete (``saved`` says where).
    """
    if config.session.roving is not None:
        raise ConfigError("the config has session.roving: record it with acquire.roving.run_roving")
    out = Path(out)
    # Before the devices are armed: a test recorded into a folder it cannot be saved in is lost.
    check_writable(out.parent)
    shared = make_shared(config, out, progress)
    with contextlib.ExitStack() as stack:
        devices = open_devices(config, shared, stack)
        for device in devices.values():
            device.configure()
        recorded = Recorded()
        try:
            record_one(devices, config.session.timeout, recorded)
        except (KeyboardInterrupt, FullfieldError) as exc:
            close_devices(stack)
            raise abort(exc, recorded, out, lambda path: _write(
                path, config, recorded, sim_truth(shared, devices), command, complete=False)) from exc
        truth = sim_truth(shared, devices)
        try:
            path = _write(out, config, recorded, truth, command)
        except StorageError as exc:
            # The test is recorded but its folder refuses the file: save it where it can go.
            raise abort(exc, recorded, out, lambda path: _write(path, config, recorded, truth, command),
                        whole=True) from exc
    daq, video, trigger = recorded.daq, recorded.video, recorded.trigger
    force_rows = daq.of_kind("force")
    peak = float(np.max(np.abs(daq.data[force_rows]))) if force_rows else None
    size = path.stat().st_size
    if video is not None and video.source and config.session.video_mode == "link":
        header = Path(video.source)
        size += sum(p.stat().st_size for p in (header, header.with_suffix(".mraw")) if p.exists())
    return Summary(
        path=path, channels=tuple(c.name for c in daq.channels), sample_rate=daq.sample_rate,
        peak_force=peak, n_frames=0 if video is None else video.n_frames,
        frame_shape=() if video is None else tuple(video.frames.shape[1:]),
        fps=None if video is None else video.fps, trigger_time=trigger.time,
        double_hit=trigger.double_hit, file_bytes=size,
    )


# -- the steps, shared with the roving test and the device check ---------------
@dataclass
class Recorded:
    """What a test has recorded so far, and the step it is at (for the message if it stops).

    Parameters
    ----------
    trigger : TriggerEvent or None
        The trigger's event, once read.
    daq : DaqRecord or None
        The DAQ's record, once read.
    video : VideoRecord or None
        The camera's video, once read (None without a camera).
    step : str
        What the test is doing, e.g. ``"waiting for the trigger"``, quoted in
        the message of an aborted test.
    hits : list of DaqRecord
        A roving test's DAQ block of each hit recorded so far, the force
        channels at the hit's position.
    hit_triggers : list of TriggerEvent
        The trigger event of each of `hits`.
    hit_positions : list of float
        The hit position of each of `hits`, m.
    """

    trigger: TriggerEvent | None = None
    daq: DaqRecord | None = None
    video: VideoRecord | None = None
    step: str = "arming the devices"
    hits: list[DaqRecord] = field(default_factory=list)
    hit_triggers: list[TriggerEvent] = field(default_factory=list)
    hit_positions: list[float] = field(default_factory=list)

    def what(self) -> list[str]:
        """Names of the records held, e.g. ``["trigger", "DAQ"]``.

        Returns
        -------
        list of str
            ``["<n> hits"]`` for a roving test with hits, else those of ``"trigger"``,
            ``"DAQ"``, ``"video"`` that are held (empty when none is).
        """
        held = []
        if self.hits:
            held.append(f"{len(self.hits)} hit{'s' if len(self.hits) > 1 else ''}")
        else:
            held += [name for name, r in (("trigger", self.trigger), ("DAQ", self.daq), ("video", self.video))
                     if r is not None]
        return held


def make_shared(config: LabConfig, out: Path | None, progress: Progress | None = None) -> dict[str, Any]:
    """The registry's ``shared`` dict of one test.

    Parameters
    ----------
    config : LabConfig
        The validated lab config: its camera section and whether it uses the
        virtual lab (then its ``sim`` section is shared as ``sim_config``).
    out : Path or None
        The session file; with a camera, ``video_path`` is a free name beside it.
    progress : callable, optional
        Put under ``progress`` (the sim camera wraps its frames with it).

    Returns
    -------
    dict
        ``video_path``, ``progress`` and, for a simulated test, ``sim_config``.
    """
    shared: dict[str, Any] = {}
    if out is not None and config.camera is not None:
        shared["video_path"] = str(free_video_path(out))
    if progress is not None:
        shared["progress"] = progress
    if config.uses_sim():
        shared["sim_config"] = config.sim
    return shared


def open_devices(config: LabConfig, shared: dict, stack: contextlib.ExitStack,
                 sections: dict[str, Any] | None = None) -> dict[str, Any]:
    """Make every device of `config` (camera if any, DAQ, trigger), each closed by `stack`.

    Parameters
    ----------
    config : LabConfig
        The validated lab config whose ``camera``, ``daq`` and ``trigger``
        sections (each with its ``backend``) are made.
    shared : dict
        The registry's shared dict of the test.
    stack : contextlib.ExitStack
        Closes the devices.
    sections : dict, optional
        Replaces some roles' sections (the roving test's per-hit sim DAQ).

    Returns
    -------
    dict
        Role -> device, not yet configured.

    Raises
    ------
    ConfigError
        When a section's settings are invalid.
    """
    devices: dict[str, Any] = {}
    for role in ("camera", "daq", "trigger"):
        section = (sections or {}).get(role, getattr(config, role))
        if section is not None:
            devices[role] = stack.enter_context(create(role, section, shared))
    return devices


def record_one(devices: dict[str, Any], timeout: float, recorded: Recorded) -> None:
    """Arm, wait for and read one hit; the records land in `recorded` as they are read.

    Parameters
    ----------
    devices : dict
        Role -> configured device (``daq`` and ``trigger`` required).
    timeout : float
        Seconds each wait may take.
    recorded : Recorded
        Filled in; its ``step`` names what was going on if this raises.
    """
    for role in ("camera", "daq", "trigger"):
        if role in devices:
            recorded.step = f"arming the {role}"
            devices[role].arm()
    for role in ("trigger", "daq", "camera"):
        if role in devices:
            recorded.step = "waiting for the trigger" if role == "trigger" else f"waiting for the {role}'s data"
            devices[role].wait(timeout)
    recorded.step = "reading the trigger"
    recorded.trigger = devices["trigger"].read()
    recorded.step = "reading the DAQ"
    recorded.daq = devices["daq"].read()
    if "camera" in devices:
        recorded.step = "reading the camera"
        recorded.video = devices["camera"].read()
    recorded.step = "writing the session file"


def close_devices(stack: contextlib.ExitStack) -> None:
    """Close the devices now (a stopped test releases the hardware before its data is saved).

    Parameters
    ----------
    stack : contextlib.ExitStack
        The stack the devices were entered into by `open_devices`; a
        `FullfieldError` or `OSError` while closing is ignored.
    """
    # A device that fails to close must not keep the data from being saved.
    with contextlib.suppress(FullfieldError, OSError):
        stack.close()


def sim_truth(shared: dict, devices: dict[str, Any]) -> dict[str, Any] | None:
    """/truth of a simulated test (None for real devices); the camera's part once it has read.

    Parameters
    ----------
    shared : dict
        The registry's shared dict of the test; its ``sim_lab`` (the
        `VirtualLab`, there once a sim device was made) gives the truth.
    devices : dict
        Role -> device; a camera with a ``truth()`` method adds ``camera``.

    Returns
    -------
    dict or None
        `VirtualLab.truth` plus, when the camera could say, its ``camera`` entry; None when
        no sim device was made (a test on real devices).
    """
    if "sim_lab" not in shared:
        return None
    truth = shared["sim_lab"].truth()
    camera = devices.get("camera")
    if camera is not None and hasattr(camera, "truth"):
        with contextlib.suppress(DriverError):  # a camera stopped before its read knows no geometry
            truth["camera"] = camera.truth()
    return truth


def abort(exc: BaseException, recorded: Recorded, out: Path,
          write: Callable[[Path], object], whole: bool = False) -> AcquisitionAborted:
    """Save what `recorded` holds with `write` (never over an existing file) and say so.

    Returns the `AcquisitionAborted` to raise (from `exc`).

    Parameters
    ----------
    exc : BaseException
        What stopped the test: a `KeyboardInterrupt` (Ctrl-C), a
        `FullfieldError` of a device, or a `StorageError` writing the session file.
    recorded : Recorded
        The records held so far and the step the test was at; nothing is
        written when it holds no record.
    out : pathlib.Path
        The session file's intended name; the partial file goes there only if
        it is free, else beside it (`acquire.partial.save_without_overwrite`), or into
        `acquire.partial.rescue_folder` when that folder refuses it.
    write : callable
        ``write(path)`` writes the partial session file to `path`.
    whole : bool
        True when `recorded` is the whole test (only its file could not be written): the
        message then says the recording is saved, not marked incomplete.

    Returns
    -------
    AcquisitionAborted
        Saying what stopped the test, at which step, and where (or whether)
        the partial data was saved.
    """
    interrupted = isinstance(exc, KeyboardInterrupt)
    cause = ("interrupted (Ctrl-C)" if interrupted else str(exc) if isinstance(exc, StorageError)
             else f"device failure: {exc}")
    held = recorded.what()
    if not held:
        return AcquisitionAborted(
            f"{cause}; stopped while {recorded.step}, before anything was recorded: no session file written",
            interrupted=interrupted, saved=None)
    try:
        saved = save_without_overwrite(out, write, fallbacks=(rescue_folder(),))
    except (KeyboardInterrupt, FullfieldError, OSError) as second:
        return AcquisitionAborted(
            f"{cause}; stopped while {recorded.step}; saving the partial data ({', '.join(held)}) "
            f"failed too: {second or 'interrupted again'}", interrupted=interrupted, saved=None)
    linked = recorded.video is not None and recorded.video.source is not None
    elsewhere = "" if saved.parent == out.parent else " (its own folder refused it)" if not linked else (
        f" (its own folder refused it; the linked video stays in {out.parent}: analyze the file with "
        "--allow-external, or move it there)")
    if whole:
        return AcquisitionAborted(f"{cause}; the recording ({', '.join(held)}) is saved whole in {saved}{elsewhere}",
                                  interrupted=interrupted, saved=saved)
    return AcquisitionAborted(
        f"{cause}; stopped while {recorded.step}; the partial data ({', '.join(held)}) is saved in "
        f"{saved}, marked incomplete{elsewhere}", interrupted=interrupted, saved=saved)


def _write(path: Path, config: LabConfig, recorded: Recorded, truth: dict[str, Any] | None,
           command: str | None, complete: bool | None = None) -> Path:
    """The session file of one test (complete=False: marked incomplete whatever its records say)."""
    session = dict(daq=recorded.daq, video=recorded.video, trigger=recorded.trigger,
                   structure=structure_mapping(config.structure), config_text=config.text,
                   truth=truth, video_mode=config.session.video_mode, command=command)
    if complete is False:
        return write_session_ext(path, complete=False, **session)
    return write_session(path, **session)
