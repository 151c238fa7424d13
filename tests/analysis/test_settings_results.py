"""Analysis settings, the results file and the summary figures."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.pipeline import read_cached_stages, read_summary, write_results
from fullfield.analysis.pipeline.settings import AnalysisSettings, parse_settings, settings_yaml
from fullfield.analysis.pipeline.summary import depth_from_compliance, excess_compliance, largest_reduction, second_reduction
from fullfield.drivers.errors import ArgumentError, ConfigError


def test_defaults_are_the_papers_choices():
    s = parse_settings()
    assert s.updating.weighting == "square" and s.updating.accelerometer_weighting == "unitary"
    assert s.updating.parameters == ["height", "E_global"]
    # The band and the modes from the data (every mode the record resolves), not the paper's three.
    assert s.updating.n_modes == "auto" and s.frf.band_hz == "auto" and s.dic.subset == "auto"
    assert parse_settings(settings_yaml(s)) == s
    text = settings_yaml(s)
    assert "  band_hz: auto\n" in text and "  n_modes: auto\n" in text   # what --print-config shows


def test_the_band_and_the_modes_may_still_be_given():
    s = parse_settings(overrides=["frf.band_hz=[0, 2000]", "updating.n_modes=3"])
    assert s.frf.band_hz == (0.0, 2000.0) and s.updating.n_modes == 3
    assert parse_settings(settings_yaml(s)) == s
    with pytest.raises(ConfigError, match="analysis.frf.band_hz: 'atuo' is not a list or one of 'auto'"):
        parse_settings(overrides=["frf.band_hz=atuo"])
    with pytest.raises(ConfigError, match="analysis.updating.n_modes: 'all' is not an integer or one of 'auto'"):
        parse_settings(overrides=["updating.n_modes=all"])


def test_overrides_and_their_errors():
    s = parse_settings("dic:\n  step: 2\n", overrides=["updating.weighting=unitary", "frf.band_hz=[0, 1500]"])
    assert s.dic.step == 2 and s.updating.weighting == "unitary" and s.frf.band_hz == (0.0, 1500.0)
    with pytest.raises(ConfigError, match=r"unknown key 'weightin' in section 'analysis.updating' \(did you mean 'weighting'"):
        parse_settings(overrides=["updating.weightin=unitary"])
    with pytest.raises(ConfigError, match="expected section.key=value"):
        parse_settings(overrides=["updating"])
    with pytest.raises(ConfigError, match="'cubic' is not one of"):
        parse_settings(overrides=["updating.weighting=cubic"])
    with pytest.raises(ConfigError, match="unknown key 'dicc' in section 'analysis'"):
        parse_settings("dicc: {}\n")


def test_results_round_trip_and_damaged_cache(tmp_path):
    path = tmp_path / "results.h5"
    stages = {"dic": ("k1", {"positions_m": np.arange(4.0), "fps": 5000.0}),
              "update": ("k2", {"camera": {"height": np.ones(3), "stop_reason": "converged"}})}
    write_results(path, stages, {"frequencies_hz": [1.0, 2.0], "camera_E_global": 1.9e11}, {"input": "x.h5"})
    cached = read_cached_stages(path)
    assert cached["dic"][0] == "k1"
    np.testing.assert_array_equal(cached["dic"][1]["positions_m"], np.arange(4.0))
    assert cached["update"][1]["camera"]["stop_reason"] == "converged"
    summary = read_summary(path)
    assert summary["camera_E_global"] == 1.9e11
    np.testing.assert_array_equal(summary["frequencies_hz"], [1.0, 2.0])
    path.write_bytes(b"garbage")
    assert read_cached_stages(path) == {}


def test_largest_reduction_finds_a_notch_not_a_spike():
    x = np.linspace(0, 0.5, 1000)
    h = np.full(1000, 0.015)
    h[690:700] = 0.012          # a notch 10 elements wide, 3 mm deep
    h[200] = 0.010              # a single noisy element, deeper but alone
    position, depth = largest_reduction(x, h, 0.015)
    assert abs(position - x[694]) < 3 * (x[1] - x[0])
    assert depth == pytest.approx(0.003)


def test_largest_reduction_searches_only_the_span():
    x = np.linspace(0, 0.5, 1000)
    h = np.full(1000, 0.015)
    h[:8] = 0.011       # an undetermined free end
    h[300:310] = 0.013
    position, depth = largest_reduction(x, h, 0.015, span=(0.025, 0.475))
    assert 0.149 < position < 0.156 and depth == pytest.approx(0.002)


def test_the_single_element_dip_and_the_second_dip_are_not_hidden():
    x = np.linspace(0, 0.5, 1000)
    h = np.full(1000, 0.015)
    h[690:700] = 0.012          # the notch
    h[200] = 0.010              # one element, deeper than the notch: the smoothing hides it
    position, depth = largest_reduction(x, h, 0.015)
    element_position, element_depth = largest_reduction(x, h, 0.015, smooth=1)
    assert element_position == pytest.approx(x[200]) and element_depth == pytest.approx(0.005)
    # The next dip farther than 25 mm from the notch is the spike's, smoothed over 5 elements.
    second_position, second_depth = second_reduction(x, h, 0.015, position, 0.025)
    assert second_position == pytest.approx(x[200]) and second_depth == pytest.approx(0.001)
    assert second_depth < 0.8 * depth                   # not ambiguous
    h[300:310] = 0.0122                                  # a second notch almost as deep: ambiguous
    second_position, second_depth = second_reduction(x, h, 0.015, position, 0.025)
    assert abs(second_position - x[304]) < 3 * (x[1] - x[0]) and second_depth >= 0.8 * depth
    assert np.isnan(second_reduction(x, h, 0.015, 0.25, 1.0)[0])   # nothing left to search


def test_excess_compliance_of_a_notch_and_of_the_same_compliance_spread_wider():
    x = (np.arange(1000) + 0.5) * 0.0005            # 0.5 mm elements on a 0.5 m beam
    h = np.full(1000, 0.010)
    h[600:620] = 0.007                                # 10 mm wide, 3 mm deep
    expected = 0.010 * ((0.010 / 0.007) ** 3 - 1.0)
    assert excess_compliance(x, h, x[610], 0.025, 0.010) == pytest.approx(expected, rel=1e-12)
    assert excess_compliance(x, np.full(1000, 0.010), 0.3, 0.025, 0.010) == 0.0
    # A notch twice as wide and shallower with the same compliance: the same figure, another depth.
    wide = np.full(1000, 0.010)
    wide[590:630] = 0.010 * (1.0 + expected / 0.020) ** (-1.0 / 3.0)
    assert excess_compliance(x, wide, x[610], 0.025, 0.010) == pytest.approx(expected, rel=1e-12)
    assert 0.010 - wide[600] < 0.7 * 0.003
    # Outside the window nothing counts.
    assert excess_compliance(x, h, 0.1, 0.025, 0.010) == 0.0


def test_the_depth_of_a_notch_of_known_width_follows_from_its_compliance():
    x = (np.arange(1000) + 0.5) * 0.0005
    h = np.full(1000, 0.010)
    h[600:620] = 0.007
    compliance = excess_compliance(x, h, x[610], 0.025, 0.010)
    assert depth_from_compliance(compliance, 0.010, 0.010) == pytest.approx(0.003, rel=1e-12)
    assert depth_from_compliance(0.0, 0.010, 0.010) == 0.0
    assert depth_from_compliance(-1e-4, 0.010, 0.010) == 0.0       # a bulge is no notch
    with pytest.raises(ArgumentError, match="width and height"):
        depth_from_compliance(compliance, 0.0, 0.010)
    with pytest.raises(ConfigError, match="anomaly_width_m must be > 0"):
        parse_settings(overrides=["updating.anomaly_width_m=0"])


@pytest.mark.parametrize("override, words", [
    ("updating.n_modes=0", "analysis.updating.n_modes must be auto or at least 1, got 0"),
    ("dic.step=0", "analysis.dic.step must be at least 1 px, got 0"),
    ("dic.rows=0", "analysis.dic.rows must be at least 1, got 0"),
    ("updating.routes=[]", "analysis.updating.routes must be a non-empty list"),
    ("ema.max_order=0", "analysis.ema.max_order must be at least 2, got 0"),
    ("report.dpi=0", "analysis.report.dpi must be between 20 and 1200, got 0"),
    ("dic.roi=[0, 0, -5, 10]", "analysis.dic.roi must be auto or \\[row0, col0, height, width\\]"),
    ("frf.band_hz=[100, 50]", "analysis.frf.band_hz must be auto or \\[low, high\\] Hz with 0 <= low < high"),
    ("updating.mac_threshold=1.5", "analysis.updating.mac_threshold must be in \\(0, 1\\]"),
    ("ema.lsfd_start_fraction=1", "analysis.ema.lsfd_start_fraction must be between 0 and 1"),
])
def test_settings_out_of_their_range_are_refused_when_parsed(override, words):
    with pytest.raises(ConfigError, match=words):
        parse_settings(overrides=[override])
