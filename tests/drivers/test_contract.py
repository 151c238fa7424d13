"""The device contract, checked on every backend that runs without hardware.

Each backend is one `Case` in `CASES`: its role, its registry name, its
settings, how to prepare the test's ``shared`` dict (and files) and how to
make "the hit" happen once the device is armed. Adding a backend to the
contract is adding one line to `CASES`.
"""
from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import fullfield.drivers.devices.backends  # noqa: F401  (registers the real backends)
import fullfield.sim  # noqa: F401  (registers the sim backends)
from fullfield.drivers.devices import registry
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.protocols import DAQ, Camera, Trigger
from fullfield.drivers.records import DaqRecord, TriggerEvent, VideoRecord
from tests.conftest import PHOTRON_DATA

PROTOCOLS = {"camera": Camera, "daq": DAQ, "trigger": Trigger}
RECORDS = {"camera": VideoRecord, "daq": DaqRecord, "trigger": TriggerEvent}


# -- rigs: what each backend needs around it ---------------------------------
def sim_shared(tmp: Path) -> dict:
    # A short record keeps the contract fast; the rest is the default virtual lab.
    return {"sim_config": {"beam": {"n_elements": 400}}, "video_path": str(tmp / "video.cihx")}


def sim_hit(shared: dict, role: str, tmp: Path) -> None:
    """The sim hammer hits when a sim trigger on the same lab is waited for."""
    if role != "trigger":
        trigger = registry.create("trigger", {"backend": "sim"}, shared)
        trigger.configure()
        trigger.arm()
        trigger.wait(1.0)


def photron_shared(tmp: Path) -> dict:
    (tmp / "incoming").mkdir()
    return {}


def photron_hit(shared: dict, role: str, tmp: Path) -> None:
    """The camera software saves a recording into the watched folder."""
    for name in ("beam.cihx", "beam.mraw"):
        shutil.copy(PHOTRON_DATA / name, tmp / "incoming" / name)


def no_shared(tmp: Path) -> dict:
    return {}


def box_hits_by_itself(shared: dict, role: str, tmp: Path) -> None:
    """The simulated box's hammer hits ``hit_after`` s after ARM: nothing to do."""


STREAM_RATE = 10000.0
STREAM_HIT_AT = 2000  # sample of the synthetic stream where the hammer pulse starts


def stream_shared(tmp: Path) -> dict:
    """A short synthetic DAQ stream: force (a 200 N half-sine over 0.5 ms) and a quiet second channel."""
    rng = np.random.default_rng(7)
    n = 6000
    force = 0.05 * rng.standard_normal(n)
    width = int(0.0005 * STREAM_RATE)
    force[STREAM_HIT_AT:STREAM_HIT_AT + width] += 200.0 * np.sin(np.pi * (np.arange(width) + 0.5) / width)
    data = np.vstack([force, 0.01 * rng.standard_normal(n)])

    def blocks() -> Iterator[np.ndarray]:
        for start in range(0, n, 256):
            yield data[:, start:start + 256]

    return {"stream": blocks, "stream_sample_rate": STREAM_RATE, "stream_channels": ("force", "acc1")}


def stream_hits_by_itself(shared: dict, role: str, tmp: Path) -> None:
    """The hit is in the stream."""


@dataclass(frozen=True)
class Case:
    """One backend under the contract.

    Attributes
    ----------
    role, backend : str
        Registry role and name.
    settings : dict or callable(tmp) -> dict
        The section's settings (without ``backend``).
    shared : callable(tmp) -> dict
        Builds the test's shared dict (and any files).
    hit : callable(shared, role, tmp)
        Makes the trigger event happen after the device is armed.
    bad_settings : dict
        Settings its schema must refuse with a ConfigError.
    """

    role: str
    backend: str
    settings: Any
    shared: Callable[[Path], dict]
    hit: Callable[[dict, str, Path], None]
    bad_settings: dict = field(default_factory=lambda: {"no_such_key": 1})

    def make(self, tmp: Path) -> tuple[Any, dict]:
        shared = self.shared(tmp)
        settings = self.settings(tmp) if callable(self.settings) else dict(self.settings)
        return registry.create(self.role, {"backend": self.backend, **settings}, shared), shared

    def fire(self, shared: dict, tmp: Path) -> None:
        self.hit(shared, self.role, tmp)


CASES = [
    Case("camera", "sim", {"duration": 0.005, "pretrigger": 0.001}, sim_shared, sim_hit),
    Case("daq", "sim", {"duration": 0.05}, sim_shared, sim_hit),
    Case("trigger", "sim", {}, sim_shared, sim_hit, {"level": -1.0}),
    Case("camera", "photron-file",
         lambda tmp: {"folder": str(tmp / "incoming"), "settle_s": 0.0, "poll_s": 0.01},
         photron_shared, photron_hit, {"settle_s": -1.0}),
    Case("trigger", "serial", {"url": "triggerbox://?hit_after=0.05", "double_hit_window": 0.0},
         no_shared, box_hits_by_itself, {"baudrate": 0}),
    Case("trigger", "software", {"channel": "force", "level": 20.0, "pretrigger_samples": 100, "n_samples": 1000},
         stream_shared, stream_hits_by_itself, {"hysteresis": -1.0}),
]
IDS = [f"{c.role}-{c.backend}" for c in CASES]


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_implements_its_protocol(case, tmp_path):
    device, _ = case.make(tmp_path)
    assert isinstance(device, PROTOCOLS[case.role])
    device.close()


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_full_life_cycle_returns_its_record(case, tmp_path):
    device, shared = case.make(tmp_path)
    with device:
        device.configure()
        device.arm()
        case.fire(shared, tmp_path)
        device.wait(10.0)
        record = device.read()
        assert isinstance(record, RECORDS[case.role])
        # Reading again gives the record again; a new test can be armed after a read.
        assert isinstance(device.read(), RECORDS[case.role])
    assert device.state == "closed"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_calls_out_of_order_are_driver_errors(case, tmp_path):
    device, _ = case.make(tmp_path)
    with pytest.raises(DriverError, match="call configure"):
        device.arm()
    with pytest.raises(DriverError):
        device.read()
    device.configure()
    with pytest.raises(DriverError, match="call arm"):
        device.wait(1.0)
    device.arm()
    with pytest.raises(DriverError, match="positive"):
        device.wait(0.0)
    device.close()
    device.close()  # twice is harmless
    with pytest.raises(DriverError, match="closed"):
        device.configure()


@pytest.mark.parametrize("case", [c for c in CASES if c.role != "trigger"],
                         ids=[i for c, i in zip(CASES, IDS) if c.role != "trigger"])
def test_waiting_with_no_hit_times_out_with_a_driver_error(case, tmp_path):
    device, _ = case.make(tmp_path)
    with device:
        device.configure()
        device.arm()
        with pytest.raises(DriverError):
            device.wait(0.2)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_bad_settings_are_config_errors_when_made(case, tmp_path):
    shared = case.shared(tmp_path)
    settings = case.settings(tmp_path) if callable(case.settings) else dict(case.settings)
    with pytest.raises(ConfigError):
        registry.create(case.role, {"backend": case.backend, **settings, **case.bad_settings}, shared)
