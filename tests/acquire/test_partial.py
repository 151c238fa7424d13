"""Ctrl-C or a device failure mid-test: devices closed, what was recorded saved (incomplete), nothing lost."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from fullfield.acquire.cli import main
from fullfield.acquire.roving import read_roving
from fullfield.drivers.errors import DriverError
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import VideoRecord
from fullfield.drivers.devices.registry import register
from fullfield.drivers.session import read_session
from fullfield.drivers.session.roving import read_roving_group
from fullfield.sim.devices import SimTrigger, lab_from_shared

#: What the test camera does: {"fail_in": "read" or "wait", "error": the exception to raise}.
CAMERA_PLAN: dict = {}
#: Every test camera made, to check they were closed.
CAMERAS: list = []


class FailingCamera(Device):
    """A camera that breaks in `wait` or `read` as `CAMERA_PLAN` says."""

    def __init__(self) -> None:
        super().__init__("test camera")
        self.closed = False
        CAMERAS.append(self)

    def _configure(self, settings: dict) -> None:
        pass

    def _wait(self, timeout: float) -> None:
        if CAMERA_PLAN["fail_in"] == "wait":
            raise CAMERA_PLAN["error"]

    def _read(self) -> VideoRecord:
        if CAMERA_PLAN["fail_in"] == "read":
            raise CAMERA_PLAN["error"]
        return VideoRecord(np.zeros((2, 4, 4), np.uint16), 1000.0, 12)

    def _close(self) -> None:
        self.closed = True


#: The hit (1-based) at which the roving test's trigger gives Ctrl-C.
TRIGGER_PLAN: dict = {}


class InterruptedTrigger(SimTrigger):
    """The sim trigger, interrupted by Ctrl-C while waiting for hit ``TRIGGER_PLAN['at_hit']``."""

    def _wait(self, timeout: float) -> None:
        TRIGGER_PLAN["waits"] += 1
        if TRIGGER_PLAN["waits"] == TRIGGER_PLAN["at_hit"]:
            raise KeyboardInterrupt
        super()._wait(timeout)


register("camera", "test-failing", lambda settings, shared: FailingCamera())
register("trigger", "test-interrupted", lambda settings, shared: InterruptedTrigger(lab_from_shared(shared), settings))

SHORT = """
camera: {backend: test-failing}
daq: {duration: 0.02}
sim: {beam: {n_elements: 300}}
"""


@pytest.fixture(autouse=True)
def _reset():
    CAMERA_PLAN.clear()
    CAMERAS.clear()
    TRIGGER_PLAN.clear()


def _run(tmp_path: Path, text: str = SHORT, out: str = "test.h5", *extra: str) -> tuple[int, Path]:
    cfg = tmp_path / "lab.yaml"
    cfg.write_text(text)
    path = tmp_path / out
    return main(["--sim", "--config", str(cfg), "--out", str(path), "--quiet", *extra]), path


def test_ctrl_c_in_the_camera_read_saves_the_daq_and_trigger_marked_incomplete(tmp_path, capsys):
    CAMERA_PLAN.update(fail_in="read", error=KeyboardInterrupt())
    code, out = _run(tmp_path)
    err = capsys.readouterr().err
    assert code == 130
    assert err.count("\n") == 1 and err.startswith("acquire: interrupted: interrupted (Ctrl-C)")
    assert "reading the camera" in err and f"saved in {out}, marked incomplete" in err
    assert CAMERAS and all(c.closed for c in CAMERAS)
    with read_session(out) as s:
        assert not s.complete
        assert s.video is None and s.trigger.source == "sim"
        assert s.daq.data.shape == (3, 1024) and s.daq.complete  # the DAQ block itself is whole
        assert np.max(s.daq.channel("force")) == pytest.approx(300.0, rel=0.01)
        assert s.truth["hammer"]["position"] == 0.1
    assert not list(tmp_path.glob(".*.part"))  # no temporary file left behind


def test_a_device_failure_saves_beside_an_existing_file_and_leaves_it_untouched(tmp_path, capsys):
    old = tmp_path / "test.h5"
    old.write_bytes(b"an earlier session, not to be touched")
    # Without --overwrite the test would not start at all (tests/acquire/test_overwrite.py); with it,
    # only a whole recording may replace the old file: a partial one goes beside it.
    CAMERA_PLAN.update(fail_in="read", error=DriverError("test camera: the link dropped"))
    code, out = _run(tmp_path, SHORT, "test.h5", "--overwrite")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("acquire: error: device failure: test camera: the link dropped")
    assert old.read_bytes() == b"an earlier session, not to be touched"
    saved = re.search(r"saved in (\S+), marked incomplete", err).group(1)
    assert re.fullmatch(r"test\.incomplete-\d{8}T\d{6}Z\.h5", Path(saved).name)
    with read_session(saved) as s:
        assert not s.complete and s.daq.data.shape == (3, 1024)


def test_ctrl_c_before_anything_was_recorded_writes_nothing(tmp_path, capsys):
    CAMERA_PLAN.update(fail_in="wait", error=KeyboardInterrupt())
    code, out = _run(tmp_path)
    err = capsys.readouterr().err
    assert code == 130 and "before anything was recorded: no session file written" in err
    assert "waiting for the camera's data" in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["lab.yaml"]
    assert all(c.closed for c in CAMERAS)


def test_an_interrupted_roving_test_keeps_the_hits_already_recorded(tmp_path, capsys):
    TRIGGER_PLAN.update(waits=0, at_hit=3)
    text = """
session: {roving: {positions: [0.05, 0.15, 0.30, 0.45]}}
camera: null
trigger: {backend: test-interrupted}
daq: {duration: 0.02}
sim: {beam: {n_elements: 300}}
"""
    code, out = _run(tmp_path, text, "roving.h5")
    err = capsys.readouterr().err
    assert code == 130 and "hit 3/4 at x = 0.3 m, waiting for the trigger" in err
    assert "(2 hits) is saved in" in err
    positions, hits = read_roving(out)
    assert positions.tolist() == [0.05, 0.15] and len(hits) == 2
    _, _, info = read_roving_group(out)
    assert not info["complete"] and info["planned_positions"].tolist() == [0.05, 0.15, 0.30, 0.45]
    with read_session(out) as s:
        assert not s.complete and np.array_equal(s.daq.data, hits[0].data)


def test_a_new_test_never_replaces_an_earlier_recording(tmp_path, capsys):
    # An earlier test's video under the default name stays; the new one gets its own name.
    (tmp_path / "test.cihx").write_bytes(b"earlier header")
    (tmp_path / "test.mraw").write_bytes(b"earlier frames")
    text = "camera: {duration: 0.004, pretrigger: 0.001}\ndaq: {duration: 0.02}\nsim: {beam: {n_elements: 300}}\n"
    code, out = _run(tmp_path, text)
    assert code == 0
    assert (tmp_path / "test.cihx").read_bytes() == b"earlier header"
    assert (tmp_path / "test.mraw").read_bytes() == b"earlier frames"
    with read_session(out) as s:
        assert re.fullmatch(r"test-\d{8}T\d{6}Z\.cihx", Path(s.video.source).name)
        assert s.video.frames.shape == (32, 72, 1024)
