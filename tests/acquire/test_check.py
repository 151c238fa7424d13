"""``acquire check``: each device opened through the registry, described in one line, closed."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from fullfield.acquire.cli import main
from tests.drivers.fake_daqmx import FakeInterpreter, install

SMALL_SIM = "sim: {beam: {n_elements: 300}}\n"


def _write(tmp_path, text: str, name: str = "lab.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_check_sim_reports_the_virtual_lab_and_each_device(tmp_path, capsys):
    assert main(["check", "--sim", "--config", _write(tmp_path, SMALL_SIM)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert err == "" and [line.split()[:2] for line in lines] == [["camera", "sim"], ["daq", "sim"],
                                                                   ["trigger", "sim"]]
    assert "virtual lab: 500 mm beam" in lines[0] and "hammer at 0.1 m" in lines[0]
    assert "72 x 1024 px (rows x columns) at row 476, column 0" in lines[0] and "8000 fps" in lines[0] and "3200 frames" in lines[0]
    assert "force (force at 0.1 m), acc1 (acceleration at 0.1 m), acc2 (acceleration at 0.3 m)" in lines[1]
    assert "51200 Hz, 20480 samples" in lines[1]
    assert "fires at 5 N" in lines[2]
    # Nothing recorded: no files appear.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lab.yaml"]


REAL_LAB = {
    "camera": {"backend": "photron-file", "folder": None, "pattern": "beam*"},
    "daq": {
        "backend": "nidaqmx", "device": "Dev1", "n_samples": 4096,
        "trigger": {"type": "start-digital", "source": "PFI0"},
        "channels": [
            {"name": "force", "kind": "force", "physical_channel": "ai0", "sensitivity": 2.25,
             "sensitivity_unit": "mV/N"},
            {"name": "acc1", "kind": "acceleration", "physical_channel": "ai1", "sensitivity": 100.0,
             "sensitivity_unit": "mV/g", "position": 0.1},
        ],
    },
    "trigger": {"backend": "serial", "url": "triggerbox://?hit_after=0.05"},
}


@pytest.fixture
def fake_daq(monkeypatch):
    volts = {"Dev1/ai0": np.zeros(8192), "Dev1/ai1": np.zeros(8192)}
    return install(monkeypatch, FakeInterpreter(volts))


def test_check_real_backends_nidaqmx_serial_box_and_watched_folder(tmp_path, capsys, fake_daq):
    folder = tmp_path / "incoming"
    folder.mkdir()
    for name in ("beam_001.cihx", "beam_001.mraw", "other.cihx"):
        (folder / name).write_bytes(b"")
    lab = yaml.safe_load(yaml.safe_dump(REAL_LAB))
    lab["camera"]["folder"] = str(folder)
    assert main(["check", "--config", _write(tmp_path, yaml.safe_dump(lab))]) == 0
    out, err = capsys.readouterr()
    camera, daq, trigger = out.splitlines()
    assert err == ""
    assert camera.split()[:2] == ["camera", "photron-file"]
    assert str(folder) in camera and "1 recording there now" in camera  # other.cihx does not match beam*
    assert daq.split()[:2] == ["daq", "nidaqmx"]
    assert "device Dev1, task committed" in daq
    assert "force (force) on Dev1/ai0, acc1 (acceleration) on Dev1/ai1" in daq
    assert "start-digital on PFI0" in daq
    assert trigger.split()[:2] == ["trigger", "serial"]
    assert "'fullfield-triggerbox-sim 1.0 P1' at triggerbox://" in trigger and "status IDLE" in trigger
    # The DAQmx task was built, committed, and cleared again (the device closed); it never started.
    assert fake_daq.named("task_control") and fake_daq.cleared
    assert not fake_daq.named("start_task")


def test_a_failing_device_is_a_one_line_error_and_the_others_are_still_checked(tmp_path, capsys, fake_daq):
    lab = yaml.safe_load(yaml.safe_dump(REAL_LAB))
    lab["camera"]["folder"] = str(tmp_path / "no-such-folder")
    assert main(["check", "--config", _write(tmp_path, yaml.safe_dump(lab))]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1
    assert err.startswith("acquire: error: camera (photron-file): camera.folder ")
    assert "no-such-folder" in err and "is not a folder" in err
    assert [line.split()[0] for line in out.splitlines()] == ["daq", "trigger"]


def test_a_box_that_does_not_answer_fails_the_check(tmp_path, capsys, fake_daq):
    # A port with nothing behind it: pyserial's loop:// echoes our own ID? back, never an identity.
    lab = yaml.safe_load(yaml.safe_dump(REAL_LAB))
    del lab["camera"]
    lab["trigger"] = {"backend": "serial", "url": "loop://", "boot_timeout": 0.3}
    assert main(["check", "--config", _write(tmp_path, yaml.safe_dump(lab))]) == 2
    err = capsys.readouterr().err
    assert err.startswith("acquire: error: trigger (serial): ") and "no answer to ID?" in err
    assert err.count("\n") == 1


def test_check_with_a_bad_config_fails_before_opening_anything(tmp_path, capsys):
    assert main(["check", "--sim", "--config", _write(tmp_path, "camera: {fps: 3000.0}\n" + SMALL_SIM)]) == 2
    out, err = capsys.readouterr()
    assert "Nyquist" in err and "camera (sim)" in err
    assert [line.split()[0] for line in out.splitlines()] == ["daq", "trigger"]
