"""The `Camera`, `DAQ` and `Trigger` protocols and their life cycle.

Every backend goes configure -> arm -> wait (with a timeout) -> read -> close,
and is a context manager that closes itself. `Device` implements the life
cycle's bookkeeping once, so that a backend only writes the ``_configure``,
``_arm``, ``_wait``, ``_read`` and ``_close`` steps and every backend refuses
calls out of order the same way.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

from fullfield.drivers.errors import DriverError
from fullfield.drivers.records import DaqRecord, TriggerEvent, VideoRecord

__all__ = ["Camera", "DAQ", "Device", "STATES", "Trigger"]

STATES = ("new", "configured", "armed", "triggered", "read", "closed")


@runtime_checkable
class Camera(Protocol):
    """A camera that records one triggered video."""

    def configure(self, settings: Mapping[str, Any] | None = None) -> None:
        """Apply `settings` to the camera; allowed before arming.

        Parameters
        ----------
        settings : mapping, optional
            Keys of the backend's config section (without ``backend``); they
            override the defaults the factory was given. None: the defaults.
        """

    def arm(self) -> None: ...

    def wait(self, timeout: float) -> None:
        """Block until the trigger has fired and the video is ready.

        Parameters
        ----------
        timeout : float
            Longest wait, s (> 0); a `DriverError` is raised when it passes.
        """

    def read(self) -> VideoRecord:
        """The video of the test; allowed once the wait has returned.

        Returns
        -------
        VideoRecord
            The triggered video (frames, fps, trigger frame).
        """
    def close(self) -> None: ...
    def __enter__(self) -> "Camera": ...
    def __exit__(self, *exc: object) -> None: ...


@runtime_checkable
class DAQ(Protocol):
    """A data-acquisition device that records one triggered block of samples."""

    def configure(self, settings: Mapping[str, Any] | None = None) -> None:
        """Apply `settings` to the DAQ; allowed before arming.

        Parameters
        ----------
        settings : mapping, optional
            Keys of the backend's config section (without ``backend``); they
            override the defaults the factory was given. None: the defaults.
        """

    def arm(self) -> None: ...

    def wait(self, timeout: float) -> None:
        """Block until the trigger has fired and the samples are ready.

        Parameters
        ----------
        timeout : float
            Longest wait, s (> 0); a `DriverError` is raised when it passes.
        """

    def read(self) -> DaqRecord:
        """The samples of the test; allowed once the wait has returned.

        Returns
        -------
        DaqRecord
            Every channel's samples around the trigger, in SI units.
        """
    def close(self) -> None: ...
    def __enter__(self) -> "DAQ": ...
    def __exit__(self, *exc: object) -> None: ...


@runtime_checkable
class Trigger(Protocol):
    """What starts the test (a hit detected on a line or a channel)."""

    def configure(self, settings: Mapping[str, Any] | None = None) -> None:
        """Apply `settings` to the trigger; allowed before arming.

        Parameters
        ----------
        settings : mapping, optional
            Keys of the backend's config section (without ``backend``); they
            override the defaults the factory was given. None: the defaults.
        """

    def arm(self) -> None: ...

    def wait(self, timeout: float) -> None:
        """Block until the trigger has fired (the event is ready).

        Parameters
        ----------
        timeout : float
            Longest wait, s (> 0); a `DriverError` is raised when it passes.
        """

    def read(self) -> TriggerEvent:
        """The trigger's event; allowed once the wait has returned.

        Returns
        -------
        TriggerEvent
            Time (s) and source of the trigger, and the hits it detected.
        """
    def close(self) -> None: ...
    def __enter__(self) -> "Trigger": ...
    def __exit__(self, *exc: object) -> None: ...


class Device:
    """Life-cycle bookkeeping shared by every backend.

    Subclasses implement ``_configure(settings)``, ``_arm()``,
    ``_wait(timeout)``, ``_read()`` and ``_close()``. The public methods
    check the order of calls and raise `DriverError` naming the device and
    what to call first.

    Parameters
    ----------
    name : str
        Human-readable name used in error messages, e.g. ``"sim camera"``.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.state = "new"

    # -- life cycle -------------------------------------------------------
    def configure(self, settings: Mapping[str, Any] | None = None) -> None:
        """Apply `settings` (or the defaults) to the device; allowed before arming.

        Parameters
        ----------
        settings : mapping, optional
            Keys of the backend's config section (without ``backend``),
            passed as a dict to ``_configure``; None: an empty dict (the
            defaults).
        """
        self._require({"new", "configured", "read"}, "configure")
        self._configure(dict(settings or {}))
        self.state = "configured"

    def arm(self) -> None:
        """Get ready for the trigger."""
        self._require({"configured", "read"}, "arm", hint="call configure() first")
        self._arm()
        self.state = "armed"

    def wait(self, timeout: float) -> None:
        """Block until the trigger has fired and the data is ready.

        Parameters
        ----------
        timeout : float
            Longest wait, s; must be > 0.

        Raises
        ------
        DriverError
            When nothing happened within `timeout` seconds.
        """
        self._require({"armed"}, "wait", hint="call arm() first")
        if not timeout > 0:
            raise DriverError(f"{self.name}: wait timeout must be positive, got {timeout}")
        self._wait(float(timeout))
        self.state = "triggered"

    def read(self) -> Any:
        """Read the record of the test; allowed after `wait` (again after a read).

        Returns
        -------
        VideoRecord, DaqRecord or TriggerEvent
            What the backend's ``_read`` gives: the protocol's type for the device's role.

        Raises
        ------
        DriverError
            When the device has not been triggered yet (call `wait` first).
        """
        self._require({"triggered", "read"}, "read", hint="call wait() first")
        record = self._read()
        self.state = "read"
        return record

    def close(self) -> None:
        """Release the device; calling it twice is harmless."""
        if self.state == "closed":
            return
        try:
            self._close()
        finally:
            self.state = "closed"

    def __enter__(self) -> "Device":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- backend steps ----------------------------------------------------
    def _configure(self, settings: dict[str, Any]) -> None:
        raise NotImplementedError  # abstract

    def _arm(self) -> None:
        pass

    def _wait(self, timeout: float) -> None:
        pass

    def _read(self) -> Any:
        raise NotImplementedError  # abstract

    def _close(self) -> None:
        pass

    def _require(self, allowed: set[str], action: str, hint: str = "") -> None:
        if self.state == "closed":
            raise DriverError(f"{self.name}: cannot {action}, the device is closed")
        if self.state not in allowed:
            extra = f"; {hint}" if hint else ""
            raise DriverError(f"{self.name}: cannot {action} while {self.state}{extra}")
