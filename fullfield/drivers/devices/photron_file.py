"""The ``photron-file`` camera: a recording that Photron's software saves into a folder.

The camera PC (PFV) records on the trigger and saves a ``.cihx`` (or
``.cih``) + ``.mraw`` pair into a folder this machine sees. `arm` notes what
is already there; `wait` polls the folder for a NEW pair (a header that was
not there at arm, or was rewritten since) and accepts it once it is complete:
both files present, their sizes and modification times unchanged for
``settle_s`` seconds, the header parsing and the ``.mraw`` size matching it.
`read` returns a `VideoRecord` whose frames are the lazily decoded video;
they stay readable until the camera is closed.
"""
from __future__ import annotations

import fnmatch
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError, DriverError, FormatError
from fullfield.drivers.formats.photron import PhotronVideo, open_video, read_header
from fullfield.drivers.formats.photron.video import HEADER_SUFFIXES, MRAW_SUFFIX, sibling
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import VideoRecord

__all__ = ["PhotronFileCamera", "PhotronFileSettings", "factory"]


@dataclass
class PhotronFileSettings:
    """The ``camera`` section of the ``photron-file`` backend.

    Parameters
    ----------
    folder : str
        Folder the camera software saves recordings into.
    pattern : str
        Shell pattern (``fnmatch``) the header's file name must match, e.g.
        ``"beam_*.cihx"``; ``"*"`` takes any ``.cihx``/``.cih``.
    settle_s : float
        Seconds both files must stay unchanged before the pair counts as
        complete, s.
    mm_per_px : float or None
        Image scale, mm per px; None uses the header's calibration, if any.
    poll_s : float
        Seconds between two looks at the folder, s.
    """

    folder: str
    pattern: str = "*"
    settle_s: float = 1.0
    mm_per_px: float | None = None
    poll_s: float = 0.1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise ConfigError(f"camera.settle_s must be >= 0 seconds, got {self.settle_s}")
        if not (math.isfinite(self.poll_s) and self.poll_s > 0):
            raise ConfigError(f"camera.poll_s must be > 0 seconds, got {self.poll_s}")
        if self.mm_per_px is not None and not (math.isfinite(self.mm_per_px) and self.mm_per_px > 0):
            raise ConfigError(f"camera.mm_per_px must be a positive scale, got {self.mm_per_px}")


def _signature(path: Path) -> tuple[int, int] | None:
    """(size, mtime in ns) of `path`, or None when it does not exist."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        return None
    return stat.st_size, stat.st_mtime_ns


class PhotronFileCamera(Device):
    """Camera backend that waits for a new Photron recording in a folder.

    Parameters
    ----------
    settings : mapping, optional
        Defaults for `configure` (see `PhotronFileSettings`).
    """

    def __init__(self, settings: Mapping[str, Any] | None = None) -> None:
        super().__init__("photron-file camera")
        self._defaults = dict(settings or {})
        self.settings: PhotronFileSettings | None = None
        self._before: dict[Path, tuple[int, int] | None] = {}
        self._found: Path | None = None
        self._video: PhotronVideo | None = None
        self._opened: list[PhotronVideo] = []  # closed with the camera, not before

    # -- life cycle -------------------------------------------------------
    def _configure(self, settings: dict[str, Any]) -> None:
        config = from_mapping(PhotronFileSettings, {**self._defaults, **settings}, "camera")
        if not Path(config.folder).is_dir():
            raise ConfigError(f"camera.folder {config.folder!r} is not a folder; create it or fix the path")
        self.settings = config

    def _arm(self) -> None:
        # Records already read keep their frames: their videos close with the camera.
        self._video = None
        self._found = None
        self._before = {header: _signature(header) for header in self._headers()}

    def _wait(self, timeout: float) -> None:
        assert self.settings is not None
        deadline = time.monotonic() + timeout
        stable_since: dict[Path, tuple[tuple, float]] = {}
        problems: dict[Path, str] = {}
        while True:
            now = time.monotonic()
            for header in self._headers():
                if header in self._before and _signature(header) == self._before[header]:
                    continue  # there before arming, unchanged: not this test's recording
                mraw = sibling(header, MRAW_SUFFIX)
                state = (_signature(header), _signature(mraw))
                if state[0] is None or state[1] is None:
                    problems[header] = f"{mraw.name} has not appeared"
                    stable_since.pop(header, None)
                    continue
                first = stable_since.get(header)
                if first is None or first[0] != state:
                    stable_since[header] = (state, now)
                    problems[header] = "still being written"
                    continue
                if now - first[1] < self.settings.settle_s:
                    continue
                why = self._incomplete(header, mraw)
                if why is None:
                    self._found = header
                    return
                problems[header] = why
            if now >= deadline:
                detail = "; ".join(f"{h.name}: {why}" for h, why in problems.items())
                raise DriverError(
                    f"{self.name}: no new complete recording in {self.settings.folder} within {timeout:g} s "
                    f"(pattern {self.settings.pattern!r})" + (f"; seen: {detail}" if detail else "")
                    + "; check that the camera software saves there, and that the recording finished"
                )
            time.sleep(min(self.settings.poll_s, max(0.0, deadline - now) + 1e-3))

    def _read(self) -> VideoRecord:
        assert self.settings is not None and self._found is not None
        if self._video is None:
            self._video = open_video(self._found)
            self._opened.append(self._video)
        return self._video.to_record(mm_per_px=self.settings.mm_per_px)

    def _close(self) -> None:
        for video in self._opened:
            video.close()
        self._opened.clear()
        self._video = None

    # -- helpers ----------------------------------------------------------
    def _headers(self) -> list[Path]:
        """Header files in the folder matching the pattern, one per recording (.cihx first)."""
        assert self.settings is not None
        by_stem: dict[str, Path] = {}
        for path in sorted(Path(self.settings.folder).iterdir()):
            suffix = path.suffix.lower()
            if suffix not in HEADER_SUFFIXES or not fnmatch.fnmatch(path.name, self.settings.pattern):
                continue
            if path.stem not in by_stem or suffix == ".cihx":
                by_stem[path.stem] = path
        return list(by_stem.values())

    @staticmethod
    def _incomplete(header: Path, mraw: Path) -> str | None:
        """Why a settled pair is not a complete recording, or None if it is."""
        try:
            _, meta = read_header(header)
        except FormatError as exc:
            return f"header unreadable ({exc})"
        size = mraw.stat().st_size
        if size != meta.file_bytes:
            return f"{mraw.name} is {size} bytes, its header gives {meta.describe()}"
        return None


def factory(settings: Mapping[str, Any], shared: dict) -> PhotronFileCamera:
    """Registry factory of the ``photron-file`` camera backend.

    Parameters
    ----------
    settings : mapping
        The ``camera`` section without ``backend`` (see
        `PhotronFileSettings`), validated here.
    shared : dict
        Objects shared by the devices of a test (unused).

    Returns
    -------
    PhotronFileCamera
        Not yet configured: ``configure()`` applies `settings`.
    """
    from_mapping(PhotronFileSettings, settings, "camera")
    return PhotronFileCamera(settings)
