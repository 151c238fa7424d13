"""The session file: one impact test in one HDF5 file.

Layout (schema 1.x)::

    /                 attrs: schema_version, complete
    /daq              data (n_channels, n_samples) float64, SI units
                      attrs: sample_rate, trigger_index, complete;
                      channel_name/kind/unit/sensitivity/position/direction (one entry per row)
    /camera           either dataset `frames` (n_frames, height, width) (video_mode="copy"),
                      or attr `source` = path of the Photron header relative to this file
                      (video_mode="link"); attrs fps, effective_bits, mm_per_px, trigger_frame,
                      complete, and the header's fields under /camera/header
    /trigger          attrs time, source, level, double_hit; dataset hit_times
    /structure        attr `yaml`: the nominal model the test is of, plus its scalars as attrs
    /config           attr `yaml`: the config text that produced the file
    /provenance       attrs software, version, time, host, python, command
    /truth            (simulated tests only) scalars as attrs, arrays as datasets, mappings as groups

Writes are atomic: the file is written beside its final name and renamed
when complete.

Reading is confined: a session file is a file from elsewhere, so the files it makes the reader
open (a linked video, an HDF5 external link, external raw storage, a virtual dataset's sources)
must lie in its own folder or below it unless the caller trusts it (`drivers.storage.h5confine`); and the
sizes it declares are checked against `drivers.limits` before anything is allocated.
"""
from __future__ import annotations

import datetime as _dt
import getpass
import math
import platform
import socket
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml

from fullfield.drivers.config import safe_load
from fullfield.drivers.storage.disk_array import DiskArray, copy_dataset
from fullfield.drivers.errors import FormatError
from fullfield.drivers.storage.h5confine import ALLOW_EXTERNAL_HINT, check_confined, inside_folder
from fullfield.drivers.storage.h5write import atomic_h5
from fullfield.drivers.limits import MAX_CHANNELS, MAX_FRAMES, MAX_SAMPLE_RATE_HZ, MAX_SAMPLES, check_fits_memory
from fullfield.drivers.records import ChannelInfo, DaqRecord, TriggerEvent, VideoRecord
from fullfield.drivers.version import package_version

__all__ = [
    "SCHEMA_VERSION", "Session", "check_daq_shape", "open_h5",
    "read_daq_group", "read_session", "read_tree", "read_whole", "write_daq_group", "write_session", "write_tree",
]

SCHEMA_VERSION = "1.0"
_MAJOR = SCHEMA_VERSION.split(".")[0]


@dataclass
class Session:
    """A session file's contents.

    ``video.frames`` reads lazily from the file (or the linked ``.mraw``), so
    keep the session open while using them: use it as a context manager or
    call `close`.

    Parameters
    ----------
    path : pathlib.Path
        The session file read.
    schema_version : str
        Its ``schema_version`` attribute (``"1.0"``...).
    daq : DaqRecord or None
        The /daq group, None when the file has none.
    video : VideoRecord or None
        The /camera group: frames stored in the file, or the linked Photron
        video opened lazily; None when the file has none.
    trigger : TriggerEvent or None
        The /trigger group, None when the file has none.
    structure : dict
        The nominal model of the tested structure (the YAML of /structure).
    config_text : str
        The YAML config that produced the test.
    provenance : dict
        The attributes of /provenance (software, version, time, host, user,
        python, command).
    truth : dict or None
        True parameters of a simulated test (/truth), None for a real test.
    complete : bool
        False when the test was interrupted and the file holds partial records.
    _handles : list
        Open HDF5 file and videos that `close` closes (internal).
    """

    path: Path
    schema_version: str
    daq: DaqRecord | None
    video: VideoRecord | None
    trigger: TriggerEvent | None
    structure: dict[str, Any]
    config_text: str
    provenance: dict[str, Any]
    truth: dict[str, Any] | None
    complete: bool = True
    _handles: list = field(default_factory=list, repr=False)

    def close(self) -> None:
        """Close the HDF5 file and any linked video."""
        for handle in self._handles:
            handle.close()
        self._handles.clear()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_session(
    path: str | Path,
    *,
    daq: DaqRecord | None,
    video: VideoRecord | None,
    trigger: TriggerEvent | None,
    structure: Mapping[str, Any],
    config_text: str = "",
    truth: Mapping[str, Any] | None = None,
    video_mode: str = "link",
    command: str | None = None,
    extend: Callable[[h5py.File], None] | None = None,
) -> Path:
    """Write one test to the session file `path`, atomically.

    Parameters
    ----------
    path : str or Path
        The ``.h5`` file to create (replaced only once the new one is complete).
    daq : DaqRecord or None
        The DAQ's channels.
    video : VideoRecord or None
        The camera's video. With ``video_mode="link"`` its ``source`` (a
        Photron header path) is stored relative to the session file; with
        ``"copy"``, or when the video has no source, the frames are copied in.
    trigger : TriggerEvent or None
        What started the test.
    structure : mapping
        The nominal model of the tested structure (plain values, YAML-able).
    config_text : str
        The YAML config that produced the test.
    truth : mapping, optional
        True parameters of a simulated test: name -> scalar, text, array or
        nested mapping.
    video_mode : {"link", "copy"}
        How the video is stored.
    command : str, optional
        The command line that made the file, for the provenance.
    extend : callable, optional
        ``extend(h5)`` adds groups to the open file before it is written (the roving hits).

    Returns
    -------
    Path
        The written file.
    """
    if video_mode not in ("link", "copy"):
        raise FormatError(f"video_mode must be 'link' or 'copy', got {video_mode!r}")
    final = Path(path)
    complete = all(r is None or r.complete for r in (daq, video))
    copied = video is not None and (video_mode == "copy" or video.source is None)
    expected = (0 if daq is None else daq.data.nbytes) + (
        int(np.prod(video.frames.shape)) * np.dtype(video.frames.dtype).itemsize
        if copied and video is not None else 0)  # `copied` implies a video: said again for mypy
    with atomic_h5(final, expected) as h5:
        h5.attrs["schema_version"] = SCHEMA_VERSION
        h5.attrs["complete"] = complete
        if daq is not None:
            write_daq_group(h5.create_group("daq"), daq)
        if video is not None:
            _write_video(h5.create_group("camera"), video, video_mode, final.parent)
        if trigger is not None:
            _write_trigger(h5.create_group("trigger"), trigger)
        _write_structure(h5.create_group("structure"), structure)
        h5.create_group("config").attrs["yaml"] = config_text
        _write_provenance(h5.create_group("provenance"), command)
        if truth is not None:
            write_tree(h5.create_group("truth"), truth)
        if extend is not None:
            extend(h5)
    return final


def read_session(path: str | Path, *, allow_external: bool = False,
                 allow_external_video: bool | None = None) -> Session:
    """Open a session file.

    Parameters
    ----------
    path : str or Path
        The ``.h5`` session file; it stays open (for the lazy frames) until
        the returned `Session` is closed.
    allow_external : bool
        Follow what the file names outside its own folder (and the folders below it): a linked
        video, an HDF5 external link, external raw storage, a virtual dataset's source files.
        False by default: a session file received from elsewhere must not make the reader open
        whatever path it names (`check_confined`).
    allow_external_video : bool or None
        Deprecated alias of `allow_external` (the name before external links were confined
        too); True means the same as ``allow_external=True``.

    Returns
    -------
    Session
        The file's contents.

    Raises
    ------
    FormatError
        When the file is missing, not HDF5, of an unknown major schema
        version, or lacks a required group; when it names a file outside its folder
        (a linked video, an external link, external storage, a virtual dataset's source) and
        `allow_external` is False; when a dataset declares more samples, channels or frames than
        `drivers.limits` allows, or more than fits in memory.
    """
    if allow_external_video is not None:
        warnings.warn("read_session(allow_external_video=...) is deprecated; use allow_external=...",
                      DeprecationWarning, stacklevel=2)
        allow_external = allow_external or bool(allow_external_video)
    path = Path(path)
    h5 = open_h5(path, allow_external=allow_external)
    handles: list = [h5]
    try:
        version = h5.attrs.get("schema_version")
        if version is None:
            raise FormatError(f"{path}: no schema_version attribute on the root; not a fullfield session file")
        version = _text(version)
        if version.split(".")[0] != _MAJOR:
            raise FormatError(
                f"{path}: session schema version {version} is not supported (this fullfield reads "
                f"{_MAJOR}.x); update fullfield to read it"
            )
        for required in ("structure", "config", "provenance"):
            if required not in h5:
                raise FormatError(f"{path}: group /{required} is missing")
        daq = read_daq_group(h5["daq"], path) if "daq" in h5 else None
        video = _read_video(h5["camera"], path, handles, allow_external) if "camera" in h5 else None
        trigger = _read_trigger(h5["trigger"], path) if "trigger" in h5 else None
        structure = safe_load(_text(h5["structure"].attrs["yaml"])) or {}
        config_text = _text(h5["config"].attrs.get("yaml", ""))
        provenance = {k: _plain(v) for k, v in h5["provenance"].attrs.items()}
        truth = read_tree(h5["truth"]) if "truth" in h5 else None
        complete = bool(h5.attrs.get("complete", True))
    except FormatError:
        for handle in handles:
            handle.close()
        raise
    except (KeyError, ValueError, TypeError, yaml.YAMLError) as exc:
        for handle in handles:
            handle.close()
        raise FormatError(f"{path}: malformed session file ({exc})") from exc
    return Session(path, version, daq, video, trigger, structure, config_text, provenance, truth,
                   complete, handles)


def open_h5(path: Path, *, allow_external: bool = False) -> h5py.File:
    """Open a session file for reading, confined to its folder (`check_confined`).

    Parameters
    ----------
    path : pathlib.Path
        The file to open read-only.
    allow_external : bool
        Follow external links, external raw storage and virtual-dataset sources outside the
        file's folder (the caller trusts the file).

    Returns
    -------
    h5py.File
        The open file; the caller closes it.

    Raises
    ------
    FormatError
        Naming the file when it is missing or not HDF5, or (as `check_confined`) when it names
        a file outside its folder and `allow_external` is False.
    """
    if not path.is_file():
        raise FormatError(f"{path}: session file not found")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: not an HDF5 session file ({exc})") from exc
    try:
        check_confined(h5, path.parent, allow_external, path)
    except BaseException:
        h5.close()
        raise
    return h5


# -- what an HDF5 file makes the reader open -----------------------------------
def write_tree(group: h5py.Group, tree: Mapping[str, Any]) -> None:
    """Store a mapping in `group`: scalars and text as attributes, arrays as datasets, mappings as groups.

    Parameters
    ----------
    group : h5py.Group
        Open, writable group that receives the entries.
    tree : mapping
        Name -> value: None (stored as the text ``"null"``), scalar, text,
        array-like (lists of text or mappings are stored as YAML text), a
        `drivers.storage.disk_array.DiskArray` (copied a block at a time, chunked and
        compressed) or nested mapping; a ``/`` in a name is stored as ``|``.
    """
    for key, value in tree.items():
        key = str(key).replace("/", "|")  # a "/" would nest groups
        if isinstance(value, DiskArray):
            copy_dataset(group, key, value)
        elif isinstance(value, Mapping):
            write_tree(group.create_group(key), value)
        elif value is None:
            group.attrs[key] = "null"
        elif isinstance(value, (str, bool, int, float, np.generic)):
            group.attrs[key] = value
        else:
            try:
                array = np.asarray(value)
            except ValueError:  # ragged nesting
                array = np.asarray(None, dtype=object)
            if array.dtype.kind in "USO":
                # Lists of text or of mappings (e.g. a Photron header's nested blocks).
                group.attrs[key] = yaml.safe_dump(_yaml_safe(value))
            else:
                group.create_dataset(key, data=array)


def read_tree(group: h5py.Group, lazy_bytes: int | None = None) -> dict[str, Any]:
    """Inverse of `write_tree`.

    Parameters
    ----------
    group : h5py.Group
        Group written by `write_tree`; attributes, datasets (read whole into
        memory) and subgroups become the entries of the returned dict.
    lazy_bytes : int, optional
        A 2-D dataset larger than this many bytes comes back as a `DiskArray` of the file
        (read by blocks when used) instead of an array; None: every dataset is read whole.

    Returns
    -------
    dict
        Name -> value, as given to `write_tree`.

    Raises
    ------
    FormatError
        When a dataset to read whole would not fit in the memory available (`read_whole`).
    """
    out: dict[str, Any] = {k: _plain(v) for k, v in group.attrs.items()}
    for key, item in group.items():
        if isinstance(item, h5py.Group):
            out[key] = read_tree(item, lazy_bytes)
        elif lazy_bytes is not None and item.ndim == 2 and item.size * item.dtype.itemsize > lazy_bytes:
            out[key] = DiskArray(item.file.filename, item.name)
        else:
            out[key] = read_whole(item, f"{item.file.filename}: dataset {item.name}")
    return {k: (None if isinstance(v, str) and v == "null" else v) for k, v in out.items()}


def read_whole(dataset: h5py.Dataset, where: str) -> np.ndarray:
    """A dataset read into memory, refused first when it would not fit (`drivers.limits.check_fits_memory`).

    An HDF5 dataset may declare any shape without storing a byte (h5py fills the rest on
    reading), so its size is what it declares, checked before the allocation.

    Parameters
    ----------
    dataset : h5py.Dataset
        The dataset.
    where : str
        The file and dataset, as the error names them.

    Returns
    -------
    numpy.ndarray
        Its values.

    Raises
    ------
    FormatError
        When the dataset would not fit in the memory available, with the estimate.
    """
    check_fits_memory(float(np.prod(dataset.shape, dtype=float)) * dataset.dtype.itemsize,
                      f"{where} (shape {dataset.shape}, {dataset.dtype})")
    return dataset[()]


# -- groups ------------------------------------------------------------------
def write_daq_group(group: h5py.Group, daq: DaqRecord) -> None:
    """Store `daq` in `group` with the layout of /daq (also used for each roving hit).

    Parameters
    ----------
    group : h5py.Group
        Open, writable, empty group.
    daq : DaqRecord
        The record: its data (n_channels, n_samples) become dataset ``data``,
        its rate, trigger index, completeness and channel metadata attributes.
    """
    # Fletcher-32 checksums on every chunk: a flipped bit is found on reading, not analysed.
    group.create_dataset("data", data=daq.data, chunks=(1, min(daq.n_samples, 65536)) if daq.n_samples else None,
                         fletcher32=bool(daq.n_samples))
    group.attrs["sample_rate"] = daq.sample_rate
    group.attrs["trigger_index"] = daq.trigger_index
    group.attrs["complete"] = daq.complete
    group.attrs["channel_name"] = [c.name for c in daq.channels]
    group.attrs["channel_kind"] = [c.kind for c in daq.channels]
    group.attrs["channel_unit"] = [c.unit for c in daq.channels]
    group.attrs["channel_direction"] = [c.direction for c in daq.channels]
    group.attrs["channel_sensitivity"] = np.array([c.sensitivity for c in daq.channels], float)
    group.attrs["channel_position"] = np.array(
        [np.nan if c.position is None else c.position for c in daq.channels], float
    )


def read_daq_group(group: h5py.Group, path: Path) -> DaqRecord:
    """The `DaqRecord` stored in `group` by `write_daq_group`; `path` names the file in errors.

    The declared sizes and the rate are checked against `drivers.limits` before the samples
    are read (a dataset may declare 10^12 samples and store none).

    Parameters
    ----------
    group : h5py.Group
        Group written by `write_daq_group`.
    path : pathlib.Path
        The file it is in, named in the `FormatError` of an invalid record.

    Returns
    -------
    DaqRecord
        The record, its samples read into memory.

    Raises
    ------
    FormatError
        When an attribute is impossible (a rate that is not finite, not positive or over
        `MAX_SAMPLE_RATE_HZ`, a sensitivity that is not finite positive...), the data declares
        more than `MAX_CHANNELS` channels or `MAX_SAMPLES` samples or would not fit in memory,
        holds no real numbers, or cannot be read (a checksum error).
    """
    names = [_text(n) for n in group.attrs["channel_name"]]
    kinds = [_text(n) for n in group.attrs["channel_kind"]]
    units = [_text(n) for n in group.attrs["channel_unit"]]
    directions = [_text(n) for n in group.attrs["channel_direction"]]
    where = f"{path}: /{group.name.strip('/')}"
    sens = _real_array(group.attrs["channel_sensitivity"], f"{where}: channel_sensitivity")
    pos = _real_array(group.attrs["channel_position"], f"{where}: channel_position")
    lengths = {len(names), len(kinds), len(units), len(directions), sens.size, pos.size}
    if len(lengths) != 1:
        raise FormatError(f"{where}: the channel attributes list {sorted(lengths)} channels: one value per channel "
                          "in each")
    channels = tuple(
        ChannelInfo(n, k, u, float(s), None if np.isnan(p) else float(p), d)
        for n, k, u, s, p, d in zip(names, kinds, units, sens, pos, directions)
    )
    rate = float(group.attrs["sample_rate"])
    if not (math.isfinite(rate) and 0 < rate <= MAX_SAMPLE_RATE_HZ):
        raise FormatError(f"{where}: sample rate {rate!r} Hz is not a finite rate below {MAX_SAMPLE_RATE_HZ / 1e9:g} "
                          f"GHz (fullfield's limit, MAX_SAMPLE_RATE_HZ = {MAX_SAMPLE_RATE_HZ:g} in drivers/limits.py)")
    trigger = _index(group.attrs["trigger_index"], f"{where}: trigger index")
    bad = [n for n, s in zip(names, sens) if not (math.isfinite(s) and s > 0)]
    if bad:
        raise FormatError(f"{where}: channel(s) {', '.join(bad)} have no finite positive sensitivity")
    dataset = group["data"]
    if not isinstance(dataset, h5py.Dataset):
        raise FormatError(f"{where}/data is a {type(dataset).__name__}, not a dataset of samples")
    if dataset.dtype.kind not in "fiu":
        raise FormatError(f"{where}/data holds {dataset.dtype} values; DAQ samples are real numbers")
    check_daq_shape(dataset.shape, f"{where}/data", dataset.dtype.itemsize)
    if dataset.shape[0] != len(channels):
        raise FormatError(f"{where}/data has {dataset.shape[0]} rows but {len(channels)} channels are described")
    try:
        data = dataset[()]
    except OSError as exc:
        # What h5py says when a chunk's Fletcher-32 checksum does not match.
        raise FormatError(f"{where}/data cannot be read: the file is damaged "
                          f"(checksum or read error: {exc})") from exc
    try:
        return DaqRecord(data=data, sample_rate=rate, channels=channels, trigger_index=trigger,
                         complete=bool(group.attrs.get("complete", True)))
    except FormatError as exc:
        raise FormatError(f"{path}: /daq: {exc}") from exc


def check_daq_shape(shape: tuple[int, ...], where: str, itemsize: int = 8) -> None:
    """Refuse DAQ samples of shape (n_channels, n_samples) beyond `drivers.limits`, before reading them.

    Parameters
    ----------
    shape : tuple of int
        The declared shape.
    where : str
        The file and dataset, as the error names them.
    itemsize : int
        Bytes per stored sample (the samples are read, then made float64).

    Raises
    ------
    FormatError
        When the shape is not 2-D, declares more than `MAX_CHANNELS` channels or `MAX_SAMPLES`
        samples per channel, or would not fit in the memory available.
    """
    if len(shape) != 2:
        raise FormatError(f"{where} has shape {shape}; DAQ samples are (n_channels, n_samples)")
    n_channels, n_samples = (int(n) for n in shape)
    if n_channels > MAX_CHANNELS:
        raise FormatError(f"{where} declares {n_channels} channels, over fullfield's limit of {MAX_CHANNELS} "
                          "(MAX_CHANNELS in drivers/limits.py)")
    if n_samples > MAX_SAMPLES:
        raise FormatError(f"{where} declares {n_samples} samples per channel, over fullfield's limit of "
                          f"{MAX_SAMPLES} (MAX_SAMPLES in drivers/limits.py)")
    # As read, plus the float64 copy a DaqRecord makes of any other type.
    per_sample = itemsize + (8 if itemsize != 8 else 0)
    check_fits_memory(float(n_channels) * n_samples * per_sample, f"{where} ({n_channels} x {n_samples} samples)")


def _real_array(value: Any, where: str) -> np.ndarray:
    """A 1-D array of real numbers stored as an attribute, or a FormatError naming `where`."""
    array = np.atleast_1d(np.asarray(value))
    if array.ndim != 1 or np.iscomplexobj(array) or array.dtype.kind not in "fiub":
        raise FormatError(f"{where} holds {array.dtype} values of shape {array.shape}; expected real numbers, "
                          "one per channel")
    return array.astype(float)


def _index(value: Any, where: str) -> int:
    """An index stored as an attribute: integral, or a FormatError naming `where`."""
    number = float(value)
    if not (math.isfinite(number) and number == int(number) and number >= 0):
        raise FormatError(f"{where} {number:g} is not a whole number >= 0")
    return int(number)


def _write_video(group: h5py.Group, video: VideoRecord, mode: str, base: Path) -> None:
    group.attrs["fps"] = video.fps
    group.attrs["effective_bits"] = video.effective_bits
    group.attrs["mm_per_px"] = np.nan if video.mm_per_px is None else video.mm_per_px
    group.attrs["trigger_frame"] = video.trigger_frame
    group.attrs["complete"] = video.complete
    write_tree(group.create_group("header"), video.header)
    if mode == "link" and video.source is not None:
        source = Path(video.source).resolve()
        try:
            stored = source.relative_to(base.resolve())
        except ValueError:
            stored = source
        group.attrs["source"] = str(stored)
        return
    n, h, w = video.frames.shape
    frames = np.asarray(video.frames[0:1])
    dataset = group.create_dataset("frames", shape=(n, h, w), dtype=frames.dtype, chunks=(1, h, w), fletcher32=True)
    step = max(1, (64 << 20) // max(1, h * w * frames.dtype.itemsize))
    for start in range(0, n, step):
        dataset[start:start + step] = np.asarray(video.frames[start:start + step])


def _read_video(group: h5py.Group, path: Path, handles: list, allow_external: bool = False) -> VideoRecord:
    header = read_tree(group["header"]) if "header" in group else {}
    mm = float(group.attrs["mm_per_px"])
    fps = float(group.attrs["fps"])
    if not (np.isnan(mm) or (math.isfinite(mm) and mm > 0)):
        raise FormatError(f"{path}: /camera: image scale {mm!r} mm/px is not a finite positive scale")
    if not (math.isfinite(fps) and fps > 0):
        raise FormatError(f"{path}: /camera: frame rate {fps!r} fps is not a finite positive rate")
    trigger_frame = _index(group.attrs["trigger_frame"], f"{path}: /camera: trigger frame")
    bits = _index(group.attrs["effective_bits"], f"{path}: /camera: effective bits")
    if not 1 <= bits <= 16:
        raise FormatError(f"{path}: /camera: {bits} effective bits per pixel; a camera records 1 to 16")
    source = None
    if "frames" in group:
        frames = group["frames"]
        # Read lazily, a frame at a time, but a declared length of 10^12 frames would still
        # send the analysis through them.
        if not isinstance(frames, h5py.Dataset) or frames.ndim != 3:
            raise FormatError(f"{path}: /camera/frames is not a dataset of shape (n_frames, height, width)")
        if frames.shape[0] > MAX_FRAMES:
            raise FormatError(f"{path}: /camera/frames declares {frames.shape[0]} frames, over fullfield's limit "
                              f"of {MAX_FRAMES} (MAX_FRAMES in drivers/limits.py)")
    elif "source" in group.attrs:
        source_path = Path(_text(group.attrs["source"]))
        if not source_path.is_absolute():
            source_path = path.parent / source_path
        if not allow_external and not inside_folder(source_path, path.parent):
            raise FormatError(f"{path}: /camera links the video {source_path}, outside the session file's folder; "
                              "a session file only opens videos beside or below it: move the video there, or "
                              f"pass {ALLOW_EXTERNAL_HINT} if you trust the file")
        from fullfield.drivers.formats.photron import open_video  # the codec is only needed for linked videos

        video_file = open_video(source_path)
        handles.append(video_file)
        if not math.isclose(video_file.fps, fps, rel_tol=1e-6):
            raise FormatError(f"{path}: /camera says {fps:g} fps but its linked video {source_path.name} says "
                              f"{video_file.fps:g}: the link points at another recording")
        if video_file.effective_bits != bits:
            raise FormatError(f"{path}: /camera says {bits} effective bits but its linked video {source_path.name} "
                              f"says {video_file.effective_bits}: the link points at another recording")
        frames = video_file.frames
        source = str(source_path)
    else:
        raise FormatError(f"{path}: /camera holds neither frames nor a source video")
    return VideoRecord(
        frames=frames,
        fps=fps,
        effective_bits=bits,
        mm_per_px=None if np.isnan(mm) else mm,
        trigger_frame=trigger_frame,
        source=source,
        header=header,
        complete=bool(group.attrs.get("complete", True)),
    )


def _write_trigger(group: h5py.Group, trigger: TriggerEvent) -> None:
    group.attrs["time"] = trigger.time
    group.attrs["source"] = trigger.source
    group.attrs["level"] = np.nan if trigger.level is None else trigger.level
    group.attrs["double_hit"] = trigger.double_hit
    group.create_dataset("hit_times", data=np.asarray(trigger.hit_times, float))


def _read_trigger(group: h5py.Group, path: Path) -> TriggerEvent:
    level = float(group.attrs["level"])
    hits = group["hit_times"]
    if hits.size > MAX_SAMPLES:  # one per hit; a file may declare any number and store none
        raise FormatError(f"{path}: /trigger/hit_times declares {hits.size} hits, over fullfield's limit of "
                          f"{MAX_SAMPLES} (MAX_SAMPLES in drivers/limits.py)")
    return TriggerEvent(
        time=float(group.attrs["time"]),
        source=_text(group.attrs["source"]),
        level=None if np.isnan(level) else level,
        double_hit=bool(group.attrs["double_hit"]),
        hit_times=tuple(float(t) for t in read_whole(hits, f"{path}: /trigger/hit_times")),
    )


def _write_structure(group: h5py.Group, structure: Mapping[str, Any]) -> None:
    plain = _yaml_safe(dict(structure))
    group.attrs["yaml"] = yaml.safe_dump(plain, sort_keys=False)
    for key, value in plain.items():
        if isinstance(value, (str, bool, int, float)):
            group.attrs[key] = value


def _write_provenance(group: h5py.Group, command: str | None) -> None:
    group.attrs["software"] = "fullfield"
    group.attrs["version"] = package_version()
    group.attrs["time"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    group.attrs["host"] = socket.gethostname()
    group.attrs["user"] = _user()
    group.attrs["python"] = platform.python_version()
    group.attrs["command"] = command if command is not None else " ".join(sys.argv)


# -- small helpers -----------------------------------------------------------
def _user() -> str:
    try:
        return getpass.getuser()
    except Exception:  # no user name in some containers: provenance is best effort
        return "unknown"


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "OS":
            return [_plain(v) for v in value.tolist()]
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def _yaml_safe(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _yaml_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_yaml_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _yaml_safe(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    return str(value)
