"""DIC tracking against exactly rendered and Fourier-shifted images with known displacements."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.analysis.dic import STATUS, DicResult, average_rows, grid_points, to_metres, track
from fullfield.analysis.errors import ArgumentError
from fullfield.sim.speckle import make_pattern, render

H, W = 66, 120


@pytest.fixture(scope="module")
def pattern():
    return make_pattern(H, W, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(11))


@pytest.fixture(scope="module")
def points():
    return grid_points((20, 20, 25, 80), (8, 8), 31, (H, W))


def _video(pattern, shifts):
    return np.stack([render(pattern, (H, W), shift=s) for s in shifts])


def fourier_shift(img: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """Exact shift of a periodic, band-limited image (content moves by +dy, +dx)."""
    ky = np.fft.fftfreq(img.shape[0])[:, None]
    kx = np.fft.fftfreq(img.shape[1])[None, :]
    return np.real(np.fft.ifft2(np.fft.fft2(img) * np.exp(-2j * np.pi * (ky * dy + kx * dx))))


def test_exact_subpixel_shifts_of_rendered_speckle(pattern, points):
    true = np.array([[0, 0], [0.01, -0.02], [0.137, 0.29], [0.31, -0.45], [0.52, 0.77], [1.26, -1.41]])
    res = track(_video(pattern, true), points)
    assert res.valid.all()
    err = res.displacement - true[None]
    assert np.max(np.abs(err)) < 1.5e-3
    assert np.sqrt(np.mean(err**2)) < 4e-4
    np.testing.assert_array_equal(res.displacement[:, 0], 0.0)
    assert np.all(res.quality.zncc[:, 1:] > 0.999)


@pytest.mark.parametrize("interpolant, rms_max", [("bspline3", 3e-3), ("omoms3", 2e-3), ("bspline5", 6e-4), ("bspline7", 3e-4)])
def test_every_interpolant_recovers_shifts_within_its_bias(pattern, points, interpolant, rms_max):
    true = np.array([[0.0, 0.0]] + [[0.25 * np.sin(k), 0.25 * np.cos(k)] for k in range(1, 12)])
    res = track(_video(pattern, true), points, interpolant=interpolant)
    rms = np.sqrt(np.mean((res.displacement - true[None]) ** 2))
    assert rms < rms_max


def test_fourier_shifted_band_limited_texture(rng):
    # smooth random texture (Gaussian-filtered noise), shifted exactly in the Fourier domain
    noise = rng.standard_normal((96, 96))
    ky = np.fft.fftfreq(96)[:, None]
    kx = np.fft.fftfreq(96)[None, :]
    base = np.real(np.fft.ifft2(np.fft.fft2(noise) * np.exp(-(ky**2 + kx**2) / (2 * 0.08**2))))
    base = 0.5 + 0.15 * base / base.std()
    true = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, -0.07], [0.2, -0.15], [0.33, -0.2], [0.41, -0.38]])
    frames = np.stack([fourier_shift(base, dy, dx) for dy, dx in true])
    pts = grid_points((30, 30, 40, 40), (10, 10), 31, frames.shape[1:])
    res = track(frames, pts)
    assert res.valid.all()
    assert np.max(np.abs(res.displacement - true[None])) < 1e-3


def test_zero_motion_gives_exactly_zero(pattern, points):
    img = render(pattern, (H, W))
    res = track(np.stack([img] * 5), points)
    assert res.valid.all()
    np.testing.assert_array_equal(res.displacement, 0.0)
    np.testing.assert_array_equal(res.quality.zncc, 1.0)


def test_reference_in_the_middle_tracks_both_ways(pattern, points):
    true = np.array([[0.1 * k, -0.05 * k] for k in range(7)])
    res = track(_video(pattern, true), points, reference=3)
    np.testing.assert_array_equal(res.displacement[:, 3], 0.0)
    np.testing.assert_allclose(res.displacement, np.broadcast_to(true - true[3], res.displacement.shape), atol=1.5e-3)
    assert res.reference == 3


def test_textureless_and_one_directional_subsets_are_nan_with_reason(pattern):
    img = render(pattern, (H, W))
    img[:, :40] = 0.6                                   # flat paint: no texture
    img[:, 70:] = 0.6 + 0.2 * np.sin(np.arange(H) / 2.0)[:, None]  # horizontal stripes
    frames = np.stack([img, img, img])
    pts = np.array([[32, 20], [32, 60], [32, 96]])
    res = track(frames, pts)
    assert np.all(np.isnan(res.displacement[0])) and np.all(np.isnan(res.displacement[2]))
    assert res.reason[0].startswith("no texture") and res.reason[2].startswith("one-directional")
    assert STATUS[res.quality.status[0, 1]] == "no texture"
    assert STATUS[res.quality.status[2, 1]] == "one-directional texture"
    assert res.reason[1] == "" and res.valid.tolist() == [False, True, False]
    np.testing.assert_array_equal(res.displacement[1], 0.0)


def test_lost_frame_is_nan_with_reason_and_tracking_resumes(pattern, points):
    frames = _video(pattern, [(0.0, 0.0), (0.1, 0.1), (0.2, 0.2), (0.3, 0.3)])
    other = render(make_pattern(H, W, rng=np.random.default_rng(99)), (H, W))
    frames = np.concatenate([frames[:2], other[None], frames[2:]])
    res = track(frames, points)
    assert np.all(np.isnan(res.displacement[:, 2]))
    lost = {STATUS.index("low correlation"), STATUS.index("not converged")}
    assert set(res.quality.status[:, 2].tolist()) <= lost
    np.testing.assert_allclose(res.displacement[:, 3:], np.broadcast_to([[0.2, 0.2], [0.3, 0.3]], (len(points), 2, 2)),
                               atol=2e-3)
    assert all(r.startswith("invalid in 1 of 5 frames, first at frame 2") for r in res.reason)


def test_subset_moving_off_the_image_is_nan_left_the_image(pattern):
    shifts = [(0.0, -0.4 * k) for k in range(8)]  # content moves left by up to 2.8 px
    pts = grid_points((30, 19, 1, 1), 1, 31, (H, W))  # as far left as allowed
    res = track(_video(pattern, shifts), pts)
    st = res.quality.status[0]
    assert st[1] == 0 and st[-1] == STATUS.index("left the image")
    assert np.isnan(res.displacement[0, -1]).all() and "left the image" in res.reason[0]


def test_points_near_the_edge_are_refused_with_a_clear_message(pattern):
    frames = _video(pattern, [(0, 0), (0.1, 0)])
    with pytest.raises(ArgumentError, match=r"too close to the image edge.*#1 \(5, 60\)"):
        track(frames, np.array([[32, 60], [5, 60]]))
    with pytest.raises(ArgumentError, match="too close to the image edge"):
        grid_points((0, 0, 20, 20), 4, 31, (H, W))
    with pytest.raises(ArgumentError, match="integer"):
        track(frames, np.array([[32.5, 60.0]]))
    with pytest.raises(ArgumentError, match="odd"):
        track(frames, np.array([[32, 60]]), subset=30)
    with pytest.raises(ArgumentError, match="reference"):
        track(frames, np.array([[32, 60]]), reference=2)


def test_non_finite_pixels_are_flagged_not_tracked(pattern, points):
    true = np.array([(0, 0), (0.1, 0), (0.2, 0)])
    frames = _video(pattern, true)
    frames[1, 30, 40] = np.nan
    res = track(frames, points)
    # subsets within the pixel's reach (subset + taps + 4 px + 26 px of prefilter decay for
    # the septic B-spline: 49 px from the centre) are flagged in that frame; the others and
    # the next frame are tracked as usual
    hit = np.max(np.abs(points - [30, 40]), axis=1) <= 49
    assert hit.any() and (~hit).any()
    assert np.all(res.quality.status[hit, 1] == STATUS.index("non-finite data"))
    assert np.all(np.isnan(res.displacement[hit, 1]))
    assert np.all(res.quality.status[~hit, 1] == 0) and np.all(res.quality.status[:, 2] == 0)
    np.testing.assert_allclose(res.displacement[~hit, 1], np.broadcast_to(true[1], ((~hit).sum(), 2)), atol=1e-3)
    assert "non-finite data x1" in res.reason[int(np.flatnonzero(hit)[0])]
    frames[0, 20, 40] = np.inf  # in the reference: the points within reach are refused
    res = track(frames, np.array([[30, 40], [45, 90]]))
    assert res.reason[0] == "non-finite data in the reference frame within the subset's reach"
    assert np.all(np.isnan(res.displacement[0])) and np.all(res.quality.status[0] == STATUS.index("non-finite data"))
    assert res.reason[1] == "" and np.allclose(res.displacement[1], true, atol=1e-3)



def test_a_subset_found_far_from_its_place_near_a_non_finite_pixel_is_flagged_there():
    # the reach allows 4 px of motion; a subset 15 px along is checked where it was found
    wide = make_pattern(H, 200, grid_step=6.0, speckle_size=3.5, rng=np.random.default_rng(12))
    moves = np.array([(0.0, 3.0 * k) for k in range(6)])
    frames = np.stack([render(wide, (H, 200), shift=s) for s in moves])
    frames[5, 33, 95] = np.nan          # 55 px from the first point's place, 40 px from where it is then
    pts = np.array([[33, 40], [33, 150]])
    res = track(frames, pts)
    non_finite = STATUS.index("non-finite data")
    assert res.quality.status[0, 5] == non_finite and np.isnan(res.displacement[0, 5]).all()
    assert res.quality.status[1, 5] == 0 and res.quality.status[:, :5].max() == 0
    np.testing.assert_allclose(res.displacement[:, :5], np.broadcast_to(moves[:5], (2, 5, 2)), atol=2e-3)
    np.testing.assert_allclose(res.displacement[1, 5], moves[5], atol=2e-3)

def test_noise_raises_the_error_as_predicted_by_the_hessian(pattern, rng):
    pts = grid_points((20, 20, 25, 80), (4, 4), 31, (H, W))
    true = np.array([[0.0, 0.0]] + [[0.2, -0.1]] * 12)
    clean = _video(pattern, true)
    stds = []
    for sigma in (0.002, 0.01):
        res = track(clean + rng.normal(0.0, sigma, clean.shape), pts)
        assert res.valid.all()
        err = res.displacement[:, 1:, 0] - 0.2
        # both frames carry noise: std ~ sqrt(2) sigma / sqrt(lambda_min); lambda_min is the
        # weakest direction, so dy's error is at most that and at least a fraction of it
        predicted = np.sqrt(2.0) * sigma * np.median(res.quality.noise_gain)
        assert 0.3 * predicted < err.std() < 1.5 * predicted
        stds.append(err.std())
    assert 3.0 < stds[1] / stds[0] < 7.0


def test_moving_points_follow_a_displacement_field(pattern):
    # each speckle moves with a smooth field; points measure it at their centres (a subset
    # averages a curved field: with these wavelengths that is < 5e-4 px)
    def field(rc):
        return np.stack([0.3 * np.sin(2 * np.pi * rc[:, 1] / 1000.0), 0.1 * np.cos(2 * np.pi * rc[:, 0] / 500.0)], 1)
    pts = grid_points((20, 20, 25, 80), (4, 4), 31, (H, W))
    frames = np.stack([render(pattern, (H, W), shift=a * field(pattern.centres)) for a in (0.0, 0.5, 1.0)])
    res = track(frames, pts)
    err = res.displacement[:, 2] - field(pts.astype(float))
    # a rigid subset in a strained field (strain up to 1.9e-3 here) measures the displacement
    # where its texture weighs most, a few px from its centre: a few 1e-3 px, unbiased on average
    assert np.max(np.abs(err)) < 5e-3
    assert np.all(np.abs(err.mean(axis=0)) < 5e-4)


def test_progress_callback_and_chunks_do_not_change_results(pattern, points):
    true = np.array([[0.03 * k, 0.02 * k] for k in range(9)])
    frames = _video(pattern, true)
    calls = []
    a = track(frames, points, chunk_frames=2, progress=lambda d, n: calls.append((d, n)))
    b = track(frames, points, chunk_frames=64)
    np.testing.assert_array_equal(a.displacement, b.displacement)
    assert calls[-1] == (9, 9) and [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_grid_points_layout_and_list_of_frames(pattern):
    pts = grid_points((20, 30, 9, 10), (4, 5), 31, (H, W))
    np.testing.assert_array_equal(pts, [[20, 30], [20, 35], [24, 30], [24, 35], [28, 30], [28, 35]])
    img = render(pattern, (H, W))
    res = track([img, img], pts)  # a plain list of frames is array-like too
    np.testing.assert_array_equal(res.displacement, 0.0)
    with pytest.raises(ArgumentError, match="n_frames, height, width"):
        track(img, pts)


def test_average_rows_and_metres():
    pts = np.array([[10, 5], [14, 5], [10, 9], [14, 9], [18, 9]])
    disp = np.arange(5 * 3 * 2, dtype=float).reshape(5, 3, 2)
    disp[4, 1, 0] = np.nan
    cols, mean = average_rows(disp, pts)
    np.testing.assert_array_equal(cols, [5.0, 9.0])
    np.testing.assert_allclose(mean[0], (disp[0] + disp[1]) / 2)
    np.testing.assert_allclose(mean[1, 1, 0], (disp[2, 1, 0] + disp[3, 1, 0]) / 2)
    np.testing.assert_allclose(mean[1, 0], (disp[2, 0] + disp[3, 0] + disp[4, 0]) / 3)
    np.testing.assert_allclose(to_metres(np.array([[2.0, -1.0]]), 0.05), [[1e-4, -5e-5]])
    np.testing.assert_allclose(to_metres(np.array([2.0, 2.0]), (0.05, 0.1)), [1e-4, 2e-4])
    with pytest.raises(ArgumentError, match="mm_per_px"):
        to_metres(disp, -1.0)
    with pytest.raises(ArgumentError, match="points"):
        average_rows(disp, pts[:3])


def test_real_photron_beam_video(photron_dir):
    from fullfield.drivers.formats.photron.video import open_video

    video = open_video(photron_dir / "beam.cihx")
    try:
        frames = video.frames
        n, h, w = frames.shape
        img = np.asarray(frames[0], dtype=np.float64)
        # the bright, speckled face: rows whose mean is well above the dark background
        rows = np.flatnonzero(img.mean(axis=1) > 0.5 * img.mean(axis=1).max())
        r = int(np.median(rows))
        pts = grid_points((r, 40, 1, w - 80), (1, 64), 31, (h, w))
        res = track(frames, pts)
        assert isinstance(res, DicResult) and res.displacement.shape == (len(pts), n, 2)
        np.testing.assert_array_equal(res.displacement[:, 0], 0.0)
        assert res.valid.all() and np.all(res.quality.zncc > 0.98)
        # the real texture Fourier-shifted by a known sub-pixel amount is recovered; the real
        # image is not band-limited (sharp face edges, pixel noise), so sinc and spline
        # interpolation differ by a few 1e-3 px here
        res2 = track(np.stack([img, fourier_shift(img, 0.137, -0.211)]), pts)
        assert res2.valid.all()
        np.testing.assert_allclose(res2.displacement[:, 1], np.broadcast_to([0.137, -0.211], (len(pts), 2)),
                                   atol=1e-2)
    finally:
        video.close()


def test_an_roi_is_rows_first_and_an_old_order_one_is_named():
    # One ROI convention: (row0, col0, height, width). A beam image is wide: given the other way
    # round, the rectangle leaves the image and the message says how to write it.
    pts = grid_points((20, 40, 20, 300), (10, 50), 17, (72, 1024))
    assert pts[:, 0].min() == 20 and pts[:, 0].max() == 30 and pts[:, 1].min() == 40 and pts[:, 1].max() == 290
    with pytest.raises(ValueError, match=r"write \[20, 40, 20, 300\]"):
        grid_points((40, 20, 300, 20), (10, 50), 17, (72, 1024))
    with pytest.raises(ValueError, match=r"outside the 72 x 1024 px image"):
        grid_points((60, 0, 20, 100), 10, 17, (72, 1024))
