"""The virtual lab: the hit on the trigger's time base, the response, the truth, the seeds."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.drivers.errors import DriverError
from fullfield.sim.lab import VirtualLab
from fullfield.sim.response import hammer_force


@pytest.fixture(scope="module")
def lab() -> VirtualLab:
    lab = VirtualLab({"hammer": {"double_hit": {"delay": 0.002, "ratio": 0.3}}})
    lab.arm("daq")
    lab.fire(5.0)
    return lab


def test_trigger_fires_when_the_force_crosses_the_level(lab):
    assert lab.force(np.array([0.0]))[0] == pytest.approx(5.0, rel=1e-12)
    assert lab.force(np.array([-1e-6]))[0] < 5.0 < lab.force(np.array([1e-6]))[0]
    assert lab.force(np.array([-1e-3]))[0] == 0.0


def test_double_hit_is_seen_by_the_trigger_scan(lab):
    hits = lab.hit_times(0.02)
    assert len(hits) == 2
    assert hits[0] == 0.0
    # The second pulse (30 % of the peak) starts 2 ms after the first and rises through 5 N
    # a bit later.
    h = lab.config.hammer
    expected = 0.002 + h.width / np.pi * (np.arcsin(5.0 / (0.3 * h.peak)) - np.arcsin(5.0 / h.peak))
    assert hits[1] == pytest.approx(expected, abs=2e-6)


def test_response_derivatives_agree(lab):
    # Acceleration is the second time derivative of the deflection (central differences).
    x = np.array([0.1, 0.3, 0.47])
    t = np.linspace(0.001, 0.01, 50)
    h = 2e-7
    d = lab.displacement(x, np.concatenate([t - h, t, t + h]))
    fd = (d[:, :50] - 2 * d[:, 50:100] + d[:, 100:]) / h**2
    a = lab.displacement(x, t, 2)
    assert np.max(np.abs(fd - a)) < 1e-4 * np.max(np.abs(a))


def test_a_free_beam_takes_the_hammer_s_impulse_as_momentum():
    # On a free beam the elastic modes carry no momentum (they are mass-orthogonal to the
    # translation), so the beam's momentum 1^T M u' after the hit is the hammer's impulse.
    free = VirtualLab({"suspension": None, "hammer": {"double_hit": {"delay": 0.002, "ratio": 0.3}}})
    free.arm("daq")
    free.fire(5.0)
    beam = free.modes.beam
    ones = np.zeros(beam.n_dof)
    ones[0::2] = 1.0
    t = np.array([0.003, 0.02, 0.1])
    u_dot = free.modes.shapes.T @ free.modal_coordinates(t, 1)          # (n_dof, n_t)
    momentum = ones @ (beam.mass_matrix() @ u_dot)
    impulse = sum(2 * p.peak * p.width / np.pi for p in free.pulses)
    assert np.allclose(momentum, impulse, rtol=1e-9)


def test_a_device_not_armed_at_the_hit_is_refused(lab):
    assert lab.require_hit("daq", 1.0) == lab.pulses
    with pytest.raises(DriverError, match="not armed"):
        lab.require_hit("camera", 1.0)
    fresh = VirtualLab()
    with pytest.raises(DriverError, match="no trigger within 3"):
        fresh.require_hit("daq", 3)
    with pytest.raises(DriverError, match="never crossed"):
        fresh.hit_pulses(500.0)


def test_truth_holds_the_true_structure_and_the_hit(lab):
    truth = lab.truth()
    assert truth["E_global"] == truth["E"] == 190e9
    # First free-free bending mode of the 500 x 15 mm steel beam: 4.730^2/(2 pi L^2) sqrt(EI/(rho A))
    # = 312 Hz for Euler-Bernoulli; shear, the accelerometers and the notch all lower it a little.
    assert 285 < truth["frequencies_hz"][0] < 312
    assert truth["frequencies_hz"].size == truth["damping_ratio"].size
    assert truth["element_E"].shape == truth["element_height"].shape == truth["element_centres"].shape
    assert truth["notch"]["position"] == 0.25
    assert np.min(truth["element_height"]) == pytest.approx(0.012)
    f = truth["modes"]["frequencies"]
    assert truth["modes"]["deflection"].shape == (f.size, truth["modes"]["node_positions"].size)
    assert truth["hammer"]["pulse_starts"].size == 2


def test_streams_depend_on_the_seed_only():
    a, b, c = VirtualLab({"seed": 3}), VirtualLab({"seed": 3}), VirtualLab({"seed": 4})
    x = a.rng("camera").standard_normal(5)
    a.rng("daq").standard_normal(100)  # using another stream changes nothing
    assert np.array_equal(x, a.rng("camera").standard_normal(5))
    assert np.array_equal(x, b.rng("camera").standard_normal(5))
    assert not np.array_equal(x, c.rng("camera").standard_normal(5))
    assert not np.array_equal(x, a.rng("daq").standard_normal(5))


def _stored_truth(truth, tmp_path):
    import h5py

    from fullfield.drivers.session import read_tree, write_tree

    with h5py.File(tmp_path / "truth.h5", "w") as f:
        write_tree(f.create_group("truth"), truth)
    with h5py.File(tmp_path / "truth.h5", "r") as f:
        return read_tree(f["truth"])


def test_truth_lists_every_notch_and_reads_back_in_order(tmp_path):
    notches = [{"position": 0.35, "width": 0.01, "depth": 0.002, "sides": "top"},
               {"position": 0.12, "width": 0.005, "depth": 0.004}]
    truth = VirtualLab({"notch": notches}).truth()
    assert "notch" not in truth                                  # /truth/notch: one notch only
    stored = _stored_truth(truth, tmp_path)
    read = [stored["notches"][k] for k in sorted(stored["notches"], key=int)]
    assert [(n["position"], n["width"], n["depth"], n["sides"]) for n in read] == [
        (0.35, 0.01, 0.002, "top"), (0.12, 0.005, 0.004, "both")]
    # The two notches are in the true beam's heights.
    h = truth["element_height"]
    x = truth["element_centres"]
    assert np.allclose(h[np.abs(x - 0.35) < 0.004], 0.013) and np.allclose(h[np.abs(x - 0.12) < 0.002], 0.011)


def test_truth_of_one_notch_is_as_before_and_no_notch_is_an_empty_list(tmp_path):
    one = _stored_truth(VirtualLab().truth(), tmp_path)
    assert one["notch"] == {"position": 0.25, "width": 0.02, "depth": 0.003, "sides": "both"}
    assert list(one["notches"]) == ["0"] and one["notches"]["0"] == one["notch"]
    none = _stored_truth(VirtualLab({"notch": None}).truth(), tmp_path)
    assert "notch" not in none and none["notches"] == {}


def test_truth_shows_a_smooth_soft_zone(tmp_path):
    truth = VirtualLab({"soft_zone": {"start": 0.3, "end": 0.34, "E": 100e9, "profile": "smooth"}}).truth()
    stored = _stored_truth(truth, tmp_path)
    assert stored["soft_zone"] == {"start": 0.3, "end": 0.34, "E": 100e9, "profile": "smooth"}
    e, x = stored["element_E"], stored["element_centres"]
    assert e[np.argmin(np.abs(x - 0.32))] == pytest.approx(100e9, rel=1e-3)
    i = np.argmin(np.abs(x - 0.31))                                              # half way down the dip
    assert e[i] == pytest.approx(190e9 - 90e9 * (1 - np.cos(2 * np.pi * (x[i] - 0.3) / 0.04)) / 2, rel=5e-5)  # (the element mean)
    assert 140e9 < e[i] < 150e9
