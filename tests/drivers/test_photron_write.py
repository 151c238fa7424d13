"""Writing Photron recordings: round trips, the 12-bit packer, streaming, atomicity."""
from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import fullfield.drivers.formats.photron.writer as writer
from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron import open_video, parse_header, save_video
from fullfield.drivers.formats.photron.bitpack import pack12, unpack12


def test_12bit_packer_reencodes_the_real_file_exactly(photron_dir: Path, tmp_path: Path) -> None:
    with open_video(photron_dir / "ball_12bit.cihx") as video:
        decoded = np.asarray(video.frames)
        header = save_video(tmp_path / "ball.cihx", video.frames, fps=video.fps, bits=12,
                            camera=video.meta.camera_model)
    assert (tmp_path / "ball.mraw").read_bytes() == (photron_dir / "ball_12bit.mraw").read_bytes()
    packed = pack12(decoded)
    assert packed.tobytes() == (photron_dir / "ball_12bit.mraw").read_bytes()
    np.testing.assert_array_equal(unpack12(packed).reshape(decoded.shape), decoded)
    assert header == tmp_path / "ball.cihx"


def test_16bit_real_file_round_trips_bytes(photron_dir: Path, tmp_path: Path) -> None:
    with open_video(photron_dir / "beam.cihx") as video:
        save_video(tmp_path / "beam.mraw", video, fps=video.fps, bits=16, effective_bits=12,  # the video itself
                   record_rate=video.record_rate)
    assert (tmp_path / "beam.mraw").read_bytes() == (photron_dir / "beam.mraw").read_bytes()
    with open_video(tmp_path / "beam.cihx") as copy:
        assert copy.fps == 20.0 and copy.record_rate == 50000 and copy.meta.save_step == 2500
        assert copy.effective_bits == 12


@pytest.mark.parametrize("bits, effective", [(8, 8), (8, 6), (12, 12), (12, 10), (16, 16), (16, 12)])
@pytest.mark.parametrize("side", ["lower", "higher"])
def test_round_trip_every_bit_depth(tmp_path: Path, rng: np.random.Generator, bits: int, effective: int,
                                    side: str) -> None:
    frames = rng.integers(0, 2**effective, size=(7, 6, 10), dtype=np.uint16)
    frames[0, 0, 0], frames[1, 0, 0] = 0, 2**effective - 1  # both ends of the range
    header = save_video(tmp_path / "v.cihx", frames.astype(np.int64), fps=500.0, bits=bits,
                        effective_bits=effective, record_rate=10000.0, mm_per_px=0.125, trigger_frame=3,
                        camera="Test Cam X", effective_side=side)
    mraw = tmp_path / "v.mraw"
    assert mraw.stat().st_size == 7 * 6 * 10 * bits // 8
    if side == "higher" and effective < bits:
        stored = np.fromfile(mraw, np.uint8 if bits == 8 else "<u2") if bits != 12 else None
        if stored is not None:  # the file holds the values shifted up, as such cameras write them
            np.testing.assert_array_equal(stored.reshape(frames.shape), frames << (bits - effective))
    with open_video(header) as video:
        meta = video.meta
        assert video.frames.dtype == (np.uint8 if bits == 8 else np.uint16)
        np.testing.assert_array_equal(np.asarray(video.frames), frames)
        np.testing.assert_array_equal(video.frames[2, 1:4, 3:8], frames[2, 1:4, 3:8])
        assert video.fps == 500.0 and video.record_rate == 10000.0 and meta.save_step == 20
        assert meta.bits == bits and meta.effective_bits == effective and meta.effective_side == side
        assert meta.mm_per_px == 0.125
        assert meta.trigger_index == 3
        assert meta.camera_model == "Test Cam X"
        assert video.to_record().trigger_frame == 3 and video.to_record().mm_per_px == 0.125


def test_odd_width_12bit(tmp_path: Path, rng: np.random.Generator) -> None:
    frames = rng.integers(0, 4096, size=(3, 4, 5))
    save_video(tmp_path / "odd.cihx", frames, fps=100.0, bits=12)
    with open_video(tmp_path / "odd.cihx") as video:
        np.testing.assert_array_equal(video.frames[:], frames)
        np.testing.assert_array_equal(video.frames[1, 2:, 1:4], frames[1, 2:, 1:4])
    with pytest.raises(FormatError, match="even pixel count"):
        save_video(tmp_path / "odder.cihx", frames[:, :3], fps=100.0, bits=12)


def test_streams_a_generator_in_chunks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(writer, "CHUNK_BYTES", 3 * 8 * 16 * 2)  # three frames per chunk
    seen = []

    def frames():
        for i in range(10):
            seen.append(i)
            yield np.full((8, 16), 100 * i + 1, dtype=np.uint16)

    writes = []
    real_chunks = writer._chunks

    def spy(frames, where):
        for chunk in real_chunks(frames, where):
            writes.append((len(chunk), len(seen)))
            yield chunk

    monkeypatch.setattr(writer, "_chunks", spy)
    save_video(tmp_path / "gen", frames(), fps=1000.0, bits=12)
    assert writes == [(3, 3), (3, 6), (3, 9), (1, 10)]  # never more than one chunk ahead
    with open_video(tmp_path / "gen.cihx") as video:
        assert video.frames.shape == (10, 8, 16)
        assert [int(f[0, 0]) for f in video.frames] == [100 * i + 1 for i in range(10)]


def test_written_header_is_photron_style(tmp_path: Path) -> None:
    header = save_video(tmp_path / "h.cihx", np.zeros((2, 4, 4), np.uint8), fps=50.0, bits=8)
    data = header.read_bytes()
    assert data.startswith(b"!!! This file can not be edited. !!!\0")
    assert data[256:260] == b"CIHX"
    xml = data[data.index(b"<?xml"):]
    assert xml.startswith(b'<?xml version="1.0" encoding="utf-8"?>\r\n<cih>\r\n    <fileInfo>')
    assert xml.rstrip().endswith(b"</cih>")
    # A reader that takes the lines from <cih> to </cih> (as pyMRAW does) finds the fields it needs.
    lines = xml.decode().splitlines()
    assert "<totalFrame>2</totalFrame>" in "".join(line.strip() for line in lines)
    raw, meta = parse_header(data, "h.cihx")
    assert raw["imageFileInfo"]["fileFormat"] == "Mraw" and meta.n_frames == 2


def test_bad_arguments_leave_nothing(tmp_path: Path, rng: np.random.Generator) -> None:
    good = rng.integers(0, 256, size=(4, 8, 8))
    cases = [
        (dict(frames=good, fps=100.0, bits=10), "bits must be 8, 12 or 16"),
        (dict(frames=good, fps=100.0, bits=8, effective_bits=9), "effective_bits"),
        (dict(frames=good + 300, fps=100.0, bits=8), r"values 3\d\d\.\.5\d\d, outside 0\.\.255"),
        (dict(frames=good, fps=100.0, bits=12, effective_bits=7), "outside 0..127"),
        (dict(frames=-good - 1, fps=100.0, bits=16), "outside"),
        (dict(frames=good.astype(float), fps=100.0, bits=16), "integer intensities"),
        (dict(frames=good, fps=300.0, record_rate=1000.0), "whole multiple"),
        (dict(frames=good, fps=0.0), "positive"),
        (dict(frames=good, fps=100.0, trigger_frame=5), "trigger_frame 5 outside"),
        (dict(frames=good[0], fps=100.0), r"\(n_frames, height, width\)"),
        (dict(frames=iter([]), fps=100.0), "no frames"),
        (dict(frames=iter([good[0], good[0, :4]]), fps=100.0), "frame 1"),
        (dict(frames=42, fps=100.0), "iterable"),
        (dict(frames=good, fps=100.0, mm_per_px=-1.0), "mm_per_px"),
        (dict(frames=good, fps=100.0, trigger_frame=-1), "trigger_frame"),
    ]
    for kwargs, message in cases:
        with pytest.raises(FormatError, match=message):
            save_video(tmp_path / "bad.cihx", **kwargs)
        assert sorted(p.name for p in tmp_path.iterdir()) == [], kwargs
    with pytest.raises(FormatError, match=r"writes \.cihx"):
        save_video(tmp_path / "bad.cih", good, fps=100.0)


def test_failure_midway_keeps_the_previous_recording(tmp_path: Path) -> None:
    save_video(tmp_path / "keep.cihx", np.ones((3, 4, 4), np.uint8), fps=10.0, bits=8)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def failing():
        yield np.zeros((4, 4), np.uint8)
        raise KeyboardInterrupt  # Ctrl-C while rendering

    with pytest.raises(KeyboardInterrupt):
        save_video(tmp_path / "keep.cihx", failing(), fps=10.0, bits=8)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_saved_video_pickles(tmp_path: Path) -> None:
    save_video(tmp_path / "p.cihx", np.arange(2 * 4 * 6).reshape(2, 4, 6), fps=10.0, bits=12)
    with open_video(tmp_path / "p.mraw") as video:
        again = pickle.loads(pickle.dumps(video))
        np.testing.assert_array_equal(again.frames[1], video.frames[1])
        again.close()
