"""Run one impact test: config -> devices -> trigger -> record -> session file.

The order is fixed: make every device (each validates its settings, so an
impossible config fails before anything runs), configure them, arm the
camera, arm the DAQ, arm the trigger, wait for the trigger and then for each
device's data (with the session's timeout), read, and write the session file
atomically (with ``/truth`` for a simulated test). Devices are closed whatever
happens.
"""
from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import drivers.backends  # noqa: F401  (registers the real backends)
import sim  # noqa: F401  (registers the sim backends)
from acquire.config import LabConfig, structure_mapping
from drivers.registry import create
from drivers.session import write_session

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
    trigger_time : float
        Time of the trigger on its source's clock, s.
    double_hit : bool
    file_bytes : int
        Size of the session file and of its linked video files.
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
        """The summary as short lines of text."""
        out = [f"session  {self.path}  ({self.file_bytes / 1e6:.1f} MB with its video)"]
        force = "n/a" if self.peak_force is None else f"{self.peak_force:.1f} N"
        out.append(f"daq      {len(self.channels)} channels ({', '.join(self.channels)}) at "
                   f"{self.sample_rate:g} Hz; peak force {force}")
        if self.n_frames:
            h, w = self.frame_shape
            out.append(f"camera   {self.n_frames} frames of {w} x {h} px at {self.fps:g} fps")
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
        (``<stem>.cihx`` + ``<stem>.mraw``).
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
        When a device's settings are invalid (before anything runs).
    DriverError
        When a device fails or times out.
    """
    out = Path(out)
    shared: dict[str, Any] = {"video_path": str(out.with_suffix(".cihx"))}
    if progress is not None:
        shared["progress"] = progress
    if config.uses_sim():
        shared["sim_config"] = config.sim
    devices: dict[str, Any] = {}
    with contextlib.ExitStack() as stack:
        for role in ("camera", "daq", "trigger"):
            section = getattr(config, role)
            if section is not None:
                devices[role] = stack.enter_context(create(role, section, shared))
        for device in devices.values():
            device.configure()
        for role in ("camera", "daq", "trigger"):
            if role in devices:
                devices[role].arm()
        timeout = config.session.timeout
        for role in ("trigger", "daq", "camera"):
            if role in devices:
                devices[role].wait(timeout)
        trigger = devices["trigger"].read()
        daq = devices["daq"].read()
        video = devices["camera"].read() if "camera" in devices else None
        truth = None
        if "sim_lab" in shared:
            truth = shared["sim_lab"].truth()
            camera = devices.get("camera")
            if camera is not None and hasattr(camera, "truth"):
                truth["camera"] = camera.truth()
        path = write_session(out, daq=daq, video=video, trigger=trigger,
                             structure=structure_mapping(config.structure), config_text=config.text,
                             truth=truth, video_mode=config.session.video_mode, command=command)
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
