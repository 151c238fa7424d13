"""The sim devices together: one hit, one time base, a real Photron video, clear errors."""
from __future__ import annotations

import numpy as np
import pytest

import fullfield.sim  # noqa: F401  (registers the sim backends)
from fullfield.drivers.devices import registry
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.formats.photron import open_video
from fullfield.sim.devices import SimCamera

SIM = {"beam": {"n_elements": 600}}


def _devices(tmp_path, sim_config=None, camera=None, daq=None, trigger=None):
    shared = {"sim_config": {**SIM, **(sim_config or {})}, "video_path": str(tmp_path / "v.cihx")}
    cam = registry.create("camera", {"backend": "sim", "duration": 0.01, "pretrigger": 0.002,
                                   **(camera or {})}, shared)
    dq = registry.create("daq", {"backend": "sim", "duration": 0.05, **(daq or {})}, shared)
    tr = registry.create("trigger", {"backend": "sim", **(trigger or {})}, shared)
    return cam, dq, tr, shared


def _run(cam, dq, tr):
    for d in (cam, dq, tr):
        d.configure()
    for d in (cam, dq, tr):
        d.arm()
    for d in (tr, dq, cam):
        d.wait(5.0)
    return cam.read(), dq.read(), tr.read()


def test_one_hit_seen_by_camera_and_daq_on_one_time_base(tmp_path):
    cam, dq, tr, shared = _devices(tmp_path, daq={"channels": [
        {"name": "force", "kind": "force", "sensitivity": 2.25e-3}]})
    video, daq, event = _run(cam, dq, tr)
    lab = shared["sim_lab"]
    assert lab is cam.lab is dq.lab is tr.lab
    assert event.time == 0.0 and event.level == 5.0 and not event.double_hit
    # The DAQ's force crosses the trigger level at its trigger sample (noise-free channel).
    f = daq.channel("force")
    i = daq.trigger_index
    assert f[i - 1] < 5.0 <= f[i + 1] and abs(f[i] - 5.0) < 0.05
    # The camera's frames are still until the trigger, then the beam moves.
    r = cam.renderer
    k = video.trigger_frame
    rest = r.frame_at(0)
    assert all(np.array_equal(r.frame_at(j), rest) for j in range(k))
    assert np.max(np.abs(r.frame_at(k + 2) - rest)) > 1e-3
    assert np.allclose(r.times, video.time) and video.time[k] == 0.0 == daq.time[i]
    cam.close()


def test_the_video_is_a_real_photron_recording_of_the_rendered_frames(tmp_path):
    cam, dq, tr, _ = _devices(tmp_path)
    video, _, _ = _run(cam, dq, tr)
    s = cam.settings
    with open_video(tmp_path / "v.cihx") as v:
        assert v.shape == (s.n_frames, 72, 1024)
        assert v.fps == s.fps and v.effective_bits == 12
        frame = np.asarray(v.frames[5], dtype=float)
    assert video.mm_per_px == s.mm_per_px and video.trigger_frame == s.trigger_frame
    # The decoded frame is the noise-free render plus the sensor's noise, and nothing else.
    ideal = s.offset + s.dn_per_electron * s.full_well * cam.renderer.frame_at(5)
    sigma = np.sqrt(s.dn_per_electron**2 * (s.full_well * cam.renderer.frame_at(5) + s.read_noise**2) + 1 / 12)
    z = (frame - ideal) / sigma
    assert abs(z.mean()) < 0.02 and z.std() == pytest.approx(1.0, rel=0.03)
    cam.close()


def test_double_hit_is_flagged(tmp_path):
    cam, dq, tr, _ = _devices(tmp_path, {"hammer": {"double_hit": {"delay": 0.003, "ratio": 0.4}}})
    _, _, event = _run(cam, dq, tr)
    assert event.double_hit and len(event.hit_times) == 2 and 0.003 < event.hit_times[1] < 0.0032
    cam.close()


def test_a_device_armed_after_the_hit_is_refused(tmp_path):
    cam, dq, tr, _ = _devices(tmp_path)
    for d in (cam, dq, tr):
        d.configure()
    cam.arm()
    tr.arm()
    tr.wait(1.0)
    dq.arm()
    with pytest.raises(DriverError, match="not armed when the trigger fired"):
        dq.wait(1.0)
    cam.wait(1.0)


def test_no_hit_without_the_trigger(tmp_path):
    cam, dq, tr, _ = _devices(tmp_path)
    dq.configure()
    dq.arm()
    with pytest.raises(DriverError, match="no trigger within 2"):
        dq.wait(2.0)


@pytest.mark.parametrize("role, settings, match", [
    ("trigger", {"level": 300.0}, "never fire"),
    ("camera", {"fps": 4000.0}, "Nyquist"),
    ("daq", {"channels": [{"name": "a", "kind": "acceleration", "position": 0.55}]}, "off the beam"),
    ("camera", {"shutter": 1.0}, "unknown key 'shutter' in section 'camera'"),
    ("camera", {"exposure": 1.0}, r"camera.exposure must be in \(0, 1 / fps\]"),
])
def test_impossible_settings_fail_when_the_device_is_made(tmp_path, role, settings, match):
    shared = {"sim_config": SIM}
    with pytest.raises(ConfigError, match=match):
        registry.create(role, {"backend": "sim", **settings}, shared)


def test_camera_needs_somewhere_to_write(tmp_path):
    shared = {"sim_config": SIM}
    cam = registry.create("camera", {"backend": "sim", "duration": 0.002, "pretrigger": 0.0}, shared)
    tr = registry.create("trigger", {"backend": "sim"}, shared)
    assert isinstance(cam, SimCamera)
    for d in (cam, tr):
        d.configure()
        d.arm()
    tr.wait(1.0)
    cam.wait(1.0)
    with pytest.raises(DriverError, match="camera.video_path"):
        cam.read()


def test_the_camera_s_truth_places_a_tilted_beam(tmp_path):
    cam, dq, tr, shared = _devices(tmp_path, sim_config={"notch": [{"position": 0.15}, {"position": 0.35}]},
                                   camera={"tilt_deg": -1.5, "vignetting": 0.2}, daq={"anti_alias": True})
    _, daq, _ = _run(cam, dq, tr)
    truth = cam.truth()
    assert truth["tilt_deg"] == -1.5 and truth["vignetting"] == 0.2
    # beam_left_px, beam_axis_px: the left end's point on the axis; the centre stays centred.
    t = np.radians(-1.5)
    length = 0.5 / (cam.settings.mm_per_px / 1000)
    assert truth["beam_left_px"] + length / 2 * np.cos(t) == pytest.approx((1024 - 1) / 2, abs=1e-9)
    assert truth["beam_axis_px"] - length / 2 * np.sin(t) == pytest.approx((72 - 1) / 2, abs=1e-9)
    assert sorted(shared["sim_lab"].truth()["notches"]) == ["0", "1"]
    assert dq.settings.anti_alias and np.all(np.isfinite(daq.data))
    cam.close()
