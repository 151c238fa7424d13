"""Writing Photron recordings: a ``.cihx`` header and an ``.mraw`` file.

Frames stream to disk in chunks (an array, a lazily decoded video or any
iterable of frames), so a long virtual-lab video never has to be in memory.
Both files are written atomically: the ``.mraw`` is complete under its final
name before the header appears, so a folder watcher that waits for the
header never sees a half-written video.

The header follows PFV 4.0.6's layout (the block table, then XML with
Photron's element names and CRLF lines), plus ``correctTriggerFrame`` as in
the older schema, so that our reader and Photron-style readers accept it.
"""
from __future__ import annotations

import datetime
import math
import os
import struct
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.drivers.storage.atomic import atomic_path
from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron.bitpack import pack12
from fullfield.drivers.formats.photron.header import CIHX_MAGIC, CIHX_TEXT, CIHX_TEXT_BYTES, CIHX_XML_BLOCK
from fullfield.drivers.formats.photron.meta import SUPPORTED_BITS, PhotronMeta

__all__ = ["CHUNK_BYTES", "cihx_bytes", "cihx_xml", "output_paths", "save_video"]

#: Bytes of decoded frames gathered before each write.
CHUNK_BYTES = 32 << 20
_THUMBNAIL_BLOCK = 4  # PFV's second block; written empty
_WRITER = "fullfield"


def output_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """The ``.cihx`` and ``.mraw`` paths that `save_video` writes for `path`.

    Parameters
    ----------
    path : path-like
        A ``.cihx`` or ``.mraw`` path (its suffix is replaced), or a path
        with any other suffix, to which ``.cihx`` / ``.mraw`` is appended;
        a ``.cih`` is refused with a `FormatError`.

    Returns
    -------
    header, mraw : pathlib.Path
        The ``.cihx`` and ``.mraw`` files, side by side with the same stem (neither is
        created here).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".cih":
        raise FormatError(f"{path}: save_video writes .cihx headers; give a .cihx or .mraw path")
    base = path.with_suffix("") if suffix in (".cihx", ".mraw") else path.with_name(path.name + ".cihx")
    return base.with_suffix(".cihx"), base.with_suffix(".mraw")


def save_video(
    path: str | os.PathLike,
    frames: Any,
    fps: float,
    bits: int = 16,
    effective_bits: int | None = None,
    record_rate: float | None = None,
    mm_per_px: float | None = None,
    trigger_frame: int = 0,
    camera: str = "fullfield sim",
    *,
    effective_side: str = "lower",
    shutter_s: float | None = None,
    comment: str = "",
) -> Path:
    """Write `frames` as a Photron ``.cihx`` + ``.mraw`` recording.

    Parameters
    ----------
    path : path-like
        The ``.cihx`` or ``.mraw`` to write (the other goes beside it).
    frames : array-like of shape (n_frames, height, width), or iterable of (height, width) arrays
        Integer intensities within `effective_bits`. Arrays and lazy videos
        are read in chunks; iterables (generators) are consumed once.
    fps : float
        Saved-frame rate, Hz.
    bits : int
        Container bits per pixel in the file: 8, 12 (packed) or 16.
    effective_bits : int, optional
        Bits that carry the image; `bits` by default.
    record_rate : float, optional
        Rate the camera recorded at, Hz; `fps` by default. It must be a whole
        multiple of `fps` (the save step).
    mm_per_px : float, optional
        Image scale, mm per px, stored in the calibration fields.
    trigger_frame : int
        Index of the saved frame at the trigger (0..n_frames).
    camera : str
        Camera model name written to the header.
    effective_side : str
        ``"lower"`` (default) or ``"higher"``: Higher stores each value
        shifted up by ``bits - effective_bits``, as some cameras do.
    shutter_s : float, optional
        Exposure time, s; by default one frame period of `record_rate`.
    comment : str
        Free text stored in the header.

    Returns
    -------
    pathlib.Path
        The ``.cihx`` header written.

    Raises
    ------
    FormatError
        On an unsupported bit depth, inconsistent rates, frames of the wrong
        shape or type, or values beyond `effective_bits`. Nothing is left
        under the final names then.
    """
    header_path, mraw_path = output_paths(path)
    effective_bits = bits if effective_bits is None else int(effective_bits)
    record_rate = float(fps if record_rate is None else record_rate)
    side = effective_side.strip().lower()
    save_step = _save_step(float(fps), record_rate, header_path)
    if bits not in SUPPORTED_BITS:
        raise FormatError(f"{header_path}: cannot write {bits}-bit pixels; bits must be 8, 12 or 16")
    if not 1 <= effective_bits <= bits:
        raise FormatError(f"{header_path}: effective_bits {effective_bits} must be within 1..{bits}")
    if side not in ("lower", "higher"):
        raise FormatError(f"{header_path}: effective_side must be 'lower' or 'higher', got {effective_side!r}")
    if mm_per_px is not None and not (math.isfinite(mm_per_px) and mm_per_px > 0):
        raise FormatError(f"{header_path}: mm_per_px must be a positive scale, got {mm_per_px}")
    if shutter_s is not None and not (math.isfinite(shutter_s) and shutter_s > 0):
        raise FormatError(f"{header_path}: shutter_s must be a positive time, got {shutter_s}")
    if int(trigger_frame) != trigger_frame or trigger_frame < 0:
        raise FormatError(f"{header_path}: trigger_frame must be a frame index >= 0, got {trigger_frame}")
    trigger_frame = int(trigger_frame)
    shift = bits - effective_bits if side == "higher" else 0

    with atomic_path(header_path) as header_tmp:
        with atomic_path(mraw_path) as mraw_tmp:
            with open(mraw_tmp, "wb") as fh:
                n_frames, height, width = _write_frames(fh, frames, bits, effective_bits, shift, header_path)
            # Everything is checked and the header built before the .mraw takes its final name.
            if not 0 <= trigger_frame <= n_frames:
                raise FormatError(f"{header_path}: trigger_frame {trigger_frame} outside the {n_frames} frames")
            meta = PhotronMeta(
                source=str(header_path),
                header_format="cihx",
                width=width,
                height=height,
                n_frames=n_frames,
                bits=bits,
                effective_bits=effective_bits,
                effective_side=side,
                record_rate=record_rate,
                save_step=save_step,
                # Frames are numbered from the trigger (frame 0), as PFV numbers them.
                start_frame=-trigger_frame * save_step,
                trigger_frame=0,
                recorded_frames=n_frames * save_step,
                shutter_s=shutter_s if shutter_s is not None else 1.0 / record_rate,
                camera_model=camera,
                camera_name=camera,
                mm_per_px=mm_per_px,
            )
            header_bytes = cihx_bytes(meta, comment)
        header_tmp.write_bytes(header_bytes)
    return header_path


def _save_step(fps: float, record_rate: float, where: Path) -> int:
    for name, value in (("fps", fps), ("record_rate", record_rate)):
        if not (math.isfinite(value) and value > 0):
            raise FormatError(f"{where}: {name} must be a positive number of frames per second, got {value}")
    step = round(record_rate / fps)
    if step < 1 or abs(step * fps - record_rate) > 1e-9 * record_rate:
        raise FormatError(
            f"{where}: record_rate {record_rate:g} must be a whole multiple of fps {fps:g} "
            f"(one frame saved every save step)"
        )
    return step


# -- frames ------------------------------------------------------------------
def _chunks(frames: Any, where: Path) -> Iterator[np.ndarray]:
    """Blocks of consecutive frames, shape (k, h, w), about CHUNK_BYTES each."""
    if not hasattr(frames, "__getitem__") and hasattr(getattr(frames, "frames", None), "shape"):
        frames = frames.frames  # a PhotronVideo or VideoRecord: write its frames
    shape = getattr(frames, "shape", None)
    if shape is not None and hasattr(frames, "__getitem__"):
        if len(shape) != 3:
            raise FormatError(f"{where}: frames must be (n_frames, height, width), got shape {tuple(shape)}")
        per = max(1, CHUNK_BYTES // max(1, shape[1] * shape[2] * 2))
        for start in range(0, shape[0], per):
            yield np.asarray(frames[start:start + per])
        return
    if not isinstance(frames, Iterable):
        raise FormatError(f"{where}: frames must be an array or an iterable of frames, got {type(frames).__name__}")
    batch: list[np.ndarray] = []
    per = 0
    for i, frame in enumerate(frames):
        frame = np.asarray(frame)
        if frame.ndim != 2:
            raise FormatError(f"{where}: frame {i} must be (height, width), got shape {frame.shape}")
        if batch and frame.shape != batch[0].shape:
            raise FormatError(f"{where}: frame {i} is {frame.shape}, the first frame {batch[0].shape}")
        batch.append(frame)
        per = per or max(1, CHUNK_BYTES // max(1, frame.size * 2))
        if len(batch) == per:
            yield np.stack(batch)
            batch = []
    if batch:
        yield np.stack(batch)


def _write_frames(fh, frames: Any, bits: int, effective_bits: int, shift: int, where: Path) -> tuple[int, int, int]:
    n_frames = 0
    size: tuple[int, int] | None = None
    top = (1 << effective_bits) - 1
    for chunk in _chunks(frames, where):
        if size is None:
            size = chunk.shape[1:]
            if bits == 12 and (size[0] * size[1]) % 2:
                raise FormatError(f"{where}: 12-bit packing needs an even pixel count, frames are {size}")
        elif chunk.shape[1:] != size:
            raise FormatError(f"{where}: frame {n_frames} is {chunk.shape[1:]}, the first frame {size}")
        if chunk.dtype.kind not in "uib":
            raise FormatError(
                f"{where}: frames must hold integer intensities, got {chunk.dtype}; round and convert them first"
            )
        if chunk.size:
            low, high = int(chunk.min()), int(chunk.max())
            if low < 0 or high > top:
                raise FormatError(
                    f"{where}: frames {n_frames}..{n_frames + len(chunk) - 1} hold values {low}..{high}, "
                    f"outside 0..{top} of {effective_bits} effective bits"
                )
        words = chunk.astype(np.uint8 if bits == 8 else "<u2", copy=bool(shift))
        if shift:
            words <<= shift  # in place, so the container type stays (uint8 stays 1 byte)
        if bits == 12:
            fh.write(pack12(words).data)
        else:
            fh.write(np.ascontiguousarray(words).data)
        n_frames += len(chunk)
    if not n_frames or size is None or 0 in size:
        raise FormatError(f"{where}: no frames to write (a recording needs at least one non-empty frame)")
    return n_frames, int(size[0]), int(size[1])


# -- header ------------------------------------------------------------------
def cihx_bytes(meta: PhotronMeta, comment: str = "") -> bytes:
    """The bytes of a ``.cihx`` file describing `meta`.

    Layout: the 256-byte text area, ``CIHX``, version 1, two blocks (the
    XML, and an empty thumbnail block as PFV writes when it has none), the
    XML itself (UTF-8, CRLF lines).

    Parameters
    ----------
    meta : PhotronMeta
        The recording's typed fields (geometry, bits, rates, frame numbering,
        scale) to write.
    comment : str
        Free text stored in ``basicInfo/comment``.

    Returns
    -------
    bytes
        The whole file: 256 + 12 + 48 bytes of preamble and block table, then the XML of
        `cihx_xml` (its date and time now).
    """
    xml = cihx_xml(meta, comment)
    table_end = CIHX_TEXT_BYTES + 12 + 2 * 24
    preamble = CIHX_TEXT.ljust(CIHX_TEXT_BYTES, b"\0") + CIHX_MAGIC + struct.pack("<II", 1, 2)
    table = struct.pack("<QQQ", CIHX_XML_BLOCK, table_end, len(xml))
    table += struct.pack("<QQQ", _THUMBNAIL_BLOCK, table_end + len(xml), 0)
    return preamble + table + xml


def cihx_xml(meta: PhotronMeta, comment: str = "") -> bytes:
    """The XML header of `meta`, with Photron's element names.

    Parameters
    ----------
    meta : PhotronMeta
        The recording's typed fields to write; a missing `shutter_s` is
        written as one period of `record_rate`.
    comment : str
        Free text stored in ``basicInfo/comment``.

    Returns
    -------
    bytes
        UTF-8 XML with CRLF line ends, date and time of now in ``fileInfo``.
    """
    now = datetime.datetime.now()
    shutter = meta.shutter_s if meta.shutter_s is not None else 1.0 / meta.record_rate
    side = meta.effective_side.capitalize()
    root = ET.Element("cih")
    _tree(root, {
        "fileInfo": {"version": "1.0", "date": f"{now.year}/{now.month}/{now.day}",
                     "time": now.strftime("%H:%M:%S"), "software": _WRITER},
        "imageFileInfo": {"digitsOfFileNumber": 6, "fileFormat": "Mraw",
                          "resolution": {"width": meta.width, "height": meta.height}},
        "imageDataInfo": {
            "resolution": {"width": meta.width, "height": meta.height},
            "colorInfo": {"type": "Mono", "bit": meta.bits},
            "effectiveBit": {"depth": meta.effective_bits, "side": side},
            "applyImageProc": 0,
        },
        "frameInfo": {
            "recordedFrame": meta.recorded_frames or meta.n_frames * meta.save_step,
            "totalFrame": meta.n_frames,
            "startFrame": meta.start_frame,
            "skipFrame": meta.save_step,
            "correctTriggerFrame": 0 if meta.trigger_frame is None else meta.trigger_frame,
            "adjustTriggerPoint": 0,
        },
        "recordInfo": {
            "recordRate": _number(meta.record_rate),
            "shutterSpeed": _number(1.0 / shutter),
            "shutterSpeedNsec": _number(shutter * 1e9),
        },
        "deviceInfo": {"deviceName": meta.camera_model,
                       "recordRate": _number(meta.record_rate),
                       "resolution": {"width": meta.width, "height": meta.height}},
        "basicInfo": {"comment": comment, "cameraName": meta.camera_name},
        "plugin": {"calibration": {
            "distanceUnit": "mm" if meta.mm_per_px else "",
            "scaleMode": 1 if meta.mm_per_px else 0,
            "sizeOfPixel": repr(float(meta.mm_per_px)) if meta.mm_per_px else "1.0",
            "magnification": "1.0",
        }},
    })
    ET.indent(root, space="    ")
    text = ET.tostring(root, encoding="unicode")
    body = '<?xml version="1.0" encoding="utf-8"?>\n' + text + "\n"
    return body.replace("\n", "\r\n").encode("utf-8")


def _tree(parent: ET.Element, fields: dict[str, Any]) -> None:
    for tag, value in fields.items():
        child = ET.SubElement(parent, tag)
        if isinstance(value, dict):
            _tree(child, value)
        else:
            child.text = str(value)


def _number(value: float) -> str:
    """Integers without a decimal point (as PFV writes rates), others exactly.

    A value within 1e-9 (relative) of an integer is that integer: 1 / (1 /
    50000) is 49999.99999999999 in floating point, and PFV would write 50000.
    """
    nearest = round(float(value))
    if abs(value - nearest) <= 1e-9 * max(1.0, abs(value)):
        return str(int(nearest))
    return repr(float(value))
