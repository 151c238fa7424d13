"""``acquire check``: open each configured device, say what it found, close it.

Each device of the lab config (camera if any, DAQ, trigger) is made through
the registry and configured, which is where a backend opens its hardware (the
DAQmx task is built and committed, the serial box answers ``ID?``, the
watched folder is looked at, the virtual lab is built), then described in
one line and closed. Nothing is armed and nothing is recorded.
"""
from __future__ import annotations

import contextlib
import fnmatch
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fullfield.drivers.devices.backends  # noqa: F401  (registers the real backends)
import fullfield.sim  # noqa: F401  (registers the sim backends)
from fullfield.acquire.config import LabConfig
from fullfield.acquire.run import make_shared
from fullfield.drivers.errors import FullfieldError
from fullfield.drivers.devices.registry import create

__all__ = ["DeviceReport", "check_devices", "describe"]


@dataclass(frozen=True)
class DeviceReport:
    """The check of one device.

    Attributes
    ----------
    role : str
        ``camera``, ``daq`` or ``trigger``.
    backend : str
        The section's ``backend``.
    ok : bool
        True when the device was made, configured and closed without error.
    text : str
        What it found, or the one-line error.
    """

    role: str
    backend: str
    ok: bool
    text: str

    def line(self) -> str:
        """The report's line for this device.

        Returns
        -------
        str
            ``<role>  <backend>  <what it found>`` in padded columns, or
            ``<role>  <backend>  FAILED: <error>`` when not `ok`.
        """
        return f"{self.role:<8} {self.backend:<13} {self.text if self.ok else 'FAILED: ' + self.text}"


def check_devices(config: LabConfig) -> Iterator[DeviceReport]:
    """Check each device of `config` in turn (camera, DAQ, trigger); a failure does not stop the others.

    Parameters
    ----------
    config : LabConfig

    Yields
    ------
    DeviceReport
        One per configured device, as soon as it is checked.
    """
    shared = make_shared(config, None)
    for role in ("camera", "daq", "trigger"):
        section = getattr(config, role)
        if section is None:
            continue
        backend = str(section["backend"])
        try:
            with contextlib.ExitStack() as stack:
                device = stack.enter_context(create(role, section, shared))
                device.configure()
                text = describe(backend, role, device, shared)
        except FullfieldError as exc:
            yield DeviceReport(role, backend, False, str(exc))
        else:
            yield DeviceReport(role, backend, True, text)


def describe(backend: str, role: str, device: Any, shared: dict) -> str:
    """One line on a configured device: what the backend found or will use.

    Parameters
    ----------
    backend : str
        The section's ``backend`` (e.g. ``sim``, ``nidaqmx``, ``serial``, ``software``,
        ``photron-file``).
    role : str
        ``camera``, ``daq`` or ``trigger``.
    device : Device
        The device, made through the registry and configured.
    shared : dict
        Objects shared by the test's devices (made by `acquire.run.make_shared`, plus what
        the devices put there, e.g. the virtual lab under ``"sim_lab"`` or the DAQ's
        ``"stream"``). The virtual lab is described in full by the first sim device only:
        a mark of that (``"_lab_described"``) is left here.

    Returns
    -------
    str
        One line; ``<device name>: configured`` for a backend without a describer.
    """
    describer = _DESCRIBERS.get((role, backend))
    return describer(device, shared) if describer else f"{device.name}: configured"


# -- one describer per backend -------------------------------------------------
def _sim_lab(shared: dict) -> str:
    """The virtual lab, described with the first sim device only (all share it)."""
    if shared.get("_lab_described"):
        return "virtual lab (as above)"
    shared["_lab_described"] = True
    lab = shared["sim_lab"]
    c = lab.config
    n_elastic = int(lab.modes.elastic.sum())
    return (f"virtual lab: {c.beam.length * 1e3:g} mm beam, {n_elastic} elastic modes up to "
            f"{c.max_frequency:g} Hz, hammer at {c.hammer.position:g} m")


def _sim_camera(device: Any, shared: dict) -> str:
    s = device.settings
    row, col, h, w = s.roi
    return (f"{_sim_lab(shared)}; camera {h} x {w} px (rows x columns) at row {row}, column {col} of the "
            f"{s.sensor[0]} x {s.sensor[1]} px sensor (width x height), "
            f"{s.fps:g} fps, {s.n_frames} frames")


def _sim_daq(device: Any, shared: dict) -> str:
    s = device.settings
    where = ", ".join(f"{c.name} ({c.kind}{'' if c.position is None else f' at {c.position:g} m'})"
                      for c in s.channels)
    return f"{_sim_lab(shared)}; {len(s.channels)} channels: {where}; {s.sample_rate:g} Hz, {s.n_samples} samples"


def _sim_trigger(device: Any, shared: dict) -> str:
    return f"{_sim_lab(shared)}; fires at {device.settings.level:g} N of the hammer's force"


def _nidaq(device: Any, shared: dict) -> str:
    s = device.settings
    chans = ", ".join(f"{ch.name} ({ch.kind}) on {s.physical(ch)}" for ch in s.channels)
    trig = s.trigger.type if s.trigger.type == "none" else f"{s.trigger.type} on {s.trigger.source or 'force'}"
    return (f"device {s.device}, task committed: {len(s.channels)} channels: {chans}; {s.sample_rate:g} Hz "
            f"{s.acquisition}, trigger {trig}")


def _serial(device: Any, shared: dict) -> str:
    return f"box {device.identity!r} at {device.settings.url}, status {device.status()}"


def _software(device: Any, shared: dict) -> str:
    s = device.settings
    stream = "the DAQ's stream is there" if "stream" in shared else "no continuous DAQ stream in this config"
    return (f"watches channel {s.channel!r} for a {s.slope} crossing of {s.level:g} "
            f"(hysteresis {s.hysteresis:g}); {stream}")


def _photron_file(device: Any, shared: dict) -> str:
    from fullfield.drivers.formats.photron.video import HEADER_SUFFIXES

    s = device.settings
    folder = Path(s.folder)
    # Recordings there now (one per stem) would not count as this test's: the camera waits for a new one.
    n = len({p.stem for p in folder.iterdir()
             if p.suffix.lower() in HEADER_SUFFIXES and fnmatch.fnmatch(p.name, s.pattern)})
    return f"watches {folder.resolve()} for {s.pattern!r}: {n} recording{'s' if n != 1 else ''} there now"


_DESCRIBERS: dict[tuple[str, str], Callable[[Any, dict], str]] = {
    ("camera", "sim"): _sim_camera,
    ("daq", "sim"): _sim_daq,
    ("trigger", "sim"): _sim_trigger,
    ("daq", "nidaqmx"): _nidaq,
    ("trigger", "serial"): _serial,
    ("trigger", "software"): _software,
    ("camera", "photron-file"): _photron_file,
}
