"""Finite-element beam models and the one description of a beam.

The public API (``from analysis.fe import Beam``):

- :class:`BeamSpec` (with :class:`PointMassSpec`): the nominal beam a test is of, as a
  session's ``/structure`` and a model YAML hold it; :func:`parse_spec` validates a mapping into
  one, :func:`beam_from_spec` builds its FE model. The virtual lab builds its true beam from a
  `BeamSpec` too, so every part of fullfield describes a beam the same way, with the same
  defaults.
- :class:`Beam`: Euler-Bernoulli or Timoshenko elements, per-element properties, point masses,
  springs and supports; its :class:`Modes` (mass-normalised) and shapes at any position.

Modules, each importing only those after it: `spec` (`BeamSpec`), `beam` (assembly, shapes,
the modes' cache), `eigen` (the eigen-solvers, on the `eigen.BeamModel` protocol a `Beam`
satisfies), `elements` (element matrices and shape functions).
"""
from fullfield.analysis.fe.beam import Beam, Modes, PointMass, Spring
from fullfield.analysis.fe.spec import BeamSpec, PointMassSpec, beam_from_spec, parse_spec

__all__ = ["Beam", "BeamSpec", "Modes", "PointMass", "PointMassSpec", "Spring", "beam_from_spec", "parse_spec"]
