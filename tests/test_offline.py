"""A recording made elsewhere, through `analyze` offline and `acquire import`, with only the documented options.

The virtual lab records one test; the same test is then rewritten as another lab would hand it
over: a PFV-style ``.cih`` text header over a 12-bit packed ``.mraw``, the DAQ as an NI TDMS
file written by npTDMS (its own channel names, the force in kN, one accelerometer in g, both
accelerometers mounted positive downwards), camera and DAQ started together, a model YAML with
``180e9``-style numbers. Analysed with ``--channels``, ``--trigger-sample 0 --trigger-frame 0``
and ``--scale``, it must give the summary of the recorded session.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from fullfield.acquire.cli import main as acquire_main
from fullfield.analysis.pipeline import read_summary
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.drivers.formats.photron import open_video
from fullfield.drivers.formats.photron.writer import save_video
from fullfield.drivers.session import read_session
from tests.conftest import FAST_ANALYSIS, analyze_fails

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent
FAST = FAST_ANALYSIS
G = 9.80665  # m/s^2 per g


@pytest.fixture(scope="module")
def recorded(short_session) -> Path:
    """The shared short virtual-lab session (`tests.conftest.short_session`)."""
    return short_session


def _cih_text(template: str, *, width: int, height: int, n_frames: int, fps: float) -> str:
    """A PFV .cih header (the repository's real one as the template) for a 12-bit recording."""
    fields = {"Record Rate(fps)": f"{fps:g}", "Total Frame": str(n_frames), "Original Total Frame": str(n_frames),
              "Start Frame": "0", "Correct Trigger Frame": "0", "Save Step": "1", "Image Width": str(width),
              "Image Height": str(height), "Color Bit": "12", "EffectiveBit Depth": "12",
              "EffectiveBit Side": "Lower", "Trigger Mode": "Start"}
    lines = []
    for line in template.splitlines():
        key = line.split(" :", 1)[0]
        lines.append(f"{key} : {fields[key]}" if key in fields else line)
    return "\r\n".join(lines) + "\r\n"


@pytest.fixture(scope="module")
def foreign(recorded, tmp_path_factory) -> dict:
    """The recorded test as another lab's files: .cih + 12-bit .mraw, a TDMS DAQ file, maps."""
    from nptdms import ChannelObject, GroupObject, TdmsWriter

    folder = tmp_path_factory.mktemp("elsewhere")
    with read_session(recorded) as s:
        daq, structure = s.daq, dict(s.structure)
        video = s.video
        frames = np.asarray(video.frames[:])
        fps, mm_per_px = video.fps, video.mm_per_px
        # Camera and DAQ started together: both records begin at the same instant.
        assert video.trigger_frame / fps == pytest.approx(daq.trigger_index / daq.sample_rate)
    save_video(folder / "rec.cihx", frames, fps, bits=12, effective_bits=12)
    (folder / "rec.cihx").unlink()
    template = (ROOT / "data" / "photron" / "sample_60k_16bit.cih").read_text(encoding="latin-1")
    (folder / "rec.cih").write_text(_cih_text(template, width=frames.shape[2], height=frames.shape[1],
                                              n_frames=frames.shape[0], fps=fps), encoding="latin-1")
    rows = {c.name: i for i, c in enumerate(daq.channels)}
    kinds = {"force": ("Kraft", "kN", 1e-3, "+y"), "acc1": ("Beschl_A", "g", -1.0 / G, "-y"),
             "acc2": ("Beschl_B", "m/s^2", -1.0, "-y")}
    with TdmsWriter(folder / "daq.tdms") as writer:
        objects = [GroupObject("Messung")]
        for name, (tdms_name, unit, factor, _) in kinds.items():
            objects.append(ChannelObject("Messung", tdms_name, daq.data[rows[name]] * factor,
                                         properties={"wf_increment": 1.0 / daq.sample_rate, "unit_string": unit}))
        writer.write_segment(objects)
    channel_map = {"channels": [
        {"source": f"Messung/{tdms_name}", "name": name, "kind": daq.channels[rows[name]].kind, "unit": unit,
         "position": float(daq.channels[rows[name]].position), "direction": direction}
        for name, (tdms_name, unit, _, direction) in kinds.items()]}
    (folder / "channels.yaml").write_text(yaml.safe_dump(channel_map, sort_keys=False))
    # The modulus spelt as people write it (YAML 1.1 would read "180e9" as text).
    model = re.sub(r"^E: .*$", f"E: {structure['E'] / 1e9:g}e9", yaml.safe_dump(structure, sort_keys=False),
                   flags=re.MULTILINE)
    (folder / "model.yaml").write_text(model)
    assert "E: 180e9" in model
    return {"video": folder / "rec.cih", "daq": folder / "daq.tdms", "channels": folder / "channels.yaml",
            "model": folder / "model.yaml", "scale": f"{mm_per_px} mm/px", "folder": folder}


def _same_summary(a: dict, b: dict, rtol: float = 1e-7) -> None:
    # The same records lined up alike give the same numbers but for round-off (units converted
    # and back); a DAQ record of another length moves the FRF lines, and the figures by ~1e-4.
    np.testing.assert_allclose(b["frequencies_hz"], a["frequencies_hz"], rtol=rtol)
    for route in ("camera", "accelerometer"):
        # the same element; one element either way where the FRF lines moved (rtol above round-off)
        tolerance = 0.0 if rtol < 1e-6 else 0.004
        assert abs(b[f"{route}_element_dip_position_m"] - a[f"{route}_element_dip_position_m"]) <= tolerance
        assert b[f"{route}_E_global"] == pytest.approx(a[f"{route}_E_global"], rel=10 * rtol)


def _collinearity(results: Path) -> np.ndarray:
    import h5py

    with h5py.File(results, "r") as f:
        return f["stages/ema/camera_collinearity"][()]


def test_a_foreign_recording_gives_the_recorded_sessions_summary(recorded, foreign, tmp_path, capsys):
    with open_video(foreign["video"]) as video:
        assert video.meta.header_format == "cih" and video.meta.bits == 12
    assert analyze_main([str(recorded), "--out", str(tmp_path / "recorded"), *FAST]) == 0
    args = [str(foreign["video"]), "--daq", str(foreign["daq"]), "--channels", str(foreign["channels"]),
            "--model", str(foreign["model"]), "--trigger-sample", "0", "--trigger-frame", "0",
            "--scale", foreign["scale"]]
    assert analyze_main([*args, "--out", str(tmp_path / "offline"), *FAST]) == 0
    printed = capsys.readouterr().out
    assert "lined up: DAQ trigger at sample 0 (stated), camera at frame 0 (stated); scale 0.515 mm/px (stated)" in printed
    _same_summary(read_summary(tmp_path / "recorded" / "results.h5"), read_summary(tmp_path / "offline" / "results.h5"))
    # The same files made a session by `acquire import`, then analysed as any session.
    assert acquire_main(["import", *args, "--out", str(tmp_path / "imported.h5")]) == 0
    assert "analyze it with --allow-external" in capsys.readouterr().err
    # The video lies in another folder: a session file does not open it unless the user says so.
    err = analyze_fails([str(tmp_path / "imported.h5"), "--out", str(tmp_path / "imported"), *FAST], capsys)
    assert f"links the video {foreign['video'].resolve()}, outside the session file's folder" in err
    assert analyze_main([str(tmp_path / "imported.h5"), "--out", str(tmp_path / "imported"), *FAST,
                         "--allow-external-video"]) == 0   # the old name of --allow-external
    _same_summary(read_summary(tmp_path / "recorded" / "results.h5"), read_summary(tmp_path / "imported" / "results.h5"))
    with read_session(tmp_path / "imported.h5", allow_external=True) as s:
        assert s.video.trigger_frame == 0 and s.daq.trigger_index == 0 and s.video.mm_per_px == pytest.approx(0.515)
        assert [c.name for c in s.daq.channels] == ["force", "acc1", "acc2"]
        assert "synchronisation" in s.config_text



def test_nothing_only_the_user_knows_is_guessed(foreign, tmp_path, capsys):
    base = [str(foreign["video"]), "--daq", str(foreign["daq"]), "--channels", str(foreign["channels"]),
            "--model", str(foreign["model"]), "--out", str(tmp_path / "res"), "--quiet"]
    # No trigger sample: the TDMS file does not say where the trigger is.
    err = analyze_fails([*base, "--scale", foreign["scale"]], capsys)
    assert "cannot line up the camera with the DAQ" in err and "--trigger-sample" in err
    # No scale: the .cih has no calibration.
    err = analyze_fails([*base, "--trigger-sample", "0"], capsys)
    assert "--scale" in err and "--scale-from-length" in err
    err = analyze_fails([*base, "--trigger-sample", "0", "--scale", "0.515"], capsys)
    assert "m/px" in err and "0.515 mm/px" in err
    # A model without its section: every geometric and material key is named.
    partial = tmp_path / "partial.yaml"
    partial.write_text("length: 0.5\nE: 180e9\ndensity: 7850\n")
    err = analyze_fails([*base[:5], "--model", str(partial), *base[7:], "--trigger-sample", "0", "--scale", foreign["scale"]],
                 capsys)
    assert "height, width, supports" in err
    # Another video format is named as such, not blamed on --daq.
    avi = tmp_path / "x.avi"
    avi.write_bytes(b"RIFF")
    err = analyze_fails([str(avi), "--daq", str(foreign["daq"]), "--out", str(tmp_path / "r")], capsys)
    assert "x.avi: not a Photron video" in err
    assert not (tmp_path / "res" / "results.h5").exists()


def test_the_scale_from_the_beams_length(foreign, recorded):
    from fullfield.analysis.pipeline.offline import scale_from_length

    with open_video(foreign["video"]) as video, read_session(recorded) as s:
        length = float(s.structure["length"])
        frame = np.asarray(video.frames[0])
    scale, std = scale_from_length(frame, length)
    # The virtual lab's camera: 0.515 mm/px; the ends found within a pixel or so.
    assert scale == pytest.approx(0.515e-3, rel=3e-3)
    assert 0 < std < 1e-3 * scale


def test_a_plain_hdf5_daq_file_with_its_own_trigger_offset(recorded, tmp_path, capsys):
    # The DAQ as a plain HDF5 file of one dataset per channel, 100 samples fewer before the
    # trigger than the camera's own (its trigger at 412, stated), the video's .cihx stating its
    # trigger frame (80 of the saved frames, numbered from -80) and its scale.
    import h5py

    with read_session(recorded) as s:
        daq, structure = s.daq, dict(s.structure)
    with h5py.File(tmp_path / "daq_plain.h5", "w") as f:
        f.attrs["sample_rate"] = daq.sample_rate
        for name, row in (("F", 0), ("A1", 1), ("A2", 2)):
            f[name] = daq.data[row, 100:] * (1.0 if name == "F" else -1.0)
    (tmp_path / "channels.yaml").write_text(
        "channels:\n"
        "  - {source: /F, name: force, kind: force, unit: N, position: 0.1, direction: '+y'}\n"
        "  - {source: /A1, name: acc1, kind: acceleration, unit: m/s^2, position: 0.1, direction: '-y'}\n"
        "  - {source: /A2, name: acc2, kind: acceleration, unit: m/s^2, position: 0.3, direction: '-y'}\n")
    (tmp_path / "model.yaml").write_text(yaml.safe_dump(structure))
    assert analyze_main([str(recorded), "--out", str(tmp_path / "recorded"), *FAST]) == 0
    assert analyze_main([str(recorded.with_suffix(".cihx")), "--daq", str(tmp_path / "daq_plain.h5"),
                         "--channels", str(tmp_path / "channels.yaml"), "--model", str(tmp_path / "model.yaml"),
                         "--trigger-sample", str(daq.trigger_index - 100), "--out", str(tmp_path / "offline"),
                         *FAST]) == 0
    assert (f"lined up: DAQ trigger at sample {daq.trigger_index - 100} (stated), camera at frame 80 (header)"
            in capsys.readouterr().out)
    # The bar: frequencies within 0.1 %, the same notch element.
    _same_summary(read_summary(tmp_path / "recorded" / "results.h5"), read_summary(tmp_path / "offline" / "results.h5"),
                  rtol=1e-4)
    # Lined up, the camera's shapes are as collinear as the session's (a camera shifted by its 80
    # pretrigger frames against the DAQ gave 0.94 for the first mode).
    np.testing.assert_allclose(_collinearity(tmp_path / "offline" / "results.h5"),
                               _collinearity(tmp_path / "recorded" / "results.h5"), atol=1e-3)


def test_lined_up_by_the_hit(recorded, foreign, tmp_path, capsys):
    # Camera and DAQ started together (the truth: offset 0). The force's onset is found to a
    # sample; the first frame that moves comes 2 frames (0.25 ms) after the hit here.
    args = [str(foreign["video"]), "--daq", str(foreign["daq"]), "--channels", str(foreign["channels"]),
            "--model", str(foreign["model"]), "--sync", "hit", "--scale", foreign["scale"]]
    assert analyze_main([*args, "--out", str(tmp_path / "hit"), *FAST]) == 0
    printed = capsys.readouterr().out
    found = re.search(r"DAQ trigger at sample (\d+) \(hit\), camera at frame (\d+) \(hit, up to 2 frames late\)",
                      printed)
    assert found, printed
    with read_session(recorded) as s:
        hit_sample, hit_frame = s.daq.trigger_index, s.video.trigger_frame     # the virtual lab hits at its trigger
    assert abs(int(found.group(1)) - hit_sample) <= 1
    assert 0 <= int(found.group(2)) - hit_frame <= 2
    assert analyze_main([str(recorded), "--out", str(tmp_path / "recorded"), *FAST]) == 0
    # The bar: frequencies within 0.1 %, the same notch element.
    a, b = read_summary(tmp_path / "recorded" / "results.h5"), read_summary(tmp_path / "hit" / "results.h5")
    np.testing.assert_allclose(b["frequencies_hz"], a["frequencies_hz"], rtol=1e-3)
    assert abs(b["camera_element_dip_position_m"] - a["camera_element_dip_position_m"]) < 0.004
    with pytest.raises(SystemExit):
        analyze_main([*args, "--trigger-frame", "0", "--sync", "bad", "--out", str(tmp_path / "x")])
    assert "invalid choice: 'bad'" in capsys.readouterr().err
    err = analyze_fails([*args, "--trigger-frame", "0", "--out", str(tmp_path / "x")], capsys)
    assert "--sync hit finds both triggers" in err


def test_import_replaces_an_old_output_only_when_asked_and_never_an_input(foreign, tmp_path, capsys):
    args = ["import", str(foreign["video"]), "--daq", str(foreign["daq"]), "--channels", str(foreign["channels"]),
            "--model", str(foreign["model"]), "--trigger-sample", "0", "--trigger-frame", "0", "--scale",
            foreign["scale"]]
    out = tmp_path / "imported.h5"
    assert acquire_main([*args, "--out", str(out), "--copy"]) == 0
    first = out.read_bytes()
    capsys.readouterr()
    assert acquire_main([*args, "--out", str(out), "--copy"]) == 2
    assert "the file exists; choose another name, or give --overwrite" in capsys.readouterr().err
    assert out.read_bytes() == first
    assert acquire_main([*args, "--out", str(out), "--copy", "--overwrite"]) == 0
    with read_session(out) as s:
        assert s.video.frames.shape[0] > 0 and s.daq.trigger_index == 0
    inputs = {name: foreign[name].read_bytes() for name in ("video", "daq", "channels", "model")}
    for name in inputs:
        target = foreign[name] if name != "daq" else foreign["daq"].with_suffix(".h5")
        if name == "daq":
            os.link(foreign["daq"], target)     # the DAQ file under a session's name: still the input
        capsys.readouterr()
        assert acquire_main([*args, "--out", str(target), "--overwrite"]) == 2
        assert "an input of this command" in capsys.readouterr().err
    assert {name: foreign[name].read_bytes() for name in inputs} == inputs
