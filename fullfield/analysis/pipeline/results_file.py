"""``results.h5``: the outputs of every stage of ``analyze``, and its headline summary.

Layout::

    /                 attrs: schema_version, input (the analysed session or video), input_complete,
                      settings (YAML), run_id (also in report.html's ``fullfield-run-id`` meta),
                      synchronisation (offline recordings only)
    /stages/<name>    one group per stage (dic, frf, ema, update; the update's routes are
                      subgroups: update/camera, update/accelerometer); attr ``key`` is the
                      stage's cache key: a hash of its settings and of every upstream key
    /summary          attrs: the headline figures (identified frequencies and damping,
                      updated global E, location and depth of the largest height
                      reduction, and the errors against /truth when known)

The file describes itself (schema 1.1; `analysis.pipeline.results_schema` holds the table,
``docs/results.md`` the prose):

- every dataset the schema knows has ``units`` and ``long_name`` attributes, and an HDF5
  dimension scale on each axis, so that ``xarray.open_dataset(path, engine="h5netcdf",
  group="stages/frf")`` gives named dimensions (frequency, location, mode, element, frame,
  iteration, ...) with coordinates;
- the scales are extra datasets named after their dimension (``stages/frf/frequency``, a
  copy of ``freq``), marked with the attribute ``fullfield_role = "dimension"``;
  `read_stage` and `read_cached_stages` leave them out, so the outputs read back are the
  outputs written;
- scalars and text stay attributes of their group; an attribute cannot carry attributes,
  so each group's attribute ``units_of`` (JSON: name -> units) gives the units of its
  described scalars (/summary too). ``units_of`` is reserved: no output may be named so.

The file is written whole at the end of a run and published with the report and the UFF
files as one set (`drivers.storage.fileset`); stages whose key is unchanged are carried over from the
previous file (or from the stage cache, `analysis.pipeline.stage_cache`) instead of
recomputed.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.analysis.pipeline.results_schema import (
    DIMENSIONS, INDEX, LABELS, NO_VALUES, dimension_source, field_for, summary_units, units_json,
)
from fullfield.drivers.errors import ArgumentError, FormatError
from fullfield.drivers.storage.disk_array import LAZY_BYTES
from fullfield.drivers.storage.h5write import atomic_h5, holds_records, tree_nbytes
from fullfield.drivers.session import read_tree, write_tree

__all__ = ["DIMENSION_ROLE", "RESULTS_SCHEMA", "ROLE_ATTRIBUTE", "UNITS_OF", "read_cached_stages", "read_stage",
           "read_summary", "write_results"]

#: 1.1 added units, long names, dimension scales and ``units_of``; 1.x files read alike.
RESULTS_SCHEMA = "1.1"
#: The attribute that marks a dataset added as a dimension scale (not an output), and its value.
ROLE_ATTRIBUTE, DIMENSION_ROLE = "fullfield_role", "dimension"
#: The group attribute giving the units of the group's scalar attributes (JSON: name -> units).
UNITS_OF = "units_of"
#: What netCDF readers take for a dimension that has no coordinate values (netCDF-C's own text).
_NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable."


def read_cached_stages(path: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """Stages stored in an earlier ``results.h5``: name -> (key, outputs).

    A missing file gives an empty dict; a damaged one too (it is rewritten),
    since the cache is only a shortcut and never the source of truth.

    Parameters
    ----------
    path : Path
        The ``results.h5`` of an earlier run (it need not exist); one of another major
        schema version gives an empty dict too.

    Returns
    -------
    dict
        Stage name -> (cache key, outputs tree, as `read_stage` gives it); empty when
        the file is missing, unreadable or of another major schema version.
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
            return {name: (str(group.attrs["key"]), _read_outputs(group)) for name, group in stages.items()}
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

    Returns
    -------
    dict or None
        The stage's outputs tree (records larger than
        `drivers.storage.disk_array.LAZY_BYTES` as `DiskArray` of the file), without the
        file's descriptions; None when the file, the stage or that key is not there.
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
            return _read_outputs(group)
    except (OSError, KeyError):
        return None


def write_results(path: Path, stages: Mapping[str, tuple[str, Mapping[str, Any]]],
                  summary: Mapping[str, Any], attrs: Mapping[str, Any]) -> None:
    """Write ``results.h5`` atomically, every described output with its units and axes.

    Parameters
    ----------
    path : Path
        Final file name.
    stages : mapping
        Stage name -> (cache key, outputs tree of scalars, arrays and mappings). The
        dimension scales take their coordinate values from these trees (the ``location`` of
        every stage from ``dic``'s ``positions_m``); where that source is missing, the
        dimension's scale holds no coordinate values.
    summary : mapping
        Headline figures; scalars and 1-D arrays become attributes of /summary.
    attrs : mapping
        Root attributes (the session analysed, the settings' YAML).

    Raises
    ------
    ArgumentError
        When an outputs tree uses a reserved name (``units_of`` anywhere, ``key`` at a
        stage's top level): it would be mistaken for the file's own attributes.
    StorageError
        When the disk refuses the file (`drivers.storage.h5write.atomic_h5`).
    """
    everything = {name: outputs for name, (_, outputs) in stages.items()}
    for name, outputs in everything.items():
        _check_reserved(name, outputs, top=True)
    if UNITS_OF in summary:
        raise ArgumentError(f"the summary uses the reserved name {UNITS_OF!r}; rename that figure")
    expected = sum(tree_nbytes(outputs) for outputs in everything.values())
    with atomic_h5(path, expected, on_disk=any(holds_records(o) for o in everything.values())) as h5:
        h5.attrs["schema_version"] = RESULTS_SCHEMA
        for key, value in attrs.items():
            h5.attrs[key] = value
        group = h5.create_group("stages")
        for name, (key, outputs) in stages.items():
            stage = group.create_group(name)
            stage.attrs["key"] = key
            write_tree(stage, outputs)
            _describe(stage, name, outputs, everything)
        summary_group = h5.create_group("summary")
        for key, value in summary.items():
            summary_group.attrs[key] = "null" if value is None else np.asarray(value) if isinstance(
                value, (list, tuple)) else value
        summary_group.attrs[UNITS_OF] = units_json(summary_units(summary))


def read_summary(path: Path) -> dict[str, Any]:
    """The /summary attributes of a ``results.h5``: the headline figures, without ``units_of``.

    Parameters
    ----------
    path : Path
        A ``results.h5`` written by :func:`write_results`.

    Returns
    -------
    dict
        Figure name -> scalar, text or 1-D array (units: ``docs/results.md``, or the JSON of
        the group's ``units_of`` attribute).

    Raises
    ------
    FormatError
        When the file cannot be read or has no /summary.
    """
    try:
        with h5py.File(path, "r") as h5:
            summary = dict(read_tree(h5["summary"]))
    except (OSError, KeyError) as exc:
        raise FormatError(f"{path}: no readable /summary ({exc})") from exc
    summary.pop(UNITS_OF, None)
    return summary


# -- reading back: the outputs written, without what describes them ---------------------
def _read_outputs(group: h5py.Group) -> dict[str, Any]:
    """A stage group's outputs tree: `read_tree` less the cache key, ``units_of`` and the scales."""
    tree = read_tree(group, lazy_bytes=LAZY_BYTES)
    tree.pop("key", None)
    _strip(group, tree)
    return tree


def _strip(group: h5py.Group, tree: dict[str, Any]) -> None:
    """Remove from `tree` (read from `group`) the attributes and datasets `_describe` added."""
    if UNITS_OF in group.attrs:
        tree.pop(UNITS_OF, None)
    for name, item in group.items():
        if isinstance(item, h5py.Group):
            _strip(item, tree[name])
        elif _is_scale(item):
            tree.pop(name, None)


def _is_scale(dataset: h5py.Dataset) -> bool:
    role = dataset.attrs.get(ROLE_ATTRIBUTE)
    return (role.decode() if isinstance(role, bytes) else role) == DIMENSION_ROLE


def _check_reserved(path: str, tree: Mapping[str, Any], top: bool = False) -> None:
    """Raise an ArgumentError where `tree` uses a name the file keeps for itself."""
    reserved = {UNITS_OF, "key"} if top else {UNITS_OF}
    clash = sorted(reserved & {str(k) for k in tree})
    if clash:
        raise ArgumentError(f"stage output {path}/{clash[0]}: the name {clash[0]!r} is reserved in results.h5 "
                            "(the cache key, the units of the attributes); rename the output")
    for key, value in tree.items():
        if isinstance(value, Mapping):
            _check_reserved(f"{path}/{key}", value)


# -- describing: units, long names and dimension scales ----------------------------------
def _describe(group: h5py.Group, path: str, tree: Mapping[str, Any],
              everything: Mapping[str, Mapping[str, Any]]) -> None:
    """Add units, long names and dimension scales to the outputs `tree` just written in `group`.

    `path` is the group's path below /stages (``"update/camera"``); `everything` holds every
    stage's outputs, where the coordinate values of the dimensions come from.
    """
    datasets: dict[str, tuple[h5py.Dataset, tuple[str, ...]]] = {}
    units_of: dict[str, str | None] = {}
    for key, value in tree.items():
        name = str(key).replace("/", "|")  # as write_tree stores it
        if isinstance(value, Mapping):
            _describe(group[name], f"{path}/{name}", value, everything)
            continue
        field = field_for(path, name)
        if field is None:
            continue  # a new output: written as it is, with no units rather than wrong ones
        units = field.units_in(tree)
        item = group.get(name)
        if isinstance(item, h5py.Dataset):
            if units is not None:
                item.attrs["units"] = units
            item.attrs["long_name"] = field.long_name
            datasets[name] = (item, field.dims)
        else:
            units_of[name] = units
    if any(v is not None for v in units_of.values()):
        group.attrs[UNITS_OF] = units_json(units_of)
    _attach_scales(group, path, datasets, {str(k).replace("/", "|") for k in tree}, everything)


def _attach_scales(group: h5py.Group, path: str, datasets: Mapping[str, tuple[h5py.Dataset, tuple[str, ...]]],
                   taken: set[str], everything: Mapping[str, Mapping[str, Any]]) -> None:
    """Make a dimension scale for each dimension of `datasets` and attach it to their axes.

    netCDF readers take a dataset whole: every axis has its scale, or none has (h5netcdf
    refuses a mix). So a dataset gets its scales only when each of its axes has one of its
    length; else it keeps none and reads with phony dimensions.
    """
    sizes: dict[str, list[int]] = {}
    for dataset, dims in datasets.values():
        if len(dims) == dataset.ndim:
            for axis, dim in enumerate(dims):
                sizes.setdefault(dim, []).append(dataset.shape[axis])
    scales: dict[str, h5py.Dataset] = {}
    for dim, lengths in sizes.items():
        if dim in taken or dim in group:
            continue  # an output of that name: no scale rather than a clash
        scale = _make_scale(group, dim, path, lengths, everything)
        if scale is not None:
            scales[dim] = scale
    for dataset, dims in datasets.values():
        if len(dims) == dataset.ndim and dims and all(
                dim in scales and scales[dim].shape[0] == dataset.shape[axis] for axis, dim in enumerate(dims)):
            for axis, dim in enumerate(dims):
                dataset.dims[axis].attach_scale(scales[dim])


def _make_scale(group: h5py.Group, dim: str, path: str, lengths: list[int],
                everything: Mapping[str, Mapping[str, Any]]) -> h5py.Dataset | None:
    """The dimension scale `dim` in `group`, or None when no dataset there has its length.

    Its length is that of its coordinate values where it has some, else the first of
    `lengths` (the axes that claim it).
    """
    spec = DIMENSIONS[dim]
    source = dimension_source(dim, path)
    values: np.ndarray | None = None
    if source == INDEX:
        values = np.arange(lengths[0], dtype=np.int64)
    elif source == LABELS:
        if len(spec.labels) == lengths[0]:
            values = np.asarray(spec.labels, dtype=object)
    elif source != NO_VALUES:
        values = _lookup(everything, source)
    size = lengths[0] if values is None else values.shape[0]
    if size not in lengths:
        return None  # no axis here has the length of the coordinate it names
    if values is None:
        # A dimension without coordinate values, as netCDF-C writes one: nothing stored.
        scale = group.create_dataset(dim, shape=(size,), dtype="f4")
        scale.make_scale(f"{_NOT_A_VARIABLE}{size:10d}")
    else:
        dtype = h5py.string_dtype() if values.dtype == object else values.dtype
        scale = group.create_dataset(dim, data=values, dtype=dtype)
        scale.make_scale(dim)
        if spec.units is not None:
            scale.attrs["units"] = spec.units
    scale.attrs["long_name"] = spec.long_name
    scale.attrs[ROLE_ATTRIBUTE] = DIMENSION_ROLE
    return scale


def _lookup(everything: Mapping[str, Mapping[str, Any]], source: str) -> np.ndarray | None:
    """The 1-D real array at `source` (``"frf/freq"``) in the stages' outputs, or None."""
    node: Any = everything
    for part in source.split("/"):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    try:
        array = np.asarray(node)
    except (TypeError, ValueError):
        return None
    return array if array.ndim == 1 and array.dtype.kind in "iuf" else None
