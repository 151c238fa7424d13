"""Session file: round trips, version refusal, atomic writes."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from fullfield.drivers.errors import FormatError
from fullfield.drivers.records import ChannelInfo, DaqRecord, TriggerEvent, VideoRecord
from fullfield.drivers.session import SCHEMA_VERSION, read_session, write_session

STRUCTURE = {
    "length": 0.5,
    "n_elements": 999,
    "E": 180e9,
    "theory": "timoshenko",
    "point_masses": [{"position": 0.1, "mass": 0.004}, {"position": 0.3, "mass": 0.004}],
}


def _daq(rng: np.random.Generator) -> DaqRecord:
    return DaqRecord(
        data=rng.normal(size=(3, 1000)),
        sample_rate=51200.0,
        channels=(
            ChannelInfo("force", "force", "N", 0.0023, 0.1),
            ChannelInfo("acc1", "acceleration", "m/s^2", 0.01, 0.1),
            ChannelInfo("acc2", "acceleration", "m/s^2", 0.01, 0.3),
        ),
        trigger_index=100,
    )


def _video(rng: np.random.Generator) -> VideoRecord:
    frames = rng.integers(0, 4096, size=(5, 8, 16), dtype=np.uint16)
    return VideoRecord(frames=frames, fps=10000.0, effective_bits=12, mm_per_px=0.515, trigger_frame=2,
                       header={"camera": "sim", "record_rate": 10000})


def test_round_trip_copies_everything(tmp_path, rng):
    daq, video = _daq(rng), _video(rng)
    trigger = TriggerEvent(time=0.0, source="sim", level=5.0, double_hit=True, hit_times=(0.0, 0.004))
    truth = {"E": 190e9, "notch": {"position": 0.25, "depth": 0.003}, "height": np.linspace(0, 1, 7)}
    path = write_session(tmp_path / "s.h5", daq=daq, video=video, trigger=trigger, structure=STRUCTURE,
                         config_text="camera:\n  backend: sim\n", truth=truth, video_mode="copy")
    with read_session(path) as s:
        assert s.schema_version == SCHEMA_VERSION
        np.testing.assert_array_equal(s.daq.data, daq.data)
        assert s.daq.channels == daq.channels
        assert s.daq.trigger_index == 100 and s.daq.sample_rate == 51200.0
        np.testing.assert_array_equal(np.asarray(s.video.frames), video.frames)
        assert s.video.fps == 10000.0 and s.video.mm_per_px == 0.515 and s.video.trigger_frame == 2
        assert s.video.header["camera"] == "sim"
        assert s.trigger == trigger
        assert s.structure == STRUCTURE
        assert s.config_text.startswith("camera:")
        assert s.truth["E"] == 190e9 and s.truth["notch"]["depth"] == 0.003
        np.testing.assert_array_equal(s.truth["height"], truth["height"])
        assert s.provenance["software"] == "fullfield"
        assert s.complete


def test_unknown_major_version_is_refused(tmp_path, rng):
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=None, trigger=None, structure=STRUCTURE)
    with h5py.File(path, "a") as h5:
        h5.attrs["schema_version"] = "2.0"
    with pytest.raises(FormatError, match="schema version 2.0 is not supported"):
        read_session(path)


def test_minor_version_is_read(tmp_path, rng):
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=None, trigger=None, structure=STRUCTURE)
    with h5py.File(path, "a") as h5:
        h5.attrs["schema_version"] = "1.7"
    with read_session(path) as s:
        assert s.daq.n_samples == 1000 and s.video is None


def test_failed_write_keeps_previous_file(tmp_path, rng):
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=None, trigger=None, structure=STRUCTURE)
    before = path.read_bytes()

    class Exploding:
        shape = (3, 4, 4)
        dtype = np.uint8

        def __getitem__(self, item):
            raise KeyboardInterrupt  # as a Ctrl-C while frames are copied

    video = VideoRecord(frames=Exploding(), fps=100.0, effective_bits=8)
    with pytest.raises(KeyboardInterrupt):
        write_session(path, daq=_daq(rng), video=video, trigger=None, structure=STRUCTURE, video_mode="copy")
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.h5"]


def test_missing_and_foreign_files_are_format_errors(tmp_path):
    with pytest.raises(FormatError, match="not found"):
        read_session(tmp_path / "nope.h5")
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(FormatError, match="not an HDF5"):
        read_session(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as h5:
        h5["x"] = 1
    with pytest.raises(FormatError, match="schema_version"):
        read_session(tmp_path / "other.h5")


def test_nan_in_signals_is_refused(rng):
    data = rng.normal(size=(1, 10))
    data[0, 3] = np.nan
    with pytest.raises(FormatError, match="force"):
        DaqRecord(data, 100.0, (ChannelInfo("force", "force", "N"),))


def test_real_cihx_headers_are_stored(tmp_path, rng, photron_dir):
    from fullfield.drivers.formats.photron import open_video

    for name in ("beam.cihx", "ball_12bit.cihx"):
        with open_video(photron_dir / name) as video:
            record = video.to_record(mm_per_px=0.5)
            path = write_session(tmp_path / f"{name}.h5", daq=_daq(rng), video=record, trigger=None,
                                 structure=STRUCTURE, video_mode="link")
            last = np.asarray(record.frames[-1])
        with read_session(path, allow_external=True) as s:
            assert s.video.frames.shape == record.frames.shape
            assert set(record.header) <= set(s.video.header)
            np.testing.assert_array_equal(np.asarray(s.video.frames[-1]), last)


def _flip_a_bit_in(path, dataset: str) -> None:
    """Flip one bit of `dataset`'s first stored chunk, in the file's bytes (what a bad disk does)."""
    with h5py.File(path, "r") as f:
        offset = f[dataset].id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as fh:
        fh.seek(offset + 100)
        byte = fh.read(1)
        fh.seek(offset + 100)
        fh.write(bytes([byte[0] ^ 0x10]))


def _rewrite_daq_data(path, data: np.ndarray) -> None:
    """Replace /daq/data by `data`, stored plainly (no checksum filter), as a foreign or old writer would."""
    with h5py.File(path, "r+") as f:
        del f["daq/data"]
        f["daq"].create_dataset("data", data=data)


def test_a_flipped_bit_in_the_daq_data_is_found_on_reading(tmp_path, rng):
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=_video(rng), trigger=None, structure=STRUCTURE,
                         video_mode="copy")
    with h5py.File(path, "r") as f:
        assert f["daq/data"].fletcher32 and f["camera/frames"].fletcher32
    _flip_a_bit_in(path, "daq/data")
    with pytest.raises(FormatError, match=r"s\.h5: /daq/data cannot be read: the file is damaged"):
        read_session(path)


def test_a_file_written_before_checksums_still_reads(tmp_path, rng):
    daq = _daq(rng)
    path = write_session(tmp_path / "s.h5", daq=daq, video=None, trigger=None, structure=STRUCTURE)
    _rewrite_daq_data(path, daq.data)                      # as older files hold it: no filter
    with read_session(path) as s:
        np.testing.assert_array_equal(s.daq.data, daq.data)


@pytest.mark.parametrize("where, key, value, words", [
    ("camera", "mm_per_px", -0.5, r"image scale -0.5 mm/px is not a finite positive scale"),
    ("camera", "mm_per_px", np.inf, r"image scale inf mm/px"),
    ("camera", "fps", 0.0, r"frame rate 0.0 fps"),
    ("camera", "trigger_frame", 2.5, r"trigger frame 2.5 is not a whole number"),
    ("daq", "sample_rate", 1e300, r"sample rate 1e\+300 Hz is not a finite rate below 1 GHz"),
    ("daq", "trigger_index", 10.5, r"trigger index 10.5 is not a whole number"),
    ("daq", "channel_sensitivity", np.array([np.nan, 0.01, 0.01]), r"channel\(s\) force have no finite positive"),
])
def test_impossible_values_in_a_session_are_refused(tmp_path, rng, where, key, value, words):
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=_video(rng), trigger=None, structure=STRUCTURE,
                         video_mode="copy")
    with h5py.File(path, "r+") as f:
        f[where].attrs[key] = value
    with pytest.raises(FormatError, match=words):
        read_session(path)


def test_complex_daq_data_is_refused(tmp_path, rng):
    daq = _daq(rng)
    path = write_session(tmp_path / "s.h5", daq=daq, video=None, trigger=None, structure=STRUCTURE)
    _rewrite_daq_data(path, daq.data * (1 + 1j))
    with pytest.raises(FormatError, match=r"/daq/data holds complex128 values; DAQ samples are real"):
        read_session(path)


def test_a_link_to_another_recording_is_refused(tmp_path, rng, photron_dir):
    import shutil

    for name in ("beam.cihx", "beam.mraw"):
        shutil.copy(photron_dir / name, tmp_path / name)
    from fullfield.drivers.formats.photron import open_video

    with open_video(tmp_path / "beam.cihx") as v:
        record = v.to_record(mm_per_px=0.5)
    path = write_session(tmp_path / "s.h5", daq=_daq(rng), video=record, trigger=None, structure=STRUCTURE)
    read_session(path).close()
    with h5py.File(path, "r+") as f:
        f["camera"].attrs["fps"] = 2 * record.fps
    with pytest.raises(FormatError, match=r"/camera says .* fps but its linked video beam\.cihx says"):
        read_session(path)
