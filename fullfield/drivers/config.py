"""Typed, validated configuration sections read from YAML, and the one YAML reader of fullfield.

Every YAML file a user hands in (a lab config, an analysis config, a model, a channel map) and
every YAML text a file carries (a session's /structure) is read by `read_yaml_file` or
`load_yaml`/`safe_load` here, with the same rules: PyYAML's safe loader (plain data only, no
Python objects), YAML 1.2 floats (``180e9``), a key given twice refused naming both lines,
nesting at most `drivers.limits.MAX_YAML_DEPTH` deep, aliases allowed only while the expanded
document stays under `drivers.limits.MAX_YAML_NODES` values (an alias bomb is refused, not
expanded), files only if regular (a FIFO or a device is refused at once, not waited on) and at
most `drivers.limits.MAX_YAML_BYTES` long, and every error one line with its line and column.

A section is a dataclass whose fields are its keys. `from_mapping` turns a mapping into it,
refusing unknown or misspelt keys with a `ConfigError` that names the key, its section and the
valid keys, and checking every value's type against the field's annotation (nested sections,
lists and optional values included). Values quoted in messages are cut short (`brief`).
"""
from __future__ import annotations

import dataclasses
import difflib
import os
import re
import reprlib
import stat
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

from fullfield.drivers.errors import ArgumentError, ConfigError
from fullfield.drivers.limits import MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

__all__ = ["FieldError", "YamlError", "brief", "dump_yaml", "from_mapping", "load_yaml", "read_text_file",
           "read_yaml_file", "refuse_unknown_keys", "safe_load", "to_mapping"]


class YamlError(yaml.YAMLError):
    """YAML text that cannot be read, in one line: what is wrong, and where (line, column).

    A `yaml.YAMLError` (callers that catch PyYAML's errors catch it), whose text has none of
    PyYAML's multi-line drawing of the offending line.

    Parameters
    ----------
    problem : str
        What is wrong.
    line, column : int, optional
        Where, counted from 1.
    """

    def __init__(self, problem: str, line: int | None = None, column: int | None = None) -> None:
        self.problem = problem
        self.line = line
        self.column = column
        where = "" if line is None else f"line {line}" + ("" if column is None else f", column {column}") + ": "
        super().__init__(f"{where}{problem}")


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats, no duplicate keys and a bounded nesting depth.

    PyYAML follows YAML 1.1, whose floats need a dot: ``E: 180e9`` would be the text "180e9"
    and a modulus refused as text, so the float resolver is extended. PyYAML keeps the last of
    two equal keys: ``E: 1.0e5`` below ``E: 180e9`` would silently win, so a repeat is refused.
    Its composer recurses once per level: 5 000 nested brackets would end in a RecursionError.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlError(f"nested more than {MAX_YAML_DEPTH} levels deep", mark.line + 1, mark.column + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                    continue  # a merge (<<) may override; complex keys are refused by PyYAML itself
                key = self.construct_object(key_node)
                line = key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                    seen.setdefault(key, line)
                except TypeError:
                    continue
                if first is not None:
                    lines = f"on line {line}" if first == line else f"on lines {first} and {line}"
                    raise YamlError(f"the key {brief(key)} is given twice ({lines}); give it once",
                                    line, key_node.start_mark.column + 1)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)

_BRIEF = reprlib.Repr()
_BRIEF.maxstring = 60
_BRIEF.maxother = 60
_BRIEF.maxlist = _BRIEF.maxtuple = _BRIEF.maxdict = _BRIEF.maxset = 6
_BRIEF.maxlevel = 3


def brief(value: Any) -> str:
    """`repr` of `value` cut short for a message: long text and big nested lists are elided.

    Parameters
    ----------
    value : object
        Any value, as read from a file.

    Returns
    -------
    str
        At most about a hundred characters (``[[1, 2, ...], ...]``, ``'aaaa...aaaa'``).
    """
    try:
        text = _BRIEF.repr(value)
    except ValueError:  # an integer past Python's digit limit for text
        return f"<{type(value).__name__} too long to show>"
    return text if len(text) <= 100 else text[:96] + " ..."


def _expanded_size(root: Any) -> int:
    """Values in the document under `root` once every alias is expanded (counted, not expanded).

    Raises
    ------
    YamlError
        When the expansion would exceed `MAX_YAML_NODES` values, or an alias refers to a node
        that holds it (a recursive document).
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: Any) -> int:
        known = sizes.get(id(node))
        if known is not None:
            return known
        if id(node) in open_nodes:
            mark = node.start_mark
            raise YamlError("an alias refers to a node that contains it (a recursive document)",
                            mark.line + 1, mark.column + 1)
        if isinstance(node, yaml.ScalarNode):
            return 1
        open_nodes.add(id(node))
        children = node.value if isinstance(node, yaml.SequenceNode) else [n for kv in node.value for n in kv]
        total = 1 + sum(size(child) for child in children)
        open_nodes.discard(id(node))
        if total > MAX_YAML_NODES:
            mark = node.start_mark
            raise YamlError(f"its aliases expand to more than {MAX_YAML_NODES} values (an alias bomb?); "
                            "write the values out", mark.line + 1, mark.column + 1)
        sizes[id(node)] = total
        return total

    return size(root)


def _one_line(exc: yaml.YAMLError) -> YamlError:
    """PyYAML's error as a `YamlError`: its problem and where, without the drawing."""
    if isinstance(exc, YamlError):
        return exc
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "not valid YAML"
        tag = re.match(r"could not determine a constructor for the tag '(.*)'", problem)
        if tag:
            shown = tag.group(1).replace("tag:yaml.org,2002:", "!!")
            problem = f"the tag {brief(shown)} is not allowed: only plain data (mappings, lists, numbers, text) is read"
        elif exc.context and exc.problem:
            problem = f"{problem} ({exc.context})"
        return YamlError(" ".join(problem.split()), None if mark is None else mark.line + 1,
                         None if mark is None else mark.column + 1)
    if isinstance(exc, yaml.reader.ReaderError):
        return YamlError(f"character U+{exc.character:04X} at position {exc.position}: {exc.reason}")
    return YamlError(" ".join(str(exc).split()))


def safe_load(text: str) -> Any:
    """YAML `text` parsed by the safe loader, with the rules of this module.

    YAML 1.2 floats (``180e9``) read as numbers; a key given twice, nesting deeper than
    `MAX_YAML_DEPTH`, aliases expanding beyond `MAX_YAML_NODES` values and text longer than
    `MAX_YAML_BYTES` are refused.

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
    YamlError
        When the text is not valid YAML or breaks a rule (a `yaml.YAMLError`), in one line.
    """
    if len(text) > MAX_YAML_BYTES:
        raise YamlError(f"{len(text)} characters is more than a YAML file of fullfield may hold "
                        f"({MAX_YAML_BYTES} bytes)")
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise _one_line(exc) from None
    except RecursionError:
        raise YamlError(f"nested too deep (more than {MAX_YAML_DEPTH} levels)") from None
    except ValueError as exc:
        # Python refuses to read integers of more than 4300 digits from text (int_max_str_digits)
        raise YamlError(f"a value cannot be read: {' '.join(str(exc).split())[:200]}") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_text_file(path: str | os.PathLike, what: str, limit: int = MAX_YAML_BYTES) -> str:
    """The UTF-8 text of a small file a user hands in, read only if it is a regular file.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"the model"``, ``"the channel map"``).
    limit : int
        Most bytes read; a longer file is refused.

    Returns
    -------
    str
        Its text (a UTF-8 byte-order mark dropped).

    Raises
    ------
    ConfigError
        When it is missing or unreadable, not a regular file (a folder, a FIFO, a device: refused
        at once, never waited on), longer than `limit`, or not UTF-8 text.
    """
    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; the type is checked right after.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(mode)
                    else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket"
                    if stat.S_ISSOCK(mode) else "not a regular file")
            raise ConfigError(f"{path}: {what} must be a regular file; this is {kind}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if size > limit:
        raise ConfigError(f"{path}: {what} is longer than {limit} bytes, the most fullfield reads of such a file")
    data = b"".join(chunks)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: {what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                          f"{exc.start})") from None


def read_yaml_file(path: str | os.PathLike, what: str) -> Any:
    """A YAML file a user hands in, read by `read_text_file` and parsed by `safe_load`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    what : str
        What the file is, for messages (``"the model"``).

    Returns
    -------
    object
        What the file holds (plain data); an empty file gives None.

    Raises
    ------
    ConfigError
        One line naming the file: unreadable, not a regular file, too long, not UTF-8, not
        valid YAML (with the line and column), or breaking a rule of `safe_load`.
    """
    text = read_text_file(path, what)
    try:
        return safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: {what} is not valid YAML: {exc}") from None

T = TypeVar("T", bound="DataclassInstance")  # a config section: a dataclass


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

    Returns
    -------
    dict
        The top-level mapping.

    Raises
    ------
    ConfigError
        When the text is not valid YAML, breaks a rule of `safe_load`, or its top level is not
        a mapping; one line naming `source`.
    """
    try:
        data = safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from None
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
            close = difflib.get_close_matches(str(key)[:100], list(valid), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"{prefix}unknown key {brief(key)} in {where}{hint}; valid keys: {', '.join(valid)}")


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
        problem = exc.problem if len(exc.problem) <= 300 else exc.problem[:300] + "..."
        raise ConfigError(f"{section}.{exc.key} {problem}") from exc
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"section {section!r}: {exc}") from exc


def to_mapping(obj: Any) -> Any:
    """The plain dict/list form of a section (for YAML dumps and HDF5 attributes).

    Parameters
    ----------
    obj : dataclass instance, list, tuple, dict or plain value
        A section (nested sections included); dataclasses become dicts of
        their fields, tuples become lists, other values are returned as they are.

    Returns
    -------
    dict, list or plain value
        A new dict for a dataclass instance or a dict, a new list for a list or tuple,
        converted recursively; any other `obj` itself.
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

    Returns
    -------
    str
        The block-style YAML text (``yaml.safe_dump``, keys not sorted).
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
        raise ConfigError(errors[0] if len(errors) == 1 else f"{where}: {brief(value)} is not {_describe(annotation)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: {brief(value)} is not one of {', '.join(map(repr, args))}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {brief(value)}")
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
    if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
        return from_mapping(annotation, value, where)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {brief(value)}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {type(value).__name__} {brief(value)}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {brief(value)}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected text, got {type(value).__name__} {brief(value)}")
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
