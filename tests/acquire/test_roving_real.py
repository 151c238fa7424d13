"""Roving hammer with the real backends: nidaqmx (fake interpreter) started by the serial trigger box (simulated)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from nidaqmx.errors import DaqError

from fullfield.acquire import config as lab_config
from fullfield.acquire.partial import AcquisitionAborted
from fullfield.acquire.roving import read_roving, run_roving
from fullfield.drivers.session import read_session
from tests.drivers.fake_daqmx import FakeInterpreter, install

FS = 51200.0
EDGE = 3000  # stream sample of the box's TTL edge (the DAQ's start trigger)
N = 2048
POSITIONS = [0.1, 0.2, 0.3]
FORCE_MV_PER_N = 2.25

LAB = {
    "session": {"timeout": 5.0, "roving": {"positions": POSITIONS}},
    "daq": {
        "backend": "nidaqmx", "device": "Dev1", "n_samples": N,
        "trigger": {"type": "start-digital", "source": "PFI0"},
        "channels": [
            {"name": "force", "kind": "force", "physical_channel": "ai0", "sensitivity": FORCE_MV_PER_N,
             "sensitivity_unit": "mV/N"},
            {"name": "acc1", "kind": "acceleration", "physical_channel": "ai1", "sensitivity": 100.0,
             "sensitivity_unit": "mV/g", "position": 0.25},
        ],
    },
    "trigger": {"backend": "serial", "url": "triggerbox://?hit_after=0.02", "double_hit_window": 0.0},
}


@pytest.fixture
def fake(monkeypatch):
    t = np.arange(8192)
    force = np.where((t >= EDGE + 10) & (t < EDGE + 36), 150.0 * np.sin(np.pi * (t - EDGE - 10) / 26), 0.0)
    volts = {"Dev1/ai0": force * FORCE_MV_PER_N * 1e-3, "Dev1/ai1": np.zeros(t.size)}
    return install(monkeypatch, FakeInterpreter(volts, digital_edge_at=EDGE))


def _config(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(LAB))
    return lab_config.load(str(path))


def test_devices_are_configured_once_and_re_armed_per_hit(tmp_path, fake):
    announced = []
    summary = run_roving(_config(tmp_path), tmp_path / "r.h5", announce=lambda i, n, x: announced.append((i, n, x)))
    assert announced == [(0, 3, 0.1), (1, 3, 0.2), (2, 3, 0.3)]
    # One DAQmx task, committed once, started once per hit, cleared at the end.
    assert len(fake.named("create_task")) == 1 and len(fake.named("start_task")) == 3 and fake.cleared
    positions, hits = read_roving(summary.path)
    assert positions.tolist() == POSITIONS
    for x, hit in zip(POSITIONS, hits):
        assert hit.data.shape == (2, N) and hit.sample_rate == FS
        assert hit.channels[0].position == x and hit.channels[1].position == 0.25
        # The force pulse of the stream, scaled back to N by DAQmx's sensitivity.
        assert np.argmax(hit.channel("force")) == 10 + 13 and hit.channel("force").max() == pytest.approx(150.0)
    with read_session(summary.path) as s:
        assert s.complete and s.trigger.source == "serial" and s.truth is None


def test_a_daq_failure_at_the_second_hit_keeps_the_first(tmp_path, fake):
    def announce(i, n, x):
        if i == 1:  # the DAQ breaks while the operator moves to the second position
            fake.fail["read_analog_f64"] = DaqError("Device has been removed.", -88705)

    with pytest.raises(AcquisitionAborted) as info:
        run_roving(_config(tmp_path), tmp_path / "r.h5", announce=announce)
    exc = info.value
    assert exc.exit_code == 2 and not exc.interrupted and exc.saved == tmp_path / "r.h5"
    assert "hit 2/3 at x = 0.2 m, reading the DAQ" in str(exc) and "(1 hit) is saved" in str(exc)
    assert fake.cleared  # the task was cleared: the device is closed
    positions, hits = read_roving(exc.saved)
    assert positions.tolist() == [0.1] and len(hits) == 1
    with read_session(exc.saved) as s:
        assert not s.complete
