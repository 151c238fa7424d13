"""The simulated camera's real-camera effects: light drift and flicker, motion blur, a bare face, 8 bits."""
from __future__ import annotations

import math

import numpy as np
import pytest

import fullfield.sim  # noqa: F401  (registers the sim backends)
from fullfield.drivers.devices import registry
from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ArgumentError, ConfigError
from fullfield.drivers.formats.photron import open_video
from fullfield.sim.camera_model import SimCameraSettings
from fullfield.sim.frames import FrameRenderer
from fullfield.sim.lab import STREAMS, VirtualLab
from fullfield.sim.speckle import SpecklePattern

# A small view on the beam's middle (the beam is longer than the view: the face spans its width),
# 80 frames at 8000 fps: fast to render.
ROI = [476, 384, 48, 256]
SMALL = {"duration": 0.01, "pretrigger": 0.001, "roi": ROI}
EDGES = {"speckle": {"texture": "edges"}, "notch": None}         # (the notch would be in this view)


def _fired(config=None) -> VirtualLab:
    lab = VirtualLab(config)
    lab.arm("camera")
    lab.fire(5.0)
    return lab


def _camera(**changes) -> SimCameraSettings:
    return SimCameraSettings(**{**SMALL, **changes})


def _record(r: FrameRenderer, seed: int = 3, n: int | None = None) -> np.ndarray:
    frames = r.frames(np.random.default_rng(seed))
    return np.stack([f for _, f in zip(range(n or r.times.size), frames)])


def _inside(r: FrameRenderer, margin: float = 5.0) -> np.ndarray:
    """Pixels at least `margin` px inside the face's edges in every frame, (h, w) bool.

    (The default 5 px: beyond the reach of the optics' blur, 4 px at psf_sigma 0.8.)
    """
    q = r.modal_coordinates()
    top = np.max([r.edge_rows(q[:, k])[0] for k in range(0, q.shape[1], 5)], axis=0)
    bottom = np.min([r.edge_rows(q[:, k])[1] for k in range(0, q.shape[1], 5)], axis=0)
    rows = np.arange(r.shape[0])[:, None]
    return (rows > top[None, :] + margin) & (rows < bottom[None, :] - margin)


# -- all off: the frames of today ------------------------------------------------------------------
def test_with_every_effect_at_its_default_the_frames_are_the_same_to_the_bit():
    plain = FrameRenderer(_fired(), _camera(), threads=2)
    explicit = FrameRenderer(
        _fired({"speckle": {"texture": "speckle"}}),
        _camera(illumination_drift=0.0, flicker=0.0, flicker_hz=None, exposure=None, exposure_samples=None),
        threads=2)
    # No flicker at a given frequency, and one instant per exposure, are no effect either.
    inert = FrameRenderer(_fired(), _camera(flicker_hz=100.0, exposure=1 / 8000, exposure_samples=1), threads=2)
    reference = _record(plain)
    assert np.ptp(reference) > 1000
    for r in (explicit, inert):
        assert np.array_equal(_record(r), reference)
        assert np.array_equal(r.frame_at(40), plain.frame_at(40))
        assert np.all(r.illumination() == 1.0) and np.array_equal(r.exposure_offsets(), [0.0])
    assert plain.exposure_samples == 1 and inert.exposure_samples == 1


def test_the_new_illumination_stream_leaves_the_other_streams_numbers_unchanged():
    lab = VirtualLab({"seed": 7})
    assert STREAMS[:3] == ("speckle", "daq", "camera") and STREAMS[3] == "illumination"
    for i, stream in enumerate(STREAMS[:3]):
        before = np.random.default_rng(np.random.SeedSequence(7).spawn(3)[i])       # 3 streams, as before
        assert np.array_equal(lab.rng(stream).standard_normal(5), before.standard_normal(5))
    assert not np.array_equal(lab.rng("illumination").standard_normal(5), lab.rng("camera").standard_normal(5))


# -- the light ---------------------------------------------------------------------------------------
def test_a_drift_changes_the_lit_face_s_mean_intensity_linearly_in_time():
    lab = _fired(EDGES)
    drift = -0.9                                          # per s: the light fades by 0.9 % in 10 ms
    r = FrameRenderer(lab, _camera(illumination_drift=drift), threads=2)
    steady = FrameRenderer(lab, _camera(), threads=2)
    expected = 1.0 + drift * (r.times - r.times[0])
    assert np.allclose(r.illumination(), expected, rtol=0, atol=1e-15) and r.illumination()[0] == 1.0
    inside = _inside(r)
    bg = lab.config.speckle.background
    for k in (0, 37, 79):
        assert np.array_equal(r.frame_at(k), steady.frame_at(k) * expected[k])
        assert np.allclose(r.frame_at(k)[inside], bg * expected[k], rtol=1e-12)
    # In the recorded frames, sensor noise and all: the face's mean DN above the black level.
    s = r.settings
    frames = _record(r).astype(float)
    level = (frames[:, inside].mean(axis=1) - s.offset) / (s.dn_per_electron * s.full_well * bg)
    assert np.max(np.abs(level - expected)) < 1.5e-3                      # ~2000 px of 0.55 % rms each
    slope = np.polyfit(r.times, level, 1)[0]
    assert slope == pytest.approx(drift, rel=0.03)


def test_a_random_flicker_is_the_seed_s_whatever_the_threads():
    config = {**EDGES, "seed": 4}
    settings = _camera(flicker=0.05)
    one = FrameRenderer(_fired(config), settings, threads=1)
    two = FrameRenderer(_fired(config), settings, threads=2)
    assert np.array_equal(_record(one), _record(two))
    gains = two.illumination()
    assert np.array_equal(one.illumination(), gains)
    draws = one.lab.rng("illumination").standard_normal(one.times.size)
    assert np.array_equal(gains, 1.0 + 0.05 * np.clip(draws, -4, 4))        # frame by frame, in order
    assert np.std(gains) == pytest.approx(0.05, rel=0.25) and abs(np.mean(gains) - 1) < 0.02
    other = FrameRenderer(_fired({**EDGES, "seed": 5}), settings, threads=1)
    assert not np.allclose(other.illumination(), gains)
    # The gain multiplies the frame's image; the camera noise stream is that of a steady light.
    steady = FrameRenderer(_fired(config), _camera(), threads=1)
    assert np.array_equal(two.frame_at(11), steady.frame_at(11) * gains[11])
    with pytest.raises(ValueError, match="read-only"):
        gains[0] = 2.0


def test_a_sinusoidal_flicker_at_flicker_hz():
    lab = _fired(EDGES)
    f, hz = 0.1, 100.0
    r = FrameRenderer(lab, _camera(flicker=f, flicker_hz=hz, duration=0.02), threads=2)    # two periods
    t = r.times - r.times[0]
    gains = r.illumination()
    assert np.allclose(gains, 1 + math.sqrt(2) * f * np.sin(2 * np.pi * hz * t), rtol=0, atol=1e-15)
    assert np.sqrt(np.mean((gains - 1) ** 2)) == pytest.approx(f, rel=1e-9)             # rms: flicker
    s = r.settings
    inside = _inside(r)
    frames = _record(r).astype(float)
    level = (frames[:, inside].mean(axis=1) - s.offset) / (s.dn_per_electron * s.full_well
                                                           * lab.config.speckle.background)
    assert np.max(np.abs(level - gains)) < 2e-3
    spectrum = np.abs(np.fft.rfft(level - level.mean()))
    assert np.argmax(spectrum) == round(hz * t.size / s.fps)                 # the peak at 100 Hz


def test_a_drift_and_a_flicker_multiply():
    r = FrameRenderer(_fired(EDGES), _camera(illumination_drift=0.5, flicker=0.02, flicker_hz=250.0))
    t = r.times - r.times[0]
    assert np.allclose(r.illumination(), (1 + 0.5 * t) * (1 + math.sqrt(2) * 0.02 * np.sin(2 * np.pi * 250 * t)),
                       rtol=1e-15)


# -- a bare face: the edges only -----------------------------------------------------------------
def test_a_bare_face_is_uniform_inside_and_its_edges_are_where_edge_rows_says():
    lab = _fired(EDGES)
    r = FrameRenderer(lab, _camera(psf_sigma=0.0), threads=2)
    sp = lab.config.speckle
    assert r.pattern.n == 0 and r.edges_only
    k = 60
    q = r.modal_coordinates()[:, k]
    image = r.frame_at(k)
    inside = _inside(r, margin=1.0)
    assert np.all(image[inside] == sp.background)                    # exactly the lit paint
    assert np.all(image[:3] == sp.dark) and np.all(image[-3:] == sp.dark)
    # Each column's lit rows, from the image alone, end at the exact edges.
    cover = (image - sp.dark) / (sp.background - sp.dark)
    top, bottom = r.edge_rows(q)
    assert np.max(np.abs(r.column_shift(q))) > 0.1                  # the edges did move
    rows = np.arange(cover.shape[0])[:, None]
    mid = np.floor((top + bottom) / 2)[None, :] + 0.5
    top_seen = mid[0] - np.where(rows < mid, cover, 0).sum(axis=0)
    bottom_seen = mid[0] + np.where(rows > mid, cover, 0).sum(axis=0)
    assert np.allclose(top_seen, top, atol=1e-9) and np.allclose(bottom_seen, bottom, atol=1e-9)
    # Recorded: inside the face the pixels vary by the sensor's noise only (a speckled face far more).
    s = r.settings
    frames = _record(r, n=4).astype(float)
    noise = math.sqrt(s.dn_per_electron**2 * (s.full_well * sp.background + s.read_noise**2) + 1 / 12)
    assert frames[:, inside].std() == pytest.approx(noise, rel=0.03)
    speckled = _record(FrameRenderer(_fired(), _camera(psf_sigma=0.0), threads=2), n=4).astype(float)
    assert speckled[:, inside].std() > 10 * noise


def test_a_bare_face_with_blur_tilt_and_a_notch_renders():
    lab = _fired({**EDGES, "notch": {"position": 0.25, "width": 0.02, "depth": 0.004, "sides": "top"}})
    r = FrameRenderer(lab, _camera(roi=[466, 384, 64, 256], tilt_deg=1.0), threads=2)
    image = r.frame_at(50)
    sp = lab.config.speckle
    assert sp.dark - 1e-12 <= image.min() and image.max() <= sp.background + 1e-12
    assert np.isclose(image.max(), sp.background, rtol=1e-12)


def test_a_bare_face_refuses_a_speckle_pattern_and_a_bad_texture_is_named():
    pattern = SpecklePattern(np.array([[10.0, 10.0]]), np.array([1.5]), np.array([1.5]))
    with pytest.raises(ArgumentError, match="texture is 'edges'"):
        FrameRenderer(_fired(EDGES), _camera(), pattern=pattern)
    with pytest.raises(ConfigError, match=r"sim.speckle.texture 'edge' .*did you mean 'edges'\?.*speckle, edges"):
        VirtualLab({"speckle": {"texture": "edge"}})
    with pytest.raises(ConfigError, match="sim.speckle.texture 'dots' is not a texture; textures: speckle, edges"):
        VirtualLab({"speckle": {"texture": "dots"}})


# -- motion blur -------------------------------------------------------------------------------------
def test_a_motion_blurred_frame_is_the_mean_of_its_exposure_s_instants():
    lab = _fired({"hammer": {"peak": 3000.0}})             # 10 x the motion: a visible blur
    exposure = 1 / 8000
    r = FrameRenderer(lab, _camera(exposure=exposure, exposure_samples=4), threads=2)
    offsets = r.exposure_offsets()
    assert np.allclose(offsets, exposure * np.array([-3, -1, 1, 3]) / 8, rtol=0, atol=1e-18)
    assert r.exposure_samples == 4
    still = FrameRenderer(lab, _camera(), threads=2)
    k = r.settings.trigger_frame + 1                        # the hit: a fast, uneven motion
    q = lab.modal_coordinates(r.times[k] + offsets)
    images = [still.image(q[:, j]) for j in range(q.shape[1])]
    blurred = r.frame_at(k)
    assert np.allclose(blurred, np.mean(images, axis=0), rtol=0, atol=1e-12)
    assert np.max(np.abs(blurred - still.frame_at(k))) > 1e-3          # it is blurred
    # The measured displacement is the window's mean: the blurred image is that of the mean
    # position (to second order in the motion within the exposure), not that of the window's
    # start or of its centre (the frame's time: the motion is not uniform during the hit).
    at_mean = still.image(q.mean(axis=1))
    assert np.linalg.norm(blurred - at_mean) < 0.05 * np.linalg.norm(blurred - still.image(q[:, 0]))
    assert np.linalg.norm(blurred - at_mean) < 0.1 * np.linalg.norm(blurred - still.frame_at(k))
    # Recorded with the noise: the same frames on one thread or two.
    one = FrameRenderer(lab, r.settings, threads=1)
    assert np.array_equal(_record(one, n=8), _record(r, n=8))


def test_the_automatic_exposure_samples_follow_the_fastest_point():
    lab = _fired({"hammer": {"peak": 3000.0}})
    exposure = 1 / 8000
    r = FrameRenderer(lab, _camera(exposure=exposure))
    v = r.max_speed()
    assert v > 1000                                          # px/s
    assert r.exposure_samples == max(2, min(32, math.ceil(v * exposure / 0.1)))
    assert r.exposure_samples > 2
    # The speed bounds the frames' motion: consecutive frames move by about v / fps at most.
    q = r.modal_coordinates()
    steps = np.diff(np.stack([r.speckle_shift(q[:, k]) for k in range(5, 40)]), axis=0)
    assert np.max(np.hypot(steps[..., 0], steps[..., 1])) <= 1.2 * v / r.settings.fps
    slow = FrameRenderer(_fired(), _camera(exposure=exposure / 10))
    assert slow.exposure_samples == 2                        # at least 2


# -- 8 bits -----------------------------------------------------------------------------------------
def test_an_8_bit_bare_face_recording_with_flicker_stays_within_0_to_255(tmp_path):
    # What an analysis test would ask for: an edge-only, 8-bit, flickering recording.
    shared = {"sim_config": {"beam": {"n_elements": 600}, **EDGES},
              "video_path": str(tmp_path / "v.cihx")}
    camera = {"backend": "sim", "duration": 0.005, "pretrigger": 0.001, "roi": ROI, "bits": 8,
              "flicker": 0.1, "illumination_drift": -0.5, "exposure": 1 / 8000}
    cam = registry.create("camera", camera, shared)
    trigger = registry.create("trigger", {"backend": "sim"}, shared)
    for d in (cam, trigger):
        d.configure()
        d.arm()
    trigger.wait(5.0)
    cam.wait(5.0)
    video = cam.read()
    with open_video(tmp_path / "v.cihx") as v:
        frames = np.asarray(v.frames[:], dtype=np.int64)
        assert v.effective_bits == 8
    assert frames.shape == (40, 48, 256) and frames.min() >= 0 and frames.max() <= 255
    assert np.array_equal(frames, np.asarray(video.frames[:]))
    s = cam.settings
    truth = cam.truth()
    assert truth["bits"] == 8 and truth["texture"] == "edges" and truth["exposure_samples"] >= 2
    gains = truth["illumination"]
    assert np.array_equal(gains, cam.renderer.illumination()) and np.std(gains) > 0.05
    inside = _inside(cam.renderer)
    level = (frames[:, inside].mean(axis=1) - s.offset) / (s.dn_per_electron * s.full_well * 0.85)
    lit = 0.85 * gains < 0.95                          # a brighter flash saturates the 8 bits: 255
    assert np.max(np.abs(level - gains)[lit]) < 0.01 and not np.all(lit) and frames.max() == 255
    cam.close()


# -- refused -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("settings, match", [
    ({"illumination_drift": 1.5}, r"camera.illumination_drift must be within \+-1.0 per s"),
    ({"illumination_drift": -1.0, "duration": 1.2}, "camera.illumination_drift -1.0 per s puts the light out"),
    ({"flicker": 0.3}, r"camera.flicker must be in \[0, 0.2\]"),
    ({"flicker": -0.01}, "camera.flicker must be in"),
    ({"flicker": 0.1, "flicker_hz": 0.0}, "camera.flicker_hz must be a positive frequency"),
    ({"flicker_hz": -50.0}, "camera.flicker_hz"),
    ({"exposure": 0.0}, r"camera.exposure must be in \(0, 1 / fps\] = \(0, 0.000125\] s"),
    ({"exposure": 2 / 8000}, r"camera.exposure must be in \(0, 1 / fps\]"),
    ({"exposure": -1e-5}, "camera.exposure"),
    ({"exposure": 1e-4, "exposure_samples": 0}, r"camera.exposure_samples must be an integer in \[1, 256\]"),
    ({"exposure": 1e-4, "exposure_samples": 300}, "camera.exposure_samples must be"),
    ({"exposure": 1e-4, "exposure_samples": 2.5}, "camera.exposure_samples: expected an integer"),
    ({"exposure_samples": 4}, "camera.exposure_samples needs camera.exposure"),
    ({"flicker": "strong"}, "camera.flicker: expected a number"),
])
def test_bad_camera_effects_are_config_errors(settings, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(SimCameraSettings, settings, "camera")


def test_an_exposure_of_exactly_one_frame_period_is_accepted():
    s = from_mapping(SimCameraSettings, {"fps": 7000.0, "exposure": 1 / 7000.0, "duration": 0.01,
                                         "pretrigger": 0.0}, "camera")
    assert s.exposure == pytest.approx(1 / 7000)
    fading = from_mapping(SimCameraSettings, {"illumination_drift": -1.0, "duration": 0.9}, "camera")
    assert fading.steady_light is False
