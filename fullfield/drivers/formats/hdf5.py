"""Plain HDF5 DAQ files (h5py): a dataset per channel, or a 2-D array with a column per channel.

A source in the channel map is a dataset path (``/force``): a 1-D dataset per channel, or a
column of a 2-D array (the map's ``column``; the samples axis the longer one, or the map's
``samples_axis``). The rate comes from the map or from an attribute `RATE_ATTRIBUTES`
(``sample_rate``, ``fs``, ``sampling_rate`` or ``dt``) of the dataset or of the file's root.

A file from elsewhere is not trusted to make the reader open other files: its external links,
external raw storage and virtual datasets are refused unless the caller allows them
(`drivers.storage.h5confine.check_confined`). Every channel's length and the memory they need
are checked before the samples are read. A fullfield session file (an HDF5 file with a ``/daq``
group) is read by `daq_files.read_daq_file` itself, without a map.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from fullfield.drivers.errors import ConfigError, FormatError
from fullfield.drivers.formats.channel_map import ChannelMap, ChannelSpec
from fullfield.drivers.formats.daq_common import (
    RATE_LIMIT, RawChannel, check_length, check_rate, check_record_fits, one_line_reason, short_listing,
)
from fullfield.drivers.limits import MAX_SAMPLE_RATE_HZ
from fullfield.drivers.storage.h5confine import check_confined

__all__ = ["RATE_ATTRIBUTES", "read_hdf5"]

# HDF5 attributes that may hold the sample rate, in the order they are looked for ("dt": 1/rate).
RATE_ATTRIBUTES = ("sample_rate", "fs", "sampling_rate", "dt")


def read_hdf5(path: Path, channel_map: ChannelMap, allow_external: bool = False) -> list[RawChannel]:
    """Read the channels of a plain HDF5 file that the map names, as the file holds them.

    Parameters
    ----------
    path : Path
        The HDF5 file.
    channel_map : ChannelMap
        Each channel's source (a dataset path), column and unit.
    allow_external : bool
        Read a file that names other files (external links, external raw storage, virtual
        datasets); refused when False.

    Returns
    -------
    list of RawChannel
        One per entry of the map, in its order; the rate from the dataset's attributes, else
        the root's, else None.

    Raises
    ------
    FormatError
        On a damaged file, one naming other files (unless `allow_external`), a dataset of other
        than real numbers, a rate attribute that is not a positive number or is over the limit,
        a channel over `drivers.limits.MAX_SAMPLES` or a record that would not fit in memory.
    ConfigError
        On a source that is not a dataset of the file (the error lists the datasets), or a
        column or samples axis that does not fit the dataset's shape.
    """
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: damaged HDF5 file ({one_line_reason(exc)})") from exc
    with h5:
        check_confined(h5, None, allow_external, path)
        root_rate = _rate_attribute(h5.attrs, path, "the file root")
        # Every channel's layout, rate and declared length first; the samples once all are known to fit.
        picked = []
        for spec in channel_map.channels:
            item = h5.get(spec.source)
            if not isinstance(item, h5py.Dataset):
                raise ConfigError(f"{path}: no dataset {spec.source!r} (channel {spec.name!r}; datasets: "
                                  f"{short_listing(_datasets(h5))})")
            if item.dtype.kind not in "iuf":
                raise FormatError(f"{path}: dataset {spec.source!r} holds {item.dtype} values, not real numbers")
            rate = _rate_attribute(item.attrs, path, spec.source)
            axis = _hdf5_axis(path, item, spec, channel_map.samples_axis)
            n_samples = item.shape[0] if axis is None else item.shape[axis]
            check_length(f"{path}: dataset {spec.source!r} (channel {spec.name!r})", n_samples)
            picked.append((spec, item, axis, rate, n_samples))
        check_record_fits(path, [n for *_, n in picked])
        out = []
        for spec, item, axis, rate, _ in picked:
            looked = f"attributes {', '.join(RATE_ATTRIBUTES)} on {spec.source!r} and on the file root"
            out.append(RawChannel(_hdf5_samples(item, spec, axis), rate if rate is not None else root_rate, looked))
    return out


def _hdf5_axis(path: Path, dataset: h5py.Dataset, spec: ChannelSpec, samples_axis: int | None) -> int | None:
    """The axis over samples of a channel's dataset (None: 1-D), its shape and column checked."""
    where = f"{path}: dataset {spec.source!r} (channel {spec.name!r})"
    if dataset.ndim == 1:
        if spec.column is not None:
            raise ConfigError(f"{where} is 1-D; column is only for 2-D datasets")
        return None
    if dataset.ndim != 2:
        raise ConfigError(f"{where} has shape {dataset.shape}; a channel is a 1-D dataset or a column "
                          "of a 2-D one")
    if spec.column is None:
        raise ConfigError(f"{where} is 2-D, shape {dataset.shape}; give the channel's column")
    axis = samples_axis
    if axis is None:
        if dataset.shape[0] == dataset.shape[1]:
            raise ConfigError(f"{where} is square, shape {dataset.shape}; give samples_axis (0 or 1) in "
                              "the channel map")
        axis = int(np.argmax(dataset.shape))  # more samples than channels, by far, in any DAQ file
    across = dataset.shape[1 - axis]
    if spec.column >= across:
        raise ConfigError(f"{where}: column {spec.column} is out of range; it has {across} columns "
                          f"(0 to {across - 1}) across samples axis {axis}")
    return axis


def _hdf5_samples(dataset: h5py.Dataset, spec: ChannelSpec, axis: int | None) -> np.ndarray:
    if axis is None:
        return np.asarray(dataset[()], dtype=float)
    picked = dataset[:, spec.column] if axis == 0 else dataset[spec.column, :]
    return np.asarray(picked, dtype=float)


def _rate_attribute(attrs: Any, path: Path, where: str) -> float | None:
    for key in RATE_ATTRIBUTES:
        if key not in attrs:
            continue
        value = np.asarray(attrs[key])
        if value.size != 1 or value.dtype.kind not in "iuf":
            raise FormatError(f"{path}: attribute {key!r} of {where} is {attrs[key]!r}, not a number")
        number = float(value.reshape(()))
        if not (math.isfinite(number) and number > 0):
            raise FormatError(f"{path}: attribute {key!r} of {where} must be positive, got {number}")
        if key == "dt":
            # Compared as an interval: 1/dt of a subnormal dt overflows.
            if number < 1.0 / MAX_SAMPLE_RATE_HZ:
                raise FormatError(f"{path}: attribute 'dt' of {where} is {number:g} s, a sample rate over "
                                  f"{RATE_LIMIT}")
            return 1.0 / number
        return check_rate(number, f"{path}: attribute {key!r} of {where} is {number:g}")
    return None


def _datasets(h5: h5py.File) -> list[str]:
    names: list[str] = []
    h5.visititems(lambda name, obj: names.append("/" + name) if isinstance(obj, h5py.Dataset) else None)
    return names
