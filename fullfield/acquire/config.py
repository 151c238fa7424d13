"""The lab config of one test: sections, the embedded default, presets, merging.

A lab config is a YAML mapping of sections:

- ``camera``, ``daq``, ``trigger``: one device each; ``backend:`` picks it
  from the registry and the other keys are that backend's settings, checked
  by the backend's own schema when the device is made. ``camera`` may be
  ``null`` for a DAQ-only test.
- ``structure``: the nominal model the test is of (`analysis.fe.BeamSpec`),
  written to the session's ``/structure``.
- ``sim``: the virtual lab (`sim.config.SimConfig`), used by the ``sim`` backends.
- ``session``: how `acquire` runs and writes (`SessionConfig`).

The embedded default (``lab_default.yaml``, printed by ``acquire config``) is
the paper's experiment on the virtual lab. Presets are small overlays merged
over it (``lab_<name>.yaml`` beside this module).
"""
from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal

from fullfield.analysis.fe import BeamSpec, parse_spec
from fullfield.drivers.config import from_mapping, load_yaml, read_text_file, to_mapping
from fullfield.drivers.errors import ConfigError
from fullfield.sim.config import SimConfig

__all__ = ["PRESETS", "SECTIONS", "LabConfig", "RovingConfig", "SessionConfig", "default_text", "load", "merge", "parse", "preset_text", "structure_mapping"]

SECTIONS = ("session", "camera", "daq", "trigger", "structure", "sim")
PRESETS = ("default", "offcentre-notch", "double-hit", "roving-hammer")


@dataclass
class RovingConfig:
    """A roving-hammer test: one hit per listed position, the accelerometers fixed.

    Parameters
    ----------
    positions : list of float
        Where the hammer hits, in order, m from the beam's left end (the
        paper's accelerometer experiment hits 9 points).
    """

    positions: list[float]

    def __post_init__(self) -> None:
        if not self.positions:
            raise ConfigError("session.roving.positions is empty; list the hit positions in m")
        if any(not (isinstance(x, (int, float)) and math.isfinite(x)) for x in self.positions):
            raise ConfigError(f"session.roving.positions must be finite numbers (m), got {self.positions}")
        self.positions = [float(x) for x in self.positions]


@dataclass
class SessionConfig:
    """How `acquire` runs one test.

    Parameters
    ----------
    timeout : float
        Seconds to wait for the trigger and for each device's data.
    video_mode : {"link", "copy"}
        ``link`` stores the path of the ``.cihx`` beside the session file;
        ``copy`` copies the frames into it.
    roving : RovingConfig or None
        A roving-hammer test (one DAQ block per hit into one session file,
        no camera); None: one hit.
    """

    timeout: float = 60.0
    video_mode: Literal["link", "copy"] = "link"
    roving: RovingConfig | None = None

    def __post_init__(self) -> None:
        if not self.timeout > 0:
            raise ConfigError(f"session.timeout must be positive, got {self.timeout}")


@dataclass
class LabConfig:
    """A validated lab config (device sections stay mappings for their backends).

    Made by `parse`, one attribute per section of the YAML, plus its text.

    Attributes
    ----------
    session : SessionConfig
        The ``session`` section: how `acquire` runs and writes (its defaults when absent).
    camera : dict or None
        The ``camera`` section as a plain dict, ``backend`` included, for the backend's own
        schema; None for a DAQ-only test (``camera: null`` or no section).
    daq : dict
        The ``daq`` section as a plain dict, ``backend`` included (required).
    trigger : dict
        The ``trigger`` section as a plain dict, ``backend`` included (required).
    structure : analysis.fe.BeamSpec
        The ``structure`` section: the nominal model the test is of, written to the
        session's ``/structure`` (its defaults when absent).
    sim : SimConfig
        The ``sim`` section: the virtual lab, used by the ``sim`` backends (the paper's
        experiment when absent).
    text : str
        The YAML text of the whole (merged) config, recorded in the session file.
    """

    session: SessionConfig
    camera: dict[str, Any] | None
    daq: dict[str, Any]
    trigger: dict[str, Any]
    structure: BeamSpec
    sim: SimConfig
    text: str

    def uses_sim(self) -> bool:
        """Whether any device is a ``sim`` backend (then /truth is written).

        Returns
        -------
        bool
            True when the ``camera``, ``daq`` or ``trigger`` section has ``backend: sim``.
        """
        return any(s is not None and s.get("backend") == "sim" for s in (self.camera, self.daq, self.trigger))


def preset_text(name: str = "default") -> str:
    """The YAML text of a preset (``default`` is the full embedded config).

    Parameters
    ----------
    name : str
        One of `PRESETS`; the others are small overlays to merge over the default.

    Returns
    -------
    str
        The preset file's text (``lab_<name>.yaml`` beside this module, dashes as
        underscores).

    Raises
    ------
    ConfigError
        When `name` is not one of `PRESETS`.
    """
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    filename = "lab_default.yaml" if name == "default" else f"lab_{name.replace('-', '_')}.yaml"
    return resources.files("fullfield.acquire").joinpath(filename).read_text(encoding="utf-8")


def default_text() -> str:
    """The embedded default lab config (the paper's experiment on the virtual lab).

    Returns
    -------
    str
        The YAML text of ``lab_default.yaml`` (``preset_text("default")``).
    """
    return preset_text("default")


def merge(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """`base` with `overlay` merged in: mappings merge key by key, anything else replaces.

    Parameters
    ----------
    base : mapping
        The config merged into (not modified).
    overlay : mapping
        The config merged in (not modified); where both hold a mapping under a key the two
        merge recursively, otherwise its value replaces the base's.

    Returns
    -------
    dict
        A deep copy: changing it changes neither input.
    """
    out = copy.deepcopy(dict(base))
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse(data: Mapping[str, Any], text: str, source: str = "<config>") -> LabConfig:
    """Validate a whole lab config.

    Parameters
    ----------
    data : mapping
        The parsed YAML.
    text : str
        The YAML text to record in the session file (the merged config).
    source : str
        Where it came from, for messages.

    Returns
    -------
    LabConfig
        The validated config (device sections as plain dicts, `text` as given).

    Raises
    ------
    ConfigError
        On an unknown or missing section, a device section without ``backend``,
        or an invalid ``session``, ``structure`` or ``sim`` section.
    """
    unknown = [k for k in data if k not in SECTIONS]
    if unknown:
        raise ConfigError(f"{source}: unknown section {unknown[0]!r}; valid sections: {', '.join(SECTIONS)}")
    devices = {}
    for role in ("camera", "daq", "trigger"):
        section = data.get(role)
        if section is None and role != "camera":
            raise ConfigError(f"{source}: the section {role!r} is missing; give it with a 'backend:' key")
        if section is not None:
            if not isinstance(section, Mapping):
                raise ConfigError(f"{source}: section {role!r} must be a mapping, got {type(section).__name__}")
            if not isinstance(section.get("backend"), str):
                raise ConfigError(f"{source}: section {role!r} has no 'backend' key naming its device")
            section = dict(section)
        devices[role] = section
    config = LabConfig(
        session=from_mapping(SessionConfig, data.get("session"), "session"),
        camera=devices["camera"],
        daq=devices["daq"],
        trigger=devices["trigger"],
        structure=parse_spec(data.get("structure") or {}, "structure"),
        sim=from_mapping(SimConfig, data.get("sim"), "sim"),
        text=text,
    )
    if config.session.roving is not None:
        _check_roving(config, source)
    return config


def _check_roving(config: LabConfig, source: str) -> None:
    """A roving test records the DAQ only, at positions on the beam (the true one on the virtual lab)."""
    if config.camera is not None:
        raise ConfigError(
            f"{source}: session.roving records one DAQ block per hit and no video (the accelerometer "
            "experiment); set 'camera: null' or remove session.roving"
        )
    length = config.sim.beam.length if config.uses_sim() else config.structure.length
    for i, x in enumerate(config.session.roving.positions):
        if not 0 <= x <= length:
            raise ConfigError(
                f"{source}: session.roving.positions[{i}] = {x} m is off the beam (0 to {length} m)"
            )


def load(path: str | None = None, *, sim: bool = False, preset: str | None = None) -> LabConfig:
    """The lab config of a run of ``acquire``.

    Parameters
    ----------
    path : str, optional
        A lab config file. Without `sim` it stands alone (its device sections
        are required); with `sim` it is merged over the default.
    sim : bool
        Start from the embedded default (the virtual lab).
    preset : str, optional
        A preset merged over the default (implies `sim` as the base).

    Returns
    -------
    LabConfig
        The validated config; its ``text`` is the merged YAML.

    Raises
    ------
    ConfigError
        When the file is missing, not YAML, or invalid.
    """
    import yaml

    if path is None and not sim and preset is None:
        raise ConfigError("no config: give --sim for the virtual lab or --config FILE for a lab config")
    data: dict[str, Any] = {}
    source = "<default config>"
    if sim or preset is not None:
        data = load_yaml(default_text(), "<default config>")
        if preset not in (None, "default"):
            data = merge(data, load_yaml(preset_text(preset), f"<preset {preset}>"))
    if path is not None:
        text = read_text_file(path, "the lab config")
        data = merge(data, load_yaml(text, str(path))) if data else load_yaml(text, str(path))
        source = str(path)
    merged = yaml.safe_dump(data, sort_keys=False)
    return parse(data, merged, source)


def structure_mapping(spec: BeamSpec) -> dict[str, Any]:
    """The nominal model as the plain dict written to /structure.

    Parameters
    ----------
    spec : analysis.fe.BeamSpec
        The nominal model (``LabConfig.structure``).

    Returns
    -------
    dict
        Its fields, as a config section would give them.
    """
    return to_mapping(spec)
