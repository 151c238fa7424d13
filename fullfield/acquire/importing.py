"""``acquire import``: a recording made elsewhere becomes a session file like any other.

A Photron video, another lab's DAQ file (with its channel map) and the nominal model are read
and lined up exactly as ``analyze`` reads them offline (`analysis.pipeline.offline`), with the
same options and the same refusals, then written as a session: analysed, cached and archived
like a test recorded by ``acquire``. How it was lined up goes into the session's config text.
"""
from __future__ import annotations

from pathlib import Path

from fullfield.acquire.config import structure_mapping
from fullfield.analysis.pipeline.offline import OfflineOptions, load_offline
from fullfield.drivers.config import dump_yaml
from fullfield.drivers.session import write_session

__all__ = ["import_recording"]


def import_recording(video: str | Path, daq: str | Path, model: str | Path, out: str | Path,
                     options: OfflineOptions | None = None, *, video_mode: str = "link",
                     command: str | None = None) -> dict:
    """Write a session file from a Photron video, a DAQ file and a model made elsewhere.

    Parameters
    ----------
    video : str or Path
        The ``.cih``/``.cihx``/``.mraw`` of the video.
    daq : str or Path
        The DAQ file (`drivers.formats.daq_files.read_daq_file`: a session, plain HDF5, TDMS, UFF 58).
    model : str or Path
        The nominal model YAML (`analysis.pipeline.offline.read_model`).
    out : str or Path
        The session file to write (atomically).
    options : OfflineOptions, optional
        Channel map, trigger sample and frame, scale, as for ``analyze``.
    video_mode : {"link", "copy"}
        Link the video beside the session (default) or copy its frames in.
    command : str, optional
        The command line, for the provenance.

    Returns
    -------
    dict
        How the recording was lined up and scaled (`analysis.pipeline.Inputs.sync`).

    Raises
    ------
    FullfieldError
        Whatever `load_offline` refuses (nothing is written then), or a failed write.
    """
    with load_offline(video, daq, model, options) as inputs:
        sync = dict(inputs.sync or {})
        stated = options or OfflineOptions()
        imported = {"import": {"video": str(video), "daq": str(daq), "model": str(model),
                               "channels": None if stated.channels is None else str(stated.channels),
                               "synchronisation": sync}}
        write_session(out, daq=inputs.daq, video=inputs.video, trigger=None,
                      structure=structure_mapping(inputs.structure), config_text=dump_yaml(imported),
                      video_mode=video_mode, command=command)
    return sync
