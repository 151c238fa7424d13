"""Reading the real Photron recordings, and lazy indexing of the frames."""
from __future__ import annotations

import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron import open_video, read_header, resolve_paths, video_meta


def _unpack12_reference(path: Path, shape: tuple[int, int, int]) -> np.ndarray:
    """Independent, whole-file 12-bit decoding (MSB first, 2 px in 3 bytes)."""
    b = np.fromfile(path, np.uint8).reshape(-1, 3).astype(np.uint16)
    first = (b[:, 0] << 4) | (b[:, 1] >> 4)
    second = ((b[:, 1] & 0xF) << 8) | b[:, 2]
    return np.stack([first, second], axis=1).reshape(shape)


def _frames_first(ref: np.ndarray, key) -> np.ndarray:
    """The documented semantics: frame index first, then numpy indexing of each frame."""
    if not isinstance(key, tuple):
        key = (key,)
    if key and key[0] is Ellipsis:
        key = (slice(None),) * (4 - len(key)) + key[1:]
    f, rest = key[0], key[1:]
    if isinstance(f, (int, np.integer)):
        return ref[f][rest]
    selected = ref[f]
    return np.stack([frame[rest] for frame in selected]) if len(selected) else ref[f][(slice(None),) + rest]


def test_beam_cihx_older_schema(photron_dir: Path) -> None:
    with open_video(photron_dir / "beam.cihx") as video:
        meta = video.meta
        assert video.frames.shape == (4, 80, 1024)
        assert video.frames.dtype == np.uint16
        assert len(video.frames) == 4
        assert meta.bits == 16 and video.effective_bits == 12 and meta.effective_side == "lower"
        assert video.record_rate == 50000
        assert meta.save_step == 2500
        assert video.fps == pytest.approx(50000 / 2500) == 20.0
        assert meta.trigger_frame == 0 and meta.trigger_index == 0
        assert meta.start_frame == 0 and meta.recorded_frames == 400
        assert meta.shutter_s == pytest.approx(5e-6)
        assert meta.camera_model == "FASTCAM SA-Z type 2100K-M-64GB"
        assert meta.mm_per_px is None  # PFV's calibration is off (scaleMode 0)
        assert video.header["frameInfo"]["skipFrame"] == "2500"
        frames = np.asarray(video.frames)
        assert frames.max() <= 2**12 - 1 and frames.max() > 2**11  # uses the 12 bits, no more
        reference = np.fromfile(photron_dir / "beam.mraw", "<u2").reshape(4, 80, 1024)
        np.testing.assert_array_equal(frames, reference)


def test_ball_12bit_pfv4_schema(photron_dir: Path) -> None:
    with open_video(photron_dir / "ball_12bit.cihx") as video:
        meta = video.meta
        assert video.frames.shape == (15, 384, 384)
        assert video.frames.dtype == np.uint16
        assert meta.bits == 12 and meta.effective_bits == 12
        assert video.record_rate == 30000 and meta.save_step == 1 and video.fps == 30000
        assert meta.start_frame == 52 and meta.recorded_frames == 2000
        assert meta.trigger_frame is None and meta.trigger_index is None  # PFV 4 does not write it
        assert meta.camera_model.startswith("FASTCAM Nova S16")
        assert meta.shutter_s == pytest.approx(20e-6)
        frames = np.asarray(video.frames)
        assert 0 <= frames.min() and frames.max() <= 4095
        reference = _unpack12_reference(photron_dir / "ball_12bit.mraw", (15, 384, 384))
        np.testing.assert_array_equal(frames, reference)


def test_sample_cih_text_header(photron_dir: Path) -> None:
    raw, meta = read_header(photron_dir / "sample_60k_16bit.cih")
    assert (meta.width, meta.height, meta.n_frames) == (896, 368, 12)
    assert meta.bits == 16 and meta.effective_bits == 12 and meta.effective_side == "lower"
    assert meta.record_rate == 60000 and meta.save_step == 36
    assert meta.fps == pytest.approx(60000 / 36)
    assert meta.start_frame == 49300 and meta.trigger_frame == 1
    assert meta.trigger_index is None  # the trigger (frame 1) is long before the saved frames
    assert meta.shutter_s == pytest.approx(1 / 800000)
    assert meta.camera_model == "FASTCAM SA-Z type 2100K-M-64GB"
    assert raw["Comment Text"] == "first test"
    assert raw["Not Use"] == ["", "", ""]  # a repeated key is kept, not overwritten
    versions = raw["Photron Fastcam Viewer Version Information (Resave)"]
    assert versions["PFV.exe"] == "3.6.3.0"


def test_sample_cih_without_its_mraw(photron_dir: Path) -> None:
    with pytest.raises(FormatError, match=r"sample_60k_16bit\.mraw.*not found"):
        open_video(photron_dir / "sample_60k_16bit.cih")


def test_paths_resolve_from_any_member(photron_dir: Path, tmp_path: Path) -> None:
    header, mraw = resolve_paths(photron_dir / "beam.mraw")
    assert header.name == "beam.cihx" and mraw.name == "beam.mraw"
    with open_video(photron_dir / "beam.mraw") as video:
        assert video.path.name == "beam.cihx"
        assert video_meta(photron_dir / "beam.mraw") == (video.header, video.meta)
    with pytest.raises(FormatError, match="unknown file format"):
        open_video(photron_dir / "README.md")
    shutil.copy(photron_dir / "beam.mraw", tmp_path / "lonely.mraw")
    with pytest.raises(FormatError, match="no .cihx or .cih header"):
        open_video(tmp_path / "lonely.mraw")


KEYS = [
    3, -1, np.int64(2), slice(None), slice(2, 9, 3), slice(None, None, -2), [0, 4, -2], np.array([14, 0]),
    np.arange(15) % 3 == 0, [],
    (2, slice(10, 20), slice(5, 77, 3)),
    (slice(None), 5, 7),
    (1, [1, 2], [3, 4]),
    (Ellipsis, slice(3, 10)),
    (0, slice(None), slice(200, 100, -3)),
    (4, 7),
    (slice(3, 5), slice(None), slice(7, 8)),
    (slice(3, 5), slice(None), slice(383, 384)),
    (2, slice(None), slice(9, 9)),
    ([1, 3], slice(-5, None), -1),
    (-2, np.arange(384) % 5 == 0, slice(1, None, 2)),
]


@pytest.mark.parametrize("key", KEYS, ids=[repr(k)[:40] for k in KEYS])
def test_indexing_matches_numpy(photron_dir: Path, key) -> None:
    reference = _unpack12_reference(photron_dir / "ball_12bit.mraw", (15, 384, 384))
    with open_video(photron_dir / "ball_12bit.cihx") as video:
        got = video.frames[key]
    expected = _frames_first(reference, key)
    assert got.shape == expected.shape
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, expected)


def test_indexing_16bit_and_errors(photron_dir: Path) -> None:
    reference = np.fromfile(photron_dir / "beam.mraw", "<u2").reshape(4, 80, 1024)
    with open_video(photron_dir / "beam.cihx") as video:
        for key in [1, -4, slice(1, 3), [3, 0], (2, slice(5, 9), slice(100, 300, 7)), (0, 3, [1, 5])]:
            np.testing.assert_array_equal(video.frames[key], _frames_first(reference, key))
        part = video.frames[0]
        part[:] = 0  # results are writable copies; the file is untouched
        np.testing.assert_array_equal(video.frames[0], reference[0])
        with pytest.raises(IndexError):
            video.frames[4]
        with pytest.raises(IndexError):
            video.frames[[0, 9]]
        with pytest.raises(IndexError):
            video.frames[0, 0, 0, 0]
        with pytest.raises(IndexError):
            video.frames[0, 80]
    with pytest.raises(FormatError, match="closed"):
        video.frames[0]


def test_pickle_reopens_by_path(photron_dir: Path) -> None:
    with open_video(photron_dir / "ball_12bit.cihx") as video:
        clone = pickle.loads(pickle.dumps(video))
        frames = pickle.loads(pickle.dumps(video.frames))
        np.testing.assert_array_equal(clone.frames[5], video.frames[5])
        np.testing.assert_array_equal(frames[-1], video.frames[-1])
        assert clone.meta == video.meta
    clone.close()
    frames.close()


def test_record_of_the_video(photron_dir: Path) -> None:
    with open_video(photron_dir / "beam.cihx") as video:
        record = video.to_record(mm_per_px=0.1)
        assert record.fps == 20.0 and record.effective_bits == 12 and record.mm_per_px == 0.1
        assert record.trigger_frame == 0 and record.source.endswith("beam.cihx")
        assert record.frames.shape == (4, 80, 1024)


def _rss_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS in /proc/self/status")


@pytest.mark.parametrize("bits", [12, 16])
def test_opening_a_10_gb_video_costs_no_memory(tmp_path: Path, bits: int) -> None:
    """A sparse 10 GB .mraw: opening and reading its last frame stays far below its size."""
    from fullfield.drivers.formats.photron.writer import cihx_bytes
    from fullfield.drivers.formats.photron.meta import PhotronMeta

    n, h, w = (40960 if bits == 16 else 54614), 512, 256
    meta = PhotronMeta(source=str(tmp_path / "big.cihx"), header_format="cihx", width=w, height=h,
                       n_frames=n, bits=bits, effective_bits=12, effective_side="lower", record_rate=1000.0)
    (tmp_path / "big.cihx").write_bytes(cihx_bytes(meta))
    with open(tmp_path / "big.mraw", "wb") as fh:
        fh.truncate(meta.file_bytes)  # sparse: no disk, no page cache
    assert meta.file_bytes > 10e9
    before = _rss_bytes()
    with open_video(tmp_path / "big.cihx") as video:
        last = video.frames[-1]
        some = video.frames[[0, n // 2, -3], 100:110, 7:31]
        grown = _rss_bytes() - before
    assert last.shape == (h, w) and not last.any()
    assert some.shape == (3, 10, 24)
    assert grown < 50e6


def test_reads_from_worker_threads(photron_dir: Path) -> None:
    from concurrent.futures import ThreadPoolExecutor

    reference = _unpack12_reference(photron_dir / "ball_12bit.mraw", (15, 384, 384))
    with open_video(photron_dir / "ball_12bit.cihx") as video:
        with ThreadPoolExecutor(max_workers=4) as pool:
            parts = list(pool.map(lambda i: video.frames[i % 15, 10:200, 31:250], range(60)))
    for i, part in enumerate(parts):
        np.testing.assert_array_equal(part, reference[i % 15, 10:200, 31:250])


def test_reading_a_whole_video_keeps_memory_flat(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Mapped pages are handed back as frames are read: 400 MB read, far less resident."""
    import fullfield.drivers.formats.photron.mraw as mraw
    from fullfield.drivers.formats.photron.meta import PhotronMeta
    from fullfield.drivers.formats.photron.writer import cihx_bytes

    monkeypatch.setattr(mraw, "RELEASE_BYTES", 16 << 20)
    meta = PhotronMeta(source=str(tmp_path / "long.cihx"), header_format="cihx", width=1024, height=256,
                       n_frames=800, bits=16, effective_bits=12, effective_side="lower", record_rate=1000.0)
    (tmp_path / "long.cihx").write_bytes(cihx_bytes(meta))
    with open(tmp_path / "long.mraw", "wb") as fh:
        fh.truncate(meta.file_bytes)
    before = _rss_bytes()
    peak = 0
    with open_video(tmp_path / "long.cihx") as video:
        for i in range(0, 800, 4):
            video.frames[i:i + 4]
            peak = max(peak, _rss_bytes() - before)
    assert meta.file_bytes > 400e6
    assert peak < 100e6


def test_an_8_bit_save_of_a_12_bit_recording_reads_its_8_bits(photron_dir: Path, tmp_path: Path) -> None:
    # PFV writes such files: Color Bit 8, the camera's EffectiveBit Depth 12 on the Higher side.
    text = (photron_dir / "sample_60k_16bit.cih").read_text(encoding="latin-1")
    text = (text.replace("Color Bit : 16", "Color Bit : 8")
            .replace("EffectiveBit Side : Lower", "EffectiveBit Side : Higher"))
    assert "Color Bit : 8" in text and "EffectiveBit Side : Higher" in text
    (tmp_path / "eight.cih").write_text(text, encoding="latin-1")
    frames = np.random.default_rng(3).integers(0, 256, size=(12, 368, 896), dtype=np.uint8)
    frames.tofile(tmp_path / "eight.mraw")
    with open_video(tmp_path / "eight.cih") as video:
        assert video.meta.bits == 8 and video.effective_bits == 8 and video.meta.camera_bits == 12
        np.testing.assert_array_equal(np.asarray(video.frames[[0, 11]]), frames[[0, 11]])
    # A 16-bit container keeps its 12 effective bits: nothing moves to camera_bits.
    assert read_header(photron_dir / "sample_60k_16bit.cih")[1].camera_bits is None
