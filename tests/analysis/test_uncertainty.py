"""The update's linearised covariance and resolution, against Monte Carlo on problems with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.errors import ArgumentError
from fullfield.analysis.updating.uncertainty import (ResidualBlock, ar1_correlation, linearised_uncertainty,
                                                     resolution_length)


def _ar1_noise(rng, n, rho, sigma, size):
    """``size`` draws of a stationary AR(1) sequence of length n (std sigma, lag-one correlation rho)."""
    e = np.empty((size, n))
    e[:, 0] = rng.standard_normal(size)
    for i in range(1, n):
        e[:, i] = rho * e[:, i - 1] + np.sqrt(1 - rho**2) * rng.standard_normal(size)
    return sigma * e


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_the_covariance_matches_the_spread_of_least_squares_estimates(rng, rho):
    # y = a theta + e, e correlated along the rows: the spread of the least-squares estimate
    # over many noise draws is what the sandwich says, with the noise model read off one fit's
    # residuals; ignoring the correlation would understate it (checked too).
    n, m = 400, 3
    x = np.linspace(0, 1, n)
    a = np.column_stack([np.ones(n), x, np.sin(3 * x)])
    noise = _ar1_noise(rng, n, rho, 0.1, 2000)
    estimates = np.linalg.lstsq(a, noise.T, rcond=None)[0].T          # theta_true = 0
    mc = np.cov(estimates.T)
    ratios = []
    for draw in noise[:40]:
        theta = np.linalg.lstsq(a, draw, rcond=None)[0]
        residual = a @ theta - draw
        lin = linearised_uncertainty(a, residual, [ResidualBlock(slice(0, n), correlated=True)], 1e-12, None)
        ratios.append(np.diag(lin.covariance) / np.diag(mc))
    ratio = np.median(np.array(ratios), axis=0)
    assert np.all((ratio > 0.6) & (ratio < 1.5)), ratio
    if rho > 0:
        white = linearised_uncertainty(a, residual, [ResidualBlock(slice(0, n), correlated=False)], 1e-12, None)
        assert np.all(np.diag(white.covariance) < 0.5 * np.diag(mc))


def test_the_resolution_says_what_a_regularised_estimate_is_of(rng):
    # Tikhonov on a smoothing operator: E[theta_hat] = R theta_true, checked on a noise-free fit.
    n, m = 60, 30
    a = rng.standard_normal((n, m))
    d = np.diff(np.eye(m), axis=0)
    prior = d.T @ d
    c = 5.0
    truth = np.where(np.abs(np.arange(m) - 15) < 2, 1.0, 0.0)
    estimate = np.linalg.solve(a.T @ a + c * prior, a.T @ (a @ truth))
    lin = linearised_uncertainty(a, np.zeros(n) + 1e-9, [ResidualBlock(slice(0, n), False)], c, prior)
    assert np.allclose(lin.resolution @ truth, estimate, atol=1e-10)
    assert 0 < lin.dof_used < m


def test_a_held_direction_has_no_spread(rng):
    n, m = 50, 6
    a = rng.standard_normal((n, m))
    g = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]) / 3
    lin = linearised_uncertainty(a, rng.standard_normal(n), [ResidualBlock(slice(0, n), False)], 1e-6, None, g)
    assert abs(g @ lin.covariance @ g) < 1e-12 * np.trace(lin.covariance)
    assert np.all(lin.std[3:] > 0)


def test_resolution_length_of_a_box_average_is_its_width():
    k = 20
    r = np.zeros((k, k))
    for i in range(k):
        r[i, max(0, i - 2): i + 3] = 1.0 / 5              # a 5-element box
    length = resolution_length(r, 0.01)
    assert np.allclose(length[2:-2], 0.05)
    assert np.all(length >= 0.01)
    assert np.allclose(resolution_length(np.eye(k), 0.01), 0.01)


def test_ar1_correlation_and_bad_blocks(rng):
    e = _ar1_noise(rng, 5000, 0.7, 1.0, 1)[0]
    assert ar1_correlation(e) == pytest.approx(0.7, abs=0.05)
    assert ar1_correlation(np.array([1.0, -1.0, 1.0, -1.0])) == 0.0       # anti-correlated: none
    with pytest.raises(ArgumentError, match="cover every residual once"):
        linearised_uncertainty(np.ones((4, 2)), np.ones(4), [ResidualBlock(slice(0, 3), False)], 1.0, None)
