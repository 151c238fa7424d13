"""`acquire --sim` end to end: the session file complete and readable, repeatable by seed."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from fullfield.acquire.cli import main
from fullfield.drivers.session import read_session

SHORT = """
camera: {duration: 0.01, pretrigger: 0.002}
daq: {duration: 0.05}
sim: {beam: {n_elements: 600}}
"""


def _acquire(tmp_path: Path, name: str, extra: str = "", sim: str = "") -> Path:
    cfg = tmp_path / f"{name}.yaml"
    # `sim` joins the sim section (a key given twice is refused)
    cfg.write_text(SHORT.replace("sim: {", "sim: {" + sim) + extra)
    out = tmp_path / f"{name}.h5"
    assert main(["--sim", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    return out


def test_session_file_is_complete_and_readable(tmp_path, capsys):
    out = _acquire(tmp_path, "test")
    printed = capsys.readouterr().out
    assert "3 channels (force, acc1, acc2)" in printed and "80 frames of 72 x 1024 px (rows x columns)" in printed
    assert "peak force" in printed and "trigger  at t = 0 s" in printed and "MB" in printed
    with read_session(out) as s:
        assert [c.name for c in s.daq.channels] == ["force", "acc1", "acc2"]
        assert s.daq.sample_rate == 51200.0 and s.daq.data.shape == (3, 2560)
        assert s.video.frames.shape == (80, 72, 1024) and s.video.fps == 8000.0
        assert s.video.trigger_frame == 16 and s.video.mm_per_px == 0.515
        assert np.asarray(s.video.frames[20]).max() > 1000
        assert s.trigger.source == "sim" and s.trigger.time == 0.0
        assert s.structure["E"] == 180e9 and len(s.structure["point_masses"]) == 2
        assert yaml.safe_load(s.config_text)["camera"]["duration"] == 0.01
        t = s.truth
        assert t["E_global"] == 190e9 and t["notch"]["position"] == 0.25
        assert t["element_height"].shape == (600,) and t["modes"]["frequencies"].size >= 5
        assert t["camera"]["mm_per_px"] == 0.515 and t["camera"]["rows_along"] == "-y"
        assert t["hammer"]["position"] == 0.1
        # The DAQ's peak force is the hammer's.
        assert np.max(s.daq.channel("force")) == pytest.approx(t["hammer"]["peak"], rel=0.01)
    # The video lies beside the session file, linked by a relative path.
    assert (tmp_path / "test.cihx").is_file() and (tmp_path / "test.mraw").is_file()


def test_same_seed_same_files_other_seed_other_files(tmp_path):
    a = _acquire(tmp_path, "a")
    b = _acquire(tmp_path, "b")
    c = _acquire(tmp_path, "c", sim="seed: 1, ")
    assert (tmp_path / "a.mraw").read_bytes() == (tmp_path / "b.mraw").read_bytes()
    assert (tmp_path / "a.mraw").read_bytes() != (tmp_path / "c.mraw").read_bytes()
    with read_session(a) as sa, read_session(b) as sb, read_session(c) as sc:
        assert np.array_equal(sa.daq.data, sb.daq.data)
        assert not np.array_equal(sa.daq.data, sc.daq.data)
        assert np.array_equal(sa.truth["camera"]["speckle_centres"], sb.truth["camera"]["speckle_centres"])


def test_copy_mode_puts_the_frames_in_the_session(tmp_path):
    out = _acquire(tmp_path, "copy", "\nsession: {video_mode: copy}\n")
    with read_session(out) as s:
        assert s.video.source is None and s.video.frames.shape == (80, 72, 1024)


@pytest.mark.slow
def test_the_demo_records_the_default_virtual_lab(tmp_path, capsys):
    from fullfield.acquire.demo import main as demo

    assert demo([str(tmp_path / "demo")]) == 0
    with read_session(tmp_path / "demo" / "session.h5") as s:
        assert s.video.frames.shape == (3200, 72, 1024)
        assert s.daq.data.shape == (3, 20480)
        assert s.truth["beam"]["n_elements"] == 2000
        last = np.asarray(s.video.frames[-1])
        assert last.dtype == np.uint16 and 0 < last.max() < 4096
