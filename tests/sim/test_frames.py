"""Rendered frames against the exact displacement: sub-pixel shifts, edges, kinematics, noise."""
from __future__ import annotations

import numpy as np
import pytest

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError
from fullfield.sim.camera_model import SimCameraSettings, expose
from fullfield.sim.frames import FrameRenderer
from fullfield.sim.lab import VirtualLab
from fullfield.sim.plain_render import plain_frame, plain_image

CAMERA = SimCameraSettings(duration=0.02)


def _fired(config=None) -> VirtualLab:
    lab = VirtualLab(config)
    lab.arm("camera")
    lab.fire(5.0)
    return lab


@pytest.fixture(scope="module")
def renderer() -> FrameRenderer:
    return FrameRenderer(_fired(), CAMERA)


@pytest.mark.parametrize("axis", [0, 1])
def test_a_hundredth_of_a_pixel_shift_changes_the_frame_as_the_gradient_says(renderer, axis):
    q0 = np.zeros(renderer.lab.modes.n_modes)
    base = renderer.image(q0)

    def diff(s):
        shift = [0.0, 0.0]
        shift[axis] = s
        return renderer.image(q0, tuple(shift)) - base

    h = 1e-4
    gradient = (diff(h) - diff(-h)) / (2 * h)          # d image / d shift, per px
    d = diff(0.01)
    assert np.max(np.abs(d)) > 1e-3                     # a visible change, not rounded away
    assert np.linalg.norm(d - 0.01 * gradient) < 0.02 * np.linalg.norm(d)
    # No sub-pixel grid (OpenCV's remap rounds to 1/32 px = 0.031 px): 0.013 px moves 1.3 times
    # as much as 0.01 px, and 0.01 px exactly twice as much as 0.005 px.
    assert np.linalg.norm(diff(0.013) - 1.3 * d) < 0.01 * np.linalg.norm(d)
    assert np.linalg.norm(d - 2 * diff(0.005)) < 0.01 * np.linalg.norm(d)


def test_speckles_move_with_the_beam_s_deflection_and_section_rotation(renderer):
    lab = renderer.lab
    k = 100
    t = renderer.times[k : k + 1]
    q = renderer.modal_coordinates()[:, k]
    shift = renderer.speckle_shift(q)
    scale = CAMERA.mm_per_px / 1000
    centres = renderer.pattern.centres
    x = np.clip((centres[:, 1] - renderer.left) * scale, 0, lab.config.beam.length)
    z = (renderer.axis - centres[:, 0]) * scale
    w = lab.displacement(x, t)[:, 0]
    psi = lab.modes.rotation(x).T @ lab.modal_coordinates(t)[:, 0]
    assert np.allclose(shift[:, 0], -w / scale, rtol=1e-10, atol=1e-14)     # rows point down
    assert np.allclose(shift[:, 1], -z * psi / scale, rtol=1e-10, atol=1e-14)
    assert np.max(np.abs(shift[:, 0])) > 0.05                               # the beam did move


def test_the_face_s_edges_and_notch_are_drawn_exactly():
    # With a uniform face (no speckle contrast) each column's lit part is the band between
    # the deflected edges, each pixel covered by its exact overlap with the band.
    lab = _fired({"speckle": {"contrast": 0.0}})
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, psf_sigma=0.0))
    sp = lab.config.speckle
    k = 120
    q = r.modal_coordinates()[:, k]
    cover = (r.image(q) - sp.dark) / (sp.background - sp.dark)
    rows = np.arange(cover.shape[0])[:, None]
    area = cover.sum(axis=0)
    scale = CAMERA.mm_per_px / 1000
    x = (np.arange(cover.shape[1]) - r.left) * scale
    n = lab.config.notch
    clear = (x > 0.01) & (x < 0.49) & (np.abs(x - n.position) > n.width / 2 + 2 * scale)
    notch = np.abs(x - n.position) < n.width / 2 - 2 * scale
    dy = r.column_shift(q)
    assert np.allclose(area[clear], lab.config.beam.height / scale, rtol=1e-12)
    assert np.allclose(area[notch], (lab.config.beam.height - n.depth) / scale, rtol=1e-12)
    half = lab.config.beam.height / scale / 2
    for cols, inset in ((clear, 0.0), (notch, n.depth / scale / 2)):
        top = r.axis + dy[cols] - half + inset
        bottom = r.axis + dy[cols] + half - inset
        expected = np.clip(np.minimum(rows + 0.5, bottom) - np.maximum(rows - 0.5, top), 0, 1)
        assert np.allclose(cover[:, cols], expected, atol=1e-12)
    assert np.max(np.abs(dy[clear])) > 0.1                  # the edges did move
    assert np.all(area[(x < -scale) | (x > lab.config.beam.length + scale)] == 0)
    # The ends: the columns over the beam's length add up to its length in px.
    assert area.sum() / (area[clear].mean()) == pytest.approx(
        (lab.config.beam.length - n.width * n.depth / lab.config.beam.height) / scale, rel=1e-9)


def test_sensor_model_gives_shot_and_read_noise_and_quantizes():
    s = SimCameraSettings(full_well=10000.0, read_noise=30.0, offset=64.0)
    image = np.full((72, 1024), 0.5)
    rng = np.random.default_rng(0)
    frames = np.stack([expose(image, rng.standard_normal(image.shape), s, np.empty(image.shape, np.uint16))
                       for _ in range(4)]).astype(float)
    gain = s.dn_per_electron
    assert frames.mean() == pytest.approx(64.0 + gain * 5000.0, rel=1e-3)
    expected_std = np.sqrt(gain**2 * (5000.0 + 30.0**2) + 1 / 12)
    assert frames.std() == pytest.approx(expected_std, rel=0.02)
    bright = expose(np.full((4, 4), 2.0), np.zeros((4, 4)), s, np.empty((4, 4), np.uint16))
    assert np.all(bright == 4095)                          # saturates at 12 bits


def test_same_seed_same_frames_other_seed_other_frames():
    a = FrameRenderer(_fired({"seed": 5}), CAMERA)
    b = FrameRenderer(_fired({"seed": 5}), CAMERA)
    c = FrameRenderer(_fired({"seed": 6}), CAMERA)
    fa = [f for _, f in zip(range(3), a.frames(a.lab.rng("camera")))]
    fb = [f for _, f in zip(range(3), b.frames(b.lab.rng("camera")))]
    fc = [f for _, f in zip(range(3), c.frames(c.lab.rng("camera")))]
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb))
    assert not np.array_equal(fa[0], fc[0])
    assert fa[0].dtype == np.uint16 and fa[0].shape == (72, 1024)


@pytest.mark.parametrize("lab_config, camera", [
    (None, {}),
    ({"notch": [{"position": 0.2, "width": 0.01, "depth": 0.004},
                {"position": 0.35, "width": 0.005, "depth": 0.002, "sides": "top"}]}, {"vignetting": 0.3}),
])
def test_frames_equal_the_plain_numpy_renderer_s_whatever_the_threads(lab_config, camera):
    # The compiled kernels against the same formulas in whole-array numpy and scipy (their
    # sums in another order: equal within rounding), and 1 or 3 frames at a time alike.
    settings = SimCameraSettings(duration=0.002, pretrigger=0.0, **camera)
    frames = {}
    for threads in (1, 3):
        r = FrameRenderer(_fired(lab_config), settings, threads=threads)
        frames[threads] = np.stack(list(r.frames(np.random.default_rng(11))))
    assert np.array_equal(frames[1], frames[3])
    rng = np.random.default_rng(11)
    q = r.modal_coordinates()
    plain = np.stack([plain_frame(r, q[:, k], rng.standard_normal(r.shape)) for k in range(q.shape[1])])
    assert len(plain) == 16 and np.ptp(plain) > 1000
    difference = np.abs(plain.astype(np.int64) - frames[1])
    assert difference.max() <= 1 and np.count_nonzero(difference) <= 1e-5 * difference.size
    assert np.max(np.abs(plain_image(r, q[:, 9]) - r.image(q[:, 9]))) < 1e-12


def test_a_consumer_that_stops_early_leaves_no_thread_behind():
    import threading

    r = FrameRenderer(_fired(), CAMERA, threads=2)
    frames = r.frames(r.lab.rng("camera"))
    next(frames)
    frames.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("sim-camera")]


@pytest.mark.parametrize("settings, match", [
    ({"roi": [0, 100, 72, 1024]}, "outside the 1024 x 1024 px sensor"),
    ({"roi": [1000, 0, 72, 1024]}, "outside"),
    ({"roi": [0, 0, 72]}, r"\[row0, col0, height, width\]"),
    ({"fps": 500000.0}, "beyond the camera"),
    ({"bits": 10}, "bits"),
    ({"pretrigger": 0.5}, "pretrigger"),
    ({"framerate": 1.0}, "unknown key 'framerate'"),
])
def test_impossible_camera_settings_are_config_errors(settings, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(SimCameraSettings, settings, "camera")


def test_an_roi_in_the_old_order_is_refused_with_the_new_order():
    # [col, row, width, height] read as (row0, col0, height, width) is a 1024 px high, 72 px wide
    # view: on the sensor, but no 500 mm beam fits across it; the message gives the new order.
    old = SimCameraSettings(duration=0.02, roi=[0, 476, 1024, 72])
    with pytest.raises(ConfigError, match=r"write \[476, 0, 72, 1024\]"):
        FrameRenderer(_fired(), old)
    # Off the sensor in the new reading: the same hint.
    with pytest.raises(ConfigError, match=r"old order .* write \[990, 0, 72, 1024\]"):
        SimCameraSettings(roi=[0, 990, 1024, 72])
    new = FrameRenderer(_fired(), SimCameraSettings(duration=0.02, roi=[476, 0, 72, 1024]))
    assert new.shape == (72, 1024)


def test_the_optics_blur_is_the_same_fixed_gaussian_filter_on_every_frame():
    from scipy import ndimage

    lab = _fired()
    sharp = FrameRenderer(lab, SimCameraSettings(duration=0.02, psf_sigma=0.0))
    soft = FrameRenderer(lab, SimCameraSettings(duration=0.02, psf_sigma=0.8))
    q = sharp.modal_coordinates()[:, 100]
    expected = ndimage.gaussian_filter(sharp.image(q), 0.8, mode="nearest", truncate=4.0)
    assert np.allclose(soft.image(q), expected, atol=2e-3)   # scipy's taps differ slightly at 4 sigma
    assert np.isclose(soft.image(q).sum(), sharp.image(q).sum(), rtol=1e-3)
    # The face's edges are spread over several rows: the steepest row-to-row step is lower.
    assert np.max(np.abs(np.diff(soft.image(q), axis=0))) < 0.7 * np.max(np.abs(np.diff(sharp.image(q), axis=0)))


# -- several notches -------------------------------------------------------------------------------
def test_several_notches_are_cut_in_the_face():
    notches = [{"position": 0.12, "width": 0.010, "depth": 0.003, "sides": "top"},
               {"position": 0.36, "width": 0.015, "depth": 0.002, "sides": "bottom"}]
    lab = _fired({"speckle": {"contrast": 0.0}, "notch": notches})
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, psf_sigma=0.0))
    sp = lab.config.speckle
    q = r.modal_coordinates()[:, 120]
    cover = (r.image(q) - sp.dark) / (sp.background - sp.dark)
    area = cover.sum(axis=0)
    scale = CAMERA.mm_per_px / 1000
    x = (np.arange(cover.shape[1]) - r.left) * scale
    height = lab.config.beam.height
    rows = np.arange(cover.shape[0])[:, None]
    top, bottom = r.edge_rows(q)
    for n in lab.config.notches:
        inside = np.abs(x - n.position) < n.width / 2 - 2 * scale
        assert np.allclose(area[inside], (height - n.depth) / scale, rtol=1e-12)
        cut_top = n.depth / scale if n.sides == "top" else 0.0
        cut_bottom = n.depth / scale - cut_top
        expected = np.clip(np.minimum(rows + 0.5, bottom[inside] - cut_bottom)
                           - np.maximum(rows - 0.5, top[inside] + cut_top), 0, 1)
        assert np.allclose(cover[:, inside], expected, atol=1e-12)
    clear = (x > 0.01) & (x < 0.49) & np.all([np.abs(x - n.position) > n.width / 2 + 2 * scale
                                              for n in lab.config.notches], axis=0)
    assert np.allclose(area[clear], height / scale, rtol=1e-12)
    removed = sum(n.width * n.depth for n in lab.config.notches)
    assert area.sum() == pytest.approx((lab.config.beam.length * height - removed) / scale**2, rel=1e-6)


# -- vignetting ------------------------------------------------------------------------------------
FLAT = {"speckle": {"contrast": 0.0, "background": 0.6, "dark": 0.6}}      # a flat scene everywhere


def test_vignetting_darkens_the_corners_of_a_flat_scene_by_its_value():
    lab = _fired(FLAT)
    v = 0.3
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, vignetting=v))
    image = r.image(np.zeros(lab.modes.n_modes))
    h, w = image.shape
    assert image[0, 0] / 0.6 == pytest.approx(1 - v, rel=1e-12)
    assert image[h - 1, w - 1] == pytest.approx(image[0, 0], rel=1e-12) == image[0, w - 1]
    # The centre (between the 4 middle pixels, 0.5 px from each) and the radial fall-off.
    rho2 = (np.arange(h)[:, None] - (h - 1) / 2) ** 2 + (np.arange(w)[None, :] - (w - 1) / 2) ** 2
    corner2 = ((h - 1) / 2) ** 2 + ((w - 1) / 2) ** 2
    assert image[0, 0] / image[h // 2, w // 2] == pytest.approx((1 - v) / (1 - v * 0.5 / corner2), rel=1e-12)
    assert np.allclose(image, 0.6 * (1 - v * rho2 / corner2), rtol=1e-12, atol=0)
    # In the recorded frames: the corners' mean DN against the centre's, sensor noise and all.
    s = r.settings
    frames = np.stack([f for _, f in zip(range(16), r.frames(lab.rng("camera")))]).astype(float)
    dn = lambda intensity: s.offset + s.dn_per_electron * s.full_well * intensity      # noqa: E731
    corner = np.concatenate([frames[:, :4, :4], frames[:, -4:, -4:]], axis=1).mean()
    centre = frames[:, h // 2 - 2:h // 2 + 2, w // 2 - 2:w // 2 + 2].mean()
    assert corner == pytest.approx(dn(image[:4, :4].mean()), abs=3.0)            # 512 pixels of 19 DN rms
    assert (corner - s.offset) / (centre - s.offset) == pytest.approx(1 - v, rel=0.01)
    plain = FrameRenderer(lab, SimCameraSettings(duration=0.02))
    assert np.allclose(plain.image(np.zeros(lab.modes.n_modes)), 0.6, rtol=1e-12)


@pytest.mark.parametrize("settings, match", [
    ({"vignetting": 0.9}, r"camera.vignetting must be in \[0, 0.8\]"),
    ({"vignetting": -0.1}, "camera.vignetting"),
    ({"tilt_deg": 3.5}, r"camera.tilt_deg must be within \+-3.0 degrees"),
    ({"tilt_deg": "up"}, "camera.tilt_deg: expected a number"),
])
def test_bad_vignetting_or_tilt_is_a_config_error(settings, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(SimCameraSettings, settings, "camera")


def test_a_tilt_that_takes_the_face_out_of_the_view_is_refused():
    with pytest.raises(ConfigError, match="camera.tilt_deg 3.0: the tilted face spans rows .* give camera.roi at least 80 rows"):
        FrameRenderer(_fired(), SimCameraSettings(duration=0.02, tilt_deg=3.0))
    FrameRenderer(_fired(), SimCameraSettings(duration=0.02, tilt_deg=-2.5))     # the 72 px view holds 2.5


# -- tilt --------------------------------------------------------------------------------------------
TALL = [456, 0, 112, 1024]          # rows enough for a 3 degree tilt


def _clip(poly, axis, bound, keep_above):
    """Sutherland-Hodgman: the part of polygon `poly` ((n, 2) row, col) on one side of a line."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        p_in = (p[axis] >= bound) if keep_above else (p[axis] <= bound)
        q_in = (q[axis] >= bound) if keep_above else (q[axis] <= bound)
        if p_in:
            out.append(p)
        if p_in != q_in:
            s = (bound - p[axis]) / (q[axis] - p[axis])
            out.append(p + s * (q - p))
    return np.array(out)


def _area_in_pixel(poly, r, c):
    for axis, bound, above in ((0, r - 0.5, True), (0, r + 0.5, False), (1, c - 0.5, True), (1, c + 0.5, False)):
        if len(poly) == 0:
            return 0.0
        poly = _clip(poly, axis, bound, above)
    if len(poly) < 3:
        return 0.0
    y, x = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


@pytest.mark.parametrize("tilt, roi", [(3.0, TALL), (-2.0, [476, 0, 72, 1024]), (0.7, [476, 0, 72, 1024])])
def test_a_tilted_still_beam_is_drawn_where_the_tilt_puts_it(tilt, roi):
    lab = _fired({"speckle": {"contrast": 0.0}})
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, roi=roi, tilt_deg=tilt))
    sp = lab.config.speckle
    cover = (r.frame_at(0) - sp.dark) / (sp.background - sp.dark)       # frame 0: before the hit, at rest
    t = np.radians(tilt)
    scale = CAMERA.mm_per_px / 1000
    length, height = lab.config.beam.length / scale, lab.config.beam.height / scale
    # The centre of the beam stays at the image's centre; its left end's axis point is (axis, left).
    h_px, w_px = cover.shape
    assert r.axis - length / 2 * np.sin(t) == pytest.approx((h_px - 1) / 2, abs=1e-12)
    assert r.left + length / 2 * np.cos(t) == pytest.approx((w_px - 1) / 2, abs=1e-12)
    rows = np.arange(h_px)
    for x in (10.0, 25.0, length - 25.0, length - 10.0):               # px along the beam, near both ends
        col = int(round(r.left + x * np.cos(t)))
        axis_row = r.axis - np.tan(t) * (col - r.left)                   # the axis's row in this column
        mid = np.floor(axis_row) + 0.5                                   # a row boundary inside the face
        top = mid - cover[rows < mid, col].sum()                         # the lit rows above it ...
        bottom = mid + cover[rows > mid, col].sum()                      # ... and below it
        assert top == pytest.approx(axis_row - height / 2 / np.cos(t), abs=0.05)
        assert bottom == pytest.approx(axis_row + height / 2 / np.cos(t), abs=0.05)
    # The ends, perpendicular to the axis: in a row, the lit columns start at the left end's line.
    # (Rows within 5 px of each end's axis point: the end's line spans the face's height there.)
    cols = np.arange(w_px)
    for row in (int(round(r.axis)) - 5, int(round(r.axis)) + 5):
        end = r.left + np.tan(t) * (row - r.axis)
        lo = int(np.floor(end)) + 6.5
        assert lo - cover[row, cols < lo].sum() == pytest.approx(end, abs=0.05)
    right_axis = r.axis - length * np.sin(t)                              # the right end's axis point
    for row in (int(round(right_axis)) - 5, int(round(right_axis)) + 5):
        right = r.left + np.tan(t) * (row - r.axis) + length / np.cos(t)
        hi = int(np.floor(right)) - 5.5
        assert hi + cover[row, cols > hi].sum() == pytest.approx(right, abs=0.05)


@pytest.mark.parametrize("tilt", [3.0, -1.5])
def test_a_tilted_face_s_pixels_are_covered_by_their_exact_area(tilt):
    # Against exact polygon clipping of the turned face and its notch: exact in the pixels of the
    # long edges, within tan|t| / 4 where an end or a wall is (the docstring's bound).
    notch = {"position": 0.2, "width": 0.010, "depth": 0.004, "sides": "top"}
    lab = _fired({"speckle": {"contrast": 0.0}, "notch": notch})
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, roi=TALL, tilt_deg=tilt, psf_sigma=0.0))
    sp = lab.config.speckle
    cover = (r.image(np.zeros(lab.modes.n_modes)) - sp.dark) / (sp.background - sp.dark)
    scale = CAMERA.mm_per_px / 1000
    length, height = lab.config.beam.length / scale, lab.config.beam.height / scale

    def polygon(x0, x1, z0, z1):                                         # px along and above the axis
        return np.array([r._image_px(x, z) for x, z in ((x0, z0), (x1, z0), (x1, z1), (x0, z1))], float)

    face = polygon(0, length, -height / 2, height / 2)
    n = lab.config.notches[0]
    cut = polygon((n.position - n.width / 2) / scale, (n.position + n.width / 2) / scale,
                  height / 2 - n.depth / scale, height / 2)
    walls = r.left + np.array([0.0, (n.position - n.width / 2) / scale, (n.position + n.width / 2) / scale, length])
    errors = {"edges": [], "ends and walls": []}
    for c in list(range(int(walls[0]) - 3, int(walls[0]) + 40)) + list(range(int(walls[1]) - 5, int(walls[2]) + 6)):
        for row in range(cover.shape[0]):
            exact = _area_in_pixel(face, row, c) - _area_in_pixel(cut, row, c)
            near_vertical = np.min(np.abs(walls - (c - np.tan(np.radians(tilt)) * (row - r.axis)))) < 2.0
            errors["ends and walls" if near_vertical else "edges"].append(cover[row, c] - exact)
    assert np.max(np.abs(errors["edges"])) < 1e-9                       # (the clipping's rounding at 1000 px)
    assert np.max(np.abs(errors["ends and walls"])) <= np.tan(np.radians(abs(tilt))) / 4
    assert np.max(np.abs(errors["ends and walls"])) > 0      # (the midpoint rule is not exact there)


@pytest.mark.parametrize("tilt", [2.5, -1.0])
def test_a_tilted_beam_s_rigid_deflection_moves_the_image_along_its_normal(tilt):
    lab = _fired()
    r = FrameRenderer(lab, SimCameraSettings(duration=0.02, tilt_deg=tilt))
    scale = CAMERA.mm_per_px / 1000
    t = np.radians(tilt)
    # A rigid translation w0 along the beam's +y: the two low modes with w(0) = w(L) = w0.
    w0 = 0.4e-3
    ends = lab.modes.deflection(np.array([0.0, lab.config.beam.length]))[:2]
    q = np.zeros(lab.modes.n_modes)
    q[:2] = np.linalg.solve(ends.T, [w0, w0])
    expected = np.array([-w0 * np.cos(t), -w0 * np.sin(t)]) / scale      # (rows, cols) px: up and to the left
    assert np.allclose(r.speckle_shift(q), expected, rtol=1e-9, atol=1e-12)
    moved = r.image(q)
    # The whole drawing (speckles, edges, ends, walls) is that of the still beam moved rigidly.
    assert np.allclose(moved, r.image(q * 0, tuple(expected)), rtol=0, atol=1e-12)
    # Recovered from the images alone: Gauss-Newton on the still image's gradient over the face.
    still = r.image(q * 0)
    top, bottom = r.edge_rows(q * 0)
    rows = np.arange(still.shape[0])[:, None]
    face = (rows > top[None, :] + 3) & (rows < bottom[None, :] - 3)
    face[:, : int(r.left) + 30] = face[:, -(int(r.left) + 30):] = False
    d = np.zeros(2)
    for _ in range(3):
        base = r.image(q * 0, tuple(d))
        jac = np.stack([(r.image(q * 0, tuple(d + e)) - r.image(q * 0, tuple(d - e)))[face] / 2e-3
                        for e in (np.array([1e-3, 0.0]), np.array([0.0, 1e-3]))], axis=1)
        d += np.linalg.lstsq(jac, (moved - base)[face], rcond=None)[0]
    assert np.allclose(d, expected, atol=1e-4)
    assert np.hypot(*d) * scale == pytest.approx(w0, rel=1e-4)
    assert np.degrees(np.arctan2(-d[1], -d[0])) == pytest.approx(tilt, abs=0.02)   # the normal's angle


def test_tilt_turns_the_speckles_about_the_beam_s_centre_and_keeps_their_place_on_it():
    lab = _fired()
    level = FrameRenderer(lab, SimCameraSettings(duration=0.02))
    tilted = FrameRenderer(lab, SimCameraSettings(duration=0.02, tilt_deg=-2.0))
    t = np.radians(-2.0)
    centre = np.array([(72 - 1) / 2, (1024 - 1) / 2])
    rel = level.pattern.centres - centre
    turned = centre + np.stack([rel[:, 0] * np.cos(t) - rel[:, 1] * np.sin(t),
                                rel[:, 0] * np.sin(t) + rel[:, 1] * np.cos(t)], axis=1)
    assert np.allclose(tilted.pattern.centres, turned, atol=1e-9)
    assert tilted.left > level.left and tilted.axis < level.axis           # right end down: left end up
    # The same material points: each speckle moves with the same deflection, turned.
    k = 150
    q = level.modal_coordinates()[:, k]
    a, b = level.speckle_shift(q), tilted.speckle_shift(q)
    w, u = -a[:, 0], a[:, 1]                                               # px, along +y and +x
    assert np.allclose(b[:, 0], -u * np.sin(t) - w * np.cos(t), atol=1e-12)
    assert np.allclose(b[:, 1], u * np.cos(t) - w * np.sin(t), atol=1e-12)
