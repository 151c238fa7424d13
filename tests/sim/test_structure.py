"""The true beam: anomalies as element properties, modes against analytic values."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError
from fullfield.sim.config import SimConfig
from fullfield.sim.structure import build_structure, modal_model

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


# -- several notches ----------------------------------------------------------------------------
def _fraction(centres: np.ndarray, le: float, lo: float, hi: float) -> np.ndarray:
    return np.clip(np.minimum(centres + le / 2, hi) - np.maximum(centres - le / 2, lo), 0, None) / le


def test_several_notches_set_their_element_heights_with_compliance_weighting():
    notches = [{"position": 0.1502, "width": 0.010, "depth": 0.003},
               {"position": 0.3501, "width": 0.005, "depth": 0.002, "sides": "top"}]
    cfg = from_mapping(SimConfig, {"beam": {"n_elements": 1000}, "notch": notches}, "sim")
    assert [n.position for n in cfg.notches] == [0.1502, 0.3501] and cfg.notches[1].sides == "top"
    s = build_structure(cfg)
    le, h = 0.5 / 1000, 0.015
    f1 = _fraction(s.element_centres, le, 0.1452, 0.1552)
    f2 = _fraction(s.element_centres, le, 0.34760, 0.35260)
    expected = ((1 - f1 - f2) / h**3 + f1 / (h - 0.003) ** 3 + f2 / (h - 0.002) ** 3) ** (-1 / 3)
    assert np.allclose(s.element_height, expected, rtol=1e-12, atol=0)
    full1, full2 = f1 > 1 - 1e-9, f2 > 1 - 1e-9
    assert np.sum(full1) == 19 and np.sum((f1 > 1e-9) & ~full1) == 2          # two elements cut in part
    assert np.allclose(s.element_height[full1], 0.012) and np.allclose(s.element_height[full2], 0.013)
    assert np.allclose(s.element_height[(f1 == 0) & (f2 == 0)], h, rtol=1e-15, atol=0)


def test_one_notch_in_a_list_is_the_notch_and_an_empty_list_is_none():
    one = {"position": 0.31, "width": 0.008, "depth": 0.002}
    a = from_mapping(SimConfig, {"beam": {"n_elements": 500}, "notch": one}, "sim")
    b = from_mapping(SimConfig, {"beam": {"n_elements": 500}, "notch": [one]}, "sim")
    assert a.notches == b.notches == [a.notch]
    assert np.array_equal(build_structure(a).element_height, build_structure(b).element_height)
    for none in (None, []):
        c = from_mapping(SimConfig, {"beam": {"n_elements": 500}, "notch": none}, "sim")
        assert c.notches == [] and np.all(build_structure(c).element_height == c.beam.height)


@pytest.mark.parametrize("notch, match", [
    ([{"position": 0.2, "width": 0.02}, {"position": 0.215, "width": 0.02}],
     r"sim.notch\[1\] \(0.205 to 0.225 m\) overlaps sim.notch\[0\] \(0.19 to 0.21 m\)"),
    ([{"position": 0.3}, {"position": 0.1}, {"position": 0.31, "width": 0.004}], r"sim.notch\[2\] .* overlaps sim.notch\[0\]"),
    ([{"position": 0.2}, {"wdth": 0.01}], r"unknown key 'wdth' in section 'sim.notch\[1\]' .*did you mean 'width'"),
    ([{"position": 0.2}, {"position": 0.4, "width": -0.01}], r"sim.notch\[1\].width must be positive"),
    ([{"position": 0.2}, {"position": 0.4, "depth": 0.015}], r"sim.notch\[1\].depth \(0.015 m\) must be less"),
    ([{"position": 0.2}, {"position": 0.495}], r"sim.notch\[1\]: position 0.495 m with width 0.02 m is not on"),
    ([{"position": 0.2}, {"position": "middle"}], r"sim.notch\[1\].position: expected a number"),
    ([{"position": 0.2}, None], r"sim.notch\[1\]: expected a notch"),
    ({"positon": 0.3}, r"unknown key 'positon' in section 'sim.notch' .*did you mean 'position'"),
    ({"width": 0.0}, r"sim.notch.width must be positive"),
    (0.25, r"sim.notch: expected a notch .* a list of them or null, got float"),
])
def test_bad_or_overlapping_notches_are_config_errors_naming_the_notch(notch, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(SimConfig, {"notch": notch}, "sim")


def test_notches_may_touch():
    cfg = from_mapping(SimConfig, {"notch": [{"position": 0.2, "width": 0.02}, {"position": 0.22, "width": 0.02,
                                                                                  "depth": 0.001}]}, "sim")
    assert len(cfg.notches) == 2


# -- a smooth soft zone -------------------------------------------------------------------------
def test_a_smooth_soft_zone_is_the_compliance_mean_of_its_raised_cosine():
    from scipy.integrate import quad

    from fullfield.sim.structure import smooth_zone_modulus

    start, end, e0, ez = 0.20013, 0.26037, 190e9, 60e9
    cfg = _config(beam={"n_elements": 1000, "theory": "euler", "point_masses": []},
                  soft_zone={"start": start, "end": end, "E": ez, "profile": "smooth"})
    s = build_structure(cfg)
    le = 0.5 / 1000
    # The profile itself: E0 at the ends, E at the centre, symmetric.
    assert smooth_zone_modulus(np.array([start, (start + end) / 2, end]), start, end, e0, ez) == pytest.approx(
        [e0, ez, e0], rel=1e-12)
    # Each element's modulus is the inverse of its mean compliance (quadrature, element by element),
    # the elements the zone's ends cut included.
    for i in [399, 400, 401, 430, 460, 461, 519, 520, 521, 600]:
        lo, hi = s.element_centres[i] - le / 2, s.element_centres[i] + le / 2
        mean = quad(lambda x: 1 / smooth_zone_modulus(np.array([x]), start, end, e0, ez)[0], lo, hi,
                    points=[p for p in (start, end) if lo < p < hi], epsabs=0, epsrel=1e-13)[0] / le
        assert s.element_E[i] == pytest.approx(1 / mean, rel=1e-11)
    # The zone's whole compliance has the closed form (end - start) / sqrt(E0 E).
    total = np.sum(le / s.element_E)
    assert total == pytest.approx((0.5 - (end - start)) / e0 + (end - start) / np.sqrt(e0 * ez), rel=1e-12)
    # A dip: down to near E at the centre and back, with no step (unlike the sharp zone).
    inside = (s.element_centres > start) & (s.element_centres < end)
    centre = np.argmin(s.element_E)
    assert abs(s.element_centres[centre] - (start + end) / 2) < le
    assert s.element_E[centre] == pytest.approx(ez, rel=1e-3)
    assert np.all(np.diff(s.element_E[inside][: np.sum(inside) // 2 - 1]) < 0)
    outside = (s.element_centres + le / 2 <= start) | (s.element_centres - le / 2 >= end)
    assert np.allclose(s.element_E[outside], e0, rtol=1e-15, atol=0)
    assert np.max(np.abs(np.diff(s.element_E))) < 0.02 * e0
    sharp = build_structure(_config(beam={"n_elements": 1000, "theory": "euler", "point_masses": []},
                                    soft_zone={"start": start, "end": end, "E": ez}))
    assert np.max(np.abs(np.diff(sharp.element_E))) > 0.5 * (e0 - ez)


def test_a_bad_soft_zone_profile_is_a_config_error():
    with pytest.raises(ConfigError, match="sim.soft_zone.profile: 'cosine' is not one of 'sharp', 'smooth'"):
        from_mapping(SimConfig, {"soft_zone": {"start": 0.2, "end": 0.3, "E": 1e11, "profile": "cosine"}}, "sim")


# -- a soft, pendulum-like suspension -----------------------------------------------------------
@pytest.mark.parametrize("theory", ["timoshenko", "euler"])
def test_a_soft_suspension_bounces_and_rocks_at_the_rigid_beam_on_springs_frequencies(theory):
    # 540 N/m per pad: the robustness matrix's "pendulum"; damping 0.005 rings through the record.
    pads, k = np.array([0.112, 0.388]), 540.0
    cfg = from_mapping(SimConfig, {"beam": {"n_elements": 400, "theory": theory}, "notch": None,
                                   "suspension": {"positions": pads.tolist(), "stiffness": k, "damping": 0.005}},
                       "sim")
    modes = modal_model(build_structure(cfg), cfg)
    # The rigid beam on springs, about its centre: w(x) = w_c + theta (x - L / 2).
    b = cfg.beam
    rho_a = b.density * b.width * b.height
    masses = np.array([p.mass for p in b.point_masses])
    arms = np.array([p.position for p in b.point_masses]) - b.length / 2
    rotary = b.density * b.width * b.height**3 / 12 * b.length if theory == "timoshenko" else 0.0
    mass = np.array([[rho_a * b.length + masses.sum(), masses @ arms],
                     [masses @ arms, rho_a * b.length**3 / 12 + rotary + masses @ arms**2]])
    e = pads - b.length / 2
    stiffness = k * np.array([[2.0, e.sum()], [e.sum(), e @ e]])
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real)
    analytic = np.sqrt(w2) / (2 * np.pi)
    assert modes.kinds[:2] == ("suspension", "suspension")
    assert np.allclose(np.sort(modes.frequencies[:2]), analytic, rtol=1e-9)
    assert 6 < analytic[0] < analytic[1] < 8                        # rock 6.7 Hz, bounce 7.0 Hz
    assert np.all(modes.damping[:2] == 0.005)


def test_a_soft_suspension_s_motion_lasts_the_whole_record():
    from fullfield.sim.lab import VirtualLab

    lab = VirtualLab({"suspension": {"stiffness": 540.0, "damping": 0.005}})
    lab.arm("daq")
    lab.fire(5.0)
    t = np.linspace(0.0, 0.4, 4001)
    w = lab.displacement(np.array([0.0, 0.25, 0.5]), t)
    early, late = np.abs(w[:, t < 0.15]).max(axis=1), np.abs(w[:, t > 0.25]).max(axis=1)
    assert np.all(late > 0.8 * early)                              # exp(-0.005 * 2 pi 7 Hz * 0.25 s) = 0.95
    assert 1e-3 < np.max(np.abs(w)) < 6e-3                         # 2 to 12 px at 0.515 mm/px
