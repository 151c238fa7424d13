"""The one description of a beam: `BeamSpec`, as a session's /structure and a model YAML hold it.

A session file (or a ``MODEL.yaml`` for offline recordings) describes the nominal beam the test
is of with these keys; `beam_from_spec` builds the FE model the updating starts from. The
virtual lab describes its true beam with a `BeamSpec` too (plus what only a simulation has: a
notch, a soft zone, foam pads), so every part of fullfield reads the same keys with the same
defaults (those of `analysis.fe.Beam`).

The defaults are the nominal model of the paper's real experiment on the virtual lab: a
free-free steel beam 500 mm long, 15 mm high (the bending direction) and 10 mm wide, E 180 GPa,
density 7400 kg/m^3, 999 Timoshenko elements (Poisson's ratio 0.3, shear coefficient 5/6).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from fullfield.analysis.fe.beam import (DEFAULT_POISSON, DEFAULT_SHEAR_COEFFICIENT, DEFAULT_SUPPORTS, DEFAULT_THEORY, Beam,
                              PointMass, parse_supports)
from fullfield.analysis.fe.elements import THEORIES
from fullfield.drivers.config import FieldError, from_mapping
from fullfield.drivers.errors import ConfigError
from fullfield.drivers.limits import MAX_ELEMENTS

__all__ = ["BeamSpec", "PointMassSpec", "beam_from_spec", "parse_spec"]


@dataclass(frozen=True)
class PointMassSpec:
    """A point mass (an accelerometer) on the beam.

    Parameters
    ----------
    position : float
        Distance from the beam's left end, m.
    mass : float
        kg, >= 0.

    Raises
    ------
    FieldError
        On a non-finite value or a negative mass (an `ArgumentError`; a config names its key).
    """

    position: float
    mass: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.position):
            raise FieldError("position", f"must be a finite number of m, got {self.position!r}")
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise FieldError("mass", f"must be a non-negative number of kg, got {self.mass!r}")


@dataclass(frozen=True)
class BeamSpec:
    """A straight beam of rectangular section: geometry, material, mesh and attachments.

    Parameters
    ----------
    length : float
        m.
    height : float
        Section height in the bending plane, m (the camera sees it as the face's height).
    width : float
        Section width, m.
    E : float
        Young's modulus, Pa.
    density : float
        kg/m^3.
    n_elements : int
        Elements of the FE model, >= 2.
    theory : {"timoshenko", "euler"}
        Timoshenko (shear and rotary inertia) or Euler-Bernoulli elements.
    poisson : float
        Poisson's ratio, in (-1, 0.5) (Timoshenko's shear modulus).
    shear_coefficient : float
        Timoshenko shear coefficient, > 0.
    point_masses : list of PointMassSpec
        Masses attached to the beam (the accelerometers), each on the beam.
    supports : str
        ``"free-free"`` (default), ``"pinned"``, ``"clamped"`` or ``"<left>-<right>"`` with
        ends ``free``, ``pinned`` or ``clamped``.

    Raises
    ------
    FieldError
        Naming the field, on a value out of its range (an `ArgumentError`; read from a config,
        a `ConfigError` naming the key with its section, e.g. ``structure.height``).
    """

    length: float = 0.5
    height: float = 0.015
    width: float = 0.010
    E: float = 180e9
    density: float = 7400.0
    n_elements: int = 999
    theory: Literal["timoshenko", "euler"] = DEFAULT_THEORY
    poisson: float = DEFAULT_POISSON
    shear_coefficient: float = DEFAULT_SHEAR_COEFFICIENT
    point_masses: list[PointMassSpec] = field(default_factory=list)
    supports: str = DEFAULT_SUPPORTS

    def __post_init__(self) -> None:
        for name in ("length", "height", "width", "E", "density", "shear_coefficient"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise FieldError(name, f"must be a positive number, got {value!r}")
        if not (isinstance(self.n_elements, int) and 2 <= self.n_elements <= MAX_ELEMENTS):
            raise FieldError("n_elements", f"must be an integer from 2 to {MAX_ELEMENTS} (drivers.limits.MAX_ELEMENTS), "
                                           f"got {self.n_elements!r}")
        if self.theory not in THEORIES:
            raise FieldError("theory", f"must be one of {', '.join(THEORIES)}, got {self.theory!r}")
        if not -1.0 < self.poisson < 0.5:
            raise FieldError("poisson", f"must lie in (-1, 0.5), got {self.poisson!r}")
        try:
            parse_supports(self.supports)
        except ValueError as exc:
            raise FieldError("supports", f"{self.supports!r} is not a support: {exc}") from None
        masses = [m if isinstance(m, PointMassSpec) else PointMassSpec(**m) for m in self.point_masses]
        object.__setattr__(self, "point_masses", masses)
        for i, mass in enumerate(masses):
            if not 0.0 <= mass.position <= self.length:
                raise FieldError(f"point_masses[{i}].position",
                                 f"= {mass.position} m is off the {self.length} m beam")


def parse_spec(structure: Mapping[str, Any], source: str = "structure") -> BeamSpec:
    """Validate a /structure mapping into a `BeamSpec` (unknown keys are refused).

    Parameters
    ----------
    structure : mapping
        The keys of `BeamSpec` (any subset; the others take their defaults).
    source : str
        The section's name in messages (``"structure"``, ``"sim.beam"``, a file name).

    Returns
    -------
    BeamSpec

    Raises
    ------
    ConfigError
        On an unknown key, a value of the wrong type or out of its range, naming the key.
    """
    if not isinstance(structure, Mapping):
        raise ConfigError(f"{source}: the structure must be a mapping of keys such as length, height, E; got "
                          f"{type(structure).__name__}")
    return from_mapping(BeamSpec, dict(structure), source)


def beam_from_spec(spec: BeamSpec, *, n_elements: int | None = None, theory: str | None = None,
                   E: np.ndarray | float | None = None, height: np.ndarray | float | None = None) -> Beam:
    """The FE model of `spec`, optionally on another mesh, with another theory or per-element values.

    Parameters
    ----------
    spec : BeamSpec
        The beam.
    n_elements : int, optional
        Elements of the model instead of ``spec.n_elements``.
    theory : {"timoshenko", "euler"}, optional
        Beam theory instead of ``spec.theory``.
    E : float or ndarray, shape (n_elements,), optional
        Young's modulus per element (Pa) instead of the uniform ``spec.E`` (the virtual lab's
        soft zone).
    height : float or ndarray, shape (n_elements,), optional
        Section height per element (m) instead of the uniform ``spec.height`` (a notch).

    Returns
    -------
    Beam
    """
    return Beam(
        length=spec.length,
        n_elements=n_elements or spec.n_elements,
        E=spec.E if E is None else E,
        height=spec.height if height is None else height,
        width=spec.width,
        density=spec.density,
        theory=theory or spec.theory,
        poisson=spec.poisson,
        shear_coefficient=spec.shear_coefficient,
        point_masses=tuple(PointMass(position=m.position, mass=m.mass) for m in spec.point_masses),
        supports=spec.supports,
    )
