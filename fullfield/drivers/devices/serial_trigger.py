"""Serial trigger box: the ``serial`` backend of the ``trigger`` role.

A trigger box is a small board (Arduino class) on a serial line: when armed,
it watches the hammer (or a switch), drives the TTL trigger inputs of the
camera and the DAQ on the first hit, and reports every hit with a timestamp
of its microsecond clock. The line protocol is in
``docs/trigger_box_protocol.md``; in short, host to box ``ID?``, ``ARM``,
``DISARM``, ``FIRE``, ``STATUS?``, box to host ``ID ...``, ``OK ...``,
``STATUS ...``, ``HIT <microseconds>`` and ``ERR <code> <text>``.

The port is opened with `serial.serial_for_url`, so ``COM5``,
``/dev/ttyACM0``, ``socket://host:port`` (a box behind a serial-to-network
bridge, or a test double), pyserial's other URLs and ``triggerbox://``, a
simulated box (`drivers.devices.serial_sim.protocol_triggerbox`, e.g.
``triggerbox://?hit_after=0.2``), all work. No reply
within the timeout, no hit within `wait`'s timeout, an ``ERR`` line and a
lost device (unplugged, socket closed) are `DriverError`.

pyserial is imported inside this module only. A config section::

    trigger:
      backend: serial
      url: /dev/ttyACM0
      baudrate: 115200
      double_hit_window: 0.05   # s after the first hit to listen for more
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fullfield.drivers.config import from_mapping
from fullfield.drivers.errors import ConfigError, DriverError
from fullfield.drivers.devices.protocols import Device
from fullfield.drivers.records import TriggerEvent

__all__ = [
    "CLOCK_WRAP_US", "MAX_LINE", "POLL_S", "PROTOCOL_MAJOR", "SIMULATED_URLS", "SerialTrigger",
    "SerialTriggerSettings", "factory",
]

PROTOCOL_MAJOR = "1"
CLOCK_WRAP_US = 2**32  # the box's microsecond counter is an unsigned 32-bit integer
POLL_S = 0.02  # port read timeout: how often a blocked read looks at the deadline
MAX_LINE = 256  # bytes; longer lines are garbage, not protocol
SIMULATED_URLS = "fullfield.drivers.devices.serial_sim"  # package of the triggerbox:// handler


@dataclass
class SerialTriggerSettings:
    """The ``trigger`` section of the ``serial`` backend.

    Parameters
    ----------
    url : str
        Port name or pyserial URL: ``"COM5"``, ``"/dev/ttyACM0"``,
        ``"socket://127.0.0.1:7000"``.
    baudrate : int
        Line speed, baud (8N1).
    reply_timeout : float
        Seconds the box has to answer a command.
    boot_timeout : float
        Seconds allowed for the box to answer ``ID?`` after the port opens
        (opening resets an Arduino, which then boots for 1 to 2 s).
    double_hit_window : float
        Seconds after the first hit during which further hits are collected
        (0: do not wait for them).
    expect_id : str or None
        Text the box's identity must start with (e.g. its name), or None.
    """

    url: str
    baudrate: int = 115200
    reply_timeout: float = 1.0
    boot_timeout: float = 3.0
    double_hit_window: float = 0.05
    expect_id: str | None = None

    def __post_init__(self) -> None:
        if not self.url:
            raise ConfigError("section 'trigger': url is empty; give the port (COM5, /dev/ttyACM0) or a URL")
        for key in ("reply_timeout", "boot_timeout"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"section 'trigger': {key} must be positive, got {value}")
        if not (math.isfinite(self.double_hit_window) and self.double_hit_window >= 0):
            raise ConfigError(f"section 'trigger': double_hit_window must be >= 0, got {self.double_hit_window}")
        if self.baudrate <= 0:
            raise ConfigError(f"section 'trigger': baudrate must be positive, got {self.baudrate}")


class SerialTrigger(Device):
    """The host side of the trigger box protocol.

    Parameters
    ----------
    settings : mapping, optional
        Default settings (see `SerialTriggerSettings`), applied by
        `configure`; keys given to `configure` override them.

    Attributes
    ----------
    identity : str
        What the box answered to ``ID?``.
    """

    def __init__(self, settings: Mapping[str, Any] | None = None) -> None:
        super().__init__("serial trigger box")
        self._defaults = dict(settings or {})
        self.settings: SerialTriggerSettings | None = None
        self.identity = ""
        self._port: Any = None
        self._buffer = b""
        self._hits: list[int] = []  # box timestamps, us, of the hits since arming

    # -- life cycle -------------------------------------------------------
    def _configure(self, settings: dict[str, Any]) -> None:
        config = from_mapping(SerialTriggerSettings, {**self._defaults, **settings}, "trigger")
        if self._port is not None and self.settings is not None and self.settings.url != config.url:
            self._close_port()
        self.settings = config
        self.name = f"serial trigger box at {config.url}"
        if self._port is None:
            self._open(config)
            try:
                self._handshake(config)
            except DriverError:
                self._close_port()  # not our box, or not answering: free the port for the user
                raise
        self._command("DISARM", "OK IDLE")

    def _arm(self) -> None:
        self._hits = []
        self._command("ARM", "OK ARMED")

    def _wait(self, timeout: float) -> None:
        config = self.settings
        assert config is not None
        deadline = time.monotonic() + timeout
        while not self._hits:
            line = self._readline(deadline)
            if line is None:
                raise DriverError(
                    f"{self.name}: no hit within {timeout:g} s; check that the hammer (or switch) is wired "
                    "to the box's input and hit the structure"
                )
            self._handle_async(line, expecting="HIT")
        # Later hits of the same test: a bounce of the hammer.
        window_end = time.monotonic() + config.double_hit_window
        while config.double_hit_window > 0:
            line = self._readline(window_end)
            if line is None:
                break
            self._handle_async(line, expecting="HIT")

    def _read(self) -> TriggerEvent:
        first = self._hits[0]
        # Offsets modulo the counter's wrap, so a hit just after it wraps is still later.
        offsets = tuple(((t - first) % CLOCK_WRAP_US) * 1e-6 for t in self._hits)
        return TriggerEvent(
            time=first * 1e-6,
            source="serial",
            level=None,
            double_hit=len(offsets) > 1,
            hit_times=offsets,
        )

    def _close(self) -> None:
        if self._port is None:
            return
        try:
            # Leave the box idle so a stray hit does not trigger the next user.
            self._command("DISARM", "OK IDLE")
        except DriverError:
            pass  # closing anyway: the box may be gone, which is why we close
        finally:
            self._close_port()

    # -- commands the protocol offers beyond the life cycle ------------------------------
    def fire(self) -> None:
        """Make the armed box fire now, as if hit (a dry run, or a test without a hammer).

        The box drives its outputs and reports a ``HIT``, which `wait` sees.
        """
        self._require({"armed"}, "fire", hint="call arm() first")
        self._command("FIRE", "OK FIRED")

    def status(self) -> str:
        """Ask the box for its state (``STATUS?``).

        Returns
        -------
        str
            The reply after ``STATUS``: ``"IDLE"``, ``"ARMED"`` or ``"FIRED"``, and whatever
            the firmware adds after it.

        Raises
        ------
        DriverError
            Before `configure`, or without a valid reply in time.
        """
        self._require({"configured", "armed", "triggered", "read"}, "ask the status", hint="call configure() first")
        return self._command("STATUS?", "STATUS")[len("STATUS"):].strip()

    # -- transport --------------------------------------------------------------------
    def _open(self, config: SerialTriggerSettings) -> None:
        try:
            import serial
        except ImportError as exc:
            raise DriverError(f"the serial trigger backend needs pyserial: pip install pyserial ({exc})") from exc
        if SIMULATED_URLS not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append(SIMULATED_URLS)  # makes triggerbox:// known
        try:
            self._port = serial.serial_for_url(config.url, baudrate=config.baudrate, timeout=POLL_S,
                                               write_timeout=config.reply_timeout)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DriverError(
                f"{self.name}: cannot open the port ({exc}); check the port name or URL, that the box is "
                "plugged in and that no other program holds the port"
            ) from exc
        self._buffer = b""

    def _handshake(self, config: SerialTriggerSettings) -> None:
        """Ask ``ID?`` until the box answers, while it boots after the port opened."""
        deadline = time.monotonic() + config.boot_timeout
        while True:
            self._write("ID?")
            ask_again = min(deadline, time.monotonic() + 0.25)
            while (line := self._readline(ask_again)) is not None:
                if line.startswith("ID "):
                    self._check_identity(line[3:].strip(), config)
                    return
                # Anything else while booting (bootloader noise, a half line) is dropped.
            if time.monotonic() >= deadline:
                raise DriverError(
                    f"{self.name}: no answer to ID? within {config.boot_timeout:g} s; check the port, the "
                    f"baud rate ({config.baudrate}) and that the box runs the trigger-box firmware"
                )

    def _check_identity(self, identity: str, config: SerialTriggerSettings) -> None:
        self.identity = identity
        words = identity.split()
        protocol = words[-1] if words else ""
        if protocol != f"P{PROTOCOL_MAJOR}" and not protocol.startswith(f"P{PROTOCOL_MAJOR}."):
            raise DriverError(
                f"{self.name}: the box speaks protocol {protocol or 'unknown'!r}, this driver speaks "
                f"P{PROTOCOL_MAJOR}; update the box's firmware or fullfield"
            )
        if config.expect_id is not None and not identity.startswith(config.expect_id):
            raise DriverError(f"{self.name}: the box is {identity!r}, expected {config.expect_id!r}; check the port")

    def _command(self, command: str, reply: str) -> str:
        """Send `command` and return the box's reply line, which must start with `reply`."""
        config = self.settings
        assert config is not None
        self._write(command)
        deadline = time.monotonic() + config.reply_timeout
        while True:
            line = self._readline(deadline)
            if line is None:
                raise DriverError(
                    f"{self.name}: no reply to {command} within {config.reply_timeout:g} s; check the cable "
                    "and that the box runs the trigger-box firmware"
                )
            if line.startswith("HIT ") or line.startswith("ERR "):
                self._handle_async(line, expecting=command)
                continue
            if line.startswith(reply):
                return line
            raise DriverError(f"{self.name}: unexpected reply {line!r} to {command} (expected {reply!r} ...)")

    def _handle_async(self, line: str, expecting: str) -> None:
        """A line that may come at any time: a hit, or an error report."""
        if line.startswith("HIT "):
            try:
                stamp = int(line[4:].split()[0])
            except (ValueError, IndexError):
                raise DriverError(f"{self.name}: malformed hit report {line!r}") from None
            if not 0 <= stamp < CLOCK_WRAP_US:
                raise DriverError(f"{self.name}: hit timestamp {stamp} outside the box's 32-bit clock")
            self._hits.append(stamp)
            return
        if line.startswith("ERR "):
            parts = line[4:].split(maxsplit=1)
            code, text = (parts + ["", ""])[:2]
            raise DriverError(f"{self.name}: the box reports error {code} ({text}) while {expecting}")
        raise DriverError(f"{self.name}: unexpected line {line!r} while waiting for {expecting}")

    def _write(self, command: str) -> None:
        import serial

        self._require_port()
        try:
            self._port.write(command.encode("ascii") + b"\n")
            self._port.flush()
        except (serial.SerialException, OSError) as exc:
            raise self._lost(exc) from exc

    def _readline(self, deadline: float) -> str | None:
        """Next complete line (without its end of line), or None at `deadline`."""
        import serial

        self._require_port()
        while True:
            end = self._buffer.find(b"\n")
            if end >= 0:
                raw, self._buffer = self._buffer[:end], self._buffer[end + 1:]
                try:
                    line = raw.decode("ascii").strip()
                except UnicodeDecodeError:
                    continue  # line noise (e.g. at boot): not a protocol line
                if line:
                    return line
                continue
            if len(self._buffer) > MAX_LINE:
                self._buffer = b""  # garbage without an end of line
            if time.monotonic() >= deadline:
                return None
            try:
                self._buffer += self._port.read_until(b"\n", MAX_LINE)
            except (serial.SerialException, OSError) as exc:
                raise self._lost(exc) from exc

    def _require_port(self) -> None:
        if self._port is None:
            raise DriverError(f"{self.name}: the link to the box was lost; close this trigger and open it again")

    def _lost(self, exc: Exception) -> DriverError:
        self._close_port()  # the link is dead: do not talk to it again, even on close
        return DriverError(
            f"{self.name}: lost the box ({exc}); check the USB cable or network link and the box's power"
        )

    def _close_port(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except OSError:
                pass  # already gone; nothing left to release


def factory(settings: Mapping[str, Any], shared: dict) -> SerialTrigger:
    """Registry factory of the ``serial`` trigger backend.

    Parameters
    ----------
    settings : mapping
        The ``trigger`` section without ``backend`` (see
        `SerialTriggerSettings`), validated here; the port opens at
        ``configure()``.
    shared : dict
        Objects shared by the devices of a test (unused).

    Returns
    -------
    SerialTrigger
        Not yet configured.
    """
    from_mapping(SerialTriggerSettings, settings, "trigger")
    return SerialTrigger(settings)
