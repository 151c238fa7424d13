"""The lab config: the embedded default, presets, merging and the errors before anything runs."""
from __future__ import annotations

import re

import pytest
import yaml

from fullfield.acquire import config as lab_config
from fullfield.acquire.cli import main
from fullfield.drivers.errors import ConfigError


def test_default_is_the_paper_s_experiment_on_the_virtual_lab():
    cfg = lab_config.load(sim=True)
    assert cfg.uses_sim()
    assert {cfg.camera["backend"], cfg.daq["backend"], cfg.trigger["backend"]} == {"sim"}
    assert cfg.structure.E == 180e9 and cfg.structure.n_elements == 999
    assert [(p.position, p.mass) for p in cfg.structure.point_masses] == [(0.1, 0.004), (0.3, 0.004)]
    assert cfg.sim.beam.E == 190e9 and cfg.sim.beam.length == 0.5
    assert cfg.sim.notch.position == 0.25 and cfg.sim.hammer.position == 0.1
    assert cfg.camera["mm_per_px"] == 0.515 and cfg.camera["roi"] == [476, 0, 72, 1024]
    # The recorded text is the config itself.
    assert yaml.safe_load(cfg.text)["sim"]["notch"]["depth"] == 0.003


def test_defaults_of_the_schemas_agree_with_the_embedded_file():
    # An empty sim: section means the same lab as the embedded file spells out.
    from fullfield.drivers.config import from_mapping, to_mapping
    from fullfield.sim.config import SimConfig

    assert to_mapping(lab_config.load(sim=True).sim) == to_mapping(from_mapping(SimConfig, {}, "sim"))


def test_acquire_config_prints_the_default(capsys):
    assert main(["config"]) == 0
    out = capsys.readouterr().out
    assert out == lab_config.default_text()
    assert yaml.safe_load(out)["daq"]["sample_rate"] == 51200.0


def test_offcentre_preset_moves_the_notch_only(capsys):
    cfg = lab_config.load(preset="offcentre-notch")
    assert cfg.sim.notch.position == 0.35 and cfg.sim.notch.depth == 0.003
    assert main(["config", "--preset", "offcentre-notch"]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["sim"]["notch"]["position"] == 0.35


def test_a_user_file_merges_over_the_default_with_sim(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text("sim:\n  notch: {position: 0.4}\ncamera:\n  fps: 10000.0\n")
    cfg = lab_config.load(str(path), sim=True)
    # Only the position changes; the width stays the default's.
    assert cfg.sim.notch.position == 0.4 and cfg.sim.notch.width == lab_config.load(sim=True).sim.notch.width
    assert cfg.camera["fps"] == 10000.0 and cfg.camera["backend"] == "sim"


def test_a_file_without_sim_stands_alone(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text("camera: {backend: sim}\ntrigger: {backend: sim}\n")
    with pytest.raises(ConfigError, match="section 'daq' is missing"):
        lab_config.load(str(path))


@pytest.mark.parametrize("text, match", [
    ("cameras: {}", "unknown section 'cameras'; valid sections: session, camera"),
    ("daq: {backend: null}", "section 'daq' has no 'backend' key"),
    ("sim: {notch: {positon: 0.3}}", "unknown key 'positon' in section 'sim.notch' .*did you mean 'position'"),
    ("session: {timeout: -1}", "session.timeout"),
    ("structure: {E: -1}", "structure.E"),
])
def test_config_errors_name_section_and_key(tmp_path, text, match):
    path = tmp_path / "lab.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        lab_config.load(str(path), sim=True)


def test_unknown_preset_and_missing_file():
    with pytest.raises(ConfigError, match="unknown preset 'nope'; presets: default, offcentre-notch"):
        lab_config.load(preset="nope")
    with pytest.raises(ConfigError, match="cannot read"):
        lab_config.load("/no/such/lab.yaml")
    with pytest.raises(ConfigError, match="--sim"):
        lab_config.load()


@pytest.mark.parametrize("tweak, match", [
    ("camera: {fps: 3000.0}", "Nyquist"),                                 # frame rate below the band
    ("camera: {fps: 400000.0}", "beyond the camera"),                     # frame rate beyond the camera
    ("camera: {roi: [990, 0, 72, 1024]}", "outside the 1024 x 1024 px sensor"),
    ("camera: {roi: [0, 476, 1024, 72]}", r"old order .* write \[476, 0, 72, 1024\]"),
    ("daq:\n  channels: [{name: a, kind: acceleration, position: 0.6}]", "off the beam"),
    ("sim: {hammer: {position: 0.7}}", "sim.hammer.position"),
])
def test_impossible_configs_fail_before_anything_runs(tmp_path, capsys, tweak, match):
    path = tmp_path / "lab.yaml"
    path.write_text(tweak)
    out = tmp_path / "test.h5"
    assert main(["--sim", "--config", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("acquire: error: ") and len(err.splitlines()) == 1
    assert re.search(match, err)
    assert not out.exists() and not (tmp_path / "test.mraw").exists()


def test_debug_shows_the_traceback(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text("camera: {fps: 3000.0}")
    with pytest.raises(ConfigError, match="Nyquist"):
        main(["--sim", "--config", str(path), "--out", str(tmp_path / "t.h5"), "--debug"])


def test_no_output_is_an_error(capsys):
    assert main(["--sim"]) == 2
    assert "--out" in capsys.readouterr().err
