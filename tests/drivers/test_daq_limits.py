"""What a DAQ file declares (its length, its rate) is checked against `drivers.limits` before
anything is allocated; a damaged TDMS file is refused in one line, npTDMS printing nothing."""
from __future__ import annotations

import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import pyuff
import yaml
from nptdms import ChannelObject, GroupObject, TdmsWriter

from fullfield.drivers import limits as driver_limits
from fullfield.drivers.config import FieldError
from fullfield.drivers.formats.channel_map import ChannelMap, ChannelSpec, parse_channel_map
from fullfield.drivers.formats.daq_files import read_daq_file
from fullfield.drivers.errors import ConfigError, FormatError
from fullfield.drivers.records import ChannelInfo, DaqRecord
from fullfield.drivers.session import read_session, write_session

FS = 5120.0
N = 2048


def _map(source: str = "/force", **top) -> ChannelMap:
    return parse_channel_map({**top, "channels": [
        {"source": source, "name": "force", "kind": "force", "unit": "N", "position": 0.1, "direction": "+y"}]})


def _declared(path: Path, shape: tuple[int, ...], **attrs) -> Path:
    """An HDF5 file whose /force declares `shape` and stores nothing (h5py would fill it on reading)."""
    with h5py.File(path, "w") as f:
        dataset = f.create_dataset("force", shape=shape, dtype="f8")
        dataset.attrs.update(attrs)
    return path


# -- declared lengths -------------------------------------------------------------------
def test_a_dataset_declaring_a_trillion_samples_is_refused_at_once(tmp_path):
    path = _declared(tmp_path / "huge.h5", (10 ** 12,), sample_rate=FS)
    start = time.perf_counter()
    with pytest.raises(FormatError) as info:
        read_daq_file(path, _map())
    assert time.perf_counter() - start < 2.0
    assert str(info.value) == (f"{path}: dataset '/force' (channel 'force') declares 1000000000000 samples, over "
                               "fullfield's limit of 1000000000 (MAX_SAMPLES in drivers/limits.py)")


def test_a_session_declaring_a_trillion_samples_is_refused_at_once(tmp_path):
    record = DaqRecord(np.zeros((1, 16)), FS, (ChannelInfo("force", "force", "N", 0.0023, 0.1),))
    path = write_session(tmp_path / "s.h5", daq=record, video=None, trigger=None, structure={"length": 0.5})
    with h5py.File(path, "r+") as f:
        del f["daq/data"]
        f["daq"].create_dataset("data", shape=(1, 10 ** 12), dtype="f8", chunks=(1, 65536))
    start = time.perf_counter()
    for read in (read_session, read_daq_file):
        with pytest.raises(FormatError, match=r"s\.h5: /daq/data declares 1000000000000 samples per channel, over "
                                              r"fullfield's limit of 1000000000 \(MAX_SAMPLES in drivers/limits\.py\)"):
            read(path)
    assert time.perf_counter() - start < 2.0


def test_a_record_within_the_limits_that_would_not_fit_is_refused_with_the_estimate(tmp_path, monkeypatch):
    monkeypatch.setattr(driver_limits, "available_memory", lambda: 1 << 20)  # 1 MiB to spare
    path = _declared(tmp_path / "big.h5", (10 ** 6,), sample_rate=FS)
    with pytest.raises(FormatError, match=r"big\.h5: 1 channel\(s\) of up to 1000000 samples needs 22\.9 MiB of "
                                          r"memory; one allocation may take at most 819 KiB here \(80 % of the "
                                          r"1 MiB available\); map fewer channels"):
        read_daq_file(path, _map())
    record = DaqRecord(np.zeros((1, 10 ** 5)), FS, (ChannelInfo("force", "force", "N", 0.0023, 0.1),))
    session = write_session(tmp_path / "s.h5", daq=record, video=None, trigger=None, structure={"length": 0.5})
    with pytest.raises(FormatError, match=r"s\.h5: /daq/data \(1 x 100000 samples\) needs 781 KiB"):
        monkeypatch.setattr(driver_limits, "available_memory", lambda: 1 << 19)
        read_session(session)


def test_a_tdms_or_uff_channel_over_the_limit_is_refused_before_its_samples(tmp_path, monkeypatch):
    # A TDMS channel's length is in its metadata, a UFF record's in its header: both known first.
    monkeypatch.setattr("fullfield.drivers.formats.daq_common.MAX_SAMPLES", 1000)
    path = _tdms(tmp_path / "daq.tdms")
    with pytest.raises(FormatError, match=r"daq\.tdms: channel 'Messung/Kraft' \(channel 'force'\) declares 2048 "
                                          r"samples, over fullfield's limit of 1000 \(MAX_SAMPLES"):
        read_daq_file(path, _map("Messung/Kraft"))
    uff = _uff(tmp_path / "hit.uff")
    with pytest.raises(FormatError, match=r"hit\.uff: UFF record 0 \('Hammer'\) declares 2048 samples, over "
                                          r"fullfield's limit of 1000"):
        read_daq_file(uff, _map("Hammer"))


def test_a_uff_record_declaring_more_or_fewer_samples_than_it_holds(tmp_path):
    path = _uff(tmp_path / "hit.uff")
    text = path.read_text()
    line = f"{4:10d}{N:10d}{1:10d}"
    assert text.count(line) == 1
    path.write_text(text.replace(line, f"{4:10d}{9999999999:10d}{1:10d}"))
    with pytest.raises(FormatError, match=r"UFF record 0 \('Hammer'\) declares 9999999999 samples, over "
                                          r"fullfield's limit of 1000000000"):
        read_daq_file(path, _map("Hammer"))
    path.write_text(text.replace(line, f"{4:10d}{N + 1:10d}{1:10d}"))
    with pytest.raises(FormatError, match=r"declares 2049 samples but holds 2048: the record is truncated"):
        read_daq_file(path, _map("Hammer"))


# -- declared rates -----------------------------------------------------------------------
@pytest.mark.parametrize("key, value, words", [
    ("sample_rate", 1e300, r"attribute 'sample_rate' of /force is 1e\+300: a sample rate of 1e\+300 Hz, over "
                           r"fullfield's limit of 1e\+09 Hz \(MAX_SAMPLE_RATE_HZ in drivers/limits\.py\)"),
    ("fs", 2e9, r"attribute 'fs' of /force is 2e\+09: a sample rate of 2e\+09 Hz, over fullfield's limit"),
    ("dt", 1e-320, r"attribute 'dt' of /force is 9\.99989e-321 s, a sample rate over fullfield's limit of 1e\+09 Hz "
                   r"\(MAX_SAMPLE_RATE_HZ"),
])
def test_an_impossible_rate_in_an_hdf5_file_is_refused_naming_the_limit(tmp_path, key, value, words):
    path = _declared(tmp_path / "lab.h5", (10 ** 12,), **{key: value})  # the rate is checked before the length
    with pytest.raises(FormatError, match=rf"lab\.h5: {words}"):
        read_daq_file(path, _map())


def test_an_impossible_rate_in_tdms_and_uff_is_refused(tmp_path):
    path = _tdms(tmp_path / "daq.tdms", increment=1e-300)
    with pytest.raises(FormatError, match=r"channel 'Messung/Kraft' has wf_increment 1e-300 s, a sample rate over "
                                          r"fullfield's limit of 1e\+09 Hz"):
        read_daq_file(path, _map("Messung/Kraft"))
    uff = _uff(tmp_path / "hit.uff", increment=1e-300)
    with pytest.raises(FormatError, match=r"UFF record 0 \('Hammer'\) has abscissa increment 1e-300 s, a sample "
                                          r"rate over fullfield's limit"):
        read_daq_file(uff, _map("Hammer"))


def test_the_channel_maps_rate_is_limited_too(tmp_path):
    with pytest.raises(ConfigError, match=r"<channel map>: sample_rate 1e\+300 Hz is over fullfield's limit of "
                                          r"1e\+09 Hz \(MAX_SAMPLE_RATE_HZ in drivers/limits\.py\)"):
        _map(sample_rate=1e300)
    spec = ChannelSpec("/force", "force", "force", "N", 0.1, "+y")
    with pytest.raises(FieldError, match=r"over fullfield's limit"):
        ChannelMap((spec,), sample_rate=5e9)
    assert ChannelMap((spec,), sample_rate=1e9).sample_rate == 1e9  # the limit itself is a rate


# -- damaged TDMS: one line, nothing printed ----------------------------------------------
def _tdms(path: Path, increment: float = 1.0 / FS, segments: int = 1) -> Path:
    with TdmsWriter(path) as writer:
        for _ in range(segments):
            writer.write_segment([GroupObject("Messung"), ChannelObject(
                "Messung", "Kraft", np.sin(np.arange(N) / 9.0),
                properties={"wf_increment": increment, "unit_string": "N"})])
    return path


def _uff(path: Path, increment: float = 1.0 / FS) -> Path:
    record = pyuff.prepare_58(
        binary=0, id1="Hammer", func_type=1, rsp_node=1, rsp_dir=2, ref_node=1, ref_dir=2,
        data=np.sin(np.arange(N) / 9.0), x=np.arange(N) * increment, abscissa_spacing=1,
        abscissa_spec_data_type=17, ordinate_spec_data_type=0, orddenom_spec_data_type=0,
        ordinate_axis_units_lab="N")
    pyuff.UFF(str(path)).write_sets([record], mode="add")
    return path


def _damaged(path: Path, how: str) -> Path:
    data = bytearray(_tdms(path, segments=3).read_bytes())
    if how == "truncated":
        data = data[:-5000]  # the last segment cut short, as a crashed recorder leaves it
    else:
        data[8:12] = (0xFFFFFF).to_bytes(4, "little")  # the first segment's version number
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("how, words", [
    ("truncated", "npTDMS: Last segment of file has less data than expected"),
    ("flipped", "npTDMS: Unrecognised version number: 16777215"),
])
def test_a_damaged_tdms_file_is_one_error_and_nothing_printed(tmp_path, capfd, how, words):
    path = _damaged(tmp_path / "daq.tdms", how)
    with pytest.raises(FormatError) as info:
        read_daq_file(path, _map("Messung/Kraft"))
    assert str(info.value).startswith(f"{path}: damaged TDMS file ({words}")
    assert "\n" not in str(info.value) and len(str(info.value)) < len(str(path)) + 250
    printed = capfd.readouterr()
    assert printed.out == "" and printed.err == ""
    # The filters are gone after the read: npTDMS's own logging is as it was.
    import logging

    assert not any(logging.getLogger(name).filters for name in logging.root.manager.loggerDict
                   if name.startswith("nptdms"))


def test_a_tdms_cut_inside_its_lead_in_is_refused_as_damaged(tmp_path, capfd):
    path = tmp_path / "daq.tdms"
    path.write_bytes(_tdms(tmp_path / "whole.tdms").read_bytes()[:20])
    with pytest.raises(FormatError, match=r"daq\.tdms: the TDMS file holds no channels: it is empty or damaged"):
        read_daq_file(path, _map("Messung/Kraft"))
    assert capfd.readouterr().err == ""


def test_analyze_with_a_damaged_tdms_file_prints_one_line(tmp_path, capfd, photron_dir):
    import shutil

    from fullfield.analysis.pipeline.cli import main as analyze_main

    for name in ("beam.cihx", "beam.mraw"):
        shutil.copy(photron_dir / name, tmp_path / name)
    daq = _damaged(tmp_path / "daq.tdms", "truncated")
    (tmp_path / "channels.yaml").write_text(yaml.safe_dump({"channels": [
        {"source": "Messung/Kraft", "name": "force", "kind": "force", "unit": "N", "position": 0.1,
         "direction": "+y"}]}))
    (tmp_path / "model.yaml").write_text(yaml.safe_dump(
        {"length": 0.5, "height": 0.015, "width": 0.01, "E": 1.9e11, "density": 7400.0, "supports": "free-free"}))
    status = analyze_main([str(tmp_path / "beam.cihx"), "--daq", str(daq),
                           "--channels", str(tmp_path / "channels.yaml"), "--model", str(tmp_path / "model.yaml"),
                           "--trigger-sample", "0", "--trigger-frame", "0", "--scale", "0.5 mm/px",
                           "--out", str(tmp_path / "res"), "--quiet"])
    printed = capfd.readouterr()
    assert status == 2
    lines = printed.err.strip().splitlines()
    assert len(lines) == 1, printed.err
    assert "daq.tdms: damaged TDMS file (npTDMS: Last segment of file has less data than expected" in lines[0]
