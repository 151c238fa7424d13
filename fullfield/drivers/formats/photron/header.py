"""Photron headers: ``.cih`` (text) and ``.cihx`` (binary preamble, then XML).

Both are parsed into a raw dict (every field as text, nothing dropped) and
into a typed `PhotronMeta`.

``.cih`` is ``key : value`` lines. The first section (from
``#Camera Information Header`` to the first blank line) is the recording;
later ``#...`` sections (software versions, system information) are kept as
nested dicts under their title. A key repeated in one section becomes a list.

``.cihx`` starts with a 256-byte text area (``!!! This file can not be
edited. !!!``, zero padded), then ``CIHX``, a version (uint32), a block
count (uint32) and one entry per block: type, offset, size (uint64 each,
little-endian). Block type 0 is the UTF-8 XML header; others (a thumbnail in
PFV 4) are skipped. The XML root is ``<cih>``; elements become nested dicts,
repeated elements lists, leaves text. Two schemas are read: the older one
(``frameInfo/correctTriggerFrame``, ``skipFrame``) and PFV 4.0.6's (no
trigger frame, extra blocks after the XML). A file holding the bare XML
(no preamble) is read too.

Every defect raises `FormatError` naming the file and the field.
"""
from __future__ import annotations

import math
import os
import stat
import struct
import xml.etree.ElementTree as ET
from xml.parsers import expat
from fractions import Fraction
from pathlib import Path
from typing import Any

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron.meta import PhotronMeta

__all__ = [
    "CIHX_MAGIC", "CIHX_TEXT", "CIHX_TEXT_BYTES", "CIHX_XML_BLOCK", "CIH_MAGIC", "MAX_HEADER_BYTES",
    "parse_header", "read_header",
]

CIH_MAGIC = b"#Camera Information Header"
CIHX_MAGIC = b"CIHX"
CIHX_TEXT = b"!!! This file can not be edited. !!!"
CIHX_TEXT_BYTES = 256
CIHX_XML_BLOCK = 0
#: Headers are kilobytes; anything far larger is not a header.
MAX_HEADER_BYTES = 64 << 20
_MAX_XML_DEPTH = 64
_LENGTH_UNITS_MM = {"mm": 1.0, "milimeters (mm)": 1.0, "millimeters (mm)": 1.0, "cm": 10.0, "m": 1000.0,
                    "um": 1e-3, "µm": 1e-3, "μm": 1e-3, "in": 25.4, "inch": 25.4}


def read_header(path: str | os.PathLike) -> tuple[dict[str, Any], PhotronMeta]:
    """Read and parse the header file at `path`.

    Parameters
    ----------
    path : path-like
        A ``.cih`` or ``.cihx`` file (the format is recognised by content).

    Returns
    -------
    raw : dict
        Every header field as text (nested for ``.cihx`` and later ``.cih``
        sections).
    meta : PhotronMeta
        The typed fields.

    Raises
    ------
    FormatError
        When the file is missing, unreadable, of an unknown format or malformed.
    """
    path = Path(path)
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            # A FIFO or a device would block the read, or never end.
            raise FormatError(f"{path}: not a regular file; a Photron header is a .cih or .cihx file")
        size = info.st_size
        if size > MAX_HEADER_BYTES:
            raise FormatError(f"{path}: {size} bytes is far too large for a Photron header")
        data = path.read_bytes()
    except FileNotFoundError:
        raise FormatError(f"{path}: header file not found") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot read the header: {exc.strerror or exc}") from exc
    return parse_header(data, str(path))


def parse_header(data: bytes, source: str = "<header>") -> tuple[dict[str, Any], PhotronMeta]:
    """Parse the bytes of a ``.cih`` or ``.cihx`` header.

    Parameters
    ----------
    data : bytes
        The whole header file.
    source : str
        Its name, used in error messages.

    Returns
    -------
    raw : dict
        Every header field as text.
    meta : PhotronMeta
        The typed fields.

    Raises
    ------
    FormatError
        On an unknown format or any malformed or missing field.
    """
    data = bytes(data)
    if len(data) >= CIHX_TEXT_BYTES + 4 and data[CIHX_TEXT_BYTES:CIHX_TEXT_BYTES + 4] == CIHX_MAGIC:
        raw = _parse_xml(_cihx_xml_block(data, source), source)
        return raw, _meta_from_cihx(raw, source)
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if body.lstrip().startswith(CIH_MAGIC):
        raw = _parse_cih_text(body, source)
        return raw, _meta_from_cih(raw, source)
    if body.lstrip().startswith((b"<?xml", b"<cih")):
        raw = _parse_xml(body, source)
        return raw, _meta_from_cihx(raw, source)
    raise FormatError(
        f"{source}: unknown header format: neither a .cih (text starting with "
        f"'#Camera Information Header') nor a .cihx (CIHX preamble, then XML)"
    )


# -- .cihx -------------------------------------------------------------------
def _cihx_xml_block(data: bytes, source: str) -> bytes:
    """The XML block of a ``.cihx`` file, located by its block table."""
    table = CIHX_TEXT_BYTES + 12
    if len(data) < table:
        raise FormatError(f"{source}: .cihx preamble truncated at {len(data)} bytes")
    _version, n_blocks = struct.unpack_from("<II", data, CIHX_TEXT_BYTES + 4)
    if not 1 <= n_blocks <= 256:
        raise FormatError(f"{source}: .cihx preamble block count {n_blocks} is not plausible (1..256)")
    table_end = table + 24 * n_blocks
    if len(data) < table_end:
        raise FormatError(f"{source}: .cihx block table ({n_blocks} blocks) truncated at {len(data)} bytes")
    xml_blocks = []
    for i in range(n_blocks):
        kind, offset, size = struct.unpack_from("<QQQ", data, table + 24 * i)
        if offset < table_end or offset + size > len(data):
            raise FormatError(
                f"{source}: .cihx block {i} (type {kind}) spans bytes {offset}..{offset + size}, "
                f"outside the file's {table_end}..{len(data)}: the header is truncated or damaged"
            )
        if kind == CIHX_XML_BLOCK:
            xml_blocks.append(data[offset:offset + size])
    if len(xml_blocks) != 1:
        raise FormatError(f"{source}: .cihx block table lists {len(xml_blocks)} XML blocks, expected 1")
    return xml_blocks[0]


class _DeclaresDtd(Exception):
    """Raised from expat's handlers to stop at the first DTD or entity declaration."""


def _refuse_dtd(xml: bytes) -> bool:
    """Whether `xml` declares a DTD or an entity, in whatever encoding it is written."""

    def stop(*_: object) -> None:
        raise _DeclaresDtd

    # expat decodes first (UTF-8, UTF-16 with its BOM, Latin-1), so a byte search would miss a
    # declaration a UTF-16 file spells in two-byte characters; it stops before expanding anything.
    parser = expat.ParserCreate()
    parser.StartDoctypeDeclHandler = stop
    parser.EntityDeclHandler = stop
    try:
        parser.Parse(xml, True)
    except _DeclaresDtd:
        return True
    except (expat.ExpatError, ValueError, LookupError):
        return False  # malformed: the parse that follows says how
    return False


def _parse_xml(xml: bytes, source: str) -> dict[str, Any]:
    # Photron headers never declare entities; refusing DTDs keeps entity
    # expansion (and its memory bombs) out of the parser entirely.
    if _refuse_dtd(xml):
        raise FormatError(f"{source}: the XML header declares a DTD, which Photron headers never do")
    try:
        root = ET.fromstring(xml)
    except (ET.ParseError, ValueError, LookupError) as exc:  # LookupError: unknown declared encoding
        raise FormatError(f"{source}: the XML header is malformed: {exc}") from None
    if root.tag != "cih":
        raise FormatError(f"{source}: the XML header's root is <{root.tag}>, expected <cih>")
    value = _element_value(root, 0, source)
    return value if isinstance(value, dict) else {}


def _element_value(element: ET.Element, depth: int, source: str) -> Any:
    if depth > _MAX_XML_DEPTH:
        raise FormatError(f"{source}: the XML header nests deeper than {_MAX_XML_DEPTH} levels")
    children = list(element)
    if not children:
        return (element.text or "").strip()
    out: dict[str, Any] = {}
    repeated: set[str] = set()
    for child in children:
        if not isinstance(child.tag, str):
            continue  # comments and processing instructions
        value = _element_value(child, depth + 1, source)
        if child.tag in repeated:
            out[child.tag].append(value)
        elif child.tag in out:
            out[child.tag] = [out[child.tag], value]
            repeated.add(child.tag)
        else:
            out[child.tag] = value
    return out


def _meta_from_cihx(raw: dict[str, Any], source: str) -> PhotronMeta:
    get = _Getter(raw, source, sep="/")
    width_key = "imageDataInfo/resolution/width"
    height_key = "imageDataInfo/resolution/height"
    if get.text(width_key) is None:
        width_key, height_key = "imageFileInfo/resolution/width", "imageFileInfo/resolution/height"
    bits = get.integer("imageDataInfo/colorInfo/bit", required=True)
    nsec = get.number("recordInfo/shutterSpeedNsec")
    per_s = get.number("recordInfo/shutterSpeed")
    shutter = nsec * 1e-9 if nsec else (1.0 / per_s if per_s else None)
    return _build(
        source,
        "cihx",
        width=get.integer(width_key, required=True),
        height=get.integer(height_key, required=True),
        n_frames=get.integer("frameInfo/totalFrame", required=True),
        bits=bits,
        effective_bits=get.integer("imageDataInfo/effectiveBit/depth", default=bits),
        effective_side=get.text("imageDataInfo/effectiveBit/side") or "Lower",
        record_rate=get.number("recordInfo/recordRate", required=True),
        save_step=get.integer("frameInfo/skipFrame", default=1),
        start_frame=get.integer("frameInfo/startFrame", default=0),
        trigger_frame=get.integer("frameInfo/correctTriggerFrame"),
        recorded_frames=get.integer("frameInfo/recordedFrame"),
        shutter_s=shutter,
        camera_model=get.text("deviceInfo/deviceName") or "",
        camera_name=get.text("basicInfo/cameraName") or "",
        color_type=get.text("imageDataInfo/colorInfo/type") or "Mono",
        file_format=get.text("imageFileInfo/fileFormat", required=True),
        mm_per_px=_cihx_scale(get),
    )


def _cihx_scale(get: "_Getter") -> float | None:
    """mm per px from PFV's calibration plugin, where it is switched on.

    ``scaleMode`` 0 means "not calibrated" (``sizeOfPixel`` is then a
    placeholder 1.0). Otherwise ``sizeOfPixel`` is the size of one pixel in
    ``distanceUnit``, divided by ``magnification``; an unknown unit gives
    None rather than a guess.
    """
    mode = get.integer("plugin/calibration/scaleMode", default=0)
    if not mode:
        return None
    unit = (get.text("plugin/calibration/distanceUnit") or "").strip().lower()
    size = get.number("plugin/calibration/sizeOfPixel")
    magnification = get.number("plugin/calibration/magnification") or 1.0
    if unit not in _LENGTH_UNITS_MM or size is None or magnification <= 0:
        return None
    return size * _LENGTH_UNITS_MM[unit] / magnification


# -- .cih --------------------------------------------------------------------
def _parse_cih_text(data: bytes, source: str) -> dict[str, Any]:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        # PFV writes comments in the Windows code page; Latin-1 keeps every byte.
        text = data.decode("latin-1")
    raw: dict[str, Any] = {}
    section: dict[str, Any] | None = raw  # None: between sections (after the recording's)
    seen_main = False
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line == "END":
            if seen_main and section is raw and not line:
                section = None  # the recording's section ends at its first blank line
            continue
        if line.startswith("#"):
            title = line[1:].rstrip(":").strip()
            if not seen_main:
                seen_main = True
                section = raw
                continue
            key = title
            while key in raw:
                key += "+"
            section = raw[key] = {}
            continue
        if section is None:
            raise FormatError(f"{source}: line {number} ({line[:40]!r}) follows no '#...' section title")
        key, colon, value = line.partition(":")
        key = key.strip()
        if not colon or not key:
            raise FormatError(f"{source}: line {number} ({line[:40]!r}) is not 'key : value'")
        value = value.strip()
        if key in section:
            previous = section[key]
            section[key] = previous + [value] if isinstance(previous, list) else [previous, value]
        else:
            section[key] = value
    return raw


def _meta_from_cih(raw: dict[str, Any], source: str) -> PhotronMeta:
    get = _Getter(raw, source, sep=None)
    bits = get.integer("Color Bit", required=True)
    nsec = get.number("Shutter Type2(nsec)")
    shutter = nsec * 1e-9 if nsec else get.number("Shutter Speed(s)")
    return _build(
        source,
        "cih",
        width=get.integer("Image Width", required=True),
        height=get.integer("Image Height", required=True),
        n_frames=get.integer("Total Frame", required=True),
        bits=bits,
        effective_bits=get.integer("EffectiveBit Depth", default=bits),
        effective_side=get.text("EffectiveBit Side") or "Lower",
        record_rate=get.number("Record Rate(fps)", required=True),
        save_step=get.integer("Save Step", default=1),
        start_frame=get.integer("Start Frame", default=0),
        trigger_frame=get.integer("Correct Trigger Frame"),
        recorded_frames=get.integer("Original Total Frame"),
        shutter_s=shutter,
        camera_model=get.text("Camera Type") or "",
        camera_name=get.text("User Defined Camera Name") or "",
        color_type=get.text("Color Type") or "Mono",
        file_format=get.text("File Format", required=True),
        # The .cih scale fields ("Scale Pixel Size", "Scale Unit") use unit
        # codes Photron does not document; they stay in the raw header only.
        mm_per_px=None,
    )


# -- shared ------------------------------------------------------------------
def _build(source: str, header_format: str, **fields: Any) -> PhotronMeta:
    fields["effective_side"] = str(fields["effective_side"]).strip().lower()
    if fields["bits"] == 8 and 8 < fields["effective_bits"] <= 16:
        # PFV's 8-bit save of a deeper recording: the file holds the top 8 bits, every one of
        # them image; the header's effective depth is the camera's, kept as camera_bits.
        fields.update(camera_bits=fields["effective_bits"], effective_bits=8, effective_side="lower")
    return PhotronMeta(source=source, header_format=header_format, **fields)


class _Getter:
    """Typed access to raw header fields, raising FormatError naming the field."""

    def __init__(self, raw: dict[str, Any], source: str, sep: str | None) -> None:
        self.raw = raw
        self.source = source
        self.sep = sep

    def text(self, key: str, required: bool = False) -> str | None:
        node: Any = self.raw
        for part in key.split(self.sep) if self.sep else [key]:
            if not isinstance(node, dict) or part not in node:
                if required:
                    raise FormatError(f"{self.source}: header field {key!r} is missing")
                return None
            node = node[part]
        if not isinstance(node, str):
            kind = "repeated" if isinstance(node, list) else "not a single value"
            raise FormatError(f"{self.source}: header field {key!r} is {kind}")
        if required and not node:
            raise FormatError(f"{self.source}: header field {key!r} is empty")
        return node

    def integer(self, key: str, required: bool = False, default: int | None = None) -> int | None:
        value = self.text(key, required)
        if value is None or (value == "" and not required):
            return default
        try:
            return int(value)
        except ValueError:
            raise FormatError(f"{self.source}: header field {key!r} is {value[:40]!r}, not an integer") from None

    def number(self, key: str, required: bool = False) -> float | None:
        value = self.text(key, required)
        if value is None or value == "":
            return None
        try:
            # PFV writes shutter times as fractions such as "1/800000".
            number = float(Fraction(value)) if "/" in value else float(value)
        except (ValueError, ZeroDivisionError, OverflowError):
            raise FormatError(f"{self.source}: header field {key!r} is {value[:40]!r}, not a number") from None
        if not math.isfinite(number):
            raise FormatError(f"{self.source}: header field {key!r} is {value[:40]!r}, not a finite number")
        return number
