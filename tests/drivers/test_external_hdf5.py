"""HDF5 files that name other files: external links, external raw storage, virtual datasets.

A session file reaches only into its own folder (and below) unless the caller trusts it; a
foreign DAQ file reaches nowhere unless trusted. Each refusal is one line naming the object
inside the file, the file it names and the option that allows it.
"""
from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from fullfield.drivers.formats.channel_map import parse_channel_map
from fullfield.drivers.formats.daq_files import read_daq_file
from fullfield.drivers.errors import FormatError
from fullfield.drivers.records import ChannelInfo, DaqRecord
from fullfield.drivers.storage.h5confine import check_confined
from fullfield.drivers.session import read_session, write_session

FS = 5120.0
OPTION = "--allow-external (allow_external=True)"


def _record() -> DaqRecord:
    data = np.vstack([np.sin(np.arange(256) / 7.0), np.cos(np.arange(256) / 5.0)])
    return DaqRecord(data, FS, (ChannelInfo("force", "force", "N", 0.0023, 0.1),
                                ChannelInfo("acc1", "acceleration", "m/s^2", 0.01, 0.1)), trigger_index=10)


def _session(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return write_session(folder / "s.h5", daq=_record(), video=None, trigger=None, structure={"length": 0.5})


def _daq_elsewhere(session: Path, target: Path, link_name: str | None = None) -> None:
    """Move the session's /daq into `target` and leave an external link (named `link_name`) in its place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(session, "r+") as s, h5py.File(target, "w") as t:
        s.copy("daq", t)
        del s["daq"]
        s["daq"] = h5py.ExternalLink(link_name or str(target), "/daq")


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


# -- external links ------------------------------------------------------------------
def test_an_external_link_outside_the_folder_is_refused_unless_allowed(tmp_path):
    session = _session(tmp_path / "test")
    target = tmp_path / "elsewhere" / "daq.h5"
    _daq_elsewhere(session, target)
    with pytest.raises(FormatError) as info:
        read_session(session)
    text = _one_line(info)
    assert text.startswith(f"{session}: /daq is an external link to /daq in {target.resolve()}, outside the "
                           "session file's folder")
    assert OPTION in text
    with read_session(session, allow_external=True) as s:
        np.testing.assert_array_equal(s.daq.data, _record().data)
    with pytest.warns(DeprecationWarning, match="allow_external"):
        with read_session(session, allow_external_video=True) as s:  # the old name means the same
            assert s.daq.trigger_index == 10


def test_an_external_link_inside_the_folder_is_followed_from_any_current_folder(tmp_path, monkeypatch):
    session = _session(tmp_path / "test")
    _daq_elsewhere(session, tmp_path / "test" / "raw" / "daq.h5", link_name="raw/daq.h5")
    monkeypatch.chdir(tmp_path)  # HDF5 takes a relative link from the linking file's folder
    with read_session(session) as s:
        np.testing.assert_array_equal(s.daq.data, _record().data)


def test_a_link_that_climbs_out_or_dangles_is_refused(tmp_path):
    session = _session(tmp_path / "test")
    _daq_elsewhere(session, tmp_path / "other" / "daq.h5", link_name="../other/daq.h5")
    with pytest.raises(FormatError, match=r"outside the session file's folder"):
        read_session(session)
    (tmp_path / "other" / "daq.h5").unlink()
    with pytest.raises(FormatError, match=r"/daq is an external link to /daq in '\.\./other/daq\.h5', which is "
                                          r"found nowhere HDF5 looks"):
        read_session(session)


def test_a_followed_file_is_checked_in_turn(tmp_path):
    # Inside the folder, but that file links out: the chain is refused where it leaves.
    session = _session(tmp_path / "test")
    inner = tmp_path / "test" / "daq.h5"
    _daq_elsewhere(session, inner, link_name="daq.h5")
    outside = tmp_path / "far" / "more.h5"
    outside.parent.mkdir()
    with h5py.File(outside, "w") as f:
        f["x"] = np.arange(3.0)
    with h5py.File(inner, "r+") as f:
        f["more"] = h5py.ExternalLink(str(outside), "/x")
    with pytest.raises(FormatError) as info:
        read_session(session)
    assert f"/more of {inner.resolve()} is an external link to /x in {outside.resolve()}, outside" in _one_line(info)


def test_a_link_to_a_fifo_is_refused_without_waiting(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this system")
    session = _session(tmp_path / "test")
    os.mkfifo(tmp_path / "test" / "pipe.h5")
    with h5py.File(session, "r+") as f:
        f["pipe"] = h5py.ExternalLink("pipe.h5", "/x")
    with pytest.raises(FormatError, match=r"/pipe is an external link to /x in .*pipe\.h5, which is not a regular"):
        read_session(session)


def test_soft_links_inside_the_file_are_fine(tmp_path):
    session = _session(tmp_path / "test")
    with h5py.File(session, "r+") as f:
        f["also_daq"] = h5py.SoftLink("/daq/data")
        f["nothing"] = h5py.SoftLink("/no/such/object")
    with read_session(session) as s:
        assert s.daq.n_samples == 256


# -- external raw storage ----------------------------------------------------------------
def _external_truth(session: Path, raw: Path, stored_name: str | None = None, n: int = 16) -> np.ndarray:
    """A /truth dataset whose samples lie in the plain file `raw`."""
    values = np.arange(n, dtype=float)
    raw.parent.mkdir(parents=True, exist_ok=True)
    values.tofile(raw)
    with h5py.File(session, "r+") as f:
        f.require_group("truth").create_dataset("raw", shape=(n,), dtype="f8",
                                                external=[(stored_name or str(raw), 0, n * 8)])
    return values


def test_external_storage_outside_the_folder_is_refused(tmp_path):
    session = _session(tmp_path / "test")
    values = _external_truth(session, tmp_path / "elsewhere" / "raw.bin")
    with pytest.raises(FormatError) as info:
        read_session(session)
    text = _one_line(info)
    assert (f"{session}: /truth/raw stores its samples in the external file {tmp_path / 'elsewhere' / 'raw.bin'}, "
            "outside the session file's folder") in text and OPTION in text
    with read_session(session, allow_external=True) as s:
        np.testing.assert_array_equal(s.truth["raw"], values)


def test_external_storage_inside_is_read_and_a_short_file_refused(tmp_path):
    session = _session(tmp_path / "test")
    raw = tmp_path / "test" / "raw.bin"
    values = _external_truth(session, raw)
    with read_session(session) as s:
        np.testing.assert_array_equal(s.truth["raw"], values)
    raw.write_bytes(raw.read_bytes()[:40])  # HDF5 would read the missing bytes as zeros
    with pytest.raises(FormatError, match=r"/truth/raw stores its samples in the external file .*raw\.bin, which "
                                          r"holds 40 bytes; the dataset needs 128 from byte 0: the external file "
                                          r"is truncated"):
        read_session(session)


def test_a_relative_external_file_is_where_hdf5_takes_it_from(tmp_path, monkeypatch):
    # HDF5 takes a relative external file from the current folder: followed only where that is inside.
    session = _session(tmp_path / "test")
    values = _external_truth(session, tmp_path / "test" / "raw.bin", stored_name="raw.bin")
    monkeypatch.chdir(tmp_path / "test")
    with read_session(session) as s:
        np.testing.assert_array_equal(s.truth["raw"], values)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FormatError, match=rf"/truth/raw stores its samples in the external file 'raw\.bin', taken "
                                          rf"from the current folder \(as HDF5 does\), that is {tmp_path / 'raw.bin'}, "
                                          "outside the session file's folder"):
        read_session(session)


# -- virtual datasets --------------------------------------------------------------------
def _virtual_truth(session: Path, source: Path, source_name: str | None = None, dataset: str = "/x") -> None:
    source.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(source, "w") as f:
        f["x"] = np.arange(8.0)
    layout = h5py.VirtualLayout(shape=(8,), dtype="f8")
    layout[:] = h5py.VirtualSource(source_name or str(source), dataset, shape=(8,))
    with h5py.File(session, "r+") as f:
        f.require_group("truth").create_virtual_dataset("view", layout, fillvalue=-1.0)


def test_a_virtual_dataset_reading_outside_the_folder_is_refused(tmp_path):
    session = _session(tmp_path / "test")
    source = tmp_path / "elsewhere" / "src.h5"
    _virtual_truth(session, source)
    with pytest.raises(FormatError) as info:
        read_session(session)
    text = _one_line(info)
    assert f"/truth/view is a virtual dataset reading /x of {source.resolve()}, outside the session" in text
    assert OPTION in text
    with read_session(session, allow_external=True) as s:
        np.testing.assert_array_equal(s.truth["view"], np.arange(8.0))


def test_a_virtual_dataset_inside_is_read_and_a_missing_source_refused(tmp_path):
    session = _session(tmp_path / "test")
    _virtual_truth(session, tmp_path / "test" / "src.h5", source_name="src.h5")
    with read_session(session) as s:
        np.testing.assert_array_equal(s.truth["view"], np.arange(8.0))
    session2 = _session(tmp_path / "test2")
    _virtual_truth(session2, tmp_path / "test2" / "src.h5", source_name="src.h5", dataset="/gone")
    # HDF5 would read the missing source as the fill value, without a word.
    with pytest.raises(FormatError, match=r"/truth/view is a virtual dataset reading /gone of .*src\.h5, which does "
                                          r"not hold it"):
        read_session(session2)


# -- foreign DAQ files: trusted to name no file at all --------------------------------------
def _map(source: str = "/force"):
    return parse_channel_map({"sample_rate": FS, "channels": [
        {"source": source, "name": "force", "kind": "force", "unit": "N", "position": 0.1, "direction": "+y"}]})


def test_a_daq_file_with_external_storage_is_refused_unless_allowed(tmp_path):
    raw = tmp_path / "force.bin"  # beside the file: a foreign file still may not name it
    np.arange(64.0).tofile(raw)
    path = tmp_path / "lab.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("force", shape=(64,), dtype="f8", external=[(str(raw), 0, 512)])
    with pytest.raises(FormatError) as info:
        read_daq_file(path, _map())
    text = _one_line(info)
    assert text == (f"{path}: /force stores its samples in the external file {raw}; an HDF5 file from elsewhere "
                    f"is not trusted to name other files: pass {OPTION} if you trust it")
    daq = read_daq_file(path, _map(), allow_external=True)
    np.testing.assert_array_equal(daq.record.channel("force"), np.arange(64.0))


def test_a_daq_file_with_an_external_link_or_a_virtual_dataset_is_refused(tmp_path):
    with h5py.File(tmp_path / "data.h5", "w") as f:
        f["force"] = np.arange(64.0)
    with h5py.File(tmp_path / "linked.h5", "w") as f:
        f["force"] = h5py.ExternalLink("data.h5", "/force")
    with pytest.raises(FormatError, match=r"linked\.h5: /force is an external link to /force in data\.h5; an HDF5 "
                                          r"file from elsewhere is not trusted"):
        read_daq_file(tmp_path / "linked.h5", _map())
    assert read_daq_file(tmp_path / "linked.h5", _map(), allow_external=True).record.n_samples == 64
    layout = h5py.VirtualLayout(shape=(64,), dtype="f8")
    layout[:] = h5py.VirtualSource("data.h5", "/force", shape=(64,))
    with h5py.File(tmp_path / "virtual.h5", "w") as f:
        f.create_virtual_dataset("force", layout)
    with pytest.raises(FormatError, match=r"virtual\.h5: /force is a virtual dataset reading /force of data\.h5"):
        read_daq_file(tmp_path / "virtual.h5", _map())


def test_a_session_given_as_the_daq_file_is_not_trusted_either(tmp_path):
    # /daq itself a link: refused before it is looked up to tell the format.
    session = _session(tmp_path / "test")
    _daq_elsewhere(session, tmp_path / "test" / "daq.h5", link_name="daq.h5")
    with pytest.raises(FormatError, match=r"s\.h5: /daq is an external link to /daq in daq\.h5; an HDF5 file from "
                                          r"elsewhere is not trusted"):
        read_daq_file(session)
    daq = read_daq_file(session, allow_external=True)
    assert daq.format == "session" and daq.record.trigger_index == 10


def test_check_confined_with_nothing_external_passes(tmp_path):
    session = _session(tmp_path / "test")
    with h5py.File(session, "r") as f:
        check_confined(f, None, False, session)
        check_confined(f, session.parent, False, session)
