"""Damaged Photron files: every defect is a FormatError naming the file and the field."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron import open_video, parse_header, read_header
from tests.conftest import PHOTRON_DATA

REAL = PHOTRON_DATA
BEAM_CIHX = (REAL / "beam.cihx").read_bytes()
BALL_CIHX = (REAL / "ball_12bit.cihx").read_bytes()
SAMPLE_CIH = (REAL / "sample_60k_16bit.cih").read_bytes()


def _copy(photron_dir: Path, tmp_path: Path, stem: str) -> tuple[Path, Path]:
    header = next(p for p in photron_dir.iterdir() if p.stem == stem and p.suffix in (".cih", ".cihx"))
    shutil.copy(header, tmp_path / header.name)
    shutil.copy(photron_dir / f"{stem}.mraw", tmp_path / f"{stem}.mraw")
    return tmp_path / header.name, tmp_path / f"{stem}.mraw"


def _edit(path: Path, old: bytes, new: bytes) -> None:
    """Replace `old` by `new` (same length, so the .cihx block table stays right)."""
    data = path.read_bytes()
    assert data.count(old) >= 1 and len(old) == len(new)
    path.write_bytes(data.replace(old, new, 1))


@pytest.mark.parametrize("stem", ["beam", "ball_12bit"])
def test_truncated_mraw(photron_dir: Path, tmp_path: Path, stem: str) -> None:
    header, mraw = _copy(photron_dir, tmp_path, stem)
    size = mraw.stat().st_size
    with open(mraw, "r+b") as fh:
        fh.truncate(size - 3)
    with pytest.raises(FormatError, match=rf"{stem}\.mraw.*{size - 3} bytes.*gives.*{size} bytes.*truncated"):
        open_video(header)


def test_mraw_with_extra_bytes(photron_dir: Path, tmp_path: Path) -> None:
    header, mraw = _copy(photron_dir, tmp_path, "beam")
    with open(mraw, "ab") as fh:
        fh.write(b"\0\0")
    with pytest.raises(FormatError, match=r"beam\.mraw.*655362 bytes.*extra bytes"):
        open_video(header)


def test_mraw_cut_short_while_open(photron_dir: Path, tmp_path: Path) -> None:
    """Reading after the file shrank would crash (SIGBUS); it must be an error instead."""
    header, mraw = _copy(photron_dir, tmp_path, "beam")
    with open_video(header) as video:
        with open(mraw, "r+b") as fh:
            fh.truncate(1000)
        with pytest.raises(FormatError, match="truncated"):
            video.frames[-1]


def test_missing_mraw(photron_dir: Path, tmp_path: Path) -> None:
    header, mraw = _copy(photron_dir, tmp_path, "ball_12bit")
    mraw.unlink()
    with pytest.raises(FormatError, match=r"ball_12bit\.mraw.*not found"):
        open_video(header)


def test_missing_header(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"nothing\.cihx.*not found"):
        open_video(tmp_path / "nothing.cihx")


@pytest.mark.parametrize(
    "stem, old, new, field",
    [
        ("beam", b"<totalFrame>4<", b"<totalFrame>5<", r"5 frames x 1024 x 80 px x 16 bit"),
        ("beam", b"<width>1024</width>\r\n            <height>80</height>\r\n        </resolution>\r\n        <colorInfo>",
         b"<width>1000</width>\r\n            <height>80</height>\r\n        </resolution>\r\n        <colorInfo>",
         r"4 frames x 1000 x 80 px"),
        ("beam", b"<bit>16</bit>", b"<bit>10</bit>", r"color bit is 10: unsupported bit depth"),
        ("beam", b"<bit>16</bit>", b"<bit>12</bit>", r"4 frames x 1024 x 80 px x 12 bit"),
        ("ball_12bit", b"<fileFormat>Mraw", b"<fileFormat>Tiff", r"file format is 'Tiff'"),
        ("beam", b"<depth>12</depth>", b"<depth>17</depth>", r"effective bit depth is 17"),
        ("beam", b"<side>Lower</side>", b"<side>Lefty</side>", r"effective bit side is 'lefty'"),
        ("beam", b"<recordRate>50000<", b"<recordRate>5OOOO<", r"'recordInfo/recordRate' is '5OOOO', not a number"),
        ("beam", b"<skipFrame>2500<", b"<skipFrame>-250<", r"save step must be at least 1"),
        ("beam", b"<type>Mono</type>", b"<type>RGBx</type>", r"color type is 'RGBx'"),
        ("beam", b"<totalFrame>4</totalFrame>", b"<totalFrame>4</totalFrxme>", r"XML header is malformed"),
        ("beam", b"<totalFrame>4</totalFrame>", b"<totalFramX>4</totalFramX>", r"'frameInfo/totalFrame' is missing"),
        ("ball_12bit", b"<recordRate>30000</recordRate>\r\n        <shutterSpeed>",
         b"<recordRate>nan</recordRate>  \r\n        <shutterSpeed>", r"recordRate.*not a finite number"),
    ],
)
def test_header_that_disagrees_or_is_malformed(photron_dir: Path, tmp_path: Path, stem: str, old: bytes,
                                                new: bytes, field: str) -> None:
    header, _ = _copy(photron_dir, tmp_path, stem)
    _edit(header, old, new)
    with pytest.raises(FormatError, match=rf"{stem}\.cihx.*{field}"):
        open_video(header)


@pytest.mark.parametrize(
    "old, new, field",
    [
        (b"Total Frame : 12\r\n", b"Total Frame : 1x\r\n", r"'Total Frame' is '1x', not an integer"),
        (b"Color Bit : 16", b"Color Bit : 24", r"color bit is 24"),
        (b"Image Width : 896", b"Image Width : 0", r"width/height must be positive"),
        (b"Record Rate(fps) : 60000", b"Record Rate(fps)   60000", r"line 16 .* is not 'key : value'"),
        (b"Shutter Speed(s) : 1/800000", b"Shutter Speed(s) : 1/0", r"'Shutter Speed\(s\)' is '1/0'"),
    ],
)
def test_damaged_cih_text(tmp_path: Path, old: bytes, new: bytes, field: str) -> None:
    data = SAMPLE_CIH if old in SAMPLE_CIH else SAMPLE_CIH.replace(b"\r\n", b"\n")
    old, new = (old, new) if old in data else (old.replace(b"\r\n", b"\n"), new.replace(b"\r\n", b"\n"))
    if b"Shutter Speed" in old:  # the nanosecond field wins when present; remove it to reach this one
        data = data.replace(b"Shutter Type2(nsec) : 1250", b"Shutter Type2(nsec) : ")
    assert old in data
    path = tmp_path / "damaged.cih"
    path.write_bytes(data.replace(old, new, 1))
    with pytest.raises(FormatError, match=rf"damaged\.cih.*{field}"):
        read_header(path)


@pytest.mark.parametrize("cut", [10, 255, 260, 270, 300, 316, 1000, len(BEAM_CIHX) - 10])
def test_truncated_cihx(tmp_path: Path, cut: int) -> None:
    path = tmp_path / "cut.cihx"
    path.write_bytes(BEAM_CIHX[:cut])
    with pytest.raises(FormatError, match=r"cut\.cihx"):
        read_header(path)


def test_unknown_header_format(tmp_path: Path) -> None:
    path = tmp_path / "video.cih"
    path.write_bytes(b"P5\n384 384\n4095\n" + bytes(100))
    with pytest.raises(FormatError, match=r"video\.cih: unknown header format"):
        read_header(path)
    (tmp_path / "folder.cihx").mkdir()
    with pytest.raises(FormatError, match=r"folder\.cihx: not a regular file"):
        read_header(tmp_path / "folder.cihx")


def test_a_fifo_is_refused_not_read_forever(tmp_path: Path, photron_dir: Path) -> None:
    os.mkfifo(tmp_path / "pipe.cihx")
    with pytest.raises(FormatError, match=r"pipe\.cihx: not a regular file"):
        read_header(tmp_path / "pipe.cihx")
    shutil.copy(photron_dir / "beam.cihx", tmp_path / "beam.cihx")
    os.mkfifo(tmp_path / "beam.mraw")
    with pytest.raises(FormatError, match=r"beam\.mraw: not a regular file"):
        open_video(tmp_path / "beam.cihx")


def test_xml_entities_are_refused(tmp_path: Path) -> None:
    bomb = b'<?xml version="1.0"?><!DOCTYPE cih [<!ENTITY a "aaaaaaaaaa">]><cih>&a;</cih>'
    with pytest.raises(FormatError, match="DTD"):
        parse_header(bomb, "bomb.cihx")


def test_bare_xml_header_is_read() -> None:
    xml = BEAM_CIHX[BEAM_CIHX.index(b"<?xml"):]
    _, meta = parse_header(xml, "bare.cihx")
    assert meta.fps == 20.0 and meta.n_frames == 4


# -- property tests: any bytes either parse or raise FormatError, nothing else ------------------
def _parses_or_format_error(data: bytes) -> None:
    try:
        raw, meta = parse_header(data, "fuzz")
    except FormatError as exc:
        assert str(exc).startswith("fuzz")
    else:
        assert isinstance(raw, dict)
        assert meta.n_frames >= 1 and meta.bits in (8, 12, 16) and meta.fps > 0


FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(st.binary(max_size=600))
def test_arbitrary_bytes(data: bytes) -> None:
    _parses_or_format_error(data)


@FAST
@given(st.sampled_from([BEAM_CIHX, BALL_CIHX, SAMPLE_CIH]), st.data())
def test_real_headers_with_bytes_changed(original: bytes, data: st.DataObject) -> None:
    damaged = bytearray(original)
    for _ in range(data.draw(st.integers(1, 8))):
        at = data.draw(st.integers(0, len(damaged) - 1))
        damaged[at] = data.draw(st.integers(0, 255))
    _parses_or_format_error(bytes(damaged))


@FAST
@given(st.sampled_from([BEAM_CIHX, BALL_CIHX, SAMPLE_CIH]), st.data())
def test_real_headers_cut_or_spliced(original: bytes, data: st.DataObject) -> None:
    start = data.draw(st.integers(0, len(original)))
    stop = data.draw(st.integers(start, len(original)))
    insert = data.draw(st.binary(max_size=40))
    _parses_or_format_error(original[:start] + insert + original[stop:])


@FAST
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=400))
def test_cih_text_after_the_magic(text: str) -> None:
    _parses_or_format_error(b"#Camera Information Header\n" + text.encode("utf-8"))


@FAST
@given(st.text(alphabet="<>/=\"' cihframeInfototalFrame0123456789\n", max_size=300))
def test_xml_like_text_in_a_preamble(text: str) -> None:
    xml = text.encode()
    head = b"!!! This file can not be edited. !!!".ljust(256, b"\0") + b"CIHX" + np.array(
        [1, 1], "<u4").tobytes() + np.array([0, 292, len(xml)], "<u8").tobytes()
    _parses_or_format_error(head + xml)


def _wrap_cihx(xml: bytes) -> bytes:
    """A .cihx preamble (one XML block) around `xml`."""
    head = b"!!! This file can not be edited. !!!".ljust(256, b"\0") + b"CIHX"
    return head + np.array([1, 1], "<u4").tobytes() + np.array([0, 292, len(xml)], "<u8").tobytes() + xml


@FAST
@given(st.text(max_size=30))
def test_any_declared_encoding(encoding: str) -> None:
    declaration = f'<?xml version="1.0" encoding="{encoding}"?>'.encode("utf-8", "surrogatepass")
    _parses_or_format_error(declaration + BEAM_CIHX[BEAM_CIHX.index(b"?>") + 2:])


_BALL_XML = BALL_CIHX[316:316 + 17490]
_LEAVES = [(m.start(1), m.end(1)) for m in __import__("re").finditer(rb">([^<>]*)</", _BALL_XML)]


@FAST
@given(st.sampled_from(_LEAVES), st.text(alphabet=st.characters(codec="utf-8", exclude_characters="<&"),
                                         max_size=12))
def test_any_value_in_any_real_field(leaf: tuple[int, int], value: str) -> None:
    """Each field of the real PFV 4 header, given any text, parses or raises FormatError."""
    start, stop = leaf
    xml = _BALL_XML[:start] + value.encode("utf-8", "surrogatepass") + _BALL_XML[stop:]
    _parses_or_format_error(_wrap_cihx(xml))
