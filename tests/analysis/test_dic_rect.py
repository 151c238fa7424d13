"""Rectangular DIC subsets ``(height, width)``: exact shifts, borders, noise, bad specs."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.dic import STATUS, grid_points, track
from fullfield.analysis.errors import ArgumentError
from fullfield.sim.speckle import make_pattern, render

H, W = 96, 200
WIDE, TALL = (17, 61), (61, 17)


@pytest.fixture(scope="module")
def pattern():
    return make_pattern(H, W, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(23))


def _video(pattern, shifts):
    return np.stack([render(pattern, (H, W), shift=s) for s in shifts])


def fourier_shift(img: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """Exact shift of a periodic, band-limited image (content moves by +dy, +dx)."""
    ky = np.fft.fftfreq(img.shape[0])[:, None]
    kx = np.fft.fftfreq(img.shape[1])[None, :]
    return np.real(np.fft.ifft2(np.fft.fft2(img) * np.exp(-2j * np.pi * (ky * dy + kx * dx))))


SHIFTS = np.array([[0, 0], [0.01, -0.02], [0.137, 0.29], [0.31, -0.45], [0.52, 0.77], [1.26, -1.41]])


@pytest.mark.parametrize("subset, roi", [(WIDE, (20, 40, 56, 120)), (TALL, (38, 20, 20, 160))])
def test_exact_subpixel_shifts_of_rendered_speckle(pattern, subset, roi):
    pts = grid_points(roi, (9, 11), subset, (H, W))
    res = track(_video(pattern, SHIFTS), pts, subset)
    assert res.subset == subset and res.valid.all()
    err = res.displacement - SHIFTS[None]
    # tighter than a 31 x 31 subset's bounds (tests/analysis/test_dic.py) with about as many
    # pixels: measured 2.4e-4 / 1.6e-4 px max, 5e-5 px RMS
    assert np.max(np.abs(err)) < 1e-3
    assert np.sqrt(np.mean(err**2)) < 2e-4
    np.testing.assert_array_equal(res.displacement[:, 0], 0.0)
    assert np.all(res.quality.zncc[:, 1:] > 0.999)


def test_fourier_shifted_band_limited_texture_with_wide_and_tall_subsets(rng):
    noise = rng.standard_normal((H, W))
    ky = np.fft.fftfreq(H)[:, None]
    kx = np.fft.fftfreq(W)[None, :]
    base = np.real(np.fft.ifft2(np.fft.fft2(noise) * np.exp(-(ky**2 + kx**2) / (2 * 0.08**2))))
    base = 0.5 + 0.15 * base / base.std()
    true = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, -0.07], [0.2, -0.15], [0.33, -0.2], [0.41, -0.38]])
    frames = np.stack([fourier_shift(base, dy, dx) for dy, dx in true])
    for subset, roi in ((WIDE, (20, 40, 50, 110)), (TALL, (40, 25, 15, 150))):
        pts = grid_points(roi, (10, 10), subset, frames.shape[1:])
        res = track(frames, pts, subset)
        assert res.valid.all()
        assert np.max(np.abs(res.displacement - true[None])) < 1e-3


def test_square_pair_is_the_square_subset(pattern):
    # (31, 31) runs the same arithmetic as 31: bit-identical results; the spec given is kept
    pts = grid_points((20, 20, 50, 150), (10, 13), 31, (H, W))
    frames = _video(pattern, SHIFTS[:4])
    a = track(frames, pts, 31)
    b = track(frames, pts, (31, 31))
    np.testing.assert_array_equal(a.displacement, b.displacement)
    np.testing.assert_array_equal(a.quality.zncc, b.quality.zncc)
    np.testing.assert_array_equal(a.quality.noise_gain, b.quality.noise_gain)
    assert a.subset == 31 and b.subset == (31, 31)
    # a list is a (height, width) too
    assert track(frames, np.array([[48, 100], [40, 90]]), [17, 61]).subset == (17, 61)


@pytest.mark.parametrize("subset", [WIDE, TALL])
def test_zero_motion_gives_exactly_zero(pattern, subset):
    img = render(pattern, (H, W))
    pts = grid_points((38, 38, 20, 120), (7, 9), subset, (H, W))
    res = track(np.stack([img] * 4), pts, subset)
    assert res.valid.all()
    np.testing.assert_array_equal(res.displacement, 0.0)
    np.testing.assert_array_equal(res.quality.zncc, 1.0)


def test_border_refusal_names_each_axis_margin(pattern):
    # 17 x 61 with the septic B-spline (8 taps: 3 before the integer position, 4 after, plus
    # 1 px of motion): rows need 8 + 4 above and 8 + 5 below, columns 30 + 4 left and
    # 30 + 5 + 3 padded columns (61 -> 64) right
    frames = _video(pattern, [(0, 0), (0.1, 0)])
    with pytest.raises(ArgumentError, match=r"17 x 61 px \(rows x columns\) subset .* rows in \[12, 82\] "
                                            r"and columns in \[34, 161\] of this 96 x 200 image"):
        track(frames, np.array([[40, 100], [40, 33]]), WIDE)
    # 61 x 17: rows 30 + 4 / 30 + 5, columns 8 + 4 / 8 + 5 + 7 (17 -> 24)
    with pytest.raises(ArgumentError, match=r"#0 \(33, 100\).*rows in \[34, 60\] and columns in \[12, 179\]"):
        track(frames, np.array([[33, 100]]), TALL)
    with pytest.raises(ArgumentError, match="too close to the image edge"):
        grid_points((30, 50, 40, 100), 4, TALL, (H, W))
    # the limits themselves are accepted, and the kernel can read everything there
    res = track(frames, np.array([[12, 34], [82, 161], [12, 161], [82, 34]]), WIDE)
    assert res.valid.all()
    np.testing.assert_allclose(res.displacement[:, 1], np.broadcast_to([0.1, 0.0], (4, 2)), atol=2e-3)


def test_wide_subset_moving_off_the_image_is_left_the_image(pattern):
    shifts = [(0.0, -0.4 * k) for k in range(8)]  # content moves left by up to 2.8 px
    pts = grid_points((40, 34, 1, 1), 1, WIDE, (H, W))  # as far left as allowed
    res = track(_video(pattern, shifts), pts, WIDE)
    st = res.quality.status[0]
    assert st[1] == 0 and st[-1] == STATUS.index("left the image")
    assert "left the image" in res.reason[0]


def test_non_finite_reach_follows_the_rectangle(pattern):
    true = np.array([(0, 0), (0.1, 0), (0.2, 0)])
    frames = _video(pattern, true)
    frames[1, 30, 40] = np.nan
    pts = grid_points((12, 34, 71, 128), (10, 10), WIDE, (H, W))
    res = track(frames, pts, WIDE)
    # reach beyond the subset's edge: 4 taps + 4 px + 26 px of prefilter decay = 34 px, so
    # 8 + 34 rows and 30 + 34 columns from the centre
    hit = (np.abs(pts[:, 0] - 30) <= 42) & (np.abs(pts[:, 1] - 40) <= 64)
    assert hit.any() and (~hit).any()
    assert np.all(res.quality.status[hit, 1] == STATUS.index("non-finite data"))
    assert np.all(res.quality.status[~hit, 1] == 0) and np.all(res.quality.status[:, 2] == 0)
    np.testing.assert_allclose(res.displacement[~hit, 1], np.broadcast_to(true[1], ((~hit).sum(), 2)), atol=1e-3)


def test_noise_std_scales_with_the_pixel_count(pattern, rng):
    # the same centres on the same texture; 17 x 61 has 61 / 17 times the pixels of 17 x 17,
    # so (pixel noise independent) its displacement noise is sqrt(17 / 61) = 0.53 of 17 x 17's
    ref = render(pattern, (H, W))
    moved = render(pattern, (H, W), shift=(0.2, -0.1))
    sigma = 0.01
    n_frames = 40
    frames = np.concatenate([ref[None], np.broadcast_to(moved, (n_frames, H, W))])
    frames = frames + rng.normal(0.0, sigma, frames.shape)
    pts = grid_points((14, 40, 69, 121), (5, 5), WIDE, (H, W))
    stds = {}
    for subset in ((17, 17), WIDE):
        res = track(frames, pts, subset)
        assert res.valid.all()
        err = res.displacement[:, 1:] - np.array([0.2, -0.1])
        # the reference's noise is common to a point's frames: take the spread over frames of
        # each point (the current frames' noise, independent), both components
        stds[subset] = np.sqrt(np.mean(np.var(err, axis=1, ddof=1)))
        # and the Hessian's prediction of the same (one frame's noise): sigma * noise_gain
        # (measured 0.98 and 1.01 of it)
        assert 0.8 < stds[subset] / (sigma * np.median(res.quality.noise_gain)) < 1.25
    ratio = stds[WIDE] / stds[(17, 17)]
    # measured 0.994 of sqrt(17 / 61) here (0.99 to 1.02 over other noise seeds)
    assert 0.9 * np.sqrt(17 / 61) < ratio < 1.1 * np.sqrt(17 / 61)


@pytest.mark.parametrize("bad", [(16, 61), (17, 60), (1, 61), (17, 1), (17,), (17, 61, 3), (17.0, 61),
                                 (True, 61), "17x61", 4, 30, None])
def test_bad_subset_specs_are_refused(pattern, bad):
    frames = np.stack([render(pattern, (H, W))] * 2)
    with pytest.raises(ArgumentError, match="DIC subset"):
        track(frames, np.array([[48, 100]]), bad)
    with pytest.raises(ArgumentError, match="DIC subset"):
        grid_points((40, 90, 10, 10), 5, bad)


def test_bad_side_is_named(pattern):
    frames = np.stack([render(pattern, (H, W))] * 2)
    with pytest.raises(ArgumentError, match=r"width 60 is not"):
        track(frames, np.array([[48, 100]]), (17, 60))
    with pytest.raises(ArgumentError, match=r"height 1 is not"):
        track(frames, np.array([[48, 100]]), (1, 61))
    with pytest.raises(ArgumentError, match=r"3 value\(s\)"):
        track(frames, np.array([[48, 100]]), (17, 61, 3))
