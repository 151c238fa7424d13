"""The one registry that picks a backend by the ``backend:`` key of a config section.

A backend is registered under a role (``camera``, ``daq``, ``trigger``) and a
name, with a factory ``factory(settings, shared) -> device``. ``shared`` is a
dict handed to every factory of one test, so backends that must share one
object (the virtual lab's camera, DAQ and trigger) can find it there.

Factories may be given as ``"module:attribute"`` strings and are imported
only when used, so that vendor libraries load only with their backend.
Adding a backend is adding one module and one `register` call.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

from fullfield.drivers.errors import ArgumentError, ConfigError, DriverError

__all__ = ["Factory", "ROLES", "backends", "create", "register"]

ROLES = ("camera", "daq", "trigger")
Factory = Callable[[Mapping[str, Any], dict], Any]
_REGISTRY: dict[str, dict[str, Factory | str]] = {role: {} for role in ROLES}


def register(role: str, name: str, factory: Factory | str) -> None:
    """Register `factory` as backend `name` of `role`.

    Parameters
    ----------
    role : str
        One of `ROLES`.
    name : str
        The value of ``backend:`` in the config section that selects it.
    factory : callable or str
        ``factory(settings, shared)`` returning a device, or its
        ``"module:attribute"`` path, imported when first used.
    """
    if role not in ROLES:
        raise ArgumentError(f"unknown device role {role!r}; roles: {', '.join(ROLES)}")
    _REGISTRY[role][name] = factory


def backends(role: str) -> list[str]:
    """Names of the backends registered for `role`, sorted.

    Parameters
    ----------
    role : str
        One of `ROLES` (``"camera"``, ``"daq"``, ``"trigger"``).

    Returns
    -------
    list of str
        The backend names (``backend:`` values), sorted alphabetically.
    """
    return sorted(_REGISTRY[role])


def create(role: str, section: Mapping[str, Any], shared: dict | None = None) -> Any:
    """Make the device that `section` asks for.

    Parameters
    ----------
    role : str
        One of `ROLES`, also the section's name in messages.
    section : mapping
        The config section; its ``backend`` key names the backend, the other
        keys are the backend's settings.
    shared : dict, optional
        Objects shared by the devices of one test.

    Returns
    -------
    Camera, DAQ or Trigger
        The new (unconfigured) device the backend's factory made from the section's
        other keys and `shared` (a new empty dict when None).

    Raises
    ------
    ConfigError
        When ``backend`` is missing or names no registered backend.
    DriverError
        When the backend's module cannot be imported.
    """
    if role not in _REGISTRY:
        raise ConfigError(f"unknown device section {role!r}; sections: {', '.join(ROLES)}")
    name = section.get("backend")
    if name is None:
        raise ConfigError(f"section {role!r} has no 'backend' key; backends: {', '.join(backends(role))}")
    factory = _REGISTRY[role].get(name)
    if factory is None:
        raise ConfigError(
            f"section {role!r}: unknown backend {name!r}; valid backends: {', '.join(backends(role))}"
        )
    if isinstance(factory, str):
        module_name, _, attribute = factory.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), attribute)
        except ImportError as exc:
            raise DriverError(f"backend {name!r} of {role!r} cannot be loaded: {exc}") from exc
        _REGISTRY[role][name] = factory
    settings = {k: v for k, v in section.items() if k != "backend"}
    return factory(settings, shared if shared is not None else {})
