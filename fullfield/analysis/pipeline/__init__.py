"""The ``analyze`` pipeline: from a session (or a video and a DAQ file) to results and a report.

The only part of `analysis` that does files and printing. The public API
(``from fullfield.analysis.pipeline import run``):

- inputs: :func:`load_session`, :func:`load_offline` (a recording made elsewhere, with the
  :class:`OfflineOptions` the user states), :func:`add_roving` give an :class:`Inputs`;
- settings: :class:`AnalysisSettings`, :func:`parse_settings` (YAML plus ``section.key=value``
  overrides), :func:`settings_yaml`;
- :func:`run` runs the stages (``STAGES``: DIC -> FRFs -> EMA -> updating, module `stages`)
  with their cache and returns a :class:`RunResult` with the `summary`; each stage's outputs
  are a frozen dataclass (:class:`DicOutput`, :class:`FrfOutput`, :class:`EmaOutput`,
  :class:`UpdateOutput` with a :class:`RouteUpdate` per route), together a
  :class:`StageOutputs` (module `outputs`);
- one analysis into an output folder, as the ``analyze`` command does it:
  :func:`analyze_session` (a session file), :func:`prepare_output` + :func:`analyze_into`
  (any :class:`Inputs`), raising :class:`NoResult` when the data give no trustworthy answer;
- the results file: :func:`write_results`, :func:`read_cached_stages`, :func:`read_summary`;
- UFF export: :func:`write_run_uff` (a run's four files, one node numbering), :func:`write_frf_uff`,
  :func:`write_shapes_uff`, :func:`read_uff`.

The report (module `report`, matplotlib) and the command line (module `cli`, the ``analyze``
command) are imported on their own, so that importing the pipeline loads no plotting.
"""
from fullfield.analysis.pipeline.analyze import Analysis, NoResult, analyze_into, analyze_session, prepare_output
from fullfield.analysis.pipeline.inputs import Inputs, add_roving, load_session
from fullfield.analysis.pipeline.offline import OfflineOptions, load_offline
from fullfield.analysis.pipeline.outputs import (DicOutput, EmaOutput, FrfOutput, RouteUpdate, StageOutputs,
                                                 UpdateOutput)
from fullfield.analysis.pipeline.results_file import read_cached_stages, read_summary, write_results
from fullfield.analysis.pipeline.runner import STAGES, RunResult, run
from fullfield.analysis.pipeline.settings import AnalysisSettings, parse_settings, settings_yaml
from fullfield.analysis.pipeline.uff_export import read_uff, write_frf_uff, write_run_uff, write_shapes_uff

__all__ = ["STAGES", "Analysis", "AnalysisSettings", "DicOutput", "EmaOutput", "FrfOutput", "Inputs", "NoResult",
           "OfflineOptions", "RouteUpdate", "RunResult", "StageOutputs", "UpdateOutput", "add_roving",
           "analyze_into", "analyze_session", "load_offline", "load_session", "parse_settings", "prepare_output", "read_cached_stages", "read_summary", "read_uff", "run", "settings_yaml",
           "write_frf_uff", "write_run_uff", "write_shapes_uff", "write_results"]
