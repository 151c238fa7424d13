"""The reference's gradient and axis coefficients, computed only where the subsets are, equal the whole image's."""
from __future__ import annotations

import numpy as np
import pytest

from analysis.dic.interpolation import prefilter_axis, reference_gradient
from analysis.errors import ArgumentError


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
    assert np.isnan(wy).all()
    assert np.array_equal(wy, gy[5:20, 10:40], equal_nan=True) and np.array_equal(wx, gx[5:20, 10:40], equal_nan=True)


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
