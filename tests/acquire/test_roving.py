"""Roving hammer on the virtual lab: one DAQ block per hit position into one session file."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.acquire import config as lab_config
from fullfield.acquire.cli import main
from fullfield.acquire.roving import read_roving
from fullfield.drivers.errors import ConfigError, FormatError
from fullfield.drivers.session import read_session
from fullfield.sim.lab import VirtualLab

POSITIONS = [0.05, 0.15, 0.30, 0.45]
SIM = {"beam": {"n_elements": 300}}
ROVING = f"""
session: {{roving: {{positions: {POSITIONS}}}}}
camera: null
daq: {{duration: 0.03}}
sim: {{beam: {{n_elements: 300}}}}
"""
LEVEL = 5.0  # the default sim trigger level, N
NOISE = 0.03  # the default accelerometers' noise, m/s^2 rms


@pytest.fixture(scope="module")
def roving_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("roving")
    (tmp / "lab.yaml").write_text(ROVING)
    out = tmp / "roving.h5"
    assert main(["--sim", "--config", str(tmp / "lab.yaml"), "--out", str(out), "--quiet"]) == 0
    return out


def _truth_lab(x: float) -> VirtualLab:
    """The analytic response of a hit at `x` (the lab of the test, hammer moved)."""
    lab = VirtualLab({**SIM, "hammer": {"position": x}})
    lab.fire(LEVEL)
    return lab


def test_positions_and_one_block_per_hit_are_stored(roving_file):
    positions, hits = read_roving(roving_file)
    assert positions.tolist() == POSITIONS
    assert len(hits) == 4 and all(h.data.shape == (3, 1536) for h in hits)
    for x, hit in zip(POSITIONS, hits):
        assert [c.name for c in hit.channels] == ["force", "acc1", "acc2"]
        force, acc1, acc2 = hit.channels
        assert force.position == x and acc1.position == 0.1 and acc2.position == 0.3  # accelerometers fixed
    # The file is an ordinary session of the first hit, complete, with the hits' truth.
    with read_session(roving_file) as s:
        assert s.complete and s.video is None
        assert np.array_equal(s.daq.data, hits[0].data)
        assert s.truth["roving"]["positions"].tolist() == POSITIONS


def test_each_hit_s_force_peaks_at_its_time(roving_file):
    _, hits = read_roving(roving_file)
    for x, hit in zip(POSITIONS, hits):
        pulse = _truth_lab(x).pulses[0]
        t_peak = pulse.start + pulse.width / 2  # a half-sine peaks in its middle
        force = hit.channel("force")
        assert hit.time[np.argmax(force)] == pytest.approx(t_peak, abs=1.0 / hit.sample_rate)
        assert force.max() == pytest.approx(300.0, rel=0.01)


def test_accelerations_follow_the_analytic_response_of_their_own_hit_position(roving_file):
    _, hits = read_roving(roving_file)
    expected = [_truth_lab(x).displacement(np.array([0.1, 0.3]), hits[0].time, derivative=2) for x in POSITIONS]
    for i, hit in enumerate(hits):
        measured = hit.data[1:]
        for j, model in enumerate(expected):
            rms = np.sqrt(np.mean((measured - model) ** 2))
            if i == j:
                # Only the sensor noise (and 24-bit ADC steps) is left.
                assert rms == pytest.approx(NOISE, rel=0.1)
            else:
                # Another position's response is far off: the hits differ as the model says.
                assert rms > 30 * NOISE, (i, j, rms)
    # Each hit's noise is its own (independent seeds), not the same draw every time.
    r0 = hits[0].data[1] - expected[0][0]
    r1 = hits[1].data[1] - expected[1][0]
    assert abs(np.corrcoef(r0, r1)[0, 1]) < 0.1


def test_the_preset_hits_the_paper_s_nine_points_without_camera():
    cfg = lab_config.load(preset="roving-hammer")
    assert cfg.camera is None
    assert cfg.session.roving.positions == pytest.approx([0.05 * k for k in range(1, 10)])


@pytest.mark.parametrize("text, match", [
    ("session: {roving: {positions: [0.1]}}", "camera: null"),
    ("session: {roving: {positions: [0.1, 0.6]}}\ncamera: null", r"positions\[1\] = 0.6 m is off the beam"),
    ("session: {roving: {positions: []}}\ncamera: null", "positions is empty"),
])
def test_roving_config_errors(tmp_path, text, match):
    path = tmp_path / "lab.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        lab_config.load(str(path), sim=True)


def test_reading_roving_hits_from_a_plain_session_is_a_format_error(tmp_path):
    from fullfield.drivers.records import ChannelInfo, DaqRecord
    from fullfield.drivers.session import write_session

    daq = DaqRecord(np.zeros((1, 4)), 100.0, (ChannelInfo("force", "force", "N"),))
    path = write_session(tmp_path / "plain.h5", daq=daq, video=None, trigger=None, structure={})
    with pytest.raises(FormatError, match="no /roving group"):
        read_roving(path)


def test_a_roving_config_is_not_run_as_one_test(tmp_path):
    from fullfield.acquire.run import run_test

    cfg = lab_config.load(preset="roving-hammer")
    with pytest.raises(ConfigError, match="run_roving"):
        run_test(cfg, tmp_path / "t.h5")
    assert not list(tmp_path.iterdir())
