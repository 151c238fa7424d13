"""Plain-data records that devices return and the session file stores.

Units are SI; pixels only for image sizes. Signals have samples last:
``(n_channels, n_samples)``; videos are ``(n_frames, height, width)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fullfield.drivers.errors import FormatError
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ

__all__ = ["CHANNEL_KINDS", "ChannelInfo", "DaqRecord", "FrameWindow", "SI_UNITS", "TriggerEvent", "VideoRecord"]

CHANNEL_KINDS = ("force", "acceleration", "velocity", "displacement", "voltage")
SI_UNITS = {
    "force": "N",
    "acceleration": "m/s^2",
    "velocity": "m/s",
    "displacement": "m",
    "voltage": "V",
}


@dataclass(frozen=True)
class ChannelInfo:
    """One DAQ channel.

    Parameters
    ----------
    name : str
        Unique channel name, e.g. ``"force"`` or ``"acc1"``.
    kind : str
        One of `CHANNEL_KINDS`.
    unit : str
        SI unit of the stored samples (``"N"``, ``"m/s^2"``...).
    sensitivity : float
        Sensor sensitivity in V per `unit` (what converted volts to `unit`).
    position : float or None
        Position along the structure in m, None when not on it.
    direction : str
        Measured direction on the structure, ``"y"`` (vertical) by default.
    """

    name: str
    kind: str
    unit: str
    sensitivity: float = 1.0
    position: float | None = None
    direction: str = "y"

    def __post_init__(self) -> None:
        if self.kind not in CHANNEL_KINDS:
            raise FormatError(
                f"channel {self.name!r}: unknown kind {self.kind!r}; valid kinds: {', '.join(CHANNEL_KINDS)}"
            )


@dataclass
class DaqRecord:
    """Samples of every DAQ channel over one test.

    Parameters
    ----------
    data : numpy.ndarray, shape (n_channels, n_samples)
        Samples in the SI unit of each channel.
    sample_rate : float
        Samples per second, Hz.
    channels : tuple of ChannelInfo, length n_channels
        Metadata of each row of `data`.
    trigger_index : int
        Index of the sample at which the trigger fired (the pretrigger
        samples come before it).
    complete : bool
        False when the test was interrupted and the record is partial.
    """

    data: np.ndarray
    sample_rate: float
    channels: tuple[ChannelInfo, ...]
    trigger_index: int = 0
    complete: bool = True

    def __post_init__(self) -> None:
        self.data = np.asarray(self.data, dtype=float)
        self.channels = tuple(self.channels)
        if self.data.ndim != 2:
            raise FormatError(f"DAQ data must be (n_channels, n_samples), got shape {self.data.shape}")
        if self.data.shape[0] != len(self.channels):
            raise FormatError(
                f"DAQ data has {self.data.shape[0]} rows but {len(self.channels)} channels are described"
            )
        names = [c.name for c in self.channels]
        if len(set(names)) != len(names):
            raise FormatError(f"DAQ channel names are not unique: {names}")
        if not (math.isfinite(self.sample_rate) and 0 < self.sample_rate <= MAX_SAMPLE_RATE_HZ):
            raise FormatError(f"DAQ sample rate must be a positive rate of at most {MAX_SAMPLE_RATE_HZ:g} Hz "
                              f"(drivers.limits.MAX_SAMPLE_RATE_HZ), got {self.sample_rate:g} Hz")
        if not 0 <= self.trigger_index <= self.data.shape[1]:
            raise FormatError(
                f"DAQ trigger index {self.trigger_index} outside the {self.data.shape[1]} samples"
            )
        bad = [c.name for c, row in zip(self.channels, self.data) if not np.all(np.isfinite(row))]
        if bad:
            raise FormatError(f"DAQ channels hold NaN or infinite samples: {', '.join(bad)}")

    @property
    def n_samples(self) -> int:
        """Samples per channel (``data.shape[1]``)."""
        return int(self.data.shape[1])

    @property
    def time(self) -> np.ndarray:
        """Time of each sample relative to the trigger, s, shape (n_samples,)."""
        return (np.arange(self.n_samples) - self.trigger_index) / self.sample_rate

    def channel(self, name: str) -> np.ndarray:
        """Samples of the channel called `name`.

        Parameters
        ----------
        name : str
            `ChannelInfo.name` of the wanted row of `data`; a `FormatError`
            lists the channels when none has it.

        Returns
        -------
        ndarray, shape (n_samples,), float64
            The first row of `data` with that name (a view), in the channel's SI unit.
        """
        for info, row in zip(self.channels, self.data):
            if info.name == name:
                return row
        raise FormatError(
            f"no DAQ channel named {name!r}; channels: {', '.join(c.name for c in self.channels)}"
        )

    def of_kind(self, kind: str) -> list[int]:
        """Row indices of the channels of `kind`.

        Parameters
        ----------
        kind : str
            One of `CHANNEL_KINDS` (``"force"``, ``"acceleration"``...); an
            unknown kind gives an empty list.

        Returns
        -------
        list of int
            Increasing indices into `channels` and the rows of `data`.
        """
        return [i for i, c in enumerate(self.channels) if c.kind == kind]


@dataclass
class VideoRecord:
    """A high-speed video of one test.

    Parameters
    ----------
    frames : array-like, shape (n_frames, height, width)
        uint8 or uint16 intensities; may be a lazily decoded Photron video.
    fps : float
        Saved-frame rate, frames per second.
    effective_bits : int
        Bits of each pixel that carry data.
    mm_per_px : float or None
        Image scale on the structure, mm per pixel.
    trigger_frame : int
        Index of the frame at the trigger.
    source : str or None
        Path of the Photron header the frames come from, if any.
    header : dict
        Raw header fields of the source.
    complete : bool
        False when the recording was interrupted.
    """

    frames: Any
    fps: float
    effective_bits: int
    mm_per_px: float | None = None
    trigger_frame: int = 0
    source: str | None = None
    header: dict = field(default_factory=dict)
    complete: bool = True

    def __post_init__(self) -> None:
        shape = getattr(self.frames, "shape", None)
        if shape is None or len(shape) != 3:
            raise FormatError(f"video frames must be (n_frames, height, width), got shape {shape}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise FormatError(f"video frame rate must be positive, got {self.fps}")
        if not 0 <= self.trigger_frame <= shape[0]:
            raise FormatError(f"trigger frame {self.trigger_frame} outside the {shape[0]} frames")

    @property
    def n_frames(self) -> int:
        """Frames in the video (``frames.shape[0]``)."""
        return int(self.frames.shape[0])

    @property
    def time(self) -> np.ndarray:
        """Time of each frame relative to the trigger, s, shape (n_frames,)."""
        return (np.arange(self.n_frames) - self.trigger_frame) / self.fps


class FrameWindow:
    """Frames ``start .. stop - 1`` of a video, as lazy as the video: indexing reads only what it names.

    Parameters
    ----------
    frames : array-like, shape (n_frames, height, width)
        The whole video's frames (a numpy array or a lazily decoded Photron video).
    start, stop : int
        The window, ``0 <= start < stop <= n_frames``; frame 0 of the window is `start`.

    Notes
    -----
    It pickles as the frames it views and the window (a Photron video's frames pickle as their
    path), so workers on other machines read the same frames.
    """

    def __init__(self, frames: Any, start: int, stop: int) -> None:
        n = int(frames.shape[0])
        if not 0 <= start < stop <= n:
            raise FormatError(f"frame window {start}:{stop} is not inside the video's {n} frames")
        self.frames, self.start, self.stop = frames, int(start), int(stop)
        self.shape = (self.stop - self.start,) + tuple(frames.shape[1:])
        self.dtype = getattr(frames, "dtype", None)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: Any) -> np.ndarray:
        rest: tuple = ()
        if isinstance(key, tuple):
            key, rest = key[0], key[1:]
        n = self.shape[0]
        if isinstance(key, slice) and key.indices(n)[2] > 0:
            a, b, step = key.indices(n)
            out = np.asarray(self.frames[self.start + a:self.start + max(a, b)])[::step]
        elif isinstance(key, slice):              # backwards: read the window, then step
            out = np.asarray(self.frames[self.start:self.stop])[key]
        else:
            k = int(key)
            if not -n <= k < n:
                raise IndexError(f"frame {key} outside the window's {n} frames")
            out = np.asarray(self.frames[self.start + (k % n)])
        return out[(slice(None),) * (out.ndim - 2) + rest] if rest else out

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> np.ndarray:
        out = self[:]
        return out if dtype is None else out.astype(dtype, copy=False)

    def __reduce__(self):
        return (type(self), (self.frames, self.start, self.stop))


@dataclass(frozen=True)
class TriggerEvent:
    """What started the test.

    Parameters
    ----------
    time : float
        Time of the trigger, s, on the clock of `source` (0 for simulated tests).
    source : str
        What fired it: ``"sim"``, ``"serial"``, ``"software:force"``...
    level : float or None
        The trigger level in the channel's unit, where a level trigger fired.
    double_hit : bool
        True when a second hit was detected after the first.
    hit_times : tuple of float
        Times of every detected hit relative to the trigger, s.
    """

    time: float
    source: str
    level: float | None = None
    double_hit: bool = False
    hit_times: tuple[float, ...] = ()
