"""Recordings made elsewhere: a Photron video, any lab's DAQ file and a model, lined up as stated.

Nothing only the user knows is guessed. The DAQ file says where its trigger is (a session
file does) or the user states it (``trigger_sample``); the video's header says which saved
frame the trigger is (PFV's trigger frame, as an index into the saved frames) or the user
states it (``trigger_frame``), or, asked for (``sync="hit"``), both are found from the hit: the
force's onset in the DAQ record and the first frame in which the scene moves
(`analysis.modal.onset`, `analysis.dic.onset`; the camera's onset comes up to about two frames
late, reported as such). When either is unknown, the run stops before any work with a message
naming the options. The image scale comes from the header's calibration, from the
user (``scale``, m/px), or from the model's length and the beam's ends in the first frame
(``scale_from_length``, reported with its uncertainty). The model names every geometric and
material property and its supports (`REQUIRED_MODEL_KEYS`); the DAQ's channels, units and
sign conventions come from the file (a session) or from a channel map
(`drivers.formats.daq_files.load_channel_map`). ``docs/offline.md`` shows each case.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from fullfield.analysis.errors import AnalysisError, ArgumentError
from fullfield.analysis.fe import BeamSpec, parse_spec
from fullfield.analysis.pipeline.inputs import Inputs, check_on_beam, fingerprint
from fullfield.drivers.config import read_yaml_file
from fullfield.drivers.errors import ConfigError
from fullfield.drivers.records import VideoRecord

__all__ = ["OfflineOptions", "REQUIRED_MODEL_KEYS", "add_offline_arguments", "describe_sync", "load_offline",
           "options_from_args", "parse_scale", "read_model", "scale_from_length", "video_files"]

#: Keys a model file must give: what only the user knows about the structure tested.
REQUIRED_MODEL_KEYS = ("length", "height", "width", "E", "density", "supports")
#: The edge of a beam's end is found within about half a pixel; two ends make the length's.
END_EDGE_STD_PX = 0.5

_SCALE_UNITS = {"m/px": 1.0, "mm/px": 1e-3, "um/px": 1e-6, "µm/px": 1e-6}


@dataclass(frozen=True)
class OfflineOptions:
    """What the user states about a recording made elsewhere.

    Attributes
    ----------
    channels : str or Path or None
        The channel map (YAML, `drivers.formats.daq_files.load_channel_map`); needed for every DAQ
        file but a fullfield session.
    trigger_sample : int or None
        Index of the DAQ sample at the trigger, where the DAQ file does not say.
    trigger_frame : int or None
        Index of the saved video frame at that same instant, where the header does not say
        (or to override it).
    scale : float or None
        Image scale on the beam's face, m/px, where the header gives none (or to override it).
    scale_from_length : bool
        Derive the scale from the model's length and the beam's ends in the first frame.
    sync : {"stated", "hit"}
        ``"stated"``: the triggers come from the files or the two options above; ``"hit"``:
        from the hit's onset in the force and in the video's motion (neither trigger option
        may then be given).
    allow_external : bool
        Read a DAQ file (HDF5) whose data lie in other files (external links, external raw
        storage, virtual datasets); refused by default, since such a file makes the reader open
        whatever paths it names.
    """

    channels: str | Path | None = None
    trigger_sample: int | None = None
    trigger_frame: int | None = None
    scale: float | None = None
    scale_from_length: bool = False
    sync: str = "stated"
    allow_external: bool = False

    def __post_init__(self) -> None:
        if self.sync not in ("stated", "hit"):
            raise ArgumentError(f"sync must be 'stated' or 'hit', got {self.sync!r}")
        if self.sync == "hit" and (self.trigger_sample is not None or self.trigger_frame is not None):
            raise ArgumentError("--sync hit finds both triggers from the hit; do not also give --trigger-sample or "
                                "--trigger-frame")
        for name in ("trigger_sample", "trigger_frame"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or int(value) != value or value < 0):
                raise ArgumentError(f"{name.replace('_', '-')} must be a sample/frame index >= 0, got {value!r}")
        if self.scale is not None and not (math.isfinite(self.scale) and self.scale > 0):
            raise ArgumentError(f"scale must be a positive length per pixel, got {self.scale!r}")
        if self.scale is not None and self.scale_from_length:
            raise ArgumentError("give the scale or derive it from the length (--scale or --scale-from-length), "
                                "not both")


def add_offline_arguments(parser: argparse.ArgumentParser, help_prefix: str = "") -> None:
    """Add the options a user states about a recording made elsewhere (``analyze``, ``acquire import``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser: ``--channels``, ``--trigger-sample``, ``--trigger-frame``,
        ``--sync``, ``--allow-external`` (``--allow-external-video``, its old name) and the
        exclusive ``--scale`` / ``--scale-from-length`` are added.
    help_prefix : str
        Put before every help text (``"offline: "`` where the command also reads sessions).
    """
    parser.add_argument("--channels", help=help_prefix + "channel map YAML (source, kind, unit, position, "
                        "direction of each channel; not needed for a session file); docs/offline.md")
    parser.add_argument("--trigger-sample", type=int, metavar="N",
                        help=help_prefix + "index of the DAQ sample at the trigger, where the DAQ file does not say")
    parser.add_argument("--trigger-frame", type=int, metavar="N",
                        help=help_prefix + "index of the saved video frame at that instant, where the header does "
                        "not say")
    parser.add_argument("--sync", choices=["hit"],
                        help=help_prefix + "find both triggers from the hit (the force's onset, the first frame "
                        "that moves) instead of stating them")
    parser.add_argument("--allow-external", "--allow-external-video", dest="allow_external", action="store_true",
                        help="follow what an HDF5 input names outside itself: a session's linked video, external "
                        "links, external raw storage or virtual datasets outside its folder, or any of these in a "
                        "DAQ file (refused by default: a file from elsewhere must not make fullfield open any path "
                        "it names)")
    scale = parser.add_mutually_exclusive_group()
    scale.add_argument("--scale", help=help_prefix + "image scale, m/px (or with a unit: '0.515 mm/px')")
    scale.add_argument("--scale-from-length", action="store_true",
                       help=help_prefix + "the scale from the model's length and the beam's ends in the first frame")


def options_from_args(args: argparse.Namespace) -> OfflineOptions:
    """The `OfflineOptions` of a command line parsed with `add_offline_arguments`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    OfflineOptions

    Raises
    ------
    ArgumentError
        On a scale that cannot be read, or options that contradict each other.
    """
    return OfflineOptions(channels=args.channels, trigger_sample=args.trigger_sample,
                          trigger_frame=args.trigger_frame,
                          scale=None if args.scale is None else parse_scale(args.scale),
                          scale_from_length=args.scale_from_length, sync=args.sync or "stated",
                          allow_external=bool(getattr(args, "allow_external", False)))


def describe_sync(sync: dict[str, Any]) -> str:
    """How a recording made elsewhere was lined up and scaled, in one line.

    Parameters
    ----------
    sync : dict
        `Inputs.sync` (as `load_offline` gives it).

    Returns
    -------
    str
        E.g. ``DAQ trigger at sample 512 (stated), camera at frame 80 (header); scale 0.515
        mm/px (header); the video starts +0.000 ms after the DAQ record``.
    """
    scale = f"scale {1000 * sync['scale_m_per_px']:.5g} mm/px ({sync['scale_from']}"
    if "scale_std_m_per_px" in sync:
        scale += f", +- {1000 * sync['scale_std_m_per_px']:.2g}"
    return (f"DAQ trigger at sample {sync['daq_trigger_sample']} ({sync['daq_trigger_from']}), camera at frame "
            f"{sync['camera_trigger_frame']} ({sync['camera_trigger_from']}); {scale}); the video starts "
            f"{1000 * sync['video_start_after_daq_s']:+.3f} ms after the DAQ record")


def parse_scale(text: str) -> float:
    """An image scale written by a user, in m/px.

    Parameters
    ----------
    text : str
        A number in m/px (``"5.15e-4"``), or a number and a unit: ``"0.515 mm/px"``,
        ``"0.000515 m/px"``, ``"515 um/px"``.

    Returns
    -------
    float
        The scale, m/px.

    Raises
    ------
    ArgumentError
        On text that is not a positive number with one of those units.
    """
    match = re.fullmatch(r"\s*([-+0-9.eE]+)\s*([a-zµ/]*)\s*", str(text))
    unit = match.group(2) if match else ""
    try:
        value = float(match.group(1)) if match else math.nan
    except ValueError:
        value = math.nan
    factor = _SCALE_UNITS.get(unit or "m/px")
    if factor is None or not (math.isfinite(value) and value > 0):
        raise ArgumentError(f"scale {text!r}: expected a positive number in m/px, or with a unit "
                            f"({', '.join(_SCALE_UNITS)}), e.g. '0.515 mm/px'")
    scale = value * factor
    if scale > 0.1:
        raise ArgumentError(f"scale {text!r} is {scale:g} m per pixel; the scale is in m/px (write '0.515 mm/px' "
                            "for millimetres)")
    return scale


def video_files(video: str | Path) -> dict[str, Path]:
    """The files of a Photron recording named by any one of them, by what each is.

    Parameters
    ----------
    video : str or Path
        The ``.cih``, ``.cihx`` or ``.mraw`` given.

    Returns
    -------
    dict of str to Path
        ``{"the video": video, "the video's .cihx file": ..., "the video's .mraw file": ...}``:
        the given path and each header and frames file beside it that exists (what a command
        must never write over).
    """
    from fullfield.drivers.formats.photron.video import HEADER_SUFFIXES, MRAW_SUFFIX, sibling

    path = Path(video)
    files = {"the video": path}
    for suffix in (*HEADER_SUFFIXES, MRAW_SUFFIX):
        if sibling(path, suffix).exists():
            files[f"the video's {suffix} file"] = sibling(path, suffix)
    return files


def read_model(path: str | Path) -> BeamSpec:
    """The nominal model of a recording made elsewhere, from its YAML file.

    Parameters
    ----------
    path : str or Path
        YAML with the keys of `analysis.fe.BeamSpec`; `REQUIRED_MODEL_KEYS` must all be
        there (numbers in any YAML spelling, ``180e9`` included).

    Returns
    -------
    BeamSpec

    Raises
    ------
    ConfigError
        When the file cannot be read, is not a YAML mapping, lacks a required key (all the
        missing ones are named), or has an unknown or invalid key.
    """
    path = Path(path)
    data = read_yaml_file(path, "the model")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the model must be a mapping of the keys {', '.join(REQUIRED_MODEL_KEYS)}, ...; "
                          f"got {type(data).__name__}")
    missing = [k for k in REQUIRED_MODEL_KEYS if k not in data]
    if missing:
        raise ConfigError(f"{path}: the model must give {', '.join(missing)} (every geometric and material "
                          f"property and the supports, in SI units: m, Pa, kg/m^3; see docs/offline.md)")
    return parse_spec(data, str(path))


def scale_from_length(frame: np.ndarray, length_m: float) -> tuple[float, float]:
    """The image scale from a beam of known length whose two ends are in view.

    Parameters
    ----------
    frame : ndarray, shape (height, width)
        A frame with the whole beam's face in it, brighter than the background.
    length_m : float
        The beam's length, m.

    Returns
    -------
    scale : float
        m/px along the beam's axis.
    std : float
        Its standard deviation, m/px, from `END_EDGE_STD_PX` at each end.

    Raises
    ------
    AnalysisError
        When an end of the face touches the frame's border (the beam is not wholly in view),
        or no face stands out.
    """
    from fullfield.analysis import dic

    frame = np.asarray(frame, dtype=float)
    face = dic.find_face(frame)
    if face.left < 1.0 or face.right > frame.shape[1] - 2.0:
        raise AnalysisError(f"the beam's face reaches the frame's border (ends found at columns {face.left:.1f} "
                            f"and {face.right:.1f} of {frame.shape[1]}): both ends must be in view to derive the "
                            "scale from the length; give --scale instead")
    span_px = (face.right - face.left) / math.cos(face.tilt)
    scale = length_m / span_px
    return scale, scale * math.sqrt(2.0) * END_EDGE_STD_PX / span_px


def load_offline(video_path: str | Path, daq_path: str | Path, model_path: str | Path,
                 options: OfflineOptions | None = None) -> Inputs:
    """Inputs from a Photron video, a DAQ file and a model YAML made elsewhere.

    Parameters
    ----------
    video_path : str or Path
        The ``.cih``/``.cihx``/``.mraw`` of the video.
    daq_path : str or Path
        The DAQ file: a fullfield session, plain HDF5, NI TDMS or UFF 58
        (`drivers.formats.daq_files.read_daq_file`).
    model_path : str or Path
        The nominal model (`read_model`).
    options : OfflineOptions, optional
        What the user states: channel map, trigger sample and frame, scale.

    Returns
    -------
    Inputs
        With ``sync`` saying where the trigger sample, the trigger frame and the scale came
        from. The video and DAQ files stay open until the `Inputs` are closed.

    Raises
    ------
    AnalysisError
        When the camera cannot be lined up with the DAQ (a trigger nobody gave), or no scale
        is known; both before any analysis.
    ConfigError
        On a bad model or channel map.
    FormatError
        On an unreadable video or DAQ file.
    """
    from fullfield.drivers.formats.channel_map import load_channel_map
    from fullfield.drivers.formats.daq_files import read_daq_file
    from fullfield.drivers.formats.photron import open_video

    opts = options or OfflineOptions()
    video_path, daq_path, model_path = Path(video_path), Path(daq_path), Path(model_path)
    spec = read_model(model_path)
    channel_map = load_channel_map(opts.channels) if opts.channels is not None else None
    foreign = read_daq_file(daq_path, channel_map, trigger_sample=opts.trigger_sample,
                            allow_external=opts.allow_external)
    check_on_beam(foreign.record, spec, str(opts.channels if opts.channels is not None else daq_path))
    video_file = open_video(video_path)
    try:
        sync = _synchronisation(foreign, video_file, video_path, daq_path, opts)
        # How long after the DAQ record's first sample the video's first frame was taken, s.
        sync["video_start_after_daq_s"] = (sync["daq_trigger_sample"] / foreign.record.sample_rate
                                           - sync["camera_trigger_frame"] / video_file.fps)
        sync.update(_scale(video_file, video_path, spec, opts, sync["camera_trigger_frame"]))
    except Exception:
        video_file.close()
        raise
    video = VideoRecord(
        frames=video_file.frames, fps=video_file.fps, effective_bits=video_file.effective_bits,
        mm_per_px=1000.0 * sync["scale_m_per_px"], trigger_frame=sync["camera_trigger_frame"],
        source=str(video_path), header=dict(video_file.header),
    )
    daq = replace(foreign.record, trigger_index=sync["daq_trigger_sample"])
    # The cache key: the files, and what the user stated about them.
    paths = [video_path, daq_path, model_path] + ([Path(opts.channels)] if opts.channels is not None else [])
    identity = hashlib.sha256((fingerprint(*paths) + repr(sorted(sync.items()))).encode()).hexdigest()[:16]
    return Inputs(daq, video, spec, None, str(video_path), identity, daq.complete, _closers=[video_file.close],
                  sync=sync)


def _synchronisation(foreign: Any, video_file: Any, video_path: Path, daq_path: Path,
                     opts: OfflineOptions) -> dict[str, Any]:
    """The DAQ sample and the video frame at the trigger, and who said so."""
    daq = foreign.record
    if opts.sync == "hit":
        return _hit_synchronisation(daq, video_file, foreign.format)
    missing = []
    if foreign.trigger_source is None:
        missing.append(f"{daq_path.name} does not say which sample is the trigger (--trigger-sample N)")
    meta = video_file.meta
    if opts.trigger_frame is not None:
        if not opts.trigger_frame < meta.n_frames:
            raise ArgumentError(f"--trigger-frame {opts.trigger_frame} is outside the {meta.n_frames} saved frames "
                                f"of {video_path.name}")
        frame, frame_from = int(opts.trigger_frame), "stated"
    elif meta.trigger_frame is not None:
        frame, frame_from = meta.trigger_index, "header"
        if frame is None:
            raise AnalysisError(f"{video_path}: the header's trigger frame {meta.trigger_frame} is not among the saved "
                                f"frames (start frame {meta.start_frame}, {meta.n_frames} frames, every "
                                f"{meta.save_step}); give --trigger-frame N, the index of the saved frame at the "
                                "DAQ's trigger")
    else:
        frame, frame_from = 0, None
        missing.append(f"{video_path.name}'s header gives no trigger frame (--trigger-frame N, the index of the "
                       "saved frame at that instant)")
    if missing or frame_from is None:
        raise AnalysisError("cannot line up the camera with the DAQ: " + "; ".join(missing)
                            + ". Camera and DAQ started together: --trigger-sample 0 --trigger-frame 0")
    return {"daq_trigger_sample": int(daq.trigger_index), "daq_trigger_from": foreign.trigger_source,
            "camera_trigger_frame": int(frame), "camera_trigger_from": frame_from, "daq_format": foreign.format}


def _hit_synchronisation(daq: Any, video_file: Any, daq_format: str) -> dict[str, Any]:
    """Both triggers at the hit: the force's onset and the first frame that moves."""
    from fullfield.analysis.dic import motion_onset
    from fullfield.analysis.modal import force_onset

    rows = daq.of_kind("force")
    if not rows:
        raise AnalysisError("--sync hit needs a force channel in the DAQ record (kind: force in the channel map)")
    sample = force_onset(daq.data[rows[0]])
    frame = motion_onset(video_file.frames)
    return {"daq_trigger_sample": sample, "daq_trigger_from": "hit", "camera_trigger_frame": frame,
            "camera_trigger_from": "hit, up to 2 frames late", "daq_format": daq_format}


def _scale(video_file: Any, video_path: Path, spec: BeamSpec, opts: OfflineOptions, frame: int) -> dict[str, Any]:
    """The image scale, m/px, where it came from and its standard deviation."""
    if opts.scale is not None:
        return {"scale_m_per_px": float(opts.scale), "scale_from": "stated"}
    if opts.scale_from_length:
        scale, std = scale_from_length(np.asarray(video_file.frames[frame]), spec.length)
        return {"scale_m_per_px": scale, "scale_from": "length", "scale_std_m_per_px": std}
    if video_file.meta.mm_per_px is not None:
        return {"scale_m_per_px": video_file.meta.mm_per_px / 1000.0, "scale_from": "header"}
    raise AnalysisError(f"{video_path}: the header gives no image scale; give --scale (m/px, or e.g. '0.515 mm/px') "
                        "or --scale-from-length (from the model's length and the beam's ends in view)")
