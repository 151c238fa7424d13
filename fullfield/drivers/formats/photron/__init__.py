"""The Photron video codec: ``.cih``/``.cihx`` headers and ``.mraw`` frames.

Reading is memory-mapped and lazy: `open_video` reads the header and maps
the ``.mraw``; indexing ``video.frames`` decodes only the frames (and rows
and columns) asked for, at 8 bit, 16 bit and 12 bit packed. `save_video`
streams frames to a new ``.cihx`` + ``.mraw`` pair, atomically.

Modules: `header` (parsing), `meta` (typed fields), `bitpack` (12-bit
kernels), `mraw` (lazy frames), `video` (opening), `writer` (saving).
"""
from fullfield.drivers.errors import FormatError
from fullfield.drivers.formats.photron.header import parse_header, read_header
from fullfield.drivers.formats.photron.meta import PhotronMeta
from fullfield.drivers.formats.photron.mraw import MrawFrames
from fullfield.drivers.formats.photron.video import PhotronVideo, open_video, resolve_paths, video_meta
from fullfield.drivers.formats.photron.writer import save_video

__all__ = [
    "FormatError",
    "MrawFrames",
    "PhotronMeta",
    "PhotronVideo",
    "open_video",
    "parse_header",
    "read_header",
    "resolve_paths",
    "save_video",
    "video_meta",
]
