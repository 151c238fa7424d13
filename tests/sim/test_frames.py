"""Rendered frames against the exact displacement: sub-pixel shifts, edges, kinematics, noise."""
from __future__ import annotations

import numpy as np
import pytest

from drivers.config import from_mapping
from drivers.errors import ConfigError
from sim.camera_model import SimCameraSettings, expose
from sim.frames import FrameRenderer
from sim.lab import VirtualLab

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
