"""What ``analyze`` reads: a session file, or an offline video + DAQ file + model."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import BeamSpec, parse_spec
from fullfield.drivers.config import YamlError, safe_load
from fullfield.drivers.devices.nidaq_settings import DEFAULT_FULL_SCALE_V
from fullfield.drivers.errors import FormatError, FullfieldError
from fullfield.drivers.records import DaqRecord, FrameWindow, TriggerEvent, VideoRecord
from fullfield.drivers.session import read_session
from fullfield.drivers.session.roving import read_roving_group

__all__ = ["OVERLOAD_MARGIN", "Inputs", "RecordFlags", "add_roving", "channel_ranges", "check_on_beam", "fingerprint",
           "frame_window", "load_session", "overloaded_channels", "parse_frames", "record_flags"]

#: A DAQ channel whose samples come within this fraction of its input range is taken as overloaded
#: (clipped at the range): its record, and every FRF and pole from it, is not the structure's.
OVERLOAD_MARGIN = 0.01


@dataclass(frozen=True)
class RecordFlags:
    """What the records say of their own quality, read where they are loaded (None: not known).

    `analysis.pipeline.route_status` gives no headline figures from a record flagged here.

    Attributes
    ----------
    double_hit : bool or None
        The trigger saw a second hit after the first (the session's ``/trigger`` ``double_hit``);
        None: not known (a recording made elsewhere, a session without ``/trigger``).
    hit_times : tuple of float
        Time of each hit the trigger saw, s from the trigger (empty: not known).
    overloaded : tuple of str or None
        The DAQ channels whose samples reach within `OVERLOAD_MARGIN` of their input range
        (`overloaded_channels`); None: no channel's range is known.
    roving_double_hits : tuple of float
        Position of each roving-hammer hit whose trigger saw a double hit, m (`add_roving`).
    """

    double_hit: bool | None = None
    hit_times: tuple[float, ...] = ()
    overloaded: tuple[str, ...] | None = None
    roving_double_hits: tuple[float, ...] = ()


@dataclass
class Inputs:
    """The records one analysis runs on.

    Attributes
    ----------
    daq : DaqRecord
        Force and accelerometer channels.
    video : VideoRecord
        The camera's video (frames read lazily).
    structure : BeamSpec
        The nominal model the test is of.
    truth : dict or None
        The true parameters of a simulated test.
    label : str
        What was analysed (a path), for the report.
    identity : str
        A fingerprint of the input files: the cache key every stage starts from.
    complete : bool
        False when the recording was interrupted (the session says so).
    roving_positions : ndarray, shape (n_hits,), or None
        Hit positions of a roving-hammer test of the same structure, m (see `add_roving`).
    roving_hits : list of DaqRecord, or None
        The DAQ block of each roving hit.
    sync : dict or None
        For a recording made elsewhere (`analysis.pipeline.offline.load_offline`): the DAQ
        sample and video frame at the trigger, the image scale (m/px), and where each came
        from (``*_from``: ``"file"``, ``"header"``, ``"stated"``, ``"length"``). None for a
        session, whose own records say.
    scratch : pathlib.Path or None
        A folder for the stages' record-long intermediate files (``analyze`` gives its
        output's ``.cache``): the DIC stage then writes the deflection records there as it
        tracks, and its outputs read them back by blocks (`drivers.storage.disk_array.DiskArray`), so
        the memory does not grow with the recording's length. None: in memory.
    flags : RecordFlags
        What the records say of their own quality (a double hit, an overloaded channel);
        every field "not known" for a recording made elsewhere.
    _closers : list of callable
        Called, without arguments, by :meth:`close` (and on leaving a ``with`` block): they
        close the files the records read from lazily.
    """

    daq: DaqRecord
    video: VideoRecord
    structure: BeamSpec
    truth: dict[str, Any] | None
    label: str
    identity: str
    complete: bool = True
    roving_positions: np.ndarray | None = None
    roving_hits: list[DaqRecord] | None = None
    _closers: list = field(default_factory=list, repr=False)
    sync: dict[str, Any] | None = None
    scratch: Path | None = None
    flags: RecordFlags = field(default_factory=RecordFlags)

    def close(self) -> None:
        for close in self._closers:
            close()
        self._closers.clear()

    def __enter__(self) -> "Inputs":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_session(path: str | Path, *, allow_external: bool = False) -> Inputs:
    """Inputs from a session file written by ``acquire``.

    Parameters
    ----------
    path : str or Path
        The session's HDF5 file; it needs ``/camera``, ``/daq`` and ``/structure`` (``/truth``
        is read when present). It stays open, for the video's frames, until the `Inputs`
        are closed.
    allow_external : bool
        Follow a linked video, HDF5 external links, external raw storage and virtual datasets
        that lie outside the session file's folder (see `drivers.session.read_session`).

    Returns
    -------
    Inputs
        The session's DAQ record, video (frames read lazily), nominal model, truth
        (simulated sessions) and `RecordFlags` (the trigger's double hit, overloaded channels);
        close it (or use ``with``) to close the file.

    Raises
    ------
    AnalysisError
        When the session lacks camera or DAQ data.
    FormatError
        When the file is damaged.
    """
    path = Path(path)
    session = read_session(path, allow_external=allow_external)
    try:
        if session.video is None:
            raise AnalysisError(
                f"{path}: the session has no camera data (/camera); analyze needs a video: record "
                "with a camera, or pass the video with `analyze VIDEO.cihx --daq {path} --model MODEL.yaml`"
            )
        if session.daq is None:
            raise AnalysisError(f"{path}: the session has no DAQ data (/daq); the force is needed for FRFs")
        spec = parse_spec(session.structure, f"{path}:/structure")
        check_on_beam(session.daq, spec, f"{path}:/daq")
    except Exception:
        session.close()
        raise
    complete = session.complete and session.daq.complete and session.video.complete
    return Inputs(session.daq, session.video, spec, session.truth, str(path), fingerprint(path),
                  complete, _closers=[session.close],
                  flags=record_flags(session.trigger, session.daq, session.config_text))


def record_flags(trigger: TriggerEvent | None, daq: DaqRecord, config_text: str = "") -> RecordFlags:
    """What a session's records say of their own quality.

    Parameters
    ----------
    trigger : TriggerEvent or None
        The session's ``/trigger`` (None: the file has none, and a double hit is not known).
    daq : DaqRecord
        Its DAQ record, checked against the channels' input ranges.
    config_text : str
        The lab config the session was recorded with (its ``daq.channels`` ranges,
        `channel_ranges`); empty: the ranges are not known.

    Returns
    -------
    RecordFlags
        The trigger's double hit and hit times, and the overloaded channels (None where no
        channel's range is known).
    """
    ranges = channel_ranges(config_text, daq)
    return RecordFlags(
        double_hit=None if trigger is None else bool(trigger.double_hit),
        hit_times=() if trigger is None else tuple(float(t) for t in trigger.hit_times),
        overloaded=overloaded_channels(daq, ranges) if ranges else None)


def channel_ranges(config_text: str, daq: DaqRecord) -> dict[str, tuple[float, float]]:
    """Each DAQ channel's input range in its SI unit, from the lab config the session keeps.

    A channel of ``daq.channels`` in the config with ``range: R`` (the virtual lab's: +-R V at
    the ADC) spans ``+-R / sensitivity``; ``range: [low, high]`` (the NI-DAQmx backend's) is
    already in the channel's unit; an NI-DAQmx channel without a range spans
    ``+-DEFAULT_FULL_SCALE_V / sensitivity``, as that backend sets it.

    Parameters
    ----------
    config_text : str
        The session's lab config (YAML); one that does not read gives no ranges.
    daq : DaqRecord
        The record: its channels' names and sensitivities (V per SI unit).

    Returns
    -------
    dict
        Channel name -> (low, high) in the channel's unit, for the channels whose range is known.
    """
    try:
        config = safe_load(config_text) if config_text.strip() else None
    except (FullfieldError, YamlError, ValueError, TypeError):
        return {}
    section = config.get("daq") if isinstance(config, dict) else None
    if not isinstance(section, dict) or not isinstance(section.get("channels"), list):
        return {}
    listed = section["channels"]
    nidaq = str(section.get("backend", "")) == "nidaq"
    sensitivity = {c.name: float(c.sensitivity) for c in daq.channels}
    ranges: dict[str, tuple[float, float]] = {}
    for entry in listed:
        if not isinstance(entry, dict) or entry.get("name") not in sensitivity:
            continue
        name, given, sens = str(entry["name"]), entry.get("range"), sensitivity[str(entry["name"])]
        try:
            if isinstance(given, (list, tuple)) and len(given) == 2:
                low, high = float(given[0]), float(given[1])
            elif isinstance(given, (int, float)) and not isinstance(given, bool) and sens > 0:
                low, high = -float(given) / sens, float(given) / sens
            elif given is None and nidaq and sens > 0:
                low, high = -DEFAULT_FULL_SCALE_V / sens, DEFAULT_FULL_SCALE_V / sens
            else:
                continue
        except (TypeError, ValueError):
            continue
        if np.isfinite(low) and np.isfinite(high) and low < high:
            ranges[name] = (low, high)
    return ranges


def overloaded_channels(daq: DaqRecord, ranges: dict[str, tuple[float, float]]) -> tuple[str, ...]:
    """The channels whose samples reach within `OVERLOAD_MARGIN` of their input range.

    Parameters
    ----------
    daq : DaqRecord
        The record.
    ranges : dict
        Channel name -> (low, high) in its unit (`channel_ranges`); channels not in it are
        not checked.

    Returns
    -------
    tuple of str
        Their names, in the record's order (empty: none).
    """
    found = []
    for info, row in zip(daq.channels, daq.data):
        if info.name not in ranges or row.size == 0:
            continue
        low, high = ranges[info.name]
        if row.max() >= high - OVERLOAD_MARGIN * abs(high) or row.min() <= low + OVERLOAD_MARGIN * abs(low):
            found.append(info.name)
    return tuple(found)


def check_on_beam(daq: DaqRecord, structure: BeamSpec, where: str) -> None:
    """Refuse sensors (accelerometers, the hammer) placed off the beam, before any work.

    Parameters
    ----------
    daq : DaqRecord
        The channels; those with a position (m from the beam's left end) are checked.
    structure : BeamSpec
        The beam: positions must lie in ``[0, structure.length]``.
    where : str
        Where the channels came from, for the message (``"test.h5:/daq"``).

    Raises
    ------
    FormatError
        Naming each channel off the beam and its position.
    """
    off = [f"{c.name} at {c.position:g} m" for c in daq.channels
           if c.position is not None and np.isfinite(c.position) and not 0.0 <= c.position <= structure.length]
    odd = [c.name for c in daq.channels if c.position is not None and not np.isfinite(c.position)
           and not np.isnan(c.position)]
    if off or odd:
        raise FormatError(f"{where}: {', '.join(off + [f'{n} at an infinite position' for n in odd])} "
                          f"{'is' if len(off + odd) == 1 else 'are'} off the {structure.length:g} m beam "
                          f"(positions are from its left end, 0 to {structure.length:g} m)")


def fingerprint(*paths: Path) -> str:
    """A short digest of files' paths, sizes and modification times: a cache key for inputs.

    Parameters
    ----------
    *paths : Path
        The files.

    Returns
    -------
    str
        16 hex digits.

    Raises
    ------
    FormatError
        When a file cannot be read.
    """
    digest = hashlib.sha256()
    for path in paths:
        try:
            stat = path.stat()
        except OSError as exc:
            raise FormatError(f"{path}: cannot read ({exc})") from exc
        digest.update(f"{path.resolve()}|{stat.st_size}|{stat.st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


def add_roving(inputs: Inputs, path: str | Path, *, allow_external: bool = False) -> Inputs:
    """Add a roving-hammer test (``acquire --preset roving-hammer``) for the accelerometer route.

    The hits' FRFs at a fixed accelerometer give, by reciprocity, the accelerometer shapes at
    the hit positions (the paper's accelerometer experiment: 9 points).

    Parameters
    ----------
    inputs : Inputs
        The camera test's inputs; updated in place (``roving_positions``, ``roving_hits``,
        ``identity`` and ``complete``) and returned.
    path : str or Path
        The roving-hammer session file (its ``/roving`` group, at least 3 hits).
    allow_external : bool
        Follow what the file names outside its folder (`drivers.session.roving.read_roving_group`).

    Returns
    -------
    Inputs
        `inputs` itself, with ``roving_positions`` and ``roving_hits`` set, and the hits a
        double hit spoiled in ``flags.roving_double_hits``.

    Raises
    ------
    FormatError
        When the file has no /roving group.
    AnalysisError
        When it holds fewer than 3 hits.
    """
    positions, hits, info = read_roving_group(path, allow_external=allow_external)
    if len(hits) < 3:
        raise AnalysisError(f"{path}: {len(hits)} roving hits are too few for shapes; record at least 3")
    length = inputs.structure.length
    outside = [f"{x:g} m" for x in np.asarray(positions, float) if not 0.0 <= x <= length]
    if outside:
        raise FormatError(f"{path}:/roving: hit positions {', '.join(outside)} are off the {length:g} m beam "
                          f"(positions are from its left end, 0 to {length:g} m)")
    for hit in hits:
        check_on_beam(hit, inputs.structure, f"{path}:/roving")
    inputs.roving_positions = positions
    inputs.roving_hits = hits
    doubled = [float(x) for x, double in zip(np.asarray(positions, float), info.get("double_hit", [])) if double]
    inputs.flags = replace(inputs.flags, roving_double_hits=tuple(doubled))
    inputs.identity = hashlib.sha256((inputs.identity + fingerprint(Path(path))).encode()).hexdigest()[:16]
    inputs.complete = inputs.complete and info["complete"]
    return inputs


def parse_frames(text: str, n_frames: int) -> tuple[int, int]:
    """The window ``START:STOP`` of ``--frames`` as ``(start, stop)``, checked against the video.

    Parameters
    ----------
    text : str
        ``START:STOP`` (frame indices, STOP excluded, as a Python slice; either may be left out,
        and a negative one counts from the end).
    n_frames : int
        Frames in the video.

    Returns
    -------
    start, stop : int
        The first frame and one past the last, 0 <= start < stop <= `n_frames` (negative
        values in `text` counted from the end).

    Raises
    ------
    ArgumentError
        For text that is not such a window, or an empty window.
    """
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        bounds = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise ArgumentError(f"--frames {text!r}: give START:STOP, frame indices (STOP excluded), "
                            "e.g. --frames 0:2000") from None
    start, stop, _ = slice(*bounds).indices(n_frames)
    if stop - start < 2:
        raise ArgumentError(f"--frames {text}: the window {start}:{stop} of the video's {n_frames} frames holds "
                            "fewer than 2 frames")
    return start, stop


def frame_window(inputs: Inputs, start: int, stop: int) -> Inputs:
    """`inputs` with only the video's frames ``start .. stop - 1`` (the DAQ record whole).

    The trigger frame moves with the window, so the FRFs still line the video up with the
    DAQ; the window joins the inputs' identity (a cached full-length DIC is not reused).

    Parameters
    ----------
    inputs : Inputs
        The records.
    start, stop : int
        The window (from `parse_frames`).

    Returns
    -------
    Inputs
        A copy whose video holds only those frames (its trigger frame counted from
        `start`) and whose identity names the window, so the stage cache tells it apart.

    Raises
    ------
    ArgumentError
        When the window leaves out the trigger frame (the FRFs need the hit).
    """
    video = inputs.video
    if not start <= video.trigger_frame < stop:
        raise ArgumentError(f"--frames {start}:{stop} leaves out the trigger frame {video.trigger_frame}: the "
                            "window must hold the hit (the FRFs are taken from it on)")
    window = replace(video, frames=FrameWindow(video.frames, start, stop), trigger_frame=video.trigger_frame - start)
    return replace(inputs, video=window, identity=f"{inputs.identity}|frames {start}:{stop}")
