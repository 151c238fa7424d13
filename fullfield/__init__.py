"""fullfield: from a hammer hit to an updated finite-element model, through a high-speed camera's view.

The floors, bottom to top (imports only point down): `fullfield.drivers` (records, devices,
file formats, storage, the session file), `fullfield.analysis` (DIC, modal identification, FE
models, updating, and the ``analyze`` pipeline), `fullfield.sim` (the virtual lab),
`fullfield.acquire` (one test recorded; the ``acquire`` command). docs/architecture.md draws them.

A notebook starts from these names (loaded when first used)::

    import fullfield
    inputs = fullfield.load_session("test.h5")                # or fullfield.load_offline(video, daq, model, options)
    result = fullfield.run_analysis(inputs, fullfield.parse_settings())
    result.summary["camera_E_global"]
    fullfield.analyze_session("test.h5", "results")           # or all of `analyze test.h5 --out results`
    fullfield.read_summary("results/results.h5")              # a finished run's headline figures
"""
from __future__ import annotations

from typing import Any

from fullfield.drivers.version import package_version

__version__ = package_version()

__all__ = ["__version__", "analyze_session", "load_offline", "load_session", "parse_settings", "read_session",
           "read_summary", "run_analysis"]

#: Name -> (module, attribute) of the names loaded when first used: ``import fullfield`` stays light.
_LAZY = {
    "load_session": ("fullfield.analysis.pipeline.inputs", "load_session"),
    "load_offline": ("fullfield.analysis.pipeline.offline", "load_offline"),
    "parse_settings": ("fullfield.analysis.pipeline.settings", "parse_settings"),
    "run_analysis": ("fullfield.analysis.pipeline.runner", "run"),
    "analyze_session": ("fullfield.analysis.pipeline.analyze", "analyze_session"),
    "read_summary": ("fullfield.analysis.pipeline.results_file", "read_summary"),
    "read_session": ("fullfield.drivers.session", "read_session"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        return getattr(importlib.import_module(module), attribute)
    raise AttributeError(f"module 'fullfield' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
