"""The surfaces after the first reliability work, tried as a new user and as a hostile file would.

Each case must end in one line naming the file, key or option, exit status 2, within seconds,
with every input byte-identical and nothing written over (docs/reliability.md, "Hostile
inputs"). They are refusals, so the whole file runs in a few seconds.
"""
from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fullfield.acquire.cli import main as acquire_main
from fullfield.analysis.fe import BeamSpec
from fullfield.analysis.pipeline.cli import _joined_values
from fullfield.analysis.pipeline.cli import main as analyze_main
from fullfield.analysis.pipeline.offline import read_model
from fullfield.analysis.pipeline.settings import parse_settings
from fullfield.drivers.config import YamlError, brief, read_yaml_file, safe_load
from fullfield.drivers.formats.channel_map import load_channel_map
from fullfield.drivers.errors import ArgumentError, ConfigError, FormatError, FullfieldError
from fullfield.drivers.limits import MAX_ELEMENTS, MAX_SAMPLE_RATE_HZ, MAX_YAML_BYTES, MAX_YAML_DEPTH
from fullfield.drivers.records import ChannelInfo, DaqRecord
from tests.test_fuzz import FUZZ

pytestmark = pytest.mark.timeout(60)

ROOT = Path(__file__).resolve().parent
MODEL = """length: 0.5
height: 0.015
width: 0.010
E: 180e9
density: 7400
supports: free-free
"""
CHANNELS = """channels:
  - {source: /force, name: force, kind: force, unit: N, position: 0.1}
  - source: /acc
    name: acc1
    kind: acceleration
    unit: m/s^2
    position: 0.2
    direction: +y
"""


def _digest(folder: Path) -> dict[str, str]:
    """Every file below `folder` and the hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_line(capsys, prefix: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(prefix), err
    assert len(err) < 600, err
    return err


@pytest.fixture
def lab(tmp_path) -> dict[str, Path]:
    """Another lab's files as `acquire import` is given them (never read: each case is refused first)."""
    files = {"video": tmp_path / "rec.cihx", "mraw": tmp_path / "rec.mraw", "daq": tmp_path / "daq.h5",
             "model": tmp_path / "model.yaml", "channels": tmp_path / "channels.yaml",
             "notes": tmp_path / "notes.h5"}
    for name, path in files.items():
        path.write_bytes(f"{name}: a file of the lab's, never to be touched\n".encode())
    return files


def _import(lab: dict[str, Path], out: Path, *extra: str) -> int:
    return acquire_main(["import", str(lab["video"]), "--daq", str(lab["daq"]), "--model", str(lab["model"]),
                         "--channels", str(lab["channels"]), "--trigger-sample", "0", "--trigger-frame", "0",
                         "--scale", "0.5 mm/px", "--out", str(out), *extra])


# -- nothing written over ------------------------------------------------------------------

@pytest.mark.parametrize("target, said", [
    ("notes", "the file exists; choose another name, or give --overwrite"),
    ("model", "that is the model, an input of this command"),
    ("daq", "that is the DAQ file, an input of this command"),
    ("video", "that is the video, an input of this command"),
    ("mraw", "that is the video's .mraw file, an input of this command"),
    ("channels", "that is the channel map, an input of this command"),
])
@pytest.mark.parametrize("overwrite", [False, True])
def test_import_never_writes_over_a_file_unasked_nor_over_an_input_at_all(lab, tmp_path, capsys, target, said,
                                                                          overwrite):
    before = _digest(tmp_path)
    start = time.perf_counter()
    code = _import(lab, lab[target], *(["--overwrite"] if overwrite else []))
    if overwrite and target == "notes":
        # an old output may be replaced when asked: here it gets as far as reading the (fake) inputs
        assert code == 2 and "that is" not in capsys.readouterr().err
    else:
        assert code == 2
        err = _one_line(capsys, "acquire: error: --out")
        assert str(lab[target]) in err and said in err
    assert time.perf_counter() - start < 10
    assert _digest(tmp_path) == before


def test_import_sees_through_links_to_an_input(lab, tmp_path, capsys):
    os.link(lab["daq"], tmp_path / "hard.h5")
    (tmp_path / "soft.h5").symlink_to(lab["daq"])
    before = _digest(tmp_path)
    for name in ("hard.h5", "soft.h5"):
        assert _import(lab, tmp_path / name, "--overwrite") == 2
        assert "that is the DAQ file" in _one_line(capsys, "acquire: error: --out")
    assert _digest(tmp_path) == before


def test_import_out_must_be_a_session_name(lab, tmp_path, capsys):
    assert _import(lab, tmp_path / "new.yaml") == 2
    assert "a session file is named *.h5" in _one_line(capsys, "acquire: error: --out")
    assert not (tmp_path / "new.yaml").exists()
    assert _import(lab, tmp_path) == 2
    assert "that is a folder" in _one_line(capsys, "acquire: error: --out")


def test_acquire_refuses_an_existing_session_file_before_arming(tmp_path, capsys):
    old = tmp_path / "test.h5"
    old.write_bytes(b"yesterday's test")
    assert acquire_main(["--sim", "--out", str(old), "--quiet"]) == 2
    assert "the file exists" in _one_line(capsys, "acquire: error: --out")
    assert old.read_bytes() == b"yesterday's test"
    config = tmp_path / "lab.h5"
    config.write_text("daq: {duration: 0.02}\n")
    assert acquire_main(["--sim", "--config", str(config), "--out", str(config), "--overwrite", "--quiet"]) == 2
    assert "that is the lab config" in _one_line(capsys, "acquire: error: --out")
    assert config.read_text() == "daq: {duration: 0.02}\n"


def test_analyze_refuses_an_input_among_the_files_its_run_writes(tmp_path, capsys):
    out = tmp_path / "results"
    out.mkdir()
    for name in ("results.h5", "camera_frf.uff", "figures/s.h5", ".cache/dic.h5"):
        session = out / name
        session.parent.mkdir(exist_ok=True)
        session.write_bytes(b"a session")
        assert analyze_main([str(session), "--out", str(out), "--quiet"]) == 2
        err = _one_line(capsys, "analyze: error: --out")
        assert f"would write over the session file {session}" in err
        assert session.read_bytes() == b"a session"
    config = out / "report.html"
    config.write_text("dic: {}\n")
    assert analyze_main([str(tmp_path / "s.h5"), "--config", str(config), "--out", str(out)]) == 2
    assert "would write over the analysis config" in _one_line(capsys, "analyze: error: --out")


# -- one YAML reader: duplicate keys, depth, aliases, only regular files, one line -----------

def test_a_key_given_twice_is_refused_naming_it_and_both_lines(tmp_path):
    model = tmp_path / "model.yaml"
    model.write_text(MODEL + "E: 1.0e5\n")
    with pytest.raises(ConfigError, match=r"model.yaml: the model is not valid YAML: line 7, column 1: the key 'E' "
                                          r"is given twice \(on lines 4 and 7\)"):
        read_model(model)
    channels = tmp_path / "channels.yaml"
    channels.write_text(CHANNELS + "    direction: -y\n")
    with pytest.raises(ConfigError, match=r"the key 'direction' is given twice \(on lines 8 and 9\)"):
        load_channel_map(channels)
    with pytest.raises(ConfigError, match=r"the key 'a' is given twice \(on line 1\)"):
        parse_settings("dic: {a: 1, a: 2}\n", "analysis.yaml")
    # A merge (<<) overrides by design and is no duplicate.
    assert safe_load("base: &b {x: 1, y: 2}\nd: {<<: *b, x: 3}\n")["d"] == {"x": 3, "y": 2}


def test_a_model_with_a_repeated_modulus_stops_analyze_in_one_line(tmp_path, capsys):
    model = tmp_path / "model.yaml"
    model.write_text(MODEL + "E: 1.0e5\n")
    code = analyze_main([str(ROOT / "data" / "photron" / "beam.cihx"), "--daq", str(tmp_path / "daq.h5"),
                         "--model", str(model), "--out", str(tmp_path / "r"), "--quiet"])
    assert code == 2
    assert "the key 'E' is given twice" in _one_line(capsys, "analyze: error:")
    assert not (tmp_path / "r").exists()


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


@pytest.mark.parametrize("depth", [MAX_YAML_DEPTH + 1, 5000, 100_000])
def test_deep_nesting_is_refused_fast_in_one_line(tmp_path, capsys, depth):
    start = time.perf_counter()
    with pytest.raises(YamlError, match=f"nested more than {MAX_YAML_DEPTH} levels deep"):
        safe_load(f"sample_rate: {_nested(depth)}\n")
    channels = tmp_path / "channels.yaml"
    channels.write_text(f"channels: {_nested(depth)}\n")
    with pytest.raises(ConfigError, match="channels.yaml: .*nested more than"):
        load_channel_map(channels)
    assert analyze_main(["s.h5", "--out", str(tmp_path / "r"), "--set", f"dic.subset={_nested(depth)}"]) == 2
    assert "nested more than" in _one_line(capsys, "analyze: error: --set")
    config = tmp_path / "analysis.yaml"
    config.write_text(f"dic: {{subset: {_nested(depth)}}}\n")
    assert analyze_main(["s.h5", "--out", str(tmp_path / "r"), "--config", str(config)]) == 2
    assert "analysis.yaml" in _one_line(capsys, "analyze: error:")
    assert time.perf_counter() - start < 10
    assert safe_load(f"a: {_nested(MAX_YAML_DEPTH - 1)}") is not None   # deep but allowed


def _alias_bomb(levels: int) -> str:
    lines = ["sample_rate: [&a0 [1, 2, 3, 4, 5, 6, 7, 8, 9]"]
    lines += [f"  , &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "]\n"


@pytest.mark.parametrize("levels", [6, 9])
def test_an_alias_bomb_is_refused_not_expanded(tmp_path, capsys, levels):
    channels = tmp_path / "channels.yaml"
    channels.write_text(CHANNELS + _alias_bomb(levels))
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="aliases expand to more than") as caught:
        load_channel_map(channels)
    assert time.perf_counter() - start < 5 and len(str(caught.value)) < 300
    # Small aliases (one anchor used twice) are plain YAML and stay allowed.
    assert safe_load("a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}
    with pytest.raises(YamlError, match="recursive"):
        safe_load("a: &x [1, *x]\n")


def test_values_quoted_in_messages_are_cut_short():
    with pytest.raises(ConfigError) as caught:
        parse_settings("updating: {max_iterations: [" + ", ".join(["123456789"] * 40_000) + "]}\n", "analysis.yaml")
    assert len(str(caught.value)) < 300 and "..." in str(caught.value)
    with pytest.raises(ConfigError) as caught:
        parse_settings("dic: {interpolant: " + "x" * 1_000_000 + "}\n", "analysis.yaml")
    assert len(str(caught.value)) < 400
    assert len(brief(list(range(10 ** 6)))) < 100


@pytest.mark.parametrize("kind", ["fifo", "folder", "device", "too long", "not utf-8", "missing"])
def test_only_small_regular_text_files_are_read(tmp_path, capsys, kind):
    path = tmp_path / "model.yaml"
    if kind == "fifo":
        os.mkfifo(path)   # a reader that opened it plainly would wait for a writer for ever
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        path = Path("/dev/zero")
    elif kind == "too long":
        path.write_text("# padding\n" * (MAX_YAML_BYTES // 10 + 1))
    elif kind == "not utf-8":
        path.write_bytes(b"length: 0.5\nname: \xff\xfe\n")
    said = {"fifo": "must be a regular file; this is a FIFO", "folder": "must be a regular file; this is a folder",
            "device": "must be a regular file; this is a device", "too long": f"longer than {MAX_YAML_BYTES} bytes",
            "not utf-8": "not UTF-8 text (byte 0xff at offset 18)", "missing": "cannot read the model"}[kind]
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=f"^{path}: .*{said.replace('(', '.').replace(')', '.')}"):
        read_model(path)
    for flag, what in (("--channels", "the channel map"), ("--model", "the model")):
        args = [str(ROOT / "data" / "photron" / "beam.cihx"), "--daq", str(tmp_path / "d.h5"), "--out",
                str(tmp_path / "r"), "--quiet"]
        args += ["--model", str(path)] if flag == "--model" else ["--model", str(tmp_path / "m.yaml"),
                                                                  "--channels", str(path)]
        (tmp_path / "m.yaml").write_text(MODEL)
        assert analyze_main(args) == 2
        err = _one_line(capsys, "analyze: error:")
        assert str(path) in err and (what in err or flag == "--channels" and "the channel map" in err)
    assert analyze_main(["s.h5", "--out", str(tmp_path / "r"), "--config", str(path)]) == 2
    assert "the analysis config" in _one_line(capsys, "analyze: error:")
    assert acquire_main(["--sim", "--config", str(path), "--out", str(tmp_path / "t.h5")]) == 2
    assert "the lab config" in _one_line(capsys, "acquire: error:")
    assert time.perf_counter() - start < 10


@pytest.mark.parametrize("text, said", [
    ("a: [1, 2\n", r"line 2, column 1: expected ',' or '\]'"),
    ("a: !!python/object/apply:os.system [ls]\n", r"line 1, column 4: the tag '!!python/object/apply:os.system' is not "
                                                  r"allowed"),
    ("a: b: c\n", "line 1, column 5: mapping values are not allowed here"),
    ("\ta: 1\n", r"line 1, column 1: found character '\\t' that cannot start any token"),
    ("a: 1\n---\nb: 2\n", "line 2, column 1: but found another document"),
    ("a: \x00\n", "character U\\+0000 at position 3"),
])
def test_syntax_errors_are_one_line_with_line_and_column(tmp_path, text, said):
    model = tmp_path / "model.yaml"
    model.write_text(text)
    with pytest.raises(ConfigError, match=said) as caught:
        read_yaml_file(model, "the model")
    message = str(caught.value)
    assert "\n" not in message and "^" not in message and message.startswith(f"{model}: the model is not valid YAML")


# -- sizes and rates checked before anything is allocated ---------------------------------------

@pytest.mark.parametrize("n", [MAX_ELEMENTS + 1, 1_000_000, 100_000_000])
def test_a_model_too_fine_is_refused_before_any_allocation(tmp_path, capsys, n):
    model = tmp_path / "model.yaml"
    model.write_text(MODEL + f"n_elements: {n}\n")
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=f"n_elements must be an integer from 2 to {MAX_ELEMENTS}"):
        read_model(model)
    assert analyze_main(["s.h5", "--out", str(tmp_path / "r"), "--set", f"updating.n_elements={n}"]) == 2
    assert f"2 to {MAX_ELEMENTS}" in _one_line(capsys, "analyze: error:")
    assert acquire_main(["--sim", "--config", str(model.with_name("lab.yaml")), "--out", str(tmp_path / "t.h5")]) == 2
    model.with_name("lab.yaml").write_text(f"sim: {{beam: {{n_elements: {n}}}}}\n")
    assert acquire_main(["--sim", "--config", str(model.with_name("lab.yaml")), "--out", str(tmp_path / "t.h5")]) == 2
    assert "n_elements" in capsys.readouterr().err
    assert time.perf_counter() - start < 10
    assert BeamSpec(n_elements=MAX_ELEMENTS).n_elements == MAX_ELEMENTS


@pytest.mark.parametrize("rate", [1e300, MAX_SAMPLE_RATE_HZ * 2])
def test_an_impossible_sample_rate_is_refused_naming_the_limit(rate):
    channels = (ChannelInfo("force", "force", "N"),)
    with pytest.raises(FormatError, match="at most 1e\\+09 Hz .drivers.limits.MAX_SAMPLE_RATE_HZ."):
        DaqRecord(np.zeros((1, 8)), rate, channels)
    assert DaqRecord(np.zeros((1, 8)), MAX_SAMPLE_RATE_HZ, channels).sample_rate == MAX_SAMPLE_RATE_HZ


# -- the rough edges -------------------------------------------------------------------------

def test_frames_takes_a_negative_start_as_the_docs_write_it(tmp_path, capsys):
    assert _joined_values(["s.h5", "--frames", "-3200:", "--out", "r"]) == ["s.h5", "--frames=-3200:", "--out", "r"]
    assert _joined_values(["--frames", "--quiet"]) == ["--frames", "--quiet"]
    # past argparse: the run stops at the missing session, not at "--frames: expected one argument"
    assert analyze_main([str(tmp_path / "s.h5"), "--frames", "-3200:", "--out", str(tmp_path / "r")]) == 2
    assert "s.h5" in _one_line(capsys, "analyze: error:")


# -- fuzz: whatever the text, one line from the family, quickly ----------------------------------

YAML_PIECES = st.sampled_from(["a", "E", ":", " ", "\n", "  ", "- ", "[", "]", "{", "}", ",", "&x ", "*x", "&y ",
                               "*y", "<<: ", "!!python/object:os.system ", "!!str ", "'", '"', "#", "1e5", "180e9",
                               "-1", "~", "---\n", "...\n", "? ", "|\n", ">\n", "\t", "%YAML 1.1\n", "\x00", "é"])


@FUZZ
@given(st.lists(YAML_PIECES, max_size=60).map("".join))
def test_fuzz_yaml_text_reads_or_is_refused_in_one_line(text):
    start = time.perf_counter()
    try:
        safe_load(text)
    except YamlError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) < 400, message
    assert time.perf_counter() - start < 2


@FUZZ
@given(st.lists(st.sampled_from(["length: 0.5\n", "height: 0.015\n", "width: 0.01\n", "E: 180e9\n", "E: 1e5\n",
                                 "density: 7400\n", "supports: free-free\n", "n_elements: 1000000\n",
                                 "n_elements: &n 300\n", "theory: *n\n", "point_masses: [[[[[[]]]]]]\n",
                                 "  x: 1\n", "E: [*n, *n]\n"]), max_size=10).map("".join))
def test_fuzz_model_files_give_a_model_or_one_line_naming_the_file(tmp_path_factory, text):
    model = tmp_path_factory.mktemp("fuzz") / "model.yaml"
    model.write_text(text)
    try:
        spec = read_model(model)
    except FullfieldError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(str(model)) and len(message) < 600, message
        return
    # a model that reads has each key once: the last of a repeated key never wins silently
    assert text.count("E: ") == 1 and spec.E == (180e9 if "E: 180e9" in text else 1e5)
    assert 2 <= spec.n_elements <= MAX_ELEMENTS


def test_brief_reprs_are_short_for_any_value():
    for value in ("x" * 10 ** 6, [[list(range(1000))] * 1000], {str(i): i for i in range(10 ** 4)}, 10 ** 5000):
        assert len(brief(value)) < 120
    with pytest.raises(ArgumentError):
        raise ArgumentError(brief("y" * 10 ** 6))


@pytest.mark.parametrize("section, said", [
    ("camera: {duration: 1.0e6}", "more than a high-speed camera's memory holds (128 GiB)"),
    ("daq: {duration: 1.0e9}", "more than 1e+09 samples per channel (drivers.limits.MAX_SAMPLES)"),
    ("daq: {sample_rate: 1.0e300}", "at most 1e+09 Hz (drivers.limits.MAX_SAMPLE_RATE_HZ)"),
])
def test_a_virtual_lab_beyond_any_machine_is_refused_before_recording(tmp_path, capsys, section, said):
    config = tmp_path / "lab.yaml"
    config.write_text(section + "\n")
    start = time.perf_counter()
    assert acquire_main(["--sim", "--config", str(config), "--out", str(tmp_path / "t.h5"), "--quiet"]) == 2
    assert said in _one_line(capsys, "acquire: error:")
    assert time.perf_counter() - start < 10 and sorted(p.name for p in tmp_path.iterdir()) == ["lab.yaml"]
