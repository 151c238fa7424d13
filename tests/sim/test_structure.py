"""The true beam: anomalies as element properties, modes against analytic values."""
from __future__ import annotations

import numpy as np
import pytest

from drivers.config import from_mapping
from drivers.errors import ConfigError
from sim.config import SimConfig
from sim.structure import build_structure, modal_model

BETA_L = np.array([4.730040745, 7.853204624, 10.99560784])  # free-free Euler-Bernoulli


def _config(**overrides) -> SimConfig:
    base = {"beam": {"n_elements": 400, "theory": "euler", "point_masses": []},
            "notch": None, "suspension": None}
    base.update(overrides)
    return from_mapping(SimConfig, base, "sim")


def test_uniform_free_beam_matches_the_analytic_frequencies():
    cfg = _config()
    modes = modal_model(build_structure(cfg), cfg)
    b = cfg.beam
    ei_over_rho_a = b.E * b.height**2 / (12 * b.density)
    analytic = BETA_L**2 / (2 * np.pi * b.length**2) * np.sqrt(ei_over_rho_a)
    assert modes.kinds[:2] == ("rigid", "rigid")
    assert np.all(modes.frequencies[:2] == 0)
    assert np.allclose(modes.frequencies[2:5], analytic, rtol=1e-5)


def test_notch_sets_element_heights_with_compliance_weighting():
    cfg = from_mapping(SimConfig, {"beam": {"n_elements": 1000},
                                   "notch": {"position": 0.2501, "width": 0.005, "depth": 0.003}}, "sim")
    s = build_structure(cfg)
    inside = np.abs(s.element_centres - 0.2501) < 0.0025 - 0.00025
    outside = np.abs(s.element_centres - 0.2501) > 0.0025 + 0.00025
    assert np.allclose(s.element_height[inside], 0.012)
    assert np.allclose(s.element_height[outside], 0.015)
    edge = ~inside & ~outside
    # The two partly cut elements: their flexibility 1/h^3 is the length-weighted mean.
    le = 0.5 / 1000
    for i in np.flatnonzero(edge):
        lo, hi = s.element_centres[i] - le / 2, s.element_centres[i] + le / 2
        f = max(0.0, min(hi, 0.2526) - max(lo, 0.2476)) / le
        assert s.element_height[i] ** -3 == pytest.approx((1 - f) / 0.015**3 + f / 0.012**3)


def test_soft_zone_lowers_the_modulus_in_its_elements_only():
    cfg = _config(soft_zone={"start": 0.25, "end": 0.26, "E": 36e9})
    s = build_structure(cfg)
    inside = (s.element_centres > 0.25) & (s.element_centres < 0.26)
    assert np.allclose(s.element_E[inside], 36e9)
    assert np.allclose(s.element_E[~inside], 190e9)


@pytest.mark.parametrize("theory", ["euler", "timoshenko"])
def test_rotation_is_the_slope_for_euler_and_the_section_rotation_for_timoshenko(theory):
    cfg = _config(beam={"n_elements": 200, "theory": theory, "point_masses": []})
    modes = modal_model(build_structure(cfg), cfg)
    x = np.linspace(0.01, 0.49, 97)
    h = 1e-6
    slope = (modes.deflection(x + h) - modes.deflection(x - h)) / (2 * h)
    rot = modes.rotation(x)
    scale = np.maximum(np.max(np.abs(slope), axis=1), 1.0)  # rigid translation: slope 0
    rel = np.max(np.abs(rot - slope), axis=1) / scale
    nodes = modes.beam.node_positions
    assert np.allclose(modes.rotation(nodes), modes.shapes[:, 1::2], rtol=0, atol=1e-12)
    if theory == "euler":
        assert np.all(rel < 1e-6)
    else:
        # The section rotation lags the slope by the shear angle, which grows with the mode.
        assert rel[2] < 5e-3
        assert np.all(np.diff(rel[2:]) > 0)


def test_suspension_turns_rigid_modes_into_low_modes():
    cfg = from_mapping(SimConfig, {"beam": {"n_elements": 400}}, "sim")
    modes = modal_model(build_structure(cfg), cfg)
    assert modes.kinds[:2] == ("suspension", "suspension")
    # Two pads of k on a beam of mass m bounce near sqrt(2 k / m) / 2 pi.
    m = build_structure(cfg).beam.total_mass
    bounce = np.sqrt(2 * cfg.suspension.stiffness / m) / (2 * np.pi)
    assert 0.8 * bounce < modes.frequencies[0] < 1.2 * bounce
    assert np.all(modes.frequencies[2:] > 250) and np.all(modes.frequencies <= cfg.max_frequency)
    assert np.all(modes.damping[:2] == cfg.suspension.damping)


def test_anomalies_off_the_beam_are_config_errors():
    with pytest.raises(ConfigError, match="sim.notch"):
        from_mapping(SimConfig, {"notch": {"position": 0.499, "width": 0.005}}, "sim")
    with pytest.raises(ConfigError, match="sim.notch.depth"):
        from_mapping(SimConfig, {"notch": {"depth": 0.02}}, "sim")
    with pytest.raises(ConfigError, match="sim.hammer.position"):
        from_mapping(SimConfig, {"hammer": {"position": 0.6}}, "sim")
    with pytest.raises(ConfigError, match="point_masses"):
        from_mapping(SimConfig, {"beam": {"point_masses": [{"position": -0.1, "mass": 0.004}]}}, "sim")
    with pytest.raises(ConfigError, match="unknown key 'notchh'"):
        from_mapping(SimConfig, {"notchh": None}, "sim")
