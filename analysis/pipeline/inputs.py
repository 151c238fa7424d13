"""What ``analyze`` reads: a session file, or an offline video + DAQ file + model."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from analysis.errors import AnalysisError
from analysis.fe import BeamSpec, parse_spec
from drivers.errors import ConfigError, FormatError
from drivers.records import DaqRecord, VideoRecord
from drivers.session import read_session
from drivers.session_roving import read_roving_group

__all__ = ["Inputs", "add_roving", "load_offline", "load_session"]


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

    def close(self) -> None:
        for close in self._closers:
            close()
        self._closers.clear()

    def __enter__(self) -> "Inputs":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_session(path: str | Path) -> Inputs:
    """Inputs from a session file written by ``acquire``.

    Parameters
    ----------
    path : str or Path
        The session's HDF5 file; it needs ``/camera``, ``/daq`` and ``/structure`` (``/truth``
        is read when present). It stays open, for the video's frames, until the `Inputs`
        are closed.

    Raises
    ------
    AnalysisError
        When the session lacks camera or DAQ data.
    FormatError
        When the file is damaged.
    """
    path = Path(path)
    session = read_session(path)
    try:
        if session.video is None:
            raise AnalysisError(
                f"{path}: the session has no camera data (/camera); analyze needs a video: record "
                "with a camera, or pass the video with `analyze VIDEO.cihx --daq {path} --model MODEL.yaml`"
            )
        if session.daq is None:
            raise AnalysisError(f"{path}: the session has no DAQ data (/daq); the force is needed for FRFs")
        spec = parse_spec(session.structure, f"{path}:/structure")
    except Exception:
        session.close()
        raise
    complete = session.complete and session.daq.complete and session.video.complete
    return Inputs(session.daq, session.video, spec, session.truth, str(path), _fingerprint(path),
                  complete, [session.close])


def load_offline(video_path: str | Path, daq_path: str | Path, model_path: str | Path,
                 mm_per_px: float | None = None) -> Inputs:
    """Inputs from a Photron recording, a DAQ ``.h5`` and a model YAML made elsewhere.

    Parameters
    ----------
    video_path : path
        The ``.cih``/``.cihx``/``.mraw`` of the video.
    daq_path : path
        An HDF5 file with a ``/daq`` group of the session schema (a session file will do).
    model_path : path
        YAML with the keys of `BeamSpec` (the nominal model).
    mm_per_px : float, optional
        Image scale, when the video's header does not give one.
    """
    from drivers.photron import open_video

    model_path = Path(model_path)
    try:
        structure = yaml.safe_load(model_path.read_text()) or {}
    except OSError as exc:
        raise ConfigError(f"{model_path}: cannot read the model ({exc})") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{model_path}: not valid YAML ({exc})") from exc
    spec = parse_spec(structure, str(model_path))
    session = read_session(daq_path)
    if session.daq is None:
        session.close()
        raise AnalysisError(f"{daq_path}: no /daq group with the force and accelerometers")
    video_file = open_video(video_path)
    scale = mm_per_px or video_file.meta.mm_per_px
    if scale is None:
        video_file.close()
        session.close()
        raise AnalysisError(f"{video_path}: the header gives no image scale; pass --mm-per-px")
    video = VideoRecord(
        frames=video_file.frames, fps=video_file.fps, effective_bits=video_file.effective_bits,
        mm_per_px=scale, trigger_frame=video_file.meta.trigger_frame or 0, source=str(video_path),
        header=dict(video_file.header),
    )
    identity = _fingerprint(Path(video_path), Path(daq_path), model_path)
    return Inputs(session.daq, video, spec, None, str(video_path), identity, session.daq.complete,
                  [video_file.close, session.close])


def _fingerprint(*paths: Path) -> str:
    digest = hashlib.sha256()
    for path in paths:
        try:
            stat = path.stat()
        except OSError as exc:
            raise FormatError(f"{path}: cannot read ({exc})") from exc
        digest.update(f"{path.resolve()}|{stat.st_size}|{stat.st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


def add_roving(inputs: Inputs, path: str | Path) -> Inputs:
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

    Raises
    ------
    FormatError
        When the file has no /roving group.
    AnalysisError
        When it holds fewer than 3 hits.
    """
    positions, hits, info = read_roving_group(path)
    if len(hits) < 3:
        raise AnalysisError(f"{path}: {len(hits)} roving hits are too few for shapes; record at least 3")
    inputs.roving_positions = positions
    inputs.roving_hits = hits
    inputs.identity = hashlib.sha256((inputs.identity + _fingerprint(Path(path))).encode()).hexdigest()[:16]
    inputs.complete = inputs.complete and info["complete"]
    return inputs
