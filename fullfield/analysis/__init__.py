"""Numerics and the ``analyze`` pipeline, one sub-package per concept.

- `analysis.dic`: subset tracking (DIC) and the beam's face in the image;
- `analysis.modal`: FRFs, LSCF poles and their selection and refinement, LSFD shapes;
- `analysis.fe`: beam elements and models, and `BeamSpec`, the one description of a beam;
- `analysis.updating`: residuals, sensitivities, MAC/MSF pairing, the update loop, the
  paper's numerical experiment;
- `analysis.pipeline`: inputs, settings, stages and their cache, summary, results file,
  report, UFF export and the ``analyze`` command (the only part that does files and printing).

Imports point down this list's reverse: ``pipeline`` uses the others, ``updating`` uses ``fe``;
``dic``, ``modal`` and ``fe`` stand alone.
"""
from fullfield.analysis.errors import AnalysisError, ArgumentError

__all__ = ["AnalysisError", "ArgumentError"]
