"""A trigger box's firmware, emulated on a loopback TCP socket for the serial backend's tests.

It speaks the protocol of ``docs/trigger_box_protocol.md`` on
``socket://127.0.0.1:PORT`` (pyserial's socket URL). It serves one
connection, listens on the loopback interface only, and its thread stops by
itself: when the host closes, after `lifetime` seconds, or when `stop` is
called. Scripted faults (boot noise, ignored commands, error replies, a
dropped link) let tests check the host's error handling.
"""
from __future__ import annotations

import socket
import threading
import time

CLOCK_WRAP_US = 2**32


class TriggerBoxEmulator:
    """One emulated box.

    Parameters
    ----------
    identity : str
        Answer to ``ID?`` (after ``ID ``).
    boot_noise : bytes
        Sent as soon as the host connects (a bootloader's output).
    booting_ids : int
        How many ``ID?`` go unanswered while the box "boots".
    hits : list of (float, int)
        After ``ARM``: (delay s, timestamp us) of each hit to report.
    errors : dict of str to str
        Command -> ``ERR`` line sent instead of the normal reply.
    silent : set of str
        Commands that get no reply.
    drop_after : str or None
        Command after whose reply the box closes the link (a lost device).
    clock_us : int
        Box clock at connection, us (for ``FIRE``'s timestamp).
    lifetime : float
        Seconds after which the thread stops whatever happens.
    """

    def __init__(self, identity: str = "fullfield-triggerbox 1.0 P1", boot_noise: bytes = b"",
                 booting_ids: int = 0, hits: list[tuple[float, int]] | None = None,
                 errors: dict[str, str] | None = None, silent: set[str] | None = None,
                 drop_after: str | None = None, clock_us: int = 0, lifetime: float = 10.0) -> None:
        self.identity = identity
        self.boot_noise = boot_noise
        self.booting_ids = booting_ids
        self.hits = list(hits or [])
        self.errors = dict(errors or {})
        self.silent = set(silent or ())
        self.drop_after = drop_after
        self.clock_us = clock_us
        self.lifetime = lifetime
        self.received: list[str] = []
        self.state = "IDLE"
        self._stop = threading.Event()
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(0.05)
        self.url = f"socket://127.0.0.1:{self._server.getsockname()[1]}"
        self._thread = threading.Thread(target=self._run, name="trigger-box-emulator", daemon=True)

    def __enter__(self) -> "TriggerBoxEmulator":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self) -> None:
        """Stop the thread and release the socket (bounded wait)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._server.close()

    # -- the firmware ---------------------------------------------------------
    def _run(self) -> None:
        end = time.monotonic() + self.lifetime
        conn = None
        while conn is None and not self._stop.is_set() and time.monotonic() < end:
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
        if conn is None:
            return
        started = time.monotonic()
        conn.settimeout(0.01)
        with conn:
            if self.boot_noise:
                conn.sendall(self.boot_noise)
            buffer = b""
            pending: list[tuple[float, int]] = []  # (when, timestamp) of hits to report
            while not self._stop.is_set() and time.monotonic() < end:
                now = time.monotonic()
                due = [p for p in pending if p[0] <= now]
                for p in due:
                    pending.remove(p)
                    conn.sendall(f"HIT {p[1]}\r\n".encode())
                    self.state = "FIRED"
                try:
                    chunk = conn.recv(256)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return  # the host closed the port
                buffer += chunk
                while b"\n" in buffer:
                    raw, buffer = buffer.split(b"\n", 1)
                    command = raw.decode("ascii", "replace").strip()
                    self.received.append(command)
                    clock = (self.clock_us + int((time.monotonic() - started) * 1e6)) % CLOCK_WRAP_US
                    reply, extra = self._reply(command, clock, pending)
                    if reply is not None:
                        conn.sendall(reply.encode() + b"\r\n")
                    for line in extra:
                        conn.sendall(line.encode() + b"\r\n")
                    if command == self.drop_after:
                        return

    def _reply(self, command: str, clock: int, pending: list) -> tuple[str | None, list[str]]:
        if command in self.silent:
            return None, []
        if command in self.errors:
            return self.errors[command], []
        if command == "ID?":
            if self.booting_ids > 0:
                self.booting_ids -= 1
                return None, []
            return f"ID {self.identity}", []
        if command == "ARM":
            self.state = "ARMED"
            pending.clear()
            now = time.monotonic()
            pending.extend((now + delay, stamp) for delay, stamp in self.hits)
            return "OK ARMED", []
        if command == "DISARM":
            self.state = "IDLE"
            pending.clear()
            return "OK IDLE", []
        if command == "STATUS?":
            return f"STATUS {self.state}", []
        if command == "FIRE":
            if self.state != "ARMED":
                return "ERR 2 not armed", []
            self.state = "FIRED"
            return "OK FIRED", [f"HIT {clock}"]
        return "ERR 1 unknown command", []
