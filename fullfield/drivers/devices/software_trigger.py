"""Software level trigger: the ``software`` backend of the ``trigger`` role.

It watches one channel of a continuous DAQ stream for the hammer's hit, as
a `drivers.devices.level_detect.LevelDetector`: a crossing of ``level`` with
hysteresis (not a sample above it), a ring buffer of pretrigger samples,
and a double-hit check over the record that either flags the event
(``double_hit: flag``) or rejects the test (``double_hit: reject``).

The stream comes from the devices of the same test, through the ``shared``
dict handed to every factory (a DAQ in continuous mode, or the virtual lab):

``shared["stream"]``
    An iterable of blocks, each a numpy array ``(n_channels, n_block)`` in
    the channels' SI units, or a zero-argument callable returning one
    (called at each `arm`). Looked up at `arm`, so it may be put there
    after the trigger is made.
``shared["stream_sample_rate"]``
    Samples per second, Hz (unless the section gives ``sample_rate``).
``shared["stream_channels"]``
    Optional: the channel names (or `ChannelInfo`) of the rows, so that
    ``channel`` may be a name and the channel count is checked.

After a hit, the trigger puts its `Capture` (the samples around the hit)
in ``shared["stream_capture"]``, where a DAQ streaming in continuous mode
(``drivers.devices.nidaq`` with ``acquisition: continuous``) takes its record from.

A block with the wrong channel count is a `DriverError`, never zeros.

A config section looks like::

    trigger:
      backend: software
      channel: force
      level: 20.0          # N
      hysteresis: 5.0      # N
      pretrigger_samples: 2048
      duration: 2.0        # s, pretrigger included
      double_hit: reject
"""
from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.level_detect import Capture, LevelDetector
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import ChannelInfo, DaqRecord, TriggerEvent

__all__ = ["SoftwareTrigger", "SoftwareTriggerSettings", "factory"]


@dataclass
class SoftwareTriggerSettings:
    """The ``trigger`` section of the ``software`` backend.

    Parameters
    ----------
    channel : int or str
        Row of the stream to watch, or its name in
        ``shared["stream_channels"]``.
    level : float
        Trigger level in the channel's unit (N for the hammer).
    hysteresis : float or None
        Re-arm band below the level (above it for a falling slope), same
        unit; None: 10 % of ``|level|``.
    slope : {"rising", "falling"}
        Direction of the crossing.
    pretrigger_samples : int
        Samples kept before the trigger sample.
    n_samples : int or None
        Samples in the captured record, pretrigger included.
    duration : float or None
        Record length in s, used when `n_samples` is None (2 s if both are).
    sample_rate : float or None
        Hz; None: ``shared["stream_sample_rate"]``.
    double_hit : {"flag", "reject", "off"}
        ``flag``: report a second hit in the event; ``reject``: `wait`
        raises a `DriverError` and re-arms for the next hit; ``off``: do not
        look.
    double_hit_level : float or None
        Level a second hit must cross; None: `level`.
    double_hit_window : float or None
        Seconds after the trigger searched for a second hit; None: the whole
        record.
    """

    channel: int | str = 0
    level: float = 10.0
    hysteresis: float | None = None
    slope: Literal["rising", "falling"] = "rising"
    pretrigger_samples: int = 2048
    n_samples: int | None = None
    duration: float | None = None
    sample_rate: float | None = None
    double_hit: Literal["flag", "reject", "off"] = "flag"
    double_hit_level: float | None = None
    double_hit_window: float | None = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.level):
            raise ConfigError(f"section 'trigger': level must be finite, got {self.level}")
        if isinstance(self.channel, int) and self.channel < 0:
            raise ConfigError(f"section 'trigger': channel index must be >= 0, got {self.channel}")
        if self.hysteresis is None:
            if self.level == 0:
                raise ConfigError("section 'trigger': with level 0, give a positive 'hysteresis'")
            self.hysteresis = 0.1 * abs(self.level)
        if not (math.isfinite(self.hysteresis) and self.hysteresis > 0):
            raise ConfigError(f"section 'trigger': hysteresis must be positive, got {self.hysteresis}")
        if self.n_samples is not None and self.duration is not None:
            raise ConfigError("section 'trigger': give n_samples or duration, not both")
        if self.duration is not None and not self.duration > 0:
            raise ConfigError(f"section 'trigger': duration must be positive, got {self.duration}")
        if self.sample_rate is not None and not (math.isfinite(self.sample_rate) and self.sample_rate > 0):
            raise ConfigError(f"section 'trigger': sample_rate must be positive, got {self.sample_rate}")
        if self.pretrigger_samples < 0:
            raise ConfigError(f"section 'trigger': pretrigger_samples must be >= 0, got {self.pretrigger_samples}")
        if self.n_samples is not None and self.n_samples <= self.pretrigger_samples:
            raise ConfigError(
                f"section 'trigger': n_samples ({self.n_samples}) must exceed pretrigger_samples "
                f"({self.pretrigger_samples})"
            )
        if self.double_hit_window is not None and not self.double_hit_window > 0:
            raise ConfigError(f"section 'trigger': double_hit_window must be positive, got {self.double_hit_window}")

    def record_length(self, sample_rate: float) -> int:
        """Samples in the record, pretrigger included, at `sample_rate` Hz.

        Parameters
        ----------
        sample_rate : float
            Samples per second of the stream, Hz; converts `duration` (2 s
            when None) to samples. Unused when `n_samples` is given.

        Returns
        -------
        int
            `n_samples` when given, else ``round(duration * sample_rate)``.
        """
        if self.n_samples is not None:
            return self.n_samples
        return int(round((2.0 if self.duration is None else self.duration) * sample_rate))


class SoftwareTrigger(Device):
    """A level trigger over a continuous stream of DAQ blocks.

    Parameters
    ----------
    settings : mapping, optional
        Default settings (see `SoftwareTriggerSettings`), applied by
        `configure`; keys given to `configure` override them.
    shared : dict, optional
        Where the stream is found (see the module's docstring).
    """

    def __init__(self, settings: Mapping[str, Any] | None = None, shared: dict | None = None) -> None:
        super().__init__("software trigger")
        self._defaults = dict(settings or {})
        self.shared = shared if shared is not None else {}
        self.settings: SoftwareTriggerSettings | None = None
        self._detector: LevelDetector | None = None
        self._blocks: Iterator[Any] | None = None
        self._channel_name = ""
        self._index = 0  # row of the watched channel, set at arm
        self._n_channels: int | None = None

    @property
    def capture(self) -> Capture:
        """The samples around the last trigger (after `wait`)."""
        if self._detector is None:
            raise DriverError(f"{self.name}: nothing captured; configure, arm and wait first")
        return self._detector.capture()

    @property
    def sample_rate(self) -> float:
        """Samples per second of the stream, Hz."""
        assert self.settings is not None
        rate = self.settings.sample_rate or self.shared.get("stream_sample_rate")
        if rate is None:
            raise DriverError(
                f"{self.name}: the stream's sample rate is unknown; set 'sample_rate' in the trigger section "
                "or provide shared['stream_sample_rate']"
            )
        return float(rate)

    def daq_record(self, channels: tuple[ChannelInfo, ...]) -> DaqRecord:
        """The captured samples as a `DaqRecord`, with `channels` describing the rows.

        Parameters
        ----------
        channels : tuple of ChannelInfo, length n_channels
            Metadata of each row of the stream, in row order (the samples are
            already in their SI units).

        Returns
        -------
        DaqRecord
            The capture's samples ``(n_channels, n_samples)`` at `sample_rate` Hz, with its
            ``trigger_index``.
        """
        capture = self.capture
        return DaqRecord(capture.data, self.sample_rate, channels, trigger_index=capture.trigger_index)

    # -- life cycle -------------------------------------------------------
    def _configure(self, settings: dict[str, Any]) -> None:
        self.settings = from_mapping(SoftwareTriggerSettings, {**self._defaults, **settings}, "trigger")
        self._detector = None

    def _arm(self) -> None:
        config = self.settings
        assert config is not None
        source = self.shared.get("stream")
        if source is None:
            raise DriverError(
                f"{self.name}: no stream to watch; the software trigger needs a DAQ in continuous mode "
                "(or the virtual lab) that provides shared['stream']"
            )
        self.shared.pop("stream_capture", None)
        blocks = source() if callable(source) else source
        try:
            self._blocks = iter(blocks)
        except TypeError as exc:
            raise DriverError(f"{self.name}: shared['stream'] is not an iterable of blocks ({exc})") from exc
        names = [getattr(c, "name", c) for c in self.shared.get("stream_channels", ())]
        self._n_channels = len(names) or None
        if isinstance(config.channel, str):
            if config.channel not in names:
                raise DriverError(
                    f"{self.name}: channel {config.channel!r} is not in the stream; "
                    f"stream channels: {', '.join(map(str, names)) or 'none named'}"
                )
            index = names.index(config.channel)
        else:
            index = config.channel
        self._channel_name = str(names[index]) if index < len(names) else f"row{index}"
        self._index = index
        self._detector = None  # built from the first block when the channel count is not known
        if self._n_channels is not None:
            self._detector = self._make_detector(self._n_channels)

    def _wait(self, timeout: float) -> None:
        config = self.settings
        assert config is not None and self._blocks is not None
        rate = self.sample_rate
        record_s = config.record_length(rate) / rate
        wall_deadline = time.monotonic() + timeout + record_s
        start_sample = self._detector.samples_seen if self._detector is not None else 0
        while True:
            try:
                block = next(self._blocks)
            except StopIteration:
                where = "the record was complete" if self._detector and self._detector.triggered else "a trigger"
                raise DriverError(f"{self.name}: the stream ended before {where}; check the DAQ stream") from None
            block = np.asarray(block, dtype=float)
            if self._detector is None:
                if block.ndim != 2:
                    raise DriverError(
                        f"{self.name}: stream block has shape {block.shape}, expected (n_channels, n_samples)"
                    )
                self._detector = self._make_detector(block.shape[0])
            detector = self._detector
            if detector.feed(block):
                break
            if not detector.triggered and (detector.samples_seen - start_sample) / rate > timeout:
                raise DriverError(
                    f"{self.name}: no crossing of {config.level:g} on channel {self._channel_name!r} within "
                    f"{timeout:g} s of stream; check the level, slope and channel, and hit the structure"
                )
            if time.monotonic() > wall_deadline:
                raise DriverError(
                    f"{self.name}: timed out after {timeout:g} s waiting for the stream; check the DAQ stream"
                )
        capture = self._detector.capture()
        if config.double_hit == "reject" and capture.double_hit:
            second_ms = 1e3 * capture.hit_times[1]
            self._detector.reset(new_stream=False)  # a later wait() looks for the next clean hit
            raise DriverError(
                f"{self.name}: double hit, a second hit {second_ms:.1f} ms after the first on channel "
                f"{self._channel_name!r}; the test is rejected: let the structure settle and hit again "
                "(or set double_hit: flag)"
            )
        # A DAQ streaming in continuous mode takes its record from here.
        self.shared["stream_capture"] = capture

    def _read(self) -> TriggerEvent:
        config = self.settings
        assert config is not None
        capture = self.capture
        hits = capture.hit_times if config.double_hit != "off" else (0.0,)
        return TriggerEvent(
            time=capture.trigger_time,
            source=f"software:{self._channel_name}",
            level=config.level,
            double_hit=len(hits) > 1,
            hit_times=hits,
        )

    def _close(self) -> None:
        self._blocks = None

    def _make_detector(self, n_channels: int) -> LevelDetector:
        config = self.settings
        assert config is not None and config.hysteresis is not None
        if not 0 <= self._index < n_channels:
            raise DriverError(
                f"{self.name}: channel {config.channel!r} is not one of the stream's {n_channels} channels"
            )
        rate = self.sample_rate
        length = config.record_length(rate)
        if length <= config.pretrigger_samples:
            raise DriverError(
                f"{self.name}: the {length}-sample record leaves nothing after the "
                f"{config.pretrigger_samples} pretrigger samples; lengthen duration"
            )
        return LevelDetector(
            n_channels=n_channels,
            channel=self._index,
            level=config.level,
            hysteresis=config.hysteresis,
            sample_rate=rate,
            pretrigger=config.pretrigger_samples,
            posttrigger=length - config.pretrigger_samples,
            slope=config.slope,
            double_hit_level=config.double_hit_level,
            double_hit_window=config.double_hit_window,
        )


def factory(settings: Mapping[str, Any], shared: dict) -> SoftwareTrigger:
    """Registry factory of the ``software`` trigger backend.

    Parameters
    ----------
    settings : mapping
        The ``trigger`` section without ``backend`` (see
        `SoftwareTriggerSettings`), validated here.
    shared : dict
        Objects shared by the devices of a test; the stream is looked up in
        it at `arm`.

    Returns
    -------
    SoftwareTrigger
        Not yet configured: ``configure()`` applies `settings`.
    """
    from_mapping(SoftwareTriggerSettings, settings, "trigger")
    return SoftwareTrigger(settings, shared)
