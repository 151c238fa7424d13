"""The nominal model of the tested structure, as stored in a session's /structure.

A session file (or a ``MODEL.yaml`` for offline recordings) describes the
beam the test is of with these keys; `beam_from_spec` builds the FE model
the updating starts from.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from analysis.fe.beam import Beam, PointMass
from drivers.config import from_mapping
from drivers.errors import ConfigError


@dataclass(frozen=True)
class PointMassSpec:
    """A point mass (an accelerometer) at `position` m along the beam, `mass` kg."""

    position: float
    mass: float


@dataclass(frozen=True)
class BeamSpec:
    """Nominal beam: geometry in m, E in Pa, density in kg/m^3."""

    length: float = 0.5
    height: float = 0.015
    width: float = 0.010
    E: float = 180e9
    density: float = 7400.0
    n_elements: int = 999
    theory: Literal["euler", "timoshenko"] = "timoshenko"
    poisson: float = 0.3
    shear_coefficient: float = 5.0 / 6.0
    point_masses: list[PointMassSpec] = field(default_factory=list)
    supports: str = "free-free"

    def __post_init__(self) -> None:
        for name in ("length", "height", "width", "E", "density"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"structure.{name} must be positive, got {getattr(self, name)}")
        if self.n_elements < 2:
            raise ConfigError(f"structure.n_elements must be at least 2, got {self.n_elements}")
        for i, mass in enumerate(self.point_masses):
            if not 0.0 <= mass.position <= self.length:
                raise ConfigError(
                    f"structure.point_masses[{i}]: position {mass.position} m is off the "
                    f"{self.length} m beam"
                )


def parse_spec(structure: Mapping[str, Any], source: str = "structure") -> BeamSpec:
    """Validate a /structure mapping into a `BeamSpec` (unknown keys are refused)."""
    return from_mapping(BeamSpec, dict(structure), source)


def beam_from_spec(spec: BeamSpec, *, n_elements: int | None = None, theory: str | None = None):
    """The FE model of `spec` (optionally with another mesh or beam theory).

    Returns
    -------
    Beam
    """
    return Beam(
        length=spec.length,
        n_elements=n_elements or spec.n_elements,
        E=spec.E,
        height=spec.height,
        width=spec.width,
        density=spec.density,
        theory=theory or spec.theory,
        poisson=spec.poisson,
        shear_coefficient=spec.shear_coefficient,
        point_masses=tuple(PointMass(position=m.position, mass=m.mass) for m in spec.point_masses),
        supports=spec.supports,
    )
