"""Opening a Photron recording: header + ``.mraw`` as one video object."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron.header import read_header
from fullfield.drivers.formats.photron.meta import PhotronMeta
from fullfield.drivers.formats.photron.mraw import MrawFrames
from fullfield.drivers.records import VideoRecord

__all__ = [
    "HEADER_SUFFIXES", "MRAW_SUFFIX", "PhotronVideo", "open_video", "resolve_paths", "sibling",
    "video_meta",
]

HEADER_SUFFIXES = (".cihx", ".cih")  # looked for in this order beside an .mraw
MRAW_SUFFIX = ".mraw"


def sibling(path: Path, suffix: str) -> Path:
    """`path` with `suffix`, in lower or upper case, whichever exists.

    Parameters
    ----------
    path : pathlib.Path
        A file of the recording; only its suffix is replaced.
    suffix : str
        The wanted suffix in lower case with its dot (``".mraw"``); the
        lower-case file is returned when neither exists.

    Returns
    -------
    pathlib.Path
        ``path`` with `suffix` in lower case if that file exists, else in upper case if
        that one exists, else in lower case (a file that may not exist).
    """
    for candidate in (path.with_suffix(suffix), path.with_suffix(suffix.upper())):
        if candidate.exists():
            return candidate
    return path.with_suffix(suffix)


def resolve_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """The header and ``.mraw`` paths of the recording that `path` names.

    Parameters
    ----------
    path : path-like
        The ``.cih``, ``.cihx`` or ``.mraw`` file of a recording. Given an
        ``.mraw``, the header beside it is used (``.cihx`` before ``.cih``).

    Returns
    -------
    header, mraw : pathlib.Path
        The two files (the ``.mraw`` may not exist; opening says so).

    Raises
    ------
    FormatError
        On an unknown suffix or an ``.mraw`` without a header beside it.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in HEADER_SUFFIXES:
        return path, sibling(path, MRAW_SUFFIX)
    if suffix == MRAW_SUFFIX:
        for header_suffix in HEADER_SUFFIXES:
            header = sibling(path, header_suffix)
            if header.exists():
                return header, path
        raise FormatError(f"{path}: no .cihx or .cih header beside the .mraw file; copy it from the camera PC")
    raise FormatError(
        f"{path}: unknown file format {path.suffix or '(no suffix)'!r}; give the .cihx, .cih or .mraw of a "
        f"Photron recording"
    )


class PhotronVideo:
    """An open Photron recording.

    Parameters
    ----------
    path : path-like
        Its ``.cih``, ``.cihx`` or ``.mraw`` file.

    Attributes
    ----------
    frames : MrawFrames
        Array-like of shape (n_frames, height, width), uint8 or uint16,
        decoded lazily from the memory-mapped ``.mraw``.
    meta : PhotronMeta
        Typed header fields.
    header : dict
        Every raw header field, as text.
    path : pathlib.Path
        The header file.
    mraw_path : pathlib.Path
        The ``.mraw`` file.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path, self.mraw_path = resolve_paths(path)
        self.header, self.meta = read_header(self.path)
        self.frames = MrawFrames(self.mraw_path, self.meta)

    @property
    def fps(self) -> float:
        """Saved-frame rate, Hz (record rate / save step)."""
        return self.meta.fps

    @property
    def record_rate(self) -> float:
        """Rate the camera recorded at, Hz."""
        return self.meta.record_rate

    @property
    def effective_bits(self) -> int:
        """Bits of each pixel that carry the image."""
        return self.meta.effective_bits

    @property
    def shape(self) -> tuple[int, int, int]:
        """(n_frames, height, width)."""
        return self.frames.shape

    def __len__(self) -> int:
        return len(self.frames)

    def to_record(self, mm_per_px: float | None = None, trigger_frame: int | None = None) -> VideoRecord:
        """This video as a `VideoRecord` (frames stay lazy).

        Parameters
        ----------
        mm_per_px : float, optional
            Image scale, mm per px; by default the header's, if any.
        trigger_frame : int, optional
            Index of the trigger frame; by default the header's, else 0.

        Returns
        -------
        VideoRecord
            Its ``frames`` this video's `MrawFrames` (shape (n_frames, height, width), uint8
            or uint16, not read; closing this video closes them), ``fps`` the saved-frame
            rate (Hz), ``mm_per_px`` None when neither the argument nor the header gives a
            scale, ``source`` the header's path and ``header`` its raw fields.
        """
        if trigger_frame is None:
            trigger_frame = self.meta.trigger_index or 0
        return VideoRecord(
            frames=self.frames,
            fps=self.fps,
            effective_bits=self.effective_bits,
            mm_per_px=self.meta.mm_per_px if mm_per_px is None else mm_per_px,
            trigger_frame=trigger_frame,
            source=str(self.path),
            header=self.header,
        )

    def close(self) -> None:
        """Unmap the ``.mraw``; harmless to call twice."""
        self.frames.close()

    def __enter__(self) -> "PhotronVideo":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __reduce__(self):
        # Workers re-open the files by path rather than share a mapping.
        return (open_video, (str(self.path),))

    def __repr__(self) -> str:
        return f"PhotronVideo({str(self.path)!r}, shape={self.shape}, fps={self.fps:g}, bits={self.meta.bits})"


def open_video(path: str | os.PathLike) -> PhotronVideo:
    """Open a Photron recording without reading its pixels.

    Parameters
    ----------
    path : path-like
        The ``.cih``, ``.cihx`` or ``.mraw`` file of the recording.

    Returns
    -------
    PhotronVideo
        ``.frames`` decodes on indexing; ``.fps``, ``.record_rate``,
        ``.effective_bits``, ``.header`` and ``.meta`` describe it.

    Raises
    ------
    FormatError
        On a missing or malformed header, a missing ``.mraw`` or one whose
        size disagrees with the header.
    """
    return PhotronVideo(path)


def video_meta(path: str | os.PathLike) -> tuple[dict[str, Any], PhotronMeta]:
    """Raw and typed header of the recording at `path`, without opening its ``.mraw``.

    Parameters
    ----------
    path : path-like
        The ``.cih``, ``.cihx`` or ``.mraw`` file of the recording (see
        `resolve_paths`).

    Returns
    -------
    raw : dict
        Every header field as text, as `read_header` gives it.
    meta : PhotronMeta
        The typed fields (geometry, bits, rates, frame numbering, scale).
    """
    header, _ = resolve_paths(path)
    return read_header(header)
