"""Session file: round trips, version refusal, atomic writes."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from drivers.errors import FormatError
from drivers.records import ChannelInfo, DaqRecord, TriggerEvent, VideoRecord
from drivers.session import SCHEMA_VERSION, read_session, write_session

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
    from drivers.photron import open_video

    for name in ("beam.cihx", "ball_12bit.cihx"):
        with open_video(photron_dir / name) as video:
            record = video.to_record(mm_per_px=0.5)
            path = write_session(tmp_path / f"{name}.h5", daq=_daq(rng), video=record, trigger=None,
                                 structure=STRUCTURE, video_mode="link")
            last = np.asarray(record.frames[-1])
        with read_session(path) as s:
            assert s.video.frames.shape == record.frames.shape
            assert set(record.header) <= set(s.video.header)
            np.testing.assert_array_equal(np.asarray(s.video.frames[-1]), last)
