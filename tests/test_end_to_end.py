"""acquire --sim then analyze, on a short virtual-lab test: the whole chain and its errors."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from fullfield.acquire import config as lab_config
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.analysis.pipeline import read_summary
from fullfield.drivers.session import read_session, write_session
from tests.conftest import FAST_ANALYSIS, analyze_fails

pytestmark = pytest.mark.slow

FAST = FAST_ANALYSIS


@pytest.fixture(scope="module")
def session(short_session) -> Path:
    """The shared short virtual-lab session (`tests.conftest.short_session`)."""
    return short_session


def test_analysis_writes_results_report_and_caches_stages(session, tmp_path, capsys):
    out = tmp_path / "res"
    assert analyze_main([str(session), "--out", str(out), *FAST]) == 0
    printed = capsys.readouterr().out
    assert "stages run: dic" in printed
    summary = read_summary(out / "results.h5")
    with read_session(session) as s:
        modes = s.truth["modes"]
        kinds = str(modes["kinds"]).split(",")
        elastic = np.asarray(modes["frequencies"])[[k == "elastic" for k in kinds]]
    found = np.asarray(summary["frequencies_hz"])
    with h5py.File(out / "results.h5", "r") as h5:
        band = h5["stages/frf/band_hz"][()]          # frf.band_hz: auto, from the record
        modes_used = h5["stages/update/modes_used"][()]
    # The default lab's 8000 fps and 0.25 ms hammer pulse: 0.8 x the camera's Nyquist frequency.
    assert band.tolist() == [0.0, 3200.0]
    in_band = elastic[elastic < band[1] * 0.99]
    assert found.size == in_band.size == modes_used.size == 4     # every bending mode the record resolves
    np.testing.assert_allclose(found, in_band, rtol=2e-3)
    assert 150e9 < summary["camera_E_global"] < 230e9
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 7
    assert {p.stem for p in (out / "figures").iterdir()} >= {"first_frame", "stabilization", "parameters", "mac"}
    assert (out / "figures" / "parameters.png").stat().st_size > 1000
    from fullfield.analysis.pipeline import read_uff

    shapes = [d for d in read_uff(out / "camera_shapes.uff") if d["type"] == 55]
    assert len(shapes) == found.size
    assert [d["type"] for d in read_uff(out / "accelerometer_frf.uff")] == [164, 2411, 58, 58]
    # Only the update runs again when only its settings change.
    assert analyze_main([str(session), "--out", str(out), *FAST, "--set", "updating.weighting=unitary",
                         "--set", "updating.anomaly_width_m=0.02"]) == 0
    printed = capsys.readouterr().out
    assert re.search(r"stages run: update [\d.]+ s;", printed)
    # With the anomaly's width stated, the depth its excess compliance means for a notch that wide.
    summary = read_summary(out / "results.h5")
    assert re.search(r"a notch 20\.0 mm wide that adds that compliance is [\d.]+ mm deep", printed)
    trusted = [r for r in ("camera", "accelerometer") if summary[f"{r}_status"] == "ok"]
    assert trusted, [summary[f"{r}_status"] for r in ("camera", "accelerometer")]
    for route in trusted:
        assert summary[f"{route}_depth_at_width_m"] == pytest.approx(
            0.015 * (1 - (1 + summary[f"{route}_anomaly_compliance_m"] / 0.02) ** (-1 / 3)), rel=1e-9)
    assert analyze_main([str(session), "--out", str(out), *FAST, "--set", "updating.weighting=unitary",
                         "--from", "ema"]) == 0
    assert re.search(r"stages run: ema [\d.]+ s, update", capsys.readouterr().out)



def test_session_without_camera_is_refused(session, tmp_path, capsys):
    with read_session(session) as s:
        bare = write_session(tmp_path / "bare.h5", daq=s.daq, video=None, trigger=s.trigger,
                             structure=s.structure, config_text=s.config_text)
    out = tmp_path / "res"
    err = analyze_fails([str(bare), "--out", str(out), *FAST], capsys)
    assert "no camera data" in err and "analyze VIDEO.cihx --daq" in err
    assert not out.exists()


def test_band_without_modes_is_refused(session, tmp_path, capsys):
    out = tmp_path / "res"
    err = analyze_fails([str(session), "--out", str(out), *FAST, "--set", "frf.band_hz=[0, 200]"], capsys, status=3)
    assert "no stable poles" in err and "frf.band_hz" in err
    assert not (out / "results.h5").exists() and not (out / "report.html").exists()


def test_offline_recording_with_a_model_that_does_not_pair(session, tmp_path, capsys):
    with read_session(session) as s:
        structure = dict(s.structure)
    structure.update(supports="clamped", n_elements=150)
    model = tmp_path / "model.yaml"
    model.write_text(yaml.safe_dump(structure))
    out = tmp_path / "res"
    err = analyze_fails([str(session.with_suffix(".cihx")), "--daq", str(session), "--model", str(model),
                  "--out", str(out), *FAST], capsys, status=3)
    assert "pair" in err and "mode" in err
    assert not (out / "results.h5").exists()


def test_cli_entry_point_reports_bad_config_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "fullfield.analysis.pipeline.cli", str(tmp_path / "x.h5"), "--out", str(tmp_path),
                           "--set", "updating.weightin=unitary"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "unknown key 'weightin' in section 'analysis.updating'" in proc.stderr
    assert proc.stderr.strip().count("\n") == 0


def test_roving_hammer_session_feeds_the_accelerometer_route(session, tmp_path, capsys):
    from fullfield.acquire.roving import run_roving

    data = lab_config.load_yaml(lab_config.default_text())
    data = lab_config.merge(data, lab_config.load_yaml(lab_config.preset_text("roving-hammer")))
    data = lab_config.merge(data, {"daq": {"duration": 0.2}})
    roving = tmp_path / "roving.h5"
    run_roving(lab_config.parse(data, yaml.safe_dump(data, sort_keys=False), "<short roving>"), roving)
    out = tmp_path / "res"
    assert analyze_main([str(session), "--roving", str(roving), "--out", str(out), *FAST]) == 0
    capsys.readouterr()
    with h5py.File(out / "results.h5") as h5:
        positions = h5["stages/update/accelerometer_positions"][()]
        shapes = h5["stages/ema/roving_shapes"][()]
        camera = h5["stages/ema/camera_shapes"][()]
        camera_x = h5["stages/dic/positions_m"][()]
    np.testing.assert_allclose(positions, np.arange(1, 10) * 0.05)
    assert shapes.shape[1] == 9
    # By reciprocity the roving shapes are the camera's shapes at the hit positions, up to scale.
    assert len(shapes) == 4                # frf.band_hz: auto, 0-3200 Hz: the fourth bending mode too
    macs = []
    for roving_shape, camera_shape in zip(shapes, camera):
        at_hits = np.interp(positions, camera_x, camera_shape)
        macs.append(np.dot(roving_shape, at_hits) ** 2 / (np.dot(roving_shape, roving_shape) * np.dot(at_hits, at_hits)))
    # The fourth (2676 Hz, about two hits per half wave and the noisiest of the shapes) a little less.
    assert min(macs[:3]) > 0.99 and macs[3] > 0.98, macs
    summary = read_summary(out / "results.h5")
    assert summary["accelerometer_iterations"] >= 1
    err = analyze_fails([str(session), "--roving", str(session), "--out", str(tmp_path / "bad"), *FAST], capsys)
    assert "no /roving group" in err


def test_offline_route_takes_the_trigger_as_an_index_into_the_saved_frames(session, tmp_path):
    # PFV numbers the saved frames from the start frame (negative when frames were kept before
    # the trigger), so the trigger's frame number is 0 and its index is -start_frame.
    from fullfield.analysis.pipeline import load_offline, load_session
    from fullfield.drivers.formats.photron import open_video

    with read_session(session) as s:
        model = tmp_path / "model.yaml"
        model.write_text(yaml.safe_dump(dict(s.structure)))
    with open_video(session.with_suffix(".cihx")) as video:
        assert video.meta.start_frame < 0 and video.meta.trigger_frame == 0
        expected = -video.meta.start_frame
    with load_offline(session.with_suffix(".cihx"), session, model) as offline, load_session(session) as recorded:
        assert offline.video.trigger_frame == recorded.video.trigger_frame == expected > 0


def test_an_output_folder_that_cannot_be_written_is_said_before_any_work(session, tmp_path, capsys):
    from fullfield.acquire.cli import main as acquire_main

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    err = analyze_fails([str(session), "--out", str(blocker / "res"), "--quiet"], capsys)
    assert "a-file/res: cannot write into this folder" in err
    assert "stages run" not in capsys.readouterr().out
    assert acquire_main(["--sim", "--out", str(blocker / "test.h5"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "a-file: cannot write into this folder" in err, err


def test_frames_window_analyses_part_of_the_video_lined_up_with_the_daq(session, tmp_path, capsys):
    # --frames 40:1200: the trigger frame (80) moves to 40 of the window; the FRFs still line the
    # video up with the DAQ, so the modes are those of the whole record.
    quick = [*FAST, "--set", "dic.step=16", "--set", "dic.rows=1", "--set", "report.enabled=false"]
    out = tmp_path / "window"
    assert analyze_main([str(session), "--out", str(out), "--frames", "40:1200", *quick]) == 0
    with h5py.File(out / "results.h5", "r") as h5:
        dic = h5["stages/dic"]
        assert dic["time_s"].shape == (1160,) and int(dic.attrs["trigger_frame"]) == 40
        assert np.isclose(dic["time_s"][40], 0.0)
    with read_session(session) as s:
        modes = s.truth["modes"]
        kinds = str(modes["kinds"]).split(",")
        elastic = np.asarray(modes["frequencies"])[[k == "elastic" for k in kinds]]
    found = read_summary(out / "results.h5")["frequencies_hz"]
    assert np.max(np.abs(found / elastic[:len(found)] - 1)) < 2e-3
    assert "leaves out the trigger frame 80" in analyze_fails(
        [str(session), "--out", str(tmp_path / "x"), "--frames", "100:400", *quick], capsys)
    assert "give START:STOP" in analyze_fails(
        [str(session), "--out", str(tmp_path / "x"), "--frames", "100", *quick], capsys)
