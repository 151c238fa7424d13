"""Typed, validated configuration sections read from YAML.

A section is a dataclass whose fields are its keys. `from_mapping` turns a
mapping (from ``yaml.safe_load``) into it, refusing unknown or misspelt keys
with a `ConfigError` that names the key, its section and the valid keys, and
checking every value's type against the field's annotation (nested sections,
lists and optional values included).
"""
from __future__ import annotations

import dataclasses
import difflib
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

import yaml

from drivers.errors import ArgumentError, ConfigError

__all__ = ["FieldError", "dump_yaml", "from_mapping", "load_yaml", "refuse_unknown_keys", "safe_load",
           "to_mapping"]


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that also reads YAML 1.2 floats such as ``180e9`` and ``1e-3``.

    PyYAML follows YAML 1.1, whose floats need a dot: ``E: 180e9`` would be the text "180e9"
    and a modulus refused as text. Only the float resolver is added; nothing else changes.
    """


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def safe_load(text: str) -> Any:
    """YAML `text` parsed by the safe loader, with YAML 1.2 floats (``180e9``) read as numbers.

    Parameters
    ----------
    text : str
        YAML text.

    Returns
    -------
    object
        What the text holds (mappings, lists, numbers, text; no Python objects).

    Raises
    ------
    yaml.YAMLError
        When the text is not valid YAML.
    """
    return yaml.load(text, Loader=_Loader)

T = TypeVar("T")


class FieldError(ArgumentError):
    """A section's field has a value out of its range; `from_mapping` names it with its section.

    Raised by a section dataclass's own checks, so that the same class gives a plain argument
    error when built in Python (``height must be a positive number``) and a `ConfigError`
    naming the key when read from a config (``structure.height must be a positive number``).

    Parameters
    ----------
    key : str
        The field (or ``field[i].subfield``).
    problem : str
        What is wrong with its value, as it reads after the key.
    """

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key} {problem}")
        self.key = key
        self.problem = problem


def load_yaml(text: str, source: str = "<config>") -> dict[str, Any]:
    """Parse YAML `text` into a dict (safe loader only).

    Parameters
    ----------
    text : str
        YAML text whose top level is a mapping of sections; empty text gives ``{}``.
    source : str
        Where the text comes from (a file name), used in error messages.

    Raises
    ------
    ConfigError
        When the text is not valid YAML or its top level is not a mapping.
    """
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of sections, got {type(data).__name__}")
    return data


def refuse_unknown_keys(data: Mapping[str, Any], valid: Sequence[str], where: str, prefix: str = "") -> None:
    """Refuse the first key of `data` that is not in `valid`, with a close match where there is one.

    Parameters
    ----------
    data : mapping
        The keys given.
    valid : sequence of str
        The keys allowed.
    where : str
        Where the keys are, for the message (``"section 'analysis.dic'"``, ``"channels[1]"``).
    prefix : str
        Put before the message (a file name and ``": "``).

    Raises
    ------
    ConfigError
        ``unknown key 'rowz' in section 'analysis.dic' (did you mean 'rows'?); valid keys: ...``.
    """
    for key in data:
        if key not in valid:
            close = difflib.get_close_matches(str(key), list(valid), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"{prefix}unknown key {key!r} in {where}{hint}; valid keys: {', '.join(valid)}")


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, section: str) -> T:
    """Build the dataclass `cls` from `data`, validating keys and types.

    Parameters
    ----------
    cls : dataclass type
        The section's schema; fields with defaults are optional keys.
    data : mapping or None
        The section's keys and values; None means all defaults.
    section : str
        Dotted name of the section, used in error messages (``"camera"``,
        ``"sim.notch"``).

    Returns
    -------
    cls
        The section. A nested section given in part takes its other keys from the field's
        default (``sim: {beam: {height: 0.012}}`` is the default true beam, 12 mm high), not
        from the nested class's own defaults.

    Raises
    ------
    ConfigError
        On an unknown key, a missing required key, a value of the wrong type, or one its
        section's own checks refuse (a `FieldError`, named ``section.key``).
    """
    if data is None:
        data = {}
    if isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"section {section!r} must be a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    refuse_unknown_keys(data, list(fields), f"section {section!r}")
    values = {}
    for name, f in fields.items():
        if name in data:
            value = data[name]
            if isinstance(value, Mapping) and f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
                if dataclasses.is_dataclass(default):
                    value = {**to_mapping(default), **value}
            values[name] = _coerce(value, hints[name], f"{section}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"section {section!r} lacks the required key {name!r}")
    try:
        return cls(**values)
    except ConfigError:
        raise
    except FieldError as exc:
        raise ConfigError(f"{section}.{exc.key} {exc.problem}") from exc
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"section {section!r}: {exc}") from exc


def to_mapping(obj: Any) -> Any:
    """The plain dict/list form of a section (for YAML dumps and HDF5 attributes).

    Parameters
    ----------
    obj : dataclass instance, list, tuple, dict or plain value
        A section (nested sections included); dataclasses become dicts of
        their fields, tuples become lists, other values are returned as they are.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_mapping(v) for k, v in obj.items()}
    return obj


def dump_yaml(obj: Any) -> str:
    """YAML text of a section or mapping, keys in declaration order.

    Parameters
    ----------
    obj : dataclass instance or mapping
        The section (converted with `to_mapping`) or plain mapping to dump.
    """
    return yaml.safe_dump(to_mapping(obj), sort_keys=False)


def _coerce(value: Any, annotation: Any, where: str) -> Any:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{where}: {value!r} is not {_describe(annotation)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: {value!r} is not one of {', '.join(map(repr, args))}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        item = args[0] if args else Any
        if origin is tuple and len(args) >= 1 and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
            return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        items = [_coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return dict(value)
    if dataclasses.is_dataclass(annotation):
        return from_mapping(annotation, value, where)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected text, got {type(value).__name__} {value!r}")
        return value
    return value


def _describe(annotation: Any) -> str:
    """Words for what an annotation accepts (for error messages)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args if a is not type(None))
    if origin is typing.Literal:
        return "one of " + ", ".join(map(repr, args))
    if origin in (list, tuple):
        return "a list"
    names = {float: "a number", int: "an integer", bool: "true or false", str: "text"}
    return names.get(annotation, getattr(annotation, "__name__", str(annotation)))
