"""Detection, position and excess compliance of an anomaly, on profiles with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.updating.severity import anomaly_figures, relative_stiffness

L, N, H = 0.5, 200, 0.015
X = (np.arange(N) + 0.5) * L / N
DX = np.full(N, L / N)
SPAN = (X > 0.05 * L) & (X < 0.95 * L)


def _notched(position, width, depth):
    return np.where(np.abs(X - position) < width / 2, H - depth, H)


def test_a_notch_is_found_where_it_is_with_the_compliance_it_adds():
    heights = _notched(0.31, 0.02, 0.003)
    stiffness, cov = relative_stiffness(heights, np.diag(np.full(N, 1e-5 ** 2)), H)
    f = anomaly_figures(X, DX, stiffness, cov, SPAN)
    true_c = 0.02 * ((H / (H - 0.003)) ** 3 - 1)
    assert f.detected and "detected" in f.reason
    assert f.position_m == pytest.approx(0.31, abs=L / N)
    assert f.compliance_m == pytest.approx(true_c, rel=0.02)
    assert f.span_compliance_m == pytest.approx(true_c, rel=0.02)
    assert 0 < f.position_std_m < 1e-3 and 0 < f.compliance_std_m < 0.01 * true_c
    assert f.region_m[0] < 0.31 < f.region_m[1]


def test_noise_alone_is_flagged_about_as_often_as_the_test_says(rng):
    # Heights with independent noise of a known covariance: the largest dip of a healthy beam is
    # above the threshold drawn from that covariance in about 5 % of beams (a plain bound on the
    # largest dip's compliance would flag most of them: it is the largest of many wiggles).
    sigma = 2e-4
    cov = np.diag(np.full(N, sigma ** 2))
    flagged = 0
    trials = 200
    for _ in range(trials):
        heights = H + sigma * rng.standard_normal(N)
        stiffness, k_cov = relative_stiffness(heights, cov, H)
        f = anomaly_figures(X, DX, stiffness, k_cov, SPAN)
        flagged += f.detected
        if not f.detected:
            assert np.isnan(f.position_m) and "no anomaly detected" in f.reason
        else:
            plain = f.compliance_m - 1.96 * f.compliance_std_m > 0
            assert plain
    assert flagged / trials < 0.10          # 5 % nominal, 200 trials


def test_bad_profiles_are_refused_by_name():
    stiffness, cov = relative_stiffness(np.full(N, H), np.eye(N) * 1e-10, H)
    with pytest.raises(ArgumentError, match="span holds no element"):
        anomaly_figures(X, DX, stiffness, cov, np.zeros(N, bool))
    with pytest.raises(ArgumentError, match="positive and finite"):
        anomaly_figures(X, DX, -stiffness, cov, SPAN)
    with pytest.raises(ArgumentError, match="one value per element"):
        anomaly_figures(X[:-1], DX, stiffness, cov, SPAN)
    with pytest.raises(ArgumentError, match="nominal height"):
        relative_stiffness(np.full(N, H), cov, 0.0)


def test_the_route_sentence_says_what_was_found_with_its_intervals():
    from fullfield.analysis.pipeline.summary import route_sentence

    summary = {"camera_E_global": 190.4e9, "camera_E_global_ci": np.array([189.5e9, 191.3e9]),
               "camera_anomaly_detected": True, "camera_anomaly_position_m": 0.251,
               "camera_anomaly_position_ci_m": np.array([0.247, 0.255]), "camera_anomaly_compliance_m": 0.016,
               "camera_anomaly_compliance_ci_m": np.array([0.013, 0.019]), "camera_n_modes": 4,
               "band_hz": np.array([0.0, 3200.0])}
    assert route_sentence(summary, "camera") == ("An anomaly at 251 +- 4 mm adds the bending compliance of "
                                                 "16.0 +- 3.0 mm of healthy beam; E 190.4 +- 0.9 GPa; "
                                                 "4 modes, 0-3200 Hz.")
    summary["camera_anomaly_detected"] = False
    assert route_sentence(summary, "camera").startswith("No anomaly detected")
    summary.update(camera_anomaly_detected=True, anomaly_width_m=0.02, camera_depth_at_width_m=0.0031)
    assert "depth for a 20 mm wide notch 3.10 mm" in route_sentence(summary, "camera")
    assert route_sentence(summary, "accelerometer") == ""
