"""Level-crossing detection on a stream of samples: the numerics of the software trigger.

`LevelDetector` is fed blocks of samples ``(n_channels, n_block)`` as a
continuous acquisition delivers them. It watches one channel for a
*crossing* of a level (a Schmitt trigger: the signal must first be beyond
the re-arm threshold ``level - hysteresis`` on the far side before a
crossing counts, so a signal that starts or stays above the level never
fires, and noise around the level fires once), keeps a ring buffer of the
pretrigger samples, collects the post-trigger samples, and then looks for
further hits in the record (a double hit of the hammer).

It does no I/O and knows nothing of devices; `drivers.devices.software_trigger`
wraps it over a stream.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fullfield.drivers.errors import DriverError

__all__ = ["Capture", "LevelDetector", "find_hits", "later_crossings", "schmitt_crossings"]

_LOW, _HIGH = 0, 1  # Schmitt states: armed (beyond the re-arm threshold) and fired (at or past the level)


@dataclass(frozen=True)
class Capture:
    """The samples around one trigger.

    Parameters
    ----------
    data : numpy.ndarray, shape (n_channels, pretrigger + posttrigger)
        The samples, in the stream's units.
    trigger_index : int
        Index in `data` of the first sample at or past the level.
    trigger_time : float
        Time of the crossing, s, from the first sample of the stream,
        interpolated linearly between the two samples around it.
    hit_times : tuple of float
        Crossing time of every hit in the record relative to the trigger,
        s; the first is 0.
    """

    data: np.ndarray
    trigger_index: int
    trigger_time: float
    hit_times: tuple[float, ...]

    @property
    def double_hit(self) -> bool:
        """True when more than one hit is in the record."""
        return len(self.hit_times) > 1


def schmitt_crossings(x: np.ndarray, level: float, rearm: float, state: int) -> tuple[np.ndarray, int]:
    """Upward crossings of `level` by `x`, with re-arming below `rearm`.

    Parameters
    ----------
    x : numpy.ndarray, shape (n,)
        Samples (already negated for a falling slope).
    level : float
        A crossing is a sample at or above `level` while armed.
    rearm : float
        Samples at or below it arm the detector (``rearm < level``).
    state : int
        State before ``x[0]``: 0 armed, 1 fired (needs re-arming).

    Returns
    -------
    crossings : numpy.ndarray of int, shape (n_crossings,)
        Indices into `x` of the samples that completed a crossing.
    state : int
        State after ``x[-1]``, to carry into the next block.
    """
    # Each sample sets the state (fired at/above level, armed at/below the
    # re-arm threshold) or keeps the previous one (in the hysteresis band);
    # a forward fill of the set states gives the state after every sample.
    marks = np.where(x >= level, _HIGH, np.where(x <= rearm, _LOW, -1))
    index = np.where(marks >= 0, np.arange(x.size), -1)
    np.maximum.accumulate(index, out=index)
    states = np.where(index >= 0, marks[np.maximum(index, 0)], state)
    previous = np.concatenate(([state], states[:-1]))
    crossings = np.flatnonzero((previous == _LOW) & (states == _HIGH))
    return crossings, int(states[-1]) if x.size else state


def later_crossings(post: np.ndarray, level: float, second_level: float, hysteresis: float) -> np.ndarray:
    """Fractional sample indices of the hits that follow the first one.

    Parameters
    ----------
    post : numpy.ndarray, shape (n,)
        Samples from the trigger sample on (already negated for a falling
        slope), so ``post[0]`` belongs to the first hit.
    level : float
        The trigger level: the first hit lasts until the signal is back at
        or below ``level - hysteresis``.
    second_level : float
        Level a later hit must cross (re-arming at ``second_level -
        hysteresis``).
    hysteresis : float
        Width of the re-arm band, > 0.

    Returns
    -------
    numpy.ndarray of float, shape (n_later,)
        Where each later hit crosses `second_level`, in samples from
        ``post[0]``, interpolated linearly.
    """
    ended = np.flatnonzero(post <= level - hysteresis)
    if ended.size == 0:
        return np.empty(0)
    start = int(ended[0])
    # Start as fired: a second hit must re-arm below its own band first.
    crossings, _ = schmitt_crossings(post[start:], second_level, second_level - hysteresis, _HIGH)
    return np.array(
        [c - 1 + _fraction(float(post[c - 1]), float(post[c]), second_level) for c in crossings + start],
        dtype=float,
    )


def find_hits(
    x: np.ndarray,
    sample_rate: float,
    trigger_index: int,
    level: float,
    hysteresis: float,
    slope: Literal["rising", "falling"] = "rising",
    double_hit_level: float | None = None,
    window: float | None = None,
) -> tuple[float, ...]:
    """Times of every hit in a triggered record, the double-hit check of a finite record.

    For records a hardware trigger cut (a DAQmx reference trigger), where no
    `LevelDetector` watched the stream.

    Parameters
    ----------
    x : numpy.ndarray, shape (n_samples,)
        The trigger channel's samples (e.g. the force, N).
    sample_rate : float
        Hz.
    trigger_index : int
        Index of the trigger sample (the first at or past the level).
    level, hysteresis, slope, double_hit_level, window
        As for `LevelDetector` (`window` is its ``double_hit_window``).

    Returns
    -------
    tuple of float
        Crossing time of each hit relative to the first, s; the first is 0.

    Raises
    ------
    DriverError
        When `trigger_index` is outside the record or a setting is invalid.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or not 0 <= trigger_index < x.size:
        raise DriverError(f"double-hit check: trigger index {trigger_index} outside the {x.shape} record")
    if not (hysteresis > 0 and sample_rate > 0) or slope not in ("rising", "falling"):
        raise DriverError("double-hit check: hysteresis and sample rate must be positive, slope rising or falling")
    sign = 1.0 if slope == "rising" else -1.0
    y = sign * x
    first = float(trigger_index)
    if trigger_index > 0:
        first = trigger_index - 1 + _fraction(float(y[trigger_index - 1]), float(y[trigger_index]), sign * level)
    post = y[trigger_index:]
    if window is not None:
        post = post[: int(math.ceil(window * sample_rate)) + 1]
    second = sign * (level if double_hit_level is None else double_hit_level)
    later = later_crossings(post, sign * level, second, hysteresis)
    return (0.0, *(float((trigger_index + c - first) / sample_rate) for c in later))


class LevelDetector:
    """A level trigger over a stream of sample blocks.

    Parameters
    ----------
    n_channels : int
        Rows of every block.
    channel : int
        Row watched for the trigger.
    level : float
        Trigger level, in the channel's unit.
    hysteresis : float
        Width of the re-arm band, > 0, same unit: a rising trigger re-arms
        when the signal is at or below ``level - hysteresis`` (above
        ``level + hysteresis`` for a falling one).
    sample_rate : float
        Samples per second, Hz.
    pretrigger : int
        Samples kept before the trigger sample. The detector only fires once
        that many samples have been seen, so every capture is full length.
    posttrigger : int
        Samples from the trigger sample on (at least 1).
    slope : {"rising", "falling"}
        Direction of the crossing.
    double_hit_level : float or None
        Level a later hit must cross to count as a second hit (same slope and
        hysteresis); None: `level`.
    double_hit_window : float or None
        Seconds after the trigger searched for a second hit; None: the whole
        post-trigger record.

    Raises
    ------
    DriverError
        On settings that cannot describe a trigger.
    """

    # The stream's counters, set by `reset` (which reads `_seen` when a stream goes on).
    _offset: int
    _seen: int

    def __init__(
        self,
        n_channels: int,
        channel: int,
        level: float,
        hysteresis: float,
        sample_rate: float,
        pretrigger: int,
        posttrigger: int,
        slope: Literal["rising", "falling"] = "rising",
        double_hit_level: float | None = None,
        double_hit_window: float | None = None,
    ) -> None:
        if n_channels < 1 or not 0 <= channel < n_channels:
            raise DriverError(f"software trigger: channel {channel} is not one of the {n_channels} channels")
        if not (math.isfinite(level) and math.isfinite(hysteresis) and hysteresis > 0):
            raise DriverError(
                f"software trigger: level must be finite and hysteresis positive, got {level} and {hysteresis}"
            )
        if not (math.isfinite(sample_rate) and sample_rate > 0):
            raise DriverError(f"software trigger: sample rate must be positive, got {sample_rate}")
        if pretrigger < 0 or posttrigger < 1:
            raise DriverError(
                f"software trigger: need pretrigger >= 0 and posttrigger >= 1 samples, got {pretrigger}, {posttrigger}"
            )
        if slope not in ("rising", "falling"):
            raise DriverError(f"software trigger: slope must be 'rising' or 'falling', got {slope!r}")
        if double_hit_window is not None and not double_hit_window > 0:
            raise DriverError(f"software trigger: double_hit_window must be positive, got {double_hit_window}")
        self.n_channels = n_channels
        self.channel = channel
        self.sample_rate = float(sample_rate)
        self.pretrigger = pretrigger
        self.posttrigger = posttrigger
        # A falling trigger is a rising one on the negated signal.
        self._sign = 1.0 if slope == "rising" else -1.0
        self.level = float(level)
        self.hysteresis = float(hysteresis)
        self.double_hit_level = float(level if double_hit_level is None else double_hit_level)
        self.double_hit_window = double_hit_window
        self._ring = np.zeros((n_channels, pretrigger))
        self.reset()

    def reset(self, new_stream: bool = True) -> None:
        """Drop the capture and wait for a new trigger (re-arming needs a pass below the band).

        Parameters
        ----------
        new_stream : bool
            True: the next block starts a new stream (times restart at 0).
            False: the same stream goes on, so trigger times stay on its clock.
        """
        if new_stream:
            self._offset = 0  # samples of the stream fed before the last reset
        else:
            self._offset += self._seen
        self._state = _HIGH  # a signal that starts past the level must first come back
        self._seen = 0  # samples fed since the last reset
        self._ring_fill = 0
        self._last = 0.0  # last watched sample before the current block (signed)
        self._trigger_sample: int | None = None
        self._trigger_time = 0.0
        self._post = np.empty((self.n_channels, self.posttrigger))
        self._post_fill = 0
        self._pre = np.empty((self.n_channels, 0))
        self._capture: Capture | None = None

    @property
    def triggered(self) -> bool:
        """True once the level was crossed."""
        return self._trigger_sample is not None

    @property
    def complete(self) -> bool:
        """True once every post-trigger sample is in."""
        return self._capture is not None

    @property
    def samples_seen(self) -> int:
        """Samples per channel fed since the last reset."""
        return self._seen

    def feed(self, block: np.ndarray) -> bool:
        """Process the next block of the stream.

        Parameters
        ----------
        block : numpy.ndarray, shape (n_channels, n_block)
            The next samples of every channel.

        Returns
        -------
        bool
            True when the capture is complete (see `capture`); the samples
            after it are ignored.

        Raises
        ------
        DriverError
            When the block is not ``(n_channels, n_block)`` or holds NaN or
            infinite samples (a wrong channel count is never zero-filled).
        """
        block = np.asarray(block, dtype=float)
        if block.ndim != 2 or block.shape[0] != self.n_channels:
            raise DriverError(
                f"software trigger: stream block has shape {block.shape}, expected ({self.n_channels}, n_samples); "
                "check that the stream delivers every configured channel"
            )
        if not np.all(np.isfinite(block)):
            raise DriverError("software trigger: stream block holds NaN or infinite samples; check the DAQ")
        if self.complete or block.shape[1] == 0:
            return self.complete
        start: int | None
        if self.triggered:
            start = 0
            self._seen += block.shape[1]
        else:
            start = self._detect(block)  # counts the block's samples itself
            if start is None:
                return False
        self._collect(block[:, start:])
        return self.complete

    def capture(self) -> Capture:
        """The samples around the trigger and the hits in them.

        Returns
        -------
        Capture
            The completed capture (the same object on every call).

        Raises
        ------
        DriverError
            When the capture is not complete yet.
        """
        if self._capture is None:
            raise DriverError("software trigger: no complete capture yet; feed more samples")
        return self._capture

    # -- steps ---------------------------------------------------------------
    def _detect(self, block: np.ndarray) -> int | None:
        """Look for the trigger in `block`; return the index of the trigger sample, or None."""
        x = self._sign * block[self.channel]
        level = self._sign * self.level
        rearm = level - self.hysteresis
        crossings, state = schmitt_crossings(x, level, rearm, self._state)
        # Only a trigger with a full pretrigger history counts.
        crossings = crossings[self._seen + crossings >= self.pretrigger]
        if crossings.size == 0:
            self._state = state
            self._push(block)
            self._last = float(x[-1])
            self._seen += block.shape[1]
            return None
        k = int(crossings[0])
        before = float(x[k - 1]) if k > 0 else self._last
        self._trigger_sample = self._seen + k  # since the last reset
        self._trigger_time = (
            self._offset + self._seen + k - 1 + _fraction(before, float(x[k]), level)
        ) / self.sample_rate
        # The pretrigger: the end of the ring buffer, then the block up to k.
        from_block = min(k, self.pretrigger)
        self._pre = np.concatenate((self._ring_tail(self.pretrigger - from_block), block[:, k - from_block:k]), axis=1)
        self._seen += block.shape[1]
        return k

    def _collect(self, samples: np.ndarray) -> None:
        take = min(samples.shape[1], self.posttrigger - self._post_fill)
        self._post[:, self._post_fill:self._post_fill + take] = samples[:, :take]
        self._post_fill += take
        if self._post_fill == self.posttrigger:
            data = np.concatenate((self._pre, self._post), axis=1)
            self._capture = Capture(
                data=data,
                trigger_index=self.pretrigger,
                trigger_time=self._trigger_time,
                hit_times=self._hits(data),
            )

    def _hits(self, data: np.ndarray) -> tuple[float, ...]:
        """Crossing times of every hit in the post-trigger record, relative to the trigger, s."""
        post = self._sign * data[self.channel, self.pretrigger:]
        if self.double_hit_window is not None:
            post = post[: int(math.ceil(self.double_hit_window * self.sample_rate)) + 1]
        later = later_crossings(
            post, self._sign * self.level, self._sign * self.double_hit_level, self.hysteresis
        )
        # Time of the trigger sample relative to the interpolated trigger time.
        origin = (self._offset + (self._trigger_sample or 0)) / self.sample_rate - self._trigger_time
        return (0.0, *(float(origin + c / self.sample_rate) for c in later))

    def _push(self, block: np.ndarray) -> None:
        """Keep the last `pretrigger` samples in the ring buffer."""
        if self.pretrigger == 0:
            return
        n = min(block.shape[1], self.pretrigger)
        end = self._ring_fill % self.pretrigger
        positions = (end + np.arange(n)) % self.pretrigger
        self._ring[:, positions] = block[:, block.shape[1] - n:]
        self._ring_fill += n

    def _ring_tail(self, n: int) -> np.ndarray:
        """The last `n` samples pushed, oldest first, shape (n_channels, n)."""
        if n == 0:
            return np.empty((self.n_channels, 0))
        end = self._ring_fill % self.pretrigger
        positions = (end - n + np.arange(n)) % self.pretrigger
        return self._ring[:, positions]


def _fraction(before: float, after: float, level: float) -> float:
    """Where between two samples (0..1) the straight line through them meets `level`."""
    step = after - before
    if step <= 0:
        return 1.0
    return float(min(max((level - before) / step, 0.0), 1.0))
