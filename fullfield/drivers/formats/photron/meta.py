"""Typed metadata of one Photron recording.

`PhotronMeta` is what the rest of fullfield reads from a ``.cih``/``.cihx``
header: the image geometry, the pixel encoding, the rates and the frame
numbering. The raw header (every field, as text) is kept beside it by the
video object; this class only holds the fields with an agreed meaning.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fullfield.drivers.errors import FormatError

__all__ = ["PhotronMeta", "SIDES", "SUPPORTED_BITS"]

#: Container bit depths of an ``.mraw`` file: bytes, 12-bit packed, words.
SUPPORTED_BITS = (8, 12, 16)
#: Where the effective bits sit inside each container word.
SIDES = ("lower", "higher")


@dataclass(frozen=True)
class PhotronMeta:
    """What a Photron header says about its video.

    Parameters
    ----------
    source : str
        Path of the header file the fields were read from (for messages).
    header_format : str
        ``"cih"`` (text) or ``"cihx"`` (binary preamble, then XML).
    width, height : int
        Image size, px.
    n_frames : int
        Frames saved in the ``.mraw`` file.
    bits : int
        Container bits per pixel in the file: 8, 12 (2 px in 3 bytes) or 16.
    effective_bits : int
        Bits of each container that carry the image (at most `bits`).
    effective_side : str
        ``"lower"`` or ``"higher"``: which end of the container holds the
        effective bits. Higher-side pixels are shifted down on reading.
    record_rate : float
        Frames per second the camera recorded at, Hz.
    save_step : int
        Every `save_step`-th recorded frame was saved (``Save Step`` in
        ``.cih``, ``skipFrame`` in ``.cihx``); 1 when all were saved.
    start_frame : int
        Camera frame number of the first saved frame.
    trigger_frame : int or None
        Camera frame number of the trigger (``Correct Trigger Frame`` /
        ``correctTriggerFrame``) where the header gives it.
    recorded_frames : int or None
        Frames the camera held before saving (``Original Total Frame`` /
        ``recordedFrame``).
    shutter_s : float or None
        Exposure time of each frame, s.
    camera_model : str
        The camera's model (``Camera Type`` / ``deviceName``).
    camera_name : str
        User-given camera name, may be empty.
    color_type : str
        ``Mono`` or ``Raw`` (colour files are refused on reading).
    file_format : str
        Image file format as the header writes it (``MRaw``).
    mm_per_px : float or None
        Image scale on the object, mm per px, where the header gives a
        calibration in a known length unit.
    camera_bits : int or None
        The camera's own bit depth where the file keeps fewer bits: PFV saves a
        12-bit recording as an 8-bit file (its most significant 8 bits) and its
        header still gives the camera's 12 as the effective depth. The file's
        8 bits are then read as they are (`effective_bits` 8). None otherwise.
    """

    source: str
    header_format: str
    width: int
    height: int
    n_frames: int
    bits: int
    effective_bits: int
    effective_side: str
    record_rate: float
    save_step: int = 1
    start_frame: int = 0
    trigger_frame: int | None = None
    recorded_frames: int | None = None
    shutter_s: float | None = None
    camera_model: str = ""
    camera_name: str = ""
    color_type: str = "Mono"
    file_format: str = "MRaw"
    mm_per_px: float | None = None
    camera_bits: int | None = None

    def __post_init__(self) -> None:
        where = self.source

        def bad(field: str, why: str) -> FormatError:
            return FormatError(f"{where}: header field {field} {why}")

        if self.width < 1 or self.height < 1:
            raise bad("width/height", f"must be positive, got {self.width} x {self.height}")
        if self.n_frames < 1:
            raise bad("total frame", f"must be at least 1, got {self.n_frames}")
        if self.bits not in SUPPORTED_BITS:
            raise bad(
                "color bit",
                f"is {self.bits}: unsupported bit depth (supported: 8, 12 packed, 16)",
            )
        if not 1 <= self.effective_bits <= self.bits:
            raise bad(
                "effective bit depth",
                f"is {self.effective_bits}, outside 1..{self.bits} (the container bits)",
            )
        if self.effective_side not in SIDES:
            raise bad("effective bit side", f"is {self.effective_side!r}; expected Lower or Higher")
        if not (math.isfinite(self.record_rate) and self.record_rate > 0):
            raise bad("record rate", f"must be a positive number of frames per second, got {self.record_rate}")
        if self.save_step < 1:
            raise bad("save step", f"must be at least 1, got {self.save_step}")
        if self.bits == 12 and (self.width * self.height) % 2:
            raise bad(
                "width/height",
                f"{self.width} x {self.height} has an odd pixel count, which 12-bit packing (2 px in 3 bytes) cannot hold",
            )
        if self.shutter_s is not None and not (math.isfinite(self.shutter_s) and self.shutter_s > 0):
            raise bad("shutter speed", f"must be a positive time, got {self.shutter_s} s")
        if self.mm_per_px is not None and not (math.isfinite(self.mm_per_px) and self.mm_per_px > 0):
            raise bad("scale", f"must be a positive mm per px, got {self.mm_per_px}")
        if self.file_format.lower() != "mraw":
            raise bad("file format", f"is {self.file_format!r}: only MRaw videos can be read")
        if self.color_type.lower() not in ("mono", "raw"):
            raise bad("color type", f"is {self.color_type!r}: only monochrome videos can be read")

    # -- derived ----------------------------------------------------------
    @property
    def fps(self) -> float:
        """Saved-frame rate, Hz: the record rate divided by the save step."""
        return self.record_rate / self.save_step

    @property
    def frame_bytes(self) -> int:
        """Bytes of one frame in the ``.mraw`` file."""
        return self.width * self.height * self.bits // 8

    @property
    def file_bytes(self) -> int:
        """Bytes the whole ``.mraw`` file must have."""
        return self.n_frames * self.frame_bytes

    @property
    def shift(self) -> int:
        """Right shift that brings a container's effective bits down to bit 0."""
        return self.bits - self.effective_bits if self.effective_side == "higher" else 0

    @property
    def trigger_index(self) -> int | None:
        """Index of the saved frame at the trigger, or None.

        Saved frame ``i`` is camera frame ``start_frame + i * save_step``;
        the trigger is at index ``(trigger_frame - start_frame) / save_step``.
        None where the header gives no trigger frame or the trigger falls
        outside the saved frames or between two of them.
        """
        if self.trigger_frame is None:
            return None
        offset = self.trigger_frame - self.start_frame
        if offset % self.save_step:
            return None
        index = offset // self.save_step
        return index if 0 <= index < self.n_frames else None

    def describe(self) -> str:
        """The fields that fix the ``.mraw`` size, for error messages.

        Returns
        -------
        str
            One line, ``"<n> frames x <width> x <height> px x <bits> bit / 8 = <bytes> bytes"``.
        """
        return (
            f"{self.n_frames} frames x {self.width} x {self.height} px x {self.bits} bit / 8 "
            f"= {self.file_bytes} bytes"
        )
