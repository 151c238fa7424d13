"""The photron-file camera: waiting for a new recording to land in a folder."""
from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import fullfield.drivers.devices.backends  # noqa: F401  (registers the real backends)
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.photron_file import PhotronFileCamera
from fullfield.drivers.devices.registry import create


def _copy_slowly(src_dir: Path, dst_dir: Path, stem: str, header_suffix: str, delay: float = 0.15,
                 stop_after: int | None = None) -> threading.Thread:
    """Copy a recording the way a camera PC saves it: the .mraw in pieces, then the header."""

    def run() -> None:
        time.sleep(delay)
        data = (src_dir / f"{stem}.mraw").read_bytes()
        pieces = np.array_split(np.frombuffer(data, np.uint8), 4)
        with open(dst_dir / f"{stem}.mraw", "wb") as fh:
            for i, piece in enumerate(pieces):
                if stop_after is not None and i == stop_after:
                    break
                fh.write(piece.tobytes())
                fh.flush()
                time.sleep(delay)
        shutil.copy(src_dir / f"{stem}{header_suffix}", dst_dir / f"{stem}{header_suffix}")

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _camera(folder: Path, **settings) -> PhotronFileCamera:
    camera = create("camera", {"backend": "photron-file", "folder": str(folder), "settle_s": 0.3,
                               "poll_s": 0.05, **settings})
    camera.configure()
    return camera


def test_waits_for_a_new_recording(photron_dir: Path, tmp_path: Path) -> None:
    shutil.copy(photron_dir / "ball_12bit.cihx", tmp_path)  # an older recording: not this test's
    shutil.copy(photron_dir / "ball_12bit.mraw", tmp_path)
    with _camera(tmp_path, mm_per_px=0.05) as camera:
        camera.arm()
        thread = _copy_slowly(photron_dir, tmp_path, "beam", ".cihx")
        camera.wait(timeout=20)
        assert not thread.is_alive()  # accepted only once the copy had finished
        record = camera.read()
        assert record.source == str(tmp_path / "beam.cihx")
        assert record.frames.shape == (4, 80, 1024)
        assert record.fps == 20.0 and record.effective_bits == 12 and record.mm_per_px == 0.05
        reference = np.fromfile(photron_dir / "beam.mraw", "<u2").reshape(4, 80, 1024)
        np.testing.assert_array_equal(np.asarray(record.frames), reference)
        assert record.header["recordInfo"]["recordRate"] == "50000"
    assert camera.state == "closed"


def test_existing_recordings_do_not_count(photron_dir: Path, tmp_path: Path) -> None:
    shutil.copy(photron_dir / "beam.cihx", tmp_path)
    shutil.copy(photron_dir / "beam.mraw", tmp_path)
    with _camera(tmp_path) as camera:
        camera.arm()
        with pytest.raises(DriverError, match=r"no new complete recording .* within 0.5 s"):
            camera.wait(timeout=0.5)


def test_incomplete_recording_times_out_saying_why(photron_dir: Path, tmp_path: Path) -> None:
    with _camera(tmp_path) as camera:
        camera.arm()
        thread = _copy_slowly(photron_dir, tmp_path, "ball_12bit", ".cihx", delay=0.05, stop_after=2)
        with pytest.raises(DriverError, match=r"ball_12bit\.cihx: ball_12bit\.mraw is 1658880 bytes, its header gives"):
            camera.wait(timeout=1.5)
        thread.join()


def test_pattern_selects_the_recording(photron_dir: Path, tmp_path: Path) -> None:
    with _camera(tmp_path, pattern="ball_*") as camera:
        camera.arm()
        first = _copy_slowly(photron_dir, tmp_path, "beam", ".cihx", delay=0.02)
        first.join()
        second = _copy_slowly(photron_dir, tmp_path, "ball_12bit", ".cihx", delay=0.05)
        camera.wait(timeout=20)
        second.join()
        record = camera.read()
        assert Path(record.source).name == "ball_12bit.cihx" and record.frames.shape == (15, 384, 384)
        assert record.mm_per_px is None and record.fps == 30000


def test_rearm_keeps_records_already_read(photron_dir: Path, tmp_path: Path) -> None:
    with _camera(tmp_path) as camera:
        camera.arm()
        _copy_slowly(photron_dir, tmp_path, "beam", ".cihx", delay=0.02).join()
        camera.wait(timeout=20)
        first = camera.read()
        camera.arm()
        _copy_slowly(photron_dir, tmp_path, "ball_12bit", ".cihx", delay=0.02).join()
        camera.wait(timeout=20)
        second = camera.read()
        assert first.frames[0].shape == (80, 1024)  # still readable
        assert second.frames.shape == (15, 384, 384)


def test_settings_are_checked(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="settle"):
        create("camera", {"backend": "photron-file", "folder": str(tmp_path), "setle_s": 1})
    with pytest.raises(ConfigError, match="folder"):
        create("camera", {"backend": "photron-file"})
    with pytest.raises(ConfigError, match="mm_per_px"):
        create("camera", {"backend": "photron-file", "folder": str(tmp_path), "mm_per_px": -2.0})
    camera = create("camera", {"backend": "photron-file", "folder": str(tmp_path / "absent")})
    with pytest.raises(ConfigError, match="is not a folder"):
        camera.configure()
    with pytest.raises(DriverError, match="call configure"):
        camera.arm()
