"""``results.h5``: the outputs of every stage of ``analyze``, and its headline summary.

Layout::

    /                 attrs: schema_version, input (the analysed session or video), input_complete,
                      settings (YAML), run_id (also in report.html's ``fullfield-run-id`` meta)
    /stages/<name>    one group per stage (dic, frf, ema, update); attr ``key`` is the
                      stage's cache key: a hash of its settings and of every upstream key
    /summary          attrs: the headline figures (identified frequencies and damping,
                      updated global E, location and depth of the largest height
                      reduction, and the errors against /truth when known)

The file is written whole at the end of a run and published with the report and the UFF
files as one set (`drivers.fileset`); stages whose key is unchanged are carried over from the
previous file (or from the stage cache, `analysis.pipeline.stage_cache`) instead of
recomputed.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from drivers.errors import FormatError
from drivers.h5write import atomic_h5, tree_nbytes
from drivers.session import read_tree, write_tree

__all__ = ["RESULTS_SCHEMA", "read_cached_stages", "read_stage", "read_summary", "write_results"]

RESULTS_SCHEMA = "1.0"


def read_cached_stages(path: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """Stages stored in an earlier ``results.h5``: name -> (key, outputs).

    A missing file gives an empty dict; a damaged one too (it is rewritten),
    since the cache is only a shortcut and never the source of truth.

    Parameters
    ----------
    path : Path
        The ``results.h5`` of an earlier run (it need not exist); one of another major
        schema version gives an empty dict too.
    """
    if not path.is_file():
        return {}
    try:
        with h5py.File(path, "r") as h5:
            if str(h5.attrs.get("schema_version", "")).split(".")[0] != RESULTS_SCHEMA.split(".")[0]:
                return {}
            stages = h5.get("stages")
            if stages is None:
                return {}
            return {name: (str(group.attrs["key"]), _without_key(read_tree(group)))
                    for name, group in stages.items()}
    except (OSError, KeyError):
        return {}


def read_stage(path: Path, name: str, key: str) -> dict[str, Any] | None:
    """The outputs of stage `name` in a ``results.h5`` when its cache key is `key`, else None.

    Parameters
    ----------
    path : Path
        A ``results.h5`` (it need not exist; a damaged one gives None).
    name : str
        Stage name.
    key : str
        The cache key wanted.
    """
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as h5:
            if str(h5.attrs.get("schema_version", "")).split(".")[0] != RESULTS_SCHEMA.split(".")[0]:
                return None
            group = h5.get(f"stages/{name}")
            if group is None or str(group.attrs.get("key", "")) != key:
                return None
            return _without_key(read_tree(group))
    except (OSError, KeyError):
        return None


def write_results(path: Path, stages: Mapping[str, tuple[str, Mapping[str, Any]]],
                  summary: Mapping[str, Any], attrs: Mapping[str, Any]) -> None:
    """Write ``results.h5`` atomically.

    Parameters
    ----------
    path : Path
        Final file name.
    stages : mapping
        Stage name -> (cache key, outputs tree of scalars, arrays and mappings).
    summary : mapping
        Headline figures; scalars and 1-D arrays become attributes of /summary.
    attrs : mapping
        Root attributes (the session analysed, the settings' YAML).
    """
    expected = sum(tree_nbytes(outputs) for _, outputs in stages.values())
    with atomic_h5(path, expected) as h5:
        h5.attrs["schema_version"] = RESULTS_SCHEMA
        for key, value in attrs.items():
            h5.attrs[key] = value
        group = h5.create_group("stages")
        for name, (key, outputs) in stages.items():
            stage = group.create_group(name)
            stage.attrs["key"] = key
            write_tree(stage, outputs)
        summary_group = h5.create_group("summary")
        for key, value in summary.items():
            summary_group.attrs[key] = "null" if value is None else np.asarray(value) if isinstance(
                value, (list, tuple)) else value


def read_summary(path: Path) -> dict[str, Any]:
    """The /summary attributes of a ``results.h5``.

    Parameters
    ----------
    path : Path
        A ``results.h5`` written by :func:`write_results`.
    """
    try:
        with h5py.File(path, "r") as h5:
            return dict(read_tree(h5["summary"]))
    except (OSError, KeyError) as exc:
        raise FormatError(f"{path}: no readable /summary ({exc})") from exc


def _without_key(tree: dict[str, Any]) -> dict[str, Any]:
    tree.pop("key", None)
    return tree
