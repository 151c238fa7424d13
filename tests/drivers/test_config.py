"""Typed config sections: unknown keys, wrong types, nesting."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from fullfield.drivers.config import dump_yaml, from_mapping, load_yaml
from fullfield.drivers.errors import ConfigError


@dataclass
class Notch:
    position: float = 0.25
    depth: float = 0.003


@dataclass
class Lab:
    fps: float = 10000.0
    bits: Literal[8, 12, 16] = 12
    label: str | None = None
    notch: Notch = field(default_factory=Notch)
    positions: list[float] = field(default_factory=lambda: [0.1, 0.3])


def test_defaults_and_values():
    lab = from_mapping(Lab, {"fps": 5000, "notch": {"depth": 0.002}}, "camera")
    assert lab.fps == 5000.0 and isinstance(lab.fps, float)
    assert lab.notch == Notch(0.25, 0.002)
    assert from_mapping(Lab, None, "camera") == Lab()


@pytest.mark.parametrize(
    "data, message",
    [
        ({"fsp": 1.0}, r"unknown key 'fsp' in section 'camera' \(did you mean 'fps'\?\); valid keys: fps, bits"),
        ({"notch": {"dept": 1.0}}, r"unknown key 'dept' in section 'camera.notch'"),
        ({"fps": "fast"}, r"camera.fps: expected a number"),
        ({"bits": 10}, r"camera.bits: 10 is not one of 8, 12, 16"),
        ({"positions": [0.1, "x"]}, r"camera.positions\[1\]: expected a number"),
        ({"fps": True}, r"camera.fps: expected a number"),
        ([1, 2], r"section 'camera' must be a mapping"),
    ],
)
def test_bad_sections_name_key_and_section(data, message):
    with pytest.raises(ConfigError, match=message):
        from_mapping(Lab, data, "camera")


def test_yaml_round_trip():
    lab = Lab(fps=2000.0)
    assert from_mapping(Lab, load_yaml(dump_yaml(lab)), "lab") == lab


def test_bad_yaml_is_config_error():
    with pytest.raises(ConfigError, match="lab.yaml: not valid YAML"):
        load_yaml("a: [1, 2", "lab.yaml")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_yaml("- 1\n- 2\n", "lab.yaml")


def test_yaml_1_2_floats_are_numbers_and_nothing_else_changes():
    from fullfield.drivers.config import safe_load

    data = load_yaml("E: 180e9\nsmall: 1e-3\nneg: -2E+4\ndotted: 1.5e3\nplain: 7\ntext: e9\nhalf: 1e\nver: 1.2.3\n")
    assert data == {"E": 180e9, "small": 1e-3, "neg": -2e4, "dotted": 1500.0, "plain": 7, "text": "e9",
                    "half": "1e", "ver": "1.2.3"}
    assert isinstance(data["E"], float) and isinstance(data["plain"], int)
    assert safe_load("[1e9, '1e9']") == [1e9, "1e9"]          # quoted stays text
