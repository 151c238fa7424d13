"""The exact speckle renderer against an independent erf reference and analytic derivatives."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.special import erf

from fullfield.drivers.errors import ArgumentError
from fullfield.sim.speckle import FWHM_PER_SIGMA, SpecklePattern, make_pattern, render, render_density


def _reference_density(pattern, shape, shift=(0.0, 0.0), derivative=None):
    """Whole-image (untruncated) density, or its derivative along axis 0/1, in plain numpy."""
    h, w = shape
    rows, cols = np.arange(h, dtype=float), np.arange(w, dtype=float)
    out = np.zeros(shape)
    for (cy, cx), s, a in zip(pattern.centres + np.asarray(shift), pattern.sigmas, pattern.amplitudes):
        def prof(x, c, d):
            if d:
                return -(np.exp(-((x + 0.5 - c) ** 2) / (2 * s * s)) - np.exp(-((x - 0.5 - c) ** 2) / (2 * s * s)))
            k = 1.0 / (np.sqrt(2.0) * s)
            return s * np.sqrt(np.pi / 2.0) * (erf((x + 0.5 - c) * k) - erf((x - 0.5 - c) * k))
        out += a * np.outer(prof(rows, cy, derivative == 0), prof(cols, cx, derivative == 1))
    return out


@pytest.fixture
def small_pattern():
    return make_pattern(24, 40, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(3))


def test_density_matches_untruncated_erf_reference(small_pattern):
    shape = (24, 40)
    got = render_density(small_pattern, shape, shift=(0.37, -1.21))
    ref = _reference_density(small_pattern, shape, shift=(0.37, -1.21))
    assert np.max(np.abs(got - ref)) < 1e-7 * np.max(ref)


def test_both_density_kernels_equal_scipy_s_erf_over_the_same_windows():
    # The compiled erf (erfcx pieces and a Gaussian recurrence) against scipy's, through the plain
    # numpy renderer's same 6-sigma windows; speckles from 1 to 4 px wide, cut by the image's edges.
    from fullfield.sim.plain_render import plain_density

    rng = np.random.default_rng(8)
    pattern = make_pattern(30, 90, grid_step=5.0, speckle_size=4.0, size_variation=0.6, rng=rng)
    shift = rng.uniform(-2.0, 2.0, (pattern.n, 2))
    parallel = render_density(pattern, (30, 90), shift=shift)
    serial = render_density(pattern, (30, 90), shift=shift, parallel=False, out=np.full((30, 90), np.nan))
    assert np.array_equal(parallel, serial)
    assert np.max(np.abs(serial - plain_density(pattern, (30, 90), shift))) < 1e-12
    with pytest.raises(ArgumentError, match="out must be"):
        render_density(pattern, (30, 90), shift=shift, parallel=False, out=np.empty((30, 91)))


@pytest.mark.parametrize("axis", [0, 1])
def test_small_shift_changes_image_by_analytic_derivative(small_pattern, axis):
    shape, h = (24, 40), 0.01
    step = np.zeros(2)
    step[axis] = h
    background, contrast = 0.85, 0.7
    d0 = _reference_density(small_pattern, shape)
    dd = _reference_density(small_pattern, shape, derivative=axis)
    slope = -background * contrast * np.exp(-d0) * dd  # dI/dshift, exact
    i0 = render(small_pattern, shape)
    ip = render(small_pattern, shape, shift=step)
    im = render(small_pattern, shape, shift=-step)
    # central difference: error O(h^2) ~ 1e-4 relative; forward difference O(h) ~ 1e-2
    rel_c = np.linalg.norm((ip - im) / (2 * h) - slope) / np.linalg.norm(slope)
    rel_f = np.linalg.norm((ip - i0) - h * slope) / np.linalg.norm(h * slope)
    assert rel_c < 2e-4
    assert rel_f < 2e-2


def test_total_density_is_conserved_under_shift():
    p = SpecklePattern(np.array([[10.3, 12.7], [20.0, 30.4]]), np.array([1.2, 1.7]), np.array([1.0, 2.0]))
    shape = (40, 50)
    expected = np.sum(2 * np.pi * p.sigmas**2 * p.amplitudes)
    for shift in [None, (0.01, 0.0), (0.5, -2.25), np.array([[0.1, 0.2], [-3.0, 1.0]])]:
        assert render_density(p, shape, shift).sum() == pytest.approx(expected, rel=1e-9)


def test_speckle_cut_by_the_image_edge_keeps_only_the_inside_part():
    p = SpecklePattern(np.array([[0.0 - 0.5, 10.0]]), np.array([1.5]), np.array([1.0]))
    # centre on the top pixel's upper boundary: exactly half the mass is inside
    assert render_density(p, (20, 21)).sum() == pytest.approx(np.pi * 1.5**2, rel=1e-8)


def test_seed_repeatable_and_statistics_as_documented():
    a = make_pattern(100, 200, rng=np.random.default_rng(7))
    b = make_pattern(100, 200, rng=np.random.default_rng(7))
    c = make_pattern(100, 200, rng=np.random.default_rng(8))
    np.testing.assert_array_equal(a.centres, b.centres)
    np.testing.assert_array_equal(a.sigmas, b.sigmas)
    assert not np.array_equal(a.centres, c.centres)
    assert a.n == (17 + 5) * (34 + 5)  # nodes from -2 to ceil(size/step) + 2
    assert np.mean(a.sigmas * FWHM_PER_SIGMA) == pytest.approx(3.5, rel=0.02)
    assert np.all(np.abs(a.sigmas * FWHM_PER_SIGMA / 3.5 - 1) <= 0.2 + 1e-12)
    reg = make_pattern(30, 30, randomness=0.0, size_variation=0.0, origin=(1.0, 2.0))
    assert np.allclose(np.mod(reg.centres - [1.0, 2.0], 6.0), 0.0)


def test_render_range_and_face_outline(small_pattern):
    img = render(small_pattern, (24, 40))
    assert img.min() >= 0.85 * 0.3 - 1e-12 and img.max() <= 0.85 + 1e-12
    top = np.linspace(5.2, 6.0, 40)
    lit = render(small_pattern, (24, 40), face=(top, 18.7), dark=0.05)
    assert np.allclose(lit[:4], 0.05) and np.allclose(lit[20:], 0.05)
    np.testing.assert_allclose(lit[8:17], img[8:17])
    # a uniform face: each column's summed coverage equals the face height
    flat = render(SpecklePattern(np.zeros((0, 2)), np.zeros(0), np.zeros(0)), (24, 40),
                  background=1.0, face=(top, 18.7), dark=0.0)
    np.testing.assert_allclose(flat.sum(axis=0), 18.7 - top, rtol=1e-12)


def test_bad_input_is_refused(small_pattern):
    with pytest.raises(ArgumentError, match="shift"):
        render(small_pattern, (10, 10), shift=np.zeros((3, 2)))
    with pytest.raises(ArgumentError, match="shape"):
        render(small_pattern, (0, 10))
    with pytest.raises(ArgumentError, match="randomness"):
        make_pattern(10, 10, randomness=2.0)
    with pytest.raises(ArgumentError, match="bottom_row"):
        render(small_pattern, (10, 10), face=(5.0, 4.0))
