"""A simulated trigger box behind the pyserial URL ``triggerbox://``.

``serial.serial_for_url("triggerbox://?hit_after=0.2&bounce_after=0.012")``
opens a port whose other end is `TriggerBoxFirmware`, the box of
``docs/trigger_box_protocol.md`` in software: it answers ``ID?``, ``ARM``,
``DISARM``, ``FIRE`` and ``STATUS?``, and a simulated hammer hits
``hit_after`` seconds after ``ARM`` (and bounces ``bounce_after`` seconds
later). So the ``serial`` trigger backend runs without a box, in demos and
in the tests of the layers above, with nothing but this process.

URL options (all optional):

``hit_after``
    Seconds from ``ARM`` to the simulated hit; absent: no hit (only ``FIRE``).
``bounce_after``
    Seconds from the hit to a second hit (a double hit); absent: none.
``clock_us``
    The box's microsecond clock when the port opens (default 0).
"""
from __future__ import annotations

import time
import urllib.parse

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

__all__ = ["CLOCK_WRAP_US", "IDENTITY", "Serial", "TriggerBoxFirmware"]

CLOCK_WRAP_US = 2**32
IDENTITY = "fullfield-triggerbox-sim 1.0 P1"


class TriggerBoxFirmware:
    """The box's side of the protocol, driven by the time it is given (no I/O).

    Parameters
    ----------
    hit_after : float or None
        Seconds from ``ARM`` to the simulated hit.
    bounce_after : float or None
        Seconds from the hit to a second one.
    clock_us : int
        Box clock at `start`, us.
    start : float
        Host time (``time.monotonic()``) at which the box's clock reads `clock_us`.
    """

    def __init__(self, hit_after: float | None = None, bounce_after: float | None = None, clock_us: int = 0,
                 start: float = 0.0) -> None:
        self.hit_after = hit_after
        self.bounce_after = bounce_after
        self.clock_us = clock_us
        self.start = start
        self.state = "IDLE"
        self._pending: list[float] = []  # host times of the hits to come

    def micros(self, now: float) -> int:
        """The box's clock at host time `now`, us (wraps at 2**32 like Arduino's micros()).

        Parameters
        ----------
        now : float
            Host time, s, on the clock of `start` (``time.monotonic()``).

        Returns
        -------
        int
            ``clock_us`` plus the time since `start`, us, modulo ``CLOCK_WRAP_US`` (2**32).
        """
        return (self.clock_us + int(round((now - self.start) * 1e6))) % CLOCK_WRAP_US

    def receive(self, line: str, now: float) -> list[str]:
        """Lines the box sends in answer to the host's `line` at time `now`.

        Parameters
        ----------
        line : str
            One command line from the host (``ID?``, ``ARM``, ``DISARM``,
            ``STATUS?``, ``FIRE``), surrounding whitespace and CR/LF ignored.
        now : float
            Host time of its arrival, s (``time.monotonic()``); ``ARM``
            schedules the simulated hits from it.

        Returns
        -------
        list of str
            The answer lines, without line ends.
        """
        command = line.strip()
        if command == "ID?":
            return [f"ID {IDENTITY}"]
        if command == "ARM":
            self.state = "ARMED"
            self._pending = []
            if self.hit_after is not None:
                self._pending.append(now + self.hit_after)
                if self.bounce_after is not None:
                    self._pending.append(now + self.hit_after + self.bounce_after)
            return ["OK ARMED"]
        if command == "DISARM":
            self.state = "IDLE"
            self._pending = []
            return ["OK IDLE"]
        if command == "STATUS?":
            return [f"STATUS {self.state}"]
        if command == "FIRE":
            if self.state != "ARMED":
                return ["ERR 2 not armed"]
            self.state = "FIRED"
            return ["OK FIRED", f"HIT {self.micros(now)}"]
        if len(command) > 64:
            return ["ERR 3 line too long"]
        return ["ERR 1 unknown command"]

    def due(self, now: float) -> list[str]:
        """``HIT`` lines of the simulated hits whose time has come by `now`.

        Parameters
        ----------
        now : float
            Host time, s (``time.monotonic()``); hits due at or before it are
            reported once and dropped from the pending list.

        Returns
        -------
        list of str
            ``"HIT <micros>"`` per due hit, in pending order (the box's clock at the hit,
            us); empty when idle or none is due. Any due hit leaves the box ``FIRED``.
        """
        if self.state == "IDLE":
            return []
        lines = [f"HIT {self.micros(t)}" for t in self._pending if t <= now]
        if lines:
            self._pending = [t for t in self._pending if t > now]
            self.state = "FIRED"
        return lines


class Serial(SerialBase):
    """A pyserial port whose far end is a `TriggerBoxFirmware`."""

    is_open: bool  # set by SerialBase.__init__ (pyserial is untyped), then by open/close

    def open(self) -> None:
        """Start the simulated box with the URL's options (pyserial's ``open``)."""
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        options = self._parse(self._port)
        self._firmware = TriggerBoxFirmware(start=time.monotonic(), **options)
        self._incoming = bytearray()  # box -> host bytes not read yet
        self._outgoing = bytearray()  # host -> box bytes of an unfinished line
        self.is_open = True

    @staticmethod
    def _parse(url: str) -> dict:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "triggerbox":
            raise SerialException(f"expected a triggerbox:// URL, got {url!r}")
        options: dict = {}
        for key, values in urllib.parse.parse_qs(parts.query, keep_blank_values=True).items():
            try:
                if key in ("hit_after", "bounce_after"):
                    options[key] = float(values[0])
                elif key == "clock_us":
                    options[key] = int(values[0])
                else:
                    raise ValueError(f"unknown option {key!r} (options: hit_after, bounce_after, clock_us)")
            except ValueError as exc:
                raise SerialException(f"{url!r}: {exc}") from exc
        return options

    def close(self) -> None:
        """Forget the box; nothing to release."""
        self.is_open = False

    def _reconfigure_port(self) -> None:
        pass  # no line settings to apply to a simulation

    def _update_dtr_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    def _collect(self) -> None:
        for line in self._firmware.due(time.monotonic()):
            self._incoming += line.encode("ascii") + b"\r\n"

    @property
    def in_waiting(self) -> int:
        """Bytes the box has sent and the host has not read."""
        if not self.is_open:
            raise PortNotOpenError()
        self._collect()
        return len(self._incoming)

    def read(self, size: int = 1) -> bytes:
        """Up to `size` bytes from the box, waiting at most the port's timeout (s) for them.

        Parameters
        ----------
        size : int
            Most bytes to return. With a timeout set, whatever the box has sent
            is returned at once (b"" after the timeout if nothing); with
            ``timeout=None`` it blocks until `size` bytes are there.

        Returns
        -------
        bytes
            At most `size` bytes, oldest first; ``b""`` when the timeout passed with none.

        Raises
        ------
        PortNotOpenError
            When the port is closed.
        """
        if not self.is_open:
            raise PortNotOpenError()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        while True:
            self._collect()
            if len(self._incoming) >= size or (self._incoming and deadline is not None):
                data = bytes(self._incoming[:size])
                del self._incoming[:size]
                return data
            if deadline is not None and time.monotonic() >= deadline:
                return b""
            time.sleep(0.0005)  # the simulated hammer comes on the host's clock

    def write(self, data: bytes) -> int:
        """Send `data` to the box, which answers each complete line at once; returns len(data).

        Parameters
        ----------
        data : bytes
            ASCII bytes to the box; each line ending in LF is a command,
            an unfinished tail is kept until its line end arrives.

        Returns
        -------
        int
            ``len(data)``: every byte is taken.

        Raises
        ------
        PortNotOpenError
            When the port is closed.
        """
        if not self.is_open:
            raise PortNotOpenError()
        self._outgoing += bytes(data)
        while b"\n" in self._outgoing:
            raw, _, rest = bytes(self._outgoing).partition(b"\n")
            self._outgoing = bytearray(rest)
            for line in self._firmware.receive(raw.decode("ascii", "replace"), time.monotonic()):
                self._incoming += line.encode("ascii") + b"\r\n"
        return len(data)

    def reset_input_buffer(self) -> None:
        """Drop what the box sent and was not read."""
        self._incoming.clear()

    def reset_output_buffer(self) -> None:
        """Drop an unfinished line to the box."""
        self._outgoing.clear()
