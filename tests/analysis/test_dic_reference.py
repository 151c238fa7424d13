"""The reference's gradient and axis coefficients, computed only where the subsets are, equal the whole image's."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.dic.interpolation import prefilter_axis, reference_gradient
from fullfield.analysis.errors import ArgumentError


def _windows(rng, shape, n=25):
    h, w = shape
    yield 0, h, 0, w
    yield 0, 3, w - 2, w                              # at the image's corners: mirrored taps
    for _ in range(n):
        r0, c0 = int(rng.integers(0, h)), int(rng.integers(0, w))
        yield r0, int(rng.integers(r0 + 1, h + 1)), c0, int(rng.integers(c0 + 1, w + 1))


@pytest.mark.parametrize("shape", [(40, 640), (9, 13), (120, 96)])
def test_the_gradient_in_a_window_is_the_whole_image_s_to_the_bit(shape):
    rng = np.random.default_rng(3)
    image = rng.random(shape) * 4000.0
    gy, gx = reference_gradient(image)
    for r0, r1, c0, c1 in _windows(rng, shape):
        wy, wx = reference_gradient(image, (r0, r1, c0, c1))
        assert np.array_equal(wy, gy[r0:r1, c0:c1]) and np.array_equal(wx, gx[r0:r1, c0:c1])


def test_the_gradient_is_the_analytic_one_on_a_smooth_image():
    yy, xx = np.mgrid[0:120, 0:96].astype(float)
    gy, gx = reference_gradient(np.sin(yy / 7.0) * np.cos(xx / 9.0))
    inner = (slice(10, -10), slice(10, -10))        # the mirrored boundary reaches about 10 px in
    assert np.abs(gy - np.cos(yy / 7.0) / 7.0 * np.cos(xx / 9.0))[inner].max() < 5e-5
    assert np.abs(gx + np.sin(yy / 7.0) * np.sin(xx / 9.0) / 9.0)[inner].max() < 5e-5


def test_a_non_finite_pixel_reaches_a_window_as_it_reaches_the_whole_image():
    image = np.random.default_rng(4).random((30, 200))
    image[12, 190] = np.nan                           # far from the window, on its rows' span
    gy, gx = reference_gradient(image)
    wy, wx = reference_gradient(image, (5, 20, 10, 40))
    # gy of its column and gx of its row, nothing else
    rows, cols = np.mgrid[0:30, 0:200]
    assert np.array_equal(np.isnan(gy), cols == 190) and np.array_equal(np.isnan(gx), rows == 12)
    assert np.array_equal(wy, gy[5:20, 10:40], equal_nan=True) and np.array_equal(wx, gx[5:20, 10:40], equal_nan=True)


def _quintic_gradient_by_solving(image):
    """The gradient of the mirror-extended quintic spline through `image`, from dense solves."""
    value = np.array([1.0, 26.0, 66.0, 26.0, 1.0]) / 120.0
    slope = np.array([-1.0, -10.0, 0.0, 10.0, 1.0]) / 24.0

    def taps(weights, n):
        m = np.zeros((n, n))
        period = 2 * (n - 1)
        for r in range(n):
            for j, weight in enumerate(weights):
                i = abs(r + j - 2) % period
                m[r, period - i if i >= n else i] += weight
        return m

    h, w = image.shape
    coef = np.linalg.solve(taps(value, h), np.linalg.solve(taps(value, w), image.T).T)
    return taps(slope, h) @ coef @ taps(value, w).T, taps(value, h) @ coef @ taps(slope, w).T


def test_the_gradient_is_the_two_dimensional_spline_s_at_every_pixel():
    # the derivative down y from each column's own coefficients is the 2-D spline's: along x
    # the spline passes through the pixels
    image = np.random.default_rng(6).random((40, 64)) * 4000.0
    gy, gx = reference_gradient(image)
    ey, ex = _quintic_gradient_by_solving(image)
    assert np.abs(gy - ey).max() < 1e-8 * np.abs(ey).max() and np.abs(gx - ex).max() < 1e-8 * np.abs(ex).max()


@pytest.mark.parametrize("axis", [0, 1])
def test_axis_coefficients_across_a_span_are_the_whole_image_s_to_the_bit(axis):
    rng = np.random.default_rng(5)
    image = rng.integers(0, 4096, (48, 300)).astype(np.uint16)
    whole = prefilter_axis(image, "bspline7", axis)
    n = image.shape[1 - axis]
    for start, stop in [(0, n), (0, 1), (n - 4, n), *((int(a), int(a) + int(b)) for a, b in
                                                    zip(rng.integers(0, n - 20, 10), rng.integers(1, 20, 10)))]:
        part = prefilter_axis(image, "bspline7", axis, (start, stop))
        assert np.array_equal(part, whole[:, start:stop] if axis == 0 else whole[start:stop])


@pytest.mark.parametrize("call", [lambda im: reference_gradient(im, (0, 0, 0, 5)),
                                  lambda im: reference_gradient(im, (0, 5, 3, 11)),
                                  lambda im: prefilter_axis(im, "bspline7", 0, (4, 2)),
                                  lambda im: prefilter_axis(im, "bspline7", 1, (0, 11))])
def test_a_window_outside_the_image_is_refused(call):
    with pytest.raises(ArgumentError, match="within the|is not a range"):
        call(np.zeros((10, 10)))


@pytest.mark.parametrize("axis, subset", [(0, (11, 11)), (0, (11, 31)), (1, (21, 11))])
def test_the_runs_gram_matrix_is_their_dot_products_in_float64(axis, subset):
    # the axis kernel's sums of f f, f d and d d are quadratic forms in it; summed down its
    # diagonals, it must still be the full products of the float32 runs (not float32 products)
    from fullfield.analysis.dic.axis_kernel import RUNS, reference_runs

    rng = np.random.default_rng(7)
    image = (rng.random((120, 640)) * 4000.0).astype(np.float32)
    sh, sw = subset
    pts = np.array([[60, c] for c in np.linspace(40, 600, 12).astype(int)], dtype=np.int64)
    across = pts[:, 1 - axis]
    half = (sh // 2, sw // 2)[1 - axis]
    origin = int(across.min()) - half
    coef = prefilter_axis(image, "bspline7", axis, (origin, int(across.max()) + half + 1))
    placeholder = np.zeros((1, 1), dtype=np.float32)
    coefs = (coef, placeholder) if axis == 0 else (placeholder, coef)
    origins = (origin, 0) if axis == 0 else (0, origin)
    strips, run_sums, gram, _ = reference_runs(image, *coefs, origins, pts, np.arange(len(pts)),
                                               np.full(len(pts), axis), sh, sw, 8)
    n_across, n = (sw if axis == 0 else sh), sh * sw
    runs = np.stack([[strip[a * n_across:a * n_across + n] for a in range(RUNS)] for strip in strips])
    runs = runs.astype(np.float64)
    exact = np.einsum("paq,pbq->pab", runs, runs)
    assert np.abs(gram - exact).max() < 1e-13 * np.abs(exact).max()
    assert np.allclose(run_sums, runs.sum(axis=2), rtol=0, atol=1e-9 * np.abs(runs).sum(axis=2).max())
